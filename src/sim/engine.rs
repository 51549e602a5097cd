//! One time step of a whole scene: external forces (contact, walls) from a [`ForceField`],
//! then every tube advanced in parallel by the leapfrog with its constraint projection,
//! then the punch moved and free ends that reached it stuck.
//!
//! The engine holds scratch only (work arrays, force buffers, element matrices, a thread
//! pool): a step's result is a function of the scene alone, for any thread count, and an
//! engine may be dropped and rebuilt between any two steps (after a checkpoint restore)
//! without changing a bit. Tubes are independent within a step, so the parallel loop needs
//! no reduction; the few scalar sums (punch and base forces) run serially in tube order.

use std::sync::atomic::{AtomicBool, Ordering};

use rayon::prelude::*;

use crate::contact::SweepReport;
use crate::integrate::EndLoads;
use crate::integrate::leapfrog::{
    ImpulseEnd, ImpulseStep, LinearStep, StepConfig, StepError, TubeStep, TubeWork, advance_tubes,
    apply_impulses_together, linear_impulse_response_together,
};
use crate::model::{
    ElementMatrices, EndBc, FrictionMemory, FrictionScheme, PunchStick, Scene, Tube, Vec3,
};

/// Tubes stepped together by one task of the parallel loop (`advance_tubes`: up to four
/// band solves interleave).
const TUBE_GROUP: usize = 4;

/// What a force field reports for one evaluation.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct FieldReport {
    /// Potential energy of the interactions (LJ), aJ.
    pub energy: f64,
    /// Force of the turf on the punch through the wall law (upward positive), pN.
    pub punch_force: f64,
    /// Force of the substrate wall on the turf's nodes (upward positive), pN.
    pub substrate_force: f64,
    /// Evaluations below the LJ capping distance.
    pub capped: u64,
    /// Degenerate (coincident) contact evaluations.
    pub degenerate: u64,
}

/// Source of the external forces on the tubes.
pub trait ForceField: Send {
    /// Add forces (pN on position blocks, generalised forces on tangent blocks) into
    /// `forces[tube][block]`, which the caller has zeroed.
    fn add_forces(&mut self, scene: &Scene, forces: &mut [Vec<Vec3>]) -> FieldReport;

    /// Model 6's implicit friction, after the tubes' step (the scene holds the end-of-step
    /// velocities; `inv_mass` per global node, `axes` the nodes restricted to an axis):
    /// write the friction impulse changes into `imp[tube]` as (position block, impulse),
    /// fg um/us, blocks ascending, and say what the sweeps did, or None for a field
    /// without friction. See
    /// [`crate::contact::ContactEngine::friction_pass`].
    fn friction_pass(
        &mut self,
        _scene: &Scene,
        _inv_mass: &[f64],
        _axes: &[(usize, Vec3)],
        _imp: &mut [Vec<(usize, Vec3)>],
    ) -> Option<SweepReport> {
        None
    }

    /// After [`ForceField::friction_pass`]: the friction memory of the step. See
    /// [`crate::contact::ContactEngine::friction_response`].
    fn friction_response(&mut self, _scene: &Scene) -> Vec<FrictionMemory> {
        Vec::new()
    }
}

/// No external forces (isolated tubes).
#[derive(Debug, Default, Clone, Copy)]
pub struct NoField;

impl ForceField for NoField {
    fn add_forces(&mut self, _scene: &Scene, _forces: &mut [Vec<Vec3>]) -> FieldReport {
        FieldReport::default()
    }
}

/// What one step did.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct StepReport {
    /// Interaction energy at the start of the step, aJ.
    pub field_energy: f64,
    /// Total force of the turf on the punch (wall law, plus the reactions of rigidly held
    /// ends), upward positive, pN.
    pub punch_force: f64,
    /// Total force of the tubes on their base supports, z component, pN.
    pub base_force_z: f64,
    /// Total upward force of the supports on the turf: the base clamps' reactions
    /// (-`base_force_z`) plus the substrate wall's LJ force, pN. Quasi-statically it
    /// balances `punch_force`.
    pub support_force: f64,
    /// Bending energy at the start of the step, aJ.
    pub bending_energy: f64,
    /// Kinetic energy at the new half-step velocities, aJ.
    pub kinetic_energy: f64,
    /// Tube ends on the punch after the step.
    pub stuck_ends: usize,
    /// Stuck ends that detached in this step.
    pub newly_detached: usize,
    /// Worst constraint residual over the tubes.
    pub max_residual: f64,
    /// Most projection iterations of any tube.
    pub max_iterations: u32,
    /// Projection iterations summed over the tubes.
    pub total_iterations: u64,
    /// Tube ends that stuck to the punch in this step.
    pub newly_stuck: usize,
    /// Field diagnostics of this step.
    pub capped: u64,
    /// Field diagnostics of this step.
    pub degenerate: u64,
    /// Sweeps of model 6's friction in this step (0 without).
    pub friction_sweeps: u32,
    /// The largest change of a contact's slip speed in the last friction sweep, um/us: at
    /// most `friction_tol_um_per_us` when the sweeps converged.
    pub friction_change: f64,
    /// Contacts whose slip that sweep changed by more than `friction_tol_um_per_us` (0
    /// when the sweeps converged; over substeps, the most of any).
    pub friction_above: u32,
}

