//! The crate's only parallelism besides the GEMM: recurrent loops split over batch rows. The
//! rows of a recurrent layer are independent through time, so each thread runs the whole
//! T-step loop for its own contiguous block of rows — one thread spawn per sequence instead of a
//! synchronisation per timestep, and every element computed exactly as in a single-threaded run
//! (results do not depend on the thread count).

use crate::gemm::threads;

/// A buffer shared by threads that write disjoint row blocks of it.
#[derive(Clone, Copy)]
pub(crate) struct Shared(*mut f32, usize);

// SAFETY: `Shared` is only used inside `for_row_blocks`, whose callers hand each thread a
// disjoint set of elements (their own rows) and keep the buffer alive for the whole scope.
unsafe impl Send for Shared {}
unsafe impl Sync for Shared {}

impl Shared {
    /// Wraps a mutable buffer.
    pub(crate) fn new(v: &mut [f32]) -> Self {
        Self(v.as_mut_ptr(), v.len())
    }

    /// `len` elements from `start`.
    ///
    /// # Safety
    /// No other thread may access these elements while the slice lives, and the buffer must
    /// outlive it.
    #[allow(clippy::mut_from_ref)]
    pub(crate) unsafe fn slice(&self, start: usize, len: usize) -> &mut [f32] {
        assert!(start + len <= self.1, "Shared::slice out of bounds");
        std::slice::from_raw_parts_mut(self.0.add(start), len)
    }
}

/// Runs `f(b0, b1)` for contiguous blocks of `0..rows`, one per thread (the calling thread takes
/// the first), when there are at least `2 · min_rows` rows; otherwise `f(0, rows)` inline.
pub(crate) fn for_row_blocks<F>(rows: usize, min_rows: usize, f: F)
where
    F: Fn(usize, usize) + Sync,
{
    let t = threads().min(rows / min_rows.max(1)).max(1);
    if t == 1 {
        f(0, rows);
        return;
    }
    let per = rows.div_ceil(t);
    std::thread::scope(|s| {
        for ti in 1..t {
            let (b0, b1) = ((ti * per).min(rows), ((ti + 1) * per).min(rows));
            if b0 < b1 {
                let f = &f;
                s.spawn(move || f(b0, b1));
            }
        }
        f(0, per.min(rows));
    });
}
