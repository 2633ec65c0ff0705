//! Criterion benchmarks of the report's per-episode work, each checking what it times first:
//! B-spline smoothing of A* routes, exact clearance of the smoothed samples, and the whole
//! Table 4 measurement of one episode (4 UAVs) on generated 20³ and 40³ instances.
//!
//! Run: `CARGO_TARGET_DIR=... cargo bench -p pgl-report --bench paths -- --warm-up-time 1 --measurement-time 3`

use criterion::{black_box, criterion_group, criterion_main, BenchmarkId, Criterion, Throughput};
use pgl_env::{make_instance, Instance, WorldConfig};
use pgl_report::bspline::{polyline_length, SmoothedPath};
use pgl_report::clearance::Obstacles;
use pgl_report::{episode_path_metrics, PathOptions};

fn instance(size: usize) -> Instance {
    make_instance(&WorldConfig::cube(size), 3).expect("default world generates")
}

fn as_f64(route: &[pgl_env::Pos]) -> Vec<[f64; 3]> {
    route
        .iter()
        .map(|p| [p.x as f64, p.y as f64, p.z as f64])
        .collect()
}

fn smoothing(c: &mut Criterion) {
    let mut g = c.benchmark_group("smooth_route");
    for size in [20usize, 40] {
        let inst = instance(size);
        let route = as_f64(&inst.ref_paths[0]);
        // Check: endpoints kept, never longer than the voxel route.
        let s = SmoothedPath::from_route(&route, 8).unwrap();
        assert_eq!(s.points[0], route[0]);
        assert!(s.length() <= polyline_length(&route) + 1e-9);
        g.throughput(Throughput::Elements(s.points.len() as u64));
        g.bench_function(BenchmarkId::new("q8", format!("{size}^3")), |b| {
            b.iter(|| SmoothedPath::from_route(black_box(&route), 8))
        });
    }
    g.finish();
}

fn clearance(c: &mut Criterion) {
    let mut g = c.benchmark_group("clearance");
    for size in [20usize, 40] {
        let inst = instance(size);
        let obs = Obstacles::with_boundary(&inst.grid);
        let s = SmoothedPath::from_route(&as_f64(&inst.ref_paths[0]), 8).unwrap();
        // Check: at the voxel centres of the route the exact clearance is the environment's
        // distance field.
        for p in &inst.ref_paths[0] {
            let exact = obs.clearance([p.x as f64, p.y as f64, p.z as f64]);
            assert!((exact - inst.distance.get(*p) as f64).abs() < 1e-5);
        }
        g.throughput(Throughput::Elements(s.points.len() as u64));
        g.bench_function(
            BenchmarkId::new("smoothed_samples", format!("{size}^3")),
            |b| {
                b.iter(|| {
                    s.points
                        .iter()
                        .map(|&p| obs.clearance(black_box(p)))
                        .fold(f64::INFINITY, f64::min)
                })
            },
        );
    }
    g.finish();
}

fn episode(c: &mut Criterion) {
    let mut g = c.benchmark_group("episode_path_metrics");
    for size in [20usize, 40] {
        let inst = instance(size);
        let opts = PathOptions::default();
        // Check: the raw minimum clearance is the distance field's minimum over the routes.
        let m = episode_path_metrics(&inst.grid, &inst.ref_paths, &opts).unwrap();
        let field_min = inst
            .ref_paths
            .iter()
            .flatten()
            .map(|&p| inst.distance.get(p) as f64)
            .fold(f64::INFINITY, f64::min);
        assert!((m.raw.min_obstacle_dist - field_min).abs() < 1e-5);
        g.bench_function(BenchmarkId::new("4_uavs", format!("{size}^3")), |b| {
            b.iter(|| episode_path_metrics(black_box(&inst.grid), &inst.ref_paths, &opts))
        });
    }
    g.finish();
}

criterion_group!(benches, smoothing, clearance, episode);
criterion_main!(benches);