/// Why a step failed.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum SimError {
    /// A tube's step failed.
    // (`cause`, not `source`: a field named `source` is also the error's source, and
    // reports that print the chain, as `{:#}` does, would show it twice.)
    #[error("step {step} (t = {time:.6e} us), tube {tube}: {cause}")]
    Step {
        /// Scene step.
        step: u64,
        /// Scene time, us.
        time: f64,
        /// Tube index.
        tube: usize,
        /// What happened.
        cause: StepError,
    },
}

/// Height below the punch face at which a free tube end sticks (and a rigidly held one is
/// held): radius plus the LJ equilibrium wall distance, um.
pub fn stick_gap(scene: &Scene) -> f64 {
    0.5 * scene.params.outer_diameter_um + scene.params.lj_r_eq()
}

/// Where an engine's steps spent their time, summed since it was built (for the benchmarks;
/// no result depends on it).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct EngineCounters {
    /// Steps taken.
    pub steps: u64,
    /// Tube-steps taken (tubes x steps).
    pub tube_steps: u64,
    /// Projection iterations summed over the tube-steps.
    pub iterations: u64,
    /// Wall time in the force field (contact, walls), s.
    pub field_s: f64,
    /// Wall time advancing the tubes (forces, leapfrog, projection), s.
    pub tubes_s: f64,
    /// Wall time of model 6's friction sweeps (part of `tubes_s`), s.
    pub friction_s: f64,
    /// Friction sweeps summed over the steps (model 6).
    pub friction_sweeps: u64,
    /// Steps whose friction sweeps stopped at `friction_sweeps` before the tolerance.
    pub friction_unconverged: u64,
    /// Contacts whose slip the step's last friction sweep changed by more than the
    /// tolerance ([`crate::contact::friction::SweepReport::above`]), summed over the steps.
    pub friction_above: u64,
    /// Contacts with friction, summed over the steps.
    pub friction_contacts: u64,
    /// Contact solves of the friction sweeps, summed over the steps.
    pub friction_solves: u64,
    /// Colours of the friction contacts (sets that share no node, solved in parallel),
    /// summed over the steps.
    pub friction_colours: u64,
}

/// Scratch for stepping a scene.
pub struct Engine<F: ForceField> {
    /// The force field (its own scratch: neighbour lists...).
    pub field: F,
    /// Time and work counters.
    pub counters: EngineCounters,
    works: Vec<TubeWork>,
    forces: Vec<Vec<Vec3>>,
    /// Friction impulse changes per tube: (position block, impulse) of the contacts'
    /// nodes, blocks ascending (model 6).
    imps: Vec<Vec<(usize, Vec3)>>,
    /// Per tube, the summed impulses of a step's passes answered to first order
    /// (`friction_linear_passes`), applied with the last pass's (reused from step to step).
    deferred: Vec<Vec<(usize, Vec3)>>,
    /// Scalar inverse lumped mass of every node (model 6's friction sweep).
    inv_mass: Vec<f64>,
    /// Nodes whose motion is restricted to an axis (global index, axis).
    axes: Vec<(usize, Vec3)>,
    mats: Vec<ElementMatrices>,
    pool: Option<rayon::ThreadPool>,
}

impl<F: ForceField> Engine<F> {
    /// An engine using rayon's global pool.
    pub fn new(field: F) -> Self {
        Engine {
            field,
            counters: EngineCounters::default(),
            works: Vec::new(),
            forces: Vec::new(),
            imps: Vec::new(),
            deferred: Vec::new(),
            inv_mass: Vec::new(),
            axes: Vec::new(),
            mats: Vec::new(),
            pool: None,
        }
    }

