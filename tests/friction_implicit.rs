//! The implicit friction (docs/contact.md, "Friction at the end of the step"; model 7's
//! default: 16 projected passes of one sweep, Anderson depth 4) tested under load, at 0.5,
//! 1 and 2 ps, against the continuous law, and beside the explicit scheme of models 1-5
//! that it replaces (which fails the same checks) and model 6's unprojected sweeps.
//!
//! The scene: tube B along x, a two-element cantilever clamped at its first node; tube A
//! along y, free at both ends,
//! lying across B with its middle node on the middle of B's first segment at the
//! equilibrium wall distance (one node-to-chord contact). A sideways load on A, spread
//! over its nodes by their masses (a uniform acceleration: A translates, it does not bend),
//! is ramped up over `RAMP` and then held. The continuous law's creep speed v under a load
//! F = f mu P_m solves phi(v) = f: 0.5 mm/s at f = 0.25 and 1 mm/s at 0.5 (the regularised
//! branch below v_reg = 1 mm/s), 56 mm/s at 0.75 (v0 0.75^(1/beta)).

use turfsim::contact::{ContactEngine, FrictionLaw, LjLaw, SweepReport};
use turfsim::model::{EndBc, FrictionMemory, FrictionScheme, ModelParams, Scene, Tube, Vec3};
use turfsim::sim::{Engine, FieldReport, ForceField};

/// The contact engine with a dead load on tube 0 (A), pN per unit mass (a uniform
/// acceleration), scaled by `ramp(step)`.
struct Loaded {
    inner: ContactEngine,
    /// Load per unit lumped mass, pN/fg.
    accel: Vec3,
    /// Lumped mass of each block of A, fg.
    masses: Vec<f64>,
    /// Steps over which the load rises linearly from 0.
    ramp: u64,
    /// Steps taken.
    steps: u64,
}

impl ForceField for Loaded {
    fn add_forces(&mut self, scene: &Scene, forces: &mut [Vec<Vec3>]) -> FieldReport {
        let r = self.inner.add_forces(scene, forces);
        let s = ((self.steps + 1) as f64 / self.ramp.max(1) as f64).min(1.0);
        for b in (0..forces[0].len()).step_by(2) {
            forces[0][b] += self.accel * (self.masses[b] * s);
        }
        self.steps += 1;
        r
    }

    fn friction_pass(
        &mut self,
        scene: &Scene,
        inv_mass: &[f64],
        axes: &[(usize, Vec3)],
        imp: &mut [Vec<(usize, Vec3)>],
    ) -> Option<SweepReport> {
        ForceField::friction_pass(&mut self.inner, scene, inv_mass, axes, imp)
    }

    fn friction_response(&mut self, scene: &Scene) -> Vec<FrictionMemory> {
        ForceField::friction_response(&mut self.inner, scene)
    }
}

/// A one-thread engine whose field is [`Loaded`], unloaded until `accel` is set.
fn loaded_engine(masses: Vec<f64>, ramp: u64) -> Engine<Loaded> {
    Engine::with_threads(
        Loaded {
            inner: ContactEngine::new(),
            accel: Vec3::zeros(),
            masses,
            ramp,
            steps: 0,
        },
        1,
    )
}

const A_ELEMS: usize = 2;
const ELEM: f64 = 0.1;

/// The crossed pair at rest, in contact, with parameters `p`.
fn pair(p: &ModelParams) -> Scene {
    let r = LjLaw::new(p).r_eq();
    let z = 1.0;
    // A short, stiff cantilever: the contact 50 nm from its clamp.
    let b = Tube::straight(Vec3::new(1.0, 1.0, z), Vec3::x(), 2, ELEM);
    // A's middle node above the middle of B's first segment [1.0, 1.1].
    let half = 0.5 * A_ELEMS as f64 * ELEM;
    let mut a = Tube::straight(
        Vec3::new(1.05, 1.0 - half, z + p.outer_diameter_um + r),
        Vec3::y(),
        A_ELEMS,
        ELEM,
    );
    a.base = EndBc::Free;
    let mut scene = Scene::new(p.clone(), [2.0, 2.0], vec![a, b]);
    scene.time = 0.0;
    scene
}

fn params(dt: f64, beta: f64, scheme: FrictionScheme) -> ModelParams {
    ModelParams {
        time_step_us: dt,
        friction_beta: beta,
        friction_scheme: scheme,
        // Plain HRZ masses, so that the load (spread by the HRZ masses) accelerates A
        // uniformly (the default doubles the top node's mass, for the punch).
        top_mass_factor: 1.0,
        // Ten times the default damping: the load's ramp excites a slow, lightly damped
        // mode of the pair (the contact force then swings by +-10 % for the whole run at
        // the default), and the creep speed is that of the mean force only where the law
        // is linear. The drag of the damping at the creep speeds, a m v < 0.01 pN, is
        // 1e-6 of the load.
        damping_rate_per_us: 331.0,
        ..ModelParams::default()
    }
}

