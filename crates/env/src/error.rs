//! The typed errors of `pgl-env`. Every public fallible function of the crate returns
//! [`EnvError`]; each variant names the offending quantity so that a bad TOML value or a bad
//! suite file is diagnosed from the message alone. The binary wraps them in `anyhow`.

use crate::grid::{Dims, Pos};

/// Everything that can go wrong while building worlds, scenarios, environments or files.
#[derive(Debug, thiserror::Error)]
pub enum EnvError {
    /// A grid with a zero side (or too large for 32-bit indices).
    #[error("invalid grid dimensions {nx}x{ny}x{nz}: every side must be in 1..=1024", nx = .0.nx, ny = .0.ny, nz = .0.nz)]
    InvalidDims(Dims),
    /// Obstacle density outside `[0, 1)`.
    #[error("invalid configuration `world.map.density`: {0} must satisfy 0 <= density < 1")]
    InvalidDensity(f64),
    /// A configuration field with an invalid value; `field` is its TOML path.
    #[error("invalid configuration `{field}`: {reason}")]
    InvalidConfig {
        /// TOML path of the field, e.g. `reward.gamma`.
        field: &'static str,
        /// What is wrong with its value.
        reason: String,
    },
    /// More UAVs requested than the free space (or placement region) can hold.
    #[error("cannot place {n_uavs} UAVs: {needed} distinct free voxels needed, only {available} available")]
    TooManyUavs {
        /// UAVs requested.
        n_uavs: usize,
        /// Free voxels needed (starts and targets).
        needed: usize,
        /// Free voxels available in the placement region(s).
        available: usize,
    },
    /// A minimum start–target distance that no pair of voxels in the grid can satisfy.
    #[error("invalid configuration `world.scenario.min_start_target_dist`: a minimum start-target distance of {requested} is impossible, the largest distance in the placement regions is {max:.2}")]
    ImpossibleDistance {
        /// The requested minimum distance (voxels).
        requested: f32,
        /// The largest distance the grid allows.
        max: f32,
    },
    /// Placement gave up after its bounded number of attempts.
    #[error("scenario placement failed after {attempts} attempts: {reason}")]
    PlacementFailed {
        /// The attempt bound that was exhausted.
        attempts: usize,
        /// What could not be placed.
        reason: String,
    },
    /// A start or target that no path connects.
    #[error("UAV {uav}: target {target} is unreachable from start {start}")]
    Unreachable {
        /// Index of the UAV.
        uav: usize,
        /// Its start.
        start: Pos,
        /// Its target.
        target: Pos,
    },
    /// A position outside the grid or on an obstacle where a free voxel is required.
    #[error("{what} {pos} is not a free voxel of the grid")]
    NotFree {
        /// Which position ("start", "target").
        what: &'static str,
        /// The offending position.
        pos: Pos,
    },
    /// Buffers or slices whose length does not match what the environment expects.
    #[error("length mismatch for {what}: expected {expected}, got {got}")]
    LengthMismatch {
        /// Which buffer or list.
        what: &'static str,
        /// The length required.
        expected: usize,
        /// The length given.
        got: usize,
    },
    /// An action index outside `0..7`.
    #[error("action index {index} for agent {agent} of env {env} is outside 0..7")]
    BadAction {
        /// Environment index in the batch.
        env: usize,
        /// Agent index in the environment.
        agent: usize,
        /// The invalid action index.
        index: u8,
    },
    /// A file whose `format` tag is not the one expected.
    #[error("wrong file format: expected `{expected}`, found `{found}`")]
    BadFormat {
        /// The tag this reader expects.
        expected: &'static str,
        /// The tag in the file.
        found: String,
    },
    /// A file with an unsupported format version.
    #[error("unsupported {format} version {found}; this build reads version {supported}")]
    BadVersion {
        /// The format tag.
        format: &'static str,
        /// The version in the file.
        found: u32,
        /// The version this build reads.
        supported: u32,
    },
    /// A file that parses as JSON but whose content is inconsistent.
    #[error("invalid {format} file: {reason}")]
    BadFile {
        /// The format tag.
        format: &'static str,
        /// What is inconsistent.
        reason: String,
    },
    /// JSON syntax or schema error.
    #[error("JSON error: {0}")]
    Json(#[from] serde_json::Error),
    /// File system error, with the path involved.
    #[error("I/O error on {path}: {source}")]
    Io {
        /// The file involved.
        path: std::path::PathBuf,
        /// The underlying error.
        #[source]
        source: std::io::Error,
    },
}

impl EnvError {
    pub(crate) fn config(field: &'static str, reason: impl Into<String>) -> Self {
        EnvError::InvalidConfig {
            field,
            reason: reason.into(),
        }
    }
}

/// Checks that `dims` describes a usable grid.
pub(crate) fn check_dims(dims: Dims) -> Result<(), EnvError> {
    let ok = |n: usize| (1..=1024).contains(&n);
    if ok(dims.nx) && ok(dims.ny) && ok(dims.nz) && dims.len() <= u32::MAX as usize {
        Ok(())
    } else {
        Err(EnvError::InvalidDims(dims))
    }
}
