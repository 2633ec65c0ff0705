//! Unit tests of the observation layout and writers.
use super::*;
use crate::prior::first_ahead;

#[test]
fn sizes_for_the_paper_setup() {
    let l = ObsLayout::new(4, 8);
    assert_eq!(l.others, 18);
    assert_eq!(l.agent_id, 33);
    assert_eq!(l.last_action, 37);
    assert_eq!(l.prior, 44);
    assert_eq!(l.obs_dim, 84);
    assert_eq!(l.state_dim, 53);
    // No-Prior ablation: the prior block disappears.
    assert_eq!(ObsLayout::new(4, 0).obs_dim, 44);
    assert_eq!(ObsLayout::new(1, 0).obs_dim, 10 + 1 + 1 + 6 + 1 + 7);
    // The move hint sits before the prior entries; without a prior there is no hint.
    let h = ObsLayout::with_move_hint(4, 8, true);
    assert_eq!((h.prior_move, h.prior, h.obs_dim), (44, 50, 90));
    assert_eq!(ObsLayout::with_move_hint(4, 0, true).obs_dim, 44);
}

/// Five UAVs on an empty 8³ grid around UAV 0 at (3,3,3): UAV 1 two voxels away, 2 one
/// voxel, 3 two voxels (ties with 1: lower index first), 4 out of sight (distance 5).
fn crowd(cfg: &EnvConfig) -> Env {
    use crate::astar::AstarOptions;
    use crate::grid::{Grid, Pos};
    use crate::scenario::Scenario;
    use crate::world::Instance;
    let starts = vec![
        Pos::new(3, 3, 3),
        Pos::new(5, 3, 3),
        Pos::new(3, 4, 3),
        Pos::new(3, 3, 1),
        Pos::new(0, 7, 7),
    ];
    let targets = vec![
        Pos::new(7, 7, 7),
        Pos::new(7, 0, 0),
        Pos::new(0, 7, 0),
        Pos::new(0, 0, 7),
        Pos::new(7, 0, 7),
    ];
    let inst = Instance::from_parts(
        Grid::empty(Dims::cube(8)),
        Scenario { starts, targets },
        AstarOptions::default(),
    )
    .unwrap();
    Env::new(cfg, std::sync::Arc::new(inst), false).unwrap()
}

fn obs_of(e: &Env) -> Vec<f32> {
    let mut o = vec![f32::NAN; 5 * e.layout().obs_dim];
    e.write_obs(&mut o);
    o
}

#[test]
fn nearest_neighbours_are_sorted_and_padded() {
    let cfg = EnvConfig {
        neighbours: Some(3),
        agent_id: false,
        ..EnvConfig::default()
    };
    let e = crowd(&cfg);
    let l = *e.layout();
    assert_eq!((l.others_slots, l.agent_id_len), (3, 0));
    assert_eq!(l.last_action, l.agent_id);
    let o = obs_of(&e);
    let slot = |k: usize| o[l.others + 5 * k..l.others + 5 * (k + 1)].to_vec();
    // Nearest first: UAV 2 (0,1,0), then the tie at distance 2 in index order: 1, then 3.
    assert_eq!(slot(0), vec![1.0, 0.0, 1.0 / 3.0, 0.0, 1.0 / 3.0]);
    assert_eq!(slot(1), vec![1.0, 2.0 / 3.0, 0.0, 0.0, 2.0 / 3.0]);
    assert_eq!(slot(2), vec![1.0, 0.0, 0.0, -2.0 / 3.0, 2.0 / 3.0]);
    // With more slots than visible UAVs the rest stay zero (UAV 4 is out of sight).
    let wide = EnvConfig {
        neighbours: Some(6),
        ..cfg.clone()
    };
    let e = crowd(&wide);
    let l6 = *e.layout();
    let o6 = obs_of(&e);
    assert_eq!(&o6[l6.others..l6.others + 15], &o[l.others..l.others + 15]);
    assert!(o6[l6.others + 15..l6.others + 30].iter().all(|&v| v == 0.0));
}

#[test]
fn nearest_layout_does_not_depend_on_n() {
    let cfg = EnvConfig {
        neighbours: Some(4),
        agent_id: false,
        ..EnvConfig::default()
    };
    assert!(cfg.obs_independent_of_n());
    let dims: Vec<usize> = [1, 4, 16]
        .iter()
        .map(|&n| ObsLayout::of(&cfg, n).obs_dim)
        .collect();
    assert!(dims.iter().all(|&d| d == dims[0]));
    // The paper's layout grows with N (other-UAV slots and the agent id).
    let paper = EnvConfig::default();
    assert!(!paper.obs_independent_of_n());
    assert_eq!(
        ObsLayout::of(&paper, 8).obs_dim - ObsLayout::of(&paper, 4).obs_dim,
        4 * OTHER_ENTRY + 4
    );
    // Without the give-way flags the default layout is the one every run up to ce3b17b used;
    // the flags (the default since) add six floats after the last action.
    let no_flags = EnvConfig {
        give_way_hint: false,
        ..EnvConfig::default()
    };
    assert_eq!(
        ObsLayout::of(&no_flags, 4),
        ObsLayout::with_move_hint(4, 8, true)
    );
    assert_eq!(ObsLayout::of(&paper, 4).obs_dim, 96);
    assert_eq!(ObsLayout::of(&no_flags, 4).obs_dim, 90);
}

