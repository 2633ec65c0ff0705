//! The one matrix product every layer uses: `C = α·op(A)·op(B) + β·C` on row-major `f32`
//! buffers, with transposes expressed as strides (no copies), plus [`PackedB`] for a right-hand
//! matrix used many times (the recurrent weights, once per timestep).
//!
//! Dispatch: on CPUs with AVX-512F the crate's own BLIS-style kernel (`gemm_avx512`) runs, split
//! over row blocks of C on up to [`threads()`] threads for large products, and narrow outputs
//! `A·Wᵀ` with n < 16 (Q heads, mixer weights) run as vectorised dot products; the weight
//! gradients of such narrow layers (`Aᵀ·B` with m < 16) run single-threaded in one streaming
//! pass on every CPU; other products with a
//! transposed A (weight gradients) and every product on other CPUs use `matrixmultiply::sgemm`
//! (its AVX-512 or AVX2/FMA kernels, its own threading from `MATMUL_NUM_THREADS`). Both compute
//! every output element as one k-ordered sum and split work only over output blocks, so results
//! are deterministic on a given machine; for our kernels they are also the same for every
//! [`threads()`] value (tests/determinism.rs). Measurements behind the choice: docs/perf/nn.md.

use std::cell::RefCell;
use std::sync::OnceLock;

use crate::params::{ParamId, ParamStore, ValuesStamp};

/// Whether an operand is used as stored or transposed.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Trans {
    /// Use the matrix as stored (row-major).
    No,
    /// Use the transpose of the stored row-major matrix.
    Yes,
}

static THREADS_OVERRIDE: std::sync::atomic::AtomicUsize = std::sync::atomic::AtomicUsize::new(0);

/// Threads used by large products and recurrent loops: the value given to [`set_threads`], else
/// `PGL_NN_THREADS` if set, else the available parallelism. Results do not depend on it.
pub fn threads() -> usize {
    static T: OnceLock<usize> = OnceLock::new();
    match THREADS_OVERRIDE.load(std::sync::atomic::Ordering::Relaxed) {
        0 => *T.get_or_init(|| {
            std::env::var(THREADS_ENV)
                .ok()
                .and_then(|v| v.parse::<usize>().ok())
                .unwrap_or_else(|| std::thread::available_parallelism().map_or(1, |n| n.get()))
                .max(1)
        }),
        n => n,
    }
}

/// Checks `PGL_NN_THREADS` as the process sees it: unset, or a whole number >= 1 (binaries call
/// this at start to fail early with a clear message; [`threads`] itself ignores a bad value).
pub fn check_threads_env() -> Result<(), String> {
    match std::env::var_os(THREADS_ENV) {
        None => Ok(()),
        Some(v) => match v.to_str().and_then(|s| s.trim().parse::<usize>().ok()) {
            Some(n) if n >= 1 => Ok(()),
            _ => Err(format!(
                "invalid {THREADS_ENV}={v:?}: must be a whole number of threads >= 1 (unset: the \
                 CPUs the process may use)"
            )),
        },
    }
}

/// The environment variable that sets [`threads`].
pub const THREADS_ENV: &str = "PGL_NN_THREADS";

/// Sets the thread count for the whole process (0 restores the default of [`threads`]).
/// The matrixmultiply fallback keeps its own setting (`MATMUL_NUM_THREADS`).
pub fn set_threads(n: usize) {
    THREADS_OVERRIDE.store(n, std::sync::atomic::Ordering::Relaxed);
}

/// True when the AVX-512 kernel is used: the element-wise level is AVX-512
/// ([`crate::simd::simd`], capped by `PGL_NN_SIMD`), unless `PGL_NN_GEMM=matrixmultiply`.
pub fn uses_avx512() -> bool {
    static A: OnceLock<bool> = OnceLock::new();
    *A.get_or_init(|| {
        let forced_off = std::env::var("PGL_NN_GEMM").is_ok_and(|v| v == "matrixmultiply");
        !forced_off && crate::simd::simd() == crate::simd::Simd::Avx512
    })
}

