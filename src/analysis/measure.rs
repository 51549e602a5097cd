//! Measurements on a compression: initial modulus, first stress peak and the load drop
//! after it, post-buckling stress at strain 0.1, the quasi-static balance, buckling
//! half-wavelength per tube, and the orientation of the binormals at the half-wavelength
//! points (paper section 4.2, SPEC 7). Definitions and the measurements behind them:
//! docs/compression.md.
//!
//! Every measurement is taken on the interval means of the series (`strain_mean`,
//! `stress_mean`: the punch force averaged over every step of a sample interval), never on
//! single-step values, which alias the fast ringing of the stuck ends into noise of either
//! sign. On that curve (samples after first contact, nominal stress in Pa):
//! - the stress is smoothed by a centred moving average over +- `SMOOTH_STRAIN` before any
//!   extremum is taken (the slower ringing, periods of ~0.003 in strain, survives the
//!   interval mean);
//! - first peak: the running maximum of the smoothed stress at the first sample where it
//!   falls `PEAK_DROP` (10 %) below it, searched from strain `PEAK_FROM` on, counting only
//!   maxima of at least `PEAK_MIN_FRACTION` (half) of the largest stress before strain 0.1
//!   (smaller ones are contact transients: the search restarts after them); if the stress
//!   never drops, the maximum up to strain 0.1 with `peak_dropped = false`;
//! - load drop: (peak - lowest smoothed stress after the peak up to strain 0.1) / peak;
//! - modulus E (the initial modulus): the least-squares slope of the interval-mean stress
//!   against strain over the fixed window `E_START`..`E_START + E_SPAN` (0.0025..0.0125) of
//!   nominal strain, whose origin is the punch height at the first stick of a tube end (the
//!   strain origin of the series), the stress interpolated linearly on a grid of step
//!   `E_GRID_STEP`. For a fixed window and grid that slope is a linear functional of the
//!   curve, so the mean of per-job E equals the E of the ensemble-mean curve on the same
//!   window ([`window_modulus`], [`grid_slope`]); a maximum over windows (the steepest
//!   window, kept as `modulus_steepest_window_mpa`) is biased upward by construction. The
//!   slope over the spans `E_SPANS` from the same start is reported beside it
//!   (`modulus_windows`). Other definitions kept for comparison: `modulus_fraction_mpa`,
//!   between 20 and 60 % of the peak; `modulus_fixed_window_mpa`, model 3's 0.0025..0.02
//!   on the samples; `modulus_secant_mpa`, peak stress over peak strain;
//!   `modulus_threshold_mpa`, 0.01 of strain from where the stress first reaches 10 % of
//!   the peak. E is undefined (NaN, flagged with the cause) where the curve does not cover
//!   the window, where the first peak comes before the window's end (the flag says when
//!   the stress was largest before the peak search began: impacts of the tube ends, as in
//!   straight turfs loaded end-on), or where the slope is <= 0 (docs/compression.md);
//! - sigma_b: mean of the mean stress over strain 0.1 +- `SIGMA_B_HALF_WINDOW`;
//! - balance: |mean punch force - mean support force| / |mean punch force| over the samples
//!   past strain 0.01 (support: base clamps plus substrate wall; quasi-statically equal);
//! - a value whose sign is physically impossible (E <= 0, a tensile sigma_b, a peak <= 0)
//!   is not a measurement but a failure of it: it is set to NaN and its cause is written
//!   into `flags`, so no table or fit uses it;
//! - half-wavelength of a tube: distance from the punch face down to the first (from the
//!   top) local minimum of the horizontal tangent magnitude |t_xy| / |t| along the tube,
//!   sampled at 8 points per element; lambda = 2 x half-wavelength, turf mean, standard
//!   deviation and quartiles over tubes; the same rule is applied to the relaxed turf
//!   (below the punch face at first contact, the strain origin: before compression) and
//!   just before the first peak (`wavelengths`), beside the paper's other wording, the
//!   first point below the punch with a nearly vertical tangent: |t_xy| / |t| <=
//!   `VERTICAL_TANGENT` (0.1, within 5.7 deg of vertical) after the tangent has first
//!   tilted past it (a vertical stretch at the top is the tube's contact with the punch,
//!   not a wave);
//! - tube ends on the punch: the fraction of tubes whose top is held or stuck on the punch
//!   at the sample nearest the first peak and nearest strain 0.1;
//! - binormal orientation: at the arc length of each tube's half-wavelength point (from
//!   the strain-0.1 state) the binormal r' x r'' of the same material point in each snapshot
//!   is projected on x-y; its angle theta is axial data (the sign of a binormal is
//!   arbitrary), so the rose uses theta mod pi and the alignment number is the mean
//!   resultant length of the doubled angles |mean exp(2 i theta)| (0: isotropic, 1: all
//!   parallel).

use serde::Serialize;

use super::fit::fit_line;
use crate::model::{Scene, Tube, Vec3};
use crate::sim::Sample;

/// Half-width of the centred moving average of the stress, in nominal strain.
pub const SMOOTH_STRAIN: f64 = 0.0025;

/// Upper end of the fixed modulus window of `modulus_fixed_window_mpa` (strain).
pub const E_WINDOW: f64 = 0.02;

/// Fractions of the first peak stress between which E is fitted on the rising branch.
pub const E_FRACTIONS: (f64, f64) = (0.2, 0.6);

/// Load threshold (fraction of the first peak) that sets the strain origin of
/// `modulus_threshold_mpa`.
pub const THRESHOLD_FRACTION: f64 = 0.1;

/// Strain span of the fit of `modulus_threshold_mpa`.
pub const THRESHOLD_SPAN: f64 = 0.01;

/// Strain span of the windows of the steepest-window alternative
/// (`modulus_steepest_window_mpa`).
pub const STEEPEST_SPAN: f64 = 0.005;

/// Start of the strain window of E (`modulus_mpa`), nominal strain measured from the
/// strain origin (the punch height at the first stick of a tube end): past the first
/// ends' impact at contact, the same offset the steepest window and the fixed window
/// start at (the smoothing half-width).
pub const E_START: f64 = SMOOTH_STRAIN;

/// Strain span of the window of E: 0.0025..0.0125, before the first peak of every paper
/// turf with a rising branch (peaks at strain 0.018-0.03 in docs/compression.md), long
/// enough to average several end-recruitment steps and the slow ringing (period ~0.003).
pub const E_SPAN: f64 = 0.01;

/// Spans of the sensitivity of E to its window (`modulus_windows`), all from `E_START`.
pub const E_SPANS: [f64; 4] = [0.005, 0.01, 0.015, 0.02];

/// Step of the strain grid on which the stress is interpolated for E (nominal strain):
/// finer than the sample spacing of any campaign series (1.2e-4 on a 10 um turf at 3 m/s,
/// 3.3e-4 on the demo's 3.6 um tubes), so the slope weighs the curve, not the grid.
pub const E_GRID_STEP: f64 = 5e-5;

/// Relative drop of the smoothed stress below its running maximum that marks the first peak.
pub const PEAK_DROP: f64 = 0.10;

/// Smallest first peak, as a fraction of the largest smoothed stress before strain 0.1: a
/// running maximum followed by a 10 % fall that carries less is a contact transient (one
/// end's impact at first contact carries 10-30 % of a 50-tube turf's load), not the
/// collective buckling peak.
pub const PEAK_MIN_FRACTION: f64 = 0.5;

/// Strain from which the first peak is searched (past the initial contact spike).
pub const PEAK_FROM: f64 = 2.0 * SMOOTH_STRAIN;

/// Strain at which sigma_b is read (paper).
pub const SIGMA_B_STRAIN: f64 = 0.1;

/// Half-width of the strain window around `SIGMA_B_STRAIN` that sigma_b averages over.
pub const SIGMA_B_HALF_WINDOW: f64 = 0.005;

/// Strain from which the quasi-static balance is taken.
pub const BALANCE_FROM: f64 = 0.01;

/// Threshold of the vertical-tangent rule of the half-wavelength: a tangent with
/// |t_xy| / |t| at or below it is "nearly vertical" (within asin 0.1 = 5.7 deg).
pub const VERTICAL_TANGENT: f64 = 0.1;

