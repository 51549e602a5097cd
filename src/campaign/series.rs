//! Adaptive series (`[series]` with a `tolerance`): a setting refined value by value (the
//! step 2, 1, 0.5 ps; the speed 3, 1, 0.3 m/s) until the paired difference between
//! neighbouring values is within a stated tolerance, and the value that converged recorded.
//!
//! The rule ([`neighbours`]): the campaign runs the first two values. Once every job of the
//! values run so far has finished (done or failed), the last two, `a-2` (coarser) and `a-1`
//! (refined), are compared at every grid point: for each observable of the tolerance, the
//! paired differences (value `a-1` minus value `a-2`, realization by realization, where
//! both are finite) give a 95 % Student-t interval of their mean
//! ([`crate::analysis::ensemble::t_interval`]). The comparison holds when that whole
//! interval lies within +- tolerance x |mean of value `a-2`|. An observable with fewer than
//! two pairs at a point is undefined there and left out; if every defined comparison holds
//! (and there is one), value `a-2` has converged: refining it changes no target by more
//! than its tolerance, with 95 % confidence. Otherwise the next value is run, or, after the
//! last, the series ends unconverged (`exhausted`). The outcome depends only on the
//! results, which are deterministic, so it is the same for any worker count, interruption,
//! local run or Slurm. [`crate::campaign::Store::settle_series`] applies it to the ledger.

use std::collections::BTreeMap;

use serde::{Deserialize, Serialize};

use crate::analysis::ensemble::t_interval;

/// One comparison of two neighbouring values at one grid point.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Check {
    /// Grid point, `rho_S/um^2 alpha_deg`.
    pub point: String,
    /// Observable (crate::campaign::spec::OBSERVABLES).
    pub observable: String,
    /// Pairs with both values finite.
    pub n: usize,
    /// Mean paired difference (refined - coarser), the observable's unit.
    pub mean: f64,
    /// 95 % Student-t interval of the mean difference.
    pub lo: f64,
    /// Its upper end.
    pub hi: f64,
    /// Mean of the coarser value over the pairs.
    pub base_mean: f64,
    /// Relative tolerance.
    pub tolerance: f64,
    /// Defined (n >= 2) and the whole interval within +- tolerance x |base_mean|.
    pub within: bool,
}

/// Results of one value: (grid point, realization) -> observable -> value (finished jobs
/// only; a failed job has no values).
pub type Results = BTreeMap<(String, u32), BTreeMap<String, f64>>;

/// Compare the coarser value's results with the refined one's (see the module
/// documentation). Returns whether the coarser value converged, and the checks.
pub fn neighbours(
    tolerance: &BTreeMap<String, f64>,
    coarser: &Results,
    refined: &Results,
) -> (bool, Vec<Check>) {
    let mut points: Vec<&String> = coarser.keys().map(|(p, _)| p).collect();
    points.dedup();
    let mut checks = Vec::new();
    for point in points {
        for (obs, &tol) in tolerance {
            let (mut d, mut base) = (Vec::new(), Vec::new());
            for ((p, r), x0) in coarser {
                if p != point {
                    continue;
                }
                let a = x0.get(obs).copied().unwrap_or(f64::NAN);
                let b = refined
                    .get(&(p.clone(), *r))
                    .and_then(|x| x.get(obs))
                    .copied()
                    .unwrap_or(f64::NAN);
                if a.is_finite() && b.is_finite() {
                    d.push(b - a);
                    base.push(a);
                }
            }
            let i = t_interval(&d);
            let base_mean = base.iter().sum::<f64>() / base.len().max(1) as f64;
            let bound = tol * base_mean.abs();
            let within = d.len() >= 2 && i.lo.abs().max(i.hi.abs()) <= bound;
            checks.push(Check {
                point: point.clone(),
                observable: obs.clone(),
                n: d.len(),
                mean: i.mean,
                lo: i.lo,
                hi: i.hi,
                base_mean,
                tolerance: tol,
                within,
            });
        }
    }
    let defined: Vec<&Check> = checks.iter().filter(|c| c.n >= 2).collect();
    let converged = !defined.is_empty() && defined.iter().all(|c| c.within);
    (converged, checks)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn results(vals: &[f64]) -> Results {
        vals.iter()
            .enumerate()
            .map(|(r, v)| {
                (
                    ("50 60".to_string(), r as u32),
                    BTreeMap::from([("sigma_b".to_string(), *v)]),
                )
            })
            .collect()
    }

    #[test]
    fn converged_only_when_the_whole_interval_is_inside_the_tolerance() {
        let tol = BTreeMap::from([("sigma_b".to_string(), 0.05)]);
        let coarse = results(&[1.0, 1.2, 0.8, 1.0]);
        let close = results(&[1.01, 1.21, 0.81, 1.0]);
        let (ok, checks) = neighbours(&tol, &coarse, &close);
        assert!(ok, "{checks:?}");
        let far = results(&[1.1, 1.3, 0.9, 1.1]);
        assert!(!neighbours(&tol, &coarse, &far).0);
        // A noisy difference whose mean is small but whose interval is wide: not converged.
        let noisy = results(&[1.2, 1.0, 1.0, 0.8]);
        assert!(!neighbours(&tol, &coarse, &noisy).0);
        // No pairs: undefined, not converged.
        assert!(!neighbours(&tol, &coarse, &Results::new()).0);
    }
}
