//! Ensemble statistics: a mean with a Student-t confidence interval, the difference of two
//! means with Welch's interval, and bootstrap intervals of the coefficients of a
//! straight-line fit over a fixed design of grid points.
//!
//! A campaign runs several realizations (turf seeds) of each parameter point; a report
//! quotes a measured quantity as the ensemble mean with a 95 % interval, because a handful
//! of realizations says little about the spread and nothing about its shape.
//!
//! Definitions:
//! - `n`: the number of finite values (non-finite values, a failed measurement's NaN, are
//!   excluded before anything is computed);
//! - `mean`: the arithmetic mean, summed in input order;
//! - `std`: the sample standard deviation, with n - 1 in the denominator;
//! - [`t_interval`], the interval of an ensemble mean everywhere in the reports and in the
//!   adaptive-ensemble rule: mean +- t(0.975, n-1) sd / sqrt(n). It assumes normality of
//!   the mean but, unlike the percentile bootstrap, does not shrink at small n;
//! - [`welch_interval`]: the same for the difference of two independent ensemble means;
//! - bootstrap ([`fit_interval`], and [`interval`] for comparison): [`BOOTSTRAP_RESAMPLES`]
//!   resamples of size n drawn with replacement; the statistic (the mean, or the fitted
//!   coefficients) is recomputed on each;
//! - `lo`, `hi` of a bootstrap: the 95 % *percentile* interval, the 2.5 % and 97.5 %
//!   quantiles of the resampled statistic. Quantile rule: sort the B values with
//!   `f64::total_cmp` and, for probability p, interpolate linearly between the order
//!   statistics at the zero-based positions floor(h) and floor(h) + 1, h = (B - 1) p
//!   (Hyndman and Fan's type 7, numpy's default "linear"); symmetric in p and 1 - p.
//!
//! Why not the bootstrap for a mean: the percentile interval of a mean is about
//! mean +- 1.96 sd sqrt((n-1)/n) / sqrt(n), narrower than the Student-t interval, and it
//! covers less than 95 %: about 90 % at n = 10 and 81 % at n = 4 for normal data (tested
//! below). An adaptive ensemble starts at 4 realizations and stops when the interval is
//! narrow enough, so an interval that undercovers there stops it early on a lucky draw; the
//! reports used it until 2026-12-17 (issue 12).
//!
//! Determinism: the resampling indices come from ChaCha8 keyed by an explicit seed (64 bits,
//! `SeedableRng::seed_from_u64`), integers below n are drawn from `next_u64` by the
//! widening-multiply rule with rejection (unbiased, independent of rand's distribution
//! code), every sum runs in a fixed order on one thread, and sorting uses a total order. The
//! same values and seed give the same bits. Reports derive their seeds with [`seed_for`]
//! from the campaign hash, so a report made twice is byte-identical.

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::Serialize;

use crate::analysis::fit::{LineFit, fit_line};

/// Number of bootstrap resamples B of [`interval`] and [`fit_interval`].
pub const BOOTSTRAP_RESAMPLES: usize = 2000;

/// Lower probability of the percentile interval (95 % two-sided).
const P_LO: f64 = 0.025;
/// Upper probability of the percentile interval.
const P_HI: f64 = 0.975;

/// A central value with its spread and a 95 % interval (Student-t, Welch or bootstrap: see
/// the function that made it and the module header).
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Interval {
    /// Number of finite values (of [`fit_interval`]: number of fitted points).
    pub n: usize,
    /// Mean of the finite values (of [`fit_interval`]: the coefficient fitted on the
    /// original points). NaN when n = 0.
    pub mean: f64,
    /// Sample standard deviation, n - 1 (of [`fit_interval`]: standard deviation of the
    /// bootstrap replicates). NaN when n < 2.
    pub std: f64,
    /// Lower end of the 95 % interval. NaN when n < 2.
    pub lo: f64,
    /// Upper end of the 95 % interval. NaN when n < 2.
    pub hi: f64,
}

impl Interval {
    /// The interval as a table cell with `digits` decimals: "mean [lo, hi]", the mean
    /// alone when the interval is undefined (n < 2), "-" without a mean.
    pub fn cell(&self, digits: usize) -> String {
        let d = digits;
        if !self.mean.is_finite() {
            return "-".into();
        }
        if self.lo.is_finite() {
            format!("{:.d$} [{:.d$}, {:.d$}]", self.mean, self.lo, self.hi)
        } else {
            format!("{:.d$}", self.mean)
        }
    }
}

impl Interval {
    /// Relative half width of the interval, (hi - lo) / 2 / |mean|: NaN when either end is
    /// NaN, infinite when the mean is zero.
    pub fn half_width_rel(&self) -> f64 {
        (self.hi - self.lo) / 2.0 / self.mean.abs()
    }

    /// `mean [lo, hi] (sd std, n n)` with `decimals` decimals, e.g.
    /// `12.3 [10.1, 14.2] (sd 2.0, n 6)`; a NaN part prints as `-`.
    pub fn fmt(&self, decimals: usize) -> String {
        let f = |v: f64| {
            if v.is_nan() {
                "-".to_string()
            } else {
                format!("{v:.decimals$}")
            }
        };
        format!(
            "{} [{}, {}] (sd {}, n {})",
            f(self.mean),
            f(self.lo),
            f(self.hi),
            f(self.std),
            self.n
        )
    }
}