fn strides(rows: usize, cols: usize, t: Trans) -> (usize, usize) {
    // Element (i, j) of op(X) where op(X) is rows × cols.
    match t {
        Trans::No => (cols, 1),
        Trans::Yes => (1, rows),
    }
}

/// `C[m, n] = alpha · op(A)[m, k] · op(B)[k, n] + beta · C[m, n]`, all row-major.
///
/// `A` is stored `[m, k]` when `ta == No`, `[k, m]` when `ta == Yes`; likewise `B` is `[k, n]` or
/// `[n, k]`. With `beta == 0` the old contents of `C` are ignored (NaN-safe).
///
/// This is an internal building block: callers validate lengths first; the asserts here only
/// guard the `unsafe` code.
#[allow(clippy::too_many_arguments)]
pub fn sgemm(
    m: usize,
    k: usize,
    n: usize,
    alpha: f32,
    a: &[f32],
    ta: Trans,
    b: &[f32],
    tb: Trans,
    beta: f32,
    c: &mut [f32],
) {
    assert!(a.len() >= m * k, "sgemm: A too short");
    assert!(b.len() >= k * n, "sgemm: B too short");
    assert!(c.len() >= m * n, "sgemm: C too short");
    if m == 0 || n == 0 {
        return;
    }
    if k == 0 {
        scale(&mut c[..m * n], beta);
        return;
    }
    #[cfg(target_arch = "x86_64")]
    if n < 16 && ta == Trans::No && tb == Trans::Yes && uses_avx512() {
        // SAFETY: AVX-512F detected; lengths asserted above (A is m×k, W is n×k, C is m×n).
        unsafe {
            crate::gemm_avx512::narrow_abt(
                m,
                k,
                n,
                alpha,
                a.as_ptr(),
                b.as_ptr(),
                beta,
                c.as_mut_ptr(),
            )
        };
        return;
    }
    // Weight gradients of narrow layers (`dYᵀ·X` with fewer than 16 outputs: Q heads, mixer
    // weights) are a few MFLOP over a very deep k; matrixmultiply's pool splits them over both
    // cores anyway and, with another process on the second core, waited 30–210 ms for a 1–9 ms
    // product (docs/perf/nn.md). One thread, no pool.
    if m < 16 && ta == Trans::Yes && tb == Trans::No {
        narrow_atb(m, k, n, alpha, a, b, beta, c);
        return;
    }
    // Transposed A (the weight gradients `dYᵀ·X`, k = T·B deep) goes to matrixmultiply: its
    // packing of such A measured faster than ours (104–126 vs 78–94 GFLOP/s per core,
    // docs/perf/nn.md).
    #[cfg(target_arch = "x86_64")]
    if n >= 16 && ta == Trans::No && uses_avx512() {
        let (rsb, csb) = strides(k, n, tb);
        let bm = avx::Mat {
            ptr: b.as_ptr(),
            rs: rsb,
            cs: csb,
        };
        PACK_B.with(|buf| {
            let mut buf = buf.borrow_mut();
            let len = avx::packed_b_len(k, n);
            if buf.len() < len {
                buf.resize(len, 0.0);
            }
            // SAFETY: B covers k × n under these strides (asserted above); buf holds len floats.
            unsafe { avx::pack_all_b(bm, k, n, &mut buf[..len]) };
            avx::run(m, k, n, alpha, a, ta, &buf[..len], beta, c);
        });
        return;
    }
    mm_sgemm(m, k, n, alpha, a, ta, b, tb, beta, c);
}

