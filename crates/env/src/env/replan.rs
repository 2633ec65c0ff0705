//! Re-planning of the reference paths the priors read: off-path and lost UAVs, and paths that
//! cross a UAV parked on its target (`parked.rs`).

use super::Env;
use crate::config::ReplanBy;
use crate::descent::descend;
use crate::parked::blocked_ahead;
use crate::prior::{any_visible, on_path};

impl Env {
    /// Re-plans the reference path of every flying UAV that is off it
    /// ([`crate::PriorConfig::replan_off_path`]) or sees none of it within r_o
    /// ([`crate::PriorConfig::replan_when_lost`]); positions must be free voxels. With
    /// `parked_changed` (a UAV has just parked, [`EnvConfig::parked_as_obstacles`]) also every
    /// path that crosses a parked UAV ahead of its own; while any UAV is parked, re-plans
    /// search around them first (`parked.rs`).
    pub(super) fn replan_paths(&mut self, parked_changed: bool) {
        let Some(searcher) = self.searcher.as_mut() else {
            return;
        };
        let inst = &self.inst;
        let prior = &self.cfg.prior;
        let off_path = prior.replan_off_path;
        let replans_stray = prior.replan_when_lost || off_path;
        let parked = self.parked.as_ref().filter(|_| self.n_parked > 0);
        for i in 0..self.pos.len() {
            let p = self.pos[i];
            if self.arrived[i] || !inst.grid.is_free(p) {
                continue;
            }
            let crosses_parked =
                parked_changed && parked.is_some_and(|g| blocked_ahead(g, &self.paths[i], p));
            let keep = !crosses_parked
                && (!replans_stray
                    || if off_path {
                        on_path(&self.paths[i], p)
                    } else {
                        any_visible(&self.paths[i], p, self.cfg.perception_radius)
                    });
            if keep {
                continue;
            }
            let target = inst.scenario.targets[i];
            let mut path = std::mem::take(&mut self.paths[i]);
            let around_parked = parked.is_some_and(|g| {
                searcher.search(
                    g,
                    Some(&inst.distance),
                    p,
                    target,
                    self.cfg.world.astar,
                    &mut path,
                )
            });
            let found = around_parked
                || match prior.replan_by {
                    ReplanBy::Field => descend(&inst.target_fields[i], inst.dims(), p, &mut path),
                    ReplanBy::Astar => searcher.search(
                        &inst.grid,
                        Some(&inst.distance),
                        p,
                        target,
                        self.cfg.world.astar,
                        &mut path,
                    ),
                };
            if found {
                self.replans += 1;
            } else {
                // Cut off from the target (cannot happen from a free voxel of the start's
                // component); keep the old path.
                path.clear();
                path.extend_from_slice(&inst.ref_paths[i]);
            }
            self.paths[i] = path;
        }
    }
}
