//! `pglqmix_env._core`: the thin pyo3 layer of the Python package. It converts types and calls
//! our crates, nothing more: [`batch::BatchCore`] wraps `pgl_env::BatchEnv` (the PettingZoo,
//! vector and EPyMARL classes of `pglqmix_env` are all built on it), [`suite::SuiteCore`]
//! wraps suite files, the planners and the validator. The Python classes live in
//! `python/pglqmix_env/`; docs/PYTHON.md documents the API.

mod actions;
mod batch;
mod config;
mod errors;
mod suite;

use pyo3::prelude::*;

#[pymodule]
fn _core(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_class::<batch::BatchCore>()?;
    m.add_class::<suite::SuiteCore>()?;
    m.add("GRIDS", config::GRIDS.to_vec())?;
    m.add("N_ACTIONS", pgl_env::Action::COUNT)?;
    m.add("SUITE_VERSION", pgl_env::SUITE_VERSION)?;
    m.add("TRAJECTORY_VERSION", pgl_env::TRAJECTORY_VERSION)?;
    m.add("DEFAULT_MAX_STEPS", pgl_planners::DEFAULT_MAX_STEPS)?;
    m.add("DEFAULT_CONFIG_JSON", default_config_json())?;
    Ok(())
}

/// The default environment configuration as JSON (docs and the Python layer read it).
fn default_config_json() -> String {
    serde_json::to_string(&pgl_env::EnvConfig::default()).expect("the config serialises")
}
