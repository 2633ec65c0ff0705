//! Unit tests of one environment's dynamics, observations, masks and re-planning.

use super::*;
use crate::astar::AstarOptions;
use crate::config::ReplanBy;
use crate::grid::{Dims, Grid};
use crate::scenario::Scenario;

/// Two UAVs on an empty 6x6x6 grid: 0 goes (1,1,1) → (4,1,1), 1 goes (1,3,1) → (1,3,4).
fn inst() -> Arc<Instance> {
    let sc = Scenario {
        starts: vec![Pos::new(1, 1, 1), Pos::new(1, 3, 1)],
        targets: vec![Pos::new(4, 1, 1), Pos::new(1, 3, 4)],
    };
    Arc::new(Instance::from_parts(Grid::empty(Dims::cube(6)), sc, AstarOptions::default()).unwrap())
}

fn env(cfg: &EnvConfig) -> Env {
    Env::new(cfg, inst(), true).unwrap()
}

const PX: u8 = 0;
const MX: u8 = 1;
const PY: u8 = 2;
const PZ: u8 = 4;
const STAY: u8 = 6;

#[test]
fn reaching_targets_succeeds_with_bonuses() {
    let cfg = EnvConfig::default();
    let mut e = env(&cfg);
    let mut last = StepInfo::default();
    for _ in 0..3 {
        last = e.step(&[PX, PZ]).unwrap();
    }
    assert!(last.terminated && !last.truncated);
    assert_eq!(last.terms.arrival, 2.0 * cfg.reward.arrival_bonus);
    assert_eq!(last.terms.success, cfg.reward.success_bonus);
    assert_eq!(e.outcome(), Some(Outcome::Success));
    let st = e.stats(0);
    assert_eq!((st.steps, st.arrived), (3, 2));
    assert_eq!(st.path_lengths, vec![3.0, 3.0]);
    // After the end nothing moves and the reward is zero.
    assert_eq!(e.step(&[MX, MX]).unwrap(), StepInfo::default());
    assert_eq!(e.positions(), &[Pos::new(4, 1, 1), Pos::new(1, 3, 4)]);
    let tr = e.episode_trajectory(5);
    assert_eq!(tr.paths[0].len(), 4);
    assert_eq!(tr.instance, 5);
}

#[test]
fn collision_terminates_or_is_cancelled() {
    let cfg = EnvConfig::default();
    let mut e = env(&cfg);
    // Both UAVs move into (1,2,1).
    let info = e.step(&[PY, 3]).unwrap();
    assert!(info.terminated && info.collisions == 1);
    assert_eq!(info.terms.collision, -cfg.reward.collision_penalty);
    assert_eq!(e.outcome(), Some(Outcome::Collision));

    let soft = EnvConfig {
        terminate_on_collision: false,
        ..EnvConfig::default()
    };
    let mut e = env(&soft);
    let info = e.step(&[PY, 3]).unwrap();
    assert!(!info.terminated && !info.truncated);
    assert_eq!(
        e.positions(),
        &[Pos::new(1, 1, 1), Pos::new(1, 3, 1)],
        "moves cancelled"
    );
    // Both then reach their targets, but after a collision the mission has failed.
    for _ in 0..3 {
        e.step(&[PX, PZ]).unwrap();
    }
    assert!(e.is_done());
    assert_eq!(e.outcome(), Some(Outcome::Collision));
}

#[test]
fn time_and_distance_limits_truncate() {
    let cfg = EnvConfig {
        max_steps: 2,
        ..EnvConfig::default()
    };
    let mut e = env(&cfg);
    assert!(!e.step(&[STAY, STAY]).unwrap().truncated);
    let info = e.step(&[STAY, STAY]).unwrap();
    assert!(info.truncated && !info.terminated);
    assert_eq!(e.outcome(), Some(Outcome::Timeout));
    let cfg = EnvConfig {
        d_lmax: Some(1.5),
        ..EnvConfig::default()
    };
    let mut e = env(&cfg);
    e.step(&[PX, STAY]).unwrap();
    assert!(e.step(&[PX, STAY]).unwrap().truncated);
}

