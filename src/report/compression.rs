//! The compression part of `campaign report`: per-job measurements with their failures,
//! ensembles per grid point (mean, standard deviation and a 95 % Student-t interval of the
//! mean of every quantity), the comparison with the paper (Table 2, sigma_b / E, eq. (19), the
//! Fig. 10 ordering, Fig. 14 alignment), fits with intervals (the wider of bootstrap and
//! least squares), and the figures
//! (ensemble stress-strain bands, also normalised by l as in Fig. 10; sigma_b against l
//! with error bars as in Fig. 9a).
//!
//! Determinism: the intervals of means are closed forms (Student-t, Welch), and every
//! bootstrap seed of a fit is [`seed_for`] of the campaign hash and a label naming the
//! quantity, so the report is byte-identical from run to run.
//! A measurement that failed (flagged in `analysis::measure`) enters no mean, interval or
//! fit: tables count it under "failed" and list its cause.

use std::collections::BTreeMap;
use std::fmt::Write as _;

use super::JobResult;
use super::common::{PAPER_EQ19, table_head};
use super::csv::fit_row as fit_csv_row;
use crate::analysis::ensemble::{
    Interval, fit_interval, mean_curve_interval, seed_for, t_interval, welch_interval,
};
use crate::analysis::measure::{
    E_SPANS, Measurements, SIGMA_B_STRAIN, StrainWindow, grid_slope, resample, stress_curve,
};
use crate::io::svg::{Plot, Series, Style};
use crate::model::units::density_to_g_per_cm3;
use crate::sim::StageState;

/// The paper's initial modulus at Table 2's density (rho_S = 100 /um^2): 20-65 MPa.
const PAPER_E_MPA: (f64, f64) = (20.0, 65.0);

/// The seed density of the paper's Table 2, 1/um^2: its E and mass density are of it.
const PAPER_TABLE2_RHO: f64 = 100.0;

/// The paper's sigma / E = 0.04-0.07 (end of its Section 4.2.1; Zbib et al.'s estimate for
/// the buckling stress, read as sigma_b / E by SPEC 8).
const PAPER_SIGMA_OVER_E: (f64, f64) = (0.04, 0.07);

/// Strain step of the common grid the ensemble curves are interpolated on.
const CURVE_STEP: f64 = 0.001;

/// A job compressed after a relaxation: its results, its compression's final state and its
/// measurements.
pub(super) type Compressed<'a> = (&'a JobResult, &'a StageState, &'a Measurements);

/// One grid point: (rho_S, alpha in degrees) and its jobs with compression results.
pub(super) struct Point<'a> {
    pub(super) rho: f64,
    pub(super) alpha_deg: f64,
    pub(super) jobs: Vec<Compressed<'a>>,
}

impl Point<'_> {
    pub(super) fn label(&self, alpha: &dyn Fn(f64) -> String) -> String {
        format!("rho_S = {}, alpha = {}", self.rho, alpha(self.alpha_deg))
    }

    pub(super) fn values(&self, f: &dyn Fn(&JobResult, &Measurements) -> f64) -> Vec<f64> {
        self.jobs.iter().map(|(j, _, m)| f(j, m)).collect()
    }
}

/// A quantity reported per grid point.
struct Quantity {
    name: &'static str,
    unit: &'static str,
    decimals: usize,
    get: fn(&JobResult, &Measurements) -> f64,
}

pub(super) fn l_of(j: &JobResult) -> f64 {
    j.after
        .as_ref()
        .map_or(f64::NAN, |s| s.line_density_per_um2)
}

pub(super) fn k_of(j: &JobResult) -> f64 {
    j.after.as_ref().map_or(f64::NAN, |s| s.tortuosity_per_um)
}

fn alignment_at(m: &Measurements, instant: &str) -> f64 {
    m.alignment
        .iter()
        .find(|o| o.instant == instant)
        .map_or(f64::NAN, |o| o.alignment)
}

/// A [`Quantity`]: name, unit, decimals, how to get it.
const fn q(
    name: &'static str,
    unit: &'static str,
    decimals: usize,
    get: fn(&JobResult, &Measurements) -> f64,
) -> Quantity {
    Quantity {
        name,
        unit,
        decimals,
        get,
    }
}

const QUANTITIES: [Quantity; 14] = [
    q("E", "MPa", 2, |_, m| m.response.modulus_mpa),
    q("first peak", "MPa", 3, |_, m| m.response.peak_stress_mpa),
    q("peak strain", "1", 4, |_, m| m.response.peak_strain),
    q("load drop after the peak", "1", 3, |_, m| {
        m.response.load_drop
    }),
    q("sigma_b", "MPa", 4, |_, m| m.response.sigma_b_mpa),
    q("sigma_b / E", "1", 4, |_, m| {
        m.response.sigma_b_mpa / m.response.modulus_mpa
    }),
    q("first peak / E", "1", 4, |_, m| {
        m.response.peak_stress_mpa / m.response.modulus_mpa
    }),
    q("lambda (turf mean)", "um", 3, |_, m| m.wavelength_um),
    q("lambda (turf median)", "um", 3, |_, m| {
        m.wavelength_quartiles_um[1]
    }),
    q("mass density", "g/cm^3", 5, |j, _| {
        j.after.as_ref().map_or(f64::NAN, |s| {
            density_to_g_per_cm3(s.mass_density_fg_per_um3)
        })
    }),
    q("K after relaxation", "1/um", 4, |j, _| k_of(j)),
    q("l", "1/um^2", 2, |j, _| l_of(j)),
    q("gamma", "1/um", 4, |j, _| j.gamma.unwrap_or(f64::NAN)),
    q("quasi-static balance", "1", 4, |_, m| m.response.balance),
];

