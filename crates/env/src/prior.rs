//! The A* prior of PGL-QMIX (Section 3 of the paper): from the reference path P_ref^i planned
//! at reset, the visible segment Ω_t^(i) = { P_j : ‖P_j − p_i(t)‖ ≤ r_o } and the score of each
//! node
//!
//! ```text
//! ω_j = (d_o(P_j) + min_k d_u(P_j)) / (d_ref(P_j) + d_g(P_j) + 1)
//! ```
//!
//! with, in voxels: `d_o(P_j)` the distance from the node to the nearest obstacle (distance
//! field, boundary counted), `min_k d_u(P_j)` the distance from the node to the nearest other
//! UAV, `d_ref(P_j) = ‖p_i − P_j‖` the distance from the UAV to the node and
//! `d_g(P_j) = ‖P_j − TA_i‖` the distance from the node to the UAV's target. Both numerator
//! terms are capped at r_o: the UAV perceives nothing farther (partial observability), and
//! only other UAVs within r_o of the UAV itself count (invisible ones contribute r_o). Hence
//! `0 ≤ ω ≤ 2 r_o`.
//!
//! The prior vector of a UAV holds K entries of [`PRIOR_ENTRY`] floats, ordered along the path
//! starting from the first node ahead: the node nearest to the UAV (ties: the later one), or
//! the next one when the UAV stands on it. Only visible nodes at or after that point are used,
//! the first K of them; the remaining entries are zero with mask 0.

use crate::distance::DistanceField;
use crate::grid::Pos;

/// Floats per prior entry: `[dx/r_o, dy/r_o, dz/r_o, ω/(2 r_o), mask]`.
pub const PRIOR_ENTRY: usize = 5;

/// The paper's score ω for one node, from its four distances (see the module doc).
#[inline]
pub fn omega(d_o: f32, d_u: f32, d_ref: f32, d_g: f32) -> f32 {
    (d_o + d_u) / (d_ref + d_g + 1.0)
}

/// Index of the first path node "ahead" of `p`: the nearest node (ties: the later one), plus one
/// when the UAV stands on it (unless it is the last node).
pub fn first_ahead(path: &[Pos], p: Pos) -> usize {
    let mut best = 0usize;
    let mut best_d = i64::MAX;
    for (j, &q) in path.iter().enumerate() {
        let d = q.dist2(p);
        if d <= best_d {
            best_d = d;
            best = j;
        }
    }
    if best_d == 0 && best + 1 < path.len() {
        best + 1
    } else {
        best
    }
}

/// The nodes of a 6-connected `path` from index `from` on that lie within L∞ distance `big_r`
/// of `p`, with their indices. A node at L∞ distance `D > big_r` is followed by at least
/// `D − big_r` nodes that are not within reach either, so those stretches are skipped.
fn near_nodes(
    path: &[Pos],
    p: Pos,
    big_r: i32,
    from: usize,
) -> impl Iterator<Item = (usize, Pos)> + '_ {
    let mut j = from;
    std::iter::from_fn(move || {
        while j < path.len() {
            let d = linf(path[j], p);
            if d > big_r {
                j += (d - big_r) as usize;
                continue;
            }
            j += 1;
            return Some((j - 1, path[j - 1]));
        }
        None
    })
}

/// Whether any node of `path` lies within Euclidean distance `r_o` of `p` (a non-empty visible
/// segment Ω). Same stretch skipping as [`write_prior`]; the path must be 6-connected.
pub fn any_visible(path: &[Pos], p: Pos, r_o: f32) -> bool {
    let r2 = r_o * r_o;
    near_nodes(path, p, r_o.floor() as i32, 0).any(|(_, q)| q.dist2(p) as f32 <= r2)
}

/// Whether `p` is a node of `path` (the path must be 6-connected; same stretch skipping as
/// [`any_visible`], so a UAV far from its path costs a few jumps, not a scan).
pub fn on_path(path: &[Pos], p: Pos) -> bool {
    node_index(path, p).is_some()
}