#[test]
fn observation_fields() {
    let cfg = EnvConfig::default();
    let mut e = env(&cfg);
    e.step(&[PX, STAY]).unwrap();
    let l = *e.layout();
    let mut o = vec![f32::NAN; 2 * l.obs_dim];
    e.write_obs(&mut o);
    let a = &o[..l.obs_dim];
    // UAV 0 at (2,1,1) in a 6³ grid: ext = 5.
    assert_eq!(&a[l.pos..l.pos + 3], &[0.4, 0.2, 0.2]);
    assert_eq!(&a[l.target..l.target + 3], &[0.8, 0.2, 0.2]);
    assert_eq!(&a[l.rel_target..l.rel_target + 3], &[0.4, 0.0, 0.0]);
    assert_eq!(a[l.arrived], 0.0);
    // Boundary distance 2 (y = -1 and z = -1 are 2 away): 2/3.
    assert!((a[l.obstacle_dist] - 2.0 / 3.0).abs() < 1e-6);
    // Clearance +x: (3,1,1),(4,1,1),(5,1,1) free → 3/3; −x: (1,1,1),(0,1,1) → 2/3; −y: 1/3.
    assert_eq!(a[l.clearance], 1.0);
    assert!((a[l.clearance + 1] - 2.0 / 3.0).abs() < 1e-6);
    assert!((a[l.clearance + 3] - 1.0 / 3.0).abs() < 1e-6);
    // UAV 1 at (1,3,1): offset (−1, 2, 0), distance √5 ≤ 3: visible.
    let other = &a[l.others..l.others + 5];
    assert_eq!(other[0], 1.0);
    assert_eq!(&other[1..4], &[-1.0 / 3.0, 2.0 / 3.0, 0.0]);
    assert!((other[4] - 5f32.sqrt() / 3.0).abs() < 1e-6);
    assert_eq!(&a[l.agent_id..l.agent_id + 2], &[1.0, 0.0]);
    assert_eq!(a[l.last_action + PX as usize], 1.0);
    assert_eq!(a[l.last_action..l.last_action + 7].iter().sum::<f32>(), 1.0);
    // Prior: first node ahead is (3,1,1); mask set.
    assert_eq!(&a[l.prior..l.prior + 3], &[1.0 / 3.0, 0.0, 0.0]);
    assert_eq!(a[l.prior + 4], 1.0);
    assert!(o.iter().all(|v| v.is_finite()));
    let mut s = vec![f32::NAN; l.state_dim];
    e.write_state(&mut s);
    assert!(s.iter().all(|v| v.is_finite()));
    assert_eq!(s[l.state_dim - 1], 1.0 / 200.0);
    // No-Prior: shorter observation, same leading fields.
    let np = EnvConfig {
        prior: crate::config::PriorConfig {
            enabled: false,
            ..Default::default()
        },
        ..EnvConfig::default()
    };
    let e2 = Env::new(&np, inst(), false).unwrap();
    // Without the prior both the K entries and the move hint go.
    assert_eq!(e2.layout().obs_dim, l.obs_dim - 5 * 8 - 6);
}

#[test]
fn avail_masks() {
    let mut e = env(&EnvConfig::default());
    let mut av = vec![0.0; 14];
    e.write_avail(&mut av);
    assert!(av.iter().all(|&v| v == 1.0));
    let cfg = EnvConfig {
        mask_blocked_moves: true,
        ..EnvConfig::default()
    };
    let mut e2 = Env::new(&cfg, inst(), false).unwrap();
    e2.step(&[MX, STAY]).unwrap();
    e2.write_avail(&mut av);
    assert_eq!(av[MX as usize], 0.0, "x = 0 face");
    for _ in 0..3 {
        e.step(&[PX, STAY]).unwrap();
    }
    e.write_avail(&mut av);
    assert_eq!(
        &av[..7],
        &[0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 1.0],
        "arrived UAV can only stay"
    );
    assert!(e.step(&[9, 0]).is_err());
    assert!(e.step(&[0]).is_err());
}

