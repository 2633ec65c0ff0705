//! An AVX-512 single-precision GEMM for the shapes of recurrent MARL (issue 5 measured
//! matrixmultiply's AVX2 kernels at roughly half of MKL's speed on them). Classic BLIS structure:
//! B is packed into 32-column panels (`[kc, 32]` each), A into 12-row micro-panels (`[kc, 12]`),
//! and a 12×32 register-blocked microkernel (24 zmm accumulators, two B loads and twelve
//! broadcasts per k) runs with the B panel in L1 and the A block in L2. Row tails of at most 4
//! or 8 rows (the 8 rows per thread of a 16-episode mixer group, the last 8 of 32 agent rows)
//! run a 4- or 8-row kernel; other edges are handled by zero padding in the packs and masked
//! stores. Every output element is a sum over k in the same order whatever the blocking, the
//! row kernel or the thread split, so results do not depend on the thread count.
//!
//! Only compiled for x86-64 and only called after `is_x86_feature_detected!("avx512f")`.

#![allow(unsafe_op_in_unsafe_fn)]

use std::arch::x86_64::*;

mod direct;

/// Rows of the microkernel.
pub const MR: usize = 12;
/// Columns of the microkernel (two zmm registers).
pub const NR: usize = 32;
/// Depth of one packed block.
pub const KC: usize = 256;
/// Rows of A packed at once (multiple of MR; 120·256·4 B = 120 KiB, in L2).
pub const MC: usize = 120;

/// A matrix operand described by strides: element (i, j) is at `ptr[i*rs + j*cs]`.
#[derive(Clone, Copy)]
pub struct Mat {
    pub ptr: *const f32,
    pub rs: usize,
    pub cs: usize,
}

/// Packs the `kc × n` block of B starting at depth `p0` into `dst` as `ceil(n/NR)` panels of
/// `[kc, NR]`, zero-padding the last panel.
///
/// # Safety
/// AVX-512F available; `b` must address a valid `(p0+kc) × n` matrix and `dst` hold
/// `ceil(n/NR)·NR·kc` floats.
#[target_feature(enable = "avx512f")]
pub unsafe fn pack_b(b: Mat, p0: usize, kc: usize, n: usize, dst: &mut [f32]) {
    let panels = n.div_ceil(NR);
    if b.cs == 1 {
        // Row-major B (the activations of a weight gradient, k deep): panel by panel, as masked
        // 16-lane copies, so the stores run through one panel contiguously; the block's rows
        // (kc·n floats) stay in cache for the panels after the first. Dealing each depth's row
        // to all panels in turn wrote to `panels` places 32 KiB apart per depth, and the
        // packing of B took about 1.5× as long against the kernel's (`wgrad_probe` profiles).
        assert!(dst.len() >= panels * NR * kc);
        let d = dst.as_mut_ptr();
        let mask = |cols: usize| -> __mmask16 {
            if cols >= 16 {
                0xFFFF
            } else {
                ((1u32 << cols) - 1) as u16
            }
        };
        for jp in 0..panels {
            let j0 = jp * NR;
            let nr = NR.min(n - j0);
            let (m0, m1) = (mask(nr), mask(nr.saturating_sub(16)));
            let out = d.add(jp * NR * kc);
            for p in 0..kc {
                let src = b.ptr.add((p0 + p) * b.rs + j0);
                let o = out.add(p * NR);
                _mm512_storeu_ps(o, _mm512_maskz_loadu_ps(m0, src));
                _mm512_storeu_ps(o.add(16), _mm512_maskz_loadu_ps(m1, src.add(16)));
            }
        }
        return;
    }
    for jp in 0..panels {
        let j0 = jp * NR;
        let nr = NR.min(n - j0);
        let out = &mut dst[jp * NR * kc..(jp + 1) * NR * kc];
        // Transposed B (a weight `[n, k]` used as `Wᵀ`): read each stored row contiguously and
        // scatter into the panel, which is small enough (kc·NR floats) to stay in L1; the
        // other order gathered 32 cache lines per depth step.
        if nr < NR {
            out.fill(0.0);
        }
        for j in 0..nr {
            let src = b.ptr.add(p0 * b.rs + (j0 + j) * b.cs);
            for p in 0..kc {
                out[p * NR + j] = *src.add(p * b.rs);
            }
        }
    }
}