/// Mass of A and of each of its blocks (HRZ lumped, as the integrator uses them).
fn masses(scene: &Scene) -> (f64, Vec<f64>) {
    let a = &scene.tubes[0];
    let mats = turfsim::model::ElementMatrices::new(a.elem_len);
    let m = a.block_masses(&mats, scene.params.mass_per_length_fg_per_um);
    (m.iter().step_by(2).sum(), m)
}

/// The global index of A's middle node (A is tube 0).
const MID: u32 = (A_ELEMS / 2) as u32;

/// What a loaded run measured over its last `window` steps.
struct Drift {
    /// Mean slip speed of A's middle node against B's material point, um/us (from the
    /// relative displacement over the window).
    drift: f64,
    /// The continuous law's creep speed at the window's mean P_m, um/us.
    law: f64,
    /// Largest friction power of any step, relative to mu P_m |slip| (<= 0 expected).
    max_power: f64,
}

fn pm_of(engine: &Engine<Loaded>) -> f64 {
    let pairs = &engine.field.inner.friction_pairs().pairs;
    let p = pairs
        .iter()
        .find(|p| p.node == MID)
        .expect("A's middle node is in contact");
    assert_eq!(pairs.len(), 1, "one contact: {pairs:?}");
    p.pm
}

/// A loaded at `frac` of mu P_m along `dir` (P_m measured at rest first).
fn loaded_drift(p: &ModelParams, dir: Vec3, frac: f64, steps: u64, window: u64) -> Drift {
    let mut scene = pair(p);
    let (m_a, blocks) = masses(&scene);
    let mut engine = loaded_engine(blocks, steps / 4);
    // Settle in contact without load, then measure P_m.
    let settle = (2e-3 / p.time_step_us) as u64;
    for k in 0..settle {
        engine.step(&mut scene, k).expect("settles");
    }
    let pm0 = pm_of(&engine);
    engine.field.accel = dir * (frac * p.friction_mu * pm0 / m_a);
    let law = FrictionLaw::new(p);
    let mut max_power = f64::NEG_INFINITY;
    let mut pm_sum = 0.0;
    let mut start = None;
    let rel = |s: &Scene, t: f64| {
        let b = &s.tubes[1];
        s.tubes[0].pos(MID as usize) - (b.pos(0) * (1.0 - t) + b.pos(1) * t)
    };
    for k in 0..steps {
        engine.step(&mut scene, settle + k).expect("finite");
        let pairs = engine.field.inner.friction_pairs();
        let (t, pm) = (pairs.pairs[0].t, pairs.pairs[0].pm);
        // The friction force's direction: the implicit sweep's outcome (the explicit scheme
        // records none).
        let ratio = pairs.outcomes.first().map(|o| o.ratio);
        let slip = engine.field.inner.slip_vectors(&scene)[0];
        if let Some(r) = ratio
            && slip.norm() > 0.0
            && k >= steps - window
        {
            max_power = max_power.max(r.dot(&slip) / slip.norm());
        }
        if k == steps - window {
            start = Some((rel(&scene, t), t));
        }
        if k >= steps - window {
            pm_sum += pm;
        }
    }
    let (r0, t) = start.expect("window inside the run");
    let drift = (rel(&scene, t) - r0).dot(&dir) / (window as f64 * p.time_step_us);
    let pm = pm_sum / window as f64;
    // The creep speed: the v with mu P_m phi(v) = frac mu P_m0 (phi increasing: bisection).
    let target = frac * pm0 / pm;
    let (mut lo, mut hi) = (0.0, 10.0);
    for _ in 0..200 {
        let mid = 0.5 * (lo + hi);
        if law.phi(mid) < target {
            lo = mid;
        } else {
            hi = mid;
        }
    }
    Drift {
        drift,
        law: 0.5 * (lo + hi),
        max_power,
    }
}

const STEPS_2PS: u64 = 12_000;

fn steps_at(dt: f64) -> u64 {
    (STEPS_2PS as f64 * 2e-6 / dt) as u64
}