/// `C[m, n] = α·Aᵀ·B + β·C` for `A` stored `[k, m]` with small `m` and `B` stored `[k, n]`:
/// the `m` output rows stay in an L1-sized accumulator while A and B stream through once. Every
/// element is one k-ordered sum (no FMA contraction), so the AVX-512 and plain builds of the
/// loop give the same bits.
#[allow(clippy::too_many_arguments)]
fn narrow_atb(
    m: usize,
    k: usize,
    n: usize,
    alpha: f32,
    a: &[f32],
    b: &[f32],
    beta: f32,
    c: &mut [f32],
) {
    NARROW_ACC.with(|acc| {
        let mut acc = acc.borrow_mut();
        acc.clear();
        acc.resize(m * n, 0.0);
        #[cfg(target_arch = "x86_64")]
        match crate::simd::simd() {
            // SAFETY: the feature was detected at run time; the body is safe Rust.
            crate::simd::Simd::Avx512 => unsafe { narrow_atb_avx512(m, k, n, a, b, &mut acc) },
            crate::simd::Simd::Avx2 => unsafe { narrow_atb_avx2(m, k, n, a, b, &mut acc) },
            crate::simd::Simd::Scalar => narrow_atb_body(m, k, n, a, b, &mut acc),
        }
        #[cfg(not(target_arch = "x86_64"))]
        narrow_atb_body(m, k, n, a, b, &mut acc);
        for (cv, &s) in c[..m * n].iter_mut().zip(acc.iter()) {
            *cv = if beta == 0.0 {
                alpha * s
            } else {
                alpha * s + beta * *cv
            };
        }
    });
}

/// [`narrow_atb_body`] compiled with AVX-512 enabled (the compiler vectorises the row update).
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx512f")]
fn narrow_atb_avx512(m: usize, k: usize, n: usize, a: &[f32], b: &[f32], acc: &mut [f32]) {
    narrow_atb_body(m, k, n, a, b, acc)
}

/// [`narrow_atb_body`] compiled with AVX2 enabled (no FMA contraction: the same bits).
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2,fma")]
fn narrow_atb_avx2(m: usize, k: usize, n: usize, a: &[f32], b: &[f32], acc: &mut [f32]) {
    narrow_atb_body(m, k, n, a, b, acc)
}

#[inline(always)]
fn narrow_atb_body(m: usize, k: usize, n: usize, a: &[f32], b: &[f32], acc: &mut [f32]) {
    for (arow, brow) in a[..k * m].chunks_exact(m).zip(b[..k * n].chunks_exact(n)) {
        for (&ai, crow) in arow.iter().zip(acc.chunks_exact_mut(n)) {
            for (cv, &bv) in crow.iter_mut().zip(brow) {
                *cv += ai * bv;
            }
        }
    }
}

fn scale(c: &mut [f32], beta: f32) {
    for v in c {
        *v = if beta == 0.0 { 0.0 } else { beta * *v };
    }
}

thread_local! {
    static PACK_B: RefCell<Vec<f32>> = const { RefCell::new(Vec::new()) };
    static PACK_A: RefCell<Vec<f32>> = const { RefCell::new(Vec::new()) };
    /// Accumulator of [`narrow_atb`] (`m·n` floats, m < 16).
    static NARROW_ACC: RefCell<Vec<f32>> = const { RefCell::new(Vec::new()) };
}

#[allow(clippy::too_many_arguments)]
fn mm_sgemm(
    m: usize,
    k: usize,
    n: usize,
    alpha: f32,
    a: &[f32],
    ta: Trans,
    b: &[f32],
    tb: Trans,
    beta: f32,
    c: &mut [f32],
) {
    let (rsa, csa) = strides(m, k, ta);
    let (rsb, csb) = strides(k, n, tb);
    // SAFETY: callers guarantee the slices cover the strided matrices; `c` is borrowed mutably,
    // so it does not alias `a` or `b`.
    unsafe {
        matrixmultiply::sgemm(
            m,
            k,
            n,
            alpha,
            a.as_ptr(),
            rsa as isize,
            csa as isize,
            b.as_ptr(),
            rsb as isize,
            csb as isize,
            beta,
            c.as_mut_ptr(),
            n as isize,
            1,
        );
    }
}

