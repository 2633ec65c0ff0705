//! Honesty of `pglqmix validate` (issue 15, items 1 to 3), through the binary: rates are over
//! every instance of the suite unless `--instances` names a subset, and the output says which
//! were counted and which are missing; collisions are named by kind, step and UAVs in the text
//! and in `--json`; a jump, an off-grid position and a claimed collision the positions do not
//! show are each reported as what they are; counts are the suite's real ones.

mod harness;

use std::path::Path;

use harness::*;
use pgl_env::{
    AstarOptions, Dims, EpisodeTrajectory, Grid, Instance, Outcome, Pos, Scenario, Suite,
    SuiteFile, TrajectoryFile,
};

/// Two instances on an empty 4³ grid: UAV 0 flies (0,0,0) → (2,0,0), UAV 1 (3,0,0) → (1,0,0),
/// so that their straight paths swap voxels at step 2.
fn swap_suite(dir: &Path) -> SuiteFile {
    let inst = Instance::from_parts(
        Grid::empty(Dims::cube(4)),
        Scenario {
            starts: vec![Pos::new(0, 0, 0), Pos::new(3, 0, 0)],
            targets: vec![Pos::new(2, 0, 0), Pos::new(1, 0, 0)],
        },
        AstarOptions::default(),
    )
    .unwrap();
    let file = SuiteFile::new(&Suite::new(4, 0, 2), &[inst.clone(), inst]);
    write_suite(&file, dir, "s.json");
    file
}

fn episode(instance: usize, paths: &[&[[i32; 3]]], outcome: Outcome) -> EpisodeTrajectory {
    EpisodeTrajectory {
        instance,
        paths: paths.iter().map(|p| p.to_vec()).collect(),
        outcome,
        claimed: None,
    }
}

const A: &[[i32; 3]] = &[[0, 0, 0], [1, 0, 0], [2, 0, 0]];
const B: &[[i32; 3]] = &[[3, 0, 0], [2, 0, 0], [1, 0, 0]];
/// B around A: up, across, down (no collision), arriving at step 4.
const B_AROUND: &[[i32; 3]] = &[[3, 0, 0], [3, 1, 0], [2, 1, 0], [1, 1, 0], [1, 0, 0]];

fn write_traj(suite: &SuiteFile, dir: &Path, episodes: Vec<EpisodeTrajectory>) {
    TrajectoryFile::new(suite.suite_ref(), "test", episodes)
        .write(&dir.join("t.json"))
        .unwrap();
}

fn validate(dir: &Path, extra: &[&str]) -> std::process::Output {
    let mut args = vec!["validate", "--suite", "s.json", "--trajectories", "t.json"];
    args.extend_from_slice(extra);
    pglqmix(&args, dir)
}

#[test]
fn missing_instances_are_failures_unless_a_subset_is_asked_for() {
    let tmp = tempfile::tempdir().unwrap();
    let dir = tmp.path();
    let suite = swap_suite(dir);
    // The failed instance 0 removed: instance 1 alone is not 100% of the suite.
    write_traj(
        &suite,
        dir,
        vec![episode(1, &[A, B_AROUND], Outcome::Success)],
    );
    let o = validate(dir, &[]);
    let out = stdout(&o);
    assert_eq!(o.status.code(), Some(1), "{out}");
    assert!(
        out.contains("instances             all 2 of the suite counted"),
        "{out}"
    );
    assert!(
        out.contains("missing               1 (no episode, counted as failures): 0"),
        "{out}"
    );
    assert!(
        out.contains("success rate          0.5000 (1 success"),
        "{out}"
    );
    assert!(out.contains("1 of 2 instances have no episode: 0"), "{out}");
    // Asked for explicitly, the subset validates, and the output says what was counted.
    let o = validate(dir, &["--instances", "1", "--require-success"]);
    let out = assert_ok(&o);
    assert!(
        out.contains("1 of the suite's 2 counted (--instances 1)"),
        "{out}"
    );
    assert!(out.contains("success rate          1.0000"), "{out}");
    // An empty file is no success at all.
    write_traj(&suite, dir, vec![]);
    let o = validate(dir, &["--require-success"]);
    assert_eq!(o.status.code(), Some(1), "{}", stdout(&o));
    assert!(stdout(&o).contains("success rate          0.0000"));
    // A requested instance beyond the suite is named with the suite's real count.
    let o = validate(dir, &["--instances", "5"]);
    assert!(stdout(&o).contains("instance 5 is not in the suite, which has 2 instances"));
}

