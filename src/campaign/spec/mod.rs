//! Campaign files (TOML): parsing, validation with file lines, and expansion into jobs
//! (by [`super::plan`]; a job's parameters are [`super::job`]'s).
//!
//! # Format
//!
//! ```toml
//! [campaign]
//! name = "demo"                      # [A-Za-z0-9_-]+, names the run folder runs/<name>/
//! description = "free text"          # optional
//!
//! [grid]                             # jobs = densities x angles x realizations
//! seed_density_per_um2 = [50, 100]   # rho_S, 1/um^2, each > 0
//! cone_angle = ["pi/3", "45deg"]     # alpha in (0, 180] deg; a unit is required:
//!                                    # "pi", "pi/3", "2pi/3", "2*pi/3", "60deg", "1.0472rad"
//! realizations = 2                   # independent turfs per grid point (>= 1);
//!                                    # omitted with [ensemble]
//!
//! [ensemble]                         # optional: adaptive ensembles (campaign/ensemble.rs)
//! target = { sigma_b = 0.1, modulus = 0.15 }  # relative 95 % half-widths, in (0, 1];
//!                                    # observables: see OBSERVABLES; needs [compress]
//! min = 4                            # realizations every point starts with (>= 2)
//! max = 24                           # most a point grows to (>= min)
//! batch = 2                          # realizations added per growth step (default 2)
//!
//! [turf]
//! n_tubes = 10                       # >= 1
//! elements_per_tube = 30             # >= 1
//! element_length_um = 0.1            # > 0
//! walk_step_um = 1.0                 # random-walk step w, > 0 (SPEC 6: 1 um)
//! min_seed_spacing_um = 0.025        # >= 0, default 0.025; infeasible spacings refused
//! walk_angles = "uniform_phi"        # optional: eq. (16) as printed, phi uniform in
//!                                    # [0, alpha/2] (default); "uniform_cone": directions
//!                                    # uniform over the cone's solid angle
//!
//! [model]                            # optional overrides of ModelParams (same key names)
//! time_step_us = 2e-6
//!
//! [relax]
//! time_us = 0.2                      # relaxation time (the cap when until_equilibrium)
//! until_equilibrium = false          # optional; stop at the equilibrium criterion
//! equilibrium_window_us = 0.02       # optional: the criterion (docs/model.md, "When a
//! equilibrium_drift_tol = 1e-3       #   relaxation is done"), what until_equilibrium
//! equilibrium_kinetic_tol = 1e-3     #   stops at and what every job records
//!
//! [compress]                         # optional; default speed 3 m/s
//! speed_um_per_us = 3.0              # punch speed (= m/s); not settable in [model]
//! max_strain = 0.3                   # optional: compress to this strain instead
//! model = { time_step_us = 1e-6 }    # optional: model keys of the compression alone (not
//!                                    # the punch speed, the generator's keys,
//!                                    # jacobian_refresh_steps, relax_warmup_*): the
//!                                    # relaxation runs [model], so compressions that differ
//!                                    # here start from the same relaxed turf (job.rs)
//!
//! [checkpoint]                       # optional
//! every_steps = 1000                 # a multiple of model.jacobian_refresh_steps; default 1000
//!                                    # rounded up to one (1008 at a refresh of 16)
//! keep = 3                           # mid-stage checkpoints kept per job (default 3)
//!
//! [report]
//! wants = ["table1", "fit18"]        # see WANTS
//! figures = ["stress_strain"]        # optional, see FIGURES
//!
//! [slurm]                            # optional: `campaign submit --slurm` (docs/slurm.md)
//! account = "proj123"                # --account
//! partition = "short"                # --partition
//! time = "2:00:00"                   # --time, Slurm formats: "30", "H:MM:SS", "D-HH:MM:SS"
//! cpus_per_task = 2                  # --cpus-per-task, also the threads per job (default 1)
//! max_parallel = 50                  # array throttle %M (default none)
//! warn_secs = 300                    # SIGUSR1 this long before the time limit (default 300)
//! requeue = true                     # --requeue (default true)
//! job_name = "turf-demo"             # --job-name (default turfsim-<campaign name>)
//! turfsim = "/home/me/bin/turfsim"   # binary the tasks run (default: the submitting one)
//! setup = ["module load hdf5"]       # shell lines before the task starts
//! directives = ["--mem=2G"]          # further #SBATCH options, long form
//!
//! [[variant]]                        # optional, repeatable: the campaign once per variant
//! name = "reference"                 # label (A-Z a-z 0-9 _ - . + =); the first is the
//!                                    # report's reference
//! [[variant]]
//! name = "stiff_lj"
//! model = { lj_eps_over_sigma_pn = 9000.0 }   # laid over [model]
//! turf = { walk_angles = "uniform_cone" }     # laid over [turf]
//! compress = { speed_um_per_us = 1.0 }        # laid over [compress] (its model key by key)
//!
//! [series]                           # optional, instead of [[variant]]: one variant per value
//! key = "compress.speed_um_per_us"   # model.<k>, compress.speed_um_per_us,
//!                                    # compress.max_strain or compress.model.<k>
//! values = [10.0, 3.0, 1.0, 0.3]     # the first is the reference; variant names
//!                                    # "<last part of key>=<value>"
//! tolerance = { sigma_b = 0.05 }     # optional: adaptive (campaign/series.rs): values run in
//!                                    # order until the paired difference of neighbours is
//!                                    # within +- 5 % (95 % interval); the value converged is
//!                                    # recorded (status, report)
//! ```
//!
//! `[[variant]]`: every variant is validated as the whole file would be with its overrides;
//! jobs are interleaved (grid point, realization, variant). The label never enters a job's
//! id (a variant without overrides has the ids of the file without variants), and
//! model-only variants relax the first variant's very turfs (paired), and variants that
//! differ only in what the compression reads compress the very relaxed turfs (stages
//! addressed by content: the relaxation is computed once and shared). Not yet combinable
//! with `[ensemble]`.
//!
//! `[slurm]` never enters a job's id: where a job runs does not change its results.
//!
//! Angle forms: a string with a unit (`deg`, `rad`, or a multiple of `pi`). A bare number is
//! refused, because `1.047` (radians) and `60` (degrees) would both be accepted silently.
//! Angles are kept in degrees; `k*pi/n` becomes exactly `180*k/n` degrees, so `"pi/3"` and
//! `"60deg"` are the same job.
//!
//! # Stages from the report (SPEC 9)
//!
//! Every job generates, relaxes and analyses. It compresses only when some requested item
//! needs compression, and then to the largest strain any of them needs plus
//! [`STRAIN_MARGIN`] (so a measurement at strain 0.1 sits inside the recorded curve), or to
//! `[compress] max_strain` when that is given (it may not be below the need).
//!
//! Errors name the key (`grid.cone_angle`) and the line of the file.
//!
//! # Memory
//!
//! Parsing depends on the file alone: a job is refused here only when its estimated memory
//! ([`super::resources::memory_bytes`]) exceeds [`super::resources::MAX_JOB_BYTES`] (1 TiB)
//! on any host. The memory of the machine is checked by `campaign plan` (one job) and
//! `campaign run` (the jobs at once), never by the parser (issue 29).
//!
//! # Sections
//!
//! One file a section of the campaign file, each checking its section; [`CampaignSpec`]
//! calls them in the order the checks run (the first error found is the one reported), and
//! reads `[campaign]` itself:
//! - `raw.rs`: the file as serde reads it (the `Raw*` tables; unknown keys refused);
//! - `ctx.rs`: where in the file an error is (its line and dotted key), numbers in messages;
//! - `grid.rs`: `[grid]` and `[turf]`: densities, angles, realizations, the turf, the
//!   periodic cell and a job's size;
//! - `ensemble.rs`: `[ensemble]` (targets, min, max, batch);
//! - `report.rs`: `[report]`: the items ([`WANTS`]), the figures ([`FIGURES`]) and the
//!   strain they need;
//! - `stages.rs`: `[compress]`, `[relax]` and `[checkpoint]`;
//! - `model.rs`: `[model]`, and `[compress] model` with the keys it may not set;
//! - `slurm.rs`: `[slurm]` (the settings of `campaign submit --slurm`);
//! - `series.rs`: `[series]` (one variant per value);
//! - `variant.rs`: `[[variant]]` (the file once per variant, the jobs interleaved).

