//! The buckling part of `campaign report` (issue 27, items 3 and 8): lambda about buckling
//! (the half-wavelength rule on the relaxed turf, before the peak and at strain 0.1, the
//! vertical-tangent rule beside it, paired differences, the ends on the punch, and eq.
//! (19) fitted to each), and where the turf buckles (the local strain per band of relaxed
//! height at every snapshot, the first buckle, the buckled bands and layers by strain 0.1,
//! their spacing against lambda; CSVs, heat maps per job and per grid point, turf figures
//! coloured by local strain). Definitions: `analysis::measure`, `analysis::buckling`,
//! docs/compression.md. Intervals: Student-t for means and paired differences, the wider of
//! bootstrap and least squares for fits (the report's convention).
//!
//! This module computes ([`BucklingData`], part of `compression::CompressionData`); the
//! writers (`markdown`, `csv`, `svg`) format it with the per-job buckling records.

use super::JobResult;
use super::common::{PAPER_EQ19, Point, k_of, l_of};
use crate::analysis::buckling::{BUCKLED_BY, Bands, Buckling, Profile};
use crate::analysis::ensemble::{FitInterval, Interval, fit_interval, seed_for, t_interval};
use crate::analysis::measure::{Measurements, WavelengthRule};
use crate::model::Scene;

/// The lambdas compared: (label, instant, rule).
pub(super) const LAMBDAS: [(&str, &str, WavelengthRule); 5] = [
    (
        "first minimum at strain 0.1 (reported lambda)",
        "strain_0.1",
        WavelengthRule::FirstMinimum,
    ),
    (
        "first minimum, relaxed turf",
        "relaxed",
        WavelengthRule::FirstMinimum,
    ),
    (
        "first minimum, before the first peak",
        "before_peak",
        WavelengthRule::FirstMinimum,
    ),
    (
        "vertical tangent at strain 0.1",
        "strain_0.1",
        WavelengthRule::VerticalTangent,
    ),
    (
        "vertical tangent, relaxed turf",
        "relaxed",
        WavelengthRule::VerticalTangent,
    ),
];

/// The turf-mean lambda of `instant` by `rule`, um (NaN where not measured).
fn lam(m: &Measurements, instant: &str, rule: WavelengthRule) -> f64 {
    m.wavelength_at(instant, rule)
        .map_or(f64::NAN, |w| w.mean_um)
}

/// (19) fitted to one lambda of [`LAMBDAS`].
pub(super) struct LambdaFit {
    /// The lambda's label.
    pub(super) label: &'static str,
    /// The fit's name (its seed and its row in `fits.csv`).
    pub(super) name: String,
    pub(super) fit: Option<FitInterval>,
    /// Whether the paper's a and b lie in our intervals: `yes`, `no`, or `-` without an
    /// interval (fewer than three points fix the line exactly).
    pub(super) inside: (&'static str, &'static str),
}

/// A grid point's mean local strain per band at each snapshot, over its realizations.
pub(super) struct HeatMapData {
    /// The bands the realizations share (mean height and base).
    pub(super) bands: Bands,
    /// The mean nominal strain of each snapshot index.
    pub(super) strains: Vec<f64>,
    /// `values[i][k]`: snapshot index i, band k.
    pub(super) values: Vec<Vec<f64>>,
    /// The realizations averaged.
    pub(super) realizations: usize,
}

/// The first realization's turf at the snapshot of strain 0.1, for its figure.
pub(super) struct TurfAt<'a> {
    pub(super) job: &'a JobResult,
    /// The turf at that snapshot, and relaxed.
    pub(super) scene: &'a Scene,
    pub(super) relaxed: &'a Scene,
    pub(super) bands: &'a Bands,
    pub(super) profile: &'a Profile,
}

/// One grid point's buckling measures over its realizations.
pub(super) struct PointBuckling<'a> {
    /// First buckle strain, its height (um), height / H, bands and layers by 0.1, layer
    /// spacing (um), spacing / lambda: mean [95 % Student-t interval].
    pub(super) intervals: [Interval; 7],
    /// Realizations with a buckle.
    pub(super) with_buckle: usize,
    /// [`line_up`] of the point.
    pub(super) line_up: (usize, usize, usize, usize),
    /// Its heat map (None without buckling records that share bands and snapshots).
    pub(super) heat: Option<HeatMapData>,
    /// Its first realization's turf (None without one at strain 0.1).
    pub(super) turf: Option<TurfAt<'a>>,
}

