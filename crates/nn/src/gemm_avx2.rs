//! The AVX2 + FMA single-precision GEMM: the same BLIS structure and driver as
//! [`crate::gemm_avx512`] (`gemm/avx.rs`), on 256-bit registers. B is packed into 16-column
//! panels (`[kc, 16]`), A into 6-row micro-panels (`[kc, 6]`), and a 6×16 microkernel keeps
//! twelve ymm accumulators, two B loads and six broadcasts per k in the sixteen registers AVX2
//! has. Tiles of at most 2 or 4 rows run a 2- or 4-row kernel.
//!
//! Every output element is the sum the AVX-512 kernel computes: one FMA chain over k per
//! 256-deep block ([`crate::gemm_avx512::KC`]), then `C ← α·acc + β·C` in the same order. So
//! the two kernels give the same bits, and both those of matrixmultiply's kernels, which sum
//! over the same blocks (tested in `gemm/tests.rs`). The narrow products `A·Wᵀ` (n < 16,
//! [`narrow_abt`]) keep the AVX-512 dot product's sixteen partial sums and reduction, so a CPU
//! with AVX2 only trains the same network as one with AVX-512.
//!
//! Only compiled for x86-64 and only called after AVX2 and FMA were detected.

#![allow(unsafe_op_in_unsafe_fn)]

use std::arch::x86_64::*;

pub use crate::gemm_avx512::Mat;

/// Rows of the microkernel.
pub const MR: usize = 6;
/// Columns of the microkernel (two ymm registers).
pub const NR: usize = 16;
/// Rows of A packed at once (multiple of MR; 120·256·4 B = 120 KiB, in L2).
pub const MC: usize = 120;

