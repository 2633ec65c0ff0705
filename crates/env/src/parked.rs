//! UAVs parked on their targets as obstacles for the others (`EnvConfig::parked_as_obstacles`,
//! ours; docs/ENV.md, "Parked UAVs").
//!
//! A UAV that has arrived stays on its target for the rest of the episode, so for everyone
//! else its voxel is as blocked as an obstacle; flying into it is a collision ("parked", the
//! second most frequent first violation in crossing traffic). The independent A* prior does not
//! know that: its reference paths were planned before anyone parked. With the option on, the
//! environment keeps a copy of the instance's grid with every parked UAV's voxel blocked:
//!
//! - the available-action mask (with `mask_blocked_moves`) reads it, so a move into a parked
//!   UAV is masked like a move into an obstacle;
//! - when a UAV parks, every flying UAV whose reference path crosses that voxel ahead of it is
//!   re-planned on it by A*; later re-plans (lost or off path) also search it while any UAV is
//!   parked. Where the parked UAVs cut a UAV off its target, the re-plan falls back to the
//!   plain one (`prior.replan_by`), which ignores them.
//!
//! The rules stay the paper's: the option changes what a UAV is shown and allowed, not what
//! counts as a collision.

use crate::grid::{Grid, Pos};

/// Blocks, in `parked`, the voxel of every UAV that arrived since the last call (`arrived`
/// now, not `was_arrived` before). Returns whether any did.
pub(crate) fn block_new_arrivals(
    parked: &mut Grid,
    pos: &[Pos],
    arrived: &[bool],
    was_arrived: &[bool],
) -> bool {
    let mut any = false;
    for i in 0..pos.len() {
        if arrived[i] && !was_arrived[i] && parked.dims().contains(pos[i]) {
            parked.set_blocked(pos[i], true);
            any = true;
        }
    }
    any
}

/// Whether `ahead`, a path from its first node ahead of the UAV on
/// ([`crate::prior::first_ahead`]), enters a voxel blocked in `parked`.
pub(crate) fn blocked_ahead(parked: &Grid, ahead: &[Pos]) -> bool {
    ahead.iter().any(|&q| !parked.is_free(q))
}

#[cfg(test)]
mod tests {
    use std::sync::Arc;

    use crate::astar::AstarOptions;
    use crate::config::EnvConfig;
    use crate::env::Env;
    use crate::grid::{Action, Dims, Grid, Pos};
    use crate::scenario::Scenario;
    use crate::world::Instance;

    /// UAV 0 parks at (3,2,2), one step from its start; UAV 1's reference path, a straight line
    /// along x at y = z = 2, goes through that voxel.
    fn crossing() -> Arc<Instance> {
        let sc = Scenario {
            starts: vec![Pos::new(3, 1, 2), Pos::new(0, 2, 2)],
            targets: vec![Pos::new(3, 2, 2), Pos::new(5, 2, 2)],
        };
        Arc::new(
            Instance::from_parts(Grid::empty(Dims::cube(6)), sc, AstarOptions::default()).unwrap(),
        )
    }

    fn cfg(on: bool) -> EnvConfig {
        EnvConfig {
            parked_as_obstacles: on,
            ..EnvConfig::default()
        }
    }

    const PX: u8 = Action::PlusX as u8;
    const PY: u8 = Action::PlusY as u8;

    #[test]
    fn a_parked_uav_is_masked_and_routed_around() {
        let parked = Pos::new(3, 2, 2);
        for on in [false, true] {
            let mut e = Env::new(&cfg(on), crossing(), false).unwrap();
            assert!(
                e.reference_path(1).contains(&parked),
                "the A* path crosses it"
            );
            // UAV 0 parks; UAV 1 moves to (1,2,2), then (2,2,2), next to it.
            e.step(&[PY, PX]).unwrap();
            assert!(e.arrived()[0]);
            assert_eq!(
                e.reference_path(1).contains(&parked),
                !on,
                "re-planned around the parked UAV only with the option (on = {on})"
            );
            e.step(&[PY, PX]).unwrap();
            assert_eq!(e.positions()[1], Pos::new(2, 2, 2));
            let mut av = vec![0.0; 14];
            e.write_avail(&mut av);
            let into_parked = av[7 + PX as usize];
            assert_eq!(into_parked, if on { 0.0 } else { 1.0 }, "on = {on}");
            assert_eq!(av[7..].iter().sum::<f32>(), if on { 6.0 } else { 7.0 });
            let path = e.reference_path(1);
            assert_eq!(path.contains(&parked), !on, "on = {on}");
            assert_eq!(path.last(), Some(&Pos::new(5, 2, 2)));
            assert!(path.windows(2).all(|w| w[0].manhattan(w[1]) == 1));
        }
    }

    #[test]
    fn flying_into_a_parked_uav_stays_a_collision() {
        let mut e = Env::new(&cfg(true), crossing(), false).unwrap();
        e.step(&[PY, PX]).unwrap();
        e.step(&[PY, PX]).unwrap();
        // The mask says no, but the rules are unchanged: a masked move taken anyway collides.
        let info = e.step(&[PY, PX]).unwrap();
        assert!(info.terminated && info.collisions > 0);
    }

    #[test]
    fn a_reset_unblocks_the_parked_voxels() {
        let mut e = Env::new(&cfg(true), crossing(), false).unwrap();
        e.step(&[PY, PX]).unwrap();
        e.reset(None).unwrap();
        assert!(e.reference_path(1).contains(&Pos::new(3, 2, 2)));
        e.step(&[Action::Stay as u8, PX]).unwrap();
        e.step(&[Action::Stay as u8, PX]).unwrap();
        let mut av = vec![0.0; 14];
        e.write_avail(&mut av);
        assert_eq!(av[7 + PX as usize], 1.0, "nobody is parked there now");
    }
}
