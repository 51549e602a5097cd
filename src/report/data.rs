//! The compute side: one plain structure, [`ReportData`], made from the ledger and the
//! checkpoints before anything is written: the report's head (campaign hash, version,
//! executors, notes), the finished jobs, the adaptive ensembles' status, the per-job rows,
//! Table 1's cells and the fits (18) with their intervals. The writers (`markdown`, `csv`,
//! `svg`, `html`) only format it.
//!
//! The compression section's data are `compression::CompressionData` (with
//! `buckling::BucklingData`), made there the same way, as are the relaxation's
//! (`equilibrium::EquilibriumData`), the variants' (`variants::VariantsData`) and their
//! compressions' (`series::CompressionVariants`).

use super::collect::{JobResult, ReportNotes, collect};
use super::ensembles::{EnsembleStatus, ensemble_status};
use super::{ReportError, variants};
use crate::analysis::ANALYSIS_VERSION;
use crate::analysis::ensemble::{FitInterval, Interval, fit_interval, seed_for, t_interval};
use crate::analysis::fit::{LineFit, fit_line};
use crate::campaign::identity::MODEL_VERSION;
use crate::campaign::spec::Ensemble;
use crate::campaign::store::{SeriesState, Store};
use crate::model::units::density_to_g_per_cm3;

/// Paper Table 1: (alpha in units of pi as (num, den), rho_S, K before, K after), 1/um.
const PAPER_TABLE1: [((u32, u32), f64, f64, f64); 9] = [
    ((1, 2), 100.0, 0.644, 0.419),
    ((1, 2), 50.0, 0.627, 0.405),
    ((1, 2), 25.0, 0.626, 0.395),
    ((1, 3), 100.0, 0.452, 0.281),
    ((1, 3), 50.0, 0.443, 0.271),
    ((1, 3), 25.0, 0.440, 0.253),
    ((1, 4), 100.0, 0.351, 0.221),
    ((1, 4), 50.0, 0.336, 0.198),
    ((1, 4), 25.0, 0.333, 0.174),
];

/// Everything the report's head and paper sections say, computed.
pub(crate) struct ReportData {
    /// The campaign's name.
    pub campaign: String,
    /// blake3 over the code version and the sorted job ids.
    pub campaign_hash: String,
    /// `turfsim <version> (<model>, <analysis>)`.
    pub version: String,
    /// The ledger's executors.
    pub executors: Vec<String>,
    /// What the caller says of reanalysis and the ledger's model.
    pub notes: ReportNotes,
    /// Every finished job, planning order.
    pub all_jobs: Vec<JobResult>,
    /// Jobs not finished, `<short id> (<state>)`.
    pub missing: Vec<String>,
    /// The `[[variant]]` names, the reference first (one empty name without variants).
    pub variants: Vec<String>,
    /// The reference variant's jobs: the paper's tables and fits are theirs.
    pub jobs: Vec<JobResult>,
    /// The campaign's `[ensemble]` and its points' status, if it has one.
    pub ensembles: Option<(Ensemble, EnsembleStatus)>,
    /// The campaign's `[series]` state (read only with variants, whose section shows it).
    pub series: Option<SeriesState>,
    /// One row per finished job (`jobs.csv`).
    pub job_rows: Vec<JobRow>,
    /// Table 1 of the reference jobs.
    pub table1: Table1,
    /// The fits (18) of the reference jobs' relaxed turfs.
    pub fits18: Fits18,
}

