//! C2 cubic spline through the random-walk control points, its arc length and its inverse.
//!
//! Parametrisation: chord length, t_0 = 0, t_j = t_{j-1} + |P_j - P_{j-1}| (every walk
//! step has length w, so the knots are uniform, t_j = j w, and the parametric speed is close
//! to 1). Each span is a cubic Hermite polynomial in the knot values P_j and knot
//! derivatives D_j = dr/dt; C2 continuity at the interior knots gives the tridiagonal system
//! `h_j D_{j-1} + 2 (h_{j-1} + h_j) D_j + h_{j-1} D_{j+1}
//!   = 3 [h_j (P_j - P_{j-1}) / h_{j-1} + h_{j-1} (P_{j+1} - P_j) / h_j]`
//! (h_j = t_{j+1} - t_j), closed by two end conditions:
//! - start (the tube base): clamped, D_0 prescribed (a unit vector: vertical or the first
//!   step direction, see [`crate::turf::BaseTangent`]); unit length matches the chord-length
//!   parametrisation;
//! - end (the last control point, beyond the tube's top): natural, r''(t_m) = 0. The walk
//!   runs at least two steps past the tube length, so this condition barely reaches the tube.
//!
//! Solved by the Thomas algorithm (the system is strictly diagonally dominant).
//!
//! Arc length: composite Gauss-Legendre (4 sub-intervals x 8 points per span, error far
//! below 1e-12 for these smooth speeds); inverse s -> t by safeguarded Newton.

use crate::model::Vec3;
use crate::numerics::gauss8;

/// Sub-intervals of the composite rule over one full span.
const SUBDIV: usize = 4;

/// A C2 cubic spline in 3D with chord-length knots, clamped start and natural end.
#[derive(Debug, Clone, PartialEq)]
pub struct Spline {
    /// Control points P_j, um.
    pub points: Vec<Vec3>,
    /// Knots t_j, um (chord length).
    pub knots: Vec<f64>,
    /// Knot derivatives D_j = dr/dt.
    pub derivs: Vec<Vec3>,
    /// Cumulative arc length at the knots, um (`arc[0] = 0`).
    pub arc: Vec<f64>,
}

impl Spline {
    /// Interpolate `points` (at least 2, distinct consecutive points) with r'(t_0) = `d0`.
    pub fn new(points: Vec<Vec3>, d0: Vec3) -> Spline {
        let m = points.len() - 1;
        assert!(m >= 1, "a spline needs at least two points");
        let mut knots = Vec::with_capacity(m + 1);
        knots.push(0.0);
        for j in 1..=m {
            let h = (points[j] - points[j - 1]).norm();
            assert!(h > 0.0, "coincident control points");
            knots.push(knots[j - 1] + h);
        }
        let h: Vec<f64> = (0..m).map(|k| knots[k + 1] - knots[k]).collect();
        // Unknowns D_1..D_m, rows j = 1..m: sub a, diag b, super c, rhs r.
        let mut a = vec![0.0; m + 1];
        let mut b = vec![0.0; m + 1];
        let mut c = vec![0.0; m + 1];
        let mut r = vec![Vec3::zeros(); m + 1];
        for j in 1..m {
            a[j] = h[j];
            b[j] = 2.0 * (h[j - 1] + h[j]);
            c[j] = h[j - 1];
            r[j] = 3.0
                * ((points[j] - points[j - 1]) * (h[j] / h[j - 1])
                    + (points[j + 1] - points[j]) * (h[j - 1] / h[j]));
        }
        a[m] = 1.0;
        b[m] = 2.0;
        r[m] = (points[m] - points[m - 1]) * (3.0 / h[m - 1]);
        // D_0 is known: move its term to the right-hand side of row 1.
        r[1] -= d0 * a[1];
        // Thomas forward sweep over rows 1..m (row 1 has no sub-diagonal left).
        let mut cp = vec![0.0; m + 1];
        let mut rp = vec![Vec3::zeros(); m + 1];
        cp[1] = c[1] / b[1];
        rp[1] = r[1] / b[1];
        for j in 2..=m {
            let den = b[j] - a[j] * cp[j - 1];
            cp[j] = c[j] / den;
            rp[j] = (r[j] - rp[j - 1] * a[j]) / den;
        }
        let mut derivs = vec![Vec3::zeros(); m + 1];
        derivs[0] = d0;
        derivs[m] = rp[m];
        for j in (1..m).rev() {
            derivs[j] = rp[j] - derivs[j + 1] * cp[j];
        }
        let mut s = Spline {
            points,
            knots,
            derivs,
            arc: Vec::new(),
        };
        let mut arc = vec![0.0; m + 1];
        for k in 0..m {
            arc[k + 1] = arc[k] + s.span_arc(k, 1.0);
        }
        s.arc = arc;
        s
    }

    /// Number of spans m.
    pub fn n_spans(&self) -> usize {
        self.points.len() - 1
    }

    /// Total arc length, um.
    pub fn length(&self) -> f64 {
        self.arc[self.n_spans()]
    }

