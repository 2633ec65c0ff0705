//! One episode's dynamics: the multi-UAV POMDP of the paper on one [`Instance`]. The batched
//! environment (`batch.rs`) owns many of these and lays their outputs into flat buffers; the
//! observation, state and avail writers (in `obs.rs`) fill caller-provided slices, so stepping
//! allocates nothing.
//!
//! Step semantics (all UAVs move simultaneously):
//! - a finished UAV (at its target) ignores its action and stays, still occupying its voxel;
//! - the joint move is checked with [`crate::rules::check_transition`]; with
//!   `terminate_on_collision` a collision ends the episode (terminal, no bootstrap); otherwise the
//!   moves of the UAVs involved are cancelled (repeatedly, until the configuration is legal)
//!   and the episode continues, but it can no longer succeed;
//! - a UAV not involved in a collision that lands on its target has arrived;
//! - the episode terminates when every UAV has arrived (success, or failure if a collision
//!   happened earlier) and is truncated (not terminal) at `max_steps` or when a UAV's flight
//!   distance exceeds `d_lmax`;
//! - once ended, further steps change nothing and return zero reward.

use std::sync::Arc;

use crate::astar::AstarSearcher;
use crate::config::{EnvConfig, ShapingDistance};
use crate::error::EnvError;
use crate::grid::{Action, Grid, Pos};
use crate::obs::ObsLayout;
use crate::parked::block_new_arrivals;
use crate::ref_path::RefPath;
use crate::reward::{reward_terms, RewardTerms, StepMeasures};
use crate::rules::{check_transition, Collision};
use crate::trajectory::Outcome;
use crate::world::Instance;

/// `last_action` value before the first step.
pub(crate) const NO_ACTION: u8 = u8::MAX;

/// What one step produced.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct StepInfo {
    /// Each reward term.
    pub terms: RewardTerms,
    /// Sum of the terms.
    pub reward: f32,
    /// True terminal state (success, collision with termination, all arrived): no bootstrap.
    pub terminated: bool,
    /// Time or flight-distance limit: bootstrap from the final observation.
    pub truncated: bool,
    /// Collisions found in this step.
    pub collisions: usize,
}

/// Summary of a finished episode.
#[derive(Clone, Debug, PartialEq)]
pub struct EpisodeStats {
    /// Which environment of the batch it ran in.
    pub env: usize,
    /// Undiscounted sum of team rewards.
    pub episode_return: f32,
    /// How it ended.
    pub outcome: Outcome,
    /// Steps taken (episode length T).
    pub steps: usize,
    /// Flight distance per UAV (moves, in voxels).
    pub path_lengths: Vec<f32>,
    /// UAVs at their targets at the end.
    pub arrived: usize,
    /// Seed of the instance, when it was generated.
    pub instance_seed: Option<u64>,
}

/// One environment: an instance and the dynamic state of its current episode.
#[derive(Clone, Debug)]
pub struct Env {
    pub(crate) cfg: EnvConfig,
    pub(crate) layout: ObsLayout,
    pub(crate) inst: Arc<Instance>,
    pub(crate) pos: Vec<Pos>,
    prev: Vec<Pos>,
    pub(crate) arrived: Vec<bool>,
    involved: Vec<bool>,
    was_arrived: Vec<bool>,
    pub(crate) last_action: Vec<u8>,
    pub(crate) flight: Vec<f32>,
    pub(crate) t: usize,
    collided: bool,
    terminated: bool,
    truncated: bool,
    ret: f32,
    collisions: Vec<Collision>,
    record: bool,
    traj: Vec<Vec<Pos>>,
    min_obstacle_seen: f32,
    min_uav_seen: f32,
    /// [`Env::team_distance`] of the current positions (the next step's d_g before).
    d_g: f32,
    /// The reference path each UAV's prior reads: the instance's A* path, re-planned from the
    /// UAV's voxel when it is lost or off it ([`crate::PriorConfig::replan_when_lost`],
    /// [`crate::PriorConfig::replan_off_path`]).
    pub(crate) paths: Vec<RefPath>,
    /// Re-plans in the current episode, summed over the UAVs.
    replans: usize,
    /// A* buffers for re-planning (`None` unless re-planning is on).
    searcher: Option<AstarSearcher>,
    /// The instance's grid with every parked UAV's voxel blocked
    /// ([`EnvConfig::parked_as_obstacles`]; `None` when it is off).
    pub(crate) parked: Option<Grid>,
    /// UAVs parked in the current episode.
    n_parked: usize,
}