impl ReportData {
    /// Read and compute everything of `campaign` in `store`.
    pub fn compute(
        store: &Store,
        campaign: &str,
        notes: &ReportNotes,
    ) -> Result<ReportData, ReportError> {
        let (all_jobs, missing) = collect(store, campaign)?;
        // With [[variant]] tables, the paper's tables and fits are the reference variant's
        // (the first); the variants section compares them all.
        let variants = variants::variant_names(&all_jobs);
        let jobs: Vec<JobResult> = all_jobs
            .iter()
            .filter(|j| variants.first() == Some(&j.params.variant))
            .cloned()
            .collect();
        let model = if notes.ledger_models.is_empty() {
            MODEL_VERSION.to_string()
        } else {
            notes.ledger_models.join(", ")
        };
        let version = format!(
            "turfsim {} ({model}, {ANALYSIS_VERSION})",
            env!("CARGO_PKG_VERSION")
        );
        let mut ids: Vec<&str> = all_jobs.iter().map(|j| j.id.as_str()).collect();
        ids.sort();
        let campaign_hash = blake3::hash(format!("{version}\n{}\n", ids.join("\n")).as_bytes())
            .to_hex()
            .to_string();
        let executors = store.executors()?;
        let ensembles = match store.ensemble_of(campaign)? {
            Some(ens) => {
                let points: Vec<_> = store
                    .ensemble_points()?
                    .into_iter()
                    .filter(|p| p.campaign == campaign)
                    .collect();
                Some((ens, ensemble_status(&points)))
            }
            None => None,
        };
        let series = if variants.len() > 1 {
            store.series_state(campaign)?
        } else {
            None
        };
        Ok(ReportData {
            campaign: campaign.to_string(),
            job_rows: all_jobs.iter().map(JobRow::of).collect(),
            table1: Table1::of(&jobs),
            fits18: Fits18::of(&jobs, &campaign_hash),
            campaign_hash,
            version,
            executors,
            notes: notes.clone(),
            all_jobs,
            missing,
            variants,
            jobs,
            ensembles,
            series,
        })
    }
}

/// One finished job's statistics and mechanical response (NaN where it has none).
pub(crate) struct JobRow {
    /// Job id.
    pub id: String,
    /// Its `[[variant]]` (empty without).
    pub variant: String,
    /// rho_S, 1/um^2.
    pub rho: f64,
    /// alpha, degrees.
    pub alpha_deg: f64,
    /// Realization.
    pub realization: u32,
    /// K of the generated turf, 1/um.
    pub k_before: f64,
    /// K of the relaxed turf, 1/um.
    pub k_after: f64,
    /// Line density of the relaxed turf, 1/um^2.
    pub l: f64,
    /// Connectivity of the relaxed turf, 1/um.
    pub gamma: f64,
    /// Mean height of the relaxed turf, um.
    pub h: f64,
    /// Mass density of the relaxed turf, g/cm^3.
    pub rho_m: f64,
    /// E, MPa.
    pub e: f64,
    /// First peak, MPa.
    pub peak: f64,
    /// Its strain.
    pub peak_strain: f64,
    /// sigma_b, MPa.
    pub sigma_b: f64,
    /// lambda, um.
    pub lambda: f64,
    /// Its standard deviation over the tubes, um.
    pub lambda_std: f64,
}

impl JobRow {
    fn of(j: &JobResult) -> JobRow {
        let a = j.after.as_ref();
        let (e, peak, peak_strain, sigma_b, lambda, lambda_std) = j.compress.as_ref().map_or(
            (f64::NAN, f64::NAN, f64::NAN, f64::NAN, f64::NAN, f64::NAN),
            |(_, m)| {
                (
                    m.response.modulus_mpa,
                    m.response.peak_stress_mpa,
                    m.response.peak_strain,
                    m.response.sigma_b_mpa,
                    m.wavelength_um,
                    m.wavelength_std_um,
                )
            },
        );
        JobRow {
            id: j.id.clone(),
            variant: j.params.variant.clone(),
            rho: j.params.seed_density_per_um2,
            alpha_deg: j.params.cone_angle_deg,
            realization: j.params.realization,
            k_before: j.before.tortuosity_per_um,
            k_after: a.map_or(f64::NAN, |s| s.tortuosity_per_um),
            l: a.map_or(f64::NAN, |s| s.line_density_per_um2),
            gamma: j.gamma.unwrap_or(f64::NAN),
            h: a.map_or(f64::NAN, |s| s.mean_height_um),
            rho_m: a.map_or(f64::NAN, |s| {
                density_to_g_per_cm3(s.mass_density_fg_per_um3)
            }),
            e,
            peak,
            peak_strain,
            sigma_b,
            lambda,
            lambda_std,
        }
    }
}

