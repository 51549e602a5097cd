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
//!    from zero, with the matrix
//!    J = G M^-1 G^T (symmetric, positive definite, half-bandwidth 4) factored at q_n every
//!    `jacobian_refresh` steps and reused in between (see [`advance_tube`]); iterate until
//!    max |c| / L_e <= tol;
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
use super::lanes::{self, LaneWork};
use super::mass::InvMass;
use crate::model::Vec3;
use crate::model::element::ElementMatrices;
use crate::model::tube::{EndBc, Tube};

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
    /// Steps between refactorisations of the projection matrix J (1 = every step); see
    /// [`advance_tube`].
    pub jacobian_refresh: u64,
    /// Lumped mass of the top node's position block as a multiple of its HRZ value
    /// (`ModelParams::top_mass_factor`; 1 = plain HRZ).
    pub top_mass_factor: f64,
    /// Keep the step's buffers after the projection for a second part,
    /// [`apply_impulses`] (model 6's implicit friction; see [`advance_tube`]). False from
    /// [`StepConfig::from_params`]; the scene engine sets it.
    pub keep_for_impulses: bool,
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
            jacobian_refresh: p.jacobian_refresh_steps,
            top_mass_factor: p.top_mass_factor,
            keep_for_impulses: false,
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
    /// Force the tube exerts on its top support (node n held or clamped), pN; for a stuck
    /// end only its x, y part is a support force (z is free).
    pub top_force: Vec3,
    /// Bending energy at q_n (the configuration the forces were evaluated at), aJ.
    pub bending_energy: f64,
    /// Kinetic energy at the new half-step velocities v_{n+1/2}, aJ.
    pub kinetic_energy: f64,
}

/// Why a step failed.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum StepError {
    /// Non-finite numbers appeared (time step beyond stability, or a force blew up).
    #[error(
        "non-finite state after the step (NaN or infinity): the step was beyond the stability limit for the forces on this tube; reduce time_step_us, or look for what made a force extreme (a contact pressed below lj_r_min_um is counted in the scene's diagnostics.lj_capped; a generated turf with sharp bends)"
    )]
    NonFinite,
    /// The projection did not reach the tolerance.
    #[error(
        "inextensibility projection did not converge: residual {residual:.3e} after {iterations} iterations (tolerance {tol:.1e}); the step moved the tube too far: reduce time_step_us, or look for an extreme force on it (diagnostics.lj_capped counts contacts below lj_r_min_um)"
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
        "constraint Jacobian lost positive definiteness at multiplier {0}: the tube's shape is degenerate there (a vanishing tangent, an element folded on itself), from a step beyond the stability limit (reduce time_step_us) or from the input geometry"
    )]
    Singular(usize),
}

/// Scratch memory of one tube's step. Its only state is the factor of the projection matrix
/// J between refreshes (see [`advance_tube`]): a step's result depends on the tube, the
/// inputs, and the configuration at the last refresh.
#[derive(Debug, Clone, Default)]
pub struct TubeWork {
    inv_mass: InvMass,
    /// Reduced constraint gradients per element at the last refactorisation (padded: entry
    /// e + 1 is element e, entries 0 and n + 1 are zero): `grad[e + 1][m][i]` =
    /// dc_{2e+m} / d b_i, b = [chord, t0, t1]. Only J's assembly reads them.
    grad: Vec<[[Vec3; 3]; 3]>,
    c: Vec<f64>,
    /// Multiplier increments, padded by two zeros on each side.
    dmu: Vec<f64>,
    mu: Vec<f64>,
    q_old: Vec<Vec3>,
    force: Vec<Vec3>,
    jac: Band4,
    /// `jac` holds a factor of J for this tube's size and boundary conditions.
    jac_key: Option<(usize, EndBc, EndBc)>,
    /// Refactorisations done (for statistics and tests).
    pub refactorisations: u64,
    /// Keep to the scalar sweeps even where the AVX2 ones run (same bits; for tests and
    /// benchmarks).
    scalar_only: bool,
    /// What the first part of a step kept for [`apply_impulses`].
    kept: Option<Kept>,
    /// The step buffers are this work's own, kept from step to step (steps with a second
    /// part, [`apply_impulses`]: their two parts may run on different threads, so the
    /// thread pools of [`StepBuffers`] would drain on one thread and grow on the other).
    owns_buffers: bool,
    /// The lane copy of this tube's projections in the passes of a step
    /// ([`apply_impulses_together`]), kept from one pass to the next: the direction
    /// configuration and the inverse masses do not change within a step, and between two
    /// passes only the position blocks an impulse moved do, so only those are copied
    /// again. Owned by the tube (not the thread's scratch) because the passes of one step
    /// may run on different threads.
    resident: LaneWork,
    /// `resident` holds this step's configuration as `tube.q` does (set by a pass that
    /// keeps the step open, cleared at the start of every step and wherever the copy may
    /// differ).
    resident_valid: bool,
    /// The chord gradients of the elements next to each impulse block of this step's
    /// passes answered to first order ([`linear_impulse_response_together`]), at the
    /// tube's current configuration and at q_n; valid while `linear_valid` (cleared at the
    /// start of every step and by every pass that moves the tube).
    linear: Vec<LinearBlock>,
    linear_valid: bool,
}

/// One impulse block's share of [`linear_impulse_response_together`]: the chord gradients
/// g\[m\]\[0\] of the element before node `b / 2` and of the one after it (zero where
/// there is none), at the current configuration (`at_q`) and at q_n (`at_old`).
#[derive(Debug, Clone, Copy)]
struct LinearBlock {
    b: usize,
    at_q: [[Vec3; 3]; 2],
    at_old: [[Vec3; 3]; 2],
}

/// The first part of a step kept for the second ([`apply_impulses`]).
#[derive(Debug, Clone, Copy)]
struct Kept {
    begun: Begun,
    iterations: u32,
    /// A pass that kept the step open moved the tube and finished only the velocities of
    /// its impulses' blocks ([`apply_impulses_together`]): the last pass finishes the rest.
    stale: bool,
}

/// The buffers of [`TubeWork`] that live within one step only, kept between steps in a
/// pool of each thread rather than in every tube's work: a thread steps at most a group of
/// tubes at once, so the scene's per-step working set in the cache no longer grows with
/// per-tube copies of them.
#[derive(Debug, Default)]
struct StepBuffers {
    c: Vec<f64>,
    dmu: Vec<f64>,
    mu: Vec<f64>,
    q_old: Vec<Vec3>,
    force: Vec<Vec3>,
}

thread_local! {
    static STEP_BUFFERS: std::cell::RefCell<Vec<StepBuffers>> =
        const { std::cell::RefCell::new(Vec::new()) };
}

impl TubeWork {
    /// Take this step's buffers from the thread's pool (every buffer is refilled before it
    /// is read, so which buffers a step gets does not matter).
    fn borrow_buffers(&mut self) {
        if self.owns_buffers {
            return;
        }
        let b = STEP_BUFFERS
            .with(|p| p.borrow_mut().pop())
            .unwrap_or_default();
        (self.c, self.dmu, self.mu, self.q_old, self.force) = (b.c, b.dmu, b.mu, b.q_old, b.force);
    }

    /// Hand the step's buffers back to the thread's pool.
    fn return_buffers(&mut self) {
        self.owns_buffers = false;
        let b = StepBuffers {
            c: std::mem::take(&mut self.c),
            dmu: std::mem::take(&mut self.dmu),
            mu: std::mem::take(&mut self.mu),
            q_old: std::mem::take(&mut self.q_old),
            force: std::mem::take(&mut self.force),
        };
        STEP_BUFFERS.with(|p| p.borrow_mut().push(b));
    }
}

