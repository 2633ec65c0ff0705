//! Right of way between UAVs (`EnvConfig::right_of_way`, ours; docs/ENV.md, "Right of way").
//!
//! A flying UAV `i` must keep out of a voxel `v` when
//! - another UAV is in `v` (it may stay there, or be parked on its target), or
//! - a flying UAV of lower index is next to `v` (it could enter `v` in the same step).
//!
//! Of the flying UAVs next to a free voxel, only the one of lowest index may enter it, and no
//! UAV enters an occupied voxel; so, with every UAV choosing among its available actions, no
//! two UAVs end a step in one voxel and none swap (`right_of_way_prevents_every_conflict`
//! below). Staying is always allowed. The rule reads only the UAVs within two voxels of `i`,
//! well inside the perception radius: each UAV can apply it from what it sees (and the indices
//! its neighbours broadcast), so execution stays decentralised. The price is caution: a UAV
//! may wait where following its neighbour into a voxel being vacated would have been safe,
//! and two UAVs facing each other in a corridor must find a way round.

use crate::grid::Pos;

/// Whether UAV `i` must keep out of voxel `v`: another UAV is in it, or a flying UAV (not
/// `arrived`) of lower index is next to it. The rule as stated, the reference of
/// [`give_way_moves`], which the environment uses.
#[cfg(test)]
pub(crate) fn gives_way(pos: &[Pos], arrived: &[bool], i: usize, v: Pos) -> bool {
    pos.iter()
        .enumerate()
        .any(|(j, &q)| j != i && (q == v || (j < i && !arrived[j] && q.dist2(v) == 1)))
}