#[test]
fn collisions_are_named_by_kind_step_and_uavs_in_text_and_json() {
    let tmp = tempfile::tempdir().unwrap();
    let dir = tmp.path();
    let suite = swap_suite(dir);
    write_traj(
        &suite,
        dir,
        vec![
            episode(0, &[A, B], Outcome::Success),
            episode(1, &[A, B_AROUND], Outcome::Success),
        ],
    );
    let o = validate(dir, &[]);
    let out = stdout(&o);
    assert_eq!(o.status.code(), Some(1));
    assert!(
        out.contains(
            "violation: instance 0: claimed outcome success, the paths give collision: swap \
             collision of UAVs 0 and 1 at step 2 from [2, 0, 0]"
        ),
        "{out}"
    );
    let o = validate(dir, &["--json"]);
    let v: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    let c = &v["violations"][0]["collision"];
    assert_eq!(
        (&c["kind"], &c["t"], &c["uavs"]),
        (&"swap".into(), &2.into(), &serde_json::json!([0, 1]))
    );
    assert_eq!(v["episodes"][0]["collision_events"][0]["kind"], "swap");
}

#[test]
fn claimed_collisions_jumps_and_off_grid_positions_are_reported_as_what_they_are() {
    let tmp = tempfile::tempdir().unwrap();
    let dir = tmp.path();
    let suite = swap_suite(dir);
    let jump: &[[i32; 3]] = &[[0, 0, 0], [2, 0, 0]];
    let off: &[[i32; 3]] = &[[3, 0, 0], [9, 0, 0], [1, 0, 0]];
    write_traj(
        &suite,
        dir,
        vec![
            episode(0, &[A, B_AROUND], Outcome::Collision),
            episode(1, &[jump, off], Outcome::Timeout),
        ],
    );
    let out = stdout(&validate(dir, &[]));
    for needle in [
        "instance 0: claimed outcome collision, the paths give success (the positions show no collision)",
        "instance 1: UAV 0 jumps 2 voxels at step 1, from [0, 0, 0] to [2, 0, 0]",
        "instance 1: UAV 1 is off the grid at step 1: [9, 0, 0] is outside the 4x4x4 grid",
    ] {
        assert!(out.contains(needle), "{needle} in {out}");
    }
    assert!(!out.contains("seven actions"), "{out}");
    // The jump counts the voxels it crosses, not one move.
    let v: serde_json::Value = serde_json::from_slice(&validate(dir, &["--json"]).stdout).unwrap();
    assert_eq!(v["episodes"][1]["path_lengths"][0], 2.0);
}

#[test]
fn an_edited_header_count_is_not_taken_for_the_suites() {
    let tmp = tempfile::tempdir().unwrap();
    let dir = tmp.path();
    let suite = swap_suite(dir);
    let mut t = TrajectoryFile::new(
        suite.suite_ref(),
        "test",
        vec![
            episode(0, &[A, B_AROUND], Outcome::Success),
            episode(1, &[A, B_AROUND], Outcome::Success),
        ],
    );
    t.suite.count = 1;
    t.write(&dir.join("t.json")).unwrap();
    let o = validate(dir, &[]);
    let out = format!("{}{}", stdout(&o), stderr(&o));
    assert_eq!(o.status.code(), Some(1), "{out}");
    assert!(out.contains("count 1 fingerprint"), "{out}");
    assert!(out.contains("the suite file is 4³ seed 0 count 2"), "{out}");
    assert!(!out.contains("the suite has 1"), "{out}");
}
