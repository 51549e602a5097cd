//! The SVG writer of the report's head and paper figures, from [`ReportData`]'s parts (the
//! plots are drawn by `io::svg` and `io::figures`): Table 1 against rho_S, Fig. 6 with the
//! fits (18), and the per-job compression figures (stress-strain curves, sigma_b against
//! l, the wavelength fit (19)) with the first compressed job's rose plots, turf and
//! energies, the compression's ensemble figures ([`CompressionData`]: stress-strain
//! bands, also over l, sigma_b against l, E and the stress ratios beside the paper's
//! ranges) and the buckling figures (local-strain heat maps per job and per grid point,
//! turfs coloured by local strain).
//!
//! [`ReportData`]: super::data::ReportData

use std::collections::BTreeMap;

use super::common::{PAPER_EQ19, alpha_label};
use super::compression::{
    Compressed, CompressionData, PAPER_E_MPA, PAPER_SIGMA_OVER_E, PAPER_TABLE2_RHO, Point, k_of,
    l_of, quantity_row,
};
use super::data::{Fits18, Table1, fit_line_finite};
use crate::analysis::ensemble::{Interval, t_interval};
use crate::analysis::measure::SIGMA_B_STRAIN;
use crate::io::figures::{
    energies_plot, heat_map, local_strain_heat_map, local_strain_turf, side_view,
};
use crate::io::svg::{Plot, Series, Style, rose, turf_picture};

/// The lines a + b x over the x range of `x`: ours (least squares, solid) and the paper's
/// (dashed, labelled `paper` + `eq`), each where there is one.
fn fit_lines(
    x: &[f64],
    ours: Option<(f64, f64)>,
    paper: Option<(f64, f64)>,
    eq: &str,
) -> Vec<Series> {
    let (lo, hi) = x
        .iter()
        .filter(|v| v.is_finite())
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(p, q), &v| {
            (p.min(v), q.max(v))
        });
    if !(lo <= hi) {
        return Vec::new();
    }
    let line = |label: String, (a, b): (f64, f64), style, quoted| Series {
        label,
        points: vec![(lo, a + b * lo), (hi, a + b * hi)],
        style,
        quoted,
        ..Default::default()
    };
    let mut out = Vec::new();
    if let Some(ab) = ours {
        out.push(line("least squares".into(), ab, Style::Line, false));
    }
    if let Some(ab) = paper {
        out.push(line(format!("paper {eq}"), ab, Style::Dashed, true));
    }
    out
}

/// Points (x, y) labelled `points`, with our least-squares line and the paper's where
/// given.
fn scatter_with_lines(
    (title, xlabel, ylabel): (&str, &str, &str),
    (points, x, y): (&str, &[f64], &[f64]),
    ours: Option<(f64, f64)>,
    paper: Option<(f64, f64)>,
    eq: &str,
) -> String {
    let mut series = vec![Series {
        label: points.into(),
        points: x.iter().copied().zip(y.iter().copied()).collect(),
        style: Style::Points,
        ..Default::default()
    }];
    series.extend(fit_lines(x, ours, paper, eq));
    Plot {
        title: title.into(),
        xlabel: xlabel.into(),
        ylabel: ylabel.into(),
        series,
        ..Default::default()
    }
    .render()
}