/// Mechanical response of one compression.
#[derive(Debug, Clone, Serialize)]
pub struct Response {
    /// Initial modulus E, MPa: the least-squares slope of the interval-mean stress over
    /// the strain window `modulus_strains` (`E_START`..`E_START + E_SPAN` from the strain
    /// origin), linear in the curve; NaN when the measurement failed (see `flags`).
    pub modulus_mpa: f64,
    /// Strain window (start, end) of E, nominal strain (dimensionless).
    pub modulus_strains: (f64, f64),
    /// E's sensitivity to its window: the same slope over each span of `E_SPANS` from
    /// `E_START` (NaN only where the curve does not cover the window: no peak or impact
    /// test, unlike `modulus_mpa`).
    pub modulus_windows: Vec<WindowModulus>,
    /// Alternative: the steepest least-squares slope over `STEEPEST_SPAN` (0.005) of strain
    /// among the windows starting at every sample from `SMOOTH_STRAIN` and ending before the
    /// first peak, MPa (the headline E until 2026-12-22: a maximum over ~150 windows, biased
    /// upward). NaN where no window fits.
    pub modulus_steepest_window_mpa: f64,
    /// Strain window (start, end) of that steepest slope (dimensionless).
    pub modulus_steepest_window_strains: (f64, f64),
    /// Alternative: least-squares slope between the first samples at `E_FRACTIONS` (20 and
    /// 60 %) of the first peak, MPa.
    pub modulus_fraction_mpa: f64,
    /// Alternative: least-squares slope on the fixed window 0.0025..0.02, MPa.
    pub modulus_fixed_window_mpa: f64,
    /// Alternative: secant from the origin to the first peak, MPa.
    pub modulus_secant_mpa: f64,
    /// Alternative: least-squares slope over `THRESHOLD_SPAN` of strain from the strain
    /// origin where the smoothed stress first reaches `THRESHOLD_FRACTION` of the peak
    /// (ending earlier, at 80 % of the peak, on curves that peak sooner), MPa.
    pub modulus_threshold_mpa: f64,
    /// First stress peak (smoothed), MPa.
    pub peak_stress_mpa: f64,
    /// Nominal strain of the first peak (dimensionless).
    pub peak_strain: f64,
    /// Whether a drop of `PEAK_DROP` followed the peak.
    pub peak_dropped: bool,
    /// Relative load drop after the first peak (up to strain 0.1): (peak - lowest smoothed
    /// stress after it) / peak, dimensionless.
    pub load_drop: f64,
    /// Post-buckling stress at strain 0.1 (window +- `SIGMA_B_HALF_WINDOW`), MPa; NaN if
    /// the run stopped earlier or the measurement failed.
    pub sigma_b_mpa: f64,
    /// Quasi-static balance: |mean punch force - mean support force| / |mean punch force|
    /// past strain `BALANCE_FROM` (0.01), dimensionless.
    pub balance: f64,
    /// Largest nominal strain of the curve (dimensionless).
    pub max_strain: f64,
    /// Failed measurements, each with its cause (empty when all succeeded).
    pub flags: Vec<String>,
}

/// The slope of the stress over one strain window, for the sensitivity of E.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct WindowModulus {
    /// Start of the window, nominal strain (dimensionless).
    pub start: f64,
    /// End of the window, nominal strain (dimensionless).
    pub end: f64,
    /// Least-squares slope of the interval-mean stress over it, MPa (NaN where the curve
    /// does not cover the window).
    pub modulus_mpa: f64,
}

/// A strain window of E: `start`..`start + span`, nominal strain.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct StrainWindow {
    /// Start, nominal strain.
    pub start: f64,
    /// Span, nominal strain.
    pub span: f64,
}

impl StrainWindow {
    /// The window of the headline E.
    pub const E: StrainWindow = StrainWindow {
        start: E_START,
        span: E_SPAN,
    };

    /// End of the window.
    pub fn end(&self) -> f64 {
        self.start + self.span
    }

    /// The grid the stress is interpolated on: start + k `E_GRID_STEP`, k = 0..=m, with m
    /// the span over the step rounded to the nearest integer (at least 3: four points).
    pub fn grid(&self) -> Vec<f64> {
        let m = ((self.span / E_GRID_STEP).round() as usize).max(3);
        let h = self.span / m as f64;
        (0..=m).map(|k| self.start + k as f64 * h).collect()
    }
}

/// The curve (`strain` sorted ascending, `stress`) interpolated linearly at each strain of
/// `grid`; None when the curve does not cover the grid (its first strain above the grid's
/// first or its last below the grid's last). Linear in `stress` for fixed strains.
pub fn resample(strain: &[f64], stress: &[f64], grid: &[f64]) -> Option<Vec<f64>> {
    let (first, last) = (*strain.first()?, *strain.last()?);
    if grid.is_empty() || first > grid[0] || last < grid[grid.len() - 1] {
        return None;
    }
    let mut out = Vec::with_capacity(grid.len());
    for &e in grid {
        let i = strain.partition_point(|x| *x < e);
        let v = if strain[i] == e || i == 0 {
            stress[i]
        } else {
            let (a, b) = (i - 1, i);
            let t = (e - strain[a]) / (strain[b] - strain[a]);
            stress[a] + t * (stress[b] - stress[a])
        };
        out.push(v);
    }
    Some(out)
}

/// Least-squares (slope, intercept) of `values` against `grid`: slope = sum (x - mean x) y /
/// sum (x - mean x)^2, a fixed linear combination of the values, so the mean of the slopes
/// of several curves on one grid is the slope of their mean curve.
pub fn grid_slope(grid: &[f64], values: &[f64]) -> (f64, f64) {
    let n = grid.len() as f64;
    let mx = grid.iter().sum::<f64>() / n;
    let my = values.iter().sum::<f64>() / n;
    let sxx: f64 = grid.iter().map(|x| (x - mx).powi(2)).sum();
    let sxy: f64 = grid.iter().zip(values).map(|(x, y)| (x - mx) * y).sum();
    let b = sxy / sxx;
    (b, my - b * mx)
}

/// E over `window` of a curve (strain sorted, interval-mean stress in Pa): the
/// least-squares slope on the window's grid, Pa (NaN where the curve does not cover it).
pub fn window_modulus(strain: &[f64], stress: &[f64], window: StrainWindow) -> f64 {
    let grid = window.grid();
    resample(strain, stress, &grid).map_or(f64::NAN, |v| grid_slope(&grid, &v).0)
}

/// E over `window` of the ensemble-mean curve of `curves` (each (strain sorted,
/// interval-mean stress in Pa)), Pa: the curves are interpolated on the window's grid and
/// averaged there, then [`grid_slope`] is taken; by linearity it equals the mean of
/// [`window_modulus`] over the curves. NaN when any curve does not cover the window or
/// there is none.
pub fn mean_curve_modulus(curves: &[(Vec<f64>, Vec<f64>)], window: StrainWindow) -> f64 {
    let grid = window.grid();
    let mut sum = vec![0.0; grid.len()];
    for (e, s) in curves {
        let Some(v) = resample(e, s, &grid) else {
            return f64::NAN;
        };
        for (a, b) in sum.iter_mut().zip(v) {
            *a += b;
        }
    }
    if curves.is_empty() {
        return f64::NAN;
    }
    let n = curves.len() as f64;
    let mean: Vec<f64> = sum.iter().map(|x| x / n).collect();
    grid_slope(&grid, &mean).0
}

/// Centred moving average of `v` over |strain - strain_i| <= SMOOTH_STRAIN (strain sorted).
fn smooth(strain: &[f64], v: &[f64]) -> Vec<f64> {
    let (mut lo, mut hi) = (0usize, 0usize);
    let mut sum = 0.0;
    let mut out = Vec::with_capacity(v.len());
    for i in 0..v.len() {
        while hi < v.len() && strain[hi] <= strain[i] + SMOOTH_STRAIN {
            sum += v[hi];
            hi += 1;
        }
        while strain[lo] < strain[i] - SMOOTH_STRAIN {
            sum -= v[lo];
            lo += 1;
        }
        out.push(sum / (hi - lo) as f64);
    }
    out
}

/// The samples after first contact as (strain, interval-mean stress in Pa, smoothed
/// stress in Pa): the curve every measurement of [`response`] is taken on.
pub fn stress_curve(series: &[Sample]) -> (Vec<f64>, Vec<f64>, Vec<f64>) {
    let pts: Vec<&Sample> = series.iter().filter(|s| s.strain_mean > 0.0).collect();
    let strain: Vec<f64> = pts.iter().map(|s| s.strain_mean).collect();
    let raw: Vec<f64> = pts.iter().map(|s| s.stress_mean).collect();
    let stress = smooth(&strain, &raw);
    (strain, raw, stress)
}

