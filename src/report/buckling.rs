//! The buckling part of `campaign report` (issue 27, items 3 and 8): lambda about buckling
//! (the half-wavelength rule on the relaxed turf, before the peak and at strain 0.1, the
//! vertical-tangent rule beside it, paired differences, the ends on the punch, and eq.
//! (19) fitted to each), and where the turf buckles (the local strain per band of relaxed
//! height at every snapshot, the first buckle, the buckled bands and layers by strain 0.1,
//! their spacing against lambda; CSVs, heat maps per job and per grid point, turf figures
//! coloured by local strain). Definitions: `analysis::measure`, `analysis::buckling`,
//! docs/compression.md. Intervals: Student-t for means and paired differences, the wider of
//! bootstrap and least squares for fits (the report's convention).

use std::collections::BTreeMap;
use std::fmt::Write as _;

use super::JobResult;
use super::common::{PAPER_EQ19, table_head};
use super::compression::{Point, k_of, l_of, num};
use super::csv::fit_row as fit_csv_row;
use crate::analysis::buckling::{
    BAND_UM, BUCKLE_FACTOR, BUCKLE_MIN_STRAIN, BUCKLED_BY, Buckling, Profile,
};
use crate::analysis::ensemble::{fit_interval, seed_for, t_interval};
use crate::analysis::measure::{Measurements, VERTICAL_TANGENT, WavelengthRule};
use crate::io::figures::{heat_map, local_strain_heat_map, local_strain_turf};

