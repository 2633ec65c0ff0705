//! The suite file: a versioned JSON export of an evaluation suite (maps, scenarios, reference
//! paths), so that anyone can re-run or verify our numbers without this code. Schema in
//! docs/FORMATS.md (format `pgl-qmix-suite`, version [`SUITE_VERSION`]). Also the shared JSON
//! helpers (atomic write, read) and the suite fingerprint that trajectory files refer to.
//!
//! Maps are run-length encoded over the flat index order `x + nx·(y + ny·z)`: `obstacles_rle`
//! alternates run lengths of free and obstacle voxels, starting with free (possibly 0), and
//! sums to `nx·ny·nz`.

use std::path::Path;

use serde::de::DeserializeOwned;
use serde::{Deserialize, Serialize};

use crate::error::EnvError;
use crate::grid::{Dims, Grid, Pos};
use crate::scenario::Scenario;
use crate::world::{Instance, Suite, WorldConfig};

/// The `format` tag of a suite file.
pub const SUITE_FORMAT: &str = "pgl-qmix-suite";
/// The version this build writes and reads. Bump it whenever generation changes (then the
/// same `(size, seed)` would give other maps).
pub const SUITE_VERSION: u32 = 1;

/// One instance in a suite file.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct InstanceRecord {
    /// Position in the suite.
    pub index: usize,
    /// The instance seed it was generated from.
    pub seed: Option<u64>,
    /// `[nx, ny, nz]`.
    pub dims: [usize; 3],
    /// Run lengths, alternating free / obstacle, starting with free.
    pub obstacles_rle: Vec<u32>,
    /// Start per UAV.
    pub starts: Vec<[i32; 3]>,
    /// Target per UAV.
    pub targets: Vec<[i32; 3]>,
    /// A* path per UAV, start and target included.
    pub ref_paths: Vec<Vec<[i32; 3]>>,
}

/// A whole suite file.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct SuiteFile {
    /// [`SUITE_FORMAT`].
    pub format: String,
    /// [`SUITE_VERSION`].
    pub version: u32,
    /// Cube side.
    pub size: usize,
    /// Suite seed.
    pub seed: u64,
    /// Number of instances.
    pub count: usize,
    /// The world config the suite was generated with.
    pub world: WorldConfig,
    /// [`fingerprint`] of the instances, 16 hex digits.
    pub fingerprint: String,
    /// The instances, in suite order.
    pub instances: Vec<InstanceRecord>,
}

/// Run-length encoding of a grid (see the module doc).
pub fn rle_encode(grid: &Grid) -> Vec<u32> {
    let mut out = Vec::new();
    let mut current = false;
    let mut run = 0u32;
    for &b in grid.blocked() {
        if b == current {
            run += 1;
        } else {
            out.push(run);
            current = b;
            run = 1;
        }
    }
    out.push(run);
    out
}

/// Inverse of [`rle_encode`]; errors when the runs do not sum to the grid size.
pub fn rle_decode(dims: Dims, runs: &[u32]) -> Result<Grid, EnvError> {
    // Sum first: a file's runs decide nothing about the allocation until they fit the grid.
    let total: u64 = runs.iter().map(|&r| r as u64).sum();
    if total != dims.len() as u64 {
        return Err(EnvError::BadFile {
            format: SUITE_FORMAT,
            reason: format!(
                "obstacle runs sum to {total}, grid has {} voxels",
                dims.len()
            ),
        });
    }
    let mut blocked = Vec::with_capacity(dims.len());
    let mut current = false;
    for &r in runs {
        blocked.extend(std::iter::repeat_n(current, r as usize));
        current = !current;
    }
    Ok(Grid::from_blocked(dims, blocked).expect("length checked"))
}

/// FNV-1a 64 over each instance's dims, occupancy, starts and targets, in suite order: two
/// suites with the same fingerprint pose the same problems.
pub fn fingerprint(instances: &[Instance]) -> String {
    let mut h: u64 = 0xcbf2_9ce4_8422_2325;
    let mut eat = |bytes: &[u8]| {
        for &b in bytes {
            h ^= b as u64;
            h = h.wrapping_mul(0x0000_0100_0000_01b3);
        }
    };
    for inst in instances {
        let d = inst.dims();
        for n in [d.nx, d.ny, d.nz] {
            eat(&(n as u64).to_le_bytes());
        }
        for &b in inst.grid.blocked() {
            eat(&[b as u8]);
        }
        for p in inst.scenario.starts.iter().chain(&inst.scenario.targets) {
            for c in p.to_array() {
                eat(&c.to_le_bytes());
            }
        }
    }
    format!("{h:016x}")
}

fn arr(ps: &[Pos]) -> Vec<[i32; 3]> {
    ps.iter().map(|p| p.to_array()).collect()
}

fn pos(ps: &[[i32; 3]]) -> Vec<Pos> {
    ps.iter().map(|&a| Pos::from(a)).collect()
}

