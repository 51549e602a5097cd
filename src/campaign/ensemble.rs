//! Adaptive ensembles (`[ensemble]` in a campaign file): a grid point grows realizations
//! until the 95 % interval of each target observable is narrow enough, or a maximum count.
//!
//! The rule ([`decide`]): walk k = min, min + batch, ... (capped at max). At each k, if
//! realizations 0..k-1 are not all done, the point waits with k planned (a realization
//! whose job failed counts as done without a value of any target: a turf that blows up
//! fails the same way again, and its point must not wait for it). If they are, the
//! 95 % Student-t interval of the mean ([`crate::analysis::ensemble::t_interval`]: it does
//! not shrink at small k as a percentile bootstrap does, which would stop a point early on a
//! lucky draw) of every target observable is computed over those k results. A target that
//! failed (no finite value) in half or more of them is undefined there and left out; if
//! every relative half-width of the others is at most its target the point has converged
//! at k (if all are undefined it stops: `undefined`); if k = max it stops there (the
//! report says so); otherwise the walk goes on. The outcome depends only on the results
//! of realizations 0..k-1, which are themselves deterministic, so the realizations a point
//! ends with, and the report, are the same for any worker count, any interruption, a local
//! run or Slurm. [`Store::settle_ensembles`] applies it to the ledger: the jobs of
//! realizations below the planned k are made (same ids as a fixed plan of that many) and
//! active, those at or above it inactive (a re-plan with another target settles again).
//! The reads and writes of the ledger it takes are [`crate::campaign::store`]'s
//! (`EnsembleReads`, the campaign job list); the rule and its reports are this module's.

use std::collections::BTreeMap;

use serde::Serialize;

use super::job::JobParams;
use super::spec::Ensemble;
use super::store::{
    EnsembleReads, JobState, Store, StoreError, insert_planned_job, now, set_active,
};
use crate::analysis::ensemble::{t_interval, t975};

/// Where a point stands.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum PointStatus {
    /// Some of its planned realizations are not done yet.
    Waiting,
    /// Every target interval is within its target.
    Converged,
    /// It reached `max` with some interval still wider than its target.
    MaxReached,
    /// Every target observable failed (no finite value) in half or more of the
    /// realizations: more of them would not estimate it, so the point stops.
    Undefined,
}

impl PointStatus {
    /// Lower-case name.
    pub fn name(self) -> &'static str {
        match self {
            PointStatus::Waiting => "waiting",
            PointStatus::Converged => "converged",
            PointStatus::MaxReached => "max reached",
            PointStatus::Undefined => "undefined",
        }
    }
}

/// One target observable at the last evaluation.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Width {
    /// Observable.
    pub name: String,
    /// Realizations with a finite value.
    pub n: usize,
    /// Mean over those realizations, in the observable's unit (MPa for modulus, sigma_b and
    /// first_peak; um for wavelength: [`super::spec::OBSERVABLES`]).
    pub mean: f64,
    /// Relative 95 % half-width, (hi - lo) / 2 / |mean|, dimensionless (NaN, null in JSON,
    /// with fewer than 2 finite values).
    pub half_width_rel: f64,
    /// Its target, a relative half-width (dimensionless).
    pub target: f64,
    /// It failed (no finite value) in half or more of the realizations evaluated: it is
    /// left out of the rule, since more realizations cannot estimate a quantity that is
    /// mostly undefined at this point (e.g. E where the first peak comes before its fitting
    /// window), and the point goes on, or stops, on the other targets.
    pub undefined: bool,
}

impl Width {
    /// `modulus 34.9 %`, `modulus -` (fewer than 2 finite values) or `modulus undefined
    /// (1 of 4 finite)`, for `k` realizations evaluated.
    pub fn text(&self, k: u32) -> String {
        if self.undefined {
            format!("{} undefined ({} of {k} finite)", self.name, self.n)
        } else if self.half_width_rel.is_finite() {
            format!("{} {:.1} %", self.name, 100.0 * self.half_width_rel)
        } else {
            format!("{} -", self.name)
        }
    }
}

/// The rule's outcome for one point.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Decision {
    /// Realizations planned (0..planned).
    pub planned: u32,
    /// Status.
    pub status: PointStatus,
    /// Widths at the last k whose realizations were all done (empty before the first).
    pub widths: Vec<Width>,
    /// That k (0 before the first evaluation).
    pub evaluated_at: u32,
}

