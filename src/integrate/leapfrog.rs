//! Half-step leapfrog (Verlet) for one tube with the inextensibility constraints enforced
//! at position level every step (SHAKE in matrix form, solved per tube by a banded Newton
//! iteration).
//!
//! One step of size h from (q_n, v_{n-1/2}):
//! 1. forces f(q_n) = external (contact, walls, end loads) - B K2 q_n;
//! 2. v* = [(1 - a h / 2) v_{n-1/2} + h M^-1 f] / (1 + a h / 2) (mass-proportional damping a,
//!    centred in time);
//! 3. predictor q* = q_n + h v*; held blocks are put at their prescribed position;
//! 4. projection q_{n+1} = q* - M^-1 G(q_n)^T mu with c(q_{n+1}) = 0, G = dc/dq. Newton on mu
//!    with the matrix J = G(q_n) M^-1 G(q_n)^T (symmetric, positive definite, half-bandwidth
//!    4), factored once per step; iterate until max |c| / L_e <= tol;
//! 5. v_{n+1/2} = (q_{n+1} - q_n) / h, and lambda = 2 mu / h^2 is the multiplier in pN.
//!
//! Mass: HRZ-lumped (diagonal), so J is banded and the projection is O(n) per tube; the
//! measurement behind this choice is in docs/model.md (`turfsim bench mass`).
//! Fixed DOFs have zero inverse mass: the clamped base and held ends keep their position.
//! A clamped end fixes the *direction* of its tangent DOF but leaves its length free (inverse
//! mass restricted to the tangent axis): the length of r' at a node is not physical, it is
//! what the inextensibility constraints make it. Fixing it as well would make the constraint
//! at the clamped node redundant for a straight tube (the linearised constraints then act on
//! u_z' only, a space of dimension 2n + 1 of which the clamp already fixes one value), so J
//! would be singular exactly in the configuration every turf tube starts from.

use super::band::Band;
use crate::model::element::{ElementMatrices, expand, reduce};
use crate::model::tube::{EndBc, Tube, Vec3};

/// Numerical settings of a step, internal units.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct StepConfig {
    /// Time step h, us.
    pub dt: f64,
    /// Mass-proportional damping rate a, 1/us.
    pub damping_rate: f64,
    /// Bending stiffness B, pN um^2.
    pub bending_stiffness: f64,
    /// Mass per length, fg/um.
    pub rho: f64,
    /// Constraint tolerance on max |c_k| / L_e.
    pub tol: f64,
    /// Newton iterations allowed before the step is declared failed.
    pub max_iter: u32,
}

/// End loads on the top node (node n) of one tube.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct EndLoads {
    /// Dead force on the top position, pN.
    pub force: Vec3,
    /// Constant moment vector at the top, pN um (generalised force M x r' on the tangent).
    pub moment: Vec3,
    /// Prescribed top position, used when `tube.top == EndBc::Held`, um.
    pub held_position: Option<Vec3>,
}

/// What one step of one tube did.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct StepStats {
    /// Newton iterations of the projection.
    pub iterations: u32,
    /// Final max |c_k| / L_e.
    pub residual: f64,
}

/// Why a step failed.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum StepError {
    /// Non-finite numbers appeared (time step beyond stability, or a force blew up).
    #[error(
        "non-finite state after the step (NaN or infinity): the time step is probably beyond the stability limit; reduce time_step_us"
    )]
    NonFinite,
    /// The projection did not reach the tolerance.
    #[error(
        "inextensibility projection did not converge: residual {residual:.3e} after {iterations} iterations (tolerance {tol:.1e}); the step moved the tube too far, reduce time_step_us"
    )]
    NoConvergence {
        /// Residual reached.
        residual: f64,
        /// Iterations used.
        iterations: u32,
        /// Tolerance asked for.
        tol: f64,
    },
    /// The constraint Jacobian lost positive definiteness.
    #[error(
        "constraint Jacobian lost positive definiteness at multiplier {0}: the state is degenerate or the step is beyond the stability limit; reduce time_step_us"
    )]
    Singular(usize),
}

