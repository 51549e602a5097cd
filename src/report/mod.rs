//! What a campaign's finished jobs give: `campaign report` (the paper's tables, fits and
//! figures, written to `results/<campaign>/` as Markdown, CSV and SVG, and the Markdown
//! with its figures inline as one self-contained `report.html`) and `campaign compare`.
//! It sits beside `campaign`, reading the ledger and the stage-end checkpoints and never
//! running anything.
//!
//! The compute side reads the ledger and the checkpoints into plain data, then writers
//! format it; this module runs the two in `report.md`'s order and writes the folder, all
//! files or none:
//!
//! - `collect`: every finished job's results ([`JobResult`], verified checkpoints) and the
//!   reanalysis of recorded observables ([`remeasure_observables`]);
//! - `data`: the report's head and paper sections computed (campaign hash, job rows,
//!   Table 1, the fits (18) with their intervals);
//! - [`ensembles`]: the adaptive ensembles' status, computed once for the report and for
//!   `campaign status`;
//! - `compression`: the compression part computed (grid points, ensembles, fits), with
//!   `buckling` (lambda about buckling, where the turf buckles);
//! - `equilibrium` (which relaxations reached the equilibrium criterion), `variants` (the
//!   `[[variant]]` study) and [`series`] (the variants' or a `[series]`'s paired
//!   compressions, and the adaptive series' status, rendered once for the report and for
//!   `campaign status`): those sections computed;
//! - `markdown`, `csv`, `svg`: the writers of all of those into `report.md`, the CSV files
//!   and the figures; `common`: the cell formats and constants they share;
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
use std::path::{Path, PathBuf};

mod buckling;
mod collect;
mod common;
pub mod compare;
mod compression;
mod csv;
mod data;
pub mod ensembles;
mod equilibrium;
mod html;
mod markdown;
pub mod series;
mod svg;
mod variants;

use crate::campaign::store::{Store, StoreError};
pub use collect::{JobResult, ReportNotes, collect, remeasure_observables};
use compression::Compressed;
use data::ReportData;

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

/// Write the report of `campaign` into `out`. Returns the files written (sorted).
///
/// The report's data are computed first (`ReportData`), then written in the order they
/// appear in `report.md`: the header, the adaptive ensembles, the jobs and their content
/// hashes, the per-job statistics (`jobs.csv`), Table 1 (`table1.csv`, figures), the
/// equilibrium of the relaxations, the fits (18), the variants, the compression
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
    let d = ReportData::compute(store, campaign, notes)?;
    let mut files: BTreeMap<String, String> = BTreeMap::new();
    let mut md = String::new();
    markdown::head(&mut md, &d);
    markdown::job_statistics(&mut md, &d.job_rows);
    files.insert("jobs.csv".into(), csv::jobs(&d.job_rows));
    markdown::table1(&mut md, &d.table1);
    files.insert("table1.csv".into(), csv::table1(&d.table1));
    svg::table1(&mut files, &d.table1);
    if let Some(eq) = equilibrium::EquilibriumData::of(&d.jobs) {
        markdown::equilibrium(&mut md, &eq);
        files.insert("equilibrium.csv".into(), csv::equilibrium(&eq));
    }
    let mut fcsv = String::from(csv::FITS_HEAD);
    markdown::fits18(&mut md, &d.fits18);
    csv::fits18(&mut fcsv, &d.fits18);
    if d.variants.len() > 1 {
        if let Some(v) = variants::VariantsData::of(&d.all_jobs, &d.campaign_hash) {
            markdown::variants(&mut md, &v);
            files.insert("variants.csv".into(), csv::variants(&v));
            files.insert("variants_fit18.csv".into(), csv::variants_fit18(&v));
        }
        if let Some(c) = series::CompressionVariants::of(&d.all_jobs, d.series.as_ref()) {
            markdown::compression_variants(&mut md, &c);
            files.insert(
                "variants_compression.csv".into(),
                csv::compression_variants(&c),
            );
        }
    }
    compression_section(&mut md, &mut files, &mut fcsv, &d);
    files.insert("fits.csv".into(), fcsv);
    svg::fig6(&mut files, &d.fits18);
    markdown::files_list(&mut md, &files);
    let html = html::report_html(campaign, &md, &files);
    files.insert("report.html".into(), html);
    files.insert("report.md".into(), md);
    write_files(out, files)
}

/// "Compression": (19), sigma_b(l), E and sigma_b / E (`compression`, rows also in
/// `fcsv`), the per-job compression figures and the binormal orientation of the first
/// compressed job, for the reference jobs compressed after a relaxation.
fn compression_section(
    md: &mut String,
    files: &mut BTreeMap<String, String>,
    fcsv: &mut String,
    d: &ReportData,
) {
    let comp: Vec<Compressed> = d
        .jobs
        .iter()
        .filter_map(|j| {
            let (st, m) = j.compress.as_ref()?;
            j.after.as_ref()?;
            Some((j, st, m))
        })
        .collect();
    markdown::compression_head(md, comp.is_empty());
    let Some(&first) = comp.first() else {
        return;
    };
    write_compression(md, files, fcsv, &comp, &d.campaign_hash);
    svg::compression(files, &comp);
    markdown::binormal_orientation(md, first.0, first.2);
    svg::first_compressed_job(files, first);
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

/// Write the compression section into `md` and its files into `files`; fits go into the
/// fits CSV `fcsv`. `comp` are the jobs with a compression and a relaxed state, in
/// planning order.
fn write_compression(
    md: &mut String,
    files: &mut BTreeMap<String, String>,
    fcsv: &mut String,
    comp: &[Compressed],
    campaign_hash: &str,
) {
    let d = compression::CompressionData::of(comp, campaign_hash);
    markdown::compression_jobs(md, comp);
    files.insert("compression_jobs.csv".into(), csv::compression_jobs(comp));
    markdown::compression_ensembles(md, &d);
    files.insert("ensembles.csv".into(), csv::ensembles(&d));
    markdown::modulus_definitions(md, &d);
    markdown::ensemble_curves(md, &d);
    files.insert("ensemble_curves.csv".into(), csv::ensemble_curves(&d));
    markdown::paper_comparison(md, &d);
    markdown::compression_fits(md, &d);
    csv::compression_fits(fcsv, &d);
    markdown::lambda(md, &d);
    files.insert("lambda_jobs.csv".into(), csv::lambda_jobs(&d));
    csv::lambda_fits(fcsv, &d);
    markdown::fig9a(md, &d);
    csv::fig9a(fcsv, &d);
    markdown::buckling(md, &d);
    let (local, jobs) = csv::buckling(&d);
    files.insert("local_strain.csv".into(), local);
    files.insert("buckling_jobs.csv".into(), jobs);
    svg::buckling(files, &d);
    svg::compression_ensembles(files, &d);
    svg::paper_ranges(files, &d);
}