/// Least-squares slope of the points with `lo <= strain <= hi` (at least 4), Pa.
fn slope_between(strain: &[f64], stress: &[f64], lo: f64, hi: f64) -> f64 {
    let (xs, ys): (Vec<f64>, Vec<f64>) = strain
        .iter()
        .zip(stress)
        .filter(|(e, _)| **e >= lo && **e <= hi)
        .map(|(e, s)| (*e, *s))
        .unzip();
    if xs.len() >= 4 {
        fit_line(&xs, &ys).map_or(f64::NAN, |f| f.b)
    } else {
        f64::NAN
    }
}

/// Stress-strain measurements from a compression series (samples after first contact).
pub fn response(series: &[Sample]) -> Response {
    let (strain, raw, stress) = stress_curve(series);
    let mut flags = Vec::new();
    let max_strain = strain.last().copied().unwrap_or(0.0);
    let (best, best_i, dropped) = first_peak(&strain, &stress);
    let mut peak_strain = strain.get(best_i).copied().unwrap_or(f64::NAN);
    let mut peak = best;
    if !(peak > 0.0) {
        flags.push(if best.is_finite() {
            format!(
                "peak: no compressive stress maximum past strain {PEAK_FROM} (largest smoothed stress {best:.3e} Pa)"
            )
        } else {
            format!(
                "peak: no sample between strain {PEAK_FROM} and {SIGMA_B_STRAIN} (the compression ends at strain {max_strain:.4})"
            )
        });
        peak = f64::NAN;
        peak_strain = f64::NAN;
    }
    // Load drop after the peak, up to strain 0.1.
    let load_drop = if peak.is_finite() {
        let low = stress[best_i..]
            .iter()
            .zip(&strain[best_i..])
            .filter(|(_, e)| **e <= SIGMA_B_STRAIN)
            .map(|(s, _)| *s)
            .fold(f64::INFINITY, f64::min);
        (peak - low) / peak
    } else {
        f64::NAN
    };
    let (modulus, windows) = modulus(&strain, &raw, (peak, peak_strain, dropped), &mut flags);
    // The steepest window (comparison only): the steepest least-squares slope over
    // STEEPEST_SPAN of strain on the rising branch, windows starting at every sample from
    // the end of the first smoothing window and ending before the peak.
    let mut steepest = f64::NAN;
    let mut strains = (f64::NAN, f64::NAN);
    if peak_strain.is_finite() {
        for &e in strain.iter().filter(|e| **e >= SMOOTH_STRAIN) {
            if e + STEEPEST_SPAN > peak_strain {
                break;
            }
            let sl = slope_between(&strain, &raw, e, e + STEEPEST_SPAN);
            if sl.is_finite() && !(sl <= steepest) {
                steepest = sl;
                strains = (e, e + STEEPEST_SPAN);
            }
        }
    }
    // Alternatives (comparison only; NaN where they do not apply, no flags). `reach(f)`: the
    // first sample of the rising branch, from the end of the first smoothing window, where
    // the smoothed stress reaches f of the peak (None without a peak: NaN compares false).
    let reach = |frac: f64| {
        (0..strain.len().min(best_i + 1))
            .find(|&i| strain[i] >= SMOOTH_STRAIN && stress[i] >= frac * peak)
    };
    let fraction = match (reach(E_FRACTIONS.0), reach(E_FRACTIONS.1)) {
        (Some(a), Some(b)) => slope_between(&strain, &raw, strain[a], strain[b]),
        _ => f64::NAN,
    };
    let fixed = slope_between(&strain, &raw, SMOOTH_STRAIN, E_WINDOW);
    let secant = peak / peak_strain;
    // From a load-threshold strain origin.
    let threshold = match (reach(THRESHOLD_FRACTION), reach(0.8)) {
        (Some(a), Some(b)) => {
            let hi = (strain[a] + THRESHOLD_SPAN).min(strain[b]);
            slope_between(&strain, &raw, strain[a], hi)
        }
        _ => f64::NAN,
    };
    let sigma_b = sigma_b(&strain, &raw, max_strain, &mut flags);
    let balance = balance(series);
    Response {
        modulus_mpa: modulus * 1e-6,
        modulus_strains: (StrainWindow::E.start, StrainWindow::E.end()),
        modulus_windows: windows,
        modulus_steepest_window_mpa: steepest * 1e-6,
        modulus_steepest_window_strains: strains,
        modulus_fraction_mpa: fraction * 1e-6,
        modulus_fixed_window_mpa: fixed * 1e-6,
        modulus_secant_mpa: secant * 1e-6,
        modulus_threshold_mpa: threshold * 1e-6,
        peak_stress_mpa: peak * 1e-6,
        peak_strain,
        peak_dropped: dropped,
        load_drop,
        sigma_b_mpa: sigma_b * 1e-6,
        balance,
        max_strain,
        flags,
    }
}

/// E over [`StrainWindow::E`] with its failures flagged (Pa), and the slopes over the
/// sensitivity spans `E_SPANS`. `raw`: the interval-mean stress (Pa); `peak` (Pa),
/// `peak_strain`, `dropped`: the first peak.
fn modulus(
    strain: &[f64],
    raw: &[f64],
    (peak, peak_strain, dropped): (f64, f64, bool),
    flags: &mut Vec<String>,
) -> (f64, Vec<WindowModulus>) {
    let windows = E_SPANS
        .iter()
        .map(|&span| {
            let w = StrainWindow {
                start: E_START,
                span,
            };
            WindowModulus {
                start: w.start,
                // 0.0025 + 0.015 is 0.017499999999999998 in binary; the window is 0.0175.
                end: (w.end() * 1e9).round() / 1e9,
                modulus_mpa: window_modulus(strain, raw, w) * 1e-6,
            }
        })
        .collect();
    let w = StrainWindow::E;
    let (lo, hi) = (w.start, w.end());
    let grid = w.grid();
    let Some(values) = resample(strain, raw, &grid) else {
        let (a, b) = (
            strain.first().copied().unwrap_or(f64::NAN),
            strain.last().copied().unwrap_or(f64::NAN),
        );
        flags.push(if b < hi {
            format!(
                "E: the compression ends at strain {b:.4}, before the end of the E window {lo}..{hi}"
            )
        } else {
            format!(
                "E: the first sample after contact is at strain {a:.4}, past the start of the E window {lo}..{hi} (sample interval too long)"
            )
        });
        return (f64::NAN, windows);
    };
    let (slope, _) = grid_slope(&grid, &values);
    let e = if dropped && peak_strain < hi {
        // Why the peak comes so early: the stress before the peak search starts, against
        // the peak.
        let early = strain
            .iter()
            .zip(raw)
            .filter(|(e, _)| **e < PEAK_FROM)
            .map(|(_, s)| *s)
            .fold(f64::NEG_INFINITY, f64::max);
        flags.push(if early > peak {
            format!(
                "E: the interval-mean stress is largest before strain {PEAK_FROM} ({:.3} MPa, above the first peak {:.3} MPa at strain {peak_strain:.4}) and falls after it: the response starts with the impacts of the tube ends on the punch (as in straight turfs, whose inextensible tubes loaded end-on have no axial compliance), not with a rising branch over the E window {lo}..{hi}; the first peak, load drop, sigma_b and the secant are still measured",
                early * 1e-6,
                peak * 1e-6
            )
        } else {
            format!(
                "E: the first peak (strain {peak_strain:.4}) comes before the end of the E window {lo}..{hi}: no rising branch that long"
            )
        });
        f64::NAN
    } else if slope <= 0.0 {
        flags.push(format!(
            "E: the slope over the E window {lo}..{hi} is {:.3} MPa <= 0: the stress does not rise there",
            slope * 1e-6
        ));
        f64::NAN
    } else {
        slope
    };
    (e, windows)
}

