//! The batch's second stepping thread: one persistent helper that shares a batch step's
//! environments with the calling thread.
//!
//! A batch step is a few hundred µs. Waking a sleeping thread on a small VM takes about as long
//! (docs/perf/env.md, "The Python benchmark's random walk, and threads": a rayon pool made the
//! step slower), so the helper **spins** for [`SPIN`] after each job before it parks: a caller
//! that steps in a loop finds it awake. It spins only while the caller's recent gaps between
//! jobs were shorter than that: a caller that runs a network between steps would otherwise lose
//! a CPU to the spinning; there the helper parks at once and joins each step when woken.
//!
//! The work is shared **dynamically**: both threads claim chunks of environments from one
//! counter, so a helper that is descheduled or still parked costs the caller nothing: it steps
//! the chunks itself, and it waits only for a chunk the helper has already claimed. Which thread
//! steps an environment changes nothing in it: every environment's step reads and writes its own
//! state and its own output rows only, so every number is the same for any thread count.
//!
//! Between steps the helper does the batch's background work: it makes the training pool's
//! fresh instances ahead ([`Idle`], from `batch/prefetch.rs`), the work that would otherwise need
//! threads of its own competing for the same CPUs. A step published while it makes one is
//! stepped by the caller alone.

use std::cell::UnsafeCell;
use std::sync::atomic::{AtomicBool, AtomicU32, AtomicUsize, Ordering};
use std::sync::{Arc, Mutex};
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

/// How long the helper stays awake after a job, spinning for the next one.
pub(crate) const SPIN: Duration = Duration::from_micros(200);

/// How often a parked helper looks for background work.
const NAP: Duration = Duration::from_millis(2);

/// Background work for the helper: each call does one piece (one instance) if there is any and
/// says whether it did.
pub(crate) type Idle = Box<dyn FnMut() -> bool + Send>;

/// Environment variable: threads that step a batch (1 = the calling thread alone).
pub const THREADS_VAR: &str = "PGL_ENV_THREADS";

/// No job, or the last job is over.
const IDLE: u32 = 0;
/// A job is published and the helper may take it.
const OPEN: u32 = 1;
/// The helper runs the job.
const TAKEN: u32 = 2;
/// The helper has finished the job.
const DONE: u32 = 3;

/// A job as the helper sees it: valid from `OPEN` until the caller has seen `DONE` or taken
/// the job back (`OPEN → IDLE`), which [`Crew::for_chunks`] waits for before it returns.
type Job = *const (dyn Fn() + Sync);

struct Shared {
    state: AtomicU32,
    job: UnsafeCell<Option<Job>>,
    parked: AtomicBool,
    quit: AtomicBool,
    /// Whether the caller's last two gaps between jobs were at most [`SPIN`]: then the helper
    /// spins after this job, else it parks at once.
    spin: AtomicBool,
    /// The panic of the helper's part of a job, for the caller to raise.
    panic: Mutex<Option<Box<dyn std::any::Any + Send>>>,
}

// SAFETY: `job` is written by the caller only while the state is IDLE (the helper does not read
// it then) and read by the helper only after it moved the state OPEN → TAKEN; the caller does
// not return from `for_chunks` (so the closure stays alive) before the state is DONE or it has
// moved it OPEN → IDLE itself, even when it panics (`EndJob`).
unsafe impl Sync for Shared {}
unsafe impl Send for Shared {}

/// The calling thread plus at most one helper thread.
pub(crate) struct Crew {
    helper: Option<(Arc<Shared>, JoinHandle<()>)>,
    /// The process that started the helper: a process forked from it has no helper (Python's
    /// `multiprocessing` with the `fork` start method), and steps everything itself.
    pid: u32,
    /// When the last job ended, and the gap before it.
    last_end: Option<Instant>,
    last_gap: Duration,
}

impl std::fmt::Debug for Crew {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "Crew({} threads)", self.threads())
    }
}