/// A straight-line fit with bootstrap intervals of its coefficients, and the
/// least-squares intervals beside them.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct FitInterval {
    /// The fit y = a + b x on all original points.
    pub fit: LineFit,
    /// Intercept a: `mean` is `fit.a`, `std` and `lo`/`hi` come from the bootstrap.
    pub a: Interval,
    /// Slope b: `mean` is `fit.b`, `std` and `lo`/`hi` come from the bootstrap.
    pub b: Interval,
    /// Intercept a with its least-squares interval a +- t(0.975, n - 2) se_a (`std` is
    /// se_a).
    pub a_ls: Interval,
    /// Slope b with its least-squares interval b +- t(0.975, n - 2) se_b.
    pub b_ls: Interval,
}

/// Which interval a reported fit coefficient carries.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
pub enum FitIntervalKind {
    /// The stratified bootstrap over realizations within grid points.
    Bootstrap,
    /// The least-squares standard error, t(0.975, n - 2) se.
    LeastSquares,
}

impl FitIntervalKind {
    /// Its name in reports.
    pub fn name(self) -> &'static str {
        match self {
            FitIntervalKind::Bootstrap => "bootstrap",
            FitIntervalKind::LeastSquares => "least squares",
        }
    }
}

/// The wider of two intervals of one coefficient (a NaN width loses), with its kind: the
/// report's convention for fits. The bootstrap within grid points keeps each point's
/// realizations and so misses the law's misfit between points; the least-squares standard
/// error counts the misfit as scatter but assumes independent errors. Whichever is wider
/// is the honest one.
fn wider(boot: Interval, ls: Interval) -> (Interval, FitIntervalKind) {
    let (wb, wl) = (boot.hi - boot.lo, ls.hi - ls.lo);
    if wl > wb || (wb.is_nan() && !wl.is_nan()) {
        (ls, FitIntervalKind::LeastSquares)
    } else {
        (boot, FitIntervalKind::Bootstrap)
    }
}

impl FitInterval {
    /// The intercept's reported interval: the wider of the bootstrap and least-squares.
    pub fn a_reported(&self) -> (Interval, FitIntervalKind) {
        wider(self.a, self.a_ls)
    }

    /// The slope's reported interval: the wider of the bootstrap and least-squares.
    pub fn b_reported(&self) -> (Interval, FitIntervalKind) {
        wider(self.b, self.b_ls)
    }
}

/// The least-squares interval of a coefficient `v` with standard error `se` from a fit of
/// `n` points: v +- t(0.975, n - 2) se (NaN ends with fewer than 3 points).
fn ls_interval(v: f64, se: f64, n: usize) -> Interval {
    let h = if n > 2 { t975(n - 2) * se } else { f64::NAN };
    Interval {
        n,
        mean: v,
        std: se,
        lo: v - h,
        hi: v + h,
    }
}

/// The report seed of the quantity `label`: the first 8 bytes, little endian, of
/// blake3(`campaign_hash` + "\n" + `label`). Deriving seeds from the campaign hash (and not
/// from time or a counter) makes every interval of a report, and so the report, byte
/// identical however often and wherever it is made; distinct labels get independent
/// resampling streams.
pub fn seed_for(campaign_hash: &str, label: &str) -> u64 {
    let mut h = blake3::Hasher::new();
    h.update(campaign_hash.as_bytes());
    h.update(b"\n");
    h.update(label.as_bytes());
    let bytes = h.finalize();
    let mut first = [0u8; 8];
    first.copy_from_slice(&bytes.as_bytes()[..8]);
    u64::from_le_bytes(first)
}

/// Mean, sample standard deviation and 95 % bootstrap percentile interval of the mean of the
/// finite `values`, with [`BOOTSTRAP_RESAMPLES`] resamples keyed by `seed`. Reports use
/// [`t_interval`] (the module header says why); this one stays for comparison.
pub fn interval(values: &[f64], seed: u64) -> Interval {
    interval_with(values, seed, BOOTSTRAP_RESAMPLES)
}

/// [`interval`] with `resamples` bootstrap resamples instead of [`BOOTSTRAP_RESAMPLES`]
/// (`lo`/`hi` are NaN when `resamples` is 0).
pub fn interval_with(values: &[f64], seed: u64, resamples: usize) -> Interval {
    let v: Vec<f64> = values.iter().copied().filter(|x| x.is_finite()).collect();
    let n = v.len();
    let mean = mean_of(&v);
    let std = sample_std(&v);
    let (mut lo, mut hi) = (f64::NAN, f64::NAN);
    if n >= 2 && resamples > 0 {
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let mut means: Vec<f64> = (0..resamples)
            .map(|_| resample_mean(&v, &mut rng))
            .collect();
        (lo, hi) = percentile_interval(&mut means);
    }
    Interval {
        n,
        mean,
        std,
        lo,
        hi,
    }
}

