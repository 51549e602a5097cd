//! What a campaign's finished jobs give: `campaign report` (the paper's tables, fits and
//! figures, written to `results/<campaign>/` as Markdown, CSV and SVG, and the Markdown
//! with its figures inline as one self-contained `report.html`) and `campaign compare`.
//! It sits beside `campaign`, reading the ledger and the stage-end checkpoints and never
//! running anything.
//!
//! - this module: collecting the finished jobs' results, the report's head, the jobs,
//!   Table 1, the fits (18) and Fig. 6, and writing the folder;
//! - `common`: what the sections share (one job's results, the Markdown cell helpers);
//! - `compression`: the compression part; `buckling`: lambda about buckling, where the
//!   turf buckles; `equilibrium`: which relaxations reached the equilibrium criterion;
//! - `variants`: the `[[variant]]` study; `series`: the variants' or a `[series]`'s
//!   paired compressions;
//! - `html`: `report.html`, the Markdown as one page with the figures inline;
//! - [`compare`]: `campaign compare` (the Welch difference of two campaigns' ensembles),
//!   on the same collected results.
//!
//! Reproducibility: the report is a pure function of the ledger's job list and the
//! stage-end checkpoints it names (each verified against its recorded blake3 before use);
//! jobs appear in planning order, numbers are printed with fixed formats, and nothing
//! depends on time, paths or the machine, so running it twice gives byte-identical files.
//! Its header lists the campaign hash (blake3 over the sorted job ids and the code version),
//! the code version, and every job id with the content hash of every stage result it used.

use std::collections::BTreeMap;
use std::fmt::Write as _;
use std::path::{Path, PathBuf};

mod buckling;
mod common;
pub mod compare;
mod compression;
mod equilibrium;
mod html;
mod series;
mod variants;

use crate::analysis::ensemble::t_interval;
use crate::analysis::fit::{LineFit, fit_line};
use crate::analysis::measure::{Measurements, measure_compression};
use crate::analysis::{ANALYSIS_VERSION, turf_stats};
use crate::campaign::ckpt;
use crate::campaign::identity::MODEL_VERSION;
use crate::campaign::store::{CampaignJob, JobState, Store, StoreError};
use crate::contact::count_contacts;
use crate::io::figures::{energies_plot, side_view};
use crate::io::svg::{Plot, Series, Style, rose, turf_picture};
use crate::model::units::density_to_g_per_cm3;
use crate::sim::{StageKind, StageState};
pub use common::JobResult;
use common::{PAPER_EQ19, f, t_pm, table_head};

/// Paper Table 1: (alpha in units of pi as (num, den), rho_S, K before, K after), 1/um.
const PAPER_TABLE1: [((u32, u32), f64, f64, f64); 9] = [
    ((1, 2), 100.0, 0.644, 0.419),
    ((1, 2), 50.0, 0.627, 0.405),
    ((1, 2), 25.0, 0.626, 0.395),
    ((1, 3), 100.0, 0.452, 0.281),
    ((1, 3), 50.0, 0.443, 0.271),
    ((1, 3), 25.0, 0.440, 0.253),
    ((1, 4), 100.0, 0.351, 0.221),
    ((1, 4), 50.0, 0.336, 0.198),
    ((1, 4), 25.0, 0.333, 0.174),
];

/// Why a report could not be made.
#[derive(Debug, thiserror::Error)]
pub enum ReportError {
    /// The ledger could not be read.
    #[error(transparent)]
    Store(#[from] StoreError),
    /// A checkpoint could not be read.
    #[error(transparent)]
    Io(#[from] crate::io::IoError),
    /// A checkpoint's bytes are not those the ledger recorded.
    #[error(
        "{}: blake3 {got} does not match the ledger's {recorded}; the checkpoint was changed after it was written. \
         `turfsim campaign redo --damaged --db {}` queues its job to be redone from its newest good checkpoint, then `campaign run`",
        path.display(),
        ledger.display()
    )]
    Changed {
        /// The checkpoint.
        path: PathBuf,
        /// blake3 of its bytes now.
        got: String,
        /// blake3 the ledger recorded.
        recorded: String,
        /// The ledger.
        ledger: PathBuf,
    },
    /// A kept checkpoint of a finished job is missing or damaged (any of them: the stage
    /// ends the report reads, the analyse stage's end, the mid-stage ones kept).
    #[error(
        "{}: {why}. `turfsim campaign redo --damaged --db {}` queues its job to be redone from its newest good checkpoint, then `campaign run`",
        path.display(),
        ledger.display()
    )]
    Damaged {
        /// The checkpoint.
        path: PathBuf,
        /// What is wrong with it.
        why: String,
        /// The ledger.
        ledger: PathBuf,
    },
    /// A finished job has no generate checkpoint (the ledger lost a row).
    #[error("job {0}: no generate checkpoint")]
    NoGenerate(String),
    /// The output folder holds something other than an earlier report (a campaign folder,
    /// a folder of other files): it is never replaced.
    #[error(
        "{}: {why}; a report replaces only an empty folder or an earlier report. Nothing was \
         changed: give --out a new folder",
        out.display()
    )]
    NotAReport {
        /// The folder.
        out: PathBuf,
        /// What it holds.
        why: String,
    },
    /// The report folder could not be written (the previous report is left as it was).
    // The cause is in the message, not the `source` (it printed twice under `{:#}`).
    #[error("writing the report folder {}: {cause}", out.display())]
    Write {
        /// The report folder.
        out: PathBuf,
        /// What failed.
        cause: crate::io::IoError,
    },
}

fn load_stage(
    store: &Store,
    id: &str,
    stage: StageKind,
) -> Result<Option<(StageState, String)>, ReportError> {
    let rows = store.checkpoints(id)?;
    let Some(row) = rows.iter().find(|r| r.stage == stage && r.stage_done) else {
        return Ok(None);
    };
    let path = store.root().join(&row.path);
    let got = ckpt::file_blake3(&path)?;
    if got != row.blake3 {
        return Err(ReportError::Changed {
            path,
            got,
            recorded: row.blake3.clone(),
            ledger: store.path().to_path_buf(),
        });
    }
    let st = ckpt::read_state(&path)?;
    Ok(Some((st, row.content_hash.clone())))
}

