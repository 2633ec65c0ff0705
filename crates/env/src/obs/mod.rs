//! Observation and global-state layouts: how one UAV's view o_i(t) and the centralised state
//! S_t are laid out as flat `f32` vectors. The environment (`env/`) writes them straight into
//! the batch buffers; docs/ENV.md documents every field. All features are O(1):
//!
//! | offset | len | feature | normalisation |
//! |---|---|---|---|
//! | `pos` | 3 | own position | `/ (n_axis − 1)` → [0, 1] |
//! | `target` | 3 | own target | `/ (n_axis − 1)` → [0, 1] |
//! | `rel_target` | 3 | target − position | `/ (max side − 1)` → [−1, 1] |
//! | `target_dist` | 1 | ‖target − position‖ | `/` grid diagonal → [0, 1] |
//! | `arrived` | 1 | own UAV at its target | 0/1 |
//! | `obstacle_dist` | 1 | distance field at own voxel | `min(d, r_o) / r_o` |
//! | `clearance` | 6 | free voxels along +x,−x,+y,−y,+z,−z before an obstacle or the boundary | `min(c, ⌊r_o⌋) / ⌊r_o⌋` |
//! | `others` | 5(N−1) or 5K (9 per slot with `neighbour_intent`) | per other UAV (index order, self skipped), or with `neighbours = K` the K nearest visible UAVs (nearest first, ties by index): visible, dx, dy, dz, dist; with `neighbour_intent` also arrived, and the intended move (dx, dy, dz of the unit step towards the first node ahead on its reference path; zeros once arrived) | flag; `/ r_o`; 0/1; −1/0/1; zeros when not visible (dist > r_o) or for empty slots |
//! | `agent_id` | N or 0 | one-hot of own index (absent with `agent_id = false`) | 0/1 |
//! | `last_action` | 7 | one-hot of the previous action (zeros at t = 0) | 0/1 |
//! | `give_way` | 6 | per move (+x,−x,+y,−y,+z,−z): the right-of-way rule would keep this UAV out of the voxel it leads to (another UAV in it, or a flying UAV of lower index next to it; with `give_way_hint`, the default) | 0/1 |
//! | `prior_move` | 6 | the move towards the first prior node (one-hot over +x,−x,+y,−y,+z,−z; only with `prior.move_hint`) | 0/1 |
//! | `prior` | 5K | prior entries (see `prior.rs`), only when the prior is enabled | see `prior.rs` |
//!
//! The writers ([`Env::write_obs`], [`Env::write_state`], [`Env::write_avail`]) live here, next
//! to the layout they fill.
//!
//! State S_t: per UAV `[pos(3), target(3), rel_target(3), target_dist, arrived, obstacle_dist,
//! flight/max_steps]` (13 floats, same normalisations), then `t / max_steps`.

use crate::config::EnvConfig;
use crate::env::{Env, NO_ACTION};
use crate::grid::{Action, Dims};
use crate::prior::{write_prior, PriorInput, PRIOR_ENTRY};

/// Number of floats of the per-UAV part of the state.
pub const STATE_PER_UAV: usize = 13;
/// Floats per other UAV in the observation (the paper's slot).
pub const OTHER_ENTRY: usize = 5;
/// Floats per other UAV with `neighbour_intent`: the slot, arrived, intended move (3).
pub const OTHER_ENTRY_INTENT: usize = OTHER_ENTRY + 4;

/// Offsets of every observation field (see the module table).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct ObsLayout {
    /// N, the number of UAVs.
    pub n_agents: usize,
    /// K, or 0 when the prior is disabled.
    pub prior_k: usize,
    /// Own position (3).
    pub pos: usize,
    /// Own target (3).
    pub target: usize,
    /// Target − position (3).
    pub rel_target: usize,
    /// Distance to target (1).
    pub target_dist: usize,
    /// Own arrival flag (1).
    pub arrived: usize,
    /// Nearest-obstacle distance (1).
    pub obstacle_dist: usize,
    /// Clearance along the six moves (6).
    pub clearance: usize,
    /// Other UAVs, `other_entry` floats each (`others_slots` of them).
    pub others: usize,
    /// Floats per other-UAV slot: [`OTHER_ENTRY`], or [`OTHER_ENTRY_INTENT`] with
    /// `neighbour_intent`.
    pub other_entry: usize,
    /// Number of other-UAV slots: N − 1 in index order, or K nearest with `neighbours = K`.
    pub others_slots: usize,
    /// Whether the slots hold the nearest visible UAVs (`neighbours = K`) rather than every
    /// other UAV in index order.
    pub nearest: bool,
    /// Agent id one-hot (N floats, or none with `agent_id = false`).
    pub agent_id: usize,
    /// N with the agent id, else 0.
    pub agent_id_len: usize,
    /// Last action one-hot (7).
    pub last_action: usize,
    /// The right-of-way flags of the six moves (6, or 0 without `give_way_hint`).
    pub give_way: usize,
    /// 6 with the give-way hint, else 0.
    pub give_way_len: usize,
    /// Move towards the first prior node, one-hot over the six moves (6, or 0 without
    /// `prior.move_hint`).
    pub prior_move: usize,
    /// 6 with the move hint, else 0.
    pub prior_move_len: usize,
    /// Prior entries (5·K; empty when the prior is disabled).
    pub prior: usize,
    /// Total length.
    pub obs_dim: usize,
    /// Length of the global state.
    pub state_dim: usize,
}

