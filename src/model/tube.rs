//! One nanotube: a chain of equal-length elastica elements, as plain data.
//!
//! Layout of the generalised coordinates: `q = [r_0, r'_0, r_1, r'_1, ..., r_n, r'_n]`, one
//! 3-vector ("block") per nodal position and per nodal tangent, so element `e` owns blocks
//! `2e .. 2e + 4` in the order of [`crate::model::element::hermite`]. Multipliers:
//! `lambda = [l_0, l_0.5, l_1, l_1.5, ..., l_n]` (node i at index 2i, mid-node of element e
//! at 2e + 1), so element `e` owns multipliers `2e .. 2e + 3`. Node 0 is the base.
//!
//! Coordinates are unwrapped (never folded into the periodic cell); the contact code applies
//! the minimum image.

use serde::{Deserialize, Serialize};

use super::element::{ElementMatrices, hermite, hermite_d1, hermite_d2, reduce};
use super::vec3::Vec3;

/// Boundary condition at a tube end.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
pub enum EndBc {
    /// Nothing prescribed.
    #[default]
    Free,
    /// Position and tangent fixed.
    Clamped,
    /// Position prescribed (by the stepper's caller: the rigid punch hold kept for
    /// comparison, `punch_stick = "rigid"`); tangent free.
    Held,
    /// Stuck to the punch without slip (the paper's rule, `punch_stick = "lateral"`): x and y
    /// fixed where the end stuck, z free under the LJ wall law (so the end can detach);
    /// tangent free.
    Stuck,
}

impl EndBc {
    /// Held or stuck: the end is attached to the punch.
    pub fn on_punch(self) -> bool {
        matches!(self, EndBc::Held | EndBc::Stuck)
    }
}

/// One tube: state only (positions, velocities, multipliers, boundary conditions).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Tube {
    /// Element length (arc length per element), um.
    pub elem_len: f64,
    /// Generalised coordinates (positions um, tangents dimensionless), 2 (n + 1) blocks.
    pub q: Vec<Vec3>,
    /// Their rates (um/us and 1/us), at the last half step of the leapfrog.
    pub v: Vec<Vec3>,
    /// Lagrange multipliers lambda = T - B kappa^2 at the 2n + 1 multiplier nodes, pN.
    pub lambda: Vec<f64>,
    /// Condition at node 0.
    pub base: EndBc,
    /// Condition at node n.
    pub top: EndBc,
}

impl Tube {
    /// A straight tube of `n_elem` elements of length `elem_len` from `base` along `dir`.
    pub fn straight(base: Vec3, dir: Vec3, n_elem: usize, elem_len: f64) -> Tube {
        assert!(n_elem >= 1, "a tube needs at least one element");
        let t = dir.normalize();
        let mut q = Vec::with_capacity(2 * (n_elem + 1));
        for i in 0..=n_elem {
            q.push(base + t * (i as f64 * elem_len));
            q.push(t);
        }
        Tube {
            elem_len,
            v: vec![Vec3::zeros(); q.len()],
            q,
            lambda: vec![0.0; 2 * n_elem + 1],
            base: EndBc::Clamped,
            top: EndBc::Free,
        }
    }

    /// Number of elements.
    pub fn n_elem(&self) -> usize {
        self.q.len() / 2 - 1
    }

    /// Number of nodes (n_elem + 1).
    pub fn n_nodes(&self) -> usize {
        self.q.len() / 2
    }

    /// Arc length, um.
    pub fn length(&self) -> f64 {
        self.elem_len * self.n_elem() as f64
    }

    /// Position of node i, um.
    pub fn pos(&self, i: usize) -> Vec3 {
        self.q[2 * i]
    }

    /// Tangent of node i.
    pub fn tan(&self, i: usize) -> Vec3 {
        self.q[2 * i + 1]
    }

    /// The four blocks of element e, [r_e, r'_e, r_e+1, r'_e+1].
    pub fn element(&self, e: usize) -> [Vec3; 4] {
        let b = 2 * e;
        [self.q[b], self.q[b + 1], self.q[b + 2], self.q[b + 3]]
    }

    /// Centre line of element e at xi in [0, 1]: (r, r', r'').
    pub fn eval(&self, e: usize, xi: f64) -> (Vec3, Vec3, Vec3) {
        let a = self.element(e);
        let l = self.elem_len;
        let (n, d1, d2) = (hermite(xi, l), hermite_d1(xi, l), hermite_d2(xi, l));
        let mut r = Vec3::zeros();
        let mut r1 = Vec3::zeros();
        let mut r2 = Vec3::zeros();
        for k in 0..4 {
            r += a[k] * n[k];
            r1 += a[k] * d1[k];
            r2 += a[k] * d2[k];
        }
        (r, r1, r2)
    }