mod ctx;
mod ensemble;
mod grid;
mod model;
mod raw;
mod report;
mod series;
mod slurm;
mod stages;
mod variant;

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

pub use super::job::{CompressParams, JobParams, RelaxParams, TurfParams};
pub use super::plan::PlannedJob;
use super::plan::expand_grid;
use super::slurm::options::SlurmSettings;
use crate::sim::StageKind;
use ctx::Ctx;
pub use ctx::short_num;
pub use grid::parse_angle_deg;
use raw::{RawCampaign, RawFile};
pub use report::{FIGURES, WANTS};

/// Strain recorded beyond the largest strain a measurement needs.
pub const STRAIN_MARGIN: f64 = 0.01;

/// Least strain past a needed one at which an explicit `compress.max_strain` may stop: the
/// half-width of the measurement windows (sigma_b averages strain 0.1 +- 0.005) plus half a
/// sample interval's worth of strain for the interval means.
pub const WINDOW_MARGIN: f64 = 0.006;

/// A parsed, validated campaign file.
#[derive(Debug, Clone)]
pub struct CampaignSpec {
    /// `[campaign] name`.
    pub name: String,
    /// `[campaign] description` (may be empty).
    pub description: String,
    /// The file it came from.
    pub source: PathBuf,
    /// blake3 of the file's bytes.
    pub source_blake3: String,
    /// Jobs in grid order (density, then angle, then realization).
    pub jobs: Vec<PlannedJob>,
    /// Checkpoint interval, steps.
    pub checkpoint_every: u64,
    /// Mid-stage checkpoints kept per job.
    pub checkpoint_keep: u32,
    /// `[report] wants`.
    pub wants: Vec<String>,
    /// `[report] figures`.
    pub figures: Vec<String>,
    /// Remarks for the user (e.g. a `[compress]` section that nothing needs).
    pub notes: Vec<String>,
    /// `[slurm]` (all unset when the table is absent).
    pub slurm: SlurmSettings,
    /// `[ensemble]`: grid points grow realizations until their intervals are narrow enough
    /// (None: `grid.realizations` fixed realizations).
    pub ensemble: Option<Ensemble>,
    /// `[series]` (None without one).
    pub series: Option<Series>,
}

