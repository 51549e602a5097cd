//! `campaign compare A B`: for every grid point (seed density, cone angle) that two
//! campaigns (in one or two ledgers) share, the difference B - A of the ensemble mean of
//! every compression observable with its 95 % Welch interval (Welch-Satterthwaite degrees
//! of freedom rounded down, as the report's Fig. 10 comparison). Both are measured from
//! their stage-end checkpoints by this binary's analysis, as `campaign report` does, so
//! ledgers of different model versions compare on one analysis. Read only.

use serde::Serialize;

use super::{JobResult, ReportError, collect};
use crate::analysis::ANALYSIS_VERSION;
use crate::analysis::ensemble::welch_interval;
use crate::analysis::measure::{Measurements, WavelengthRule};
use crate::campaign::store::Store;

/// A compression observable compared: name, unit, how to read it from a job.
type Observable = (&'static str, &'static str, fn(&Measurements) -> f64);

/// The observables compared, in order.
pub const OBSERVABLES: [Observable; 12] = [
    ("E", "MPa", |m| m.response.modulus_mpa),
    ("E_steepest_window", "MPa", |m| {
        m.response.modulus_steepest_window_mpa
    }),
    ("first_peak", "MPa", |m| m.response.peak_stress_mpa),
    ("peak_strain", "1", |m| m.response.peak_strain),
    ("load_drop", "1", |m| m.response.load_drop),
    ("sigma_b", "MPa", |m| m.response.sigma_b_mpa),
    ("lambda", "um", |m| m.wavelength_um),
    ("lambda_relaxed", "um", |m| {
        m.wavelength_at("relaxed", WavelengthRule::FirstMinimum)
            .map_or(f64::NAN, |w| w.mean_um)
    }),
    ("lambda_vertical_tangent", "um", |m| {
        m.wavelength_at("strain_0.1", WavelengthRule::VerticalTangent)
            .map_or(f64::NAN, |w| w.mean_um)
    }),
    ("stuck_fraction_first_peak", "1", |m| m.stuck_fraction_peak),
    ("first_buckle_strain", "1", |m| {
        m.buckling
            .as_ref()
            .and_then(|b| b.first)
            .map_or(f64::NAN, |f| f.formed_at_strain)
    }),
    ("buckled_bands_by_0.1", "count", |m| {
        m.buckling
            .as_ref()
            .map_or(f64::NAN, |b| b.bands_by_0_1 as f64)
    }),
];

/// One side of a comparison.
#[derive(Debug, Clone, Serialize)]
pub struct Side {
    /// The ledger file.
    pub ledger: String,
    /// The campaign.
    pub campaign: String,
    /// The model versions of its jobs.
    pub model_versions: Vec<String>,
    /// Finished jobs with a compression.
    pub jobs: usize,
}

/// One observable at one grid point.
#[derive(Debug, Clone, Serialize)]
pub struct Difference {
    /// Observable (see [`OBSERVABLES`]).
    pub observable: String,
    /// Its unit.
    pub unit: String,
    /// Realizations of A with a value.
    pub n_a: usize,
    /// Mean over them, in `unit`.
    pub mean_a: f64,
    /// Realizations of B with a value.
    pub n_b: usize,
    /// Mean over them, in `unit`.
    pub mean_b: f64,
    /// mean_b - mean_a, in `unit`.
    pub difference: f64,
    /// Lower end of its 95 % Welch interval (NaN with fewer than 2 values a side).
    pub lo: f64,
    /// Upper end.
    pub hi: f64,
    /// difference / mean_a (dimensionless).
    pub relative: f64,
}

/// A grid point both campaigns have.
#[derive(Debug, Clone, Serialize)]
pub struct PointComparison {
    /// Seed density rho_S, 1/um^2.
    pub rho_s_per_um2: f64,
    /// Cone angle, degrees.
    pub alpha_deg: f64,
    /// Every observable.
    pub differences: Vec<Difference>,
}

/// The comparison of B against A.
#[derive(Debug, Clone, Serialize)]
pub struct Comparison {
    /// The analysis that measured both.
    pub analysis_version: String,
    /// A.
    pub a: Side,
    /// B.
    pub b: Side,
    /// The grid points both have (A's planning order).
    pub points: Vec<PointComparison>,
}

fn compressed(jobs: &[JobResult]) -> Vec<(&JobResult, &Measurements)> {
    jobs.iter()
        .filter_map(|j| j.compress.as_ref().map(|(_, m)| (j, m)))
        .collect()
}