    /// An engine with its own pool of `threads` threads (0 = rayon's default).
    pub fn with_threads(field: F, threads: usize) -> Self {
        let mut e = Engine::new(field);
        if threads > 0 {
            e.pool = rayon::ThreadPoolBuilder::new()
                .num_threads(threads)
                .build()
                .ok();
        }
        e
    }

    fn prepare(&mut self, scene: &Scene) {
        let nt = scene.tubes.len();
        self.works.resize_with(nt, TubeWork::default);
        self.forces.resize_with(nt, Vec::new);
        if self.mats.len() != nt
            || self
                .mats
                .iter()
                .zip(&scene.tubes)
                .any(|(m, t)| m.len.to_bits() != t.elem_len.to_bits())
        {
            self.mats = scene
                .tubes
                .iter()
                .map(|t| ElementMatrices::new(t.elem_len))
                .collect();
        }
        for (f, t) in self.forces.iter_mut().zip(&scene.tubes) {
            f.clear();
            f.resize(t.q.len(), Vec3::zeros());
        }
    }

    /// Element matrices of tube `t` (valid after a step or [`Engine::matrices`]).
    pub fn matrices(&mut self, scene: &Scene) -> &[ElementMatrices] {
        self.prepare(scene);
        &self.mats
    }

    /// Run `f` on this engine inside its own pool, so that the steps `f` takes skip the
    /// hand-over into the pool ([`Engine::step`] otherwise installs every step, waking a
    /// pool thread and putting the caller to sleep). Results are the same bits either way;
    /// without an own pool `f` runs here.
    pub fn in_pool<R: Send>(&mut self, f: impl FnOnce(&mut Self) -> R + Send) -> R
    where
        Self: Send,
    {
        match self.pool.take() {
            Some(pool) => {
                // Inside, `self.pool` is None: `step` runs on the pool thread directly.
                let threads = pool.current_num_threads();
                let r = pool.install(|| keep_awake(threads, || f(self)));
                self.pool = Some(pool);
                r
            }
            None => f(self),
        }
    }

    /// One step as `k` substeps of `time_step_us / k` (the relaxation's warm-up,
    /// [`crate::model::ModelParams::relax_warmup_us`]); `k` = 1 is [`Engine::step`]. The
    /// report is the last substep's, with the largest residual and the counts (capped,
    /// degenerate, friction sweeps) of all of them.
    pub fn step_substeps(
        &mut self,
        scene: &mut Scene,
        stage_step: u64,
        k: u64,
    ) -> Result<StepReport, SimError> {
        if k <= 1 {
            return self.step(scene, stage_step);
        }
        let dt = scene.params.time_step_us;
        scene.params.time_step_us = dt / k as f64;
        let mut merged: Option<StepReport> = None;
        let mut out = Ok(());
        for _ in 0..k {
            match self.step(scene, stage_step) {
                Ok(mut r) => {
                    if let Some(m) = &merged {
                        r.max_residual = r.max_residual.max(m.max_residual);
                        r.max_iterations = r.max_iterations.max(m.max_iterations);
                        r.total_iterations += m.total_iterations;
                        r.capped += m.capped;
                        r.degenerate += m.degenerate;
                        r.friction_sweeps += m.friction_sweeps;
                        r.friction_change = r.friction_change.max(m.friction_change);
                        r.friction_above = r.friction_above.max(m.friction_above);
                        r.newly_stuck += m.newly_stuck;
                        r.newly_detached += m.newly_detached;
                    }
                    merged = Some(r);
                }
                Err(e) => {
                    out = Err(e);
                    break;
                }
            }
        }
        scene.params.time_step_us = dt;
        out.map(|()| merged.expect("k >= 2 steps"))
    }

    /// Advance the scene by one step; `stage_step` is the index of this step in its stage
    /// (it sets when the tubes refactor their projection matrices, see
    /// [`crate::integrate::advance_tube`]: a run resumed at a multiple of
    /// `params.jacobian_refresh_steps` repeats the uninterrupted one bit for bit).
    ///
    /// With its own pool, the whole step (force field and tubes) runs inside that pool, so
    /// nothing of it lands on rayon's global pool (whose idle threads would otherwise spin
    /// beside a one-thread engine).
    pub fn step(&mut self, scene: &mut Scene, stage_step: u64) -> Result<StepReport, SimError> {
        match self.pool.take() {
            Some(pool) => {
                let r = pool.install(|| self.step_here(scene, stage_step));
                self.pool = Some(pool);
                r
            }
            None => self.step_here(scene, stage_step),
        }
    }