/// A right-hand operand `op(B) [k, n]` packed once for many products (for example `W_hhᵀ`
/// for every timestep of a sequence). Re-packing into the same value reuses its buffer.
#[derive(Clone, Debug, Default)]
pub struct PackedB {
    k: usize,
    n: usize,
    avx512: bool,
    /// AVX-512 panels, or (fallback) a row-major copy of op(B).
    data: Vec<f32>,
    /// The parameter these panels hold, when packed by [`PackedB::pack_param`].
    source: Option<PackSource>,
}

/// What [`PackedB::pack_param`] packed: the same key means the same panels.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
struct PackSource {
    stamp: ValuesStamp,
    id: ParamId,
    tb: Trans,
}

impl PackedB {
    /// Packs `op(B)` (`B` stored `[k, n]` for `No`, `[n, k]` for `Yes`).
    pub fn pack(&mut self, k: usize, n: usize, b: &[f32], tb: Trans) {
        self.source = None;
        self.pack_values(k, n, b, tb);
    }

    /// Packs `op(W)` of the parameter `id` of `ps` (`[k, n]`), unless these panels already
    /// hold exactly that: the same parameter of the same store, whose values have not been
    /// written since ([`ParamStore::stamp`]). The groups of one update, the target network's
    /// passes and the acting steps between two updates all read unchanged weights.
    pub fn pack_param(&mut self, ps: &ParamStore, id: ParamId, k: usize, n: usize, tb: Trans) {
        let source = PackSource {
            stamp: ps.stamp(),
            id,
            tb,
        };
        if self.source == Some(source) && (self.k, self.n) == (k, n) {
            return;
        }
        self.pack_values(k, n, ps.value(id), tb);
        self.source = Some(source);
    }

    /// Whether these panels are [`PackedB::pack_param`]'s of `id` in `ps` as it is now.
    pub(crate) fn holds(&self, ps: &ParamStore, id: ParamId, tb: Trans) -> bool {
        self.source
            == Some(PackSource {
                stamp: ps.stamp(),
                id,
                tb,
            })
    }

    fn pack_values(&mut self, k: usize, n: usize, b: &[f32], tb: Trans) {
        assert!(b.len() >= k * n, "PackedB::pack: B too short");
        self.k = k;
        self.n = n;
        self.avx512 = cfg!(target_arch = "x86_64") && n >= 16 && uses_avx512();
        #[cfg(target_arch = "x86_64")]
        if self.avx512 {
            let (rs, cs) = strides(k, n, tb);
            let len = avx::packed_b_len(k, n);
            self.data.resize(len, 0.0);
            // SAFETY: B covers k × n under these strides; data holds len floats.
            unsafe {
                avx::pack_all_b(
                    avx::Mat {
                        ptr: b.as_ptr(),
                        rs,
                        cs,
                    },
                    k,
                    n,
                    &mut self.data,
                )
            };
            return;
        }
        self.data.resize(k * n, 0.0);
        let (rs, cs) = strides(k, n, tb);
        for p in 0..k {
            for j in 0..n {
                self.data[p * n + j] = b[p * rs + j * cs];
            }
        }
    }

    /// Depth k of the packed operand.
    pub fn k(&self) -> usize {
        self.k
    }

    /// Columns n of the packed operand.
    pub fn n(&self) -> usize {
        self.n
    }
}

/// `C[m, n] = alpha · op(A)[m, k] · B + beta · C` with a pre-packed `B` (single-threaded: it is
/// meant for the many small per-timestep products).
pub fn sgemm_packed(
    m: usize,
    alpha: f32,
    a: &[f32],
    ta: Trans,
    b: &PackedB,
    beta: f32,
    c: &mut [f32],
) {
    let (k, n) = (b.k, b.n);
    assert!(a.len() >= m * k, "sgemm_packed: A too short");
    assert!(c.len() >= m * n, "sgemm_packed: C too short");
    if m == 0 || n == 0 {
        return;
    }
    if k == 0 {
        scale(&mut c[..m * n], beta);
        return;
    }
    #[cfg(target_arch = "x86_64")]
    if b.avx512 {
        avx::run_single(m, k, n, alpha, a, ta, &b.data, beta, c);
        return;
    }
    mm_sgemm(m, k, n, alpha, a, ta, &b.data, Trans::No, beta, c);
}

