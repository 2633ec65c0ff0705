//! The one matrix product every layer uses: `C = α·op(A)·op(B) + β·C` on row-major `f32`
//! buffers, with transposes expressed as strides (no copies), plus [`PackedB`] for a right-hand
//! matrix used many times (the recurrent weights, once per timestep).
//!
//! Dispatch: every product with n ≥ 16 runs on the crate's own BLIS-style kernels, the 12×32
//! AVX-512 one (`gemm_avx512`) on CPUs with AVX-512F, the 6×16 AVX2 + FMA one (`gemm_avx2`) on
//! CPUs with only AVX2 (or with `PGL_NN_SIMD=avx2`), through one driver (`gemm/avx.rs`) that
//! splits large products over row blocks of C on up to [`threads()`] threads; the weight
//! gradients `Aᵀ·B` among them (k = T·B deep) pack A and each depth block of B on the thread
//! that uses it. Narrow outputs `A·Wᵀ` with n < 16 (Q heads, mixer weights) run as vectorised
//! dot products (sixteen partial sums, on AVX2 in two registers), and the weight gradients of
//! such narrow layers (`Aᵀ·B` with m < 16) single-threaded in one streaming pass on every CPU.
//! The remaining products (other narrow shapes, and everything on CPUs without AVX2, or with
//! `PGL_NN_GEMM=matrixmultiply`) use `matrixmultiply::sgemm` (without its own thread pool),
//! split over row blocks of C on our threads the same way.
//! All of them compute every output element in one fixed order and split work only over
//! output blocks, so results are deterministic on a given machine and the same for every
//! [`threads()`] value (tests/determinism.rs). The AVX2 path computes every value in the
//! AVX-512 path's order, so the two give the same bits (tested down to whole training runs);
//! both kernels have matrixmultiply's bits for α = 1 and β ∈ {0, 1} (tested).
//! Measurements behind the choices: docs/perf/nn.md.

use std::cell::{Cell, RefCell};
use std::sync::OnceLock;

/// Whether an operand is used as stored or transposed.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Trans {
    /// Use the matrix as stored (row-major).
    No,
    /// Use the transpose of the stored row-major matrix.
    Yes,
}

static THREADS_OVERRIDE: std::sync::atomic::AtomicUsize = std::sync::atomic::AtomicUsize::new(0);

