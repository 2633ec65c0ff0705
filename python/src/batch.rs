//! [`BatchCore`]: `pgl_env::BatchEnv` behind Python, its flat buffers copied once per step into
//! NumPy arrays allocated at construction (the same array objects every step, so a step makes
//! no Python object). Train mode draws instances from the training stream of a seed, eval mode
//! runs one environment per suite instance and records trajectories. Both the PettingZoo and
//! the vector API of the Python package are built on this one class.

use numpy::{PyArray1, PyArray2, PyArray3, PyArrayMethods};
use pgl_env::{Action, BatchEnv, EnvConfig, SuiteRef, TrajectoryFile, N_TERMS};
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;
use pyo3::types::PyDict;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

use crate::actions::read_actions;
use crate::config::{env_config, parse_keyed};
use crate::errors::env_err;
use crate::suite::SuiteCore;

/// The NumPy arrays a step writes (shapes in the field docs).
struct Arrays {
    /// `[B, N, obs_dim]` float32.
    obs: Py<PyArray3<f32>>,
    /// `[B, state_dim]` float32.
    state: Py<PyArray2<f32>>,
    /// `[B, N, 7]` int8, 1 = available.
    avail: Py<PyArray3<i8>>,
    /// `[B]` float32 team reward.
    reward: Py<PyArray1<f32>>,
    /// `[B, 7]` float32 reward terms (`pgl_env::TERM_NAMES` order).
    terms: Py<PyArray2<f32>>,
    /// `[B]` bool.
    terminated: Py<PyArray1<bool>>,
    /// `[B]` bool.
    truncated: Py<PyArray1<bool>>,
    /// Like `obs`/`state`/`avail`, rows valid where the episode ended in the last step.
    final_obs: Py<PyArray3<f32>>,
    final_state: Py<PyArray2<f32>>,
    final_avail: Py<PyArray3<i8>>,
}

impl Arrays {
    fn new(py: Python<'_>, b: usize, n: usize, od: usize, sd: usize) -> Self {
        let na = Action::COUNT;
        Self {
            obs: PyArray3::zeros(py, [b, n, od], false).unbind(),
            state: PyArray2::zeros(py, [b, sd], false).unbind(),
            avail: PyArray3::zeros(py, [b, n, na], false).unbind(),
            reward: PyArray1::zeros(py, [b], false).unbind(),
            terms: PyArray2::zeros(py, [b, N_TERMS], false).unbind(),
            terminated: PyArray1::zeros(py, [b], false).unbind(),
            truncated: PyArray1::zeros(py, [b], false).unbind(),
            final_obs: PyArray3::zeros(py, [b, n, od], false).unbind(),
            final_state: PyArray2::zeros(py, [b, sd], false).unbind(),
            final_avail: PyArray3::zeros(py, [b, n, na], false).unbind(),
        }
    }
}

/// Copies `src` into the array `dst` (same length by construction).
macro_rules! copy_into {
    ($py:expr, $dst:expr, $src:expr) => {
        $dst.bind($py)
            .readwrite()
            .as_slice_mut()?
            .copy_from_slice($src)
    };
}

fn copy_mask(py: Python<'_>, dst: &Py<PyArray3<i8>>, src: &[f32]) -> PyResult<()> {
    let mut rw = dst.bind(py).readwrite();
    for (d, &s) in rw.as_slice_mut()?.iter_mut().zip(src) {
        *d = (s > 0.5) as i8;
    }
    Ok(())
}

/// B environments stepped together (see the module doc).
#[pyclass(module = "pglqmix_env._core")]
pub struct BatchCore {
    batch: BatchEnv,
    arrays: Arrays,
    actions: Vec<u8>,
    /// Eval mode: the suite and the suite index of each environment.
    suite: Option<(SuiteRef, Vec<usize>)>,
    max_steps: usize,
}

impl BatchCore {
    fn wrap(
        py: Python<'_>,
        batch: BatchEnv,
        cfg: &EnvConfig,
        suite: Option<(SuiteRef, Vec<usize>)>,
    ) -> PyResult<Self> {
        let (b, n) = (batch.n_envs(), batch.n_agents());
        let arrays = Arrays::new(py, b, n, batch.obs_dim(), batch.state_dim());
        let mut me = Self {
            batch,
            arrays,
            actions: vec![Action::Stay as u8; b * n],
            suite,
            max_steps: cfg.max_steps,
        };
        me.copy_all(py)?;
        Ok(me)
    }