    fn step_here(&mut self, scene: &mut Scene, stage_step: u64) -> Result<StepReport, SimError> {
        self.prepare(scene);
        let t0 = std::time::Instant::now();
        let fr = self.field.add_forces(scene, &mut self.forces);
        let t1 = std::time::Instant::now();
        let p = &scene.params;
        let mut cfg = StepConfig::from_params(p);
        // Model 6: the tubes keep their step open for the friction impulses.
        let implicit = p.friction_mu > 0.0 && p.friction_scheme == FrictionScheme::Implicit;
        cfg.keep_for_impulses = implicit;
        let gap = stick_gap(scene);
        let punch_next = scene.punch.map(|pu| pu.z - pu.speed * cfg.dt);
        let mut results = self.advance_all(scene, &cfg, gap, punch_next, stage_step);
        let sweeps = if implicit {
            self.counted_friction_part(scene, &cfg, &mut results)
        } else {
            None
        };
        let t2 = std::time::Instant::now();
        self.counters.field_s += (t1 - t0).as_secs_f64();
        self.counters.tubes_s += (t2 - t1).as_secs_f64();
        self.counters.steps += 1;
        self.counters.tube_steps += scene.tubes.len() as u64;
        let mut rep = StepReport {
            field_energy: fr.energy,
            punch_force: fr.punch_force,
            capped: fr.capped,
            degenerate: fr.degenerate,
            friction_sweeps: sweeps.map_or(0, |r| r.sweeps),
            friction_change: sweeps.map_or(0.0, |r| r.change),
            friction_above: sweeps.map_or(0, |r| r.above),
            ..Default::default()
        };
        sum_tube_results(&mut rep, results, scene)?;
        self.counters.iterations += rep.total_iterations;
        rep.support_force = fr.substrate_force - rep.base_force_z;
        scene.time += cfg.dt;
        scene.step += 1;
        scene.diagnostics.lj_capped += fr.capped;
        scene.diagnostics.degenerate_contacts += fr.degenerate;
        if let Some(z) = punch_next {
            move_punch(scene, z, gap, &mut rep);
        }
        rep.stuck_ends = scene.tubes.iter().filter(|t| t.top.on_punch()).count();
        Ok(rep)
    }

    /// Every tube's step under the forces of `self.forces` (the punch, if any, moving to
    /// `punch_next`; a rigidly held end placed `gap` below it), each tube's result with
    /// its index on failure.
    fn advance_all(
        &mut self,
        scene: &mut Scene,
        cfg: &StepConfig,
        gap: f64,
        punch_next: Option<f64>,
        stage_step: u64,
    ) -> Vec<TubeResult> {
        let mats = &self.mats;
        let forces = &self.forces;
        // Groups of TUBE_GROUP consecutive tubes step together (their projections' band
        // solves interleave, `advance_tubes`); the same bits as one by one.
        let groups = scene
            .tubes
            .par_chunks_mut(TUBE_GROUP)
            .zip(self.works.par_chunks_mut(TUBE_GROUP))
            .enumerate()
            .map(|(gi, (tubes, works))| {
                let mut group: Vec<TubeStep<'_>> = tubes
                    .iter_mut()
                    .zip(works.iter_mut())
                    .enumerate()
                    .map(|(k, (tube, work))| {
                        let i = gi * TUBE_GROUP + k;
                        // Only a rigid hold prescribes the position; a stuck end moves in z.
                        let held = match (tube.top, punch_next) {
                            (EndBc::Held, Some(z)) => {
                                let r = tube.pos(tube.n_elem());
                                Some(Vec3::new(r.x, r.y, z - gap))
                            }
                            _ => None,
                        };
                        let loads = EndLoads {
                            held_position: held,
                            ..Default::default()
                        };
                        TubeStep {
                            tube,
                            mats: &mats[i],
                            ext: &forces[i],
                            loads,
                            work,
                        }
                    })
                    .collect();
                advance_tubes(&mut group, cfg, stage_step)
            })
            .collect::<Vec<_>>();
        groups
            .into_iter()
            .flatten()
            .enumerate()
            .map(|(i, r)| r.map_err(|e| (i, e)))
            .collect()
    }

