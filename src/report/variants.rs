//! The report of a campaign with `[[variant]]` tables (a sensitivity study): per grid point,
//! every variant's relaxed-turf statistics beside the reference (the first variant), with
//! the per-realization differences from it, and per variant the fits of eq. (18).
//!
//! Pairing: realization r of every variant is compared with realization r of the reference.
//! Model-only variants relax the very turf the reference relaxes (the generator's seed does
//! not depend on their parameters), so their differences are paired and tight; variants
//! that change the turf itself draw other turfs, and their differences are those of
//! independent turfs. Either way the differences d_r are independent and identically
//! distributed over r, so the Student-t interval of their mean is valid; it is only wider
//! for unpaired ones.
//!
//! Intervals are Student-t (`analysis::ensemble::t_interval`): a study of a few
//! realizations per variant is exactly where the percentile bootstrap is too narrow. The
//! fits' intervals are the main report's: the wider of the stratified bootstrap and the
//! least-squares interval.

use std::collections::BTreeMap;
use std::fmt::Write as _;

use super::JobResult;
use super::common::t_pm;
use crate::analysis::ensemble::{Interval, fit_interval, seed_for, t_interval};

/// Names of the variants in the order their first jobs were planned (the first is the
/// reference); a single empty name when the campaign has none.
pub fn variant_names(jobs: &[JobResult]) -> Vec<String> {
    let mut names: Vec<String> = Vec::new();
    for j in jobs {
        if !names.contains(&j.params.variant) {
            names.push(j.params.variant.clone());
        }
    }
    names
}

/// What a variant sets differently from the reference: `key=value` for every turf and
/// model parameter that differs.
fn changes(reference: &JobResult, job: &JobResult) -> String {
    let mut out = Vec::new();
    for (section, a, b) in [
        (
            "turf",
            serde_json::to_value(&reference.params.turf),
            serde_json::to_value(&job.params.turf),
        ),
        (
            "model",
            serde_json::to_value(&reference.params.model),
            serde_json::to_value(&job.params.model),
        ),
    ] {
        let (Ok(serde_json::Value::Object(a)), Ok(serde_json::Value::Object(b))) = (a, b) else {
            continue;
        };
        let keys: std::collections::BTreeSet<&String> = a.keys().chain(b.keys()).collect();
        for k in keys {
            let (va, vb) = (a.get(k), b.get(k));
            if va != vb {
                let shown = vb.map_or("default".to_string(), |v| v.to_string());
                out.push(format!("{section}.{k} = {}", shown.trim_matches('"')));
            }
        }
    }
    if out.is_empty() {
        "(reference)".into()
    } else {
        out.join(", ")
    }
}

/// Per-job quantities of the variants table, in column order.
const QUANTITIES: [(&str, &str); 5] = [
    ("K_before_per_um", "K before (1/um)"),
    ("K_after_per_um", "K after (1/um)"),
    ("K_ratio", "K after / K before"),
    ("line_density_per_um2", "l (1/um^2)"),
    ("connectivity_per_um", "gamma (1/um)"),
];

fn quantities(j: &JobResult) -> [f64; 5] {
    let a = j.after.as_ref();
    let kb = j.before.tortuosity_per_um;
    let ka = a.map_or(f64::NAN, |s| s.tortuosity_per_um);
    [
        kb,
        ka,
        ka / kb,
        a.map_or(f64::NAN, |s| s.line_density_per_um2),
        j.gamma.unwrap_or(f64::NAN),
    ]
}

/// The variants section of the report (Markdown into `md`, `variants.csv` and
/// `variants_fit18.csv` into `files`). `campaign_hash` seeds the fits' bootstrap.
pub fn write_variants(
    jobs: &[JobResult],
    campaign_hash: &str,
    md: &mut String,
    files: &mut BTreeMap<String, String>,
) {
    let names = variant_names(jobs);
    let reference = &names[0];
    let _ = writeln!(
        md,
        "\n## Variants: relaxed turfs against the reference \"{reference}\"\n"
    );
    let _ = writeln!(
        md,
        "Mean +- 95 % Student-t half-width over realizations (n per variant in the table). \
         Difference: the mean over realizations r of (variant r - reference r); model-only \
         variants relax the reference's own turfs (paired), turf variants other turfs. A \
         difference whose interval excludes 0 is a measured effect (src/report/variants.rs).\n"
    );
    let points = grid_points(jobs);
    files.insert(
        "variants.csv".into(),
        write_point_tables(jobs, &names, &points, md),
    );
    files.insert(
        "variants_fit18.csv".into(),
        write_fits(jobs, &names, &points, campaign_hash, md),
    );
}

