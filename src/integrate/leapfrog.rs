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

use super::band::Band4;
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

impl StepConfig {
    /// The step settings of a parameter set (50 projection iterations allowed).
    pub fn from_params(p: &crate::model::ModelParams) -> Self {
        StepConfig {
            dt: p.time_step_us,
            damping_rate: p.damping_rate_per_us,
            bending_stiffness: p.bending_stiffness_pn_um2,
            rho: p.mass_per_length_fg_per_um,
            tol: p.constraint_tol,
            max_iter: 50,
        }
    }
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
    /// Force the tube exerts on its base support (node 0 position held or clamped): the
    /// sum of every force on that node's position block, constraint force included, pN.
    pub base_force: Vec3,
    /// Force the tube exerts on its top support (node n held or clamped), pN.
    pub top_force: Vec3,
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
    /// Reduced constraint gradients per element (padded: entry e + 1 is element e, entries
    /// 0 and n + 1 are zero): `grad[e + 1][m][i]` = dc_{2e+m} / d b_i, b = [chord, t0, t1].
    grad: Vec<[[Vec3; 3]; 3]>,
    /// Per block, the assembled gradients of the five constraints 2i-2 ..= 2i+2 of its node,
    /// scaled by M^-1/2 (so J = sum_b h_b h_b^T and M^-1 G^T = sqrt(w) h), as [xyz][a].
    h: Vec<[[f64; 5]; 3]>,
    c: Vec<f64>,
    /// Multiplier increments, padded by two zeros on each side.
    dmu: Vec<f64>,
    mu: Vec<f64>,
    q_old: Vec<Vec3>,
    force: Vec<Vec3>,
    jac: Band4,
}

/// Inverse lumped masses of the blocks with the boundary conditions applied: zero for a
/// fixed block, and a rank-one restriction to its axis for the tangent of a clamped end.
#[derive(Debug, Clone, Default)]
pub struct InvMass {
    /// Scalar inverse mass per block (0 = fixed).
    pub w: Vec<f64>,
    /// Its square root.
    pub sw: Vec<f64>,
    /// Blocks whose motion is restricted to an axis (unit vector).
    pub axes: Vec<(usize, Vec3)>,
    /// What `w` was computed for: (blocks, element length bits, rho bits, base, top).
    key: Option<(usize, u64, u64, EndBc, EndBc)>,
}

impl InvMass {
    /// Build for a tube.
    pub fn new(tube: &Tube, mats: &ElementMatrices, rho: f64) -> Self {
        let mut m = InvMass::default();
        m.update(tube, mats, rho);
        m
    }

