//! The voxel world: grid dimensions, integer positions, the seven actions and a flat,
//! cache-friendly occupancy array. Everything else in the data flow (scenarios, A*, the
//! environment, the planners, the validator) stands on these types.
//!
//! Layout: voxel `(x, y, z)` lives at index `x + nx * (y + ny * z)` (x fastest), so the six
//! axis neighbours of an index are `±1`, `±nx` and `±nx*ny` away.

use serde::{Deserialize, Serialize};

/// An integer voxel coordinate. Signed so that a move off the grid is representable
/// (and detectable) before it is rejected.
#[derive(
    Clone, Copy, Debug, Default, PartialEq, Eq, Hash, PartialOrd, Ord, Serialize, Deserialize,
)]
pub struct Pos {
    /// Coordinate along x (fastest in the flat index).
    pub x: i32,
    /// Coordinate along y.
    pub y: i32,
    /// Coordinate along z (altitude; buildings stand on z = 0).
    pub z: i32,
}

/// `(x, y, z)`, as messages show a voxel.
impl std::fmt::Display for Pos {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "({}, {}, {})", self.x, self.y, self.z)
    }
}

impl Pos {
    /// The position `(x, y, z)`.
    pub const fn new(x: i32, y: i32, z: i32) -> Self {
        Self { x, y, z }
    }

    /// Squared Euclidean distance (exact, integer; differences in 64 bits, so positions read
    /// from a file anywhere in the `i32` range cannot overflow it).
    pub fn dist2(self, other: Pos) -> i64 {
        let dx = self.x as i64 - other.x as i64;
        let dy = self.y as i64 - other.y as i64;
        let dz = self.z as i64 - other.z as i64;
        dx * dx + dy * dy + dz * dz
    }

    /// Euclidean distance.
    pub fn dist(self, other: Pos) -> f32 {
        (self.dist2(other) as f32).sqrt()
    }

    /// Manhattan (L1) distance: the exact 6-connected path length on an empty grid. Computed
    /// in 64 bits and saturated at `i32::MAX`, so far-apart positions from a file cannot wrap.
    pub fn manhattan(self, other: Pos) -> i32 {
        let d = |a: i32, b: i32| (a as i64 - b as i64).abs();
        let sum = d(self.x, other.x) + d(self.y, other.y) + d(self.z, other.z);
        sum.min(i32::MAX as i64) as i32
    }

    /// The position after taking `a` (no bounds check).
    pub fn step(self, a: Action) -> Pos {
        let [dx, dy, dz] = a.delta();
        Pos::new(self.x + dx, self.y + dy, self.z + dz)
    }

    /// `[x, y, z]`, the JSON encoding.
    pub fn to_array(self) -> [i32; 3] {
        [self.x, self.y, self.z]
    }
}

impl From<[i32; 3]> for Pos {
    fn from(a: [i32; 3]) -> Self {
        Pos::new(a[0], a[1], a[2])
    }
}

/// The discrete action set of the paper: six axis moves and stay.
/// The discriminant is the action index used by every network head (`Q[.., a]`).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[repr(u8)]
pub enum Action {
    /// Index 0: one voxel towards +x.
    PlusX = 0,
    /// Index 1: one voxel towards −x.
    MinusX = 1,
    /// Index 2: one voxel towards +y.
    PlusY = 2,
    /// Index 3: one voxel towards −y.
    MinusY = 3,
    /// Index 4: one voxel up (+z).
    PlusZ = 4,
    /// Index 5: one voxel down (−z).
    MinusZ = 5,
    /// Index 6: stay in place.
    Stay = 6,
}

impl Action {
    /// Number of actions (`|A_i| = 7`).
    pub const COUNT: usize = 7;
    /// All actions in index order.
    pub const ALL: [Action; 7] = [
        Action::PlusX,
        Action::MinusX,
        Action::PlusY,
        Action::MinusY,
        Action::PlusZ,
        Action::MinusZ,
        Action::Stay,
    ];
    /// The six moves (everything but stay), in index order.
    pub const MOVES: [Action; 6] = [
        Action::PlusX,
        Action::MinusX,
        Action::PlusY,
        Action::MinusY,
        Action::PlusZ,
        Action::MinusZ,
    ];

    /// The action index used by every Q head.
    pub fn index(self) -> usize {
        self as usize
    }

    /// The action with index `i`, or `None` when `i >= 7`.
    pub fn from_index(i: usize) -> Option<Action> {
        Action::ALL.get(i).copied()
    }

    /// The displacement `[dx, dy, dz]`.
    pub fn delta(self) -> [i32; 3] {
        match self {
            Action::PlusX => [1, 0, 0],
            Action::MinusX => [-1, 0, 0],
            Action::PlusY => [0, 1, 0],
            Action::MinusY => [0, -1, 0],
            Action::PlusZ => [0, 0, 1],
            Action::MinusZ => [0, 0, -1],
            Action::Stay => [0, 0, 0],
        }
    }

    /// The action that moves from `from` to the 6-neighbour (or same voxel) `to`.
    pub fn between(from: Pos, to: Pos) -> Option<Action> {
        let d = [to.x - from.x, to.y - from.y, to.z - from.z];
        Action::ALL.into_iter().find(|a| a.delta() == d)
    }
}

/// Grid dimensions in voxels.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Serialize, Deserialize)]
pub struct Dims {
    /// Voxels along x.
    pub nx: usize,
    /// Voxels along y.
    pub ny: usize,
    /// Voxels along z.
    pub nz: usize,
}