/// Packs rows `i0..i0+mc` × depth `p0..p0+kc` of A into `ceil(mc/MR)` micro-panels `[kc, MR]`.
/// The last panel's rows past `mc` are zero, except for a row-major A, where they keep what
/// `dst` held (no kernel stores them).
///
/// # Safety
/// AVX-512F available; `a` must address a valid matrix covering the block; `dst` must hold
/// `ceil(mc/MR)·MR·kc` floats.
#[target_feature(enable = "avx512f")]
pub unsafe fn pack_a(a: Mat, i0: usize, mc: usize, p0: usize, kc: usize, dst: &mut [f32]) {
    let panels = mc.div_ceil(MR);
    if a.rs == 1 {
        // Transposed A (a weight gradient's `dYᵀ`, rows a whole row of dY apart): read each
        // depth's `mc` values once, contiguously, and deal them to the panels. Panel by panel,
        // the same rows were walked once per panel, which left the packing memory-bound (39% of
        // a deep `dYᵀ·X`).
        assert!(dst.len() >= panels * MR * kc);
        let d = dst.as_mut_ptr();
        let last = mc - (panels - 1) * MR;
        let tail: __mmask16 = ((1u32 << last) - 1) as u16;
        let full: __mmask16 = ((1u32 << MR) - 1) as u16;
        // Four depths at a time: their 4 × 12 values of a panel are 48 contiguous floats,
        // written as three whole 16-lane stores (two-source permutes) instead of four masked
        // 12-lane ones.
        const _: () = assert!(MR == 12, "the permutes below deal 12-value panel rows");
        let idx0 = _mm512_setr_epi32(0, 1, 2, 3, 4, 5, 6, 7, 8, 9, 10, 11, 16, 17, 18, 19);
        let idx1 = _mm512_setr_epi32(4, 5, 6, 7, 8, 9, 10, 11, 16, 17, 18, 19, 20, 21, 22, 23);
        let idx2 = _mm512_setr_epi32(8, 9, 10, 11, 16, 17, 18, 19, 20, 21, 22, 23, 24, 25, 26, 27);
        let quads = kc / 4 * 4;
        for p in (0..quads).step_by(4) {
            let src = a.ptr.add(i0 + (p0 + p) * a.cs);
            for ip in 0..panels {
                let m = if ip + 1 == panels { tail } else { full };
                let s = src.add(ip * MR);
                let v0 = _mm512_maskz_loadu_ps(m, s);
                let v1 = _mm512_maskz_loadu_ps(m, s.add(a.cs));
                let v2 = _mm512_maskz_loadu_ps(m, s.add(2 * a.cs));
                let v3 = _mm512_maskz_loadu_ps(m, s.add(3 * a.cs));
                let o = d.add(ip * MR * kc + p * MR);
                _mm512_storeu_ps(o, _mm512_permutex2var_ps(v0, idx0, v1));
                _mm512_storeu_ps(o.add(16), _mm512_permutex2var_ps(v1, idx1, v2));
                _mm512_storeu_ps(o.add(32), _mm512_permutex2var_ps(v2, idx2, v3));
            }
        }
        for p in quads..kc {
            let src = a.ptr.add(i0 + (p0 + p) * a.cs);
            for ip in 0..panels {
                let m = if ip + 1 == panels { tail } else { full };
                let v = _mm512_maskz_loadu_ps(m, src.add(ip * MR));
                _mm512_mask_storeu_ps(d.add(ip * MR * kc + p * MR), full, v);
            }
        }
        return;
    }
    if a.cs == 1 {
        // Row-major A: only a row block's tail of fewer than MR rows is packed (`gemm/avx.rs`),
        // on every depth block of every product whose row count is no multiple of MR (the
        // per-step products of 16 episodes' 64 agent rows). Depth by depth, so the stores run
        // through the panel in order. Rows `mr..MR` are left as they are: a tile's kernel
        // stores only its `mr` rows, each from its own FMA chains, so what the rows below hold
        // changes no stored bit (zeroing them one strided float at a time was a third of this
        // packing's time in the default run's profile).
        for ip in 0..panels {
            let r0 = i0 + ip * MR;
            let mr = MR.min(i0 + mc - r0);
            let out = &mut dst[ip * MR * kc..(ip + 1) * MR * kc];
            let src = a.ptr.add(r0 * a.rs + p0);
            for p in 0..kc {
                for i in 0..mr {
                    out[p * MR + i] = *src.add(i * a.rs + p);
                }
            }
        }
        return;
    }
    for ip in 0..panels {
        let r0 = i0 + ip * MR;
        let mr = MR.min(i0 + mc - r0);
        let out = &mut dst[ip * MR * kc..(ip + 1) * MR * kc];
        for i in 0..MR {
            if i < mr {
                let src = a.ptr.add((r0 + i) * a.rs + p0 * a.cs);
                for p in 0..kc {
                    out[p * MR + i] = *src.add(p * a.cs);
                }
            } else {
                for p in 0..kc {
                    out[p * MR + i] = 0.0;
                }
            }
        }
    }
}