/// Scratch memory of one tube's step. Holds no state: a step's result depends only on the
/// tube and the inputs, never on what this contained before.
#[derive(Debug, Clone, Default)]
pub struct TubeWork {
    inv_mass: InvMass,
    /// Per element and local multiplier m: dc_{2e+m}/d(block 2e+k), k over the four blocks.
    grad: Vec<[[Vec3; 4]; 3]>,
    c: Vec<f64>,
    dmu: Vec<f64>,
    mu: Vec<f64>,
    q_old: Vec<Vec3>,
    force: Vec<Vec3>,
    jac: Band<4>,
}

/// Inverse lumped masses of the blocks with the boundary conditions applied: zero for a
/// fixed block, and a rank-one restriction to its axis for the tangent of a clamped end.
#[derive(Debug, Clone, Default)]
pub struct InvMass {
    /// Scalar inverse mass per block (0 = fixed).
    pub w: Vec<f64>,
    /// Blocks whose motion is restricted to an axis (unit vector).
    pub axes: Vec<(usize, Vec3)>,
}

impl InvMass {
    /// Build for a tube.
    pub fn new(tube: &Tube, mats: &ElementMatrices, rho: f64) -> Self {
        let mut m = InvMass::default();
        m.update(tube, mats, rho);
        m
    }

    /// Recompute in place for a tube.
    pub fn update(&mut self, tube: &Tube, mats: &ElementMatrices, rho: f64) {
        let nb = tube.q.len();
        self.w.clear();
        self.w.resize(nb, 0.0);
        self.axes.clear();
        for e in 0..tube.n_elem() {
            for k in 0..4 {
                self.w[2 * e + k] += rho * mats.lumped[k];
            }
        }
        for m in self.w.iter_mut() {
            *m = 1.0 / *m;
        }
        for (bc, pos, tan) in [(tube.base, 0, 1), (tube.top, nb - 2, nb - 1)] {
            match bc {
                EndBc::Free => {}
                EndBc::Clamped => {
                    self.w[pos] = 0.0;
                    self.axes.push((tan, tube.q[tan].normalize()));
                }
                EndBc::Held => self.w[pos] = 0.0,
            }
        }
    }

    /// M^-1 v for block b.
    #[inline(always)]
    pub fn apply(&self, b: usize, v: Vec3) -> Vec3 {
        let w = self.w[b];
        if w == 0.0 {
            return Vec3::zeros();
        }
        for &(ab, n) in &self.axes {
            if ab == b {
                return n * (w * n.dot(&v));
            }
        }
        v * w
    }

    /// Is block b entirely fixed?
    #[inline(always)]
    pub fn fixed(&self, b: usize) -> bool {
        self.w[b] == 0.0
    }
}

/// Add the internal bending force -B K2 a of every element and the end loads to `f`.
pub fn add_internal_forces(
    tube: &Tube,
    mats: &ElementMatrices,
    b_stiff: f64,
    loads: &EndLoads,
    f: &mut [Vec3],
) {
    for e in 0..tube.n_elem() {
        let s = expand(&mats.bending_action(&reduce(&tube.element(e))));
        for i in 0..4 {
            f[2 * e + i] -= s[i] * b_stiff;
        }
    }
    let nb = tube.q.len();
    f[nb - 2] += loads.force;
    f[nb - 1] += loads.moment.cross(&tube.q[nb - 1]);
}

/// Constraint gradients of every element at the tube's current coordinates.
fn constraint_gradients(q: &[Vec3], mats: &ElementMatrices, grad: &mut Vec<[[Vec3; 4]; 3]>) {
    let ne = q.len() / 2 - 1;
    grad.resize(ne, [[Vec3::zeros(); 4]; 3]);
    for (e, g) in grad.iter_mut().enumerate() {
        let b = [q[2 * e + 2] - q[2 * e], q[2 * e + 1], q[2 * e + 3]];
        let gr = mats.constraint_gradients(&b);
        for m in 0..3 {
            g[m] = expand(&gr[m]);
        }
    }
}

