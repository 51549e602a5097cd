//! The time-stepping stages: relaxation and flat-punch compression, advanced in chunks of
//! steps on a [`StageState`] (so a campaign can checkpoint between any two chunks).
//!
//! Every decision a stage takes (when to sample, when to snapshot, when it is done) is a
//! function of the state alone, never of how the work was split into calls, so a resumed
//! stage gives exactly the bits of an uninterrupted one.

use serde::{Deserialize, Serialize};

use super::engine::{Engine, ForceField, SimError, StepReport, stick_gap};
use super::equilibrium::{EquilibriumCriterion, holds_at_end};
use super::state::{IntervalSums, Sample, StageKind, StageState};
use crate::model::{Punch, Scene};

/// Settings of the relaxation stage.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct RelaxSettings {
    /// Relaxation time, us (paper: 0.2 us).
    pub time_us: f64,
    /// Stop at the first sample at which the equilibrium criterion holds (`time_us` is
    /// then the cap).
    pub until_equilibrium: bool,
    /// The equilibrium criterion ([`super::equilibrium`]): when the relaxation stops with
    /// `until_equilibrium`, and what a campaign records of every relaxation.
    pub equilibrium: EquilibriumCriterion,
    /// Steps between samples of the series.
    pub sample_every: u64,
}

impl Default for RelaxSettings {
    fn default() -> Self {
        RelaxSettings {
            time_us: 0.2,
            until_equilibrium: false,
            equilibrium: EquilibriumCriterion::default(),
            sample_every: 500,
        }
    }
}

/// Settings of the compression stage.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct CompressSettings {
    /// Punch speed, um/us (= m/s); None takes the model parameter.
    pub speed_um_per_us: Option<f64>,
    /// Nominal strain at which the stage stops.
    pub max_strain: f64,
    /// Steps between samples of the series.
    pub sample_every: u64,
    /// Nominal strains at which the whole scene is kept (binormals before the peak, ...).
    pub snapshot_every_strain: f64,
}

impl Default for CompressSettings {
    fn default() -> Self {
        CompressSettings {
            speed_um_per_us: None,
            max_strain: 0.11,
            sample_every: 200,
            snapshot_every_strain: 0.01,
        }
    }
}

/// Total bending energy of a scene, aJ.
pub fn bending_energy<F: ForceField>(scene: &Scene, engine: &mut Engine<F>) -> f64 {
    let b = scene.params.bending_stiffness_pn_um2;
    let mats = engine.matrices(scene);
    scene
        .tubes
        .iter()
        .zip(mats)
        .map(|(t, m)| t.bending_energy(m, b))
        .sum()
}

/// Nominal strain of a scene with a punch: travel since first contact / height at first
/// contact (0 before contact).
pub fn nominal_strain(scene: &Scene) -> f64 {
    match scene.punch {
        Some(Punch {
            z,
            z_first_contact: Some(z0),
            ..
        }) => (z0 - z) / z0,
        _ => 0.0,
    }
}

fn steps_for(time_us: f64, dt: f64) -> u64 {
    (time_us / dt).round().max(0.0) as u64
}

/// Start the relaxation of a generated scene. The generated configuration is kept as the
/// snapshot "generated".
pub fn start_relax(
    scene: Scene,
    s: &RelaxSettings,
    prev_snapshots: Vec<(String, Scene)>,
) -> StageState {
    let total = steps_for(s.time_us, scene.params.time_step_us);
    let mut snapshots = prev_snapshots;
    snapshots.push(("generated".into(), scene.clone()));
    StageState::at_start(StageKind::Relax, scene, total, snapshots, total == 0)
}

/// Start the compression of a relaxed scene: the punch is placed at the cut-off distance
/// above the highest tube end, moving down; the relaxed scene is kept as "relaxed".
pub fn start_compress(
    mut scene: Scene,
    s: &CompressSettings,
    prev_snapshots: Vec<(String, Scene)>,
) -> StageState {
    let mut snapshots = prev_snapshots;
    snapshots.push(("relaxed".into(), scene.clone()));
    let top = scene
        .tubes
        .iter()
        .map(|t| t.pos(t.n_elem()).z)
        .fold(f64::NEG_INFINITY, f64::max);
    let speed = s
        .speed_um_per_us
        .unwrap_or(scene.params.punch_speed_um_per_us);
    let z0 = top + stick_gap(&scene) + scene.params.cutoff_um;
    scene.punch = Some(Punch {
        z: z0,
        speed,
        z_first_contact: None,
    });
    // Steps to first contact plus to the target strain (an estimate: contact may come later).
    let travel = (z0 - top) + s.max_strain * top;
    let total = steps_for(travel / speed, scene.params.time_step_us);
    StageState::at_start(StageKind::Compress, scene, total, snapshots, false)
}

