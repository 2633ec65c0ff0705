//! The state of one run and what a sweep does with it. Each run's state lives in its own file
//! (`.sweep/state/<run>.json`), written atomically only by the process that holds the run's
//! lock, so concurrent Slurm array tasks never overwrite each other's updates; the manifest is
//! rebuilt from these files.
//!
//! States: `pending` (never started), `running` (a process holds the run's lock; found without
//! a holder, the process died and the run counts as interrupted), `interrupted` (stopped by a
//! signal or a crash; resumes from its last checkpoint), `done` (every step exited 0),
//! `failed` (a step exited non-zero; re-run only with `--retry-failed`).

use serde::{Deserialize, Serialize};

/// Where a run stands.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum RunState {
    /// Never started.
    #[default]
    Pending,
    /// A process is (or was, if it died) working on it.
    Running,
    /// Stopped before its end; resumable.
    Interrupted,
    /// Finished: every step exited 0.
    Done,
    /// A step exited non-zero.
    Failed,
}

impl RunState {
    /// The lower-case name used in the manifest and in messages.
    pub fn name(self) -> &'static str {
        match self {
            RunState::Pending => "pending",
            RunState::Running => "running",
            RunState::Interrupted => "interrupted",
            RunState::Done => "done",
            RunState::Failed => "failed",
        }
    }
}

/// The recorded state of one run.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct RunStatus {
    /// Where it stands.
    pub state: RunState,
    /// Exit code of the last step that ran (`None`: not started, or killed by a signal).
    pub exit_code: Option<i32>,
    /// The step that failed or was interrupted.
    pub step: Option<String>,
    /// Steps finished so far (an interrupted run resumes at the next one).
    pub steps_done: usize,
    /// Wall time of all attempts together, seconds.
    pub wall_s: f64,
    /// How many times the run was started.
    pub attempts: u32,
    /// Host and pid of the last process that ran it.
    pub host: Option<String>,
    /// Process id of that process.
    pub pid: Option<u32>,
}

/// What a sweep does with a run.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Action {
    /// Finished: nothing to do.
    SkipDone,
    /// Failed before, and `--retry-failed` was not given.
    SkipFailed,
    /// Another live process holds the run.
    SkipBusy,
    /// Start from the first step.
    Start,
    /// Continue an interrupted run from its first unfinished step (`train --resume`).
    Resume,
    /// Run a failed run again from its failed step (`--retry-failed`).
    Retry,
}

/// The action for a run in `status`; `locked`: another process holds its lock now.
pub fn decide(status: &RunStatus, locked: bool, retry_failed: bool) -> Action {
    if locked {
        return Action::SkipBusy;
    }
    match status.state {
        RunState::Done => Action::SkipDone,
        RunState::Failed if retry_failed => Action::Retry,
        RunState::Failed => Action::SkipFailed,
        RunState::Pending if status.attempts == 0 => Action::Start,
        // `running` without a lock holder: that process died.
        RunState::Pending | RunState::Running | RunState::Interrupted => Action::Resume,
    }
}

/// How a step's exit maps to the run's next state: `code` is the exit code (`None`: killed by
/// a signal), `stopping`: the sweep was asked to stop. 130 is train's "interrupted, checkpoint
/// saved" status.
pub fn after_step(code: Option<i32>, stopping: bool) -> Option<RunState> {
    match code {
        Some(0) => None,
        Some(130) => Some(RunState::Interrupted),
        _ if stopping => Some(RunState::Interrupted),
        None => Some(RunState::Interrupted),
        Some(_) => Some(RunState::Failed),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn st(state: RunState, attempts: u32) -> RunStatus {
        RunStatus {
            state,
            attempts,
            ..Default::default()
        }
    }

    #[test]
    fn finished_runs_are_skipped_and_failed_ones_retried_only_when_asked() {
        assert_eq!(
            decide(&st(RunState::Done, 1), false, true),
            Action::SkipDone
        );
        assert_eq!(
            decide(&st(RunState::Failed, 1), false, false),
            Action::SkipFailed
        );
        assert_eq!(decide(&st(RunState::Failed, 1), false, true), Action::Retry);
        assert_eq!(
            decide(&st(RunState::Pending, 0), false, false),
            Action::Start
        );
    }

    #[test]
    fn interrupted_and_stale_running_runs_resume_and_live_ones_are_left_alone() {
        assert_eq!(
            decide(&st(RunState::Interrupted, 1), false, false),
            Action::Resume
        );
        assert_eq!(
            decide(&st(RunState::Running, 1), false, false),
            Action::Resume
        );
        assert_eq!(
            decide(&st(RunState::Running, 1), true, false),
            Action::SkipBusy
        );
        assert_eq!(
            decide(&st(RunState::Done, 1), true, false),
            Action::SkipBusy
        );
    }

    #[test]
    fn exit_codes_map_to_states() {
        assert_eq!(after_step(Some(0), false), None);
        assert_eq!(
            after_step(Some(0), true),
            None,
            "a step that finished counts"
        );
        assert_eq!(after_step(Some(130), false), Some(RunState::Interrupted));
        assert_eq!(after_step(Some(1), false), Some(RunState::Failed));
        assert_eq!(after_step(Some(1), true), Some(RunState::Interrupted));
        assert_eq!(after_step(None, false), Some(RunState::Interrupted));
    }

    #[test]
    fn state_files_round_trip() {
        let s = RunStatus {
            state: RunState::Failed,
            exit_code: Some(1),
            step: Some("eval".into()),
            steps_done: 1,
            wall_s: 2.5,
            attempts: 2,
            host: Some("h".into()),
            pid: Some(7),
        };
        let text = serde_json::to_string(&s).unwrap();
        assert!(text.contains("\"state\":\"failed\""), "{text}");
        assert_eq!(serde_json::from_str::<RunStatus>(&text).unwrap(), s);
    }
}