/// Table 1 as two figures, K before and after relaxation against rho_S: per cone angle
/// ours (mean, 95 % Student-t interval over the realizations, as in the table) and the
/// paper's value (open circles) where it has one.
pub(crate) fn table1(files: &mut BTreeMap<String, String>, t: &Table1) {
    // (file, before or after, the cell's interval, the paper's of its (before, after) pair)
    type Panel = (
        &'static str,
        &'static str,
        fn(&super::data::Table1Cell) -> &crate::analysis::ensemble::Interval,
        fn((f64, f64)) -> f64,
    );
    let panels: [Panel; 2] = [
        ("fig_table1_before.svg", "before", |c| &c.before, |p| p.0),
        ("fig_table1_after.svg", "after", |c| &c.after, |p| p.1),
    ];
    for (name, when, k, paper_k) in panels {
        let mut series = Vec::new();
        for (al, row) in t.alphas.iter().zip(&t.cells) {
            series.push(Series {
                label: format!("alpha = {}: ours", alpha_label(*al)),
                points: row.iter().map(|c| (c.rho, k(c).mean)).collect(),
                // One realization has no interval: a bar of zero length at the mean.
                bounds: row
                    .iter()
                    .map(|c| {
                        let iv = k(c);
                        if iv.lo.is_finite() {
                            (iv.lo, iv.hi)
                        } else {
                            (iv.mean, iv.mean)
                        }
                    })
                    .collect(),
                style: Style::ErrorBars,
                ..Default::default()
            });
            let paper: Vec<(f64, f64)> = row
                .iter()
                .filter_map(|c| c.paper.map(|p| (c.rho, paper_k(p))))
                .collect();
            if !paper.is_empty() {
                series.push(Series {
                    label: format!("alpha = {}: paper", alpha_label(*al)),
                    points: paper,
                    style: Style::Hollow,
                    quoted: true,
                    ..Default::default()
                });
            }
        }
        files.insert(
            name.into(),
            Plot {
                title: format!("Table 1: mean curvature K {when} relaxation, ours and the paper's"),
                xlabel: "seed density rho_S (1/um^2)".into(),
                ylabel: format!("K {when} relaxation (1/um)"),
                series,
                ..Default::default()
            }
            .render(),
        );
    }
}

/// Fig. 6: the statistics against the generation parameters, each with our least-squares
/// line and the paper's (18) over the same x range.
pub(crate) fn fig6(files: &mut BTreeMap<String, String>, p: &Fits18) {
    for r in &p.relations {
        let (name, title, xl, yl) = r.figure;
        files.insert(
            name.into(),
            scatter_with_lines(
                (title, xl, yl),
                ("relaxed turfs", &r.x, &r.y),
                r.fit.as_ref().map(|ft| (ft.a, ft.b)),
                Some(r.paper),
                "(18)",
            ),
        );
    }
}

/// Stress-strain curves, sigma_b against l, and the wavelength fit (19), one point per
/// compressed job.
pub(crate) fn compression(files: &mut BTreeMap<String, String>, comp: &[Compressed]) {
    let xs: Vec<f64> = comp
        .iter()
        .map(|(j, _, _)| j.gamma.unwrap_or(f64::NAN) / k_of(j))
        .collect();
    let ys: Vec<f64> = comp
        .iter()
        .map(|(j, _, m)| m.wavelength_um * l_of(j).sqrt())
        .collect();
    let sx: Vec<f64> = comp.iter().map(|(j, _, _)| l_of(j)).collect();
    let sy: Vec<f64> = comp
        .iter()
        .map(|(_, _, m)| m.response.sigma_b_mpa)
        .collect();
    let fsb = fit_line_finite(&sx, &sy);
    let mut curves = Vec::new();
    for (j, st, _) in comp {
        curves.push(Series {
            label: format!(
                "{} rho={} a={}",
                &j.id[..6],
                j.params.seed_density_per_um2,
                alpha_label(j.params.cone_angle_deg)
            ),
            points: st
                .series
                .iter()
                .filter(|s| s.strain_mean > 0.0)
                .map(|s| (s.strain_mean, s.stress_mean * 1e-6))
                .collect(),
            style: Style::Line,
            ..Default::default()
        });
    }
    files.insert(
        "fig_stress_strain.svg".into(),
        Plot {
            title: "interval-mean nominal stress against nominal strain, per job (Fig. 7, 10)"
                .into(),
            xlabel: "nominal strain (1)".into(),
            ylabel: "nominal stress (MPa)".into(),
            series: curves,
            ..Default::default()
        }
        .render(),
    );
    files.insert(
        "fig_sigma_b_vs_l.svg".into(),
        scatter_with_lines(
            (
                "post-buckling stress against line density (Fig. 9a)",
                "line density l (1/um^2)",
                "sigma_b (MPa)",
            ),
            ("jobs", &sx, &sy),
            fsb.map(|ft| (ft.a, ft.b)),
            None,
            "",
        ),
    );
    files.insert(
        "fig_lambda_fit.svg".into(),
        scatter_with_lines(
            (
                "wavelength against gamma / K (Fig. 13)",
                "gamma / K (1)",
                "lambda sqrt(l) (1)",
            ),
            ("jobs", &xs, &ys),
            fit_line_finite(&xs, &ys).map(|ft| (ft.a, ft.b)),
            Some(PAPER_EQ19),
            "(19)",
        ),
    );
}