impl TubeWork {
    /// Forget the factor of J: the next step refactors whatever it is told.
    pub fn invalidate(&mut self) {
        self.jac_key = None;
    }

    /// Use the scalar sweeps of the projection even on a CPU where the AVX2 ones run
    /// ([`super::lanes`]): the same bits, for comparisons.
    pub fn set_scalar_only(&mut self, on: bool) {
        self.scalar_only = on;
    }

    /// Does the projection run the AVX2 sweeps?
    pub fn uses_lanes(&self) -> bool {
        !self.scalar_only && lanes::enabled()
    }

    /// Hand back what the first part of a step kept, without a second part.
    pub fn release(&mut self) {
        self.resident_valid = false;
        self.linear_valid = false;
        if self.kept.take().is_some() {
            self.owns_buffers = true;
        }
    }

    /// The inverse masses of the last step's blocks (boundary conditions applied).
    pub fn inv_mass(&self) -> &InvMass {
        &self.inv_mass
    }

    /// Hand the step's buffers back, or keep them and the step's first part for
    /// [`apply_impulses`] when `cfg.keep_for_impulses` and the step succeeded.
    fn end_first_part(&mut self, cfg: &StepConfig, kept: Option<Kept>) {
        match kept {
            Some(k) if cfg.keep_for_impulses => self.kept = Some(k),
            _ => {
                self.kept = None;
                self.return_buffers();
            }
        }
    }
}

/// Add the internal bending force -B K2 a of every element and the end loads to `f`.
///
/// Returns the bending energy 1/2 B sum_e b_e . K2r b_e at q, aJ (from the same products,
/// so it costs three dot products per element).
pub fn add_internal_forces(
    tube: &Tube,
    mats: &ElementMatrices,
    b_stiff: f64,
    loads: &EndLoads,
    f: &mut [Vec3],
) -> f64 {
    let k = &mats.k2r;
    let mut energy = 0.0;
    // -B K2r, in the reduced basis [chord, t0, t1] spread onto [r0, t0, r1, t1].
    let mut tail = [Vec3::zeros(); 2];
    let nb = tube.q.len();
    for (e, blk) in tube.q.windows(4).step_by(2).enumerate() {
        let (d, t0, t1) = (blk[2] - blk[0], blk[1], blk[3]);
        let s0 = (d * k[0][0] + t0 * k[0][1] + t1 * k[0][2]) * b_stiff;
        let s1 = (d * k[1][0] + t0 * k[1][1] + t1 * k[1][2]) * b_stiff;
        let s2 = (d * k[2][0] + t0 * k[2][1] + t1 * k[2][2]) * b_stiff;
        energy += d.dot(&s0) + t0.dot(&s1) + t1.dot(&s2);
        // Blocks 2e and 2e + 1 are complete after this element (element e - 1 left its
        // share in `tail`).
        f[2 * e] += tail[0] + s0;
        f[2 * e + 1] += tail[1] - s1;
        tail = [-s0, -s2];
    }
    f[nb - 2] += tail[0] + loads.force;
    f[nb - 1] += tail[1] + loads.moment.cross(&tube.q[nb - 1]);
    0.5 * energy
}

/// The six distinct entries [00, 11, 22, 2 01, 2 02, 2 12] of k1r\[m\], m = 0, 1, 2: c_m =
/// sum_ij k1r\[m\]\[i\]\[j\] b_i.b_j - qint\[m\] from the six distinct dot products.
fn value_coefs(mats: &ElementMatrices) -> [[f64; 6]; 3] {
    mats.k1r.map(|k| {
        [
            k[0][0],
            k[1][1],
            k[2][2],
            2.0 * k[0][1],
            2.0 * k[0][2],
            2.0 * k[1][2],
        ]
    })
}

/// The six distinct entries [00, 11, 22, 01, 02, 12] of 2 k1r\[m\] (doubling is exact): the
/// gradients g\[m\]\[i\] = 2 sum_j k1r\[m\]\[i\]\[j\] b_j.
fn move_coefs(mats: &ElementMatrices) -> [[f64; 6]; 3] {
    mats.k1r.map(|km| {
        [
            2.0 * km[0][0],
            2.0 * km[1][1],
            2.0 * km[2][2],
            2.0 * km[0][1],
            2.0 * km[0][2],
            2.0 * km[1][2],
        ]
    })
}

/// Constraint values c (2n + 1) at q; returns max |c| / L_e (NaN if any value is not
/// finite).
fn constraint_values(q: &[Vec3], mats: &ElementMatrices, c: &mut Vec<f64>) -> f64 {
    let ne = q.len() / 2 - 1;
    c.resize(2 * ne + 1, 0.0);
    let qi = &mats.qint;
    let [k0, k1, k2] = value_coefs(mats);
    let form = |k: &[f64; 6], d: &[f64; 6]| {
        k[0] * d[0] + k[1] * d[1] + k[2] * d[2] + k[3] * d[3] + k[4] * d[4] + k[5] * d[5]
    };
    let mut tail = 0.0;
    // max |c| as bits: the bit patterns of non-negative doubles order like the numbers, and
    // those of infinity and NaN lie above every finite one, so one integer maximum finds
    // both the largest value and any non-finite one (and needs no float dependency chain).
    let mut max = 0u64;
    // |t|^2 at node e, shared by elements e - 1 and e.
    let mut tt0 = q[1].dot(&q[1]);
    for (cc, blk) in c.chunks_exact_mut(2).zip(q.windows(4).step_by(2)) {
        let (d, t0, t1) = (blk[2] - blk[0], blk[1], blk[3]);
        let tt1 = t1.dot(&t1);
        let dots = [d.dot(&d), tt0, tt1, d.dot(&t0), d.dot(&t1), t0.dot(&t1)];
        tt0 = tt1;
        cc[0] = tail + (form(&k0, &dots) - qi[0]);
        cc[1] = form(&k1, &dots) - qi[1];
        tail = form(&k2, &dots) - qi[2];
        max = max.max(cc[0].abs().to_bits()).max(cc[1].abs().to_bits());
    }
    c[2 * ne] = tail;
    max = max.max(tail.abs().to_bits());
    let max = f64::from_bits(max);
    if !max.is_finite() {
        return f64::NAN;
    }
    max / mats.len
}

/// The gradients of the five constraints 2i-2 ..= 2i+2 with respect to node i's position
/// and tangent blocks, from the padded element gradients.
///
/// Node i's position block is touched by the constraints of element i-1 through its chord
/// (+g\[m\]\[0\]) and those of element i (-g\[m\]\[0\]); its tangent block by element i-1's end
/// tangent (g\[m\]\[2\]) and element i's start tangent (g\[m\]\[1\]).
#[inline(always)]
fn node_gradients(gl: &[[Vec3; 3]; 3], gr: &[[Vec3; 3]; 3]) -> [[Vec3; 5]; 2] {
    [
        [
            gl[0][0],
            gl[1][0],
            gl[2][0] - gr[0][0],
            -gr[1][0],
            -gr[2][0],
        ],
        [gl[0][2], gl[1][2], gl[2][2] + gr[0][1], gr[1][1], gr[2][1]],
    ]
}

/// The element gradients at `q` into `work.grad` (padded, see [`TubeWork`]).
fn gradients(q: &[Vec3], mats: &ElementMatrices, work: &mut TubeWork) {
    let ne = q.len() / 2 - 1;
    let grad = &mut work.grad;
    if grad.len() != ne + 2 {
        grad.clear();
        grad.resize(ne + 2, [[Vec3::zeros(); 3]; 3]);
    }
    for (g, blk) in grad[1..=ne].iter_mut().zip(q.windows(4).step_by(2)) {
        *g = mats.constraint_gradients(&[blk[2] - blk[0], blk[1], blk[3]]);
    }
}

