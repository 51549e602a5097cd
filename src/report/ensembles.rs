//! The status of a ledger's adaptive ensembles as one plain structure, made by one function
//! ([`ensemble_status`]) for both places that show it: the report's "Adaptive ensembles"
//! (its Markdown table, `markdown`) and `campaign status` ([`EnsembleStatus::lines`]).
//! Each point's realizations, where it stands and its half-widths are read here once; the
//! two writers only lay them out.

use super::common::failed_note;
use crate::campaign::ensemble::{PointReport, PointStatus};
use crate::campaign::progress::hms;

/// One target observable's half-width at a point's last evaluation.
#[derive(Debug, Clone, PartialEq)]
pub struct WidthCell {
    /// `modulus 34.9 %`, `modulus -` or `modulus undefined (1 of 4 finite)`
    /// (`campaign::ensemble::Width::text`).
    pub text: String,
    /// Its target, a relative half-width (dimensionless).
    pub target: f64,
    /// It failed in half or more of the realizations evaluated.
    pub undefined: bool,
}

/// One grid point of an ensemble.
#[derive(Debug, Clone, PartialEq)]
pub struct PointRow {
    /// Seed density, 1/um^2.
    pub seed_density_per_um2: f64,
    /// Cone angle, degrees.
    pub cone_angle_deg: f64,
    /// Realizations done.
    pub done: u32,
    /// Realizations planned.
    pub planned: u32,
    /// Realizations whose job failed.
    pub failed: u32,
    /// The configured maximum.
    pub max: u32,
    /// Where it stands.
    pub status: PointStatus,
    /// The targets' half-widths at the last evaluation (empty before the first).
    pub widths: Vec<WidthCell>,
    /// The realizations of that evaluation (0 before the first).
    pub evaluated_at: u32,
    /// The realizations it would end with if the spreads held (an estimate).
    pub projected: Option<u32>,
}

/// What is left to run if the spreads between realizations hold (an estimate, not the
/// rule).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Projection {
    /// Every point has stopped.
    Nothing,
    /// `realizations` more over the points with a projection; `unevaluated` points have
    /// none yet.
    More {
        /// Realizations still to compute.
        realizations: u32,
        /// Points without a projection.
        unevaluated: usize,
    },
}

/// The ensembles' status.
#[derive(Debug, Clone, PartialEq)]
pub struct EnsembleStatus {
    /// The points, in the ledger's order.
    pub points: Vec<PointRow>,
    /// Points that reached their maximum with an interval still wider than its target.
    pub max_reached: usize,
    /// Points with a target undefined (failed in half or more of their realizations).
    pub undefined: usize,
    /// What is left to run; None where no point has a projection yet.
    pub projection: Option<Projection>,
}

/// The status of the ensemble points `points` (those of one campaign for its report, every
/// campaign's for `campaign status`).
pub fn ensemble_status(points: &[PointReport]) -> EnsembleStatus {
    let rows: Vec<PointRow> = points
        .iter()
        .map(|p| {
            let d = &p.decision;
            PointRow {
                seed_density_per_um2: p.seed_density_per_um2,
                cone_angle_deg: p.cone_angle_deg,
                done: p.done,
                planned: d.planned,
                failed: p.failed,
                max: p.max,
                status: d.status,
                widths: d
                    .widths
                    .iter()
                    .map(|w| WidthCell {
                        text: w.text(d.evaluated_at),
                        target: w.target,
                        undefined: w.undefined,
                    })
                    .collect(),
                evaluated_at: d.evaluated_at,
                projected: p.projected,
            }
        })
        .collect();
    let known: Vec<u32> = points.iter().filter_map(PointReport::remaining).collect();
    let projection = if known.is_empty() {
        None
    } else {
        let realizations: u32 = known.iter().sum();
        let unevaluated = points.len() - known.len();
        Some(if realizations == 0 && unevaluated == 0 {
            Projection::Nothing
        } else {
            Projection::More {
                realizations,
                unevaluated,
            }
        })
    };
    EnsembleStatus {
        max_reached: rows
            .iter()
            .filter(|r| r.status == PointStatus::MaxReached)
            .count(),
        undefined: rows
            .iter()
            .filter(|r| r.widths.iter().any(|w| w.undefined))
            .count(),
        points: rows,
        projection,
    }
}