/// `C[0..mr, 0..nr] = alpha · (A_panel · B_panel) + beta · C` for one tile of at most 12×32.
/// A tile of at most 4 or 8 rows (the tail of a row block: 8 rows of the mixer's 16 episodes
/// per thread, the last 8 of 32) runs a 4- or 8-row kernel instead of computing zero rows.
/// Every element is the same k-ordered chain of FMAs in each kernel, so the bits do not depend
/// on which one runs.
///
/// # Safety
/// AVX-512F must be available; element (i, p) of the A panel is `a[p·a_step + i]` (`a_step =
/// MR` for a packed panel); `b` holds `kc·NR` floats;
/// `c` addresses an `mr × nr` tile with row stride `rsc` (column stride 1).
#[target_feature(enable = "avx512f")]
#[allow(clippy::too_many_arguments)]
pub unsafe fn kernel(
    kc: usize,
    a: *const f32,
    a_step: usize,
    b: *const f32,
    c: *mut f32,
    rsc: usize,
    mr: usize,
    nr: usize,
    alpha: f32,
    beta: f32,
) {
    match mr {
        0..=4 => kernel_rows::<4>(kc, a, a_step, b, c, rsc, mr, nr, alpha, beta),
        5..=8 => kernel_rows::<8>(kc, a, a_step, b, c, rsc, mr, nr, alpha, beta),
        _ => kernel_rows::<MR>(kc, a, a_step, b, c, rsc, mr, nr, alpha, beta),
    }
}

/// [`kernel`] with `R` accumulator rows (`mr <= R <= MR`).
#[target_feature(enable = "avx512f")]
#[allow(clippy::too_many_arguments)]
unsafe fn kernel_rows<const R: usize>(
    kc: usize,
    a: *const f32,
    a_step: usize,
    b: *const f32,
    c: *mut f32,
    rsc: usize,
    mr: usize,
    nr: usize,
    alpha: f32,
    beta: f32,
) {
    let mut acc = [[_mm512_setzero_ps(); 2]; R];
    for p in 0..kc {
        let b0 = _mm512_loadu_ps(b.add(p * NR));
        let b1 = _mm512_loadu_ps(b.add(p * NR + 16));
        let ap = a.add(p * a_step);
        for (i, row) in acc.iter_mut().enumerate() {
            let av = _mm512_set1_ps(*ap.add(i));
            row[0] = _mm512_fmadd_ps(av, b0, row[0]);
            row[1] = _mm512_fmadd_ps(av, b1, row[1]);
        }
    }
    store(&acc, c, rsc, mr, nr, alpha, beta);
}

/// The microkernel reading a full 12-row block of a row-major A in place (row stride `rsa`,
/// unit depth stride) instead of a packed panel: for row-major A, packing is a scalar transpose
/// that cost a quarter of the time on 128-wide outputs, while 12 contiguous row streams are
/// easy for the prefetchers. The depth loop is in assembly (`gemm_avx512/direct.rs`).
///
/// # Safety
/// As [`kernel`], with `a` addressing 12 rows of `kc` floats at stride `rsa`.
#[target_feature(enable = "avx512f")]
#[allow(clippy::too_many_arguments)]
pub unsafe fn kernel_direct(
    kc: usize,
    a: *const f32,
    rsa: usize,
    b: *const f32,
    c: *mut f32,
    rsc: usize,
    nr: usize,
    alpha: f32,
    beta: f32,
) {
    let acc = direct::accumulate(kc, a, rsa, b);
    store(&acc, c, rsc, MR, nr, alpha, beta);
}

/// Epilogue: `C ← alpha·acc + beta·C` on `mr` rows and `nr` columns (masked), never reading C
/// when `beta == 0`.
#[target_feature(enable = "avx512f")]
#[inline]
unsafe fn store<const R: usize>(
    acc: &[[__m512; 2]; R],
    c: *mut f32,
    rsc: usize,
    mr: usize,
    nr: usize,
    alpha: f32,
    beta: f32,
) {
    let m0: __mmask16 = if nr >= 16 {
        0xFFFF
    } else {
        (1u32 << nr) as u16 - 1
    };
    let m1: __mmask16 = if nr >= 32 {
        0xFFFF
    } else if nr > 16 {
        (1u32 << (nr - 16)) as u16 - 1
    } else {
        0
    };
    let va = _mm512_set1_ps(alpha);
    let vb = _mm512_set1_ps(beta);
    for (i, row) in acc.iter().enumerate().take(mr) {
        let cp = c.add(i * rsc);
        let mut r0 = _mm512_mul_ps(va, row[0]);
        let mut r1 = _mm512_mul_ps(va, row[1]);
        if beta != 0.0 {
            r0 = _mm512_fmadd_ps(vb, _mm512_maskz_loadu_ps(m0, cp), r0);
            r1 = _mm512_fmadd_ps(vb, _mm512_maskz_loadu_ps(m1, cp.add(16)), r1);
        }
        _mm512_mask_storeu_ps(cp, m0, r0);
        _mm512_mask_storeu_ps(cp.add(16), m1, r1);
    }
}