fn key(j: &JobResult) -> (f64, f64) {
    (j.params.seed_density_per_um2, j.params.cone_angle_deg)
}

/// Compare campaign `cb` of `b` against campaign `ca` of `a`.
pub fn compare(a: &Store, ca: &str, b: &Store, cb: &str) -> Result<Comparison, ReportError> {
    let (ja, _) = collect(a, ca)?;
    let (jb, _) = collect(b, cb)?;
    let (ma, mb) = (compressed(&ja), compressed(&jb));
    let mut keys: Vec<(f64, f64)> = Vec::new();
    for (j, _) in &ma {
        let k = key(j);
        if !keys.contains(&k) && mb.iter().any(|(o, _)| key(o) == k) {
            keys.push(k);
        }
    }
    let points = keys
        .into_iter()
        .map(|k| {
            let at = |side: &[(&JobResult, &Measurements)], get: fn(&Measurements) -> f64| {
                side.iter()
                    .filter(|(j, _)| key(j) == k)
                    .map(|(_, m)| get(m))
                    .filter(|v| v.is_finite())
                    .collect::<Vec<f64>>()
            };
            let differences = OBSERVABLES
                .iter()
                .map(|&(name, unit, get)| {
                    let (va, vb) = (at(&ma, get), at(&mb, get));
                    let mean = |v: &[f64]| v.iter().sum::<f64>() / v.len() as f64;
                    let d = welch_interval(&vb, &va);
                    Difference {
                        observable: name.into(),
                        unit: unit.into(),
                        n_a: va.len(),
                        mean_a: mean(&va),
                        n_b: vb.len(),
                        mean_b: mean(&vb),
                        difference: d.mean,
                        lo: d.lo,
                        hi: d.hi,
                        relative: d.mean / mean(&va),
                    }
                })
                .collect();
            PointComparison {
                rho_s_per_um2: k.0,
                alpha_deg: k.1,
                differences,
            }
        })
        .collect();
    let side = |s: &Store, c: &str, n: usize| -> Result<Side, ReportError> {
        Ok(Side {
            ledger: s.path().display().to_string(),
            campaign: c.to_string(),
            model_versions: s.model_versions(c)?,
            jobs: n,
        })
    };
    Ok(Comparison {
        analysis_version: ANALYSIS_VERSION.to_string(),
        a: side(a, ca, ma.len())?,
        b: side(b, cb, mb.len())?,
        points,
    })
}

impl Comparison {
    /// Markdown: one table per shared grid point.
    pub fn markdown(&self) -> String {
        use std::fmt::Write as _;
        let f = |v: f64| {
            if v.is_finite() {
                format!("{v:.4}")
            } else {
                "-".into()
            }
        };
        let mut md = String::new();
        let side = |s: &Side| {
            format!(
                "{} in {} ({}; {} compressed jobs)",
                s.campaign,
                s.ledger,
                s.model_versions.join(", "),
                s.jobs
            )
        };
        let _ = writeln!(
            md,
            "A: {}\nB: {}\nBoth measured by {} from their checkpoints. Each row: mean of A (n), mean of B (n), B - A [95 % Welch interval] and relative to A; failed measurements left out.\n",
            side(&self.a),
            side(&self.b),
            self.analysis_version
        );
        if self.points.is_empty() {
            let _ = writeln!(md, "No grid point is in both.");
        }
        for p in &self.points {
            let _ = writeln!(
                md,
                "#### rho_S = {} /um^2, alpha = {} deg\n\n| observable | A mean (n) | B mean (n) | B - A [95 % Welch] | relative |\n|---|---|---|---|---|",
                p.rho_s_per_um2, p.alpha_deg
            );
            for d in &p.differences {
                let _ = writeln!(
                    md,
                    "| {} ({}) | {} ({}) | {} ({}) | {} [{}, {}] | {} |",
                    d.observable,
                    d.unit,
                    f(d.mean_a),
                    d.n_a,
                    f(d.mean_b),
                    d.n_b,
                    f(d.difference),
                    f(d.lo),
                    f(d.hi),
                    if d.relative.is_finite() {
                        format!("{:+.1} %", 100.0 * d.relative)
                    } else {
                        "-".into()
                    }
                );
            }
            let _ = writeln!(md);
        }
        md
    }
}