impl Env {
    /// An environment on `inst`, reset to its start. With `record`, positions are kept for
    /// [`Env::episode_trajectory`].
    pub fn new(cfg: &EnvConfig, inst: Arc<Instance>, record: bool) -> Result<Self, EnvError> {
        cfg.validate()?;
        let n = inst.n_uavs();
        if n == 0 {
            return Err(EnvError::config(
                "scenario",
                "an instance needs at least one UAV",
            ));
        }
        let layout = ObsLayout::of(cfg, n);
        let inst_dims = inst.dims();
        let parked = cfg.parked_as_obstacles.then(|| inst.grid.clone());
        let mut env = Self {
            cfg: cfg.clone(),
            layout,
            inst,
            pos: vec![Pos::default(); n],
            prev: vec![Pos::default(); n],
            arrived: vec![false; n],
            involved: vec![false; n],
            was_arrived: vec![false; n],
            last_action: vec![NO_ACTION; n],
            flight: vec![0.0; n],
            t: 0,
            collided: false,
            terminated: false,
            truncated: false,
            ret: 0.0,
            collisions: Vec::new(),
            record,
            traj: vec![Vec::new(); n],
            min_obstacle_seen: f32::INFINITY,
            min_uav_seen: f32::INFINITY,
            d_g: 0.0,
            paths: vec![RefPath::default(); n],
            replans: 0,
            searcher: (cfg.prior.enabled
                && (cfg.prior.replan_when_lost
                    || cfg.prior.replan_off_path
                    || cfg.parked_as_obstacles))
                .then(|| AstarSearcher::new(inst_dims)),
            parked,
            n_parked: 0,
        };
        env.reset(None)?;
        Ok(env)
    }

    /// Starts a new episode, on `inst` when given (it must have the same number of UAVs).
    pub fn reset(&mut self, inst: Option<Arc<Instance>>) -> Result<(), EnvError> {
        if let Some(i) = inst {
            if i.n_uavs() != self.layout.n_agents {
                return Err(EnvError::LengthMismatch {
                    what: "UAVs of the new instance",
                    expected: self.layout.n_agents,
                    got: i.n_uavs(),
                });
            }
            self.inst = i;
        }
        let sc = &self.inst.scenario;
        self.pos.copy_from_slice(&sc.starts);
        self.prev.copy_from_slice(&sc.starts);
        for i in 0..self.pos.len() {
            self.arrived[i] = sc.starts[i] == sc.targets[i];
        }
        self.last_action.fill(NO_ACTION);
        self.flight.fill(0.0);
        self.t = 0;
        self.collided = false;
        self.terminated = false;
        self.truncated = false;
        self.ret = 0.0;
        for tr in &mut self.traj {
            tr.clear();
        }
        if self.record {
            for (tr, &p) in self.traj.iter_mut().zip(&self.pos) {
                tr.push(p);
            }
        }
        self.min_obstacle_seen = f32::INFINITY;
        self.min_uav_seen = f32::INFINITY;
        let dims = self.inst.dims();
        for (i, (path, reference)) in self.paths.iter_mut().zip(&self.inst.ref_paths).enumerate() {
            path.set(reference, self.inst.target_field(i), dims);
        }
        self.replans = 0;
        self.n_parked = 0;
        if let Some(parked) = self.parked.as_mut() {
            parked.clone_from(&self.inst.grid);
            self.was_arrived.fill(false);
            // UAVs that start on their targets are parked from the start.
            if block_new_arrivals(parked, &self.pos, &self.arrived, &self.was_arrived) {
                self.n_parked = self.arrived.iter().filter(|&&a| a).count();
            }
        }
        if self.n_parked > 0 {
            self.replan_paths(true);
        }
        self.track_safety();
        self.d_g = self.team_distance();
        Ok(())
    }

