//! The viewer page end to end in the library: a suite planned by CBS becomes one HTML page
//! whose data blob holds every instance's merged obstacles, the routes exactly as the file has
//! them, their smoothing and the validator's collisions; inputs from another suite or an
//! instance out of range are refused with messages that name them.

use pgl_env::{
    AstarOptions, Dims, EpisodeTrajectory, Grid, Instance, Outcome, Pos, Scenario, Suite,
    SuiteFile, TrajectoryFile,
};
use pgl_planners::{plan_suite, CbsConfig, Planner};
use pgl_view::{
    build_scene, page_from_files, render, Layer, SuiteInput, ViewError, ViewOptions, ViewRequest,
};

/// The JSON blob of a page, parsed.
fn blob(html: &str) -> serde_json::Value {
    let start = html
        .find(r#"<script type="application/json" id="scene-data">"#)
        .expect("a data element");
    let body = &html[start..];
    let body = &body[body.find('>').unwrap() + 1..];
    let end = body.find("</script>").unwrap();
    serde_json::from_str(&body[..end]).expect("the blob is JSON")
}

fn planned(size: usize, count: usize) -> (SuiteFile, Vec<Instance>, TrajectoryFile) {
    let suite = SuiteFile::generate(&Suite::new(size, 3, count)).unwrap();
    let inst = suite.to_instances().unwrap();
    let (traj, _) = plan_suite(
        &suite,
        &inst,
        None,
        &Planner::Cbs(CbsConfig::default()),
        200,
    )
    .unwrap();
    (suite, inst, traj)
}

#[test]
fn a_page_holds_every_instance_with_the_files_routes_and_no_outside_reference() {
    let dir = tempfile::tempdir().unwrap();
    let (suite, inst, traj) = planned(10, 3);
    suite.write(&dir.path().join("s.json")).unwrap();
    traj.write(&dir.path().join("cbs.json")).unwrap();
    let req = ViewRequest {
        suite: dir.path().join("s.json"),
        trajectories: vec![dir.path().join("cbs.json")],
        options: ViewOptions {
            reference_paths: true,
            ..ViewOptions::default()
        },
    };
    let html = page_from_files(&req).unwrap();
    assert!(html.starts_with("<!DOCTYPE html>") && html.trim_end().ends_with("</html>"));
    let d = blob(&html);
    assert_eq!(d["instances"].as_array().unwrap().len(), 3);
    assert_eq!(d["files"][0]["algo"], "cbs");
    assert_eq!(d["files"][0]["violation_count"], 0);
    assert_eq!(d["files"][0]["successes"], 3);
    for (k, i) in d["instances"].as_array().unwrap().iter().enumerate() {
        assert_eq!(i["index"], k);
        assert!(!i["quads"].as_array().unwrap().is_empty());
        let ep = &traj.episodes[k];
        let run = &i["runs"][0];
        for (u, p) in ep.paths.iter().enumerate() {
            // Delta-coded: summing entries three apart gives the file's positions back.
            let mut got: Vec<i64> = run["paths"][u]
                .as_array()
                .unwrap()
                .iter()
                .map(|v| v.as_i64().unwrap())
                .collect();
            for j in 3..got.len() {
                got[j] += got[j - 3];
            }
            let flat: Vec<i64> = p.iter().flatten().map(|&c| c as i64).collect();
            assert_eq!(got, flat);
            // The smoothed curve starts at the start, in hundredths of a voxel.
            assert_eq!(run["smooth"][u][0].as_i64().unwrap(), p[0][0] as i64 * 100);
        }
        assert_eq!(i["reference"].as_array().unwrap().len(), inst[k].n_uavs());
        assert_eq!(run["collisions"].as_array().unwrap().len(), 0);
    }
    assert_eq!(d["palette"].as_array().unwrap().len(), inst[0].n_uavs());
    // One instance only: a smaller page with just that one.
    let one = page_from_files(&ViewRequest {
        options: ViewOptions {
            instance: Some(2),
            ..ViewOptions::default()
        },
        ..req
    })
    .unwrap();
    assert!(one.len() < html.len());
    let d = blob(&one);
    assert_eq!(d["instances"].as_array().unwrap().len(), 1);
    assert_eq!(d["instances"][0]["index"], 2);
    assert!(d["instances"][0].get("reference").is_none());
}

#[test]
fn collisions_are_the_validators_located_findings_and_a_false_claim_shows() {
    // Two UAVs on a 4 × 3 × 1 slab; B waits in A's row at (2, 0): a vertex collision at step 3.
    let mut g = Grid::empty(Dims::new(4, 3, 1));
    g.set_blocked(Pos::new(1, 1, 0), true);
    let sc = Scenario {
        starts: vec![Pos::new(0, 0, 0), Pos::new(3, 2, 0)],
        targets: vec![Pos::new(3, 0, 0), Pos::new(0, 2, 0)],
    };
    let inst = vec![Instance::from_parts(g, sc, AstarOptions::default()).unwrap()];
    let suite = SuiteFile::new(&Suite::new(4, 1, 1), &inst);
    let ep = EpisodeTrajectory {
        instance: 0,
        paths: vec![
            vec![[0, 0, 0], [1, 0, 0], [2, 0, 0]],
            vec![[3, 2, 0], [3, 1, 0], [3, 0, 0], [2, 0, 0]],
        ],
        outcome: Outcome::Success,
        claimed: None,
    };
    let layer = Layer {
        name: "claims.json".into(),
        file: TrajectoryFile::new(suite.suite_ref(), "test", vec![ep]),
    };
    let input = SuiteInput {
        name: "slab".into(),
        file: &suite,
        instances: &inst,
    };
    let scene = build_scene(&input, &[layer], &ViewOptions::default()).unwrap();
    let run = scene.instances[0].runs[0].as_ref().unwrap();
    assert_eq!((run.claimed, run.outcome), ("success", "collision"));
    let c = &run.collisions[0];
    assert_eq!((c.t, &c.uavs[..], c.at), (3, &[0, 1][..], [2, 0, 0]));
    assert_eq!(
        c.text,
        "vertex collision of UAVs 0 and 1 at step 3 in [2, 0, 0]"
    );
    assert!(scene.files[0].violation_count >= 1);
    assert!(scene.files[0].violations[0].contains("claimed outcome success"));
    // The page carries it through.
    let d = blob(&render(&scene));
    assert_eq!(
        d["instances"][0]["runs"][0]["collisions"][0]["kind"],
        "vertex"
    );
}

#[test]
fn another_suites_file_and_an_instance_out_of_range_are_refused() {
    let dir = tempfile::tempdir().unwrap();
    let (suite, _, _) = planned(10, 2);
    let (_, _, other) = planned(12, 2);
    suite.write(&dir.path().join("s.json")).unwrap();
    other.write(&dir.path().join("other.json")).unwrap();
    let req = ViewRequest {
        suite: dir.path().join("s.json"),
        trajectories: vec![dir.path().join("other.json")],
        options: ViewOptions::default(),
    };
    let e = page_from_files(&req).unwrap_err();
    assert!(matches!(e, ViewError::OtherSuite { .. }), "{e}");
    let msg = e.to_string();
    assert!(
        msg.contains("other.json was made on suite 12³ seed 3") && msg.contains("not on"),
        "{msg}"
    );

    let (_, _, own) = planned(10, 2);
    own.write(&dir.path().join("own.json")).unwrap();
    let e = page_from_files(&ViewRequest {
        trajectories: vec![dir.path().join("own.json")],
        options: ViewOptions {
            instance: Some(5),
            ..ViewOptions::default()
        },
        ..req.clone()
    })
    .unwrap_err();
    assert!(
        e.to_string().contains("--instance 5 is not an instance of")
            && e.to_string().contains("which has 2 (0 to 1)"),
        "{e}"
    );

    let e = page_from_files(&ViewRequest {
        trajectories: vec![dir.path().join("missing.json")],
        ..req
    })
    .unwrap_err();
    assert!(
        matches!(e, ViewError::Io { .. }) && e.to_string().contains("missing.json"),
        "{e}"
    );
}
