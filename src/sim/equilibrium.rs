//! When a relaxation has reached equilibrium (issue 28 item 3), read off its series.
//!
//! The paper relaxes "until the kinetic and strain energy are constant" (section 3). On a
//! series sampled every few hundred steps, "constant" is a statement over a window: at a
//! sample at time t, with the window (t - W, t] split into an early half A and a late half
//! B of W / 2 each (samples by their interval means, so every step counts once),
//!
//! - the potential-energy drift `drift = |U_B - U_A| / E_b,B`, U = E_bend + E_LJ the
//!   interval-mean potential energy averaged over each half, relative to the late half's
//!   bending energy E_b (the LJ energy is negative and may pass through zero, the bending
//!   energy is positive and of the same order), and
//! - the kinetic ratio `kinetic = K_B / E_b,B`, the late half's mean kinetic energy over its
//!   bending energy,
//!
//! must both be below their tolerances. The first sample at which they are is the time the
//! relaxation reached equilibrium; [`criterion_series`] gives both numbers at every sample
//! so that a caller can also say how far from it a relaxation ended. The criterion reads
//! only the series, which a checkpoint carries, so a resumed relaxation decides exactly as
//! an uninterrupted one.

use serde::{Deserialize, Serialize};

use super::state::Sample;

/// Tolerances of the equilibrium criterion (module text).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct EquilibriumCriterion {
    /// Window W, us (two halves of W / 2).
    pub window_us: f64,
    /// Largest potential-energy drift between the halves, relative to the bending energy.
    pub drift_tol: f64,
    /// Largest kinetic energy, relative to the bending energy.
    pub kinetic_tol: f64,
}

impl Default for EquilibriumCriterion {
    /// W = 0.02 us (a tenth of the paper's relaxation, 20 samples at the default sampling),
    /// drift 1e-3, kinetic 1e-3 (docs/model.md, "When a relaxation is done").
    fn default() -> Self {
        EquilibriumCriterion {
            window_us: 0.02,
            drift_tol: 1e-3,
            kinetic_tol: 1e-3,
        }
    }
}

/// The criterion's values at one sample.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct EquilibriumPoint {
    /// Time of the sample, us.
    pub time_us: f64,
    /// Potential-energy drift between the window's halves over the bending energy.
    pub drift: f64,
    /// Late half's kinetic energy over its bending energy.
    pub kinetic: f64,
}

impl EquilibriumPoint {
    /// Whether both values are within `c`'s tolerances (false for NaN values).
    pub fn holds(&self, c: &EquilibriumCriterion) -> bool {
        self.drift <= c.drift_tol && self.kinetic <= c.kinetic_tol
    }
}

/// Mean of `f` over the samples with time in (from, to].
fn half_mean(series: &[Sample], from: f64, to: f64, f: impl Fn(&Sample) -> f64) -> Option<f64> {
    let (mut sum, mut n) = (0.0, 0usize);
    for s in series.iter().filter(|s| s.time > from && s.time <= to) {
        sum += f(s);
        n += 1;
    }
    (n > 0).then(|| sum / n as f64)
}

/// The criterion's values at every sample of `series` whose window lies inside the series
/// (time >= first sample's time + W, each half holding at least one sample).
pub fn criterion_series(series: &[Sample], c: &EquilibriumCriterion) -> Vec<EquilibriumPoint> {
    let Some(first) = series.first() else {
        return Vec::new();
    };
    // The window starts at the first sample's interval: time 0 for a relaxation.
    let start = first.time - (series.get(1).map_or(0.0, |s| s.time) - first.time).max(0.0);
    let (w, h) = (c.window_us, 0.5 * c.window_us);
    // A sample time within a thousandth of the sample interval of the window's end counts.
    let eps = 1e-9 * w;
    series
        .iter()
        .filter(|s| s.time - start >= w - eps)
        .filter_map(|s| {
            let t = s.time;
            let u = |x: &Sample| x.bending_energy_mean + x.lj_energy_mean;
            let ua = half_mean(series, t - w - eps, t - h - eps, u)?;
            let ub = half_mean(series, t - h - eps, t, u)?;
            let eb = half_mean(series, t - h - eps, t, |x| x.bending_energy_mean)?;
            let kb = half_mean(series, t - h - eps, t, |x| x.kinetic_energy_mean)?;
            Some(EquilibriumPoint {
                time_us: t,
                drift: (ub - ua).abs() / eb.abs(),
                kinetic: kb / eb.abs(),
            })
        })
        .collect()
}