impl Crew {
    /// A crew of `threads` (1 or 2; 1 spawns nothing) whose helper does `idle` between jobs.
    pub(crate) fn new(threads: usize, idle: Option<Idle>) -> Self {
        let pid = std::process::id();
        if threads < 2 {
            return Self {
                helper: None,
                pid,
                last_end: None,
                last_gap: Duration::MAX,
            };
        }
        let shared = Arc::new(Shared {
            state: AtomicU32::new(IDLE),
            job: UnsafeCell::new(None),
            parked: AtomicBool::new(false),
            quit: AtomicBool::new(false),
            spin: AtomicBool::new(false),
            panic: Mutex::new(None),
        });
        let s = shared.clone();
        let handle = std::thread::Builder::new()
            .name("pgl-env-step".into())
            .spawn(move || helper_loop(&s, idle))
            .ok();
        Self {
            // Without a thread (spawn failed) the caller steps everything, as with 1.
            helper: handle.map(|h| (shared, h)),
            pid,
            last_end: None,
            last_gap: Duration::MAX,
        }
    }

    /// Threads that share a step.
    pub(crate) fn threads(&self) -> usize {
        1 + self.helper().is_some() as usize
    }

    /// The helper, where it exists (not in a forked child).
    fn helper(&self) -> Option<&(Arc<Shared>, JoinHandle<()>)> {
        self.helper
            .as_ref()
            .filter(|_| self.pid == std::process::id())
    }

    /// Calls `f(i0, i1)` on disjoint chunks covering `0..n`, each exactly once, on this thread
    /// and the helper; returns when every chunk is done. (`&mut`: one job at a time.)
    pub(crate) fn for_chunks(&mut self, n: usize, chunk: usize, f: &(dyn Fn(usize, usize) + Sync)) {
        let chunk = chunk.max(1);
        if n == 0 {
            return;
        }
        let gap = self.last_end.map_or(Duration::MAX, |t| t.elapsed());
        let spin = gap.max(self.last_gap) <= SPIN;
        self.last_gap = gap;
        let Some((s, handle)) = self.helper() else {
            f(0, n);
            return;
        };
        if n <= chunk {
            f(0, n);
            self.last_end = Some(Instant::now());
            return;
        }
        s.spin.store(spin, Ordering::Relaxed);
        let next = AtomicUsize::new(0);
        let work = || loop {
            let i0 = next.fetch_add(chunk, Ordering::Relaxed);
            if i0 >= n {
                break;
            }
            f(i0, (i0 + chunk).min(n));
        };
        let job: &(dyn Fn() + Sync) = &work;
        // SAFETY: the state is IDLE here (every `for_chunks` leaves it so), so the helper does
        // not read `job`; its lifetime is erased for the helper, and this call outlives its use
        // (see `Shared`).
        unsafe {
            *s.job.get() = Some(std::mem::transmute::<&(dyn Fn() + Sync), Job>(job));
        }
        s.state.store(OPEN, Ordering::SeqCst);
        if s.parked.load(Ordering::SeqCst) {
            handle.thread().unpark();
        }
        {
            // Ends the job, also if `work` panics here: `job` lives on this frame.
            let _end = EndJob(s);
            work();
        }
        if let Some(payload) = s.panic.lock().map_or(None, |mut p| p.take()) {
            // The helper's chunk panicked: the caller sees it as it would inline.
            std::panic::resume_unwind(payload);
        }
        self.last_end = Some(Instant::now());
    }
}

/// Takes an unclaimed job back, or waits for the helper to finish a claimed one.
struct EndJob<'a>(&'a Shared);

impl Drop for EndJob<'_> {
    fn drop(&mut self) {
        let s = self.0;
        if s.state
            .compare_exchange(OPEN, IDLE, Ordering::AcqRel, Ordering::Acquire)
            .is_err()
        {
            // The helper took the job: wait for its last chunk.
            while s.state.load(Ordering::Acquire) != DONE {
                std::hint::spin_loop();
            }
            s.state.store(IDLE, Ordering::Release);
        }
    }
}

