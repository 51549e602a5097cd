//! Friction at the paper's time step (issue 11, the cause of the rate dependence). The
//! regularised Coulomb law is stiff: one step's friction impulse, mu P_m dt / m ~ 1.5 m/s at
//! 2 ps, overshoots the regularisation speed (1 mm/s) by three orders, so without a limit
//! contacts never stick: they chatter, their relative sliding speed reversing every step
//! with an amplitude proportional to dt. `friction_stick_limit` caps each pair's friction
//! so that a step removes at most half of its sliding velocity.

use turfsim::contact::synth::{Shape, forest, zero_forces};
use turfsim::contact::{ContactEngine, LjLaw, STICK_FRACTION};
use turfsim::model::{FrictionScheme, ModelParams, Scene, Tube, Vec3};
use turfsim::sim::Engine;

/// Relative sliding speed |v_s| of every node-to-chord pair in contact (wall distance below
/// the cut-off), the quantity the friction law acts on (brute force, no periodic images:
/// the test scene keeps its tubes away from the cell's sides).
fn sliding_speeds(scene: &Scene) -> Vec<f64> {
    let p = &scene.params;
    let cut = p.outer_diameter_um + p.cutoff_um;
    let mut out = Vec::new();
    for (ia, ta) in scene.tubes.iter().enumerate() {
        for i in 0..ta.n_nodes() {
            let (a, va) = (ta.q[2 * i], ta.v[2 * i]);
            for (ib, tb) in scene.tubes.iter().enumerate() {
                if ia == ib {
                    continue;
                }
                for j in 0..tb.n_elem() {
                    let (b0, b1) = (tb.q[2 * j], tb.q[2 * j + 2]);
                    let d = b1 - b0;
                    let t = ((a - b0).dot(&d) / d.norm_squared()).clamp(0.0, 1.0);
                    let diff = a - (b0 + d * t);
                    let dist = diff.norm();
                    if dist < cut && t > 0.0 && t < 1.0 {
                        let n = diff / dist;
                        let vb = tb.v[2 * j] * (1.0 - t) + tb.v[2 * j + 2] * t;
                        let vr = va - vb;
                        out.push((vr - n * vr.dot(&n)).norm());
                    }
                }
            }
        }
    }
    out
}

fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(f64::total_cmp);
    v[v.len() / 2]
}

/// A crossed pair pressed into contact: tube a along x, tube b along y just above it at
/// the equilibrium wall distance, clamped at their first node; relaxed for `steps` at `dt`.
fn crossed(limit: bool, dt: f64, steps: u64) -> Scene {
    let mut scene = forest(1, 1, 0.1, 1.0, Shape::Tilted { max_tilt_rad: 0.0 }, 0);
    let p = ModelParams {
        time_step_us: dt,
        friction_stick_limit: limit,
        // The explicit law of models 1-5 (the stick limit is one of its options).
        friction_scheme: FrictionScheme::Explicit,
        ..ModelParams::default()
    };
    let r = LjLaw::new(&p).r_eq();
    let z = 1.0;
    let mut a = Tube::straight(Vec3::new(0.1, 0.5, z), Vec3::x(), 8, 0.1);
    let mut b = Tube::straight(
        Vec3::new(0.5, 0.1, z + p.outer_diameter_um + r),
        Vec3::y(),
        8,
        0.1,
    );
    // Opposite lateral velocities: the pair slides at 0.5 m/s at the start.
    for k in 0..a.n_nodes() {
        a.v[2 * k] = Vec3::new(0.0, 0.25, 0.0);
        b.v[2 * k] = Vec3::new(0.0, -0.25, 0.0);
        // (b slides along its own axis too; only the part normal to d counts.)
        b.v[2 * k].x = 0.1;
    }
    scene.tubes = vec![a, b];
    scene.cell = [2.0, 2.0];
    scene.params = p;
    let mut engine = Engine::with_threads(ContactEngine::new(), 1);
    for k in 0..steps {
        engine.step(&mut scene, k).expect("finite");
    }
    scene
}