impl Decision {
    /// The realizations this point would end with if every defined target's spread between
    /// realizations stayed what it is at the last evaluation: an estimate for planning (how
    /// many jobs remain), never part of the rule. From the relative half-width h at k
    /// evaluated realizations with m finite values, the half-width at k' (walked as the rule
    /// does: k + batch, ..., up to max) is projected as h t(m' - 1) sqrt(m) / (t(m - 1)
    /// sqrt(m')), m' = m k' / k; the first k' where every projection meets its target, else
    /// max. A point that has stopped ends where it is; None before the first evaluation or
    /// when a defined target has no width yet (fewer than 2 finite values).
    pub fn projected(&self, cfg: &Ensemble) -> Option<u32> {
        if self.status != PointStatus::Waiting {
            return Some(self.planned);
        }
        let k = self.evaluated_at;
        if k == 0 {
            return None;
        }
        let defined: Vec<&Width> = self.widths.iter().filter(|w| !w.undefined).collect();
        if defined.is_empty() || defined.iter().any(|w| !w.half_width_rel.is_finite()) {
            return None;
        }
        let mut kp = k;
        loop {
            kp = (kp + cfg.batch.max(1)).min(cfg.max);
            let meets = defined.iter().all(|w| {
                let m = w.n as f64;
                let mp = (m * kp as f64 / k as f64).floor().max(2.0);
                let scale = t975(mp as usize - 1) * m.sqrt() / (t975(w.n - 1) * mp.sqrt());
                w.half_width_rel * scale <= w.target
            });
            if meets || kp >= cfg.max {
                return Some(kp);
            }
        }
    }
}

/// The rule of the module header. `results[r]` holds realization r's observables when it
/// is done (None: not done or not planned yet).
pub fn decide(cfg: &Ensemble, results: &[Option<BTreeMap<String, f64>>]) -> Decision {
    let mut k = cfg.min.min(cfg.max);
    let mut widths = Vec::new();
    let mut evaluated_at = 0;
    loop {
        let done = (0..k as usize).all(|r| results.get(r).is_some_and(Option::is_some));
        if !done {
            return Decision {
                planned: k,
                status: PointStatus::Waiting,
                widths,
                evaluated_at,
            };
        }
        widths = cfg
            .target
            .iter()
            .map(|(name, &target)| {
                let values: Vec<f64> = (0..k as usize)
                    .map(|r| {
                        results[r]
                            .as_ref()
                            .and_then(|o| o.get(name).copied())
                            .unwrap_or(f64::NAN)
                    })
                    .collect();
                let iv = t_interval(&values);
                Width {
                    name: name.clone(),
                    n: iv.n,
                    mean: iv.mean,
                    half_width_rel: iv.half_width_rel(),
                    target,
                    undefined: 2 * iv.n <= k as usize,
                }
            })
            .collect();
        evaluated_at = k;
        let defined: Vec<&Width> = widths.iter().filter(|w| !w.undefined).collect();
        if defined.is_empty() {
            return Decision {
                planned: k,
                status: PointStatus::Undefined,
                widths,
                evaluated_at,
            };
        }
        // NaN (too few finite values) is never within a target.
        if defined.iter().all(|w| w.half_width_rel <= w.target) {
            return Decision {
                planned: k,
                status: PointStatus::Converged,
                widths,
                evaluated_at,
            };
        }
        if k >= cfg.max {
            return Decision {
                planned: k,
                status: PointStatus::MaxReached,
                widths,
                evaluated_at,
            };
        }
        k = (k + cfg.batch.max(1)).min(cfg.max);
    }
}

/// One grid point of an ensemble campaign, as [`Store::settle_ensembles`] left it.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct PointReport {
    /// Campaign.
    pub campaign: String,
    /// Seed density, 1/um^2.
    pub seed_density_per_um2: f64,
    /// Cone angle, degrees.
    pub cone_angle_deg: f64,
    /// Realizations done (of the planned ones).
    pub done: u32,
    /// Realizations whose job failed (of the planned ones): counted by the rule as
    /// realizations without a value.
    pub failed: u32,
    /// The rule's outcome.
    pub decision: Decision,
    /// The configured maximum.
    pub max: u32,
    /// [`Decision::projected`]: the realizations it would end with if the spreads between
    /// realizations stayed as they are (an estimate, not the rule).
    pub projected: Option<u32>,
}

