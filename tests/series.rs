//! The compression series against aliasing (issue 11): the punch force of a compressed turf
//! rings faster than the sample interval, so one value per interval is noise of either
//! sign, while the interval mean (accumulated at every step) is the load the turf carries.
//! And quasi-statically that load balances the supports' (base clamps + substrate wall).
//!
//! The ringing is strongest under model 3's physics (`punch_stick = "rigid"`: held ends'
//! constraint reactions ring at the step scale; `top_mass_factor = 1`, the HRZ end mass),
//! which is what made the demo report of model 3 show E from -30 to 88 MPa; the test runs
//! the demo's own turf size under it, and under the default (the paper's) stick rule.
//!
//! Run with `cargo test --test series -- --nocapture` to see the numbers.

use turfsim::analysis::measure::response;
use turfsim::contact::ContactEngine;
use turfsim::model::{FrictionScheme, ModelParams, PunchStick};
use turfsim::sim::stages::{finish, start_compress, start_relax};
use turfsim::sim::{CompressSettings, Engine, RelaxSettings, StageState};
use turfsim::turf::{TurfSpec, generate};

/// A demo-size turf (10 tubes of 36 elements, rho_S = 100, alpha = pi/3, seed 1), relaxed
/// 0.01 us and compressed at 3 m/s to strain 0.05 with the given stick rule.
fn compress(stick: PunchStick, top_mass_factor: f64, friction: FrictionScheme) -> StageState {
    // Model 6's friction (with the implicit scheme): the series' sampling is under test,
    // not the friction, and model 7's passes cost 5-7x a step.
    let params = ModelParams {
        punch_stick: stick,
        top_mass_factor,
        friction_scheme: friction,
        ..ModelParams::default().with_model6_friction()
    };
    let mut spec = TurfSpec::new(10, 100.0, std::f64::consts::PI / 3.0, 1);
    spec.elements_per_tube = 36;
    let (scene, _) = generate(&spec, &params).expect("generate");
    let relax = RelaxSettings {
        time_us: 0.01,
        ..Default::default()
    };
    let compress = CompressSettings {
        max_strain: 0.05,
        ..Default::default()
    };
    let mut engine = Engine::new(ContactEngine::new());
    let mut run = |mut st: StageState| {
        finish(&mut st, &relax, &compress, &mut engine, &mut |_, _| {})
            .unwrap_or_else(|e| panic!("{}: {e}", st.kind.name()));
        st
    };
    let st = run(start_relax(scene, &relax, Vec::new()));
    run(start_compress(st.scene, &compress, Vec::new()))
}

/// (fraction of single-step stresses < 0, smallest single-step stress, smallest interval
/// mean, in MPa) over the samples past strain 0.01.
fn signs(st: &StageState) -> (f64, f64, f64) {
    let past: Vec<_> = st.series.iter().filter(|s| s.strain_mean > 0.01).collect();
    let neg = past.iter().filter(|s| s.stress < 0.0).count() as f64 / past.len() as f64;
    let min_inst = past.iter().map(|s| s.stress).fold(f64::INFINITY, f64::min);
    let min_mean = past
        .iter()
        .map(|s| s.stress_mean)
        .fold(f64::INFINITY, f64::min);
    (neg, min_inst * 1e-6, min_mean * 1e-6)
}

#[test]
fn interval_means_stay_compressive_where_single_step_samples_alias_to_tension() {
    // Model 3's physics (its stick rule, masses and explicit friction) and recording.
    let st = compress(PunchStick::Rigid, 1.0, FrictionScheme::Explicit);
    let (neg, min_inst, min_mean) = signs(&st);
    let r = response(&st.series);
    println!(
        "model 3 physics: {:.0} % of single-step samples past strain 0.01 tensile (down to {min_inst:.3} MPa); interval means >= {min_mean:.3} MPa; balance {:.2} %",
        100.0 * neg,
        100.0 * r.balance
    );
    // Model 3's recording (single-step samples) goes tensile here...
    assert!(min_inst < 0.0, "single-step samples stayed compressive");
    // ...while the load the turf carries, averaged over each interval, does not.
    assert!(
        min_mean > 0.0,
        "an interval mean is tensile: {min_mean} MPa"
    );
    // And every measurement reads the means: no impossible sign is reported as a number.
    // (NaN, a flagged failure, is allowed; a number <= 0 is not.)
    assert!(
        r.modulus_mpa.is_nan() || r.modulus_mpa > 0.0,
        "E {}",
        r.modulus_mpa
    );
    assert!(
        r.peak_stress_mpa.is_nan() || r.peak_stress_mpa > 0.0,
        "peak {}",
        r.peak_stress_mpa
    );
}

#[test]
fn interval_mean_punch_force_balances_the_supports() {
    // Quasi-static: past strain 0.01 the mean punch force and the mean support force (base
    // clamps + substrate wall) agree. Tolerance 5 %: the paper-size campaign jobs measure
    // 0.8-0.9 % (docs/compression.md); a 10-tube turf carries its load on a few tubes
    // whose inertia shows more (measured when the test was written: printed below).
    for stick in [PunchStick::Lateral, PunchStick::Rigid] {
        let st = compress(
            stick,
            ModelParams::default().top_mass_factor,
            FrictionScheme::default(),
        );
        let r = response(&st.series);
        println!("{stick:?}: balance {:.2} %", 100.0 * r.balance);
        assert!(r.balance < 0.05, "{stick:?}: imbalance {}", r.balance);
    }
}

#[test]
fn an_empty_series_gives_no_numbers_and_says_why_instead_of_panicking() {
    let r = response(&[]);
    assert!(r.modulus_mpa.is_nan() && r.sigma_b_mpa.is_nan() && r.peak_stress_mpa.is_nan());
    assert!(r.modulus_fraction_mpa.is_nan() && r.modulus_threshold_mpa.is_nan());
    assert!(!r.flags.is_empty(), "an empty series is flagged");
    // The flag says what is missing, with no infinity in it (it once printed "-inf Pa").
    let peak = r
        .flags
        .iter()
        .find(|f| f.starts_with("peak:"))
        .expect("a peak flag");
    assert!(peak.contains("no sample between strain"), "{peak}");
    assert!(r.flags.iter().all(|f| !f.contains("inf")), "{:?}", r.flags);
}
