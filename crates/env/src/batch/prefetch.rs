//! The training pool's fresh instances, made ahead of time on worker threads.
//!
//! Instance `i` of a [`TrainStream`] is a pure function of the stream's seed and `i`
//! ([`TrainStream::instance`]), so instances made ahead, on any number of threads and in any
//! order, are exactly those the pool would have made inline: the consumer takes them strictly in
//! index order. Workers run at most `depth` instances ahead of the consumer, then sleep until it
//! takes one; a panic in a worker is re-raised in the consumer, as it would have been inline.
//!
//! A process forked after the workers started (Python's `multiprocessing` with the `fork` start
//! method, for one) has none of them, and their lock may have been held at the fork: there the
//! prefetcher never touches the shared state again and makes every instance inline.
//!
//! The number of workers is `PGL_ENV_PREFETCH` if set (0: no worker of its own), else 2 where
//! the process may run on two or more CPUs and 0 where it may run on one (a pinned process
//! gains nothing from a second thread on its own core) or where the batch has a stepping helper
//! (`batch/crew.rs`): that helper makes the instances between steps ([`Prefetch::helper_work`]),
//! so the two CPUs run two threads, not four. An instance that nobody has claimed when the
//! consumer needs it is made by the consumer itself, so nothing ever waits on a thread that has
//! not started on it.

use std::collections::BTreeMap;
use std::panic::{self, AssertUnwindSafe};
use std::sync::{Arc, Condvar, Mutex, MutexGuard};
use std::thread::JoinHandle;

use crate::error::EnvError;
use crate::world::{Instance, TrainStream};

/// The environment variable that sets the number of worker threads.
pub const PREFETCH_VAR: &str = "PGL_ENV_PREFETCH";

/// How far ahead a stepping helper makes instances: it makes them in bursts between steps, and
/// a deep queue absorbs the bursts (shallower queues were slower at 40³: docs/perf/env.md,
/// "A stepping helper").
const HELPER_DEPTH: u64 = 8;

/// What a worker hands back for one index: the instance, its error, or its panic.
type Made = std::thread::Result<Result<Instance, EnvError>>;

/// Worker threads from `PGL_ENV_PREFETCH`, else the default for a batch stepped on
/// `step_threads` threads (see the module doc).
pub fn prefetch_workers(step_threads: usize) -> Result<usize, EnvError> {
    match std::env::var(PREFETCH_VAR) {
        Ok(v) => v.trim().parse::<usize>().map_err(|_| {
            EnvError::config(
                PREFETCH_VAR,
                format!("must be a whole number of worker threads (0 = none), got {v:?}"),
            )
        }),
        Err(std::env::VarError::NotPresent) => Ok(
            match std::thread::available_parallelism().map_or(1, |n| n.get()) {
                _ if step_threads > 1 => 0,
                1 => 0,
                _ => 2,
            },
        ),
        Err(std::env::VarError::NotUnicode(v)) => Err(EnvError::config(
            PREFETCH_VAR,
            format!("must be a whole number of worker threads (0 = none), got {v:?}"),
        )),
    }
}

#[derive(Default)]
struct State {
    /// The next index a worker may claim.
    claim: u64,
    /// Workers claim only indices below this (the consumer's next index + depth).
    limit: u64,
    /// Made instances not yet taken, by index.
    done: BTreeMap<u64, Made>,
    stop: bool,
}

struct Shared {
    state: Mutex<State>,
    /// Signalled when an instance is made.
    made: Condvar,
    /// Signalled when the limit rises or the workers must stop.
    room: Condvar,
}

impl Shared {
    fn lock(&self) -> MutexGuard<'_, State> {
        // The lock is never held while an instance is made, so no panic can poison it.
        self.state.lock().expect("prefetch state poisoned")
    }
}