/// The index of the first node of `path` equal to `p` (the only one: paths are simple), with
/// [`on_path`]'s stretch skipping.
pub fn node_index(path: &[Pos], p: Pos) -> Option<usize> {
    near_nodes(path, p, 0, 0)
        .find(|&(_, q)| q == p)
        .map(|(j, _)| j)
}

/// Everything the prior of one UAV needs at one step.
pub struct PriorInput<'a> {
    /// The UAV's reference path (6-connected, start to target).
    pub path: &'a [Pos],
    /// The UAV's position p_i(t).
    pub pos: Pos,
    /// The index of `pos` in `path` when the caller knows it is a node (paths are simple, so
    /// it is the nearest node); `None`: found by a scan.
    pub at: Option<usize>,
    /// The UAV's target TA_i.
    pub target: Pos,
    /// Positions of all UAVs; `uavs[me] == pos`. Only the others within r_o of `pos` count.
    pub uavs: &'a [Pos],
    /// Index of this UAV in `uavs`.
    pub me: usize,
    /// Distance field of the instance.
    pub distance: &'a DistanceField,
    /// Perception radius r_o.
    pub r_o: f32,
}

/// Chebyshev (L∞) distance: a 6-connected path changes it by at most 1 per node, which lets
/// the scans below skip path stretches that cannot come within r_o.
#[inline]
fn linf(a: Pos, b: Pos) -> i32 {
    (a.x - b.x)
        .abs()
        .max((a.y - b.y).abs())
        .max((a.z - b.z).abs())
}

/// Visible other UAVs kept on the stack; with more, visibility is tested per node instead.
const VISIBLE_BUF: usize = 16;

