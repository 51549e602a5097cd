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
//!
//! This module computes ([`VariantsData`]: per grid point each variant's statistics and
//! differences, per variant the fits); the writers (`markdown`, `csv`) format it into
//! `report.md`, `variants.csv` and `variants_fit18.csv`.

use super::JobResult;
use crate::analysis::TurfStats;
use crate::analysis::ensemble::{FitInterval, Interval, fit_interval, seed_for, t_interval};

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

/// What a variant sets differently from the reference: `section.key = value` for every
/// turf and model parameter that differs (empty for the reference's own settings).
fn changes(reference: &JobResult, job: &JobResult) -> Vec<String> {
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
    out
}

/// Per-job quantities of the variants table, in column order: (CSV name, Markdown head).
pub(crate) const QUANTITIES: [(&str, &str); 5] = [
    ("K_before_per_um", "K before (1/um)"),
    ("K_after_per_um", "K after (1/um)"),
    ("K_ratio", "K after / K before"),
    ("line_density_per_um2", "l (1/um^2)"),
    ("connectivity_per_um", "gamma (1/um)"),
];

/// The relations of eq. (18) fitted per variant, in column order.
pub(crate) const RELATIONS18: [&str; 3] = [
    "K w / alpha = a + b w^2 rho_S",
    "l / rho_S = a + b alpha",
    "gamma w = a + b w^2 rho_S",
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

/// One variant at one grid point.
#[derive(Debug, Clone)]
pub(crate) struct VariantRow {
    /// The variant's name.
    pub name: String,
    /// What it sets differently from the reference (empty: nothing); None where the
    /// reference has no job at the point.
    pub sets: Option<Vec<String>>,
    /// Its jobs at the point.
    pub n: usize,
    /// Student-t intervals of the means of [`QUANTITIES`].
    pub cols: Vec<Interval>,
    /// Paired differences from the reference of K after and of K after / K before (None
    /// for the reference).
    pub diffs: Option<(Interval, Interval)>,
}

/// One grid point's table.
#[derive(Debug, Clone)]
pub(crate) struct VariantPoint {
    /// Seed density, 1/um^2.
    pub rho: f64,
    /// Cone angle, degrees.
    pub deg: f64,
    /// The variants with jobs there, in the order of [`VariantsData::names`].
    pub rows: Vec<VariantRow>,
}

/// One variant's fits of eq. (18), in the order of [`RELATIONS18`] (None: fewer than two
/// distinct x values).
#[derive(Debug, Clone)]
pub(crate) struct VariantFits {
    /// The variant's name.
    pub name: String,
    /// The fits.
    pub fits: Vec<Option<FitInterval>>,
}

/// The variants section, computed.
#[derive(Debug, Clone)]
pub(crate) struct VariantsData {
    /// The variants in planning order; the first is the reference.
    pub names: Vec<String>,
    /// Per grid point, in the order their first jobs come.
    pub points: Vec<VariantPoint>,
    /// Per variant.
    pub fits: Vec<VariantFits>,
}

impl VariantsData {
    /// The section's data from the campaign's jobs (None for none); `campaign_hash` seeds
    /// the fits' bootstrap.
    pub(crate) fn of(jobs: &[JobResult], campaign_hash: &str) -> Option<Self> {
        let names = variant_names(jobs);
        let reference = names.first()?;
        let points = grid_points(jobs);
        Some(VariantsData {
            points: points
                .iter()
                .map(|&(rho, deg)| point_table(jobs, &names, reference, rho, deg))
                .collect(),
            fits: names
                .iter()
                .map(|v| variant_fits(jobs, v, &points, campaign_hash))
                .collect(),
            names,
        })
    }
}

/// The grid points (rho_S, alpha in degrees) in the order their first jobs come.
pub(crate) fn grid_points(jobs: &[JobResult]) -> Vec<(f64, f64)> {
    let mut points: Vec<(f64, f64)> = Vec::new();
    for j in jobs {
        let k = (j.params.seed_density_per_um2, j.params.cone_angle_deg);
        if !points.contains(&k) {
            points.push(k);
        }
    }
    points
}

/// One grid point: each variant's quantities and its paired differences from the
/// reference.
fn point_table(
    jobs: &[JobResult],
    names: &[String],
    reference: &str,
    rho: f64,
    deg: f64,
) -> VariantPoint {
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
    let mut rows = Vec::new();
    for v in names {
        let mine = of(v);
        let Some(first) = mine.first() else { continue };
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
        rows.push(VariantRow {
            name: v.clone(),
            sets: refs.first().map(|r| changes(r, first)),
            n: mine.len(),
            cols,
            diffs: (v != reference).then(|| (diff(1), diff(2))),
        });
    }
    VariantPoint { rho, deg, rows }
}

/// Eq. (18) for variant `v`, where its grid spans two or more x values. `campaign_hash`
/// seeds the bootstrap.
fn variant_fits(
    jobs: &[JobResult],
    v: &str,
    points: &[(f64, f64)],
    campaign_hash: &str,
) -> VariantFits {
    // The variant's relaxed jobs, with their statistics after relaxation.
    let mine: Vec<(&JobResult, &TurfStats)> = jobs
        .iter()
        .filter(|j| j.params.variant == v)
        .filter_map(|j| Some((j, j.after.as_ref()?)))
        .collect();
    let fits = RELATIONS18
        .iter()
        .enumerate()
        .map(|(rel, name)| {
            let xy = |(j, a): &(&JobResult, &TurfStats)| -> (f64, f64) {
                let w = j.params.turf.walk_step_um;
                let rho = j.params.seed_density_per_um2;
                match rel {
                    0 => (
                        w * w * rho,
                        a.tortuosity_per_um * w / j.params.cone_angle_rad(),
                    ),
                    1 => (j.params.cone_angle_rad(), a.line_density_per_um2 / rho),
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
            if xs.len() >= 2 {
                fit_interval(
                    &groups,
                    seed_for(campaign_hash, &format!("variant {v} {name}")),
                )
            } else {
                None
            }
        })
        .collect();
    VariantFits {
        name: v.to_string(),
        fits,
    }
}
