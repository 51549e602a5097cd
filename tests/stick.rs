//! The paper's stick rule at the punch (SPEC 4): a tube end that reaches the punch keeps its
//! x and y (no slip) while its normal force stays the LJ tube-indenter law, so its
//! adhesion is bounded and an end pulled hard enough detaches; and the end node is stable
//! at the default 2 ps even when pressed onto the wall's linear branch.

use turfsim::contact::{ContactEngine, LjLaw};
use turfsim::model::{EndBc, ModelParams, Punch, Scene, Tube, Vec3};
use turfsim::sim::Engine;

/// One clamped tube of `n` elements of 0.1 um leaning at `lean` rad from the vertical, with
/// the punch face `wall_nm` (wall distance) above its top node, moving at `speed`.
fn leaning_tube(n: usize, lean: f64, wall_nm: f64, speed: f64, params: ModelParams) -> Scene {
    let dir = Vec3::new(
        turfsim::detmath::sin(lean),
        0.0,
        turfsim::detmath::cos(lean),
    );
    let tube = Tube::straight(Vec3::new(0.5, 0.5, 0.0), dir, n, 0.1);
    let mut scene = Scene::new(params, [5.0, 5.0], vec![tube]);
    let top = scene.tubes[0].pos(n).z;
    let z = top + 0.5 * scene.params.outer_diameter_um + wall_nm * 1e-3;
    scene.punch = Some(Punch {
        z,
        speed,
        z_first_contact: None,
    });
    scene
}

#[test]
fn a_stuck_end_keeps_x_y_and_detaches_when_pulled_past_the_wall_adhesion() {
    // A resting punch 2 nm above the end of a leaning tube: the wall's attraction pulls the
    // end up until it sticks; then the punch moves up at 3 m/s, and the adhesion holds the
    // end (an inextensible tube cannot follow) until the wall distance passes the cut-off.
    let p = ModelParams::default();
    let law = LjLaw::new(&p);
    let max_adhesion = law.raw_force(law.r0);
    let mut scene = leaning_tube(10, 0.5, 2.0, 0.0, p);
    let mut engine = Engine::new(ContactEngine::new());
    let mut stuck_xy = None;
    let mut min_force = f64::INFINITY;
    let mut detached_at = None;
    for k in 0..40_000u64 {
        if k == 2_000 {
            // The punch now moves up at 3 m/s.
            scene.punch.as_mut().unwrap().speed = -3.0;
        }
        let rep = engine.step(&mut scene, k).unwrap();
        let t = &scene.tubes[0];
        let r = t.pos(t.n_elem());
        match (t.top, stuck_xy) {
            (EndBc::Stuck, None) => stuck_xy = Some((r.x, r.y)),
            (EndBc::Stuck, Some((x, y))) => {
                // No slip at all: the same bits in x and y at every step while stuck.
                assert_eq!((r.x.to_bits(), r.y.to_bits()), (x.to_bits(), y.to_bits()));
            }
            _ => {}
        }
        if stuck_xy.is_some() {
            min_force = min_force.min(rep.punch_force);
        }
        if rep.newly_detached > 0 {
            detached_at = Some(k);
            break;
        }
    }
    assert!(stuck_xy.is_some(), "the end never stuck");
    let k = detached_at.expect("the end never detached although the punch moved away");
    assert!(
        k > 2_000,
        "detached at step {k} before the punch moved away"
    );
    assert_eq!(scene.tubes[0].top, EndBc::Free);
    assert_eq!(scene.diagnostics.punch_attachments, 1);
    assert_eq!(scene.diagnostics.punch_detachments, 1);
    // The end pulled on the punch (tension), but never harder than the wall's adhesion:
    // the LJ law's strongest attraction, on the one node in range.
    assert!(
        min_force < -0.5 * max_adhesion,
        "the end never pulled: {min_force} pN"
    );
    assert!(
        min_force >= -max_adhesion * (1.0 + 1e-9),
        "tension {min_force} pN beyond the adhesion strength {max_adhesion} pN"
    );
    // And it was released past the cut-off, not before.
    let t = &scene.tubes[0];
    let gap = scene.punch.unwrap().z - t.pos(t.n_elem()).z - 0.5 * scene.params.outer_diameter_um;
    assert!(
        gap >= law.r2,
        "released at wall distance {gap} um < r2 {}",
        law.r2
    );
}

/// A leaning tube whose end starts pressed onto the punch at wall distance 0.8 nm (the LJ
/// linear branch, below r_min = 1 nm), stepped 5000 times at 2 ps without damping. Returns
/// the largest |E - E_1| / E_1 of the total energy (bending + LJ + kinetic) and the end
/// node's largest speed, m/s; Err if a step failed.
fn pressed_end(top_mass_factor: f64) -> Result<(f64, f64), String> {
    let p = ModelParams {
        top_mass_factor,
        damping_rate_per_us: 0.0,
        ..Default::default()
    };
    assert_eq!(p.time_step_us, 2e-6);
    let mut scene = leaning_tube(10, 1.0, 0.8, 0.0, p);
    let mut engine = Engine::new(ContactEngine::new());
    let (mut e0, mut worst, mut vmax) = (f64::NAN, 0.0f64, 0.0f64);
    for k in 0..5_000u64 {
        let rep = engine.step(&mut scene, k).map_err(|e| e.to_string())?;
        let e = rep.field_energy + rep.bending_energy + rep.kinetic_energy;
        // E_0 after the first step: the kinetic energy is that of the half-step
        // velocities, and from rest under a force this large v_{1/2} is far from v_0 = 0.
        if k == 1 {
            e0 = e;
        }
        if k >= 1 {
            worst = worst.max(((e - e0) / e0).abs());
        }
        let t = &scene.tubes[0];
        vmax = vmax.max(t.v[t.q.len() - 2].norm());
        if !e.is_finite() {
            return Err(format!("step {k}: energy {e}"));
        }
    }
    Ok((worst, vmax))
}

#[test]
fn a_pressed_end_node_is_stable_at_2_ps_with_the_default_top_mass() {
    // omega dt on the linear branch at 2 ps: 2.77 with the HRZ end mass (beyond the
    // leapfrog's limit of 2), 1.96 with the default top_mass_factor = 2. Unstable steps
    // create energy: measured (turfsim-model/4) |E - E0| / E0 = 5.0 and an end speed of
    // 1776 m/s with the HRZ mass, 1.3 % and 434 m/s with the default (the end is kicked
    // off the wall by the repulsion it starts with; ~430 m/s is what that energy gives).
    let (err, vmax) = pressed_end(ModelParams::default().top_mass_factor).unwrap_or_else(|e| {
        panic!("the pressed end must stay finite at the default top mass: {e}")
    });
    println!("default top mass: |E - E0| / E0 <= {err:.3e}, end speed <= {vmax:.0} m/s");
    assert!(err < 0.05, "energy error {err} at the default top mass");
    // The same scene with the plain HRZ end mass is beyond the stability limit: this is
    // what the factor is for (if this starts passing, the factor may no longer be needed).
    match pressed_end(1.0) {
        Ok((err1, v1)) => {
            println!("HRZ top mass: |E - E0| / E0 <= {err1:.3e}, end speed <= {v1:.0} m/s");
            assert!(
                err1 > 1.0,
                "the HRZ end mass was expected to create energy: {err1}"
            );
        }
        Err(e) => println!("HRZ top mass: the step failed ({e})"),
    }
}