#[test]
fn a_loaded_contact_creeps_at_the_continuous_laws_speed_at_every_step_size() {
    for dt in [2e-6, 1e-6, 0.5e-6] {
        let p = params(dt, 0.1, FrictionScheme::Implicit);
        for (dir, name) in [(Vec3::x(), "along B"), (Vec3::y(), "along A")] {
            for frac in [0.25, 0.5, 0.75] {
                let n = steps_at(dt);
                let d = loaded_drift(&p, dir, frac, n, n / 4);
                println!(
                    "dt {dt:e} us, {name}, load {frac}: drift {:.4e} m/s, law {:.4e} m/s, max power ratio {:.2e}",
                    d.drift, d.law, d.max_power
                );
                assert!(
                    (d.drift - d.law).abs() < 0.1 * d.law,
                    "dt {dt}, {name}, {frac}: drift {} vs law {}",
                    d.drift,
                    d.law
                );
                // The friction force opposes the end-of-step slip at every step of the
                // window (steady creep). In the load's ramp, a stuck contact's slip can
                // reverse for a step while its friction still holds the load: the sweep's
                // mobility (node masses) is not the constrained one (docs/contact.md).
                assert!(d.max_power < 0.0, "friction power {}", d.max_power);
            }
        }
    }
}

#[test]
fn the_explicit_scheme_creeps_hundreds_of_times_faster_than_the_law_at_2_ps() {
    let p = params(2e-6, 0.1, FrictionScheme::Explicit);
    let n = steps_at(2e-6);
    let d = loaded_drift(&p, Vec3::x(), 0.25, n, n / 4);
    println!(
        "explicit, 2 ps, 25 %: drift {:.4e} m/s, law {:.4e} m/s",
        d.drift, d.law
    );
    assert!(d.drift.abs() > 20.0 * d.law, "{} vs {}", d.drift, d.law);
}

#[test]
fn with_beta_zero_a_contact_below_coulombs_bound_does_not_move() {
    for dt in [2e-6, 1e-6, 0.5e-6] {
        let p = params(dt, 0.0, FrictionScheme::Implicit);
        for frac in [0.25, 0.5, 0.75] {
            let n = steps_at(dt);
            let d = loaded_drift(&p, Vec3::x(), frac, n, n / 4);
            println!("beta 0, dt {dt:e}, load {frac}: drift {:.3e} m/s", d.drift);
            assert!(d.drift.abs() < 1e-6, "dt {dt}, {frac}: {}", d.drift);
        }
    }
}

/// Momentum-weighted velocity of tube 0 (A) with the integrator's (HRZ) masses.
fn velocity_of_a(scene: &Scene, blocks: &[f64], m_a: f64) -> Vec3 {
    let a = &scene.tubes[0];
    (0..a.q.len())
        .step_by(2)
        .map(|b| a.v[b] * blocks[b])
        .sum::<Vec3>()
        / m_a
}

#[test]
fn loaded_beyond_coulombs_bound_a_contact_slides_as_the_law_says() {
    // 150 % of mu P_m, applied at once, no damping: A accelerates along B with
    // M a = F - mu P_m phi(|v_s|), phi of the end-of-step slip (backward Euler), compared
    // summed over the steps where the net force is at least 20 % of mu P_m (before the
    // terminal speed v0 1.5^(1/beta) = 58 m/s, where it vanishes).
    for dt in [2e-6, 1e-6, 0.5e-6] {
        let p = ModelParams {
            damping_rate_per_us: 0.0,
            ..params(dt, 0.1, FrictionScheme::Implicit)
        };
        let mut scene = pair(&p);
        let (m_a, blocks) = masses(&scene);
        let mut engine = loaded_engine(blocks.clone(), 1);
        let settle = (2e-3 / dt) as u64;
        for k in 0..settle {
            engine.step(&mut scene, k).expect("settles");
        }
        let pm0 = pm_of(&engine);
        let f = 1.5 * p.friction_mu * pm0;
        engine.field.accel = Vec3::x() * (f / m_a);
        let law = FrictionLaw::new(&p);
        let (mut lhs, mut rhs, mut n) = (0.0, 0.0, 0);
        let mut worst: f64 = 0.0;
        const SWITCH: u64 = 20;
        let mut v = velocity_of_a(&scene, &blocks, m_a).x;
        for k in 0..(4e-4 / dt) as u64 {
            engine.step(&mut scene, settle + k).expect("finite");
            let pm = engine.field.inner.friction_pairs().pairs[0].pm;
            let slip = engine.field.inner.slips(&scene)[0];
            let applied = engine.field.inner.friction_pairs().outcomes[0].ratio.norm();
            let net = f - p.friction_mu * pm * law.phi(slip);
            let v_new = velocity_of_a(&scene, &blocks, m_a).x;
            // The first steps after the load's jump are the switch from stick to slip: the
            // sweep's slip estimate lags the actual one there (phi 0.60 against 0.86 in the
            // first step at 2 ps, 0.1 % apart after ten).
            if k >= SWITCH {
                worst = worst.max((applied - law.phi(slip)).abs() / law.phi(slip));
            }
            if k >= SWITCH && net > 0.2 * p.friction_mu * pm0 {
                lhs += m_a * (v_new - v) / dt;
                rhs += net;
                n += 1;
            }
            v = v_new;
        }
        println!(
            "dt {dt:e}: {n} steps, mean M a {:.2} pN, mean F - mu P_m phi(v) {:.2} pN, final speed {v:.2} m/s, worst |friction| / (mu P_m phi(v)) - 1: {worst:.2e}",
            lhs / n as f64,
            rhs / n as f64
        );
        assert!(n > 20, "too few steps compared: {n}");
        assert!(worst < 0.01, "dt {dt}: friction off the law by {worst}");
        assert!((lhs - rhs).abs() < 0.01 * rhs, "dt {dt}: {lhs} vs {rhs}");
    }
}