/// The lambdas compared: (label, instant, rule).
const LAMBDAS: [(&str, &str, WavelengthRule); 5] = [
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

/// "lambda about buckling": per grid point the lambdas with paired differences and the
/// ends on the punch, `lambda_jobs.csv`, and (19) fitted to each lambda (rows in `fcsv`).
pub(super) fn write_lambda(
    md: &mut String,
    files: &mut BTreeMap<String, String>,
    fcsv: &mut String,
    points: &[Point],
    campaign_hash: &str,
    alpha: &dyn Fn(f64) -> String,
) {
    lambda_table(md, points, alpha);
    files.insert("lambda_jobs.csv".into(), lambda_jobs_csv(points));
    lambda_fits(md, fcsv, points, campaign_hash);
}

/// The lambda table: per grid point the lambdas (um) by rule and instant, their paired
/// differences and the ends on the punch.
fn lambda_table(md: &mut String, points: &[Point], alpha: &dyn Fn(f64) -> String) {
    let _ = writeln!(md, "\n### lambda about buckling\n");
    let _ = writeln!(
        md,
        "lambda = 2 x the turf mean of the per-tube half-wavelength (um). First minimum: the paper's rule, the distance below the punch face of the first (from the top) local minimum of |t_xy| / |t| (the reported lambda). Vertical tangent: the paper's other wording, the first point below the punch with |t_xy| / |t| <= {VERTICAL_TANGENT} (within 5.7 deg of vertical) after the tangent has first tilted past it. Relaxed turf: the same rules before compression, below the punch face at first contact (the strain origin). Before the peak: the last strain snapshot below the first peak. Paired differences are per job (the same turf), then averaged. Ends on the punch: the fraction of the tube ends held or stuck on the punch at the sample nearest the first peak and nearest strain 0.1. Each cell: mean [95 % Student-t interval of the mean] (sd, n realizations).\n"
    );
    table_head(
        md,
        "| grid point | lambda relaxed (um) | before the peak (um) | at strain 0.1 (um) | 0.1 - relaxed, paired (um) | vertical tangent relaxed (um) | vertical tangent at 0.1 (um) | its 0.1 - relaxed (um) | ends on the punch at the first peak (1) | at strain 0.1 (1) |",
    );
    let fm = WavelengthRule::FirstMinimum;
    let vt = WavelengthRule::VerticalTangent;
    for p in points {
        let v = |f: &dyn Fn(&Measurements) -> f64| t_interval(&p.values(&|_, m| f(m))).fmt(3);
        let _ = writeln!(
            md,
            "| {} | {} | {} | {} | {} | {} | {} | {} | {} | {} |",
            p.label(alpha),
            v(&|m| lam(m, "relaxed", fm)),
            v(&|m| lam(m, "before_peak", fm)),
            v(&|m| lam(m, "strain_0.1", fm)),
            v(&|m| lam(m, "strain_0.1", fm) - lam(m, "relaxed", fm)),
            v(&|m| lam(m, "relaxed", vt)),
            v(&|m| lam(m, "strain_0.1", vt)),
            v(&|m| lam(m, "strain_0.1", vt) - lam(m, "relaxed", vt)),
            v(&|m| m.stuck_fraction_peak),
            v(&|m| m.stuck_fraction_0_1),
        );
    }
}

/// `lambda_jobs.csv`: per job every lambda of [`LAMBDAS`] (um, with its tube count) and
/// the ends on the punch.
fn lambda_jobs_csv(points: &[Point]) -> String {
    let mut csv = String::from("job,rho_s_per_um2,alpha_deg,realization");
    for (_, inst, rule) in LAMBDAS {
        let _ = write!(
            csv,
            ",lambda_{}_{inst}_um,tubes_{}_{inst}",
            rule.name(),
            rule.name()
        );
    }
    csv.push_str(",stuck_fraction_first_peak,stuck_fraction_strain_0.1\n");
    for p in points {
        for (j, _, m) in &p.jobs {
            let _ = write!(
                csv,
                "{},{},{},{}",
                j.id, j.params.seed_density_per_um2, j.params.cone_angle_deg, j.params.realization
            );
            for (_, inst, rule) in LAMBDAS {
                let w = m.wavelength_at(inst, rule);
                let _ = write!(
                    csv,
                    ",{:.6e},{}",
                    w.map_or(f64::NAN, |w| w.mean_um),
                    w.map_or(0, |w| w.tubes)
                );
            }
            let _ = writeln!(
                csv,
                ",{:.6e},{:.6e}",
                m.stuck_fraction_peak, m.stuck_fraction_0_1
            );
        }
    }
    csv
}

/// (19) fitted to each lambda of [`LAMBDAS`] (rows in `fcsv`), with whether the paper's
/// coefficients lie in the intervals.
fn lambda_fits(md: &mut String, fcsv: &mut String, points: &[Point], campaign_hash: &str) {
    let _ = writeln!(
        md,
        "\n(19) fitted to each lambda, in the dimensionless reading lambda sqrt(l) = a + b gamma / K (gamma, K, l of the relaxed turf, as the paper's Fig. 13). Coefficient [95 % interval: the wider of the stratified bootstrap over realizations and the least-squares interval]; the paper's a = {}, b = {}. \"Paper inside\": whether the paper's coefficient lies in our interval (\"-\" with fewer than three points, which fix the line without an interval).\n",
        PAPER_EQ19.0, PAPER_EQ19.1
    );
    table_head(
        md,
        "| lambda | a | b | R^2 | points | paper a inside | paper b inside |",
    );
    let (mut agree, mut fitted) = (Vec::new(), 0);
    for (label, inst, rule) in LAMBDAS {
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
        match fit_interval(&groups, seed_for(campaign_hash, &name)) {
            Some(fi) => {
                let ((a, _), (b, _)) = (fi.a_reported(), fi.b_reported());
                // Two points fix a line exactly: no interval (the bootstrap's is a point).
                let inside = |iv: &crate::analysis::ensemble::Interval, v: f64| {
                    if iv.lo.is_nan() || fi.fit.n < 3 {
                        "-"
                    } else if iv.lo <= v && v <= iv.hi {
                        "yes"
                    } else {
                        "no"
                    }
                };
                let (ia, ib) = (inside(&a, PAPER_EQ19.0), inside(&b, PAPER_EQ19.1));
                if ia != "-" {
                    fitted += 1;
                }
                if ia == "yes" && ib == "yes" {
                    agree.push(label);
                }
                let _ = writeln!(
                    md,
                    "| {label} | {} | {} | {} | {} | {ia} | {ib} |",
                    a.fmt(3),
                    b.fmt(3),
                    num(fi.fit.r2, 3),
                    fi.fit.n
                );
                fit_csv_row(
                    fcsv,
                    &format!("\"{name}\""),
                    [PAPER_EQ19.0.to_string(), PAPER_EQ19.1.to_string()],
                    &fi,
                );
            }
            None => {
                let _ = writeln!(md, "| {label} | - | - | - | - | - | - |");
            }
        }
    }
    let _ = writeln!(
        md,
        "\nThe paper reads lambda at strain 0.1 against the relaxed turf's gamma / K (Fig. 13). Fits whose intervals hold both of the paper's coefficients: {}.{} Where the relaxed turf's lambda fits (19) as well as lambda at strain 0.1, and the paired difference above is small beside lambda, (19) describes the relaxed turf's tortuosity rather than the buckling wave.",
        if agree.is_empty() {
            "none".to_string()
        } else {
            agree.join("; ")
        },
        if fitted > 1 && agree.len() == fitted {
            " Every fit with an interval holds them: at these intervals the fits do not tell the definitions apart, and the paired differences decide."
        } else {
            ""
        }
    );
}

/// The strain-energy events by strain 0.1, `strain (new bands)`, or "none".
fn events_cell(b: &Buckling) -> String {
    let v: Vec<String> = b
        .energy_events
        .iter()
        .filter(|e| e.strain <= BUCKLED_BY)
        .map(|e| format!("{:.3} ({})", e.strain, e.new_bands))
        .collect();
    if v.is_empty() {
        "none".into()
    } else {
        v.join(", ")
    }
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

/// A relaxed-height band range, `lo-hi` um.
fn band_range(b: &crate::analysis::buckling::BuckledBand) -> String {
    format!("{:.2}-{:.2}", b.range_um.0, b.range_um.1)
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

/// A file-name tag of a grid point: `rho50_alpha60`.
fn point_tag(p: &Point) -> String {
    format!("rho{}_alpha{}", p.rho, p.alpha_deg)
        .replace('.', "p")
        .replace('-', "m")
}

/// "Where the turf buckles": per job and per grid point, `local_strain.csv`,
/// `buckling_jobs.csv`, heat maps and turf figures coloured by local strain.
pub(super) fn write_buckling(
    md: &mut String,
    files: &mut BTreeMap<String, String>,
    points: &[Point],
    alpha: &dyn Fn(f64) -> String,
) {
    let _ = writeln!(md, "\n### Where the turf buckles\n");
    let _ = writeln!(
        md,
        "The relaxed turf is cut into round(H / {BAND_UM} um) equal bands of relaxed height (H: lowest base to highest tube end). Local compressive strain of a band: 1 - (sum of the current vertical rises of its material) / (sum of its relaxed vertical rises), summed over every tube (each tube sampled at 8 points per element; a segment belongs to the band of its relaxed mid-height). A band is buckled at a snapshot when its local strain is >= max({BUCKLE_MIN_STRAIN}, {BUCKLE_FACTOR} m), m the snapshot's mean local strain (weighted by the bands' relaxed extents: the tubes' mean shortening); it forms at the first snapshot where it is. First buckle: the band that forms first (the most strained of those forming at one snapshot); strain resolution: the snapshot interval. Bands by {BUCKLED_BY}: formed at a snapshot of strain <= {BUCKLED_BY}; adjacent buckled bands are one layer; spacing: the mean distance between consecutive layer centres (relaxed height, um), over lambda (first minimum at strain 0.1). Profiles at every snapshot: `local_strain.csv`; heat maps `fig_local_strain_*.svg`; turfs coloured by local strain at strain 0.1 (first realization of each grid point, one periodic cell; `turfsim scene plot --tile 3` draws 3 x 3) `fig_turf_local_strain_*.svg`. Definitions: docs/compression.md.\n"
    );
    table_head(
        md,
        "| job | rho_S | alpha | bands (n x um) | first buckle: strain | band (um) | its local strain | bands by 0.1 | layers | layer heights (um) | spacing (um) | spacing / lambda | energy events by 0.1: strain (new bands) |",
    );
    let mut csv = String::from(
        "job,rho_s_per_um2,alpha_deg,realization,snapshot,nominal_strain,band,z_lo_um,z_hi_um,local_strain,relaxed_extent_um\n",
    );
    let mut jcsv = String::from(
        "job,rho_s_per_um2,alpha_deg,realization,bands,band_height_um,first_buckle_strain,first_buckle_z_lo_um,first_buckle_z_hi_um,first_buckle_local_strain,bands_by_0.1,layers_by_0.1,layer_heights_um,layer_spacing_um,lambda_um,spacing_over_lambda,formed,energy_events\n",
    );
    for p in points {
        for (j, _, m) in &p.jobs {
            let Some(b) = &m.buckling else { continue };
            buckling_job_row(md, j, m, b, alpha);
            local_strain_rows(&mut csv, j, b);
            buckling_jobs_csv_row(&mut jcsv, j, m, b);
            files.insert(
                format!("fig_local_strain_job_{}.svg", &j.id[..12]),
                local_strain_heat_map(
                    &format!(
                        "job {}: local strain per band of relaxed height (rings: a band first buckled)",
                        &j.id[..12]
                    ),
                    b,
                ),
            );
        }
    }
    files.insert("local_strain.csv".into(), csv);
    files.insert("buckling_jobs.csv".into(), jcsv);

    point_buckling_table(md, files, points, alpha);
}

/// A job's row of the "where the turf buckles" table.
fn buckling_job_row(
    md: &mut String,
    j: &JobResult,
    m: &Measurements,
    b: &Buckling,
    alpha: &dyn Fn(f64) -> String,
) {
    let pr = &j.params;
    let first = b.first;
    let _ = writeln!(
        md,
        "| `{}` | {} | {} | {} x {:.2} | {} | {} | {} | {} | {} | {} | {} | {} | {} |",
        &j.id[..12],
        pr.seed_density_per_um2,
        alpha(pr.cone_angle_deg),
        b.bands.n,
        b.bands.height_um,
        first.map_or("-".into(), |f| format!("{:.4}", f.formed_at_strain)),
        first.as_ref().map_or("-".into(), band_range),
        first.map_or("-".into(), |f| format!("{:.3}", f.local_strain)),
        b.bands_by_0_1,
        b.layers_by_0_1,
        b.layer_heights_text(2, ", "),
        num(b.layer_spacing_um, 2),
        num(b.layer_spacing_um / m.wavelength_um, 2),
        events_cell(b)
    );
}

/// A job's rows of `local_strain.csv`: every band (um) at every snapshot.
fn local_strain_rows(csv: &mut String, j: &JobResult, b: &Buckling) {
    let pr = &j.params;
    for pf in &b.profiles {
        for (k, (e, d0)) in pf.local.iter().zip(&pf.relaxed_extent_um).enumerate() {
            let (lo, hi) = b.bands.range(k);
            let _ = writeln!(
                csv,
                "{},{},{},{},{},{:.6},{k},{lo:.4},{hi:.4},{e:.6e},{d0:.6e}",
                j.id,
                pr.seed_density_per_um2,
                pr.cone_angle_deg,
                pr.realization,
                pf.label,
                pf.strain
            );
        }
    }
}

/// A job's row of `buckling_jobs.csv`.
fn buckling_jobs_csv_row(jcsv: &mut String, j: &JobResult, m: &Measurements, b: &Buckling) {
    let pr = &j.params;
    let first = b.first;
    let _ = writeln!(
        jcsv,
        "{},{},{},{},{},{:.6e},{:.6e},{:.6e},{:.6e},{:.6e},{},{},\"{}\",{:.6e},{:.6e},{:.6e},\"{}\",\"{}\"",
        j.id,
        pr.seed_density_per_um2,
        pr.cone_angle_deg,
        pr.realization,
        b.bands.n,
        b.bands.height_um,
        first.map_or(f64::NAN, |f| f.formed_at_strain),
        first.map_or(f64::NAN, |f| f.range_um.0),
        first.map_or(f64::NAN, |f| f.range_um.1),
        first.map_or(f64::NAN, |f| f.local_strain),
        b.bands_by_0_1,
        b.layers_by_0_1,
        b.layer_heights_text(4, " "),
        b.layer_spacing_um,
        m.wavelength_um,
        b.layer_spacing_um / m.wavelength_um,
        b.formed
            .iter()
            .map(|f| format!("{}@{:.4}", f.band, f.formed_at_strain))
            .collect::<Vec<_>>()
            .join(" "),
        b.energy_events
            .iter()
            .map(|e| format!("{:.4}:{:.4e}aJ:{}", e.strain, e.drop_aj, e.new_bands))
            .collect::<Vec<_>>()
            .join(" ")
    );
}

/// The per-grid-point ensembles of the buckling measures, and each point's figures.
fn point_buckling_table(
    md: &mut String,
    files: &mut BTreeMap<String, String>,
    points: &[Point],
    alpha: &dyn Fn(f64) -> String,
) {
    let _ = writeln!(
        md,
        "\nPer grid point: mean [95 % Student-t interval of the mean] (sd, n realizations; a job without a buckled band enters the counts as 0 and no strain or height). First buckle height: relaxed mid-height of its band; over H: as a fraction of the relaxed turf height. Strain-energy events (the paper's \"main peaks of strain energy\", Fig. 7-8): from strain 0.005 on, a running maximum of the interval-mean bending energy followed by a fall of {} % of its largest rise since contact up to strain 0.1; an event is followed by a new band when a band forms at the first snapshot at or after it; the last two columns count over all realizations, up to strain 0.1.\n",
        crate::analysis::buckling::ENERGY_DROP * 100.0
    );
    table_head(
        md,
        "| grid point | first buckle strain (1) | first buckle height (um) | its height / H (1) | bands by 0.1 | layers by 0.1 | layer spacing (um) | spacing / lambda (1) | jobs with a buckle | energy events followed by a new band | snapshots with new bands preceded by an event |",
    );
    for p in points {
        let bk = |f: &dyn Fn(&Buckling, &Measurements) -> f64| {
            t_interval(&p.values(&|_, m| m.buckling.as_ref().map_or(f64::NAN, |b| f(b, m))))
        };
        let with = p
            .jobs
            .iter()
            .filter(|(_, _, m)| m.buckling.as_ref().is_some_and(|b| b.first.is_some()))
            .count();
        let (ev, ev_lined, form, form_lined) = line_up(p);
        let _ = writeln!(
            md,
            "| {} | {} | {} | {} | {} | {} | {} | {} | {with} of {} | {ev_lined} of {ev} | {form_lined} of {form} |",
            p.label(alpha),
            bk(&|b, _| b.first.map_or(f64::NAN, |f| f.formed_at_strain)).fmt(4),
            bk(&|b, _| first_height(b)).fmt(2),
            bk(&|b, _| first_height(b) / turf_height(b)).fmt(3),
            bk(&|b, _| b.bands_by_0_1 as f64).fmt(2),
            bk(&|b, _| b.layers_by_0_1 as f64).fmt(2),
            bk(&|b, _| b.layer_spacing_um).fmt(2),
            bk(&|b, m| b.layer_spacing_um / m.wavelength_um).fmt(2),
            p.jobs.len()
        );
        point_figures(files, p, alpha);
    }
}

/// The heat map of a grid point (the mean local strain over its realizations at each
/// snapshot index and band, where every realization has it) and its first realization's
/// turf at strain 0.1 coloured by local strain.
fn point_figures(files: &mut BTreeMap<String, String>, p: &Point, alpha: &dyn Fn(f64) -> String) {
    let recs: Vec<&Buckling> = p
        .jobs
        .iter()
        .filter_map(|(_, _, m)| m.buckling.as_ref())
        .collect();
    let Some(b0) = recs.first() else { return };
    // Profiles and bands the realizations share (the turfs' heights round to the same
    // number of bands as a rule; the fewest otherwise).
    let np = recs.iter().map(|b| b.profiles.len()).min().unwrap_or(0);
    let nb = recs.iter().map(|b| b.bands.n).min().unwrap_or(0);
    if np == 0 || nb == 0 {
        return;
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
    let tag = point_tag(p);
    files.insert(
        format!("fig_local_strain_{tag}.svg"),
        heat_map(
            &format!(
                "{}: mean local strain per band over {} realizations",
                p.label(alpha),
                recs.len()
            ),
            &bands,
            &strains,
            values,
            &[],
        ),
    );
    // The first realization's turf at strain 0.1 coloured by local strain.
    let (j, st, m) = p.jobs[0];
    let Some(b) = &m.buckling else {
        return;
    };
    let Some(relaxed) = st.snapshots.iter().find(|(l, _)| l == "relaxed") else {
        return;
    };
    let Some(pf): Option<&Profile> = b.at(BUCKLED_BY) else {
        return;
    };
    let scene = st
        .snapshots
        .iter()
        .find(|(l, _)| *l == pf.label)
        .map_or(&st.scene, |(_, s)| s);
    files.insert(
        format!("fig_turf_local_strain_{tag}.svg"),
        local_strain_turf(
            &format!(
                "job {} ({}) at nominal strain {:.3}, coloured by local strain, one cell",
                &j.id[..12],
                p.label(alpha),
                pf.strain
            ),
            scene,
            &relaxed.1,
            &b.bands,
            pf,
            1,
        ),
    );
}