/// `nx×ny×nz`, as messages show a grid size.
impl std::fmt::Display for Dims {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "{}×{}×{}", self.nx, self.ny, self.nz)
    }
}

impl Dims {
    /// Dimensions `nx × ny × nz`.
    pub const fn new(nx: usize, ny: usize, nz: usize) -> Self {
        Self { nx, ny, nz }
    }

    /// A cube of side `n` (the paper's presets are 20, 30 and 40).
    pub const fn cube(n: usize) -> Self {
        Self::new(n, n, n)
    }

    /// Number of voxels.
    pub const fn len(self) -> usize {
        self.nx * self.ny * self.nz
    }

    /// Whether there is no voxel at all.
    pub const fn is_empty(self) -> bool {
        self.len() == 0
    }

    /// Whether `p` lies inside the grid.
    pub fn contains(self, p: Pos) -> bool {
        p.x >= 0
            && p.y >= 0
            && p.z >= 0
            && (p.x as usize) < self.nx
            && (p.y as usize) < self.ny
            && (p.z as usize) < self.nz
    }

    /// Flat index of an in-bounds position. Callers check [`Dims::contains`] first.
    #[inline]
    pub fn index(self, p: Pos) -> usize {
        debug_assert!(self.contains(p), "{p:?} outside {self:?}");
        p.x as usize + self.nx * (p.y as usize + self.ny * p.z as usize)
    }

    /// Inverse of [`Dims::index`].
    #[inline]
    pub fn pos(self, i: usize) -> Pos {
        let x = i % self.nx;
        let y = (i / self.nx) % self.ny;
        let z = i / (self.nx * self.ny);
        Pos::new(x as i32, y as i32, z as i32)
    }
}

/// A voxel occupancy grid: `true` marks an obstacle voxel.
#[derive(Clone, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub struct Grid {
    dims: Dims,
    /// `[nz][ny][nx]` flattened, x fastest; `true` = obstacle.
    blocked: Vec<bool>,
}

impl Grid {
    /// An empty (obstacle-free) grid.
    pub fn empty(dims: Dims) -> Self {
        Self {
            dims,
            blocked: vec![false; dims.len()],
        }
    }

    /// A grid from a flat occupancy vector in [`Dims::index`] order.
    /// Returns `None` when the length does not match the dimensions.
    pub fn from_blocked(dims: Dims, blocked: Vec<bool>) -> Option<Self> {
        (blocked.len() == dims.len()).then_some(Self { dims, blocked })
    }

    /// The grid size.
    pub fn dims(&self) -> Dims {
        self.dims
    }

    /// The flat occupancy array (`true` = obstacle), in [`Dims::index`] order.
    pub fn blocked(&self) -> &[bool] {
        &self.blocked
    }

    /// Whether `p` is inside the grid and not an obstacle.
    #[inline]
    pub fn is_free(&self, p: Pos) -> bool {
        self.dims.contains(p) && !self.blocked[self.dims.index(p)]
    }

    /// Whether the in-bounds index `i` is an obstacle.
    #[inline]
    pub fn is_blocked_index(&self, i: usize) -> bool {
        self.blocked[i]
    }

    /// Marks the in-bounds voxel `p` as obstacle (`true`) or free.
    pub fn set_blocked(&mut self, p: Pos, blocked: bool) {
        let i = self.dims.index(p);
        self.blocked[i] = blocked;
    }

    /// Number of obstacle voxels.
    pub fn obstacle_count(&self) -> usize {
        self.blocked.iter().filter(|&&b| b).count()
    }

    /// Fraction of voxels that are obstacles.
    pub fn density(&self) -> f64 {
        if self.dims.is_empty() {
            0.0
        } else {
            self.obstacle_count() as f64 / self.dims.len() as f64
        }
    }

    /// The free 6-neighbours of `p` (moves only, no stay), in action order.
    pub fn free_neighbours(&self, p: Pos) -> impl Iterator<Item = Pos> + '_ {
        Action::MOVES
            .into_iter()
            .map(move |a| p.step(a))
            .filter(move |q| self.is_free(*q))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn index_round_trips() {
        let d = Dims::new(3, 4, 5);
        for i in 0..d.len() {
            assert_eq!(d.index(d.pos(i)), i);
        }
        assert_eq!(d.index(Pos::new(1, 0, 0)), 1);
        assert_eq!(d.index(Pos::new(0, 1, 0)), 3);
        assert_eq!(d.index(Pos::new(0, 0, 1)), 12);
    }

    #[test]
    fn actions_round_trip() {
        let p = Pos::new(2, 2, 2);
        for a in Action::ALL {
            assert_eq!(Action::from_index(a.index()), Some(a));
            assert_eq!(Action::between(p, p.step(a)), Some(a));
        }
        assert_eq!(Action::from_index(7), None);
        assert_eq!(Action::between(p, Pos::new(4, 2, 2)), None);
    }

    #[test]
    fn bounds_and_obstacles() {
        let mut g = Grid::empty(Dims::cube(3));
        assert!(g.is_free(Pos::new(0, 0, 0)));
        assert!(!g.is_free(Pos::new(-1, 0, 0)));
        assert!(!g.is_free(Pos::new(0, 3, 0)));
        g.set_blocked(Pos::new(1, 1, 1), true);
        assert!(!g.is_free(Pos::new(1, 1, 1)));
        assert_eq!(g.obstacle_count(), 1);
        assert_eq!(g.free_neighbours(Pos::new(1, 1, 0)).count(), 4);
        assert_eq!(g.free_neighbours(Pos::new(0, 0, 0)).count(), 3);
    }
}