/// The grid points (rho_S, alpha in degrees) in the order their first jobs come.
fn grid_points(jobs: &[JobResult]) -> Vec<(f64, f64)> {
    let mut points: Vec<(f64, f64)> = Vec::new();
    for j in jobs {
        let k = (j.params.seed_density_per_um2, j.params.cone_angle_deg);
        if !points.contains(&k) {
            points.push(k);
        }
    }
    points
}

/// One table per grid point: each variant's quantities and its paired differences from the
/// reference (`names[0]`), into `md`; returns the same as `variants.csv`.
fn write_point_tables(
    jobs: &[JobResult],
    names: &[String],
    points: &[(f64, f64)],
    md: &mut String,
) -> String {
    let reference = &names[0];
    let mut csv = String::from("rho_s_per_um2,alpha_deg,variant,n");
    for (k, _) in QUANTITIES {
        let _ = write!(csv, ",{k},{k}_lo95,{k}_hi95");
    }
    csv.push_str(",dK_after_per_um,dK_after_lo95,dK_after_hi95,dK_ratio,dK_ratio_lo95,dK_ratio_hi95,changes\n");
    for &(rho, deg) in points {
        let at: Vec<&JobResult> = jobs
            .iter()
            .filter(|j| (j.params.seed_density_per_um2, j.params.cone_angle_deg) == (rho, deg))
            .collect();
        let of = |v: &str| -> Vec<&JobResult> {
            at.iter()
                .copied()
                .filter(|j| j.params.variant == v)
                .collect()
        };
        let refs = of(reference);
        let _ = writeln!(
            md,
            "### rho_S = {rho} /um^2, alpha = {deg} deg\n\n| variant | sets | n | {} | K after - reference | ratio - reference |\n|---|---|---|{}---|---|",
            QUANTITIES.map(|q| q.1).join(" | "),
            "---|".repeat(QUANTITIES.len())
        );
        for v in names {
            let mine = of(v);
            let Some(first) = mine.first() else { continue };
            let sets = refs.first().map_or("-".to_string(), |r| changes(r, first));
            let cols: Vec<Interval> = (0..QUANTITIES.len())
                .map(|q| t_interval(&mine.iter().map(|j| quantities(j)[q]).collect::<Vec<_>>()))
                .collect();
            // Differences by realization index, for the realizations both have.
            let diff = |q: usize| -> Interval {
                let d: Vec<f64> = mine
                    .iter()
                    .filter_map(|j| {
                        refs.iter()
                            .find(|r| r.params.realization == j.params.realization)
                            .map(|r| quantities(j)[q] - quantities(r)[q])
                    })
                    .collect();
                t_interval(&d)
            };
            let (dk, dr) = if v == reference {
                (None, None)
            } else {
                (Some(diff(1)), Some(diff(2)))
            };
            let _ = writeln!(
                md,
                "| {v} | {sets} | {} | {} | {} | {} |",
                mine.len(),
                cols.iter()
                    .map(|c| t_pm(c, 3))
                    .collect::<Vec<_>>()
                    .join(" | "),
                dk.as_ref().map_or("-".into(), |d| t_pm(d, 3)),
                dr.as_ref().map_or("-".into(), |d| t_pm(d, 3)),
            );
            let _ = write!(csv, "{rho},{deg},{v},{}", mine.len());
            for c in &cols {
                let _ = write!(csv, ",{:.6e},{:.6e},{:.6e}", c.mean, c.lo, c.hi);
            }
            for d in [&dk, &dr] {
                match d {
                    Some(d) => {
                        let _ = write!(csv, ",{:.6e},{:.6e},{:.6e}", d.mean, d.lo, d.hi);
                    }
                    None => csv.push_str(",,,"),
                }
            }
            let _ = writeln!(csv, ",\"{}\"", sets.replace('"', "'"));
        }
        md.push('\n');
    }
    csv
}