/// Interval of the difference of two ensemble means, mean(a) - mean(b), from independent
/// samples: Welch's interval d +- t(0.975, nu) se with se = sqrt(s_a^2 / n_a + s_b^2 / n_b)
/// and nu the Welch-Satterthwaite degrees of freedom, rounded down (t falls with nu, so
/// rounding down widens the interval a little: conservative). Non-finite values are
/// excluded; `n` is the smaller of the two counts and `std` the standard error se; NaN
/// parts when either side has fewer than two values. Like [`t_interval`] it does not
/// shrink at small n, as a percentile bootstrap of the difference does.
pub fn welch_interval(a: &[f64], b: &[f64]) -> Interval {
    let fa: Vec<f64> = a.iter().copied().filter(|x| x.is_finite()).collect();
    let fb: Vec<f64> = b.iter().copied().filter(|x| x.is_finite()).collect();
    let mean = mean_of(&fa) - mean_of(&fb);
    let n = fa.len().min(fb.len());
    let (mut std, mut lo, mut hi) = (f64::NAN, f64::NAN, f64::NAN);
    if n >= 2 {
        let (na, nb) = (fa.len() as f64, fb.len() as f64);
        let (va, vb) = (sample_std(&fa).powi(2) / na, sample_std(&fb).powi(2) / nb);
        std = (va + vb).sqrt();
        let h = if std > 0.0 {
            let nu = (va + vb).powi(2) / (va * va / (na - 1.0) + vb * vb / (nb - 1.0));
            t975((nu.floor() as usize).max(1)) * std
        } else {
            0.0
        };
        (lo, hi) = (mean - h, mean + h);
    }
    Interval {
        n,
        mean,
        std,
        lo,
        hi,
    }
}

/// Bootstrap intervals of the coefficients of y = a + b x fitted (with
/// [`crate::analysis::fit::fit_line`]) over grid points: `groups[g]` holds the (x, y) of
/// every realization at grid point g.
///
/// Points with a non-finite coordinate are dropped, then groups left empty. The resampling
/// is stratified: the design (the set of grid points and the number of realizations at
/// each) is fixed, and each of the [`BOOTSTRAP_RESAMPLES`] resamples draws, within every
/// group, as many realizations as it has, with replacement, then refits on all drawn
/// points. A resample whose fit fails (all drawn x equal) is skipped, so `lo`/`hi`/`std`
/// come from the successful ones; if more than half fail, or the fit on the original points
/// fails, the result is None. The intervals' `n` is the number of points fitted.
pub fn fit_interval(groups: &[Vec<(f64, f64)>], seed: u64) -> Option<FitInterval> {
    let groups: Vec<Vec<(f64, f64)>> = groups
        .iter()
        .map(|g| {
            g.iter()
                .copied()
                .filter(|(x, y)| x.is_finite() && y.is_finite())
                .collect::<Vec<_>>()
        })
        .filter(|g| !g.is_empty())
        .collect();
    let (x, y): (Vec<f64>, Vec<f64>) = groups.iter().flatten().copied().unzip();
    let fit = fit_line(&x, &y)?;
    let n = x.len();
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let (mut bx, mut by) = (Vec::with_capacity(n), Vec::with_capacity(n));
    let (mut aa, mut bb) = (
        Vec::with_capacity(BOOTSTRAP_RESAMPLES),
        Vec::with_capacity(BOOTSTRAP_RESAMPLES),
    );
    for _ in 0..BOOTSTRAP_RESAMPLES {
        bx.clear();
        by.clear();
        for g in &groups {
            for _ in 0..g.len() {
                let (px, py) = g[below(&mut rng, g.len())];
                bx.push(px);
                by.push(py);
            }
        }
        if let Some(f) = fit_line(&bx, &by) {
            aa.push(f.a);
            bb.push(f.b);
        }
    }
    let failed = BOOTSTRAP_RESAMPLES - aa.len();
    if 2 * failed > BOOTSTRAP_RESAMPLES {
        return None;
    }
    let coef = |centre: f64, mut reps: Vec<f64>| {
        let std = sample_std(&reps);
        let (lo, hi) = percentile_interval(&mut reps);
        Interval {
            n,
            mean: centre,
            std,
            lo,
            hi,
        }
    };
    Some(FitInterval {
        fit,
        a: coef(fit.a, aa),
        b: coef(fit.b, bb),
        a_ls: ls_interval(fit.a, fit.se_a, n),
        b_ls: ls_interval(fit.b, fit.se_b, n),
    })
}

/// A statistic of the ensemble-mean curve with its 95 % percentile bootstrap interval over
/// realizations: `curves[r]` holds realization r's values on a common grid (all of one
/// length); the mean curve (pointwise mean in realization order) is `stat`'s argument, and
/// each of [`BOOTSTRAP_RESAMPLES`] resamples draws the realizations with replacement and
/// recomputes it. `mean` is `stat` of the mean of all curves, `std` the replicates'
/// standard deviation, `n` the number of curves (NaN ends with fewer than 2). For a `stat`
/// linear in the curve (E over a window) this is the percentile bootstrap of the mean of
/// the per-realization statistics, which undercovers at small n (module header): reports
/// print the Student-t interval of that mean beside it.
pub fn mean_curve_interval(
    curves: &[Vec<f64>],
    stat: impl Fn(&[f64]) -> f64,
    seed: u64,
) -> Interval {
    let n = curves.len();
    let len = curves.first().map_or(0, Vec::len);
    let mean_of_draw = |idx: &mut dyn Iterator<Item = usize>| {
        let mut sum = vec![0.0; len];
        for i in idx {
            for (a, b) in sum.iter_mut().zip(&curves[i]) {
                *a += b;
            }
        }
        sum.iter().map(|x| x / n as f64).collect::<Vec<f64>>()
    };
    let centre = if n > 0 {
        stat(&mean_of_draw(&mut (0..n)))
    } else {
        f64::NAN
    };
    let (mut std, mut lo, mut hi) = (f64::NAN, f64::NAN, f64::NAN);
    if n >= 2 {
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let mut reps: Vec<f64> = (0..BOOTSTRAP_RESAMPLES)
            .map(|_| {
                let draws: Vec<usize> = (0..n).map(|_| below(&mut rng, n)).collect();
                stat(&mean_of_draw(&mut draws.into_iter()))
            })
            .collect();
        std = sample_std(&reps);
        (lo, hi) = percentile_interval(&mut reps);
    }
    Interval {
        n,
        mean: centre,
        std,
        lo,
        hi,
    }
}