    /// Bending energy B/2 int r''.r'' ds, aJ (pN um).
    pub fn bending_energy(&self, mats: &ElementMatrices, b_stiff: f64) -> f64 {
        let mut u = 0.0;
        for e in 0..self.n_elem() {
            let b = reduce(&self.element(e));
            let kb = mats.bending_action(&b);
            u += b[0].dot(&kb[0]) + b[1].dot(&kb[1]) + b[2].dot(&kb[2]);
        }
        0.5 * b_stiff * u
    }

    /// Constraint values c_k = sum over elements int Q_k (r'.r' - 1) ds, um, 2n + 1 of them.
    pub fn constraints(&self, mats: &ElementMatrices, out: &mut Vec<f64>) {
        out.clear();
        out.resize(2 * self.n_elem() + 1, 0.0);
        for e in 0..self.n_elem() {
            let c = mats.constraint_values(&reduce(&self.element(e)));
            for m in 0..3 {
                out[2 * e + m] += c[m];
            }
        }
    }

    /// Worst constraint residual max_k |c_k| / L_element (dimensionless).
    pub fn max_constraint_residual(&self, mats: &ElementMatrices) -> f64 {
        let mut c = Vec::new();
        self.constraints(mats, &mut c);
        c.iter().fold(0.0f64, |m, x| m.max(x.abs())) / mats.len
    }

    /// Lumped (HRZ) mass of every block, fg for positions and fg um^2 for tangents.
    pub fn block_masses(&self, mats: &ElementMatrices, rho: f64) -> Vec<f64> {
        let mut m = vec![0.0; self.q.len()];
        for e in 0..self.n_elem() {
            for k in 0..4 {
                m[2 * e + k] += rho * mats.lumped[k];
            }
        }
        m
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn straight_tube_is_admissible_and_unbent() {
        let t = Tube::straight(Vec3::new(0.1, 0.2, 0.0), Vec3::new(0.0, 1.0, 1.0), 7, 0.1);
        let m = ElementMatrices::new(0.1);
        assert_eq!(t.n_elem(), 7);
        assert!(t.max_constraint_residual(&m) < 1e-14);
        // The quadratic form sums terms of size B |b|^2 K2 ~ B / L per element that cancel
        // exactly for a straight tube; round-off is ~1e-16 of that scale.
        assert!(t.bending_energy(&m, 1650.0).abs() < 1e-12 * 1650.0 * 7.0 / 0.1);
        let (r, r1, r2) = t.eval(3, 0.5);
        let expect = Vec3::new(0.1, 0.2, 0.0) + Vec3::new(0.0, 1.0, 1.0).normalize() * 0.35;
        assert!((r - expect).norm() < 1e-14);
        assert!((r1.norm() - 1.0).abs() < 1e-14 && r2.norm() < 1e-12);
        let mass: f64 = t.block_masses(&m, 0.186).iter().step_by(2).sum();
        assert!((mass - 0.186 * 0.7).abs() < 1e-14);
    }

    #[test]
    fn arc_bending_energy_converges_to_b_kappa2_l_over_2() {
        // A quarter circle of radius R sampled exactly at the nodes (positions and unit
        // tangents): the Hermite interpolant's bending energy tends to B L / (2 R^2).
        let radius = 1.0;
        let n = 16;
        let total = std::f64::consts::FRAC_PI_2 * radius;
        let le = total / n as f64;
        let mut q = Vec::new();
        for i in 0..=n {
            let th = i as f64 * le / radius;
            q.push(Vec3::new(
                radius * (1.0 - crate::detmath::cos(th)),
                0.0,
                radius * crate::detmath::sin(th),
            ));
            q.push(Vec3::new(
                crate::detmath::sin(th),
                0.0,
                crate::detmath::cos(th),
            ));
        }
        let t = Tube {
            elem_len: le,
            v: vec![Vec3::zeros(); q.len()],
            q,
            lambda: vec![0.0; 2 * n + 1],
            base: EndBc::Clamped,
            top: EndBc::Free,
        };
        let m = ElementMatrices::new(le);
        let u = t.bending_energy(&m, 2.0);
        assert!((u - total).abs() / total < 1e-3, "{u} vs {total}");
    }
}
