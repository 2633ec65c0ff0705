//! Evaluation, the paper's protocol: a fixed suite of maps (128 by default, from a seed stream
//! disjoint from the training maps), greedy actions, all episodes batched. It runs during
//! training every `eval_interval` environment steps (one `metrics.csv` row each) and after it
//! (`pglqmix eval`, writing trajectories for the validator).
//!
//! With two threads or more the suite runs as two halves side by side, merged back into one
//! batch's order (the same metrics bit for bit).
//!
//! Only environments still running are fed to the network: as episodes end, their agent rows
//! are dropped from the batch and the recurrent state is compacted, so a late step of a few
//! slow episodes costs a few rows, not the whole suite.

use std::path::{Path, PathBuf};
use std::time::Instant;

use pgl_env::{
    BatchEnv, EnvConfig, EpisodeStats, EpisodeTrajectory, Instance, ObsLayout, Outcome, Suite,
    SuiteFile, SuiteRef, TrajectoryFile,
};
use pgl_nn::par::join;

use crate::agent::AgentState;
use crate::algo::Algo;
use crate::checkpoint;
use crate::error::LearnError;
use crate::mappo::MappoLearner;
use crate::q_learner::NetDims;
use crate::q_learner::QLearner;
use crate::replay::N_ACTIONS;
use crate::rollout::greedy;

/// What evaluation needs of a learner: a recurrent acting step that scores the 7 moves of
/// every agent row; the greedy action is the available one of highest score (the Q-learners'
/// Q values, MAPPO's logits, whose argmax is the masked policy's).
pub trait GreedyActor {
    /// A fresh (zero) recurrent state for `rows` agent rows.
    fn initial_state(&self, rows: usize) -> AgentState;
    /// `obs [rows, obs_dim]` → scores `[rows, 7]`, advancing `state`.
    fn act_scores(
        &self,
        obs: &[f32],
        state: &mut AgentState,
        scratch: &mut Vec<f32>,
    ) -> Result<Vec<f32>, LearnError>;
}

impl GreedyActor for QLearner {
    fn initial_state(&self, rows: usize) -> AgentState {
        QLearner::initial_state(self, rows)
    }

    fn act_scores(
        &self,
        obs: &[f32],
        state: &mut AgentState,
        scratch: &mut Vec<f32>,
    ) -> Result<Vec<f32>, LearnError> {
        self.act_q(obs, state, scratch)
    }
}

/// Aggregates of one evaluation over the whole suite.
#[derive(Clone, Debug, PartialEq)]
pub struct EvalResult {
    pub episodes: usize,
    pub return_mean: f64,
    /// Population standard deviation of the episode returns.
    pub return_std: f64,
    /// Fraction of episodes in which every UAV reached its target without a collision.
    pub success_rate: f64,
    pub collision_rate: f64,
    /// Fraction that hit the step (or flight-distance) limit.
    pub timeout_rate: f64,
    /// Mean flight path length per UAV over the successful episodes (NaN when none succeeded:
    /// the path of a UAV that crashed or wandered is not a route).
    pub path_len_mean: f64,
    /// Longest UAV path over the successful episodes (NaN when none).
    pub path_len_max: f64,
    pub wall_s: f64,
}

/// The evaluation suite of a run, with batched environments over it: one batch, or with two
/// threads or more two halves of the suite that run side by side (`pgl_nn::par::join`), each
/// acting and stepping on its own thread. Every episode is computed as in one batch (a row's
/// scores do not depend on the rows beside it), and the halves' finished episodes are merged
/// back into the one batch's order, so the metrics are the same bit for bit.
#[derive(Debug)]
pub struct Evaluator {
    parts: Vec<EvalPart>,
}

/// A contiguous block of the suite's instances with its batched environment.
#[derive(Debug)]
struct EvalPart {
    env: BatchEnv,
    /// Index in the suite of this block's first instance.
    first: usize,
    scratch: Vec<f32>,
}

impl Evaluator {
    /// The default suite of a run: `count` instances of the `size`³ world with `seed`.
    pub fn suite_for(cfg: &EnvConfig, size: usize, seed: u64, count: usize) -> Suite {
        Suite::with_world(size, seed, count, cfg.world.clone())
    }

    /// An evaluator over the given instances (e.g. from a suite file), split in two halves when
    /// `pgl_nn::gemm::threads()` is at least 2.
    pub fn new(cfg: &EnvConfig, mut instances: Vec<Instance>) -> Result<Self, LearnError> {
        let env_err = |e: pgl_env::EnvError| LearnError::Env(e.to_string());
        let halves = pgl_nn::gemm::threads() >= 2 && instances.len() >= 2;
        let second = if halves {
            instances.split_off(instances.len().div_ceil(2))
        } else {
            Vec::new()
        };
        let mut parts = vec![EvalPart {
            first: 0,
            env: BatchEnv::new_eval(cfg, instances).map_err(env_err)?,
            scratch: Vec::new(),
        }];
        if !second.is_empty() {
            parts.push(EvalPart {
                first: parts[0].env.n_envs(),
                env: BatchEnv::new_eval(cfg, second).map_err(env_err)?,
                scratch: Vec::new(),
            });
        }
        Ok(Self { parts })
    }