/// Mean of one bootstrap resample of `v` (|v| draws with replacement, summed in draw order).
fn resample_mean(v: &[f64], rng: &mut ChaCha8Rng) -> f64 {
    let n = v.len();
    let mut s = 0.0;
    for _ in 0..n {
        s += v[below(rng, n)];
    }
    s / n as f64
}

/// Two-sided 95 % quantiles t(0.975, df) of Student's t for df = 1..=30 (standard
/// tables; df 1 and 2 are the closed forms tan(0.475 pi) and 0.95 sqrt(2 / 0.0975)).
const T975: [f64; 30] = [
    12.706, 4.303, 3.182, 2.776, 2.571, 2.447, 2.365, 2.306, 2.262, 2.228, 2.201, 2.179, 2.160,
    2.145, 2.131, 2.120, 2.110, 2.101, 2.093, 2.086, 2.080, 2.074, 2.069, 2.064, 2.060, 2.056,
    2.052, 2.048, 2.045, 2.042,
];

/// t(0.975, df): the table up to 30, beyond it the Cornish-Fisher expansion to 1/df^3,
/// `z + (z^3 + z) / (4 df) + (5z^5 + 16z^3 + 3z) / (96 df^2) + (3z^7 + 19z^5 + 17z^3 - 15z) /
/// (384 df^3)` with z = 1.959964: 2.03951 at df = 31, as the exact value.
pub fn t975(df: usize) -> f64 {
    match df {
        0 => f64::NAN,
        1..=30 => T975[df - 1],
        _ => {
            let z = 1.959964f64;
            let n = df as f64;
            z + (z.powi(3) + z) / (4.0 * n)
                + (5.0 * z.powi(5) + 16.0 * z.powi(3) + 3.0 * z) / (96.0 * n * n)
                + (3.0 * z.powi(7) + 19.0 * z.powi(5) + 17.0 * z.powi(3) - 15.0 * z)
                    / (384.0 * n * n * n)
        }
    }
}

/// Mean, sample standard deviation and the 95 % Student-t interval
/// mean +- t(0.975, n-1) sd / sqrt(n) of the finite `values` (NaN ends when n < 2).
pub fn t_interval(values: &[f64]) -> Interval {
    let v: Vec<f64> = values.iter().copied().filter(|x| x.is_finite()).collect();
    let n = v.len();
    let mean = mean_of(&v);
    let std = sample_std(&v);
    let h = if n >= 2 {
        t975(n - 1) * std / (n as f64).sqrt()
    } else {
        f64::NAN
    };
    Interval {
        n,
        mean,
        std,
        lo: mean - h,
        hi: mean + h,
    }
}

/// Arithmetic mean in input order; NaN when empty.
fn mean_of(v: &[f64]) -> f64 {
    if v.is_empty() {
        return f64::NAN;
    }
    v.iter().sum::<f64>() / v.len() as f64
}

/// Sample standard deviation (n - 1), two-pass; NaN with fewer than two values.
fn sample_std(v: &[f64]) -> f64 {
    if v.len() < 2 {
        return f64::NAN;
    }
    let m = mean_of(v);
    let ss: f64 = v.iter().map(|x| (x - m) * (x - m)).sum();
    (ss / (v.len() - 1) as f64).sqrt()
}

/// The 95 % percentile interval (quantiles [`P_LO`], [`P_HI`]) of bootstrap replicates,
/// which it sorts.
fn percentile_interval(reps: &mut [f64]) -> (f64, f64) {
    reps.sort_by(f64::total_cmp);
    (quantile_sorted(reps, P_LO), quantile_sorted(reps, P_HI))
}

/// Quantile of probability `p` of ascending `sorted` values, type 7 (see the module header).
/// NaN when empty.
fn quantile_sorted(sorted: &[f64], p: f64) -> f64 {
    match sorted.len() {
        0 => f64::NAN,
        1 => sorted[0],
        len => {
            let h = (len - 1) as f64 * p;
            let k = (h.floor() as usize).min(len - 2);
            let frac = h - k as f64;
            sorted[k] + frac * (sorted[k + 1] - sorted[k])
        }
    }
}

/// Uniform integer in [0, n), n >= 1: the high word of next_u64 * n, rejecting the low
/// words below 2^64 mod n (Lemire's method), so every value has the same probability.
fn below(rng: &mut ChaCha8Rng, n: usize) -> usize {
    let n = n as u64;
    let mut m = u128::from(rng.next_u64()) * u128::from(n);
    if (m as u64) < n {
        let threshold = n.wrapping_neg() % n;
        while (m as u64) < threshold {
            m = u128::from(rng.next_u64()) * u128::from(n);
        }
    }
    (m >> 64) as usize
}

#[cfg(test)]
mod tests {