#[test]
fn a_pair_of_free_tubes_conserves_momentum_while_friction_stops_its_slip() {
    // Both tubes free at both ends, no damping, sliding across each other at 0.5 m/s:
    // friction and contact are internal, so the total momentum stays (to round-off) while
    // the slip is stopped.
    for dt in [2e-6, 1e-6, 0.5e-6] {
        let p = ModelParams {
            damping_rate_per_us: 0.0,
            ..params(dt, 0.1, FrictionScheme::Implicit)
        };
        let mut scene = pair(&p);
        scene.tubes[1].base = EndBc::Free;
        for b in (0..scene.tubes[0].q.len()).step_by(2) {
            scene.tubes[0].v[b] = Vec3::new(0.25, 0.0, 0.0);
        }
        for b in (0..scene.tubes[1].q.len()).step_by(2) {
            scene.tubes[1].v[b] = Vec3::new(-0.25, 0.0, 0.0);
        }
        let momentum = |s: &Scene| -> Vec3 {
            s.tubes
                .iter()
                .map(|t| {
                    let mats = turfsim::model::ElementMatrices::new(t.elem_len);
                    let m = t.block_masses(&mats, p.mass_per_length_fg_per_um);
                    (0..t.q.len())
                        .step_by(2)
                        .map(|b| t.v[b] * m[b])
                        .sum::<Vec3>()
                })
                .sum()
        };
        let p0 = momentum(&scene);
        let mut engine = Engine::with_threads(ContactEngine::new(), 1);
        let steps = (4e-3 / dt) as u64;
        for k in 0..steps {
            engine.step(&mut scene, k).expect("finite");
        }
        let p1 = momentum(&scene);
        let slip = engine.field.slips(&scene);
        println!("dt {dt:e}: momentum {p0:?} -> {p1:?} fg m/s, slips {slip:?} m/s");
        // Friction and contact impulses cancel exactly; what remains is the round-off of
        // the velocities v = (q_{n+1} - q_n) / h: at most one ulp of a coordinate
        // (2.2e-16 um at 1 um) over h per node and step, times the mass, accumulated over
        // the steps (a bound; the observed sum grows like a random walk, far below it).
        // One tube's momentum is 0.25 m/s x 0.037 fg = 9e-3 fg m/s.
        let total_mass: f64 = 2.0 * masses(&scene).0;
        let bound = steps as f64 * 2.2e-16 / dt * total_mass;
        assert!(
            (p1 - p0).norm() < bound,
            "dt {dt}: {p0:?} -> {p1:?}, bound {bound:e}"
        );
        assert!(!slip.is_empty() && slip.iter().all(|s| *s < p.friction_v_reg_um_per_us));
    }
}