/// Threads used by large products and recurrent loops: inside [`with_threads`] its count, else
/// the value given to [`set_threads`], else
/// `PGL_NN_THREADS` if set, else the available parallelism. Results do not depend on it.
pub fn threads() -> usize {
    static T: OnceLock<usize> = OnceLock::new();
    let local = LOCAL_THREADS.with(Cell::get);
    if local != 0 {
        return local;
    }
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

thread_local! {
    /// The count [`with_threads`] set on this thread (0: none).
    static LOCAL_THREADS: Cell<usize> = const { Cell::new(0) };
}

/// Runs `f` with [`threads`] returning `n` on the calling thread (at least 1), for two passes
/// that run side by side on threads of their own (the online and target networks of a TD
/// update). Results do not depend on it.
pub fn with_threads<R>(n: usize, f: impl FnOnce() -> R) -> R {
    struct Restore(usize);
    impl Drop for Restore {
        fn drop(&mut self) {
            LOCAL_THREADS.with(|c| c.set(self.0));
        }
    }
    let _restore = Restore(LOCAL_THREADS.with(|c| c.replace(n.max(1))));
    f()
}

/// The environment variable that sets [`threads`].
pub const THREADS_ENV: &str = "PGL_NN_THREADS";

/// Sets the thread count for the whole process (0 restores the default of [`threads`]).
/// The matrixmultiply fallback follows it too (its own pool is not built).
pub fn set_threads(n: usize) {
    THREADS_OVERRIDE.store(n, std::sync::atomic::Ordering::Relaxed);
}

/// The kernel the products with n ≥ 16 run on.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
enum Family {
    /// `gemm_avx512`, 12×32.
    Avx512,
    /// `gemm_avx2`, 6×16.
    Avx2,
    /// matrixmultiply (other CPUs, or `PGL_NN_GEMM=matrixmultiply`).
    #[default]
    Matrixmultiply,
}

/// The element-wise level ([`crate::simd::simd`], capped by `PGL_NN_SIMD`) picks the GEMM
/// kernel, unless `PGL_NN_GEMM=matrixmultiply`.
fn family() -> Family {
    static F: OnceLock<Family> = OnceLock::new();
    *F.get_or_init(|| {
        let forced_off = std::env::var("PGL_NN_GEMM").is_ok_and(|v| v == "matrixmultiply");
        match crate::simd::simd() {
            _ if forced_off || cfg!(not(target_arch = "x86_64")) => Family::Matrixmultiply,
            crate::simd::Simd::Avx512 => Family::Avx512,
            crate::simd::Simd::Avx2 => Family::Avx2,
            crate::simd::Simd::Scalar => Family::Matrixmultiply,
        }
    })
}

/// True when the AVX-512 kernel is used: the element-wise level is AVX-512
/// ([`crate::simd::simd`], capped by `PGL_NN_SIMD`), unless `PGL_NN_GEMM=matrixmultiply`.
pub fn uses_avx512() -> bool {
    family() == Family::Avx512
}

/// True when the AVX2 + FMA kernel is used: the element-wise level is AVX2 (a CPU without
/// AVX-512, or `PGL_NN_SIMD=avx2`), unless `PGL_NN_GEMM=matrixmultiply`.
pub fn uses_avx2() -> bool {
    family() == Family::Avx2
}

/// The name of the GEMM kernel products with n ≥ 16 run on (`avx512`, `avx2` or
/// `matrixmultiply`), as run directories record it.
pub fn kernel_name() -> &'static str {
    match family() {
        Family::Avx512 => "avx512",
        Family::Avx2 => "avx2",
        Family::Matrixmultiply => "matrixmultiply",
    }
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
    if n < 16 && ta == Trans::No && tb == Trans::Yes && family() != Family::Matrixmultiply {
        let (ap, wp, cp) = (a.as_ptr(), b.as_ptr(), c.as_mut_ptr());
        // SAFETY: the family's instructions were detected; lengths asserted above (A is m×k,
        // W is n×k, C is m×n).
        unsafe {
            if uses_avx512() {
                crate::gemm_avx512::narrow_abt(m, k, n, alpha, ap, wp, beta, cp)
            } else {
                crate::gemm_avx2::narrow_abt(m, k, n, alpha, ap, wp, beta, cp)
            }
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
    #[cfg(target_arch = "x86_64")]
    if n >= 16 {
        match family() {
            Family::Avx512 => return tiled::<avx::Avx512>(m, k, n, alpha, a, ta, b, tb, beta, c),
            Family::Avx2 => return tiled::<avx::Avx2>(m, k, n, alpha, a, ta, b, tb, beta, c),
            Family::Matrixmultiply => {}
        }
    }
    mm_sgemm(m, k, n, alpha, a, ta, b, tb, beta, c);
}

/// [`sgemm`] on our kernel family `K` (its instructions detected by [`family`]).
#[cfg(target_arch = "x86_64")]
#[allow(clippy::too_many_arguments)]
fn tiled<K: avx::Kernel>(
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
    let (rsb, csb) = strides(k, n, tb);
    let bm = avx::Mat {
        ptr: b.as_ptr(),
        rs: rsb,
        cs: csb,
    };
    if ta == Trans::Yes {
        // The weight gradients `dYᵀ·X` (k = T·B deep): each thread packs the depth block
        // of X it is about to use (L2-resident) rather than all of X up front. Same blocks
        // and FMA chains as matrixmultiply's kernels, so the same bits (tested).
        avx::run::<K>(m, k, n, alpha, a, ta, avx::Right::PerBlock(bm), beta, c);
        return;
    }
    PACK_B.with(|buf| {
        let mut buf = buf.borrow_mut();
        let panels = avx::aligned(&mut buf, avx::packed_b_len::<K>(k, n));
        // SAFETY: B covers k × n under these strides (asserted by `sgemm`); `panels` holds the
        // packed length; K's instructions were detected.
        unsafe { avx::pack_all_b::<K>(bm, k, n, panels) };
        avx::run::<K>(m, k, n, alpha, a, ta, avx::Right::Packed(panels), beta, c);
    });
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
    /// The packing buffers of our kernels' row blocks on the calling thread.
    #[cfg(target_arch = "x86_64")]
    static PACK_BUFS: RefCell<avx::Bufs> = RefCell::new(avx::Bufs::default());
    /// Accumulator of [`narrow_atb`] (`m·n` floats, m < 16).
    static NARROW_ACC: RefCell<Vec<f32>> = const { RefCell::new(Vec::new()) };
}

/// matrixmultiply's product (the GEMM of CPUs without AVX-512), split over row blocks of C on
/// up to [`threads()`] threads like the AVX-512 path. matrixmultiply runs without its own pool
/// (its `threading` feature is off): on two threads that pool spun more than it gained (the
/// reference update took 1.6× the AVX-512 path's time on the forced AVX2 path against 1.16× on
/// one thread, docs/perf/nn.md). Each element is the same k-ordered sum whatever the rows
/// around it, so the split changes no bit (tested).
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
    let blk = MmRows {
        k,
        n,
        alpha,
        a: a.as_ptr(),
        rsa,
        csa,
        b: b.as_ptr(),
        rsb,
        csb,
        beta,
        c: c.as_mut_ptr(),
    };
    let t = threads();
    // ~8 MFLOP per extra thread at least, as on the AVX-512 path.
    let worth = (m * n * k) as f64 >= 4.0e6 * t as f64;
    if t == 1 || !worth || m < 16 {
        // SAFETY: callers guarantee the slices cover the strided matrices; `c` is borrowed
        // mutably, so it does not alias `a` or `b`.
        unsafe { blk.run(0, m) };
        return;
    }
    let per = m.div_ceil(t).div_ceil(8) * 8;
    std::thread::scope(|s| {
        for ti in 1..t {
            let (r0, r1) = ((ti * per).min(m), ((ti + 1) * per).min(m));
            if r0 < r1 {
                // SAFETY: as above; each thread writes only its rows r0..r1 of C.
                s.spawn(move || unsafe { blk.run(r0, r1) });
            }
        }
        // SAFETY: as above, rows 0..per belong to the calling thread.
        unsafe { blk.run(0, per.min(m)) };
    });
}

/// One matrixmultiply product, described by raw strided operands so that row blocks of it can
/// run on several threads.
#[derive(Clone, Copy)]
struct MmRows {
    k: usize,
    n: usize,
    alpha: f32,
    a: *const f32,
    rsa: usize,
    csa: usize,
    b: *const f32,
    rsb: usize,
    csb: usize,
    beta: f32,
    c: *mut f32,
}

// SAFETY: A and B are only read; the threads of `mm_sgemm` write disjoint rows of C.
unsafe impl Send for MmRows {}
unsafe impl Sync for MmRows {}

impl MmRows {
    /// Rows `r0..r1` of C.
    ///
    /// # Safety
    /// The operands cover the whole product; no other thread touches these rows of C.
    unsafe fn run(&self, r0: usize, r1: usize) {
        matrixmultiply::sgemm(
            r1 - r0,
            self.k,
            self.n,
            self.alpha,
            self.a.add(r0 * self.rsa),
            self.rsa as isize,
            self.csa as isize,
            self.b,
            self.rsb as isize,
            self.csb as isize,
            self.beta,
            self.c.add(r0 * self.n),
            self.n as isize,
            1,
        );
    }
}

#[cfg(target_arch = "x86_64")]
mod avx;
mod packed;
pub use packed::{sgemm_abt_packed, sgemm_packed, PackedB};

#[cfg(test)]
mod tests;