/// The first peak: (stress, its sample, whether a drop followed). The first running maximum
/// followed by a PEAK_DROP fall that carries at least PEAK_MIN_FRACTION of the largest
/// stress before strain 0.1; a fall after a smaller maximum (a contact transient) restarts
/// the search there. Without such a fall, the largest stress before strain 0.1.
fn first_peak(strain: &[f64], stress: &[f64]) -> (f64, usize, bool) {
    let in_search = |i: usize| strain[i] >= PEAK_FROM && strain[i] <= SIGMA_B_STRAIN;
    let (mut gmax, mut gmax_i) = (f64::NEG_INFINITY, 0);
    for (i, &s) in stress.iter().enumerate() {
        if in_search(i) && s > gmax {
            (gmax, gmax_i) = (s, i);
        }
    }
    let mut best = f64::NEG_INFINITY;
    let mut best_i = 0;
    let mut dropped = false;
    for (i, &s) in stress.iter().enumerate() {
        if strain[i] < PEAK_FROM {
            continue;
        }
        if strain[i] > SIGMA_B_STRAIN {
            break;
        }
        if s > best {
            best = s;
            best_i = i;
        } else if s < (1.0 - PEAK_DROP) * best && best > 0.0 {
            if best >= PEAK_MIN_FRACTION * gmax {
                dropped = true;
                break;
            }
            best = s;
            best_i = i;
        }
    }
    if !dropped {
        (best, best_i) = (gmax, gmax_i);
    }
    (best, best_i, dropped)
}

/// sigma_b: the mean stress over the window around strain 0.1 (NaN, with a flag, when the
/// run ends before the window, no sample falls in it, or the mean is tensile).
fn sigma_b(strain: &[f64], raw: &[f64], max_strain: f64, flags: &mut Vec<String>) -> f64 {
    let win: Vec<f64> = strain
        .iter()
        .zip(raw)
        .filter(|(e, _)| (**e - SIGMA_B_STRAIN).abs() <= SIGMA_B_HALF_WINDOW)
        .map(|(_, s)| *s)
        .collect();
    let mut sigma_b = f64::NAN;
    if max_strain < SIGMA_B_STRAIN + SIGMA_B_HALF_WINDOW {
        flags.push(format!(
            "sigma_b: the run ends at strain {max_strain:.4}, before {:.3}",
            SIGMA_B_STRAIN + SIGMA_B_HALF_WINDOW
        ));
    } else if win.is_empty() {
        flags.push(format!(
            "sigma_b: no sample within strain {SIGMA_B_STRAIN} +- {SIGMA_B_HALF_WINDOW} (sample interval too long)"
        ));
    } else {
        let m = win.iter().sum::<f64>() / win.len() as f64;
        if m < 0.0 {
            flags.push(format!(
                "sigma_b: tensile mean stress {:.4} MPa at strain {SIGMA_B_STRAIN}: a turf under compression does not pull the punch down on average; look for a defect in the series before reading it as adhesion",
                m * 1e-6
            ));
        } else {
            sigma_b = m;
        }
    }
    sigma_b
}

/// Quasi-static balance: |punch - support| / |punch| of the interval-mean forces from
/// strain BALANCE_FROM on.
fn balance(series: &[Sample]) -> f64 {
    let (mut fp, mut fs, mut n) = (0.0, 0.0, 0usize);
    for s in series.iter().filter(|s| s.strain_mean >= BALANCE_FROM) {
        fp += s.punch_force_mean;
        fs += s.support_force_mean;
        n += 1;
    }
    if n > 0 {
        (fp - fs).abs() / fp.abs()
    } else {
        f64::NAN
    }
}

/// The horizontal tangent magnitude |t_xy| / |t| of a tube from the top down, 8 points
/// per element: (arc length, height, value).
fn tangent_profile(tube: &Tube) -> Vec<(f64, f64, f64)> {
    let ne = tube.n_elem();
    let per = 8;
    let mut vals = Vec::with_capacity(ne * per + 1);
    for k in (0..=ne * per).rev() {
        let e = (k / per).min(ne - 1);
        let xi = (k - e * per) as f64 / per as f64;
        let (r, t, _) = tube.eval(e, xi);
        let h = t.xy().norm() / t.norm();
        vals.push((k as f64 * tube.elem_len / per as f64, r.z, h));
    }
    vals
}

/// Half-wavelength of one tube below a punch at height `punch_z`: (arc length of the point,
/// distance below the punch, um), or None if the horizontal tangent has no interior minimum.
pub fn half_wavelength(tube: &Tube, punch_z: f64) -> Option<(f64, f64)> {
    let vals = tangent_profile(tube);
    for i in 1..vals.len() - 1 {
        if vals[i].2 < vals[i - 1].2 && vals[i].2 <= vals[i + 1].2 {
            return Some((vals[i].0, punch_z - vals[i].1));
        }
    }
    None
}

/// Half-wavelength of one tube by the vertical-tangent rule: the first point from the top
/// where |t_xy| / |t| <= `VERTICAL_TANGENT` after it has first exceeded it, as (arc length,
/// distance below `punch_z`, um); None if the tangent never tilts past the threshold or
/// never comes back.
pub fn half_wavelength_vertical(tube: &Tube, punch_z: f64) -> Option<(f64, f64)> {
    let vals = tangent_profile(tube);
    let tilted = vals.iter().position(|v| v.2 > VERTICAL_TANGENT)?;
    vals[tilted..]
        .iter()
        .find(|v| v.2 <= VERTICAL_TANGENT)
        .map(|v| (v.0, punch_z - v.1))
}

/// Which point of a tube ends its half-wavelength.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum WavelengthRule {
    /// The first (from the top) local minimum of |t_xy| / |t| (the paper's "more
    /// precisely", the reported lambda).
    FirstMinimum,
    /// The first point with |t_xy| / |t| <= `VERTICAL_TANGENT` after the tangent has
    /// tilted past it (the paper's "nearest point where the tangent is (nearly) vertical").
    VerticalTangent,
}

impl WavelengthRule {
    /// Both rules, the reported one first.
    pub const ALL: [WavelengthRule; 2] = [
        WavelengthRule::FirstMinimum,
        WavelengthRule::VerticalTangent,
    ];

    /// Its name in files (`first_minimum`, `vertical_tangent`).
    pub fn name(self) -> &'static str {
        match self {
            WavelengthRule::FirstMinimum => "first_minimum",
            WavelengthRule::VerticalTangent => "vertical_tangent",
        }
    }

    /// The half-wavelength of a tube below `punch_z` by this rule.
    pub fn half_wavelength(self, tube: &Tube, punch_z: f64) -> Option<(f64, f64)> {
        match self {
            WavelengthRule::FirstMinimum => half_wavelength(tube, punch_z),
            WavelengthRule::VerticalTangent => half_wavelength_vertical(tube, punch_z),
        }
    }
}

/// Buckling wavelength over a turf at one state.
#[derive(Debug, Clone, Serialize)]
pub struct Wavelength {
    /// Mean lambda = 2 x half-wavelength, um.
    pub mean_um: f64,
    /// Standard deviation over tubes, um.
    pub std_um: f64,
    /// Tubes with a half-wavelength point.
    pub tubes: usize,
    /// Arc length of each tube's half-wavelength point (None where there is none), um.
    pub points_s_um: Vec<Option<f64>>,
    /// lambda of each tube that has a half-wavelength point, um (tube order).
    pub per_tube_um: Vec<f64>,
}

/// Quartiles (25, 50, 75 %) of `v` by linear interpolation between order statistics
/// (NaN for an empty slice).
pub fn quartiles(v: &[f64]) -> [f64; 3] {
    let mut s: Vec<f64> = v.iter().copied().filter(|x| x.is_finite()).collect();
    if s.is_empty() {
        return [f64::NAN; 3];
    }
    s.sort_by(f64::total_cmp);
    let at = |p: f64| {
        let x = p * (s.len() - 1) as f64;
        let (i, t) = (x.floor() as usize, x - x.floor());
        let j = (i + 1).min(s.len() - 1);
        s[i] + t * (s[j] - s[i])
    };
    [at(0.25), at(0.5), at(0.75)]
}

/// Wavelength of a compressed scene (needs a punch): the first-minimum rule below the
/// punch face.
pub fn wavelength(scene: &Scene) -> Wavelength {
    wavelength_below(
        scene,
        scene.punch.map_or(f64::NAN, |p| p.z),
        WavelengthRule::FirstMinimum,
    )
}

/// Wavelength of a scene by `rule`, the half-wavelengths measured down from height
/// `punch_z` (um).
pub fn wavelength_below(scene: &Scene, punch_z: f64, rule: WavelengthRule) -> Wavelength {
    let per: Vec<Option<(f64, f64)>> = scene
        .tubes
        .iter()
        .map(|t| rule.half_wavelength(t, punch_z))
        .collect();
    let lam: Vec<f64> = per.iter().flatten().map(|(_, d)| 2.0 * d).collect();
    let n = lam.len() as f64;
    let mean = lam.iter().sum::<f64>() / n;
    let var = lam.iter().map(|l| (l - mean).powi(2)).sum::<f64>() / (n - 1.0).max(1.0);
    Wavelength {
        mean_um: mean,
        std_um: var.sqrt(),
        tubes: lam.len(),
        points_s_um: per.iter().map(|p| p.map(|(s, _)| s)).collect(),
        per_tube_um: lam,
    }
}