    /// Observation and state layout.
    pub fn layout(&self) -> &ObsLayout {
        &self.layout
    }

    /// The instance of the current episode.
    pub fn instance(&self) -> &Arc<Instance> {
        &self.inst
    }

    /// Current positions, one per UAV.
    pub fn positions(&self) -> &[Pos] {
        &self.pos
    }

    /// Which UAVs are at their targets.
    pub fn arrived(&self) -> &[bool] {
        &self.arrived
    }

    /// Steps taken in the current episode.
    pub fn t(&self) -> usize {
        self.t
    }

    /// Whether the episode has terminated or been truncated.
    pub fn is_done(&self) -> bool {
        self.terminated || self.truncated
    }

    /// The reference path UAV `i`'s prior currently reads (the instance's A* path unless it
    /// was re-planned).
    pub fn reference_path(&self, i: usize) -> &[Pos] {
        self.paths[i].nodes()
    }

    /// Reference paths re-planned so far in this episode, summed over the UAVs.
    pub fn replans(&self) -> usize {
        self.replans
    }

    /// Collisions of the last step.
    pub fn last_collisions(&self) -> &[Collision] {
        &self.collisions
    }

    /// d_g, the team-average distance to the targets that Φ reads
    /// ([`RewardConfig::shaping_distance`](crate::RewardConfig)). A geodesic distance is
    /// undefined off the grid or inside an obstacle (a collision the step ends with); there it
    /// counts as one move more than the position the UAV came from.
    fn team_distance(&self) -> f32 {
        let sc = &self.inst.scenario;
        let s: f32 = match self.cfg.reward.shaping_distance {
            ShapingDistance::Euclidean => self
                .pos
                .iter()
                .zip(&sc.targets)
                .map(|(p, t)| p.dist(*t))
                .sum(),
            ShapingDistance::Geodesic => (0..self.pos.len())
                .map(|i| {
                    let d = self
                        .inst
                        .geodesic_to_target(i, self.pos[i])
                        .or_else(|| self.inst.geodesic_to_target(i, self.prev[i]).map(|d| d + 1));
                    d.map_or_else(|| self.pos[i].dist(sc.targets[i]), |d| d as f32)
                })
                .sum(),
        };
        s / self.pos.len() as f32
    }

    /// Validates a joint action without changing anything.
    pub fn check_actions(&self, actions: &[u8], env_index: usize) -> Result<(), EnvError> {
        if actions.len() != self.pos.len() {
            return Err(EnvError::LengthMismatch {
                what: "actions",
                expected: self.pos.len(),
                got: actions.len(),
            });
        }
        if let Some((agent, &index)) = actions
            .iter()
            .enumerate()
            .find(|(_, &a)| a as usize >= Action::COUNT)
        {
            return Err(EnvError::BadAction {
                env: env_index,
                agent,
                index,
            });
        }
        Ok(())
    }