/// A `[series]`: one variant per value of `key`; with a `tolerance`, adaptive
/// ([`super::series`]): values are run in order until neighbours agree within it.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Series {
    /// The key varied (`compress.speed_um_per_us`, ...).
    pub key: String,
    /// The variant name of each value, in order (the first is the reference).
    pub names: Vec<String>,
    /// Relative tolerance of the neighbours' paired difference, by observable
    /// ([`OBSERVABLES`]); empty: not adaptive (every value runs).
    pub tolerance: BTreeMap<String, f64>,
}

impl Series {
    /// Whether the series stops itself (it has a tolerance).
    pub fn adaptive(&self) -> bool {
        !self.tolerance.is_empty()
    }
}

/// Observables an `[ensemble] target` may name (recorded per job by the executor,
/// [`crate::campaign::StageExecutor::observables`]), with what they are.
pub const OBSERVABLES: &[(&str, &str)] = &[
    ("modulus", "initial modulus E, MPa"),
    ("sigma_b", "post-buckling stress at strain 0.1, MPa"),
    ("first_peak", "first peak stress, MPa"),
    ("wavelength", "buckling half-wavelength, um"),
];

/// Adaptive ensembles (`[ensemble]`): every grid point starts with `min` realizations;
/// once realizations 0..k-1 of a point are all done, the point grows by `batch` (up to
/// `max`) while the 95 % interval of any target observable is wider than its target
/// (relative half-width, |hi - lo| / 2 / |mean|). The decision at k depends only on those
/// k results, so the realizations a point ends with are the same for any worker count,
/// interruption or scheduler.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Ensemble {
    /// Relative 95 % half-width targets by observable ([`OBSERVABLES`]).
    pub target: BTreeMap<String, f64>,
    /// Realizations every point starts with (>= 2).
    pub min: u32,
    /// Most realizations a point may grow to.
    pub max: u32,
    /// Realizations added at each growth step (default 2).
    pub batch: u32,
}

/// Why a campaign file was refused.
#[derive(Debug, thiserror::Error)]
pub enum SpecError {
    /// The file could not be read.
    #[error("{file}: cannot read: {cause}")]
    Read {
        /// File name.
        file: String,
        /// Cause (in the message, so not the error's `source`).
        cause: std::io::Error,
    },
    /// Syntax, unknown key, wrong type or an impossible value.
    #[error("{}", at(file, *line, key, message))]
    Invalid {
        /// File name.
        file: String,
        /// 1-based line, when known.
        line: Option<usize>,
        /// Dotted key (`grid.cone_angle`), empty when the parser gave none.
        key: String,
        /// What is wrong.
        message: String,
    },
}

