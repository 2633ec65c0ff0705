//! Safe-ish drivers around the AVX-512 and AVX2 kernels: blocking over depth and rows, thread
//! split. One driver serves both; [`Kernel`] names a kernel family's tile sizes and functions.
pub use crate::gemm_avx512::{Mat, KC};

use super::{threads, Trans, PACK_BUFS};

/// A kernel family: its tile sizes, packing and macro-kernel (see `gemm_avx512.rs`,
/// `gemm_avx2.rs`). Both sum over the same [`KC`]-deep blocks, so they give the same bits.
pub trait Kernel: Copy + Send + Sync + 'static {
    /// Rows of the microkernel.
    const MR: usize;
    /// Columns of the microkernel (the width of a packed B panel).
    const NR: usize;
    /// Rows of A packed at once (a multiple of `MR`).
    const MC: usize;
    /// # Safety
    /// As `gemm_avx512::pack_a`, on a CPU with this family's instructions.
    unsafe fn pack_a(a: Mat, i0: usize, mc: usize, p0: usize, kc: usize, dst: &mut [f32]);
    /// # Safety
    /// As `gemm_avx512::pack_b`, on a CPU with this family's instructions.
    unsafe fn pack_b(b: Mat, p0: usize, kc: usize, n: usize, dst: &mut [f32]);
    /// # Safety
    /// As `gemm_avx512::macro_kernel`, on a CPU with this family's instructions.
    #[allow(clippy::too_many_arguments)]
    unsafe fn macro_kernel(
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
    );
}

/// The 12×32 AVX-512 kernel (`gemm_avx512.rs`).
#[derive(Clone, Copy, Debug)]
pub struct Avx512;

/// The 6×16 AVX2 + FMA kernel (`gemm_avx2.rs`).
#[derive(Clone, Copy, Debug)]
pub struct Avx2;

impl Kernel for Avx512 {
    const MR: usize = crate::gemm_avx512::MR;
    const NR: usize = crate::gemm_avx512::NR;
    const MC: usize = crate::gemm_avx512::MC;
    unsafe fn pack_a(a: Mat, i0: usize, mc: usize, p0: usize, kc: usize, dst: &mut [f32]) {
        crate::gemm_avx512::pack_a(a, i0, mc, p0, kc, dst)
    }
    unsafe fn pack_b(b: Mat, p0: usize, kc: usize, n: usize, dst: &mut [f32]) {
        crate::gemm_avx512::pack_b(b, p0, kc, n, dst)
    }
    unsafe fn macro_kernel(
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
        crate::gemm_avx512::macro_kernel(
            i0, mc, n, kc, packed_a, direct_a, packed_b, c, alpha, beta,
        )
    }
}

impl Kernel for Avx2 {
    const MR: usize = crate::gemm_avx2::MR;
    const NR: usize = crate::gemm_avx2::NR;
    const MC: usize = crate::gemm_avx2::MC;
    unsafe fn pack_a(a: Mat, i0: usize, mc: usize, p0: usize, kc: usize, dst: &mut [f32]) {
        crate::gemm_avx2::pack_a(a, i0, mc, p0, kc, dst)
    }
    unsafe fn pack_b(b: Mat, p0: usize, kc: usize, n: usize, dst: &mut [f32]) {
        crate::gemm_avx2::pack_b(b, p0, kc, n, dst)
    }
    unsafe fn macro_kernel(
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
        crate::gemm_avx2::macro_kernel(i0, mc, n, kc, packed_a, direct_a, packed_b, c, alpha, beta)
    }
}

/// Floats needed to pack a whole `k × n` B (all depth blocks) for kernel family `K`.
pub fn packed_b_len<K: Kernel>(k: usize, n: usize) -> usize {
    k * n.div_ceil(K::NR) * K::NR
}