    /// One simultaneous step with action indices `actions[i]` (0..7, [`Action`] order).
    pub fn step(&mut self, actions: &[u8]) -> Result<StepInfo, EnvError> {
        self.check_actions(actions, 0)?;
        if self.is_done() {
            return Ok(StepInfo::default());
        }
        let n = self.pos.len();
        // Positions change only here and in `reset`, which both leave `d_g` current.
        let d_g_before = self.d_g;
        debug_assert_eq!(d_g_before.to_bits(), self.team_distance().to_bits());
        self.prev.copy_from_slice(&self.pos);
        self.was_arrived.copy_from_slice(&self.arrived);
        for i in 0..n {
            let a = if self.arrived[i] {
                Action::Stay
            } else {
                Action::from_index(actions[i] as usize).expect("checked")
            };
            self.last_action[i] = a as u8;
            self.pos[i] = self.prev[i].step(a);
        }
        self.collisions.clear();
        let grid = &self.inst.grid;
        check_transition(
            grid,
            &self.prev,
            &self.pos,
            self.cfg.d_min,
            self.t + 1,
            &mut self.collisions,
        );
        let collision = !self.collisions.is_empty();
        let n_collisions = self.collisions.len();
        self.involved.fill(false);
        for c in &self.collisions {
            self.involved[c.uav] = true;
            if let Some(o) = c.other {
                self.involved[o] = true;
            }
        }
        if collision && !self.cfg.terminate_on_collision {
            self.cancel_colliding_moves();
        }
        let sc = &self.inst.scenario;
        let mut arrivals = 0;
        for i in 0..n {
            if self.pos[i] != self.prev[i] {
                self.flight[i] += 1.0;
            }
            if !self.arrived[i] && !self.involved[i] && self.pos[i] == sc.targets[i] {
                self.arrived[i] = true;
                arrivals += 1;
            }
        }
        self.t += 1;
        self.collided |= collision;
        let all_arrived = self.arrived.iter().all(|&a| a);
        // Safety measures over the UAVs that were flying during this step.
        let df = &self.inst.distance;
        let mut min_o = f32::INFINITY;
        let mut min_u2 = i64::MAX;
        for i in 0..n {
            if self.was_arrived[i] {
                continue;
            }
            min_o = min_o.min(df.get(self.pos[i]));
            for j in 0..n {
                if j != i {
                    min_u2 = min_u2.min(self.pos[i].dist2(self.pos[j]));
                }
            }
        }
        let min_u = if min_u2 == i64::MAX {
            f32::INFINITY
        } else {
            (min_u2 as f32).sqrt()
        };
        self.d_g = self.team_distance();
        let m = StepMeasures {
            d_g_before,
            d_g_after: self.d_g,
            n_uavs: n,
            min_obstacle_dist: min_o,
            min_uav_dist: min_u,
            arrivals,
            success: all_arrived && !self.collided,
            collision,
            flying: self.was_arrived.iter().filter(|&&a| !a).count(),
        };
        let terms = reward_terms(&self.cfg.reward, &m);
        let reward = terms.total();
        self.ret += reward;
        self.terminated = all_arrived || (collision && self.cfg.terminate_on_collision);
        let over_distance = self
            .cfg
            .d_lmax
            .is_some_and(|l| self.flight.iter().any(|&f| f > l));
        self.truncated = !self.terminated && (self.t >= self.cfg.max_steps || over_distance);
        let newly_parked = match self.parked.as_mut() {
            Some(parked) if arrivals > 0 => {
                block_new_arrivals(parked, &self.pos, &self.arrived, &self.was_arrived)
            }
            _ => false,
        };
        if newly_parked {
            self.n_parked += arrivals;
        }
        self.replan_paths(newly_parked);
        if self.record {
            for (tr, &p) in self.traj.iter_mut().zip(&self.pos) {
                tr.push(p);
            }
        }
        self.track_safety();
        Ok(StepInfo {
            terms,
            reward,
            terminated: self.terminated,
            truncated: self.truncated,
            collisions: n_collisions,
        })
    }

    /// Non-terminating collisions: put the UAVs involved back where they were, until the joint
    /// configuration is legal (the previous one was, so this ends within N rounds).
    fn cancel_colliding_moves(&mut self) {
        let mut scratch = Vec::new();
        for _ in 0..=self.pos.len() {
            let mut changed = false;
            for c in &self.collisions {
                for u in std::iter::once(c.uav).chain(c.other) {
                    if self.pos[u] != self.prev[u] {
                        self.pos[u] = self.prev[u];
                        changed = true;
                    }
                }
            }
            scratch.clear();
            check_transition(
                &self.inst.grid,
                &self.prev,
                &self.pos,
                self.cfg.d_min,
                self.t + 1,
                &mut scratch,
            );
            std::mem::swap(&mut scratch, &mut self.collisions);
            if self.collisions.is_empty() || !changed {
                break;
            }
        }
    }

    fn track_safety(&mut self) {
        let n = self.pos.len();
        let mut min2 = i64::MAX;
        for i in 0..n {
            self.min_obstacle_seen = self
                .min_obstacle_seen
                .min(self.inst.distance.get(self.pos[i]));
            for j in i + 1..n {
                min2 = min2.min(self.pos[i].dist2(self.pos[j]));
            }
        }
        if min2 != i64::MAX {
            self.min_uav_seen = self.min_uav_seen.min((min2 as f32).sqrt());
        }
    }
}

mod record;
mod replan;
#[cfg(test)]
mod tests;