/// Writes the K-entry prior vector into `out` (`out.len() == K * PRIOR_ENTRY`); returns the
/// number of valid entries. Same result as the definition in the module doc (tested against
/// a direct implementation), but it skips path stretches that cannot be within r_o: a node at
/// L∞ distance `D > ⌊r_o⌋` is followed by at least `D − ⌊r_o⌋` nodes that are not visible
/// either. The path must be 6-connected (as A* paths are).
pub fn write_prior(inp: &PriorInput<'_>, out: &mut [f32]) -> usize {
    out.fill(0.0);
    let k_max = out.len() / PRIOR_ENTRY;
    let (path, p) = (inp.path, inp.pos);
    let r = inp.r_o;
    let r2 = r * r;
    let big_r = r.floor() as i32;
    // Nearest node (ties: the later one) among the nodes within L∞ ≤ ⌊r_o⌋, which contain
    // every node within Euclidean r_o. None there: nothing is visible.
    let mut best: Option<(usize, i64)> = inp.at.map(|j| (j, 0));
    if best.is_none() {
        for (j, q) in near_nodes(path, p, big_r, 0) {
            let d2 = q.dist2(p);
            if best.is_none_or(|(_, b)| d2 <= b) {
                best = Some((j, d2));
            }
        }
    }
    let Some((nearest, nearest_d2)) = best else {
        return 0;
    };
    if nearest_d2 as f32 > r2 {
        return 0;
    }
    let start = if nearest_d2 == 0 && nearest + 1 < path.len() {
        nearest + 1
    } else {
        nearest
    };
    let mut vis = [Pos::default(); VISIBLE_BUF];
    let mut n_vis = 0;
    let mut overflow = false;
    for (k, &o) in inp.uavs.iter().enumerate() {
        if k != inp.me && o.dist2(p) as f32 <= r2 {
            if n_vis < VISIBLE_BUF {
                vis[n_vis] = o;
                n_vis += 1;
            } else {
                overflow = true;
            }
        }
    }
    let mut k = 0;
    for (_, node) in near_nodes(path, p, big_r, start) {
        if k == k_max {
            break;
        }
        let d2 = node.dist2(p) as f32;
        if d2 > r2 {
            continue;
        }
        let d_o = inp.distance.get(node).min(r);
        let mut du2 = r2;
        if overflow {
            for (m, &o) in inp.uavs.iter().enumerate() {
                if m != inp.me && o.dist2(p) as f32 <= r2 {
                    du2 = du2.min(node.dist2(o) as f32);
                }
            }
        } else {
            for &o in &vis[..n_vis] {
                du2 = du2.min(node.dist2(o) as f32);
            }
        }
        let d_ref = d2.sqrt();
        let d_g = node.dist(inp.target);
        let e = &mut out[k * PRIOR_ENTRY..(k + 1) * PRIOR_ENTRY];
        e[0] = (node.x - p.x) as f32 / r;
        e[1] = (node.y - p.y) as f32 / r;
        e[2] = (node.z - p.z) as f32 / r;
        e[3] = omega(d_o, du2.sqrt(), d_ref, d_g) / (2.0 * r);
        e[4] = 1.0;
        k += 1;
    }
    k
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::grid::{Dims, Grid};

    #[test]
    fn omega_hand_computed() {
        // d_o = 2, d_u = 3, d_ref = 1, d_g = 4: (2 + 3) / (1 + 4 + 1) = 5/6.
        assert!((omega(2.0, 3.0, 1.0, 4.0) - 5.0 / 6.0).abs() < 1e-6);
        // On the UAV itself at its target: (d_o + d_u) / 1.
        assert_eq!(omega(1.0, 3.0, 0.0, 0.0), 4.0);
        assert_eq!(omega(0.0, 0.0, 2.0, 5.0), 0.0);
    }

    #[test]
    fn first_ahead_rules() {
        let path: Vec<Pos> = (0..5).map(|x| Pos::new(x, 0, 0)).collect();
        assert_eq!(first_ahead(&path, Pos::new(0, 0, 0)), 1);
        assert_eq!(first_ahead(&path, Pos::new(2, 1, 0)), 2);
        assert_eq!(first_ahead(&path, Pos::new(4, 0, 0)), 4);
    }

    #[test]
    fn prior_vector_layout_and_values() {
        // 9x9x9 empty grid, path along x at y = z = 4, UAV on node 2, target at node 8.
        let g = Grid::empty(Dims::cube(9));
        let df = DistanceField::new(&g);
        let path: Vec<Pos> = (0..9).map(|x| Pos::new(x, 4, 4)).collect();
        // UAV 1 is visible (distance √5 ≤ 3); UAV 2 (distance 4) is not and must not count.
        let uavs = [Pos::new(2, 4, 4), Pos::new(4, 5, 4), Pos::new(6, 4, 4)];
        let inp = PriorInput {
            path: &path,
            pos: uavs[0],
            at: Some(2),
            target: Pos::new(8, 4, 4),
            uavs: &uavs,
            me: 0,
            distance: &df,
            r_o: 3.0,
        };
        let mut out = vec![9.0; 4 * PRIOR_ENTRY];
        let n = write_prior(&inp, &mut out);
        // Nodes 3, 4, 5 are ahead and within 3; the last entry is padding.
        assert_eq!(n, 3);
        let e = &out[..PRIOR_ENTRY];
        assert_eq!(&e[..3], &[1.0 / 3.0, 0.0, 0.0]);
        // Node (3,4,4): d_o = min(4, 3) = 3 (boundary 4 away), d_u = √2, d_ref = 1, d_g = 5.
        let w = (3.0 + 2f32.sqrt()) / (1.0 + 5.0 + 1.0);
        assert!((e[3] - w / 6.0).abs() < 1e-6);
        assert_eq!(e[4], 1.0);
        // Node (4,4,4): the other UAV is 1 away.
        let w = (3.0 + 1.0) / (2.0 + 4.0 + 1.0);
        assert!((out[PRIOR_ENTRY + 3] - w / 6.0).abs() < 1e-6);
        // Node (5,4,4): UAV 2 is 1 away but invisible, so d_u = √2 from UAV 1.
        let w = (3.0 + 2f32.sqrt()) / (3.0 + 3.0 + 1.0);
        assert!((out[2 * PRIOR_ENTRY + 3] - w / 6.0).abs() < 1e-6);
        assert!(out[3 * PRIOR_ENTRY..].iter().all(|&v| v == 0.0));
    }

    /// The definition, written directly: Ω from `first_ahead` on, first K, no skipping.
    fn reference(inp: &PriorInput<'_>, k_max: usize) -> Vec<f32> {
        let r = inp.r_o;
        let mut out = vec![0.0; k_max * PRIOR_ENTRY];
        let mut k = 0;
        for &node in &inp.path[first_ahead(inp.path, inp.pos)..] {
            if k == k_max || node.dist(inp.pos) > r {
                if k == k_max {
                    break;
                }
                continue;
            }
            let d_u = inp
                .uavs
                .iter()
                .enumerate()
                .filter(|&(m, o)| m != inp.me && o.dist(inp.pos) <= r)
                .map(|(_, o)| node.dist(*o))
                .fold(r, f32::min);
            let w = omega(
                inp.distance.get(node).min(r),
                d_u,
                node.dist(inp.pos),
                node.dist(inp.target),
            );
            let e = &mut out[k * PRIOR_ENTRY..(k + 1) * PRIOR_ENTRY];
            e[0] = (node.x - inp.pos.x) as f32 / r;
            e[1] = (node.y - inp.pos.y) as f32 / r;
            e[2] = (node.z - inp.pos.z) as f32 / r;
            e[3] = w / (2.0 * r);
            e[4] = 1.0;
            k += 1;
        }
        out
    }

    #[test]
    fn fast_prior_matches_the_definition() {
        use crate::world::{make_instance, WorldConfig};
        use rand::{Rng, SeedableRng};
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(3);
        let mut non_empty = 0;
        for seed in 0..10 {
            let inst = make_instance(&WorldConfig::cube(14), seed).unwrap();
            let d = inst.dims();
            for _ in 0..200 {
                let uavs: Vec<Pos> = (0..4).map(|_| d.pos(rng.gen_range(0..d.len()))).collect();
                // Half the time stand near the path, where the prior is non-empty.
                let me = rng.gen_range(0..4);
                let path = &inst.ref_paths[me];
                let mut uavs = uavs;
                if rng.gen_bool(0.5) {
                    let q = path[rng.gen_range(0..path.len())];
                    uavs[me] = Pos::new(
                        q.x + rng.gen_range(-2..=2),
                        q.y + rng.gen_range(-2..=2),
                        q.z,
                    );
                    // And often exactly on a node, where a hint applies.
                    if rng.gen_bool(0.4) {
                        uavs[me] = q;
                    }
                }
                let p = uavs[me];
                assert_eq!(on_path(path, p), path.contains(&p), "{p:?}");
                for r_o in [3.0, 2.5] {
                    assert_eq!(
                        any_visible(path, p, r_o),
                        path.iter().any(|q| q.dist2(p) as f32 <= r_o * r_o)
                    );
                    let mut inp = PriorInput {
                        path,
                        pos: uavs[me],
                        at: None,
                        target: inst.scenario.targets[me],
                        uavs: &uavs,
                        me,
                        distance: &inst.distance,
                        r_o,
                    };
                    let mut fast = vec![0.0; 6 * PRIOR_ENTRY];
                    let visible = write_prior(&inp, &mut fast);
                    non_empty += usize::from(visible > 0);
                    let want = reference(&inp, 6);
                    for (a, b) in fast.iter().zip(&want) {
                        assert!((a - b).abs() < 1e-6, "{fast:?} vs {want:?}");
                    }
                    // Told where the UAV stands on its path: the same bits.
                    inp.at = node_index(path, p);
                    if inp.at.is_some() {
                        let mut hinted = vec![0.0; 6 * PRIOR_ENTRY];
                        assert_eq!(write_prior(&inp, &mut hinted), visible);
                        assert_eq!(hinted, fast);
                    }
                }
            }
        }
        // Every node of a path is on it.
        let inst = make_instance(&WorldConfig::cube(14), 1).unwrap();
        for path in &inst.ref_paths {
            assert!(path.iter().all(|&q| on_path(path, q)));
        }
        assert!(
            non_empty > 1000,
            "only {non_empty} of 4000 cases saw the path"
        );
    }
}
