//! The compression part of `campaign report`: per-job measurements with their failures,
//! ensembles per grid point (mean, standard deviation and a 95 % Student-t interval of the
//! mean of every quantity), the comparison with the paper (Table 2, sigma_b / E, eq. (19), the
//! Fig. 10 ordering, Fig. 14 alignment), fits with intervals (the wider of bootstrap and
//! least squares), and the figures
//! (ensemble stress-strain bands, also normalised by l as in Fig. 10; sigma_b against l
//! with error bars as in Fig. 9a).
//!
//! This module computes: the grid points, the ensemble table, the definitions of E, the
//! ensemble curves, the comparison with the paper, the fits, and with `buckling` lambda
//! about buckling and where the turf buckles ([`CompressionData`]); the writers
//! (`markdown`, `csv`, `svg`) format them in `report.md`'s order (`write_compression` in
//! the report's mod.rs).
//!
//! Determinism: the intervals of means are closed forms (Student-t, Welch), and every
//! bootstrap seed of a fit is [`seed_for`] of the campaign hash and a label naming the
//! quantity, so the report is byte-identical from run to run.
//! A measurement that failed (flagged in `analysis::measure`) enters no mean, interval or
//! fit: tables count it under "failed" and list its cause.

use super::JobResult;
use super::buckling::BucklingData;
pub(super) use super::common::{Compressed, Point, k_of, l_of};
use super::common::{PAPER_EQ19, alpha_label};
use crate::analysis::ensemble::{
    FitInterval, Interval, fit_interval, mean_curve_interval, seed_for, t_interval, welch_interval,
};
use crate::analysis::measure::{
    E_SPANS, Measurements, StrainWindow, grid_slope, resample, stress_curve,
};
use crate::model::units::density_to_g_per_cm3;

/// The paper's initial modulus at Table 2's density (rho_S = 100 /um^2): 20-65 MPa.
pub(super) const PAPER_E_MPA: (f64, f64) = (20.0, 65.0);

/// The seed density of the paper's Table 2, 1/um^2: its E and mass density are of it.
pub(super) const PAPER_TABLE2_RHO: f64 = 100.0;

/// The paper's sigma / E = 0.04-0.07 (end of its Section 4.2.1; Zbib et al.'s estimate for
/// the buckling stress, read as sigma_b / E by SPEC 8).
pub(super) const PAPER_SIGMA_OVER_E: (f64, f64) = (0.04, 0.07);

/// Strain step of the common grid the ensemble curves are interpolated on.
const CURVE_STEP: f64 = 0.001;

/// A quantity reported per grid point.
struct Quantity {
    name: &'static str,
    unit: &'static str,
    decimals: usize,
    get: fn(&JobResult, &Measurements) -> f64,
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

/// A row of the ensemble table: quantity, unit, decimals, the interval of each grid point.
pub(super) type EnsembleRow = (String, &'static str, usize, Vec<Interval>);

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
pub(super) fn quantity_row<'r>(rows: &'r [EnsembleRow], name: &str) -> &'r EnsembleRow {
    debug_assert!(
        READ_BY_NAME.contains(&name),
        "{name} is not in READ_BY_NAME"
    );
    rows.iter()
        .find(|r| r.0 == name)
        .expect("the ensemble table has a row for every name of QUANTITIES")
}

/// One definition of E at one grid point: mean [95 % Student-t interval] over the
/// realizations where it is defined and positive, and how many are not.
pub(super) struct DefinitionCell {
    pub(super) iv: Interval,
    pub(super) failed: usize,
}

/// One grid point's ensemble curves, and E of its mean curve.
pub(super) struct PointCurves {
    /// Mean interval-mean stress (MPa) with its 95 % Student-t band on the common strain
    /// grid, where every realization reaches.
    pub(super) mean: Vec<(f64, Interval)>,
    /// The same of the stress divided by each job's line density (MPa um^2).
    pub(super) mean_per_l: Vec<(f64, Interval)>,
    /// The same of the smoothed stress (MPa), for the figures.
    pub(super) smooth: Vec<(f64, Interval)>,
    /// E of the mean curve of the realizations whose E is defined (bootstrap interval).
    pub(super) of_mean: Interval,
    /// Those realizations.
    pub(super) on_grid: usize,
    /// The mean of per-job E (Student-t interval).
    pub(super) per_job: Interval,
    /// The mean line density l of the point's jobs, 1/um^2.
    pub(super) l_mean: f64,
}