/// The instances of one stream, in index order, made inline or ahead by worker threads.
pub(super) struct Prefetch {
    stream: TrainStream,
    /// Index of the next instance handed out.
    next: u64,
    workers: usize,
    /// Whether a stepping helper makes instances ([`Prefetch::helper_work`]).
    helped: bool,
    shared: Arc<Shared>,
    handles: Vec<JoinHandle<()>>,
    /// The process that started the workers (see the module doc on forks).
    pid: u32,
}

impl Prefetch {
    /// Instances `start, start + 1, …` of `stream`, made by `workers` threads at most `depth`
    /// ahead of the consumer (inline when `workers` is 0).
    pub(super) fn new(stream: TrainStream, start: u64, workers: usize, depth: u64) -> Self {
        let shared = Arc::new(Shared {
            state: Mutex::new(State {
                claim: start,
                limit: start + depth.max(workers as u64),
                ..State::default()
            }),
            made: Condvar::new(),
            room: Condvar::new(),
        });
        let handles = (0..workers)
            .map(|_| {
                let (stream, shared) = (stream.clone(), Arc::clone(&shared));
                std::thread::spawn(move || work(&stream, &shared))
            })
            .collect();
        Self {
            stream,
            next: start,
            workers,
            helped: false,
            shared,
            handles,
            pid: std::process::id(),
        }
    }

    /// True where other threads make instances: a worker was started or a helper attached, and
    /// not in a forked child.
    fn has_workers(&self) -> bool {
        (self.workers > 0 || self.helped) && self.pid == std::process::id()
    }

    /// Work for a thread that has other duties (the batch's stepping helper): each call makes
    /// the next unclaimed instance within the depth, if any, and says whether it did.
    pub(super) fn helper_work(&mut self) -> Box<dyn FnMut() -> bool + Send> {
        if !self.has_workers() {
            // Until now every instance was made inline, off the shared state: start it at the
            // consumer's next index.
            let mut st = self.shared.lock();
            let depth = st.limit.saturating_sub(st.claim).max(HELPER_DEPTH);
            st.claim = st.claim.max(self.next);
            st.limit = self.next + depth;
        }
        self.helped = true;
        let (stream, shared, pid) = (self.stream.clone(), Arc::clone(&self.shared), self.pid);
        Box::new(move || pid == std::process::id() && make_one(&stream, &shared))
    }

    /// How many instances have been taken.
    #[cfg(test)]
    pub(super) fn taken(&self) -> u64 {
        self.next
    }

    /// The next instance of the stream.
    pub(super) fn take(&mut self) -> Result<Instance, EnvError> {
        let i = self.next;
        self.next += 1;
        if !self.has_workers() {
            return self.stream.instance(i);
        }
        let mut st = self.shared.lock();
        let made = loop {
            if let Some(made) = st.done.remove(&i) {
                break Some(made);
            }
            if st.claim <= i {
                // Nobody has started on it: make it here rather than wait.
                st.claim = i + 1;
                break None;
            }
            if st.claim < st.limit {
                // Another thread makes it: make a later one meanwhile rather than sleep.
                drop(st);
                make_one(&self.stream, &self.shared);
                st = self.shared.lock();
                continue;
            }
            st = self.shared.made.wait(st).expect("prefetch state poisoned");
        };
        let depth = st.limit.saturating_sub(i).max(1);
        st.limit = self.next + depth;
        drop(st);
        self.shared.room.notify_all();
        match made {
            Some(made) => made.unwrap_or_else(|payload| panic::resume_unwind(payload)),
            None => self.stream.instance(i),
        }
    }
}

/// Claims the lowest unclaimed index below the limit, makes its instance without the lock and
/// hands it over; false (nothing done) when there is none to claim or the workers must stop.
fn make_one(stream: &TrainStream, shared: &Shared) -> bool {
    let mut st = shared.lock();
    if st.stop || st.claim >= st.limit {
        return false;
    }
    let i = st.claim;
    st.claim += 1;
    drop(st);
    let made = panic::catch_unwind(AssertUnwindSafe(|| stream.instance(i)));
    let mut st = shared.lock();
    st.done.insert(i, made);
    shared.made.notify_all();
    true
}

