//! The elastica core against physics: forces against finite differences of their energies,
//! the exact elastica (paper Table A.2), the constant-moment arc, the first bending
//! frequency, the constraint residual over long runs and the energy behaviour of the
//! integrator.
#![allow(clippy::needless_range_loop)] // index loops mirror the element equations

use std::process::Command;

use turfsim::integrate::EndLoads;
use turfsim::integrate::leapfrog::{
    StepConfig, TubeWork, add_internal_forces, advance_tube, kinetic_energy, project_to_constraints,
};
use turfsim::model::{ElementMatrices, ModelParams, Tube, Vec3};
use turfsim::validate::{self, VibrationSetup};

/// A deterministic bent 3D tube (no randomness crate needed: a fixed smooth shape plus a
/// small aperiodic wiggle).
fn bent_tube(n: usize, le: f64) -> Tube {
    let mut t = Tube::straight(Vec3::zeros(), Vec3::z(), n, le);
    for i in 0..=n {
        let s = i as f64 * le;
        let w = turfsim::detmath::sin(i as f64 * 1.7) * 0.01;
        t.q[2 * i] += Vec3::new(0.2 * s * s + w * le, 0.1 * s.powi(3), -0.05 * s * s);
        t.q[2 * i + 1] += Vec3::new(0.4 * s + w, 0.3 * s * s, -0.1 * s + 0.5 * w);
    }
    t
}

#[test]
fn bending_force_is_minus_the_gradient_of_the_bending_energy() {
    let (n, le, b) = (6, 0.37, 1650.0);
    let mats = ElementMatrices::new(le);
    let tube = bent_tube(n, le);
    let mut f = vec![Vec3::zeros(); tube.q.len()];
    add_internal_forces(&tube, &mats, b, &EndLoads::default(), &mut f);
    let h = 1e-6;
    for blk in 0..tube.q.len() {
        for d in 0..3 {
            let mut tp = tube.clone();
            let mut tm = tube.clone();
            tp.q[blk][d] += h;
            tm.q[blk][d] -= h;
            let fd = -(tp.bending_energy(&mats, b) - tm.bending_energy(&mats, b)) / (2.0 * h);
            let scale = 1.0 + f[blk][d].abs();
            assert!(
                (fd - f[blk][d]).abs() < 1e-6 * scale * b,
                "block {blk} dir {d}: fd {fd} vs {}",
                f[blk][d]
            );
        }
    }
}

#[test]
fn constraint_force_is_the_gradient_of_the_weighted_constraints() {
    // The multiplier force is -1/2 sum_k lambda_k dc_k/dq with dc_k/dq = 2 K1_k q (element
    // module doc). Check that derivative against central differences of c along a fixed
    // direction, for every constraint.
    let (n, le) = (5, 0.21);
    let mats = ElementMatrices::new(le);
    let tube = bent_tube(n, le);
    let dir: Vec<Vec3> = (0..tube.q.len())
        .map(|b| {
            Vec3::new(
                turfsim::detmath::sin(b as f64),
                turfsim::detmath::cos(b as f64 * 0.7),
                0.3,
            )
        })
        .collect();
    let h = 1e-6;
    let mut cp = Vec::new();
    let mut cm = Vec::new();
    let mut tp = tube.clone();
    let mut tm = tube.clone();
    for b in 0..tube.q.len() {
        tp.q[b] += dir[b] * h;
        tm.q[b] -= dir[b] * h;
    }
    tp.constraints(&mats, &mut cp);
    tm.constraints(&mats, &mut cm);
    // Assembled analytic derivative.
    let mut dc = vec![0.0; 2 * n + 1];
    for e in 0..n {
        let a = tube.element(e);
        let da = [dir[2 * e], dir[2 * e + 1], dir[2 * e + 2], dir[2 * e + 3]];
        for m in 0..3 {
            for i in 0..4 {
                for j in 0..4 {
                    dc[2 * e + m] += 2.0 * mats.k1[m][i][j] * a[i].dot(&da[j]);
                }
            }
        }
    }
    for k in 0..=2 * n {
        let fd = (cp[k] - cm[k]) / (2.0 * h);
        assert!(
            (fd - dc[k]).abs() < 1e-7 * (1.0 + dc[k].abs()),
            "{k}: {fd} vs {}",
            dc[k]
        );
    }
}

