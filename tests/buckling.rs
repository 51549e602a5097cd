//! The collective-buckling signature (issue 4, paper section 4.2 and Fig. 7): a small turf
//! under the flat punch stiffens, reaches a stress peak, and then softens: under the
//! punch's prescribed displacement the load drops well below the peak as tubes buckle
//! together (a stable, non-buckling structure would carry a rising load).
//!
//! Turf: 40 tubes of 30 elements (3 um), rho_S = 100 /um^2, alpha = pi/3, relaxed 0.05 us,
//! compressed at 3 m/s to strain 0.08. Three realizations (seeds 1, 2, 3), each must show a
//! load drop of at least 25 % below its running maximum on the measured curve (the
//! smoothed stress of `analysis::measure`).
//!
//! Why these numbers (turfsim-model/3, measured when the test was written): the largest
//! drops of seeds 1-3 were 45, 43 and 48 % of the running maximum (48, 42, 37 and 28 % for
//! seeds 1-4 in a trial with the LJ branch from 1.1 nm, measured from strain 0.005), some after a first peak at strain
//! 0.01-0.02 and some after a later one: the curves of a turf this small are serrated
//! (successive collective buckling events), not one peak and a flat plateau.
//! A 20-tube turf (the test's first version, model 2) was too small to be robust: its
//! curves were dominated by single-tube events (a stress spike at first contact, brief
//! tension when a stuck tube end snapped), and one of its two seeds failed under model 3.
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
    let mut spec = TurfSpec::new(40, 100.0, std::f64::consts::PI / 3.0, seed);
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

/// Smoothed stress is measured past strain 0.01 (four smoothing half-widths), beyond the
/// contact events of the first tube ends that touch the punch: from 0.005, seed 3's largest
/// drop was the fall after such a spike at strain 0.005.
const FROM: f64 = 0.01;

/// Smallest accepted load drop, as a fraction of the running maximum: 2.5 times the 10 %
/// drop that defines the measured first peak in `analysis::measure`.
const MIN_DROP: f64 = 0.25;

#[test]
fn a_small_turf_shows_a_stress_peak_followed_by_a_drop() {
    for seed in [1, 2, 3] {
        let st = compress_small_turf(seed);
        let r = response(&st.series);
        let (strain, _, stress) = stress_curve(&st.series);
        // The largest fall of the smoothed stress below its running maximum (from FROM to
        // DROP_BY): (drop fraction, peak strain, peak, trough strain, trough).
        let mut best = (0.0f64, f64::NAN, f64::NAN, f64::NAN, f64::NAN);
        let mut run_max = (f64::NAN, f64::NEG_INFINITY);
        for (&e, &s) in strain.iter().zip(&stress) {
            if !(FROM..=DROP_BY).contains(&e) {
                continue;
            }
            if s > run_max.1 {
                run_max = (e, s);
            }
            if run_max.1 > 0.0 {
                let drop = (run_max.1 - s) / run_max.1;
                if drop > best.0 {
                    best = (drop, run_max.0, run_max.1, e, s);
                }
            }
        }
        let (drop, peak_strain, peak, trough_strain, trough) = best;
        println!(
            "seed {seed}: largest load drop {:.0} %: from {:.3} MPa at strain {:.4} to {:.3} MPa \
             at {:.4}; measured first peak {:.3} MPa at {:.4}, E {:.1} MPa",
            100.0 * drop,
            peak * 1e-6,
            peak_strain,
            trough * 1e-6,
            trough_strain,
            r.peak_stress_mpa,
            r.peak_strain,
            r.modulus_mpa
        );
        // The measurement finds a first peak (the stress fell 10 % below its running
        // maximum before strain 0.1), and it is compressive.
        assert!(
            r.peak_dropped,
            "seed {seed}: no peak measured before strain 0.1"
        );
        assert!(
            r.peak_stress_mpa > 0.0,
            "seed {seed}: first peak {} MPa is not compressive",
            r.peak_stress_mpa
        );
        // (E is printed, not asserted: its fixed window 0.0025..0.02 can hold an early
        // peak and the drop after it, which gives a negative slope on a curve this
        // serrated; seed 2 does that under model 3. docs/compression.md.)
        // Collective buckling: a load drop of at least MIN_DROP, not a wiggle.
        assert!(
            drop >= MIN_DROP,
            "seed {seed}: the stress fell at most {:.0} % below its running maximum",
            100.0 * drop
        );
    }
}