/// Assemble J = G M^-1 G^T = sum_b g_b (M^-1 g_b)^T at `q` (the gradients go to
/// `work.grad`), and factor it.
fn refactor(q: &[Vec3], mats: &ElementMatrices, work: &mut TubeWork) -> Result<(), StepError> {
    assemble(q, mats, work);
    work.jac.factor().map_err(StepError::Singular)
}

/// Assemble J = G M^-1 G^T at `q` into `work.jac` (the gradients go to `work.grad`), not
/// yet factored.
fn assemble(q: &[Vec3], mats: &ElementMatrices, work: &mut TubeWork) {
    gradients(q, mats, work);
    let ne = work.grad.len() - 2;
    work.jac.reset(2 * ne + 1);
    let TubeWork {
        grad,
        inv_mass,
        jac,
        ..
    } = work;
    for i in 0..=ne {
        let g = node_gradients(&grad[i], &grad[i + 1]);
        for (k, gk) in g.iter().enumerate() {
            let blk = 2 * i + k;
            if inv_mass.fixed(blk) {
                continue;
            }
            let hw = inv_mass.apply(blk, *gk);
            // Padded row of constraint 2i-2+a is 2i-2+a+HW = 2i+2+a; its lower band holds
            // the distances 0..=a to the entries 2i+2+b, b <= a.
            for a in 0..5 {
                let row = jac.row_mut(2 * i + 2 + a);
                for b in 0..=a {
                    row[a - b] += gk[a].dot(&hw[b]);
                }
            }
        }
    }
    work.refactorisations += 1;
}

/// One Newton update of the projection: solve J dmu = c and move q by -M^-1 G(q_dir)^T dmu.
fn projection_update(q: &mut [Vec3], q_dir: &[Vec3], mats: &ElementMatrices, work: &mut TubeWork) {
    solve_increment(work);
    move_along_normals(q, q_dir, mats, &work.inv_mass, &work.dmu);
}

/// The multiplier increment dmu = J^-1 c into `work.dmu` (padded by two zeros on each
/// side).
fn solve_increment(work: &mut TubeWork) {
    let nc = work.c.len();
    work.dmu.resize(nc + 4, 0.0);
    // The padding stays zero whatever the buffer held before (pooled, `StepBuffers`).
    work.dmu[..2].fill(0.0);
    work.dmu[nc + 2..].fill(0.0);
    work.dmu[2..nc + 2].copy_from_slice(&work.c);
    work.jac.solve(&mut work.dmu[2..nc + 2]);
}

/// q -= M^-1 G(q_dir)^T d, for multipliers `d` padded by two zeros on each side (the entry
/// of constraint k is d[k + 2]); fixed blocks do not move.
///
/// Matrix-free: the gradients are linear in the reduced DOFs b (g\[m\]\[i\] = 2 sum_j
/// k1r\[m\]\[i\]\[j\] b_j), so element e's share of G^T d in the reduced basis is S b with the
/// symmetric S = 2 sum_m d_{2e+m} k1r\[m\]: 18 multiply-adds for S and 27 for S b, and no
/// gradient array to fill and read back.
fn move_along_normals(
    q: &mut [Vec3],
    q_dir: &[Vec3],
    mats: &ElementMatrices,
    inv_mass: &InvMass,
    d: &[f64],
) {
    let nb = q.len();
    let k = move_coefs(mats);
    // G^T d on blocks 2e + 2 and 2e + 3 from element e, completed by element e + 1.
    let mut tail = [Vec3::zeros(); 2];
    // The full G^T d of the tangent blocks 1 and nb - 1 (the clamp axes apply to them).
    let mut first_tangent = None;
    let (q_head, q_last) = q.split_at_mut(nb - 2);
    let (w_head, w_last) = inv_mass.w_free.split_at(nb - 2);
    for (((qq, ww), blk), dd) in q_head
        .chunks_exact_mut(2)
        .zip(w_head.chunks_exact(2))
        .zip(q_dir.windows(4).step_by(2))
        .zip(d[2..].windows(3).step_by(2))
    {
        let (b0, b1, b2) = (blk[2] - blk[0], blk[1], blk[3]);
        let s = |j: usize| k[0][j] * dd[0] + k[1][j] * dd[1] + k[2][j] * dd[2];
        let (s00, s11, s22, s01, s02, s12) = (s(0), s(1), s(2), s(3), s(4), s(5));
        let r0 = b0 * s00 + b1 * s01 + b2 * s02;
        let r1 = b0 * s01 + b1 * s11 + b2 * s12;
        let r2 = b0 * s02 + b1 * s12 + b2 * s22;
        // Reduced [on chord, on t0, on t1] spread onto [r0, t0, r1, t1] = [-r0, r1, r0, r2].
        let g0 = tail[0] - r0;
        let g1 = tail[1] + r1;
        qq[0] -= g0 * ww[0];
        qq[1] -= g1 * ww[1];
        first_tangent.get_or_insert(g1);
        tail = [r0, r2];
    }
    q_last[0] -= tail[0] * w_last[0];
    q_last[1] -= tail[1] * w_last[1];
    for &(b, _) in &inv_mass.axes {
        let g = if b == 1 {
            first_tangent.unwrap_or_default()
        } else if b == nb - 2 {
            tail[0]
        } else {
            tail[1]
        };
        q[b] -= inv_mass.apply(b, [g])[0];
    }
}

/// Predictor positions q* = q_n + h v* (velocities v* already in `tube.v`), with a held
/// top block put at its prescribed position.
fn predict(tube: &mut Tube, q_old: &[Vec3], h: f64, loads: &EndLoads) {
    for ((q, qo), v) in tube.q.iter_mut().zip(q_old).zip(&tube.v) {
        *q = qo + v * h;
    }
    if tube.top == EndBc::Held
        && let Some(p) = loads.held_position
    {
        let nb = tube.q.len();
        tube.q[nb - 2] = p;
    }
}

/// Newton iteration of the projection from the predictor in `tube.q`, accumulating the
/// multiplier in `work.mu`, with the factor in `work.jac`. `fresh`: that factor is J at this
/// step's configuration (iteration limit `cfg.max_iter`), else an older one (limit
/// [`STALE_MAX_ITER`]). Returns (iterations, residual), or the iterations spent and why it
/// failed.
fn project(
    tube: &mut Tube,
    mats: &ElementMatrices,
    cfg: &StepConfig,
    work: &mut TubeWork,
    fresh: bool,
) -> Result<(u32, f64), (u32, StepError)> {
    let q_dir = std::mem::take(&mut work.q_old);
    let r = project_along(tube, &q_dir, mats, cfg, work, fresh);
    work.q_old = q_dir;
    r
}

/// [`project`] with the projection direction M^-1 G(q_dir)^T.
fn project_along(
    tube: &mut Tube,
    q_dir: &[Vec3],
    mats: &ElementMatrices,
    cfg: &StepConfig,
    work: &mut TubeWork,
    fresh: bool,
) -> Result<(u32, f64), (u32, StepError)> {
    let max_iter = if fresh {
        cfg.max_iter
    } else {
        cfg.max_iter.min(STALE_MAX_ITER)
    };
    work.mu.clear();
    work.mu.resize(2 * tube.n_elem() + 1, 0.0);
    if work.uses_lanes() {
        let mut lw = lanes::take_scratch();
        lw.load(&tube.q, q_dir, &work.inv_mass.w_free);
        let (kv, km) = (value_coefs(mats), move_coefs(mats));
        let r = newton(
            &mut lw,
            work,
            cfg.tol,
            max_iter,
            |lw, w| lw.values(&kv, &mats.qint, &mut w.c) / mats.len,
            |lw, w| {
                solve_increment(w);
                lw.move_along_normals(&km, &w.inv_mass, &w.dmu);
            },
        );
        lw.store(&mut tube.q);
        lanes::give_back(lw);
        return r;
    }
    newton(
        &mut tube.q,
        work,
        cfg.tol,
        max_iter,
        |q, w| constraint_values(q, mats, &mut w.c),
        |q, w| {
            solve_increment(w);
            move_along_normals(q, q_dir, mats, &w.inv_mass, &w.dmu);
        },
    )
}

