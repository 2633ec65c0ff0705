//! Running the runs of a prepared sweep: each step a child process of the `pglqmix` binary
//! (in the sweep directory, output appended to the run's log), at most `jobs` runs at a time.
//! A run is taken only under its lock (`.sweep/locks/<run>.lock`, released by the kernel when
//! the process dies), so a local sweep and Slurm array tasks never run the same run twice, and
//! its state file is written at every change. When `stop` is raised (SIGINT, SIGTERM), every
//! child gets SIGTERM — `train` saves its `last` checkpoint and exits 130 — no new step starts,
//! and the runs end as `interrupted`, ready to resume.

use std::fs::{File, OpenOptions};
use std::io::Write;
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::{Duration, Instant};

use crate::error::{Result, SweepError};
use crate::manifest::{read_status, try_lock, write_manifest, write_status, Layout, SweepRecord};
use crate::spec::{RunKind, RunSpec};
use crate::state::{after_step, decide, Action, RunState, RunStatus};
use crate::steps::{steps, Step};

/// How often running children are polled.
const POLL: Duration = Duration::from_millis(50);

/// How the runs are executed.
#[derive(Clone, Debug)]
pub struct RunnerConfig {
    /// The `pglqmix` binary (`std::env::current_exe()`).
    pub exe: PathBuf,
    /// Runs at a time (at least 1).
    pub jobs: usize,
    /// `PGL_NN_THREADS` of each child; `None`: inherit.
    pub threads: Option<usize>,
    /// Run failed runs again.
    pub retry_failed: bool,
}

/// Threads per child for `jobs` runs at once on `cores` cores: an even share, at least one.
pub fn threads_per_job(cores: usize, jobs: usize) -> usize {
    (cores / jobs.max(1)).max(1)
}

/// What the runner reports while it works.
#[derive(Clone, Copy, Debug)]
pub enum Event<'a> {
    /// A run was not started (finished, failed without `--retry-failed`, or busy elsewhere).
    Skipped {
        /// The run.
        run: &'a RunSpec,
        /// Why.
        action: Action,
    },
    /// A run was started, resumed or retried.
    Started {
        /// The run.
        run: &'a RunSpec,
        /// Start, Resume or Retry.
        action: Action,
        /// Its log.
        log: &'a Path,
    },
    /// A run stopped: done, failed or interrupted.
    Ended {
        /// The run.
        run: &'a RunSpec,
        /// Its final state.
        status: &'a RunStatus,
        /// Its log.
        log: &'a Path,
    },
}

/// The tally of one invocation.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Outcome {
    /// Runs that finished in this invocation.
    pub done: usize,
    /// Runs that failed in this invocation.
    pub failed: usize,
    /// Runs that were interrupted.
    pub interrupted: usize,
    /// Runs skipped because they had finished before.
    pub already_done: usize,
    /// Runs skipped because they had failed before.
    pub skipped_failed: usize,
    /// Runs skipped because another process holds them.
    pub busy: usize,
}

/// A run in progress.
struct Active {
    index: usize,
    _lock: File,
    status: RunStatus,
    steps: Vec<Step>,
    next: usize,
    child: Child,
    /// The step's stdout file while it is written, and where it goes at the end.
    stdout: Option<(PathBuf, PathBuf)>,
    started: Instant,
    signalled: bool,
}

fn host() -> Option<String> {
    std::fs::read_to_string("/proc/sys/kernel/hostname")
        .ok()
        .map(|s| s.trim().to_string())
        .or_else(|| std::env::var("HOSTNAME").ok())
}

fn unix_time() -> u64 {
    std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map_or(0, |d| d.as_secs())
}

/// Sends SIGTERM to `child` (train saves and exits 130; other steps end).
fn terminate(child: &Child) {
    #[cfg(unix)]
    {
        if let Ok(pid) = libc::pid_t::try_from(child.id()) {
            // SAFETY: kill with a pid we spawned and have not reaped yet.
            unsafe {
                libc::kill(pid, libc::SIGTERM);
            }
        }
    }
    #[cfg(not(unix))]
    {
        let _ = child;
    }
}

