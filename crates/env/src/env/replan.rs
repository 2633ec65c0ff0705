//! Re-planning of the reference paths the priors read: off-path and lost UAVs, and paths that
//! cross a UAV parked on its target (`parked.rs`).

use super::Env;
use crate::config::ReplanBy;
use crate::parked::blocked_ahead;
use crate::prior::any_visible;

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
        let dims = inst.dims();
        let prior = &self.cfg.prior;
        let off_path = prior.replan_off_path;
        let replans_stray = prior.replan_when_lost || off_path;
        let parked = self.parked.as_ref().filter(|_| self.n_parked > 0);
        for i in 0..self.pos.len() {
            let p = self.pos[i];
            if self.arrived[i] || !inst.grid.is_free(p) {
                continue;
            }
            let field = inst.target_field(i);
            let path = &mut self.paths[i];
            let crosses_parked = parked_changed
                && parked.is_some_and(|g| {
                    blocked_ahead(g, &path.nodes()[path.first_ahead(p, field, dims)..])
                });
            let keep = !crosses_parked
                && (!replans_stray
                    || if off_path {
                        path.index_of(p, field, dims).is_some()
                    } else {
                        any_visible(path.nodes(), p, self.cfg.perception_radius)
                    });
            if keep {
                continue;
            }
            let target = inst.scenario.targets[i];
            let astar = self.cfg.world.astar;
            let around_parked = parked.is_some_and(|g| {
                path.replace_with(field, dims, |out| {
                    searcher.search(g, Some(&inst.distance), p, target, astar, out)
                })
            });
            let found = around_parked
                || match prior.replan_by {
                    ReplanBy::Field => path.descend_from(field, dims, p),
                    ReplanBy::Astar => path.replace_with(field, dims, |out| {
                        searcher.search(&inst.grid, Some(&inst.distance), p, target, astar, out)
                    }),
                };
            if found {
                self.replans += 1;
            } else {
                // Cut off from the target (cannot happen from a free voxel of the start's
                // component); keep the old path.
                path.set(&inst.ref_paths[i], field, dims);
            }
        }
    }
}