#[test]
fn with_beta_zero_sliding_starts_when_the_load_reaches_mu_p_m() {
    // The block on an incline, with P_m as the normal force (the adhesion's pseudo-normal
    // force sets the bound, not the load): the sideways load rises in steps of 1 % of
    // mu P_m, each held 1,500 steps at 2 ps; the contact must hold (drift < 1e-6 m/s) up
    // to 99 % and slide from 101 % on.
    let p = params(2e-6, 0.0, FrictionScheme::Implicit);
    let mut scene = pair(&p);
    let (m_a, blocks) = masses(&scene);
    let mut engine = loaded_engine(blocks, 1);
    let mut k = 0;
    let mut run = |engine: &mut Engine<Loaded>, scene: &mut Scene, n: u64| {
        for _ in 0..n {
            engine.step(scene, k).expect("finite");
            k += 1;
        }
    };
    run(&mut engine, &mut scene, 1000);
    let pm0 = pm_of(&engine);
    // Up to 89 % in a ramp of 3,000 steps (a jump would slip the contact).
    engine.field.ramp = 3000;
    engine.field.steps = 0;
    engine.field.accel = Vec3::x() * (0.89 * p.friction_mu * pm0 / m_a);
    run(&mut engine, &mut scene, 3500);
    let rel = |s: &Scene| {
        let b = &s.tubes[1];
        let t = 0.5;
        s.tubes[0].pos(MID as usize).x - (b.pos(0) * (1.0 - t) + b.pos(1) * t).x
    };
    let mut first_sliding = None;
    for pct in 90..=110 {
        let frac = pct as f64 / 100.0;
        engine.field.accel = Vec3::x() * (frac * p.friction_mu * pm0 / m_a);
        run(&mut engine, &mut scene, 500);
        let x0 = rel(&scene);
        run(&mut engine, &mut scene, 1000);
        let drift = (rel(&scene) - x0) / (1000.0 * p.time_step_us);
        // The bound at the current P_m.
        let pm = pm_of(&engine);
        let ratio = frac * pm0 / pm;
        println!("load {pct} % of mu P_m0 ({ratio:.4} of the bound): drift {drift:.3e} m/s");
        if drift.abs() > 1e-6 && first_sliding.is_none() {
            first_sliding = Some(ratio);
        }
        if drift > 1e-3 && ratio > 1.0 {
            break; // sliding off B
        }
        if ratio < 0.99 {
            assert!(drift.abs() < 1e-6, "held below the bound: {ratio} {drift}");
        }
    }
    let r = first_sliding.expect("slides once past the bound");
    assert!(
        (0.99..=1.01).contains(&r),
        "starts to slide at {r} of mu P_m"
    );
}

/// A small generated turf (8 tubes of 20 elements, rho_S = 50, 60 deg), relaxed 4 ns and
/// compressed at 3 m/s to strain 0.02 with step `dt` and friction `scheme`; then 200 more
/// steps, after each the end-of-step slip of every contact and (implicit scheme) whether
/// its friction is below the sliding threshold (|force| / (mu P_m) < phi(v_reg): the law
/// holds it at a slip below v_reg).
fn turf_slips(dt: f64, scheme: FrictionScheme) -> (Vec<f64>, Vec<f64>) {
    let r = turf_run(ModelParams {
        time_step_us: dt,
        friction_scheme: scheme,
        ..ModelParams::default()
    });
    (r.held, r.all)
}

/// What [`turf_run`] measured over its last 200 steps.
struct TurfRun {
    /// End-of-step slips of the contacts below the sliding threshold, um/us.
    held: Vec<f64>,
    /// End-of-step slips of all contacts, um/us.
    all: Vec<f64>,
    /// Contacts present in all 200 steps.
    whole: usize,
    /// Of those, the ones whose friction force turned by more than 90 degrees from one step
    /// to the next at least once.
    reversing: usize,
    /// Their friction reversals in all.
    reversals: usize,
    /// The worst end-of-step constraint residual max |c| / L_e.
    worst_residual: f64,
}

/// The small turf of [`turf_slips`] generated and relaxed with the model parameters `p` on
/// `threads` threads: the scene and its engine.
fn relaxed_small_turf(p: &ModelParams, threads: usize) -> (Scene, Engine<ContactEngine>) {
    use turfsim::sim::RelaxSettings;
    use turfsim::sim::stages::{finish, start_relax};
    use turfsim::turf::{TurfSpec, generate};
    let mut spec = TurfSpec::new(8, 50.0, 60f64.to_radians(), 7);
    spec.elements_per_tube = 20;
    let (scene, _) = generate(&spec, p).expect("generates");
    let relax = RelaxSettings {
        time_us: 0.004,
        sample_every: 100,
        ..Default::default()
    };
    let mut engine = Engine::with_threads(ContactEngine::new(), threads);
    let mut st = start_relax(scene, &relax, Vec::new());
    // A relaxation reads no compression setting.
    finish(
        &mut st,
        &relax,
        &Default::default(),
        &mut engine,
        &mut |_, _| {},
    )
    .expect("relaxes");
    (st.scene, engine)
}

