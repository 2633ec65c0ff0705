//! Cubic B-spline smoothing of a UAV's voxel route, the paper's "3rd-order B-spline smoothing"
//! applied to greedy trajectories before the path metrics of Table 4 ([`crate::paths`]).
//!
//! Choice of curve (documented in docs/REPORT.md):
//! - **Control points** are the voxel centres the UAV occupies at steps `0..=T` (`T` = the last
//!   step before trailing "stay" repeats, i.e. the arrival step for a finished UAV), so a wait
//!   is a repeated control point and the curve stays a function of time.
//! - **Knots** are clamped and uniform: degree `p = min(3, n)` for `n + 1` control points,
//!   `p + 1` zeros, interior knots `1, 2, …, n − p`, then `p + 1` copies of `n − p + 1`. A
//!   clamped curve interpolates its first and last control points (the start and the target)
//!   and is tangent to the first and last legs.
//! - **Time**: the route is smoothed as a curve in `(t, x, y, z)`: time gets the same B-spline
//!   with control values `0, 1, …, n`, `τ(u) = Σ_j j·N_j(u)`, strictly increasing and hence
//!   invertible; the smoothed position at time `t` is the curve at the `u` with `τ(u) = t`
//!   (bisection). By linear precision, motion at constant velocity is reproduced exactly in
//!   time, not only in space: on a straight stretch flown at one voxel per step the curve at
//!   time `t` is the raw position at `t`.
//! - **Sampling**: the curve is sampled at `t = k/q`, `k = 0..=qT` (`q` samples per step,
//!   default 8), so two UAVs' samples with the same `k` are at the same time (time-aligned
//!   inter-UAV distance).
//!
//! Properties used by the tests: the curve lies in the convex hull of its control points,
//! reproduces straight lines (collinear control points give a curve on the segment), and
//! knot insertion is corner cutting, so the sampled length never exceeds the control
//! polygon's (the raw path length).

/// A clamped uniform B-spline curve in 3D of degree `min(3, n)`.
#[derive(Clone, Debug, PartialEq)]
pub struct BSpline {
    degree: usize,
    control: Vec<[f64; 3]>,
}

impl BSpline {
    /// The cubic (or lower, for fewer than four points) clamped uniform B-spline through the
    /// control points. Returns `None` for an empty control polygon.
    pub fn cubic(control: Vec<[f64; 3]>) -> Option<Self> {
        if control.is_empty() {
            return None;
        }
        let degree = 3.min(control.len() - 1);
        Some(Self { degree, control })
    }

    /// The curve's degree (3 unless fewer than four control points).
    pub fn degree(&self) -> usize {
        self.degree
    }

    /// The parameter domain is `[0, spans]`.
    pub fn spans(&self) -> usize {
        // n − p + 1 with n + 1 control points; a single point is a constant curve.
        (self.control.len() - self.degree).max(1)
    }

    /// Knot `i` of the clamped uniform knot vector (length `n + p + 2`).
    fn knot(&self, i: usize) -> f64 {
        let p = self.degree;
        let last = self.spans();
        i.saturating_sub(p).min(last) as f64
    }

    /// Evaluates the curve at parameter `u` (clamped to `[0, spans]`) by de Boor's algorithm.
    pub fn eval(&self, u: f64) -> [f64; 3] {
        let p = self.degree;
        if p == 0 {
            return self.control[0];
        }
        let n = self.control.len() - 1;
        let u = u.clamp(0.0, self.spans() as f64);
        // Knot span k with t_k <= u < t_{k+1}; t_{p+i} = i, so k = p + ⌊u⌋, the last span
        // closed on the right.
        let k = (p + u.floor() as usize).min(n);
        let mut d: [[f64; 3]; 4] = [[0.0; 3]; 4];
        for (j, dj) in d.iter_mut().enumerate().take(p + 1) {
            *dj = self.control[j + k - p];
        }
        for r in 1..=p {
            for j in (r..=p).rev() {
                let lo = self.knot(j + k - p);
                let hi = self.knot(j + 1 + k - r);
                let alpha = if hi > lo { (u - lo) / (hi - lo) } else { 0.0 };
                let prev = d[j - 1];
                for (x, x_prev) in d[j].iter_mut().zip(prev) {
                    *x = (1.0 - alpha) * x_prev + alpha * *x;
                }
            }
        }
        d[p]
    }
}

