//! The crate's parallelism besides the GEMM: recurrent loops split over batch rows, and
//! [`join`], two independent passes side by side. The rows of a recurrent layer are independent
//! through time, so each thread runs the whole T-step loop for its own contiguous block of rows
//! — one thread spawn per sequence instead of a synchronisation per timestep, and every element
//! computed exactly as in a single-threaded run (results do not depend on the thread count).

use crate::gemm::{threads, with_threads};

/// Runs `a` and `b` side by side when [`threads`] is at least 2: `b` on a thread of its own
/// with half the threads, `a` on the calling thread with the rest; otherwise one after the
/// other. For two passes of equal cost that share nothing (the online and the target network
/// of a TD update), each at one thread per pass avoids the serial stretches and the split
/// overheads of running each over both. Results are those of running them in turn, bit for bit,
/// as no product or loop depends on the thread count.
pub fn join<A, B, FA, FB>(a: FA, b: FB) -> (A, B)
where
    FA: FnOnce() -> A + Send,
    FB: FnOnce() -> B + Send,
    A: Send,
    B: Send,
{
    let t = threads();
    if t < 2 {
        return (a(), b());
    }
    let (ta, tb) = (t - t / 2, t / 2);
    std::thread::scope(|s| {
        let hb = s.spawn(move || with_threads(tb, b));
        let ra = with_threads(ta, a);
        match hb.join() {
            Ok(rb) => (ra, rb),
            Err(panic) => std::panic::resume_unwind(panic),
        }
    })
}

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

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn join_splits_the_threads_and_returns_both_results() {
        let inner = || (threads(), std::thread::current().id());
        let here = std::thread::current().id();
        for (t, want) in [(1, (1, 1)), (2, (1, 1)), (3, (2, 1)), (4, (2, 2))] {
            let ((ta, ida), (tb, idb)) = with_threads(t, || join(inner, inner));
            assert_eq!((ta, tb), want, "{t} threads");
            assert_eq!(ida, here, "a runs on the calling thread");
            assert_eq!(
                idb == here,
                t == 1,
                "b has a thread of its own when there are two"
            );
            assert_eq!(with_threads(t, threads), t);
        }
    }

    #[test]
    fn with_threads_restores_the_count_after_a_panic() {
        let before = threads();
        let r = std::panic::catch_unwind(|| with_threads(before + 5, || panic!("inside")));
        assert!(r.is_err());
        assert_eq!(threads(), before);
        let r = std::panic::catch_unwind(|| with_threads(3, || join(|| 1, || panic!("in b"))));
        assert!(r.is_err(), "a panic in b reaches the caller");
        assert_eq!(threads(), before);
    }
}
