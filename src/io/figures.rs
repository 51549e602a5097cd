//! The figures of a compression (SPEC 8): stress-strain, energies against time, rose plots
//! of the binormals, pictures of the turf at chosen strains, and where the turf buckles
//! (the local strain per band of relaxed height as a heat map against nominal strain, and
//! the turf coloured by it), as SVG documents.

use super::svg::{HeatMap, Plot, Series, Style, rose, turf_picture, turf_picture_coloured};
use crate::analysis::buckling::{Bands, Buckling, Profile};
use crate::analysis::measure::measure_compression;
use crate::model::Scene;
use crate::sim::StageState;

/// Polylines of a scene's tubes in an oblique side view (horizontal = x + 0.35 y), the
/// periodic cell tiled `tile` x `tile` times; 4 points per element.
pub fn side_view(scene: &Scene, tile: usize) -> Vec<Vec<(f64, f64)>> {
    let mut lines = Vec::new();
    for i in 0..tile {
        for j in 0..tile {
            let (dx, dy) = (i as f64 * scene.cell[0], j as f64 * scene.cell[1]);
            for t in &scene.tubes {
                let mut l = Vec::with_capacity(4 * t.n_elem() + 1);
                for e in 0..t.n_elem() {
                    for k in 0..4 {
                        let (r, _, _) = t.eval(e, k as f64 / 4.0);
                        l.push((r.x + dx + 0.35 * (r.y + dy), r.z));
                    }
                }
                let r = t.pos(t.n_elem());
                l.push((r.x + dx + 0.35 * (r.y + dy), r.z));
                lines.push(l);
            }
        }
    }
    lines
}

/// The colour scale of every local-strain figure (dimensionless): blue to -0.1 (a
/// stretched band), white at 0, salmon at 0.2, dark red from 0.4 on.
pub const LOCAL_STRAIN_RANGE: (f64, f64) = (-0.1, 0.4);

/// The side view of [`side_view`], each point carrying the local strain of the band of
/// its relaxed height (`relaxed`: the same tubes before compression; `bands`, `local`: a
/// profile of `analysis::buckling`).
pub fn side_view_local_strain(
    scene: &Scene,
    relaxed: &Scene,
    bands: &Bands,
    local: &[f64],
    tile: usize,
) -> Vec<Vec<(f64, f64, f64)>> {
    let mut lines = Vec::new();
    for i in 0..tile {
        for j in 0..tile {
            let (dx, dy) = (i as f64 * scene.cell[0], j as f64 * scene.cell[1]);
            for (t, t0) in scene.tubes.iter().zip(&relaxed.tubes) {
                let mut l = Vec::with_capacity(4 * t.n_elem() + 1);
                let ne = t.n_elem();
                for k in 0..=4 * ne {
                    let e = (k / 4).min(ne - 1);
                    let xi = (k - 4 * e) as f64 / 4.0;
                    let (r, _, _) = t.eval(e, xi);
                    let (r0, _, _) = t0.eval(e, xi);
                    let v = local.get(bands.index(r0.z)).copied().unwrap_or(f64::NAN);
                    l.push((r.x + dx + 0.35 * (r.y + dy), r.z, v));
                }
                lines.push(l);
            }
        }
    }
    lines
}

/// The turf at one profile's state coloured by local strain ([`LOCAL_STRAIN_RANGE`]),
/// `tile` x `tile` cells.
pub fn local_strain_turf(
    title: &str,
    scene: &Scene,
    relaxed: &Scene,
    bands: &Bands,
    p: &Profile,
    tile: usize,
) -> String {
    turf_picture_coloured(
        title,
        &side_view_local_strain(scene, relaxed, bands, &p.local, tile),
        scene.punch.map(|p| p.z),
        LOCAL_STRAIN_RANGE,
        "local strain (1)",
    )
}

/// The local strain heat map of one compression: relaxed height against nominal strain,
/// the cell of profile i spanning the strains since the previous profile (from 0), rings
/// where a band first counts as buckled.
pub fn local_strain_heat_map(title: &str, b: &Buckling) -> String {
    let strains: Vec<f64> = b.profiles.iter().map(|p| p.strain).collect();
    let values: Vec<Vec<f64>> = b.profiles.iter().map(|p| p.local.clone()).collect();
    heat_map(title, &b.bands, &strains, values, &b.formed_marks())
}

