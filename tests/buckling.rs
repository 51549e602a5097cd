//! The collective-buckling signature (issue 4, paper section 4.2 and Fig. 7): a small turf
//! under the flat punch first stiffens, reaches a stress peak, and then softens: the stress
//! drops well below the peak as the tubes buckle together, before the post-buckling plateau.
//!
//! Turf: 20 tubes of 30 elements (3 um), rho_S = 100 /um^2, alpha = pi/3, relaxed 0.05 us,
//! compressed at 3 m/s to strain 0.08. Two realizations, each must show the signature on
//! the measured curve (the smoothed stress of `analysis::measure`).
//!
//! Run with `cargo test --test buckling -- --nocapture` to see the numbers.

use turfsim::analysis::measure::{response, stress_curve};
use turfsim::contact::ContactEngine;
use turfsim::model::ModelParams;
use turfsim::sim::stages::{finish, start_compress, start_relax};
use turfsim::sim::{CompressSettings, Engine, RelaxSettings, StageState};
use turfsim::turf::{TurfSpec, generate};

/// Largest strain searched for the drop after the peak.
const DROP_BY: f64 = 0.08;

fn compress_small_turf(seed: u64) -> StageState {
    let params = ModelParams::default();
    let mut spec = TurfSpec::new(20, 100.0, std::f64::consts::PI / 3.0, seed);
    spec.elements_per_tube = 30;
    let (scene, _) = generate(&spec, &params).expect("generate");
    let relax = RelaxSettings {
        time_us: 0.05,
        sample_every: 500,
        ..Default::default()
    };
    let compress = CompressSettings {
        max_strain: DROP_BY,
        sample_every: 200,
        ..Default::default()
    };
    let mut engine = Engine::new(ContactEngine::new());
    let mut run = |mut st: StageState| {
        finish(&mut st, &relax, &compress, &mut engine, &mut |_, _| {})
            .unwrap_or_else(|e| panic!("seed {seed}: {}: {e}", st.kind.name()));
        st
    };
    let st = run(start_relax(scene, &relax, Vec::new()));
    run(start_compress(st.scene, &compress, Vec::new()))
}

#[test]
fn a_small_turf_shows_a_stress_peak_followed_by_a_drop() {
    for seed in [1, 3] {
        let st = compress_small_turf(seed);
        let r = response(&st.series);
        let (strain, _, stress) = stress_curve(&st.series);
        // The highest smoothed stress between strain 0.005 (past the contact spike of the
        // first ends that stick) and 0.06: the collective peak.
        let (peak_strain, peak) = strain
            .iter()
            .zip(&stress)
            .filter(|(e, _)| (0.005..=0.06).contains(*e))
            .map(|(e, s)| (*e, *s))
            .fold(
                (f64::NAN, f64::NEG_INFINITY),
                |b, x| if x.1 > b.1 { x } else { b },
            );
        // Smoothed stress at the start of the curve (strain 0.0025, past the first sample).
        let start = strain
            .iter()
            .zip(&stress)
            .find(|(e, _)| **e >= 0.0025)
            .map(|(_, s)| *s)
            .expect("samples after first contact");
        let after_min = strain
            .iter()
            .zip(&stress)
            .filter(|(e, _)| **e > peak_strain && **e <= DROP_BY)
            .map(|(_, s)| *s)
            .fold(f64::INFINITY, f64::min);
        println!(
            "seed {seed}: stress at strain 0.0025 {:.3} MPa, peak {:.3} MPa at strain {:.4}, \
             lowest after it {:.3} MPa ({:.0} % of the peak); measured first peak {:.3} MPa at \
             {:.4}",
            start * 1e-6,
            peak * 1e-6,
            peak_strain,
            after_min * 1e-6,
            100.0 * after_min / peak,
            r.peak_stress_mpa,
            r.peak_strain
        );
        // The measurement finds a first peak (the stress fell 10 % below its running
        // maximum before strain 0.1).
        assert!(
            r.peak_dropped,
            "seed {seed}: no peak measured before strain 0.1"
        );
        // The turf stiffened up to the peak (the stress is zero at first contact): the peak
        // is compressive. (The stress at strain 0.0025 is printed, not asserted: the first
        // ends that stick give a spike there whose size varies from run to run.)
        assert!(peak > 0.0, "seed {seed}: peak {peak} Pa is not compressive");
        // Collective buckling: the stress then drops by at least 30 % (three times the
        // detection threshold of the measured peak), not merely a wiggle.
        assert!(
            after_min <= 0.7 * peak,
            "seed {seed}: stress after the peak only fell to {after_min} Pa from {peak} Pa"
        );
    }
}
