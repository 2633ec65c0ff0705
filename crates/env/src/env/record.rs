//! What an episode leaves behind: its outcome, its statistics and its recorded trajectory.

use super::{Env, EpisodeStats};
use crate::trajectory::{ClaimedMetrics, EpisodeTrajectory, Outcome};

impl Env {
    /// The outcome so far: `None` while running.
    pub fn outcome(&self) -> Option<Outcome> {
        if self.collided && self.is_done() {
            Some(Outcome::Collision)
        } else if self.terminated {
            Some(Outcome::Success)
        } else if self.truncated {
            Some(Outcome::Timeout)
        } else {
            None
        }
    }

    /// Statistics of the current (usually just finished) episode.
    pub fn stats(&self, env: usize) -> EpisodeStats {
        EpisodeStats {
            env,
            episode_return: self.ret,
            outcome: self.outcome().unwrap_or(Outcome::Timeout),
            steps: self.t,
            path_lengths: self.flight.clone(),
            arrived: self.arrived.iter().filter(|&&a| a).count(),
            instance_seed: self.inst.seed,
        }
    }

    /// The recorded trajectory (needs `record`), as a trajectory-file episode for instance
    /// `instance`. A running episode is reported as a timeout.
    pub fn episode_trajectory(&self, instance: usize) -> EpisodeTrajectory {
        EpisodeTrajectory {
            instance,
            paths: self
                .traj
                .iter()
                .map(|p| p.iter().map(|q| q.to_array()).collect())
                .collect(),
            outcome: self.outcome().unwrap_or(Outcome::Timeout),
            claimed: Some(ClaimedMetrics {
                steps: self.t,
                path_lengths: self.flight.iter().map(|&f| f as f64).collect(),
                episode_return: Some(self.ret as f64),
                min_obstacle_dist: Some(self.min_obstacle_seen as f64),
                min_uav_dist: self
                    .min_uav_seen
                    .is_finite()
                    .then_some(self.min_uav_seen as f64),
            }),
        }
    }
}
