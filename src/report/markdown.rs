//! The Markdown writer of `report.md`'s head and paper sections, from [`ReportData`]: the
//! header, the adaptive ensembles, the jobs and their content hashes, the per-job
//! statistics, Table 1, the fits (18), the first compressed job's binormal orientation and
//! the list of files. Numbers are printed with fixed formats (`common`).

use std::collections::BTreeMap;
use std::fmt::Write as _;

use super::collect::{JobResult, ReportNotes};
use super::common::{alpha_label, f, g, pm, t_pm, table_head};
use super::data::{Fits18, JobRow, Relation18, ReportData, Table1};
use super::ensembles::EnsembleStatus;
use crate::analysis::ANALYSIS_VERSION;
use crate::analysis::measure::Measurements;
use crate::campaign::ensemble::PointStatus;
use crate::campaign::identity::MODEL_VERSION;
use crate::campaign::spec::Ensemble;

/// The report's head: campaign hash, code version, executor, finished jobs, the analysis
/// notes, the adaptive ensembles and the jobs with their content hashes.
pub(crate) fn head(md: &mut String, d: &ReportData) {
    let _ = writeln!(md, "# Campaign report: {}\n", d.campaign);
    let _ = writeln!(md, "- campaign hash: `{}`", d.campaign_hash);
    let _ = writeln!(md, "- code version: {}", d.version);
    if d.executors.iter().any(|e| e != "physics") {
        let _ = writeln!(
            md,
            "- **executor: {}: not simulation results** (the engine's test stand-in)",
            d.executors.join(", ")
        );
    }
    let _ = writeln!(
        md,
        "- finished jobs: {}; not finished: {}",
        d.all_jobs.len(),
        if d.missing.is_empty() {
            "none".to_string()
        } else {
            d.missing.join(", ")
        }
    );
    analysis_notes(md, &d.notes);
    if let Some((ens, status)) = &d.ensembles {
        ensembles(md, ens, status);
    }
    job_hashes(md, &d.all_jobs);
}

/// The header's lines on the analysis version, reanalysis and the ledger's model.
fn analysis_notes(md: &mut String, notes: &ReportNotes) {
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

/// "Adaptive ensembles": each grid point's realizations, status and half-widths.
fn ensembles(md: &mut String, ens: &Ensemble, status: &EnsembleStatus) {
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
    for p in &status.points {
        let widths: Vec<&str> = p.widths.iter().map(|w| w.text.as_str()).collect();
        let _ = writeln!(
            md,
            "| {} | {:.3} | {} of {} done{} | {} | {} |",
            p.seed_density_per_um2,
            p.cone_angle_deg,
            p.done,
            p.planned,
            if p.failed > 0 {
                format!(", {} failed (no value)", p.failed)
            } else {
                String::new()
            },
            if p.status == PointStatus::MaxReached {
                "**max reached**"
            } else {
                p.status.name()
            },
            widths.join(", ")
        );
    }
    if status.max_reached > 0 {
        let _ = writeln!(
            md,
            "\n{} point(s) reached the maximum of {} realizations with an interval still wider than its target: their intervals below are wider than asked.",
            status.max_reached, ens.max
        );
    }
    if status.undefined > 0 {
        let _ = writeln!(
            md,
            "\n{} point(s) have a target that failed in half or more of their realizations (\"undefined\"): the rule leaves it out there, since more realizations cannot estimate a quantity mostly undefined at that point; its mean below is over the realizations where it is defined.",
            status.undefined
        );
    }
}

/// ` (variant)` after a job id in campaigns with `[[variant]]` tables, else nothing.
fn variant_tag(variant: &str) -> String {
    if variant.is_empty() {
        String::new()
    } else {
        format!(" ({variant})")
    }
}

/// The jobs and the content hashes of the stage results used.
fn job_hashes(md: &mut String, all_jobs: &[JobResult]) {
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
            variant_tag(&j.params.variant),
            j.params.seed_density_per_um2,
            alpha_label(j.params.cone_angle_deg),
            j.params.realization,
            hs.join(", ")
        );
    }
}

/// "Turf statistics and mechanical response per job".
pub(crate) fn job_statistics(md: &mut String, rows: &[JobRow]) {
    let _ = writeln!(md, "\n## Turf statistics and mechanical response per job\n");
    let _ = writeln!(
        md,
        "K: tortuosity (1/um), l: line density (1/um^2), gamma: connectivity (1/um), h: mean height (um), rho_m: mass density (g/cm^3), E (MPa), sigma_b at strain 0.1 (MPa), lambda: buckling wavelength (um). Statistics after relaxation.\n"
    );
    table_head(
        md,
        "| job | rho_S | alpha | K before | K after | l | gamma | h | rho_m | E | sigma_b | sigma_b/E | lambda |",
    );
    for r in rows {
        let _ = writeln!(
            md,
            "| `{}`{} | {} | {} | {} | {} | {} | {} | {} | {} | {} | {} | {} | {} |",
            &r.id[..12],
            variant_tag(&r.variant),
            r.rho,
            alpha_label(r.alpha_deg),
            f(r.k_before, 4),
            f(r.k_after, 4),
            f(r.l, 2),
            f(r.gamma, 4),
            f(r.h, 3),
            f(r.rho_m, 5),
            f(r.e, 2),
            f(r.sigma_b, 4),
            f(r.sigma_b / r.e, 4),
            f(r.lambda, 3)
        );
    }
}