impl EnsembleStatus {
    /// The lines `campaign status` prints (none without ensembles): one per point, with
    /// realizations done of planned (and the maximum), each target's relative 95 %
    /// half-width at the last evaluation, and where it stands; then how much is left if the
    /// spreads hold, at the ledger's pace so far where `pace` (seconds of active time,
    /// finished jobs) gives one.
    pub fn lines(&self, pace: Option<(f64, u64)>) -> Vec<String> {
        let mut out = Vec::new();
        if self.points.is_empty() {
            return out;
        }
        out.push("ensembles (relative 95 % half-width / target, at the last k all done):".into());
        for p in &self.points {
            let widths: Vec<String> = p
                .widths
                .iter()
                .map(|w| format!("{} / {:.0} %", w.text, 100.0 * w.target))
                .collect();
            out.push(format!(
                "  rho_S {:>6} /um^2, alpha {:>7.3} deg: {:>3} of {:>3} done{} (max {:>3}), {}: {}{}{}",
                p.seed_density_per_um2,
                p.cone_angle_deg,
                p.done,
                p.planned,
                failed_note(p.failed as usize, ""),
                p.max,
                p.status.name(),
                if widths.is_empty() {
                    "no evaluation yet".to_string()
                } else {
                    widths.join(", ")
                },
                if p.evaluated_at > 0 {
                    format!(" (k = {})", p.evaluated_at)
                } else {
                    String::new()
                },
                match p.projected {
                    Some(n) if p.status == PointStatus::Waiting => format!("; projected {n}"),
                    _ => String::new(),
                }
            ));
        }
        match self.projection {
            None => {}
            // A waiting point always has a realization without an outcome, so this is the end.
            Some(Projection::Nothing) => out.push(
                "projected: nothing left to run (every point has stopped: converged, at its maximum or undefined)"
                    .into(),
            ),
            Some(Projection::More {
                realizations: more,
                unevaluated,
            }) => {
                let pace = match pace {
                    Some((a, done)) if done > 0 && more > 0 => format!(
                        ", about {} at this ledger's pace so far ({} of active time per finished job)",
                        hms(a / done as f64 * more as f64),
                        hms(a / done as f64)
                    ),
                    _ => String::new(),
                };
                out.push(format!(
                    "projected: {more} more realizations{} if the spreads between realizations stay as they are (an estimate, not the rule){pace}",
                    if unevaluated > 0 {
                        format!(" ({unevaluated} point(s) not yet evaluated)")
                    } else {
                        String::new()
                    }
                ));
            }
        }
        out
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::campaign::ensemble::{Decision, Width};

    fn point(status: PointStatus, done: u32, failed: u32, projected: Option<u32>) -> PointReport {
        PointReport {
            campaign: "c".into(),
            seed_density_per_um2: 25.0,
            cone_angle_deg: 45.0,
            done,
            failed,
            decision: Decision {
                planned: 6,
                status,
                widths: vec![Width {
                    name: "modulus".into(),
                    n: 2,
                    mean: 30.0,
                    half_width_rel: 0.349,
                    target: 0.15,
                    undefined: failed > 0,
                }],
                evaluated_at: 4,
            },
            max: 6,
            projected,
        }
    }

    #[test]
    fn one_status_gives_the_counts_and_the_lines_of_campaign_status() {
        let points = [
            point(PointStatus::Waiting, 4, 0, Some(10)),
            point(PointStatus::MaxReached, 4, 2, Some(6)),
        ];
        let s = ensemble_status(&points);
        assert_eq!((s.max_reached, s.undefined), (1, 1));
        // 10 - 4 for the first point, 6 - (4 + 2) = 0 for the second.
        assert_eq!(
            s.projection,
            Some(Projection::More {
                realizations: 6,
                unevaluated: 0
            })
        );
        assert_eq!(s.points[0].widths[0].text, "modulus 34.9 %");
        assert_eq!(
            s.points[1].widths[0].text,
            "modulus undefined (2 of 4 finite)"
        );
        let lines = s.lines(Some((600.0, 4)));
        assert_eq!(lines.len(), 4, "{lines:#?}");
        assert_eq!(
            lines[1],
            "  rho_S     25 /um^2, alpha  45.000 deg:   4 of   6 done (max   6), waiting: modulus 34.9 % / 15 % (k = 4); projected 10"
        );
        // A point that has stopped shows no projection, and its failures.
        assert!(
            lines[2].contains(", 2 failed (max   6), max reached:"),
            "{}",
            lines[2]
        );
        assert!(!lines[2].contains("projected"), "{}", lines[2]);
        assert!(
            lines[3].starts_with("projected: 6 more realizations if"),
            "{}",
            lines[3]
        );
        assert!(
            lines[3].ends_with("(0:02:30 of active time per finished job)"),
            "{}",
            lines[3]
        );
        // Every point stopped: nothing left; no points: no lines.
        let done = ensemble_status(&[point(PointStatus::Converged, 6, 0, Some(6))]);
        assert_eq!(done.projection, Some(Projection::Nothing));
        assert!(ensemble_status(&[]).lines(None).is_empty());
    }
}