impl ObsLayout {
    /// The layout for `n_agents` UAVs and `prior_k` prior entries (0 = no prior), without the
    /// move hint.
    pub fn new(n_agents: usize, prior_k: usize) -> Self {
        Self::with_move_hint(n_agents, prior_k, false)
    }

    /// The layout for `n_agents` UAVs, `prior_k` prior entries (0 = no prior) and, when
    /// `move_hint` and `prior_k > 0`, the six-float prior move before the prior entries.
    pub fn with_move_hint(n_agents: usize, prior_k: usize, move_hint: bool) -> Self {
        Self::build(n_agents, prior_k, move_hint, None, true, false, false)
    }

    /// The layout an environment with `cfg` has on instances of `n_agents` UAVs.
    pub fn of(cfg: &EnvConfig, n_agents: usize) -> Self {
        let k = if cfg.prior.enabled { cfg.prior.k } else { 0 };
        Self::build(
            n_agents,
            k,
            cfg.prior.move_hint,
            cfg.neighbours,
            cfg.agent_id,
            cfg.neighbour_intent,
            cfg.give_way_hint,
        )
    }

    /// Every option: `neighbours` K-nearest slots (None: one per other UAV), the agent id, the
    /// neighbours' intent in each slot and the six right-of-way flags.
    pub fn build(
        n_agents: usize,
        prior_k: usize,
        move_hint: bool,
        neighbours: Option<usize>,
        agent_id: bool,
        neighbour_intent: bool,
        give_way_hint: bool,
    ) -> Self {
        let other_entry = if neighbour_intent {
            OTHER_ENTRY_INTENT
        } else {
            OTHER_ENTRY
        };
        let others_slots = neighbours.unwrap_or(n_agents.saturating_sub(1));
        let agent_id_len = if agent_id { n_agents } else { 0 };
        let pos = 0;
        let target = pos + 3;
        let rel_target = target + 3;
        let target_dist = rel_target + 3;
        let arrived = target_dist + 1;
        let obstacle_dist = arrived + 1;
        let clearance = obstacle_dist + 1;
        let others = clearance + 6;
        let agent_id = others + other_entry * others_slots;
        let last_action = agent_id + agent_id_len;
        let give_way = last_action + Action::COUNT;
        let give_way_len = if give_way_hint { 6 } else { 0 };
        let prior_move = give_way + give_way_len;
        let prior_move_len = if move_hint && prior_k > 0 { 6 } else { 0 };
        let prior = prior_move + prior_move_len;
        let obs_dim = prior + PRIOR_ENTRY * prior_k;
        Self {
            n_agents,
            prior_k,
            pos,
            target,
            rel_target,
            target_dist,
            arrived,
            obstacle_dist,
            clearance,
            others,
            other_entry,
            others_slots,
            nearest: neighbours.is_some(),
            agent_id,
            agent_id_len,
            last_action,
            give_way,
            give_way_len,
            prior_move,
            prior_move_len,
            prior,
            obs_dim,
            state_dim: STATE_PER_UAV * n_agents + 1,
        }
    }
}

/// The normalisers of the position features (see the module table): the per-axis extent
/// `max(n_a − 1, 1)`, the largest of them, and the grid diagonal.
struct Extents {
    ext: [f32; 3],
    max_ext: f32,
    diag: f32,
}

impl Extents {
    fn of(d: Dims) -> Self {
        let ext = [
            (d.nx.max(2) - 1) as f32,
            (d.ny.max(2) - 1) as f32,
            (d.nz.max(2) - 1) as f32,
        ];
        Self {
            ext,
            max_ext: ext[0].max(ext[1]).max(ext[2]),
            diag: (ext[0] * ext[0] + ext[1] * ext[1] + ext[2] * ext[2]).sqrt(),
        }
    }
}