/// The small turf of [`relaxed_small_turf`] compressed to strain 0.02 with the model
/// parameters `p` on `threads` threads: the scene and its engine.
fn compressed_small_turf(p: &ModelParams, threads: usize) -> (Scene, Engine<ContactEngine>) {
    use turfsim::sim::stages::{finish, start_compress};
    use turfsim::sim::{CompressSettings, RelaxSettings};
    let (scene, mut engine) = relaxed_small_turf(p, threads);
    let compress = CompressSettings {
        speed_um_per_us: Some(3.0),
        max_strain: 0.02,
        sample_every: 100,
        ..Default::default()
    };
    let mut st = start_compress(scene, &compress, Vec::new());
    // A compression reads no relaxation setting.
    finish(
        &mut st,
        &RelaxSettings::default(),
        &compress,
        &mut engine,
        &mut |_, _| {},
    )
    .expect("compresses");
    (st.scene, engine)
}

/// The run of [`turf_slips`] with the model parameters `p`.
fn turf_run(p: ModelParams) -> TurfRun {
    let (scene, engine) = compressed_small_turf(&p, 1);
    turf_window(scene, engine, p)
}

/// The 200 steps of [`turf_run`] from a compressed `scene` (and its engine), under `p`.
fn turf_window(mut scene: Scene, mut engine: Engine<ContactEngine>, p: ModelParams) -> TurfRun {
    use std::collections::HashMap;
    let (dt, scheme) = (p.time_step_us, p.friction_scheme);
    scene.params = p.clone();
    let threshold = FrictionLaw::new(&p).phi(p.friction_v_reg_um_per_us);
    let (mut held, mut all) = (Vec::new(), Vec::new());
    let (mut sweeps, mut unconverged) = (0u64, 0u64);
    let mats = turfsim::model::ElementMatrices::new(scene.tubes[0].elem_len);
    let mut worst_residual = 0.0f64;
    // Per contact (node, seg): steps present, reversals, last friction force.
    let mut track: HashMap<(u32, u32), (u32, usize, Vec3)> = HashMap::new();
    for k in 0..200 {
        let rep = engine.step(&mut scene, k).expect("finite");
        sweeps += rep.friction_sweeps as u64;
        if rep.friction_change > p.friction_tol_um_per_us {
            unconverged += 1;
        }
        for t in &scene.tubes {
            worst_residual = worst_residual.max(t.max_constraint_residual(&mats));
        }
        let slips = engine.field.slips(&scene);
        let fp = engine.field.friction_pairs();
        for (i, s) in slips.iter().enumerate() {
            all.push(*s);
            if scheme == FrictionScheme::Implicit && fp.outcomes[i].ratio.norm() < threshold {
                held.push(*s);
            }
            let pr = &fp.pairs[i];
            let e = track
                .entry((pr.node, pr.seg))
                .or_insert((0, 0, Vec3::zeros()));
            if e.0 > 0 && e.2.dot(&pr.warm) < 0.0 {
                e.1 += 1;
            }
            e.0 += 1;
            e.2 = pr.warm;
        }
    }
    let whole: Vec<_> = track.values().filter(|e| e.0 == 200).collect();
    let reversing = whole.iter().filter(|e| e.1 > 0).count();
    let reversals = whole.iter().map(|e| e.1).sum();
    println!(
        "  {scheme:?}, dt {dt:e} us, projected passes {}: {:.1} friction sweeps per step, {unconverged} of 200 steps stopped at the limit of {}; worst end-of-step constraint residual {worst_residual:.2e} (tolerance {:e}); {reversing} of {} contacts reverse their friction ({reversals} reversals)",
        p.friction_projected_passes,
        sweeps as f64 / 200.0,
        p.friction_sweeps,
        p.constraint_tol,
        whole.len()
    );
    TurfRun {
        held,
        all,
        whole: whole.len(),
        reversing,
        reversals,
        worst_residual,
    }
}

fn median(mut v: Vec<f64>) -> f64 {
    assert!(!v.is_empty(), "no contacts");
    v.sort_by(f64::total_cmp);
    v[v.len() / 2]
}

