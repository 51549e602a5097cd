//! The Markdown writer of `report.md`'s head, paper and compression sections, from
//! [`ReportData`] and [`CompressionData`]: the header, the adaptive ensembles, the jobs and
//! their content hashes, the per-job statistics, Table 1, the fits (18), the compression's
//! tables (per job, ensembles, definitions of E, E of the mean curve, against the paper,
//! fits, lambda about buckling, Fig. 9a, where the turf buckles), the first compressed
//! job's binormal orientation and the list of files; and, at the end of this file, the
//! relaxation's equilibrium ([`EquilibriumData`]), the variants' relaxed turfs
//! ([`VariantsData`]) and their compressions with the adaptive series' status
//! ([`CompressionVariants`]).
//! Numbers are printed with fixed formats (`common`).

use std::collections::BTreeMap;
use std::fmt::Write as _;

use super::collect::{JobResult, ReportNotes};
use super::common::{PAPER_EQ19, alpha_label, f, failed_note, g, pm, sets_cell, t_pm, table_head};
use super::compression::{
    Compressed, CompressionData, PAPER_E_MPA, PAPER_SIGMA_OVER_E, PAPER_TABLE2_RHO, Point,
    quantity_row,
};
use super::data::{Fits18, JobRow, Relation18, ReportData, Table1};
use super::ensembles::EnsembleStatus;
use super::equilibrium::{Criterion, EquilibriumData, Spread};
use super::series::{AdaptiveStatus, COLUMNS, CompressionVariants, PairedRow};
use super::variants::{QUANTITIES, VariantsData};
use crate::analysis::ANALYSIS_VERSION;
use crate::analysis::buckling::{BAND_UM, BUCKLE_FACTOR, BUCKLE_MIN_STRAIN, BUCKLED_BY, Buckling};
use crate::analysis::ensemble::FitInterval;
use crate::analysis::measure::{Measurements, VERTICAL_TANGENT};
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
    section(
        md,
        "## Adaptive ensembles",
        &format!(
            "Targets (relative 95 % half-width of the mean): {}; realizations from {} to {} in steps of {} (src/campaign/ensemble.rs).",
            targets.join(", "),
            ens.min,
            ens.max,
            ens.batch
        ),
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
            failed_note(p.failed as usize, " (no value)"),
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
    section(
        md,
        "## Turf statistics and mechanical response per job",
        "K: tortuosity (1/um), l: line density (1/um^2), gamma: connectivity (1/um), h: mean height (um), rho_m: mass density (g/cm^3), E (MPa), sigma_b at strain 0.1 (MPa), lambda: buckling wavelength (um). Statistics after relaxation.",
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
    section(
        md,
        "## Table 1: mean curvature K (1/um), (before) after relaxation",
        "Ours: mean +- 95 % Student-t half-width over the realizations (the mean alone for one); paper in the second line of each cell.",
    );
    let header: Vec<String> = t.rhos.iter().map(|r| format!("rho_S = {r}")).collect();
    labelled_row(md, "alpha", &header);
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
        labelled_row(md, &alpha_label(*al), &cells);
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

/// A value, or "failed" when its measurement failed.
fn num_or_failed(v: f64, d: usize) -> String {
    if v.is_finite() {
        format!("{v:.d$}")
    } else {
        "failed".to_string()
    }
}

/// The header row of a table with one column per grid point, and its separator.
fn points_head(md: &mut String, first: &str, points: &[Point]) {
    let header: Vec<String> = points.iter().map(|p| p.label(&alpha_label)).collect();
    labelled_row(md, first, &header);
    let _ = writeln!(md, "|---|{}", "---|".repeat(points.len()));
}

/// A section's heading line (`## ...` or `### ...`) after a blank line, then its
/// introductory paragraph, each followed by a blank line.
fn section(md: &mut String, heading: &str, intro: &str) {
    let _ = writeln!(md, "\n{heading}\n\n{intro}\n");
}

/// A table row: the label `first` in the first column, then `cells`.
fn labelled_row(md: &mut String, first: &str, cells: &[String]) {
    let _ = writeln!(md, "| {first} | {} |", cells.join(" | "));
}

/// "Measurements per job": every measurement, failures named, with the balance and stick
/// counts.
pub(crate) fn compression_jobs(md: &mut String, comp: &[Compressed]) {
    section(
        md,
        "### Measurements per job",
        "All on the interval-mean stress (the punch force averaged over every step of a sample interval). E: initial modulus, the least-squares slope of the stress over nominal strain 0.0025..0.0125 from the first stick of a tube end (MPa; linear in the curve, so the mean of per-job E is the E of the ensemble-mean curve); peak: first stress maximum followed by a 10 % drop (MPa, strain); drop: relative load drop after it up to strain 0.1; sigma_b: mean stress over strain 0.095..0.105 (MPa); lambda: turf mean and median of the per-tube buckling wavelength (um); balance: |mean punch force - mean support force| / mean punch force past strain 0.01; stuck/detached: attachments of tube ends to the punch and detachments during the compression. \"failed\": the measurement failed, its cause is listed below the table.",
    );
    table_head(
        md,
        "| job | rho_S | alpha | E | peak | peak strain | drop | sigma_b | sigma_b/E | lambda mean / median | balance | stuck / detached |",
    );
    let mut causes = Vec::new();
    for &(j, st, m) in comp {
        let r = &m.response;
        let d = &st.scene.diagnostics;
        let _ = writeln!(
            md,
            "| `{}` | {} | {} | {} | {} | {} | {} | {} | {} | {} / {} | {} | {} / {} |",
            &j.id[..12],
            j.params.seed_density_per_um2,
            alpha_label(j.params.cone_angle_deg),
            num_or_failed(r.modulus_mpa, 2),
            num_or_failed(r.peak_stress_mpa, 3),
            f(r.peak_strain, 4),
            f(r.load_drop, 3),
            num_or_failed(r.sigma_b_mpa, 4),
            num_or_failed(r.sigma_b_mpa / r.modulus_mpa, 4),
            f(m.wavelength_um, 3),
            f(m.wavelength_quartiles_um[1], 3),
            f(r.balance, 4),
            d.punch_attachments,
            d.punch_detachments
        );
        for f in &r.flags {
            causes.push(format!("- `{}`: {f}", &j.id[..12]));
        }
    }
    if causes.is_empty() {
        let _ = writeln!(md, "\nNo measurement failed.");
    } else {
        let _ = writeln!(md, "\nFailed measurements and their causes:\n");
        for c in causes {
            let _ = writeln!(md, "{c}");
        }
    }
}

/// "Ensembles per grid point": every quantity's mean [95 % Student-t interval].
pub(crate) fn compression_ensembles(md: &mut String, d: &CompressionData) {
    section(
        md,
        "### Ensembles per grid point",
        "Each cell: mean [95 % Student-t interval of the mean, mean +- t(0.975, n-1) sd / sqrt(n)] (sd: standard deviation over realizations, n: realizations whose measurement succeeded). Failed measurements (previous table) are left out.",
    );
    points_head(md, "quantity", &d.points);
    for (name, unit, dec, ivs) in &d.rows {
        let cells: Vec<String> = ivs.iter().map(|iv| iv.fmt(*dec)).collect();
        labelled_row(md, &format!("{name} ({unit})"), &cells);
    }
}

/// "Definitions of E and their sensitivity": mean [95 % Student-t interval] with the
/// coefficient of variation (sd / mean) over realizations.
pub(crate) fn modulus_definitions(md: &mut String, d: &CompressionData) {
    section(
        md,
        "### Definitions of E and their sensitivity",
        "Each cell: mean [95 % Student-t interval of the mean] in MPa, then the coefficient of variation (sd / mean) over realizations, on the same curves. The reported E is the first row: the least-squares slope over nominal strain 0.0025..0.0125 from the first stick (linear in the curve). The span rows are that slope over other spans from the same start (no peak or impact test: a span that reaches the first peak measures its rounding). The steepest 0.005 window, the headline E until 2026-12-22, is a maximum over windows and biased upward (docs/compression.md). A value <= 0 counts as failed here too.",
    );
    points_head(md, "definition", &d.points);
    for (name, cells) in &d.definitions {
        let cells: Vec<String> = cells
            .iter()
            .map(|c| {
                let iv = &c.iv;
                format!(
                    "{} [{}, {}], CV {}{}",
                    f(iv.mean, 1),
                    f(iv.lo, 1),
                    f(iv.hi, 1),
                    f(iv.std / iv.mean, 2),
                    failed_note(c.failed, "")
                )
            })
            .collect();
        labelled_row(md, name, &cells);
    }
}

/// "E of the ensemble-mean curve": its bootstrap interval beside the mean of per-job E.
pub(crate) fn ensemble_curves(md: &mut String, d: &CompressionData) {
    section(
        md,
        "### E of the ensemble-mean curve",
        "The interval-mean stress of the realizations whose E is defined, interpolated on E's grid (strain 0.0025..0.0125, step 5e-5) and averaged; E of that mean curve is its least-squares slope, with the 95 % percentile bootstrap interval over realizations (2000 resamples of the realizations, the mean curve and its slope recomputed). E is linear in the curve, so E of the mean curve equals the mean of per-job E (beside it with its 95 % Student-t interval, the report's interval for means); the bootstrap interval is the narrower of the two at small n. The mean curves with their 95 % Student-t bands, on a 0.001 strain grid where every realization of the point reaches, are in `ensemble_curves.csv` (stress in MPa, and divided by each job's line density l as in Fig. 10, MPa um^2).",
    );
    table_head(
        md,
        "| grid point | E of the mean curve (MPa) [bootstrap] | mean of per-job E (MPa) [Student-t] | realizations |",
    );
    for (p, c) in d.points.iter().zip(&d.curves) {
        let _ = writeln!(
            md,
            "| {} | {} | {} | {} of {} |",
            p.label(&alpha_label),
            c.of_mean.fmt(2),
            c.per_job.fmt(2),
            c.on_grid,
            p.jobs.len()
        );
    }
}

/// "Against the paper": Table 2's E and density, sigma_b / E, (19), then Fig. 10's
/// ordering.
pub(crate) fn paper_comparison(md: &mut String, d: &CompressionData) {
    let row = |name: &str| {
        let r = quantity_row(&d.rows, name);
        (r.2, &r.3)
    };
    let _ = writeln!(md, "\n### Against the paper\n");
    table_head(
        md,
        "| grid point | E (MPa) | paper E | mass density (g/cm^3) | paper | sigma_b / E | first peak / E | paper | lambda mean (um) | (19) with our gamma/K, l (um) |",
    );
    let (e, dens, ratio, peak_ratio, lam) = (
        row("E"),
        row("mass density"),
        row("sigma_b / E"),
        row("first peak / E"),
        row("lambda (turf mean)"),
    );
    for (i, (p, pred)) in d.points.iter().zip(&d.predictions).enumerate() {
        let paper_e = if p.rho == PAPER_TABLE2_RHO {
            format!("{}-{}", PAPER_E_MPA.0, PAPER_E_MPA.1)
        } else {
            "-".into()
        };
        let paper_d = if p.rho == PAPER_TABLE2_RHO {
            "0.02 (+-6 %)"
        } else {
            "-"
        };
        let _ = writeln!(
            md,
            "| {} | {} | {paper_e} | {} | {paper_d} | {} | {} | {}-{} | {} | {} |",
            p.label(&alpha_label),
            e.1[i].fmt(e.0),
            dens.1[i].fmt(dens.0),
            ratio.1[i].fmt(ratio.0),
            peak_ratio.1[i].fmt(peak_ratio.0),
            PAPER_SIGMA_OVER_E.0,
            PAPER_SIGMA_OVER_E.1,
            lam.1[i].fmt(lam.0),
            pred.fmt(3)
        );
    }
    let _ = writeln!(
        md,
        "\nThe paper's sigma / E = 0.04-0.07 (end of its Section 4.2.1) is the estimate of Zbib et al.'s collective-buckling model for the buckling stress, which the paper says agrees with its results; SPEC 8 reads it as sigma_b / E at strain 0.1. Both ratios are printed. Since the secant modulus is the first peak over its strain, first peak / E = peak strain x (secant / E): a curve straight up to its peak would give the peak strain itself.\n"
    );
    let _ = writeln!(
        md,
        "\nFig. 10 ordering (the more tortuous turf has the lower initial modulus), decided on per-job E (the slope over strain 0.0025..0.0125): at each density, for every pair of angles whose E is defined in two or more realizations, the difference of the ensemble means E(larger alpha) - E(smaller alpha) with its 95 % Welch interval (two independent ensembles, Welch-Satterthwaite degrees of freedom rounded down).\n"
    );
    table_head(
        md,
        "| rho_S | alphas | K (1/um), more / less tortuous | E difference (MPa) | paper's ordering holds |",
    );
    for q in &d.fig10 {
        let verdict = if q.d.hi < 0.0 {
            "yes (interval below 0)"
        } else if q.d.lo > 0.0 {
            "no: reversed (interval above 0)"
        } else if q.d.lo.is_nan() {
            "too few realizations"
        } else {
            "not resolved (interval contains 0)"
        };
        let _ = writeln!(
            md,
            "| {} | {} vs {} | {} / {} | {} | {verdict} |",
            q.rho,
            alpha_label(q.alphas.0),
            alpha_label(q.alphas.1),
            f(q.k.0, 3),
            f(q.k.1, 3),
            q.d.fmt(2)
        );
    }
}

/// "Fits with intervals": (19) and sigma_b against l.
pub(crate) fn compression_fits(md: &mut String, d: &CompressionData) {
    section(
        md,
        "### Fits with intervals",
        "Eq. (19) as printed, lambda / sqrt(l), is not dimensionless; we fit the dimensionless reading lambda sqrt(l) = a + b gamma / K (SPEC 8). sigma_b in MPa against l in 1/um^2 (Fig. 9a). Coefficient [95 % interval]: the wider of the stratified bootstrap (2000 resamples of the realizations within each grid point, the grid kept) and the least-squares interval (coefficient +- t(0.975, n - 2) se, which counts the law's misfit between grid points as scatter); which one in the last column. `fits.csv` has both.",
    );
    table_head(
        md,
        "| relation | a | b | R^2 | points | paper a | paper b | interval (a, b) |",
    );
    for r in &d.fits {
        let (name, paper) = (r.name, r.paper);
        match &r.fit {
            Some(fi) => {
                let ((a, ka), (b, kb)) = (fi.a_reported(), fi.b_reported());
                let _ = writeln!(
                    md,
                    "| {name} | {} | {} | {} | {} | {} | {} | {}, {} |",
                    a.fmt(4),
                    b.fmt(5),
                    f(fi.fit.r2, 3),
                    fi.fit.n,
                    f(paper.0, 2),
                    f(paper.1, 2),
                    ka.name(),
                    kb.name()
                );
            }
            None => {
                let _ = writeln!(
                    md,
                    "| {name} | - | - | - | - | {} | {} | - |",
                    f(paper.0, 2),
                    f(paper.1, 2)
                );
            }
        }
    }
}

/// "Fig. 9a tested": sigma_b against l per cone angle, line and power law.
pub(crate) fn fig9a(md: &mut String, d: &CompressionData) {
    section(
        md,
        "### Fig. 9a tested: sigma_b against l per cone angle",
        "sigma_b (MPa) = a + b l (l in 1/um^2) and sigma_b = c l^p (fitted as ln sigma_b = ln c + p ln l), per cone angle over its grid points (densities) and over all of them. Coefficient [95 % interval: the wider of the stratified bootstrap over realizations and the least-squares interval]. The paper reads the dependence of sigma_b on l as \"practically the same as dependence on seed density\": if sigma_b were a function of l alone, the angles' lines would coincide, so the exponents and slopes of different angles agree within their intervals and the all-angle fit is as good as each angle's (compare the R^2). p above 1 is superlinear.",
    );
    table_head(
        md,
        "| cone angle | grid points | b (MPa um^2) | R^2 (line) | p | R^2 (log-log) | p > 1 |",
    );
    let cell = |f: &Option<FitInterval>, d: usize| {
        f.as_ref()
            .map_or("-".to_string(), |fi| fi.b_reported().0.fmt(d))
    };
    let r2 = |fit: &Option<FitInterval>| fit.as_ref().map_or("-".to_string(), |fi| f(fi.fit.r2, 3));
    for s in &d.fig9a {
        let superlinear = s.power.as_ref().map_or("-", |fi| {
            let (b, _) = fi.b_reported();
            if b.lo > 1.0 {
                "yes (interval above 1)"
            } else if b.hi < 1.0 {
                "no: sublinear (interval below 1)"
            } else if b.lo.is_nan() {
                "-"
            } else {
                "not resolved"
            }
        });
        let _ = writeln!(
            md,
            "| {} | {} | {} | {} | {} | {} | {superlinear} |",
            s.label,
            s.grid_points,
            cell(&s.line, 5),
            r2(&s.line),
            cell(&s.power, 3),
            r2(&s.power)
        );
    }
}

/// "lambda about buckling": per grid point the lambdas with paired differences and the
/// ends on the punch, then (19) fitted to each lambda.
pub(crate) fn lambda(md: &mut String, d: &CompressionData) {
    section(
        md,
        "### lambda about buckling",
        &format!(
            "lambda = 2 x the turf mean of the per-tube half-wavelength (um). First minimum: the paper's rule, the distance below the punch face of the first (from the top) local minimum of |t_xy| / |t| (the reported lambda). Vertical tangent: the paper's other wording, the first point below the punch with |t_xy| / |t| <= {VERTICAL_TANGENT} (within 5.7 deg of vertical) after the tangent has first tilted past it. Relaxed turf: the same rules before compression, below the punch face at first contact (the strain origin). Before the peak: the last strain snapshot below the first peak. Paired differences are per job (the same turf), then averaged. Ends on the punch: the fraction of the tube ends held or stuck on the punch at the sample nearest the first peak and nearest strain 0.1. Each cell: mean [95 % Student-t interval of the mean] (sd, n realizations)."
        ),
    );
    table_head(
        md,
        "| grid point | lambda relaxed (um) | before the peak (um) | at strain 0.1 (um) | 0.1 - relaxed, paired (um) | vertical tangent relaxed (um) | vertical tangent at 0.1 (um) | its 0.1 - relaxed (um) | ends on the punch at the first peak (1) | at strain 0.1 (1) |",
    );
    for (p, cells) in d.points.iter().zip(&d.buckling.lambdas) {
        let cells: Vec<String> = cells.iter().map(|iv| iv.fmt(3)).collect();
        labelled_row(md, &p.label(&alpha_label), &cells);
    }
    let _ = writeln!(
        md,
        "\n(19) fitted to each lambda, in the dimensionless reading lambda sqrt(l) = a + b gamma / K (gamma, K, l of the relaxed turf, as the paper's Fig. 13). Coefficient [95 % interval: the wider of the stratified bootstrap over realizations and the least-squares interval]; the paper's a = {}, b = {}. \"Paper inside\": whether the paper's coefficient lies in our interval (\"-\" with fewer than three points, which fix the line without an interval).\n",
        PAPER_EQ19.0, PAPER_EQ19.1
    );
    table_head(
        md,
        "| lambda | a | b | R^2 | points | paper a inside | paper b inside |",
    );
    let (mut agree, mut fitted) = (Vec::new(), 0);
    for r in &d.buckling.fits {
        let label = r.label;
        match &r.fit {
            Some(fi) => {
                let ((a, _), (b, _)) = (fi.a_reported(), fi.b_reported());
                let (ia, ib) = r.inside;
                if ia != "-" {
                    fitted += 1;
                }
                if ia == "yes" && ib == "yes" {
                    agree.push(label);
                }
                let _ = writeln!(
                    md,
                    "| {label} | {} | {} | {} | {} | {ia} | {ib} |",
                    a.fmt(3),
                    b.fmt(3),
                    f(fi.fit.r2, 3),
                    fi.fit.n
                );
            }
            None => {
                let _ = writeln!(md, "| {label} | - | - | - | - | - | - |");
            }
        }
    }
    let _ = writeln!(
        md,
        "\nThe paper reads lambda at strain 0.1 against the relaxed turf's gamma / K (Fig. 13). Fits whose intervals hold both of the paper's coefficients: {}.{} Where the relaxed turf's lambda fits (19) as well as lambda at strain 0.1, and the paired difference above is small beside lambda, (19) describes the relaxed turf's tortuosity rather than the buckling wave.",
        if agree.is_empty() {
            "none".to_string()
        } else {
            agree.join("; ")
        },
        if fitted > 1 && agree.len() == fitted {
            " Every fit with an interval holds them: at these intervals the fits do not tell the definitions apart, and the paired differences decide."
        } else {
            ""
        }
    );
}

/// The strain-energy events by strain 0.1, `strain (new bands)`, or "none".
fn events_cell(b: &Buckling) -> String {
    let v: Vec<String> = b
        .energy_events
        .iter()
        .filter(|e| e.strain <= BUCKLED_BY)
        .map(|e| format!("{:.3} ({})", e.strain, e.new_bands))
        .collect();
    if v.is_empty() {
        "none".into()
    } else {
        v.join(", ")
    }
}

/// A relaxed-height band range, `lo-hi` um.
fn band_range(b: &crate::analysis::buckling::BuckledBand) -> String {
    format!("{:.2}-{:.2}", b.range_um.0, b.range_um.1)
}

/// "Where the turf buckles": a row per job with a buckling record, then the grid points'
/// ensembles.
pub(crate) fn buckling(md: &mut String, d: &CompressionData) {
    section(
        md,
        "### Where the turf buckles",
        &format!(
            "The relaxed turf is cut into round(H / {BAND_UM} um) equal bands of relaxed height (H: lowest base to highest tube end). Local compressive strain of a band: 1 - (sum of the current vertical rises of its material) / (sum of its relaxed vertical rises), summed over every tube (each tube sampled at 8 points per element; a segment belongs to the band of its relaxed mid-height). A band is buckled at a snapshot when its local strain is >= max({BUCKLE_MIN_STRAIN}, {BUCKLE_FACTOR} m), m the snapshot's mean local strain (weighted by the bands' relaxed extents: the tubes' mean shortening); it forms at the first snapshot where it is. First buckle: the band that forms first (the most strained of those forming at one snapshot); strain resolution: the snapshot interval. Bands by {BUCKLED_BY}: formed at a snapshot of strain <= {BUCKLED_BY}; adjacent buckled bands are one layer; spacing: the mean distance between consecutive layer centres (relaxed height, um), over lambda (first minimum at strain 0.1). Profiles at every snapshot: `local_strain.csv`; heat maps `fig_local_strain_*.svg`; turfs coloured by local strain at strain 0.1 (first realization of each grid point, one periodic cell; `turfsim scene plot --tile 3` draws 3 x 3) `fig_turf_local_strain_*.svg`. Definitions: docs/compression.md."
        ),
    );
    table_head(
        md,
        "| job | rho_S | alpha | bands (n x um) | first buckle: strain | band (um) | its local strain | bands by 0.1 | layers | layer heights (um) | spacing (um) | spacing / lambda | energy events by 0.1: strain (new bands) |",
    );
    for (j, _, m) in d.points.iter().flat_map(|p| &p.jobs) {
        let Some(b) = &m.buckling else { continue };
        let pr = &j.params;
        let first = b.first;
        let _ = writeln!(
            md,
            "| `{}` | {} | {} | {} x {:.2} | {} | {} | {} | {} | {} | {} | {} | {} | {} |",
            &j.id[..12],
            pr.seed_density_per_um2,
            alpha_label(pr.cone_angle_deg),
            b.bands.n,
            b.bands.height_um,
            first.map_or("-".into(), |f| format!("{:.4}", f.formed_at_strain)),
            first.as_ref().map_or("-".into(), band_range),
            first.map_or("-".into(), |f| format!("{:.3}", f.local_strain)),
            b.bands_by_0_1,
            b.layers_by_0_1,
            b.layer_heights_text(2, ", "),
            f(b.layer_spacing_um, 2),
            f(b.layer_spacing_um / m.wavelength_um, 2),
            events_cell(b)
        );
    }
    let _ = writeln!(
        md,
        "\nPer grid point: mean [95 % Student-t interval of the mean] (sd, n realizations; a job without a buckled band enters the counts as 0 and no strain or height). First buckle height: relaxed mid-height of its band; over H: as a fraction of the relaxed turf height. Strain-energy events (the paper's \"main peaks of strain energy\", Fig. 7-8): from strain 0.005 on, a running maximum of the interval-mean bending energy followed by a fall of {} % of its largest rise since contact up to strain 0.1; an event is followed by a new band when a band forms at the first snapshot at or after it; the last two columns count over all realizations, up to strain 0.1.\n",
        crate::analysis::buckling::ENERGY_DROP * 100.0
    );
    table_head(
        md,
        "| grid point | first buckle strain (1) | first buckle height (um) | its height / H (1) | bands by 0.1 | layers by 0.1 | layer spacing (um) | spacing / lambda (1) | jobs with a buckle | energy events followed by a new band | snapshots with new bands preceded by an event |",
    );
    for (p, q) in d.points.iter().zip(&d.buckling.points) {
        let iv = &q.intervals;
        let (ev, ev_lined, form, form_lined) = q.line_up;
        let _ = writeln!(
            md,
            "| {} | {} | {} | {} | {} | {} | {} | {} | {} of {} | {ev_lined} of {ev} | {form_lined} of {form} |",
            p.label(&alpha_label),
            iv[0].fmt(4),
            iv[1].fmt(2),
            iv[2].fmt(3),
            iv[3].fmt(2),
            iv[4].fmt(2),
            iv[5].fmt(2),
            iv[6].fmt(2),
            q.with_buckle,
            p.jobs.len()
        );
    }
}

/// `median [min, max]` in scientific notation, or "-".
fn spread_cell(s: Option<Spread>) -> String {
    s.map_or("-".to_string(), |s| {
        format!("{:.1e} [{:.1e}, {:.1e}]", s.median, s.min, s.max)
    })
}

/// One equilibrium criterion as a sentence.
fn criterion_sentence(c: &Criterion) -> String {
    format!(
        "potential-energy drift <= {:e} and kinetic energy <= {:e} of the bending energy, between the halves of a {} us window{}",
        c.drift_tol,
        c.kinetic_tol,
        c.window_us,
        if c.until_equilibrium {
            "; the relaxation stops there (until_equilibrium)"
        } else {
            "; the relaxation runs its full time"
        }
    )
}

/// "Relaxation: equilibrium reached?": the criteria, the per-grid-point table and the
/// count of turfs that met the criterion.
pub(crate) fn equilibrium(md: &mut String, d: &EquilibriumData) {
    let mut criteria: Vec<String> = d.criteria.iter().map(criterion_sentence).collect();
    criteria.sort();
    criteria.dedup();
    section(
        md,
        "## Relaxation: equilibrium reached?",
        &format!(
            "The paper relaxes \"until the kinetic and strain energy are constant\". Criterion (docs/model.md, \"When a relaxation is done\"): {}. Per grid point: turfs relaxed, how many met it by the end of their relaxation, the median time they first did, and the criterion's two values at the relaxation's end (median [min, max]). Per job: equilibrium.csv.",
            criteria.join("; or ")
        ),
    );
    table_head(
        md,
        "| alpha (deg) | rho_S (1/um^2) | relaxed | reached | first reached, median (us) | relaxation end, median (us) | drift at the end | kinetic at the end |",
    );
    for p in &d.points {
        let _ = writeln!(
            md,
            "| {} | {} | {} | {} | {} | {} | {} | {} |",
            f(p.alpha_deg, 2),
            p.rho,
            p.relaxed,
            p.reached,
            f(p.reached_median_us, 4),
            f(p.end_median_us, 4),
            spread_cell(p.drift),
            spread_cell(p.kinetic)
        );
    }
    let _ = writeln!(
        md,
        "\n{} of {} relaxed turfs met the criterion by the end of their relaxation{}.",
        d.reached,
        d.total,
        if d.short > 0 {
            format!(
                " ({} relaxed for less than the criterion's window, where it cannot be evaluated)",
                d.short
            )
        } else {
            String::new()
        }
    );
}

/// "Variants: relaxed turfs against the reference": per grid point each variant's
/// statistics and differences, then the fits of eq. (18) per variant.
pub(crate) fn variants(md: &mut String, d: &VariantsData) {
    let reference = d.names.first().map_or("", String::as_str);
    section(
        md,
        &format!("## Variants: relaxed turfs against the reference \"{reference}\""),
        "Mean +- 95 % Student-t half-width over realizations (n per variant in the table). \
         Difference: the mean over realizations r of (variant r - reference r); model-only \
         variants relax the reference's own turfs (paired), turf variants other turfs. A \
         difference whose interval excludes 0 is a measured effect (src/report/variants.rs).",
    );
    for p in &d.points {
        let _ = writeln!(
            md,
            "### rho_S = {} /um^2, alpha = {} deg\n\n| variant | sets | n | {} | K after - reference | ratio - reference |\n|---|---|---|{}---|---|",
            p.rho,
            p.deg,
            QUANTITIES.map(|q| q.1).join(" | "),
            "---|".repeat(QUANTITIES.len())
        );
        for r in &p.rows {
            let (dk, dr) = match &r.diffs {
                Some((dk, dr)) => (t_pm(dk, 3), t_pm(dr, 3)),
                None => ("-".into(), "-".into()),
            };
            let _ = writeln!(
                md,
                "| {} | {} | {} | {} | {dk} | {dr} |",
                r.name,
                sets_cell(&r.sets),
                r.n,
                r.cols
                    .iter()
                    .map(|c| t_pm(c, 3))
                    .collect::<Vec<_>>()
                    .join(" | "),
            );
        }
        md.push('\n');
    }
    variant_fits18(md, d);
}

/// "Fits of eq. (18) per variant".
fn variant_fits18(md: &mut String, d: &VariantsData) {
    let _ = writeln!(
        md,
        "### Fits of eq. (18) per variant\n\nCoefficient [95 % interval: the wider of the stratified bootstrap and the least-squares interval] over the variant's grid points; a relation needs two or more distinct x values (densities for K and gamma, angles for l), '-' otherwise.\n"
    );
    let _ = writeln!(
        md,
        "| variant | K w / alpha = a + b w^2 rho_S: a, b | l / rho_S = a + b alpha: a, b | gamma w = a + b w^2 rho_S: a, b |\n|---|---|---|---|"
    );
    for v in &d.fits {
        let cells: Vec<String> = v
            .fits
            .iter()
            .map(|fit| match fit {
                Some(fi) => {
                    let ((a, _), (b, _)) = (fi.a_reported(), fi.b_reported());
                    format!(
                        "{:.4} [{:.4}, {:.4}], {:.4} [{:.4}, {:.4}]",
                        a.mean, a.lo, a.hi, b.mean, b.lo, b.hi
                    )
                }
                None => "-".into(),
            })
            .collect();
        labelled_row(md, &v.name, &cells);
    }
}

/// "Adaptive series over `key`": where the series stands (`AdaptiveStatus::sentences`, as
/// `campaign status` says it) and its last comparison.
fn adaptive_series(md: &mut String, s: &AdaptiveStatus) {
    let [tolerance, verdict] = s.sentences(true);
    section(
        md,
        &format!("## Adaptive series over `{}`", s.key),
        &format!("{tolerance}\n\n{verdict}"),
    );
    let Some((finer, coarser)) = &s.compared else {
        return;
    };
    let _ = writeln!(
        md,
        "Last comparison (`{finer}` minus `{coarser}`):\n\n| grid point (rho_S alpha) | observable | pairs | mean difference [95 %] | bound | within |\n|---|---|---|---|---|---|",
    );
    for c in &s.checks {
        let _ = writeln!(
            md,
            "| {} | {} | {} | {:.4} [{:.4}, {:.4}] | +-{:.4} | {} |",
            c.point,
            c.observable,
            c.n,
            c.mean,
            c.lo,
            c.hi,
            c.tolerance * c.base_mean.abs(),
            if c.within { "yes" } else { "no" }
        );
    }
}

/// A table of paired differences (`rows`) under `title`.
fn paired_table(md: &mut String, title: &str, head: &str, rows: &[PairedRow]) {
    let _ = writeln!(md, "\n{title}\n");
    let _ = writeln!(md, "| variant | base | pairs | {head} |");
    let _ = writeln!(md, "|---|---|---|{}", "---|".repeat(COLUMNS.len()));
    for r in rows {
        let cells: Vec<String> = r
            .diffs
            .iter()
            .zip(COLUMNS)
            .map(|((i, rel), (_, _, dd))| {
                if i.mean.is_finite() {
                    format!("{} ({:+.1} %)", i.cell(*dd), 100.0 * rel)
                } else {
                    "-".into()
                }
            })
            .collect();
        let _ = writeln!(
            md,
            "| {} | {} | {} | {} |",
            r.name,
            r.base,
            r.pairs,
            cells.join(" | ")
        );
    }
}

/// The adaptive series' status (if any), then "Variants: compressions against the
/// reference": per grid point every variant's means and the paired differences.
pub(crate) fn compression_variants(md: &mut String, d: &CompressionVariants) {
    if let Some(s) = &d.adaptive {
        adaptive_series(md, s);
    }
    let head: Vec<String> = COLUMNS
        .iter()
        .map(|(n, u, _)| format!("{n} ({u})"))
        .collect();
    let head = head.join(" | ");
    section(
        md,
        &format!(
            "## Variants: compressions against the reference \"{}\"",
            d.reference
        ),
        "Each cell: mean [95 % Student-t interval of the mean] over the realizations; failed measurements left out. Differences are paired realization by realization (variant r - reference r; and each variant minus the one before it, for a refined series): mean [95 % Student-t interval of the paired differences], the mean relative to the base's mean in parentheses. An interval that excludes 0 is an effect of the setting resolved by these turfs; variants that differ only in what the compression reads start from the same relaxed turfs (stages shared by content).",
    );
    for p in &d.points {
        let _ = writeln!(md, "### rho_S = {} /um^2, alpha = {} deg\n", p.rho, p.deg);
        let _ = writeln!(md, "| variant | runs | {head} |");
        let _ = writeln!(md, "|---|---|{}", "---|".repeat(COLUMNS.len()));
        for v in &p.means {
            let row: Vec<String> = v
                .means
                .iter()
                .zip(COLUMNS)
                .map(|(i, (_, _, dd))| i.cell(*dd))
                .collect();
            let _ = writeln!(md, "| {} | {} | {} |", v.name, v.n, row.join(" | "));
        }
        paired_table(
            md,
            &format!("Paired differences against \"{}\":", d.reference),
            &head,
            &p.vs_reference,
        );
        if let Some(rows) = &p.vs_previous {
            paired_table(
                md,
                "Paired differences between neighbours (each variant minus the one before it):",
                &head,
                rows,
            );
        }
        let _ = writeln!(md);
    }
}