/// Packs the `kc × n` block of B starting at depth `p0` into `dst` as `ceil(n/NR)` panels of
/// `[kc, NR]`, zero-padding the last panel.
///
/// # Safety
/// `b` must address a valid `(p0+kc) × n` matrix and `dst` hold `ceil(n/NR)·NR·kc` floats.
pub unsafe fn pack_b(b: Mat, p0: usize, kc: usize, n: usize, dst: &mut [f32]) {
    let panels = n.div_ceil(NR);
    assert!(dst.len() >= panels * NR * kc);
    if b.cs == 1 {
        // Row-major B: each depth's row is read once, contiguously, and dealt to the panels.
        for p in 0..kc {
            let src = std::slice::from_raw_parts(b.ptr.add((p0 + p) * b.rs), n);
            for jp in 0..panels {
                let j0 = jp * NR;
                let nr = NR.min(n - j0);
                let o = jp * NR * kc + p * NR;
                dst[o..o + nr].copy_from_slice(&src[j0..j0 + nr]);
                dst[o + nr..o + NR].fill(0.0);
            }
        }
        return;
    }
    for jp in 0..panels {
        let j0 = jp * NR;
        let nr = NR.min(n - j0);
        let out = &mut dst[jp * NR * kc..(jp + 1) * NR * kc];
        // Transposed B (a weight `[n, k]` used as `Wᵀ`): read each stored row contiguously and
        // scatter into the panel, which stays in L1.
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
///
/// # Safety
/// `a` must address a valid matrix covering the block; `dst` must hold `ceil(mc/MR)·MR·kc`
/// floats.
pub unsafe fn pack_a(a: Mat, i0: usize, mc: usize, p0: usize, kc: usize, dst: &mut [f32]) {
    let panels = mc.div_ceil(MR);
    assert!(dst.len() >= panels * MR * kc);
    if a.rs == 1 {
        // Transposed A (a weight gradient's `dYᵀ`): each depth's `mc` values are contiguous;
        // read them once and deal them to the panels.
        for p in 0..kc {
            let src = std::slice::from_raw_parts(a.ptr.add(i0 + (p0 + p) * a.cs), mc);
            for ip in 0..panels {
                let r0 = ip * MR;
                let mr = MR.min(mc - r0);
                let o = ip * MR * kc + p * MR;
                dst[o..o + mr].copy_from_slice(&src[r0..r0 + mr]);
                dst[o + mr..o + MR].fill(0.0);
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

/// `C[0..mr, 0..nr] = alpha · (A_panel · B_panel) + beta · C` for one tile of at most 6×16,
/// on a 2-, 4- or 6-row kernel (every element the same k-ordered FMA chain in each).
///
/// # Safety
/// AVX2 and FMA must be available; element (i, p) of the A panel is `a[p·a_step + i]`; `b`
/// holds `kc·NR` floats; `c` addresses an `mr × nr` tile with row stride `rsc`.
#[target_feature(enable = "avx2,fma")]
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
        0..=2 => kernel_rows::<2>(kc, a, a_step, b, c, rsc, mr, nr, alpha, beta),
        3..=4 => kernel_rows::<4>(kc, a, a_step, b, c, rsc, mr, nr, alpha, beta),
        _ => kernel_rows::<MR>(kc, a, a_step, b, c, rsc, mr, nr, alpha, beta),
    }
}

/// [`kernel`] with `R` accumulator rows (`mr <= R <= MR`).
#[target_feature(enable = "avx2,fma")]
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
    let mut acc = [[_mm256_setzero_ps(); 2]; R];
    for p in 0..kc {
        let b0 = _mm256_loadu_ps(b.add(p * NR));
        let b1 = _mm256_loadu_ps(b.add(p * NR + 8));
        let ap = a.add(p * a_step);
        for (i, row) in acc.iter_mut().enumerate() {
            let av = _mm256_broadcast_ss(&*ap.add(i));
            row[0] = _mm256_fmadd_ps(av, b0, row[0]);
            row[1] = _mm256_fmadd_ps(av, b1, row[1]);
        }
    }
    store(&acc, c, rsc, mr, nr, alpha, beta);
}

/// The microkernel reading a full 6-row block of a row-major A in place (row stride `rsa`,
/// unit depth stride) instead of a packed panel, as the AVX-512 kernel does.
///
/// # Safety
/// As [`kernel`], with `a` addressing 6 rows of `kc` floats at stride `rsa`.
#[target_feature(enable = "avx2,fma")]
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
    let mut acc = [[_mm256_setzero_ps(); 2]; MR];
    let rows: [*const f32; MR] = std::array::from_fn(|i| a.add(i * rsa));
    for p in 0..kc {
        let b0 = _mm256_loadu_ps(b.add(p * NR));
        let b1 = _mm256_loadu_ps(b.add(p * NR + 8));
        for (row, ptr) in acc.iter_mut().zip(&rows) {
            let av = _mm256_broadcast_ss(&*ptr.add(p));
            row[0] = _mm256_fmadd_ps(av, b0, row[0]);
            row[1] = _mm256_fmadd_ps(av, b1, row[1]);
        }
    }
    store(&acc, c, rsc, MR, nr, alpha, beta);
}

/// Lane mask of the first `cols` of 8 lanes (all lanes for `cols >= 8`).
#[target_feature(enable = "avx2")]
#[inline]
unsafe fn lanes(cols: usize) -> __m256i {
    let idx = _mm256_setr_epi32(0, 1, 2, 3, 4, 5, 6, 7);
    _mm256_cmpgt_epi32(_mm256_set1_epi32(cols.min(8) as i32), idx)
}

/// Epilogue: `C ← alpha·acc + beta·C` on `mr` rows and `nr` columns, in the AVX-512 kernel's
/// order (`alpha·acc` rounded, then one FMA with `beta·C`), never reading C when `beta == 0`.
#[target_feature(enable = "avx2,fma")]
#[inline]
unsafe fn store<const R: usize>(
    acc: &[[__m256; 2]; R],
    c: *mut f32,
    rsc: usize,
    mr: usize,
    nr: usize,
    alpha: f32,
    beta: f32,
) {
    let va = _mm256_set1_ps(alpha);
    let vb = _mm256_set1_ps(beta);
    if nr >= NR {
        for (i, row) in acc.iter().enumerate().take(mr) {
            let cp = c.add(i * rsc);
            let mut r0 = _mm256_mul_ps(va, row[0]);
            let mut r1 = _mm256_mul_ps(va, row[1]);
            if beta != 0.0 {
                r0 = _mm256_fmadd_ps(vb, _mm256_loadu_ps(cp), r0);
                r1 = _mm256_fmadd_ps(vb, _mm256_loadu_ps(cp.add(8)), r1);
            }
            _mm256_storeu_ps(cp, r0);
            _mm256_storeu_ps(cp.add(8), r1);
        }
        return;
    }
    let (m0, m1) = (lanes(nr), lanes(nr.saturating_sub(8)));
    for (i, row) in acc.iter().enumerate().take(mr) {
        let cp = c.add(i * rsc);
        let mut r0 = _mm256_mul_ps(va, row[0]);
        let mut r1 = _mm256_mul_ps(va, row[1]);
        if beta != 0.0 {
            r0 = _mm256_fmadd_ps(vb, _mm256_maskload_ps(cp, m0), r0);
            r1 = _mm256_fmadd_ps(vb, _mm256_maskload_ps(cp.add(8), m1), r1);
        }
        _mm256_maskstore_ps(cp, m0, r0);
        _mm256_maskstore_ps(cp.add(8), m1, r1);
    }
}

/// Runs the microkernels of rows `i0..i0+mc` of C for one packed depth block (as the AVX-512
/// [`crate::gemm_avx512::macro_kernel`]).
///
/// # Safety
/// AVX2 and FMA available; `packed_b` from [`pack_b`] for this depth block; `c` addresses the
/// whole `m × n` output with row stride `n`. With `direct_a = None`, `packed_a` is [`pack_a`]
/// of these rows; with `Some((ptr, rsa))` (row-major A at row `i0`, depth `p0`), `packed_a`
/// holds the packed tail panel (the rows past the last full block of MR) if there is one.
#[target_feature(enable = "avx2,fma")]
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

/// The sum of the 8 lanes of `v`: lanes `j + (j + 4)`, then `l + (l + 2)`, then the last two.
#[target_feature(enable = "avx")]
#[inline]
pub unsafe fn hsum8(v: __m256) -> f32 {
    let s4 = _mm_add_ps(_mm256_castps256_ps128(v), _mm256_extractf128_ps::<1>(v));
    let s2 = _mm_add_ps(s4, _mm_movehl_ps(s4, s4));
    _mm_cvtss_f32(_mm_add_ss(s2, _mm_movehdup_ps(s2)))
}

/// Narrow outputs `C[m, n] = alpha · A[m, k] · Wᵀ + beta · C` (n < 16) as one dot product per
/// element, with the lanes of the AVX-512 kernel's dot product
/// ([`crate::gemm_avx512::narrow_abt`]): sixteen partial sums over k (here two ymm registers
/// of eight), then the same reduction. So the two give the same bits, and CPUs with AVX2 only
/// the same numbers as those with AVX-512.
///
/// # Safety
/// AVX2 and FMA available; `a` holds `m·k`, `w` holds `n·k` and `c` holds `m·n` floats.
#[target_feature(enable = "avx2,fma")]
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
    let rest = k - full;
    let (m0, m1) = (lanes(rest), lanes(rest.saturating_sub(8)));
    for i in 0..m {
        let ar = a.add(i * k);
        for j in 0..n {
            let wr = w.add(j * k);
            let (mut lo, mut hi) = (_mm256_setzero_ps(), _mm256_setzero_ps());
            let mut p = 0;
            while p < full {
                lo = _mm256_fmadd_ps(_mm256_loadu_ps(ar.add(p)), _mm256_loadu_ps(wr.add(p)), lo);
                let (x, y) = (ar.add(p + 8), wr.add(p + 8));
                hi = _mm256_fmadd_ps(_mm256_loadu_ps(x), _mm256_loadu_ps(y), hi);
                p += 16;
            }
            if rest != 0 {
                // Both halves take the tail step, as all sixteen lanes do on AVX-512 (lanes
                // past k read as zeros); the pointers past the row are never dereferenced.
                let (x, y) = (ar.add(full), wr.add(full));
                lo = _mm256_fmadd_ps(_mm256_maskload_ps(x, m0), _mm256_maskload_ps(y, m0), lo);
                let (x, y) = (x.wrapping_add(8), y.wrapping_add(8));
                hi = _mm256_fmadd_ps(_mm256_maskload_ps(x, m1), _mm256_maskload_ps(y, m1), hi);
            }
            let dot = alpha * hsum8(_mm256_add_ps(lo, hi));
            let cp = c.add(i * n + j);
            *cp = if beta == 0.0 { dot } else { dot + beta * *cp };
        }
    }
}
