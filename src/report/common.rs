//! What the report's sections share: one finished job's results, the paper's eq. (19)
//! coefficients and the Markdown cell and table helpers.

use std::fmt::Write as _;

use crate::analysis::TurfStats;
use crate::analysis::measure::Measurements;
use crate::campaign::job::JobParams;
use crate::sim::{StageKind, StageState};

/// The paper's eq. (19), read as lambda sqrt(l) = a + b gamma / K (SPEC 8): (a, b).
pub(crate) const PAPER_EQ19: (f64, f64) = (2.22, 1.29);

/// One finished job's results.
#[derive(Debug, Clone)]
pub struct JobResult {
    /// Job id (blake3 hex).
    pub id: String,
    /// Its parameters.
    pub params: JobParams,
    /// (stage, content hash) of every stage result used.
    pub hashes: Vec<(StageKind, String)>,
    /// Statistics of the generated turf.
    pub before: TurfStats,
    /// Statistics of the relaxed turf.
    pub after: Option<TurfStats>,
    /// Connectivity of the relaxed turf, 1/um.
    pub gamma: Option<f64>,
    /// Relaxation state (series).
    pub relax: Option<StageState>,
    /// Compression state and its measurements.
    pub compress: Option<(StageState, Measurements)>,
}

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
