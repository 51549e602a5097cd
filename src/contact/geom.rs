//! Geometry kernels of the contact search: minimum image, point-to-segment and
//! segment-to-segment closest points on element chords.
//!
//! Every kernel is a pure function of its arguments, so the same inputs give the same bits
//! wherever (list build, force evaluation, brute-force check) it is called.

use crate::model::Vec3;
use crate::model::element::{hermite, hermite_d1, hermite_d2};

/// Horizontal shift (x, y; um) that brings the point `p` to the periodic image nearest to
/// `reference`: `p + shift` is the minimum image. Integer multiples of the cell only.
#[inline]
pub fn image_shift(p: Vec3, reference: Vec3, cell: [f64; 2]) -> [f64; 2] {
    let kx = ((p.x - reference.x) / cell[0]).round();
    let ky = ((p.y - reference.y) / cell[1]).round();
    [-kx * cell[0], -ky * cell[1]]
}

/// `p` moved by a horizontal shift.
#[inline]
pub fn shifted(p: Vec3, s: [f64; 2]) -> Vec3 {
    Vec3::new(p.x + s[0], p.y + s[1], p.z)
}

/// Squared distance from `a` to the segment [p0, p1] (clamped closest point).
#[inline]
pub fn point_segment_dist2(a: Vec3, p0: Vec3, p1: Vec3) -> f64 {
    let e = p1 - p0;
    let w = a - p0;
    let d0 = w.dot(&e);
    if d0 <= 0.0 {
        return w.norm_squared();
    }
    let ee = e.norm_squared();
    if d0 >= ee {
        return (a - p1).norm_squared();
    }
    let c = p0 + e * (d0 / ee);
    (a - c).norm_squared()
}

/// Candidate flag: the segment before this one exists and is not self-excluded.
pub const HAS_PREV: u8 = 1;
/// Candidate flag: the segment after this one exists and is not self-excluded.
pub const HAS_NEXT: u8 = 2;

/// The contact geometry of one (node, segment) pair: the closest point of node `a` on the
/// chord [p0, p1] of a segment, under the rule "one interaction per local minimum of the
/// distance along the segment's tube" (docs/contact.md, section 2):
/// - closest point inside the chord: kept, returns (t, p0 + t (p1 - p0)), 0 < t < 1;
/// - closest point at p0: kept (t = 0) unless the previous segment exists ([`HAS_PREV`] in
///   `flags`) and p0 is not a minimum towards it; `prev()` gives that previous node (in the
///   same periodic image as p0) and is called only then;
/// - closest point at p1: kept (t = 1) only if no next segment exists ([`HAS_NEXT`] not in
///   `flags`): otherwise the next segment owns that node.
///
/// None means the pair is owned by a neighbouring segment. The tests on a shared node are the
/// same floating-point expression from either side, so exactly one segment keeps it. This is
/// the one implementation of the node-to-chord distance: the force evaluation, the
/// neighbour-list diagnostics and the turf generator's clearance check all call it.
#[inline(always)]
pub fn node_chord(
    a: Vec3,
    p0: Vec3,
    p1: Vec3,
    flags: u8,
    prev: impl FnOnce() -> Vec3,
) -> Option<(f64, Vec3)> {
    let e = p1 - p0;
    let w = a - p0;
    let d0 = w.dot(&e);
    if d0 <= 0.0 {
        // Closest point: node p0. Counted here if it is a local minimum on the other side
        // too (or p0 is an end of the usable chain).
        if flags & HAS_PREV != 0 && w.dot(&(p0 - prev())) < 0.0 {
            return None;
        }
        Some((0.0, p0))
    } else if (a - p1).dot(&e) >= 0.0 {
        // Closest point: node p1; the next segment owns it.
        if flags & HAS_NEXT != 0 {
            return None;
        }
        Some((1.0, p1))
    } else {
        let t = d0 / e.norm_squared();
        Some((t, p0 + e * t))
    }
}

/// Closest points between segments [p0, p1] and [q0, q1]: parameters (s, t) in [0, 1]^2
/// and the squared distance. Degenerate (zero-length or parallel) segments are handled by
/// clamping; the result is always finite for finite input.
pub fn segment_segment(p0: Vec3, p1: Vec3, q0: Vec3, q1: Vec3) -> (f64, f64, f64) {
    let d1 = p1 - p0;
    let d2 = q1 - q0;
    let r = p0 - q0;
    let a = d1.norm_squared();
    let e = d2.norm_squared();
    let f = d2.dot(&r);
    let tiny = 1e-300;
    let (s, t);
    if a <= tiny && e <= tiny {
        return (0.0, 0.0, r.norm_squared());
    }
    if a <= tiny {
        s = 0.0;
        t = (f / e).clamp(0.0, 1.0);
    } else {
        let c = d1.dot(&r);
        if e <= tiny {
            t = 0.0;
            s = (-c / a).clamp(0.0, 1.0);
        } else {
            let b = d1.dot(&d2);
            let denom = a * e - b * b;
            let mut s0 = if denom > 1e-14 * a * e {
                ((b * f - c * e) / denom).clamp(0.0, 1.0)
            } else {
                0.0
            };
            let mut t0 = (b * s0 + f) / e;
            if t0 < 0.0 {
                t0 = 0.0;
                s0 = (-c / a).clamp(0.0, 1.0);
            } else if t0 > 1.0 {
                t0 = 1.0;
                s0 = ((b - c) / a).clamp(0.0, 1.0);
            }
            s = s0;
            t = t0;
        }
    }
    let cp = p0 + d1 * s;
    let cq = q0 + d2 * t;
    (s, t, (cp - cq).norm_squared())
}

