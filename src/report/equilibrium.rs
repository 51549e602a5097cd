//! The report's relaxation section: which turfs reached the equilibrium criterion
//! (`sim::equilibrium`, each job's own `relax.equilibrium_*`) by the end of their
//! relaxation, when, and how far from it the others ended (issue 28 item 3). Read from each
//! job's relaxation end state (its series), the same numbers a run records as the job's
//! `equilibrium_us`, `equilibrium_drift`, `equilibrium_kinetic` and `relax_end_us`.
//!
//! This module computes ([`EquilibriumData`]: the criteria used, a row per grid point, a
//! row per relaxed job); the writers (`markdown`, `csv`) format it into `report.md` and
//! `equilibrium.csv`.

use super::JobResult;
use crate::sim::equilibrium::summarize;

/// One equilibrium criterion a relaxed job used (`relax.equilibrium_*`).
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct Criterion {
    /// Largest potential-energy drift between the window's halves, relative to the bending
    /// energy.
    pub drift_tol: f64,
    /// Largest kinetic energy, relative to the bending energy.
    pub kinetic_tol: f64,
    /// The window, us.
    pub window_us: f64,
    /// The relaxation stops where the criterion first holds.
    pub until_equilibrium: bool,
}

impl Criterion {
    /// The same criterion to the bit (as two sentences of it would print the same).
    fn same(&self, o: &Criterion) -> bool {
        self.drift_tol.to_bits() == o.drift_tol.to_bits()
            && self.kinetic_tol.to_bits() == o.kinetic_tol.to_bits()
            && self.window_us.to_bits() == o.window_us.to_bits()
            && self.until_equilibrium == o.until_equilibrium
    }
}

/// One relaxed job's reading of the criterion.
#[derive(Debug, Clone)]
pub(crate) struct RelaxedJob {
    /// Job id.
    pub id: String,
    /// Cone angle, degrees.
    pub alpha_deg: f64,
    /// Seed density, 1/um^2.
    pub rho: f64,
    /// Realization index.
    pub realization: u32,
    /// Variant name.
    pub variant: String,
    /// The relaxation's last sample time, us (NaN without samples).
    pub end_us: f64,
    /// When the criterion first held, us.
    pub reached_us: Option<f64>,
    /// The criterion's drift and kinetic values at the relaxation's end (None: the
    /// relaxation was shorter than the window).
    pub last: Option<(f64, f64)>,
}

/// The median, minimum and maximum of a quantity's finite values.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct Spread {
    /// Median.
    pub median: f64,
    /// Minimum.
    pub min: f64,
    /// Maximum.
    pub max: f64,
}

/// One grid point's relaxed turfs.
#[derive(Debug, Clone)]
pub(crate) struct RelaxedPoint {
    /// Cone angle, degrees.
    pub alpha_deg: f64,
    /// Seed density, 1/um^2.
    pub rho: f64,
    /// Turfs relaxed.
    pub relaxed: usize,
    /// Of them, how many met the criterion.
    pub reached: usize,
    /// Median time they first did, us (NaN for none).
    pub reached_median_us: f64,
    /// Median relaxation end, us.
    pub end_median_us: f64,
    /// The drift at the end (None: no finite value).
    pub drift: Option<Spread>,
    /// The kinetic energy at the end (None: no finite value).
    pub kinetic: Option<Spread>,
}

/// The relaxation section, computed.
#[derive(Debug, Clone)]
pub(crate) struct EquilibriumData {
    /// The criteria the relaxed jobs used, each once.
    pub criteria: Vec<Criterion>,
    /// Per grid point, alpha then rho_S, both descending.
    pub points: Vec<RelaxedPoint>,
    /// Turfs relaxed, over the points.
    pub total: usize,
    /// Of them, how many met the criterion.
    pub reached: usize,
    /// Relaxed for less than the criterion's window (where it cannot be evaluated).
    pub short: usize,
    /// Per relaxed job, in planning order.
    pub jobs: Vec<RelaxedJob>,
}