/// Eq. (18) per variant, where the variant's grid spans two or more x values, into `md`;
/// returns the same as `variants_fit18.csv`. `campaign_hash` seeds the bootstrap.
fn write_fits(
    jobs: &[JobResult],
    names: &[String],
    points: &[(f64, f64)],
    campaign_hash: &str,
    md: &mut String,
) -> String {
    let _ = writeln!(
        md,
        "### Fits of eq. (18) per variant\n\nCoefficient [95 % interval: the wider of the stratified bootstrap and the least-squares interval] over the variant's grid points; a relation needs two or more distinct x values (densities for K and gamma, angles for l), '-' otherwise.\n"
    );
    let _ = writeln!(
        md,
        "| variant | K w / alpha = a + b w^2 rho_S: a, b | l / rho_S = a + b alpha: a, b | gamma w = a + b w^2 rho_S: a, b |\n|---|---|---|---|"
    );
    let mut fcsv = String::from("variant,relation,a,a_lo95,a_hi95,b,b_lo95,b_hi95,n\n");
    for v in names {
        // The variant's relaxed jobs, with their statistics after relaxation.
        let mine: Vec<(&JobResult, &crate::analysis::TurfStats)> = jobs
            .iter()
            .filter(|j| &j.params.variant == v)
            .filter_map(|j| Some((j, j.after.as_ref()?)))
            .collect();
        let mut cells = Vec::new();
        for (rel, name) in ["K", "l", "gamma"].iter().zip([
            "K w / alpha = a + b w^2 rho_S",
            "l / rho_S = a + b alpha",
            "gamma w = a + b w^2 rho_S",
        ]) {
            let xy = |(j, a): &(&JobResult, &crate::analysis::TurfStats)| -> (f64, f64) {
                let w = j.params.turf.walk_step_um;
                let rho = j.params.seed_density_per_um2;
                match *rel {
                    "K" => (
                        w * w * rho,
                        a.tortuosity_per_um * w / j.params.cone_angle_rad(),
                    ),
                    "l" => (j.params.cone_angle_rad(), a.line_density_per_um2 / rho),
                    _ => (w * w * rho, j.gamma.unwrap_or(f64::NAN) * w),
                }
            };
            let mut groups: Vec<Vec<(f64, f64)>> = Vec::new();
            for &(rho, deg) in points {
                let g: Vec<(f64, f64)> = mine
                    .iter()
                    .filter(|(j, _)| {
                        (j.params.seed_density_per_um2, j.params.cone_angle_deg) == (rho, deg)
                    })
                    .map(xy)
                    .collect();
                if !g.is_empty() {
                    groups.push(g);
                }
            }
            let mut xs: Vec<f64> = groups.iter().flatten().map(|p| p.0).collect();
            xs.sort_by(f64::total_cmp);
            xs.dedup();
            let fit = if xs.len() >= 2 {
                fit_interval(
                    &groups,
                    seed_for(campaign_hash, &format!("variant {v} {name}")),
                )
            } else {
                None
            };
            match fit {
                Some(fi) => {
                    let ((a, _), (b, _)) = (fi.a_reported(), fi.b_reported());
                    cells.push(format!(
                        "{:.4} [{:.4}, {:.4}], {:.4} [{:.4}, {:.4}]",
                        a.mean, a.lo, a.hi, b.mean, b.lo, b.hi
                    ));
                    let _ = writeln!(
                        fcsv,
                        "{v},{name},{:.6e},{:.6e},{:.6e},{:.6e},{:.6e},{:.6e},{}",
                        a.mean, a.lo, a.hi, b.mean, b.lo, b.hi, a.n
                    );
                }
                None => cells.push("-".into()),
            }
        }
        let _ = writeln!(md, "| {v} | {} |", cells.join(" | "));
    }
    fcsv
}