impl PointReport {
    /// Realizations still to compute if the spreads hold: the projection less the
    /// realizations that have an outcome (done, or failed: a failed one counts as a
    /// realization without a value, and is never run again). 0 once the point has stopped;
    /// None where there is no projection yet.
    pub fn remaining(&self) -> Option<u32> {
        self.projected
            .map(|n| n.saturating_sub(self.done + self.failed))
    }
}

/// A job of an ensemble campaign as read from the ledger.
struct Row {
    id: String,
    params: JobParams,
    state: JobState,
    every: i64,
    keep: i64,
}

/// A point as evaluated from the ledger: its report, its realization-0 job (the template
/// of the others, with its checkpoint policy) and its jobs (id, realization).
struct Evaluated {
    report: PointReport,
    template: JobParams,
    every: i64,
    keep: i64,
    jobs: Vec<(String, u32)>,
}

/// Evaluate every point of every ensemble campaign (reads only).
fn evaluate(reads: EnsembleReads<'_>) -> Result<Vec<Evaluated>, StoreError> {
    let mut out = Vec::new();
    for (campaign, cfg) in reads.ensembles()? {
        let rows: Vec<Row> = reads
            .jobs(&campaign)?
            .into_iter()
            .map(|(job, params)| Row {
                id: job.id,
                params,
                state: job.state,
                every: job.ckpt_every,
                keep: job.ckpt_keep,
            })
            .collect();
        // Points in planning order, keyed by (density, angle) bits.
        let mut order: Vec<(u64, u64)> = Vec::new();
        let mut points: BTreeMap<(u64, u64), Vec<&Row>> = BTreeMap::new();
        for r in &rows {
            let k = (
                r.params.seed_density_per_um2.to_bits(),
                r.params.cone_angle_deg.to_bits(),
            );
            if !points.contains_key(&k) {
                order.push(k);
            }
            points.entry(k).or_default().push(r);
        }
        for k in order {
            let jobs = &points[&k];
            let Some(first) = jobs.iter().find(|r| r.params.realization == 0) else {
                continue;
            };
            let mut results: Vec<Option<BTreeMap<String, f64>>> =
                vec![None; cfg.max.max(1) as usize];
            for r in jobs {
                let i = r.params.realization as usize;
                if i >= results.len() {
                    continue;
                }
                results[i] = match r.state {
                    JobState::Done => Some(reads.observables(&r.id)?),
                    // A failed job (its stage stopped with an error: a turf that blows up
                    // fails the same way at every attempt) is a realization without a value
                    // of any target, as a failed measurement is: otherwise its point would
                    // wait for it forever.
                    JobState::Failed => Some(BTreeMap::new()),
                    JobState::Pending | JobState::Running => None,
                };
            }
            let decision = decide(&cfg, &results);
            let count = |state: JobState| {
                jobs.iter()
                    .filter(|r| r.state == state && r.params.realization < decision.planned)
                    .count() as u32
            };
            let (done, failed) = (count(JobState::Done), count(JobState::Failed));
            out.push(Evaluated {
                report: PointReport {
                    campaign: campaign.clone(),
                    seed_density_per_um2: first.params.seed_density_per_um2,
                    cone_angle_deg: first.params.cone_angle_deg,
                    done,
                    failed,
                    projected: decision.projected(&cfg),
                    decision,
                    max: cfg.max,
                },
                template: first.params.clone(),
                every: first.every,
                keep: first.keep,
                jobs: jobs
                    .iter()
                    .map(|r| (r.id.clone(), r.params.realization))
                    .collect(),
            });
        }
    }
    Ok(out)
}

impl Store {
    /// Every ensemble point as the rule sees it now (reads only; `campaign status`).
    pub fn ensemble_points(&self) -> Result<Vec<PointReport>, StoreError> {
        Ok(evaluate(self.ensemble_reads())?
            .into_iter()
            .map(|p| p.report)
            .collect())
    }