/// The first compressed job's figures: the rose plots of its binormals, its turf at strain
/// 0.1 and its energies during compression.
pub(crate) fn first_compressed_job(
    files: &mut BTreeMap<String, String>,
    (j0, st0, m0): Compressed,
) {
    for o in &m0.alignment {
        files.insert(
            format!("fig_rose_{}.svg", o.instant),
            rose(
                &format!("binormals, {}: alignment {:.2}", o.instant, o.alignment),
                &o.rose,
            ),
        );
    }
    let at = st0
        .snapshots
        .iter()
        .find(|(l, _)| l.starts_with("strain_0.1"))
        .map_or(&st0.scene, |(_, s)| s);
    files.insert(
        "fig_turf_strain_0.1.svg".into(),
        turf_picture(
            "compressed turf at nominal strain 0.1, 3 x 3 periodic cells (Fig. 8, 12)",
            &side_view(at, 3),
            at.punch.map(|p| p.z),
        ),
    );
    files.insert(
        "fig_energies.svg".into(),
        energies_plot(
            &format!("energies during compression, job {}", &j0.id[..12]),
            &st0.series,
        ),
    );
}

/// The compression's ensemble figures: stress-strain mean and band per grid point (also
/// divided by l), and sigma_b against l with error bars.
pub(crate) fn compression_ensembles(files: &mut BTreeMap<String, String>, d: &CompressionData) {
    let mut bands = Vec::new();
    let mut bands_l = Vec::new();
    for (p, c) in d.points.iter().zip(&d.curves) {
        let mk = |scale: f64| Series {
            label: format!("{} (n = {})", p.label(&alpha_label), p.jobs.len()),
            points: c
                .smooth
                .iter()
                .map(|(e, iv)| (*e, iv.mean / scale))
                .collect(),
            bounds: c
                .smooth
                .iter()
                .map(|(_, iv)| (iv.lo / scale, iv.hi / scale))
                .collect(),
            style: Style::Band,
            quoted: false,
        };
        bands.push(mk(1.0));
        bands_l.push(mk(c.l_mean));
    }
    files.insert(
        "fig_stress_strain_ensemble.svg".into(),
        Plot {
            title: "ensemble mean of the smoothed interval-mean stress, 95 % Student-t band of the mean (Fig. 7, 10)"
                .into(),
            xlabel: "nominal strain (1)".into(),
            ylabel: "nominal stress (MPa)".into(),
            series: bands,
            ..Default::default()
        }
        .render(),
    );
    files.insert(
        "fig_stress_strain_per_l.svg".into(),
        Plot {
            title: "stress divided by the line density l, ensemble mean and 95 % Student-t band (Fig. 10)"
                .into(),
            xlabel: "nominal strain (1)".into(),
            ylabel: "stress / l (MPa um^2)".into(),
            series: bands_l,
            ..Default::default()
        }
        .render(),
    );
    // sigma_b against l: one point per grid point, error bars = 95 % interval of sigma_b.
    let pts: Vec<(f64, Interval)> = d
        .points
        .iter()
        .zip(&d.curves)
        .map(|(p, c)| {
            (
                c.l_mean,
                t_interval(&p.values(&|_, m| m.response.sigma_b_mpa)),
            )
        })
        .collect();
    files.insert(
        "fig_sigma_b_vs_l_ensemble.svg".into(),
        Plot {
            title: format!(
                "post-buckling stress at strain {SIGMA_B_STRAIN} against line density, 95 % Student-t intervals of the mean (Fig. 9a)"
            ),
            xlabel: "line density l (1/um^2)".into(),
            ylabel: "sigma_b (MPa)".into(),
            series: vec![Series {
                label: "grid points".into(),
                points: pts.iter().map(|(l, iv)| (*l, iv.mean)).collect(),
                bounds: pts.iter().map(|(_, iv)| (iv.lo, iv.hi)).collect(),
                style: Style::ErrorBars,
                quoted: false,
            }],
            ..Default::default()
        }
        .render(),
    );
}