struct Runner<'a> {
    layout: &'a Layout,
    record: &'a SweepRecord,
    cfg: &'a RunnerConfig,
}

impl Runner<'_> {
    fn run(&self, index: usize) -> &RunSpec {
        &self.record.sweep.runs[index]
    }

    fn save(&self, index: usize, status: &RunStatus) -> Result<()> {
        write_status(self.layout, &self.run(index).name, status)?;
        write_manifest(self.layout, self.record)?;
        Ok(())
    }

    /// Spawns step `a.next` of `a` (its log gets a header line first).
    fn spawn(&self, run: &RunSpec, step: &Step) -> Result<(Child, Option<(PathBuf, PathBuf)>)> {
        let log_path = self.layout.log(&run.name);
        if let Some(d) = log_path.parent() {
            std::fs::create_dir_all(d).map_err(|e| SweepError::io(d, e))?;
        }
        let mut log = OpenOptions::new()
            .create(true)
            .append(true)
            .open(&log_path)
            .map_err(|e| SweepError::io(&log_path, e))?;
        writeln!(log, "== [{}] {}", unix_time(), step.display())
            .map_err(|e| SweepError::io(&log_path, e))?;
        let err_log = log.try_clone().map_err(|e| SweepError::io(&log_path, e))?;
        let (stdout, redirect) = match &step.stdout {
            Some(rel) => {
                let target = self.layout.root.join(rel);
                let tmp = target.with_extension("json.tmp");
                let f = File::create(&tmp).map_err(|e| SweepError::io(&tmp, e))?;
                (Stdio::from(f), Some((tmp, target)))
            }
            None => (Stdio::from(log), None),
        };
        let mut cmd = Command::new(&self.cfg.exe);
        cmd.args(&step.args)
            .current_dir(&self.layout.root)
            .stdin(Stdio::null())
            .stdout(stdout)
            .stderr(Stdio::from(err_log));
        if let Some(t) = self.cfg.threads {
            cmd.env("PGL_NN_THREADS", t.to_string());
        }
        let child = cmd.spawn().map_err(|e| SweepError::io(&self.cfg.exe, e))?;
        Ok((child, redirect))
    }

    /// Takes run `index` if it needs work: its lock, its state, its first step.
    fn start(
        &self,
        index: usize,
        on: &mut dyn FnMut(Event),
        out: &mut Outcome,
    ) -> Result<Option<Active>> {
        let run = self.run(index);
        let lock = try_lock(&self.layout.run_lock(&run.name))?;
        let mut status = read_status(self.layout, &run.name)?;
        let action = decide(&status, lock.is_none(), self.cfg.retry_failed);
        let Some(lock) =
            lock.filter(|_| matches!(action, Action::Start | Action::Resume | Action::Retry))
        else {
            match action {
                Action::SkipDone => out.already_done += 1,
                Action::SkipFailed => out.skipped_failed += 1,
                _ => out.busy += 1,
            }
            on(Event::Skipped { run, action });
            return Ok(None);
        };
        let dir = self.layout.run_dir(&run.name);
        let resume = dir.join("config.toml").is_file();
        if matches!(run.kind, RunKind::Planner(_)) {
            std::fs::create_dir_all(&dir).map_err(|e| SweepError::io(&dir, e))?;
        }
        let all = steps(run, resume);
        let next = if action == Action::Start {
            0
        } else {
            status.steps_done.min(all.len() - 1)
        };
        status.state = RunState::Running;
        status.attempts += 1;
        status.exit_code = None;
        status.step = Some(all[next].name.to_string());
        status.host = host();
        status.pid = Some(std::process::id());
        self.save(index, &status)?;
        on(Event::Started {
            run,
            action,
            log: &self.layout.log(&run.name),
        });
        let (child, stdout) = self.spawn(run, &all[next])?;
        Ok(Some(Active {
            index,
            _lock: lock,
            status,
            steps: all,
            next,
            child,
            stdout,
            started: Instant::now(),
            signalled: false,
        }))
    }

    /// Handles the exit of `a`'s current step: the next step, or the run's end (`Some`).
    fn step_ended(&self, a: &mut Active, code: Option<i32>, stopping: bool) -> Result<bool> {
        if let Some((tmp, target)) = a.stdout.take() {
            std::fs::rename(&tmp, &target).map_err(|e| SweepError::io(&target, e))?;
        }
        a.status.exit_code = code;
        let end = match after_step(code, stopping) {
            Some(state) => Some(state),
            None => {
                a.next += 1;
                a.status.steps_done = a.next;
                if a.next == a.steps.len() {
                    a.status.step = None;
                    Some(RunState::Done)
                } else if stopping {
                    a.status.step = Some(a.steps[a.next].name.to_string());
                    Some(RunState::Interrupted)
                } else {
                    None
                }
            }
        };
        match end {
            Some(state) => {
                a.status.state = state;
                a.status.wall_s += a.started.elapsed().as_secs_f64();
                self.save(a.index, &a.status)?;
                Ok(true)
            }
            None => {
                let run = self.run(a.index);
                let step = &a.steps[a.next];
                a.status.step = Some(step.name.to_string());
                self.save(a.index, &a.status)?;
                let (child, stdout) = self.spawn(run, step)?;
                a.child = child;
                a.stdout = stdout;
                Ok(false)
            }
        }
    }
}