#[test]
fn end_moment_does_the_work_of_a_rotation() {
    // Generalised force M x t on the tip tangent: rotating t by a small angle dphi about M
    // does work |M| |t_perp| dphi.
    let mats = ElementMatrices::new(0.2);
    let tube = bent_tube(3, 0.2);
    let m = Vec3::new(0.0, 5.0, 0.0);
    let mut f = vec![Vec3::zeros(); tube.q.len()];
    let loads = EndLoads {
        moment: m,
        ..Default::default()
    };
    add_internal_forces(&tube, &mats, 0.0, &loads, &mut f);
    let t = tube.q[tube.q.len() - 1];
    let dphi = 1e-7;
    let dt = m.normalize().cross(&t) * dphi; // rotation of t about M by dphi
    let work = f[tube.q.len() - 1].dot(&dt);
    let expect = m.norm() * m.normalize().cross(&t).norm().powi(2) * dphi;
    assert!((work - expect).abs() < 1e-12 * expect.abs().max(1e-30) + 1e-18);
}

#[test]
fn elastica_beats_table_a2_of_the_paper_at_ten_elements() {
    // Paper Table A.2: relative errors in theta0 of 0.085 %, 0.083 %, 0.065 %.
    for (ratio, paper) in [(1.02, 0.085e-2), (2.54, 0.083e-2), (9.11, 0.065e-2)] {
        let r = validate::elastica(ratio, 10).unwrap();
        assert!(
            r.theta0_rel_error < paper,
            "R = {ratio}: {} >= paper {paper}",
            r.theta0_rel_error
        );
        // And by a wide margin: at least 5x smaller.
        assert!(
            r.theta0_rel_error < paper / 5.0,
            "R = {ratio}: {}",
            r.theta0_rel_error
        );
    }
}

#[test]
fn elastica_converges_at_fourth_order() {
    for ratio in [1.02, 2.54] {
        let rows = validate::convergence(ratio, &[4, 8, 16]).unwrap();
        for row in &rows[1..] {
            let o = row.theta0_order.unwrap();
            assert!(
                o > 3.5 && o < 4.6,
                "R = {ratio}, N = {}: theta0 order {o}",
                row.elements
            );
            let o = row.tip_order.unwrap();
            assert!(
                o > 3.5 && o < 4.6,
                "R = {ratio}, N = {}: tip order {o}",
                row.elements
            );
        }
    }
}

#[test]
fn elastica_at_several_loads_matches_the_exact_solution() {
    for ratio in [1.05, 1.5, 3.0, 6.0] {
        let r = validate::elastica(ratio, 16).unwrap();
        assert!(
            r.theta0_rel_error < 2e-5,
            "R = {ratio}: {}",
            r.theta0_rel_error
        );
        assert!(
            r.x_tip_rel_error < 1e-3,
            "R = {ratio}: {}",
            r.x_tip_rel_error
        );
        assert!(
            r.y_tip_abs_error < 1e-3,
            "R = {ratio}: {}",
            r.y_tip_abs_error
        );
    }
}

#[test]
fn constant_end_moment_gives_the_circular_arc() {
    let mut prev = f64::INFINITY;
    for n in [4, 8, 16] {
        let r = validate::moment(3.0, n).unwrap();
        assert!(r.tip_error < 2e-3, "N = {n}: {}", r.tip_error);
        assert!(r.tip_error < prev / 8.0, "N = {n}: error must drop with N");
        prev = r.tip_error;
        assert!((r.theta_tip_deg - r.theta_tip_exact_deg).abs() < 0.05);
    }
    // A full circle closes on itself.
    let r = validate::moment(2.0 * std::f64::consts::PI, 16).unwrap();
    assert!(r.tip_error < 1e-4, "{}", r.tip_error);
}

#[test]
fn first_bending_frequency_converges_at_second_order_with_lumped_mass() {
    let run = |n| {
        validate::vibration(&VibrationSetup {
            elements: n,
            periods: 3.0,
            ..Default::default()
        })
        .unwrap()
    };
    let a = run(5);
    let b = run(10);
    assert!(b.rel_error < 6e-3, "{}", b.rel_error);
    let order = turfsim::detmath::log2(a.rel_error / b.rel_error);
    assert!(order > 1.7 && order < 2.3, "order {order}");
}

