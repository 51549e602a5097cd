//! The punch path against physics: a single clamped tube whose top is rigidly held by the
//! punch (`EndBc::Held`: position follows the punch, tangent free) buckles at the clamped-pinned Euler load
//! 20.19 B / L^2, and in the quasi-static state the punch force balances the base reaction.

use turfsim::model::{EndBc, ModelParams, Punch, Scene, Tube, Vec3};
use turfsim::sim::engine::stick_gap;
use turfsim::sim::{Engine, NoField};

fn column_scene(n: usize, len: f64, imperfection: f64, dt: f64, damping: f64) -> Scene {
    let le = len / n as f64;
    let mut tube = Tube::straight(Vec3::zeros(), Vec3::z(), n, le);
    // Imperfection: a lateral half sine of amplitude `imperfection` L.
    for i in 0..=n {
        let s = i as f64 * le / len;
        let a = imperfection * len;
        tube.q[2 * i].x = a * turfsim::detmath::sin(std::f64::consts::PI * s) * s;
        tube.q[2 * i + 1].x = a
            * (turfsim::detmath::sin(std::f64::consts::PI * s)
                + std::f64::consts::PI * s * turfsim::detmath::cos(std::f64::consts::PI * s));
    }
    let params = ModelParams {
        time_step_us: dt,
        damping_rate_per_us: damping,
        ..Default::default()
    };
    let mut scene = Scene::new(params, [1.0, 1.0], vec![tube]);
    let mut work = turfsim::integrate::TubeWork::default();
    let mats = turfsim::model::ElementMatrices::new(le);
    turfsim::integrate::leapfrog::project_to_constraints(
        &mut scene.tubes[0],
        &mats,
        scene.params.mass_per_length_fg_per_um,
        1e-13,
        50,
        &mut work,
    )
    .unwrap();
    // Hold the top only after projecting: with both ends fixed a nearly straight tube is
    // close to the over-constrained straight state.
    scene.tubes[0].top = EndBc::Held;
    let top = scene.tubes[0].pos(n).z;
    let z = top + stick_gap(&scene);
    scene.punch = Some(Punch {
        z,
        speed: 0.02,
        z_first_contact: Some(z),
    });
    scene
}

#[test]
fn stuck_column_buckles_at_the_clamped_pinned_euler_load() {
    let (n, len) = (16, 1.0);
    let mut scene = column_scene(n, len, 5e-4, 1e-6, 1500.0);
    let b = scene.params.bending_stiffness_pn_um2;
    let p_euler = 20.19 * b / (len * len);
    let mut engine = Engine::new(NoField);
    // Compress to a shortening of 5e-3 L (the punch moves 0.02 um/us). The imperfection
    // (5e-4 L) must be small against the deflection this shortening needs (~0.06 L), and
    // not too small: a nearly straight inextensible column between two held points is
    // close to the singular straight state, where no shortening is possible at all.
    let steps = (5e-3 * len / 0.02 / 1e-6) as u64;
    let mut forces = Vec::new();
    let mut base = Vec::new();
    for k in 0..steps {
        let rep = engine.step(&mut scene, k).unwrap();
        if k >= steps - steps / 10 {
            forces.push(rep.punch_force);
            base.push(rep.base_force_z);
        }
    }
    let p = forces.iter().sum::<f64>() / forces.len() as f64;
    let rb = base.iter().sum::<f64>() / base.len() as f64;
    println!(
        "punch force / Euler load = {:.5}, (punch + base) / punch = {:.2e}",
        p / p_euler,
        (p + rb) / p
    );
    // Imperfect column: P ~ Pcr (1 - delta0 / delta) ~ 0.99 Pcr at this shortening, and the
    // post-buckling rise of the elastica adds a few 1e-3.
    assert!(
        (p / p_euler - 1.0).abs() < 0.01,
        "punch force {p} pN vs Euler {p_euler} pN"
    );
    // Quasi-static: the tube pushes the punch up and the base down by the same amount.
    assert!((p + rb).abs() < 0.02 * p, "punch {p} pN, base {rb} pN");
    // The top followed the punch exactly.
    let top = scene.tubes[0].pos(n);
    let pz = scene.punch.unwrap().z;
    assert!((top.z - (pz - stick_gap(&scene))).abs() < 1e-12);
}

#[test]
fn a_free_end_that_reaches_the_punch_sticks_and_strain_counts_from_first_contact() {
    let (n, len) = (8, 1.0);
    let mut scene = column_scene(n, len, 1e-3, 1e-6, 1500.0);
    scene.tubes[0].top = EndBc::Free;
    let z0 = scene.tubes[0].pos(n).z + stick_gap(&scene) + 0.01;
    scene.punch = Some(Punch {
        z: z0,
        speed: 3.0,
        z_first_contact: None,
    });
    let mut engine = Engine::new(NoField);
    let mut stuck_at = None;
    for k in 0..10_000 {
        let rep = engine.step(&mut scene, k).unwrap();
        if rep.newly_stuck > 0 {
            stuck_at = Some(k);
            break;
        }
    }
    let k = stuck_at.expect("the tube end must stick");
    // 0.01 um at 3 um/us with dt = 1e-6 us: about 3333 steps.
    assert!((3300..3400).contains(&k), "stuck at step {k}");
    // The default (the paper's) rule: stuck without slip, z free.
    assert_eq!(scene.tubes[0].top, EndBc::Stuck);
    let zc = scene.punch.unwrap().z_first_contact.unwrap();
    assert!((zc - scene.punch.unwrap().z).abs() < 1e-15);
}
