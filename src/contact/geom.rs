//! Geometry kernels of the contact search: minimum image, point-to-segment and
//! segment-to-segment closest points on element chords.
//!
//! Every kernel is a pure function of its arguments, so the same inputs give the same bits
//! wherever (list build, force evaluation, brute-force check) it is called.

use crate::model::Vec3;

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