#[test]
fn in_a_compressed_turf_the_contacts_the_law_holds_slip_below_v_reg_at_every_step_size() {
    // The target (docs/contact.md): the median end-of-step slip of the contacts
    // below the sliding threshold is under v_reg at 2, 1 and 0.5 ps; with one Jacobi sweep
    // and a second projection (commit cc1fb34) it was 0.15 / 0.14 / 0.033 m/s; under model
    // 7's 16 passes (2026-12-25) 0.69 / 0.60 / 0.49 mm/s. And the
    // slip of all contacts (most slide in a compressed turf) is far below the explicit
    // law's chatter.
    let v_reg = ModelParams::default().friction_v_reg_um_per_us;
    let mut all_2ps = 0.0;
    for dt in [2e-6, 1e-6, 0.5e-6] {
        let (held, all) = turf_slips(dt, FrictionScheme::Implicit);
        let (n_held, n_all) = (held.len(), all.len());
        let (m_held, m_all) = (median(held), median(all));
        println!(
            "implicit, dt {dt:e} us: {n_held} of {n_all} contact-steps below the threshold, median slip {m_held:.3e} m/s (all contacts {m_all:.3e} m/s; v_reg {v_reg:e})"
        );
        assert!(n_held >= 100, "dt {dt:e}: only {n_held} held contact-steps");
        assert!(
            m_held < v_reg,
            "dt {dt:e}: median slip of held contacts {m_held:e} m/s, v_reg {v_reg:e}"
        );
        if dt == 2e-6 {
            all_2ps = m_all;
        }
    }
    let (_, all) = turf_slips(2e-6, FrictionScheme::Explicit);
    let m = median(all);
    println!("explicit, 2 ps: median slip of all contacts {m:.3e} m/s");
    assert!(m > 1.0, "the explicit scheme chatters at m/s: {m}");
    assert!(
        all_2ps < 0.35 * m,
        "implicit {all_2ps} against explicit {m} m/s"
    );
}

#[test]
fn ending_the_step_on_the_constraints_stops_the_friction_reversals() {
    // docs/contact.md, "Ending the step on the constraints": model 6 applies the sweeps'
    // correction without a projection after it; the next step's projection moves the nodes
    // back along the constraint normals and reverses that part of the velocity, and the
    // contacts' friction swings from one side to the other every few steps. With the
    // passes projected (`friction_projected_passes`) the step ends on the constraints.
    for dt in [2e-6, 1e-6, 0.5e-6] {
        let base = ModelParams {
            time_step_us: dt,
            ..ModelParams::default()
        }
        .with_model6_friction();
        let m6 = turf_run(base.clone());
        let pp = turf_run(ModelParams {
            friction_projected_passes: 2,
            ..base.clone()
        });
        let frac = |r: &TurfRun| r.reversals as f64 / r.whole as f64;
        println!(
            "dt {dt:e}: reversals per contact in 200 steps {:.2} (model 6) against {:.2} (2 projected passes); reversing contacts {} / {} against {} / {}",
            frac(&m6),
            frac(&pp),
            m6.reversing,
            m6.whole,
            pp.reversing,
            pp.whole
        );
        assert!(
            m6.whole >= 10 && pp.whole >= 10,
            "contacts {} {}",
            m6.whole,
            pp.whole
        );
        // The state ends on the constraints, to the projection's tolerance (the
        // projection's stopping test is max |c| / L_e <= tol; 1 % above it for the
        // recomputation's round-off).
        assert!(
            pp.worst_residual <= 1.01 * base.constraint_tol,
            "dt {dt:e}: end-of-step residual {:e}",
            pp.worst_residual
        );
        assert!(
            m6.worst_residual > 10.0 * base.constraint_tol,
            "model 6 ends off the constraints: {:e}",
            m6.worst_residual
        );
        // Measured on this turf: 3.8 / 2.2 / 1.2 reversals per contact under model 6 and
        // 1.9 / 1.0 / 0.23 with 2 projected passes at 2 / 1 / 0.5 ps (a small turf just
        // compressed: many of its contacts really slide and turn). On a paper turf model 6's
        // contacts reverse ~22 times in 200 steps and the projected passes' median is 0
        // (docs/contact.md); here the bound only asks for a clear reduction.
        assert!(
            frac(&pp) < 0.6 * frac(&m6),
            "dt {dt:e}: reversals {} against model 6's {}",
            frac(&pp),
            frac(&m6)
        );
    }
}

