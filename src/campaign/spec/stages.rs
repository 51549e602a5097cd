//! The stages' sections: `[compress]` (speed and final strain, from what the report
//! needs), `[relax]` (time and equilibrium criterion, the stages' step counts bounded) and
//! `[checkpoint]`.

use std::collections::BTreeMap;

use toml::Spanned;

use super::ctx::{Ctx, short_num};
use super::raw::RawFile;
use super::{
    CompressParams, DEFAULT_CHECKPOINT_EVERY, MAX_CHECKPOINT_EVERY, MAX_STAGE_STEPS, RelaxParams,
    STRAIN_MARGIN, SpecError, TurfParams, WINDOW_MARGIN,
};
use crate::model::ModelParams;
use crate::sim::equilibrium::EquilibriumCriterion;

/// `[compress]` for the strain the report needs (None when nothing needs compression; a
/// `[compress]` section then only earns a note).
pub(super) fn parse_compress(
    cx: &Ctx,
    raw: &RawFile,
    need: Option<f64>,
    need_by: &str,
    notes: &mut Vec<String>,
) -> Result<Option<CompressParams>, SpecError> {
    let default_speed = ModelParams::default().punch_speed_um_per_us;
    let compress = match need {
        None => {
            if raw.compress.is_some() {
                notes.push("no requested item needs compression: [compress] is ignored and no job compresses".to_string());
            }
            None
        }
        Some(s) => {
            let (speed, max_strain) = match &raw.compress {
                None => (default_speed, None),
                Some(c) => (
                    match &c.speed_um_per_us {
                        None => default_speed,
                        Some(v) => cx.positive(v, "compress.speed_um_per_us", "um/us")?,
                    },
                    c.max_strain.as_ref(),
                ),
            };
            let final_strain = match max_strain {
                None => s + STRAIN_MARGIN,
                Some(m) => {
                    let x = *m.get_ref();
                    if !(x.is_finite() && x > 0.0 && x < 1.0) {
                        return cx.err(
                            Some(m.span()),
                            "compress.max_strain",
                            format!("must be in (0, 1), got {}", short_num(x)),
                        );
                    }
                    if x < s {
                        return cx.err(
                            Some(m.span()),
                            "compress.max_strain",
                            format!(
                                "{x} stops compression before strain {s}, which `{need_by}` needs"
                            ),
                        );
                    }
                    // The measurements average over windows that reach past the strain
                    // they are read at (sigma_b: +- 0.005), and interval means trail
                    // the stop by half a sample interval.
                    if x < s + WINDOW_MARGIN {
                        return cx.err(
                            Some(m.span()),
                            "compress.max_strain",
                            format!(
                                "{x} stops compression inside the measurement window of `{need_by}` (strain {s} +- 0.005): use at least {:.3}",
                                s + WINDOW_MARGIN
                            ),
                        );
                    }
                    x
                }
            };
            Some(CompressParams {
                speed_um_per_us: speed,
                final_strain,
                model: BTreeMap::new(),
            })
        }
    };
    Ok(compress)
}

