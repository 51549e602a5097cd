//! The figures of a compression (SPEC 8): stress-strain, energies against time, rose plots
//! of the binormals, and pictures of the turf at chosen strains, as SVG documents.

use super::svg::{Plot, Series, Style, rose, turf_picture};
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
