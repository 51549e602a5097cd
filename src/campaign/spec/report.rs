//! `[report]`: the items ([`WANTS`]) and figures ([`FIGURES`]) a campaign may ask for,
//! and the largest compression strain those asked for need.

use super::SpecError;
use super::ctx::Ctx;
use super::raw::RawReport;

/// Report items (`[report] wants`) and the compression strain each needs (None: none).
pub const WANTS: &[(&str, Option<f64>, &str)] = &[
    ("table1", None, "mean curvature before/after relaxation"),
    ("fit18", None, "fits (18) of K, l, gamma"),
    ("statistics", None, "K, l, gamma per job"),
    ("table2", Some(0.05), "mass density and initial modulus E"),
    (
        "modulus",
        Some(0.05),
        "initial modulus E (slope over strain 0.0025..0.0125)",
    ),
    ("sigma_b", Some(0.1), "post-buckling stress at strain 0.1"),
    (
        "fit19",
        Some(0.1),
        "wavelength fit (19), lambda at strain 0.1",
    ),
    ("lambda", Some(0.1), "buckling wavelength at strain 0.1"),
    (
        "binormal",
        Some(0.1),
        "binormal orientation up to strain 0.1",
    ),
];

/// Figures (`[report] figures`) and the compression strain each needs.
pub const FIGURES: &[(&str, Option<f64>, &str)] = &[
    ("turf", None, "rendered turf (Fig. 4, 8)"),
    ("energies", None, "energies vs time"),
    (
        "stress_strain",
        Some(0.1),
        "stress-strain curves (Fig. 7, 10)",
    ),
    ("sigma_b_vs_l", Some(0.1), "sigma_b vs l (Fig. 9)"),
    ("lambda_fit", Some(0.1), "lambda fit (Fig. 13)"),
    ("rose", Some(0.1), "binormal rose plots (Fig. 14)"),
];

fn want_strain(table: &[(&str, Option<f64>, &str)], name: &str) -> Option<Option<f64>> {
    table
        .iter()
        .find(|(n, _, _)| *n == name)
        .map(|(_, s, _)| *s)
}

fn names(table: &[(&str, Option<f64>, &str)]) -> String {
    table
        .iter()
        .map(|(n, _, _)| *n)
        .collect::<Vec<_>>()
        .join(", ")
}

/// What `[report]` asks for, and the largest compression strain it needs.
pub(super) struct ReportNeeds {
    /// `[report] wants`.
    pub(super) wants: Vec<String>,
    /// `[report] figures`.
    pub(super) figures: Vec<String>,
    /// The largest strain a wanted item or figure needs (None: nothing compresses).
    pub(super) need: Option<f64>,
    /// The item or figure that needs it.
    pub(super) need_by: String,
}

/// `[report]`: known items and figures, at least one of them.
pub(super) fn parse_report(cx: &Ctx, report: &RawReport) -> Result<ReportNeeds, SpecError> {
    let mut need: Option<f64> = None;
    let mut need_by = String::new();
    let wants_raw = report.wants.get_ref();
    let mut wants = Vec::new();
    for w in wants_raw {
        match want_strain(WANTS, w.get_ref()) {
            None => {
                return cx.err(
                    Some(w.span()),
                    "report.wants",
                    format!("unknown item \"{}\"; known: {}", w.get_ref(), names(WANTS)),
                );
            }
            Some(s) => {
                if let Some(s) = s
                    && need.is_none_or(|n| s > n)
                {
                    need = Some(s);
                    need_by = w.get_ref().clone();
                }
            }
        }
        wants.push(w.get_ref().clone());
    }
    let mut figures = Vec::new();
    for f in &report.figures {
        match want_strain(FIGURES, f.get_ref()) {
            None => {
                return cx.err(
                    Some(f.span()),
                    "report.figures",
                    format!(
                        "unknown figure \"{}\"; known: {}",
                        f.get_ref(),
                        names(FIGURES)
                    ),
                );
            }
            Some(s) => {
                if let Some(s) = s
                    && need.is_none_or(|n| s > n)
                {
                    need = Some(s);
                    need_by = f.get_ref().clone();
                }
            }
        }
        figures.push(f.get_ref().clone());
    }
    if wants.is_empty() && figures.is_empty() {
        return cx.err(
            Some(report.wants.span()),
            "report.wants",
            "is empty: nothing would be computed".into(),
        );
    }
    Ok(ReportNeeds {
        wants,
        figures,
        need,
        need_by,
    })
}