    /// An evaluator over `suite`'s instances.
    pub fn from_suite(cfg: &EnvConfig, suite: &Suite) -> Result<Self, LearnError> {
        let instances = suite
            .instances()
            .map_err(|e| LearnError::Env(e.to_string()))?;
        Self::new(cfg, instances)
    }

    /// Number of episodes per evaluation.
    pub fn count(&self) -> usize {
        self.parts.iter().map(|p| p.env.n_envs()).sum()
    }

    /// Shape the network must accept: `(n_agents, obs_dim, state_dim)`.
    pub fn dims(&self) -> (usize, usize, usize) {
        let env = &self.parts[0].env;
        (env.n_agents(), env.obs_dim(), env.state_dim())
    }

    /// Runs every episode of the suite greedily with the learner's (online) network.
    pub fn run<A: GreedyActor + Sync + ?Sized>(
        &mut self,
        learner: &A,
    ) -> Result<EvalResult, LearnError> {
        let t0 = Instant::now();
        let mut stats = match self.parts.as_mut_slice() {
            [one] => one.run(learner)?,
            [a, b] => {
                let (sa, sb) = join(|| a.run(learner), || b.run(learner));
                let mut all = sa?;
                all.extend(sb?);
                all
            }
            _ => unreachable!("an evaluator has one or two parts"),
        };
        // One batch finishes its episodes step by step, in environment order within a step.
        stats.sort_by_key(|s| (s.steps, s.env));
        Ok(summarise(&stats, t0.elapsed().as_secs_f64()))
    }

    /// The greedy trajectories of the last [`Evaluator::run`], one per instance.
    pub fn trajectories(&self) -> Vec<EpisodeTrajectory> {
        self.parts
            .iter()
            .flat_map(|p| {
                p.env.trajectories().into_iter().map(move |mut t| {
                    t.instance += p.first;
                    t
                })
            })
            .collect()
    }
}

impl EvalPart {
    /// Every episode of this block, greedily; their statistics with suite-wide indices.
    fn run<A: GreedyActor + ?Sized>(
        &mut self,
        learner: &A,
    ) -> Result<Vec<EpisodeStats>, LearnError> {
        self.env
            .reset()
            .map_err(|e| LearnError::Env(e.to_string()))?;
        let (b, n, od) = (self.env.n_envs(), self.env.n_agents(), self.env.obs_dim());
        let mut active: Vec<usize> = (0..b).collect();
        let mut acting = learner.initial_state(b * n);
        let mut obs = Vec::with_capacity(b * n * od);
        let mut avail = Vec::with_capacity(b * n * N_ACTIONS);
        let mut actions = vec![pgl_env::Action::Stay as u8; b * n];
        while !active.is_empty() {
            obs.clear();
            avail.clear();
            for &k in &active {
                obs.extend_from_slice(&self.env.obs()[k * n * od..(k + 1) * n * od]);
                avail.extend_from_slice(
                    &self.env.avail()[k * n * N_ACTIONS..(k + 1) * n * N_ACTIONS],
                );
            }
            let q = learner.act_scores(&obs, &mut acting, &mut self.scratch)?; // [A·N, 7]
            for (row_env, &k) in active.iter().enumerate() {
                for i in 0..n {
                    let r = row_env * n + i;
                    actions[k * n + i] = greedy(
                        &q[r * N_ACTIONS..(r + 1) * N_ACTIONS],
                        &avail[r * N_ACTIONS..(r + 1) * N_ACTIONS],
                    ) as u8;
                }
            }
            self.env
                .step(&actions)
                .map_err(|e| LearnError::Env(e.to_string()))?;
            let still: Vec<bool> = active
                .iter()
                .map(|&k| !self.env.envs()[k].is_done())
                .collect();
            if still.iter().any(|s| !s) {
                acting = compact(&acting, &still, n);
                active = active
                    .iter()
                    .zip(&still)
                    .filter(|(_, &s)| s)
                    .map(|(&k, _)| k)
                    .collect();
            }
        }
        let mut stats = self.env.drain_episodes();
        for s in &mut stats {
            s.env += self.first;
        }
        Ok(stats)
    }
}