/// `[relax]`, with the step counts of relaxation and compression bounded.
pub(super) fn parse_relax(
    cx: &Ctx,
    raw: &RawFile,
    turf: &TurfParams,
    model: &ModelParams,
    compress: &Option<CompressParams>,
) -> Result<RelaxParams, SpecError> {
    let r = &raw.relax;
    let time_us = cx.positive(&r.time_us, "relax.time_us", "us")?;
    if time_us < model.time_step_us {
        return cx.err(
            Some(r.time_us.span()),
            "relax.time_us",
            format!(
                "{time_us} us is shorter than one time step ({} us)",
                model.time_step_us
            ),
        );
    }
    // Step counts: a stage of more steps than MAX_STAGE_STEPS is a typo (1e300 us), not
    // a run anyone can wait for, and its count would not fit the step counters.
    let relax_steps = time_us / model.time_step_us;
    if relax_steps > MAX_STAGE_STEPS {
        return cx.err(
            Some(r.time_us.span()),
            "relax.time_us",
            format!(
                "{time_us:.4e} us is {relax_steps:.3e} steps of {} us, more than the {MAX_STAGE_STEPS:.0e} steps a stage may take",
                model.time_step_us
            ),
        );
    }
    if let Some(c) = compress {
        // The punch travels at most the tube length times the strain (plus the gap).
        let length = turf.elements_per_tube as f64 * turf.element_length_um;
        let travel = length * c.final_strain + model.cutoff_um;
        // The compression's own step ([compress] model), else [model]'s.
        let dt = c
            .model
            .get("time_step_us")
            .and_then(|v| v.parse::<f64>().ok())
            .unwrap_or(model.time_step_us);
        let steps = travel / c.speed_um_per_us / dt;
        if steps > MAX_STAGE_STEPS {
            let span = raw
                .compress
                .as_ref()
                .and_then(|c| c.speed_um_per_us.as_ref())
                .map(|v| v.span());
            return cx.err(
                span,
                "compress.speed_um_per_us",
                format!(
                    "{:.4e} um/us moves the punch {travel:.3} um in up to {steps:.3e} steps of {dt} us, more than the {MAX_STAGE_STEPS:.0e} steps a stage may take",
                    c.speed_um_per_us
                ),
            );
        }
    }
    if let Some(v) = &r.equilibrium_tol {
        return cx.err(
            Some(v.span()),
            "relax.equilibrium_tol",
            "the kinetic-energy-only criterion it set was replaced on 2026-12-24 by one on the potential-energy drift and the kinetic energy: set equilibrium_drift_tol and equilibrium_kinetic_tol (defaults 1e-3, relative to the bending energy) and equilibrium_window_us (default 0.02) instead (docs/model.md, \"When a relaxation is done\")".into(),
        );
    }
    let d = EquilibriumCriterion::default();
    let criterion_key = |v: &Option<Spanned<f64>>, key: &str, unit: &str, default: f64| match v {
        None => Ok(default),
        Some(v) => cx.positive(v, key, unit),
    };
    let equilibrium = EquilibriumCriterion {
        window_us: criterion_key(
            &r.equilibrium_window_us,
            "relax.equilibrium_window_us",
            "us",
            d.window_us,
        )?,
        drift_tol: criterion_key(
            &r.equilibrium_drift_tol,
            "relax.equilibrium_drift_tol",
            "dimensionless",
            d.drift_tol,
        )?,
        kinetic_tol: criterion_key(
            &r.equilibrium_kinetic_tol,
            "relax.equilibrium_kinetic_tol",
            "dimensionless",
            d.kinetic_tol,
        )?,
    };
    // A window longer than the relaxation is never evaluated: refused where it was asked
    // for (the default window on a short test relaxation only records NaN).
    let asked = r.until_equilibrium || r.equilibrium_window_us.is_some();
    if asked && equilibrium.window_us > time_us {
        let span = r
            .equilibrium_window_us
            .as_ref()
            .map(|v| v.span())
            .or(Some(r.time_us.span()));
        return cx.err(
            span,
            "relax.equilibrium_window_us",
            format!(
                "the criterion's window ({} us) is longer than the relaxation ({time_us} us): it could never be evaluated",
                equilibrium.window_us
            ),
        );
    }
    let relax = RelaxParams {
        time_us,
        until_equilibrium: r.until_equilibrium,
        equilibrium_tol: None,
        equilibrium,
    };
    Ok(relax)
}

/// `[checkpoint]`: the interval (a multiple of the projection's refresh interval) and the
/// mid-stage checkpoints kept.
pub(super) fn parse_checkpoint(
    cx: &Ctx,
    raw: &RawFile,
    model: &ModelParams,
) -> Result<(u64, u32), SpecError> {
    // The default interval is the first multiple of the refresh interval from
    // DEFAULT_CHECKPOINT_EVERY: chunks of a stage end only where the projection matrices
    // are refactored anyway, so the bits do not depend on where a run was cut.
    let k = model.jacobian_refresh_steps;
    let (mut every, mut keep) = (DEFAULT_CHECKPOINT_EVERY.div_ceil(k) * k, 3u32);
    if let Some(c) = &raw.checkpoint {
        if let Some(e) = &c.every_steps {
            if *e.get_ref() == 0 {
                return cx.err(
                    Some(e.span()),
                    "checkpoint.every_steps",
                    "must be >= 1".into(),
                );
            }
            every = *e.get_ref();
            if every > MAX_CHECKPOINT_EVERY {
                return cx.err(
                    Some(e.span()),
                    "checkpoint.every_steps",
                    format!(
                        "must be at most {MAX_CHECKPOINT_EVERY} (10^12 steps, more than any stage takes; \
                         stage ends are checkpointed whatever the interval), got {every}"
                    ),
                );
            }
            if !every.is_multiple_of(k) {
                return cx.err(
                    Some(e.span()),
                    "checkpoint.every_steps",
                    format!(
                        "must be a multiple of model.jacobian_refresh_steps ({k}): a resumed \
                         run repeats the uninterrupted one bit for bit only from a step at \
                         which the projection matrices are refactored"
                    ),
                );
            }
        }
        if let Some(k) = &c.keep {
            if *k.get_ref() == 0 {
                return cx.err(Some(k.span()), "checkpoint.keep", "must be >= 1".into());
            }
            keep = *k.get_ref();
        }
    }
    Ok((every, keep))
}
