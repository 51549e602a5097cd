//! What enters a job's identity, and nothing else: the canonical encoding and the job id.
//!
//! # Canonical encoding, version 1 (`turfsim-job-canonical/1`)
//!
//! UTF-8 text. The first line is the encoding version `turfsim-job-canonical/1`; then one
//! line `key=value` per parameter, every line ending in `\n`, keys sorted bytewise
//! (`BTreeMap` order), no spaces. Keys and value forms:
//!
//! | key | value |
//! |---|---|
//! | `model_version` | `str:` + [`MODEL_VERSION`] |
//! | `grid.seed_density_per_um2` | f64, 1/um^2 |
//! | `grid.cone_angle_deg` | f64, degrees (`"pi/3"` and `"60deg"` both give 60) |
//! | `grid.realization` | u64 |
//! | `turf.n_tubes`, `turf.elements_per_tube` | u64 |
//! | `turf.element_length_um`, `turf.walk_step_um`, `turf.min_seed_spacing_um` | f64 |
//! | `turf.walk_angles` | `str:` + the name, only when it is not the default `uniform_phi` |
//! | `model.<name>` | every field of [`crate::model::ModelParams`] by its TOML name, after overrides (`ModelParams::fields`: a field skipped at its default is left out) |
//! | `relax.time_us` | f64 |
//! | `relax.until_equilibrium` | bool |
//! | `relax.equilibrium_window_us`, `relax.equilibrium_drift_tol`, `relax.equilibrium_kinetic_tol` | f64, the equilibrium criterion, only when `until_equilibrium` is true or the criterion is not the default (2026-12-24; before, `relax.equilibrium_tol` when `until_equilibrium`, for a kinetic-energy-only criterion: such jobs get new ids) |
//! | `compress.speed_um_per_us`, `compress.final_strain` | f64, only when the job compresses |
//! | `compress.model.<name>` | a model key the compression overrides (`[compress] model`), its value as the compression runs it; only for overridden keys, so jobs without overrides keep their ids |
//! | `stages` | `str:` + stage names joined by `,` (e.g. `generate,relax,analyse`) |
//!
//! Value forms: `f64:` + the IEEE-754 bits as 16 lower-case hex digits (`-0.0` is written as
//! `0.0`; NaN and infinities never get here, the campaign parser rejects them); `u64:` +
//! decimal; `bool:true` / `bool:false`; `str:` + the string as a JSON string literal.
//!
//! Not in the hash, on purpose: the campaign name, file paths, times, the checkpoint interval,
//! worker and thread counts (results do not depend on them), the report's wants (only the
//! stages and the compression strain they imply), the seed (derived from the hash) and a
//! `[[variant]]`'s name (a label; the parameters it sets are in the hash).
//!
//! `model.punch_speed_um_per_us` and `compress.speed_um_per_us` both stay in encoding 1 (the
//! job's model carries the `[compress]` speed), so ids planned before stage identities are
//! kept; a stage identity has the speed once, in the compression's.
//!
//! Job id = lower-case hex of blake3(canonical bytes). Job seed = the first 8 bytes of that
//! hash read as a little-endian u64. Changing how an existing key is written, or adding a
//! line every job has, changes every id: bump [`ENCODING_VERSION`] when you do, and update
//! the golden id in `tests/campaign.rs` (which guards it). A key written only away from its
//! default (like `turf.walk_angles` or the relaxation's equilibrium criterion) keeps the
//! ids of the jobs at the default.

use std::collections::BTreeMap;

use crate::model::fields::Scalar;

use super::job::{COMPRESSION_ONLY_MODEL_KEYS, GENERATION_MODEL_KEYS, JobParams};
use crate::model::ModelParams;
use crate::sim::StageKind;

/// Version line of the canonical encoding.
pub const ENCODING_VERSION: &str = "turfsim-job-canonical/1";