/// One pair of cone angles at one density for Fig. 10's ordering.
pub(super) struct Fig10Pair {
    pub(super) rho: f64,
    /// The larger and the smaller angle, degrees.
    pub(super) alphas: (f64, f64),
    /// Their mean K, 1/um.
    pub(super) k: (f64, f64),
    /// E(larger) - E(smaller), MPa, 95 % Welch interval.
    pub(super) d: Interval,
}

/// A fit over the ensembles with its intervals, beside the paper's (a, b) (NaN for none).
pub(super) struct EnsembleFit {
    pub(super) name: &'static str,
    pub(super) paper: (f64, f64),
    pub(super) fit: Option<FitInterval>,
}

/// Fig. 9a's fits over one set of grid points (one cone angle, or all).
pub(super) struct Fig9aSet {
    /// The cone angle's label, or `all`.
    pub(super) label: String,
    pub(super) grid_points: usize,
    /// sigma_b = a + b l.
    pub(super) line: Option<FitInterval>,
    /// ln sigma_b = ln c + p ln l.
    pub(super) power: Option<FitInterval>,
}

/// The compression section computed: everything its tables, CSV files and ensemble
/// figures show except the per-job rows (read from the jobs as they are) and the buckling
/// part (`buckling`).
pub(super) struct CompressionData<'a> {
    /// The grid points, planning order.
    pub(super) points: Vec<Point<'a>>,
    /// The ensemble table: [`QUANTITIES`], then the binormal alignment at each instant.
    pub(super) rows: Vec<EnsembleRow>,
    /// The definitions of E, each with its cell per grid point.
    pub(super) definitions: Vec<(String, Vec<DefinitionCell>)>,
    /// Per grid point.
    pub(super) curves: Vec<PointCurves>,
    /// Per grid point: lambda (um) that eq. (19) predicts from our gamma / K and l.
    pub(super) predictions: Vec<Interval>,
    /// Fig. 10's ordering.
    pub(super) fig10: Vec<Fig10Pair>,
    /// (19) and sigma_b against l.
    pub(super) fits: Vec<EnsembleFit>,
    /// Fig. 9a per cone angle (and over all where there are several).
    pub(super) fig9a: Vec<Fig9aSet>,
    /// lambda about buckling and where the turf buckles.
    pub(super) buckling: BucklingData<'a>,
}

