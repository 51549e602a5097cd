//! The physics executor: the campaign's stages run by the real model (turf generation,
//! relaxation with contact, flat-punch compression, analysis).
//!
//! Randomness: the turf of a job is generated from a seed derived from the part of the job
//! that determines the turf (grid point, realization, turf parameters, and the model
//! parameters the generator uses), so jobs that differ only in their relaxation or
//! compression settings share the same turf and can be compared on it. The derivation is
//! [`turf_seed`]: blake3 over a versioned canonical text (floats as their 64-bit patterns),
//! first 8 bytes little-endian. The walk's angle reading (`turf.walk_angles`) is left out
//! on purpose: both readings then draw the same random numbers, which pairs their turfs.

use super::job::JobParams;
use super::workers::{StageError, StageExecutor};
use crate::contact::ContactEngine;
use crate::sim::equilibrium::summarize;
use crate::sim::stages::{advance, start_compress, start_relax};
use crate::sim::{CompressSettings, Engine, RelaxSettings, StageKind, StageState};
use crate::turf::{TurfSpec, generate};

/// The physics executor. Its only state is the engine (thread pool, neighbour list, work
/// arrays) each worker thread used last, kept for the next advance call that continues the
/// same job's stage where it stopped; anything else gets a fresh engine. By the engine's
/// contract (refactorisations at multiples of the refresh interval of the stage step, and
/// chunks that end only at such multiples) this changes no result: an interrupted and
/// resumed job, which starts with a fresh engine, gives the same bits
/// (`a_kept_engine_gives_the_bits_of_a_fresh_one_per_chunk`).
#[derive(Debug, Default, Clone, Copy)]
pub struct PhysicsExecutor;

/// A worker thread's engine between advance calls, with the call it can continue:
/// (job seed, stage, stage step, threads).
struct Kept {
    key: (u64, StageKind, u64, usize),
    engine: Engine<ContactEngine>,
}

thread_local! {
    static KEPT: std::cell::RefCell<Option<Kept>> = const { std::cell::RefCell::new(None) };
}

impl PhysicsExecutor {
    /// Drop this thread's kept engine (the next advance call builds a fresh one).
    pub fn forget_kept_engine() {
        KEPT.with(|k| k.borrow_mut().take());
    }
}

/// Seed of a job's turf (see the module documentation).
pub fn turf_seed(job: &JobParams) -> u64 {
    let m = &job.model;
    let text = format!(
        "turfsim-turf-seed/1\nseed_density_per_um2={:016x}\ncone_angle_deg={:016x}\nrealization={}\n\
         n_tubes={}\nelements_per_tube={}\nelement_length_um={:016x}\nwalk_step_um={:016x}\n\
         min_seed_spacing_um={:016x}\nouter_diameter_um={:016x}\nlj_sigma_um={:016x}\n\
         mass_per_length_fg_per_um={:016x}\nconstraint_tol={:016x}\n",
        job.seed_density_per_um2.to_bits(),
        job.cone_angle_deg.to_bits(),
        job.realization,
        job.turf.n_tubes,
        job.turf.elements_per_tube,
        job.turf.element_length_um.to_bits(),
        job.turf.walk_step_um.to_bits(),
        job.turf.min_seed_spacing_um.to_bits(),
        m.outer_diameter_um.to_bits(),
        m.lj_sigma_um.to_bits(),
        m.mass_per_length_fg_per_um.to_bits(),
        m.constraint_tol.to_bits(),
    );
    let h = blake3::hash(text.as_bytes());
    u64::from_le_bytes(h.as_bytes()[..8].try_into().expect("8 bytes"))
}

/// What a job records of its relaxation (`relax` its end state), by the job's equilibrium
/// criterion: `equilibrium_us`, the first time it held (us; NaN: never, by the end);
/// `equilibrium_drift` and `equilibrium_kinetic`, its two values at the relaxation's last
/// sample (relative to the bending energy; NaN when the relaxation is shorter than the
/// window); `relax_end_us`, the relaxation's length (us; shorter than `relax.time_us` where
/// `until_equilibrium` stopped it).
pub fn relaxation_observables(job: &JobParams, relax: &StageState) -> Vec<(String, f64)> {
    let e = summarize(&relax.series, &job.relax.equilibrium);
    vec![
        (
            "equilibrium_us".to_string(),
            e.reached_us.unwrap_or(f64::NAN),
        ),
        (
            "equilibrium_drift".to_string(),
            e.last.map_or(f64::NAN, |p| p.drift),
        ),
        (
            "equilibrium_kinetic".to_string(),
            e.last.map_or(f64::NAN, |p| p.kinetic),
        ),
        (
            "relax_end_us".to_string(),
            relax.series.last().map_or(f64::NAN, |s| s.time),
        ),
    ]
}

/// The relaxation settings of a job.
pub fn relax_settings(job: &JobParams) -> RelaxSettings {
    RelaxSettings {
        time_us: job.relax.time_us,
        until_equilibrium: job.relax.until_equilibrium,
        equilibrium: job.relax.equilibrium,
        ..Default::default()
    }
}