    /// [`Engine::friction_part`] with its time and its sweeps counted.
    fn counted_friction_part(
        &mut self,
        scene: &mut Scene,
        cfg: &StepConfig,
        results: &mut [TubeResult],
    ) -> Option<SweepReport> {
        let tf = std::time::Instant::now();
        let r = self.friction_part(scene, cfg, results);
        self.counters.friction_s += tf.elapsed().as_secs_f64();
        if let Some(r) = r {
            self.counters.friction_sweeps += r.sweeps as u64;
            self.counters.friction_contacts += r.contacts as u64;
            self.counters.friction_solves += r.solves;
            self.counters.friction_colours += r.colours as u64;
            if r.change > scene.params.friction_tol_um_per_us {
                self.counters.friction_unconverged += 1;
            }
            self.counters.friction_above += r.above as u64;
        }
        r
    }
}

/// One tube's step: its statistics, or the tube's index and why it failed.
type TubeResult = Result<crate::integrate::StepStats, (usize, StepError)>;

/// The tubes' step results summed into `rep` (residual and iterations, base force, energies,
/// the force of rigidly held ends on the punch), in the tubes' order; the first failed
/// tube's error.
fn sum_tube_results(
    rep: &mut StepReport,
    results: Vec<TubeResult>,
    scene: &Scene,
) -> Result<(), SimError> {
    for (i, r) in results.into_iter().enumerate() {
        match r {
            Ok(st) => {
                rep.max_residual = rep.max_residual.max(st.residual);
                rep.max_iterations = rep.max_iterations.max(st.iterations);
                rep.total_iterations += st.iterations as u64;
                rep.base_force_z += st.base_force.z;
                rep.bending_energy += st.bending_energy;
                rep.kinetic_energy += st.kinetic_energy;
                if scene.tubes[i].top == EndBc::Held {
                    rep.punch_force += st.top_force.z;
                }
            }
            Err((tube, cause)) => {
                return Err(SimError::Step {
                    step: scene.step,
                    time: scene.time,
                    tube,
                    cause,
                });
            }
        }
    }
    Ok(())
}

/// The punch moved to `z` at the end of a step, and the tube ends it meets or leaves: a
/// free end within `gap` of it sticks (the scene's `punch_stick` rule), a stuck end
/// detaches past the cut-off; counted in `rep` and the scene's diagnostics.
fn move_punch(scene: &mut Scene, z: f64, gap: f64, rep: &mut StepReport) {
    let p = &scene.params;
    let Some(punch) = scene.punch.as_mut() else {
        return;
    };
    punch.z = z;
    // Stick where the wall force vanishes (wall distance r_eq); a stuck end detaches only
    // past the cut-off r2, where the wall no longer acts (hysteresis r_eq..r2).
    let release = z - 0.5 * p.outer_diameter_um - p.cutoff_um;
    for t in scene.tubes.iter_mut() {
        let top = t.q.len() - 2;
        match t.top {
            EndBc::Free if t.q[top].z >= z - gap => {
                match p.punch_stick {
                    PunchStick::Rigid => {
                        t.top = EndBc::Held;
                        t.q[top].z = z - gap;
                        t.v[top] = Vec3::new(0.0, 0.0, -punch.speed);
                    }
                    PunchStick::Lateral => {
                        t.top = EndBc::Stuck;
                        t.v[top].x = 0.0;
                        t.v[top].y = 0.0;
                    }
                }
                rep.newly_stuck += 1;
            }
            EndBc::Stuck if t.q[top].z < release => {
                t.top = EndBc::Free;
                rep.newly_detached += 1;
            }
            _ => {}
        }
    }
    if rep.newly_stuck > 0 && punch.z_first_contact.is_none() {
        punch.z_first_contact = Some(z);
    }
    scene.diagnostics.punch_attachments += rep.newly_stuck as u64;
    scene.diagnostics.punch_detachments += rep.newly_detached as u64;
}

