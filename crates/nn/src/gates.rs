//! The pointwise math of one recurrent step, between the two matrix products of every
//! timestep: the LSTM's gates and cell update and the GRU's reset/update/candidate gates, forward
//! and backward, over `B` rows at once. The forward kernels run on the element-wise level of
//! [`crate::simd`] (AVX-512, AVX2 or scalar), each written once over [`Lanes`] and giving the
//! same bits on every level; the backward kernels are plain loops the compiler vectorises.
//! [`crate::lstm`] and [`crate::gru`] call them; nothing here knows about sequences or weights.

use crate::kernels::{sigmoid_approx, tanh_approx};
#[cfg(target_arch = "x86_64")]
use crate::simd::{sigmoid, tanh, F32x16, F32x8, Lanes};
use crate::simd::{simd, Simd};

/// Fused LSTM pointwise step over `B` rows. `gates [B, 4H]` holds pre-activations and is
/// overwritten with the activated gates; `c [B, H]` holds `c_{t-1}` and receives `c_t`;
/// `tanh_c` and `h [B, H]` receive tanh(c_t) and h_t.
pub(crate) fn lstm_pointwise(
    hs: usize,
    gates: &mut [f32],
    c: &mut [f32],
    tanh_c: &mut [f32],
    h: &mut [f32],
) {
    lstm_pointwise_at(simd(), hs, gates, c, tanh_c, h)
}

