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
//!
//! This module computes (`CompressionVariants`, with the adaptive series' status
//! [`AdaptiveStatus`]); the writers (`markdown`, `csv`) format it into `report.md` and
//! `variants_compression.csv`. [`AdaptiveStatus::sentences`] is the one rendering of where
//! an adaptive series stands, for the report and for `campaign status`
//! ([`AdaptiveStatus::line`]).

use std::collections::BTreeMap;

use super::JobResult;
use super::variants::{grid_points, variant_names};
use crate::analysis::ensemble::{Interval, t_interval};
use crate::campaign::series::Check;
use crate::campaign::store::SeriesState;

/// Observables of the table: (column name, unit, decimals).
pub(crate) const COLUMNS: &[(&str, &str, usize)] = &[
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

/// One variant's means at a grid point.
#[derive(Debug, Clone)]
pub(crate) struct VariantMeans {
    /// The variant's name.
    pub name: String,
    /// Its realizations with a compression.
    pub n: usize,
    /// Student-t intervals of the means of [`COLUMNS`].
    pub means: Vec<Interval>,
}

/// One variant's paired differences from a base variant at a grid point.
#[derive(Debug, Clone)]
pub(crate) struct PairedRow {
    /// The variant's name.
    pub name: String,
    /// The base's name.
    pub base: String,
    /// Realizations both have.
    pub pairs: usize,
    /// Per column of [`COLUMNS`]: the Student-t interval of the paired differences and
    /// their mean relative to the base's mean.
    pub diffs: Vec<(Interval, f64)>,
}

/// One grid point's tables.
#[derive(Debug, Clone)]
pub(crate) struct PairedPoint {
    /// Seed density, 1/um^2.
    pub rho: f64,
    /// Cone angle, degrees.
    pub deg: f64,
    /// Every variant's means, in the order of the variants.
    pub means: Vec<VariantMeans>,
    /// Every variant after the reference minus the reference.
    pub vs_reference: Vec<PairedRow>,
    /// Every variant minus the one before it (None for two variants or fewer).
    pub vs_previous: Option<Vec<PairedRow>>,
}

/// The compression part of a study of variants, computed.
#[derive(Debug, Clone)]
pub(crate) struct CompressionVariants {
    /// The adaptive series' status, for a campaign with one.
    pub adaptive: Option<AdaptiveStatus>,
    /// The reference variant's name (the first).
    pub reference: String,
    /// Per grid point, in the order their first jobs come.
    pub points: Vec<PairedPoint>,
}

impl CompressionVariants {
    /// The section's data; None when no job compresses.
    pub(crate) fn of(jobs: &[JobResult], series: Option<&SeriesState>) -> Option<Self> {
        if !jobs.iter().any(|j| j.compress.is_some()) {
            return None;
        }
        let names = variant_names(jobs);
        let reference = names.first()?.clone();
        let points = grid_points(jobs)
            .into_iter()
            .map(|(rho, deg)| paired_point(jobs, &names, rho, deg))
            .collect();
        Some(CompressionVariants {
            adaptive: series.map(adaptive_status),
            reference,
            points,
        })
    }
}

/// One grid point: every variant's means, and its paired differences from the reference
/// and (for three variants or more) from the one before it.
fn paired_point(jobs: &[JobResult], names: &[String], rho: f64, deg: f64) -> PairedPoint {
    let per: Vec<BTreeMap<u32, [f64; 5]>> = names
        .iter()
        .map(|n| {
            jobs.iter()
                .filter(|j| {
                    &j.params.variant == n
                        && (j.params.seed_density_per_um2, j.params.cone_angle_deg) == (rho, deg)
                })
                .filter_map(|j| values_of(j).map(|v| (j.params.realization, v)))
                .collect()
        })
        .collect();
    let means = names
        .iter()
        .zip(&per)
        .map(|(n, xs)| VariantMeans {
            name: n.clone(),
            n: xs.len(),
            means: (0..COLUMNS.len())
                .map(|c| t_interval(&xs.values().map(|v| v[c]).collect::<Vec<_>>()))
                .collect(),
        })
        .collect();
    let rows = |base_of: &dyn Fn(usize) -> usize| -> Vec<PairedRow> {
        (1..names.len())
            .map(|k| {
                let b = base_of(k);
                PairedRow {
                    name: names[k].clone(),
                    base: names[b].clone(),
                    pairs: per[k].keys().filter(|r| per[b].contains_key(r)).count(),
                    diffs: paired(&per[b], &per[k]),
                }
            })
            .collect()
    };
    PairedPoint {
        rho,
        deg,
        means,
        vs_reference: rows(&|_| 0),
        vs_previous: (names.len() > 2).then(|| rows(&|k| k - 1)),
    }
}

/// Where an adaptive series stands.
#[derive(Debug, Clone, PartialEq)]
pub enum Verdict {
    /// Refining the named value changes no target by more than its tolerance.
    Converged(String),
    /// Every value ran and no neighbours agreed.
    Exhausted,
    /// The values run so far have not all finished.
    Running,
}

/// An adaptive series' status (src/campaign/series.rs), read from its ledger state.
#[derive(Debug, Clone, PartialEq)]
pub struct AdaptiveStatus {
    /// The key the series varies.
    pub key: String,
    /// Relative tolerance per target observable.
    pub tolerance: Vec<(String, f64)>,
    /// Every value's name, in order.
    pub values: Vec<String>,
    /// How many of them ran (at most `values.len()`).
    pub run: usize,
    /// Where it stands.
    pub verdict: Verdict,
    /// The two values of the last comparison, (finer, coarser); None before the first or
    /// where the ledger names no value run.
    pub compared: Option<(String, String)>,
    /// The last comparison of neighbours, per grid point and target.
    pub checks: Vec<Check>,
}

/// The status of the adaptive series `s`.
pub fn adaptive_status(s: &SeriesState) -> AdaptiveStatus {
    let names = &s.config.names;
    let run = s.active_values.min(names.len());
    let verdict = match (s.state.as_str(), &s.converged) {
        ("converged", Some(c)) => Verdict::Converged(c.clone()),
        ("exhausted", _) => Verdict::Exhausted,
        _ => Verdict::Running,
    };
    let compared = run
        .checked_sub(1)
        .and_then(|last| Some((names.get(last)?, names.get(run.saturating_sub(2))?)))
        .filter(|_| !s.checks.is_empty())
        .map(|(a, b)| (a.clone(), b.clone()));
    AdaptiveStatus {
        key: s.config.key.clone(),
        tolerance: s
            .config
            .tolerance
            .iter()
            .map(|(k, v)| (k.clone(), *v))
            .collect(),
        values: names.clone(),
        run,
        verdict,
        compared,
        checks: s.checks.clone(),
    }
}

impl AdaptiveStatus {
    /// Where the series stands, in two sentences: its tolerance and the values run, then
    /// its verdict (`markdown`: the verdict's head in bold). The report's section and
    /// `campaign status` both say it so.
    pub fn sentences(&self, markdown: bool) -> [String; 2] {
        let tol: Vec<String> = self
            .tolerance
            .iter()
            .map(|(k, v)| format!("{k} {} %", 100.0 * v))
            .collect();
        let ran = &self.values[..self.run.min(self.values.len())];
        let b = if markdown { "**" } else { "" };
        let verdict = match &self.verdict {
            Verdict::Converged(c) => format!(
                "{b}Converged at `{c}`{b}: refining it changes no target by more than its tolerance; the values after it were not run."
            ),
            Verdict::Exhausted => format!(
                "{b}Not converged{b}: every value ran, and no neighbours agreed within the tolerance."
            ),
            Verdict::Running => "Running: the values run so far have not all finished.".into(),
        };
        [
            format!(
                "Tolerance: {} of the coarser value's mean, for the whole 95 % Student-t interval of the paired differences between neighbouring values at every grid point (src/campaign/series.rs). Values run: {} of {} ({}).",
                tol.join(", "),
                ran.len(),
                self.values.len(),
                ran.join(", ")
            ),
            verdict,
        ]
    }

    /// `campaign status`'s line on the series of `campaign`: its key, then
    /// [`AdaptiveStatus::sentences`].
    pub fn line(&self, campaign: &str) -> String {
        format!(
            "series {campaign} over `{}`: {}",
            self.key,
            self.sentences(false).join(" ")
        )
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::campaign::spec::Series;

    fn state(state: &str, converged: Option<&str>, active: usize, checks: usize) -> SeriesState {
        SeriesState {
            config: Series {
                key: "compress.speed_um_per_us".into(),
                names: ["v10", "v3", "v1"].map(String::from).to_vec(),
                tolerance: [("sigma_b".to_string(), 0.001)].into(),
            },
            active_values: active,
            state: state.into(),
            converged: converged.map(String::from),
            checks: (0..checks)
                .map(|_| Check {
                    point: "50 60".into(),
                    observable: "sigma_b".into(),
                    n: 2,
                    mean: 0.02,
                    lo: -1.0,
                    hi: 1.0,
                    base_mean: 1.0,
                    tolerance: 0.001,
                    within: false,
                })
                .collect(),
        }
    }

    /// The report and `campaign status` say where a series stands in the same words (the
    /// status without the Markdown bold), its tolerance unrounded.
    #[test]
    fn the_report_and_campaign_status_render_one_adaptive_status() {
        let s = adaptive_status(&state("exhausted", None, 3, 1));
        let [tol, verdict] = s.sentences(true);
        assert!(tol.starts_with("Tolerance: sigma_b 0.1 % of"), "{tol}");
        assert!(tol.ends_with("Values run: 3 of 3 (v10, v3, v1)."), "{tol}");
        assert!(verdict.starts_with("**Not converged**: every value ran"));
        assert_eq!(s.compared, Some(("v1".into(), "v3".into())));
        let line = s.line("ad");
        assert!(
            line.starts_with("series ad over `compress.speed_um_per_us`: Tolerance: sigma_b 0.1 %"),
            "{line}"
        );
        assert!(line.ends_with(&verdict.replace("**", "")), "{line}");
        let c = adaptive_status(&state("converged", Some("v10"), 2, 1));
        assert_eq!(
            c.sentences(false)[1],
            "Converged at `v10`: refining it changes no target by more than its tolerance; the values after it were not run."
        );
        // No comparison yet, or a ledger that names no value run: no table, no panic.
        assert_eq!(
            adaptive_status(&state("running", None, 2, 0)).compared,
            None
        );
        let none_run = adaptive_status(&state("running", None, 0, 1));
        assert_eq!(none_run.compared, None);
        assert!(none_run.sentences(false)[0].ends_with("Values run: 0 of 3 ()."));
    }
}
