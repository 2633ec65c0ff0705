//! Suites, planners and the validator, as the CLI's `suite export`, `plan` and `validate` run
//! them: a [`SuiteCore`] holds a suite file and its decoded instances; trajectory files, plan
//! statistics and validation reports cross into Python as the JSON documents the CLI writes,
//! serialised by the same serde types, so a Python caller gets exactly `validate --json`.

use std::path::PathBuf;

use pgl_env::{Instance, Suite, SuiteFile, TrajectoryFile};
use pgl_planners::{plan_suite, validate, Planner, ValidateConfig};
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;

use crate::config::{parse_keyed, world_config};
use crate::errors::{env_err, plan_err};

/// A suite file and its decoded, checked instances.
#[pyclass(module = "pglqmix_env._core", frozen)]
pub struct SuiteCore {
    pub(crate) file: SuiteFile,
    pub(crate) instances: Vec<Instance>,
}

fn json_err(what: &str, e: serde_json::Error) -> PyErr {
    PyValueError::new_err(format!("{what}: {e}"))
}

#[pymethods]
impl SuiteCore {
    /// Generates `Suite { size, seed, count, world }` (the same instances as `pglqmix suite
    /// export`).
    #[staticmethod]
    fn generate(
        py: Python<'_>,
        size: usize,
        seed: u64,
        count: usize,
        world_json: &str,
    ) -> PyResult<Self> {
        if count == 0 {
            return Err(PyValueError::new_err(
                "count: 0 is not allowed; a suite needs >= 1 instance",
            ));
        }
        let world = world_config(world_json)?;
        let suite = Suite::with_world(size, seed, count, world);
        let (file, instances) = py
            .detach(|| -> Result<_, pgl_env::EnvError> {
                let instances = suite.instances()?;
                Ok((SuiteFile::new(&suite, &instances), instances))
            })
            .map_err(|e| env_err(&e))?;
        Ok(Self { file, instances })
    }

    /// Reads, decodes and checks a suite file (format, version, invariants, fingerprint).
    #[staticmethod]
    fn load(py: Python<'_>, path: PathBuf) -> PyResult<Self> {
        py.detach(|| -> Result<_, pgl_env::EnvError> {
            let file = SuiteFile::read(&path)?;
            let instances = file.to_instances()?;
            Ok(Self { file, instances })
        })
        .map_err(|e| env_err(&e))
    }

    /// Parses, decodes and checks a suite document.
    #[staticmethod]
    fn from_json(json: &str) -> PyResult<Self> {
        let file: SuiteFile = serde_json::from_str(json).map_err(|e| json_err("suite", e))?;
        let instances = file.to_instances().map_err(|e| env_err(&e))?;
        Ok(Self { file, instances })
    }

    /// Writes the suite file atomically (temporary file and rename).
    fn write(&self, path: PathBuf) -> PyResult<()> {
        self.file.write(&path).map_err(|e| env_err(&e))
    }

    /// The suite document (`pgl-qmix-suite`) as JSON.
    fn to_json(&self) -> PyResult<String> {
        serde_json::to_string(&self.file).map_err(|e| json_err("suite", e))
    }

    #[getter]
    fn size(&self) -> usize {
        self.file.size
    }

    #[getter]
    fn seed(&self) -> u64 {
        self.file.seed
    }

    #[getter]
    fn count(&self) -> usize {
        self.instances.len()
    }

    #[getter]
    fn n_uavs(&self) -> usize {
        self.instances.first().map_or(0, Instance::n_uavs)
    }

    #[getter]
    fn fingerprint(&self) -> &str {
        &self.file.fingerprint
    }

    /// The world config as JSON.
    fn world_json(&self) -> PyResult<String> {
        serde_json::to_string(&self.file.world).map_err(|e| json_err("world", e))
    }

    fn __eq__(&self, other: &Self) -> bool {
        self.file == other.file
    }

    /// Plans every instance (or only `instance`) with `planner_json` (`{"algo": "cbs", ...}`,
    /// the fields of `pgl_planners::Planner`). Returns the trajectory file and the per-instance
    /// statistics (`pglqmix plan --stats`), both as JSON.
    #[pyo3(signature = (planner_json, max_steps, instance=None))]
    fn plan(
        &self,
        py: Python<'_>,
        planner_json: &str,
        max_steps: u32,
        instance: Option<usize>,
    ) -> PyResult<(String, String)> {
        let planner: Planner = parse_keyed("options", planner_json)?;
        let (traj, stats) = py
            .detach(|| plan_suite(&self.file, &self.instances, instance, &planner, max_steps))
            .map_err(|e| plan_err(&e))?;
        Ok((
            traj.to_json().map_err(|e| env_err(&e))?,
            serde_json::to_string(&stats).map_err(|e| json_err("stats", e))?,
        ))
    }

    /// Validates a trajectory document against this suite with the validator settings
    /// `config_json` (fields of `pgl_planners::ValidateConfig`). Returns the report as JSON
    /// (what `pglqmix validate --json` prints). The document's format and version are
    /// checked first; its instance indices are checked against the suite's real count.
    fn validate(&self, py: Python<'_>, traj_json: &str, config_json: &str) -> PyResult<String> {
        let traj: TrajectoryFile = parse_keyed("trajectories", traj_json)?;
        traj.check_format().map_err(|e| env_err(&e))?;
        let cfg: ValidateConfig = parse_keyed("validate config", config_json)?;
        let report = py.detach(|| validate(&self.file, &self.instances, &traj, &cfg));
        serde_json::to_string(&report).map_err(|e| json_err("report", e))
    }
}