    #[test]
    fn t_quantiles_match_their_closed_forms_and_the_normal_limit() {
        // df = 1: Cauchy, tan(pi (0.975 - 0.5)); df = 2: (2p - 1) sqrt(2 / (4 p (1 - p))).
        let p: f64 = 0.975;
        let cauchy = crate::detmath::tan(std::f64::consts::PI * (p - 0.5));
        let two = (2.0 * p - 1.0) * (2.0 / (4.0 * p * (1.0 - p))).sqrt();
        assert!((t975(1) - cauchy).abs() < 1e-3, "{}", cauchy);
        assert!((t975(2) - two).abs() < 1e-3, "{}", two);
        // Decreasing in df, continuous at the end of the table, towards 1.96.
        for df in 1..200 {
            assert!(t975(df + 1) < t975(df), "df {df}");
        }
        // Exact t(0.975, 31) = 2.039513, t(0.975, 60) = 2.000298 (standard tables).
        assert!((t975(31) - 2.039513).abs() < 1e-4, "{}", t975(31));
        assert!((t975(60) - 2.000298).abs() < 1e-4, "{}", t975(60));
        assert!((t975(100_000) - 1.95996).abs() < 1e-4);
        assert!(t975(0).is_nan());
    }

    #[test]
    fn a_t_interval_is_mean_plus_minus_t_se() {
        let iv = t_interval(&[1.0, 2.0, 3.0, f64::NAN]);
        assert_eq!(iv.n, 3);
        assert_eq!(iv.mean, 2.0);
        assert!((iv.hi - 2.0 - 4.303 / 3f64.sqrt()).abs() < 1e-12);
        assert!((iv.lo + iv.hi - 4.0).abs() < 1e-12);
        let one = t_interval(&[5.0]);
        assert!(one.lo.is_nan() && one.hi.is_nan() && one.mean == 5.0);
    }

    use super::*;

    /// Normal deviates by Box-Muller from ChaCha8 (both of each pair are used).
    struct Normal {
        rng: ChaCha8Rng,
        spare: Option<f64>,
    }

    impl Normal {
        fn new(seed: u64) -> Self {
            Normal {
                rng: ChaCha8Rng::seed_from_u64(seed),
                spare: None,
            }
        }

        fn unit(&mut self) -> f64 {
            (self.rng.next_u64() >> 11) as f64 * (1.0 / (1u64 << 53) as f64)
        }

        fn sample(&mut self, mu: f64, sd: f64) -> f64 {
            if let Some(z) = self.spare.take() {
                return mu + sd * z;
            }
            // 1 - unit is in (0, 1], so the logarithm is finite.
            let r = (-2.0 * crate::detmath::ln(1.0 - self.unit())).sqrt();
            let t = 2.0 * std::f64::consts::PI * self.unit();
            self.spare = Some(r * crate::detmath::sin(t));
            mu + sd * r * crate::detmath::cos(t)
        }
    }

    #[test]
    fn percentile_interval_covers_the_mean_of_a_normal_at_the_expected_rate() {
        // Percentile bootstrap of a mean at n = 10: the interval is about
        // mean +- 1.96 sqrt(9/10) s / sqrt(10) = mean +- 1.859 s / sqrt(10), so its coverage
        // is P(|t_9| < 1.859) = 0.904 for normal data (a direct simulation with numpy gives
        // 0.906), not 0.95. With 400 samples the binomial sd is 0.015; [0.88, 0.98] rejects
        // a far too narrow interval (e.g. a standard deviation in place of the standard
        // error: ~0.5) and a far too wide one (~1.0).
        let (mu, sd) = (3.0, 2.0);
        let mut gen_ = Normal::new(0x5EED_DA7A);
        let trials = 400;
        let mut hits = 0;
        for t in 0..trials {
            let sample: Vec<f64> = (0..10).map(|_| gen_.sample(mu, sd)).collect();
            let iv = interval(&sample, 1000 + t as u64);
            assert!(iv.lo < iv.mean && iv.mean < iv.hi, "{iv:?}");
            if iv.lo <= mu && mu <= iv.hi {
                hits += 1;
            }
        }
        let coverage = hits as f64 / trials as f64;
        assert!((0.88..=0.98).contains(&coverage), "coverage {coverage}");
    }

    #[test]
    fn interval_is_deterministic_per_seed() {
        // Twelve continuous values: the 12-point bootstrap means are (almost surely) all
        // distinct numbers, so two seeds cannot give the same order statistics by accident
        // (with six round values they can: the resampled means then sit on a coarse lattice).
        let mut g = Normal::new(77);
        let v: Vec<f64> = (0..12).map(|_| g.sample(10.0, 3.0)).collect();
        let a = interval(&v, 42);
        let b = interval(&v, 42);
        let c = interval(&v, 43);
        for (p, q) in [(a.mean, b.mean), (a.std, b.std), (a.lo, b.lo), (a.hi, b.hi)] {
            assert_eq!(p.to_bits(), q.to_bits());
        }
        assert_eq!(a.mean.to_bits(), c.mean.to_bits());
        assert_ne!(a.lo.to_bits(), c.lo.to_bits());
        assert_ne!(a.hi.to_bits(), c.hi.to_bits());
        assert!(a.lo < a.mean && a.mean < a.hi, "{a:?}");
    }