/// [`gives_way`] for the six moves of UAV `i` at once (flags in [`crate::Action::MOVES`]
/// order), in one pass over the other UAVs: a UAV at offset `o` from `i` occupies the target
/// voxel of move `m` when `o = m`, and is next to it when `o − m` is a unit step, so only UAVs
/// within two moves of `i` can set a flag.
pub(crate) fn give_way_moves(pos: &[Pos], arrived: &[bool], i: usize) -> [bool; 6] {
    let p = pos[i];
    let mut out = [false; 6];
    for (j, &q) in pos.iter().enumerate() {
        let o = [q.x - p.x, q.y - p.y, q.z - p.z];
        if j == i || o[0].abs() + o[1].abs() + o[2].abs() > 2 {
            continue;
        }
        let claims_neighbours = j < i && !arrived[j];
        for (k, flag) in out.iter_mut().enumerate() {
            // Move k: +1 or −1 (k even or odd) along axis k / 2.
            let mut e = o;
            e[k / 2] -= if k % 2 == 0 { 1 } else { -1 };
            let n1 = e[0].abs() + e[1].abs() + e[2].abs();
            *flag |= n1 == 0 || (claims_neighbours && n1 == 1);
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use std::sync::Arc;

    use proptest::prelude::*;

    use crate::astar::AstarOptions;
    use crate::config::EnvConfig;
    use crate::env::Env;
    use crate::grid::{Action, Dims, Grid, Pos};
    use crate::scenario::Scenario;
    use crate::world::Instance;

    use super::{give_way_moves, gives_way};

    #[test]
    fn the_lower_index_goes_first_and_no_one_enters_an_occupied_voxel() {
        // UAVs 0 and 1 diagonal in the z = 0 plane, both next to (1,0,0) and (0,1,0).
        let pos = [Pos::new(0, 0, 0), Pos::new(1, 1, 0)];
        let flying = [false, false];
        for v in [Pos::new(1, 0, 0), Pos::new(0, 1, 0)] {
            assert!(!gives_way(&pos, &flying, 0, v));
            assert!(gives_way(&pos, &flying, 1, v));
        }
        // Nobody moves into the other's voxel (no swap, no entering a UAV that stays).
        assert!(gives_way(&pos, &flying, 0, pos[1]));
        assert!(gives_way(&pos, &flying, 1, pos[0]));
        // A voxel next to UAV 1 only is free for UAV 1's own moves and for UAV 0.
        assert!(!gives_way(&pos, &flying, 1, Pos::new(2, 1, 0)));
        // A UAV parked on its target claims no neighbour voxel, only its own.
        let parked = [true, false];
        assert!(!gives_way(&pos, &parked, 1, Pos::new(1, 0, 0)));
        assert!(gives_way(&pos, &parked, 1, pos[0]));
    }

    #[test]
    fn the_mask_follows_the_rule() {
        let sc = Scenario {
            starts: vec![Pos::new(1, 1, 1), Pos::new(2, 2, 1)],
            targets: vec![Pos::new(4, 1, 1), Pos::new(2, 4, 1)],
        };
        let inst = Arc::new(
            Instance::from_parts(Grid::empty(Dims::cube(6)), sc, AstarOptions::default()).unwrap(),
        );
        let cfg = EnvConfig {
            right_of_way: true,
            ..EnvConfig::default()
        };
        let e = Env::new(&cfg, inst, false).unwrap();
        let mut av = vec![0.0; 2 * Action::COUNT];
        e.write_avail(&mut av);
        // (2,1,1) and (1,2,1) are next to both: UAV 0 may enter them, UAV 1 may not.
        assert_eq!(av[Action::PlusX.index()], 1.0);
        assert_eq!(av[Action::PlusY.index()], 1.0);
        let a1 = &av[Action::COUNT..];
        assert_eq!(a1[Action::MinusY.index()], 0.0);
        assert_eq!(a1[Action::MinusX.index()], 0.0);
        assert_eq!(a1[Action::PlusX.index()], 1.0);
        assert_eq!(a1[Action::Stay.index()], 1.0);
    }

    proptest! {
        #![proptest_config(ProptestConfig { cases: 64, failure_persistence: None, ..ProptestConfig::default() })]

        /// The six flags of one pass equal the rule applied move by move, for crowds of up to
        /// 12 UAVs in a 4³ box (so most are within two moves of each other), some parked.
        #[test]
        fn the_six_flags_are_the_rule_move_by_move(
            cells in proptest::collection::vec((0i32..4, 0i32..4, 0i32..4, any::<bool>()), 1..12),
        ) {
            let pos: Vec<Pos> = cells.iter().map(|&(x, y, z, _)| Pos::new(x, y, z)).collect();
            let arrived: Vec<bool> = cells.iter().map(|c| c.3).collect();
            for i in 0..pos.len() {
                let want = Action::MOVES.map(|m| gives_way(&pos, &arrived, i, pos[i].step(m)));
                prop_assert_eq!(give_way_moves(&pos, &arrived, i), want);
            }
        }

        /// Crowds of 2 to 11 UAVs on a 5×5×2 grid acting at random among their available
        /// actions never meet in a voxel or swap.
        #[test]
        fn right_of_way_prevents_every_conflict(
            seed in any::<u64>(),
            n in 2usize..12,
        ) {
            use rand::{Rng, SeedableRng};
            let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
            let d = Dims::new(5, 5, 2);
            let mut cells: Vec<Pos> = (0..d.len()).map(|k| d.pos(k)).collect();
            for k in (1..cells.len()).rev() {
                cells.swap(k, rng.gen_range(0..=k));
            }
            let sc = Scenario { starts: cells[..n].to_vec(), targets: cells[n..2 * n].to_vec() };
            let inst = Arc::new(Instance::from_parts(Grid::empty(d), sc, AstarOptions::default()).unwrap());
            let cfg = EnvConfig { right_of_way: true, max_steps: 40, ..EnvConfig::default() };
            let mut e = Env::new(&cfg, inst, false).unwrap();
            let mut av = vec![0.0; n * Action::COUNT];
            let mut acts = vec![0u8; n];
            while !e.is_done() {
                e.write_avail(&mut av);
                for (i, a) in acts.iter_mut().enumerate() {
                    let ok: Vec<usize> = (0..Action::COUNT).filter(|&k| av[i * Action::COUNT + k] > 0.5).collect();
                    *a = ok[rng.gen_range(0..ok.len())] as u8;
                }
                e.step(&acts).unwrap();
            }
            prop_assert!(e.outcome() != Some(crate::trajectory::Outcome::Collision));
        }
    }
}