/// Where the weights of `dir` are: a checkpoint directory itself, or a run directory's
/// `checkpoints/best` (preferred) or `checkpoints/last`.
pub fn resolve_checkpoint(dir: &Path) -> Result<PathBuf, LearnError> {
    if dir.join("model.safetensors").exists()
        || dir.with_extension("old").join("model.safetensors").exists()
    {
        return Ok(dir.to_path_buf());
    }
    for name in ["best", "last"] {
        let c = dir.join("checkpoints").join(name);
        if c.join("model.safetensors").exists() {
            return Ok(c);
        }
    }
    Err(LearnError::Checkpoint(format!(
        "{} is neither a checkpoint nor a run directory with checkpoints",
        dir.display()
    )))
}

/// The evaluation suite of a checkpoint's run (or run directory's): its `grid`, `eval_seed`,
/// `eval_count` and world, the suite every evaluation during training used.
pub fn checkpoint_suite(dir: &Path) -> Result<Suite, LearnError> {
    let cfg = checkpoint::load_config(&resolve_checkpoint(dir)?)?;
    Ok(Evaluator::suite_for(
        &cfg.env_config(),
        cfg.grid,
        cfg.eval_seed,
        cfg.eval_count,
    ))
}

/// Greedy evaluation of a checkpoint (or run directory) on a suite: the file `suite` when given
/// (the documented suite JSON), otherwise the run's own evaluation suite; with `env_override`
/// (a TOML fragment, [`crate::env_override`]) under those environment fields changed. Returns
/// the metrics and the trajectories in the format the planners and the validator share.
pub fn evaluate_checkpoint(
    dir: &Path,
    suite: Option<&Path>,
    env_override: Option<&str>,
) -> Result<(EvalResult, TrajectoryFile), LearnError> {
    let env_err = |e: pgl_env::EnvError| LearnError::Env(e.to_string());
    let (instances, suite_ref) = match suite {
        Some(path) => {
            let file = SuiteFile::read(path).map_err(env_err)?;
            let inst = file.to_instances().map_err(env_err)?;
            (inst, file.suite_ref())
        }
        None => {
            let s = checkpoint_suite(dir)?;
            let inst = s.instances().map_err(env_err)?;
            let r = s.suite_ref(&inst);
            (inst, r)
        }
    };
    evaluate_checkpoint_on(dir, instances, suite_ref, env_override)
}

/// Greedy evaluation of a checkpoint (or run directory, or weights-only checkpoint) on
/// `instances`, decoded from the suite that `suite_ref` names (the trajectories refer to it).
/// The suite may have another number of UAVs than the run was trained with when the run's
/// observation does not depend on it ([`EnvConfig::obs_independent_of_n`]): evaluation acts
/// with the agent network alone, the mixer (or critic) is never used.
pub fn evaluate_checkpoint_on(
    dir: &Path,
    instances: Vec<Instance>,
    suite_ref: SuiteRef,
    env_override: Option<&str>,
) -> Result<(EvalResult, TrajectoryFile), LearnError> {
    let ck = resolve_checkpoint(dir)?;
    let cfg = checkpoint::load_config(&ck)?;
    let trained = cfg.env_config();
    let n_trained = trained.world.scenario.n_uavs;
    let n_suite = instances.first().map_or(n_trained, |i| i.n_uavs());
    let flown = match env_override {
        Some(fragment) => crate::env_override::override_env(&trained, fragment)?,
        None => trained.clone(),
    };
    let env_cfg = config_for_suite(&flown, n_suite)?;
    let mut ev = Evaluator::new(&env_cfg, instances)?;
    let layout = ObsLayout::of(&trained, n_trained);
    if ev.dims().1 != layout.obs_dim {
        let with = env_override.map_or(String::new(), |f| format!(" with --env {f:?}"));
        return Err(LearnError::Shape(format!(
            "the suite{with} gives observations of {} floats, the checkpoint's network takes {}",
            ev.dims().1,
            layout.obs_dim
        )));
    }
    let dims = NetDims {
        n_agents: n_trained,
        obs_dim: layout.obs_dim,
        state_dim: layout.state_dim,
    };
    let result = if cfg.algo == Algo::Mappo {
        let mut learner = MappoLearner::new(&cfg, dims, cfg.seed)?;
        crate::mappo::checkpoint::load_params(&ck, &mut learner)?;
        ev.run(&learner)?
    } else {
        let mut learner = QLearner::new(cfg.algo.spec(), dims, &cfg, cfg.seed)?;
        checkpoint::load_params(&ck, &mut learner)?;
        ev.run(&learner)?
    };
    let file = TrajectoryFile::new(suite_ref, cfg.algo.name(), ev.trajectories());
    Ok((result, file))
}