/// Table 1 (mean curvature before and after relaxation, beside the paper).
pub(crate) fn table1(md: &mut String, t: &Table1) {
    let _ = writeln!(
        md,
        "\n## Table 1: mean curvature K (1/um), (before) after relaxation\n"
    );
    let _ = writeln!(
        md,
        "Ours: mean +- 95 % Student-t half-width over the realizations (the mean alone for one); paper in the second line of each cell.\n"
    );
    let header: Vec<String> = t.rhos.iter().map(|r| format!("rho_S = {r}")).collect();
    let _ = writeln!(md, "| alpha | {} |", header.join(" | "));
    let _ = writeln!(md, "|---|{}", "---|".repeat(t.rhos.len()));
    for (al, row) in t.alphas.iter().zip(&t.cells) {
        let cells: Vec<String> = row
            .iter()
            .map(|c| {
                let ps = c
                    .paper
                    .map_or("paper: -".to_string(), |(b, a)| format!("paper: ({b}) {a}"));
                format!("({}) {}<br>{}", t_pm(&c.before, 3), t_pm(&c.after, 3), ps)
            })
            .collect();
        let _ = writeln!(md, "| {} | {} |", alpha_label(*al), cells.join(" | "));
    }
}

/// One fit (18)'s row: the least-squares line beside the paper's.
fn fit18_row(md: &mut String, r: &Relation18) {
    let (name, paper) = (r.name, r.paper);
    match &r.fit {
        Some(ft) => {
            let _ = writeln!(
                md,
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
        }
        None => {
            let _ = writeln!(
                md,
                "| {name} | - | - | - | - | {} | {} | not enough distinct values of {} |",
                g(paper.0),
                g(paper.1),
                r.varies
            );
        }
    }
}

/// "Fits of eq. (18)": the least-squares lines beside the paper's, then the same fits with
/// intervals (the wider of the stratified bootstrap and the least-squares interval).
pub(crate) fn fits18(md: &mut String, p: &Fits18) {
    let _ = writeln!(md, "\n## Fits of eq. (18) (relaxed turfs, w = walk step)\n");
    table_head(
        md,
        "| relation | a | b | R^2 | points | paper a | paper b | note |",
    );
    for r in &p.relations {
        fit18_row(md, r);
    }
    let _ = writeln!(
        md,
        "\nThe same fits, coefficient [95 % interval]: the wider of the stratified bootstrap (2000 resamples of the realizations within each grid point) and the least-squares interval (coefficient +- t(0.975, n - 2) se, which counts the misfit between grid points); which one in the last column:\n"
    );
    table_head(md, "| relation | a | b | grid points | interval (a, b) |");
    let cell = |iv: &crate::analysis::ensemble::Interval, d: usize| {
        format!("{} [{}, {}]", f(iv.mean, d), f(iv.lo, d), f(iv.hi, d))
    };
    for r in &p.relations {
        let name = r.name;
        match &r.interval {
            Some(fi) => {
                let ((a, ka), (b, kb)) = (fi.a_reported(), fi.b_reported());
                let _ = writeln!(
                    md,
                    "| {name} | {} | {} | {} | {}, {} |",
                    cell(&a, 4),
                    cell(&b, 6),
                    p.grid_points,
                    ka.name(),
                    kb.name()
                );
            }
            None => {
                let _ = writeln!(md, "| {name} | - | - | {} | - |", p.grid_points);
            }
        }
    }
}

/// The head of "Compression", and why it is empty where no job compresses.
pub(crate) fn compression_head(md: &mut String, none: bool) {
    let _ = writeln!(md, "\n## Compression\n");
    if none {
        let _ = writeln!(
            md,
            "No job of this campaign compresses (its report asks for nothing that needs it)."
        );
    }
}

/// "Binormal orientation" of the first compressed job `j0` (its measurements `m0`).
pub(crate) fn binormal_orientation(md: &mut String, j0: &JobResult, m0: &Measurements) {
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
    }
}

/// "Files": a link to every other file of the report, `report.html` (made from this
/// Markdown once it is finished) among them.
pub(crate) fn files_list(md: &mut String, files: &BTreeMap<String, String>) {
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