#[test]
fn constraint_residual_stays_bounded_over_1e5_steps_and_energy_does_not_drift() {
    // 10 elements, undamped free vibration, 1e5 steps (~4.5 periods at the default step).
    let r = validate::vibration(&VibrationSetup {
        elements: 10,
        periods: 100_000.0 * 2.1234620102772995e-4 * 3.3115876 / (2.0 * std::f64::consts::PI),
        ..Default::default()
    })
    .unwrap();
    assert!(r.steps >= 100_000, "{}", r.steps);
    assert!(
        r.max_constraint_residual <= 1e-12,
        "{}",
        r.max_constraint_residual
    );
    // Leapfrog conserves a shadow energy: the oscillation of the true energy is O(dt^2)
    // and does not grow. 1e-6 is ~10x above what is observed.
    assert!(r.energy_drift < 1e-6, "{}", r.energy_drift);
}

#[test]
fn damping_removes_energy_and_the_clamp_holds() {
    let p = ModelParams::default();
    let (n, le) = (10, 0.1);
    let mats = ElementMatrices::new(le);
    let mut tube = bent_tube(n, le);
    tube.q[0] = Vec3::zeros();
    tube.q[1] = Vec3::z();
    let mut work = TubeWork::default();
    project_to_constraints(
        &mut tube,
        &mats,
        p.mass_per_length_fg_per_um,
        1e-13,
        50,
        &mut work,
    )
    .unwrap();
    let cfg = StepConfig {
        dt: 2e-6,
        damping_rate: 300.0,
        bending_stiffness: p.bending_stiffness_pn_um2,
        rho: p.mass_per_length_fg_per_um,
        tol: 1e-12,
        max_iter: 50,
        jacobian_refresh: p.jacobian_refresh_steps,
        // Plain HRZ masses, the ones `kinetic_energy` sums.
        top_mass_factor: 1.0,
        keep_for_impulses: false,
    };
    let ext = vec![Vec3::zeros(); tube.q.len()];
    let e = |t: &Tube| {
        t.bending_energy(&mats, cfg.bending_stiffness) + kinetic_energy(t, &mats, cfg.rho)
    };
    let e0 = e(&tube);
    let mut last = e0;
    for k in 0..5000 {
        advance_tube(
            &mut tube,
            &mats,
            &cfg,
            &ext,
            &EndLoads::default(),
            &mut work,
            k,
        )
        .unwrap();
        if k % 500 == 499 {
            let now = e(&tube);
            assert!(now < last, "energy must decrease under damping");
            last = now;
        }
    }
    assert!(last < 0.2 * e0, "{last} vs {e0}");
    assert_eq!(tube.q[0], Vec3::zeros(), "clamped position moved");
    let t0 = tube.q[1];
    assert!(
        t0.x == 0.0 && t0.y == 0.0,
        "clamped tangent direction changed: {t0:?}"
    );
}

#[test]
fn json_output_of_the_validation_commands_has_the_documented_fields() {
    let exe = env!("CARGO_BIN_EXE_turfsim");
    let out = Command::new(exe)
        .args([
            "validate",
            "elastica",
            "--load-ratio",
            "2.54",
            "--elements",
            "10",
            "--json",
        ])
        .output()
        .unwrap();
    assert!(out.status.success());
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    for key in [
        "load_ratio",
        "elements",
        "theta0_deg",
        "theta0_exact_deg",
        "theta0_rel_error",
        "x_tip",
        "x_tip_exact",
        "y_tip",
        "y_tip_exact",
        "wall_s",
    ] {
        assert!(v.get(key).is_some(), "missing {key}");
    }
    let out = Command::new(exe)
        .args(["validate", "moment", "--moment-ratio", "1", "--json"])
        .output()
        .unwrap();
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    for key in ["x_tip", "x_tip_exact", "y_tip", "y_tip_exact"] {
        assert!(v.get(key).is_some(), "missing {key}");
    }
    let out = Command::new(exe)
        .args([
            "validate",
            "vibration",
            "--elements",
            "6",
            "--periods",
            "2",
            "--json",
        ])
        .output()
        .unwrap();
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    for key in ["omega", "omega_exact", "rel_error"] {
        assert!(v.get(key).is_some(), "missing {key}");
    }
}