/// Closest point from `a` to the cubic Hermite centre line of an element (blocks
/// `[r0, r0', r1, r1']`, length `len`), by Newton's method on (r(xi) - a) . r'(xi) = 0 started
/// at `xi0` (typically the chord's parameter), clamped to [0, 1]. Returns (xi, point).
/// Not used by the force evaluation (which uses the chord); kept to measure the difference.
pub fn closest_on_cubic(a: Vec3, blocks: &[Vec3; 4], len: f64, xi0: f64) -> (f64, Vec3) {
    let at = |xi: f64| {
        let (n, d1, d2) = (hermite(xi, len), hermite_d1(xi, len), hermite_d2(xi, len));
        let mut r = Vec3::zeros();
        let mut r1 = Vec3::zeros();
        let mut r2 = Vec3::zeros();
        for k in 0..4 {
            r += blocks[k] * n[k];
            r1 += blocks[k] * d1[k];
            r2 += blocks[k] * d2[k];
        }
        (r, r1, r2)
    };
    let mut xi = xi0.clamp(0.0, 1.0);
    for _ in 0..8 {
        let (r, r1, r2) = at(xi);
        let g = (r - a).dot(&r1);
        let dg = len * (r1.norm_squared() + (r - a).dot(&r2));
        if !(dg > 0.0) {
            break;
        }
        let next = (xi - g / dg).clamp(0.0, 1.0);
        let done = (next - xi).abs() < 1e-13;
        xi = next;
        if done {
            break;
        }
    }
    (xi, at(xi).0)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn image_shift_picks_nearest_copy() {
        let cell = [1.0, 2.0];
        let s = image_shift(Vec3::new(0.95, -1.9, 3.0), Vec3::new(0.05, 0.05, 0.0), cell);
        assert_eq!(s, [-1.0, 2.0]);
        let p = shifted(Vec3::new(0.95, -1.9, 3.0), s);
        assert!((p.x + 0.05).abs() < 1e-15 && (p.y - 0.1).abs() < 1e-15);
    }

    #[test]
    fn cubic_closest_point_on_an_arc() {
        // Quarter of a unit circle as one element with exact end tangents (scaled by the
        // arc length per unit xi is done by the Hermite basis: tangents are d/ds).
        let l = std::f64::consts::FRAC_PI_2 * 0.1;
        let (r0, r1) = (Vec3::new(0.1, 0.0, 0.0), Vec3::new(0.0, 0.1, 0.0));
        let b = [r0, Vec3::new(0.0, 1.0, 0.0), r1, Vec3::new(-1.0, 0.0, 0.0)];
        let a = Vec3::new(0.2, 0.2, 0.0);
        let (xi, p) = closest_on_cubic(a, &b, l, 0.3);
        // Nearest point of the true arc: (0.1/sqrt2, 0.1/sqrt2), at xi = 1/2 by symmetry.
        assert!((xi - 0.5).abs() < 1e-12, "{xi}");
        // One cubic for a quarter circle sags 1.5 % inside the arc at mid-span (the Hermite
        // interpolant's error, O(theta^4)); the bound checks the point is on that cubic.
        assert!((p.norm() - 0.1).abs() < 2e-3, "{}", p.norm());
        assert!(p.norm() < 0.1);
    }

    #[test]
    fn point_segment_cases() {
        let (p0, p1) = (Vec3::zeros(), Vec3::new(1.0, 0.0, 0.0));
        assert_eq!(point_segment_dist2(Vec3::new(0.5, 2.0, 0.0), p0, p1), 4.0);
        assert_eq!(point_segment_dist2(Vec3::new(-3.0, 4.0, 0.0), p0, p1), 25.0);
        assert_eq!(point_segment_dist2(Vec3::new(2.0, 0.0, 1.0), p0, p1), 2.0);
        assert_eq!(point_segment_dist2(Vec3::new(2.0, 0.0, 1.0), p0, p0), 5.0);
    }

    #[test]
    fn segment_segment_cases() {
        let z = Vec3::zeros();
        let x = Vec3::new(1.0, 0.0, 0.0);
        // Crossing at right angles, 0.5 apart in z.
        let (s, t, d2) = segment_segment(z, x, Vec3::new(0.3, -1.0, 0.5), Vec3::new(0.3, 1.0, 0.5));
        assert!((s - 0.3).abs() < 1e-15 && (t - 0.5).abs() < 1e-15 && (d2 - 0.25).abs() < 1e-15);
        // Parallel, overlapping: distance is the offset.
        let (_, _, d2) = segment_segment(z, x, Vec3::new(0.5, 0.2, 0.0), Vec3::new(1.5, 0.2, 0.0));
        assert!((d2 - 0.04).abs() < 1e-15);
        // Collinear, disjoint: end to end.
        let (s, t, d2) = segment_segment(z, x, Vec3::new(3.0, 0.0, 0.0), Vec3::new(2.0, 0.0, 0.0));
        assert!((s - 1.0).abs() < 1e-15 && (t - 1.0).abs() < 1e-15 && (d2 - 1.0).abs() < 1e-15);
        // Degenerate both.
        let (_, _, d2) = segment_segment(z, z, x, x);
        assert_eq!(d2, 1.0);
    }
}