/// A UAV route and its smoothed, time-sampled version.
#[derive(Clone, Debug, PartialEq)]
pub struct SmoothedPath {
    /// Step times of the samples, `k/q` for `k = 0..=qT`.
    pub times: Vec<f64>,
    /// Curve points at those times.
    pub points: Vec<[f64; 3]>,
}

impl SmoothedPath {
    /// Smooths a time-indexed route (`route[t]` = position at step `t`) with `q >= 1` samples
    /// per step. Trailing repeats of the final position are cut first (a finished UAV waits at
    /// its target, which is not part of its route). `None` for an empty route.
    pub fn from_route(route: &[[f64; 3]], q: usize) -> Option<Self> {
        let control = trim_trailing_repeats(route);
        let spline = BSpline::cubic(control.to_vec())?;
        let q = q.max(1);
        let steps = control.len() - 1;
        if steps == 0 {
            return Some(Self {
                times: vec![0.0],
                points: vec![control[0]],
            });
        }
        let clock = BSpline::cubic((0..=steps).map(|j| [j as f64, 0.0, 0.0]).collect())?;
        let count = q * steps;
        let (times, points) = (0..=count)
            .map(|k| {
                let t = k as f64 / q as f64;
                (t, spline.eval(param_at_time(&clock, t)))
            })
            .unzip();
        Some(Self { times, points })
    }

    /// Length of the sampled curve (the polyline through the samples).
    pub fn length(&self) -> f64 {
        polyline_length(&self.points)
    }

    /// The position at step time `t`: the nearest sample at or before `t`, or the final point
    /// once the route is over (the UAV holds its target).
    pub fn at_time(&self, t: f64, q: usize) -> [f64; 3] {
        let k = (t * q.max(1) as f64).round() as usize;
        self.points[k.min(self.points.len() - 1)]
    }
}

/// The parameter `u` at which the clock spline `τ(u) = Σ_j j·N_j(u)` reads `t`. `τ` is
/// strictly increasing from `τ(0) = 0` to `τ(spans) = n`, so the root is bracketed; the
/// Illinois variant of regula falsi finds it to 1e-12 in a handful of evaluations near the
/// clamped ends; elsewhere τ is the identity plus one (checked by `the_clock_is_inverted`).
fn param_at_time(clock: &BSpline, t: f64) -> f64 {
    let n = (clock.control.len() - 1) as f64;
    let (mut a, mut b) = (0.0, clock.spans() as f64);
    if t <= 0.0 {
        return a;
    }
    if t >= n {
        return b;
    }
    // Cubic clock: on u ∈ [2, n − 4] every control point of the span has j = ξ_j + 1 (ξ the
    // Greville abscissa), so by linear precision τ(u) = u + 1 exactly: most samples need no
    // search at all.
    if clock.degree == 3 && t >= 3.0 && t <= n - 3.0 {
        return t - 1.0;
    }
    let f = |u: f64| clock.eval(u)[0] - t;
    let (mut fa, mut fb) = (-t, n - t);
    for _ in 0..100 {
        let c = b - fb * (b - a) / (fb - fa);
        let fc = f(c);
        if fc.abs() < 1e-12 || (b - a).abs() < 1e-14 {
            return c;
        }
        if fc * fb < 0.0 {
            (a, fa) = (b, fb);
        } else {
            // Halving the stale end's value keeps regula falsi from stalling (Illinois).
            fa *= 0.5;
        }
        (b, fb) = (c, fc);
    }
    b
}