/// What a report says about the analysis and the model of the ledger it reads.
#[derive(Debug, Clone, Default)]
pub struct ReportNotes {
    /// Jobs whose recorded observables were re-measured from their final checkpoints by
    /// [`remeasure_observables`], each with the analysis version they had been recorded
    /// under.
    pub remeasured: Vec<(String, String)>,
    /// Why recorded observables of another analysis version were not re-recorded (a
    /// read-only report, an executor other than the physics), if so.
    pub not_rerecorded: Option<String>,
    /// The model versions of the ledger's jobs when they are not this binary's (a
    /// read-only report of an older model's ledger); empty otherwise.
    pub ledger_models: Vec<String>,
}

/// Reanalysis without re-running: every finished job of `campaign` whose observables were
/// recorded under another analysis version than [`ANALYSIS_VERSION`] is measured again from
/// its final checkpoint (verified against its recorded blake3) and its observables are
/// re-recorded with this version; the job's id, model version, state and checkpoints stay.
/// A job recorded under this version is left alone (not even read). Only for ledgers of the
/// physics executor (the engine's test stand-in records synthetic observables: listed in
/// `not_rerecorded`, nothing changed).
pub fn remeasure_observables(
    store: &mut Store,
    campaign: &str,
) -> Result<ReportNotes, ReportError> {
    let mut notes = ReportNotes::default();
    let stale: Vec<(String, String)> = store
        .analysis_versions(campaign)?
        .into_iter()
        .filter(|(_, v)| v != ANALYSIS_VERSION)
        .collect();
    if stale.is_empty() {
        return Ok(notes);
    }
    let executors = store.executors()?;
    if executors.iter().any(|e| e != "physics") {
        notes.not_rerecorded = Some(format!(
            "{} job(s) recorded under another analysis version were not re-measured: the ledger's executor is {}, not the physics",
            stale.len(),
            executors.join(", ")
        ));
        return Ok(notes);
    }
    let params: BTreeMap<String, crate::campaign::JobParams> = store
        .campaign_jobs(campaign)?
        .into_iter()
        .map(|j| (j.id, j.params))
        .collect();
    for (id, version) in stale {
        let Some(p) = params.get(&id) else { continue };
        use crate::campaign::StageExecutor as _;
        let exec = crate::campaign::physics::PhysicsExecutor;
        // As a run records them: every stage's end, then the final state's (the last
        // stage's end, read once).
        let mut observables = Vec::new();
        let mut last = None;
        for &kind in &p.stages {
            last = load_stage(store, &id, kind)?.map(|(st, _)| st);
            if let Some(st) = &last {
                observables.extend(exec.stage_observables(p, st));
            }
        }
        if let Some(st) = &last {
            observables.extend(exec.observables(p, st));
        }
        store.rerecord_observables(&id, &observables)?;
        notes.remeasured.push((id, version));
    }
    Ok(notes)
}

/// Load the results of every finished job of `campaign` (planning order). Jobs not done
/// are listed in the second value.
pub fn collect(
    store: &Store,
    campaign: &str,
) -> Result<(Vec<JobResult>, Vec<String>), ReportError> {
    let mut out = Vec::new();
    let mut missing = Vec::new();
    for job in store.campaign_jobs(campaign)? {
        let CampaignJob {
            id, params, state, ..
        } = job;
        if state != JobState::Done {
            missing.push(format!("{} ({state})", &id[..12]));
            continue;
        }
        // Every checkpoint the ledger keeps for the job is verified, not only those read
        // below: a report stands on all of them (README, "Kill and resume").
        let root = store.root();
        for row in store.checkpoints(&id)? {
            if let Some(why) = crate::campaign::workers::file_damage(&root, &row) {
                return Err(ReportError::Damaged {
                    path: root.join(&row.path),
                    why,
                    ledger: store.path().to_path_buf(),
                });
            }
        }
        let mut hashes = Vec::new();
        let (generated, h) = load_stage(store, &id, StageKind::Generate)?
            .ok_or_else(|| ReportError::NoGenerate(id.clone()))?;
        hashes.push((StageKind::Generate, h));
        let before = turf_stats(&generated.scene);
        let relax = load_stage(store, &id, StageKind::Relax)?;
        let (after, gamma, relax) = match relax {
            Some((st, h)) => {
                hashes.push((StageKind::Relax, h));
                let s = turf_stats(&st.scene);
                let g = count_contacts(&st.scene).per_tube_length();
                (Some(s), Some(g), Some(st))
            }
            None => (None, None, None),
        };
        let compress = match load_stage(store, &id, StageKind::Compress)? {
            Some((st, h)) => {
                hashes.push((StageKind::Compress, h));
                let m = measure_compression(&st);
                Some((st, m))
            }
            None => None,
        };
        out.push(JobResult {
            id,
            params,
            hashes,
            before,
            after,
            gamma,
            relax,
            compress,
        });
    }
    Ok((out, missing))
}

/// Value with its standard error, or the value alone when the error is undefined.
fn pm(v: f64, se: f64, d: usize) -> String {
    if se.is_finite() {
        format!("{} +- {}", f(v, d), f(se, d))
    } else {
        f(v, d)
    }
}

/// A paper value, or "-" where the paper gives none.
fn g(v: f64) -> String {
    if v.is_finite() {
        format!("{v}")
    } else {
        "-".to_string()
    }
}

/// ` (variant)` after a job id in campaigns with `[[variant]]` tables, else nothing.
fn variant_tag(j: &JobResult) -> String {
    if j.params.variant.is_empty() {
        String::new()
    } else {
        format!(" ({})", j.params.variant)
    }
}

fn alpha_label(deg: f64) -> String {
    for den in 1..=12u32 {
        for num in 1..=12u32 {
            if (deg - 180.0 * num as f64 / den as f64).abs() < 1e-9 {
                return if num == 1 {
                    format!("pi/{den}")
                } else {
                    format!("{num}pi/{den}")
                };
            }
        }
    }
    format!("{deg:.2} deg")
}

fn paper_cell(deg: f64, rho: f64) -> Option<(f64, f64)> {
    PAPER_TABLE1
        .iter()
        .find(|((n, d), r, _, _)| {
            (deg - 180.0 * *n as f64 / *d as f64).abs() < 1e-9 && (*r - rho).abs() < 1e-9
        })
        .map(|(_, _, b, a)| (*b, *a))
}