    #[test]
    fn sample_statistics_match_a_hand_computation() {
        // Mean 3, squared deviations 4 + 1 + 0.25 + 0 + 16 + 6.25 = 27.5, sd = sqrt(27.5 / 5).
        let a = interval(&[1.0, 4.0, 2.5, 3.0, 7.0, 0.5], 42);
        assert_eq!(a.n, 6);
        assert!((a.mean - 3.0).abs() < 1e-15);
        assert!((a.std - (27.5f64 / 5.0).sqrt()).abs() < 1e-14);
        // Bootstrap means of six values lie strictly inside their extremes here.
        assert!(
            0.5 < a.lo && a.lo < 3.0 && 3.0 < a.hi && a.hi < 7.0,
            "{a:?}"
        );
    }

    #[test]
    fn non_finite_values_are_excluded_and_one_value_has_no_spread() {
        let clean = interval(&[2.0, 5.0, 4.0], 9);
        let dirty = interval(
            &[f64::NAN, 2.0, f64::INFINITY, 5.0, 4.0, f64::NEG_INFINITY],
            9,
        );
        assert_eq!(dirty.n, 3);
        assert_eq!(clean, dirty);
        let one = interval(&[f64::NAN, 1.5], 9);
        assert_eq!(one.n, 1);
        assert_eq!(one.mean, 1.5);
        assert!(one.std.is_nan() && one.lo.is_nan() && one.hi.is_nan());
        assert!(one.half_width_rel().is_nan());
        assert_eq!(one.fmt(1), "1.5 [-, -] (sd -, n 1)");
        let none = interval(&[f64::NAN], 9);
        assert_eq!(none.n, 0);
        assert!(none.mean.is_nan());
        // Equal values: a zero-width interval at the value.
        let flat = interval(&[2.0, 2.0, 2.0], 9);
        assert_eq!((flat.lo, flat.hi, flat.std), (2.0, 2.0, 0.0));
    }

    #[test]
    fn interval_helpers_format_and_scale() {
        let iv = Interval {
            n: 6,
            mean: 12.34,
            std: 2.0,
            lo: 10.1,
            hi: 14.2,
        };
        assert_eq!(iv.fmt(1), "12.3 [10.1, 14.2] (sd 2.0, n 6)");
        assert!((iv.half_width_rel() - 2.05 / 12.34).abs() < 1e-12);
        let neg = Interval { mean: -12.34, ..iv };
        assert!((neg.half_width_rel() - 2.05 / 12.34).abs() < 1e-12);
    }

    #[test]
    fn quantile_rule_interpolates_between_order_statistics() {
        let s = [0.0, 10.0, 20.0, 30.0, 40.0];
        assert_eq!(quantile_sorted(&s, 0.0), 0.0);
        assert_eq!(quantile_sorted(&s, 1.0), 40.0);
        assert_eq!(quantile_sorted(&s, 0.5), 20.0);
        assert!((quantile_sorted(&s, 0.1) - 4.0).abs() < 1e-12);
        assert!((quantile_sorted(&s, 0.975) - 39.0).abs() < 1e-12);
    }

    #[test]
    fn integers_below_n_are_uniform_and_in_range() {
        let mut rng = ChaCha8Rng::seed_from_u64(5);
        let mut counts = [0usize; 3];
        for _ in 0..30_000 {
            counts[below(&mut rng, 3)] += 1;
        }
        // Expected 10 000 each, binomial sd ~82.
        assert!(
            counts.iter().all(|&c| (9_600..=10_400).contains(&c)),
            "{counts:?}"
        );
        assert_eq!(below(&mut rng, 1), 0);
    }

    /// Grid x = 0..6, `reps` realizations of y = 1 + 2 x + noise at each.
    fn noisy_line(noise: f64, reps: usize, seed: u64) -> Vec<Vec<(f64, f64)>> {
        let mut g = Normal::new(seed);
        (0..6)
            .map(|i| {
                let x = i as f64;
                (0..reps)
                    .map(|_| (x, 1.0 + 2.0 * x + g.sample(0.0, noise)))
                    .collect()
            })
            .collect()
    }

    #[test]
    fn fit_interval_brackets_the_true_slope_at_the_expected_rate() {
        // Stratified percentile bootstrap, 8 realizations at each of 6 grid points: the
        // bootstrap variance of b is about (7/8) sigma^2 / Sxx (plug-in variance within each
        // group), so the interval is about b +- 1.83 se and covers the true slope in about
        // 93 % of data sets; 200 data sets (binomial sd 0.018) must give [0.87, 0.98]. Any one
        // data set misses with probability ~7 % (`noisy_line(0.5, 8, 11)` with resampling seed 7 does: b = 1.944, 1.6 se low,
        // with unusually small scatter within the groups), so a single data set proves little.
        let (mut hits, mut ratio) = (0, 0.0);
        let sets = 200;
        for s in 0..sets {
            let f = fit_interval(&noisy_line(0.5, 8, s), 500 + s).unwrap();
            assert_eq!(f.b.n, 48);
            assert_eq!((f.a.mean, f.b.mean), (f.fit.a, f.fit.b));
            assert!(f.b.lo < f.b.mean && f.b.mean < f.b.hi, "{f:?}");
            assert!(f.a.lo < f.a.mean && f.a.mean < f.a.hi, "{f:?}");
            if f.b.lo <= 2.0 && 2.0 <= f.b.hi {
                hits += 1;
            }
            ratio += f.b.std / f.fit.se_b;
        }
        let coverage = hits as f64 / sets as f64;
        assert!((0.87..=0.98).contains(&coverage), "coverage {coverage}");
        // The bootstrap spread of b is of the size of the least-squares standard error,
        // sqrt(7/8) = 0.935 of it on average.
        let ratio = ratio / sets as f64;
        assert!((0.85..=1.0).contains(&ratio), "std / se_b {ratio}");
    }