/// One cell of Table 1: a grid point's K before and after relaxation over its realizations
/// (95 % Student-t intervals; a job not relaxed is NaN after, and so left out), and the
/// paper's pair where it has one.
pub(crate) struct Table1Cell {
    /// alpha, degrees.
    pub alpha_deg: f64,
    /// rho_S, 1/um^2.
    pub rho: f64,
    /// The jobs of the cell.
    pub n: usize,
    /// K before relaxation, 1/um.
    pub before: Interval,
    /// K after relaxation, 1/um.
    pub after: Interval,
    /// The paper's (K before, K after), 1/um.
    pub paper: Option<(f64, f64)>,
}

/// Table 1: rows by cone angle, columns by seed density, each largest first.
pub(crate) struct Table1 {
    /// The cone angles, degrees.
    pub alphas: Vec<f64>,
    /// The seed densities, 1/um^2.
    pub rhos: Vec<f64>,
    /// `cells[i][k]`: angle `alphas[i]`, density `rhos[k]`.
    pub cells: Vec<Vec<Table1Cell>>,
}

impl Table1 {
    fn of(jobs: &[JobResult]) -> Table1 {
        let (alphas, rhos) = grid_axes(jobs);
        let cells = alphas
            .iter()
            .map(|&al| {
                rhos.iter()
                    .map(|&rh| {
                        let sel: Vec<&JobResult> = jobs
                            .iter()
                            .filter(|j| {
                                j.params.cone_angle_deg == al && j.params.seed_density_per_um2 == rh
                            })
                            .collect();
                        let k = |f: &dyn Fn(&JobResult) -> f64| {
                            t_interval(&sel.iter().map(|j| f(j)).collect::<Vec<_>>())
                        };
                        Table1Cell {
                            alpha_deg: al,
                            rho: rh,
                            n: sel.len(),
                            before: k(&|j| j.before.tortuosity_per_um),
                            after: k(&|j| {
                                j.after.as_ref().map_or(f64::NAN, |s| s.tortuosity_per_um)
                            }),
                            paper: paper_cell(al, rh),
                        }
                    })
                    .collect()
            })
            .collect();
        Table1 {
            alphas,
            rhos,
            cells,
        }
    }
}

/// The paper's Table 1 pair (K before, K after) at cone angle `deg` and density `rho`.
fn paper_cell(deg: f64, rho: f64) -> Option<(f64, f64)> {
    PAPER_TABLE1
        .iter()
        .find(|((n, d), r, _, _)| {
            (deg - 180.0 * *n as f64 / *d as f64).abs() < 1e-9 && (*r - rho).abs() < 1e-9
        })
        .map(|(_, _, b, a)| (*b, *a))
}

/// The cone angles (deg) and seed densities (1/um^2) of the jobs, each once, largest first
/// (Table 1's order).
fn grid_axes(jobs: &[JobResult]) -> (Vec<f64>, Vec<f64>) {
    let mut alphas: Vec<f64> = jobs.iter().map(|j| j.params.cone_angle_deg).collect();
    alphas.sort_by(|a, b| b.total_cmp(a));
    alphas.dedup();
    let mut rhos: Vec<f64> = jobs.iter().map(|j| j.params.seed_density_per_um2).collect();
    rhos.sort_by(|a, b| b.total_cmp(a));
    rhos.dedup();
    (alphas, rhos)
}

/// One relation of eq. (18): what is fitted, the paper's coefficients, its Fig. 6 panel,
/// its points (one per relaxed job, w = walk step) and its fits.
pub(crate) struct Relation18 {
    /// The relation, `y = a + b x`.
    pub name: &'static str,
    /// The paper's (a, b) (eq. (18)).
    pub paper: (f64, f64),
    /// The generation parameter x varies with (for "not enough distinct values of ...").
    pub varies: &'static str,
    /// Fig. 6 panel: file, title, x and y axis labels (with units).
    pub figure: (&'static str, &'static str, &'static str, &'static str),
    /// x of each relaxed job.
    pub x: Vec<f64>,
    /// y of each relaxed job.
    pub y: Vec<f64>,
    /// The least-squares line through the points.
    pub fit: Option<LineFit>,
    /// Its coefficients with the wider of the stratified bootstrap interval over the
    /// realizations of each grid point and the least-squares interval.
    pub interval: Option<FitInterval>,
}