/// The route without trailing repeats of its last point (at least one point stays).
pub fn trim_trailing_repeats(route: &[[f64; 3]]) -> &[[f64; 3]] {
    let mut end = route.len();
    while end >= 2 && route[end - 1] == route[end - 2] {
        end -= 1;
    }
    &route[..end]
}

/// Sum of Euclidean segment lengths of a polyline.
pub fn polyline_length(points: &[[f64; 3]]) -> f64 {
    points.windows(2).map(|w| dist(w[0], w[1])).sum()
}

/// Euclidean distance between two points.
pub fn dist(a: [f64; 3], b: [f64; 3]) -> f64 {
    let d = [a[0] - b[0], a[1] - b[1], a[2] - b[2]];
    (d[0] * d[0] + d[1] * d[1] + d[2] * d[2]).sqrt()
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    fn close(a: [f64; 3], b: [f64; 3]) -> bool {
        dist(a, b) < 1e-9
    }

    #[test]
    fn interpolates_endpoints_for_every_length() {
        let pts: Vec<[f64; 3]> = vec![
            [0.0, 0.0, 0.0],
            [1.0, 0.0, 0.0],
            [1.0, 1.0, 0.0],
            [1.0, 1.0, 1.0],
            [2.0, 1.0, 1.0],
            [2.0, 2.0, 1.0],
        ];
        for n in 1..=pts.len() {
            let s = BSpline::cubic(pts[..n].to_vec()).unwrap();
            assert_eq!(s.degree(), 3.min(n - 1));
            assert!(close(s.eval(0.0), pts[0]));
            assert!(close(s.eval(s.spans() as f64), pts[n - 1]), "n = {n}");
        }
        assert!(BSpline::cubic(vec![]).is_none());
    }

    #[test]
    fn cubic_with_four_points_is_the_bezier_curve() {
        // Four control points and no interior knot: the clamped B-spline is the Bézier curve,
        // whose midpoint is (P0 + 3P1 + 3P2 + P3)/8.
        let p = vec![
            [0.0, 0.0, 0.0],
            [1.0, 0.0, 0.0],
            [1.0, 1.0, 0.0],
            [1.0, 1.0, 1.0],
        ];
        let s = BSpline::cubic(p).unwrap();
        assert_eq!(s.spans(), 1);
        assert!(close(s.eval(0.5), [7.0 / 8.0, 4.0 / 8.0, 1.0 / 8.0]));
    }

    #[test]
    fn known_point_of_a_two_span_cubic() {
        // Knots 0,0,0,0,1,2,2,2,2; at u = 1 only N_{1,3}, N_{2,3}, N_{3,3} are non-zero:
        // 1/4, 1/2, 1/4 (hand-computed by the Cox–de Boor recursion; symmetric knots).
        let p: Vec<[f64; 3]> = (0..5).map(|i| [0.0, 0.0, (i * i) as f64]).collect();
        let s = BSpline::cubic(p).unwrap();
        let z = 0.25 * 1.0 + 0.5 * 4.0 + 0.25 * 9.0;
        assert!((s.eval(1.0)[2] - z).abs() < 1e-12);
    }

    #[test]
    fn a_straight_route_smooths_to_itself() {
        let route: Vec<[f64; 3]> = (0..10).map(|i| [i as f64, 2.0, 3.0]).collect();
        let sp = SmoothedPath::from_route(&route, 8).unwrap();
        assert!(sp
            .points
            .iter()
            .all(|p| (p[1] - 2.0).abs() < 1e-12 && (p[2] - 3.0).abs() < 1e-12));
        assert!(sp.points.windows(2).all(|w| w[1][0] >= w[0][0]));
        assert!((sp.length() - 9.0).abs() < 1e-9);
        assert!(close(sp.points[0], route[0]));
        assert!(close(*sp.points.last().unwrap(), route[9]));
    }

    #[test]
    fn constant_velocity_is_reproduced_in_time() {
        // Linear precision: one voxel per step along x, the curve at time t is at x = t, also
        // near the clamped ends where the parameter is not proportional to time.
        let route: Vec<[f64; 3]> = (0..7).map(|i| [i as f64, 1.0, 1.0]).collect();
        let sp = SmoothedPath::from_route(&route, 4).unwrap();
        for (t, p) in sp.times.iter().zip(&sp.points) {
            assert!((p[0] - t).abs() < 1e-9, "t = {t}: {p:?}");
        }
    }

    #[test]
    fn trailing_waits_are_trimmed_and_held() {
        let route = vec![
            [0.0, 0.0, 0.0],
            [1.0, 0.0, 0.0],
            [1.0, 0.0, 0.0],
            [1.0, 0.0, 0.0],
        ];
        assert_eq!(trim_trailing_repeats(&route).len(), 2);
        let sp = SmoothedPath::from_route(&route, 4).unwrap();
        assert_eq!(sp.times.len(), 5);
        assert!((sp.length() - 1.0).abs() < 1e-12);
        assert!(close(sp.at_time(10.0, 4), [1.0, 0.0, 0.0]));
        assert!(close(sp.at_time(0.5, 4), [0.5, 0.0, 0.0]));
        let single = SmoothedPath::from_route(&[[3.0, 3.0, 3.0]; 3], 4).unwrap();
        assert_eq!(single.length(), 0.0);
    }

    #[test]
    fn an_l_turn_is_cut_short() {
        // 0→3 along x then 0→3 along y: 6 raw, strictly less after smoothing, more than the
        // chord 3√2.
        let mut route: Vec<[f64; 3]> = (0..=3).map(|i| [i as f64, 0.0, 0.0]).collect();
        route.extend((1..=3).map(|j| [3.0, j as f64, 0.0]));
        let l = SmoothedPath::from_route(&route, 16).unwrap().length();
        assert!(l < 6.0 - 0.1 && l > 18f64.sqrt(), "{l}");
    }

    fn lattice_route() -> impl Strategy<Value = Vec<[f64; 3]>> {
        proptest::collection::vec(0usize..7, 1..40).prop_map(|moves| {
            let mut p = [0.0f64; 3];
            let mut route = vec![p];
            for m in moves {
                if m < 6 {
                    p[m / 2] += if m % 2 == 0 { 1.0 } else { -1.0 };
                }
                route.push(p);
            }
            route
        })
    }

    proptest! {
        #[test]
        fn smoothed_length_never_exceeds_the_raw_length(route in lattice_route()) {
            let raw = polyline_length(trim_trailing_repeats(&route));
            let sp = SmoothedPath::from_route(&route, 8).unwrap();
            prop_assert!(sp.length() <= raw + 1e-9, "{} > {}", sp.length(), raw);
            prop_assert!(close(sp.points[0], route[0]));
            prop_assert!(close(*sp.points.last().unwrap(), *route.last().unwrap()));
        }

        #[test]
        fn the_clock_is_inverted(n in 1usize..60, frac in 0.0f64..=1.0) {
            let clock = BSpline::cubic((0..=n).map(|j| [j as f64, 0.0, 0.0]).collect()).unwrap();
            let t = frac * n as f64;
            let u = param_at_time(&clock, t);
            prop_assert!((0.0..=clock.spans() as f64).contains(&u));
            prop_assert!((clock.eval(u)[0] - t).abs() < 1e-9);
        }

        #[test]
        fn curve_stays_in_the_bounding_box(route in lattice_route()) {
            let sp = SmoothedPath::from_route(&route, 4).unwrap();
            for c in 0..3 {
                let lo = route.iter().map(|p| p[c]).fold(f64::INFINITY, f64::min);
                let hi = route.iter().map(|p| p[c]).fold(f64::NEG_INFINITY, f64::max);
                prop_assert!(sp.points.iter().all(|p| p[c] >= lo - 1e-9 && p[c] <= hi + 1e-9));
            }
        }
    }
}
