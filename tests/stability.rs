//! Numerical stability under stress (issue 4): hard cases run to nominal strain 0.1 on a
//! reduced turf (8 tubes of 20 elements, 2 um tall). Each must finish with no NaN, the
//! constraint residual within tolerance at every sample, and bounded energies. The worst
//! figures are printed (`cargo test --test stability -- --nocapture`) and quoted in
//! docs/compression.md.

use turfsim::contact::ContactEngine;
use turfsim::model::ModelParams;
use turfsim::sim::stages::{finish, start_compress, start_relax};
use turfsim::sim::{CompressSettings, Engine, RelaxSettings};
use turfsim::turf::{TurfSpec, generate};

struct Worst {
    residual: f64,
    kinetic: f64,
    bending: f64,
    lj: f64,
    strain: f64,
}

fn run_case(name: &str, rho: f64, alpha_deg: f64, params: ModelParams, speed: f64) -> Worst {
    let mut spec = TurfSpec::new(8, rho, alpha_deg.to_radians(), 7);
    spec.elements_per_tube = 20;
    let (scene, _) = generate(&spec, &params).unwrap_or_else(|e| panic!("{name}: {e}"));
    let relax = RelaxSettings {
        time_us: 0.004,
        sample_every: 100,
        ..Default::default()
    };
    let compress = CompressSettings {
        speed_um_per_us: Some(speed),
        max_strain: 0.1,
        sample_every: 100,
        ..Default::default()
    };
    let mut engine = Engine::new(ContactEngine::new());
    let mut run = |mut st: turfsim::sim::StageState| {
        finish(&mut st, &relax, &compress, &mut engine, &mut |_, _| {})
            .unwrap_or_else(|e| panic!("{name}: {}: {e}", st.kind.name()));
        st
    };
    let st = run(start_relax(scene, &relax, Vec::new()));
    let st = run(start_compress(st.scene, &compress, Vec::new()));
    let mut w = Worst {
        residual: 0.0,
        kinetic: 0.0,
        bending: 0.0,
        lj: 0.0,
        strain: turfsim::sim::stages::nominal_strain(&st.scene),
    };
    for s in &st.series {
        for v in [
            s.bending_energy,
            s.kinetic_energy,
            s.lj_energy,
            s.stress,
            s.punch_force,
        ] {
            assert!(v.is_finite(), "{name}: non-finite sample at t = {}", s.time);
        }
        w.residual = w.residual.max(s.constraint_residual);
        w.kinetic = w.kinetic.max(s.kinetic_energy);
        w.bending = w.bending.max(s.bending_energy);
        w.lj = w.lj.max(s.lj_energy.abs());
    }
    for t in &st.scene.tubes {
        assert!(
            t.q.iter().all(|v| v.iter().all(|x| x.is_finite())),
            "{name}: NaN position"
        );
    }
    println!(
        "{name:<22} strain {:.3}  worst residual {:.2e}  max KE {:.3e} aJ  max bending {:.3e} aJ  max |LJ| {:.3e} aJ  LJ capped {}",
        w.strain, w.residual, w.kinetic, w.bending, w.lj, st.scene.diagnostics.lj_capped
    );
    assert!(w.strain >= 0.1, "{name}: stopped at strain {}", w.strain);
    // Every step is projected to the tolerance (the step fails otherwise).
    assert!(
        w.residual <= params.constraint_tol,
        "{name}: residual {}",
        w.residual
    );
    w
}

fn check_bounded(name: &str, w: &Worst) {
    // Bounded energy: the punch does work of order (stress x area x travel), at most a few
    // 1e3 aJ here; a blow-up shows as kinetic energy orders of magnitude above the stored
    // elastic energy. The bound is generous (observed ratios are below 1).
    assert!(
        w.kinetic < 10.0 * (w.bending + w.lj) + 1.0,
        "{name}: kinetic {} against bending {} and LJ {}",
        w.kinetic,
        w.bending,
        w.lj
    );
    assert!(w.bending < 1e6, "{name}: bending energy {}", w.bending);
}

#[test]
fn hard_cases_stay_stable_to_strain_0_1() {
    let base = ModelParams::default();
    let cases: Vec<(&str, f64, f64, ModelParams, f64)> = vec![
        ("reference", 50.0, 60.0, base.clone(), 3.0),
        ("densest (100 /um^2)", 100.0, 60.0, base.clone(), 3.0),
        ("widest cone (pi/2)", 50.0, 90.0, base.clone(), 3.0),
        (
            "friction x10",
            50.0,
            60.0,
            ModelParams {
                friction_mu: 10.0,
                ..base.clone()
            },
            3.0,
        ),
        (
            "friction x0.1",
            50.0,
            60.0,
            ModelParams {
                friction_mu: 0.1,
                ..base.clone()
            },
            3.0,
        ),
        (
            "beta = 0",
            50.0,
            60.0,
            ModelParams {
                friction_beta: 0.0,
                ..base.clone()
            },
            3.0,
        ),
        ("punch 10x faster", 50.0, 60.0, base.clone(), 30.0),
    ];
    for (name, rho, alpha, params, speed) in cases {
        let w = run_case(name, rho, alpha, params, speed);
        check_bounded(name, &w);
    }
}