/// Version of the physics model. Bump whenever the physics changes any result, so that
/// jobs computed by an older model are not mistaken for current ones.
/// - 1: first release.
/// - 2: the projection refactors J every `jacobian_refresh_steps` steps (a new model
///   parameter), reordered band solve and constraint sums (last-bit differences), and the
///   generator's clearance measured in the contact's node-to-chord geometry.
/// - 3: the projection moves along M^-1 G^T dmu formed per element from the DOFs (no
///   stored gradients; last-bit differences), tube ends stuck to the punch no longer
///   interact with each other (they froze below r_min and loaded the punch), and the
///   sampled constraint residual is carried in the stage state across checkpoint chunks.
/// - 4: the paper's stick rule (a stuck end keeps x, y; z under the LJ wall law; detaches
///   past the cut-off and may stick again; stuck ends interact, only rigidly held ones are
///   exempt from each other), the top node's mass doubled
///   (`top_mass_factor`), and interval-mean series (forces and energies averaged over
///   every step of a sample interval).
/// - 5: elementary functions from `crate::detmath` instead of the host's C library (the
///   same bits on every machine: glibc's FMA and SSE2 variants of `pow`, `sin` differ in
///   the last bit, docs/determinism.md), and the friction law's power from a table
///   ([`crate::detmath::PowFixed`], within a few ulps): last-bit differences everywhere,
///   so every trajectory differs from model 4's.
/// - 6: implicit friction (`friction_scheme = "implicit"`, the new default): backward
///   Euler on the friction law at the end-of-step slip, after the projection, warm-started
///   from the friction memory the scene now carries (docs/contact.md); `explicit` is model
///   5's law. New model parameters `friction_scheme` and `friction_sweeps`. Completed
///   before any campaign used it (2026-12-22, the commit after 72c3a68): coloured
///   Gauss-Seidel sweeps to a tolerance without a second projection (new key
///   `friction_tol_um_per_us`; `friction_sweeps` is now their limit), and the
///   relaxation's warm-up (`relax_warmup_us`, `relax_warmup_substeps`). The new keys are
///   in every job's canonical text, so no job id of the first model-6 commits (cc1fb34 to
///   72c3a68) is reused with the new bits. On 2026-12-24 the friction law's solve moved to
///   u = phi(x) (the same root to 1e-14, so last-bit differences and different chaotic
///   trajectories) with the same keys, hence the same job ids as 0ebabc2: no ledger of
///   0ebabc2's bits was kept (its one campaign, relax_warmup, ran on a machine since
///   replaced), so none can be resumed with other bits. Also on 2026-12-24 the opt-in
///   `friction_projected_passes` and its `friction_anderson_depth` (docs/contact.md,
///   "Ending the step on the constraints"): at their default 0 they are left out of the
///   canonical text and the bits are model 6's, so no id changes; a job that sets one has
///   it in its text, hence its own id.
/// - 7: friction and constraints solved together (docs/contact.md, "One sweep a pass"):
///   16 projected passes of one coloured sweep each, mixed by Anderson depth 4
///   (`friction_projected_passes = 16`, `friction_sweeps = 1`,
///   `friction_anderson_depth = 4`, the new defaults), so that the step ends with the
///   contacts held (median end-of-step slip of a paper turf's held contacts under
///   compression 0.73 / 0.54 / 0.50 mm/s at 2 / 1 / 0.5 ps, below v_reg) instead of
///   model 6's friction reversing every ~9 steps. Both keys are now in every job's
///   canonical text and file (no longer skipped at 0); a text written before model 7
///   that leaves them out means 0 ([`crate::model::ModelParams::ABSENT_BEFORE_MODEL_7`]).
///   Model 6's friction stays as `friction_projected_passes = 0`, `friction_sweeps = 4`.
/// - 8: the projected passes answered to first order but the last
///   (`friction_linear_passes = true`, the new default; docs/contact.md, "Linear passes
///   (model 8)"): each of the first 15 passes changes only the contacts' nodes'
///   velocities, by the constrained tubes' linear response to its impulses (one band
///   solve a tube), and the last applies the step's impulses and projects. The same fixed
///   point as model 7's passes, to which the held contacts of a paper turf slip alike
///   (0.53 / 0.50 / 0.49 mm/s at 2 / 1 / 0.5 ps), at 0.70-0.76x model 7's compression
///   step and 0.51-0.64x its relaxation step; different chaotic trajectories. The key is in every text
///   and file model 8 writes; one written before reads as false
///   ([`crate::model::ModelParams::ABSENT_BEFORE_MODEL_8`]), model 7's passes, and
///   `friction_linear_passes = false` gives model 7's bits and content hashes.
pub const MODEL_VERSION: &str = "turfsim-model/8";

/// A job's identity: the canonical text, its blake3 hex and the derived seed.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct JobIdentity {
    /// The canonical encoding (the bytes that were hashed).
    pub canonical: String,
    /// blake3 of `canonical`, 64 lower-case hex digits.
    pub id: String,
    /// First 8 bytes of the hash, little-endian.
    pub seed: u64,
}