    /// Apply the rule of [`decide`] to every grid point of every ensemble campaign: make
    /// and activate the jobs of the planned realizations, deactivate the others. Idempotent;
    /// called at plan, at the start of a run, after every finished job, and by `collect`.
    /// Returns each point's state (campaign, then planning order).
    pub fn settle_ensembles(&mut self) -> Result<Vec<PointReport>, StoreError> {
        let t = now();
        let w = self.write_tx()?;
        let (tx, e) = (&w.tx, w.e());
        let points = evaluate(w.ensemble_reads())?;
        let mut out = Vec::new();
        for p in points {
            let planned = p.report.decision.planned;
            for r in 0..planned {
                let job = p.template.with_realization(r);
                insert_planned_job(tx, &job, p.every, p.keep, t).map_err(e)?;
                set_active(tx, &p.report.campaign, &job.identity.id, true).map_err(e)?;
            }
            for (id, r) in &p.jobs {
                if *r >= planned {
                    set_active(tx, &p.report.campaign, id, false).map_err(e)?;
                }
            }
            out.push(p.report);
        }
        w.commit()?;
        // Adaptive series settle at the same moments.
        self.settle_series()?;
        Ok(out)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn cfg(target: f64, min: u32, max: u32, batch: u32) -> Ensemble {
        Ensemble {
            target: [("sigma_b".to_string(), target)].into_iter().collect(),
            min,
            max,
            batch,
        }
    }

    fn obs(v: f64) -> Option<BTreeMap<String, f64>> {
        Some([("sigma_b".to_string(), v)].into_iter().collect())
    }

    #[test]
    fn the_projection_walks_the_rule_with_the_spread_held() {
        let c = cfg(0.1, 4, 24, 2);
        let at = |h: f64, undefined: bool| Decision {
            planned: 10,
            status: PointStatus::Waiting,
            widths: vec![Width {
                name: "sigma_b".into(),
                n: 8,
                mean: 1.0,
                half_width_rel: h,
                target: 0.1,
                undefined,
            }],
            evaluated_at: 8,
        };
        // h(k') = 0.15 t(k' - 1) sqrt(8) / (t(7) sqrt(k')): 0.104 at 14 (t 2.160), 0.0956 at
        // 16 (t 2.131), so 16.
        assert_eq!(at(0.15, false).projected(&c), Some(16));
        // 0.2 needs more than the maximum: 0.101 at 24 (t 2.069).
        assert_eq!(at(0.2, false).projected(&c), Some(24));
        // Just above the target: the next step.
        assert_eq!(at(0.105, false).projected(&c), Some(10));
        // Only undefined targets, or none evaluated: no projection.
        assert_eq!(at(0.15, true).projected(&c), None);
        let none = Decision {
            evaluated_at: 0,
            widths: vec![],
            ..at(0.15, false)
        };
        assert_eq!(none.projected(&c), None);
        // A point that stopped ends where it is.
        let stopped = Decision {
            status: PointStatus::Converged,
            planned: 8,
            ..at(0.05, false)
        };
        assert_eq!(stopped.projected(&c), Some(8));
    }

    #[test]
    fn remaining_counts_failed_realizations_as_finished() {
        // A converged point with 20 of its 22 realizations done and 2 failed has nothing
        // left to run (status once said "2 more" for it).
        let c = cfg(0.1, 4, 24, 2);
        let decision = Decision {
            planned: 22,
            status: PointStatus::Converged,
            widths: vec![],
            evaluated_at: 22,
        };
        let point = |done, failed, decision: Decision| PointReport {
            campaign: "c".into(),
            seed_density_per_um2: 100.0,
            cone_angle_deg: 90.0,
            done,
            failed,
            projected: decision.projected(&c),
            decision,
            max: 24,
        };
        assert_eq!(point(20, 2, decision.clone()).remaining(), Some(0));
        // Waiting at 16 planned, 13 done and 1 failed, projected to 20: 6 to compute (the
        // 2 still pending and 4 not yet planned).
        let waiting = PointReport {
            projected: Some(20),
            ..point(
                13,
                1,
                Decision {
                    status: PointStatus::Waiting,
                    planned: 16,
                    ..decision.clone()
                },
            )
        };
        assert_eq!(waiting.remaining(), Some(6));
        // No projection yet: unknown.
        let unknown = PointReport {
            projected: None,
            ..point(0, 0, decision)
        };
        assert_eq!(unknown.remaining(), None);
    }

    #[test]
    fn a_point_waits_grows_converges_or_stops_at_the_maximum() {
        let c = cfg(0.05, 3, 9, 2);
        // Nothing done: 3 planned, waiting.
        let d = decide(&c, &[]);
        assert_eq!((d.planned, d.status), (3, PointStatus::Waiting));
        // Three identical values: zero width, converged at 3.
        let same = vec![obs(1.0), obs(1.0), obs(1.0)];
        let d = decide(&c, &same);
        assert_eq!((d.planned, d.status), (3, PointStatus::Converged));
        // Spread values: grows by 2 and waits for realizations 3 and 4.
        let spread = vec![obs(1.0), obs(2.0), obs(0.5)];
        let d = decide(&c, &spread);
        assert_eq!(
            (d.planned, d.status, d.evaluated_at),
            (5, PointStatus::Waiting, 3)
        );
        assert!(d.widths[0].half_width_rel > 0.05);
        // Still spread at 9 = max: stops there, says so.
        let many: Vec<_> = (0..9)
            .map(|i| obs(if i % 2 == 0 { 1.0 } else { 2.0 }))
            .collect();
        let d = decide(&c, &many);
        assert_eq!((d.planned, d.status), (9, PointStatus::MaxReached));
        // An observable missing (NaN) in every realization is undefined: the point stops
        // there, neither converged nor grown.
        let nan = vec![obs(f64::NAN), obs(f64::NAN), obs(f64::NAN)];
        let d = decide(&c, &nan);
        assert_eq!((d.planned, d.status), (3, PointStatus::Undefined));
        assert!(d.widths[0].undefined && d.widths[0].text(3).contains("undefined (0 of 3"));
        // The outcome depends on realizations 0..k-1 only: a later result changes nothing.
        let mut more = same.clone();
        more.push(obs(100.0));
        assert_eq!(decide(&c, &more), decide(&c, &same));
    }

    #[test]
    fn a_target_that_mostly_failed_is_left_out_and_one_that_mostly_did_not_is_kept() {
        let c = Ensemble {
            target: [("sigma_b".to_string(), 0.1), ("modulus".to_string(), 0.15)]
                .into_iter()
                .collect(),
            min: 4,
            max: 24,
            batch: 2,
        };
        let two = |s: f64, m: f64| {
            Some(
                [("sigma_b".to_string(), s), ("modulus".to_string(), m)]
                    .into_iter()
                    .collect::<BTreeMap<_, _>>(),
            )
        };
        // sigma_b tight; E failed in 2 of 4 (half): E is undefined, the point converges on
        // sigma_b at 4 instead of growing to 24 for a quantity it cannot estimate.
        let half = vec![
            two(1.0, f64::NAN),
            two(1.01, 5.0),
            two(0.99, f64::NAN),
            two(1.0, 9.0),
        ];
        let d = decide(&c, &half);
        assert_eq!((d.planned, d.status), (4, PointStatus::Converged));
        let m = d.widths.iter().find(|w| w.name == "modulus").unwrap();
        assert!(m.undefined && m.n == 2, "{m:?}");
        // E failed in 1 of 4: it is defined, its (wide) interval holds the point back.
        let one = vec![
            two(1.0, f64::NAN),
            two(1.01, 5.0),
            two(0.99, 7.0),
            two(1.0, 9.0),
        ];
        let d = decide(&c, &one);
        assert_eq!((d.planned, d.status), (6, PointStatus::Waiting));
        assert!(d.widths.iter().all(|w| !w.undefined));
    }

    #[test]
    fn the_rule_uses_the_student_t_width_which_does_not_stop_four_close_values_early() {
        // Four values with a sample spread of 8.4 % of their mean: the Student-t relative
        // half-width is t(0.975, 3) sd / 2 / mean = 0.134, above a target of 0.1, so the
        // point grows (a percentile bootstrap, about 1.96 sqrt(3/4) sd / 2, would say 0.072
        // and stop it at 4).
        let c = cfg(0.1, 4, 24, 2);
        let vals = [1.0, 1.1, 0.9, 1.05];
        let four: Vec<_> = vals.iter().map(|&v| obs(v)).collect();
        let d = decide(&c, &four);
        assert_eq!(
            (d.planned, d.status, d.evaluated_at),
            (6, PointStatus::Waiting, 4)
        );
        let mean = vals.iter().sum::<f64>() / 4.0;
        let sd = (vals.iter().map(|v| (v - mean).powi(2)).sum::<f64>() / 3.0).sqrt();
        let expect = crate::analysis::ensemble::t975(3) * sd / 2.0 / mean;
        assert!(
            (d.widths[0].half_width_rel - expect).abs() < 1e-12,
            "{:?}",
            d.widths
        );
        assert!((0.13..0.14).contains(&expect), "{expect}");
    }
}