impl<'a> CompressionData<'a> {
    /// Compute the section of `comp` (planning order); bootstrap seeds from
    /// `campaign_hash`.
    pub(super) fn of(comp: &[Compressed<'a>], campaign_hash: &str) -> CompressionData<'a> {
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
        CompressionData {
            definitions: modulus_definitions(&points),
            curves: points
                .iter()
                .map(|p| point_curves(p, campaign_hash))
                .collect(),
            predictions: points.iter().map(prediction19).collect(),
            fig10: fig10_pairs(&points),
            fits: fits(&points, campaign_hash),
            fig9a: fig9a(&points, campaign_hash),
            buckling: BucklingData::of(&points, campaign_hash),
            points,
            rows,
        }
    }
}

/// The definitions of E side by side: the reported window, its sensitivity to the span,
/// the steepest window and the other alternatives, per grid point (a value <= 0 counts as
/// failed).
fn modulus_definitions(points: &[Point]) -> Vec<(String, Vec<DefinitionCell>)> {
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
    defs.into_iter()
        .map(|(name, get)| {
            let cells = points
                .iter()
                .map(|p| {
                    let v: Vec<f64> = p
                        .jobs
                        .iter()
                        .map(|(_, _, m)| get(m))
                        .filter(|x| x.is_finite() && *x > 0.0)
                        .collect();
                    DefinitionCell {
                        iv: t_interval(&v),
                        failed: p.jobs.len() - v.len(),
                    }
                })
                .collect();
            (name, cells)
        })
        .collect()
}

/// A grid point's ensemble curves and E of its mean curve (seeded by the point's label).
fn point_curves(p: &Point, campaign_hash: &str) -> PointCurves {
    // The curves (strain, interval-mean stress in MPa, smoothed in MPa) and each job's l.
    type Curve = (Vec<f64>, Vec<f64>, Vec<f64>, f64);
    let curves: Vec<Curve> = p
        .jobs
        .iter()
        .map(|(j, st, _)| {
            let (strain, raw, smooth) = stress_curve(&st.series);
            (
                strain,
                raw.iter().map(|s| s * 1e-6).collect(),
                smooth.iter().map(|s| s * 1e-6).collect(),
                l_of(j),
            )
        })
        .collect();
    let pairs = |f: &dyn Fn(&Curve) -> Vec<(f64, f64)>| curves.iter().map(f).collect::<Vec<_>>();
    let plain = pairs(&|(e, s, _, _)| e.iter().copied().zip(s.iter().copied()).collect());
    let per_l = pairs(&|(e, s, _, l)| e.iter().copied().zip(s.iter().map(|v| v / l)).collect());
    let smooth = pairs(&|(e, _, s, _)| e.iter().copied().zip(s.iter().copied()).collect());
    // E of the mean curve over the realizations whose E is defined.
    let grid = StrainWindow::E.grid();
    let on_grid: Vec<Vec<f64>> = curves
        .iter()
        .zip(&p.jobs)
        .filter(|(_, (_, _, m))| m.response.modulus_mpa.is_finite())
        .filter_map(|((e, s, _, _), _)| resample(e, s, &grid))
        .collect();
    let of_mean = mean_curve_interval(
        &on_grid,
        |v| grid_slope(&grid, v).0,
        seed_for(
            campaign_hash,
            &format!("E of the mean curve {}", p.label(&alpha_label)),
        ),
    );
    let l = p.values(&|j, _| l_of(j));
    PointCurves {
        mean: ensemble_curve(&plain),
        mean_per_l: ensemble_curve(&per_l),
        smooth: ensemble_curve(&smooth),
        of_mean,
        on_grid: on_grid.len(),
        per_job: t_interval(&p.values(&|_, m| m.response.modulus_mpa)),
        l_mean: l.iter().sum::<f64>() / l.len() as f64,
    }
}

/// Eq. (19), dimensionless reading (SPEC 8): lambda = (2.22 + 1.29 gamma / K) / sqrt(l)
/// with each job's gamma, K and l, over the point's jobs.
fn prediction19(p: &Point) -> Interval {
    let (a19, b19) = PAPER_EQ19;
    t_interval(&p.values(&|j, _| {
        let (g, k, l) = (j.gamma.unwrap_or(f64::NAN), k_of(j), l_of(j));
        (a19 + b19 * g / k) / l.sqrt()
    }))
}

/// Fig. 10's ordering: at each density, the E difference of every pair of angles whose E
/// is defined in two or more realizations (the extremes when fewer than two qualify).
fn fig10_pairs(points: &[Point]) -> Vec<Fig10Pair> {
    let mut rhos: Vec<f64> = points.iter().map(|p| p.rho).collect();
    rhos.sort_by(f64::total_cmp);
    rhos.dedup();
    let get_e = |_: &JobResult, m: &Measurements| m.response.modulus_mpa;
    let mean_k = |p: &Point| {
        let v = p.values(&|j, _| k_of(j));
        v.iter().sum::<f64>() / v.len() as f64
    };
    let mut out = Vec::new();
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
            out.push(Fig10Pair {
                rho,
                alphas: (hi.alpha_deg, lo.alpha_deg),
                k: (mean_k(hi), mean_k(lo)),
                d: welch_interval(&hi.values(&get_e), &lo.values(&get_e)),
            });
        }
    }
    out
}

/// Fits over the ensembles: (19) and sigma_b against l, each coefficient with the wider of
/// its stratified bootstrap and least-squares intervals.
fn fits(points: &[Point], campaign_hash: &str) -> Vec<EnsembleFit> {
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
    rels.into_iter()
        .map(|(name, xy, paper)| {
            let groups: Vec<Vec<(f64, f64)>> = points
                .iter()
                .map(|p| p.jobs.iter().map(|(j, _, m)| xy(j, m)).collect())
                .collect();
            EnsembleFit {
                name,
                paper,
                fit: fit_interval(&groups, seed_for(campaign_hash, name)),
            }
        })
        .collect()
}

/// Fig. 9a tested: sigma_b against l per cone angle (and over all angles), a straight line
/// and a power law sigma_b = c l^p (fitted as a line in log-log).
fn fig9a(points: &[Point], campaign_hash: &str) -> Vec<Fig9aSet> {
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
                alpha_label(*a),
                points.iter().filter(|p| p.alpha_deg == *a).collect(),
            )
        })
        .collect();
    if alphas.len() > 1 {
        sets.push(("all".into(), points.iter().collect()));
    }
    sets.into_iter()
        .map(|(label, pts)| {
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
            Fig9aSet {
                line: fit_interval(&groups, seed("line")),
                power: fit_interval(&crate::analysis::fit::log_log(&groups), seed("power")),
                grid_points: pts.len(),
                label,
            }
        })
        .collect()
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