/// Runs the microkernels of rows `i0..i0+mc` of C for one packed depth block.
///
/// # Safety
/// AVX-512F available; `packed_b` from [`pack_b`] for this depth block; `c` addresses the whole
/// `m × n` output with row stride `n`. With `direct_a = None`, `packed_a` is [`pack_a`] of these
/// rows; with `Some((ptr, rsa))` (row-major A at row `i0`, depth `p0`), `packed_a` holds the
/// packed tail panel (the rows past the last full block of MR) if there is one.
#[target_feature(enable = "avx512f")]
#[allow(clippy::too_many_arguments)]
pub unsafe fn macro_kernel(
    i0: usize,
    mc: usize,
    n: usize,
    kc: usize,
    packed_a: &[f32],
    direct_a: Option<(*const f32, usize)>,
    packed_b: &[f32],
    c: *mut f32,
    alpha: f32,
    beta: f32,
) {
    let panels_b = n.div_ceil(NR);
    let panels_a = mc.div_ceil(MR);
    for jp in 0..panels_b {
        let j0 = jp * NR;
        let nr = NR.min(n - j0);
        let bp = packed_b.as_ptr().add(jp * NR * kc);
        for ip in 0..panels_a {
            let r0 = ip * MR;
            let mr = MR.min(mc - r0);
            let cp = c.add((i0 + r0) * n + j0);
            match direct_a {
                Some((ap, rsa)) if mr == MR => {
                    kernel_direct(kc, ap.add(r0 * rsa), rsa, bp, cp, n, nr, alpha, beta)
                }
                Some(_) => kernel(kc, packed_a.as_ptr(), MR, bp, cp, n, mr, nr, alpha, beta),
                None => {
                    let ap = packed_a.as_ptr().add(ip * MR * kc);
                    kernel(kc, ap, MR, bp, cp, n, mr, nr, alpha, beta)
                }
            }
        }
    }
}

/// Narrow outputs (`n < 16`, e.g. a Q head with 7 actions, the mixer's per-agent weights):
/// `C[m, n] = alpha · A[m, k] · Wᵀ + beta · C` with row-major `A` and `W [n, k]`, as one
/// vectorised dot product per output element (W stays in L1); a 32-wide tile would waste most
/// of its lanes, and the matrixmultiply fallback spins its thread pool on such small products.
///
/// # Safety
/// AVX-512F available; `a` holds `m·k`, `w` holds `n·k` and `c` holds `m·n` floats.
#[target_feature(enable = "avx512f")]
#[allow(clippy::too_many_arguments)]
pub unsafe fn narrow_abt(
    m: usize,
    k: usize,
    n: usize,
    alpha: f32,
    a: *const f32,
    w: *const f32,
    beta: f32,
    c: *mut f32,
) {
    let full = k / 16 * 16;
    let tail: __mmask16 = ((1u32 << (k - full)) - 1) as u16;
    for i in 0..m {
        let ar = a.add(i * k);
        for j in 0..n {
            let wr = w.add(j * k);
            let mut acc = _mm512_setzero_ps();
            let mut p = 0;
            while p < full {
                acc = _mm512_fmadd_ps(_mm512_loadu_ps(ar.add(p)), _mm512_loadu_ps(wr.add(p)), acc);
                p += 16;
            }
            if tail != 0 {
                let x = _mm512_maskz_loadu_ps(tail, ar.add(full));
                let y = _mm512_maskz_loadu_ps(tail, wr.add(full));
                acc = _mm512_fmadd_ps(x, y, acc);
            }
            let dot = alpha * hsum(acc);
            let cp = c.add(i * n + j);
            *cp = if beta == 0.0 { dot } else { dot + beta * *cp };
        }
    }
}

/// The sum of the 16 lanes of `v` in a fixed halving order: lanes `i + (i + 8)`, then the
/// eight partial sums as [`crate::gemm_avx2::hsum8`] adds them (the order LLVM gave
/// `_mm512_reduce_add_ps`, written out so that the AVX2 kernel can follow it).
#[target_feature(enable = "avx512f")]
#[inline]
unsafe fn hsum(v: __m512) -> f32 {
    let lo = _mm512_castps512_ps256(v);
    let hi = _mm256_castpd_ps(_mm512_extractf64x4_pd::<1>(_mm512_castps_pd(v)));
    crate::gemm_avx2::hsum8(_mm256_add_ps(lo, hi))
}
