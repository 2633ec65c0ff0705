//! The `config` argument of the Python API: a JSON text (the Python layer dumps its dict) read
//! into [`EnvConfig`] with the offending key named, then `grid` and `n_uavs` applied. The checks
//! on the values themselves are [`EnvConfig::validate`]'s: nothing is re-implemented here.

use pgl_env::{Dims, EnvConfig, WorldConfig};
use pyo3::exceptions::PyValueError;
use pyo3::PyResult;

/// The grid sides the environment is built for (the paper's 20³, 30³ and 40³; the typed
/// training config accepts the same).
pub const GRIDS: [usize; 3] = [20, 30, 40];

/// Keys of `config` that arguments set, with the argument that sets them.
const SET_BY_ARGUMENT: [(&[&str], &str); 2] = [
    (&["world", "map", "dims"], "grid"),
    (&["world", "scenario", "n_uavs"], "n_uavs"),
];

/// Parses a JSON object into `T` (`what` names the argument), the error naming the key path.
pub fn parse_keyed<T: serde::de::DeserializeOwned>(what: &str, json: &str) -> PyResult<T> {
    let de = &mut serde_json::Deserializer::from_str(json);
    serde_path_to_error::deserialize(de).map_err(|e| {
        let path = e.path().to_string();
        let key = if path == "." {
            what.to_string()
        } else {
            format!("{what}.{path}")
        };
        PyValueError::new_err(format!("{key}: {}", without_position(e.inner())))
    })
}

/// serde_json's message without its " at line L column C" (positions in a JSON text that the
/// Python caller never saw).
fn without_position(e: &serde_json::Error) -> String {
    let msg = e.to_string();
    match msg.rfind(" at line ") {
        Some(i) => msg[..i].to_string(),
        None => msg,
    }
}

/// The environment configuration of `config_json` on the `grid`³ cube with `n_uavs` UAVs.
pub fn env_config(config_json: &str, grid: usize, n_uavs: usize) -> PyResult<EnvConfig> {
    if !GRIDS.contains(&grid) {
        return Err(PyValueError::new_err(format!(
            "grid: {grid} is not supported; allowed: 20, 30, 40 (the cube side in voxels)"
        )));
    }
    if n_uavs == 0 {
        return Err(PyValueError::new_err(
            "n_uavs: 0 is not allowed; it must be >= 1",
        ));
    }
    reject_keys("config", config_json, &SET_BY_ARGUMENT)?;
    let mut cfg: EnvConfig = parse_keyed("config", config_json)?;
    cfg.world.map.dims = Dims::cube(grid);
    cfg.world.scenario.n_uavs = n_uavs;
    cfg.validate()
        .map_err(|e| PyValueError::new_err(format!("config: {e}")))?;
    Ok(cfg)
}

/// A world configuration (for suites): JSON object of [`WorldConfig`] fields; the map size
/// is the suite's `size` argument.
pub fn world_config(world_json: &str) -> PyResult<WorldConfig> {
    reject_keys("world", world_json, &[(&["map", "dims"], "size")])?;
    parse_keyed("world", world_json)
}

/// Refuses a JSON object that sets a key an argument sets (`keys`: path, argument).
fn reject_keys(what: &str, json: &str, keys: &[(&[&str], &str)]) -> PyResult<()> {
    let value: serde_json::Value =
        serde_json::from_str(json).map_err(|e| PyValueError::new_err(format!("{what}: {e}")))?;
    for (path, arg) in keys {
        if path.iter().try_fold(&value, |v, k| v.get(k)).is_some() {
            return Err(PyValueError::new_err(format!(
                "{what}: `{}` is set by the `{arg}` argument; pass {arg}=... instead",
                path.join(".")
            )));
        }
    }
    Ok(())
}