impl<F: ForceField> Engine<F> {
    /// Model 6's second part of a step: the friction sweeps at the end-of-step velocities
    /// and each tube's change of velocities and positions by the impulses
    /// ([`crate::integrate::apply_impulses`]); with `friction_projected_passes` = N >= 1,
    /// up to N such passes, each ending with a projection onto the constraints (the sweeps
    /// of a pass start from the velocities and friction forces the last one left; the
    /// passes end early after one whose sweeps changed no contact's slip by more than
    /// `friction_tol_um_per_us`); with `friction_linear_passes` (model 8) and N >= 3, all
    /// but the last answered to first order without moving the tubes
    /// ([`crate::integrate::leapfrog::linear_impulse_response_together`]), their impulses
    /// applied with the last pass's. A tube whose first part failed is left as it failed; the
    /// step fails anyway. A tube whose second projection fails makes the step fail with
    /// that tube's error. The report adds up the passes' sweeps and solves; its change is
    /// the last pass's.
    fn friction_part(
        &mut self,
        scene: &mut Scene,
        cfg: &StepConfig,
        results: &mut [TubeResult],
    ) -> Option<SweepReport> {
        let projected = scene.params.friction_projected_passes;
        let tol = scene.params.friction_tol_um_per_us;
        let passes = projected.max(1);
        self.gather_inv_masses();
        let mut total: Option<SweepReport> = None;
        // `friction_linear_passes` (model 8): every pass but the last answered to first
        // order (`linear_impulse_response_together`), its impulses held here per tube and
        // applied with the last pass's, which projects (also a pass whose sweeps converged).
        let linear = scene.params.friction_linear_passes && projected >= 3;
        let mut pending = false;
        for pass in 1..=passes {
            let ok = results.iter().all(|r| r.is_ok());
            let rep = ok
                .then(|| {
                    self.imps.resize_with(scene.tubes.len(), Vec::new);
                    self.field
                        .friction_pass(scene, &self.inv_mass, &self.axes, &mut self.imps)
                })
                .flatten();
            // A pass whose sweeps changed no contact's slip by more than the tolerance
            // ends the passes: its projection is the last.
            let converged = rep.is_some_and(|r| !(r.change > tol));
            let have = rep.is_some();
            if linear && have && !converged && pass < passes {
                self.deferred.resize_with(scene.tubes.len(), Vec::new);
                for (d, imp) in self.deferred.iter_mut().zip(&self.imps) {
                    if !pending {
                        d.clear();
                    }
                    add_impulses(d, imp);
                }
                pending = true;
                self.linear_pass(scene, results);
                total = Some(add_report(total, rep.expect("have")));
                continue;
            }
            if pending {
                for (imp, d) in self.imps.iter_mut().zip(self.deferred.iter_mut()) {
                    add_impulses(d, imp);
                    std::mem::swap(imp, d);
                }
                pending = false;
            }
            let end = ImpulseEnd {
                project: projected > 0,
                keep: have && pass < passes && !converged,
            };
            self.projected_pass(scene, cfg, results, have, end);
            let Some(r) = rep else {
                break;
            };
            total = Some(add_report(total, r));
            if !end.keep {
                break;
            }
        }
        // The forces the last pass's sweeps left (the next step's warm start).
        if total.is_some() {
            scene.friction = self.field.friction_response(scene);
        }
        total
    }

    /// The nodes' inverse masses and axes for the friction passes (they do not change
    /// within the step).
    fn gather_inv_masses(&mut self) {
        self.inv_mass.clear();
        self.axes.clear();
        for w in &self.works {
            let im = w.inv_mass();
            let s0 = self.inv_mass.len();
            self.inv_mass.extend(im.w.iter().step_by(2).copied());
            self.axes.extend(
                im.axes
                    .iter()
                    .filter(|(b, _)| b % 2 == 0)
                    .map(|&(b, a)| (s0 + b / 2, a)),
            );
        }
    }

    /// A pass of `friction_linear_passes` (model 8): each tube whose first part succeeded
    /// answers the pass's impulses (`self.imps`) to first order
    /// ([`linear_impulse_response_together`]), in groups as in the first part.
    fn linear_pass(&mut self, scene: &mut Scene, results: &mut [TubeResult]) {
        let (mats, imps) = (&self.mats, &self.imps);
        for_each_group(
            &mut scene.tubes,
            &mut self.works,
            results,
            |i0, tubes, works, rs| {
                let mut members = Vec::with_capacity(TUBE_GROUP);
                for (k, ((tube, work), r)) in
                    tubes.iter_mut().zip(works.iter_mut()).zip(rs).enumerate()
                {
                    if r.is_ok() {
                        members.push(LinearStep {
                            tube,
                            mats: &mats[i0 + k],
                            work,
                            imp: &imps[i0 + k],
                        });
                    }
                }
                linear_impulse_response_together(&mut members);
            },
        );
    }