/// [`fit_line`] on the points whose coordinates are both finite (failed measurements are
/// NaN and enter no fit).
fn fit_line_finite(x: &[f64], y: &[f64]) -> Option<LineFit> {
    let (fx, fy): (Vec<f64>, Vec<f64>) = x
        .iter()
        .zip(y)
        .filter(|(a, b)| a.is_finite() && b.is_finite())
        .map(|(a, b)| (*a, *b))
        .unzip();
    fit_line(&fx, &fy)
}

fn fit_row(
    o: &mut String,
    csv: &mut String,
    name: &str,
    fit: Option<LineFit>,
    paper: (f64, f64),
    xs: &str,
) {
    match fit {
        Some(ft) => {
            let _ = writeln!(
                o,
                "| {name} | {} | {} | {} | {} | {} | {} | {} |",
                pm(ft.a, ft.se_a, 4),
                pm(ft.b, ft.se_b, 6),
                f(ft.r2, 3),
                ft.n,
                g(paper.0),
                g(paper.1),
                if ft.n > 2 {
                    ""
                } else {
                    "2 points: exact line, no standard errors"
                }
            );
            let _ = writeln!(
                csv,
                "{name},{:.6e},{:.6e},{:.6e},{:.6e},{:.6},{},{},{},,,,,,,,,,,,,,",
                ft.a, ft.se_a, ft.b, ft.se_b, ft.r2, ft.n, paper.0, paper.1
            );
        }
        None => {
            let _ = writeln!(
                o,
                "| {name} | - | - | - | - | {} | {} | not enough distinct values of {xs} |",
                g(paper.0),
                g(paper.1)
            );
        }
    }
}

/// The lines a + b x over the x range of `x`: ours (least squares, solid) and the paper's
/// (dashed, labelled `paper` + `eq`), each where there is one.
fn fit_lines(
    x: &[f64],
    ours: Option<(f64, f64)>,
    paper: Option<(f64, f64)>,
    eq: &str,
) -> Vec<Series> {
    let (lo, hi) = x
        .iter()
        .filter(|v| v.is_finite())
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(p, q), &v| {
            (p.min(v), q.max(v))
        });
    if !(lo <= hi) {
        return Vec::new();
    }
    let line = |label: String, (a, b): (f64, f64), style, quoted| Series {
        label,
        points: vec![(lo, a + b * lo), (hi, a + b * hi)],
        style,
        quoted,
        ..Default::default()
    };
    let mut out = Vec::new();
    if let Some(ab) = ours {
        out.push(line("least squares".into(), ab, Style::Line, false));
    }
    if let Some(ab) = paper {
        out.push(line(format!("paper {eq}"), ab, Style::Dashed, true));
    }
    out
}

/// Points (x, y) labelled "jobs", with our least-squares line and the paper's where given.
fn scatter_with_lines(
    (title, xlabel, ylabel): (&str, &str, &str),
    x: &[f64],
    y: &[f64],
    ours: Option<(f64, f64)>,
    paper: Option<(f64, f64)>,
    eq: &str,
) -> String {
    let mut series = vec![Series {
        label: "jobs".into(),
        points: x.iter().copied().zip(y.iter().copied()).collect(),
        style: Style::Points,
        ..Default::default()
    }];
    series.extend(fit_lines(x, ours, paper, eq));
    Plot {
        title: title.into(),
        xlabel: xlabel.into(),
        ylabel: ylabel.into(),
        series,
        ..Default::default()
    }
    .render()
}

/// Write the report of `campaign` into `out`. Returns the files written (sorted).
///
/// One function per output, in the order they appear in `report.md`: the header, the
/// adaptive ensembles, the jobs and their content hashes, the per-job statistics
/// (`jobs.csv`), Table 1 (`table1.csv`), the fits (18), the variants, the compression
/// (`fits.csv` rows and figures), Fig. 6 and the list of files; then `report.html`, the
/// finished Markdown with every figure inline.
pub fn write_report(
    store: &Store,
    campaign: &str,
    out: &Path,
) -> Result<Vec<PathBuf>, ReportError> {
    write_report_with(store, campaign, out, &ReportNotes::default())
}

/// [`write_report`] with what the report's header says about reanalysis and the ledger's
/// model (`notes`, from [`remeasure_observables`] and the caller).
pub fn write_report_with(
    store: &Store,
    campaign: &str,
    out: &Path,
    notes: &ReportNotes,
) -> Result<Vec<PathBuf>, ReportError> {
    check_out(out)?;
    let (all_jobs, missing) = collect(store, campaign)?;
    // With [[variant]] tables, the paper's tables and fits are the reference variant's (the
    // first); the variants section compares them all.
    let variants = variants::variant_names(&all_jobs);
    let jobs: Vec<JobResult> = all_jobs
        .iter()
        .filter(|j| variants.first() == Some(&j.params.variant))
        .cloned()
        .collect();
    let mut files: BTreeMap<String, String> = BTreeMap::new();
    let model = if notes.ledger_models.is_empty() {
        MODEL_VERSION.to_string()
    } else {
        notes.ledger_models.join(", ")
    };
    let version = format!(
        "turfsim {} ({model}, {ANALYSIS_VERSION})",
        env!("CARGO_PKG_VERSION")
    );
    let mut ids: Vec<&str> = all_jobs.iter().map(|j| j.id.as_str()).collect();
    ids.sort();
    let campaign_hash = blake3::hash(format!("{version}\n{}\n", ids.join("\n")).as_bytes())
        .to_hex()
        .to_string();

    let mut md = String::new();
    write_header(
        &mut md,
        store,
        campaign,
        &campaign_hash,
        &version,
        all_jobs.len(),
        &missing,
    )?;
    write_analysis_notes(&mut md, notes);
    write_ensembles(&mut md, store, campaign)?;
    write_job_hashes(&mut md, &all_jobs);
    files.insert("jobs.csv".into(), write_job_statistics(&mut md, &all_jobs));
    files.insert("table1.csv".into(), write_table1(&mut md, &jobs));
    write_table1_figures(&mut files, &jobs);
    if let Some(csv) = equilibrium::write_equilibrium(&mut md, &jobs) {
        files.insert("equilibrium.csv".into(), csv);
    }
    let points = Fit18Points::of(&jobs);
    // se_*: standard errors of the least-squares fit (18); for the compression fits the
    // spread of the reported interval (the wider of bootstrap and least squares, named in
    // *_interval), with both intervals' ends after it.
    let mut fcsv = String::from(
        "relation,a,se_a,b,se_b,r2,n,paper_a,paper_b,a_lo95,a_hi95,b_lo95,b_hi95,a_interval,b_interval,a_boot_lo95,a_boot_hi95,b_boot_lo95,b_boot_hi95,a_ls_lo95,a_ls_hi95,b_ls_lo95,b_ls_hi95\n",
    );
    write_fits18(&mut md, &mut fcsv, &points);
    write_fits18_bootstrap(&mut md, &points, &campaign_hash);
    if variants.len() > 1 {
        variants::write_variants(&all_jobs, &campaign_hash, &mut md, &mut files);
        let series = store.series_state(campaign)?;
        series::write_compression_variants(&all_jobs, series.as_ref(), &mut md, &mut files);
    }
    write_compression_section(&mut md, &mut files, &mut fcsv, &jobs, &campaign_hash);
    files.insert("fits.csv".into(), fcsv);
    write_fig6(&mut files, &points);
    write_files_list(&mut md, &files);
    let html = html::report_html(campaign, &md, &files);
    files.insert("report.html".into(), html);
    files.insert("report.md".into(), md);
    write_files(out, files)
}