#[test]
fn bad_command_line_values_are_refused_with_a_message() {
    let exe = env!("CARGO_BIN_EXE_turfsim");
    for (args, needle) in [
        (
            vec!["validate", "elastica", "--load-ratio", "0.5"],
            "--load-ratio",
        ),
        (
            vec!["validate", "elastica", "--elements", "0"],
            "--elements",
        ),
        (vec!["validate", "vibration", "--dt-us=-1"], "--dt-us"),
    ] {
        let out = Command::new(exe).args(&args).output().unwrap();
        assert!(!out.status.success(), "{args:?} must fail");
        let err = String::from_utf8_lossy(&out.stderr);
        assert!(err.contains(needle), "{args:?}: {err}");
    }
}

/// Steps a released bent tube (the benchmark tube) `steps` times under a dead lateral tip
/// force (pN), refactoring J every `refresh` steps; returns the tube, the worst residual
/// and the refactorisations done.
fn released_tube(refresh: u64, steps: u64, tip_force: f64) -> (Tube, f64, u64) {
    let p = ModelParams {
        jacobian_refresh_steps: refresh,
        ..ModelParams::default()
    };
    let (mut tube, mats, mut work) = validate::bench::bent_tube(40, &p).unwrap();
    let cfg = StepConfig::from_params(&p);
    let ext = vec![Vec3::zeros(); tube.q.len()];
    let loads = EndLoads {
        force: Vec3::new(0.0, tip_force, 0.0),
        ..Default::default()
    };
    let before = work.refactorisations;
    let mut worst = 0.0f64;
    for k in 0..steps {
        let st = advance_tube(&mut tube, &mats, &cfg, &ext, &loads, &mut work, k).unwrap();
        assert!(st.residual <= cfg.tol, "step {k}: residual {}", st.residual);
        worst = worst.max(st.residual);
    }
    (tube, worst, work.refactorisations - before)
}

#[test]
fn reusing_the_projection_factor_changes_the_trajectory_only_within_the_tolerance() {
    // Same converged states to the constraint tolerance: after 4000 steps of free motion the
    // trajectories with J refactored every step and every 8 steps agree to ~1e-9 of the
    // tube length (the per-step differences are below tol = 1e-10 of an element length
    // and this motion is not chaotic).
    let (a, ra, na) = released_tube(1, 4000, 0.0);
    let (b, rb, nb) = released_tube(8, 4000, 0.0);
    assert_eq!(na, 4000);
    assert_eq!(
        nb, 500,
        "one refactorisation per 8 steps, no fallback needed here"
    );
    let len = 40.0 * 0.1;
    let dev =
        a.q.iter()
            .step_by(2)
            .zip(b.q.iter().step_by(2))
            .map(|(x, y)| (x - y).norm())
            .fold(0.0f64, f64::max);
    println!("max node distance {dev:.3e} um; worst residuals {ra:.1e} / {rb:.1e}");
    assert!(dev < 1e-8 * len, "trajectories differ by {dev} um");
}

#[test]
fn a_stale_factor_that_does_not_converge_is_replaced_at_once() {
    // Refresh only every 10^9 steps, and a lateral tip force of 100 B / L^2 that swings the
    // tube far from its first shape: the first factor soon stops converging within
    // STALE_MAX_ITER iterations, and the step refactors at its own configuration instead
    // of failing.
    let (tube, worst, n) = released_tube(1_000_000_000, 20_000, 1.0e4);
    let tip = tube.pos(tube.n_elem());
    println!(
        "refactorisations over 20000 steps: {n}, worst residual {worst:.1e}, tip y {:.3} um",
        tip.y
    );
    assert!(
        tip.y > 1.0,
        "the tube did not swing far: tip y {} um",
        tip.y
    );
    assert!(n > 1, "the stale factor was never replaced");
    assert!(n < 20_000, "every step refactored: the reuse never worked");
}

#[test]
fn a_closed_output_pipe_ends_the_command_quietly() {
    // `turfsim ... | head -1`: the reader goes away after one line; the command must end
    // without a panic message (it used to panic in the next println!).
    use std::io::{BufRead, BufReader};
    use std::process::Stdio;
    let mut child = Command::new(env!("CARGO_BIN_EXE_turfsim"))
        .args([
            "bench",
            "step",
            "--elements",
            "10,10,10,10,10,10",
            "--steps",
            "2000",
        ])
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let mut first = String::new();
    BufReader::new(child.stdout.take().unwrap())
        .read_line(&mut first)
        .unwrap();
    assert!(first.starts_with("machine:"), "{first}");
    // The reader is dropped here: the pipe is closed.
    let out = child.wait_with_output().unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(!err.contains("panicked"), "stderr: {err}");
}