/// A local strain heat map over `bands` (y) and the profile strains `strains` (x, the cell
/// of profile i from the previous strain, or 0, to its own), `values[i][band]`, `marks`
/// (profile index, band) ringed.
pub fn heat_map(
    title: &str,
    bands: &Bands,
    strains: &[f64],
    values: Vec<Vec<f64>>,
    marks: &[(usize, usize)],
) -> String {
    let mut x_edges = vec![0.0];
    x_edges.extend(strains.iter().copied());
    let y_edges: Vec<f64> = (0..=bands.n)
        .map(|k| bands.z_lo_um + k as f64 * bands.height_um)
        .collect();
    let marks = marks
        .iter()
        .filter(|(i, _)| *i < strains.len())
        .map(|&(i, band)| (0.5 * (x_edges[i] + x_edges[i + 1]), bands.centre(band)))
        .collect();
    HeatMap {
        title: title.into(),
        xlabel: "nominal strain (1)".into(),
        ylabel: "relaxed height (um)".into(),
        zlabel: "local compressive strain (1)".into(),
        x_edges,
        y_edges,
        values,
        range: LOCAL_STRAIN_RANGE,
        marks,
    }
    .render()
}

/// Bending, LJ and kinetic energy against time (interval means).
pub fn energies_plot(title: &str, series: &[crate::sim::Sample]) -> String {
    let pick = |f: fn(&crate::sim::Sample) -> f64| -> Vec<(f64, f64)> {
        series.iter().map(|s| (s.time, f(s))).collect()
    };
    Plot {
        title: title.into(),
        xlabel: "time (us)".into(),
        ylabel: "energy (aJ)".into(),
        series: vec![
            Series {
                label: "bending".into(),
                points: pick(|s| s.bending_energy_mean),
                style: Style::Line,
                ..Default::default()
            },
            Series {
                label: "LJ".into(),
                points: pick(|s| s.lj_energy_mean),
                style: Style::Line,
                ..Default::default()
            },
            Series {
                label: "kinetic".into(),
                points: pick(|s| s.kinetic_energy_mean),
                style: Style::Dashed,
                ..Default::default()
            },
        ],
        ..Default::default()
    }
    .render()
}

/// All figures of a compression state: (file name, SVG text), in a fixed order.
pub fn compression_figures(st: &StageState, tile: usize) -> Vec<(String, String)> {
    let mut out = Vec::new();
    let after: Vec<&crate::sim::Sample> = st.series.iter().filter(|s| s.strain > 0.0).collect();
    let ss: Vec<(f64, f64)> = after
        .iter()
        .map(|s| (s.strain_mean, s.stress_mean * 1e-6))
        .collect();
    let single: Vec<(f64, f64)> = after.iter().map(|s| (s.strain, s.stress * 1e-6)).collect();
    out.push((
        "stress_strain.svg".to_string(),
        Plot {
            title: "nominal stress against nominal strain".into(),
            xlabel: "nominal strain (1)".into(),
            ylabel: "nominal stress (MPa)".into(),
            series: vec![
                Series {
                    label: "single-step samples".into(),
                    points: single,
                    style: Style::Points,
                    ..Default::default()
                },
                Series {
                    label: "interval mean".into(),
                    points: ss,
                    style: Style::Line,
                    ..Default::default()
                },
            ],
            ..Default::default()
        }
        .render(),
    ));
    out.push((
        "energies.svg".to_string(),
        energies_plot("energies against time", &st.series),
    ));
    let m = measure_compression(st);
    for o in &m.alignment {
        out.push((
            format!("rose_{}.svg", o.instant),
            rose(
                &format!("binormals, {}: alignment {:.2}", o.instant, o.alignment),
                &o.rose,
            ),
        ));
    }
    if let (Some(b), Some((_, relaxed))) = (
        &m.buckling,
        st.snapshots.iter().find(|(l, _)| l == "relaxed"),
    ) {
        out.push((
            "local_strain.svg".to_string(),
            local_strain_heat_map(
                "local compressive strain per band of relaxed height (rings: a band first buckled)",
                b,
            ),
        ));
        // The turf at strain 0.1 (or the last state) coloured by it.
        if let Some(p) = b.at(crate::analysis::buckling::BUCKLED_BY) {
            let scene = st
                .snapshots
                .iter()
                .find(|(l, _)| *l == p.label)
                .map_or(&st.scene, |(_, s)| s);
            out.push((
                "turf_local_strain.svg".to_string(),
                local_strain_turf(
                    &format!(
                        "turf at nominal strain {:.3} coloured by local strain, {tile} x {tile} cells",
                        p.strain
                    ),
                    scene,
                    relaxed,
                    &b.bands,
                    p,
                    tile,
                ),
            ));
        }
    }
    let mut pictures: Vec<(String, &Scene)> = st
        .snapshots
        .iter()
        .filter(|(l, _)| l == "relaxed" || l.starts_with("strain_"))
        .map(|(l, s)| (l.clone(), s))
        .collect();
    pictures.push(("final".to_string(), &st.scene));
    for (label, scene) in pictures {
        let strain = crate::sim::stages::nominal_strain(scene);
        out.push((
            format!("turf_{label}.svg"),
            turf_picture(
                &format!("turf, {label} (nominal strain {strain:.3}), {tile} x {tile} cells"),
                &side_view(scene, tile),
                scene.punch.map(|p| p.z),
            ),
        ));
    }
    out
}
