//! Turf statistics of paper section 4.1 / SPEC 7, except connectivity (contact module):
//! tortuosity K, line density l, mean height, mass density.
//!
//! Definitions (all on the Hermite centre lines, coordinates in um):
//! - length of a tube: L_t = int |r'| ds over its elements (equal to n l to within the
//!   constraint tolerance); total length L = sum of L_t;
//! - tortuosity (paper eq. 17): K = (1/L) sum_t int |kappa| dŝ with the curvature
//!   kappa = |r' x r''| / |r'|^3 and the true arc element dŝ = |r'| ds, so the integrand is
//!   |r' x r''| / |r'|^2; 8-point Gauss-Legendre on 2 halves of every element (the integrand
//!   is smooth inside an element unless kappa passes through zero);
//! - mean height H: mean over tubes of the top node's height above the base, z_n - z_0
//!   (the height the punch meets; chosen over the maximum z along the tube, which is also
//!   reported as `max_height_um`);
//! - line density l = L / (A H), A the cell area (1/um^2); vertical straight tubes give
//!   l = rho_S;
//! - mass density rho_m = rho l (fg/um^3), also in g/cm^3 via [`crate::model::units`].

use serde::{Deserialize, Serialize};

use crate::model::units::density_to_g_per_cm3;
use crate::model::{Scene, Tube};
use crate::numerics::gauss8;

/// Geometric statistics of a turf.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct TurfStats {
    /// Number of tubes.
    pub n_tubes: usize,
    /// Total centre-line length L, um.
    pub total_length_um: f64,
    /// Tortuosity (mean absolute curvature) K, 1/um.
    pub tortuosity_per_um: f64,
    /// Mean over tubes of the top node's height above its base, um.
    pub mean_height_um: f64,
    /// Highest point of any node, um.
    pub max_height_um: f64,
    /// Line density l = L / (cell area x mean height), 1/um^2.
    pub line_density_per_um2: f64,
    /// Mass density rho l, fg/um^3 (= kg/m^3).
    pub mass_density_fg_per_um3: f64,
    /// Mass density, g/cm^3.
    pub mass_density_g_per_cm3: f64,
}

/// Length int |r'| ds and curvature integral int |kappa| dŝ of one element, um and rad.
pub fn element_length_and_curvature(tube: &Tube, e: usize) -> (f64, f64) {
    let l = tube.elem_len;
    let len = l * gauss8(|xi| tube.eval(e, xi).1.norm(), 0.0, 1.0, 2);
    let curv = l * gauss8(
        |xi| {
            let (_, r1, r2) = tube.eval(e, xi);
            r1.cross(&r2).norm() / r1.norm_squared()
        },
        0.0,
        1.0,
        2,
    );
    (len, curv)
}

/// Length (um) and curvature integral int |kappa| dŝ (rad) of one tube.
pub fn tube_length_and_curvature(tube: &Tube) -> (f64, f64) {
    (0..tube.n_elem())
        .map(|e| element_length_and_curvature(tube, e))
        .fold((0.0, 0.0), |(a, b), (x, y)| (a + x, b + y))
}

/// Statistics of a scene (tubes in index order, so the sums have a fixed order).
pub fn turf_stats(scene: &Scene) -> TurfStats {
    let mut total = 0.0;
    let mut curv = 0.0;
    let mut height = 0.0;
    let mut max_h = f64::NEG_INFINITY;
    for t in &scene.tubes {
        let (l, c) = tube_length_and_curvature(t);
        total += l;
        curv += c;
        height += t.pos(t.n_nodes() - 1).z - t.pos(0).z;
        for k in 0..t.n_nodes() {
            max_h = max_h.max(t.pos(k).z);
        }
    }
    let n = scene.tubes.len();
    let mean_h = height / n as f64;
    let line = total / (scene.cell_area() * mean_h);
    let mass = scene.params.mass_per_length_fg_per_um * line;
    TurfStats {
        n_tubes: n,
        total_length_um: total,
        tortuosity_per_um: curv / total,
        mean_height_um: mean_h,
        max_height_um: max_h,
        line_density_per_um2: line,
        mass_density_fg_per_um3: mass,
        mass_density_g_per_cm3: density_to_g_per_cm3(mass),
    }
}
