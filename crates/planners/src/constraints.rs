//! What a single UAV's space-time search must respect (hard constraints) and what it should
//! avoid when it costs nothing (soft conflicts), as hash tables over `(cell, time)`.
//!
//! Prioritised planning fills one [`Constraints`] with the reserved paths of the higher-priority
//! UAVs; CBS fills one per replanned UAV from the constraints on its branch of the search tree.
//! A [`ConflictTable`] holds the other UAVs' current paths so the low-level search can break
//! ties between equally short paths towards the one with the fewest collisions (the "conflict
//! avoidance table" of CBS). Both know when their content stops depending on time
//! ([`Constraints::horizon`]), which lets the search merge states after that.

use crate::graph::{Cell, NONE};
use crate::hash::{key, FastMap, FastSet};

/// Hard constraints for one UAV's space-time search.
#[derive(Clone, Debug, Default)]
pub struct Constraints {
    /// `(cell, t)`: the UAV may not be at `cell` at time `t`.
    vertex: FastSet<u64>,
    /// `(from, to, t)`: the UAV may not move `from → to` between `t` and `t + 1`.
    edge: FastSet<(Cell, Cell, u32)>,
    /// `cell → t0`: `cell` is occupied for every `t ≥ t0` (a finished UAV sits there).
    blocked_from: FastMap<Cell, u32>,
    /// `cell → t`: the latest vertex constraint on `cell` (decides when a target may be
    /// entered, since a UAV that enters its target never leaves).
    last_vertex: FastMap<Cell, u32>,
    /// No constraint mentions a time later than this.
    horizon: u32,
}

impl Constraints {
    /// An empty table.
    pub fn new() -> Self {
        Self::default()
    }

    /// Empties the table, keeping its allocations.
    pub fn clear(&mut self) {
        self.vertex.clear();
        self.edge.clear();
        self.blocked_from.clear();
        self.last_vertex.clear();
        self.horizon = 0;
    }

    /// Forbids being at `cell` at time `t`.
    pub fn forbid_vertex(&mut self, cell: Cell, t: u32) {
        self.vertex.insert(key(cell, t));
        let last = self.last_vertex.entry(cell).or_insert(t);
        *last = (*last).max(t);
        self.horizon = self.horizon.max(t);
    }

    /// Forbids the move `from → to` between `t` and `t + 1`.
    pub fn forbid_edge(&mut self, from: Cell, to: Cell, t: u32) {
        self.edge.insert((from, to, t));
        self.horizon = self.horizon.max(t + 1);
    }

    /// Forbids `cell` for every time `t ≥ t0`.
    pub fn forbid_from(&mut self, cell: Cell, t0: u32) {
        let b = self.blocked_from.entry(cell).or_insert(t0);
        *b = (*b).min(t0);
        self.horizon = self.horizon.max(t0);
    }

    /// Reserves another UAV's whole path (prioritised planning): its voxel at every step, the
    /// reverse of each of its moves (no swaps), and its target from its arrival on.
    pub fn reserve_path(&mut self, path: &[Cell]) {
        let Some((&last, steps)) = path.split_last() else {
            return;
        };
        for (t, &c) in steps.iter().enumerate() {
            self.forbid_vertex(c, t as u32);
            let next = path[t + 1];
            if next != c {
                self.forbid_edge(next, c, t as u32);
            }
        }
        self.forbid_from(last, steps.len() as u32);
    }

    /// Whether the UAV may be at `cell` at time `t`.
    #[inline]
    pub fn vertex_ok(&self, cell: Cell, t: u32) -> bool {
        if t > self.horizon {
            // Only permanent blocks can still apply.
            return self.blocked_from.get(&cell).is_none_or(|&b| t < b);
        }
        !self.vertex.contains(&key(cell, t)) && self.blocked_from.get(&cell).is_none_or(|&b| t < b)
    }

    /// Whether the UAV may move `from → to` between `t` and `t + 1`.
    #[inline]
    pub fn edge_ok(&self, from: Cell, to: Cell, t: u32) -> bool {
        t >= self.horizon || self.edge.is_empty() || !self.edge.contains(&(from, to, t))
    }

    /// The earliest time at which a UAV may enter its target `goal` and stay there forever;
    /// [`NONE`] when the target is blocked from some time on.
    pub fn earliest_finish(&self, goal: Cell) -> u32 {
        if self.blocked_from.contains_key(&goal) {
            return NONE;
        }
        self.last_vertex.get(&goal).map_or(0, |&t| t + 1)
    }

