//! The collective-buckling signature (issues 4 and 11, paper section 4.2 and Fig. 7): a
//! turf under the flat punch stiffens, reaches a stress peak, and then softens: under the
//! punch's prescribed displacement the load drops well below the peak as tubes buckle
//! together (a stable, non-buckling structure would carry a rising load).
//!
//! Turf: 20 tubes of 100 elements (10 um, the paper's length), rho_S = 50 /um^2, alpha =
//! pi/3, relaxed 0.05 us, compressed at 3 m/s to strain 0.08, on the interval-mean stress.
//! Two realizations (seeds 1, 2, run side by side), each must show a load drop of at least
//! 25 % below its running maximum on the measured curve (the smoothed interval-mean
//! stress of `analysis::measure`).
//!
//! Why this turf (turfsim-model/4, measured when the test was written): the 3 um turfs of
//! the model-3 version of this test (40 tubes of 30 elements at rho_S = 100) no longer
//! buckle collectively under the paper's stick rule: seed 1 rose to 1.37 MPa at strain
//! 0.073 and stayed within 7 % of it to 0.12, a plateau (their ends can now detach, 4-30
//! per run, instead of being held with unbounded tension). Tubes of the paper's 10 um do:
//! seed 1 of this turf peaks at 0.30 MPa at strain 0.018 and drops 40 % by 0.08, like the
//! paper-size campaign turfs (50 tubes: peaks at strain 0.037-0.042, drops 35-37 %).
//!
//! The same runs give where the turf buckles (issue 27 item 8, `analysis::buckling`): the
//! local strain per band of relaxed height at every snapshot partitions the tubes'
//! shortening (its weighted mean is the summed shortening of the tubes over their summed
//! relaxed rise, to rounding), and a band buckles by strain 0.08.
//!
//! Run with `cargo test --test buckling -- --nocapture` to see the numbers.

use turfsim::analysis::measure::{measure_compression, response, stress_curve};
use turfsim::contact::ContactEngine;
use turfsim::model::ModelParams;
use turfsim::sim::stages::{finish, start_compress, start_relax};
use turfsim::sim::{CompressSettings, Engine, RelaxSettings, StageState};
use turfsim::turf::{TurfSpec, generate};

/// Largest strain searched for the drop after the peak.
const DROP_BY: f64 = 0.08;

fn compress_small_turf(seed: u64) -> StageState {
    // Model 6's friction: under model 7's passes (5-7x a step) this test alone would take
    // 20 minutes of CPU. Run once under model 7 (2026-12-25, a558b90 with this line set to
    // `ModelParams::default()`: 20 min of CPU, 34 min of wall on the shared machine) it
    // passes: seed 1 peaks at 0.374 MPa at strain 0.021 and drops 30 %, seed 2 at 0.385 MPa
    // at 0.015 and drops 41 %; the first buckle forms at strain 0.040 / 0.030 in the band
    // at 6.9-7.9 / 5.9-6.9 um, 3 bands and 2 layers buckled by 0.1 in both.
    let params = ModelParams::default().with_model6_friction();
    let mut spec = TurfSpec::new(20, 50.0, std::f64::consts::PI / 3.0, seed);
    spec.elements_per_tube = 100;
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
    let mut engine = Engine::with_threads(ContactEngine::new(), 1);
    let mut run = |mut st: StageState| {
        finish(&mut st, &relax, &compress, &mut engine, &mut |_, _| {})
            .unwrap_or_else(|e| panic!("seed {seed}: {}: {e}", st.kind.name()));
        st
    };
    let st = run(start_relax(scene, &relax, Vec::new()));
    run(start_compress(st.scene, &compress, Vec::new()))
}

/// Smoothed stress is measured past strain 0.01 (four smoothing half-widths), beyond the
/// contact events of the first tube ends that touch the punch.
const FROM: f64 = 0.01;

/// Smallest accepted load drop, as a fraction of the running maximum: 2.5 times the 10 %
/// drop that defines the measured first peak in `analysis::measure`.
const MIN_DROP: f64 = 0.25;

#[test]
fn a_small_turf_shows_a_stress_peak_followed_by_a_drop() {
    let states: Vec<(u64, StageState)> = std::thread::scope(|s| {
        let hs: Vec<_> = [1u64, 2]
            .into_iter()
            .map(|seed| s.spawn(move || (seed, compress_small_turf(seed))))
            .collect();
        hs.into_iter().map(|h| h.join().unwrap()).collect()
    });
    for (seed, st) in states {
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
        // E is a measurement, never an impossible number: positive, or flagged as failed.
        assert!(
            r.modulus_mpa > 0.0 || r.flags.iter().any(|f| f.starts_with("E:")),
            "seed {seed}: E = {} MPa unflagged",
            r.modulus_mpa
        );
        // Collective buckling: a load drop of at least MIN_DROP, not a wiggle.
        assert!(
            drop >= MIN_DROP,
            "seed {seed}: the stress fell at most {:.0} % below its running maximum",
            100.0 * drop
        );
        where_it_buckles(seed, &st);
    }
}

/// The local strain profiles of a compression partition the tubes' shortening, and a band
/// buckles.
fn where_it_buckles(seed: u64, st: &StageState) {
    let m = measure_compression(st);
    let b = m
        .buckling
        .expect("a compression from a relaxed scene has its profiles");
    let relaxed = &st.snapshots.iter().find(|(l, _)| l == "relaxed").unwrap().1;
    // One profile per 0.01 snapshot up to 0.08, and the final state's if it is past them.
    assert!(
        b.profiles.len() >= 8,
        "seed {seed}: {} profiles",
        b.profiles.len()
    );
    let rise = |s: &turfsim::model::Scene| -> Vec<f64> {
        s.tubes
            .iter()
            .map(|t| t.pos(t.n_elem()).z - t.pos(0).z)
            .collect()
    };
    let r0 = rise(relaxed);
    for p in &b.profiles {
        let scene = st
            .snapshots
            .iter()
            .find(|(l, _)| *l == p.label)
            .map_or(&st.scene, |(_, s)| s);
        let r = rise(scene);
        let shortening: f64 =
            r0.iter().zip(&r).map(|(a, b)| a - b).sum::<f64>() / r0.iter().sum::<f64>();
        assert!(
            (p.mean_strain() - shortening).abs() < 1e-9,
            "seed {seed} {}: weighted mean local strain {} against the tubes' shortening {shortening}",
            p.label,
            p.mean_strain()
        );
        println!(
            "seed {seed} {} (nominal {:.4}): local strain base to top {}",
            p.label,
            p.strain,
            p.local
                .iter()
                .map(|e| format!("{e:.3}"))
                .collect::<Vec<_>>()
                .join(" ")
        );
    }
    let first = b
        .first
        .unwrap_or_else(|| panic!("seed {seed}: no band buckled"));
    println!(
        "seed {seed}: first buckle at strain {:.3} in band {} ({:.2}-{:.2} um, local strain {:.3}); {} bands, {} layers by 0.1",
        first.formed_at_strain,
        first.band,
        first.range_um.0,
        first.range_um.1,
        first.local_strain,
        b.bands_by_0_1,
        b.layers_by_0_1
    );
}