#[test]
fn anderson_mixing_speeds_up_the_projected_passes() {
    // The projected passes converge slowly to friction and constraints solved together (a
    // pass holds a contact by its node alone, the projection spreads part of that along the
    // tube); Anderson mixing of the passes (`friction_anderson_depth`) speeds that up.
    // Both windows start from the same compressed state (made with the plain passes), so
    // only the mixing differs in the 200 steps measured. Measured on this turf at 2 ps
    // with 8 passes (code of 2026-12-25): the held contacts' median end-of-step slip
    // 17 mm/s plain, 1.9 mm/s with depth 4. Unpaired (each window after its own
    // compression) the same comparison gave 37 against 2.6 mm/s and, after a change of the
    // relaxation's passes, 17 against 5.0: a chaotic trajectory differs with every setting,
    // hence the pairing and a factor 4 only.
    let base = ModelParams {
        friction_projected_passes: 8,
        ..ModelParams::default().with_model6_friction()
    };
    let (scene, _) = compressed_small_turf(&base, 1);
    let fresh = || Engine::with_threads(ContactEngine::new(), 1);
    let plain = turf_window(scene.clone(), fresh(), base.clone());
    let mixed = turf_window(
        scene,
        fresh(),
        ModelParams {
            friction_anderson_depth: 4,
            ..base.clone()
        },
    );
    let (n_plain, n_mixed) = (plain.held.len(), mixed.held.len());
    let (m_plain, m_mixed) = (median(plain.held), median(mixed.held));
    println!(
        "8 projected passes: held contacts' median slip {m_plain:.3e} m/s plain ({n_plain} contact-steps), {m_mixed:.3e} with Anderson depth 4 ({n_mixed})"
    );
    assert!(
        n_plain >= 100 && n_mixed >= 100,
        "held contact-steps {n_plain} {n_mixed}"
    );
    assert!(
        m_mixed < 0.25 * m_plain,
        "Anderson {m_mixed:e} against plain {m_plain:e} m/s"
    );
    assert!(
        mixed.worst_residual <= 1.01 * base.constraint_tol,
        "ends on the constraints: {:e}",
        mixed.worst_residual
    );
}

#[test]
fn the_projected_passes_give_the_same_bits_on_one_and_two_threads() {
    // Determinism of model 7's friction: the passes, their projections and the Anderson
    // mixing (sums in the contacts' order) do not depend on the thread count.
    let p = ModelParams::default();
    let bits = |threads| {
        let (scene, _) = compressed_small_turf(&p, threads);
        // Friction contacts at the end, or the test would say nothing of the passes.
        assert!(
            !scene.friction.is_empty(),
            "no friction contacts on {threads} thread(s)"
        );
        let mut b: Vec<u64> = Vec::new();
        for t in &scene.tubes {
            b.extend(
                t.q.iter()
                    .chain(&t.v)
                    .flat_map(|x| [x.x, x.y, x.z])
                    .map(f64::to_bits),
            );
        }
        for m in &scene.friction {
            b.extend(m.force.iter().map(|f| f.to_bits()));
        }
        b
    };
    assert_eq!(bits(1), bits(2), "1 and 2 threads differ");
}

#[test]
fn the_projected_passes_stop_once_a_pass_changes_no_slip_beyond_the_tolerance() {
    // Up to `friction_projected_passes` passes: a pass whose sweeps change no contact's
    // slip by more than `friction_tol_um_per_us` is the last (its projection already ended
    // the step on the constraints). On the small turf at rest after its relaxation, with
    // up to 16 passes of one sweep each, some steps stop early; every step that stopped
    // before the limit did so at the tolerance, and every step ends on the constraints.
    // The count of contacts above the tolerance agrees with the largest change: none
    // exactly where the change is within the tolerance.
    // Model 7's friction: 16 passes of one sweep, Anderson depth 4.
    let p = ModelParams::default();
    assert_eq!(
        (p.friction_projected_passes, p.friction_sweeps),
        (16, 1),
        "the test's pass count below"
    );
    let (mut scene, mut engine) = relaxed_small_turf(&p, 1);
    let mats = turfsim::model::ElementMatrices::new(scene.tubes[0].elem_len);
    let (mut early, mut passes) = (0u32, 0u64);
    for k in 0..200 {
        let rep = engine.step(&mut scene, k).expect("finite");
        passes += rep.friction_sweeps as u64;
        assert!(rep.friction_sweeps >= 1 && rep.friction_sweeps <= 16);
        assert_eq!(
            rep.friction_above > 0,
            rep.friction_change > p.friction_tol_um_per_us,
            "step {k}: {} contact(s) above the tolerance at a largest change of {:e} um/us",
            rep.friction_above,
            rep.friction_change
        );
        assert!(
            rep.friction_above as usize <= scene.friction.len(),
            "step {k}: more than the contacts"
        );
        if rep.friction_sweeps < 16 {
            early += 1;
            assert!(
                rep.friction_change <= p.friction_tol_um_per_us,
                "step {k} stopped after {} passes at a change of {:e} um/us",
                rep.friction_sweeps,
                rep.friction_change
            );
        }
        for t in &scene.tubes {
            let r = t.max_constraint_residual(&mats);
            assert!(r <= 1.01 * p.constraint_tol, "step {k}: residual {r:e}");
        }
    }
    println!(
        "at rest, up to 16 passes: {:.2} passes per step, {early} of 200 steps stopped early",
        passes as f64 / 200.0
    );
    assert!(early > 0, "no step stopped before the limit");
}