impl Env {
    /// Writes the observations of all agents, `[N, obs_dim]`, into `out`.
    pub fn write_obs(&self, out: &mut [f32]) {
        let l = &self.layout;
        let od = l.obs_dim;
        let n = self.pos.len();
        let d = self.inst.dims();
        let Extents { ext, max_ext, diag } = Extents::of(d);
        let r = self.cfg.perception_radius;
        let r2 = r * r;
        let rays = r.floor() as i32;
        let grid = &self.inst.grid;
        let sc = &self.inst.scenario;
        for i in 0..n {
            let o = &mut out[i * od..(i + 1) * od];
            o.fill(0.0);
            let p = self.pos[i];
            let tg = sc.targets[i];
            let pa = [p.x as f32, p.y as f32, p.z as f32];
            let ta = [tg.x as f32, tg.y as f32, tg.z as f32];
            for k in 0..3 {
                o[l.pos + k] = pa[k] / ext[k];
                o[l.target + k] = ta[k] / ext[k];
            }
            if self.cfg.target_offset {
                for k in 0..3 {
                    o[l.rel_target + k] = (ta[k] - pa[k]) / max_ext;
                }
                o[l.target_dist] = p.dist(tg) / diag;
            }
            o[l.arrived] = f32::from(u8::from(self.arrived[i]));
            o[l.obstacle_dist] = self.inst.distance.get(p).min(r) / r;
            // Rays along the six moves on flat indices: `room` voxels remain inside the grid
            // in that direction, `stride` is the index offset of one move.
            let base = if d.contains(p) {
                d.index(p) as isize
            } else {
                0
            };
            let (x, y, z) = (p.x, p.y, p.z);
            let (nx, ny, nz) = (d.nx as i32, d.ny as i32, d.nz as i32);
            let sxy = (d.nx * d.ny) as isize;
            let rays6 = [
                (nx - 1 - x, 1isize),
                (x, -1),
                (ny - 1 - y, d.nx as isize),
                (y, -(d.nx as isize)),
                (nz - 1 - z, sxy),
                (z, -sxy),
            ];
            // A UAV that just left the grid (terminal collision) sees no free voxel at all.
            let inside = d.contains(p);
            for (k, (room, stride)) in rays6.into_iter().enumerate() {
                if !inside {
                    break;
                }
                let mut c = 0;
                let mut i = base;
                while c < rays.min(room) {
                    i += stride;
                    if grid.is_blocked_index(i as usize) {
                        break;
                    }
                    c += 1;
                }
                o[l.clearance + k] = c as f32 / rays as f32;
            }
            if l.nearest {
                self.write_nearest(i, p, o);
            } else {
                let mut slot = 0;
                for j in 0..n {
                    if j == i {
                        continue;
                    }
                    let q = self.pos[j];
                    let d2 = p.dist2(q) as f32;
                    if d2 <= r2 {
                        self.write_other(&mut o[l.others + slot * l.other_entry..], p, j, r);
                    }
                    slot += 1;
                }
            }
            if l.agent_id_len > 0 {
                o[l.agent_id + i] = 1.0;
            }
            if self.last_action[i] != NO_ACTION {
                o[l.last_action + self.last_action[i] as usize] = 1.0;
            }
            if l.give_way_len > 0 && !self.arrived[i] {
                let flags = crate::right_of_way::give_way_moves(&self.pos, &self.arrived, i);
                for (k, f) in flags.into_iter().enumerate() {
                    o[l.give_way + k] = f32::from(u8::from(f));
                }
            }
            if l.prior_k > 0 {
                let (field, dims) = (self.inst.target_field(i), self.inst.dims());
                let inp = PriorInput {
                    path: self.paths[i].nodes(),
                    pos: p,
                    at: self.paths[i].index_of(p, field, dims),
                    target: tg,
                    uavs: &self.pos,
                    me: i,
                    distance: &self.inst.distance,
                    r_o: r,
                };
                let visible = write_prior(&inp, &mut o[l.prior..]);
                if l.prior_move_len > 0 && visible > 0 {
                    let m = move_towards(&o[l.prior..l.prior + 3]);
                    o[l.prior_move + m] = 1.0;
                }
            }
        }
    }

    /// Fills the K neighbour slots of UAV `i` at `p` with the nearest visible UAVs, nearest
    /// first, ties by lower index. Selection by repeated scans for the next (distance, index)
    /// pair after the last one written: O(K·N) and no allocation.
    fn write_nearest(&self, i: usize, p: crate::grid::Pos, o: &mut [f32]) {
        let l = &self.layout;
        let r = self.cfg.perception_radius;
        let r2 = r * r;
        let mut last: Option<(i64, usize)> = None;
        for slot in 0..l.others_slots {
            let mut best: Option<(i64, usize)> = None;
            for (j, &q) in self.pos.iter().enumerate() {
                let key = (p.dist2(q), j);
                if j == i || key.0 as f32 > r2 || last.is_some_and(|b| key <= b) {
                    continue;
                }
                if best.is_none_or(|b| key < b) {
                    best = Some(key);
                }
            }
            let Some(key) = best else { break };
            self.write_other(&mut o[l.others + slot * l.other_entry..], p, key.1, r);
            last = Some(key);
        }
    }