/// The report's head: campaign hash, code version, executor, finished jobs.
fn write_header(
    md: &mut String,
    store: &Store,
    campaign: &str,
    campaign_hash: &str,
    version: &str,
    finished: usize,
    missing: &[String],
) -> Result<(), ReportError> {
    let _ = writeln!(md, "# Campaign report: {campaign}\n");
    let _ = writeln!(md, "- campaign hash: `{campaign_hash}`");
    let _ = writeln!(md, "- code version: {version}");
    let executors = store.executors()?;
    if executors.iter().any(|e| e != "physics") {
        let _ = writeln!(
            md,
            "- **executor: {}: not simulation results** (the engine's test stand-in)",
            executors.join(", ")
        );
    }
    let _ = writeln!(
        md,
        "- finished jobs: {}; not finished: {}",
        finished,
        if missing.is_empty() {
            "none".to_string()
        } else {
            missing.join(", ")
        }
    );
    Ok(())
}

/// The header's lines on the analysis version, reanalysis and the ledger's model.
fn write_analysis_notes(md: &mut String, notes: &ReportNotes) {
    let _ = writeln!(
        md,
        "- analysis version: {ANALYSIS_VERSION} (every measurement below is made by it from the jobs' checkpoints)"
    );
    if !notes.remeasured.is_empty() {
        let mut from: Vec<&str> = notes.remeasured.iter().map(|(_, v)| v.as_str()).collect();
        from.sort();
        from.dedup();
        let _ = writeln!(
            md,
            "- reanalysis: the recorded observables of {} job(s) (recorded under {}) were re-measured from their final checkpoints by {ANALYSIS_VERSION} and re-recorded in the ledger; job ids, model version and checkpoints unchanged",
            notes.remeasured.len(),
            from.join(", ")
        );
    }
    if let Some(n) = &notes.not_rerecorded {
        let _ = writeln!(md, "- reanalysis: {n}");
    }
    if !notes.ledger_models.is_empty() {
        let _ = writeln!(
            md,
            "- **model version of the ledger's jobs: {}** (this binary is {MODEL_VERSION}): a read-only report of another model's results, measured by this binary's analysis; running them is refused",
            notes.ledger_models.join(", ")
        );
    }
}

/// "Adaptive ensembles": each grid point's realizations, status and half-widths (nothing
/// for a campaign without `[ensemble]`).
fn write_ensembles(md: &mut String, store: &Store, campaign: &str) -> Result<(), StoreError> {
    let Some(ens) = store.ensemble_of(campaign)? else {
        return Ok(());
    };
    let points: Vec<_> = store
        .ensemble_points()?
        .into_iter()
        .filter(|p| p.campaign == campaign)
        .collect();
    let targets: Vec<String> = ens
        .target
        .iter()
        .map(|(k, v)| format!("{k} {:.0} %", 100.0 * v))
        .collect();
    let _ = writeln!(
        md,
        "\n## Adaptive ensembles\n\nTargets (relative 95 % half-width of the mean): {}; realizations from {} to {} in steps of {} (src/campaign/ensemble.rs).\n",
        targets.join(", "),
        ens.min,
        ens.max,
        ens.batch
    );
    table_head(
        md,
        "| rho_S (1/um^2) | alpha (deg) | realizations | status | half-widths at the last evaluation |",
    );
    let mut hit_max = 0;
    for p in &points {
        let d = &p.decision;
        if d.status == crate::campaign::ensemble::PointStatus::MaxReached {
            hit_max += 1;
        }
        let widths: Vec<String> = d.widths.iter().map(|w| w.text(d.evaluated_at)).collect();
        let _ = writeln!(
            md,
            "| {} | {:.3} | {} of {} done{} | {} | {} |",
            p.seed_density_per_um2,
            p.cone_angle_deg,
            p.done,
            d.planned,
            if p.failed > 0 {
                format!(", {} failed (no value)", p.failed)
            } else {
                String::new()
            },
            if d.status == crate::campaign::ensemble::PointStatus::MaxReached {
                "**max reached**"
            } else {
                d.status.name()
            },
            widths.join(", ")
        );
    }
    if hit_max > 0 {
        let _ = writeln!(
            md,
            "\n{hit_max} point(s) reached the maximum of {} realizations with an interval still wider than its target: their intervals below are wider than asked.",
            ens.max
        );
    }
    let undefined = points
        .iter()
        .filter(|p| p.decision.widths.iter().any(|w| w.undefined))
        .count();
    if undefined > 0 {
        let _ = writeln!(
            md,
            "\n{undefined} point(s) have a target that failed in half or more of their realizations (\"undefined\"): the rule leaves it out there, since more realizations cannot estimate a quantity mostly undefined at that point; its mean below is over the realizations where it is defined."
        );
    }
    Ok(())
}

