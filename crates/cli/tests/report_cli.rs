//! `pglqmix report` (issue 15, items 1 and 15), through the binary: `report paths` counts every
//! suite instance (a missing episode is a failure) unless `--instances` names a subset, says
//! so, and labels gap rows with their files; an out-of-range `--plot-episode` or
//! `--success-threshold` is a clear error.

mod harness;

use harness::*;

#[test]
fn report_paths_counts_missing_episodes_and_names_files() {
    let tmp = tempfile::tempdir().unwrap();
    let dir = tmp.path();
    write_suite(&small_suite(10, 4), dir, "s.json");
    for algo in ["cbs", "pp"] {
        assert_ok(&pglqmix(
            &[
                "plan",
                "--algo",
                algo,
                "--suite",
                "s.json",
                "--out",
                &format!("{algo}.json"),
            ],
            dir,
        ));
    }
    // Three "seeds" of one algorithm: two complete, one with instances 1 and 2 removed.
    let pp: serde_json::Value =
        serde_json::from_slice(&std::fs::read(dir.join("pp.json")).unwrap()).unwrap();
    let mut cut = pp.clone();
    cut["episodes"]
        .as_array_mut()
        .unwrap()
        .retain(|e| e["instance"] == 0 || e["instance"] == 3);
    for (name, v) in [
        ("pp-s1.json", &pp),
        ("pp-s2.json", &pp),
        ("pp-s3.json", &cut),
    ] {
        std::fs::write(dir.join(name), serde_json::to_vec(v).unwrap()).unwrap();
    }
    let args = [
        "report",
        "paths",
        "--suite",
        "s.json",
        "--trajectories",
        "pp-s1.json",
        "pp-s2.json",
        "pp-s3.json",
        "--reference",
        "cbs.json",
        "--out",
        "rep",
        "--no-plot",
    ];
    let md = assert_ok(&pglqmix(&args, dir));
    assert!(
        md.contains("Instances counted: all 4 of the suite."),
        "{md}"
    );
    assert!(md.contains("pp-s3.json lacks 2 (1, 2)"), "{md}");
    for f in ["pp-s1.json", "pp-s2.json"] {
        assert!(
            md.contains(&format!("| PP ({f}) | 4 | 0 | 100.00 |")),
            "{md}"
        );
    }
    assert!(md.contains("| PP (pp-s3.json) | 2 | 2 | 50.00 |"), "{md}");
    // Table 4 pools the three files over 3 × 4 counted instances: 10 successes.
    assert!(md.contains("| PP | 3 | 10 | 83.33 |"), "{md}");
    // The subset, asked for explicitly.
    let mut sub = args.to_vec();
    sub.extend(["--instances", "0,3"]);
    let md = assert_ok(&pglqmix(&sub, dir));
    assert!(
        md.contains(
            "Instances counted: 2 of the suite's 4 (--instances 0, 3). No episode is missing."
        ),
        "{md}"
    );
    assert!(md.contains("| PP (pp-s3.json) | 2 | 0 | 100.00 |"), "{md}");
    let mut bad = args.to_vec();
    bad.extend(["--instances", "9"]);
    assert_clean_error(&pglqmix(&bad, dir), &["--instances 9", "which has 4"]);
}

#[test]
fn out_of_range_plot_episode_and_success_threshold_are_errors() {
    let tmp = tempfile::tempdir().unwrap();
    let dir = tmp.path();
    write_suite(&small_suite(8, 2), dir, "s.json");
    assert_ok(&pglqmix(
        &[
            "plan", "--algo", "cbs", "--suite", "s.json", "--out", "cbs.json",
        ],
        dir,
    ));
    let o = pglqmix(
        &[
            "report",
            "paths",
            "--suite",
            "s.json",
            "--trajectories",
            "cbs.json",
            "--out",
            "r",
            "--plot-episode",
            "7",
        ],
        dir,
    );
    assert_clean_error(&o, &["--plot-episode 7", "which has 2 (0 to 1)"]);
    std::fs::create_dir_all(dir.join("runs")).unwrap();
    for th in ["80", "0", "-1"] {
        let flag = format!("--success-threshold={th}");
        let o = pglqmix(&["report", "curves", "--runs", "runs", &flag], dir);
        assert_clean_error(&o, &["success_threshold", "(0, 1]"]);
    }
}