/// The first sample at which the criterion holds, if any.
pub fn first_equilibrium(series: &[Sample], c: &EquilibriumCriterion) -> Option<EquilibriumPoint> {
    criterion_series(series, c).into_iter().find(|p| p.holds(c))
}

/// What a relaxation's series says about equilibrium ([`summarize`]).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct EquilibriumSummary {
    /// The first sample time at which the criterion held, us; None if it never did.
    pub reached_us: Option<f64>,
    /// The criterion's values at the series' last sample; None when the series is shorter
    /// than one window.
    pub last: Option<EquilibriumPoint>,
}

/// [`criterion_series`] read once: when the criterion first held, and how far from it the
/// series ended.
pub fn summarize(series: &[Sample], c: &EquilibriumCriterion) -> EquilibriumSummary {
    let points = criterion_series(series, c);
    EquilibriumSummary {
        reached_us: points.iter().find(|p| p.holds(c)).map(|p| p.time_us),
        last: points.last().copied(),
    }
}

/// Whether the criterion holds at the last sample of `series`. Reads only the samples of
/// the last window (the stage asks this at every sample, so the whole series is never
/// rescanned).
pub fn holds_at_end(series: &[Sample], c: &EquilibriumCriterion) -> bool {
    let Some(last) = series.last() else {
        return false;
    };
    // The samples of the last window and a half: the values at the last sample read only
    // those (the same samples in the same order, so the same bits as on the whole series),
    // and a window reaching back to the series' start keeps its first interval.
    let from = series
        .partition_point(|s| s.time <= last.time - 1.5 * c.window_us)
        .saturating_sub(1);
    criterion_series(&series[from..], c)
        .last()
        .is_some_and(|p| p.time_us == last.time && p.holds(c))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::detmath::{exp, ln, sin};

    /// A synthetic relaxation sampled every 1 ns to `t_end`: bending energy relaxing as
    /// b0 + b1 exp(-t / tau), LJ energy -0.5 of it, kinetic energy k0 exp(-2 t / tau)
    /// plus a ringing part.
    fn synthetic(t_end: f64, tau: f64) -> Vec<Sample> {
        let n = (t_end / 1e-3).round() as usize;
        (1..=n)
            .map(|i| {
                let t = i as f64 * 1e-3;
                let b = 100.0 + 50.0 * exp(-t / tau);
                let k = 20.0 * exp(-2.0 * t / tau) * (1.0 + 0.5 * sin(t * 3e3).abs());
                Sample {
                    time: t,
                    bending_energy_mean: b,
                    lj_energy_mean: -0.5 * b,
                    kinetic_energy_mean: k,
                    ..Default::default()
                }
            })
            .collect()
    }

    #[test]
    fn the_criterion_fires_where_the_exponential_relaxation_has_settled() {
        let c = EquilibriumCriterion::default();
        let tau = 0.02;
        let series = synthetic(0.3, tau);
        let p = first_equilibrium(&series, &c).expect("reaches equilibrium");
        // The drift must hold at p, not a sample earlier, and fall monotonically after.
        let all = criterion_series(&series, &c);
        let i = all.iter().position(|q| q.time_us == p.time_us).unwrap();
        assert!(i > 0 && !all[i - 1].holds(&c), "first sample that holds");
        assert!(p.drift <= c.drift_tol && p.kinetic <= c.kinetic_tol);
        for w in all[i..].windows(2) {
            assert!(w[1].drift <= w[0].drift * (1.0 + 1e-9));
        }
        // Expected time: U = 0.5 b = 50 + 25 exp(-t / tau). The halves (t - W, t - W/2] and
        // (t - W/2, t] average exp(-s / tau) to exp(-c / tau) sinh(x) / x at their centres c =
        // t - 3W/4, t - W/4 (x = W / 4 tau), so the drift over E_b ~ 100 is
        // 0.25 (sinh(x) / x) (e^{3W/4tau} - e^{W/4tau}) exp(-t / tau), equal to drift_tol
        // at t = tau ln(that factor / drift_tol): 5.35 tau here (the kinetic ratio,
        // 0.26 exp(-2 t / tau), passes 1e-3 at 2.8 tau). Sampling every 1 ns and E_b's own
        // decay (a few per cent of 100 at that time) move it by less than 3 %.
        let (w, x) = (c.window_us / tau, c.window_us / (4.0 * tau));
        let sinh = 0.5 * (exp(x) - exp(-x));
        let factor = 0.25 * (sinh / x) * (exp(0.75 * w) - exp(0.25 * w));
        let expected = tau * ln(factor / c.drift_tol);
        assert!(
            (p.time_us - expected).abs() < 0.03 * expected,
            "equilibrium at {} us, expected about {expected} us",
            p.time_us
        );
    }

    #[test]
    fn a_relaxation_still_moving_or_too_short_never_reaches_it() {
        let c = EquilibriumCriterion::default();
        // Settles with tau = 0.2 us: by 0.2 us the energy still drifts by ~1e-2 per window.
        assert!(first_equilibrium(&synthetic(0.2, 0.2), &c).is_none());
        // Shorter than the window: no point at all.
        assert!(criterion_series(&synthetic(0.015, 0.001), &c).is_empty());
        // Constant energy but still-hot kinetic energy: the kinetic ratio blocks it.
        let hot: Vec<Sample> = (1..=100)
            .map(|i| Sample {
                time: i as f64 * 1e-3,
                bending_energy_mean: 100.0,
                lj_energy_mean: -50.0,
                kinetic_energy_mean: 1.0,
                ..Default::default()
            })
            .collect();
        let all = criterion_series(&hot, &c);
        assert!(!all.is_empty() && all.iter().all(|p| p.drift == 0.0 && !p.holds(&c)));
        assert!((all[0].kinetic - 0.01).abs() < 1e-15);
        // The window's first point is at t = W (the first sample's interval starts at 0).
        assert!(
            (all[0].time_us - c.window_us).abs() < 1e-12,
            "{}",
            all[0].time_us
        );
    }

    #[test]
    fn the_test_at_the_end_reads_the_last_window_as_the_whole_series_does() {
        // At every prefix of a settling series, the stage's test on the last window and a
        // half gives the whole series' verdict at its last sample (bit for bit: the same
        // samples in the same order), so stopping there is the same as scanning it all.
        let c = EquilibriumCriterion::default();
        let series = synthetic(0.3, 0.02);
        let mut fired = None;
        for n in 1..=series.len() {
            let prefix = &series[..n];
            let whole = criterion_series(prefix, &c)
                .last()
                .is_some_and(|p| p.time_us == prefix[n - 1].time && p.holds(&c));
            assert_eq!(holds_at_end(prefix, &c), whole, "prefix of {n} samples");
            if whole && fired.is_none() {
                fired = Some(prefix[n - 1].time);
            }
        }
        let s = summarize(&series, &c);
        assert_eq!(fired, s.reached_us);
        assert!(s.reached_us.is_some());
        assert_eq!(s.last.map(|p| p.time_us), series.last().map(|x| x.time));
        assert!(!holds_at_end(&[], &c));
    }
}
