//! The constrained random walk (paper eq. 16, SPEC 6): control points of one tube.
//!
//! From the seed P_0 = (x_0, y_0, 0), each step has 3D length w and direction angles
//! theta uniform in (-pi, pi) and phi uniform in (-alpha/2, alpha/2):
//! `P_n = P_{n-1} + w (cos theta sin phi, sin theta sin phi, cos phi)`.
//! Read literally as SPEC says: phi is uniform (so |phi| is uniform in (0, alpha/2) and the
//! directions are *not* uniform on the spherical cap; they crowd towards the axis). Every
//! step makes the angle |phi| <= alpha/2 with the vertical.

use super::rng::Stream;
use crate::model::Vec3;

/// Number of walk steps for a tube of arc length `tube_len`: ceil(L / w) + 2, so the chord
/// sum (a lower bound of the spline's arc length) exceeds L by at least two steps and the
/// spline's natural end condition sits beyond the tube's top.
pub fn steps_for(tube_len: f64, w: f64) -> usize {
    (tube_len / w).ceil() as usize + 2
}

/// One step of the walk drawn from `stream` (two uniforms: theta, then phi).
pub fn draw_step(stream: &mut Stream, cone_angle: f64, w: f64) -> Vec3 {
    let theta = stream.uniform(-std::f64::consts::PI, std::f64::consts::PI);
    let phi = stream.uniform(-0.5 * cone_angle, 0.5 * cone_angle);
    Vec3::new(
        w * theta.cos() * phi.sin(),
        w * theta.sin() * phi.sin(),
        w * phi.cos(),
    )
}

/// Keep the first `keep` (>= 1) control points and redraw the rest up to `n_points`.
pub fn redraw_from(
    points: &mut Vec<Vec3>,
    keep: usize,
    n_points: usize,
    stream: &mut Stream,
    cone_angle: f64,
    w: f64,
) {
    points.truncate(keep.max(1));
    while points.len() < n_points {
        let last = *points.last().expect("seed point present");
        points.push(last + draw_step(stream, cone_angle, w));
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn steps_have_length_w_and_stay_in_the_cone() {
        let mut s = Stream::new(3, 9);
        let alpha = std::f64::consts::FRAC_PI_3;
        let mut max_angle = 0.0f64;
        for _ in 0..5000 {
            let d = draw_step(&mut s, alpha, 0.7);
            assert!((d.norm() - 0.7).abs() < 1e-14);
            max_angle = max_angle.max((d.z / d.norm()).acos());
        }
        assert!(max_angle <= 0.5 * alpha + 1e-12);
        // ... and the cone is actually explored (uniform phi reaches near alpha/2).
        assert!(max_angle > 0.49 * alpha);
    }
}
