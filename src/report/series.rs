//! The compression part of a campaign with `[[variant]]`s or a `[series]` whose jobs
//! compress: per grid point, the table `scene sweep` prints (src/cli/sweep.rs), from the
//! campaign's jobs: every variant's compression observables (mean [95 % Student-t interval
//! of the mean] over realizations), the paired differences against the reference (the
//! first variant), realization by realization, and the paired differences between
//! neighbouring variants (for a series refined value by value: where the difference of one
//! value from the one before stops being resolved).
//!
//! Pairing: realization r of a variant against realization r of the reference. Variants
//! that differ only in what the compression reads compress the very relaxed turf of the
//! reference (one relaxation, shared by stage identity), so the differences are those of
//! the setting alone.

use std::collections::BTreeMap;
use std::fmt::Write as _;

use super::JobResult;
use super::variants::variant_names;
use crate::analysis::ensemble::{Interval, t_interval};
use crate::campaign::store::SeriesState;

/// Observables of the table: (column name, unit, decimals).
const COLUMNS: &[(&str, &str, usize)] = &[
    ("E", "MPa", 3),
    ("first_peak", "MPa", 4),
    ("peak_strain", "-", 4),
    ("sigma_b", "MPa", 4),
    ("lambda", "um", 3),
];

fn values_of(j: &JobResult) -> Option<[f64; 5]> {
    let (_, m) = j.compress.as_ref()?;
    let r = &m.response;
    Some([
        r.modulus_mpa,
        r.peak_stress_mpa,
        r.peak_strain,
        r.sigma_b_mpa,
        m.wavelength_um,
    ])
}

/// Paired differences (b - a) per column over the realizations both have.
fn paired(a: &BTreeMap<u32, [f64; 5]>, b: &BTreeMap<u32, [f64; 5]>) -> Vec<(Interval, f64)> {
    (0..COLUMNS.len())
        .map(|c| {
            let (mut d, mut base) = (Vec::new(), Vec::new());
            for (r, x0) in a {
                if let Some(x) = b.get(r)
                    && x0[c].is_finite()
                    && x[c].is_finite()
                {
                    d.push(x[c] - x0[c]);
                    base.push(x0[c]);
                }
            }
            let i = t_interval(&d);
            let rel = i.mean / (base.iter().sum::<f64>() / base.len() as f64);
            (i, rel)
        })
        .collect()
}