fn helper_loop(s: &Shared, mut idle: Option<Idle>) {
    let mut awake_since = Instant::now();
    let mut polls = 0u32;
    loop {
        if s.quit.load(Ordering::Acquire) {
            return;
        }
        if s.state.load(Ordering::Acquire) == OPEN
            && s.state
                .compare_exchange(OPEN, TAKEN, Ordering::AcqRel, Ordering::Acquire)
                .is_ok()
        {
            // SAFETY: see `Shared`; the job is alive until we store DONE.
            let job = unsafe { (*s.job.get()).expect("an open job") };
            let run =
                std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| unsafe { (*job)() }));
            if let (Err(payload), Ok(mut slot)) = (run, s.panic.lock()) {
                *slot = Some(payload);
            }
            // Read before DONE: after it the caller may publish the next job's setting.
            let spin = s.spin.load(Ordering::Relaxed);
            s.state.store(DONE, Ordering::Release);
            awake_since = Instant::now();
            if !spin {
                // Park at the next look at the clock, which comes at once.
                awake_since = awake_since.checked_sub(SPIN).unwrap_or(awake_since);
                polls = u32::MAX;
            }
            continue;
        }
        polls = polls.wrapping_add(1);
        if !polls.is_multiple_of(1024) {
            // Background work and the clock are looked at every ~40 µs of spinning.
            std::hint::spin_loop();
            continue;
        }
        if idle.as_mut().is_some_and(|work| work()) {
            // More may be due: look again at once (the spin window stays the last job's).
            polls = u32::MAX;
            continue;
        }
        if awake_since.elapsed() < SPIN {
            std::hint::spin_loop();
            continue;
        }
        s.parked.store(true, Ordering::SeqCst);
        if s.state.load(Ordering::SeqCst) != OPEN && !s.quit.load(Ordering::SeqCst) {
            // Woken by a job, or after a nap to look for background work.
            match idle {
                Some(_) => std::thread::park_timeout(NAP),
                None => std::thread::park(),
            }
        }
        s.parked.store(false, Ordering::SeqCst);
        // A job is taken at the top of the loop; after a nap, look for background work at once
        // and, without any, park again rather than spin (`awake_since` stays old).
        polls = u32::MAX;
    }
}

impl Drop for Crew {
    fn drop(&mut self) {
        if self.pid != std::process::id() {
            // In a forked child the helper's thread does not exist: nothing to stop or join.
            std::mem::forget(self.helper.take());
            return;
        }
        if let Some((s, handle)) = self.helper.take() {
            s.quit.store(true, Ordering::SeqCst);
            handle.thread().unpark();
            let _ = handle.join();
        }
    }
}

/// A batch's crew, made on first use (its helper's background work is the pool's, which a clone
/// has of its own): a clone starts without threads.
#[derive(Debug)]
pub(crate) struct LazyCrew {
    threads: usize,
    crew: Option<Crew>,
}

impl LazyCrew {
    pub(crate) fn new(threads: usize) -> Self {
        Self {
            threads: threads.clamp(1, 2),
            crew: None,
        }
    }

    /// Threads that will share a step.
    pub(crate) fn threads(&self) -> usize {
        self.threads
    }

    /// The crew, started now if need be with `idle` (called only then) as its background work.
    pub(crate) fn get(&mut self, idle: impl FnOnce() -> Option<Idle>) -> &mut Crew {
        let threads = self.threads;
        self.crew
            .get_or_insert_with(|| Crew::new(threads, if threads > 1 { idle() } else { None }))
    }
}

impl Clone for LazyCrew {
    fn clone(&self) -> Self {
        Self::new(self.threads)
    }
}

/// Fewest environments per thread: below this a batch steps on the calling thread alone (a
/// training rollout's 8 environments step in a few tens of µs, less than a helper's wake-up,
/// and the helper's spinning would compete with the acting network's threads).
pub(crate) const MIN_ENVS_PER_THREAD: usize = 16;

/// The threads a batch of `n_envs` environments uses when `threads` are allowed.
pub(crate) fn threads_for(n_envs: usize, threads: usize) -> usize {
    if n_envs >= 2 * MIN_ENVS_PER_THREAD {
        threads.clamp(1, 2)
    } else {
        1
    }
}

/// Threads from [`THREADS_VAR`] for a training batch: the variable if set, else 2 where the
/// process may use two or more CPUs.
pub fn step_threads() -> Result<usize, crate::error::EnvError> {
    Ok(threads_var(std::env::var(THREADS_VAR).ok().as_deref())?
        .unwrap_or_else(|| std::thread::available_parallelism().map_or(1, |p| p.get().min(2))))
}

/// Threads from [`THREADS_VAR`] for an evaluation batch: the variable if set, else 1. An
/// evaluation runs the acting network between its steps, and on two CPUs a helper woken for
/// every step made it no faster (docs/perf/env.md, "A stepping helper").
pub(crate) fn eval_step_threads() -> Result<usize, crate::error::EnvError> {
    Ok(threads_var(std::env::var(THREADS_VAR).ok().as_deref())?.unwrap_or(1))
}