fn at(file: &str, line: Option<usize>, key: &str, message: &str) -> String {
    let mut s = file.to_string();
    if let Some(l) = line {
        s.push_str(&format!(": line {l}"));
    }
    if !key.is_empty() {
        s.push_str(&format!(": `{key}`"));
    }
    s.push_str(": ");
    s.push_str(message);
    s
}

/// Longest campaign name (it names folders, Slurm jobs and files).
pub const MAX_NAME_LEN: usize = 64;

/// Smallest cone angle, degrees: below it the walk is straight to rounding.
pub const MIN_CONE_ANGLE_DEG: f64 = 0.01;

/// Most steps one stage may take (at 2 ps, 20 ms of simulated time: months of computing).
pub const MAX_STAGE_STEPS: f64 = 1e10;

/// Most jobs one campaign file may plan (the paper's grid with 24 realizations per point is
/// ~250; each planned job costs a ledger row and a folder).
pub const MAX_JOBS: u64 = 100_000;

/// Longest checkpoint interval, steps (more than any stage takes: [`MAX_STAGE_STEPS`]).
pub const MAX_CHECKPOINT_EVERY: u64 = 1_000_000_000_000;

/// Shortest element, um (1 nm: a twentieth of the paper's tube diameter).
pub const MIN_ELEMENT_LENGTH_UM: f64 = 1e-3;

/// Longest element, um (1 mm).
pub const MAX_ELEMENT_LENGTH_UM: f64 = 1e3;

/// Default steps between checkpoints, rounded up to a multiple of
/// `model.jacobian_refresh_steps` (1000 at the default refresh of 8).
pub const DEFAULT_CHECKPOINT_EVERY: u64 = 1000;

/// Default minimum seed spacing, um (SPEC 6).
pub const DEFAULT_MIN_SEED_SPACING_UM: f64 = 0.025;
/// Random sequential adsorption jams at this coverage; spacings that need more are refused.
pub const RSA_JAMMING_COVERAGE: f64 = 0.547;
/// Coverage above which a spacing is refused as practically infeasible (tries explode near
/// jamming).
pub const MAX_SEED_COVERAGE: f64 = 0.5;

impl CampaignSpec {
    /// Read and parse a campaign file.
    pub fn from_file(path: &Path) -> Result<CampaignSpec, SpecError> {
        let text = std::fs::read_to_string(path).map_err(|cause| SpecError::Read {
            file: path.display().to_string(),
            cause,
        })?;
        Self::from_str_named(&text, path)
    }

    /// Parse campaign text; `path` is used in messages and recorded as the source.
    pub fn from_str_named(text: &str, path: &Path) -> Result<CampaignSpec, SpecError> {
        let file = path.display().to_string();
        let cx = Ctx { file: &file, text };
        let raw: RawFile = match toml::from_str(text) {
            Ok(r) => r,
            Err(e) => {
                let key = e.span().map(|sp| cx.key_at(sp.start)).unwrap_or_default();
                return cx.err(e.span(), &key, e.message().trim().to_string());
            }
        };
        if let Some(series) = &raw.series {
            Self::with_series(&cx, &raw, series, text, path)
        } else if raw.variant.is_empty() {
            Self::from_raw(&cx, &raw, text, path)
        } else {
            Self::with_variants(&cx, &raw, text, path)
        }
    }