/// A worker: makes instances while there are any to claim, sleeps until the limit rises, until
/// told to stop.
fn work(stream: &TrainStream, shared: &Shared) {
    loop {
        if make_one(stream, shared) {
            continue;
        }
        let st = shared.lock();
        if st.stop {
            return;
        }
        if st.claim >= st.limit {
            drop(shared.room.wait(st).expect("prefetch state poisoned"));
        }
    }
}

impl Clone for Prefetch {
    /// A prefetcher of the same stream from the same next index, with its own workers.
    fn clone(&self) -> Self {
        if !self.has_workers() {
            return Self::new(self.stream.clone(), self.next, 0, 0);
        }
        let depth = {
            let st = self.shared.lock();
            st.limit.saturating_sub(self.next)
        };
        Self::new(self.stream.clone(), self.next, self.workers, depth)
    }
}

impl Drop for Prefetch {
    fn drop(&mut self) {
        if !self.has_workers() {
            // In a forked child the workers' threads do not exist and their lock may be held
            // for good: leave both alone.
            std::mem::forget(std::mem::take(&mut self.handles));
            return;
        }
        self.shared.lock().stop = true;
        self.shared.room.notify_all();
        for h in self.handles.drain(..) {
            // A worker's panic was caught and stored; joining cannot fail in practice.
            let _ = h.join();
        }
    }
}

impl std::fmt::Debug for Prefetch {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Prefetch")
            .field("stream", &self.stream)
            .field("next", &self.next)
            .field("workers", &self.workers)
            .finish_non_exhaustive()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::world::WorldConfig;

    fn stream() -> TrainStream {
        TrainStream::new(WorldConfig::cube(8), 3).unwrap()
    }

    #[test]
    fn workers_hand_out_the_inline_instances_in_order() {
        let inline: Vec<_> = {
            let mut s = stream();
            (0..12).map(|_| s.next_instance().unwrap()).collect()
        };
        for (workers, depth) in [(0, 0), (1, 1), (2, 2), (3, 7)] {
            let mut p = Prefetch::new(stream(), 0, workers, depth);
            let got: Vec<_> = (0..12).map(|_| p.take().unwrap()).collect();
            assert_eq!(got, inline, "workers {workers}, depth {depth}");
        }
    }

    #[test]
    fn a_helper_makes_the_inline_instances() {
        let inline: Vec<_> = {
            let mut s = stream();
            (0..30).map(|_| s.next_instance().unwrap()).collect()
        };
        let mut p = Prefetch::new(stream(), 0, 0, 0);
        assert_eq!(
            p.take().unwrap(),
            inline[0],
            "inline before a helper attaches"
        );
        let mut work = p.helper_work();
        // The helper's work, called here: it makes the next HELPER_DEPTH instances, then stops.
        let made = std::iter::from_fn(|| work().then_some(())).count();
        assert_eq!(made as u64, HELPER_DEPTH);
        for want in &inline[1..4] {
            assert_eq!(&p.take().unwrap(), want);
        }
        // Now on a thread of its own, racing the consumer (which makes what nobody claimed).
        let helper = std::thread::spawn(move || {
            for _ in 0..2_000 {
                if !work() {
                    std::thread::yield_now();
                }
            }
            work
        });
        for want in &inline[4..] {
            assert_eq!(&p.take().unwrap(), want);
        }
        let mut work = helper.join().unwrap();
        drop(p);
        assert!(!work(), "no work once the prefetcher is gone");
    }

    #[test]
    fn a_clone_continues_from_the_same_index() {
        let mut a = Prefetch::new(stream(), 5, 2, 3);
        a.take().unwrap();
        let mut b = a.clone();
        for _ in 0..4 {
            assert_eq!(a.take().unwrap(), b.take().unwrap());
        }
        let mut s = stream();
        for _ in 0..10 {
            s.next_instance().unwrap();
        }
        assert_eq!(a.take().unwrap(), s.next_instance().unwrap());
    }
}
