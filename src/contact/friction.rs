//! Model 6's implicit friction (docs/contact.md, "Friction at the end of the step").
//!
//! The explicit law (models 1-5) applies `-mu P_m g(|v_s|) v_s` from the lagged half-step
//! velocity: at 2 ps one step's impulse is ~1,400x the regularisation speed, so contacts
//! chatter and loaded contacts creep. Here friction is an impulse per contact and step,
//! solved by backward Euler on the law at the end-of-step slip, after the inextensibility
//! projection:
//!
//! 1. The contact evaluation at q_n applies each contact's friction of the last step as a
//!    force (the warm start: `mu P_m psi`, psi the [`FrictionMemory`] ratio projected on
//!    the current tangent plane) together with the Lennard-Jones force. The tubes then take
//!    their step (kick, predictor, projection) with it: p_prev = dt mu P_m psi is in the
//!    end-of-step velocities, through the projection.
//! 2. [`FrictionPairs::solve`] (one Jacobi sweep over the contacts, in parallel, in a fixed
//!    order): per contact the end-of-step slip s_0 (tangential relative velocity of node A
//!    and the point t of chord B), the free slip s_f = s_0 - w p_prev, the new impulse p from
//!    w p = -(|s_f| - x) s_f / |s_f| with x the root of x + w dt mu P_m phi(x) = |s_f|
//!    ([`FrictionLaw::implicit_slip`]), and the change dp = p - p_prev applied to A and,
//!    split (1 - t, t), against B's nodes. w is a bound on the contact's mobility from the
//!    lumped node masses: w_A + ((1 - t) sqrt(w_s) + t sqrt(w_{s+1}))^2, each node's inverse
//!    mass multiplied by the number of contacts that touch it (mass splitting: the sweep
//!    then never overshoots a node shared by several contacts; the constraints only lower
//!    the true mobility, M^-1 - M^-1 G^T J^-1 G M^-1 <= M^-1).
//! 3. The tubes apply dp as velocity changes M^-1 dp and project again
//!    ([`crate::integrate::apply_impulses`]), so the step ends on the constraints with the
//!    corrected slip: a correction made before the projection would be undone by it.
//!
//! Each step thus contracts the slip error by 1 - W/w (W the true, constrained mobility of
//! the contact's sliding mode, at most w), and the warm start carries the converged impulse
//! on, so a stuck contact's slip decays over steps to the law's creep, and a loaded contact
//! creeps as fast as the continuous law says, at any step. With beta = 0 the law is
//! Coulomb's (exact stick).

use rayon::prelude::*;

use super::law::FrictionLaw;
use crate::model::{FrictionMemory, Vec3};

/// One node-to-chord contact with friction, recorded by the contact evaluation at q_n.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FrictionPair {
    /// Global index of node A.
    pub node: u32,
    /// Global index of the first node of segment B.
    pub seg: u32,
    /// Position of the closest point along B's chord, 0..1.
    pub t: f64,
    /// Unit normal from B's closest point to A.
    pub dir: Vec3,
    /// Pseudo-normal force P_m, pN.
    pub pm: f64,
    /// The friction force on A applied in this step's kick (the warm start), pN.
    pub warm: Vec3,
}

/// What one contact's friction did in a step.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct PairOutcome {
    /// Change of the impulse on A, fg um/us.
    pub dp: Vec3,
    /// The new friction force on A over mu P_m (dimensionless).
    pub ratio: Vec3,
    /// The slip speed the law solve expects at the end of the step, um/us.
    pub slip: f64,
    /// The slip speed before the sweep (after the first projection), um/us.
    pub before: f64,
    /// The mobility the sweep used, 1/fg.
    pub w: f64,
}

/// The friction contacts of one step and their outcomes.
#[derive(Debug, Clone, Default)]
pub struct FrictionPairs {
    /// The contacts, sorted by (node, seg).
    pub pairs: Vec<FrictionPair>,
    /// The outcome of each, after [`FrictionPairs::solve`].
    pub outcomes: Vec<PairOutcome>,
    /// Contacts touching each global node (as A or as an end of B).
    count: Vec<u32>,
}

/// Pairs per parallel task of the sweep.
const PAIR_CHUNK: usize = 512;

/// The warm start of contact (node, seg) from the last step's memory (sorted by (node,
/// seg)), for its current unit normal `dir` and friction scale mu P_m (pN): the last
/// step's friction force on the current tangent plane, scaled down where it exceeds its
/// last ratio to mu P_m at the current P_m (a contact that separates lets go).
pub fn warm_start(memory: &[FrictionMemory], node: u32, seg: u32, dir: Vec3, mu_pm: f64) -> Vec3 {
    let Ok(i) = memory.binary_search_by(|m| (m.node, m.seg).cmp(&(node, seg))) else {
        return Vec3::zeros();
    };
    let f = Vec3::from(memory[i].force);
    let ft = f - dir * f.dot(&dir);
    let bound = memory[i].ratio * mu_pm;
    let n = ft.norm();
    if n > bound { ft * (bound / n) } else { ft }
}

