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

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use serde::Deserialize;
use toml::Spanned;

pub use super::job::{CompressParams, JobParams, RelaxParams, TurfParams};
pub use super::plan::PlannedJob;
use super::plan::expand_grid;
use super::slurm::options::{SlurmSettings, check_directive, check_word, parse_time};
use crate::model::{ModelParams, ParamError};
use crate::sim::StageKind;
use crate::sim::equilibrium::EquilibriumCriterion;
use crate::turf::WalkAngles;

/// Strain recorded beyond the largest strain a measurement needs.
pub const STRAIN_MARGIN: f64 = 0.01;

/// Least strain past a needed one at which an explicit `compress.max_strain` may stop: the
/// half-width of the measurement windows (sigma_b averages strain 0.1 +- 0.005) plus half a
/// sample interval's worth of strain for the interval means.
pub const WINDOW_MARGIN: f64 = 0.006;

/// Report items (`[report] wants`) and the compression strain each needs (None: none).
pub const WANTS: &[(&str, Option<f64>, &str)] = &[
    ("table1", None, "mean curvature before/after relaxation"),
    ("fit18", None, "fits (18) of K, l, gamma"),
    ("statistics", None, "K, l, gamma per job"),
    ("table2", Some(0.05), "mass density and initial modulus E"),
    (
        "modulus",
        Some(0.05),
        "initial modulus E (slope over strain 0.0025..0.0125)",
    ),
    ("sigma_b", Some(0.1), "post-buckling stress at strain 0.1"),
    (
        "fit19",
        Some(0.1),
        "wavelength fit (19), lambda at strain 0.1",
    ),
    ("lambda", Some(0.1), "buckling wavelength at strain 0.1"),
    (
        "binormal",
        Some(0.1),
        "binormal orientation up to strain 0.1",
    ),
];

/// Figures (`[report] figures`) and the compression strain each needs.
pub const FIGURES: &[(&str, Option<f64>, &str)] = &[
    ("turf", None, "rendered turf (Fig. 4, 8)"),
    ("energies", None, "energies vs time"),
    (
        "stress_strain",
        Some(0.1),
        "stress-strain curves (Fig. 7, 10)",
    ),
    ("sigma_b_vs_l", Some(0.1), "sigma_b vs l (Fig. 9)"),
    ("lambda_fit", Some(0.1), "lambda fit (Fig. 13)"),
    ("rose", Some(0.1), "binormal rose plots (Fig. 14)"),
];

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