/// The environment configuration to evaluate a run trained with `trained` on a suite of
/// `n_suite` UAVs: the same, with the suite's UAV count when the observation allows it.
pub fn config_for_suite(trained: &EnvConfig, n_suite: usize) -> Result<EnvConfig, LearnError> {
    let n_trained = trained.world.scenario.n_uavs;
    if n_suite == n_trained {
        return Ok(trained.clone());
    }
    if !trained.obs_independent_of_n() {
        let neighbours = trained
            .neighbours
            .map_or("absent (one slot per other UAV)".to_string(), |k| {
                k.to_string()
            });
        return Err(LearnError::Env(format!(
            "the suite has {n_suite} UAVs but the checkpoint was trained with {n_trained}, on an observation that depends on the number of UAVs (env.neighbours {neighbours}, env.agent_id {}); a policy runs on other numbers of UAVs only when trained with env.neighbours = K and env.agent_id = false (experiments/traffic-*.toml)",
            trained.agent_id
        )));
    }
    let mut cfg = trained.clone();
    cfg.world.scenario.n_uavs = n_suite;
    Ok(cfg)
}

/// Keeps the state rows of the environments flagged in `keep` (`n` rows each).
fn compact(s: &AgentState, keep: &[bool], n: usize) -> AgentState {
    let pick = |v: &Vec<f32>| -> Vec<f32> {
        if v.is_empty() {
            return Vec::new();
        }
        let w = v.len() / keep.len();
        keep.iter()
            .enumerate()
            .filter(|(_, &k)| k)
            .flat_map(|(e, _)| v[e * w..(e + 1) * w].iter().copied())
            .collect()
    };
    AgentState {
        rows: keep.iter().filter(|&&k| k).count() * n,
        h: pick(&s.h),
        c: pick(&s.c),
    }
}

/// The metrics of a set of finished episodes.
pub fn summarise(stats: &[pgl_env::EpisodeStats], wall_s: f64) -> EvalResult {
    let n = stats.len().max(1) as f64;
    let returns: Vec<f64> = stats.iter().map(|s| s.episode_return as f64).collect();
    let mean = returns.iter().sum::<f64>() / n;
    let var = returns.iter().map(|r| (r - mean) * (r - mean)).sum::<f64>() / n;
    let rate = |o: Outcome| stats.iter().filter(|s| s.outcome == o).count() as f64 / n;
    let paths: Vec<f64> = stats
        .iter()
        .filter(|s| s.outcome == Outcome::Success)
        .flat_map(|s| s.path_lengths.iter().map(|&p| p as f64))
        .collect();
    let (path_mean, path_max) = if paths.is_empty() {
        (f64::NAN, f64::NAN)
    } else {
        (
            paths.iter().sum::<f64>() / paths.len() as f64,
            paths.iter().copied().fold(f64::MIN, f64::max),
        )
    };
    EvalResult {
        episodes: stats.len(),
        return_mean: mean,
        return_std: var.sqrt(),
        success_rate: rate(Outcome::Success),
        collision_rate: rate(Outcome::Collision),
        timeout_rate: rate(Outcome::Timeout),
        path_len_mean: path_mean,
        path_len_max: path_max,
        wall_s,
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use pgl_env::EpisodeStats;

    fn st(ret: f32, outcome: Outcome, paths: Vec<f32>) -> EpisodeStats {
        EpisodeStats {
            env: 0,
            episode_return: ret,
            outcome,
            steps: 10,
            path_lengths: paths,
            arrived: 0,
            instance_seed: None,
        }
    }

    #[test]
    fn summary_rates_and_path_lengths() {
        let s = [
            st(1.0, Outcome::Success, vec![4.0, 6.0]),
            st(3.0, Outcome::Collision, vec![1.0, 100.0]),
            st(2.0, Outcome::Timeout, vec![9.0, 9.0]),
            st(2.0, Outcome::Success, vec![8.0, 2.0]),
        ];
        let r = summarise(&s, 0.5);
        assert_eq!(r.success_rate, 0.5);
        assert_eq!(r.collision_rate, 0.25);
        assert_eq!(r.timeout_rate, 0.25);
        assert_eq!(r.return_mean, 2.0);
        assert!((r.return_std - (0.5f64).sqrt()).abs() < 1e-12);
        assert_eq!(r.path_len_mean, 5.0);
        assert_eq!(r.path_len_max, 8.0);
        assert!(summarise(&s[1..3], 0.0).path_len_mean.is_nan());
    }

    #[test]
    fn compaction_keeps_the_rows_of_running_environments() {
        let s = AgentState {
            rows: 6,
            h: (0..12).map(|x| x as f32).collect(),
            c: vec![],
        };
        let c = compact(&s, &[true, false, true], 2);
        assert_eq!(c.rows, 4);
        assert_eq!(c.h, [0.0, 1.0, 2.0, 3.0, 8.0, 9.0, 10.0, 11.0]);
    }
}