    /// Span k at local u in [0, 1]: (r, dr/dt, d2r/dt2).
    pub fn eval_span(&self, k: usize, u: f64) -> (Vec3, Vec3, Vec3) {
        let h = self.knots[k + 1] - self.knots[k];
        let (p0, p1) = (self.points[k], self.points[k + 1]);
        let (m0, m1) = (self.derivs[k] * h, self.derivs[k + 1] * h);
        let u2 = u * u;
        let u3 = u2 * u;
        let r = p0 * (2.0 * u3 - 3.0 * u2 + 1.0)
            + m0 * (u3 - 2.0 * u2 + u)
            + p1 * (-2.0 * u3 + 3.0 * u2)
            + m1 * (u3 - u2);
        let d1 = p0 * (6.0 * u2 - 6.0 * u)
            + m0 * (3.0 * u2 - 4.0 * u + 1.0)
            + p1 * (-6.0 * u2 + 6.0 * u)
            + m1 * (3.0 * u2 - 2.0 * u);
        let d2 = p0 * (12.0 * u - 6.0)
            + m0 * (6.0 * u - 4.0)
            + p1 * (-12.0 * u + 6.0)
            + m1 * (6.0 * u - 2.0);
        (r, d1 / h, d2 / (h * h))
    }

    /// Arc length of span k from u = 0 to u, um.
    fn span_arc(&self, k: usize, u: f64) -> f64 {
        let h = self.knots[k + 1] - self.knots[k];
        let n = ((SUBDIV as f64 * u).ceil() as usize).max(1);
        h * gauss8(|x| self.eval_span(k, x).1.norm(), 0.0, u, n)
    }

    /// The (span, u) at arc length `s` in [0, length] (clamped to the ends).
    pub fn locate_arc(&self, s: f64) -> (usize, f64) {
        let m = self.n_spans();
        if s <= 0.0 {
            return (0, 0.0);
        }
        if s >= self.length() {
            return (m - 1, 1.0);
        }
        // Span with arc[k] <= s < arc[k + 1].
        let k = self.arc.partition_point(|&a| a <= s) - 1;
        let k = k.min(m - 1);
        let target = s - self.arc[k];
        let span_len = self.arc[k + 1] - self.arc[k];
        let h = self.knots[k + 1] - self.knots[k];
        let (mut lo, mut hi) = (0.0f64, 1.0f64);
        let mut u = target / span_len;
        for _ in 0..60 {
            let f = self.span_arc(k, u) - target;
            if f.abs() <= 1e-14 * span_len.max(1.0) {
                break;
            }
            if f > 0.0 {
                hi = u;
            } else {
                lo = u;
            }
            let speed = h * self.eval_span(k, u).1.norm();
            let mut next = u - f / speed;
            if !(next > lo && next < hi) {
                next = 0.5 * (lo + hi);
            }
            u = next;
        }
        (k, u)
    }

    /// Position and unit tangent at arc length `s`, um.
    pub fn at_arc(&self, s: f64) -> (Vec3, Vec3) {
        let (k, u) = self.locate_arc(s);
        let (r, d1, _) = self.eval_span(k, u);
        (r, d1.normalize())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn zigzag() -> Spline {
        let pts = vec![
            Vec3::new(0.0, 0.0, 0.0),
            Vec3::new(0.3, 0.1, 0.9),
            Vec3::new(0.1, -0.4, 1.7),
            Vec3::new(0.5, -0.2, 2.6),
            Vec3::new(0.2, 0.3, 3.4),
        ];
        Spline::new(pts, Vec3::z())
    }

    #[test]
    fn interpolates_and_is_c2_with_the_end_conditions() {
        let s = zigzag();
        let m = s.n_spans();
        for k in 0..m {
            let (r0, _, _) = s.eval_span(k, 0.0);
            let (r1, _, _) = s.eval_span(k, 1.0);
            assert!((r0 - s.points[k]).norm() < 1e-14);
            assert!((r1 - s.points[k + 1]).norm() < 1e-14);
        }
        for k in 1..m {
            let (_, d1l, d2l) = s.eval_span(k - 1, 1.0);
            let (_, d1r, d2r) = s.eval_span(k, 0.0);
            assert!((d1l - d1r).norm() < 1e-12, "C1 at knot {k}");
            assert!((d2l - d2r).norm() < 1e-11, "C2 at knot {k}: {d2l} vs {d2r}");
        }
        assert!((s.eval_span(0, 0.0).1 - Vec3::z()).norm() < 1e-14);
        assert!(s.eval_span(m - 1, 1.0).2.norm() < 1e-11, "natural end");
    }

    #[test]
    fn arc_length_of_a_straight_line_and_a_refined_check() {
        let pts: Vec<Vec3> = (0..4)
            .map(|i| Vec3::new(0.0, 0.6, 0.8) * i as f64)
            .collect();
        let s = Spline::new(pts, Vec3::new(0.0, 0.6, 0.8));
        assert!((s.length() - 3.0).abs() < 1e-13);
        let (r, t) = s.at_arc(1.7);
        assert!((r - Vec3::new(0.0, 0.6, 0.8) * 1.7).norm() < 1e-12);
        assert!((t - Vec3::new(0.0, 0.6, 0.8)).norm() < 1e-12);
        // Curved spline: the composite rule against a 64-fold refinement.
        let z = zigzag();
        for k in 0..z.n_spans() {
            let h = z.knots[k + 1] - z.knots[k];
            let fine = h * gauss8(|x| z.eval_span(k, x).1.norm(), 0.0, 1.0, 256);
            assert!((z.arc[k + 1] - z.arc[k] - fine).abs() < 1e-12);
        }
        // Inverse: the arc length from 0 to the located point equals the target.
        for target in [0.05, 1.234, 2.5, 3.9] {
            let (k, u) = z.locate_arc(target);
            let back = z.arc[k] + z.span_arc(k, u);
            assert!((back - target).abs() < 1e-12, "{target}: {back}");
        }
    }
}