impl FrictionPairs {
    /// One Jacobi sweep of the backward-Euler friction law over the contacts (see the
    /// module text): `vel` the end-of-step velocity and `inv_mass` the scalar inverse
    /// lumped mass (0 when fixed) of each global node, `dt` the step (us). Fills
    /// `outcomes`. Thread-independent: every contact's outcome depends only on its inputs.
    pub fn solve(&mut self, law: &FrictionLaw, vel: &[Vec3], inv_mass: &[f64], dt: f64) {
        let n = vel.len();
        self.count.clear();
        self.count.resize(n, 0);
        for p in &self.pairs {
            self.count[p.node as usize] += 1;
            self.count[p.seg as usize] += 1;
            self.count[p.seg as usize + 1] += 1;
        }
        let count = &self.count;
        self.outcomes
            .resize(self.pairs.len(), PairOutcome::default());
        self.pairs
            .par_chunks(PAIR_CHUNK)
            .zip(self.outcomes.par_chunks_mut(PAIR_CHUNK))
            .for_each(|(pairs, outs)| {
                for (p, o) in pairs.iter().zip(outs.iter_mut()) {
                    *o = solve_pair(p, law, vel, inv_mass, count, dt);
                }
            });
    }

    /// Scatter the impulse changes onto the nodes, in the contacts' order (fixed):
    /// `imp[g]` += dp on A, -(1 - t) dp and -t dp on B's nodes. `imp` has one entry per
    /// global node and is not cleared.
    pub fn scatter(&self, imp: &mut [Vec3]) {
        for (p, o) in self.pairs.iter().zip(&self.outcomes) {
            let s = p.seg as usize;
            let d1 = o.dp * p.t;
            imp[p.node as usize] += o.dp;
            imp[s] -= o.dp - d1;
            imp[s + 1] -= d1;
        }
    }

    /// Make each contact's new impulse the one already applied (`warm`), for a further
    /// sweep in the same step.
    pub fn carry_over(&mut self, mu: f64) {
        for (p, o) in self.pairs.iter_mut().zip(&self.outcomes) {
            p.warm = o.ratio * (mu * p.pm);
        }
    }

    /// The friction memory of the step (every contact with a nonzero pseudo-normal force),
    /// sorted by (node, seg), after [`FrictionPairs::carry_over`] (the applied force is
    /// then each contact's `warm`).
    pub fn memory(&self) -> Vec<FrictionMemory> {
        self.pairs
            .iter()
            .zip(&self.outcomes)
            .filter(|(p, _)| p.pm > 0.0)
            .map(|(p, o)| FrictionMemory {
                node: p.node,
                seg: p.seg,
                force: [p.warm.x, p.warm.y, p.warm.z],
                ratio: o.ratio.norm(),
            })
            .collect()
    }

    /// The tangential slip speed of every contact at the velocities `vel` (um/us): the
    /// relative velocity of A and the point t of chord B, normal part removed.
    pub fn slips(&self, vel: &[Vec3]) -> Vec<f64> {
        self.slip_vectors(vel).iter().map(|s| s.norm()).collect()
    }

    /// The tangential slip velocity of every contact at the velocities `vel`, um/us.
    pub fn slip_vectors(&self, vel: &[Vec3]) -> Vec<Vec3> {
        self.pairs.iter().map(|p| slip_of(p, vel)).collect()
    }
}

/// Tangential relative velocity of a contact's A against B's point t.
#[inline]
fn slip_of(p: &FrictionPair, vel: &[Vec3]) -> Vec3 {
    let s = p.seg as usize;
    let vb = vel[s] * (1.0 - p.t) + vel[s + 1] * p.t;
    let vr = vel[p.node as usize] - vb;
    vr - p.dir * vr.dot(&p.dir)
}

fn solve_pair(
    p: &FrictionPair,
    law: &FrictionLaw,
    vel: &[Vec3],
    inv_mass: &[f64],
    count: &[u32],
    dt: f64,
) -> PairOutcome {
    let (g, s, t) = (p.node as usize, p.seg as usize, p.t);
    let c = dt * law.mu * p.pm;
    // Node g's share, and B's point t: its two nodes may move as one (through the
    // constraints), so the bound ((1 - t) sqrt(w_s) + t sqrt(w_{s+1}))^2, not the sum of
    // squares (which holds only for independent nodes and is up to 2x smaller at t = 1/2).
    let wn = |k: usize| inv_mass[k] * count[k] as f64;
    let wb = (1.0 - t) * wn(s).sqrt() + t * wn(s + 1).sqrt();
    let w = wn(g) + wb * wb;
    let s0 = slip_of(p, vel);
    if !(c > 0.0) || !(w > 0.0) {
        return PairOutcome {
            dp: -p.warm * dt,
            ..Default::default()
        };
    }
    let p_prev = p.warm * dt;
    let s_free = s0 - p_prev * w;
    let free = s_free.norm();
    let x = law.implicit_slip(free, w * c);
    let p_new = if free > 0.0 {
        s_free * (-(free - x) / (w * free))
    } else {
        Vec3::zeros()
    };
    PairOutcome {
        dp: p_new - p_prev,
        ratio: p_new / c,
        slip: x,
        before: s0.norm(),
        w,
    }
}