/// Runs the runs `indices` of the sweep `record` in `layout` (a local sweep: every index;
/// a Slurm task: its own), reporting each change to `on`. Returns when every run has ended or,
/// after `stop` was raised, when every child has exited. On an error (a state file that cannot
/// be written) the running children are stopped before it is returned.
pub fn run_sweep(
    layout: &Layout,
    record: &SweepRecord,
    indices: &[usize],
    cfg: &RunnerConfig,
    stop: &AtomicBool,
    on: &mut dyn FnMut(Event),
) -> Result<Outcome> {
    let runner = Runner {
        layout,
        record,
        cfg,
    };
    let mut out = Outcome::default();
    let mut active: Vec<Active> = Vec::new();
    let result = drive(&runner, indices, stop, on, &mut out, &mut active);
    if result.is_err() {
        for a in &mut active {
            terminate(&a.child);
            let _ = a.child.wait();
        }
    }
    result.map(|()| out)
}

fn drive(
    runner: &Runner,
    indices: &[usize],
    stop: &AtomicBool,
    on: &mut dyn FnMut(Event),
    out: &mut Outcome,
    active: &mut Vec<Active>,
) -> Result<()> {
    let cfg = runner.cfg;
    let mut queue = indices.iter().copied();
    loop {
        let stopping = stop.load(Ordering::Relaxed);
        if stopping {
            for a in active.iter_mut().filter(|a| !a.signalled) {
                terminate(&a.child);
                a.signalled = true;
            }
        }
        while !stopping && active.len() < cfg.jobs.max(1) {
            let Some(i) = queue.next() else { break };
            if let Some(a) = runner.start(i, on, out)? {
                active.push(a);
            }
        }
        if active.is_empty() && (stopping || queue.len() == 0) {
            return Ok(());
        }
        let mut k = 0;
        while k < active.len() {
            let a = &mut active[k];
            let exited = a
                .child
                .try_wait()
                .map_err(|e| SweepError::io(&cfg.exe, e))?;
            let Some(exit) = exited else {
                k += 1;
                continue;
            };
            let stopping = stop.load(Ordering::Relaxed);
            if runner.step_ended(a, exit.code(), stopping)? {
                let a = active.swap_remove(k);
                match a.status.state {
                    RunState::Done => out.done += 1,
                    RunState::Failed => out.failed += 1,
                    _ => out.interrupted += 1,
                }
                let run = runner.run(a.index);
                on(Event::Ended {
                    run,
                    status: &a.status,
                    log: &runner.layout.log(&run.name),
                });
            } else {
                k += 1;
            }
        }
        std::thread::sleep(POLL);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn threads_are_shared_evenly_and_never_zero() {
        assert_eq!(threads_per_job(16, 4), 4);
        assert_eq!(threads_per_job(2, 1), 2);
        assert_eq!(threads_per_job(2, 4), 1);
        assert_eq!(threads_per_job(7, 2), 3);
        assert_eq!(threads_per_job(8, 0), 8);
    }
}