/// The sample that closes an interval: instantaneous values of the last step `rep` and
/// the means of `st.interval` (which the caller then resets).
fn sample(st: &StageState, rep: &StepReport) -> Sample {
    let scene = &st.scene;
    let acc = &st.interval;
    let area = scene.cell_area();
    let d = &scene.diagnostics;
    Sample {
        time: scene.time,
        bending_energy: rep.bending_energy,
        lj_energy: rep.field_energy,
        kinetic_energy: rep.kinetic_energy,
        punch_z: scene.punch.map_or(f64::NAN, |p| p.z),
        punch_force: rep.punch_force,
        strain: nominal_strain(scene),
        stress: rep.punch_force / area,
        constraint_residual: acc.max_residual,
        support_force: rep.support_force,
        bending_energy_mean: acc.mean(acc.bending_energy),
        lj_energy_mean: acc.mean(acc.lj_energy),
        kinetic_energy_mean: acc.mean(acc.kinetic_energy),
        punch_force_mean: acc.mean(acc.punch_force),
        support_force_mean: acc.mean(acc.support_force),
        strain_mean: acc.mean(acc.strain),
        stress_mean: acc.mean(acc.punch_force) / area,
        stuck_ends: rep.stuck_ends as f64,
        punch_attachments: d.punch_attachments as f64,
        punch_detachments: d.punch_detachments as f64,
    }
}

/// Add one step to the interval sums (`strain`: the strain the step's forces belong to).
fn accumulate(acc: &mut IntervalSums, rep: &StepReport, strain: f64) {
    acc.steps += 1;
    acc.bending_energy += rep.bending_energy;
    acc.lj_energy += rep.field_energy;
    acc.kinetic_energy += rep.kinetic_energy;
    acc.punch_force += rep.punch_force;
    acc.support_force += rep.support_force;
    acc.strain += strain;
    acc.max_residual = acc.max_residual.max(rep.max_residual);
}

/// Run a relax or compress stage to its end in one call of [`advance`] (so the samples do
/// not depend on how a caller would cut the run into calls).
pub fn finish<F: ForceField>(
    st: &mut StageState,
    relax: &RelaxSettings,
    compress: &CompressSettings,
    engine: &mut Engine<F>,
    progress: &mut dyn FnMut(u64, u64),
) -> Result<(), SimError> {
    advance(st, relax, compress, engine, u64::MAX, progress)
}

/// Advance a relax or compress stage by at most `max_steps` steps. `progress` is called
/// after every sample with (stage_step, stage_steps_total).
pub fn advance<F: ForceField>(
    st: &mut StageState,
    relax: &RelaxSettings,
    compress: &CompressSettings,
    engine: &mut Engine<F>,
    max_steps: u64,
    progress: &mut dyn FnMut(u64, u64),
) -> Result<(), SimError> {
    let every = match st.kind {
        StageKind::Relax => relax.sample_every.max(1),
        StageKind::Compress => compress.sample_every.max(1),
        _ => return Ok(()),
    };
    let mut taken = 0;
    while !st.done && taken < max_steps {
        // The steps up to the next sample run inside the engine's pool (one hand-over per
        // sample instead of one per step); `progress` is called here, outside.
        let budget = max_steps - taken;
        let (n, sampled) = engine.in_pool(|engine| {
            let mut n = 0;
            while !st.done && n < budget {
                n += 1;
                if step_once(st, relax, compress, engine, every)? {
                    return Ok((n, true));
                }
            }
            Ok::<_, SimError>((n, false))
        })?;
        taken += n;
        if sampled {
            progress(st.stage_step, st.stage_steps_total);
        }
    }
    Ok(())
}

/// One step of a relax or compress stage, with its sums, snapshots, samples and end
/// conditions; returns whether a sample was taken.
fn step_once<F: ForceField>(
    st: &mut StageState,
    relax: &RelaxSettings,
    compress: &CompressSettings,
    engine: &mut Engine<F>,
    every: u64,
) -> Result<bool, SimError> {
    let mut sampled = false;
    let strain_before = nominal_strain(&st.scene);
    let p = &st.scene.params;
    let warm = st.kind == StageKind::Relax && st.scene.time < p.relax_warmup_us;
    let k = if warm { p.relax_warmup_substeps } else { 1 };
    let rep = engine.step_substeps(&mut st.scene, st.stage_step, k)?;
    st.stage_step += 1;
    accumulate(&mut st.interval, &rep, strain_before);
    if st.kind == StageKind::Compress {
        // Snapshots at every multiple of the snapshot strain.
        let strain = nominal_strain(&st.scene);
        let kept = st
            .snapshots
            .iter()
            .filter(|(l, _)| l.starts_with("strain_"))
            .count();
        let next = (kept as f64 + 1.0) * compress.snapshot_every_strain;
        if compress.snapshot_every_strain > 0.0 && strain >= next {
            st.snapshots
                .push((format!("strain_{next:.4}"), st.scene.clone()));
        }
        // Done at the target strain, or if the punch reached the substrate without
        // ever touching a tube (nothing to measure, but no endless loop).
        let bottomed = st.scene.punch.is_some_and(|p| p.z <= stick_gap(&st.scene));
        if strain >= compress.max_strain || bottomed {
            st.done = true;
        }
    }
    if st.stage_step.is_multiple_of(every) || st.done || st.stage_step == st.stage_steps_total {
        let s = sample(st, &rep);
        st.interval = IntervalSums::default();
        st.series.push(s);
        sampled = true;
        if st.kind == StageKind::Relax {
            if st.stage_step >= st.stage_steps_total {
                st.done = true;
            }
            if relax.until_equilibrium && holds_at_end(&st.series, &relax.equilibrium) {
                st.done = true;
            }
        }
    }
    if st.kind == StageKind::Compress && st.stage_step >= st.stage_steps_total && !st.done {
        // Contact came later than estimated: extend the estimate, keep going.
        st.stage_steps_total += st.stage_steps_total / 10 + 1;
    }
    Ok(sampled)
}