/// The Newton loop of the projection on a configuration `q` (node blocks, or their
/// copy by component): `values` fills `work.c` and returns max |c| / L_e, `update` solves
/// for `work.dmu` and moves `q`; the increments accumulate into `work.mu`.
fn newton<Q: ?Sized>(
    q: &mut Q,
    work: &mut TubeWork,
    tol: f64,
    max_iter: u32,
    mut values: impl FnMut(&Q, &mut TubeWork) -> f64,
    mut update: impl FnMut(&mut Q, &mut TubeWork),
) -> Result<(u32, f64), (u32, StepError)> {
    let mut iterations = 0;
    let mut residual = values(q, work);
    loop {
        if let Some(outcome) = newton_outcome(residual, iterations, max_iter, tol) {
            return outcome;
        }
        update(q, work);
        for (m, d) in work.mu.iter_mut().zip(&work.dmu[2..]) {
            *m += d;
        }
        iterations += 1;
        residual = values(q, work);
    }
}

/// The projection's stopping rule after `iterations` Newton updates with max |c| / L_e =
/// `residual`: converged, failed (not finite, or out of iterations), or None to go on.
fn newton_outcome(residual: f64, iterations: u32, max_iter: u32, tol: f64) -> Option<Projected> {
    if residual <= tol {
        Some(Ok((iterations, residual)))
    } else if !residual.is_finite() {
        Some(Err((iterations, StepError::NonFinite)))
    } else if iterations >= max_iter {
        let e = StepError::NoConvergence {
            residual,
            iterations,
            tol,
        };
        Some(Err((iterations, e)))
    } else {
        None
    }
}

/// Refactor J at `work.q_old` and record the factor's key.
fn refactor_at_old(
    mats: &ElementMatrices,
    work: &mut TubeWork,
    key: Option<(usize, EndBc, EndBc)>,
) -> Result<(), StepError> {
    work.jac_key = None;
    let q_old = std::mem::take(&mut work.q_old);
    let r = refactor(&q_old, mats, work);
    work.q_old = q_old;
    r?;
    work.jac_key = key;
    Ok(())
}

/// Velocity components below this bound in magnitude (um/us) cannot make the sum of a
/// tube's 3 * 2^16 or fewer components overflow (2^18 * 1e300 < f64::MAX).
const VELOCITY_SUM_SAFE: f64 = 1e300;

/// Newton iterations a step may spend with a J factored at an earlier step before it
/// refactors J at the current configuration and starts the projection again.
const STALE_MAX_ITER: u32 = 4;

/// Advance one tube by one step. `ext` is the external force on each block (pN on positions,
/// pN um on tangents): contact, walls. Returns the projection statistics.
///
/// `step` is the index of this step in its stage. The projection matrix J is refactored at
/// the current configuration when `step` is a multiple of `cfg.jacobian_refresh`, when
/// `work` holds no factor for this tube's size and boundary conditions, and when the
/// projection with the older factor has not converged in `STALE_MAX_ITER` iterations
/// (the step then restarts from its predictor). Between refreshes the Newton iteration
/// uses the older J (a modified Newton method: the same converged state to the tolerance,
/// reached in a few more iterations at most); the projection direction M^-1 G(q_n)^T is
/// always the current one. All three rules depend only on the trajectory since the last
/// multiple of `cfg.jacobian_refresh`, so a run resumed at such a step repeats the
/// uninterrupted one bit for bit.
pub fn advance_tube(
    tube: &mut Tube,
    mats: &ElementMatrices,
    cfg: &StepConfig,
    ext: &[Vec3],
    loads: &EndLoads,
    work: &mut TubeWork,
    step: u64,
) -> Result<StepStats, StepError> {
    work.borrow_buffers();
    let mut step_with_buffers = || {
        let begun = begin_step(tube, mats, cfg, ext, loads, work, step)?;
        if begun.fresh {
            refactor_at_old(mats, work, begun.key)?;
        }
        let projected = project(tube, mats, cfg, work, begun.fresh);
        let (iterations, residual) = settle(tube, mats, cfg, loads, work, &begun, projected)?;
        let stats = finish_step(tube, mats, cfg, work, &begun, iterations, residual);
        Ok((
            stats,
            Kept {
                begun,
                iterations,
                stale: false,
            },
        ))
    };
    let r = step_with_buffers();
    work.end_first_part(cfg, r.as_ref().ok().map(|(_, k)| *k));
    r.map(|(s, _)| s)
}

/// How [`apply_impulses`] ends a step.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct ImpulseEnd {
    /// Project onto the constraints after the impulses (`friction_projected_passes` >= 1),
    /// so that the step ends on them; otherwise (model 6) the next step's projection
    /// restores them.
    pub project: bool,
    /// Keep the step open for another pass of impulses.
    pub keep: bool,
}

/// The second part of a step whose first part kept its buffers
/// (`cfg.keep_for_impulses`): impulses `imp` (fg um/us, as (position block, impulse), blocks
/// ascending) change the end-of-step velocities of the blocks by M^-1 imp (boundary
/// conditions applied) and the new positions by h M^-1 imp. Without `end.project` (model
/// 6) there is no second projection: the next step's projection restores the constraints,
/// which then hold at the end of the step to within h |M^-1 imp| (`stats.residual` stays
/// the projection's); that projection moves the nodes back along the constraint normals by
/// the off-constraint part of the correction and, since the velocity is the step's
/// displacement over h, reverses that part of the velocity (docs/contact.md, "Ending the
/// step on the constraints"). With `end.project` the positions are projected again along
/// the constraint normals of q_n (the factor of the step, refactored if it does not
/// converge in a few iterations), the multipliers add up, and the step ends on the
/// constraints to the projection's tolerance. The velocities and support forces of `stats`
/// are those of the whole step; the impulse on a block counts in its support force as the
/// force imp / h. With `end.keep` the step stays open for another call, and only the
/// velocities of the blocks listed in `imp` (the contacts' nodes, which the next pass
/// reads), `stats.iterations` and `stats.residual` are brought up to date: the call that
/// ends the step (without `end.keep`) finishes the rest, from the same positions and
/// multipliers, so the step's result is the same bits as finishing it every time. Model
/// 6's implicit friction (docs/contact.md) is the caller. Fails only where the second
/// projection does.
pub fn apply_impulses(
    tube: &mut Tube,
    mats: &ElementMatrices,
    cfg: &StepConfig,
    work: &mut TubeWork,
    imp: &[(usize, Vec3)],
    stats: &mut StepStats,
    end: ImpulseEnd,
) -> Result<(), StepError> {
    let mut one = [ImpulseStep {
        tube,
        mats,
        work,
        imp,
        stats,
    }];
    let mut r = apply_impulses_together(&mut one, cfg, end);
    r.pop().expect("one result per tube")
}

/// One tube's share of a pass of impulses applied with others
/// ([`apply_impulses_together`]).
pub struct ImpulseStep<'a> {
    /// The tube, whose step's first part kept its buffers.
    pub tube: &'a mut Tube,
    /// Its element matrices.
    pub mats: &'a ElementMatrices,
    /// Its scratch.
    pub work: &'a mut TubeWork,
    /// The impulses, fg um/us: (position block, impulse), blocks ascending; blocks not
    /// listed get none.
    pub imp: &'a [(usize, Vec3)],
    /// The step's statistics, updated.
    pub stats: &'a mut StepStats,
}