/// Packs every depth block of B; block `pc` starts at `pc·KC·npanels·NR`.
///
/// # Safety
/// `b` addresses a valid `k × n` matrix; `dst` holds [`packed_b_len`] floats; the CPU has
/// `K`'s instructions.
pub unsafe fn pack_all_b<K: Kernel>(b: Mat, k: usize, n: usize, dst: &mut [f32]) {
    let w = n.div_ceil(K::NR) * K::NR;
    let mut p0 = 0;
    while p0 < k {
        let kc = KC.min(k - p0);
        K::pack_b(b, p0, kc, n, &mut dst[p0 * w..(p0 + kc) * w]);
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
unsafe fn rows<K: Kernel>(
    r0: usize,
    r1: usize,
    k: usize,
    n: usize,
    alpha: f32,
    a: Mat,
    b: Right,
    beta: f32,
    c: *mut f32,
    bufs: &mut Bufs,
) {
    let (mr, mcb) = (K::MR, K::MC);
    let w = n.div_ceil(K::NR) * K::NR;
    let Bufs { a: abuf, b: bbuf } = bufs;
    let mut p0 = 0;
    while p0 < k {
        let kc = KC.min(k - p0);
        let beta_eff = if p0 == 0 { beta } else { 1.0 };
        let bblock: &[f32] = match b {
            Right::Packed(pb) => &pb[p0 * w..(p0 + kc) * w],
            Right::PerBlock(bm) => {
                let panels = aligned(bbuf, kc * w);
                K::pack_b(bm, p0, kc, n, panels);
                panels
            }
        };
        if a.cs != 1 {
            // Transposed A (the weight gradients `dYᵀ·X`): packed in blocks of up to 4·MC
            // rows (480 KiB at KC, in L2), so each depth's stretch of a stored row is read
            // once and contiguously; the kernel reading it in place measured 0.70–0.95× as
            // fast (a depth stride of a whole row).
            let mut b0 = r0;
            while b0 < r1 {
                let b1 = r1.min(b0 + 4 * mcb);
                grow(abuf, (b1 - b0).div_ceil(mr) * mr * kc);
                K::pack_a(a, b0, b1 - b0, p0, kc, abuf);
                let mut i0 = b0;
                while i0 < b1 {
                    let mc = mcb.min(b1 - i0);
                    let at = &abuf[(i0 - b0) * kc..];
                    K::macro_kernel(i0, mc, n, kc, at, None, bblock, c, alpha, beta_eff);
                    i0 += mc;
                }
                b0 = b1;
            }
        } else {
            // Row-major A: read full row blocks in place, pack only a partial tail.
            let mut i0 = r0;
            while i0 < r1 {
                let mc = mcb.min(r1 - i0);
                let full = mc / mr * mr;
                if full < mc {
                    grow(abuf, mr * kc);
                    K::pack_a(a, i0 + full, mc - full, p0, kc, abuf);
                }
                let direct = Some((a.ptr.add(i0 * a.rs + p0), a.rs));
                K::macro_kernel(i0, mc, n, kc, abuf, direct, bblock, c, alpha, beta_eff);
                i0 += mc;
            }
        }
        p0 += kc;
    }
}

fn grow(v: &mut Vec<f32>, n: usize) {
    if v.len() < n {
        v.resize(n, 0.0);
    }
}

/// `len` floats of `v` (grown as needed) starting on a 64-byte boundary: the kernels load B
/// panels a whole 32- or 64-byte vector at a time, and on a boundary none of those loads
/// straddles two cache lines (the allocator only guarantees 16 bytes).
pub fn aligned(v: &mut Vec<f32>, len: usize) -> &mut [f32] {
    const LANES: usize = 64 / std::mem::size_of::<f32>();
    grow(v, len + LANES - 1);
    let off = v.as_ptr().align_offset(64).min(LANES - 1);
    &mut v[off..off + len]
}

fn a_mat(m: usize, k: usize, a: &[f32], ta: Trans) -> Mat {
    let (rs, cs) = super::strides(m, k, ta);
    Mat {
        ptr: a.as_ptr(),
        rs,
        cs,
    }
}

/// The right-hand operand of [`run`]: packed once for every thread (a weight, packed before
/// the call), or packed one depth block at a time by each thread that uses it (a deep
/// activation matrix: the block it packs stays in its L2).
#[derive(Clone, Copy)]
pub enum Right<'a> {
    Packed(&'a [f32]),
    PerBlock(Mat),
}
// SAFETY: both variants are only read.
unsafe impl Send for Right<'_> {}
unsafe impl Sync for Right<'_> {}

/// One thread's packing buffers.
#[derive(Default)]
pub struct Bufs {
    a: Vec<f32>,
    b: Vec<f32>,
}

/// Buffers of the threads [`run`] spawns, kept between calls (at most `threads() - 1`).
static SPARE: std::sync::Mutex<Vec<Bufs>> = std::sync::Mutex::new(Vec::new());

/// Single-threaded product on kernel family `K`, whose instructions the CPU must have (the
/// callers check it once, `gemm::uses_avx512`, `gemm::uses_avx2`).
#[allow(clippy::too_many_arguments)]
pub fn run_single<K: Kernel>(
    m: usize,
    k: usize,
    n: usize,
    alpha: f32,
    a: &[f32],
    ta: Trans,
    b: Right,
    beta: f32,
    c: &mut [f32],
) {
    let am = a_mat(m, k, a, ta);
    PACK_BUFS.with(|bufs| {
        let mut bufs = bufs.borrow_mut();
        // SAFETY: K's instructions were detected; A covers m × k; C covers m × n.
        unsafe { rows::<K>(0, m, k, n, alpha, am, b, beta, c.as_mut_ptr(), &mut bufs) };
    });
}

/// Product on kernel family `K`, split over row blocks of C when large enough to pay for a
/// thread.
#[allow(clippy::too_many_arguments)]
pub fn run<K: Kernel>(
    m: usize,
    k: usize,
    n: usize,
    alpha: f32,
    a: &[f32],
    ta: Trans,
    b: Right,
    beta: f32,
    c: &mut [f32],
) {
    let t = threads();
    // ~8 MFLOP per extra thread at least: a spawn costs tens of microseconds.
    let worth = (m * n * k) as f64 >= 4.0e6 * t as f64;
    if t == 1 || !worth || m < 2 * K::MR {
        return run_single::<K>(m, k, n, alpha, a, ta, b, beta, c);
    }
    let am = AIn(a_mat(m, k, a, ta));
    let cp = COut(c.as_mut_ptr());
    // Contiguous row ranges, multiples of MR.
    let per = m.div_ceil(t).div_ceil(K::MR) * K::MR;
    std::thread::scope(|s| {
        for ti in 1..t {
            let (r0, r1) = ((ti * per).min(m), ((ti + 1) * per).min(m));
            if r0 >= r1 {
                continue;
            }
            s.spawn(move || {
                let (am, cp) = (am, cp);
                // A spawned thread borrows buffers kept from earlier calls: fresh ones cost
                // page faults and zeroing on every call (~4% of a 2 ms weight gradient).
                let mut bufs = SPARE
                    .lock()
                    .map_or(None, |mut v| v.pop())
                    .unwrap_or_default();
                // SAFETY: K's instructions detected; rows r0..r1 are written by this thread only.
                unsafe { rows::<K>(r0, r1, k, n, alpha, am.0, b, beta, cp.0, &mut bufs) };
                if let Ok(mut v) = SPARE.lock() {
                    v.push(bufs);
                }
            });
        }
        PACK_BUFS.with(|bufs| {
            let mut bufs = bufs.borrow_mut();
            let (am, cp) = (am, cp);
            // SAFETY: as above, rows 0..per belong to the calling thread.
            unsafe { rows::<K>(0, per.min(m), k, n, alpha, am.0, b, beta, cp.0, &mut bufs) };
        });
    });
}