/// The jobs and the content hashes of the stage results used.
fn write_job_hashes(md: &mut String, all_jobs: &[JobResult]) {
    let _ = writeln!(
        md,
        "\nJobs and the content hashes of the stage results used (`io::state_content_hash`):\n"
    );
    table_head(
        md,
        "| job | rho_S (1/um^2) | alpha | realization | stage results |",
    );
    for j in all_jobs {
        let hs: Vec<String> = j
            .hashes
            .iter()
            .map(|(k, h)| format!("{}: `{}`", k.name(), &h[..16]))
            .collect();
        let _ = writeln!(
            md,
            "| `{}`{} | {} | {} | {} | {} |",
            j.id,
            variant_tag(j),
            j.params.seed_density_per_um2,
            alpha_label(j.params.cone_angle_deg),
            j.params.realization,
            hs.join(", ")
        );
    }
}

/// "Turf statistics and mechanical response per job"; returns `jobs.csv`.
fn write_job_statistics(md: &mut String, all_jobs: &[JobResult]) -> String {
    let mut csv = String::from(
        "job,rho_s_per_um2,alpha_deg,realization,K_before_per_um,K_after_per_um,line_density_per_um2,connectivity_per_um,mean_height_um,mass_density_g_per_cm3,E_MPa,peak_stress_MPa,peak_strain,sigma_b_MPa,sigma_b_over_E,lambda_um,lambda_std_um\n",
    );
    let _ = writeln!(md, "\n## Turf statistics and mechanical response per job\n");
    let _ = writeln!(
        md,
        "K: tortuosity (1/um), l: line density (1/um^2), gamma: connectivity (1/um), h: mean height (um), rho_m: mass density (g/cm^3), E (MPa), sigma_b at strain 0.1 (MPa), lambda: buckling wavelength (um). Statistics after relaxation.\n"
    );
    table_head(
        md,
        "| job | rho_S | alpha | K before | K after | l | gamma | h | rho_m | E | sigma_b | sigma_b/E | lambda |",
    );
    for j in all_jobs {
        let a = j.after.as_ref();
        let l = a.map_or(f64::NAN, |s| s.line_density_per_um2);
        let (e, pk, pe, sb, lam, lstd) = j.compress.as_ref().map_or(
            (f64::NAN, f64::NAN, f64::NAN, f64::NAN, f64::NAN, f64::NAN),
            |(_, m)| {
                (
                    m.response.modulus_mpa,
                    m.response.peak_stress_mpa,
                    m.response.peak_strain,
                    m.response.sigma_b_mpa,
                    m.wavelength_um,
                    m.wavelength_std_um,
                )
            },
        );
        let rho_m = a.map_or(f64::NAN, |s| {
            density_to_g_per_cm3(s.mass_density_fg_per_um3)
        });
        let _ = writeln!(
            md,
            "| `{}`{} | {} | {} | {} | {} | {} | {} | {} | {} | {} | {} | {} | {} |",
            &j.id[..12],
            variant_tag(j),
            j.params.seed_density_per_um2,
            alpha_label(j.params.cone_angle_deg),
            f(j.before.tortuosity_per_um, 4),
            f(a.map_or(f64::NAN, |s| s.tortuosity_per_um), 4),
            f(l, 2),
            f(j.gamma.unwrap_or(f64::NAN), 4),
            f(a.map_or(f64::NAN, |s| s.mean_height_um), 3),
            f(rho_m, 5),
            f(e, 2),
            f(sb, 4),
            f(sb / e, 4),
            f(lam, 3)
        );
        let _ = writeln!(
            csv,
            "{},{},{},{},{:.6e},{:.6e},{:.6e},{:.6e},{:.6e},{:.6e},{:.6e},{:.6e},{:.6e},{:.6e},{:.6e},{:.6e},{:.6e}",
            j.id,
            j.params.seed_density_per_um2,
            j.params.cone_angle_deg,
            j.params.realization,
            j.before.tortuosity_per_um,
            a.map_or(f64::NAN, |s| s.tortuosity_per_um),
            l,
            j.gamma.unwrap_or(f64::NAN),
            a.map_or(f64::NAN, |s| s.mean_height_um),
            rho_m,
            e,
            pk,
            pe,
            sb,
            sb / e,
            lam,
            lstd
        );
    }
    csv
}

/// Table 1 (mean curvature before and after relaxation, beside the paper); returns
/// `table1.csv`.
fn write_table1(md: &mut String, jobs: &[JobResult]) -> String {
    let _ = writeln!(
        md,
        "\n## Table 1: mean curvature K (1/um), (before) after relaxation\n"
    );
    let _ = writeln!(
        md,
        "Ours: mean +- 95 % Student-t half-width over the realizations (the mean alone for one); paper in the second line of each cell.\n"
    );
    let (alphas, rhos) = grid_axes(jobs);
    let mut t1csv = String::from(
        "alpha_deg,rho_s_per_um2,n,K_before_per_um,K_after_per_um,paper_K_before_per_um,paper_K_after_per_um,K_before_lo95,K_before_hi95,K_after_lo95,K_after_hi95\n",
    );
    let header: Vec<String> = rhos.iter().map(|r| format!("rho_S = {r}")).collect();
    let _ = writeln!(md, "| alpha | {} |", header.join(" | "));
    let _ = writeln!(md, "|---|{}", "---|".repeat(rhos.len()));
    for &al in &alphas {
        let mut cells = Vec::new();
        for &rh in &rhos {
            let sel: Vec<&JobResult> = jobs
                .iter()
                .filter(|j| j.params.cone_angle_deg == al && j.params.seed_density_per_um2 == rh)
                .collect();
            let kb = t_interval(
                &sel.iter()
                    .map(|j| j.before.tortuosity_per_um)
                    .collect::<Vec<_>>(),
            );
            // A job not relaxed counts as NaN and so is left out of the mean; the csv's n
            // counts the jobs of the cell.
            let ka = t_interval(
                &sel.iter()
                    .map(|j| j.after.as_ref().map_or(f64::NAN, |s| s.tortuosity_per_um))
                    .collect::<Vec<_>>(),
            );
            let paper = paper_cell(al, rh);
            let ps = paper.map_or("paper: -".to_string(), |(b, a)| format!("paper: ({b}) {a}"));
            cells.push(format!("({}) {}<br>{}", t_pm(&kb, 3), t_pm(&ka, 3), ps));
            let _ = writeln!(
                t1csv,
                "{al},{rh},{},{:.6e},{:.6e},{},{},{:.6e},{:.6e},{:.6e},{:.6e}",
                sel.len(),
                kb.mean,
                ka.mean,
                paper.map_or("".to_string(), |p| p.0.to_string()),
                paper.map_or("".to_string(), |p| p.1.to_string()),
                kb.lo,
                kb.hi,
                ka.lo,
                ka.hi
            );
        }
        let _ = writeln!(md, "| {} | {} |", alpha_label(al), cells.join(" | "));
    }
    t1csv
}