fn f64_value(x: f64) -> String {
    let x = if x == 0.0 { 0.0 } else { x };
    format!("f64:{:016x}", x.to_bits())
}

fn str_value(s: &str) -> String {
    format!("str:{}", serde_json::Value::String(s.to_string()))
}

/// The `relax.*` lines of a job (`with_record`: also the criterion when it is not the
/// default, since every job records its values): `relax.time_us`,
/// `relax.until_equilibrium`, and the criterion's three keys when it stops the relaxation.
fn relax_lines(job: &JobParams, with_record: bool, put: &mut impl FnMut(&str, String)) {
    let r = &job.relax;
    put("relax.time_us", f64_value(r.time_us));
    put(
        "relax.until_equilibrium",
        format!("bool:{}", r.until_equilibrium),
    );
    if r.until_equilibrium || (with_record && r.equilibrium != Default::default()) {
        put(
            "relax.equilibrium_window_us",
            f64_value(r.equilibrium.window_us),
        );
        put(
            "relax.equilibrium_drift_tol",
            f64_value(r.equilibrium.drift_tol),
        );
        put(
            "relax.equilibrium_kinetic_tol",
            f64_value(r.equilibrium.kinetic_tol),
        );
    }
}

/// The canonical encoding of a job (see the module documentation).
pub fn canonical(job: &JobParams) -> String {
    let mut m: BTreeMap<String, String> = BTreeMap::new();
    let mut put = |k: &str, v: String| {
        m.insert(k.to_string(), v);
    };
    put("model_version", str_value(MODEL_VERSION));
    put(
        "grid.seed_density_per_um2",
        f64_value(job.seed_density_per_um2),
    );
    put("grid.cone_angle_deg", f64_value(job.cone_angle_deg));
    put("grid.realization", format!("u64:{}", job.realization));
    let t = &job.turf;
    put("turf.n_tubes", format!("u64:{}", t.n_tubes));
    put(
        "turf.elements_per_tube",
        format!("u64:{}", t.elements_per_tube),
    );
    put("turf.element_length_um", f64_value(t.element_length_um));
    put("turf.walk_step_um", f64_value(t.walk_step_um));
    put("turf.min_seed_spacing_um", f64_value(t.min_seed_spacing_um));
    if !t.walk_angles.is_default() {
        put("turf.walk_angles", str_value(t.walk_angles.name()));
    }
    for (k, v) in model_values(&job.model) {
        put(&format!("model.{k}"), v);
    }
    // The criterion changes what the job records even where it does not stop the
    // relaxation.
    relax_lines(job, true, &mut put);
    if let Some(c) = &job.compress {
        put("compress.speed_um_per_us", f64_value(c.speed_um_per_us));
        put("compress.final_strain", f64_value(c.final_strain));
        if !c.model.is_empty() {
            let run = model_values(&job.compress_model());
            for (k, v) in run.into_iter().filter(|(k, _)| c.model.contains_key(k)) {
                put(&format!("compress.model.{k}"), v);
            }
        }
    }
    let stages: Vec<&str> = job.stages.iter().map(|s| s.name()).collect();
    put("stages", str_value(&stages.join(",")));
    text(ENCODING_VERSION, &m)
}

/// The model's fields as canonical values, by TOML key.
fn model_values(model: &ModelParams) -> Vec<(String, String)> {
    model
        .fields()
        .into_iter()
        .map(|(k, v)| {
            let value = match v {
                Scalar::F64(x) => f64_value(x),
                Scalar::U64(u) => format!("u64:{u}"),
                Scalar::Bool(b) => format!("bool:{b}"),
                Scalar::Str(s) => str_value(&s),
                other => {
                    panic!("model parameter {k} has a form the job hash does not know: {other:?}")
                }
            };
            (k, value)
        })
        .collect()
}

/// The version line, then `key=value` lines in key order.
fn text(version: &str, m: &BTreeMap<String, String>) -> String {
    let mut out = String::with_capacity(2048);
    out.push_str(version);
    out.push('\n');
    for (k, v) in m {
        out.push_str(k);
        out.push('=');
        out.push_str(v);
        out.push('\n');
    }
    out
}

/// Version line of a stage's canonical encoding ([`stage_identities`]).
pub const STAGE_ENCODING_VERSION: &str = "turfsim-stage-canonical/1";

