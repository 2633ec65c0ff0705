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
use crate::config::{EnvConfig, ReplanBy, ShapingDistance};
use crate::descent::descend;
use crate::error::EnvError;
use crate::grid::{Action, Grid, Pos};
use crate::obs::ObsLayout;
use crate::parked::{block_new_arrivals, blocked_ahead};
use crate::prior::{any_visible, on_path};
use crate::reward::{reward_terms, RewardTerms, StepMeasures};
use crate::rules::{check_transition, Collision};
use crate::trajectory::{ClaimedMetrics, EpisodeTrajectory, Outcome};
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
    /// The reference path each UAV's prior reads: the instance's A* path, re-planned from the
    /// UAV's voxel when it is lost or off it ([`crate::PriorConfig::replan_when_lost`],
    /// [`crate::PriorConfig::replan_off_path`]).
    pub(crate) paths: Vec<Vec<Pos>>,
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
            paths: vec![Vec::new(); n],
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
        for (path, reference) in self.paths.iter_mut().zip(&self.inst.ref_paths) {
            path.clear();
            path.extend_from_slice(reference);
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
        &self.paths[i]
    }

    /// Reference paths re-planned so far in this episode, summed over the UAVs.
    pub fn replans(&self) -> usize {
        self.replans
    }

    /// Re-plans the reference path of every flying UAV that is off it
    /// ([`crate::PriorConfig::replan_off_path`]) or sees none of it within r_o
    /// ([`crate::PriorConfig::replan_when_lost`]); positions must be free voxels. With
    /// `parked_changed` (a UAV has just parked, [`EnvConfig::parked_as_obstacles`]) also every
    /// path that crosses a parked UAV ahead of its own; while any UAV is parked, re-plans
    /// search around them first (`parked.rs`).
    fn replan_paths(&mut self, parked_changed: bool) {
        let Some(searcher) = self.searcher.as_mut() else {
            return;
        };
        let inst = &self.inst;
        let prior = &self.cfg.prior;
        let off_path = prior.replan_off_path;
        let replans_stray = prior.replan_when_lost || off_path;
        let parked = self.parked.as_ref().filter(|_| self.n_parked > 0);
        for i in 0..self.pos.len() {
            let p = self.pos[i];
            if self.arrived[i] || !inst.grid.is_free(p) {
                continue;
            }
            let crosses_parked =
                parked_changed && parked.is_some_and(|g| blocked_ahead(g, &self.paths[i], p));
            let keep = !crosses_parked
                && (!replans_stray
                    || if off_path {
                        on_path(&self.paths[i], p)
                    } else {
                        any_visible(&self.paths[i], p, self.cfg.perception_radius)
                    });
            if keep {
                continue;
            }
            let target = inst.scenario.targets[i];
            let mut path = std::mem::take(&mut self.paths[i]);
            let around_parked = parked.is_some_and(|g| {
                searcher.search(
                    g,
                    Some(&inst.distance),
                    p,
                    target,
                    self.cfg.world.astar,
                    &mut path,
                )
            });
            let found = around_parked
                || match prior.replan_by {
                    ReplanBy::Field => descend(&inst.target_fields[i], inst.dims(), p, &mut path),
                    ReplanBy::Astar => searcher.search(
                        &inst.grid,
                        Some(&inst.distance),
                        p,
                        target,
                        self.cfg.world.astar,
                        &mut path,
                    ),
                };
            if found {
                self.replans += 1;
            } else {
                // Cut off from the target (cannot happen from a free voxel of the start's
                // component); keep the old path.
                path.clear();
                path.extend_from_slice(&inst.ref_paths[i]);
            }
            self.paths[i] = path;
        }
    }

    /// Collisions of the last step.
    pub fn last_collisions(&self) -> &[Collision] {
        &self.collisions
    }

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
        let d_g_before = self.team_distance();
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
        let m = StepMeasures {
            d_g_before,
            d_g_after: self.team_distance(),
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

#[cfg(test)]
mod tests {
    use super::*;
    use crate::astar::AstarOptions;
    use crate::grid::{Dims, Grid};
    use crate::scenario::Scenario;

    /// Two UAVs on an empty 6x6x6 grid: 0 goes (1,1,1) → (4,1,1), 1 goes (1,3,1) → (1,3,4).
    fn inst() -> Arc<Instance> {
        let sc = Scenario {
            starts: vec![Pos::new(1, 1, 1), Pos::new(1, 3, 1)],
            targets: vec![Pos::new(4, 1, 1), Pos::new(1, 3, 4)],
        };
        Arc::new(
            Instance::from_parts(Grid::empty(Dims::cube(6)), sc, AstarOptions::default()).unwrap(),
        )
    }

    fn env(cfg: &EnvConfig) -> Env {
        Env::new(cfg, inst(), true).unwrap()
    }

    const PX: u8 = 0;
    const MX: u8 = 1;
    const PY: u8 = 2;
    const PZ: u8 = 4;
    const STAY: u8 = 6;

    #[test]
    fn reaching_targets_succeeds_with_bonuses() {
        let cfg = EnvConfig::default();
        let mut e = env(&cfg);
        let mut last = StepInfo::default();
        for _ in 0..3 {
            last = e.step(&[PX, PZ]).unwrap();
        }
        assert!(last.terminated && !last.truncated);
        assert_eq!(last.terms.arrival, 2.0 * cfg.reward.arrival_bonus);
        assert_eq!(last.terms.success, cfg.reward.success_bonus);
        assert_eq!(e.outcome(), Some(Outcome::Success));
        let st = e.stats(0);
        assert_eq!((st.steps, st.arrived), (3, 2));
        assert_eq!(st.path_lengths, vec![3.0, 3.0]);
        // After the end nothing moves and the reward is zero.
        assert_eq!(e.step(&[MX, MX]).unwrap(), StepInfo::default());
        assert_eq!(e.positions(), &[Pos::new(4, 1, 1), Pos::new(1, 3, 4)]);
        let tr = e.episode_trajectory(5);
        assert_eq!(tr.paths[0].len(), 4);
        assert_eq!(tr.instance, 5);
    }

    #[test]
    fn collision_terminates_or_is_cancelled() {
        let cfg = EnvConfig::default();
        let mut e = env(&cfg);
        // Both UAVs move into (1,2,1).
        let info = e.step(&[PY, 3]).unwrap();
        assert!(info.terminated && info.collisions == 1);
        assert_eq!(info.terms.collision, -cfg.reward.collision_penalty);
        assert_eq!(e.outcome(), Some(Outcome::Collision));

        let soft = EnvConfig {
            terminate_on_collision: false,
            ..EnvConfig::default()
        };
        let mut e = env(&soft);
        let info = e.step(&[PY, 3]).unwrap();
        assert!(!info.terminated && !info.truncated);
        assert_eq!(
            e.positions(),
            &[Pos::new(1, 1, 1), Pos::new(1, 3, 1)],
            "moves cancelled"
        );
        // Both then reach their targets, but after a collision the mission has failed.
        for _ in 0..3 {
            e.step(&[PX, PZ]).unwrap();
        }
        assert!(e.is_done());
        assert_eq!(e.outcome(), Some(Outcome::Collision));
    }

    #[test]
    fn time_and_distance_limits_truncate() {
        let cfg = EnvConfig {
            max_steps: 2,
            ..EnvConfig::default()
        };
        let mut e = env(&cfg);
        assert!(!e.step(&[STAY, STAY]).unwrap().truncated);
        let info = e.step(&[STAY, STAY]).unwrap();
        assert!(info.truncated && !info.terminated);
        assert_eq!(e.outcome(), Some(Outcome::Timeout));
        let cfg = EnvConfig {
            d_lmax: Some(1.5),
            ..EnvConfig::default()
        };
        let mut e = env(&cfg);
        e.step(&[PX, STAY]).unwrap();
        assert!(e.step(&[PX, STAY]).unwrap().truncated);
    }

    #[test]
    fn observation_fields() {
        let cfg = EnvConfig::default();
        let mut e = env(&cfg);
        e.step(&[PX, STAY]).unwrap();
        let l = *e.layout();
        let mut o = vec![f32::NAN; 2 * l.obs_dim];
        e.write_obs(&mut o);
        let a = &o[..l.obs_dim];
        // UAV 0 at (2,1,1) in a 6³ grid: ext = 5.
        assert_eq!(&a[l.pos..l.pos + 3], &[0.4, 0.2, 0.2]);
        assert_eq!(&a[l.target..l.target + 3], &[0.8, 0.2, 0.2]);
        assert_eq!(&a[l.rel_target..l.rel_target + 3], &[0.4, 0.0, 0.0]);
        assert_eq!(a[l.arrived], 0.0);
        // Boundary distance 2 (y = -1 and z = -1 are 2 away): 2/3.
        assert!((a[l.obstacle_dist] - 2.0 / 3.0).abs() < 1e-6);
        // Clearance +x: (3,1,1),(4,1,1),(5,1,1) free → 3/3; −x: (1,1,1),(0,1,1) → 2/3; −y: 1/3.
        assert_eq!(a[l.clearance], 1.0);
        assert!((a[l.clearance + 1] - 2.0 / 3.0).abs() < 1e-6);
        assert!((a[l.clearance + 3] - 1.0 / 3.0).abs() < 1e-6);
        // UAV 1 at (1,3,1): offset (−1, 2, 0), distance √5 ≤ 3: visible.
        let other = &a[l.others..l.others + 5];
        assert_eq!(other[0], 1.0);
        assert_eq!(&other[1..4], &[-1.0 / 3.0, 2.0 / 3.0, 0.0]);
        assert!((other[4] - 5f32.sqrt() / 3.0).abs() < 1e-6);
        assert_eq!(&a[l.agent_id..l.agent_id + 2], &[1.0, 0.0]);
        assert_eq!(a[l.last_action + PX as usize], 1.0);
        assert_eq!(a[l.last_action..l.last_action + 7].iter().sum::<f32>(), 1.0);
        // Prior: first node ahead is (3,1,1); mask set.
        assert_eq!(&a[l.prior..l.prior + 3], &[1.0 / 3.0, 0.0, 0.0]);
        assert_eq!(a[l.prior + 4], 1.0);
        assert!(o.iter().all(|v| v.is_finite()));
        let mut s = vec![f32::NAN; l.state_dim];
        e.write_state(&mut s);
        assert!(s.iter().all(|v| v.is_finite()));
        assert_eq!(s[l.state_dim - 1], 1.0 / 200.0);
        // No-Prior: shorter observation, same leading fields.
        let np = EnvConfig {
            prior: crate::config::PriorConfig {
                enabled: false,
                ..Default::default()
            },
            ..EnvConfig::default()
        };
        let e2 = Env::new(&np, inst(), false).unwrap();
        // Without the prior both the K entries and the move hint go.
        assert_eq!(e2.layout().obs_dim, l.obs_dim - 5 * 8 - 6);
    }

    #[test]
    fn avail_masks() {
        let mut e = env(&EnvConfig::default());
        let mut av = vec![0.0; 14];
        e.write_avail(&mut av);
        assert!(av.iter().all(|&v| v == 1.0));
        let cfg = EnvConfig {
            mask_blocked_moves: true,
            ..EnvConfig::default()
        };
        let mut e2 = Env::new(&cfg, inst(), false).unwrap();
        e2.step(&[MX, STAY]).unwrap();
        e2.write_avail(&mut av);
        assert_eq!(av[MX as usize], 0.0, "x = 0 face");
        for _ in 0..3 {
            e.step(&[PX, STAY]).unwrap();
        }
        e.write_avail(&mut av);
        assert_eq!(
            &av[..7],
            &[0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 1.0],
            "arrived UAV can only stay"
        );
        assert!(e.step(&[9, 0]).is_err());
        assert!(e.step(&[0]).is_err());
    }

    #[test]
    fn swap_and_finished_uav_in_the_way_are_collisions() {
        let cfg = EnvConfig::default();
        // Swap: UAV 0 at (1,1,1), UAV 1 moved next to it at (1,2,1), then they exchange.
        let mut e = env(&cfg);
        e.step(&[STAY, 3]).unwrap();
        let info = e.step(&[PY, 3]).unwrap();
        assert!(info.terminated);
        assert_eq!(
            e.last_collisions()[0].kind,
            crate::rules::CollisionKind::Swap
        );
        // UAV 0 finishes at (4,1,1); UAV 1 then flies into that voxel.
        let sc = Scenario {
            starts: vec![Pos::new(3, 1, 1), Pos::new(4, 3, 1)],
            targets: vec![Pos::new(4, 1, 1), Pos::new(4, 0, 1)],
        };
        let inst = Arc::new(
            Instance::from_parts(Grid::empty(Dims::cube(6)), sc, AstarOptions::default()).unwrap(),
        );
        let mut e = Env::new(&cfg, inst, false).unwrap();
        let info = e.step(&[PX, 3]).unwrap();
        assert_eq!(info.terms.arrival, cfg.reward.arrival_bonus);
        assert!(e.arrived()[0] && !info.terminated);
        // UAV 0's action is ignored (it stays); UAV 1 moves −y into (4,1,1).
        let info = e.step(&[MX, 3]).unwrap();
        assert!(info.terminated);
        assert_eq!(e.positions()[0], Pos::new(4, 1, 1));
        assert_eq!(
            e.last_collisions()[0].kind,
            crate::rules::CollisionKind::SameVoxel
        );
        assert_eq!(e.outcome(), Some(Outcome::Collision));
    }

    #[test]
    fn leaving_the_grid_gives_a_finite_blind_observation() {
        let cfg = EnvConfig::default();
        let mut e = env(&cfg);
        e.step(&[MX, STAY]).unwrap();
        assert!(e.step(&[MX, STAY]).unwrap().terminated);
        assert_eq!(e.positions()[0], Pos::new(-1, 1, 1));
        let l = *e.layout();
        let mut o = vec![f32::NAN; 2 * l.obs_dim];
        e.write_obs(&mut o);
        assert!(o.iter().all(|v| v.is_finite()));
        assert_eq!(o[l.obstacle_dist], 0.0);
        assert!(o[l.clearance..l.clearance + 6].iter().all(|&c| c == 0.0));
        let mut s = vec![f32::NAN; l.state_dim];
        e.write_state(&mut s);
        assert!(s.iter().all(|v| v.is_finite()));
    }

    /// A wall at x = 2 (open only at y = 4) between a UAV at (1,1,1) and its target (3,1,1):
    /// the straight line is 2 voxels, the route around the wall 8 moves.
    fn walled() -> Arc<Instance> {
        let d = Dims::cube(6);
        let mut g = Grid::empty(d);
        for y in 0..4 {
            for z in 0..6 {
                g.set_blocked(Pos::new(2, y, z), true);
            }
        }
        for y in 5..6 {
            for z in 0..6 {
                g.set_blocked(Pos::new(2, y, z), true);
            }
        }
        let sc = Scenario {
            starts: vec![Pos::new(1, 1, 1)],
            targets: vec![Pos::new(3, 1, 1)],
        };
        Arc::new(Instance::from_parts(g, sc, AstarOptions::default()).unwrap())
    }

    #[test]
    fn geodesic_shaping_pays_every_move_of_the_detour() {
        let mut cfg = EnvConfig::default();
        cfg.world.scenario.n_uavs = 1;
        cfg.reward.shaping_distance = ShapingDistance::Geodesic;
        cfg.reward.gamma = 1.0;
        let mut e = Env::new(&cfg, walled(), true).unwrap();
        assert_eq!(
            e.instance().geodesic_to_target(0, Pos::new(1, 1, 1)),
            Some(8)
        );
        assert_eq!(e.instance().geodesic_to_target(0, Pos::new(2, 1, 1)), None);
        assert_eq!(e.instance().geodesic_to_target(0, Pos::new(-1, 1, 1)), None);
        // The detour: +y three times, +x twice through the gap, −y three times.
        let route = [PY, PY, PY, PX, PX, 3, 3, 3];
        for (k, &a) in route.iter().enumerate() {
            let info = e.step(&[a]).unwrap();
            // γ = 1: each move along the shortest route pays exactly one voxel.
            assert!(
                (info.terms.shaping - 1.0).abs() < 1e-6,
                "move {k}: {:?}",
                info.terms
            );
        }
        assert_eq!(e.outcome(), Some(Outcome::Success));
        // Euclidean shaping charges the first detour move (it goes away from the target).
        cfg.reward.shaping_distance = ShapingDistance::Euclidean;
        let mut e = Env::new(&cfg, walled(), true).unwrap();
        assert!(e.step(&[PY]).unwrap().terms.shaping < 0.0);
        // Flying into the wall under geodesic shaping: one move worse than where it came from.
        cfg.reward.shaping_distance = ShapingDistance::Geodesic;
        let mut e = Env::new(&cfg, walled(), true).unwrap();
        let info = e.step(&[PX]).unwrap();
        assert!(info.terminated && info.terms.collision < 0.0);
        assert!((info.terms.shaping + 1.0).abs() < 1e-6, "{:?}", info.terms);
    }

    #[test]
    fn a_path_left_is_replanned_from_the_uav_voxel() {
        // A wall at x = 5 with one gap at (5, 1, 1): the path along y = 1 runs through it.
        let mut g = Grid::empty(Dims::cube(10));
        for y in 0..10 {
            for z in 0..10 {
                if (y, z) != (1, 1) {
                    g.set_blocked(Pos::new(5, y, z), true);
                }
            }
        }
        let sc = Scenario {
            starts: vec![Pos::new(3, 1, 1)],
            targets: vec![Pos::new(8, 1, 1)],
        };
        let inst = Arc::new(Instance::from_parts(g, sc, AstarOptions::default()).unwrap());
        let mut cfg = EnvConfig::default();
        cfg.world.scenario.n_uavs = 1;
        assert!(cfg.prior.replan_off_path);
        let mut e = Env::new(&cfg, inst.clone(), false).unwrap();
        let l = *e.layout();
        let mut o = vec![0.0; l.obs_dim];
        let hint = |o: &[f32]| o[l.prior_move..l.prior_move + 6].to_vec();
        // On the path: no re-plan, the hint is the path's move (+x).
        e.step(&[PX]).unwrap();
        e.write_obs(&mut o);
        assert_eq!(
            (e.replans(), hint(&o)),
            (0, vec![1.0, 0.0, 0.0, 0.0, 0.0, 0.0])
        );
        // One step up, off the path: re-planned from (4, 1, 2); the new route's first move is
        // back down to the gap (−z).
        e.step(&[PZ]).unwrap();
        e.write_obs(&mut o);
        assert_eq!(e.replans(), 1);
        assert_eq!(e.reference_path(0).first(), Some(&Pos::new(4, 1, 2)));
        assert_eq!(e.reference_path(0).last(), Some(&Pos::new(8, 1, 1)));
        assert_eq!(hint(&o), vec![0.0, 0.0, 0.0, 0.0, 0.0, 1.0]);
        // Following the new path re-plans nothing more.
        e.step(&[5]).unwrap(); // −z
        e.step(&[PX]).unwrap();
        assert_eq!(e.replans(), 1);
        // Without the option a step off the path keeps the offline path (it is still in view).
        cfg.prior.replan_off_path = false;
        let mut e = Env::new(&cfg, inst.clone(), false).unwrap();
        e.step(&[PZ]).unwrap();
        assert_eq!(e.replans(), 0);
        assert_eq!(e.reference_path(0), inst.ref_paths[0].as_slice());
    }

    #[test]
    fn field_and_astar_replanning_both_hold_shortest_paths() {
        use rand::{Rng, SeedableRng};
        let world = crate::world::WorldConfig::cube(20);
        for seed in 1..4u64 {
            let inst = Arc::new(crate::world::make_instance(&world, seed).unwrap());
            let mut envs = [ReplanBy::Field, ReplanBy::Astar].map(|by| {
                let mut cfg = EnvConfig::default();
                cfg.prior.replan_by = by;
                Env::new(&cfg, inst.clone(), false).unwrap()
            });
            let n = inst.n_uavs();
            let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
            let mut actions = vec![STAY; n];
            for _ in 0..60 {
                if envs[0].is_done() {
                    break;
                }
                actions.iter_mut().for_each(|a| *a = rng.gen_range(0..7));
                for e in &mut envs {
                    e.step(&actions).unwrap();
                }
                // Paths do not steer the dynamics; each held path is a shortest one from its
                // first node (the UAV's voxel when it was re-planned) to the target.
                assert_eq!(envs[0].positions(), envs[1].positions());
                for e in &envs {
                    for i in 0..n {
                        let path = e.reference_path(i);
                        let first = inst.geodesic_to_target(i, path[0]).unwrap();
                        assert_eq!(path.len() as u32, first + 1, "seed {seed} uav {i}");
                        assert_eq!(path.last(), Some(&inst.scenario.targets[i]));
                    }
                }
            }
            for e in &envs {
                assert!(
                    e.replans() > 0,
                    "seed {seed}: random moves re-planned nothing"
                );
            }
        }
    }

    #[test]
    fn a_lost_reference_path_is_replanned_only_when_asked() {
        let sc = Scenario {
            starts: vec![Pos::new(1, 1, 1)],
            targets: vec![Pos::new(10, 1, 1)],
        };
        let inst = Arc::new(
            Instance::from_parts(Grid::empty(Dims::cube(12)), sc, AstarOptions::default()).unwrap(),
        );
        for replan in [false, true] {
            let mut cfg = EnvConfig::default();
            cfg.world.scenario.n_uavs = 1;
            cfg.prior.replan_when_lost = replan;
            cfg.prior.replan_off_path = false;
            let mut e = Env::new(&cfg, inst.clone(), false).unwrap();
            let l = *e.layout();
            let mut o = vec![0.0; l.obs_dim];
            // Three moves up keep the path (distance 3 = r_o) in view, the fourth loses it.
            for k in 0..4 {
                e.step(&[PZ]).unwrap();
                e.write_obs(&mut o);
                let visible = o[l.prior + 4] == 1.0;
                let lost = k == 3;
                assert_eq!(visible, !lost || replan, "replan {replan}, move {k}");
            }
            assert_eq!(e.replans(), usize::from(replan));
            let path = e.reference_path(0);
            if replan {
                assert_eq!(path.first(), Some(&Pos::new(1, 1, 5)));
                assert_eq!(path.last(), Some(&Pos::new(10, 1, 1)));
                assert_eq!(path.len(), 9 + 4 + 1);
            } else {
                assert_eq!(path, inst.ref_paths[0].as_slice());
            }
            // A new episode starts from the offline path again.
            e.reset(None).unwrap();
            assert_eq!(e.reference_path(0), inst.ref_paths[0].as_slice());
            assert_eq!(e.replans(), 0);
        }
    }

    #[test]
    fn the_move_hint_points_along_the_reference_path() {
        let mut cfg = EnvConfig::default();
        cfg.prior.move_hint = true;
        let mut e = env(&cfg);
        let l = *e.layout();
        assert_eq!(l.prior_move_len, 6);
        let mut o = vec![0.0; 2 * l.obs_dim];
        e.write_obs(&mut o);
        // UAV 0 flies +x, UAV 1 flies +z (straight A* paths on the empty grid).
        let hint = |o: &[f32], i: usize| -> Vec<f32> {
            o[i * l.obs_dim + l.prior_move..i * l.obs_dim + l.prior_move + 6].to_vec()
        };
        assert_eq!(hint(&o, 0), vec![1.0, 0.0, 0.0, 0.0, 0.0, 0.0]);
        assert_eq!(hint(&o, 1), vec![0.0, 0.0, 0.0, 0.0, 1.0, 0.0]);
        // One step off the path (UAV 0 moves +y): the first node ahead is diagonal; the hint
        // takes its dominant axis.
        e.step(&[PY, PZ]).unwrap();
        e.write_obs(&mut o);
        assert_eq!(hint(&o, 0).iter().sum::<f32>(), 1.0);
    }
}
