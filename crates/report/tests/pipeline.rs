//! End-to-end tests of the report pipelines on real exported files: a suite generated and
//! exported by `pgl-env`, trajectory files in its format, and run directories shaped like the
//! learner's. Checks that the numbers in the written tables are the ones re-derivable by hand
//! from the inputs.

use std::fs;
use std::path::{Path, PathBuf};

use pgl_env::{DistanceField, EpisodeTrajectory, Outcome, Pos, Suite, SuiteFile, TrajectoryFile};
use pgl_report::paths::PathOptions;
use pgl_report::pipeline::{curves_report, expand_run_dirs, paths_report, PathsRequest};
use pgl_report::CurveSpec;

/// Exports a small suite and returns its file, path and instances.
fn suite(dir: &Path) -> (SuiteFile, PathBuf, Vec<pgl_env::Instance>) {
    let s = Suite::new(10, 11, 3);
    let instances = s.instances().unwrap();
    let file = SuiteFile::new(&s, &instances);
    let path = dir.join("suite.json");
    file.write(&path).unwrap();
    (file, path, instances)
}

/// A trajectory file whose UAVs follow their A* reference paths (collisions ignored), each
/// optionally delayed by `wait` steps at the start.
fn astar_file(
    file: &SuiteFile,
    insts: &[pgl_env::Instance],
    algo: &str,
    wait: usize,
) -> TrajectoryFile {
    let episodes = insts
        .iter()
        .enumerate()
        .map(|(k, inst)| EpisodeTrajectory {
            instance: k,
            paths: inst
                .ref_paths
                .iter()
                .map(|p| {
                    std::iter::repeat_n(p[0], wait)
                        .chain(p.iter().copied())
                        .map(|q| q.to_array())
                        .collect()
                })
                .collect(),
            outcome: Outcome::Success,
            claimed: None,
        })
        .collect();
    TrajectoryFile::new(file.suite_ref(), algo, episodes)
}

/// Decodes a PNG file whole (the frame must be complete) and returns its size.
fn png_size(path: &Path) -> (u32, u32) {
    let dec = png::Decoder::new(std::io::BufReader::new(fs::File::open(path).unwrap()));
    let mut r = dec.read_info().unwrap();
    let mut buf = vec![0; r.output_buffer_size()];
    let info = r.next_frame(&mut buf).unwrap();
    assert!(buf.iter().any(|&b| b != 255), "{} is blank", path.display());
    (info.width, info.height)
}