#[test]
fn swap_and_finished_uav_in_the_way_are_collisions() {
    let cfg = EnvConfig::default();
    // Swap: UAV 0 at (1,1,1), UAV 1 moved next to it at (1,2,1), then they exchange.
    let mut e = env(&cfg);
    e.step(&[STAY, 3]).unwrap();
    let info = e.step(&[PY, 3]).unwrap();
    assert!(info.terminated);
    assert_eq!(
        e.last_collisions()[0].kind,
        crate::rules::CollisionKind::Swap
    );
    // UAV 0 finishes at (4,1,1); UAV 1 then flies into that voxel.
    let sc = Scenario {
        starts: vec![Pos::new(3, 1, 1), Pos::new(4, 3, 1)],
        targets: vec![Pos::new(4, 1, 1), Pos::new(4, 0, 1)],
    };
    let inst = Arc::new(
        Instance::from_parts(Grid::empty(Dims::cube(6)), sc, AstarOptions::default()).unwrap(),
    );
    let mut e = Env::new(&cfg, inst, false).unwrap();
    let info = e.step(&[PX, 3]).unwrap();
    assert_eq!(info.terms.arrival, cfg.reward.arrival_bonus);
    assert!(e.arrived()[0] && !info.terminated);
    // UAV 0's action is ignored (it stays); UAV 1 moves −y into (4,1,1).
    let info = e.step(&[MX, 3]).unwrap();
    assert!(info.terminated);
    assert_eq!(e.positions()[0], Pos::new(4, 1, 1));
    assert_eq!(
        e.last_collisions()[0].kind,
        crate::rules::CollisionKind::SameVoxel
    );
    assert_eq!(e.outcome(), Some(Outcome::Collision));
}

#[test]
fn leaving_the_grid_gives_a_finite_blind_observation() {
    let cfg = EnvConfig::default();
    let mut e = env(&cfg);
    e.step(&[MX, STAY]).unwrap();
    assert!(e.step(&[MX, STAY]).unwrap().terminated);
    assert_eq!(e.positions()[0], Pos::new(-1, 1, 1));
    let l = *e.layout();
    let mut o = vec![f32::NAN; 2 * l.obs_dim];
    e.write_obs(&mut o);
    assert!(o.iter().all(|v| v.is_finite()));
    assert_eq!(o[l.obstacle_dist], 0.0);
    assert!(o[l.clearance..l.clearance + 6].iter().all(|&c| c == 0.0));
    let mut s = vec![f32::NAN; l.state_dim];
    e.write_state(&mut s);
    assert!(s.iter().all(|v| v.is_finite()));
}

/// A wall at x = 2 (open only at y = 4) between a UAV at (1,1,1) and its target (3,1,1):
/// the straight line is 2 voxels, the route around the wall 8 moves.
fn walled() -> Arc<Instance> {
    let d = Dims::cube(6);
    let mut g = Grid::empty(d);
    for y in 0..4 {
        for z in 0..6 {
            g.set_blocked(Pos::new(2, y, z), true);
        }
    }
    for y in 5..6 {
        for z in 0..6 {
            g.set_blocked(Pos::new(2, y, z), true);
        }
    }
    let sc = Scenario {
        starts: vec![Pos::new(1, 1, 1)],
        targets: vec![Pos::new(3, 1, 1)],
    };
    Arc::new(Instance::from_parts(g, sc, AstarOptions::default()).unwrap())
}