/// Instants of Fig. 14, in order.
const INSTANTS: [&str; 4] = ["generated", "relaxed", "before_peak", "strain_0.1"];

/// A value or "-".
pub(super) fn num(v: f64, d: usize) -> String {
    if v.is_finite() {
        format!("{v:.d$}")
    } else {
        "-".to_string()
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

/// Mean and interval of the values on a common strain grid, where every curve (at most
/// `need`) reaches the strain: a mean over a changing set of realizations would jump
/// where one ends.
fn ensemble_curve(curves: &[Vec<(f64, f64)>]) -> Vec<(f64, Interval)> {
    let need = curves.len();
    let max = curves
        .iter()
        .filter_map(|c| c.last().map(|p| p.0))
        .fold(0.0f64, f64::max);
    let steps = (max / CURVE_STEP).floor() as usize;
    let mut out = Vec::new();
    for k in 1..=steps {
        let e = k as f64 * CURVE_STEP;
        let vals: Vec<f64> = curves.iter().map(|c| interpolate(c, e)).collect();
        let iv = t_interval(&vals);
        if iv.n >= need && iv.n >= 1 {
            out.push((e, iv));
        }
    }
    out
}

/// Linear interpolation of a curve sorted by x at x = e (NaN outside it).
fn interpolate(c: &[(f64, f64)], e: f64) -> f64 {
    let i = c.partition_point(|p| p.0 < e);
    if i >= c.len() {
        return f64::NAN;
    }
    if i == 0 {
        return if c[0].0 == e { c[0].1 } else { f64::NAN };
    }
    let (a, b) = (c[i - 1], c[i]);
    let t = (e - a.0) / (b.0 - a.0).max(1e-300);
    a.1 + t * (b.1 - a.1)
}

/// Write the compression section into `md` and its files into `files`; fits go into the
/// fits CSV `fcsv`. `comp` are the jobs with a compression and a relaxed state, in
/// planning order. `alpha` prints an angle.
pub(super) fn write_compression(
    md: &mut String,
    files: &mut BTreeMap<String, String>,
    fcsv: &mut String,
    comp: &[Compressed],
    campaign_hash: &str,
    alpha: &dyn Fn(f64) -> String,
) {
    // Grid points in planning order.
    let mut points: Vec<Point> = Vec::new();
    for &(j, st, m) in comp {
        let (rho, al) = (j.params.seed_density_per_um2, j.params.cone_angle_deg);
        match points
            .iter_mut()
            .find(|p| p.rho == rho && p.alpha_deg == al)
        {
            Some(p) => p.jobs.push((j, st, m)),
            None => points.push(Point {
                rho,
                alpha_deg: al,
                jobs: vec![(j, st, m)],
            }),
        }
    }

    per_job_table(md, files, comp, alpha);

    // ---- Ensembles per grid point.
    let _ = writeln!(md, "\n### Ensembles per grid point\n");
    let _ = writeln!(
        md,
        "Each cell: mean [95 % Student-t interval of the mean, mean +- t(0.975, n-1) sd / sqrt(n)] (sd: standard deviation over realizations, n: realizations whose measurement succeeded). Failed measurements (previous table) are left out.\n"
    );
    let mut ecsv = String::from("rho_s_per_um2,alpha_deg,quantity,unit,n,mean,std,lo95,hi95\n");
    let header: Vec<String> = points.iter().map(|p| p.label(alpha)).collect();
    let _ = writeln!(md, "| quantity | {} |", header.join(" | "));
    let _ = writeln!(md, "|---|{}", "---|".repeat(points.len()));
    let mut rows: Vec<EnsembleRow> = QUANTITIES
        .iter()
        .map(|q| {
            let ivs = points
                .iter()
                .map(|p| t_interval(&p.values(&q.get)))
                .collect();
            (q.name.to_string(), q.unit, q.decimals, ivs)
        })
        .collect();
    for inst in INSTANTS {
        let ivs = points
            .iter()
            .map(|p| t_interval(&p.values(&|_, m| alignment_at(m, inst))))
            .collect();
        rows.push((format!("binormal alignment, {inst}"), "1", 3, ivs));
    }
    for (name, unit, d, ivs) in &rows {
        let cells: Vec<String> = ivs.iter().map(|iv| iv.fmt(*d)).collect();
        let _ = writeln!(md, "| {name} ({unit}) | {} |", cells.join(" | "));
        for (p, iv) in points.iter().zip(ivs) {
            let _ = writeln!(
                ecsv,
                "{},{},\"{}\",{},{},{:.6e},{:.6e},{:.6e},{:.6e}",
                p.rho, p.alpha_deg, name, unit, iv.n, iv.mean, iv.std, iv.lo, iv.hi
            );
        }
    }
    files.insert("ensembles.csv".into(), ecsv);

    modulus_definitions(md, &points, alpha);
    ensemble_curves(md, files, &points, campaign_hash, alpha);
    paper_comparison(md, &points, &rows, alpha);
    fits(md, fcsv, &points, campaign_hash);
    super::buckling::write_lambda(md, files, fcsv, &points, campaign_hash, alpha);
    fig9a(md, fcsv, &points, campaign_hash, alpha);
    super::buckling::write_buckling(md, files, &points, alpha);
    figures(files, &points, alpha);
    paper_range_figures(files, &points, &rows);
}

/// Per-job table: every measurement, failures named, with the balance and stick counts.
fn per_job_table(
    md: &mut String,
    files: &mut BTreeMap<String, String>,
    comp: &[Compressed],
    alpha: &dyn Fn(f64) -> String,
) {
    let _ = writeln!(md, "\n### Measurements per job\n");
    let _ = writeln!(
        md,
        "All on the interval-mean stress (the punch force averaged over every step of a sample interval). E: initial modulus, the least-squares slope of the stress over nominal strain 0.0025..0.0125 from the first stick of a tube end (MPa; linear in the curve, so the mean of per-job E is the E of the ensemble-mean curve); peak: first stress maximum followed by a 10 % drop (MPa, strain); drop: relative load drop after it up to strain 0.1; sigma_b: mean stress over strain 0.095..0.105 (MPa); lambda: turf mean and median of the per-tube buckling wavelength (um); balance: |mean punch force - mean support force| / mean punch force past strain 0.01; stuck/detached: attachments of tube ends to the punch and detachments during the compression. \"failed\": the measurement failed, its cause is listed below the table.\n"
    );
    table_head(
        md,
        "| job | rho_S | alpha | E | peak | peak strain | drop | sigma_b | sigma_b/E | lambda mean / median | balance | stuck / detached |",
    );
    let mut csv = format!(
        "job,rho_s_per_um2,alpha_deg,realization,E_MPa,{},E_steepest_window_MPa,E_fraction_MPa,E_fixed_window_MPa,E_secant_MPa,E_threshold_MPa,peak_stress_MPa,peak_strain,load_drop,sigma_b_MPa,sigma_b_over_E,lambda_mean_um,lambda_q25_um,lambda_median_um,lambda_q75_um,balance,attachments,detachments,flags\n",
        E_SPANS
            .iter()
            .map(|w| format!("E_span_{w}_MPa"))
            .collect::<Vec<_>>()
            .join(",")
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
            alpha(j.params.cone_angle_deg),
            num_or_failed(r.modulus_mpa, 2),
            num_or_failed(r.peak_stress_mpa, 3),
            num(r.peak_strain, 4),
            num(r.load_drop, 3),
            num_or_failed(r.sigma_b_mpa, 4),
            num_or_failed(r.sigma_b_mpa / r.modulus_mpa, 4),
            num(m.wavelength_um, 3),
            num(m.wavelength_quartiles_um[1], 3),
            num(r.balance, 4),
            d.punch_attachments,
            d.punch_detachments
        );
        for f in &r.flags {
            causes.push(format!("- `{}`: {f}", &j.id[..12]));
        }
        let q = m.wavelength_quartiles_um;
        let _ = writeln!(
            csv,
            "{},{},{},{},{:.6e},{},{:.6e},{:.6e},{:.6e},{:.6e},{:.6e},{:.6e},{:.6e},{:.6e},{:.6e},{:.6e},{:.6e},{:.6e},{:.6e},{:.6e},{:.6e},{},{},\"{}\"",
            j.id,
            j.params.seed_density_per_um2,
            j.params.cone_angle_deg,
            j.params.realization,
            r.modulus_mpa,
            r.modulus_windows
                .iter()
                .map(|w| format!("{:.6e}", w.modulus_mpa))
                .collect::<Vec<_>>()
                .join(","),
            r.modulus_steepest_window_mpa,
            r.modulus_fraction_mpa,
            r.modulus_fixed_window_mpa,
            r.modulus_secant_mpa,
            r.modulus_threshold_mpa,
            r.peak_stress_mpa,
            r.peak_strain,
            r.load_drop,
            r.sigma_b_mpa,
            r.sigma_b_mpa / r.modulus_mpa,
            m.wavelength_um,
            q[0],
            q[1],
            q[2],
            r.balance,
            d.punch_attachments,
            d.punch_detachments,
            r.flags.join("; ").replace('"', "'")
        );
    }
    if causes.is_empty() {
        let _ = writeln!(md, "\nNo measurement failed.");
    } else {
        let _ = writeln!(md, "\nFailed measurements and their causes:\n");
        for c in causes {
            let _ = writeln!(md, "{c}");
        }
    }
    files.insert("compression_jobs.csv".into(), csv);
}

/// The definitions of E side by side: the reported window, its sensitivity to the span,
/// the steepest window and the other alternatives, per grid point as mean [95 % Student-t
/// interval] with the coefficient of variation (sd / mean) over realizations.
fn modulus_definitions(md: &mut String, points: &[Point], alpha: &dyn Fn(f64) -> String) {
    let _ = writeln!(md, "\n### Definitions of E and their sensitivity\n");
    let _ = writeln!(
        md,
        "Each cell: mean [95 % Student-t interval of the mean] in MPa, then the coefficient of variation (sd / mean) over realizations, on the same curves. The reported E is the first row: the least-squares slope over nominal strain 0.0025..0.0125 from the first stick (linear in the curve). The span rows are that slope over other spans from the same start (no peak or impact test: a span that reaches the first peak measures its rounding). The steepest 0.005 window, the headline E until 2026-12-22, is a maximum over windows and biased upward (docs/compression.md). A value <= 0 counts as failed here too.\n"
    );
    let header: Vec<String> = points.iter().map(|p| p.label(alpha)).collect();
    let _ = writeln!(md, "| definition | {} |", header.join(" | "));
    let _ = writeln!(md, "|---|{}", "---|".repeat(points.len()));
    type Get = Box<dyn Fn(&Measurements) -> f64>;
    let mut defs: Vec<(String, Get)> = vec![(
        "slope over 0.0025..0.0125 (reported E)".into(),
        Box::new(|m: &Measurements| m.response.modulus_mpa),
    )];
    for (i, w) in E_SPANS.iter().enumerate() {
        defs.push((
            format!("slope over span {w} from 0.0025"),
            Box::new(move |m: &Measurements| {
                m.response
                    .modulus_windows
                    .get(i)
                    .map_or(f64::NAN, |w| w.modulus_mpa)
            }),
        ));
    }
    defs.push((
        "steepest 0.005 of strain before the peak".into(),
        Box::new(|m: &Measurements| m.response.modulus_steepest_window_mpa),
    ));
    defs.push((
        "fit between 20 and 60 % of the peak".into(),
        Box::new(|m: &Measurements| m.response.modulus_fraction_mpa),
    ));
    defs.push((
        "fixed window 0.0025..0.02 (samples)".into(),
        Box::new(|m: &Measurements| m.response.modulus_fixed_window_mpa),
    ));
    defs.push((
        "secant origin to peak".into(),
        Box::new(|m: &Measurements| m.response.modulus_secant_mpa),
    ));
    defs.push((
        "0.01 of strain from 10 % of the peak".into(),
        Box::new(|m: &Measurements| m.response.modulus_threshold_mpa),
    ));
    for (name, get) in defs {
        let cells: Vec<String> = points
            .iter()
            .map(|p| {
                let v: Vec<f64> = p
                    .jobs
                    .iter()
                    .map(|(_, _, m)| get(m))
                    .filter(|x| x.is_finite() && *x > 0.0)
                    .collect();
                let iv = t_interval(&v);
                let failed = p.jobs.len() - v.len();
                format!(
                    "{} [{}, {}], CV {}{}",
                    num(iv.mean, 1),
                    num(iv.lo, 1),
                    num(iv.hi, 1),
                    num(iv.std / iv.mean, 2),
                    if failed > 0 {
                        format!(", {failed} failed")
                    } else {
                        String::new()
                    }
                )
            })
            .collect();
        let _ = writeln!(md, "| {name} | {} |", cells.join(" | "));
    }
}

/// The ensemble-level curves: per grid point the mean interval-mean stress on a common
/// strain grid with its 95 % Student-t band, also of the stress over each job's line
/// density (`ensemble_curves.csv`), and E of the ensemble-mean curve with its bootstrap
/// interval over realizations beside the mean of per-job E.
fn ensemble_curves(
    md: &mut String,
    files: &mut BTreeMap<String, String>,
    points: &[Point],
    campaign_hash: &str,
    alpha: &dyn Fn(f64) -> String,
) {
    let mut csv = String::from(
        "rho_s_per_um2,alpha_deg,strain,stress_mean_MPa,stress_lo95_MPa,stress_hi95_MPa,n,stress_per_l_mean_MPa_um2,stress_per_l_lo95_MPa_um2,stress_per_l_hi95_MPa_um2\n",
    );
    let _ = writeln!(md, "\n### E of the ensemble-mean curve\n");
    let _ = writeln!(
        md,
        "The interval-mean stress of the realizations whose E is defined, interpolated on E's grid (strain 0.0025..0.0125, step 5e-5) and averaged; E of that mean curve is its least-squares slope, with the 95 % percentile bootstrap interval over realizations (2000 resamples of the realizations, the mean curve and its slope recomputed). E is linear in the curve, so E of the mean curve equals the mean of per-job E (beside it with its 95 % Student-t interval, the report's interval for means); the bootstrap interval is the narrower of the two at small n. The mean curves with their 95 % Student-t bands, on a 0.001 strain grid where every realization of the point reaches, are in `ensemble_curves.csv` (stress in MPa, and divided by each job's line density l as in Fig. 10, MPa um^2).\n"
    );
    table_head(
        md,
        "| grid point | E of the mean curve (MPa) [bootstrap] | mean of per-job E (MPa) [Student-t] | realizations |",
    );
    let window = StrainWindow::E;
    let grid = window.grid();
    for p in points {
        // The curves (strain, interval-mean stress in MPa) and each job's l.
        let curves: Vec<(Vec<f64>, Vec<f64>, f64)> = p
            .jobs
            .iter()
            .map(|(j, st, _)| {
                let (strain, raw, _) = stress_curve(&st.series);
                (strain, raw.iter().map(|s| s * 1e-6).collect(), l_of(j))
            })
            .collect();
        let plain: Vec<Vec<(f64, f64)>> = curves
            .iter()
            .map(|(e, s, _)| e.iter().copied().zip(s.iter().copied()).collect())
            .collect();
        let per_l: Vec<Vec<(f64, f64)>> = curves
            .iter()
            .map(|(e, s, l)| e.iter().copied().zip(s.iter().map(|v| v / l)).collect())
            .collect();
        let (mean, mean_l) = (ensemble_curve(&plain), ensemble_curve(&per_l));
        for ((e, iv), (_, ivl)) in mean.iter().zip(&mean_l) {
            let _ = writeln!(
                csv,
                "{},{},{:.4},{:.6e},{:.6e},{:.6e},{},{:.6e},{:.6e},{:.6e}",
                p.rho, p.alpha_deg, e, iv.mean, iv.lo, iv.hi, iv.n, ivl.mean, ivl.lo, ivl.hi
            );
        }
        // E of the mean curve over the realizations whose E is defined.
        let on_grid: Vec<Vec<f64>> = curves
            .iter()
            .zip(&p.jobs)
            .filter(|(_, (_, _, m))| m.response.modulus_mpa.is_finite())
            .filter_map(|((e, s, _), _)| resample(e, s, &grid))
            .collect();
        let of_mean = mean_curve_interval(
            &on_grid,
            |v| grid_slope(&grid, v).0,
            seed_for(
                campaign_hash,
                &format!("E of the mean curve {}", p.label(alpha)),
            ),
        );
        let per_job = t_interval(&p.values(&|_, m| m.response.modulus_mpa));
        let _ = writeln!(
            md,
            "| {} | {} | {} | {} of {} |",
            p.label(alpha),
            of_mean.fmt(2),
            per_job.fmt(2),
            on_grid.len(),
            p.jobs.len()
        );
    }
    files.insert("ensemble_curves.csv".into(), csv);
}

/// A row of the ensemble table: quantity, unit, decimals, the interval of each grid point.
type EnsembleRow<'u> = (String, &'u str, usize, Vec<Interval>);