    /// No constraint depends on time beyond this step.
    pub fn horizon(&self) -> u32 {
        self.horizon
    }
}

/// The other UAVs' current paths, for counting soft conflicts of a candidate move.
#[derive(Clone, Debug, Default)]
pub struct ConflictTable {
    /// `(cell, t)` → how many other UAVs are there.
    vertex: FastMap<u64, u16>,
    /// `(from, to, t)` → how many other UAVs move `from → to` then (a move `to → from` by us
    /// would swap with them).
    edge: FastMap<(Cell, Cell, u32), u16>,
    /// `cell → t0`: another UAV is finished at `cell` from `t0` on.
    finished: FastMap<Cell, u32>,
    horizon: u32,
}

impl ConflictTable {
    /// An empty table.
    pub fn new() -> Self {
        Self::default()
    }

    /// Empties the table, keeping its allocations.
    pub fn clear(&mut self) {
        self.vertex.clear();
        self.edge.clear();
        self.finished.clear();
        self.horizon = 0;
    }

    /// Adds one other UAV's path.
    pub fn add_path(&mut self, path: &[Cell]) {
        let Some((&last, steps)) = path.split_last() else {
            return;
        };
        for (t, &c) in steps.iter().enumerate() {
            *self.vertex.entry(key(c, t as u32)).or_insert(0) += 1;
            let next = path[t + 1];
            if next != c {
                *self.edge.entry((c, next, t as u32)).or_insert(0) += 1;
            }
        }
        let t0 = steps.len() as u32;
        self.finished
            .entry(last)
            .and_modify(|b| *b = (*b).min(t0))
            .or_insert(t0);
        self.horizon = self.horizon.max(t0);
    }

    /// Soft conflicts of being at `to` at `t + 1` after leaving `from` at `t`.
    #[inline]
    pub fn count(&self, from: Cell, to: Cell, t: u32) -> u32 {
        let t1 = t + 1;
        let mut n = self.finished.get(&to).is_some_and(|&b| t1 >= b) as u32;
        if t1 <= self.horizon {
            n += self.vertex.get(&key(to, t1)).copied().unwrap_or(0) as u32;
            if from != to {
                n += self.edge.get(&(to, from, t)).copied().unwrap_or(0) as u32;
            }
        }
        n
    }

    /// Soft conflicts of staying at `goal` forever from `t` on: other UAVs passing through it
    /// later.
    pub fn count_after(&self, goal: Cell, t: u32) -> u32 {
        (t + 1..=self.horizon)
            .map(|s| self.vertex.get(&key(goal, s)).copied().unwrap_or(0) as u32)
            .sum()
    }

    /// No path in the table says anything about times beyond this step.
    pub fn horizon(&self) -> u32 {
        self.horizon
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn reserved_path_blocks_vertices_swaps_and_target() {
        let mut c = Constraints::new();
        c.reserve_path(&[0, 1, 2]);
        assert!(!c.vertex_ok(0, 0));
        assert!(!c.vertex_ok(1, 1));
        assert!(c.vertex_ok(1, 2));
        assert!(!c.vertex_ok(2, 2) && !c.vertex_ok(2, 1000));
        assert!(c.vertex_ok(2, 1));
        // The reverse of 0→1 at t = 0 is a swap.
        assert!(!c.edge_ok(1, 0, 0));
        assert!(c.edge_ok(0, 1, 0));
        assert_eq!(c.earliest_finish(2), NONE);
        assert_eq!(c.earliest_finish(1), 2);
        assert_eq!(c.earliest_finish(7), 0);
    }

    #[test]
    fn conflict_table_counts_vertex_swap_and_finished() {
        let mut cat = ConflictTable::new();
        cat.add_path(&[0, 1, 2]);
        assert_eq!(cat.count(5, 1, 0), 1); // at 1 at t = 1
        assert_eq!(cat.count(1, 0, 0), 1); // 1 → 0 swaps with its 0 → 1; 0 itself is empty at t = 1
        assert_eq!(cat.count(3, 2, 4), 1); // finished UAV at 2
        assert_eq!(cat.count_after(1, 0), 1);
        assert_eq!(cat.count_after(1, 1), 0);
    }
}