/// lambda of one state by one rule (an entry of `Measurements::wavelengths`).
#[derive(Debug, Clone, Serialize)]
pub struct WavelengthAt {
    /// The state: `relaxed` (before compression, below the punch face at first contact),
    /// `before_peak` (the last strain snapshot below the first peak), `strain_0.1` (the
    /// state of `wavelength_um`).
    pub instant: String,
    /// The rule that ends each tube's half-wavelength.
    pub rule: WavelengthRule,
    /// Nominal strain of the state (dimensionless; 0 for the relaxed turf).
    pub strain: f64,
    /// Turf mean of lambda = 2 x half-wavelength, um (NaN when no tube has a point).
    pub mean_um: f64,
    /// Its standard deviation over tubes, um.
    pub std_um: f64,
    /// Median over tubes, um.
    pub median_um: f64,
    /// Tubes with a half-wavelength point by this rule.
    pub tubes: usize,
}

impl WavelengthAt {
    fn of(instant: &str, scene: &Scene, punch_z: f64, rule: WavelengthRule) -> WavelengthAt {
        let w = wavelength_below(scene, punch_z, rule);
        WavelengthAt {
            instant: instant.to_string(),
            rule,
            strain: crate::sim::stages::nominal_strain(scene),
            mean_um: w.mean_um,
            std_um: w.std_um,
            median_um: quartiles(&w.per_tube_um)[1],
            tubes: w.tubes,
        }
    }
}

/// The fraction of `tubes` tube ends on the punch at the sample of `series` nearest to
/// nominal strain `e` (interval-mean strain; NaN without samples after contact).
pub fn stuck_fraction(series: &[Sample], tubes: usize, e: f64) -> f64 {
    series
        .iter()
        .filter(|s| s.strain_mean > 0.0)
        .min_by(|a, b| {
            (a.strain_mean - e)
                .abs()
                .total_cmp(&(b.strain_mean - e).abs())
        })
        .map_or(f64::NAN, |s| s.stuck_ends / tubes as f64)
}

/// Binormal r' x r'' of a tube at arc length s (not normalised; zero where straight).
pub fn binormal_at(tube: &Tube, s: f64) -> Vec3 {
    let ne = tube.n_elem();
    let x = (s / tube.elem_len).clamp(0.0, ne as f64);
    let e = (x.floor() as usize).min(ne - 1);
    let (_, t, k) = tube.eval(e, x - e as f64);
    t.cross(&k)
}

/// Orientation of the binormals at given material points in one state.
#[derive(Debug, Clone, Serialize)]
pub struct Orientation {
    /// Label of the instant (`generated`, `relaxed`, `before_peak`, `strain_0.1`: the
    /// state the wavelength is read at, the final state of a run that ends earlier).
    pub instant: String,
    /// Mean resultant length of the doubled angles, dimensionless: 0 (isotropic) to 1
    /// (parallel).
    pub alignment: f64,
    /// Mean axis angle of the binormals projected on the substrate plane (x-y), from the
    /// x axis, in [0, pi), rad.
    pub mean_angle_rad: f64,
    /// Rose histogram: counts of tubes in 18 bins of 10 degrees over [0, 180).
    pub rose: Vec<u32>,
}

