//! Measurements on a compression: initial modulus, first stress peak, post-buckling stress
//! at strain 0.1, buckling half-wavelength per tube, and the orientation of the binormals
//! at the half-wavelength points (paper section 4.2, SPEC 7).
//!
//! Definitions (all on the recorded series, nominal stress in Pa, nominal strain from first
//! contact):
//! - the stress is smoothed by a centred moving average over a strain window of
//!   +- `SMOOTH_STRAIN` before any extremum is taken: tube ends that stick to the punch ring
//!   (a held end of a curved tube vibrates at ~1.5e3 rad/us, barely damped by the
//!   mass-proportional damping), a period being ~0.003 in strain at 3 m/s for a 3.5 um turf;
//! - modulus E: least-squares slope of stress against strain on the fixed window
//!   `SMOOTH_STRAIN` <= strain <= `E_WINDOW` (0.0025 .. 0.02), at least 4 samples, on the
//!   unsmoothed stress (the initial part, past the contact spike; a window tied to the
//!   peak strain proved fragile on noisy curves where a small early drop counts as a peak);
//! - first peak: the running maximum of the smoothed stress at the first sample where the
//!   smoothed stress falls `PEAK_DROP` (10 %) below it ("a stress peak followed by a drop"), searched from
//!   strain `PEAK_FROM` on: the first ends that stick hit the punch with its full speed and
//!   give a spike shorter than the smoothing window (the paper's "small spike following the
//!   initial contact"), which is not the collective buckling peak; if the stress never
//!   drops, the maximum up to strain 0.1 is reported with `peak_dropped = false`;
//! - sigma_b: smoothed stress interpolated at strain 0.1;
//! - half-wavelength of a tube: distance from the punch face down to the first (from the
//!   top) local minimum of the horizontal tangent magnitude |t_xy| / |t| along the tube,
//!   sampled at 8 points per element; lambda = 2 x half-wavelength, turf mean and standard
//!   deviation;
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

/// Upper end of the modulus window (strain).
pub const E_WINDOW: f64 = 0.02;

/// Relative drop of the smoothed stress below its running maximum that marks the first peak.
pub const PEAK_DROP: f64 = 0.10;

/// Strain from which the first peak is searched (past the initial contact spike).
pub const PEAK_FROM: f64 = 2.0 * SMOOTH_STRAIN;

/// Strain at which sigma_b is read (paper).
pub const SIGMA_B_STRAIN: f64 = 0.1;