    /// Copies the current observation, state, avail, rewards and flags.
    fn copy_all(&mut self, py: Python<'_>) -> PyResult<()> {
        let (a, e) = (&self.arrays, &self.batch);
        copy_into!(py, a.obs, e.obs());
        copy_into!(py, a.state, e.state());
        copy_mask(py, &a.avail, e.avail())?;
        copy_into!(py, a.reward, e.reward());
        copy_into!(py, a.terms, e.reward_terms());
        copy_into!(py, a.terminated, e.terminated());
        copy_into!(py, a.truncated, e.truncated());
        Ok(())
    }

    /// Copies the final rows of the environments whose episode ended in the last step.
    fn copy_finals(&mut self, py: Python<'_>) -> PyResult<()> {
        let (a, e) = (&self.arrays, &self.batch);
        let (n, od, sd, na) = (e.n_agents(), e.obs_dim(), e.state_dim(), Action::COUNT);
        let mut fo = a.final_obs.bind(py).readwrite();
        let mut fs = a.final_state.bind(py).readwrite();
        let mut fa = a.final_avail.bind(py).readwrite();
        let (fo, fs, fa) = (fo.as_slice_mut()?, fs.as_slice_mut()?, fa.as_slice_mut()?);
        for k in 0..e.n_envs() {
            if !(e.terminated()[k] || e.truncated()[k]) {
                continue;
            }
            let (o, s, m) = (
                k * n * od..(k + 1) * n * od,
                k * sd..(k + 1) * sd,
                k * n * na..(k + 1) * n * na,
            );
            fo[o.clone()].copy_from_slice(&e.final_obs()[o]);
            fs[s.clone()].copy_from_slice(&e.final_state()[s]);
            for (d, &v) in fa[m.clone()].iter_mut().zip(&e.final_avail()[m]) {
                *d = (v > 0.5) as i8;
            }
        }
        Ok(())
    }
}

#[pymethods]
impl BatchCore {
    /// `n_envs` training environments on the `grid`³ cube with `n_uavs` UAVs, instances from
    /// the training stream of `seed` (disjoint from every suite). With `auto_reset`, an ended
    /// episode restarts in the same step (`final_*` hold its last observation).
    #[staticmethod]
    fn train(
        py: Python<'_>,
        config_json: &str,
        grid: usize,
        n_uavs: usize,
        n_envs: usize,
        seed: u64,
        auto_reset: bool,
    ) -> PyResult<Self> {
        if n_envs == 0 {
            return Err(PyValueError::new_err(
                "num_envs: 0 is not allowed; it must be >= 1",
            ));
        }
        let cfg = env_config(config_json, grid, n_uavs)?;
        let mut batch = py
            .detach(|| BatchEnv::new_train(&cfg, n_envs, seed))
            .map_err(|e| env_err(&e))?;
        batch.set_auto_reset(auto_reset);
        Self::wrap(py, batch, &cfg, None)
    }

    /// One environment per instance of `suite` (all, or the suite indices `instances`, in
    /// that order), no auto-reset, trajectories recorded. `config_json` may set every field
    /// but `world`, which is the suite's.
    #[staticmethod]
    #[pyo3(signature = (config_json, suite, instances=None))]
    fn eval(
        py: Python<'_>,
        config_json: &str,
        suite: PyRef<'_, SuiteCore>,
        instances: Option<Vec<usize>>,
    ) -> PyResult<Self> {
        let value: serde_json::Value = serde_json::from_str(config_json)
            .map_err(|e| PyValueError::new_err(format!("config: {e}")))?;
        if value.get("world").is_some() {
            return Err(PyValueError::new_err(
                "config: `world` is the suite's own (map, scenario, A* options); leave it out on a suite",
            ));
        }
        let mut cfg: EnvConfig = parse_keyed("config", config_json)?;
        cfg.world = suite.file.world.clone();
        let count = suite.instances.len();
        let which = instances.unwrap_or_else(|| (0..count).collect());
        if which.is_empty() {
            return Err(PyValueError::new_err(
                "instances: an empty list is not allowed; give at least one suite index",
            ));
        }
        if let Some(&bad) = which.iter().find(|&&k| k >= count) {
            return Err(PyValueError::new_err(format!(
                "instances: {bad} is not in the suite; allowed: 0..{count}"
            )));
        }
        let chosen = which.iter().map(|&k| suite.instances[k].clone()).collect();
        let batch = BatchEnv::new_eval(&cfg, chosen).map_err(|e| env_err(&e))?;
        Self::wrap(py, batch, &cfg, Some((suite.file.suite_ref(), which)))
    }

    /// Steps every environment with `actions` `[B, N]` (integers 0..=6), then copies the
    /// results into the arrays. Nothing changes when `actions` is rejected.
    fn step(&mut self, py: Python<'_>, actions: &Bound<'_, PyAny>) -> PyResult<()> {
        let (b, n) = (self.batch.n_envs(), self.batch.n_agents());
        read_actions(actions, b, n, &mut self.actions)?;
        let (batch, acts) = (&mut self.batch, &self.actions);
        py.detach(|| batch.step(acts)).map_err(|e| env_err(&e))?;
        self.copy_all(py)?;
        self.copy_finals(py)
    }

