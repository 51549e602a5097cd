//! Inverse lumped masses of a tube's blocks with the boundary conditions applied, shared
//! by the leapfrog step (src/integrate/leapfrog.rs) and the projection's AVX2 sweeps
//! (src/integrate/lanes.rs); a module of its own so that neither of those imports the other.

use crate::model::Vec3;
use crate::model::element::ElementMatrices;
use crate::model::tube::{EndBc, Tube};

/// Inverse lumped masses of the blocks with the boundary conditions applied: zero for a
/// fixed block, and a rank-one restriction to its axis for the tangent of a clamped end and
/// for the position of an end stuck to the punch (axis z: no slip in x, y).
#[derive(Debug, Clone, Default)]
pub struct InvMass {
    /// Scalar inverse mass per block (0 = fixed).
    pub w: Vec<f64>,
    /// Lumped mass per block (boundary conditions not applied), for the kinetic energy.
    pub m: Vec<f64>,
    /// Blocks whose motion is restricted to an axis (unit vector).
    pub axes: Vec<(usize, Vec3)>,
    /// `w` with the axis-restricted blocks zeroed (they are applied from `axes`).
    pub(super) w_free: Vec<f64>,
    /// What `w` was computed for: (blocks, element length bits, rho bits, top mass factor
    /// bits, base, top).
    key: Option<(usize, u64, u64, u64, EndBc, EndBc)>,
}

impl InvMass {
    /// Build for a tube (`top_factor`: see `StepConfig::top_mass_factor` in leapfrog.rs).
    pub fn new(tube: &Tube, mats: &ElementMatrices, rho: f64, top_factor: f64) -> Self {
        let mut m = InvMass::default();
        m.update(tube, mats, rho, top_factor);
        m
    }

    /// Recompute in place for a tube.
    /// The scalar masses depend only on the element length, rho and the boundary
    /// conditions and are cached; the clamp axes are recomputed from the state every time
    /// (so a restored state gives the same bits as an uninterrupted run).
    pub fn update(&mut self, tube: &Tube, mats: &ElementMatrices, rho: f64, top_factor: f64) {
        let nb = tube.q.len();
        let key = (
            nb,
            mats.len.to_bits(),
            rho.to_bits(),
            top_factor.to_bits(),
            tube.base,
            tube.top,
        );
        if self.key != Some(key) {
            self.m.clear();
            self.m.resize(nb, 0.0);
            for e in 0..tube.n_elem() {
                for k in 0..4 {
                    self.m[2 * e + k] += rho * mats.lumped[k];
                }
            }
            self.m[nb - 2] *= top_factor;
            self.w.clear();
            self.w.extend(self.m.iter().map(|m| 1.0 / m));
            for (bc, pos) in [(tube.base, 0), (tube.top, nb - 2)] {
                if matches!(bc, EndBc::Clamped | EndBc::Held) {
                    self.w[pos] = 0.0;
                }
            }
            self.w_free.clone_from(&self.w);
            for (bc, tan) in [(tube.base, 1), (tube.top, nb - 1)] {
                if bc == EndBc::Clamped {
                    self.w_free[tan] = 0.0;
                }
            }
            // Only a top end sticks to the punch (a stuck base would need its own gradient
            // branch in `move_along_normals`).
            debug_assert!(tube.base != EndBc::Stuck, "a tube base cannot be stuck");
            if tube.top == EndBc::Stuck {
                self.w_free[nb - 2] = 0.0;
            }
            self.key = Some(key);
        }
        self.axes.clear();
        if tube.top == EndBc::Stuck {
            self.axes.push((nb - 2, Vec3::z()));
        }
        for (bc, tan) in [(tube.base, 1), (tube.top, nb - 1)] {
            if bc == EndBc::Clamped {
                self.axes.push((tan, tube.q[tan].normalize()));
            }
        }
    }

    /// M^-1 v for each v of block b (the block's axis looked up once).
    #[inline(always)]
    pub fn apply<const N: usize>(&self, b: usize, vs: [Vec3; N]) -> [Vec3; N] {
        let w = self.w[b];
        if w == 0.0 {
            return [Vec3::zeros(); N];
        }
        match self.axis(b) {
            Some(n) => vs.map(|v| n * (w * n.dot(&v))),
            None => vs.map(|v| v * w),
        }
    }

    /// The axis of an axis-restricted block.
    #[inline(always)]
    pub fn axis(&self, b: usize) -> Option<Vec3> {
        self.axes.iter().find(|(ab, _)| *ab == b).map(|(_, n)| *n)
    }

    /// Is block b entirely fixed?
    #[inline(always)]
    pub fn fixed(&self, b: usize) -> bool {
        self.w[b] == 0.0
    }
}