impl SuiteFile {
    /// The file for `suite` and its generated `instances`.
    pub fn new(suite: &Suite, instances: &[Instance]) -> Self {
        let records = instances
            .iter()
            .enumerate()
            .map(|(index, inst)| {
                let d = inst.dims();
                InstanceRecord {
                    index,
                    seed: inst.seed,
                    dims: [d.nx, d.ny, d.nz],
                    obstacles_rle: rle_encode(&inst.grid),
                    starts: arr(&inst.scenario.starts),
                    targets: arr(&inst.scenario.targets),
                    ref_paths: inst.ref_paths.iter().map(|p| arr(p)).collect(),
                }
            })
            .collect();
        Self {
            format: SUITE_FORMAT.into(),
            version: SUITE_VERSION,
            size: suite.size,
            seed: suite.seed,
            count: instances.len(),
            world: suite.world.clone(),
            fingerprint: fingerprint(instances),
            instances: records,
        }
    }

    /// Generates the suite and builds its file.
    pub fn generate(suite: &Suite) -> Result<Self, EnvError> {
        Ok(Self::new(suite, &suite.instances()?))
    }

    /// The reference a trajectory file records for this suite.
    pub fn suite_ref(&self) -> crate::trajectory::SuiteRef {
        crate::trajectory::SuiteRef {
            size: self.size,
            seed: self.seed,
            count: self.count,
            fingerprint: self.fingerprint.clone(),
        }
    }

    /// The suite this file describes.
    pub fn suite(&self) -> Suite {
        Suite {
            size: self.size,
            seed: self.seed,
            count: self.count,
            world: self.world.clone(),
        }
    }

    /// Decodes and checks every instance: format, version, the invariants of
    /// [`crate::suite_check`] (size vs dims, index order, UAV counts, distinct starts and
    /// targets inside the grid and free), runs, reference paths valid (adjacent free steps from
    /// start to target), fingerprint.
    pub fn to_instances(&self) -> Result<Vec<Instance>, EnvError> {
        let bad = |reason: String| EnvError::BadFile {
            format: SUITE_FORMAT,
            reason,
        };
        if self.format != SUITE_FORMAT {
            return Err(EnvError::BadFormat {
                expected: SUITE_FORMAT,
                found: self.format.clone(),
            });
        }
        if self.version != SUITE_VERSION {
            return Err(EnvError::BadVersion {
                format: SUITE_FORMAT,
                found: self.version,
                supported: SUITE_VERSION,
            });
        }
        crate::suite_check::check_header(self)?;
        let n_uavs = self.instances.first().map_or(0, |r| r.starts.len());
        let mut out = Vec::with_capacity(self.count);
        for (k, r) in self.instances.iter().enumerate() {
            crate::suite_check::check_record(self, k, r, n_uavs)?;
            let dims = Dims::new(r.dims[0], r.dims[1], r.dims[2]);
            crate::error::check_dims(dims)?;
            let grid = rle_decode(dims, &r.obstacles_rle)?;
            crate::suite_check::check_free(k, r, &grid)?;
            let scenario = Scenario {
                starts: pos(&r.starts),
                targets: pos(&r.targets),
            };
            let ref_paths: Vec<Vec<Pos>> = r.ref_paths.iter().map(|p| pos(p)).collect();
            for (i, p) in ref_paths.iter().enumerate() {
                let ok = p.first() == Some(&scenario.starts[i])
                    && p.last() == Some(&scenario.targets[i])
                    && p.iter().all(|&q| grid.is_free(q))
                    && p.windows(2).all(|w| w[0].manhattan(w[1]) == 1);
                if !ok {
                    return Err(bad(format!("instance {k}, `ref_paths[{i}]`: not a free 6-connected path from start to target")));
                }
            }
            let distance = crate::distance::DistanceField::new(&grid);
            let target_fields = crate::world::target_fields(&grid, &scenario);
            out.push(Instance {
                grid,
                distance,
                scenario,
                ref_paths,
                target_fields,
                seed: r.seed,
            });
        }
        let fp = fingerprint(&out);
        if fp != self.fingerprint {
            return Err(bad(format!(
                "fingerprint {fp} of the decoded instances differs from the recorded {}",
                self.fingerprint
            )));
        }
        Ok(out)
    }

    /// Writes atomically (temporary file + rename).
    pub fn write(&self, path: &Path) -> Result<(), EnvError> {
        write_json_atomic(path, self)
    }

    /// Reads and parses; call [`SuiteFile::to_instances`] to decode and check.
    pub fn read(path: &Path) -> Result<Self, EnvError> {
        read_json(path)
    }

    /// Whether regenerating the suite from its `(size, seed, count, world)` with this build
    /// gives exactly the recorded instances (same fingerprint).
    pub fn regenerates(&self) -> Result<bool, EnvError> {
        Ok(fingerprint(&self.suite().instances()?) == self.fingerprint)
    }