/// The cone angles (deg) and seed densities (1/um^2) of the jobs, each once, largest first
/// (Table 1's order).
fn grid_axes(jobs: &[JobResult]) -> (Vec<f64>, Vec<f64>) {
    let mut alphas: Vec<f64> = jobs.iter().map(|j| j.params.cone_angle_deg).collect();
    alphas.sort_by(|a, b| b.partial_cmp(a).unwrap());
    alphas.dedup();
    let mut rhos: Vec<f64> = jobs.iter().map(|j| j.params.seed_density_per_um2).collect();
    rhos.sort_by(|a, b| b.partial_cmp(a).unwrap());
    rhos.dedup();
    (alphas, rhos)
}

/// Table 1 as two figures, K before and after relaxation against rho_S: per cone angle
/// ours (mean, 95 % Student-t interval over the realizations, as in the table) and the
/// paper's value (open circles) where it has one.
fn write_table1_figures(files: &mut BTreeMap<String, String>, jobs: &[JobResult]) {
    let (alphas, rhos) = grid_axes(jobs);
    // (file, before or after, our K of a job, the paper's of its (before, after) pair)
    type Panel = (
        &'static str,
        &'static str,
        fn(&JobResult) -> f64,
        fn((f64, f64)) -> f64,
    );
    let panels: [Panel; 2] = [
        (
            "fig_table1_before.svg",
            "before",
            |j| j.before.tortuosity_per_um,
            |p| p.0,
        ),
        (
            "fig_table1_after.svg",
            "after",
            |j| j.after.as_ref().map_or(f64::NAN, |s| s.tortuosity_per_um),
            |p| p.1,
        ),
    ];
    for (name, when, k, paper_k) in panels {
        let mut series = Vec::new();
        for &al in &alphas {
            let ivs: Vec<(f64, crate::analysis::ensemble::Interval)> = rhos
                .iter()
                .map(|&rh| {
                    let ks: Vec<f64> = jobs
                        .iter()
                        .filter(|j| {
                            j.params.cone_angle_deg == al && j.params.seed_density_per_um2 == rh
                        })
                        .map(k)
                        .collect();
                    (rh, t_interval(&ks))
                })
                .collect();
            series.push(Series {
                label: format!("alpha = {}: ours", alpha_label(al)),
                points: ivs.iter().map(|(r, iv)| (*r, iv.mean)).collect(),
                // One realization has no interval: a bar of zero length at the mean.
                bounds: ivs
                    .iter()
                    .map(|(_, iv)| {
                        if iv.lo.is_finite() {
                            (iv.lo, iv.hi)
                        } else {
                            (iv.mean, iv.mean)
                        }
                    })
                    .collect(),
                style: Style::ErrorBars,
                ..Default::default()
            });
            let paper: Vec<(f64, f64)> = rhos
                .iter()
                .filter_map(|&rh| paper_cell(al, rh).map(|p| (rh, paper_k(p))))
                .collect();
            if !paper.is_empty() {
                series.push(Series {
                    label: format!("alpha = {}: paper", alpha_label(al)),
                    points: paper,
                    style: Style::Hollow,
                    quoted: true,
                    ..Default::default()
                });
            }
        }
        files.insert(
            name.into(),
            Plot {
                title: format!("Table 1: mean curvature K {when} relaxation, ours and the paper's"),
                xlabel: "seed density rho_S (1/um^2)".into(),
                ylabel: format!("K {when} relaxation (1/um)"),
                series,
                ..Default::default()
            }
            .render(),
        );
    }
}

/// One relation of eq. (18): what is fitted, the paper's coefficients, its Fig. 6 panel
/// and its points, one per relaxed job (w = walk step).
struct Relation18 {
    /// The relation, `y = a + b x`.
    name: &'static str,
    /// The paper's (a, b) (eq. (18)).
    paper: (f64, f64),
    /// The generation parameter x varies with (for "not enough distinct values of ...").
    varies: &'static str,
    /// Fig. 6 panel: file, title, x and y axis labels (with units).
    figure: (&'static str, &'static str, &'static str, &'static str),
    /// x of each relaxed job.
    x: Vec<f64>,
    /// y of each relaxed job.
    y: Vec<f64>,
}

/// The points of the fits (18) and of Fig. 6.
struct Fit18Points<'a> {
    /// The relaxed jobs, in report order.
    relaxed: Vec<&'a JobResult>,
    /// (18a) K w / alpha against w^2 rho_S, (18b) l / rho_S against alpha, (18c) gamma w
    /// against w^2 rho_S.
    relations: [Relation18; 3],
}