    /// Writes the global state `[state_dim]` into `out`.
    pub fn write_state(&self, out: &mut [f32]) {
        let d = self.inst.dims();
        let Extents { ext, max_ext, diag } = Extents::of(d);
        let r = self.cfg.perception_radius;
        let steps = self.cfg.max_steps as f32;
        let sc = &self.inst.scenario;
        for (i, &p) in self.pos.iter().enumerate() {
            let s = &mut out[i * STATE_PER_UAV..(i + 1) * STATE_PER_UAV];
            let tg = sc.targets[i];
            let pa = [p.x as f32, p.y as f32, p.z as f32];
            let ta = [tg.x as f32, tg.y as f32, tg.z as f32];
            for k in 0..3 {
                s[k] = pa[k] / ext[k];
                s[3 + k] = ta[k] / ext[k];
                s[6 + k] = (ta[k] - pa[k]) / max_ext;
            }
            s[9] = p.dist(tg) / diag;
            s[10] = f32::from(u8::from(self.arrived[i]));
            s[11] = self.inst.distance.get(p).min(r) / r;
            s[12] = self.flight[i] / steps;
        }
        out[self.layout.state_dim - 1] = self.t as f32 / steps;
    }

    /// Writes the available actions `[N, 7]` (1.0 / 0.0) into `out`: a finished UAV can only
    /// stay; with `mask_blocked_moves`, moves into obstacles or off the grid are masked, and
    /// with `parked_as_obstacles` also moves into a UAV parked on its target; with
    /// `right_of_way` moves into another UAV's voxel or next to a flying UAV of lower index.
    pub fn write_avail(&self, out: &mut [f32]) {
        let na = Action::COUNT;
        let grid = self.parked.as_ref().unwrap_or(&self.inst.grid);
        for (i, &p) in self.pos.iter().enumerate() {
            let a = &mut out[i * na..(i + 1) * na];
            if self.arrived[i] {
                a.fill(0.0);
                a[Action::Stay.index()] = 1.0;
                continue;
            }
            a.fill(1.0);
            if self.cfg.mask_blocked_moves {
                for m in Action::MOVES {
                    if !grid.is_free(p.step(m)) {
                        a[m.index()] = 0.0;
                    }
                }
            }
            if self.cfg.right_of_way {
                let flags = crate::right_of_way::give_way_moves(&self.pos, &self.arrived, i);
                for (m, f) in Action::MOVES.into_iter().zip(flags) {
                    if f {
                        a[m.index()] = 0.0;
                    }
                }
            }
        }
    }
}

impl Env {
    /// One other-UAV entry, seen from `p`, for UAV `j`: visible flag, offset and distance in
    /// units of r_o; with `neighbour_intent` then its arrival flag and intended move.
    fn write_other(&self, e: &mut [f32], p: crate::grid::Pos, j: usize, r: f32) {
        let q = self.pos[j];
        e[0] = 1.0;
        e[1] = (q.x - p.x) as f32 / r;
        e[2] = (q.y - p.y) as f32 / r;
        e[3] = (q.z - p.z) as f32 / r;
        e[4] = (p.dist2(q) as f32).sqrt() / r;
        if self.layout.other_entry == OTHER_ENTRY_INTENT {
            e[5] = f32::from(u8::from(self.arrived[j]));
            let path = &self.paths[j];
            if !self.arrived[j] && !path.nodes().is_empty() {
                let ahead = path.first_ahead(q, self.inst.target_field(j), self.inst.dims());
                let next = path.nodes()[ahead];
                let off = [
                    (next.x - q.x) as f32,
                    (next.y - q.y) as f32,
                    (next.z - q.z) as f32,
                ];
                if off != [0.0; 3] {
                    let m = move_towards(&off);
                    e[6 + m / 2] = if m.is_multiple_of(2) { 1.0 } else { -1.0 };
                }
            }
        }
    }
}

/// The move (index 0..6: +x, −x, +y, −y, +z, −z) along the axis of the largest component of
/// `offset` (ties: x before y before z), towards its sign. For the first prior node, which is
/// adjacent whenever the UAV is on its path, this is the path's next move.
fn move_towards(offset: &[f32]) -> usize {
    let mut axis = 0;
    for k in 1..3 {
        if offset[k].abs() > offset[axis].abs() {
            axis = k;
        }
    }
    2 * axis + usize::from(offset[axis] < 0.0)
}

#[cfg(test)]
mod tests;
