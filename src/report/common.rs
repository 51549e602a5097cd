//! What the report's writers and sections share: the paper's eq. (19) coefficients, the
//! cell formats of numbers, intervals, cone angles and a variant's settings, the Markdown
//! table head, and the grid point of compressed jobs that the compression and buckling
//! parts compute from.

use std::fmt::Write as _;

use super::JobResult;
use crate::analysis::measure::Measurements;
use crate::sim::StageState;

/// The paper's eq. (19), read as lambda sqrt(l) = a + b gamma / K (SPEC 8): (a, b).
pub(crate) const PAPER_EQ19: (f64, f64) = (2.22, 1.29);

/// A number with `d` decimals, or "-" when it is not finite.
pub(crate) fn f(v: f64, d: usize) -> String {
    if v.is_finite() {
        format!("{v:.d$}")
    } else {
        "-".to_string()
    }
}

/// `mean +- half-width` of an interval, or the mean alone when it has no interval.
pub(crate) fn t_pm(iv: &crate::analysis::ensemble::Interval, d: usize) -> String {
    let h = 0.5 * (iv.hi - iv.lo);
    if h.is_finite() {
        format!("{} +- {}", f(iv.mean, d), f(h, d))
    } else {
        f(iv.mean, d)
    }
}

/// A Markdown table's head: the header row `head` (`| a | b |`) and its separator row, one
/// `---|` per column.
pub(crate) fn table_head(md: &mut String, head: &str) {
    let columns = head.matches('|').count().saturating_sub(1);
    let _ = writeln!(md, "{head}");
    let _ = writeln!(md, "|{}", "---|".repeat(columns));
}

/// Value with its standard error, or the value alone when the error is undefined.
pub(crate) fn pm(v: f64, se: f64, d: usize) -> String {
    if se.is_finite() {
        format!("{} +- {}", f(v, d), f(se, d))
    } else {
        f(v, d)
    }
}

/// A paper value, or "-" where the paper gives none.
pub(crate) fn g(v: f64) -> String {
    if v.is_finite() {
        format!("{v}")
    } else {
        "-".to_string()
    }
}

/// A cone angle as a fraction of pi (`pi/4`, `2pi/3`) where it is one (denominators up to
/// 12), else in degrees.
pub(crate) fn alpha_label(deg: f64) -> String {
    for den in 1..=12u32 {
        for num in 1..=12u32 {
            if (deg - 180.0 * num as f64 / den as f64).abs() < 1e-9 {
                return if num == 1 {
                    format!("pi/{den}")
                } else {
                    format!("{num}pi/{den}")
                };
            }
        }
    }
    format!("{deg:.2} deg")
}

/// `, <n> failed<tail>` after a count of realizations where `n` of them failed, else
/// nothing.
pub(crate) fn failed_note(n: usize, tail: &str) -> String {
    if n > 0 {
        format!(", {n} failed{tail}")
    } else {
        String::new()
    }
}

/// What a variant sets, as the variants table and `variants.csv` show it: `-` where the
/// reference has no job to compare with, `(reference)` where it sets nothing else.
pub(crate) fn sets_cell(sets: &Option<Vec<String>>) -> String {
    match sets {
        None => "-".to_string(),
        Some(s) if s.is_empty() => "(reference)".into(),
        Some(s) => s.join(", "),
    }
}

/// A job compressed after a relaxation: its results, its compression's final state and its
/// measurements.
pub(crate) type Compressed<'a> = (&'a JobResult, &'a StageState, &'a Measurements);

/// One grid point: (rho_S, alpha in degrees) and its jobs with compression results.
pub(crate) struct Point<'a> {
    pub(crate) rho: f64,
    pub(crate) alpha_deg: f64,
    pub(crate) jobs: Vec<Compressed<'a>>,
}

impl Point<'_> {
    pub(crate) fn label(&self, alpha: &dyn Fn(f64) -> String) -> String {
        format!("rho_S = {}, alpha = {}", self.rho, alpha(self.alpha_deg))
    }

    pub(crate) fn values(&self, f: &dyn Fn(&JobResult, &Measurements) -> f64) -> Vec<f64> {
        self.jobs.iter().map(|(j, _, m)| f(j, m)).collect()
    }
}

/// A job's line density after relaxation, 1/um^2 (NaN without its statistics).
pub(crate) fn l_of(j: &JobResult) -> f64 {
    j.after
        .as_ref()
        .map_or(f64::NAN, |s| s.line_density_per_um2)
}

/// A job's tortuosity (mean curvature) after relaxation, 1/um (NaN without its statistics).
pub(crate) fn k_of(j: &JobResult) -> f64 {
    j.after.as_ref().map_or(f64::NAN, |s| s.tortuosity_per_um)
}