/// Mechanical response of one compression.
#[derive(Debug, Clone, Serialize)]
pub struct Response {
    /// Initial modulus E, MPa.
    pub modulus_mpa: f64,
    /// Strain window of the modulus fit (upper end).
    pub modulus_window: f64,
    /// First stress peak, MPa.
    pub peak_stress_mpa: f64,
    /// Strain of the first peak.
    pub peak_strain: f64,
    /// Whether a drop of 5 % followed the peak.
    pub peak_dropped: bool,
    /// Stress at strain 0.1, MPa (NaN if the run stopped earlier).
    pub sigma_b_mpa: f64,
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

/// The samples after first contact as (strain, raw stress in Pa, smoothed stress in Pa):
/// the curve every measurement of [`response`] is taken on.
pub fn stress_curve(series: &[Sample]) -> (Vec<f64>, Vec<f64>, Vec<f64>) {
    let pts: Vec<&Sample> = series.iter().filter(|s| s.strain > 0.0).collect();
    let strain: Vec<f64> = pts.iter().map(|s| s.strain).collect();
    let raw: Vec<f64> = pts.iter().map(|s| s.stress).collect();
    let stress = smooth(&strain, &raw);
    (strain, raw, stress)
}

/// Stress-strain measurements from a compression series (samples after first contact).
pub fn response(series: &[Sample]) -> Response {
    let (strain, raw, stress) = stress_curve(series);
    // First peak.
    let mut best = f64::NEG_INFINITY;
    let mut best_i = 0;
    let mut dropped = false;
    for (i, &s) in stress.iter().enumerate() {
        if strain[i] < PEAK_FROM {
            continue;
        }
        if strain[i] > SIGMA_B_STRAIN && !dropped {
            break;
        }
        if s > best {
            best = s;
            best_i = i;
        } else if s < (1.0 - PEAK_DROP) * best && best > 0.0 {
            dropped = true;
            break;
        }
    }
    let peak_strain = strain.get(best_i).copied().unwrap_or(f64::NAN);
    // Modulus on the first linear part.
    let window = E_WINDOW;
    // (On the raw stress: the regression averages the ringing itself, and the moving average
    // is biased at the window's lower edge.)
    let (xs, ys): (Vec<f64>, Vec<f64>) = strain
        .iter()
        .zip(&raw)
        .filter(|(e, _)| **e >= SMOOTH_STRAIN && **e <= window)
        .map(|(e, s)| (*e, *s))
        .unzip();
    let modulus = if xs.len() >= 4 {
        fit_line(&xs, &ys).map_or(f64::NAN, |f| f.b)
    } else {
        f64::NAN
    };
    // sigma_b by linear interpolation.
    let mut sigma_b = f64::NAN;
    for i in 1..strain.len() {
        if strain[i - 1] <= SIGMA_B_STRAIN && strain[i] >= SIGMA_B_STRAIN {
            let t = (SIGMA_B_STRAIN - strain[i - 1]) / (strain[i] - strain[i - 1]).max(1e-300);
            sigma_b = stress[i - 1] + t * (stress[i] - stress[i - 1]);
            break;
        }
    }
    Response {
        modulus_mpa: modulus * 1e-6,
        modulus_window: window,
        peak_stress_mpa: best * 1e-6,
        peak_strain,
        peak_dropped: dropped,
        sigma_b_mpa: sigma_b * 1e-6,
    }
}

/// Half-wavelength of one tube below a punch at height `punch_z`: (arc length of the point,
/// distance below the punch, um), or None if the horizontal tangent has no interior minimum.
pub fn half_wavelength(tube: &Tube, punch_z: f64) -> Option<(f64, f64)> {
    let ne = tube.n_elem();
    let per = 8;
    // Sample from the top down.
    let mut vals = Vec::with_capacity(ne * per + 1);
    for k in (0..=ne * per).rev() {
        let e = (k / per).min(ne - 1);
        let xi = (k - e * per) as f64 / per as f64;
        let (r, t, _) = tube.eval(e, xi);
        let h = t.xy().norm() / t.norm();
        vals.push((k as f64 * tube.elem_len / per as f64, r.z, h));
    }
    for i in 1..vals.len() - 1 {
        if vals[i].2 < vals[i - 1].2 && vals[i].2 <= vals[i + 1].2 {
            return Some((vals[i].0, punch_z - vals[i].1));
        }
    }
    None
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
}

/// Wavelength of a compressed scene (needs a punch).
pub fn wavelength(scene: &Scene) -> Wavelength {
    let z = scene.punch.map_or(f64::NAN, |p| p.z);
    let per: Vec<Option<(f64, f64)>> = scene.tubes.iter().map(|t| half_wavelength(t, z)).collect();
    let lam: Vec<f64> = per.iter().flatten().map(|(_, d)| 2.0 * d).collect();
    let n = lam.len() as f64;
    let mean = lam.iter().sum::<f64>() / n;
    let var = lam.iter().map(|l| (l - mean).powi(2)).sum::<f64>() / (n - 1.0).max(1.0);
    Wavelength {
        mean_um: mean,
        std_um: var.sqrt(),
        tubes: lam.len(),
        points_s_um: per.iter().map(|p| p.map(|(s, _)| s)).collect(),
    }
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
    /// Label of the instant.
    pub instant: String,
    /// Mean resultant length of the doubled angles, 0 (isotropic) to 1 (parallel).
    pub alignment: f64,
    /// Mean axis angle in [0, pi), rad.
    pub mean_angle_rad: f64,
    /// Rose histogram: counts in 18 bins of 10 degrees over [0, 180).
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
        let th = b.y.atan2(b.x).rem_euclid(std::f64::consts::PI);
        c += (2.0 * th).cos();
        s += (2.0 * th).sin();
        n += 1;
        let bin = ((th / std::f64::consts::PI * 18.0) as usize).min(17);
        rose[bin] += 1;
    }
    let nf = n.max(1) as f64;
    Orientation {
        instant: instant.to_string(),
        alignment: (c * c + s * s).sqrt() / nf,
        mean_angle_rad: (0.5 * s.atan2(c)).rem_euclid(std::f64::consts::PI),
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
                Sample {
                    strain: e,
                    stress: f(e),
                    ..Default::default()
                }
            })
            .collect()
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
    }

    #[test]
    fn the_initial_contact_spike_is_not_the_first_peak() {
        // A 5 MPa one-sample spike at first contact, then the synthetic curve above.
        let mut s = series(|e| if e <= 0.04 { 40e6 * e } else { 1.6e6 });
        s[1].stress = 5e6;
        let r = response(&s);
        assert!(r.peak_strain > 0.03, "{}", r.peak_strain);
        assert!((r.modulus_mpa - 40.0).abs() < 6.0, "{}", r.modulus_mpa);
    }

    #[test]
    fn a_monotone_curve_has_no_dropped_peak() {
        let r = response(&series(|e| 10e6 * e));
        assert!(!r.peak_dropped);
        assert!((r.sigma_b_mpa - 1.0).abs() < 1e-9);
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
            t.q[2 * i] = Vec3::new(0.01 * (k * z).cos(), 0.0, z);
            t.q[2 * i + 1] = Vec3::new(-0.01 * k * (k * z).sin(), 0.0, 1.0);
        }
        // Top at z = 10 = 5 lambda: a crest where the tangent is vertical; the first
        // interior minimum below it is at 10 - lambda / 2.
        let (_, d) = half_wavelength(&t, 10.0).unwrap();
        assert!((d - lambda / 2.0).abs() < 0.03, "{d}");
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
        };
        for k in 0..12 {
            let ang = k as f64 * std::f64::consts::PI / 12.0;
            let mut t = Tube::straight(Vec3::zeros(), Vec3::z(), 10, 0.1);
            let dir = Vec3::new(ang.cos(), ang.sin(), 0.0);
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
    /// Tubes that had a half-wavelength point.
    pub wavelength_tubes: usize,
    /// Nominal strain of the state the wavelength was read at.
    pub wavelength_strain: f64,
    /// Binormal orientation at the instants of Fig. 14: generated, relaxed, before the first
    /// peak, strain 0.1 (those available).
    pub alignment: Vec<Orientation>,
}

fn snapshot_strain(label: &str) -> Option<f64> {
    label.strip_prefix("strain_").and_then(|s| s.parse().ok())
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
    Measurements {
        response,
        wavelength_um: wl.mean_um,
        wavelength_std_um: wl.std_um,
        wavelength_tubes: wl.tubes,
        wavelength_strain: crate::sim::stages::nominal_strain(at),
        alignment,
    }
}