/// The section (Markdown into `md`, `variants_compression.csv` into `files`); nothing when
/// no variant's job compresses.
pub fn write_compression_variants(
    jobs: &[JobResult],
    series: Option<&SeriesState>,
    md: &mut String,
    files: &mut BTreeMap<String, String>,
) {
    if !jobs.iter().any(|j| j.compress.is_some()) {
        return;
    }
    if let Some(s) = series {
        write_adaptive(s, md);
    }
    let names = variant_names(jobs);
    let mut points: Vec<(f64, f64)> = Vec::new();
    for j in jobs {
        let k = (j.params.seed_density_per_um2, j.params.cone_angle_deg);
        if !points.contains(&k) {
            points.push(k);
        }
    }
    let head: Vec<String> = COLUMNS
        .iter()
        .map(|(n, u, _)| format!("{n} ({u})"))
        .collect();
    let _ = writeln!(
        md,
        "\n## Variants: compressions against the reference \"{}\"\n",
        names[0]
    );
    let _ = writeln!(
        md,
        "Each cell: mean [95 % Student-t interval of the mean] over the realizations; failed measurements left out. Differences are paired realization by realization (variant r - reference r; and each variant minus the one before it, for a refined series): mean [95 % Student-t interval of the paired differences], the mean relative to the base's mean in parentheses. An interval that excludes 0 is an effect of the setting resolved by these turfs; variants that differ only in what the compression reads start from the same relaxed turfs (stages shared by content).\n"
    );
    let mut csv = String::from("rho_s_per_um2,alpha_deg,table,variant,base,n");
    for (k, _, _) in COLUMNS {
        let _ = write!(csv, ",{k},{k}_lo95,{k}_hi95");
    }
    csv.push('\n');
    for &(rho, deg) in &points {
        let per: Vec<BTreeMap<u32, [f64; 5]>> = names
            .iter()
            .map(|n| {
                jobs.iter()
                    .filter(|j| {
                        &j.params.variant == n
                            && (j.params.seed_density_per_um2, j.params.cone_angle_deg)
                                == (rho, deg)
                    })
                    .filter_map(|j| values_of(j).map(|v| (j.params.realization, v)))
                    .collect()
            })
            .collect();
        let _ = writeln!(md, "### rho_S = {rho} /um^2, alpha = {deg} deg\n");
        let _ = writeln!(md, "| variant | runs | {} |", head.join(" | "));
        let _ = writeln!(md, "|---|---|{}", "---|".repeat(COLUMNS.len()));
        for (n, xs) in names.iter().zip(&per) {
            let ivs: Vec<Interval> = (0..COLUMNS.len())
                .map(|c| t_interval(&xs.values().map(|v| v[c]).collect::<Vec<_>>()))
                .collect();
            let row: Vec<String> = ivs
                .iter()
                .zip(COLUMNS)
                .map(|(i, (_, _, d))| i.cell(*d))
                .collect();
            let _ = writeln!(md, "| {n} | {} | {} |", xs.len(), row.join(" | "));
            let _ = write!(csv, "{rho},{deg},means,{n},,{}", xs.len());
            for i in &ivs {
                let _ = write!(csv, ",{:.6e},{:.6e},{:.6e}", i.mean, i.lo, i.hi);
            }
            csv.push('\n');
        }
        let mut diff_table = |title: &str, table: &str, base_of: &dyn Fn(usize) -> usize| {
            let _ = writeln!(md, "\n{title}\n");
            let _ = writeln!(md, "| variant | base | pairs | {} |", head.join(" | "));
            let _ = writeln!(md, "|---|---|---|{}", "---|".repeat(COLUMNS.len()));
            for k in 1..names.len() {
                let b = base_of(k);
                let d = paired(&per[b], &per[k]);
                let pairs = per[k].keys().filter(|r| per[b].contains_key(r)).count();
                let row: Vec<String> = d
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
                    "| {} | {} | {pairs} | {} |",
                    names[k],
                    names[b],
                    row.join(" | ")
                );
                let _ = write!(csv, "{rho},{deg},{table},{},{},{pairs}", names[k], names[b]);
                for (i, _) in &d {
                    let _ = write!(csv, ",{:.6e},{:.6e},{:.6e}", i.mean, i.lo, i.hi);
                }
                csv.push('\n');
            }
        };
        diff_table(
            &format!("Paired differences against \"{}\":", names[0]),
            "vs_reference",
            &|_| 0,
        );
        if names.len() > 2 {
            diff_table(
                "Paired differences between neighbours (each variant minus the one before it):",
                "vs_previous",
                &|k| k - 1,
            );
        }
        let _ = writeln!(md);
    }
    files.insert("variants_compression.csv".into(), csv);
}

/// What an adaptive series decided (src/campaign/series.rs), and its last comparison.
fn write_adaptive(s: &SeriesState, md: &mut String) {
    let tol: Vec<String> = s
        .config
        .tolerance
        .iter()
        .map(|(k, v)| format!("{k} {} %", 100.0 * v))
        .collect();
    let n = s.active_values.min(s.config.names.len());
    let _ = writeln!(
        md,
        "\n## Adaptive series over `{}`\n\nTolerance: {} of the coarser value's mean, for the whole 95 % Student-t interval of the paired differences between neighbouring values at every grid point (src/campaign/series.rs). Values run: {} of {} ({}).\n",
        s.config.key,
        tol.join(", "),
        n,
        s.config.names.len(),
        s.config.names[..n].join(", ")
    );
    let verdict = match (s.state.as_str(), &s.converged) {
        ("converged", Some(c)) => format!(
            "**Converged at `{c}`**: refining it changes no target by more than its tolerance; the values after it were not run."
        ),
        ("exhausted", _) => {
            "**Not converged**: every value ran, and no neighbours agreed within the tolerance."
                .to_string()
        }
        _ => "Running: the values run so far have not all finished.".to_string(),
    };
    let _ = writeln!(md, "{verdict}\n");
    if s.checks.is_empty() {
        return;
    }
    let _ = writeln!(
        md,
        "Last comparison (`{}` minus `{}`):\n\n| grid point (rho_S alpha) | observable | pairs | mean difference [95 %] | bound | within |\n|---|---|---|---|---|---|",
        s.config.names[n - 1],
        s.config.names[n.saturating_sub(2)]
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