/// `C[m, n] = alpha · A[m, k] · Wᵀ + beta · C` for a row-major weight `W [n, k]` that is also
/// given packed as `w_t` (`op(B) = Wᵀ`): the kernel [`sgemm`] would use for this product,
/// whatever `m`. For `n < 16` that is [`sgemm`]'s narrow-output path on `W` itself; otherwise
/// [`sgemm_packed`]. Recurrent layers project one step's rows at a time with it and get the
/// bits of one product over all steps.
pub fn sgemm_abt_packed(
    m: usize,
    alpha: f32,
    a: &[f32],
    w: &[f32],
    w_t: &PackedB,
    beta: f32,
    c: &mut [f32],
) {
    let (k, n) = (w_t.k, w_t.n);
    if n < 16 {
        sgemm(m, k, n, alpha, a, Trans::No, w, Trans::Yes, beta, c);
    } else {
        sgemm_packed(m, alpha, a, Trans::No, w_t, beta, c);
    }
}

#[cfg(target_arch = "x86_64")]
mod avx {
    //! Safe-ish drivers around the AVX-512 kernels: blocking over depth and rows, thread split.
    pub use crate::gemm_avx512::Mat;
    use crate::gemm_avx512::{macro_kernel, pack_a, pack_b, KC, MC, MR, NR};

    use super::{threads, Trans, PACK_A};

    /// Floats needed to pack a whole `k × n` B (all depth blocks).
    pub fn packed_b_len(k: usize, n: usize) -> usize {
        k * n.div_ceil(NR) * NR
    }

    /// Packs every depth block of B; block `pc` starts at `pc·KC·npanels·NR`.
    ///
    /// # Safety
    /// `b` addresses a valid `k × n` matrix; `dst` holds [`packed_b_len`] floats.
    pub unsafe fn pack_all_b(b: Mat, k: usize, n: usize, dst: &mut [f32]) {
        let w = n.div_ceil(NR) * NR;
        let mut p0 = 0;
        while p0 < k {
            let kc = KC.min(k - p0);
            pack_b(b, p0, kc, n, &mut dst[p0 * w..(p0 + kc) * w]);
            p0 += kc;
        }
    }

    /// Output pointer shared by the row-block threads, which write disjoint rows.
    #[derive(Clone, Copy)]
    struct COut(*mut f32);
    // SAFETY: threads write disjoint row ranges of C (see `run`).
    unsafe impl Send for COut {}
    unsafe impl Sync for COut {}
    #[derive(Clone, Copy)]
    struct AIn(Mat);
    // SAFETY: A is only read.
    unsafe impl Send for AIn {}
    unsafe impl Sync for AIn {}

    #[allow(clippy::too_many_arguments)]
    unsafe fn rows(
        r0: usize,
        r1: usize,
        k: usize,
        n: usize,
        alpha: f32,
        a: Mat,
        pb: &[f32],
        beta: f32,
        c: *mut f32,
        abuf: &mut Vec<f32>,
    ) {
        let w = n.div_ceil(NR) * NR;
        let mut p0 = 0;
        while p0 < k {
            let kc = KC.min(k - p0);
            let beta_eff = if p0 == 0 { beta } else { 1.0 };
            let bblock = &pb[p0 * w..(p0 + kc) * w];
            let mut i0 = r0;
            while i0 < r1 {
                let mc = MC.min(r1 - i0);
                if a.cs == 1 {
                    // Row-major A: read full row blocks in place, pack only a partial tail.
                    let full = mc / MR * MR;
                    if full < mc {
                        grow(abuf, MR * kc);
                        pack_a(a, i0 + full, mc - full, p0, kc, abuf);
                    }
                    let direct = Some((a.ptr.add(i0 * a.rs + p0), a.rs));
                    macro_kernel(i0, mc, n, kc, abuf, direct, bblock, c, alpha, beta_eff);
                } else {
                    // Transposed A is packed: read in place, its depth stride of a whole row cost
                    // a TLB miss per depth step (measured slower on the weight gradients).
                    grow(abuf, mc.div_ceil(MR) * MR * kc);
                    pack_a(a, i0, mc, p0, kc, abuf);
                    macro_kernel(i0, mc, n, kc, abuf, None, bblock, c, alpha, beta_eff);
                }
                i0 += mc;
            }
            p0 += kc;
        }
    }

