//! The invariants of an imported suite file, checked before any instance is decoded into the
//! types the environment, the planners and the validator trust: every reader of a suite
//! (`suite show`, `plan`, `validate`, `eval`, the report) goes through
//! [`crate::SuiteFile::to_instances`], which calls these checks first.
//!
//! A suite file whose fingerprint was recomputed after an edit still passes the fingerprint
//! check, so the fingerprint cannot stand for these: the header's `size` against each
//! instance's `dims` (and the world's), the instance `index` order `0..count`, at least one
//! UAV and the same number in every instance, as many targets and reference paths as starts,
//! every start and target inside the grid, and no two UAVs of one instance on the same start
//! or the same target. Freedom of each start and target needs the decoded occupancy and is
//! [`check_free`]. Each failure is one [`EnvError::BadFile`] naming the instance and the field.

use crate::error::EnvError;
use crate::format::{InstanceRecord, SuiteFile, SUITE_FORMAT};
use crate::grid::{Dims, Grid, Pos};

fn bad(reason: String) -> EnvError {
    EnvError::BadFile {
        format: SUITE_FORMAT,
        reason,
    }
}

/// `[x, y, z]`, as the file writes positions.
fn show(p: [i32; 3]) -> String {
    format!("[{}, {}, {}]", p[0], p[1], p[2])
}

/// The header's invariants: `count` is positive and matches the instances, the world's map is
/// the `size`³ cube.
pub(crate) fn check_header(file: &SuiteFile) -> Result<(), EnvError> {
    if file.instances.len() != file.count {
        return Err(bad(format!(
            "header `count` is {} but the file holds {} instances",
            file.count,
            file.instances.len()
        )));
    }
    if file.count == 0 {
        return Err(bad(
            "header `count` is 0: a suite needs at least one instance, or no rate over it is defined"
                .into(),
        ));
    }
    let d = file.world.map.dims;
    if d != Dims::cube(file.size) {
        return Err(bad(format!(
            "`world.map.dims` is {}x{}x{}, not the {s}x{s}x{s} cube of the header's `size` {s}",
            d.nx,
            d.ny,
            d.nz,
            s = file.size
        )));
    }
    Ok(())
}

/// The record-level invariants of instance `k` (see the module doc). `n_uavs` is the number of
/// UAVs of instance 0, which every instance must have.
pub(crate) fn check_record(
    file: &SuiteFile,
    k: usize,
    r: &InstanceRecord,
    n_uavs: usize,
) -> Result<(), EnvError> {
    let at = |field: &str, what: String| bad(format!("instance {k}, `{field}`: {what}"));
    if r.index != k {
        return Err(at(
            "index",
            format!(
                "{} where {k} is expected (instances are in order 0..count)",
                r.index
            ),
        ));
    }
    let s = file.size;
    if r.dims != [s, s, s] {
        return Err(at(
            "dims",
            format!(
                "{}x{}x{} but the header's `size` is {s} (a {s}x{s}x{s} cube)",
                r.dims[0], r.dims[1], r.dims[2]
            ),
        ));
    }
    let n = r.starts.len();
    if n == 0 {
        return Err(at("starts", "no UAV (at least one is needed)".into()));
    }
    if n != n_uavs {
        return Err(at(
            "starts",
            format!("{n} UAVs but instance 0 has {n_uavs} (every instance has the same number)"),
        ));
    }
    for (field, len) in [
        ("targets", r.targets.len()),
        ("ref_paths", r.ref_paths.len()),
    ] {
        if len != n {
            return Err(at(field, format!("{len} entries for {n} UAVs")));
        }
    }
    let dims = Dims::new(r.dims[0], r.dims[1], r.dims[2]);
    for (field, ps) in [("starts", &r.starts), ("targets", &r.targets)] {
        for (i, &p) in ps.iter().enumerate() {
            if !dims.contains(Pos::from(p)) {
                return Err(at(
                    &format!("{field}[{i}]"),
                    format!("{} is outside the {}x{}x{} grid", show(p), s, s, s),
                ));
            }
            if let Some(j) = ps[..i].iter().position(|&q| q == p) {
                let role = &field[..field.len() - 1];
                return Err(at(
                    &format!("{field}[{i}]"),
                    format!(
                        "{} is also the {role} of UAV {j} (every UAV needs its own)",
                        show(p)
                    ),
                ));
            }
        }
    }
    Ok(())
}

/// Every start and target of instance `k` is a free voxel of its decoded `grid`.
pub(crate) fn check_free(k: usize, r: &InstanceRecord, grid: &Grid) -> Result<(), EnvError> {
    for (field, ps) in [("starts", &r.starts), ("targets", &r.targets)] {
        if let Some(i) = ps.iter().position(|&p| !grid.is_free(Pos::from(p))) {
            return Err(bad(format!(
                "instance {k}, `{field}[{i}]`: {} is an obstacle voxel",
                show(ps[i])
            )));
        }
    }
    Ok(())
}