    /// Uniformly random available actions `[B, N]` int64 for the current step: for each
    /// agent, the k-th of its available actions with k uniform, drawn from a ChaCha8 stream
    /// seeded with `seed` (`pgl_env::random_available_actions`). No NumPy temporaries.
    fn random_actions<'py>(
        &self,
        py: Python<'py>,
        seed: u64,
    ) -> PyResult<Bound<'py, PyArray2<i64>>> {
        let (b, n) = (self.batch.n_envs(), self.batch.n_agents());
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let mut drawn = vec![Action::Stay as u8; b * n];
        let avail = &self.batch.avail()[..b * n * Action::COUNT];
        pgl_env::random_available_actions(avail, &mut rng, &mut drawn);
        let actions: Vec<i64> = drawn.into_iter().map(i64::from).collect();
        PyArray1::from_vec(py, actions).reshape([b, n])
    }

    /// Restarts every environment (train mode: new pool instances; eval: the same ones).
    fn reset(&mut self, py: Python<'_>) -> PyResult<()> {
        self.batch.reset().map_err(|e| env_err(&e))?;
        self.copy_all(py)
    }

    #[getter]
    fn n_envs(&self) -> usize {
        self.batch.n_envs()
    }

    #[getter]
    fn n_agents(&self) -> usize {
        self.batch.n_agents()
    }

    #[getter]
    fn obs_dim(&self) -> usize {
        self.batch.obs_dim()
    }

    #[getter]
    fn state_dim(&self) -> usize {
        self.batch.state_dim()
    }

    #[getter]
    fn auto_resets(&self) -> bool {
        self.batch.auto_resets()
    }

    /// The step limit of an episode.
    #[getter]
    fn max_steps(&self) -> usize {
        self.max_steps
    }

    #[getter]
    fn obs(&self, py: Python<'_>) -> Py<PyArray3<f32>> {
        self.arrays.obs.clone_ref(py)
    }

    #[getter]
    fn state(&self, py: Python<'_>) -> Py<PyArray2<f32>> {
        self.arrays.state.clone_ref(py)
    }

    #[getter]
    fn avail(&self, py: Python<'_>) -> Py<PyArray3<i8>> {
        self.arrays.avail.clone_ref(py)
    }

    #[getter]
    fn reward(&self, py: Python<'_>) -> Py<PyArray1<f32>> {
        self.arrays.reward.clone_ref(py)
    }

    #[getter]
    fn reward_terms(&self, py: Python<'_>) -> Py<PyArray2<f32>> {
        self.arrays.terms.clone_ref(py)
    }

    #[getter]
    fn terminated(&self, py: Python<'_>) -> Py<PyArray1<bool>> {
        self.arrays.terminated.clone_ref(py)
    }

    #[getter]
    fn truncated(&self, py: Python<'_>) -> Py<PyArray1<bool>> {
        self.arrays.truncated.clone_ref(py)
    }

    #[getter]
    fn final_obs(&self, py: Python<'_>) -> Py<PyArray3<f32>> {
        self.arrays.final_obs.clone_ref(py)
    }

    #[getter]
    fn final_state(&self, py: Python<'_>) -> Py<PyArray2<f32>> {
        self.arrays.final_state.clone_ref(py)
    }

    #[getter]
    fn final_avail(&self, py: Python<'_>) -> Py<PyArray3<i8>> {
        self.arrays.final_avail.clone_ref(py)
    }

    /// Names of the reward terms, in `reward_terms` column order.
    #[staticmethod]
    fn term_names() -> Vec<&'static str> {
        pgl_env::TERM_NAMES.to_vec()
    }

    /// Offsets of the observation fields (`pgl_env::ObsLayout`), by name.
    fn obs_layout<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        let l = self.batch.layout();
        let d = PyDict::new(py);
        for (k, v) in [
            ("pos", l.pos),
            ("target", l.target),
            ("rel_target", l.rel_target),
            ("target_dist", l.target_dist),
            ("arrived", l.arrived),
            ("obstacle_dist", l.obstacle_dist),
            ("clearance", l.clearance),
            ("others", l.others),
            ("others_slots", l.others_slots),
            ("other_entry", l.other_entry),
            ("agent_id", l.agent_id),
            ("agent_id_len", l.agent_id_len),
            ("last_action", l.last_action),
            ("give_way", l.give_way),
            ("give_way_len", l.give_way_len),
            ("prior_move", l.prior_move),
            ("prior_move_len", l.prior_move_len),
            ("prior", l.prior),
            ("prior_k", l.prior_k),
            ("obs_dim", l.obs_dim),
            ("state_dim", l.state_dim),
        ] {
            d.set_item(k, v)?;
        }
        Ok(d)
    }

    /// `[B, N, 3]` int32 current positions `(x, y, z)`.
    fn positions<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray3<i32>> {
        self.per_uav(py, |e, i| e.positions()[i].to_array())
    }

    /// `[B, N, 3]` int32 targets.
    fn targets<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray3<i32>> {
        self.per_uav(py, |e, i| e.instance().scenario.targets[i].to_array())
    }

    /// `[B, N]` bool: UAVs at their targets.
    fn arrived<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray2<bool>> {
        let (b, n) = (self.batch.n_envs(), self.batch.n_agents());
        let flat: Vec<bool> = self
            .batch
            .envs()
            .iter()
            .flat_map(|e| e.arrived().to_vec())
            .collect();
        numpy::PyArray1::from_vec(py, flat)
            .reshape([b, n])
            .expect("b * n elements")
    }

    /// `[B]` steps taken in the current episodes.
    fn steps<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<u64>> {
        PyArray1::from_vec(py, self.batch.envs().iter().map(|e| e.t() as u64).collect())
    }

    /// How each current episode has ended so far: "success", "collision", "timeout" or None.
    fn outcomes(&self) -> Vec<Option<&'static str>> {
        self.batch
            .envs()
            .iter()
            .map(|e| e.outcome().map(outcome_name))
            .collect()
    }

    /// Environment `k`'s obstacle grid, `[nz, ny, nx]` bool (flat index `x + nx·(y + ny·z)`).
    fn blocked<'py>(&self, py: Python<'py>, k: usize) -> PyResult<Bound<'py, PyArray3<bool>>> {
        let env = self.batch.envs().get(k).ok_or_else(|| {
            PyValueError::new_err(format!(
                "k: {k} is not an environment; allowed: 0..{}",
                self.batch.n_envs()
            ))
        })?;
        let g = &env.instance().grid;
        let d = g.dims();
        Ok(PyArray1::from_slice(py, g.blocked())
            .reshape([d.nz, d.ny, d.nx])
            .expect("nx * ny * nz voxels"))
    }

    /// Statistics of the episodes finished since the last call, one dict each.
    fn drain_episodes<'py>(&mut self, py: Python<'py>) -> PyResult<Vec<Bound<'py, PyDict>>> {
        self.batch
            .drain_episodes()
            .into_iter()
            .map(|s| {
                let d = PyDict::new(py);
                d.set_item("env", s.env)?;
                d.set_item("return", s.episode_return)?;
                d.set_item("outcome", outcome_name(s.outcome))?;
                d.set_item("steps", s.steps)?;
                d.set_item("path_lengths", s.path_lengths)?;
                d.set_item("arrived", s.arrived)?;
                d.set_item("instance_seed", s.instance_seed)?;
                Ok(d)
            })
            .collect()
    }

    /// Eval mode: the recorded episodes as a trajectory document (`pgl-qmix-trajectories`,
    /// the format `pglqmix eval` writes), `algo` naming the producer. An episode still
    /// running is written as a timeout.
    fn trajectories_json(&self, algo: &str) -> PyResult<String> {
        let Some((suite_ref, which)) = &self.suite else {
            return Err(PyValueError::new_err(
                "trajectories: only an environment made on a suite records trajectories",
            ));
        };
        let mut episodes = self.batch.trajectories();
        for (ep, &k) in episodes.iter_mut().zip(which) {
            ep.instance = k;
        }
        TrajectoryFile::new(suite_ref.clone(), algo, episodes)
            .to_json()
            .map_err(|e| env_err(&e))
    }
}

impl BatchCore {
    fn per_uav<'py>(
        &self,
        py: Python<'py>,
        f: impl Fn(&pgl_env::Env, usize) -> [i32; 3],
    ) -> Bound<'py, PyArray3<i32>> {
        let (b, n) = (self.batch.n_envs(), self.batch.n_agents());
        let mut flat = Vec::with_capacity(b * n * 3);
        for e in self.batch.envs() {
            for i in 0..n {
                flat.extend_from_slice(&f(e, i));
            }
        }
        PyArray1::from_vec(py, flat)
            .reshape([b, n, 3])
            .expect("b * n * 3 coordinates")
    }
}

fn outcome_name(o: pgl_env::Outcome) -> &'static str {
    match o {
        pgl_env::Outcome::Success => "success",
        pgl_env::Outcome::Collision => "collision",
        pgl_env::Outcome::Timeout => "timeout",
        pgl_env::Outcome::Unsolved => "unsolved",
    }
}