    /// Recompute in place for a tube.
    /// The scalar masses depend only on the element length, rho and the boundary
    /// conditions and are cached; the clamp axes are recomputed from the state every time
    /// (so a restored state gives the same bits as an uninterrupted run).
    pub fn update(&mut self, tube: &Tube, mats: &ElementMatrices, rho: f64) {
        let nb = tube.q.len();
        let key = (nb, mats.len.to_bits(), rho.to_bits(), tube.base, tube.top);
        if self.key != Some(key) {
            self.w.clear();
            self.w.resize(nb, 0.0);
            for e in 0..tube.n_elem() {
                for k in 0..4 {
                    self.w[2 * e + k] += rho * mats.lumped[k];
                }
            }
            for m in self.w.iter_mut() {
                *m = 1.0 / *m;
            }
            for (bc, pos) in [(tube.base, 0), (tube.top, nb - 2)] {
                if bc != EndBc::Free {
                    self.w[pos] = 0.0;
                }
            }
            self.sw = self.w.iter().map(|w| w.sqrt()).collect();
            self.key = Some(key);
        }
        self.axes.clear();
        for (bc, tan) in [(tube.base, 1), (tube.top, nb - 1)] {
            if bc == EndBc::Clamped {
                self.axes.push((tan, tube.q[tan].normalize()));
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

/// Reduced constraint gradients of every element at `q` (padded, see [`TubeWork`]).
fn constraint_gradients(q: &[Vec3], mats: &ElementMatrices, grad: &mut Vec<[[Vec3; 3]; 3]>) {
    let ne = q.len() / 2 - 1;
    grad.clear();
    grad.resize(ne + 2, [[Vec3::zeros(); 3]; 3]);
    for e in 0..ne {
        let b = [q[2 * e + 2] - q[2 * e], q[2 * e + 1], q[2 * e + 3]];
        grad[e + 1] = mats.constraint_gradients(&b);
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

/// Assemble J = G M^-1 G^T from the element gradients in `work.grad` and factor it.
///
/// Node i's position block is touched by the constraints 2i-2 ..= 2i+2: those of element
/// i-1 through its chord (+g[m][0]) and those of element i (-g[m][0]); its tangent block by
/// element i-1's end tangent (g[m][2]) and element i's start tangent (g[m][1]).
fn assemble_jacobian(work: &mut TubeWork) -> Result<(), StepError> {
    let ne = work.grad.len() - 2;
    let nb = 2 * (ne + 1);
    work.jac.reset(2 * ne + 1);
    // h and sw are fully rewritten for every free block and never read for fixed ones.
    work.h.resize(nb, [[0.0; 5]; 3]);
    let TubeWork {
        grad,
        h,
        inv_mass,
        jac,
        ..
    } = work;
    for i in 0..=ne {
        let gl = &grad[i];
        let gr = &grad[i + 1];
        let gp = [
            gl[0][0],
            gl[1][0],
            gl[2][0] - gr[0][0],
            -gr[1][0],
            -gr[2][0],
        ];
        let gt = [gl[0][2], gl[1][2], gl[2][2] + gr[0][1], gr[1][1], gr[2][1]];
        for (k, g) in [(0, gp), (1, gt)] {
            let blk = 2 * i + k;
            let s = inv_mass.sw[blk];
            if s == 0.0 {
                continue;
            }
            let mut hh = [[0.0; 5]; 3];
            match inv_mass.axis(blk) {
                Some(n) => {
                    for a in 0..5 {
                        let p = n * (s * n.dot(&g[a]));
                        hh[0][a] = p.x;
                        hh[1][a] = p.y;
                        hh[2][a] = p.z;
                    }
                }
                None => {
                    for a in 0..5 {
                        hh[0][a] = g[a].x * s;
                        hh[1][a] = g[a].y * s;
                        hh[2][a] = g[a].z * s;
                    }
                }
            }
            h[blk] = hh;
            // Padded row of constraint 2i-2+a is 2i-2+a+HW = 2i+2+a; its lower band holds
            // the distances 0..=a to the entries 2i+2+b, b <= a.
            for a in 0..5 {
                let row = jac.row_mut(2 * i + 2 + a);
                for b in 0..=a {
                    row[a - b] += hh[0][a] * hh[0][b] + hh[1][a] * hh[1][b] + hh[2][a] * hh[2][b];
                }
            }
        }
    }
    jac.factor().map_err(StepError::Singular)
}

/// One Newton update of the projection: solve J dmu = c and move q by -M^-1 G^T dmu.
fn projection_update(q: &mut [Vec3], work: &mut TubeWork) {
    let nc = work.c.len();
    work.dmu.clear();
    work.dmu.resize(nc + 4, 0.0);
    work.dmu[2..nc + 2].copy_from_slice(&work.c);
    work.jac.solve(&mut work.dmu[2..nc + 2]);
    let ne = (nc - 1) / 2;
    for i in 0..=ne {
        // dmu index of constraint 2i-2+a is 2i+a (padding of two).
        let d = &work.dmu[2 * i..2 * i + 5];
        for k in 0..2 {
            let blk = 2 * i + k;
            let s = work.inv_mass.sw[blk];
            if s == 0.0 {
                continue;
            }
            let hh = &work.h[blk];
            let mut step = [0.0; 3];
            for (x, hx) in step.iter_mut().zip(hh) {
                *x = hx[0] * d[0] + hx[1] * d[1] + hx[2] * d[2] + hx[3] * d[3] + hx[4] * d[4];
            }
            q[blk] -= Vec3::new(step[0], step[1], step[2]) * s;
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
    assemble_jacobian(work)?;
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
        projection_update(&mut tube.q, work);
        for (m, d) in work.mu.iter_mut().zip(&work.dmu[2..]) {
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
    // Support forces: the constraint force on a position block is -(1/h^2) sum mu_k dc_k/dr;
    // node 0 enters element 0's chord with -g[m][0], node n element n-1's with +g[m][0].
    let inv_h2 = 1.0 / (h * h);
    let mut base_force = Vec3::zeros();
    let mut top_force = Vec3::zeros();
    if tube.base != EndBc::Free {
        let g = &work.grad[1];
        // dc/dr_0 = -g: constraint force = -(1/h^2) sum mu (-g).
        let fc = (g[0][0] * work.mu[0] + g[1][0] * work.mu[1] + g[2][0] * work.mu[2]) * inv_h2;
        base_force = work.force[0] + fc;
    }
    if tube.top != EndBc::Free {
        let g = &work.grad[ne];
        let k = 2 * ne - 2;
        // dc/dr_n = +g: constraint force = -(1/h^2) sum mu g.
        let fc =
            -(g[0][0] * work.mu[k] + g[1][0] * work.mu[k + 1] + g[2][0] * work.mu[k + 2]) * inv_h2;
        top_force = work.force[nb - 2] + fc;
    }
    Ok(StepStats {
        iterations,
        residual,
        base_force,
        top_force,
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
        assemble_jacobian(work)?;
        projection_update(&mut tube.q, work);
        iterations += 1;
        residual = constraint_values(&tube.q, mats, &mut work.c);
    }
    Ok(StepStats {
        iterations,
        residual,
        ..Default::default()
    })
}