/// The compression settings of a job.
pub fn compress_settings(job: &JobParams) -> CompressSettings {
    let c = job.compress.as_ref();
    CompressSettings {
        speed_um_per_us: c.map(|c| c.speed_um_per_us),
        max_strain: c.map_or(CompressSettings::default().max_strain, |c| c.final_strain),
        ..Default::default()
    }
}

/// The generator input of a job.
pub fn turf_spec(job: &JobParams) -> TurfSpec {
    let mut spec = TurfSpec::new(
        job.turf.n_tubes as usize,
        job.seed_density_per_um2,
        job.cone_angle_rad(),
        turf_seed(job),
    );
    spec.elements_per_tube = job.turf.elements_per_tube as usize;
    spec.element_length_um = job.turf.element_length_um;
    spec.walk_step_um = job.turf.walk_step_um;
    spec.min_seed_spacing_um = job.turf.min_seed_spacing_um;
    spec.walk_angles = job.turf.walk_angles;
    spec
}

fn finished(kind: StageKind, prev: &StageState) -> StageState {
    StageState {
        kind,
        scene: prev.scene.clone(),
        stage_step: 0,
        stage_steps_total: 0,
        series: prev.series.clone(),
        interval: Default::default(),
        snapshots: prev.snapshots.clone(),
        done: true,
    }
}

impl StageExecutor for PhysicsExecutor {
    fn name(&self) -> &'static str {
        "physics"
    }

    /// The compression observables of the report (measure_compression on the final
    /// state, which carries the compression's series and snapshots): E, sigma_b and the
    /// first peak in MPa, the mean half-wavelength in um. None for a job without
    /// compression.
    fn observables(&self, job: &JobParams, last: &StageState) -> Vec<(String, f64)> {
        if job.compress.is_none() || last.series.is_empty() {
            return Vec::new();
        }
        let m = crate::analysis::measure::measure_compression(last);
        vec![
            ("modulus".to_string(), m.response.modulus_mpa),
            ("sigma_b".to_string(), m.response.sigma_b_mpa),
            ("first_peak".to_string(), m.response.peak_stress_mpa),
            ("wavelength".to_string(), m.wavelength_um),
        ]
    }

    /// Of the relaxation's end: the equilibrium criterion of the job
    /// (`relax.equilibrium_*`) on its series ([`relaxation_observables`]).
    fn stage_observables(&self, job: &JobParams, end: &StageState) -> Vec<(String, f64)> {
        if end.kind == StageKind::Relax {
            relaxation_observables(job, end)
        } else {
            Vec::new()
        }
    }

    fn start(
        &self,
        job: &JobParams,
        kind: StageKind,
        prev: Option<&StageState>,
    ) -> Result<StageState, StageError> {
        let need_prev = || {
            prev.ok_or(StageError::MissingInput {
                stage: kind.name(),
                what: "the previous stage",
            })
        };
        Ok(match kind {
            // Each stage runs under the model keys it reads, and its state carries those
            // (job.rs: which keys each stage reads), so a stage's end is the same for every
            // job with its stage identity.
            StageKind::Generate => {
                let (scene, _report) = generate(&turf_spec(job), &job.generation_model())
                    .map_err(StageError::Generate)?;
                StageState::at_start(kind, scene, 0, Vec::new(), true)
            }
            StageKind::Relax => {
                let p = need_prev()?;
                let mut scene = p.scene.clone();
                scene.params = job.relax_model();
                start_relax(scene, &relax_settings(job), p.snapshots.clone())
            }
            StageKind::Compress => {
                let p = need_prev()?;
                let mut scene = p.scene.clone();
                scene.params = job.compress_model();
                start_compress(scene, &compress_settings(job), p.snapshots.clone())
            }
            StageKind::Analyse => finished(kind, need_prev()?),
        })
    }

    fn advance(
        &self,
        job: &JobParams,
        state: &mut StageState,
        max_steps: u64,
        threads: usize,
    ) -> Result<(), StageError> {
        if state.done {
            return Ok(());
        }
        let key = (job.seed, state.kind, state.stage_step, threads);
        let mut engine = KEPT
            .with(|k| k.borrow_mut().take())
            .filter(|k| k.key == key)
            .map(|k| k.engine)
            .unwrap_or_else(|| Engine::with_threads(ContactEngine::new(), threads));
        advance(
            state,
            &relax_settings(job),
            &compress_settings(job),
            &mut engine,
            max_steps,
            &mut |_, _| {},
        )
        .map_err(|cause| StageError::Step {
            stage: state.kind.name(),
            cause,
        })?;
        if !state.done {
            KEPT.with(|k| {
                *k.borrow_mut() = Some(Kept {
                    key: (job.seed, state.kind, state.stage_step, threads),
                    engine,
                })
            });
        }
        Ok(())
    }
}