    fn grow(v: &mut Vec<f32>, n: usize) {
        if v.len() < n {
            v.resize(n, 0.0);
        }
    }

    fn a_mat(m: usize, k: usize, a: &[f32], ta: Trans) -> Mat {
        let (rs, cs) = super::strides(m, k, ta);
        Mat {
            ptr: a.as_ptr(),
            rs,
            cs,
        }
    }

    /// Single-threaded product with packed B.
    #[allow(clippy::too_many_arguments)]
    pub fn run_single(
        m: usize,
        k: usize,
        n: usize,
        alpha: f32,
        a: &[f32],
        ta: Trans,
        pb: &[f32],
        beta: f32,
        c: &mut [f32],
    ) {
        let am = a_mat(m, k, a, ta);
        PACK_A.with(|buf| {
            let mut buf = buf.borrow_mut();
            // SAFETY: AVX-512F was detected before packing; A covers m × k; C covers m × n.
            unsafe { rows(0, m, k, n, alpha, am, pb, beta, c.as_mut_ptr(), &mut buf) };
        });
    }

    /// Product with packed B, split over row blocks of C when large enough to pay for a thread.
    #[allow(clippy::too_many_arguments)]
    pub fn run(
        m: usize,
        k: usize,
        n: usize,
        alpha: f32,
        a: &[f32],
        ta: Trans,
        pb: &[f32],
        beta: f32,
        c: &mut [f32],
    ) {
        let t = threads();
        // ~8 MFLOP per extra thread at least: a spawn costs tens of microseconds.
        let worth = (m * n * k) as f64 >= 4.0e6 * t as f64;
        if t == 1 || !worth || m < 2 * MR {
            return run_single(m, k, n, alpha, a, ta, pb, beta, c);
        }
        let am = AIn(a_mat(m, k, a, ta));
        let cp = COut(c.as_mut_ptr());
        // Contiguous row ranges, multiples of MR.
        let per = m.div_ceil(t).div_ceil(MR) * MR;
        std::thread::scope(|s| {
            for ti in 1..t {
                let (r0, r1) = ((ti * per).min(m), ((ti + 1) * per).min(m));
                if r0 >= r1 {
                    continue;
                }
                s.spawn(move || {
                    let (am, cp) = (am, cp);
                    let mut buf = Vec::new();
                    // SAFETY: AVX-512F detected; rows r0..r1 are written by this thread only.
                    unsafe { rows(r0, r1, k, n, alpha, am.0, pb, beta, cp.0, &mut buf) };
                });
            }
            PACK_A.with(|buf| {
                let mut buf = buf.borrow_mut();
                let (am, cp) = (am, cp);
                // SAFETY: as above, rows 0..per belong to the calling thread.
                unsafe { rows(0, per.min(m), k, n, alpha, am.0, pb, beta, cp.0, &mut buf) };
            });
        });
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn naive(m: usize, k: usize, n: usize, a: &[f32], ta: Trans, b: &[f32], tb: Trans) -> Vec<f32> {
        let mut c = vec![0.0; m * n];
        for i in 0..m {
            for j in 0..n {
                let mut s = 0.0;
                for p in 0..k {
                    let av = if ta == Trans::No {
                        a[i * k + p]
                    } else {
                        a[p * m + i]
                    };
                    let bv = if tb == Trans::No {
                        b[p * n + j]
                    } else {
                        b[j * k + p]
                    };
                    s += av * bv;
                }
                c[i * n + j] = s;
            }
        }
        c
    }

    /// Shapes around every blocking edge: m across MR/MC multiples, n across the 16/32 column
    /// masks and the narrow-output fallback, k across the depth block.
    #[test]
    fn every_path_matches_naive_product() {
        let shapes = [
            (5, 7, 3),
            (1, 1, 16),
            (13, 9, 17),
            (12, 256, 32),
            (25, 257, 33),
            (121, 300, 48),
            (130, 64, 512),
            (64, 520, 40),
            // A narrow weight gradient over a deep k (the single-threaded Aᵀ·B path).
            (7, 3001, 40),
        ];
        for &(m, k, n) in &shapes {
            let a: Vec<f32> = (0..m * k).map(|i| (i as f32 * 0.37).sin()).collect();
            let b: Vec<f32> = (0..k * n).map(|i| (i as f32 * 0.11).cos()).collect();
            for ta in [Trans::No, Trans::Yes] {
                for tb in [Trans::No, Trans::Yes] {
                    let want = naive(m, k, n, &a, ta, &b, tb);
                    let tol = 1e-5 * (k as f32).sqrt() * 4.0;
                    for beta in [0.0f32, 0.5] {
                        let init: Vec<f32> = (0..m * n).map(|i| (i % 5) as f32).collect();
                        let mut c = init.clone();
                        sgemm(m, k, n, 1.5, &a, ta, &b, tb, beta, &mut c);
                        let mut cp = if beta == 0.0 {
                            vec![f32::NAN; m * n]
                        } else {
                            init.clone()
                        };
                        let mut pb = PackedB::default();
                        pb.pack(k, n, &b, tb);
                        sgemm_packed(m, 1.5, &a, ta, &pb, beta, &mut cp);
                        for i in 0..m * n {
                            let w = 1.5 * want[i] + beta * init[i];
                            assert!(
                                (c[i] - w).abs() < tol,
                                "{m}x{k}x{n} {ta:?} {tb:?}: {} vs {w}",
                                c[i]
                            );
                            assert!((cp[i] - w).abs() < tol, "packed {m}x{k}x{n} {ta:?} {tb:?}");
                        }
                    }
                }
            }
        }
    }

    /// Each output row is the same k-ordered sum whether it is computed in a full 12-row tile
    /// or in a 4- or 8-row tail tile: the first rows of a product over 1..=25 rows have the
    /// bits of those rows in a product over 36 rows (row-major A read in place, its packed
    /// tail, a prepacked B; k below and across the depth block).
    #[test]
    fn rows_have_the_same_bits_whatever_the_row_count() {
        for &(k, n) in &[(9, 17), (128, 512), (300, 48)] {
            let big = 36;
            let a: Vec<f32> = (0..big * k).map(|i| (i as f32 * 0.37).sin()).collect();
            let b: Vec<f32> = (0..k * n).map(|i| (i as f32 * 0.11).cos()).collect();
            let mut pb = PackedB::default();
            pb.pack(k, n, &b, Trans::Yes);
            let mut full = vec![0.0; big * n];
            sgemm(
                big,
                k,
                n,
                1.0,
                &a,
                Trans::No,
                &b,
                Trans::Yes,
                0.0,
                &mut full,
            );
            let mut full_packed = vec![0.0; big * n];
            sgemm_packed(big, 1.0, &a, Trans::No, &pb, 0.0, &mut full_packed);
            assert_eq!(full, full_packed);
            for m in 1..=25 {
                let mut c = vec![0.0; m * n];
                sgemm(
                    m,
                    k,
                    n,
                    1.0,
                    &a[..m * k],
                    Trans::No,
                    &b,
                    Trans::Yes,
                    0.0,
                    &mut c,
                );
                assert_eq!(c, full[..m * n], "{m} rows, k = {k}, n = {n}");
                let mut cp = vec![0.0; m * n];
                sgemm_packed(m, 1.0, &a[..m * k], Trans::No, &pb, 0.0, &mut cp);
                assert_eq!(cp, full[..m * n], "packed, {m} rows, k = {k}, n = {n}");
            }
        }
    }

    /// A parameter packed with [`PackedB::pack_param`] is packed again after any write to its
    /// store, and a clone of the store never shares the packs of the original.
    #[test]
    fn packed_parameters_follow_every_write() {
        let mut rng = <rand_chacha::ChaCha8Rng as rand::SeedableRng>::seed_from_u64(3);
        let mut ps = ParamStore::new();
        let (k, n) = (40, 64);
        let w = ps
            .add("w", &[n, k], crate::Init::Uniform(1.0), &mut rng)
            .unwrap();
        let x: Vec<f32> = (0..5 * k).map(|i| (i as f32 * 0.3).sin()).collect();
        let product = |ps: &ParamStore, pb: &mut PackedB| {
            pb.pack_param(ps, w, k, n, Trans::Yes);
            let mut c = vec![0.0; 5 * n];
            sgemm_packed(5, 1.0, &x, Trans::No, pb, 0.0, &mut c);
            c
        };
        let fresh = |ps: &ParamStore| {
            let mut c = vec![0.0; 5 * n];
            sgemm(
                5,
                k,
                n,
                1.0,
                &x,
                Trans::No,
                ps.value(w),
                Trans::Yes,
                0.0,
                &mut c,
            );
            c
        };
        let mut pb = PackedB::default();
        assert_eq!(product(&ps, &mut pb), fresh(&ps));
        let before = ps.stamp();
        ps.grad_mut(w).fill(1.0);
        ps.zero_grad();
        assert_eq!(ps.stamp(), before, "gradients do not move the stamp");
        assert!(pb.holds(&ps, w, Trans::Yes));
        let writes: [&dyn Fn(&mut ParamStore); 5] = [
            &|p| p.value_mut(w)[0] += 1.0,
            &|p| p.values_mut()[3] -= 2.0,
            &|p| p.values_and_grads_mut().0[7] *= 0.5,
            &|p| {
                let mut other = p.clone();
                other.values_mut().iter_mut().for_each(|v| *v *= 0.9);
                p.soft_update_from(&other, 0.5).unwrap();
            },
            &|p| {
                let mut other = p.clone();
                other.values_mut().iter_mut().for_each(|v| *v += 0.25);
                p.copy_values_from(&other).unwrap();
            },
        ];
        for write in writes {
            let before = ps.stamp();
            write(&mut ps);
            assert_ne!(ps.stamp(), before);
            assert!(!pb.holds(&ps, w, Trans::Yes));
            assert_eq!(product(&ps, &mut pb), fresh(&ps));
        }
        let mut copy = ps.clone();
        assert_ne!(copy.stamp(), ps.stamp());
        assert!(!pb.holds(&copy, w, Trans::Yes));
        copy.value_mut(w).fill(0.5);
        assert_eq!(product(&copy, &mut pb), fresh(&copy));
        assert_eq!(product(&ps, &mut pb), fresh(&ps));
        // A plain pack forgets the parameter it held.
        pb.pack(k, n, copy.value(w), Trans::Yes);
        assert!(!pb.holds(&copy, w, Trans::Yes));
    }

    #[test]
    fn all_transpose_combinations_match_naive_product() {
        let (m, k, n) = (5, 7, 3);
        let a: Vec<f32> = (0..m * k).map(|i| (i as f32 * 0.37).sin()).collect();
        let b: Vec<f32> = (0..k * n).map(|i| (i as f32 * 0.11).cos()).collect();
        for ta in [Trans::No, Trans::Yes] {
            for tb in [Trans::No, Trans::Yes] {
                let want = naive(m, k, n, &a, ta, &b, tb);
                let mut c = vec![1.0; m * n];
                sgemm(m, k, n, 1.0, &a, ta, &b, tb, 0.5, &mut c);
                for (x, w) in c.iter().zip(&want) {
                    assert!((x - (w + 0.5)).abs() < 1e-5, "{ta:?} {tb:?}: {x} vs {w}");
                }
            }
        }
    }
}