/// The names of [`QUANTITIES`] that the paper's comparison and its figures read by name.
const READ_BY_NAME: [&str; 5] = [
    "E",
    "mass density",
    "sigma_b / E",
    "first peak / E",
    "lambda (turf mean)",
];

/// The row of the ensemble table named `name`, one of [`READ_BY_NAME`] (every row of
/// [`QUANTITIES`] is in the table, and a test checks that those names are among them).
fn quantity_row<'r, 'u>(rows: &'r [EnsembleRow<'u>], name: &str) -> &'r EnsembleRow<'u> {
    debug_assert!(
        READ_BY_NAME.contains(&name),
        "{name} is not in READ_BY_NAME"
    );
    rows.iter()
        .find(|r| r.0 == name)
        .expect("the ensemble table has a row for every name of QUANTITIES")
}

/// Ours against the paper: Table 2's E and density, sigma_b / E, (19), Fig. 10 and 14.
fn paper_comparison(
    md: &mut String,
    points: &[Point],
    rows: &[EnsembleRow],
    alpha: &dyn Fn(f64) -> String,
) {
    let row = |name: &str| {
        let r = quantity_row(rows, name);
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
    for (i, p) in points.iter().enumerate() {
        // Eq. (19), dimensionless reading (SPEC 8): lambda sqrt(l) = 2.22 + 1.29 gamma / K.
        let (a19, b19) = PAPER_EQ19;
        let pred: Vec<f64> = p.values(&|j, _| {
            let (g, k, l) = (j.gamma.unwrap_or(f64::NAN), k_of(j), l_of(j));
            (a19 + b19 * g / k) / l.sqrt()
        });
        let pred = t_interval(&pred);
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
            p.label(alpha),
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
    fig10_ordering(md, points, alpha);
}

/// Fig. 10's ordering: at each density, the E difference (MPa, 95 % Welch interval) of
/// every pair of angles, and whether the more tortuous turf has the lower modulus.
fn fig10_ordering(md: &mut String, points: &[Point], alpha: &dyn Fn(f64) -> String) {
    // Fig. 10 ordering: at each density, the more tortuous turf (larger alpha, larger K)
    // should have the lower initial modulus.
    let _ = writeln!(
        md,
        "\nFig. 10 ordering (the more tortuous turf has the lower initial modulus), decided on per-job E (the slope over strain 0.0025..0.0125): at each density, for every pair of angles whose E is defined in two or more realizations, the difference of the ensemble means E(larger alpha) - E(smaller alpha) with its 95 % Welch interval (two independent ensembles, Welch-Satterthwaite degrees of freedom rounded down).\n"
    );
    table_head(
        md,
        "| rho_S | alphas | K (1/um), more / less tortuous | E difference (MPa) | paper's ordering holds |",
    );
    let mut rhos: Vec<f64> = points.iter().map(|p| p.rho).collect();
    rhos.sort_by(f64::total_cmp);
    rhos.dedup();
    let get_e = |_: &JobResult, m: &Measurements| m.response.modulus_mpa;
    let mean_k = |p: &Point| {
        let v = p.values(&|j, _| k_of(j));
        v.iter().sum::<f64>() / v.len() as f64
    };
    for rho in rhos {
        let mut at: Vec<&Point> = points.iter().filter(|p| p.rho == rho).collect();
        if at.len() < 2 {
            continue;
        }
        at.sort_by(|a, b| b.alpha_deg.total_cmp(&a.alpha_deg));
        // The points whose E is defined in two or more realizations (at pi/8 it can be
        // undefined in all: docs/compression.md); the extremes of all points when fewer
        // than two qualify, so the row says there are too few.
        let defined: Vec<&Point> = at
            .iter()
            .copied()
            .filter(|p| p.values(&get_e).iter().filter(|e| e.is_finite()).count() >= 2)
            .collect();
        let pairs: Vec<(&Point, &Point)> = if defined.len() >= 2 {
            let mut v = Vec::new();
            for i in 0..defined.len() {
                for k in i + 1..defined.len() {
                    v.push((defined[i], defined[k]));
                }
            }
            v
        } else {
            vec![(at[0], at[at.len() - 1])]
        };
        for (hi, lo) in pairs {
            let d = welch_interval(&hi.values(&get_e), &lo.values(&get_e));
            let verdict = if d.hi < 0.0 {
                "yes (interval below 0)"
            } else if d.lo > 0.0 {
                "no: reversed (interval above 0)"
            } else if d.lo.is_nan() {
                "too few realizations"
            } else {
                "not resolved (interval contains 0)"
            };
            let _ = writeln!(
                md,
                "| {rho} | {} vs {} | {} / {} | {} | {verdict} |",
                alpha(hi.alpha_deg),
                alpha(lo.alpha_deg),
                num(mean_k(hi), 3),
                num(mean_k(lo), 3),
                d.fmt(2)
            );
        }
    }
}

/// Fits over the ensembles: (19) and sigma_b against l, each coefficient with the wider of
/// its stratified bootstrap and least-squares intervals.
fn fits(md: &mut String, fcsv: &mut String, points: &[Point], campaign_hash: &str) {
    let _ = writeln!(
        md,
        "\n### Fits with intervals\n\nEq. (19) as printed, lambda / sqrt(l), is not dimensionless; we fit the dimensionless reading lambda sqrt(l) = a + b gamma / K (SPEC 8). sigma_b in MPa against l in 1/um^2 (Fig. 9a). Coefficient [95 % interval]: the wider of the stratified bootstrap (2000 resamples of the realizations within each grid point, the grid kept) and the least-squares interval (coefficient +- t(0.975, n - 2) se, which counts the law's misfit between grid points as scatter); which one in the last column. `fits.csv` has both.\n"
    );
    table_head(
        md,
        "| relation | a | b | R^2 | points | paper a | paper b | interval (a, b) |",
    );
    type XY = fn(&JobResult, &Measurements) -> (f64, f64);
    let rels: [(&str, XY, (f64, f64)); 2] = [
        (
            "lambda sqrt(l) = a + b gamma / K",
            |j, m| {
                (
                    j.gamma.unwrap_or(f64::NAN) / k_of(j),
                    m.wavelength_um * l_of(j).sqrt(),
                )
            },
            PAPER_EQ19,
        ),
        (
            "sigma_b (MPa) = a + b l",
            |j, m| (l_of(j), m.response.sigma_b_mpa),
            (f64::NAN, f64::NAN),
        ),
    ];
    for (name, xy, paper) in rels {
        let groups: Vec<Vec<(f64, f64)>> = points
            .iter()
            .map(|p| p.jobs.iter().map(|(j, _, m)| xy(j, m)).collect())
            .collect();
        match fit_interval(&groups, seed_for(campaign_hash, name)) {
            Some(fi) => {
                let ((a, ka), (b, kb)) = (fi.a_reported(), fi.b_reported());
                let _ = writeln!(
                    md,
                    "| {name} | {} | {} | {} | {} | {} | {} | {}, {} |",
                    a.fmt(4),
                    b.fmt(5),
                    num(fi.fit.r2, 3),
                    fi.fit.n,
                    num(paper.0, 2),
                    num(paper.1, 2),
                    ka.name(),
                    kb.name()
                );
                fit_csv_row(fcsv, name, [paper.0.to_string(), paper.1.to_string()], &fi);
            }
            None => {
                let _ = writeln!(
                    md,
                    "| {name} | - | - | - | - | {} | {} | - |",
                    num(paper.0, 2),
                    num(paper.1, 2)
                );
            }
        }
    }
}

/// No paper value for a fit's a and b.
fn nan_pair() -> [String; 2] {
    ["NaN".to_string(), "NaN".to_string()]
}

/// Fig. 9a tested: sigma_b against l per cone angle (and over all angles), the paper's
/// straight line and a power law sigma_b = c l^p (fitted as a line in log-log), each
/// coefficient with the wider of its bootstrap and least-squares intervals.
fn fig9a(
    md: &mut String,
    fcsv: &mut String,
    points: &[Point],
    campaign_hash: &str,
    alpha: &dyn Fn(f64) -> String,
) {
    let _ = writeln!(
        md,
        "\n### Fig. 9a tested: sigma_b against l per cone angle\n\nsigma_b (MPa) = a + b l (l in 1/um^2) and sigma_b = c l^p (fitted as ln sigma_b = ln c + p ln l), per cone angle over its grid points (densities) and over all of them. Coefficient [95 % interval: the wider of the stratified bootstrap over realizations and the least-squares interval]. The paper reads the dependence of sigma_b on l as \"practically the same as dependence on seed density\": if sigma_b were a function of l alone, the angles' lines would coincide, so the exponents and slopes of different angles agree within their intervals and the all-angle fit is as good as each angle's (compare the R^2). p above 1 is superlinear.\n"
    );
    table_head(
        md,
        "| cone angle | grid points | b (MPa um^2) | R^2 (line) | p | R^2 (log-log) | p > 1 |",
    );
    let mut alphas: Vec<f64> = Vec::new();
    for p in points {
        if !alphas.contains(&p.alpha_deg) {
            alphas.push(p.alpha_deg);
        }
    }
    let mut sets: Vec<(String, Vec<&Point>)> = alphas
        .iter()
        .map(|a| {
            (
                alpha(*a),
                points.iter().filter(|p| p.alpha_deg == *a).collect(),
            )
        })
        .collect();
    if alphas.len() > 1 {
        sets.push(("all".into(), points.iter().collect()));
    }
    for (label, pts) in sets {
        let groups: Vec<Vec<(f64, f64)>> = pts
            .iter()
            .map(|p| {
                p.jobs
                    .iter()
                    .map(|(j, _, m)| (l_of(j), m.response.sigma_b_mpa))
                    .collect()
            })
            .collect();
        let seed = |what: &str| seed_for(campaign_hash, &format!("fig9a {what} {label}"));
        let line = fit_interval(&groups, seed("line"));
        let power = fit_interval(&crate::analysis::fit::log_log(&groups), seed("power"));
        let cell = |f: &Option<crate::analysis::ensemble::FitInterval>, d: usize| {
            f.as_ref()
                .map_or("-".to_string(), |fi| fi.b_reported().0.fmt(d))
        };
        let r2 = |f: &Option<crate::analysis::ensemble::FitInterval>| {
            f.as_ref().map_or("-".to_string(), |fi| num(fi.fit.r2, 3))
        };
        let superlinear = power.as_ref().map_or("-", |fi| {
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
            "| {label} | {} | {} | {} | {} | {} | {superlinear} |",
            pts.len(),
            cell(&line, 5),
            r2(&line),
            cell(&power, 3),
            r2(&power)
        );
        if let Some(fi) = &line {
            fit_csv_row(
                fcsv,
                &format!("\"sigma_b (MPa) = a + b l, alpha = {label}\""),
                nan_pair(),
                fi,
            );
        }
        if let Some(fi) = &power {
            fit_csv_row(
                fcsv,
                &format!("\"ln sigma_b (MPa) = ln c + p ln l, alpha = {label}\""),
                nan_pair(),
                fi,
            );
        }
    }
}

/// Ensemble figures: stress-strain mean and band per grid point (also divided by l), and
/// sigma_b against l with error bars.
fn figures(files: &mut BTreeMap<String, String>, points: &[Point], alpha: &dyn Fn(f64) -> String) {
    let mut bands = Vec::new();
    let mut bands_l = Vec::new();
    for p in points {
        let curves: Vec<Vec<(f64, f64)>> = p
            .jobs
            .iter()
            .map(|(_, st, _)| {
                let (strain, _, smooth) = stress_curve(&st.series);
                strain
                    .into_iter()
                    .zip(smooth)
                    .map(|(e, s)| (e, s * 1e-6))
                    .collect()
            })
            .collect();
        let curve = ensemble_curve(&curves);
        let l = {
            let v = p.values(&|j, _| l_of(j));
            v.iter().sum::<f64>() / v.len() as f64
        };
        let mk = |scale: f64| Series {
            label: format!("{} (n = {})", p.label(alpha), p.jobs.len()),
            points: curve.iter().map(|(e, iv)| (*e, iv.mean / scale)).collect(),
            bounds: curve
                .iter()
                .map(|(_, iv)| (iv.lo / scale, iv.hi / scale))
                .collect(),
            style: Style::Band,
            quoted: false,
        };
        bands.push(mk(1.0));
        bands_l.push(mk(l));
    }
    files.insert(
        "fig_stress_strain_ensemble.svg".into(),
        Plot {
            title: "ensemble mean of the smoothed interval-mean stress, 95 % Student-t band of the mean (Fig. 7, 10)"
                .into(),
            xlabel: "nominal strain (1)".into(),
            ylabel: "nominal stress (MPa)".into(),
            series: bands,
            ..Default::default()
        }
        .render(),
    );
    files.insert(
        "fig_stress_strain_per_l.svg".into(),
        Plot {
            title: "stress divided by the line density l, ensemble mean and 95 % Student-t band (Fig. 10)"
                .into(),
            xlabel: "nominal strain (1)".into(),
            ylabel: "stress / l (MPa um^2)".into(),
            series: bands_l,
            ..Default::default()
        }
        .render(),
    );
    // sigma_b against l: one point per grid point, error bars = 95 % interval of sigma_b.
    let pts: Vec<(f64, Interval)> = points
        .iter()
        .map(|p| {
            let l = p.values(&|j, _| l_of(j));
            let lm = l.iter().sum::<f64>() / l.len() as f64;
            (lm, t_interval(&p.values(&|_, m| m.response.sigma_b_mpa)))
        })
        .collect();
    files.insert(
        "fig_sigma_b_vs_l_ensemble.svg".into(),
        Plot {
            title: format!(
                "post-buckling stress at strain {SIGMA_B_STRAIN} against line density, 95 % Student-t intervals of the mean (Fig. 9a)"
            ),
            xlabel: "line density l (1/um^2)".into(),
            ylabel: "sigma_b (MPa)".into(),
            series: vec![Series {
                label: "grid points".into(),
                points: pts.iter().map(|(l, iv)| (*l, iv.mean)).collect(),
                bounds: pts.iter().map(|(_, iv)| (iv.lo, iv.hi)).collect(),
                style: Style::ErrorBars,
                quoted: false,
            }],
            ..Default::default()
        }
        .render(),
    );
}

/// E, and sigma_b / E and first peak / E, per grid point (95 % intervals, those of the
/// ensemble table) against l, beside the paper's ranges: E = 20-65 MPa at Table 2's
/// density (over the l of our points at that density), sigma / E = 0.04-0.07.
fn paper_range_figures(
    files: &mut BTreeMap<String, String>,
    points: &[Point],
    rows: &[EnsembleRow],
) {
    let l: Vec<f64> = points
        .iter()
        .map(|p| {
            let v = p.values(&|j, _| l_of(j));
            v.iter().sum::<f64>() / v.len() as f64
        })
        .collect();
    let ours = |name: &str, label: &str| {
        let ivs = &quantity_row(rows, name).3;
        Series {
            label: label.into(),
            points: l.iter().zip(ivs).map(|(x, iv)| (*x, iv.mean)).collect(),
            bounds: ivs.iter().map(|iv| (iv.lo, iv.hi)).collect(),
            style: Style::ErrorBars,
            ..Default::default()
        }
    };
    // A quoted range over [lo, hi] of l, widened to be visible where lo = hi.
    let (x_lo, x_hi) = l
        .iter()
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), &v| {
            (a.min(v), b.max(v))
        });
    let pad = 0.02 * (x_hi - x_lo).max(1.0);
    let span = |label: String, (lo, hi): (f64, f64), (a, b): (f64, f64)| Series {
        label,
        points: vec![(a - pad, lo), (b + pad, lo)],
        bounds: vec![(lo, hi), (lo, hi)],
        style: Style::Span,
        quoted: true,
    };
    let mut e = vec![ours("E", "ours (95 % Student-t interval)")];
    let at_table2: Vec<f64> = points
        .iter()
        .zip(&l)
        .filter(|(p, _)| p.rho == PAPER_TABLE2_RHO)
        .map(|(_, x)| *x)
        .collect();
    if let (Some(a), Some(b)) = (
        at_table2.iter().copied().reduce(f64::min),
        at_table2.iter().copied().reduce(f64::max),
    ) {
        e.push(span(
            format!("paper at rho_S = {PAPER_TABLE2_RHO} (Tab. 2)"),
            PAPER_E_MPA,
            (a, b),
        ));
    }
    files.insert(
        "fig_modulus_vs_l.svg".into(),
        Plot {
            title: "initial modulus E against line density, beside the paper's".into(),
            xlabel: "line density l (1/um^2)".into(),
            ylabel: "E (MPa)".into(),
            series: e,
            ..Default::default()
        }
        .render(),
    );
    files.insert(
        "fig_sigma_b_over_E.svg".into(),
        Plot {
            title: "sigma_b / E and first peak / E against line density, beside the paper's".into(),
            xlabel: "line density l (1/um^2)".into(),
            ylabel: "stress / E (1)".into(),
            series: vec![
                ours("sigma_b / E", "sigma_b / E (95 % Student-t interval)"),
                ours("first peak / E", "first peak / E (95 % Student-t interval)"),
                span(
                    "paper sigma / E (Sec. 4.2.1)".into(),
                    PAPER_SIGMA_OVER_E,
                    (x_lo, x_hi),
                ),
            ],
            ..Default::default()
        }
        .render(),
    );
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_quantity_read_by_name_is_in_the_ensemble_table() {
        for name in READ_BY_NAME {
            assert!(
                QUANTITIES.iter().any(|q| q.name == name),
                "{name} is read by name but not among QUANTITIES"
            );
        }
    }
}