/// [`lstm_pointwise`] on a given level (at most the CPU's); every level gives the same bits.
pub(crate) fn lstm_pointwise_at(
    level: Simd,
    hs: usize,
    gates: &mut [f32],
    c: &mut [f32],
    tanh_c: &mut [f32],
    h: &mut [f32],
) {
    #[cfg(target_arch = "x86_64")]
    {
        let rows = c.len() / hs;
        assert!(gates.len() >= rows * 4 * hs && tanh_c.len() >= rows * hs && h.len() >= rows * hs);
        match level {
            // SAFETY: the level's feature is available; lengths asserted above.
            Simd::Avx512 if hs.is_multiple_of(16) => {
                return unsafe { lstm_pointwise_avx512(hs, gates, c, tanh_c, h) }
            }
            Simd::Avx2 if hs.is_multiple_of(8) => {
                return unsafe { lstm_pointwise_avx2(hs, gates, c, tanh_c, h) }
            }
            _ => {}
        }
    }
    let _ = level;
    lstm_pointwise_body(hs, gates, c, tanh_c, h)
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx512f")]
unsafe fn lstm_pointwise_avx512(
    hs: usize,
    g: &mut [f32],
    c: &mut [f32],
    t: &mut [f32],
    h: &mut [f32],
) {
    // SAFETY: AVX-512F is enabled here; the caller checked the lengths.
    unsafe { lstm_pointwise_lanes::<F32x16>(hs, g, c, t, h) }
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2,fma")]
unsafe fn lstm_pointwise_avx2(
    hs: usize,
    g: &mut [f32],
    c: &mut [f32],
    t: &mut [f32],
    h: &mut [f32],
) {
    // SAFETY: AVX2 is enabled here; the caller checked the lengths.
    unsafe { lstm_pointwise_lanes::<F32x8>(hs, g, c, t, h) }
}

/// [`lstm_pointwise_body`] `V::N` lanes at a time (same operations, same order: identical
/// results). Needs `hs` a multiple of `V::N` and the buffer lengths of [`lstm_pointwise`].
#[cfg(target_arch = "x86_64")]
#[inline(always)]
#[allow(unsafe_op_in_unsafe_fn)]
unsafe fn lstm_pointwise_lanes<V: Lanes>(
    hs: usize,
    gates: &mut [f32],
    c: &mut [f32],
    tc: &mut [f32],
    h: &mut [f32],
) {
    for b in 0..c.len() / hs {
        let g = gates.as_mut_ptr().add(b * 4 * hs);
        let (cp, tp, hp) = (
            c.as_mut_ptr().add(b * hs),
            tc.as_mut_ptr().add(b * hs),
            h.as_mut_ptr().add(b * hs),
        );
        for j in (0..hs).step_by(V::N) {
            let i = sigmoid(V::load(g.add(j)));
            let f = sigmoid(V::load(g.add(hs + j)));
            let gv = tanh(V::load(g.add(2 * hs + j)));
            let o = sigmoid(V::load(g.add(3 * hs + j)));
            let cn = f.mul(V::load(cp.add(j))).add(i.mul(gv));
            let t = tanh(cn);
            i.store(g.add(j));
            f.store(g.add(hs + j));
            gv.store(g.add(2 * hs + j));
            o.store(g.add(3 * hs + j));
            cn.store(cp.add(j));
            t.store(tp.add(j));
            o.mul(t).store(hp.add(j));
        }
    }
}

#[inline(always)]
fn lstm_pointwise_body(hs: usize, gates: &mut [f32], c: &mut [f32], tc: &mut [f32], h: &mut [f32]) {
    for (((g, c), tc), h) in gates
        .chunks_exact_mut(4 * hs)
        .zip(c.chunks_exact_mut(hs))
        .zip(tc.chunks_exact_mut(hs))
        .zip(h.chunks_exact_mut(hs))
    {
        let (gi, rest) = g.split_at_mut(hs);
        let (gf, rest) = rest.split_at_mut(hs);
        let (gg, go) = rest.split_at_mut(hs);
        // Re-slicing to exactly `hs` lets the compiler drop bounds checks and vectorise.
        let (gi, gf, gg, go) = (&mut gi[..hs], &mut gf[..hs], &mut gg[..hs], &mut go[..hs]);
        let (c, tc, h) = (&mut c[..hs], &mut tc[..hs], &mut h[..hs]);
        for j in 0..hs {
            let i = sigmoid_approx(gi[j]);
            let f = sigmoid_approx(gf[j]);
            let gv = tanh_approx(gg[j]);
            let o = sigmoid_approx(go[j]);
            let cn = f * c[j] + i * gv;
            let t = tanh_approx(cn);
            gi[j] = i;
            gf[j] = f;
            gg[j] = gv;
            go[j] = o;
            c[j] = cn;
            tc[j] = t;
            h[j] = o * t;
        }
    }
}

/// Backward of the pointwise step over `B` rows. Inputs: activated `gates [B, 4H]`, `c_prev`,
/// `tanh_c`, the output gradient `dh_out [B, H]`; `dh_next` / `dc_next` hold the gradients
/// arriving from step t+1 into h_t / c_t. Writes `dgates [B, 4H]` (pre-activation gradients) and
/// replaces `dc_next` by dL/dc_{t-1} (dh_next is then recomputed by the caller via W_hh).
#[allow(clippy::too_many_arguments)]
pub(crate) fn lstm_pointwise_backward(
    hs: usize,
    gates: &[f32],
    c_prev: &[f32],
    tanh_c: &[f32],
    dh_out: &[f32],
    dh_next: &mut [f32],
    dc_next: &mut [f32],
    dgates: &mut [f32],
) {
    for (b, dg) in dgates.chunks_exact_mut(4 * hs).enumerate() {
        let r = b * hs..(b + 1) * hs;
        let g = &gates[b * 4 * hs..(b + 1) * 4 * hs];
        let (cp, tc, dho) = (&c_prev[r.clone()], &tanh_c[r.clone()], &dh_out[r.clone()]);
        let (dhn, dcn) = (&mut dh_next[r.clone()], &mut dc_next[r]);
        let (dgi, rest) = dg.split_at_mut(hs);
        let (dgf, rest) = rest.split_at_mut(hs);
        let (dgg, dgo) = rest.split_at_mut(hs);
        let (dgi, dgf, dgg, dgo) = (
            &mut dgi[..hs],
            &mut dgf[..hs],
            &mut dgg[..hs],
            &mut dgo[..hs],
        );
        let (gi, gf, gg, go) = (
            &g[..hs],
            &g[hs..2 * hs],
            &g[2 * hs..3 * hs],
            &g[3 * hs..4 * hs],
        );
        let (cp, tc, dho, dhn, dcn) = (
            &cp[..hs],
            &tc[..hs],
            &dho[..hs],
            &mut dhn[..hs],
            &mut dcn[..hs],
        );
        for j in 0..hs {
            let (i, f, gv, o) = (gi[j], gf[j], gg[j], go[j]);
            let dht = dho[j] + dhn[j];
            let t = tc[j];
            let dc = dcn[j] + dht * o * (1.0 - t * t);
            dgo[j] = dht * t * o * (1.0 - o);
            dgi[j] = dc * gv * i * (1.0 - i);
            dgg[j] = dc * i * (1.0 - gv * gv);
            dgf[j] = dc * cp[j] * f * (1.0 - f);
            dcn[j] = dc * f;
        }
    }
}

/// Pointwise GRU step over `B` rows: `gates [B, 3H]` holds input projections and is overwritten
/// with activated r, z, n; `hproj [B, 3H]` holds recurrent projections; writes `h [B, H]`.
pub(crate) fn gru_pointwise(
    hs: usize,
    gates: &mut [f32],
    hproj: &[f32],
    h_prev: &[f32],
    h: &mut [f32],
) {
    gru_pointwise_at(simd(), hs, gates, hproj, h_prev, h)
}

/// [`gru_pointwise`] on a given level (at most the CPU's); every level gives the same bits.
pub(crate) fn gru_pointwise_at(
    level: Simd,
    hs: usize,
    gates: &mut [f32],
    hproj: &[f32],
    h_prev: &[f32],
    h: &mut [f32],
) {
    #[cfg(target_arch = "x86_64")]
    {
        let rows = h.len() / hs;
        assert!(gates.len() >= rows * 3 * hs && hproj.len() >= rows * 3 * hs);
        assert!(h_prev.len() >= rows * hs);
        match level {
            // SAFETY: the level's feature is available; lengths asserted above.
            Simd::Avx512 if hs.is_multiple_of(16) => {
                return unsafe { gru_pointwise_avx512(hs, gates, hproj, h_prev, h) }
            }
            Simd::Avx2 if hs.is_multiple_of(8) => {
                return unsafe { gru_pointwise_avx2(hs, gates, hproj, h_prev, h) }
            }
            _ => {}
        }
    }
    let _ = level;
    for (((g, hp), hprev), hout) in gates
        .chunks_exact_mut(3 * hs)
        .zip(hproj.chunks_exact(3 * hs))
        .zip(h_prev.chunks_exact(hs))
        .zip(h.chunks_exact_mut(hs))
    {
        for j in 0..hs {
            let r = sigmoid_approx(g[j] + hp[j]);
            let z = sigmoid_approx(g[hs + j] + hp[hs + j]);
            let nv = tanh_approx(g[2 * hs + j] + r * hp[2 * hs + j]);
            g[j] = r;
            g[hs + j] = z;
            g[2 * hs + j] = nv;
            hout[j] = (1.0 - z) * nv + z * hprev[j];
        }
    }
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx512f")]
unsafe fn gru_pointwise_avx512(hs: usize, g: &mut [f32], p: &[f32], hp: &[f32], h: &mut [f32]) {
    // SAFETY: AVX-512F is enabled here; the caller checked the lengths.
    unsafe { gru_pointwise_lanes::<F32x16>(hs, g, p, hp, h) }
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2,fma")]
unsafe fn gru_pointwise_avx2(hs: usize, g: &mut [f32], p: &[f32], hp: &[f32], h: &mut [f32]) {
    // SAFETY: AVX2 is enabled here; the caller checked the lengths.
    unsafe { gru_pointwise_lanes::<F32x8>(hs, g, p, hp, h) }
}

/// [`gru_pointwise`] `V::N` lanes at a time (same operations in the same order). Needs `hs` a
/// multiple of `V::N` and the buffer lengths of [`gru_pointwise`].
#[cfg(target_arch = "x86_64")]
#[inline(always)]
#[allow(unsafe_op_in_unsafe_fn)]
unsafe fn gru_pointwise_lanes<V: Lanes>(
    hs: usize,
    gates: &mut [f32],
    hproj: &[f32],
    h_prev: &[f32],
    h: &mut [f32],
) {
    let one = V::splat(1.0);
    for b in 0..h.len() / hs {
        let g = gates.as_mut_ptr().add(b * 3 * hs);
        let hp = hproj.as_ptr().add(b * 3 * hs);
        let (hprev, ho) = (h_prev.as_ptr().add(b * hs), h.as_mut_ptr().add(b * hs));
        for j in (0..hs).step_by(V::N) {
            let r = sigmoid(V::load(g.add(j)).add(V::load(hp.add(j))));
            let z = sigmoid(V::load(g.add(hs + j)).add(V::load(hp.add(hs + j))));
            let nv = tanh(V::load(g.add(2 * hs + j)).add(r.mul(V::load(hp.add(2 * hs + j)))));
            r.store(g.add(j));
            z.store(g.add(hs + j));
            nv.store(g.add(2 * hs + j));
            one.sub(z)
                .mul(nv)
                .add(z.mul(V::load(hprev.add(j))))
                .store(ho.add(j));
        }
    }
}

/// Backward of the pointwise GRU step. `dh_next` holds the gradient arriving into h_t from step
/// t+1 and is replaced by the direct part of dL/dh_{t-1} (z ⊙ dh); writes the input and recurrent
/// pre-activation gradients.
#[allow(clippy::too_many_arguments)]
pub(crate) fn gru_pointwise_backward(
    hs: usize,
    gates: &[f32],
    hproj: &[f32],
    h_prev: &[f32],
    dh_out: &[f32],
    dh_next: &mut [f32],
    dxg: &mut [f32],
    dhg: &mut [f32],
) {
    for b in 0..dh_out.len() / hs {
        let g = &gates[b * 3 * hs..(b + 1) * 3 * hs];
        let hp = &hproj[b * 3 * hs..(b + 1) * 3 * hs];
        let dx = &mut dxg[b * 3 * hs..(b + 1) * 3 * hs];
        let dhh = &mut dhg[b * 3 * hs..(b + 1) * 3 * hs];
        for j in 0..hs {
            let k = b * hs + j;
            let (r, z, nv) = (g[j], g[hs + j], g[2 * hs + j]);
            let d = dh_out[k] + dh_next[k];
            let dn = d * (1.0 - z) * (1.0 - nv * nv);
            let dz = d * (h_prev[k] - nv) * z * (1.0 - z);
            let dr = dn * hp[2 * hs + j] * r * (1.0 - r);
            dx[j] = dr;
            dx[hs + j] = dz;
            dx[2 * hs + j] = dn;
            dhh[j] = dr;
            dhh[hs + j] = dz;
            dhh[2 * hs + j] = dn * r;
            dh_next[k] = d * z;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Pre-activations spanning the saturated and the linear ranges.
    fn values(n: usize, seed: f32) -> Vec<f32> {
        (0..n)
            .map(|i| ((i as f32 + seed) * 0.377).sin() * 12.0)
            .collect()
    }

    #[test]
    fn lstm_step_is_bit_identical_on_every_level() {
        // hs = 48: whole AVX2 and AVX-512 vectors; hs = 20: the scalar fallback of both.
        for hs in [48, 20] {
            let rows = 5;
            let run = |level: Simd| {
                let mut g = values(rows * 4 * hs, 1.0);
                let mut c = values(rows * hs, 2.0);
                let (mut t, mut h) = (vec![0.0; rows * hs], vec![0.0; rows * hs]);
                lstm_pointwise_at(level, hs, &mut g, &mut c, &mut t, &mut h);
                [g, c, t, h].map(|v| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>())
            };
            let want = run(Simd::Scalar);
            for level in Simd::available() {
                assert_eq!(run(level), want, "{level:?}, hs {hs}");
            }
        }
    }

    #[test]
    fn gru_step_is_bit_identical_on_every_level() {
        for hs in [32, 12] {
            let rows = 3;
            let hp = values(rows * 3 * hs, 3.0);
            let hprev = values(rows * hs, 4.0);
            let run = |level: Simd| {
                let mut g = values(rows * 3 * hs, 5.0);
                let mut h = vec![0.0; rows * hs];
                gru_pointwise_at(level, hs, &mut g, &hp, &hprev, &mut h);
                [g, h].map(|v| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>())
            };
            let want = run(Simd::Scalar);
            for level in Simd::available() {
                assert_eq!(run(level), want, "{level:?}, hs {hs}");
            }
        }
    }
}