    #[test]
    fn fit_interval_width_scales_with_the_noise() {
        // The same noise draws scaled by 1/10 and the same resampling seed: every resampled
        // fit is linear in y, so the interval of b shrinks by exactly 10 (up to rounding)
        // around the true slope.
        let wide = fit_interval(&noisy_line(0.5, 8, 3), 7).unwrap();
        let narrow = fit_interval(&noisy_line(0.05, 8, 3), 7).unwrap();
        let (ww, wn) = (wide.b.hi - wide.b.lo, narrow.b.hi - narrow.b.lo);
        assert!(wn > 0.0 && (wn / ww - 0.1).abs() < 1e-9, "{wn} vs {ww}");
        assert!(((narrow.b.lo - 2.0) / (wide.b.lo - 2.0) - 0.1).abs() < 1e-9);
        assert!(narrow.b.lo < 2.0 && 2.0 < narrow.b.hi, "{:?}", narrow.b);
        // More realizations, independent noise: narrower (about 1/2 for 4x the points).
        let many = fit_interval(&noisy_line(0.5, 32, 4), 7).unwrap();
        assert!(
            many.b.hi - many.b.lo < 0.7 * ww,
            "{:?} vs {:?}",
            many.b,
            wide.b
        );
        assert_eq!(fit_interval(&noisy_line(0.5, 8, 3), 7).unwrap(), wide);
    }

    #[test]
    fn fit_interval_drops_empty_groups_and_fails_without_two_x() {
        let mut groups = noisy_line(0.1, 4, 3);
        let base = fit_interval(&groups, 1).unwrap();
        groups.insert(2, vec![]);
        groups.push(vec![(f64::NAN, 1.0)]);
        assert_eq!(fit_interval(&groups, 1).unwrap(), base);
        // One grid point: every x equal, no fit.
        assert!(fit_interval(&[vec![(1.0, 2.0), (1.0, 3.0)]], 1).is_none());
        assert!(fit_interval(&[], 1).is_none());
    }

    #[test]
    fn a_fit_reports_the_wider_interval_and_the_misfit_makes_least_squares_wider() {
        // A law that is not a line, y = x^2 at x = 1..6, with little scatter within each
        // point: the bootstrap within points sees only that scatter, so its interval of the
        // slope is far narrower than the least-squares one, which counts the misfit.
        let mut g = Normal::new(0x27);
        let groups: Vec<Vec<(f64, f64)>> = (1..=6)
            .map(|i| {
                let x = i as f64;
                (0..6).map(|_| (x, x * x + g.sample(0.0, 0.05))).collect()
            })
            .collect();
        let f = fit_interval(&groups, 11).unwrap();
        let w = |iv: &Interval| iv.hi - iv.lo;
        assert!(w(&f.b_ls) > 5.0 * w(&f.b), "{:?} {:?}", f.b_ls, f.b);
        let (b, kind) = f.b_reported();
        assert_eq!((b, kind), (f.b_ls, FitIntervalKind::LeastSquares));
        // Its ends are b +- t(0.975, 34) se_b.
        assert!((f.b_ls.hi - f.fit.b - t975(34) * f.fit.se_b).abs() < 1e-12);
        // On a true line with scatter only within points the two are alike, and the
        // reported one is the wider whichever it is.
        for s in 0..20 {
            let f = fit_interval(&noisy_line(0.5, 8, s), 900 + s).unwrap();
            for (boot, ls, (rep, _)) in
                [(f.a, f.a_ls, f.a_reported()), (f.b, f.b_ls, f.b_reported())]
            {
                assert_eq!(w(&rep), w(&boot).max(w(&ls)));
                assert!(w(&boot) / w(&ls) > 0.5 && w(&boot) / w(&ls) < 2.0);
            }
        }
    }

    #[test]
    fn mean_curve_interval_of_a_linear_statistic_is_the_bootstrap_of_the_mean() {
        // Curves on a 5-point grid; the statistic is their least-squares slope, linear in the
        // curve: the centre is the mean of the per-curve slopes, and with the same seed the
        // resamples are those of the bootstrap of the mean of the slopes.
        let grid = [0.0, 1.0, 2.0, 3.0, 4.0];
        let slope = |v: &[f64]| crate::analysis::measure::grid_slope(&grid, v).0;
        let mut g = Normal::new(5);
        let curves: Vec<Vec<f64>> = (0..6)
            .map(|_| {
                let b = g.sample(2.0, 0.5);
                grid.iter().map(|x| b * x + g.sample(0.0, 0.1)).collect()
            })
            .collect();
        let slopes: Vec<f64> = curves.iter().map(|c| slope(c)).collect();
        let iv = mean_curve_interval(&curves, slope, 9);
        let boot = interval(&slopes, 9);
        assert!((iv.mean - boot.mean).abs() < 1e-12, "{iv:?} {boot:?}");
        assert!((iv.lo - boot.lo).abs() < 1e-9 && (iv.hi - boot.hi).abs() < 1e-9);
        assert!(iv.lo < iv.mean && iv.mean < iv.hi);
        assert!(mean_curve_interval(&curves[..1], slope, 9).lo.is_nan());
    }