#[test]
fn paths_report_on_an_exported_suite() {
    let dir = tempfile::tempdir().unwrap();
    let (file, suite_path, insts) = suite(dir.path());
    let cbs = dir.path().join("cbs.json");
    astar_file(&file, &insts, "cbs", 0).write(&cbs).unwrap();
    let late = dir.path().join("late.json");
    astar_file(&file, &insts, "qmix", 2).write(&late).unwrap();
    let out = dir.path().join("out");
    let req = PathsRequest {
        suite: suite_path.clone(),
        trajectories: vec![late.clone()],
        reference: Some(cbs.clone()),
        out: out.clone(),
        options: PathOptions::default(),
        include_failed: false,
        plot_episode: Some(1),
        instances: None,
    };
    let o = paths_report(&req).unwrap();
    assert!(o.markdown.contains("Optimality gap against CBS"));
    assert!(o.markdown.contains("Failures by first violation"));
    assert_eq!(o.files.len(), 12);
    for name in [
        "paths.md",
        "table4_smoothed.csv",
        "table4_raw.csv",
        "episodes.csv",
        "gap.csv",
        "failures.csv",
        "episode1_qmix.svg",
        "episode1_cbs.svg",
    ] {
        assert!(out.join(name).is_file(), "{name} missing");
    }
    // Every projection also as PNG, and an isometric still per algorithm.
    for algo in ["qmix", "cbs"] {
        let (w, _) = png_size(&out.join(format!("episode1_{algo}.png")));
        assert_eq!(w, pgl_report::png::routes::ROUTES_WIDTH);
        let size = png_size(&out.join(format!("episode1_{algo}_iso.png")));
        assert_eq!(size, pgl_report::png::iso::ISO_SIZE);
    }
    // Same routes, two waits at the start per UAV: flight length ratio exactly 1, sum of
    // costs ratio (Σ (L_i + 2)) / Σ L_i.
    let gap = fs::read_to_string(out.join("gap.csv")).unwrap();
    let row: Vec<&str> = gap.lines().nth(1).unwrap().split(',').collect();
    let header: Vec<&str> = gap.lines().next().unwrap().split(',').collect();
    let col = |k: &str| row[header.iter().position(|h| *h == k).unwrap()];
    assert_eq!(col("length_ratio_mean"), "1");
    let expect: Vec<f64> = insts
        .iter()
        .map(|i| {
            let l: usize = i.ref_paths.iter().map(|p| p.len() - 1).sum();
            (l + 2 * i.ref_paths.len()) as f64 / l as f64
        })
        .collect();
    let mean = expect.iter().sum::<f64>() / expect.len() as f64;
    assert!((col("soc_ratio_mean").parse::<f64>().unwrap() - mean).abs() < 1e-12);

    // Raw Table 4 numbers re-derived from the suite: per episode, min over all route voxels
    // of the environment's distance field; the mean over episodes is the table cell.
    let raw = fs::read_to_string(out.join("table4_raw.csv")).unwrap();
    let header: Vec<&str> = raw.lines().next().unwrap().split(',').collect();
    let qmix: Vec<&str> = raw
        .lines()
        .find(|l| l.starts_with("QMIX"))
        .unwrap()
        .split(',')
        .collect();
    let get = |k: &str| {
        qmix[header.iter().position(|h| *h == k).unwrap()]
            .parse::<f64>()
            .unwrap()
    };
    let per_episode_min: Vec<f64> = insts
        .iter()
        .map(|i| {
            let f = DistanceField::new(&i.grid);
            i.ref_paths
                .iter()
                .flatten()
                .map(|&p| f.get(p) as f64)
                .fold(f64::INFINITY, f64::min)
        })
        .collect();
    let want = per_episode_min.iter().sum::<f64>() / per_episode_min.len() as f64;
    assert!((get("min_obstacle_dist_mean") - want).abs() < 1e-5);
    let lens: Vec<f64> = insts
        .iter()
        .flat_map(|i| i.ref_paths.iter().map(|p| (p.len() - 1) as f64))
        .collect();
    let avg_len_by_episode: Vec<f64> = insts
        .iter()
        .map(|i| {
            i.ref_paths
                .iter()
                .map(|p| (p.len() - 1) as f64)
                .sum::<f64>()
                / i.ref_paths.len() as f64
        })
        .collect();
    assert!(!lens.is_empty());
    let want = avg_len_by_episode.iter().sum::<f64>() / avg_len_by_episode.len() as f64;
    assert!((get("avg_path_len_mean") - want).abs() < 1e-9);

    // Smoothed routes are never longer than raw ones.
    let sm = fs::read_to_string(out.join("table4_smoothed.csv")).unwrap();
    let sq: Vec<&str> = sm
        .lines()
        .find(|l| l.starts_with("QMIX"))
        .unwrap()
        .split(',')
        .collect();
    let sh: Vec<&str> = sm.lines().next().unwrap().split(',').collect();
    let s_len: f64 = sq[sh.iter().position(|h| *h == "avg_path_len_mean").unwrap()]
        .parse()
        .unwrap();
    assert!(s_len <= get("avg_path_len_mean") + 1e-9);

    // A trajectory file from another suite is refused.
    let other = Suite::new(10, 12, 3);
    let other_file = SuiteFile::new(&other, &other.instances().unwrap());
    let foreign = dir.path().join("foreign.json");
    TrajectoryFile::new(other_file.suite_ref(), "vdn", vec![])
        .write(&foreign)
        .unwrap();
    let bad = PathsRequest {
        trajectories: vec![foreign],
        ..req
    };
    let e = paths_report(&bad).unwrap_err();
    assert!(e.to_string().contains("not on"), "{e}");
}