/// Binormal orientation of `scene` at the arc lengths `points` (one per tube, None skips).
pub fn orientation(instant: &str, scene: &Scene, points: &[Option<f64>]) -> Orientation {
    let mut rose = vec![0u32; 18];
    let (mut c, mut s, mut n) = (0.0, 0.0, 0usize);
    for (tube, p) in scene.tubes.iter().zip(points) {
        let Some(sp) = p else { continue };
        let b = binormal_at(tube, *sp);
        if b.xy().norm() < 1e-12 {
            continue;
        }
        let th = crate::detmath::atan2(b.y, b.x).rem_euclid(std::f64::consts::PI);
        c += crate::detmath::cos(2.0 * th);
        s += crate::detmath::sin(2.0 * th);
        n += 1;
        let bin = ((th / std::f64::consts::PI * 18.0) as usize).min(17);
        rose[bin] += 1;
    }
    let nf = n.max(1) as f64;
    Orientation {
        instant: instant.to_string(),
        alignment: (c * c + s * s).sqrt() / nf,
        mean_angle_rad: (0.5 * crate::detmath::atan2(s, c)).rem_euclid(std::f64::consts::PI),
        rose,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn series(f: impl Fn(f64) -> f64) -> Vec<Sample> {
        (0..=240)
            .map(|i| {
                let e = i as f64 * 0.0005;
                // The single-step values are garbage of either sign: every measurement
                // must read the interval means.
                Sample {
                    strain: e,
                    stress: if i % 2 == 0 { -5e6 } else { 5e6 },
                    strain_mean: e,
                    stress_mean: f(e),
                    punch_force_mean: f(e),
                    support_force_mean: f(e) * 0.99,
                    ..Default::default()
                }
            })
            .collect()
    }

    /// A stage recorded from per-step values, sampled every `every` steps and at its last
    /// step, as `sim::stages` does.
    fn sampled(steps: usize, every: usize, dt: f64, f: impl Fn(usize) -> f64) -> Vec<Sample> {
        let mut out = Vec::new();
        let (mut sum, mut n) = (0.0, 0usize);
        for i in 1..=steps {
            sum += f(i);
            n += 1;
            if i % every == 0 || i == steps {
                let m = sum / n as f64;
                out.push(Sample {
                    time: i as f64 * dt,
                    stress: f(i),
                    stress_mean: m,
                    strain_mean: 2.0 * m,
                    constraint_residual: i as f64,
                    ..Default::default()
                });
                (sum, n) = (0.0, 0);
            }
        }
        out
    }

    #[test]
    fn coarsening_a_series_gives_the_series_sampled_at_the_longer_interval() {
        // A ringing signal with a drift; 1010 steps so that both samplings end on a
        // partial interval (1010 = 5 x 200 + 10 = 1 x 800 + 210).
        let f = |i: usize| crate::detmath::sin(i as f64 * 0.7) * 3.0 + i as f64 * 1e-3;
        let fine = sampled(1010, 200, 2e-6, f);
        let coarse = sampled(1010, 800, 2e-6, f);
        let merged = coarsen(&fine, 4);
        assert_eq!(merged.len(), coarse.len());
        for (m, c) in merged.iter().zip(&coarse) {
            assert!((m.stress_mean - c.stress_mean).abs() < 1e-12, "{m:?} {c:?}");
            assert!((m.strain_mean - c.strain_mean).abs() < 1e-12);
            assert_eq!(m.time, c.time);
            assert_eq!(m.stress, c.stress);
            assert_eq!(m.constraint_residual, c.constraint_residual);
        }
        assert_eq!(coarsen(&fine, 1), fine);
    }

    #[test]
    fn modulus_peak_and_sigma_b_of_a_synthetic_curve() {
        // Linear at 40 MPa up to a peak at 0.04, then a drop to 60 % and a plateau.
        let s = series(|e| {
            if e <= 0.04 {
                40e6 * e
            } else if e <= 0.05 {
                1.6e6 * (1.0 - 40.0 * (e - 0.04))
            } else {
                0.96e6
            }
        });
        let r = response(&s);
        assert!((r.modulus_mpa - 40.0).abs() < 0.5, "{}", r.modulus_mpa);
        assert!((r.peak_strain - 0.04).abs() < 0.002, "{}", r.peak_strain);
        // The +-0.0025 strain moving average blunts the sharp peak: its mean over
        // [0.0375, 0.0425] is (3875 + 3800) Pa / 0.005 = 1.535 MPa.
        assert!(
            (r.peak_stress_mpa - 1.535).abs() < 0.01,
            "{}",
            r.peak_stress_mpa
        );
        assert!(r.peak_dropped);
        assert!((r.sigma_b_mpa - 0.96).abs() < 1e-9, "{}", r.sigma_b_mpa);
        // The curve is flat there, so the window's edges do not matter.
        // Smoothed minimum after the peak is the plateau: a 40 % drop.
        assert!(
            (r.load_drop - (1.0 - 0.96 / 1.535)).abs() < 0.01,
            "{}",
            r.load_drop
        );
        assert!((r.balance - 0.01).abs() < 1e-9, "{}", r.balance);
        assert!(r.flags.is_empty(), "{:?}", r.flags);
        // The alternatives on a straight rising branch agree with E.
        assert!((r.modulus_fraction_mpa - 40.0).abs() < 0.5);
        assert!((r.modulus_fixed_window_mpa - 40.0).abs() < 0.5);
    }

    #[test]
    fn impossible_signs_are_flagged_failures_not_numbers() {
        // A curve that rises, peaks and then turns tensile: sigma_b < 0 must be a flag.
        let r = response(&series(|e| {
            if e <= 0.04 {
                40e6 * e
            } else {
                1.6e6 - 60e6 * (e - 0.04)
            }
        }));
        assert!(r.sigma_b_mpa.is_nan());
        assert!(
            r.flags.iter().any(|f| f.starts_with("sigma_b: tensile")),
            "{:?}",
            r.flags
        );
        assert!(r.modulus_mpa > 0.0);
        // A curve that never becomes compressive has no peak and no modulus.
        let r = response(&series(|e| -1e6 * e));
        assert!(r.modulus_mpa.is_nan() && r.peak_stress_mpa.is_nan());
        assert!(
            r.flags.iter().any(|f| f.starts_with("peak:")),
            "{:?}",
            r.flags
        );
        assert!(r.flags.iter().any(|f| f.starts_with("E:")), "{:?}", r.flags);
    }

    #[test]
    fn the_initial_contact_spike_is_not_the_first_peak() {
        // A 5 MPa one-sample spike at first contact, then the synthetic curve above.
        let mut s = series(|e| if e <= 0.04 { 40e6 * e } else { 1.6e6 });
        s[1].stress_mean = 5e6;
        let r = response(&s);
        assert!(r.peak_strain > 0.03, "{}", r.peak_strain);
        // The spike is before E's window, which starts at strain 0.0025.
        assert!((r.modulus_mpa - 40.0).abs() < 0.5, "{}", r.modulus_mpa);
        assert!(r.flags.is_empty(), "{:?}", r.flags);
    }

    /// A compression curve with a known initial slope `e0` (Pa): a line rounding over
    /// 0.004 of strain into a peak at a random strain in 0.02..0.032, then a fall to half
    /// of it over 0.01 and a plateau; on it, end-recruitment steps (a staircase through
    /// the line: the stress jumps at random strains 0.00125-0.00375 apart and is the line's
    /// value at the middle of each step between jumps, so a step averages to the line),
    /// slow ringing (amplitude 0.04 MPa, period 0.0025-0.004 of strain, random phase) and
    /// sample noise (uniform, +-0.02 MPa); sampled at a random spacing 1e-4..3.5e-4 of
    /// strain (turfs of different heights) to strain 0.11.
    fn recruiting_curve(rng: &mut impl rand::RngExt, e0: f64) -> Vec<Sample> {
        let mut u = |a: f64, b: f64| a + (b - a) * rng.random::<f64>();
        let (de, ep, r) = (u(1e-4, 3.5e-4), u(0.02, 0.032), 0.004);
        let (amp, period, phase) = (0.04e6, u(0.0025, 0.004), u(0.0, std::f64::consts::TAU));
        let delta = 0.0025;
        let mut jumps = vec![-u(0.0, 1.0) * delta];
        while *jumps.last().unwrap() < 0.12 {
            let g = u(0.5, 1.5) * delta;
            jumps.push(jumps.last().unwrap() + g);
        }
        let peak = e0 * (ep - r / 2.0);
        let smooth = |e: f64| {
            if e <= ep - r {
                e0 * e
            } else if e <= ep {
                e0 * (e - (e - ep + r).powi(2) / (2.0 * r))
            } else {
                peak * (1.0 - 0.5 * ((e - ep) / 0.01).min(1.0))
            }
        };
        let offset = u(0.0, 1.0) * de;
        let n = ((0.11 - offset) / de) as usize;
        (1..=n)
            .map(|k| {
                let e = offset + k as f64 * de;
                let j = jumps.partition_point(|x| *x <= e);
                let stair = e0 * ((jumps[j - 1] + jumps[j]) / 2.0 - e);
                let ring = amp * crate::detmath::sin(std::f64::consts::TAU * e / period + phase);
                let noise = u(-0.02e6, 0.02e6);
                let s = smooth(e) + stair + ring + noise;
                Sample {
                    strain_mean: e,
                    stress_mean: s,
                    punch_force_mean: s,
                    support_force_mean: s,
                    ..Default::default()
                }
            })
            .collect()
    }

    #[test]
    fn e_is_unbiased_on_recruiting_curves_and_the_steepest_window_is_not() {
        use rand::SeedableRng;
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(27);
        let e0 = 40e6;
        let (mut new, mut steep) = (Vec::new(), Vec::new());
        for _ in 0..200 {
            let r = response(&recruiting_curve(&mut rng, e0));
            assert!(r.flags.is_empty(), "{:?}", r.flags);
            new.push(r.modulus_mpa / 40.0 - 1.0);
            steep.push(r.modulus_steepest_window_mpa / 40.0 - 1.0);
        }
        let mean = |v: &[f64]| v.iter().sum::<f64>() / v.len() as f64;
        let se = |v: &[f64]| {
            let m = mean(v);
            (v.iter().map(|x| (x - m).powi(2)).sum::<f64>() / (v.len() - 1) as f64).sqrt()
                / (v.len() as f64).sqrt()
        };
        let (bn, bs) = (mean(&new), mean(&steep));
        println!(
            "relative error of E over 200 curves: {:+.4} (se {:.4}); steepest 0.005 window: {:+.4} (se {:.4})",
            bn,
            se(&new),
            bs,
            se(&steep)
        );
        assert!(bn.abs() < 0.03, "E's mean relative error {bn}");
        // The steepest window picks the jumps and the ringing's rising flanks: biased
        // upward, by far more than its standard error and than E's error.
        assert!(bs > 0.15, "steepest window's mean relative error {bs}");
        assert!(bs - bn > 10.0 * se(&steep), "{bs} {bn}");
    }

    #[test]
    fn mean_of_per_job_e_is_e_of_the_ensemble_mean_curve() {
        use rand::SeedableRng;
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(3);
        let curves: Vec<Vec<Sample>> = (0..6).map(|_| recruiting_curve(&mut rng, 30e6)).collect();
        let per_job: Vec<f64> = curves.iter().map(|c| response(c).modulus_mpa).collect();
        let mean_e = per_job.iter().sum::<f64>() / per_job.len() as f64;
        let xy: Vec<(Vec<f64>, Vec<f64>)> = curves
            .iter()
            .map(|c| {
                let (e, raw, _) = stress_curve(c);
                (e, raw)
            })
            .collect();
        let of_mean = mean_curve_modulus(&xy, StrainWindow::E) * 1e-6;
        // The curves differ (different spacings, steps, ringing), so the identity is not
        // trivially true; it holds to rounding.
        let spread = per_job
            .iter()
            .fold(0.0f64, |a, e| a.max((e - mean_e).abs()));
        assert!(spread > 1.0, "{per_job:?}");
        assert!(
            (of_mean - mean_e).abs() < 1e-9 * mean_e,
            "{of_mean} against {mean_e}"
        );
        // The steepest window has no such identity: its mean is above the slope of the
        // mean curve over any 0.005 window.
        let steep = curves
            .iter()
            .map(|c| response(c).modulus_steepest_window_mpa)
            .sum::<f64>()
            / 6.0;
        assert!(steep > mean_e, "{steep} {mean_e}");
    }

    #[test]
    fn e_of_a_straight_turf_struck_end_on_is_flagged_with_the_cause() {
        // The interval-mean stress of a straight pi/8 turf: 1.5 MPa by strain 0.002 as the
        // first ends stick (impacts), falling to 0.3 MPa at 0.006 as they buckle, then a
        // slow rise at 10 MPa and a plateau.
        let r = response(&series(|e| {
            if e <= 0.002 {
                750e6 * e
            } else if e <= 0.006 {
                1.5e6 - 300e6 * (e - 0.002)
            } else {
                0.3e6 + 10e6 * (e - 0.006).min(0.03)
            }
        }));
        assert!(r.modulus_mpa.is_nan());
        let f = r.flags.iter().find(|f| f.starts_with("E:")).unwrap();
        assert!(f.contains("impacts of the tube ends"), "{f}");
        assert!(r.peak_dropped && r.peak_strain < 0.0075, "{r:?}");
        // What is defined there is still measured.
        assert!(r.sigma_b_mpa > 0.0 && r.modulus_secant_mpa > 0.0, "{r:?}");
        assert!(r.modulus_windows.iter().all(|w| w.modulus_mpa.is_finite()));
    }

    #[test]
    fn e_windows_and_their_failures() {
        // A line: every window gives its slope, and the windows are those stated.
        let r = response(&series(|e| 25e6 * e + 1e4));
        assert!((r.modulus_mpa - 25.0).abs() < 1e-9, "{}", r.modulus_mpa);
        assert_eq!(r.modulus_strains, (E_START, E_START + E_SPAN));
        assert_eq!(r.modulus_windows.len(), E_SPANS.len());
        for (w, span) in r.modulus_windows.iter().zip(E_SPANS) {
            // The end is rounded to 1e-9 (0.0025 + 0.015 is not 0.0175 in binary).
            assert_eq!(w.start, E_START);
            assert!((w.end - (E_START + span)).abs() < 1e-12, "{w:?}");
            assert!((w.modulus_mpa - 25.0).abs() < 1e-9);
        }
        // A peak before the window's end.
        let r = response(&series(
            |e| {
                if e <= 0.008 { 40e6 * e } else { 0.32e6 * 0.5 }
            },
        ));
        assert!(r.modulus_mpa.is_nan());
        assert!(
            r.flags
                .iter()
                .any(|f| f.starts_with("E: the first peak (strain 0.0")),
            "{:?}",
            r.flags
        );
        // A run that ends inside the window.
        let short: Vec<Sample> = series(|e| 40e6 * e)
            .into_iter()
            .filter(|s| s.strain_mean <= 0.01)
            .collect();
        let r = response(&short);
        assert!(r.modulus_mpa.is_nan());
        assert!(
            r.flags
                .iter()
                .any(|f| f.starts_with("E: the compression ends at strain 0.0100")),
            "{:?}",
            r.flags
        );
    }

    #[test]
    fn a_contact_transient_is_not_the_first_peak() {
        // A 0.3 MPa bump at strain 0.006-0.012 that falls by half, then the 40 MPa rise to
        // 1.6 MPa at 0.04 and the drop: the first peak is the second one (the bump's fall
        // is a 10 % drop, but after less than half of the largest stress).
        let r = response(&series(|e| {
            if e < 0.006 {
                0.0
            } else if e < 0.012 {
                0.3e6
            } else if e < 0.02 {
                0.15e6
            } else if e <= 0.04 {
                40e6 * e
            } else {
                0.96e6
            }
        }));
        assert!(r.peak_dropped);
        assert!((r.peak_strain - 0.04).abs() < 0.003, "{}", r.peak_strain);
    }

    #[test]
    fn a_monotone_curve_has_no_dropped_peak() {
        let r = response(&series(|e| 10e6 * e));
        assert!(!r.peak_dropped);
        // sigma_b averages the samples within 0.1 +- 0.005; the edge samples at 0.095 and
        // 0.105 fall in or out by rounding, which moves the mean of a 10 MPa slope by at
        // most half a sample spacing (0.00025) x 10 MPa.
        assert!((r.sigma_b_mpa - 1.0).abs() < 2.5e-3, "{}", r.sigma_b_mpa);
    }

    #[test]
    fn half_wavelength_of_a_sine_shaped_tube() {
        // x = A cos(2 pi z / lambda): horizontal tangent magnitude minimum (zero) where
        // sin(2 pi z / lambda) = 0, i.e. every lambda / 2 below the top crest.
        let (n, le) = (200, 0.05);
        let lambda = 2.0;
        let mut t = Tube::straight(Vec3::zeros(), Vec3::z(), n, le);
        for i in 0..=n {
            let z = i as f64 * le;
            let k = 2.0 * std::f64::consts::PI / lambda;
            t.q[2 * i] = Vec3::new(0.01 * crate::detmath::cos(k * z), 0.0, z);
            t.q[2 * i + 1] = Vec3::new(-0.01 * k * crate::detmath::sin(k * z), 0.0, 1.0);
        }
        // Top at z = 10 = 5 lambda: a crest where the tangent is vertical; the first
        // interior minimum below it is at 10 - lambda / 2.
        let (_, d) = half_wavelength(&t, 10.0).unwrap();
        assert!((d - lambda / 2.0).abs() < 0.03, "{d}");
    }

    #[test]
    fn vertical_tangent_rule_of_a_sine_shaped_tube() {
        // x = A cos(2 pi z / lambda), A = 0.1, lambda = 2: vertical at the top crest
        // (z = 10), |t_xy| / |t| = A k |sin| / sqrt(1 + (A k sin)^2) peaks at 0.30 and is
        // back at 0.1 where A k |sin(k z')| = 0.1 / sqrt(0.99), |sin| = 0.31991: z' = (pi
        // - asin 0.31991) / k = 0.8964 below the top (the first minimum is at 1).
        let (n, le) = (200, 0.05);
        let (a, lambda) = (0.1, 2.0);
        let k = 2.0 * std::f64::consts::PI / lambda;
        let mut t = Tube::straight(Vec3::zeros(), Vec3::z(), n, le);
        for i in 0..=n {
            let z = i as f64 * le;
            t.q[2 * i] = Vec3::new(a * crate::detmath::cos(k * z), 0.0, z);
            t.q[2 * i + 1] = Vec3::new(-a * k * crate::detmath::sin(k * z), 0.0, 1.0);
        }
        let (_, d) = half_wavelength_vertical(&t, 10.0).unwrap();
        assert!((d - 0.8964).abs() < 0.01, "{d}");
        let (_, dm) = half_wavelength(&t, 10.0).unwrap();
        assert!((dm - 1.0).abs() < 0.03 && d < dm, "{dm}");
        // A straight vertical tube never tilts: no point by this rule.
        let s = Tube::straight(Vec3::zeros(), Vec3::z(), 10, 0.1);
        assert!(half_wavelength_vertical(&s, 1.0).is_none());
    }

    #[test]
    fn stuck_fraction_reads_the_sample_nearest_the_strain() {
        let s: Vec<Sample> = (1..=10)
            .map(|i| Sample {
                strain_mean: i as f64 * 0.01,
                stuck_ends: i as f64,
                ..Default::default()
            })
            .collect();
        assert_eq!(stuck_fraction(&s, 20, 0.031), 0.15);
        assert_eq!(stuck_fraction(&s, 20, 0.1), 0.5);
        assert!(stuck_fraction(&[], 20, 0.1).is_nan());
    }

    #[test]
    fn alignment_is_one_for_parallel_and_small_for_spread_binormals() {
        // Planar arcs in the x-z plane all have binormal along y.
        let mut scene = Scene {
            params: Default::default(),
            cell: [1.0, 1.0],
            tubes: Vec::new(),
            time: 0.0,
            step: 0,
            punch: None,
            generation: Default::default(),
            diagnostics: Default::default(),
            friction: Vec::new(),
        };
        for k in 0..12 {
            let ang = k as f64 * std::f64::consts::PI / 12.0;
            let mut t = Tube::straight(Vec3::zeros(), Vec3::z(), 10, 0.1);
            let dir = Vec3::new(crate::detmath::cos(ang), crate::detmath::sin(ang), 0.0);
            for i in 0..=10 {
                let s = i as f64 * 0.1;
                t.q[2 * i] += dir * (0.1 * s * s);
                t.q[2 * i + 1] += dir * (0.2 * s);
            }
            scene.tubes.push(t);
        }
        let pts = vec![Some(0.5); 12];
        let spread = orientation("x", &scene, &pts);
        assert!(spread.alignment < 0.1, "{}", spread.alignment);
        assert_eq!(spread.rose.iter().sum::<u32>(), 12);
        let first = scene.tubes[0].clone();
        scene.tubes = vec![first; 12];
        let par = orientation("x", &scene, &pts);
        assert!((par.alignment - 1.0).abs() < 1e-12);
    }
}

/// Everything `scene measure` reports for a finished (or stopped) compression.
#[derive(Debug, Clone, Serialize)]
pub struct Measurements {
    /// Stress-strain measurements.
    #[serde(flatten)]
    pub response: Response,
    /// Mean buckling wavelength lambda at strain 0.1 (or the last state), um.
    pub wavelength_um: f64,
    /// Its standard deviation over tubes, um.
    pub wavelength_std_um: f64,
    /// Number of tubes that had a half-wavelength point.
    pub wavelength_tubes: usize,
    /// Quartiles of lambda over tubes, um.
    pub wavelength_quartiles_um: [f64; 3],
    /// lambda of each tube with a half-wavelength point, um.
    pub wavelength_per_tube_um: Vec<f64>,
    /// Nominal strain of the state the wavelength was read at (dimensionless).
    pub wavelength_strain: f64,
    /// Binormal orientation at the instants of Fig. 14: generated, relaxed, before the first
    /// peak, strain 0.1 (those available).
    pub alignment: Vec<Orientation>,
    /// lambda about buckling: each rule (first minimum, vertical tangent) at each state
    /// available of the relaxed turf, before the first peak and at strain 0.1.
    pub wavelengths: Vec<WavelengthAt>,
    /// Fraction of the tube ends on the punch at the sample nearest the first peak
    /// (dimensionless; NaN without a peak).
    pub stuck_fraction_peak: f64,
    /// Fraction of the tube ends on the punch at the sample nearest strain 0.1
    /// (dimensionless; NaN when the run ends before strain 0.095).
    pub stuck_fraction_0_1: f64,
    /// Where the turf buckles: the local strain per band of relaxed height at every
    /// snapshot (None without a relaxed snapshot; `analysis::buckling`).
    pub buckling: Option<crate::analysis::buckling::Buckling>,
}

impl Measurements {
    /// lambda of `instant` by `rule` (None when it was not measured).
    pub fn wavelength_at(&self, instant: &str, rule: WavelengthRule) -> Option<&WavelengthAt> {
        self.wavelengths
            .iter()
            .find(|w| w.instant == instant && w.rule == rule)
    }
}

fn snapshot_strain(label: &str) -> Option<f64> {
    label.strip_prefix("strain_").and_then(|s| s.parse().ok())
}

/// The series as a run sampling every `k` intervals would have recorded it: consecutive
/// groups of `k` samples merged into one, for a sample-interval study on runs already made
/// (docs/convergence.md). The interval means of a group are averaged with the weight of
/// each sample's interval (its time since the previous sample; the first sample of the
/// series takes its successor's interval), which is the mean over the merged interval up
/// to rounding; the instantaneous values, the time and the counts are the group's last
/// sample's, the residual the group's worst. A final partial group is merged too, as a run
/// samples at its last step. `k` = 0 or 1 returns the series unchanged.
pub fn coarsen(series: &[Sample], k: usize) -> Vec<Sample> {
    if k <= 1 || series.is_empty() {
        return series.to_vec();
    }
    let interval = |i: usize| -> f64 {
        match i {
            0 if series.len() > 1 => series[1].time - series[0].time,
            0 => 1.0,
            _ => series[i].time - series[i - 1].time,
        }
    };
    let mut out = Vec::with_capacity(series.len().div_ceil(k));
    for (g, group) in series.chunks(k).enumerate() {
        let weights: Vec<f64> = (0..group.len()).map(|j| interval(g * k + j)).collect();
        let total: f64 = weights.iter().sum();
        let mean = |f: fn(&Sample) -> f64| -> f64 {
            group
                .iter()
                .zip(&weights)
                .map(|(s, w)| f(s) * w)
                .sum::<f64>()
                / total
        };
        let last = group[group.len() - 1];
        out.push(Sample {
            bending_energy_mean: mean(|s| s.bending_energy_mean),
            lj_energy_mean: mean(|s| s.lj_energy_mean),
            kinetic_energy_mean: mean(|s| s.kinetic_energy_mean),
            punch_force_mean: mean(|s| s.punch_force_mean),
            support_force_mean: mean(|s| s.support_force_mean),
            strain_mean: mean(|s| s.strain_mean),
            stress_mean: mean(|s| s.stress_mean),
            constraint_residual: group
                .iter()
                .map(|s| s.constraint_residual)
                .fold(0.0, f64::max),
            ..last
        });
    }
    out
}

/// The stress-strain measurements of a curve from any source (an experiment, another code,
/// a synthetic test), exactly as [`measure_compression`] measures a run's series: `strain`
/// is nominal strain from first contact (sorted ascending; samples at strain <= 0 are
/// ignored, as before first contact), `stress_pa` the nominal stress in Pa, read as the
/// interval means. What needs the turf or the support force is absent: `balance` and the
/// wavelength are NaN, no tubes, no binormal instants.
pub fn measure_curve(strain: &[f64], stress_pa: &[f64]) -> Measurements {
    let series: Vec<Sample> = strain
        .iter()
        .zip(stress_pa)
        .map(|(&e, &s)| Sample {
            strain: e,
            stress: s,
            strain_mean: e,
            stress_mean: s,
            punch_force_mean: f64::NAN,
            support_force_mean: f64::NAN,
            ..Default::default()
        })
        .collect();
    Measurements {
        response: response(&series),
        wavelength_um: f64::NAN,
        wavelength_std_um: f64::NAN,
        wavelength_tubes: 0,
        wavelength_quartiles_um: [f64::NAN; 3],
        wavelength_per_tube_um: Vec::new(),
        wavelength_strain: f64::NAN,
        alignment: Vec::new(),
        wavelengths: Vec::new(),
        stuck_fraction_peak: f64::NAN,
        stuck_fraction_0_1: f64::NAN,
        buckling: None,
    }
}

/// Measure a compression stage state (its series and snapshots).
pub fn measure_compression(state: &crate::sim::StageState) -> Measurements {
    let response = response(&state.series);
    // Wavelength at strain 0.1: the first snapshot at or beyond it, else the final state.
    let at = state
        .snapshots
        .iter()
        .find(|(l, _)| snapshot_strain(l).is_some_and(|e| e >= SIGMA_B_STRAIN - 1e-9))
        .map(|(_, s)| s)
        .unwrap_or(&state.scene);
    let wl = wavelength(at);
    let instants: Vec<(String, &Scene)> = {
        let mut v = Vec::new();
        for name in ["generated", "relaxed"] {
            if let Some((_, s)) = state.snapshots.iter().find(|(l, _)| l == name) {
                v.push((name.to_string(), s));
            }
        }
        // Just before the first peak: the last strain snapshot below the peak strain.
        if let Some((_, s)) = state
            .snapshots
            .iter()
            .rfind(|(l, _)| snapshot_strain(l).is_some_and(|e| e < response.peak_strain))
        {
            v.push(("before_peak".to_string(), s));
        }
        v.push(("strain_0.1".to_string(), at));
        v
    };
    let alignment = instants
        .iter()
        .map(|(name, s)| orientation(name, s, &wl.points_s_um))
        .collect();
    // lambda about buckling: the relaxed turf below the punch face at first contact (the
    // strain origin; the highest tube end where the punch never touched), the state
    // before the peak and strain 0.1 below the punch face, by both rules.
    let z0 = state
        .scene
        .punch
        .and_then(|p| p.z_first_contact)
        .unwrap_or_else(|| {
            state
                .scene
                .tubes
                .iter()
                .map(|t| t.pos(t.n_elem()).z)
                .fold(f64::NEG_INFINITY, f64::max)
        });
    let mut wavelengths = Vec::new();
    for (name, s) in &instants {
        let z = match name.as_str() {
            "relaxed" => z0,
            "generated" => continue,
            _ => s.punch.map_or(f64::NAN, |p| p.z),
        };
        for rule in WavelengthRule::ALL {
            wavelengths.push(WavelengthAt::of(name, s, z, rule));
        }
    }
    let tubes = state.scene.tubes.len();
    let stuck_fraction_peak = if response.peak_strain.is_finite() {
        stuck_fraction(&state.series, tubes, response.peak_strain)
    } else {
        f64::NAN
    };
    let stuck_fraction_0_1 = if response.max_strain >= SIGMA_B_STRAIN - SIGMA_B_HALF_WINDOW {
        stuck_fraction(&state.series, tubes, SIGMA_B_STRAIN)
    } else {
        f64::NAN
    };
    let buckling = crate::analysis::buckling::buckling(&state.snapshots, &state.scene)
        .map(|b| b.with_energy_events(&state.series));
    Measurements {
        response,
        wavelength_um: wl.mean_um,
        wavelength_std_um: wl.std_um,
        wavelength_tubes: wl.tubes,
        wavelength_quartiles_um: quartiles(&wl.per_tube_um),
        wavelength_per_tube_um: wl.per_tube_um.clone(),
        wavelength_strain: crate::sim::stages::nominal_strain(at),
        alignment,
        wavelengths,
        stuck_fraction_peak,
        stuck_fraction_0_1,
        buckling,
    }
}