    /// A campaign without `[[variant]]` tables, from its parsed file: one function per
    /// section, in the order the checks run (the first error found is the one reported).
    fn from_raw(
        cx: &Ctx,
        raw: &RawFile,
        text: &str,
        path: &Path,
    ) -> Result<CampaignSpec, SpecError> {
        let name = parse_campaign_name(cx, &raw.campaign)?;
        let densities = grid::parse_densities(cx, &raw.grid)?;
        let angles = grid::parse_angles(cx, &raw.grid)?;
        let ensemble = ensemble::parse_ensemble(cx, raw)?;
        let max_span = raw.ensemble.as_ref().map(|e| e.max.span());
        let realizations =
            grid::parse_realizations(cx, &raw.grid, &ensemble, max_span, &densities, &angles)?;
        let turf = grid::parse_turf(cx, &raw.turf, &densities)?;
        let report::ReportNeeds {
            wants,
            figures,
            need,
            need_by,
        } = report::parse_report(cx, &raw.report)?;
        let mut notes = Vec::new();
        let compress = stages::parse_compress(cx, raw, need, &need_by, &mut notes)?;
        let model = model::parse_model(cx, raw, &compress, &mut notes)?;
        let compress = model::parse_compress_model(cx, raw, &model, compress)?;
        grid::check_cell(cx, &raw.grid, &raw.turf, &turf, &model, &densities)?;
        grid::check_job_size(cx, &raw.turf, &turf, compress.as_ref())?;
        let relax = stages::parse_relax(cx, raw, &turf, &model, &compress)?;
        let (every, keep) = stages::parse_checkpoint(cx, raw, &model)?;

        let mut stages = vec![StageKind::Generate, StageKind::Relax];
        if compress.is_some() {
            stages.push(StageKind::Compress);
        } else if let (Some(_), Some(e)) = (&ensemble, &raw.ensemble) {
            // A [compress] table alone does not compress: the report's wants decide.
            return cx.err(
                Some(e.target.span()),
                "ensemble.target",
                format!(
                    "the observables are measured in compression, and this campaign never \
                     compresses ([report] wants {} need none): want a compression item (sigma_b, \
                     modulus, ...) or remove [ensemble]",
                    if wants.is_empty() {
                        "nothing".to_string()
                    } else {
                        wants.join(", ")
                    }
                ),
            );
        }
        stages.push(StageKind::Analyse);
        // The report draws these figures from its first compressed job.
        let undrawable: Vec<&str> = figures
            .iter()
            .map(String::as_str)
            .filter(|f| compress.is_none() && matches!(*f, "turf" | "energies"))
            .collect();
        if !undrawable.is_empty() {
            notes.push(format!(
                "[report] figures {}: drawn from a compressed job, and no job of this campaign \
                 compresses (no wanted item needs it): the report will not have them",
                undrawable.join(", ")
            ));
        }

        let template = JobParams {
            seed_density_per_um2: densities[0],
            cone_angle_deg: angles[0],
            realization: 0,
            turf,
            model,
            relax,
            compress,
            stages,
            seed: 0,
            variant: String::new(),
        };
        let jobs = expand_grid(&densities, &angles, realizations, &template);

        let slurm = match &raw.slurm {
            None => SlurmSettings::default(),
            Some(r) => slurm::slurm_settings(cx, r)?,
        };

        Ok(CampaignSpec {
            name,
            description: raw.campaign.description.clone(),
            source: path.to_path_buf(),
            source_blake3: blake3::hash(text.as_bytes()).to_hex().to_string(),
            jobs,
            checkpoint_every: every,
            checkpoint_keep: keep,
            wants,
            figures,
            notes,
            slurm,
            ensemble,
            series: None,
        })
    }

    /// Ids of every job this file describes: its planned jobs, and with an `[ensemble]`
    /// every realization up to the maximum (the ones a point may grow to).
    pub fn described_ids(&self) -> std::collections::BTreeSet<String> {
        let mut ids: std::collections::BTreeSet<String> =
            self.jobs.iter().map(|j| j.identity.id.clone()).collect();
        if let Some(e) = &self.ensemble {
            for j in self.jobs.iter().filter(|j| j.params.realization == 0) {
                for r in e.min..e.max {
                    ids.insert(j.params.with_realization(r).identity.id);
                }
            }
        }
        ids
    }
}

/// `[campaign] name`: it names folders and Slurm jobs and is passed on command lines.
fn parse_campaign_name(cx: &Ctx, c: &RawCampaign) -> Result<String, SpecError> {
    let name = c.name.get_ref().clone();
    if name.is_empty()
        || name.len() > MAX_NAME_LEN
        || !name.starts_with(|c: char| c.is_ascii_alphanumeric())
        || !name
            .chars()
            .all(|c| c.is_ascii_alphanumeric() || c == '_' || c == '-')
    {
        let shown: String = name.chars().take(40).collect();
        let more = if name.chars().count() > 40 { "..." } else { "" };
        return cx.err(
            Some(c.name.span()),
            "campaign.name",
            format!(
                "\"{shown}{more}\" ({} characters) must be 1 to {MAX_NAME_LEN} characters of A-Z a-z 0-9 _ -, starting with a letter or digit (it names folders and is passed on command lines)",
                name.chars().count()
            ),
        );
    }
    Ok(name)
}