/// Where a tube stands in a pass of [`apply_impulses_together`].
enum Pass {
    /// The step kept nothing for a second part: nothing to do.
    Idle,
    /// No impulse on the tube in this pass.
    Unmoved(Kept),
    /// Impulses applied: the tube is projected (with `end.project`) and its step finished
    /// again. The multipliers of the step's earlier projections are set aside here.
    Moved(Kept, Vec<f64>),
}

/// [`apply_impulses`] for several tubes, to the same bits tube by tube. Where the AVX2
/// sweeps run, the tubes' projections go in lockstep (in each Newton round the band solves
/// of the tubes still iterating run together, as in [`advance_tubes`]), and each tube's
/// lane copy stays with its work from one pass of a step to the next (`end.keep`): only
/// the position blocks that the impulses moved are copied into it again. Returns each
/// tube's outcome, in order.
pub fn apply_impulses_together(
    group: &mut [ImpulseStep<'_>],
    cfg: &StepConfig,
    end: ImpulseEnd,
) -> Vec<Result<(), StepError>> {
    // 1. The impulses: positions moved by h M^-1 p (the velocity is the step's displacement
    // over h), the support forces' record of the applied force.
    let mut passes: Vec<Pass> = group
        .iter_mut()
        .map(|g| apply_pass_impulses(g, cfg.dt, end))
        .collect();
    // 2. The projections along the normals of q_n with the step's factor of J.
    let projected = if end.project {
        project_moved(group, &passes, cfg)
    } else {
        group.iter().map(|_| None).collect()
    };
    // 3. Each tube's projection made final, the step finished again.
    group
        .iter_mut()
        .zip(passes.iter_mut())
        .zip(projected)
        .map(|((g, pass), projected)| {
            end_pass(g, std::mem::replace(pass, Pass::Idle), projected, cfg, end)
        })
        .collect()
}

/// Step 1 of [`apply_impulses_together`] for one tube: its impulses into its positions
/// (h M^-1 p) and its support-force record; where it stands after.
fn apply_pass_impulses(g: &mut ImpulseStep<'_>, h: f64, end: ImpulseEnd) -> Pass {
    let inv_h = 1.0 / h;
    let Some(mut kept) = g.work.kept.take() else {
        return Pass::Idle;
    };
    let work = &mut *g.work;
    work.owns_buffers = true;
    work.linear_valid = false;
    let nb = g.tube.q.len();
    let patch = end.project && work.resident_valid;
    let mut any = false;
    let mut last = None;
    for &(b, p) in g.imp {
        assert!(
            b % 2 == 0 && b < nb && last.is_none_or(|l| l < b),
            "impulses on position blocks, ascending"
        );
        last = Some(b);
        if p == Vec3::zeros() {
            continue;
        }
        any = true;
        let dv = work.inv_mass.apply(b, [p])[0];
        g.tube.q[b] += dv * h;
        work.force[b] += p * inv_h;
        if patch {
            work.resident.set_position(b / 2, g.tube.q[b]);
        }
    }
    if !any {
        return Pass::Unmoved(kept);
    }
    let top = g.imp.last().filter(|(b, _)| *b == nb - 2);
    kept.begun.top_applied += top.map_or(Vec3::zeros(), |(_, p)| *p) * inv_h;
    // The step's multipliers so far; the pass's projection adds to them.
    let mu = if end.project {
        std::mem::take(&mut work.mu)
    } else {
        Vec::new()
    };
    Pass::Moved(kept, mu)
}

/// Step 2 of [`apply_impulses_together`]: the projections of the moved tubes along the
/// normals of q_n with the step's factor of J, in lockstep where the AVX2 sweeps run;
/// None for a tube not moved.
fn project_moved(
    group: &mut [ImpulseStep<'_>],
    passes: &[Pass],
    cfg: &StepConfig,
) -> Vec<Option<Projected>> {
    let moved = |p: &Pass| matches!(p, Pass::Moved(..));
    let mut projected: Vec<Option<Projected>> = group.iter().map(|_| None).collect();
    if group.iter().all(|g| g.work.uses_lanes()) {
        let mut members: Vec<Member<'_>> = group
            .iter_mut()
            .zip(passes)
            .filter(|(_, p)| moved(p))
            .map(|(g, _)| Member {
                tube: &mut *g.tube,
                mats: g.mats,
                work: &mut *g.work,
                max_iter: cfg.max_iter.min(STALE_MAX_ITER),
                resident: true,
            })
            .collect();
        let mut outcomes = newton_lockstep(&mut members, cfg).into_iter();
        drop(members);
        for (slot, p) in projected.iter_mut().zip(passes) {
            if moved(p) {
                *slot = outcomes.next();
            }
        }
    } else {
        for ((g, p), slot) in group.iter_mut().zip(passes).zip(projected.iter_mut()) {
            if moved(p) {
                *slot = Some(project(g.tube, g.mats, cfg, g.work, false));
            }
        }
    }
    projected
}

/// Step 3 of [`apply_impulses_together`] for one tube: its projection made final (an
/// older factor that did not converge: refactor J at q_n and project again from where it
/// stopped), the multipliers added up, and the step finished again (or, with `end.keep`,
/// only the velocities the next pass reads).
fn end_pass(
    g: &mut ImpulseStep<'_>,
    pass: Pass,
    projected: Option<Projected>,
    cfg: &StepConfig,
    end: ImpulseEnd,
) -> Result<(), StepError> {
    let work = &mut *g.work;
    let mut kept = match pass {
        Pass::Idle => return Ok(()),
        Pass::Unmoved(kept) => kept,
        Pass::Moved(mut kept, mu) => {
            if let Some(projected) = projected {
                let projected = match projected {
                    Ok(r) => Ok(r),
                    Err(_) => {
                        // (A failed lockstep projection left the lane copy marked
                        // stale; this one loads its own.)
                        refactor_at_old(g.mats, work, kept.begun.key)?;
                        project(g.tube, g.mats, cfg, work, true)
                    }
                };
                let (it, res) = projected.map_err(|(_, e)| e)?;
                for (m, o) in work.mu.iter_mut().zip(&mu) {
                    *m += o;
                }
                kept.iterations += it;
                g.stats.iterations = kept.iterations;
                g.stats.residual = res;
            }
            if end.keep {
                // Another pass follows: it reads the velocities of the contacts' nodes
                // only (the blocks listed in `imp`), and the last pass finishes the step
                // from the same positions and multipliers.
                let inv_h = 1.0 / cfg.dt;
                for &(b, _) in g.imp {
                    g.tube.v[b] = (g.tube.q[b] - work.q_old[b]) * inv_h;
                }
            }
            kept.stale = true;
            kept
        }
    };
    if !end.keep && kept.stale {
        let residual = g.stats.residual;
        *g.stats = finish_step(
            g.tube,
            g.mats,
            cfg,
            work,
            &kept.begun,
            kept.iterations,
            residual,
        );
        kept.stale = false;
    }
    if end.keep {
        work.kept = Some(kept);
    } else {
        work.resident_valid = false;
    }
    Ok(())
}

/// One tube's share of a pass answered to first order
/// ([`linear_impulse_response_together`]).
pub struct LinearStep<'a> {
    /// The tube, whose step is open for another pass.
    pub tube: &'a mut Tube,
    /// Its element matrices.
    pub mats: &'a ElementMatrices,
    /// Its scratch.
    pub work: &'a mut TubeWork,
    /// The pass's impulses, fg um/us: (position block, impulse), blocks ascending.
    pub imp: &'a [(usize, Vec3)],
}

/// The chord gradients g\[m\]\[0\] (m = 0, 1, 2) of element `e`'s three constraints at `q`:
/// dc_{2e+m} / d r_{e+1} = g\[m\]\[0\] = -dc_{2e+m} / d r_e.
#[inline]
fn chord_gradients(q: &[Vec3], mats: &ElementMatrices, e: usize) -> [Vec3; 3] {
    let b = [q[2 * e + 2] - q[2 * e], q[2 * e + 1], q[2 * e + 3]];
    mats.k1r
        .map(|k| b[0] * (2.0 * k[0][0]) + b[1] * (2.0 * k[0][1]) + b[2] * (2.0 * k[0][2]))
}

/// A pass of impulses answered to first order, without moving any tube
/// (`friction_linear_passes`; docs/contact.md, "Linear passes"): for each tube of `group`
/// whose step is open ([`apply_impulses_together`] with `end.keep`), the velocities of the
/// blocks listed in its impulses (the contacts' nodes, the only ones the next pass reads)
/// change by the constrained tube's linear response to them,
///
///   dv = M^-1 p - M^-1 G(q_n)^T J^-1 G(q) M^-1 p,
///
/// the first Newton update of the projection that [`apply_impulses_together`] would run
/// after moving the positions by h M^-1 p (q the tube's current, projected configuration,
/// J the step's factor): the sparse right-hand side G(q) M^-1 p from the elements next to
/// the impulses' blocks, one band solve per tube (four tubes together), and G(q_n)^T of the
/// result at the listed blocks only. Positions, multipliers and support forces stay as
/// they are: the caller applies the impulses of such passes later, summed, with those of a
/// projected pass. Deterministic per tube.
pub fn linear_impulse_response_together(group: &mut [LinearStep<'_>]) {
    let mut open = Vec::with_capacity(group.len());
    for g in group.iter_mut() {
        let work = &mut *g.work;
        if work.kept.is_none() || g.imp.iter().all(|(_, p)| *p == Vec3::zeros()) {
            open.push(false);
            continue;
        }
        open.push(true);
        let ne = g.tube.q.len() / 2 - 1;
        if !work.linear_valid
            || !work
                .linear
                .iter()
                .map(|l| l.b)
                .eq(g.imp.iter().map(|i| i.0))
        {
            let (q, q_old) = (&g.tube.q, &work.q_old);
            let both = |q: &[Vec3], i: usize| {
                let none = [Vec3::zeros(); 3];
                [
                    if i >= 1 {
                        chord_gradients(q, g.mats, i - 1)
                    } else {
                        none
                    },
                    if i < ne {
                        chord_gradients(q, g.mats, i)
                    } else {
                        none
                    },
                ]
            };
            work.linear.clear();
            work.linear.extend(g.imp.iter().map(|&(b, _)| LinearBlock {
                b,
                at_q: both(q, b / 2),
                at_old: both(q_old, b / 2),
            }));
            work.linear_valid = true;
        }
        let nc = 2 * ne + 1;
        work.dmu.clear();
        work.dmu.resize(nc + 4, 0.0);
        for (l, &(b, p)) in work.linear.iter().zip(g.imp) {
            let u = work.inv_mass.apply(b, [p])[0];
            if u == Vec3::zeros() {
                continue;
            }
            // Element i - 1 ends at node i (constraints 2i - 2 + m), element i starts there
            // (2i + m); in the padded vector constraint k is entry k + 2.
            let i = b / 2;
            for m in 0..3 {
                work.dmu[2 * i + m] += l.at_q[0][m].dot(&u);
                work.dmu[2 * i + m + 2] -= l.at_q[1][m].dot(&u);
            }
        }
    }
    let mut systems: Vec<(&Band4, &mut [f64])> = group
        .iter_mut()
        .zip(&open)
        .filter(|(_, o)| **o)
        .map(|(g, _)| {
            let w = &mut *g.work;
            let nc = w.dmu.len() - 4;
            (&w.jac, &mut w.dmu[2..nc + 2])
        })
        .collect();
    solve_together(&mut systems);
    drop(systems);
    for (g, _) in group.iter_mut().zip(&open).filter(|(_, o)| **o) {
        let work = &*g.work;
        let x = &work.dmu;
        for (l, &(b, p)) in work.linear.iter().zip(g.imp) {
            // (G(q_n)^T x) on node i's position block.
            let i = b / 2;
            let mut gt = Vec3::zeros();
            for m in 0..3 {
                gt += l.at_old[0][m] * x[2 * i + m];
                gt -= l.at_old[1][m] * x[2 * i + m + 2];
            }
            let [dv] = work.inv_mass.apply(b, [p - gt]);
            g.tube.v[b] += dv;
        }
    }
}

/// One tube's share of a step taken with others ([`advance_tubes`]).
pub struct TubeStep<'a> {
    /// The tube, advanced in place.
    pub tube: &'a mut Tube,
    /// Its element matrices.
    pub mats: &'a ElementMatrices,
    /// External force on each block.
    pub ext: &'a [Vec3],
    /// End loads.
    pub loads: EndLoads,
    /// Its scratch.
    pub work: &'a mut TubeWork,
}

/// Advance several tubes by one step: [`advance_tube`] for each, to the same bits. Where
/// the AVX2 sweeps run ([`super::lanes`]), the refactorisations of J that are due run
/// together ([`super::band::factor_many`]) and the projections' Newton iterations go in
/// lockstep, so that in each round the band solves of the tubes still iterating run
/// together ([`super::band::solve_many`]): their dependency chains overlap. Otherwise each
/// tube is advanced alone.
pub fn advance_tubes(
    group: &mut [TubeStep<'_>],
    cfg: &StepConfig,
    step: u64,
) -> Vec<Result<StepStats, StepError>> {
    if group.len() < 2 || group.iter().any(|g| !g.work.uses_lanes()) {
        return group
            .iter_mut()
            .map(|g| advance_tube(g.tube, g.mats, cfg, g.ext, &g.loads, g.work, step))
            .collect();
    }
    for g in group.iter_mut() {
        g.work.borrow_buffers();
    }
    let mut begun: Vec<Result<Begun, StepError>> = group
        .iter_mut()
        .map(|g| begin_step(g.tube, g.mats, cfg, g.ext, &g.loads, g.work, step))
        .collect();
    refactor_together(group, &mut begun);
    let projected = project_lockstep(group, &begun, cfg);
    let results = group
        .iter_mut()
        .zip(begun)
        .zip(projected)
        .map(|((g, begun), projected)| {
            let begun = begun?;
            let projected = projected.expect("a begun step was projected");
            let (it, res) = settle(g.tube, g.mats, cfg, &g.loads, g.work, &begun, projected)?;
            let stats = finish_step(g.tube, g.mats, cfg, g.work, &begun, it, res);
            Ok((
                stats,
                Kept {
                    begun,
                    iterations: it,
                    stale: false,
                },
            ))
        })
        .collect::<Vec<Result<(StepStats, Kept), StepError>>>();
    group
        .iter_mut()
        .zip(results)
        .map(|(g, r)| {
            g.work.end_first_part(cfg, r.as_ref().ok().map(|(_, k)| *k));
            r.map(|(s, _)| s)
        })
        .collect()
}

/// A projection's outcome: (iterations, residual), or the iterations spent and why it
/// failed.
type Projected = Result<(u32, f64), (u32, StepError)>;

/// [`refactor_at_old`] for the tubes of `group` whose step began with J due: each
/// assembled alone, the factorisations of up to four of one size together
/// ([`super::band::factor_many`]); a tube whose J is not positive definite fails its step.
fn refactor_together(group: &mut [TubeStep<'_>], begun: &mut [Result<Begun, StepError>]) {
    let mut due: Vec<(&mut TubeWork, &mut Result<Begun, StepError>)> = Vec::new();
    for (g, b) in group.iter_mut().zip(begun.iter_mut()) {
        if b.as_ref().is_ok_and(|b| b.fresh) {
            let w = &mut *g.work;
            w.jac_key = None;
            let q_old = std::mem::take(&mut w.q_old);
            assemble(&q_old, g.mats, w);
            w.q_old = q_old;
            due.push((w, b));
        }
    }
    for chunk in due.chunks_mut(4) {
        let n = chunk[0].0.jac.len();
        let results: Vec<Result<(), usize>> = if chunk.iter().any(|(w, _)| w.jac.len() != n) {
            chunk.iter_mut().map(|(w, _)| w.jac.factor()).collect()
        } else {
            use super::band::factor_many;
            match chunk {
                [(a, _), (b, _), (c, _), (d, _)] => {
                    factor_many([&mut a.jac, &mut b.jac, &mut c.jac, &mut d.jac]).to_vec()
                }
                [(a, _), (b, _), (c, _)] => {
                    factor_many([&mut a.jac, &mut b.jac, &mut c.jac]).to_vec()
                }
                [(a, _), (b, _)] => factor_many([&mut a.jac, &mut b.jac]).to_vec(),
                [(a, _)] => vec![a.jac.factor()],
                _ => unreachable!("chunks of one to four"),
            }
        };
        for ((w, b), r) in chunk.iter_mut().zip(results) {
            match r {
                Ok(()) => w.jac_key = b.as_ref().expect("begun").key,
                Err(i) => **b = Err(StepError::Singular(i)),
            }
        }
    }
}

/// The lane path of [`project`] for the tubes of `group` whose step began, in lockstep
/// ([`newton_lockstep`]).
fn project_lockstep(
    group: &mut [TubeStep<'_>],
    begun: &[Result<Begun, StepError>],
    cfg: &StepConfig,
) -> Vec<Option<Projected>> {
    let mut members: Vec<Member<'_>> = group
        .iter_mut()
        .zip(begun)
        .filter_map(|(g, b)| {
            let b = b.as_ref().ok()?;
            Some(Member {
                tube: &mut *g.tube,
                mats: g.mats,
                work: &mut *g.work,
                max_iter: if b.fresh {
                    cfg.max_iter
                } else {
                    cfg.max_iter.min(STALE_MAX_ITER)
                },
                resident: false,
            })
        })
        .collect();
    let mut outcomes = newton_lockstep(&mut members, cfg).into_iter();
    drop(members);
    begun
        .iter()
        .map(|b| {
            b.is_ok()
                .then(|| outcomes.next().expect("one per begun step"))
        })
        .collect()
}

/// One tube of a lockstep projection ([`newton_lockstep`]).
struct Member<'a> {
    tube: &'a mut Tube,
    mats: &'a ElementMatrices,
    work: &'a mut TubeWork,
    max_iter: u32,
    /// The lane copy is the work's own ([`TubeWork::resident`]: loaded unless it holds
    /// `tube.q` already, and left there after), else one from the thread's scratch.
    resident: bool,
}

/// One member's Newton iteration in [`newton_lockstep`].
struct Run {
    lw: LaneWork,
    kv: [[f64; 6]; 3],
    km: [[f64; 6]; 3],
    iterations: u32,
    residual: f64,
    outcome: Option<Projected>,
}

/// The lane path of [`project`] for several tubes in lockstep: each round checks every
/// tube still iterating, solves all of them together, then moves each and evaluates its
/// constraints. Every tube sees exactly the operations of `project` (direction q_old, the
/// work's factor, the iteration limit `max_iter`); each ends with its lanes stored back
/// into `tube.q`. A resident copy is valid afterwards only if the caller says so.
fn newton_lockstep(members: &mut [Member<'_>], cfg: &StepConfig) -> Vec<Projected> {
    let mut runs: Vec<Run> = members
        .iter_mut()
        .map(|m| {
            let w = &mut *m.work;
            w.mu.clear();
            w.mu.resize(2 * m.tube.n_elem() + 1, 0.0);
            let lw = if m.resident {
                let mut lw = std::mem::take(&mut w.resident);
                if !w.resident_valid {
                    lw.load(&m.tube.q, &w.q_old, &w.inv_mass.w_free);
                }
                lw
            } else {
                let mut lw = lanes::take_scratch();
                lw.load(&m.tube.q, &w.q_old, &w.inv_mass.w_free);
                lw
            };
            let kv = value_coefs(m.mats);
            let residual = lw.values(&kv, &m.mats.qint, &mut w.c) / m.mats.len;
            Run {
                lw,
                kv,
                km: move_coefs(m.mats),
                iterations: 0,
                residual,
                outcome: None,
            }
        })
        .collect();
    let mut active = vec![false; members.len()];
    loop {
        for ((r, m), a) in runs.iter_mut().zip(members.iter()).zip(active.iter_mut()) {
            *a = false;
            if r.outcome.is_some() {
                continue;
            }
            r.outcome = newton_outcome(r.residual, r.iterations, m.max_iter, cfg.tol);
            *a = r.outcome.is_none();
        }
        if !active.contains(&true) {
            break;
        }
        let mut systems: Vec<(&Band4, &mut [f64])> = members
            .iter_mut()
            .zip(&active)
            .filter(|(_, a)| **a)
            .map(|(m, _)| {
                let w = &mut *m.work;
                let nc = w.c.len();
                w.dmu.resize(nc + 4, 0.0);
                w.dmu[..2].fill(0.0);
                w.dmu[nc + 2..].fill(0.0);
                w.dmu[2..nc + 2].copy_from_slice(&w.c);
                (&w.jac, &mut w.dmu[2..nc + 2])
            })
            .collect();
        solve_together(&mut systems);
        drop(systems);
        for ((m, r), _) in members
            .iter_mut()
            .zip(&mut runs)
            .zip(&active)
            .filter(|(_, a)| **a)
        {
            let w = &mut *m.work;
            r.lw.move_along_normals(&r.km, &w.inv_mass, &w.dmu);
            for (mu, d) in w.mu.iter_mut().zip(&w.dmu[2..]) {
                *mu += d;
            }
            r.iterations += 1;
            r.residual = r.lw.values(&r.kv, &m.mats.qint, &mut w.c) / m.mats.len;
        }
    }
    members
        .iter_mut()
        .zip(runs)
        .map(|(m, r)| {
            r.lw.store(&mut m.tube.q);
            let outcome = r.outcome.expect("every run ends");
            if m.resident {
                m.work.resident = r.lw;
                m.work.resident_valid = outcome.is_ok();
            } else {
                lanes::give_back(r.lw);
            }
            outcome
        })
        .collect()
}

/// Solve factored systems, up to four of one size at a time together.
fn solve_together(systems: &mut [(&Band4, &mut [f64])]) {
    for chunk in systems.chunks_mut(4) {
        let n = chunk[0].1.len();
        if chunk.iter().any(|(_, x)| x.len() != n) {
            for (m, x) in chunk.iter_mut() {
                m.solve(x);
            }
            continue;
        }
        match chunk {
            [(ma, xa), (mb, xb), (mc, xc), (md, xd)] => super::band::solve_many(
                [*ma, *mb, *mc, *md],
                [&mut **xa, &mut **xb, &mut **xc, &mut **xd],
            ),
            [(ma, xa), (mb, xb), (mc, xc)] => {
                super::band::solve_many([*ma, *mb, *mc], [&mut **xa, &mut **xb, &mut **xc])
            }
            [(ma, xa), (mb, xb)] => super::band::solve_many([*ma, *mb], [&mut **xa, &mut **xb]),
            [(m, x)] => m.solve(x),
            _ => unreachable!("chunks of one to four"),
        }
    }
}

/// What the first part of a step (forces, velocities, predictor, the factor of J) leaves
/// for the rest.
#[derive(Debug, Clone, Copy)]
struct Begun {
    /// The factor of J is this step's (see [`advance_tube`]).
    fresh: bool,
    /// The factor's key.
    key: Option<(usize, EndBc, EndBc)>,
    /// The whole applied force on the top position block, pN.
    top_applied: Vec3,
    /// Bending energy at q_n, aJ.
    bending_energy: f64,
}

/// Steps 1-3 of [`advance_tube`], the predictor, and whether J is due for refactoring.
fn begin_step(
    tube: &mut Tube,
    mats: &ElementMatrices,
    cfg: &StepConfig,
    ext: &[Vec3],
    loads: &EndLoads,
    work: &mut TubeWork,
    step: u64,
) -> Result<Begun, StepError> {
    let nb = tube.q.len();
    let h = cfg.dt;
    work.resident_valid = false;
    work.linear_valid = false;
    work.inv_mass
        .update(tube, mats, cfg.rho, cfg.top_mass_factor);

    // 1. Forces at q_n.
    work.force.clear();
    work.force.extend_from_slice(ext);
    work.force.resize(nb, Vec3::zeros());
    let bending_energy =
        add_internal_forces(tube, mats, cfg.bending_stiffness, loads, &mut work.force);

    // 2.-3. Damped velocity update and predictor.
    let damp = 0.5 * cfg.damping_rate * h;
    let (c1, c2) = ((1.0 - damp) / (1.0 + damp), h / (1.0 + damp));
    work.q_old.clear();
    work.q_old.extend_from_slice(&tube.q);
    // The whole force on the top position block, for its support force (a stuck end's
    // block is axis-restricted just below).
    let top_applied = work.force[nb - 2];
    // Force on an axis-restricted block: its component along the axis (the block's
    // velocity already lies on the axis).
    for &(blk, n) in &work.inv_mass.axes {
        work.force[blk] = n * n.dot(&work.force[blk]);
    }
    // The step fails if the sum of all velocity components is not finite. That sum, a
    // chain of one addition per block, is only needed when a component is beyond
    // VELOCITY_SUM_SAFE (below it, the 3 * 2^16 components of a tube of up to 2^16 blocks
    // cannot add up to an overflow): a flag, free of any chain, says when.
    let mut large = false;
    for ((v, f), w) in tube.v.iter_mut().zip(&work.force).zip(&work.inv_mass.w) {
        *v = *v * c1 + *f * (w * c2);
        large |= !(v.x.abs() < VELOCITY_SUM_SAFE)
            | !(v.y.abs() < VELOCITY_SUM_SAFE)
            | !(v.z.abs() < VELOCITY_SUM_SAFE);
    }
    if large || nb > 1 << 16 {
        let check = tube.v.iter().fold(0.0, |c, v| c + (v.x + v.y + v.z));
        if !check.is_finite() {
            return Err(StepError::NonFinite);
        }
    }
    // Fixed blocks do not move (the end blocks are the only ones that can be).
    for blk in [0, nb - 2] {
        if work.inv_mass.fixed(blk) {
            tube.v[blk] = Vec3::zeros();
        }
    }
    // 4. Projection: the predictor; is the factor of J due?
    predict(tube, &work.q_old, h, loads);
    let key = Some((nb, tube.base, tube.top));
    let fresh = step.is_multiple_of(cfg.jacobian_refresh.max(1)) || work.jac_key != key;
    Ok(Begun {
        fresh,
        key,
        top_applied,
        bending_energy,
    })
}

/// The projection's outcome made final: with an older factor that did not converge,
/// refactor J at this step's configuration and project again from the predictor.
fn settle(
    tube: &mut Tube,
    mats: &ElementMatrices,
    cfg: &StepConfig,
    loads: &EndLoads,
    work: &mut TubeWork,
    begun: &Begun,
    projected: Result<(u32, f64), (u32, StepError)>,
) -> Result<(u32, f64), StepError> {
    match projected {
        Ok(r) => Ok(r),
        Err((spent, _)) if !begun.fresh => {
            // The older factor is too far from the current J: refactor and start again.
            predict(tube, &work.q_old, cfg.dt, loads);
            refactor_at_old(mats, work, begun.key)?;
            let (it, res) = project(tube, mats, cfg, work, true).map_err(|(_, e)| e)?;
            Ok((it + spent, res))
        }
        Err((_, e)) => Err(e),
    }
}

/// Step 5 of [`advance_tube`]: velocities, multipliers, support forces.
fn finish_step(
    tube: &mut Tube,
    mats: &ElementMatrices,
    cfg: &StepConfig,
    work: &mut TubeWork,
    begun: &Begun,
    iterations: u32,
    residual: f64,
) -> StepStats {
    let nb = tube.q.len();
    let ne = tube.n_elem();
    let h = cfg.dt;
    let (top_applied, bending_energy) = (begun.top_applied, begun.bending_energy);
    // 5. Velocities and multipliers.
    let inv_h = 1.0 / h;
    let mut ke2 = 0.0;
    for b in 0..nb {
        tube.v[b] = (tube.q[b] - work.q_old[b]) * inv_h;
        ke2 += work.inv_mass.m[b] * tube.v[b].norm_squared();
    }
    let s = 2.0 / (h * h);
    tube.lambda.clear();
    tube.lambda.extend(work.mu.iter().map(|m| m * s));
    // Support forces: the constraint force on a position block is -(1/h^2) sum mu_k dc_k/dr;
    // node 0 enters element 0's chord with -g[m][0], node n element n-1's with +g[m][0].
    let inv_h2 = 1.0 / (h * h);
    let mut base_force = Vec3::zeros();
    let mut top_force = Vec3::zeros();
    let element_gradients = |e: usize| {
        let q = &work.q_old[2 * e..2 * e + 4];
        mats.constraint_gradients(&[q[2] - q[0], q[1], q[3]])
    };
    if tube.base != EndBc::Free {
        let g = &element_gradients(0);
        // dc/dr_0 = -g: constraint force = -(1/h^2) sum mu (-g).
        let fc = (g[0][0] * work.mu[0] + g[1][0] * work.mu[1] + g[2][0] * work.mu[2]) * inv_h2;
        base_force = work.force[0] + fc;
    }
    if tube.top != EndBc::Free {
        let g = &element_gradients(ne - 1);
        let k = 2 * ne - 2;
        // dc/dr_n = +g: constraint force = -(1/h^2) sum mu g.
        let fc =
            -(g[0][0] * work.mu[k] + g[1][0] * work.mu[k + 1] + g[2][0] * work.mu[k + 2]) * inv_h2;
        top_force = top_applied + fc;
    }
    StepStats {
        iterations,
        residual,
        base_force,
        top_force,
        bending_energy,
        kinetic_energy: 0.5 * ke2,
    }
}

/// Kinetic energy 1/2 sum m |v|^2 with the plain HRZ lumped masses (`top_mass_factor` 1),
/// aJ (velocities at the half step). A step reports the kinetic energy with the masses it
/// used ([`StepStats::kinetic_energy`]).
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
    work.inv_mass.update(tube, mats, rho, 1.0);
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
        work.jac_key = None;
        let q_dir = tube.q.clone();
        refactor(&q_dir, mats, work)?;
        projection_update(&mut tube.q, &q_dir, mats, work);
        iterations += 1;
        residual = constraint_values(&tube.q, mats, &mut work.c);
    }
    Ok(StepStats {
        iterations,
        residual,
        ..Default::default()
    })
}