#[test]
fn geodesic_shaping_pays_every_move_of_the_detour() {
    let mut cfg = EnvConfig::default();
    cfg.world.scenario.n_uavs = 1;
    cfg.reward.shaping_distance = ShapingDistance::Geodesic;
    cfg.reward.gamma = 1.0;
    let mut e = Env::new(&cfg, walled(), true).unwrap();
    assert_eq!(
        e.instance().geodesic_to_target(0, Pos::new(1, 1, 1)),
        Some(8)
    );
    assert_eq!(e.instance().geodesic_to_target(0, Pos::new(2, 1, 1)), None);
    assert_eq!(e.instance().geodesic_to_target(0, Pos::new(-1, 1, 1)), None);
    // The detour: +y three times, +x twice through the gap, −y three times.
    let route = [PY, PY, PY, PX, PX, 3, 3, 3];
    for (k, &a) in route.iter().enumerate() {
        let info = e.step(&[a]).unwrap();
        // γ = 1: each move along the shortest route pays exactly one voxel.
        assert!(
            (info.terms.shaping - 1.0).abs() < 1e-6,
            "move {k}: {:?}",
            info.terms
        );
    }
    assert_eq!(e.outcome(), Some(Outcome::Success));
    // Euclidean shaping charges the first detour move (it goes away from the target).
    cfg.reward.shaping_distance = ShapingDistance::Euclidean;
    let mut e = Env::new(&cfg, walled(), true).unwrap();
    assert!(e.step(&[PY]).unwrap().terms.shaping < 0.0);
    // Flying into the wall under geodesic shaping: one move worse than where it came from.
    cfg.reward.shaping_distance = ShapingDistance::Geodesic;
    let mut e = Env::new(&cfg, walled(), true).unwrap();
    let info = e.step(&[PX]).unwrap();
    assert!(info.terminated && info.terms.collision < 0.0);
    assert!((info.terms.shaping + 1.0).abs() < 1e-6, "{:?}", info.terms);
}

#[test]
fn a_path_left_is_replanned_from_the_uav_voxel() {
    // A wall at x = 5 with one gap at (5, 1, 1): the path along y = 1 runs through it.
    let mut g = Grid::empty(Dims::cube(10));
    for y in 0..10 {
        for z in 0..10 {
            if (y, z) != (1, 1) {
                g.set_blocked(Pos::new(5, y, z), true);
            }
        }
    }
    let sc = Scenario {
        starts: vec![Pos::new(3, 1, 1)],
        targets: vec![Pos::new(8, 1, 1)],
    };
    let inst = Arc::new(Instance::from_parts(g, sc, AstarOptions::default()).unwrap());
    let mut cfg = EnvConfig::default();
    cfg.world.scenario.n_uavs = 1;
    assert!(cfg.prior.replan_off_path);
    let mut e = Env::new(&cfg, inst.clone(), false).unwrap();
    let l = *e.layout();
    let mut o = vec![0.0; l.obs_dim];
    let hint = |o: &[f32]| o[l.prior_move..l.prior_move + 6].to_vec();
    // On the path: no re-plan, the hint is the path's move (+x).
    e.step(&[PX]).unwrap();
    e.write_obs(&mut o);
    assert_eq!(
        (e.replans(), hint(&o)),
        (0, vec![1.0, 0.0, 0.0, 0.0, 0.0, 0.0])
    );
    // One step up, off the path: re-planned from (4, 1, 2); the new route's first move is
    // back down to the gap (−z).
    e.step(&[PZ]).unwrap();
    e.write_obs(&mut o);
    assert_eq!(e.replans(), 1);
    assert_eq!(e.reference_path(0).first(), Some(&Pos::new(4, 1, 2)));
    assert_eq!(e.reference_path(0).last(), Some(&Pos::new(8, 1, 1)));
    assert_eq!(hint(&o), vec![0.0, 0.0, 0.0, 0.0, 0.0, 1.0]);
    // Following the new path re-plans nothing more.
    e.step(&[5]).unwrap(); // −z
    e.step(&[PX]).unwrap();
    assert_eq!(e.replans(), 1);
    // Without the option a step off the path keeps the offline path (it is still in view).
    cfg.prior.replan_off_path = false;
    let mut e = Env::new(&cfg, inst.clone(), false).unwrap();
    e.step(&[PZ]).unwrap();
    assert_eq!(e.replans(), 0);
    assert_eq!(e.reference_path(0), inst.ref_paths[0].as_slice());
}