/// Constraint values c (2n + 1) at q; returns max |c| / L_e.
fn constraint_values(q: &[Vec3], mats: &ElementMatrices, c: &mut Vec<f64>) -> f64 {
    let ne = q.len() / 2 - 1;
    c.clear();
    c.resize(2 * ne + 1, 0.0);
    for e in 0..ne {
        let b = [q[2 * e + 2] - q[2 * e], q[2 * e + 1], q[2 * e + 3]];
        let ce = mats.constraint_values(&b);
        c[2 * e] += ce[0];
        c[2 * e + 1] += ce[1];
        c[2 * e + 2] += ce[2];
    }
    c.iter().fold(0.0f64, |m, x| m.max(x.abs())) / mats.len
}

/// Assemble J = G M^-1 G^T from the element gradients.
fn assemble_jacobian(grad: &[[[Vec3; 4]; 3]], inv_mass: &InvMass, jac: &mut Band<4>) {
    let ne = grad.len();
    jac.reset(2 * ne + 1);
    // For each node i and each of its two blocks (position k = 0, tangent k = 1), the
    // assembled gradients of the (up to) five constraints 2i-2 ..= 2i+2 that touch it.
    for i in 0..=ne {
        for k in 0..2 {
            let blk = 2 * i + k;
            if inv_mass.fixed(blk) {
                continue;
            }
            let mut g = [Vec3::zeros(); 5];
            let mut present = [false; 5];
            if i > 0 {
                let ge = &grad[i - 1];
                for m in 0..3 {
                    g[m] += ge[m][2 + k];
                    present[m] = true;
                }
            }
            if i < ne {
                let ge = &grad[i];
                for m in 0..3 {
                    g[2 + m] += ge[m][k];
                    present[2 + m] = true;
                }
            }
            for a in 0..5 {
                if !present[a] {
                    continue;
                }
                let wa = inv_mass.apply(blk, g[a]);
                for b in 0..=a {
                    if present[b] {
                        jac.add(2 * i + a - 2, 2 * i + b - 2, wa.dot(&g[b]));
                    }
                }
            }
        }
    }
}

/// Advance one tube by one step. `ext` is the external force on each block (pN on positions,
/// pN um on tangents): contact, walls. Returns the projection statistics.
pub fn advance_tube(
    tube: &mut Tube,
    mats: &ElementMatrices,
    cfg: &StepConfig,
    ext: &[Vec3],
    loads: &EndLoads,
    work: &mut TubeWork,
) -> Result<StepStats, StepError> {
    let nb = tube.q.len();
    let ne = tube.n_elem();
    let h = cfg.dt;
    work.inv_mass.update(tube, mats, cfg.rho);

    // 1. Forces at q_n.
    work.force.clear();
    work.force.extend_from_slice(ext);
    work.force.resize(nb, Vec3::zeros());
    add_internal_forces(tube, mats, cfg.bending_stiffness, loads, &mut work.force);

    // 2.-3. Damped velocity update and predictor.
    let damp = 0.5 * cfg.damping_rate * h;
    let (c1, c2) = ((1.0 - damp) / (1.0 + damp), h / (1.0 + damp));
    work.q_old.clear();
    work.q_old.extend_from_slice(&tube.q);
    let mut finite = true;
    for b in 0..nb {
        // (An axis-restricted block's velocity already lies on its axis.)
        let v = if work.inv_mass.fixed(b) {
            Vec3::zeros()
        } else {
            tube.v[b] * c1 + work.inv_mass.apply(b, work.force[b]) * c2
        };
        finite &= v.iter().all(|x| x.is_finite());
        tube.v[b] = v;
        tube.q[b] += v * h;
    }
    if !finite {
        return Err(StepError::NonFinite);
    }
    if tube.top == EndBc::Held
        && let Some(p) = loads.held_position
    {
        tube.q[nb - 2] = p;
    }

    // 4. Projection.
    constraint_gradients(&work.q_old, mats, &mut work.grad);
    assemble_jacobian(&work.grad, &work.inv_mass, &mut work.jac);
    work.jac.cholesky().map_err(StepError::Singular)?;
    work.mu.clear();
    work.mu.resize(2 * ne + 1, 0.0);
    let mut iterations = 0;
    let mut residual = constraint_values(&tube.q, mats, &mut work.c);
    while !(residual <= cfg.tol) {
        if !residual.is_finite() {
            return Err(StepError::NonFinite);
        }
        if iterations >= cfg.max_iter {
            return Err(StepError::NoConvergence {
                residual,
                iterations,
                tol: cfg.tol,
            });
        }
        work.dmu.clear();
        work.dmu.extend_from_slice(&work.c);
        work.jac.solve(&mut work.dmu);
        for e in 0..ne {
            let g = &work.grad[e];
            let dm = [work.dmu[2 * e], work.dmu[2 * e + 1], work.dmu[2 * e + 2]];
            for k in 0..4 {
                let b = 2 * e + k;
                if !work.inv_mass.fixed(b) {
                    tube.q[b] -= work
                        .inv_mass
                        .apply(b, g[0][k] * dm[0] + g[1][k] * dm[1] + g[2][k] * dm[2]);
                }
            }
        }
        for (m, d) in work.mu.iter_mut().zip(&work.dmu) {
            *m += d;
        }
        iterations += 1;
        residual = constraint_values(&tube.q, mats, &mut work.c);
    }

    // 5. Velocities and multipliers.
    let inv_h = 1.0 / h;
    for b in 0..nb {
        tube.v[b] = (tube.q[b] - work.q_old[b]) * inv_h;
    }
    let s = 2.0 / (h * h);
    tube.lambda.clear();
    tube.lambda.extend(work.mu.iter().map(|m| m * s));
    Ok(StepStats {
        iterations,
        residual,
    })
}