#[test]
fn paths_report_rejects_routes_off_the_map() {
    let dir = tempfile::tempdir().unwrap();
    let (file, suite_path, _) = suite(dir.path());
    let ep = EpisodeTrajectory {
        instance: 0,
        paths: vec![vec![[0, 0, 0], [Pos::new(10, 0, 0).x, 0, 0]]],
        outcome: Outcome::Success,
        claimed: None,
    };
    let t = dir.path().join("t.json");
    TrajectoryFile::new(file.suite_ref(), "vdn", vec![ep])
        .write(&t)
        .unwrap();
    let req = PathsRequest {
        suite: suite_path,
        trajectories: vec![t],
        reference: None,
        out: dir.path().join("out"),
        options: PathOptions::default(),
        include_failed: false,
        plot_episode: None,
        instances: None,
    };
    assert!(paths_report(&req)
        .unwrap_err()
        .to_string()
        .contains("outside"));
}

fn write_run(root: &Path, name: &str, algo: &str, seed: u64, scale: f64) {
    let d = root.join(name);
    fs::create_dir_all(&d).unwrap();
    let mut csv = String::from(
        "env_steps,episodes,updates,wall_s,epsilon,loss,eval_return_mean,eval_return_std,\
         eval_success_rate,eval_collision_rate,eval_timeout_rate,eval_path_len_mean,\
         eval_path_len_max,eval_wall_s\n",
    );
    for k in 1..=100 {
        let s = 200 * k;
        let r = scale * (1.0 - (-(s as f64) / 4000.0).exp());
        let succ = (s as f64 / 10_000.0).min(1.0);
        csv.push_str(&format!(
            "{s},{k},{k},1.0,0.1,NaN,{r},1.0,{succ},0,0,10,12,0.1\n"
        ));
    }
    fs::write(d.join("metrics.csv"), csv).unwrap();
    fs::write(
        d.join("summary.json"),
        format!(r#"{{"algo":"{algo}","grid":20,"seed":{seed},"env_steps":20000}}"#),
    )
    .unwrap();
}

#[test]
fn curves_report_on_run_directories() {
    let dir = tempfile::tempdir().unwrap();
    let runs = dir.path().join("runs");
    write_run(&runs, "pgl-qmix-20-s1", "pgl-qmix", 1, 100.0);
    write_run(&runs, "pgl-qmix-20-s2", "pgl-qmix", 2, 110.0);
    write_run(&runs, "vdn-20-s1", "vdn", 1, 80.0);
    assert_eq!(
        expand_run_dirs(std::slice::from_ref(&runs)).unwrap().len(),
        3
    );
    let out = dir.path().join("report");
    let o = curves_report(&[runs], &CurveSpec::default(), &out).unwrap();
    for name in [
        "curves.md",
        "table2.csv",
        "table3.csv",
        "runs.csv",
        "reward_20.svg",
        "success_20.svg",
    ] {
        assert!(out.join(name).is_file(), "{name} missing");
    }
    for name in ["reward_20.png", "success_20.png"] {
        assert_eq!(
            png_size(&out.join(name)),
            pgl_report::png::curves::CURVE_SIZE
        );
    }
    // Success s/10⁴ first reaches 0.8 at 8,000 steps in every run.
    assert!(
        o.markdown
            .contains("| PGL-QMIX | 20³ | 2 | 0.80 ± 0.00 | 100.00 ± 0.00 | 100.0 ± 0.0 |"),
        "{}",
        o.markdown
    );
    assert!(o
        .markdown
        .contains("| VDN | 20³ | 1 | 0.80 | 100.00 | 100.0 |"));
    let svg = fs::read_to_string(out.join("reward_20.svg")).unwrap();
    assert!(svg.contains("PGL-QMIX (2 seeds)") && svg.contains("VDN (1 seed)"));
    assert!(expand_run_dirs(&[dir.path().join("nothing")]).is_err());

    // A run that has only its header (training just started) is skipped and named.
    let fresh = dir.path().join("runs").join("qmix-20-s9");
    fs::create_dir_all(&fresh).unwrap();
    fs::write(
        fresh.join("metrics.csv"),
        "env_steps,eval_return_mean,eval_success_rate\n",
    )
    .unwrap();
    let o = curves_report(&[dir.path().join("runs")], &CurveSpec::default(), &out).unwrap();
    assert!(o.markdown.contains("3 run(s)") && o.markdown.contains("Skipped, too short"));
    assert!(o.markdown.contains("qmix-20-s9 (0 evaluation(s))"));
}