// ---- raw file structure (what serde sees) ----

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct RawFile {
    campaign: RawCampaign,
    grid: RawGrid,
    turf: RawTurf,
    #[serde(default)]
    model: BTreeMap<String, Spanned<toml::Value>>,
    relax: RawRelax,
    compress: Option<RawCompress>,
    checkpoint: Option<RawCheckpoint>,
    report: RawReport,
    slurm: Option<RawSlurm>,
    ensemble: Option<RawEnsemble>,
    #[serde(default)]
    variant: Vec<RawVariant>,
    series: Option<RawSeries>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct RawVariant {
    name: Spanned<String>,
    #[serde(default)]
    model: BTreeMap<String, Spanned<toml::Value>>,
    #[serde(default)]
    turf: BTreeMap<String, Spanned<toml::Value>>,
    #[serde(default)]
    compress: BTreeMap<String, Spanned<toml::Value>>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct RawSeries {
    key: Spanned<String>,
    values: Spanned<Vec<Spanned<toml::Value>>>,
    tolerance: Option<Spanned<BTreeMap<String, Spanned<f64>>>>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct RawEnsemble {
    target: Spanned<BTreeMap<String, Spanned<f64>>>,
    min: Spanned<u32>,
    max: Spanned<u32>,
    batch: Option<Spanned<u32>>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct RawSlurm {
    account: Option<Spanned<String>>,
    partition: Option<Spanned<String>>,
    time: Option<Spanned<String>>,
    cpus_per_task: Option<Spanned<u32>>,
    max_parallel: Option<Spanned<u32>>,
    warn_secs: Option<Spanned<u32>>,
    requeue: Option<bool>,
    job_name: Option<Spanned<String>>,
    turfsim: Option<Spanned<String>>,
    #[serde(default)]
    setup: Vec<Spanned<String>>,
    #[serde(default)]
    directives: Vec<Spanned<String>>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct RawCampaign {
    name: Spanned<String>,
    #[serde(default)]
    description: String,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct RawGrid {
    seed_density_per_um2: Spanned<Vec<Spanned<f64>>>,
    cone_angle: Spanned<Vec<Spanned<toml::Value>>>,
    realizations: Option<Spanned<u32>>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct RawTurf {
    n_tubes: Spanned<u32>,
    elements_per_tube: Spanned<u32>,
    element_length_um: Spanned<f64>,
    walk_step_um: Spanned<f64>,
    min_seed_spacing_um: Option<Spanned<f64>>,
    walk_angles: Option<Spanned<String>>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct RawRelax {
    time_us: Spanned<f64>,
    #[serde(default)]
    until_equilibrium: bool,
    equilibrium_tol: Option<Spanned<f64>>,
    equilibrium_window_us: Option<Spanned<f64>>,
    equilibrium_drift_tol: Option<Spanned<f64>>,
    equilibrium_kinetic_tol: Option<Spanned<f64>>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct RawCompress {
    speed_um_per_us: Option<Spanned<f64>>,
    max_strain: Option<Spanned<f64>>,
    #[serde(default)]
    model: BTreeMap<String, Spanned<toml::Value>>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct RawCheckpoint {
    every_steps: Option<Spanned<u64>>,
    keep: Option<Spanned<u32>>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct RawReport {
    wants: Spanned<Vec<Spanned<String>>>,
    #[serde(default)]
    figures: Vec<Spanned<String>>,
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

struct Ctx<'a> {
    file: &'a str,
    text: &'a str,
}

impl Ctx<'_> {
    fn line(&self, span: std::ops::Range<usize>) -> usize {
        let end = span.start.min(self.text.len());
        self.text[..end].bytes().filter(|&b| b == b'\n').count() + 1
    }

    /// Dotted key of the `key = value` line holding byte `pos` (section from the last
    /// `[header]` above it); empty when the line is not an assignment.
    fn key_at(&self, pos: usize) -> String {
        let pos = pos.min(self.text.len());
        let start = self.text[..pos].rfind('\n').map_or(0, |i| i + 1);
        let line = self.text[start..].lines().next().unwrap_or("");
        let Some((k, _)) = line.split_once('=') else {
            return String::new();
        };
        let k = k.trim();
        if k.is_empty() || k.starts_with('#') || k.starts_with('[') {
            return String::new();
        }
        let header = self.text[..start]
            .lines()
            .rev()
            .map(str::trim)
            .find(|l| l.starts_with('['));
        // A key of an array of tables is named with the table's index (1-based):
        // `variant[2].compress`, not the key of the table before it.
        let section = header.map(|l| {
            let name = l.trim_matches(|c| c == '[' || c == ']').trim();
            if l.starts_with("[[") {
                let n = self.text[..start].lines().filter(|x| x.trim() == l).count();
                format!("{name}[{n}]")
            } else {
                name.to_string()
            }
        });
        match section {
            Some(sec) if !sec.is_empty() => format!("{sec}.{k}"),
            _ => k.to_string(),
        }
    }

    fn err<T>(
        &self,
        span: Option<std::ops::Range<usize>>,
        key: &str,
        msg: String,
    ) -> Result<T, SpecError> {
        Err(SpecError::Invalid {
            file: self.file.to_string(),
            line: span.map(|s| self.line(s)),
            key: key.to_string(),
            message: msg,
        })
    }

    fn positive(&self, v: &Spanned<f64>, key: &str, unit: &str) -> Result<f64, SpecError> {
        let x = *v.get_ref();
        if x.is_finite() && x > 0.0 {
            Ok(x)
        } else {
            self.err(
                Some(v.span()),
                key,
                format!("must be a finite number > 0 ({unit}), got {}", short_num(x)),
            )
        }
    }
}

/// A number for a message: plain when short, in exponent form when it would print as
/// hundreds of digits (1e300).
pub fn short_num(x: f64) -> String {
    let plain = format!("{x}");
    if plain.len() <= 16 {
        plain
    } else {
        format!("{x:e}")
    }
}

/// Parse an angle with a unit into degrees.
pub fn parse_angle_deg(v: &toml::Value) -> Result<f64, String> {
    let s = match v {
        toml::Value::String(s) => s.trim().to_string(),
        toml::Value::Integer(_) | toml::Value::Float(_) => {
            return Err(format!(
                "{v} has no unit: write it as a string such as \"60deg\", \"pi/3\" or \"1.0472rad\""
            ));
        }
        other => {
            return Err(format!(
                "expected an angle string such as \"pi/3\", got {other}"
            ));
        }
    };
    let bad = || {
        format!("cannot read angle \"{s}\": use \"60deg\", \"pi/3\", \"2pi/3\" or \"1.0472rad\"")
    };
    let num = |t: &str| -> Result<f64, String> {
        let t = t.trim();
        let x: f64 = t.parse().map_err(|_| bad())?;
        if x.is_finite() { Ok(x) } else { Err(bad()) }
    };
    let compact: String = s.chars().filter(|c| !c.is_whitespace()).collect();
    if let Some(d) = compact.strip_suffix("deg") {
        return num(d);
    }
    if let Some(r) = compact.strip_suffix("rad") {
        return Ok(num(r)?.to_degrees());
    }
    if let Some(i) = compact.find("pi") {
        let (k, rest) = compact.split_at(i);
        let rest = &rest[2..];
        let k = k.strip_suffix('*').unwrap_or(k);
        let k = if k.is_empty() { 1.0 } else { num(k)? };
        let n = if rest.is_empty() {
            1.0
        } else if let Some(n) = rest.strip_prefix('/') {
            num(n)?
        } else {
            return Err(bad());
        };
        if n == 0.0 {
            return Err(bad());
        }
        return Ok(180.0 * k / n);
    }
    Err(bad())
}

fn want_strain(table: &[(&str, Option<f64>, &str)], name: &str) -> Option<Option<f64>> {
    table
        .iter()
        .find(|(n, _, _)| *n == name)
        .map(|(_, s, _)| *s)
}

fn names(table: &[(&str, Option<f64>, &str)]) -> String {
    table
        .iter()
        .map(|(n, _, _)| *n)
        .collect::<Vec<_>>()
        .join(", ")
}

fn param_key(e: &ParamError) -> Option<&'static str> {
    match e {
        ParamError::NotPositive { key, .. }
        | ParamError::Negative { key, .. }
        | ParamError::OutOfRange { key, .. } => Some(key),
        ParamError::Parse(_) => None,
    }
}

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

    /// A campaign with a `[series]`: one `[[variant]]` per value, named `<key's last
    /// part>=<value>`, setting the key (`model.<k>`, `compress.<k>` or
    /// `compress.model.<k>`); the first value is the reference the others are paired with.
    fn with_series(
        cx: &Ctx,
        raw: &RawFile,
        series: &RawSeries,
        text: &str,
        path: &Path,
    ) -> Result<CampaignSpec, SpecError> {
        let key = series.key.get_ref().as_str();
        if !raw.variant.is_empty() {
            return cx.err(
                Some(series.key.span()),
                "series",
                "[series] and [[variant]] together are not supported: a series is a list of variants".into(),
            );
        }
        let parts = series_key_parts(cx, series)?;
        let values = series.values.get_ref();
        if values.len() < 2 {
            return cx.err(
                Some(series.values.span()),
                "series.values",
                "a series needs at least two values (the first is the reference)".into(),
            );
        }
        let tolerance = series_tolerance(cx, series)?;
        let mut doc: toml::Table = toml::from_str(text).expect("the file parsed once already");
        doc.remove("series");
        let variants = series_variants(&parts, values);
        let names: Vec<String> = variants
            .iter()
            .filter_map(|v| v.get("name").and_then(|n| n.as_str()).map(str::to_string))
            .collect();
        doc.insert("variant".into(), toml::Value::Array(variants));
        let sub = toml::to_string(&doc).expect("a TOML table serialises");
        let mut spec = match Self::from_str_named(&sub, path) {
            Ok(s) => s,
            Err(SpecError::Invalid {
                key: k, message, ..
            }) => {
                return cx.err(
                    Some(series.values.span()),
                    &format!("series ({k})"),
                    message,
                );
            }
            Err(e) => return Err(e),
        };
        spec.source_blake3 = blake3::hash(text.as_bytes()).to_hex().to_string();
        if !tolerance.is_empty() && spec.jobs[0].params.compress.is_none() {
            return cx.err(
                series.tolerance.as_ref().map(|t| t.span()),
                "series.tolerance",
                "the observables are measured in compression, and this campaign never compresses: want a compression item (sigma_b, modulus, ...) or remove the tolerance".into(),
            );
        }
        if !tolerance.is_empty() {
            spec.notes.push(format!(
                "adaptive series: runs {} and {} first, then each next value until neighbours agree within the tolerance",
                names[0], names[1]
            ));
        }
        spec.series = Some(Series {
            key: key.to_string(),
            names,
            tolerance,
        });
        Ok(spec)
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
        let densities = parse_densities(cx, &raw.grid)?;
        let angles = parse_angles(cx, &raw.grid)?;
        let ensemble = parse_ensemble(cx, raw)?;
        let max_span = raw.ensemble.as_ref().map(|e| e.max.span());
        let realizations =
            parse_realizations(cx, &raw.grid, &ensemble, max_span, &densities, &angles)?;
        let turf = parse_turf(cx, &raw.turf, &densities)?;
        let ReportNeeds {
            wants,
            figures,
            need,
            need_by,
        } = parse_report(cx, &raw.report)?;
        let mut notes = Vec::new();
        let compress = parse_compress(cx, raw, need, &need_by, &mut notes)?;
        let model = parse_model(cx, raw, &compress, &mut notes)?;
        let compress = parse_compress_model(cx, raw, &model, compress)?;
        check_cell(cx, &raw.grid, &raw.turf, &turf, &model, &densities)?;
        check_job_size(cx, &raw.turf, &turf, compress.as_ref())?;
        let relax = parse_relax(cx, raw, &turf, &model, &compress)?;
        let (every, keep) = parse_checkpoint(cx, raw, &model)?;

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
            Some(r) => slurm_settings(cx, r)?,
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

    /// A campaign with `[[variant]]` tables: the file is expanded once per variant, with the
    /// variant's `model` and `turf` entries laid over `[model]` and `[turf]`, and every
    /// variant is validated as the whole campaign would be. Jobs are interleaved (grid
    /// point, realization, then variant), so a partly run campaign has every variant at the
    /// same realizations. Model-only variants share their turfs with the first variant:
    /// the generator's seed does not depend on model parameters that do not shape the turf
    /// (`campaign::physics::turf_seed`), so the variants are paired turf by turf.
    fn with_variants(
        cx: &Ctx,
        raw: &RawFile,
        text: &str,
        path: &Path,
    ) -> Result<CampaignSpec, SpecError> {
        let first = &raw.variant[0].name;
        if raw.ensemble.is_some() {
            return cx.err(
                Some(first.span()),
                "variant",
                "[[variant]] and [ensemble] together are not supported yet (an ensemble point would mix variants): use grid.realizations".into(),
            );
        }
        let names = variant_names(cx, raw)?;
        let doc: toml::Table = toml::from_str(text).expect("the file parsed once already");
        let mut specs: Vec<CampaignSpec> = Vec::new();
        for v in &raw.variant {
            let name = v.name.get_ref();
            let spec = Self::variant_spec(cx, &doc, v, path)?;
            if let Some(s0) = specs.first()
                && s0.checkpoint_every != spec.checkpoint_every
            {
                return cx.err(
                    Some(v.name.span()),
                    "variant",
                    format!(
                        "in variant \"{name}\": checkpoints every {} steps, the first variant every {}; set [checkpoint] every_steps to a multiple of every variant's model.jacobian_refresh_steps",
                        spec.checkpoint_every, s0.checkpoint_every
                    ),
                );
            }
            specs.push(spec);
        }
        let n_jobs: usize = specs.iter().map(|s| s.jobs.len()).sum();
        if n_jobs as u64 > MAX_JOBS {
            return cx.err(
                Some(first.span()),
                "variant",
                format!(
                    "{} variants make {n_jobs} jobs, more than the {MAX_JOBS} one campaign may plan; split the campaign",
                    specs.len()
                ),
            );
        }
        let jobs = interleave_variant_jobs(cx, raw, &specs, &names, n_jobs)?;
        let mut spec = specs.swap_remove(0);
        spec.source_blake3 = blake3::hash(text.as_bytes()).to_hex().to_string();
        let relaxations: std::collections::BTreeSet<String> = jobs
            .iter()
            .filter_map(|j| {
                super::identity::stage_identities(&j.params)
                    .into_iter()
                    .find(|s| s.kind == StageKind::Relax)
                    .map(|s| s.id)
            })
            .collect();
        if relaxations.len() < jobs.len() {
            spec.notes.push(format!(
                "{} jobs relax {} distinct turfs: each relaxation is computed once and shared (stages addressed by content)",
                jobs.len(),
                relaxations.len()
            ));
        }
        spec.jobs = jobs;
        Ok(spec)
    }

    /// One variant's campaign: the file's table `doc` with the variant's `model`, `turf`
    /// and `compress` entries laid over, parsed and validated (errors point at the
    /// variant).
    fn variant_spec(
        cx: &Ctx,
        doc: &toml::Table,
        v: &RawVariant,
        path: &Path,
    ) -> Result<CampaignSpec, SpecError> {
        let name = v.name.get_ref();
        let mut d = doc.clone();
        d.remove("variant");
        for (section, entries) in [
            ("model", &v.model),
            ("turf", &v.turf),
            ("compress", &v.compress),
        ] {
            if entries.is_empty() {
                continue;
            }
            let table = d
                .entry(section)
                .or_insert_with(|| toml::Value::Table(toml::Table::new()))
                .as_table_mut()
                .expect("[model], [turf] and [compress] are tables (the file parsed)");
            for (k, val) in entries {
                // `compress = { model = { ... } }` is laid over [compress] model key by key.
                match (table.get_mut(k), val.get_ref()) {
                    (Some(toml::Value::Table(old)), toml::Value::Table(new)) => {
                        for (kk, vv) in new {
                            old.insert(kk.clone(), vv.clone());
                        }
                    }
                    _ => {
                        table.insert(k.clone(), val.get_ref().clone());
                    }
                }
            }
        }
        let sub = toml::to_string(&d).expect("a TOML table serialises");
        match Self::from_str_named(&sub, path) {
            Ok(spec) => Ok(spec),
            Err(SpecError::Invalid { key, message, .. }) => {
                // Point at the override when the complaint is about one, else at the
                // variant's name (the combination is what fails).
                let own = |prefix: &str, m: &BTreeMap<String, Spanned<toml::Value>>| {
                    key.strip_prefix(prefix)
                        .and_then(|k| m.get(k))
                        .map(|x| x.span())
                };
                let span = own("model.", &v.model)
                    .or_else(|| own("turf.", &v.turf))
                    .or_else(|| own("compress.", &v.compress))
                    .or_else(|| own("compress.model.", &v.compress))
                    .unwrap_or_else(|| v.name.span());
                cx.err(
                    Some(span),
                    &format!("variant.{key}"),
                    format!("in variant \"{name}\": {message}"),
                )
            }
            Err(e) => Err(e),
        }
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
/// The `[series] key`'s dotted parts, checked to name a key a series can vary
/// (`model.<k>`, `compress.speed_um_per_us`, `compress.max_strain`, `compress.model.<k>`).
fn series_key_parts<'s>(cx: &Ctx, series: &'s RawSeries) -> Result<Vec<&'s str>, SpecError> {
    let key = series.key.get_ref().as_str();
    let parts: Vec<&str> = key.split('.').collect();
    let ok = match parts.as_slice() {
        ["model", k] => ModelParams::keys().iter().any(|x| x.as_str() == *k),
        ["compress", "speed_um_per_us" | "max_strain"] => true,
        ["compress", "model", k] => ModelParams::keys().iter().any(|x| x.as_str() == *k),
        _ => false,
    };
    if !ok {
        return cx.err(
            Some(series.key.span()),
            "series.key",
            format!(
                "\"{key}\" is not a key a series can vary: model.<key>, compress.speed_um_per_us, compress.max_strain or compress.model.<key> (model keys: {})",
                ModelParams::keys().join(", ")
            ),
        );
    }
    Ok(parts)
}

/// The `[series] tolerance` table, checked (known observables, relative tolerances in
/// (0, 1]); empty without one.
fn series_tolerance(cx: &Ctx, series: &RawSeries) -> Result<BTreeMap<String, f64>, SpecError> {
    let mut tolerance = BTreeMap::new();
    if let Some(t) = &series.tolerance {
        if t.get_ref().is_empty() {
            return cx.err(
                Some(t.span()),
                "series.tolerance",
                "an empty tolerance: name the observables and their relative tolerances, or leave the key out".into(),
            );
        }
        for (k, v) in t.get_ref() {
            if !OBSERVABLES.iter().any(|(n, _)| n == k) {
                let names: Vec<&str> = OBSERVABLES.iter().map(|(n, _)| *n).collect();
                return cx.err(
                    Some(v.span()),
                    &format!("series.tolerance.{k}"),
                    format!("unknown observable; known: {}", names.join(", ")),
                );
            }
            let x = *v.get_ref();
            if !(x.is_finite() && x > 0.0 && x <= 1.0) {
                return cx.err(
                    Some(v.span()),
                    &format!("series.tolerance.{k}"),
                    format!("a relative tolerance in (0, 1], got {}", short_num(x)),
                );
            }
            tolerance.insert(k.clone(), x);
        }
    }
    Ok(tolerance)
}

/// One `[[variant]]` table a series value, named `<leaf>=<value>`, setting the key whose
/// dotted `parts` are given.
fn series_variants(parts: &[&str], values: &[Spanned<toml::Value>]) -> Vec<toml::Value> {
    let leaf = parts[parts.len() - 1];
    let mut variants = Vec::new();
    for v in values {
        let shown = match v.get_ref() {
            toml::Value::String(s) => s.clone(),
            other => other.to_string(),
        };
        let mut t = toml::Table::new();
        t.insert(
            "name".into(),
            toml::Value::String(format!("{leaf}={shown}")),
        );
        let mut inner = toml::Table::new();
        inner.insert(leaf.to_string(), v.get_ref().clone());
        let entry = match parts {
            ["compress", "model", _] => {
                let mut m = toml::Table::new();
                m.insert("model".into(), toml::Value::Table(inner));
                ("compress", m)
            }
            [section, _] => (*section, inner),
            _ => unreachable!("checked above"),
        };
        t.insert(entry.0.to_string(), toml::Value::Table(entry.1));
        variants.push(toml::Value::Table(t));
    }
    variants
}

/// The `[[variant]]` names, in file order, checked (allowed characters and length, each
/// used once).
fn variant_names<'r>(cx: &Ctx, raw: &'r RawFile) -> Result<Vec<&'r str>, SpecError> {
    let mut names: Vec<&str> = Vec::new();
    for v in &raw.variant {
        let n = v.name.get_ref().as_str();
        if n.is_empty()
            || n.len() > MAX_NAME_LEN
            || !n
                .chars()
                .all(|c| c.is_ascii_alphanumeric() || "_-.+=".contains(c))
        {
            return cx.err(
                Some(v.name.span()),
                "variant.name",
                format!("\"{n}\" must be 1 to {MAX_NAME_LEN} characters of A-Z a-z 0-9 _ - . + ="),
            );
        }
        if names.contains(&n) {
            return cx.err(
                Some(v.name.span()),
                "variant.name",
                format!("\"{n}\" is used twice"),
            );
        }
        names.push(n);
    }
    Ok(names)
}

/// The variants' jobs interleaved (grid point, realization, then variant), each marked
/// with its variant's name; refused when two variants plan the same job.
fn interleave_variant_jobs(
    cx: &Ctx,
    raw: &RawFile,
    specs: &[CampaignSpec],
    names: &[&str],
    n_jobs: usize,
) -> Result<Vec<PlannedJob>, SpecError> {
    let per = specs[0].jobs.len();
    let mut jobs = Vec::with_capacity(n_jobs);
    let mut owner: BTreeMap<String, &str> = BTreeMap::new();
    for i in 0..per {
        for (spec, name) in specs.iter().zip(names) {
            let mut job = spec.jobs[i].clone();
            if let Some(other) = owner.insert(job.identity.id.clone(), name) {
                let span = raw.variant.iter().find(|v| v.name.get_ref() == name);
                return cx.err(
                    span.map(|v| v.name.span()),
                    "variant",
                    format!(
                        "variants \"{other}\" and \"{name}\" plan the same jobs (their parameters are identical)"
                    ),
                );
            }
            job.params.variant = name.to_string();
            jobs.push(job);
        }
    }
    Ok(jobs)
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

/// `[grid] seed_density_per_um2`: finite, positive, distinct.
fn parse_densities(cx: &Ctx, g: &RawGrid) -> Result<Vec<f64>, SpecError> {
    let mut densities = Vec::new();
    if g.seed_density_per_um2.get_ref().is_empty() {
        return cx.err(
            Some(g.seed_density_per_um2.span()),
            "grid.seed_density_per_um2",
            "is empty".into(),
        );
    }
    for d in g.seed_density_per_um2.get_ref() {
        let x = cx.positive(d, "grid.seed_density_per_um2", "1/um^2")?;
        if densities.contains(&x) {
            return cx.err(
                Some(d.span()),
                "grid.seed_density_per_um2",
                format!("{x} is listed twice"),
            );
        }
        densities.push(x);
    }
    Ok(densities)
}

/// `[grid] cone_angle`: angles with a unit, in degrees, within range, distinct.
fn parse_angles(cx: &Ctx, g: &RawGrid) -> Result<Vec<f64>, SpecError> {
    let mut angles = Vec::new();
    if g.cone_angle.get_ref().is_empty() {
        return cx.err(
            Some(g.cone_angle.span()),
            "grid.cone_angle",
            "is empty".into(),
        );
    }
    for a in g.cone_angle.get_ref() {
        let deg = match parse_angle_deg(a.get_ref()) {
            Ok(d) => d,
            Err(m) => return cx.err(Some(a.span()), "grid.cone_angle", m),
        };
        if !(MIN_CONE_ANGLE_DEG..=180.0).contains(&deg) {
            return cx.err(
                Some(a.span()),
                "grid.cone_angle",
                format!(
                    "{} is {} deg, outside [{MIN_CONE_ANGLE_DEG}, 180] deg",
                    a.get_ref(),
                    short_num(deg)
                ),
            );
        }
        if angles.contains(&deg) {
            return cx.err(
                Some(a.span()),
                "grid.cone_angle",
                format!("{deg} deg is listed twice"),
            );
        }
        angles.push(deg);
    }
    Ok(angles)
}

/// `[ensemble]` (None without one); read before the realizations, which it sets.
fn parse_ensemble(cx: &Ctx, raw: &RawFile) -> Result<Option<Ensemble>, SpecError> {
    let g = &raw.grid;
    let ensemble = match &raw.ensemble {
        None => None,
        Some(e) => {
            if let Some(r) = &g.realizations {
                return cx.err(
                    Some(r.span()),
                    "grid.realizations",
                    "with [ensemble] the realizations are [ensemble] min to max; remove grid.realizations".into(),
                );
            }
            let min = *e.min.get_ref();
            let max = *e.max.get_ref();
            if min < 2 {
                return cx.err(
                    Some(e.min.span()),
                    "ensemble.min",
                    "must be >= 2 (an interval needs two realizations)".into(),
                );
            }
            if max < min {
                return cx.err(
                    Some(e.max.span()),
                    "ensemble.max",
                    format!("must be >= ensemble.min ({min})"),
                );
            }
            let batch = match &e.batch {
                None => 2,
                Some(b) if *b.get_ref() == 0 => {
                    return cx.err(Some(b.span()), "ensemble.batch", "must be >= 1".into());
                }
                Some(b) => *b.get_ref(),
            };
            if e.target.get_ref().is_empty() {
                return cx.err(
                    Some(e.target.span()),
                    "ensemble.target",
                    format!(
                        "name at least one observable: {}",
                        OBSERVABLES
                            .iter()
                            .map(|o| o.0)
                            .collect::<Vec<_>>()
                            .join(", ")
                    ),
                );
            }
            let mut target = BTreeMap::new();
            for (k, v) in e.target.get_ref() {
                if !OBSERVABLES.iter().any(|o| o.0 == k) {
                    return cx.err(
                        Some(v.span()),
                        "ensemble.target",
                        format!(
                            "unknown observable \"{k}\"; known: {}",
                            OBSERVABLES
                                .iter()
                                .map(|o| o.0)
                                .collect::<Vec<_>>()
                                .join(", ")
                        ),
                    );
                }
                let x = *v.get_ref();
                if !(x > 0.0 && x <= 1.0) {
                    return cx.err(
                        Some(v.span()),
                        "ensemble.target",
                        format!(
                            "{k}: a relative half-width in (0, 1] (0.1 = +-10 % of the mean), got {}",
                            short_num(x)
                        ),
                    );
                }
                target.insert(k.clone(), x);
            }
            if raw.compress.is_none() {
                return cx.err(
                    Some(e.target.span()),
                    "ensemble.target",
                    "the observables are measured in compression: add a [compress] section".into(),
                );
            }
            Some(Ensemble {
                target,
                min,
                max,
                batch,
            })
        }
    };
    Ok(ensemble)
}

/// `[grid] realizations` (or the ensemble's minimum), and the number of jobs the grid may
/// plan, counted before anything is expanded.
fn parse_realizations(
    cx: &Ctx,
    g: &RawGrid,
    ensemble: &Option<Ensemble>,
    max_span: Option<std::ops::Range<usize>>,
    densities: &[f64],
    angles: &[f64],
) -> Result<u32, SpecError> {
    let realizations = match (&g.realizations, &ensemble) {
        (Some(r), _) if *r.get_ref() == 0 => {
            return cx.err(Some(r.span()), "grid.realizations", "must be >= 1".into());
        }
        (Some(r), _) => *r.get_ref(),
        (None, Some(e)) => e.min,
        (None, None) => {
            return cx.err(
                None,
                "grid.realizations",
                "missing: how many realizations per grid point (or an [ensemble] section)".into(),
            );
        }
    };
    // Counted before anything is expanded: a typo of 10^7 realizations must not
    // allocate 10^7 jobs to find out (an ensemble counts at its maximum).
    let most = ensemble.as_ref().map_or(realizations, |e| e.max);
    let n_jobs = densities.len() as u64 * angles.len() as u64 * most as u64;
    if n_jobs > MAX_JOBS {
        // The key the file has: grid.realizations, or [ensemble] max (which counts).
        let (span, key) = match (&g.realizations, max_span) {
            (Some(r), _) => (Some(r.span()), "grid.realizations"),
            (None, span) => (span, "ensemble.max"),
        };
        return cx.err(
            span,
            key,
            format!(
                "{} densities x {} angles x {most} realizations = {n_jobs} jobs, more than the {MAX_JOBS} one campaign may plan; split the campaign",
                densities.len(),
                angles.len()
            ),
        );
    }
    Ok(realizations)
}

/// `[turf]`, with the seed spacing checked against every density.
fn parse_turf(cx: &Ctx, t: &RawTurf, densities: &[f64]) -> Result<TurfParams, SpecError> {
    if *t.n_tubes.get_ref() == 0 {
        return cx.err(
            Some(t.n_tubes.span()),
            "turf.n_tubes",
            "must be >= 1".into(),
        );
    }
    if *t.elements_per_tube.get_ref() == 0 {
        return cx.err(
            Some(t.elements_per_tube.span()),
            "turf.elements_per_tube",
            "must be >= 1".into(),
        );
    }
    let element_length_um = cx.positive(&t.element_length_um, "turf.element_length_um", "um")?;
    if !(MIN_ELEMENT_LENGTH_UM..=MAX_ELEMENT_LENGTH_UM).contains(&element_length_um) {
        return cx.err(
            Some(t.element_length_um.span()),
            "turf.element_length_um",
            format!(
                "must be between {MIN_ELEMENT_LENGTH_UM} um (1 nm, a twentieth of the paper's \
                 20 nm tube diameter: a shorter element is no beam, and no time step keeps it \
                 stable) and {MAX_ELEMENT_LENGTH_UM} um (1 mm), got {}",
                short_num(element_length_um)
            ),
        );
    }
    let walk_step_um = cx.positive(&t.walk_step_um, "turf.walk_step_um", "um")?;
    let min_seed_spacing_um = match &t.min_seed_spacing_um {
        None => DEFAULT_MIN_SEED_SPACING_UM,
        Some(s) => {
            let x = *s.get_ref();
            if !(x.is_finite() && x >= 0.0) {
                return cx.err(
                    Some(s.span()),
                    "turf.min_seed_spacing_um",
                    format!("must be a finite number >= 0 (um), got {}", short_num(x)),
                );
            }
            x
        }
    };
    for &rho in densities {
        let coverage = rho * std::f64::consts::PI * (min_seed_spacing_um / 2.0).powi(2);
        if coverage > MAX_SEED_COVERAGE {
            let span = t.min_seed_spacing_um.as_ref().map(|s| s.span());
            return cx.err(
                span,
                "turf.min_seed_spacing_um",
                format!(
                    "infeasible: spacing {min_seed_spacing_um} um at {rho} seeds/um^2 needs disc coverage {coverage:.3} \
                     (random sequential adsorption jams at {RSA_JAMMING_COVERAGE}; at most {MAX_SEED_COVERAGE} is accepted)"
                ),
            );
        }
    }
    let walk_angles = match &t.walk_angles {
        None => WalkAngles::default(),
        Some(a) => match WalkAngles::from_name(a.get_ref()) {
            Some(w) => w,
            None => {
                return cx.err(
                    Some(a.span()),
                    "turf.walk_angles",
                    format!(
                        "\"{}\": one of \"uniform_phi\" (eq. 16 as written, the default) or \"uniform_cone\" (uniform over the cone's solid angle)",
                        a.get_ref()
                    ),
                );
            }
        },
    };
    let turf = TurfParams {
        n_tubes: *t.n_tubes.get_ref(),
        elements_per_tube: *t.elements_per_tube.get_ref(),
        element_length_um,
        walk_step_um,
        min_seed_spacing_um,
        walk_angles,
    };
    Ok(turf)
}

/// What `[report]` asks for, and the largest compression strain it needs.
struct ReportNeeds {
    /// `[report] wants`.
    wants: Vec<String>,
    /// `[report] figures`.
    figures: Vec<String>,
    /// The largest strain a wanted item or figure needs (None: nothing compresses).
    need: Option<f64>,
    /// The item or figure that needs it.
    need_by: String,
}

/// `[report]`: known items and figures, at least one of them.
fn parse_report(cx: &Ctx, report: &RawReport) -> Result<ReportNeeds, SpecError> {
    let mut need: Option<f64> = None;
    let mut need_by = String::new();
    let wants_raw = report.wants.get_ref();
    let mut wants = Vec::new();
    for w in wants_raw {
        match want_strain(WANTS, w.get_ref()) {
            None => {
                return cx.err(
                    Some(w.span()),
                    "report.wants",
                    format!("unknown item \"{}\"; known: {}", w.get_ref(), names(WANTS)),
                );
            }
            Some(s) => {
                if let Some(s) = s
                    && need.is_none_or(|n| s > n)
                {
                    need = Some(s);
                    need_by = w.get_ref().clone();
                }
            }
        }
        wants.push(w.get_ref().clone());
    }
    let mut figures = Vec::new();
    for f in &report.figures {
        match want_strain(FIGURES, f.get_ref()) {
            None => {
                return cx.err(
                    Some(f.span()),
                    "report.figures",
                    format!(
                        "unknown figure \"{}\"; known: {}",
                        f.get_ref(),
                        names(FIGURES)
                    ),
                );
            }
            Some(s) => {
                if let Some(s) = s
                    && need.is_none_or(|n| s > n)
                {
                    need = Some(s);
                    need_by = f.get_ref().clone();
                }
            }
        }
        figures.push(f.get_ref().clone());
    }
    if wants.is_empty() && figures.is_empty() {
        return cx.err(
            Some(report.wants.span()),
            "report.wants",
            "is empty: nothing would be computed".into(),
        );
    }
    Ok(ReportNeeds {
        wants,
        figures,
        need,
        need_by,
    })
}

/// `[compress]` for the strain the report needs (None when nothing needs compression; a
/// `[compress]` section then only earns a note).
fn parse_compress(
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

/// `[model]`: overrides of the ModelParams defaults by their names, with the punch speed
/// from `[compress]`, validated as a whole. A key the model leaves unread at the others'
/// values ([`ModelParams::unread_at_default`]: the Anderson depth below 2 projected
/// passes, the passes without implicit friction) goes back to its default, with a note,
/// so that the same bits have one job id.
fn parse_model(
    cx: &Ctx,
    raw: &RawFile,
    compress: &Option<CompressParams>,
    notes: &mut Vec<String>,
) -> Result<ModelParams, SpecError> {
    let known = ModelParams::keys();
    let mut table = toml::Table::new();
    for (k, v) in &raw.model {
        let key = format!("model.{k}");
        if !known.contains(k) {
            let list: Vec<&str> = known.iter().map(|s| s.as_str()).collect();
            return cx.err(
                Some(v.span()),
                &key,
                format!("unknown model parameter; known: {}", list.join(", ")),
            );
        }
        if k == "punch_speed_um_per_us" {
            return cx.err(
                Some(v.span()),
                &key,
                "set the punch speed as [compress] speed_um_per_us".into(),
            );
        }
        let mut one = toml::Table::new();
        one.insert(k.clone(), v.get_ref().clone());
        if let Err(e) = toml::Value::Table(one).try_into::<ModelParams>() {
            return cx.err(Some(v.span()), &key, e.message().trim().to_string());
        }
        table.insert(k.clone(), v.get_ref().clone());
    }
    let mut model: ModelParams = match toml::Value::Table(table).try_into() {
        Ok(m) => m,
        Err(e) => return cx.err(None, "model", e.message().trim().to_string()),
    };
    if let Some(c) = compress {
        model.punch_speed_um_per_us = c.speed_um_per_us;
    }
    if let Err(e) = model.validate() {
        let key = param_key(&e).unwrap_or("");
        let span = raw.model.get(key).map(|v| v.span());
        let key = if key.is_empty() {
            "model".to_string()
        } else {
            format!("model.{key}")
        };
        return cx.err(span, &key, e.to_string());
    }
    let read = model.clone().unread_at_default();
    let read_fields = read.fields();
    for (key, value) in model.fields() {
        if raw.model.contains_key(&key) && !read_fields.contains(&(key.clone(), value)) {
            notes.push(format!(
                "`model.{key}` is not read by this model (its other keys leave it unused): it stays at its default and does not enter the job ids"
            ));
        }
    }
    Ok(read)
}

/// Model keys `[compress] model` may not set, and why.
fn compress_model_refusal(key: &str) -> Option<&'static str> {
    if key == "punch_speed_um_per_us" {
        Some("the punch speed's one home is [compress] speed_um_per_us")
    } else if super::job::GENERATION_MODEL_KEYS.contains(&key) {
        Some(
            "the generator reads it, so it shapes the turf the compression starts from: set it in [model]",
        )
    } else if key == "jacobian_refresh_steps" {
        Some("checkpoints fall on multiples of it in every stage: set it in [model]")
    } else if key.starts_with("relax_warmup") {
        Some("only the relaxation reads it: set it in [model]")
    } else {
        None
    }
}

/// `[compress] model`: the model keys the compression runs with other values than
/// `[model]` (job.rs: which keys each stage reads), each validated on the model.
fn parse_compress_model(
    cx: &Ctx,
    raw: &RawFile,
    model: &ModelParams,
    compress: Option<CompressParams>,
) -> Result<Option<CompressParams>, SpecError> {
    let Some(entries) = raw.compress.as_ref().map(|c| &c.model) else {
        return Ok(compress);
    };
    let Some(mut c) = compress else {
        return Ok(None);
    };
    let known = ModelParams::keys();
    let mut run = model.clone();
    for (k, v) in entries {
        let key = format!("compress.model.{k}");
        if !known.contains(k) {
            return cx.err(
                Some(v.span()),
                &key,
                format!("unknown model parameter; known: {}", known.join(", ")),
            );
        }
        if let Some(why) = compress_model_refusal(k) {
            return cx.err(
                Some(v.span()),
                &key,
                format!("not a compression setting: {why}"),
            );
        }
        let literal = v.get_ref().to_string();
        run = match run.with_override(k, &literal) {
            Ok(m) => m,
            Err(e) => return cx.err(Some(v.span()), &key, e.to_string()),
        };
        // Kept only where it differs from [model]: an override to the same value is the
        // same compression (and the same job id).
        let same = model.with_override(k, &literal).is_ok_and(|m| &m == model);
        if !same {
            c.model.insert(k.clone(), literal);
        }
    }
    Ok(Some(c))
}

/// The periodic cell at every density against the contact search's minimum.
fn check_cell(
    cx: &Ctx,
    grid: &RawGrid,
    t: &RawTurf,
    turf: &TurfParams,
    model: &ModelParams,
    densities: &[f64],
) -> Result<(), SpecError> {
    // The periodic cell at every density, by the contact code's one rule
    // (contact::min_cell_side_um), so no stage refuses later what plan accepted.
    let min_side = crate::contact::min_turf_cell_side_um(model, turf.element_length_um);
    let tube_um = turf.elements_per_tube as f64 * turf.element_length_um;
    for &rho in densities {
        let side = (turf.n_tubes as f64 / rho).sqrt();
        // Two tubes of length L leaning toward each other meet only if their seeds are
        // less than 2 L apart: a sparser grid makes no turf (and a cell too large to search).
        let spacing = 1.0 / rho.sqrt();
        if !(spacing <= 2.0 * tube_um) {
            let span = grid
                .seed_density_per_um2
                .get_ref()
                .iter()
                .find(|d| *d.get_ref() == rho)
                .map(|d| d.span());
            return cx.err(
                span,
                "grid.seed_density_per_um2",
                format!(
                    "{} seeds/um^2 puts the seeds {} um apart on average, more than twice the \
                     tube length ({} um): no two tubes could touch, so there is no turf; use a \
                     density of at least {} /um^2, or longer tubes",
                    short_num(rho),
                    short_num(spacing),
                    short_num(tube_um),
                    short_num(1.0 / (4.0 * tube_um * tube_um))
                ),
            );
        }
        let tubes_needed = (min_side * min_side * rho).ceil();
        if side < min_side && !(tubes_needed <= u32::MAX as f64) {
            return cx.err(
                Some(t.element_length_um.span()),
                "turf.element_length_um",
                format!(
                    "elements of {} um make the contact search need a periodic cell of side {} um, \
                     which no number of tubes at {} seeds/um^2 fills; use shorter elements",
                    short_num(turf.element_length_um),
                    short_num(min_side),
                    short_num(rho)
                ),
            );
        }
        if side < min_side {
            return cx.err(
                Some(t.n_tubes.span()),
                "turf.n_tubes",
                format!(
                    "{} tubes at {} seeds/um^2 make a periodic cell of side {side:.4} um; the contact search needs at least {min_side:.4} um (one periodic image per segment): use at least {} tubes at this density",
                    turf.n_tubes,
                    short_num(rho),
                    tubes_needed
                ),
            );
        }
    }
    Ok(())
}

/// A file-only bound on one job's size: its estimated memory
/// ([`super::resources::memory_bytes`]) within [`super::resources::MAX_JOB_BYTES`].
/// The memory of the host is no part of a file's meaning (issue 29): `campaign plan` and
/// `campaign run` check it.
fn check_job_size(
    cx: &Ctx,
    t: &RawTurf,
    turf: &TurfParams,
    compress: Option<&CompressParams>,
) -> Result<(), SpecError> {
    use super::resources::{MAX_JOB_BYTES, memory_bytes, turf_nodes};
    let need = memory_bytes(turf, compress);
    if need > MAX_JOB_BYTES {
        return cx.err(
            Some(t.elements_per_tube.span()),
            "turf.elements_per_tube",
            format!(
                "{} tubes x {} elements = {} nodes need about {:.0} GiB per job, more than the \
                 {:.0} GiB any job may ask for (and months of computing per stage)",
                turf.n_tubes,
                turf.elements_per_tube,
                short_num(turf_nodes(turf)),
                need / 1024f64.powi(3),
                MAX_JOB_BYTES / 1024f64.powi(3)
            ),
        );
    }
    Ok(())
}

/// `[relax]`, with the step counts of relaxation and compression bounded.
fn parse_relax(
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
fn parse_checkpoint(cx: &Ctx, raw: &RawFile, model: &ModelParams) -> Result<(u64, u32), SpecError> {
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

fn slurm_settings(cx: &Ctx, r: &RawSlurm) -> Result<SlurmSettings, SpecError> {
    let word = |v: &Option<Spanned<String>>, key: &str| -> Result<Option<String>, SpecError> {
        match v {
            None => Ok(None),
            Some(v) => match check_word(v.get_ref()) {
                Ok(()) => Ok(Some(v.get_ref().clone())),
                Err(m) => cx.err(Some(v.span()), key, m),
            },
        }
    };
    let at_least_1 = |v: &Option<Spanned<u32>>, key: &str| -> Result<Option<u32>, SpecError> {
        match v {
            Some(x) if *x.get_ref() == 0 => cx.err(Some(x.span()), key, "must be >= 1".into()),
            _ => Ok(v.as_ref().map(|x| *x.get_ref())),
        }
    };
    let lines = |v: &[Spanned<String>], key: &str| -> Result<Vec<String>, SpecError> {
        let mut out = Vec::new();
        for l in v {
            if l.get_ref().trim().is_empty() || l.get_ref().contains(['\n', '\r']) {
                return cx.err(
                    Some(l.span()),
                    key,
                    "each entry must be one non-empty line".into(),
                );
            }
            if key == "slurm.directives"
                && let Err(m) = check_directive(l.get_ref())
            {
                return cx.err(Some(l.span()), key, m);
            }
            out.push(l.get_ref().clone());
        }
        Ok(out)
    };
    if let Some(t) = &r.time
        && let Err(m) = parse_time(t.get_ref())
    {
        return cx.err(Some(t.span()), "slurm.time", m);
    }
    let s = SlurmSettings {
        account: word(&r.account, "slurm.account")?,
        partition: word(&r.partition, "slurm.partition")?,
        time: r.time.as_ref().map(|t| t.get_ref().clone()),
        cpus_per_task: at_least_1(&r.cpus_per_task, "slurm.cpus_per_task")?,
        max_parallel: at_least_1(&r.max_parallel, "slurm.max_parallel")?,
        warn_secs: at_least_1(&r.warn_secs, "slurm.warn_secs")?,
        requeue: r.requeue,
        job_name: word(&r.job_name, "slurm.job_name")?,
        turfsim: match &r.turfsim {
            Some(t) if t.get_ref().trim().is_empty() || t.get_ref().contains('\n') => {
                return cx.err(Some(t.span()), "slurm.turfsim", "must be a path".into());
            }
            t => t.as_ref().map(|t| t.get_ref().clone()),
        },
        setup: lines(&r.setup, "slurm.setup")?,
        directives: lines(&r.directives, "slurm.directives")?,
    };
    if let Err(m) = s.validate() {
        // The combination (warning lead against the time limit): point at the time.
        let (key, span) = if m.starts_with("warn_secs") {
            ("slurm.warn_secs", r.warn_secs.as_ref().map(|w| w.span()))
        } else {
            ("slurm.time", r.time.as_ref().map(|t| t.span()))
        };
        let m = m.split_once(": ").map_or(m.clone(), |(_, b)| b.to_string());
        return cx.err(span, key, m);
    }
    Ok(s)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn angles_with_units() {
        let s = |x: &str| parse_angle_deg(&toml::Value::String(x.into()));
        assert_eq!(s("pi/3").unwrap(), 60.0);
        assert_eq!(s("60deg").unwrap(), 60.0);
        assert_eq!(s("2*pi/3").unwrap(), 120.0);
        assert_eq!(s("2pi/3").unwrap(), 120.0);
        assert_eq!(s("pi").unwrap(), 180.0);
        assert_eq!(s("pi/8").unwrap(), 22.5);
        assert!((s("1.0471975511965976rad").unwrap() - 60.0).abs() < 1e-12);
        assert!(s("pi/0").is_err());
        assert!(s("sixty").is_err());
        assert!(
            parse_angle_deg(&toml::Value::Float(1.047))
                .unwrap_err()
                .contains("no unit")
        );
    }
}