#[test]
fn index_order_slots_are_unchanged() {
    // Without `neighbours` slot j holds UAV j+1 (self skipped) whether visible or not.
    let e = crowd(&EnvConfig::default());
    let l = *e.layout();
    let o = obs_of(&e);
    let slot = |k: usize| o[l.others + 5 * k..l.others + 5 * (k + 1)].to_vec();
    assert_eq!(slot(0), vec![1.0, 2.0 / 3.0, 0.0, 0.0, 2.0 / 3.0]);
    assert_eq!(slot(1), vec![1.0, 0.0, 1.0 / 3.0, 0.0, 1.0 / 3.0]);
    assert_eq!(slot(3), vec![0.0; 5]);
    assert_eq!(&o[l.agent_id..l.agent_id + 5], &[1.0, 0.0, 0.0, 0.0, 0.0]);
}

#[test]
fn neighbour_intent_adds_arrival_and_the_intended_move() {
    let cfg = EnvConfig {
        neighbours: Some(3),
        agent_id: false,
        neighbour_intent: true,
        ..EnvConfig::default()
    };
    let e = crowd(&cfg);
    let l = *e.layout();
    assert_eq!(l.other_entry, OTHER_ENTRY_INTENT);
    assert_eq!(l.agent_id, l.others + 9 * 3);
    let o = obs_of(&e);
    let slot = |k: usize| o[l.others + 9 * k..l.others + 9 * (k + 1)].to_vec();
    // The first five floats are the plain slot (same order as without the option).
    let plain = obs_of(&crowd(&EnvConfig {
        neighbour_intent: false,
        ..cfg.clone()
    }));
    let lp = ObsLayout::of(
        &EnvConfig {
            neighbour_intent: false,
            ..cfg.clone()
        },
        5,
    );
    for k in 0..3 {
        assert_eq!(
            slot(k)[..5],
            plain[lp.others + 5 * k..lp.others + 5 * (k + 1)]
        );
    }
    // Nearest is UAV 2 at (3,4,3), flying to (0,7,0); UAV 1 at (5,3,3) to (7,0,0); UAV 3 at
    // (3,3,1) to (0,0,7). Each intends a unit step on one axis towards its target, none has
    // arrived.
    for (k, j) in [(0, 2usize), (1, 1), (2, 3)] {
        let s = slot(k);
        assert_eq!(s[5], 0.0, "slot {k}");
        let step = &s[6..9];
        assert_eq!(
            step.iter().map(|v| v.abs()).sum::<f32>(),
            1.0,
            "slot {k}: {step:?}"
        );
        let path = e.reference_path(j);
        let want = path[first_ahead(path, e.positions()[j])];
        let q = e.positions()[j];
        let got = (
            q.x + step[0] as i32,
            q.y + step[1] as i32,
            q.z + step[2] as i32,
        );
        assert_eq!(got, (want.x, want.y, want.z), "slot {k}");
    }
    // The option needs the prior.
    let bad = EnvConfig {
        prior: crate::config::PriorConfig {
            enabled: false,
            ..Default::default()
        },
        ..cfg
    };
    let err = bad.validate().unwrap_err().to_string();
    assert!(
        err.contains("neighbour_intent") && err.contains("prior.enabled"),
        "{err}"
    );
}

#[test]
fn give_way_hint_flags_the_moves_right_of_way_would_mask() {
    let hinted = EnvConfig {
        give_way_hint: true,
        ..EnvConfig::default()
    };
    let masked = EnvConfig {
        right_of_way: true,
        ..EnvConfig::default()
    };
    let unflagged = EnvConfig {
        give_way_hint: false,
        ..EnvConfig::default()
    };
    let masked = EnvConfig {
        give_way_hint: false,
        ..masked
    };
    let (h, m, plain) = (crowd(&hinted), crowd(&masked), crowd(&unflagged));
    let (lh, lp) = (*h.layout(), *plain.layout());
    assert_eq!((lh.give_way, lh.give_way_len), (lp.last_action + 7, 6));
    assert_eq!(lh.obs_dim, lp.obs_dim + 6);
    assert_eq!(lp.give_way_len, 0);
    let (oh, op) = (obs_of(&h), obs_of(&plain));
    let mut avail = [vec![0.0; 5 * 7], vec![0.0; 5 * 7]];
    m.write_avail(&mut avail[0]);
    plain.write_avail(&mut avail[1]);
    let mut flagged = 0;
    for i in 0..5 {
        let a = &oh[i * lh.obs_dim..(i + 1) * lh.obs_dim];
        let b = &op[i * lp.obs_dim..(i + 1) * lp.obs_dim];
        // Every other field is where it was, with the same values.
        assert_eq!(&a[..lh.give_way], &b[..lp.give_way]);
        assert_eq!(&a[lh.give_way + 6..], &b[lp.give_way..]);
        for k in 0..6 {
            let masked_by_rule = avail[1][i * 7 + k] == 1.0 && avail[0][i * 7 + k] == 0.0;
            assert_eq!(
                a[lh.give_way + k] == 1.0,
                masked_by_rule,
                "UAV {i}, move {k}"
            );
            flagged += usize::from(masked_by_rule);
        }
    }
    // UAV 2 is next to UAV 0: 0 may not enter 2's voxel, and 2 gives way around 0.
    assert!(oh[lh.give_way + Action::PlusY.index()] == 1.0 && flagged > 2);
}

#[test]
fn move_towards_follows_the_dominant_axis() {
    assert_eq!(move_towards(&[1.0, 0.0, 0.0]), 0);
    assert_eq!(move_towards(&[-1.0, 0.0, 0.0]), 1);
    assert_eq!(move_towards(&[0.0, 0.33, 0.0]), 2);
    assert_eq!(move_towards(&[0.0, -0.33, 0.0]), 3);
    assert_eq!(move_towards(&[0.0, 0.0, 0.67]), 4);
    assert_eq!(move_towards(&[0.33, -0.67, -0.67]), 3);
    assert_eq!(move_towards(&[0.33, 0.2, -0.67]), 5);
}