    /// A projected pass: each tube whose first part succeeded takes the pass's impulses
    /// (`self.imps`; none applied where `have` is false, the pass having no sweeps) and
    /// ends as `end` says ([`apply_impulses_together`]); groups of TUBE_GROUP consecutive
    /// tubes as in the first part, their projections in lockstep (the same bits as one by
    /// one). A tube whose projection fails gets its error in `results`.
    fn projected_pass(
        &mut self,
        scene: &mut Scene,
        cfg: &StepConfig,
        results: &mut [TubeResult],
        have: bool,
        end: ImpulseEnd,
    ) {
        let (mats, imps) = (&self.mats, &self.imps);
        for_each_group(
            &mut scene.tubes,
            &mut self.works,
            results,
            |i0, tubes, works, rs| {
                let mut members = Vec::with_capacity(TUBE_GROUP);
                let mut at = Vec::with_capacity(TUBE_GROUP);
                for (k, ((tube, work), r)) in tubes
                    .iter_mut()
                    .zip(works.iter_mut())
                    .zip(rs.iter_mut())
                    .enumerate()
                {
                    match r {
                        Ok(stats) if have => {
                            at.push(k);
                            members.push(ImpulseStep {
                                tube,
                                mats: &mats[i0 + k],
                                work,
                                imp: &imps[i0 + k],
                                stats,
                            });
                        }
                        _ => work.release(),
                    }
                }
                let outcomes = apply_impulses_together(&mut members, cfg, end);
                drop(members);
                for (k, outcome) in at.into_iter().zip(outcomes) {
                    if let Err(e) = outcome {
                        works[k].release();
                        rs[k] = Err((i0 + k, e));
                    }
                }
            },
        );
    }
}

/// `f(i0, tubes, works, results)` on each group of TUBE_GROUP consecutive tubes (i0 the
/// first one's index), in parallel: the groups of a step's second part, as in its first.
fn for_each_group(
    tubes: &mut [Tube],
    works: &mut [TubeWork],
    results: &mut [TubeResult],
    f: impl Fn(usize, &mut [Tube], &mut [TubeWork], &mut [TubeResult]) + Sync,
) {
    tubes
        .par_chunks_mut(TUBE_GROUP)
        .zip(works.par_chunks_mut(TUBE_GROUP))
        .zip(results.par_chunks_mut(TUBE_GROUP))
        .enumerate()
        .for_each(|(gi, ((tubes, works), rs))| f(gi * TUBE_GROUP, tubes, works, rs));
}

/// The passes' report so far and one more pass's: sweeps and solves add up, the change is
/// the last pass's.
fn add_report(total: Option<SweepReport>, r: SweepReport) -> SweepReport {
    match total {
        None => r,
        Some(t) => SweepReport {
            sweeps: t.sweeps + r.sweeps,
            solves: t.solves + r.solves,
            change: r.change,
            ..r
        },
    }
}

/// `into` += `more`, both lists of (block, impulse) with blocks ascending (the sum keeps
/// them ascending, a block once).
fn add_impulses(into: &mut Vec<(usize, Vec3)>, more: &[(usize, Vec3)]) {
    if into.is_empty() {
        into.extend_from_slice(more);
        return;
    }
    if into.iter().map(|(b, _)| b).eq(more.iter().map(|(b, _)| b)) {
        for (a, (_, p)) in into.iter_mut().zip(more) {
            a.1 += p;
        }
        return;
    }
    let mut sum = Vec::with_capacity(into.len() + more.len());
    let (mut i, mut j) = (0, 0);
    while i < into.len() || j < more.len() {
        match (into.get(i), more.get(j)) {
            (Some(a), Some(b)) if a.0 == b.0 => {
                sum.push((a.0, a.1 + b.1));
                i += 1;
                j += 1;
            }
            (Some(a), Some(b)) if a.0 < b.0 => {
                sum.push(*a);
                i += 1;
            }
            (Some(a), None) => {
                sum.push(*a);
                i += 1;
            }
            (_, Some(b)) => {
                sum.push(*b);
                j += 1;
            }
            (None, None) => unreachable!("the loop's condition"),
        }
    }
    *into = sum;
}

impl ForceField for crate::contact::ContactEngine {
    fn friction_pass(
        &mut self,
        scene: &Scene,
        inv_mass: &[f64],
        axes: &[(usize, Vec3)],
        imp: &mut [Vec<(usize, Vec3)>],
    ) -> Option<SweepReport> {
        Some(crate::contact::ContactEngine::friction_pass(
            self, scene, inv_mass, axes, imp,
        ))
    }

    fn friction_response(&mut self, scene: &Scene) -> Vec<FrictionMemory> {
        crate::contact::ContactEngine::friction_response(self, scene)
    }