    /// Aggregate statistics of the recorded instances (no decoding of the distance field).
    pub fn summary(&self) -> SuiteSummary {
        let mut s = SuiteSummary {
            instances: self.instances.len(),
            ..SuiteSummary::default()
        };
        let mut paths = 0usize;
        for r in &self.instances {
            let len: u64 = r.obstacles_rle.iter().map(|&x| x as u64).sum();
            let obst: u64 = r
                .obstacles_rle
                .iter()
                .skip(1)
                .step_by(2)
                .map(|&x| x as u64)
                .sum();
            s.mean_density += obst as f64 / len.max(1) as f64;
            s.uavs = s.uavs.max(r.starts.len());
            for p in &r.ref_paths {
                let moves = p.len().saturating_sub(1);
                s.mean_ref_len += moves as f64;
                s.max_ref_len = s.max_ref_len.max(moves);
                s.min_ref_len = if paths == 0 {
                    moves
                } else {
                    s.min_ref_len.min(moves)
                };
                paths += 1;
            }
        }
        s.mean_density /= self.instances.len().max(1) as f64;
        s.mean_ref_len /= paths.max(1) as f64;
        s
    }
}

/// What `pglqmix suite show` prints.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct SuiteSummary {
    /// Number of instances.
    pub instances: usize,
    /// Most UAVs in one instance.
    pub uavs: usize,
    /// Mean obstacle fraction.
    pub mean_density: f64,
    /// Reference path lengths in moves.
    pub mean_ref_len: f64,
    /// Shortest reference path (moves).
    pub min_ref_len: usize,
    /// Longest reference path (moves).
    pub max_ref_len: usize,
}

impl std::fmt::Display for SuiteSummary {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(
            f,
            "{} instances, {} UAVs, mean obstacle density {:.3}, reference path length mean {:.2} (min {}, max {}) moves",
            self.instances, self.uavs, self.mean_density, self.mean_ref_len, self.min_ref_len, self.max_ref_len
        )
    }
}

/// Serialises `value` to `path` via a temporary file in the same directory and a rename, so
/// readers never see a half-written file.
pub fn write_json_atomic<T: Serialize>(path: &Path, value: &T) -> Result<(), EnvError> {
    let bytes = serde_json::to_vec(value)?;
    crate::atomic::write_atomic(path, &bytes).map_err(|source| EnvError::Io {
        path: path.to_path_buf(),
        source,
    })
}

/// Checks, before anything is computed, that a file could be written at `path` (what
/// [`write_json_atomic`] will do later): `path` is not a directory, and the nearest existing
/// ancestor of its directory is a directory in which a file can be created (a probe file is
/// created and removed; no directory is created). The error names `path`.
pub fn check_writable(path: &Path) -> Result<(), EnvError> {
    let io = |source| EnvError::Io {
        path: path.to_path_buf(),
        source,
    };
    let other = |what: &str| io(std::io::Error::other(what.to_string()));
    if path.is_dir() {
        return Err(other("it is a directory, not a file path"));
    }
    let mut dir = match path.parent() {
        Some(d) if !d.as_os_str().is_empty() => d,
        _ => Path::new("."),
    };
    while !dir.exists() {
        dir = match dir.parent() {
            Some(d) if !d.as_os_str().is_empty() => d,
            _ => Path::new("."),
        };
    }
    if !dir.is_dir() {
        return Err(other(&format!("{} is not a directory", dir.display())));
    }
    let probe = dir.join(format!(".pgl-write-check.{}", std::process::id()));
    std::fs::File::create(&probe).map_err(io)?;
    let _ = std::fs::remove_file(&probe);
    Ok(())
}

/// Reads and parses a JSON file.
pub fn read_json<T: DeserializeOwned>(path: &Path) -> Result<T, EnvError> {
    let bytes = std::fs::read(path).map_err(|source| EnvError::Io {
        path: path.to_path_buf(),
        source,
    })?;
    Ok(serde_json::from_slice(&bytes)?)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn rle_round_trip() {
        let mut g = Grid::empty(Dims::new(4, 3, 2));
        assert_eq!(rle_encode(&g), vec![24]);
        g.set_blocked(Pos::new(0, 0, 0), true);
        g.set_blocked(Pos::new(3, 2, 1), true);
        let r = rle_encode(&g);
        assert_eq!(r, vec![0, 1, 22, 1]);
        assert_eq!(rle_decode(g.dims(), &r).unwrap(), g);
        assert!(rle_decode(g.dims(), &[3, 1]).is_err());
        assert!(rle_decode(g.dims(), &[30]).is_err());
    }

    #[test]
    fn suite_round_trip_and_tamper_detection() {
        let suite = Suite::new(10, 3, 3);
        let insts = suite.instances().unwrap();
        let file = SuiteFile::new(&suite, &insts);
        let json = serde_json::to_string(&file).unwrap();
        let back: SuiteFile = serde_json::from_str(&json).unwrap();
        assert_eq!(back, file);
        assert_eq!(back.to_instances().unwrap(), insts);
        assert_eq!(back.suite(), suite);
        let mut bad = back.clone();
        bad.instances[0].starts[0][0] += 1;
        assert!(bad.to_instances().is_err());
        let mut bad = back.clone();
        bad.version = 2;
        assert!(matches!(
            bad.to_instances(),
            Err(EnvError::BadVersion { .. })
        ));
        let mut bad = back;
        bad.fingerprint = "0".repeat(16);
        assert!(bad.to_instances().is_err());
    }
}
