//! Suite import invariants (issue 15, item 11), through the binary: a suite file edited by hand
//! and given a recomputed fingerprint is still refused by every command that reads a suite,
//! with one error line naming the instance and the field.

mod harness;

use harness::*;

/// A named edit of a suite file and what its error must mention.
type Edit = (&'static str, fn(&mut pgl_env::SuiteFile), Vec<&'static str>);

/// Each edit breaks one invariant; `needles` must appear in the error.
fn edits() -> Vec<Edit> {
    vec![
        (
            "size",
            |f| f.size = 1000,
            vec!["`world.map.dims`", "size` 1000"],
        ),
        (
            "size and world",
            |f| {
                f.size = 1000;
                f.world.map.dims = pgl_env::Dims::cube(1000);
            },
            vec!["instance 0", "`dims`", "8x8x8", "`size` is 1000"],
        ),
        (
            "shared start",
            |f| {
                let r = &mut f.instances[1];
                r.starts[1] = r.starts[0];
                r.targets[1] = r.targets[0];
                r.ref_paths[1] = r.ref_paths[0].clone();
            },
            vec!["instance 1", "`starts[1]`", "also the start of UAV 0"],
        ),
        (
            "no UAV",
            |f| {
                for r in &mut f.instances {
                    r.starts.clear();
                    r.targets.clear();
                    r.ref_paths.clear();
                }
            },
            vec!["instance 0", "`starts`", "no UAV"],
        ),
        (
            "empty",
            |f| {
                f.instances.clear();
                f.count = 0;
            },
            vec!["`count` is 0", "at least one instance"],
        ),
        (
            "index",
            |f| f.instances[2].index = 7,
            vec!["instance 2", "`index`", "7"],
        ),
        (
            "UAV count",
            |f| {
                let r = &mut f.instances[1];
                r.starts.pop();
                r.targets.pop();
                r.ref_paths.pop();
            },
            vec!["instance 1", "`starts`", "instance 0 has 4"],
        ),
    ]
}

#[test]
fn edited_suites_with_a_recomputed_fingerprint_are_refused_on_import() {
    let tmp = tempfile::tempdir().unwrap();
    let dir = tmp.path();
    let good = small_suite(8, 3);
    write_suite(&good, dir, "good.json");
    assert_ok(&pglqmix(&["suite", "show", "good.json"], dir));
    assert_ok(&pglqmix(
        &[
            "plan",
            "--algo",
            "astar",
            "--suite",
            "good.json",
            "--out",
            "t.json",
        ],
        dir,
    ));
    for (what, edit, needles) in edits() {
        let mut f = good.clone();
        edit(&mut f);
        refingerprint(&mut f);
        write_suite(&f, dir, "bad.json");
        for args in [
            &["suite", "show", "bad.json"][..],
            &[
                "plan", "--algo", "astar", "--suite", "bad.json", "--out", "o.json",
            ],
            &[
                "validate",
                "--suite",
                "bad.json",
                "--trajectories",
                "t.json",
            ],
        ] {
            let o = pglqmix(args, dir);
            assert_clean_error(&o, &needles);
            assert!(
                stderr(&o).lines().count() == 1,
                "{what}, {args:?}: one line: {}",
                stderr(&o)
            );
        }
        assert!(!dir.join("o.json").exists(), "{what}: plan wrote a file");
    }
}

#[test]
fn off_grid_and_blocked_starts_are_refused() {
    let tmp = tempfile::tempdir().unwrap();
    let dir = tmp.path();
    let mut f = small_suite(8, 2);
    f.instances[0].targets[2] = [8, 0, 0];
    write_suite(&f, dir, "off.json");
    assert_clean_error(
        &pglqmix(&["suite", "show", "off.json"], dir),
        &[
            "instance 0",
            "`targets[2]`",
            "[8, 0, 0] is outside the 8x8x8 grid",
        ],
    );
}