/// The value of [`THREADS_VAR`], if set: 1 or 2.
fn threads_var(v: Option<&str>) -> Result<Option<usize>, crate::error::EnvError> {
    let Some(v) = v else { return Ok(None) };
    match v.trim().parse::<usize>() {
        Ok(t @ 1..=2) => Ok(Some(t)),
        _ => Err(crate::error::EnvError::config(
            THREADS_VAR,
            format!("must be 1 or 2 (threads that step a batch), got {v:?}"),
        )),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::sync::Mutex;

    #[test]
    fn every_chunk_runs_exactly_once_for_any_size() {
        for threads in [1, 2] {
            let mut crew = Crew::new(threads, None);
            for n in [0, 1, 5, 8, 9, 100, 1000] {
                for chunk in [1, 3, 8] {
                    let seen = Mutex::new(vec![0u32; n]);
                    crew.for_chunks(n, chunk, &|i0, i1| {
                        assert!(i0 < i1 && i1 <= n);
                        let mut s = seen.lock().unwrap();
                        for x in &mut s[i0..i1] {
                            *x += 1;
                        }
                    });
                    assert!(
                        seen.into_inner().unwrap().iter().all(|&c| c == 1),
                        "{threads} threads, n {n}, chunk {chunk}"
                    );
                }
            }
        }
    }

    #[test]
    fn the_helper_shares_the_work_and_wakes_after_parking() {
        let mut crew = Crew::new(2, None);
        assert_eq!(crew.threads(), 2);
        let here = std::thread::current().id();
        let mut helped = false;
        for round in 0..200 {
            if round == 100 {
                // Long enough for the helper to park: the next job must wake it.
                std::thread::sleep(SPIN * 20);
            }
            let others = Mutex::new(0usize);
            crew.for_chunks(64, 1, &|_, _| {
                if std::thread::current().id() != here {
                    *others.lock().unwrap() += 1;
                }
                std::thread::sleep(Duration::from_micros(50));
            });
            helped |= others.into_inner().unwrap() > 0;
        }
        assert!(helped, "the helper never took a chunk");
    }

    #[test]
    fn a_panic_in_either_thread_reaches_the_caller_and_the_crew_goes_on() {
        let mut crew = Crew::new(2, None);
        let here = std::thread::current().id();
        for on_helper in [false, true] {
            let r = std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| {
                crew.for_chunks(64, 1, &|_, _| {
                    let helper = std::thread::current().id() != here;
                    if helper == on_helper {
                        panic!("in a chunk");
                    }
                    // 64 ms of the caller's chunks: the helper wakes and takes one meanwhile.
                    std::thread::sleep(Duration::from_millis(1));
                })
            }));
            assert!(
                r.is_err(),
                "the panic (on the helper: {on_helper}) reaches the caller"
            );
            let seen = Mutex::new(0);
            crew.for_chunks(10, 1, &|i0, i1| *seen.lock().unwrap() += i1 - i0);
            assert_eq!(seen.into_inner().unwrap(), 10, "the crew still works");
        }
    }

    #[test]
    fn the_thread_variable_is_1_or_2() {
        assert_eq!(threads_var(None).unwrap(), None);
        assert_eq!(threads_var(Some("1")).unwrap(), Some(1));
        assert_eq!(threads_var(Some(" 2 ")).unwrap(), Some(2));
        for bad in ["0", "3", "two", ""] {
            let e = threads_var(Some(bad)).unwrap_err().to_string();
            assert!(
                e.contains(THREADS_VAR) && e.contains("must be 1 or 2"),
                "{e}"
            );
        }
    }

    #[test]
    fn the_helper_does_background_work_between_jobs() {
        use std::sync::atomic::AtomicUsize;
        let done = Arc::new(AtomicUsize::new(0));
        let d = done.clone();
        let mut crew = Crew::new(
            2,
            Some(Box::new(move || d.fetch_add(1, Ordering::Relaxed) < 10)),
        );
        let deadline = Instant::now() + Duration::from_secs(10);
        while done.load(Ordering::Relaxed) < 11 && Instant::now() < deadline {
            std::thread::sleep(Duration::from_millis(1));
        }
        assert!(done.load(Ordering::Relaxed) >= 11, "background work ran");
        // Jobs still run (and wake the napping helper) afterwards.
        let seen = Mutex::new(0);
        crew.for_chunks(10, 1, &|i0, i1| *seen.lock().unwrap() += i1 - i0);
        assert_eq!(seen.into_inner().unwrap(), 10);
    }
}