/// E, and sigma_b / E and first peak / E, per grid point (95 % intervals, those of the
/// ensemble table) against l, beside the paper's ranges: E = 20-65 MPa at Table 2's
/// density (over the l of our points at that density), sigma / E = 0.04-0.07.
pub(crate) fn paper_ranges(files: &mut BTreeMap<String, String>, d: &CompressionData) {
    let l: Vec<f64> = d.curves.iter().map(|c| c.l_mean).collect();
    let ours = |name: &str, label: &str| {
        let ivs = &quantity_row(&d.rows, name).3;
        Series {
            label: label.into(),
            points: l.iter().zip(ivs).map(|(x, iv)| (*x, iv.mean)).collect(),
            bounds: ivs.iter().map(|iv| (iv.lo, iv.hi)).collect(),
            style: Style::ErrorBars,
            ..Default::default()
        }
    };
    // A quoted range over [lo, hi] of l, widened to be visible where lo = hi.
    let (x_lo, x_hi) = l
        .iter()
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), &v| {
            (a.min(v), b.max(v))
        });
    let pad = 0.02 * (x_hi - x_lo).max(1.0);
    let span = |label: String, (lo, hi): (f64, f64), (a, b): (f64, f64)| Series {
        label,
        points: vec![(a - pad, lo), (b + pad, lo)],
        bounds: vec![(lo, hi), (lo, hi)],
        style: Style::Span,
        quoted: true,
    };
    let mut e = vec![ours("E", "ours (95 % Student-t interval)")];
    let at_table2: Vec<f64> = d
        .points
        .iter()
        .zip(&l)
        .filter(|(p, _)| p.rho == PAPER_TABLE2_RHO)
        .map(|(_, x)| *x)
        .collect();
    if let (Some(a), Some(b)) = (
        at_table2.iter().copied().reduce(f64::min),
        at_table2.iter().copied().reduce(f64::max),
    ) {
        e.push(span(
            format!("paper at rho_S = {PAPER_TABLE2_RHO} (Tab. 2)"),
            PAPER_E_MPA,
            (a, b),
        ));
    }
    files.insert(
        "fig_modulus_vs_l.svg".into(),
        Plot {
            title: "initial modulus E against line density, beside the paper's".into(),
            xlabel: "line density l (1/um^2)".into(),
            ylabel: "E (MPa)".into(),
            series: e,
            ..Default::default()
        }
        .render(),
    );
    files.insert(
        "fig_sigma_b_over_E.svg".into(),
        Plot {
            title: "sigma_b / E and first peak / E against line density, beside the paper's".into(),
            xlabel: "line density l (1/um^2)".into(),
            ylabel: "stress / E (1)".into(),
            series: vec![
                ours("sigma_b / E", "sigma_b / E (95 % Student-t interval)"),
                ours("first peak / E", "first peak / E (95 % Student-t interval)"),
                span(
                    "paper sigma / E (Sec. 4.2.1)".into(),
                    PAPER_SIGMA_OVER_E,
                    (x_lo, x_hi),
                ),
            ],
            ..Default::default()
        }
        .render(),
    );
}

/// A file-name tag of a grid point: `rho50_alpha60`.
fn point_tag(p: &Point) -> String {
    format!("rho{}_alpha{}", p.rho, p.alpha_deg)
        .replace('.', "p")
        .replace('-', "m")
}

/// The buckling figures: the local strain per band against nominal strain of every job
/// with a buckling record and of every grid point (mean over its realizations), and each
/// grid point's first realization at strain 0.1 coloured by local strain.
pub(crate) fn buckling(files: &mut BTreeMap<String, String>, d: &CompressionData) {
    for (j, _, m) in d.points.iter().flat_map(|p| &p.jobs) {
        let Some(b) = &m.buckling else { continue };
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
    for (p, q) in d.points.iter().zip(&d.buckling.points) {
        let tag = point_tag(p);
        if let Some(h) = &q.heat {
            files.insert(
                format!("fig_local_strain_{tag}.svg"),
                heat_map(
                    &format!(
                        "{}: mean local strain per band over {} realizations",
                        p.label(&alpha_label),
                        h.realizations
                    ),
                    &h.bands,
                    &h.strains,
                    h.values.clone(),
                    &[],
                ),
            );
        }
        if let Some(t) = &q.turf {
            files.insert(
                format!("fig_turf_local_strain_{tag}.svg"),
                local_strain_turf(
                    &format!(
                        "job {} ({}) at nominal strain {:.3}, coloured by local strain, one cell",
                        &t.job.id[..12],
                        p.label(&alpha_label),
                        t.profile.strain
                    ),
                    t.scene,
                    t.relaxed,
                    t.bands,
                    t.profile,
                    1,
                ),
            );
        }
    }
}