#[test]
fn the_limit_caps_each_pairs_friction_at_half_its_sliding_velocity_per_step() {
    // Two parallel tubes at the equilibrium distance, b sliding along x at 2 m/s: the law
    // gives mu P_m (2/v0)^beta ~ 1.5e4 pN per pair, the cap 0.5 m_eff |v_s| / dt.
    for limit in [false, true] {
        let p = ModelParams {
            friction_stick_limit: limit,
            friction_scheme: FrictionScheme::Explicit,
            ..ModelParams::default()
        };
        let law = LjLaw::new(&p);
        let r = law.r_eq();
        let a = Tube::straight(Vec3::new(0.5, 0.5, 1.0), Vec3::x(), 4, 0.1);
        let mut b = Tube::straight(
            Vec3::new(0.55, 0.5, 1.0 + p.outer_diameter_um + r),
            Vec3::x(),
            4,
            0.1,
        );
        for k in 0..b.n_nodes() {
            b.v[2 * k] = Vec3::new(2.0, 0.0, 0.0);
        }
        let mut scene = forest(1, 1, 0.1, 1.0, Shape::Tilted { max_tilt_rad: 0.0 }, 0);
        scene.tubes = vec![a, b];
        scene.cell = [2.0, 2.0];
        scene.params = p.clone();
        let mut f = zero_forces(&scene);
        let rep = ContactEngine::new().compute(&scene, &mut f);
        assert!(rep.interactions > 0);
        let fb: Vec3 = f[1].iter().step_by(2).sum();
        let fa: Vec3 = f[0].iter().step_by(2).sum();
        assert!(
            (fa + fb).norm() < 1e-9 * fb.norm(),
            "momentum: {fa:?} {fb:?}"
        );
        let law_per = p.friction_mu
            * law.pseudo_normal(r)
            * turfsim::detmath::pow(2.0 / p.friction_v0_um_per_us, p.friction_beta);
        let m = p.mass_per_length_fg_per_um * 0.1;
        // Per pair, the cap is at most STICK_FRACTION m |v_s| / dt (m_eff <= m).
        let cap_per = STICK_FRACTION * m * 2.0 / p.time_step_us;
        let per = -fb.x / rep.interactions as f64;
        if limit {
            assert!(cap_per < law_per, "the cap binds here");
            assert!(
                per <= cap_per * (1.0 + 1e-12) && per > 0.3 * cap_per,
                "{per} vs {cap_per}"
            );
        } else {
            assert!((per - law_per).abs() < 1e-9 * law_per, "{per} vs {law_per}");
        }
    }
}

#[test]
fn without_the_limit_contacts_chatter_in_proportion_to_dt_with_it_they_stick() {
    // 4000 steps at 2 ps (8 ns) and 8000 at 1 ps: the same time.
    let off2 = median(sliding_speeds(&crossed(false, 2e-6, 4000)));
    let off1 = median(sliding_speeds(&crossed(false, 1e-6, 8000)));
    let on2 = median(sliding_speeds(&crossed(true, 2e-6, 4000)));
    println!(
        "median |v_s| after 8 ns: no limit 2 ps {off2:.3e}, 1 ps {off1:.3e} um/us; limit 2 ps {on2:.3e} um/us"
    );
    // The chatter: a sliding speed of order the one-step friction impulse, halving with dt.
    assert!(off2 > 0.1, "no limit, 2 ps: {off2}");
    assert!(
        (off2 / off1 - 2.0).abs() < 0.6,
        "chatter ~ dt: {off2} / {off1}"
    );
    // With the limit the pair sticks: far below the initial 0.5 m/s and the chatter.
    assert!(on2 < 1e-2 * off2, "limit, 2 ps: {on2} vs {off2}");
}