    fn add_forces(&mut self, scene: &Scene, forces: &mut [Vec<Vec3>]) -> FieldReport {
        let r = self.compute(scene, forces);
        FieldReport {
            energy: r.lj_energy + r.wall_energy,
            punch_force: r.punch_force,
            substrate_force: r.substrate_force,
            capped: r.capped,
            degenerate: r.degenerate,
        }
    }
}

/// Run `f` on the current thread of a pool of `threads` while the pool's other threads
/// wait for work by polling ([`rayon::yield_now`], which runs any pending piece of the
/// pool's work, with an OS yield when there is none) instead of going to sleep.
///
/// Why: a step has two parallel regions (contact chunks, tubes) with serial parts between
/// them, 0.7 ms in all for the paper's turf. An idle rayon thread sleeps after a few tens
/// of microseconds, and waking it again (a futex wake, on a VM an inter-processor
/// interrupt to a halted virtual CPU) cost about as much as the second thread saved: two
/// threads gave the same steps per second as one (docs/performance.md, issue 12 item 5).
/// Which thread runs which piece of work never changes a result (every parallel piece
/// writes its own output, reduced in a fixed order), so the bits are those of one thread.
/// The pollers end when `f` returns or panics (the flag is set on unwinding too, so a
/// panic in a step reaches the caller instead of leaving the scope waiting for them); a
/// poller that the thread running `f` picks up itself (while `f` waits inside a join)
/// returns at once, so `f` can never wait on itself.
fn keep_awake<R: Send>(threads: usize, f: impl FnOnce() -> R + Send) -> R {
    if threads < 2 {
        return f();
    }
    /// Sets the flag when dropped: at the end of `f`, or while a panic unwinds it.
    struct StopOnDrop<'a>(&'a AtomicBool);
    impl Drop for StopOnDrop<'_> {
        fn drop(&mut self) {
            self.0.store(true, Ordering::Release);
        }
    }
    let stop = AtomicBool::new(false);
    let caller = rayon::current_thread_index();
    rayon::scope(|s| {
        for _ in 1..threads {
            s.spawn(|_| {
                if rayon::current_thread_index() == caller {
                    return;
                }
                while !stop.load(Ordering::Acquire) {
                    if rayon::yield_now() != Some(rayon::Yield::Executed) {
                        std::thread::yield_now();
                    }
                }
            });
        }
        let _stop = StopOnDrop(&stop);
        f()
    })
}

#[cfg(test)]
mod tests {
    use super::keep_awake;
    use rayon::prelude::*;

    #[test]
    fn kept_awake_work_gives_the_same_results_and_ends_on_any_pool() {
        // Many short parallel regions with serial work between them (as in a run of steps),
        // nested joins inside, on pools of 1, 2 and 3 threads: every region's result is the
        // fixed-order sum, and the pollers end when the work does (the test would hang).
        let data: Vec<u64> = (0..10_000).collect();
        let expect: u64 = data.iter().map(|x| x * x % 7).sum();
        for threads in [1, 2, 3] {
            let pool = rayon::ThreadPoolBuilder::new()
                .num_threads(threads)
                .build()
                .unwrap();
            let sums = pool.install(|| {
                keep_awake(threads, || {
                    (0..200)
                        .map(|k| {
                            let chunks: Vec<u64> = data
                                .par_chunks(256)
                                .map(|c| c.iter().map(|x| x * x % 7).sum())
                                .collect();
                            let (a, b) = rayon::join(|| k + 1, || k * 2);
                            chunks.iter().sum::<u64>() + a + b - 3 * k - 1
                        })
                        .collect::<Vec<u64>>()
                })
            });
            assert!(sums.iter().all(|&s| s == expect), "{threads} threads");
        }
    }

    #[test]
    fn a_panic_inside_kept_awake_work_reaches_the_caller() {
        // Without the flag set on unwinding, the pollers would spin forever and the scope
        // would never return: this test would hang instead of passing.
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(2)
            .build()
            .unwrap();
        let r = std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| {
            pool.install(|| {
                keep_awake(2, || {
                    let v: Vec<u32> = (0..1000u32).into_par_iter().map(|x| x + 1).collect();
                    if v.len() == 1000 {
                        panic!("a bug in a step");
                    }
                    v.len()
                })
            })
        }));
        let msg = r.expect_err("the panic comes through");
        assert_eq!(msg.downcast_ref::<&str>(), Some(&"a bug in a step"));
    }
}