/// The fits (18) and Fig. 6.
pub(crate) struct Fits18 {
    /// The grid points of the relaxed jobs.
    pub grid_points: usize,
    /// (18a) K w / alpha against w^2 rho_S, (18b) l / rho_S against alpha, (18c) gamma w
    /// against w^2 rho_S.
    pub relations: [Relation18; 3],
}

impl Fits18 {
    fn of(jobs: &[JobResult], campaign_hash: &str) -> Fits18 {
        // The relaxed jobs, with their statistics and connectivity after relaxation (both
        // are read from the relaxed state, so a job has both or neither).
        let relaxed: Vec<(&JobResult, &crate::analysis::TurfStats, f64)> = jobs
            .iter()
            .filter_map(|j| Some((j, j.after.as_ref()?, j.gamma?)))
            .collect();
        let w_of = |j: &JobResult| j.params.turf.walk_step_um;
        type Of<'a> = &'a dyn Fn(&JobResult, &crate::analysis::TurfStats, f64) -> f64;
        let each = |f: Of| {
            relaxed
                .iter()
                .map(|(j, a, g)| f(j, a, *g))
                .collect::<Vec<f64>>()
        };
        let w2_rho = each(&|j, _, _| w_of(j).powi(2) * j.params.seed_density_per_um2);
        let relation = |name, paper, varies, figure, x: Vec<f64>, y: Vec<f64>| Relation18 {
            name,
            paper,
            varies,
            figure,
            fit: fit_line(&x, &y),
            interval: None,
            x,
            y,
        };
        let mut relations = [
            relation(
                "K w / alpha = a + b w^2 rho_S",
                (0.23, 0.5e-3),
                "rho_S",
                (
                    "fig6a_tortuosity.svg",
                    "tortuosity against seed density (Fig. 6a)",
                    "w^2 rho_S (1)",
                    "K w / alpha (1)",
                ),
                w2_rho.clone(),
                each(&|j, a, _| a.tortuosity_per_um * w_of(j) / j.params.cone_angle_rad()),
            ),
            relation(
                "l / rho_S = a + b alpha",
                (0.9, 0.14),
                "alpha",
                (
                    "fig6b_density.svg",
                    "line density against cone angle (Fig. 6b)",
                    "alpha (rad)",
                    "l / rho_S (1)",
                ),
                each(&|j, _, _| j.params.cone_angle_rad()),
                each(&|j, a, _| a.line_density_per_um2 / j.params.seed_density_per_um2),
            ),
            relation(
                "gamma w = a + b w^2 rho_S",
                (0.22, 0.02),
                "rho_S",
                (
                    "fig6c_connectivity.svg",
                    "connectivity against seed density (Fig. 6c)",
                    "w^2 rho_S (1)",
                    "gamma w (1)",
                ),
                w2_rho,
                each(&|j, _, g| g * w_of(j)),
            ),
        ];
        // The bootstrap resamples the realizations within each grid point (the grid kept).
        let mut keys: Vec<(f64, f64)> = Vec::new();
        for (j, _, _) in &relaxed {
            let k = (j.params.seed_density_per_um2, j.params.cone_angle_deg);
            if !keys.contains(&k) {
                keys.push(k);
            }
        }
        for r in &mut relations {
            let groups: Vec<Vec<(f64, f64)>> = keys
                .iter()
                .map(|k| {
                    relaxed
                        .iter()
                        .enumerate()
                        .filter(|(_, (j, _, _))| {
                            (j.params.seed_density_per_um2, j.params.cone_angle_deg) == *k
                        })
                        .map(|(i, _)| (r.x[i], r.y[i]))
                        .collect()
                })
                .collect();
            r.interval = fit_interval(&groups, seed_for(campaign_hash, r.name));
        }
        Fits18 {
            grid_points: keys.len(),
            relations,
        }
    }
}

/// [`fit_line`] on the points whose coordinates are both finite (failed measurements are
/// NaN and enter no fit).
pub(crate) fn fit_line_finite(x: &[f64], y: &[f64]) -> Option<LineFit> {
    let (fx, fy): (Vec<f64>, Vec<f64>) = x
        .iter()
        .zip(y)
        .filter(|(a, b)| a.is_finite() && b.is_finite())
        .map(|(a, b)| (*a, *b))
        .unzip();
    fit_line(&fx, &fy)
}