#[test]
fn field_and_astar_replanning_both_hold_shortest_paths() {
    use rand::{Rng, SeedableRng};
    let world = crate::world::WorldConfig::cube(20);
    for seed in 1..4u64 {
        let inst = Arc::new(crate::world::make_instance(&world, seed).unwrap());
        let mut envs = [ReplanBy::Field, ReplanBy::Astar].map(|by| {
            let mut cfg = EnvConfig::default();
            cfg.prior.replan_by = by;
            Env::new(&cfg, inst.clone(), false).unwrap()
        });
        let n = inst.n_uavs();
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
        let mut actions = vec![STAY; n];
        for _ in 0..60 {
            if envs[0].is_done() {
                break;
            }
            actions.iter_mut().for_each(|a| *a = rng.gen_range(0..7));
            for e in &mut envs {
                e.step(&actions).unwrap();
            }
            // Paths do not steer the dynamics; each held path is a shortest one from its
            // first node (the UAV's voxel when it was re-planned) to the target.
            assert_eq!(envs[0].positions(), envs[1].positions());
            for e in &envs {
                for i in 0..n {
                    let path = e.reference_path(i);
                    let first = inst.geodesic_to_target(i, path[0]).unwrap();
                    assert_eq!(path.len() as u32, first + 1, "seed {seed} uav {i}");
                    assert_eq!(path.last(), Some(&inst.scenario.targets[i]));
                }
            }
        }
        for e in &envs {
            assert!(
                e.replans() > 0,
                "seed {seed}: random moves re-planned nothing"
            );
        }
    }
}

#[test]
fn a_lost_reference_path_is_replanned_only_when_asked() {
    let sc = Scenario {
        starts: vec![Pos::new(1, 1, 1)],
        targets: vec![Pos::new(10, 1, 1)],
    };
    let inst = Arc::new(
        Instance::from_parts(Grid::empty(Dims::cube(12)), sc, AstarOptions::default()).unwrap(),
    );
    for replan in [false, true] {
        let mut cfg = EnvConfig::default();
        cfg.world.scenario.n_uavs = 1;
        cfg.prior.replan_when_lost = replan;
        cfg.prior.replan_off_path = false;
        let mut e = Env::new(&cfg, inst.clone(), false).unwrap();
        let l = *e.layout();
        let mut o = vec![0.0; l.obs_dim];
        // Three moves up keep the path (distance 3 = r_o) in view, the fourth loses it.
        for k in 0..4 {
            e.step(&[PZ]).unwrap();
            e.write_obs(&mut o);
            let visible = o[l.prior + 4] == 1.0;
            let lost = k == 3;
            assert_eq!(visible, !lost || replan, "replan {replan}, move {k}");
        }
        assert_eq!(e.replans(), usize::from(replan));
        let path = e.reference_path(0);
        if replan {
            assert_eq!(path.first(), Some(&Pos::new(1, 1, 5)));
            assert_eq!(path.last(), Some(&Pos::new(10, 1, 1)));
            assert_eq!(path.len(), 9 + 4 + 1);
        } else {
            assert_eq!(path, inst.ref_paths[0].as_slice());
        }
        // A new episode starts from the offline path again.
        e.reset(None).unwrap();
        assert_eq!(e.reference_path(0), inst.ref_paths[0].as_slice());
        assert_eq!(e.replans(), 0);
    }
}

#[test]
fn the_move_hint_points_along_the_reference_path() {
    let mut cfg = EnvConfig::default();
    cfg.prior.move_hint = true;
    let mut e = env(&cfg);
    let l = *e.layout();
    assert_eq!(l.prior_move_len, 6);
    let mut o = vec![0.0; 2 * l.obs_dim];
    e.write_obs(&mut o);
    // UAV 0 flies +x, UAV 1 flies +z (straight A* paths on the empty grid).
    let hint = |o: &[f32], i: usize| -> Vec<f32> {
        o[i * l.obs_dim + l.prior_move..i * l.obs_dim + l.prior_move + 6].to_vec()
    };
    assert_eq!(hint(&o, 0), vec![1.0, 0.0, 0.0, 0.0, 0.0, 0.0]);
    assert_eq!(hint(&o, 1), vec![0.0, 0.0, 0.0, 0.0, 1.0, 0.0]);
    // One step off the path (UAV 0 moves +y): the first node ahead is diagonal; the hint
    // takes its dominant axis.
    e.step(&[PY, PZ]).unwrap();
    e.write_obs(&mut o);
    assert_eq!(hint(&o, 0).iter().sum::<f32>(), 1.0);
}