    #[test]
    fn report_seeds_are_stable_and_follow_the_definition() {
        let s = seed_for("c0ffee", "modulus");
        assert_eq!(s, seed_for("c0ffee", "modulus"));
        assert_ne!(s, seed_for("c0ffee", "peak"));
        assert_ne!(s, seed_for("c0ffef", "modulus"));
        // The separator keeps ("ab", "c") and ("a", "bc") apart.
        assert_ne!(seed_for("ab", "c"), seed_for("a", "bc"));
        let h = blake3::hash(b"c0ffee\nmodulus");
        let first: [u8; 8] = h.as_bytes()[..8].try_into().unwrap();
        assert_eq!(s, u64::from_le_bytes(first));
    }

    #[test]
    fn difference_interval_separates_shifted_ensembles_and_not_equal_ones() {
        // Two ensembles of 8 whose means differ by 10 standard deviations: the interval of
        // the difference excludes 0 and holds the true shift; two draws of one
        // distribution give an interval that contains 0.
        let base: Vec<f64> = (0..8)
            .map(|i| crate::detmath::sin(i as f64 * 0.7))
            .collect();
        let shifted: Vec<f64> = base.iter().map(|x| x + 7.0).collect();
        let d = welch_interval(&shifted, &base);
        assert!((d.mean - 7.0).abs() < 1e-12);
        assert!(d.lo > 0.0 && d.lo < 7.0 && d.hi > 7.0, "{d:?}");
        let other: Vec<f64> = (0..8)
            .map(|i| crate::detmath::sin(i as f64 * 0.7 + 0.35))
            .collect();
        let e = welch_interval(&other, &base);
        assert!(e.lo < 0.0 && e.hi > 0.0, "{e:?}");
        assert!(welch_interval(&[1.0], &base).lo.is_nan());
        // Two constant ensembles: a zero-width interval at the difference.
        let flat = welch_interval(&[2.0, 2.0], &[1.0, 1.0, 1.0]);
        assert_eq!((flat.lo, flat.mean, flat.hi), (1.0, 1.0, 1.0));
    }

    #[test]
    fn welch_interval_matches_a_hand_computation() {
        // a = 1..4: s_a^2 = 5/3, s_a^2/4 = 5/12; b = 2, 4, .., 10: s_b^2 = 10, s_b^2/5 = 2.
        // se = sqrt(29/12) = 1.55456; nu = (29/12)^2 / ((5/12)^2/3 + 2^2/4) = 5.5208,
        // rounded down to 5: t = 2.571; d = 2.5 - 6 = -3.5, half width 3.99678.
        let iv = welch_interval(&[1.0, 2.0, 3.0, 4.0], &[2.0, 4.0, 6.0, 8.0, 10.0, f64::NAN]);
        assert_eq!(iv.n, 4);
        assert!((iv.mean + 3.5).abs() < 1e-12, "{iv:?}");
        let se = (29.0f64 / 12.0).sqrt();
        assert!((iv.std - se).abs() < 1e-12, "{iv:?}");
        assert!((iv.hi - (-3.5 + 2.571 * se)).abs() < 1e-9, "{iv:?}");
        assert!((iv.lo - (-3.5 - 2.571 * se)).abs() < 1e-9, "{iv:?}");
    }

    #[test]
    fn at_four_realizations_the_t_interval_covers_and_the_percentile_bootstrap_does_not() {
        // Why ensemble means are quoted with Student-t intervals: at n = 4 (a campaign's
        // smallest ensemble) the percentile bootstrap is about mean +- 1.96 sqrt(3/4) s / 2,
        // coverage P(|t_3| < 1.697) = 0.812 for normal data, while the t interval has 0.95
        // by construction. Welch's interval of a difference of two such ensembles (equal
        // spreads, nu rounded down) covers at least 0.95. 600 trials: binomial sd <= 0.017.
        let (mu, sd) = (3.0, 2.0);
        let mut g = Normal::new(0xC0FF_EE04);
        let trials = 600;
        let (mut t_hits, mut boot_hits, mut welch_hits) = (0, 0, 0);
        for t in 0..trials {
            let a: Vec<f64> = (0..4).map(|_| g.sample(mu, sd)).collect();
            let b: Vec<f64> = (0..4).map(|_| g.sample(mu, sd)).collect();
            let ti = t_interval(&a);
            let bi = interval(&a, 5000 + t as u64);
            let wi = welch_interval(&a, &b);
            t_hits += (ti.lo <= mu && mu <= ti.hi) as usize;
            boot_hits += (bi.lo <= mu && mu <= bi.hi) as usize;
            welch_hits += (wi.lo <= 0.0 && 0.0 <= wi.hi) as usize;
        }
        let f = |h: usize| h as f64 / trials as f64;
        assert!(
            (0.91..=0.99).contains(&f(t_hits)),
            "t coverage {}",
            f(t_hits)
        );
        assert!(
            (0.72..=0.88).contains(&f(boot_hits)),
            "bootstrap coverage {}",
            f(boot_hits)
        );
        assert!(
            (0.93..=1.0).contains(&f(welch_hits)),
            "Welch coverage {}",
            f(welch_hits)
        );
    }
}