impl<'a> Fit18Points<'a> {
    fn of(jobs: &'a [JobResult]) -> Fit18Points<'a> {
        let relaxed: Vec<&JobResult> = jobs.iter().filter(|j| j.after.is_some()).collect();
        let w_of = |j: &JobResult| j.params.turf.walk_step_um;
        let each =
            |f: &dyn Fn(&JobResult) -> f64| relaxed.iter().map(|j| f(j)).collect::<Vec<f64>>();
        let w2_rho = each(&|j| w_of(j).powi(2) * j.params.seed_density_per_um2);
        let relations = [
            Relation18 {
                name: "K w / alpha = a + b w^2 rho_S",
                paper: (0.23, 0.5e-3),
                varies: "rho_S",
                figure: (
                    "fig6a_tortuosity.svg",
                    "tortuosity against seed density (Fig. 6a)",
                    "w^2 rho_S (1)",
                    "K w / alpha (1)",
                ),
                x: w2_rho.clone(),
                y: each(&|j| {
                    j.after.as_ref().unwrap().tortuosity_per_um * w_of(j)
                        / j.params.cone_angle_rad()
                }),
            },
            Relation18 {
                name: "l / rho_S = a + b alpha",
                paper: (0.9, 0.14),
                varies: "alpha",
                figure: (
                    "fig6b_density.svg",
                    "line density against cone angle (Fig. 6b)",
                    "alpha (rad)",
                    "l / rho_S (1)",
                ),
                x: each(&|j| j.params.cone_angle_rad()),
                y: each(&|j| {
                    j.after.as_ref().unwrap().line_density_per_um2 / j.params.seed_density_per_um2
                }),
            },
            Relation18 {
                name: "gamma w = a + b w^2 rho_S",
                paper: (0.22, 0.02),
                varies: "rho_S",
                figure: (
                    "fig6c_connectivity.svg",
                    "connectivity against seed density (Fig. 6c)",
                    "w^2 rho_S (1)",
                    "gamma w (1)",
                ),
                x: w2_rho,
                y: each(&|j| j.gamma.unwrap() * w_of(j)),
            },
        ];
        Fit18Points { relaxed, relations }
    }
}

/// "Fits of eq. (18)": the least-squares lines beside the paper's (rows also in `fcsv`).
fn write_fits18(md: &mut String, fcsv: &mut String, p: &Fit18Points) {
    let _ = writeln!(md, "\n## Fits of eq. (18) (relaxed turfs, w = walk step)\n");
    table_head(
        md,
        "| relation | a | b | R^2 | points | paper a | paper b | note |",
    );
    for r in &p.relations {
        fit_row(md, fcsv, r.name, fit_line(&r.x, &r.y), r.paper, r.varies);
    }
}

/// The fits (18) again, each coefficient with the wider of its stratified bootstrap
/// interval over the realizations of each grid point (the grid is kept) and its
/// least-squares interval (`analysis::ensemble::fit_interval`).
fn write_fits18_bootstrap(md: &mut String, p: &Fit18Points, campaign_hash: &str) {
    let relaxed = &p.relaxed;
    let _ = writeln!(
        md,
        "\nThe same fits, coefficient [95 % interval]: the wider of the stratified bootstrap (2000 resamples of the realizations within each grid point) and the least-squares interval (coefficient +- t(0.975, n - 2) se, which counts the misfit between grid points); which one in the last column:\n"
    );
    table_head(md, "| relation | a | b | grid points | interval (a, b) |");
    let mut keys: Vec<(f64, f64)> = Vec::new();
    for j in relaxed {
        let k = (j.params.seed_density_per_um2, j.params.cone_angle_deg);
        if !keys.contains(&k) {
            keys.push(k);
        }
    }
    for r in &p.relations {
        let (name, xs, ys) = (r.name, &r.x, &r.y);
        let groups: Vec<Vec<(f64, f64)>> = keys
            .iter()
            .map(|k| {
                relaxed
                    .iter()
                    .enumerate()
                    .filter(|(_, j)| (j.params.seed_density_per_um2, j.params.cone_angle_deg) == *k)
                    .map(|(i, _)| (xs[i], ys[i]))
                    .collect()
            })
            .collect();
        let cell = |iv: &crate::analysis::ensemble::Interval, d: usize| {
            format!("{} [{}, {}]", f(iv.mean, d), f(iv.lo, d), f(iv.hi, d))
        };
        match crate::analysis::ensemble::fit_interval(
            &groups,
            crate::analysis::ensemble::seed_for(campaign_hash, name),
        ) {
            Some(fi) => {
                let ((a, ka), (b, kb)) = (fi.a_reported(), fi.b_reported());
                let _ = writeln!(
                    md,
                    "| {name} | {} | {} | {} | {}, {} |",
                    cell(&a, 4),
                    cell(&b, 6),
                    keys.len(),
                    ka.name(),
                    kb.name()
                );
            }
            None => {
                let _ = writeln!(md, "| {name} | - | - | {} | - |", keys.len());
            }
        }
    }
}

/// "Compression": (19), sigma_b(l), E and sigma_b / E (`compression.rs`, rows also
/// in `fcsv`), the compression figures and the binormal orientation of the first
/// compressed job.
fn write_compression_section(
    md: &mut String,
    files: &mut BTreeMap<String, String>,
    fcsv: &mut String,
    jobs: &[JobResult],
    campaign_hash: &str,
) {
    let comp: Vec<(&JobResult, &Measurements)> = jobs
        .iter()
        .filter_map(|j| j.compress.as_ref().map(|(_, m)| (j, m)))
        .filter(|(j, _)| j.after.is_some())
        .collect();
    let _ = writeln!(md, "\n## Compression\n");
    if comp.is_empty() {
        let _ = writeln!(
            md,
            "No job of this campaign compresses (its report asks for nothing that needs it)."
        );
        return;
    }
    compression::write_compression(md, files, fcsv, &comp, campaign_hash, &alpha_label);
    compression_figures(files, &comp);
    write_first_compressed_job(md, files, comp[0]);
}

/// Stress-strain curves, sigma_b against l, and the wavelength fit (19).
fn compression_figures(files: &mut BTreeMap<String, String>, comp: &[(&JobResult, &Measurements)]) {
    let l_of = |j: &JobResult| j.after.as_ref().unwrap().line_density_per_um2;
    let xs: Vec<f64> = comp
        .iter()
        .map(|(j, _)| j.gamma.unwrap() / j.after.as_ref().unwrap().tortuosity_per_um)
        .collect();
    let ys: Vec<f64> = comp
        .iter()
        .map(|(j, m)| m.wavelength_um * l_of(j).sqrt())
        .collect();
    let sx: Vec<f64> = comp.iter().map(|(j, _)| l_of(j)).collect();
    let sy: Vec<f64> = comp.iter().map(|(_, m)| m.response.sigma_b_mpa).collect();
    let fsb = fit_line_finite(&sx, &sy);
    let mut curves = Vec::new();
    for (j, _) in comp {
        let (st, _) = j.compress.as_ref().unwrap();
        curves.push(Series {
            label: format!(
                "{} rho={} a={}",
                &j.id[..6],
                j.params.seed_density_per_um2,
                alpha_label(j.params.cone_angle_deg)
            ),
            points: st
                .series
                .iter()
                .filter(|s| s.strain_mean > 0.0)
                .map(|s| (s.strain_mean, s.stress_mean * 1e-6))
                .collect(),
            style: Style::Line,
            ..Default::default()
        });
    }
    files.insert(
        "fig_stress_strain.svg".into(),
        Plot {
            title: "interval-mean nominal stress against nominal strain, per job (Fig. 7, 10)"
                .into(),
            xlabel: "nominal strain (1)".into(),
            ylabel: "nominal stress (MPa)".into(),
            series: curves,
            ..Default::default()
        }
        .render(),
    );
    files.insert(
        "fig_sigma_b_vs_l.svg".into(),
        scatter_with_lines(
            (
                "post-buckling stress against line density (Fig. 9a)",
                "line density l (1/um^2)",
                "sigma_b (MPa)",
            ),
            &sx,
            &sy,
            fsb.map(|ft| (ft.a, ft.b)),
            None,
            "",
        ),
    );
    files.insert(
        "fig_lambda_fit.svg".into(),
        scatter_with_lines(
            (
                "wavelength against gamma / K (Fig. 13)",
                "gamma / K (1)",
                "lambda sqrt(l) (1)",
            ),
            &xs,
            &ys,
            fit_line_finite(&xs, &ys).map(|ft| (ft.a, ft.b)),
            Some(PAPER_EQ19),
            "(19)",
        ),
    );
}

/// The first compressed job: "Binormal orientation" and its rose plots, its turf at strain
/// 0.1 and its energies during compression.
fn write_first_compressed_job(
    md: &mut String,
    files: &mut BTreeMap<String, String>,
    (j0, m0): (&JobResult, &Measurements),
) {
    let (st0, _) = j0.compress.as_ref().unwrap();
    let _ = writeln!(
        md,
        "\n### Binormal orientation (Fig. 14), job `{}`\n",
        &j0.id[..12]
    );
    table_head(
        md,
        "| instant | alignment (mean resultant length of doubled angles) | mean axis (deg) |",
    );
    for o in &m0.alignment {
        let _ = writeln!(
            md,
            "| {} | {} | {} |",
            o.instant,
            f(o.alignment, 3),
            f(o.mean_angle_rad.to_degrees(), 1)
        );
        files.insert(
            format!("fig_rose_{}.svg", o.instant),
            rose(
                &format!("binormals, {}: alignment {:.2}", o.instant, o.alignment),
                &o.rose,
            ),
        );
    }
    let at = st0
        .snapshots
        .iter()
        .find(|(l, _)| l.starts_with("strain_0.1"))
        .map_or(&st0.scene, |(_, s)| s);
    files.insert(
        "fig_turf_strain_0.1.svg".into(),
        turf_picture(
            "compressed turf at nominal strain 0.1, 3 x 3 periodic cells (Fig. 8, 12)",
            &side_view(at, 3),
            at.punch.map(|p| p.z),
        ),
    );
    files.insert(
        "fig_energies.svg".into(),
        energies_plot(
            &format!("energies during compression, job {}", &j0.id[..12]),
            &st0.series,
        ),
    );
}

/// Fig. 6: the statistics against the generation parameters, each with our least-squares
/// line and the paper's (18) over the same x range.
fn write_fig6(files: &mut BTreeMap<String, String>, p: &Fit18Points) {
    for r in &p.relations {
        let (name, title, xl, yl) = r.figure;
        let mut series = vec![Series {
            label: "relaxed turfs".into(),
            points: r.x.iter().copied().zip(r.y.iter().copied()).collect(),
            style: Style::Points,
            ..Default::default()
        }];
        let ours = fit_line(&r.x, &r.y).map(|ft| (ft.a, ft.b));
        series.extend(fit_lines(&r.x, ours, Some(r.paper), "(18)"));
        files.insert(
            name.into(),
            Plot {
                title: title.into(),
                xlabel: xl.into(),
                ylabel: yl.into(),
                series,
                ..Default::default()
            }
            .render(),
        );
    }
}

/// "Files": a link to every other file of the report, `report.html` (made from this
/// Markdown once it is finished) among them.
fn write_files_list(md: &mut String, files: &BTreeMap<String, String>) {
    let _ = writeln!(md, "\n## Files\n");
    let mut names: Vec<&str> = files
        .keys()
        .map(String::as_str)
        .chain(["report.html"])
        .collect();
    names.sort_unstable();
    for n in &names {
        let _ = writeln!(md, "- [{n}]({n})");
    }
}

/// Refuse `out` unless it is absent, empty, or an earlier report (its `report.md` one of
/// ours) holding no campaign data: a ledger, checkpoints, job or Slurm folders. (A report
/// written over a live campaign folder moved its ledger and checkpoints aside.)
fn check_out(out: &Path) -> Result<(), ReportError> {
    let refuse = |why: String| ReportError::NotAReport {
        out: out.to_path_buf(),
        why,
    };
    let rd = match std::fs::read_dir(out) {
        Ok(rd) => rd,
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => return Ok(()),
        Err(e) => return Err(refuse(format!("not a folder that can be read ({e})"))),
    };
    let names: Vec<String> = rd
        .flatten()
        .map(|e| e.file_name().to_string_lossy().into_owned())
        .collect();
    if names.is_empty() {
        return Ok(());
    }
    let mut data: Vec<&String> = names
        .iter()
        .filter(|n| {
            n.contains(".sqlite")
                || n.ends_with(".ckpt")
                || n.as_str() == "jobs"
                || n.as_str() == "slurm"
        })
        .collect();
    data.sort();
    if !data.is_empty() {
        let list: Vec<&str> = data.iter().map(|n| n.as_str()).collect();
        return Err(refuse(format!(
            "it holds campaign data ({})",
            list.join(", ")
        )));
    }
    let ours =
        std::fs::read(out.join("report.md")).is_ok_and(|b| b.starts_with(b"# Campaign report: "));
    if !ours {
        return Err(refuse(format!(
            "it holds {} file(s) and no report.md of an earlier report",
            names.len()
        )));
    }
    Ok(())
}

/// Write the report's files into `out`, all or none: a full disk leaves the previous
/// report as it was.
fn write_files(out: &Path, files: BTreeMap<String, String>) -> Result<Vec<PathBuf>, ReportError> {
    let bytes: BTreeMap<String, Vec<u8>> = files
        .into_iter()
        .map(|(n, t)| (n, t.into_bytes()))
        .collect();
    let kept = crate::campaign::ckpt::write_folder_atomic(out, &bytes).map_err(|cause| {
        ReportError::Write {
            out: out.to_path_buf(),
            cause,
        }
    })?;
    if let Some(k) = kept {
        eprintln!(
            "note: the previous {} held more than report files; it is kept as {}",
            out.display(),
            k.display()
        );
    }
    Ok(bytes.keys().map(|n| out.join(n)).collect())
}
