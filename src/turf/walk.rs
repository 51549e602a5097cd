//! The constrained random walk (paper eq. 16, SPEC 6): control points of one tube.
//!
//! From the seed P_0 = (x_0, y_0, 0), each step has 3D length w and direction angles
//! theta uniform in (-pi, pi) and phi uniform in (-alpha/2, alpha/2):
//! `P_n = P_{n-1} + w (cos theta sin phi, sin theta sin phi, cos phi)`.
//! Read literally as SPEC says: phi is uniform (so |phi| is uniform in (0, alpha/2) and the
//! directions are *not* uniform on the spherical cap; they crowd towards the axis). Every
//! step makes the angle |phi| <= alpha/2 with the vertical.
//!
//! [`WalkAngles::UniformCone`] is the other reading, for the sensitivity study of issue 15:
//! directions uniform over the spherical cap of half-angle alpha/2 (cos phi uniform in
//! (cos(alpha/2), 1)), which puts more steps near the cone's edge.

use serde::{Deserialize, Serialize};

use super::rng::Stream;
use crate::model::Vec3;

/// How the walk's polar angle phi is drawn (the paper's eq. 16 says uniform phi).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum WalkAngles {
    /// phi uniform in (-alpha/2, alpha/2), as eq. (16) reads (SPEC 6; the default).
    #[default]
    UniformPhi,
    /// Directions uniform over the spherical cap |phi| <= alpha/2: cos phi uniform in
    /// (cos(alpha/2), 1).
    UniformCone,
}

impl WalkAngles {
    /// The name used in campaign files and the job hash.
    pub fn name(self) -> &'static str {
        match self {
            WalkAngles::UniformPhi => "uniform_phi",
            WalkAngles::UniformCone => "uniform_cone",
        }
    }

    /// Parse a campaign-file name.
    pub fn from_name(s: &str) -> Option<WalkAngles> {
        match s {
            "uniform_phi" => Some(WalkAngles::UniformPhi),
            "uniform_cone" => Some(WalkAngles::UniformCone),
            _ => None,
        }
    }

    /// True for the default (`uniform_phi`).
    pub fn is_default(&self) -> bool {
        *self == WalkAngles::UniformPhi
    }
}

/// Number of walk steps for a tube of arc length `tube_len`: ceil(L / w) + 2, so the chord
/// sum (a lower bound of the spline's arc length) exceeds L by at least two steps and the
/// spline's natural end condition sits beyond the tube's top.
pub fn steps_for(tube_len: f64, w: f64) -> usize {
    (tube_len / w).ceil() as usize + 2
}

/// One step of the walk drawn from `stream` (two uniforms: theta, then phi).
pub fn draw_step(stream: &mut Stream, cone_angle: f64, w: f64, angles: WalkAngles) -> Vec3 {
    let theta = stream.uniform(-std::f64::consts::PI, std::f64::consts::PI);
    let phi = match angles {
        WalkAngles::UniformPhi => stream.uniform(-0.5 * cone_angle, 0.5 * cone_angle),
        // The sign of phi is folded into theta's full circle, so |phi| = acos(u) suffices.
        WalkAngles::UniformCone => {
            crate::detmath::acos(stream.uniform(crate::detmath::cos(0.5 * cone_angle), 1.0))
        }
    };
    Vec3::new(
        w * crate::detmath::cos(theta) * crate::detmath::sin(phi),
        w * crate::detmath::sin(theta) * crate::detmath::sin(phi),
        w * crate::detmath::cos(phi),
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
    angles: WalkAngles,
) {
    points.truncate(keep.max(1));
    while points.len() < n_points {
        let last = *points.last().expect("seed point present");
        points.push(last + draw_step(stream, cone_angle, w, angles));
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
            let d = draw_step(&mut s, alpha, 0.7, WalkAngles::UniformPhi);
            assert!((d.norm() - 0.7).abs() < 1e-14);
            max_angle = max_angle.max(crate::detmath::acos(d.z / d.norm()));
        }
        assert!(max_angle <= 0.5 * alpha + 1e-12);
        // ... and the cone is actually explored (uniform phi reaches near alpha/2).
        assert!(max_angle > 0.49 * alpha);
    }

    #[test]
    fn each_reading_of_the_angles_has_its_own_distribution() {
        // Uniform phi: E|phi| = alpha/4. Uniform over the cap: E cos(phi) = (1 + cos(alpha/2))/2.
        // 20000 draws: standard errors ~0.002 rad and ~0.0003, far below the gaps tested.
        let alpha = std::f64::consts::FRAC_PI_2;
        let n = 20000;
        let mean = |angles: WalkAngles, f: &dyn Fn(f64) -> f64| {
            let mut s = Stream::new(5, 1);
            let mut sum = 0.0;
            for _ in 0..n {
                let d = draw_step(&mut s, alpha, 1.0, angles);
                let phi = crate::detmath::acos(d.z.clamp(-1.0, 1.0));
                assert!(phi <= 0.5 * alpha + 1e-12);
                sum += f(phi);
            }
            sum / n as f64
        };
        let phi_bar = mean(WalkAngles::UniformPhi, &|p| p);
        assert!((phi_bar - alpha / 4.0).abs() < 0.01, "E|phi| = {phi_bar}");
        let cos_bar = mean(WalkAngles::UniformCone, &|p| crate::detmath::cos(p));
        let want = 0.5 * (1.0 + crate::detmath::cos(0.5 * alpha));
        assert!(
            (cos_bar - want).abs() < 0.002,
            "E cos phi = {cos_bar}, want {want}"
        );
        // The cap reading leans further from the axis than the literal one.
        assert!(mean(WalkAngles::UniformCone, &|p| p) > phi_bar + 0.02);
    }
}