/// The buckling part computed.
pub(super) struct BucklingData<'a> {
    /// Per grid point: lambda relaxed, before the peak, at 0.1, 0.1 - relaxed (paired),
    /// the vertical tangent's relaxed, at 0.1 and its difference (um), the ends on the
    /// punch at the first peak and at 0.1 (1).
    pub(super) lambdas: Vec<[Interval; 9]>,
    /// (19) fitted to each lambda.
    pub(super) fits: Vec<LambdaFit>,
    /// Per grid point.
    pub(super) points: Vec<PointBuckling<'a>>,
}

impl<'a> BucklingData<'a> {
    /// Compute the part of the grid points `points`; bootstrap seeds from `campaign_hash`.
    pub(super) fn of(points: &[Point<'a>], campaign_hash: &str) -> BucklingData<'a> {
        let fm = WavelengthRule::FirstMinimum;
        let vt = WavelengthRule::VerticalTangent;
        let lambdas = points
            .iter()
            .map(|p| {
                let v = |f: &dyn Fn(&Measurements) -> f64| t_interval(&p.values(&|_, m| f(m)));
                [
                    v(&|m| lam(m, "relaxed", fm)),
                    v(&|m| lam(m, "before_peak", fm)),
                    v(&|m| lam(m, "strain_0.1", fm)),
                    v(&|m| lam(m, "strain_0.1", fm) - lam(m, "relaxed", fm)),
                    v(&|m| lam(m, "relaxed", vt)),
                    v(&|m| lam(m, "strain_0.1", vt)),
                    v(&|m| lam(m, "strain_0.1", vt) - lam(m, "relaxed", vt)),
                    v(&|m| m.stuck_fraction_peak),
                    v(&|m| m.stuck_fraction_0_1),
                ]
            })
            .collect();
        BucklingData {
            lambdas,
            fits: lambda_fits(points, campaign_hash),
            points: points.iter().map(point_buckling).collect(),
        }
    }
}

/// (19) fitted to each lambda of [`LAMBDAS`], with whether the paper's coefficients lie in
/// the intervals.
fn lambda_fits(points: &[Point], campaign_hash: &str) -> Vec<LambdaFit> {
    LAMBDAS
        .iter()
        .map(|&(label, inst, rule)| {
            let groups: Vec<Vec<(f64, f64)>> = points
                .iter()
                .map(|p| {
                    p.jobs
                        .iter()
                        .map(|(j, _, m)| {
                            (
                                j.gamma.unwrap_or(f64::NAN) / k_of(j),
                                lam(m, inst, rule) * l_of(j).sqrt(),
                            )
                        })
                        .collect()
                })
                .collect();
            let name = format!("lambda sqrt(l) = a + b gamma / K, lambda {label}");
            let fit = fit_interval(&groups, seed_for(campaign_hash, &name));
            let inside = fit.as_ref().map_or(("-", "-"), |fi| {
                let ((a, _), (b, _)) = (fi.a_reported(), fi.b_reported());
                // Two points fix a line exactly: no interval (the bootstrap's is a point).
                let inside = |iv: &Interval, v: f64| {
                    if iv.lo.is_nan() || fi.fit.n < 3 {
                        "-"
                    } else if iv.lo <= v && v <= iv.hi {
                        "yes"
                    } else {
                        "no"
                    }
                };
                (inside(&a, PAPER_EQ19.0), inside(&b, PAPER_EQ19.1))
            });
            LambdaFit {
                label,
                name,
                fit,
                inside,
            }
        })
        .collect()
}

/// Over the realizations of a grid point: (strain-energy events by 0.1, of them followed
/// by a new band at the next snapshot, snapshots by 0.1 where bands formed, of them
/// preceded by an event since the previous snapshot).
fn line_up(p: &Point) -> (usize, usize, usize, usize) {
    let (mut ev, mut ev_lined, mut form, mut form_lined) = (0, 0, 0, 0);
    for (_, _, m) in &p.jobs {
        let Some(b) = &m.buckling else { continue };
        let events: Vec<_> = b
            .energy_events
            .iter()
            .filter(|e| e.strain <= BUCKLED_BY)
            .collect();
        ev += events.len();
        ev_lined += events.iter().filter(|e| e.new_bands > 0).count();
        let mut prev = 0.0;
        for pf in &b.profiles {
            if pf.strain > BUCKLED_BY + 1e-9 {
                break;
            }
            if b.formed.iter().any(|f| f.formed_at_strain == pf.strain) {
                form += 1;
                if b.energy_events
                    .iter()
                    .any(|e| e.strain > prev && e.strain <= pf.strain)
                {
                    form_lined += 1;
                }
            }
            prev = pf.strain;
        }
    }
    (ev, ev_lined, form, form_lined)
}

/// The relaxed mid-height of the first buckle, um (NaN without one).
fn first_height(b: &Buckling) -> f64 {
    b.first
        .map_or(f64::NAN, |f| 0.5 * (f.range_um.0 + f.range_um.1))
}

/// The relaxed turf height of a buckling record, um.
fn turf_height(b: &Buckling) -> f64 {
    b.bands.height_um * b.bands.n as f64
}

/// A grid point's buckling measures, heat map and first turf.
fn point_buckling<'a>(p: &Point<'a>) -> PointBuckling<'a> {
    let bk = |f: &dyn Fn(&Buckling, &Measurements) -> f64| {
        t_interval(&p.values(&|_, m| m.buckling.as_ref().map_or(f64::NAN, |b| f(b, m))))
    };
    let heat = heat_map_data(p);
    PointBuckling {
        intervals: [
            bk(&|b, _| b.first.map_or(f64::NAN, |f| f.formed_at_strain)),
            bk(&|b, _| first_height(b)),
            bk(&|b, _| first_height(b) / turf_height(b)),
            bk(&|b, _| b.bands_by_0_1 as f64),
            bk(&|b, _| b.layers_by_0_1 as f64),
            bk(&|b, _| b.layer_spacing_um),
            bk(&|b, m| b.layer_spacing_um / m.wavelength_um),
        ],
        with_buckle: p
            .jobs
            .iter()
            .filter(|(_, _, m)| m.buckling.as_ref().is_some_and(|b| b.first.is_some()))
            .count(),
        line_up: line_up(p),
        // As the figures always were: no turf figure where the point has no heat map.
        turf: heat.as_ref().and_then(|_| turf_at(p)),
        heat,
    }
}