/// Kinetic energy 1/2 sum m |v|^2 with the lumped masses, aJ (velocities at the half step).
pub fn kinetic_energy(tube: &Tube, mats: &ElementMatrices, rho: f64) -> f64 {
    let mut ke = 0.0;
    for e in 0..tube.n_elem() {
        for k in 0..4 {
            ke += 0.5 * rho * mats.lumped[k] * tube.v[2 * e + k].norm_squared();
        }
    }
    ke
}

/// Project the coordinates of a tube onto the constraint manifold (no dynamics), with
/// the lumped mass metric; used to make generated or edited tubes admissible.
pub fn project_to_constraints(
    tube: &mut Tube,
    mats: &ElementMatrices,
    rho: f64,
    tol: f64,
    max_iter: u32,
    work: &mut TubeWork,
) -> Result<StepStats, StepError> {
    work.inv_mass.update(tube, mats, rho);
    let ne = tube.n_elem();
    let mut iterations = 0;
    let mut residual = constraint_values(&tube.q, mats, &mut work.c);
    while !(residual <= tol) {
        if !residual.is_finite() {
            return Err(StepError::NonFinite);
        }
        if iterations >= max_iter {
            return Err(StepError::NoConvergence {
                residual,
                iterations,
                tol,
            });
        }
        // Full Newton: gradients at the current iterate.
        constraint_gradients(&tube.q, mats, &mut work.grad);
        assemble_jacobian(&work.grad, &work.inv_mass, &mut work.jac);
        work.jac.cholesky().map_err(StepError::Singular)?;
        work.dmu.clear();
        work.dmu.extend_from_slice(&work.c);
        work.jac.solve(&mut work.dmu);
        for e in 0..ne {
            let g = &work.grad[e];
            for k in 0..4 {
                let b = 2 * e + k;
                tube.q[b] -= work.inv_mass.apply(
                    b,
                    g[0][k] * work.dmu[2 * e]
                        + g[1][k] * work.dmu[2 * e + 1]
                        + g[2][k] * work.dmu[2 * e + 2],
                );
            }
        }
        iterations += 1;
        residual = constraint_values(&tube.q, mats, &mut work.c);
    }
    Ok(StepStats {
        iterations,
        residual,
    })
}