/// A stage's identity: what it is, the canonical text of exactly what it reads, its id.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct StageIdentity {
    /// The stage.
    pub kind: StageKind,
    /// The canonical encoding (the bytes that were hashed).
    pub canonical: String,
    /// blake3 of `canonical`, 64 lower-case hex digits.
    pub id: String,
}

/// The identities of a job's stages, in its stage order.
///
/// # Stage encoding, version 1 (`turfsim-stage-canonical/1`)
///
/// The job encoding's line and value rules, with the version line
/// [`STAGE_ENCODING_VERSION`], `stage=str:"<name>"`, `from=str:"<id>"` (the identity of the
/// stage it starts from; absent for the generation) and `model_version`, plus exactly what
/// the stage reads ([`super::job`]'s rule):
///
/// | stage | keys |
/// |---|---|
/// | generate | `grid.*`, `turf.*` (as in the job's text), `model.<k>` for [`GENERATION_MODEL_KEYS`] |
/// | relax | `relax.*`, `model.<k>` for every model key but [`COMPRESSION_ONLY_MODEL_KEYS`] |
/// | compress | `compress.speed_um_per_us`, `compress.final_strain`, `model.<k>` of the model the compression runs ([`JobParams::compress_model`]) but the punch speed |
/// | analyse | nothing more |
///
/// A finished stage is reused by every job of the ledger with the same stage id
/// (`src/campaign/store/stages.rs`); nothing else of the job (its other stages, its id,
/// its `[[variant]]` label) enters it.
pub fn stage_identities(job: &JobParams) -> Vec<StageIdentity> {
    let mut out: Vec<StageIdentity> = Vec::new();
    for &kind in &job.stages {
        let mut m: BTreeMap<String, String> = BTreeMap::new();
        let mut put = |k: &str, v: String| {
            m.insert(k.to_string(), v);
        };
        put("model_version", str_value(MODEL_VERSION));
        put("stage", str_value(kind.name()));
        if let Some(prev) = out.last() {
            put("from", str_value(&prev.id));
        }
        match kind {
            StageKind::Generate => {
                let job_text = canonical(job);
                for line in job_text.lines().skip(1) {
                    if let Some((k, v)) = line.split_once('=')
                        && (k.starts_with("grid.") || k.starts_with("turf."))
                    {
                        put(k, v.to_string());
                    }
                }
                for (k, v) in model_values(&job.model) {
                    if GENERATION_MODEL_KEYS.contains(&k.as_str()) {
                        put(&format!("model.{k}"), v);
                    }
                }
            }
            StageKind::Relax => {
                for (k, v) in model_values(&job.relax_model()) {
                    if !COMPRESSION_ONLY_MODEL_KEYS.contains(&k.as_str()) {
                        put(&format!("model.{k}"), v);
                    }
                }
                // The end state depends on the criterion only where it stops the stage.
                relax_lines(job, false, &mut put);
            }
            StageKind::Compress => {
                for (k, v) in model_values(&job.compress_model()) {
                    if k != "punch_speed_um_per_us" {
                        put(&format!("model.{k}"), v);
                    }
                }
                if let Some(c) = &job.compress {
                    put("compress.speed_um_per_us", f64_value(c.speed_um_per_us));
                    put("compress.final_strain", f64_value(c.final_strain));
                }
            }
            StageKind::Analyse => {}
        }
        let canonical = text(STAGE_ENCODING_VERSION, &m);
        let id = blake3::hash(canonical.as_bytes()).to_hex().to_string();
        out.push(StageIdentity {
            kind,
            canonical,
            id,
        });
    }
    out
}

/// Identity of a job: canonical text, id and seed.
pub fn identity(job: &JobParams) -> JobIdentity {
    let canonical = canonical(job);
    let hash = blake3::hash(canonical.as_bytes());
    let bytes = hash.as_bytes();
    let mut first = [0u8; 8];
    first.copy_from_slice(&bytes[..8]);
    JobIdentity {
        id: hash.to_hex().to_string(),
        seed: u64::from_le_bytes(first),
        canonical,
    }
}

/// Short form of a job id (or any hash) for messages: its first 12 hex digits.
pub fn short(id: &str) -> &str {
    &id[..id.len().min(12)]
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn float_rule_is_exact_and_signless_at_zero() {
        assert_eq!(f64_value(25.0), "f64:4039000000000000");
        assert_eq!(f64_value(-0.0), f64_value(0.0));
        assert_ne!(
            f64_value(0.1),
            f64_value(f64::from_bits(0.1f64.to_bits() + 1))
        );
    }
}