/// The mean local strain over a grid point's realizations at each snapshot index and
/// band, where every realization has it (the turfs' heights round to the same number of
/// bands as a rule; the fewest otherwise).
fn heat_map_data(p: &Point) -> Option<HeatMapData> {
    let recs: Vec<&Buckling> = p
        .jobs
        .iter()
        .filter_map(|(_, _, m)| m.buckling.as_ref())
        .collect();
    let b0 = recs.first()?;
    let np = recs.iter().map(|b| b.profiles.len()).min().unwrap_or(0);
    let nb = recs.iter().map(|b| b.bands.n).min().unwrap_or(0);
    if np == 0 || nb == 0 {
        return None;
    }
    let mean_of =
        |f: &dyn Fn(&Buckling) -> f64| recs.iter().map(|b| f(b)).sum::<f64>() / recs.len() as f64;
    let strains: Vec<f64> = (0..np)
        .map(|i| mean_of(&|b| b.profiles[i].strain))
        .collect();
    let values: Vec<Vec<f64>> = (0..np)
        .map(|i| {
            (0..nb)
                .map(|k| mean_of(&|b| b.profiles[i].local[k]))
                .collect()
        })
        .collect();
    let mut bands = b0.bands.clone();
    bands.n = nb;
    bands.height_um = mean_of(&|b| b.bands.height_um);
    bands.z_lo_um = mean_of(&|b| b.bands.z_lo_um);
    Some(HeatMapData {
        bands,
        strains,
        values,
        realizations: recs.len(),
    })
}

/// The first realization's turf at the snapshot of strain 0.1 (with its relaxed turf and
/// profile), where it has one.
fn turf_at<'a>(p: &Point<'a>) -> Option<TurfAt<'a>> {
    let &(job, st, m) = p.jobs.first()?;
    let b = m.buckling.as_ref()?;
    let relaxed = &st.snapshots.iter().find(|(l, _)| l == "relaxed")?.1;
    let profile: &Profile = b.at(BUCKLED_BY)?;
    let scene = st
        .snapshots
        .iter()
        .find(|(l, _)| *l == profile.label)
        .map_or(&st.scene, |(_, s)| s);
    Some(TurfAt {
        job,
        scene,
        relaxed,
        bands: &b.bands,
        profile,
    })
}