/// Median of finite values (NaN for none).
fn median(mut v: Vec<f64>) -> f64 {
    v.retain(|x| x.is_finite());
    if v.is_empty() {
        return f64::NAN;
    }
    v.sort_by(|a, b| a.total_cmp(b));
    let n = v.len();
    if n % 2 == 1 {
        v[n / 2]
    } else {
        0.5 * (v[n / 2 - 1] + v[n / 2])
    }
}

/// Median, minimum and maximum of the finite values (None for none).
fn spread(v: &[f64]) -> Option<Spread> {
    let fin: Vec<f64> = v.iter().copied().filter(|x| x.is_finite()).collect();
    if fin.is_empty() {
        return None;
    }
    Some(Spread {
        min: fin.iter().copied().fold(f64::INFINITY, f64::min),
        max: fin.iter().copied().fold(f64::NEG_INFINITY, f64::max),
        median: median(fin),
    })
}

impl EquilibriumData {
    /// The section's data from the finished jobs; None for a campaign without relaxed jobs.
    pub(crate) fn of(jobs: &[JobResult]) -> Option<Self> {
        let mut criteria: Vec<Criterion> = Vec::new();
        let rows: Vec<RelaxedJob> = jobs
            .iter()
            .filter_map(|j| {
                let st = j.relax.as_ref()?;
                let p = &j.params;
                let e = &p.relax.equilibrium;
                let c = Criterion {
                    drift_tol: e.drift_tol,
                    kinetic_tol: e.kinetic_tol,
                    window_us: e.window_us,
                    until_equilibrium: p.relax.until_equilibrium,
                };
                if !criteria.iter().any(|k| k.same(&c)) {
                    criteria.push(c);
                }
                let eq = summarize(&st.series, e);
                Some(RelaxedJob {
                    id: j.id.clone(),
                    alpha_deg: p.cone_angle_deg,
                    rho: p.seed_density_per_um2,
                    realization: p.realization,
                    variant: p.variant.clone(),
                    end_us: st.series.last().map_or(f64::NAN, |s| s.time),
                    reached_us: eq.reached_us,
                    last: eq.last.map(|q| (q.drift, q.kinetic)),
                })
            })
            .collect();
        if rows.is_empty() {
            return None;
        }
        let points = point_rows(&rows);
        Some(EquilibriumData {
            criteria,
            total: points.iter().map(|p| p.relaxed).sum(),
            reached: points.iter().map(|p| p.reached).sum(),
            short: rows.iter().filter(|r| r.last.is_none()).count(),
            points,
            jobs: rows,
        })
    }
}

/// The per-grid-point rows (alpha, then rho_S, both descending).
fn point_rows(rows: &[RelaxedJob]) -> Vec<RelaxedPoint> {
    let mut points: Vec<(f64, f64)> = rows.iter().map(|r| (r.alpha_deg, r.rho)).collect();
    points.sort_by(|a, b| b.0.total_cmp(&a.0).then(b.1.total_cmp(&a.1)));
    points.dedup();
    points
        .into_iter()
        .map(|(al, rh)| {
            let sel: Vec<&RelaxedJob> = rows
                .iter()
                .filter(|r| r.alpha_deg == al && r.rho == rh)
                .collect();
            let reached: Vec<f64> = sel.iter().filter_map(|r| r.reached_us).collect();
            let at_end = |k: fn((f64, f64)) -> f64| -> Vec<f64> {
                sel.iter().map(|r| r.last.map_or(f64::NAN, k)).collect()
            };
            RelaxedPoint {
                alpha_deg: al,
                rho: rh,
                relaxed: sel.len(),
                reached: reached.len(),
                reached_median_us: median(reached),
                end_median_us: median(sel.iter().map(|r| r.end_us).collect()),
                drift: spread(&at_end(|q| q.0)),
                kinetic: spread(&at_end(|q| q.1)),
            }
        })
        .collect()
}
