//! Measurements behind the numerical choices: stepping speed of one tube, work against
//! precision of the elastica, and the lumped-versus-consistent mass comparison.
//! Printed by `turfsim bench ...`; wall-clock numbers are measurements, never test asserts.

use std::f64::consts::PI;
use std::time::Instant;

use nalgebra::{DMatrix, SymmetricEigen};
use serde::Serialize;

use crate::integrate::leapfrog::{StepConfig, TubeWork, advance_tube, project_to_constraints};
use crate::integrate::{EndLoads, StepError};
use crate::model::{ElementMatrices, ModelParams, Tube, Vec3};

/// Why a benchmark that simulates a turf could not run.
#[derive(Debug, thiserror::Error)]
pub enum BenchError {
    /// The turf could not be generated.
    #[error("generating the benchmark turf: {0}")]
    Turf(#[from] crate::turf::TurfError),
    /// A step of the benchmark scene failed.
    #[error("simulating the benchmark scene: {0}")]
    Sim(#[from] crate::sim::SimError),
}

/// One row of the stepping benchmark.
#[derive(Debug, Clone, Serialize)]
pub struct StepBench {
    /// Elements of the tube.
    pub elements: usize,
    /// Steps timed.
    pub steps: u64,
    /// Time step, us.
    pub dt_us: f64,
    /// Steps between refactorisations of J.
    pub jacobian_refresh: u64,
    /// Timed repeats of `steps` steps each, each from the same initial state.
    pub repeats: u32,
    /// Wall time of the fastest repeat, s.
    pub wall_s: f64,
    /// Element-steps per second of the fastest repeat (the machine is shared: the fastest
    /// repeat is the one least disturbed by other work).
    pub element_steps_per_s: f64,
    /// Element-steps per second, median over the repeats.
    pub element_steps_per_s_median: f64,
    /// Mean Newton iterations of the projection per step.
    pub mean_iterations: f64,
    /// Worst constraint residual over the timed steps, max |c_k| / L_e (dimensionless).
    pub max_residual: f64,
}

/// The benchmark tube: `n` elements of 0.1 um, clamped, bent into a parabola (tip
/// deflection 5 % of its length) and projected onto the constraints; with its matrices and
/// work arrays.
pub fn bent_tube(
    n: usize,
    p: &ModelParams,
) -> Result<(Tube, ElementMatrices, TubeWork), StepError> {
    let le = 0.1;
    let len = le * n as f64;
    let mats = ElementMatrices::new(le);
    let mut tube = Tube::straight(Vec3::zeros(), Vec3::z(), n, le);
    for i in 0..=n {
        let s = i as f64 * le / len;
        tube.q[2 * i].x = 0.05 * len * s * s;
        tube.q[2 * i + 1].x = 0.1 * s;
    }
    let mut work = TubeWork::default();
    project_to_constraints(
        &mut tube,
        &mats,
        p.mass_per_length_fg_per_um,
        1e-13,
        50,
        &mut work,
    )?;
    Ok((tube, mats, work))
}

/// Step one clamped-free tube of `n` elements of 0.1 um (a 10 um CNT at n = 100), released
/// from a bent shape, at the paper's time step with the default damping, refactoring J every
/// `refresh` steps, and time `repeats` blocks of `steps` steps.
pub fn step_speed(
    n: usize,
    steps: u64,
    refresh: u64,
    repeats: u32,
) -> Result<StepBench, StepError> {
    let repeats = repeats.max(1);
    let p = ModelParams {
        jacobian_refresh_steps: refresh,
        ..ModelParams::default()
    };
    let cfg = StepConfig::from_params(&p);
    let loads = EndLoads::default();
    let mut iters = 0u64;
    let mut max_res = 0.0f64;
    let mut walls = Vec::with_capacity(repeats as usize);
    // Every repeat steps the same trajectory from the same released shape (the tube comes
    // to rest under damping, and a tube at rest needs fewer projection iterations).
    for _ in 0..repeats {
        let (mut tube, mats, mut work) = bent_tube(n, &p)?;
        let ext = vec![Vec3::zeros(); tube.q.len()];
        // Warm up (caches, allocation of the work arrays).
        for k in 0..100 {
            advance_tube(&mut tube, &mats, &cfg, &ext, &loads, &mut work, k)?;
        }
        let start = Instant::now();
        for k in 0..steps {
            let st = advance_tube(&mut tube, &mats, &cfg, &ext, &loads, &mut work, 100 + k)?;
            iters += st.iterations as u64;
            max_res = max_res.max(st.residual);
        }
        walls.push(start.elapsed().as_secs_f64());
    }
    walls.sort_by(f64::total_cmp);
    let rate = |wall: f64| (n as u64 * steps) as f64 / wall;
    Ok(StepBench {
        elements: n,
        steps,
        dt_us: cfg.dt,
        jacobian_refresh: refresh,
        repeats,
        wall_s: walls[0],
        element_steps_per_s: rate(walls[0]),
        element_steps_per_s_median: rate(walls[walls.len() / 2]),
        mean_iterations: iters as f64 / (steps * repeats as u64) as f64,
        max_residual: max_res,
    })
}

/// One row of the mass comparison.
#[derive(Debug, Clone, Serialize)]
pub struct MassRow {
    /// Elements of the clamped-free tube.
    pub elements: usize,
    /// "lumped" or "consistent".
    pub mass: &'static str,
    /// Relative error of the first bending frequency against Euler-Bernoulli
    /// (dimensionless).
    pub omega1_rel_error: f64,
    /// Highest bending frequency of the discrete tube, rad/us.
    pub omega_max: f64,
    /// Leapfrog stability limit 2 / omega_max, us.
    pub dt_stable_us: f64,
}

/// Lateral bending eigenfrequencies of the straight clamped-free tube (the linearisation
/// about the straight state decouples lateral motion from the constraints) for lumped and
/// consistent mass: accuracy of the first mode and the explicit stability limit.
pub fn mass_comparison(len: f64, elements: &[usize]) -> Vec<MassRow> {
    let p = ModelParams::default();
    let (b, rho) = (p.bending_stiffness_pn_um2, p.mass_per_length_fg_per_um);
    let omega_eb = 1.875_104_068_711_961f64.powi(2) * (b / (rho * len.powi(4))).sqrt();
    let mut rows = Vec::new();
    for &n in elements {
        let le = len / n as f64;
        let m = ElementMatrices::new(le);
        let nd = 2 * (n + 1);
        let mut k = DMatrix::<f64>::zeros(nd, nd);
        let mut mc = DMatrix::<f64>::zeros(nd, nd);
        let mut ml = DMatrix::<f64>::zeros(nd, nd);
        for e in 0..n {
            for i in 0..4 {
                ml[(2 * e + i, 2 * e + i)] += rho * m.lumped[i];
                for j in 0..4 {
                    k[(2 * e + i, 2 * e + j)] += b * m.k2[i][j];
                    mc[(2 * e + i, 2 * e + j)] += rho * m.mass[i][j];
                }
            }
        }
        // Clamp the base: drop DOFs 0 and 1.
        let k = k.view((2, 2), (nd - 2, nd - 2)).into_owned();
        for (name, mm) in [("lumped", ml), ("consistent", mc)] {
            let mm = mm.view((2, 2), (nd - 2, nd - 2)).into_owned();
            // Symmetric form: L^-1 K L^-T with M = L L^T.
            let l = mm.clone().cholesky().expect("mass is SPD").l();
            let li = l.clone().try_inverse().expect("invertible");
            let a = &li * &k * li.transpose();
            let eig = SymmetricEigen::new((&a + a.transpose()) * 0.5).eigenvalues;
            let mut w: Vec<f64> = eig.iter().map(|x| x.max(0.0).sqrt()).collect();
            w.sort_by(|x, y| x.partial_cmp(y).unwrap());
            rows.push(MassRow {
                elements: n,
                mass: name,
                omega1_rel_error: (w[0] - omega_eb).abs() / omega_eb,
                omega_max: w[w.len() - 1],
                dt_stable_us: 2.0 / w[w.len() - 1],
            });
        }
    }
    rows
}

/// One row of the work-precision table.
#[derive(Debug, Clone, Serialize)]
pub struct WorkPrecisionRow {
    /// Elements.
    pub elements: usize,
    /// Time step, us.
    pub dt_us: f64,
    /// Relative error of the tip deflection against the exact elastica (dimensionless).
    pub tip_rel_error: f64,
    /// Steps to reach the static state.
    pub steps: u64,
    /// Wall time, s.
    pub wall_s: f64,
}

/// Dynamic relaxation of the elastica at P = `ratio` Pcr with the time stepper (damped
/// leapfrog, constraint projection every step) from the Newton solution's neighbourhood:
/// tip error against the exact solution and wall time, for each (N, dt fraction of the
/// stability limit). Shows what accuracy a dynamic run buys per second.
pub fn work_precision(
    ratio: f64,
    elements: &[usize],
    dt_fractions: &[f64],
) -> Result<Vec<WorkPrecisionRow>, StepError> {
    let p = ModelParams::default();
    let (b, rho) = (p.bending_stiffness_pn_um2, p.mass_per_length_fg_per_um);
    let len = 1.0;
    let pcr = PI * PI * b / (4.0 * len * len);
    let exact = super::elliptic::elastica_exact(ratio);
    let mut rows = Vec::new();
    for &n in elements {
        let le = len / n as f64;
        let mats = ElementMatrices::new(le);
        let stable = mass_comparison(len, &[n])[0].dt_stable_us;
        // First-mode frequency of this 1 um tube: critical damping of it relaxes fastest.
        let omega1 = 3.516 * (b / (rho * len.powi(4))).sqrt();
        for &f in dt_fractions {
            let dt = f * stable;
            let theta_g = exact.theta0;
            let mut tube = Tube::straight(Vec3::zeros(), Vec3::z(), n, le);
            for i in 0..=n {
                let s = i as f64 * le;
                let th = theta_g * crate::detmath::sin(0.5 * PI * s / len);
                tube.q[2 * i + 1] =
                    Vec3::new(crate::detmath::sin(th), 0.0, crate::detmath::cos(th));
            }
            // Positions by integrating the tangent (trapezoid on the nodes, then projected).
            for i in 1..=n {
                tube.q[2 * i] =
                    tube.q[2 * i - 2] + (tube.q[2 * i - 1] + tube.q[2 * i + 1]) * (0.5 * le);
            }
            let mut work = TubeWork::default();
            project_to_constraints(&mut tube, &mats, rho, 1e-12, 100, &mut work)?;
            let cfg = StepConfig {
                dt,
                damping_rate: 2.0 * omega1,
                bending_stiffness: b,
                rho,
                tol: 1e-12,
                max_iter: 50,
                // The model's default, so the wall times are those of a production run.
                jacobian_refresh: p.jacobian_refresh_steps,
                // A lone tube under a dead load: the top mass changes the path to
                // equilibrium, not the equilibrium; plain HRZ as in the validation.
                top_mass_factor: 1.0,
                keep_for_impulses: false,
            };
            let ext = vec![Vec3::zeros(); tube.q.len()];
            let loads = EndLoads {
                force: Vec3::new(0.0, 0.0, -ratio * pcr),
                ..Default::default()
            };
            let start = Instant::now();
            let mut steps = 0u64;
            let max_steps = (60.0 / omega1 / dt) as u64;
            loop {
                advance_tube(&mut tube, &mats, &cfg, &ext, &loads, &mut work, steps)?;
                steps += 1;
                let vmax = tube
                    .v
                    .iter()
                    .step_by(2)
                    .fold(0.0f64, |m, v| m.max(v.norm()));
                if (vmax < 1e-10 * len * omega1 && steps > 100) || steps >= max_steps {
                    break;
                }
            }
            let tip = tube.pos(n);
            rows.push(WorkPrecisionRow {
                elements: n,
                dt_us: dt,
                tip_rel_error: ((tip.x / len - exact.x_tip).powi(2)
                    + (tip.z / len - exact.y_tip).powi(2))
                .sqrt()
                    / (exact.x_tip.powi(2) + exact.y_tip.powi(2)).sqrt(),
                steps,
                wall_s: start.elapsed().as_secs_f64(),
            });
        }
    }
    Ok(rows)
}

/// One row of the forest benchmark.
#[derive(Debug, Clone, Serialize, serde::Deserialize)]
pub struct ForestBench {
    /// Tubes.
    pub tubes: usize,
    /// Elements per tube.
    pub elements: usize,
    /// Threads.
    pub threads: usize,
    /// The friction scheme.
    pub friction_scheme: crate::model::FrictionScheme,
    /// Steps timed.
    pub steps: u64,
    /// Steps per second (whole scene: contact, friction, walls, all tubes).
    pub steps_per_s: f64,
    /// Wall time per element-step, ns.
    pub ns_per_element_step: f64,
    /// Simulated time per wall second, us/s.
    pub simulated_us_per_s: f64,
    /// Peak resident memory of the process, MB (VmHWM).
    pub peak_rss_mb: f64,
}

fn peak_rss_mb() -> f64 {
    std::fs::read_to_string("/proc/self/status")
        .ok()
        .and_then(|s| {
            s.lines().find(|l| l.starts_with("VmHWM:")).and_then(|l| {
                l.split_whitespace()
                    .nth(1)
                    .and_then(|v| v.parse::<f64>().ok())
            })
        })
        .map_or(f64::NAN, |kb| kb / 1024.0)
}

/// Generate a turf of `tubes` x `elements` (rho_S = 50 /um^2, alpha = pi/3, seed 1), step
/// it `warmup` times so contacts form, then time `steps` steps with contact and friction
/// (`friction_scheme`).
pub fn forest_speed(
    tubes: usize,
    elements: usize,
    warmup: u64,
    steps: u64,
    threads: usize,
    friction_scheme: crate::model::FrictionScheme,
) -> Result<ForestBench, BenchError> {
    let p = ModelParams {
        friction_scheme,
        ..ModelParams::default()
    };
    let mut spec = crate::turf::TurfSpec::new(tubes, 50.0, PI / 3.0, 1);
    spec.elements_per_tube = elements;
    let (mut scene, _) = crate::turf::generate(&spec, &p)?;
    let mut engine =
        crate::sim::Engine::with_threads(crate::contact::ContactEngine::new(), threads);
    // Inside the engine's pool, as the stages run (`sim::stages::advance`).
    let wall = engine.in_pool(|engine| {
        for k in 0..warmup {
            engine.step(&mut scene, k)?;
        }
        let start = Instant::now();
        for k in 0..steps {
            engine.step(&mut scene, warmup + k)?;
        }
        Ok::<_, crate::sim::SimError>(start.elapsed().as_secs_f64())
    })?;
    let el = scene.n_elements() as f64;
    Ok(ForestBench {
        tubes,
        elements,
        threads,
        friction_scheme,
        steps,
        steps_per_s: steps as f64 / wall,
        ns_per_element_step: wall / (steps as f64 * el) * 1e9,
        simulated_us_per_s: steps as f64 * p.time_step_us / wall,
        peak_rss_mb: peak_rss_mb(),
    })
}

/// One row of the time-step study.
#[derive(Debug, Clone, Serialize)]
pub struct TimestepRow {
    /// Time step, ps.
    pub dt_ps: f64,
    /// Outcome: "ok" or the error that stopped the stage.
    pub outcome: String,
    /// Initial modulus, MPa (NaN, null in JSON, when the measurement failed).
    pub modulus_mpa: f64,
    /// sigma_b at strain 0.1, MPa (NaN when the stage stopped or the measurement failed).
    pub sigma_b_mpa: f64,
    /// |sigma_b - sigma_b(first dt)| / sigma_b(first dt), dimensionless (the first time
    /// step given is the reference).
    pub sigma_b_rel_change: f64,
    /// Wall time of the compression, s.
    pub wall_s: f64,
}

/// Compress one relaxed reduced turf (`tubes` x `elements`, rho_S = 50 /um^2,
/// alpha = pi/3, relaxed 0.01 us at 2 ps) to strain 0.11 at each time step.
pub fn timestep_study(
    tubes: usize,
    elements: usize,
    dts_ps: &[f64],
    threads: usize,
) -> Result<Vec<TimestepRow>, BenchError> {
    use crate::sim::stages::{finish, start_compress, start_relax};
    use crate::sim::{CompressSettings, Engine, RelaxSettings};
    let p = ModelParams::default();
    let mut spec = crate::turf::TurfSpec::new(tubes, 50.0, PI / 3.0, 1);
    spec.elements_per_tube = elements;
    let (scene, _) = crate::turf::generate(&spec, &p)?;
    let relax = RelaxSettings {
        time_us: 0.01,
        ..Default::default()
    };
    let mut engine = Engine::with_threads(crate::contact::ContactEngine::new(), threads);
    let mut st = start_relax(scene, &relax, Vec::new());
    finish(
        &mut st,
        &relax,
        &CompressSettings::default(),
        &mut engine,
        &mut |_, _| {},
    )?;
    let relaxed = st.scene;
    let mut rows: Vec<TimestepRow> = Vec::new();
    for &dt in dts_ps {
        let mut scene = relaxed.clone();
        scene.params.time_step_us = crate::model::units::time_from_ps(dt);
        // Sample at a fixed simulated interval (0.4 ns) whatever the step.
        let compress = CompressSettings {
            sample_every: ((4e-4 / scene.params.time_step_us).round() as u64).max(1),
            ..Default::default()
        };
        let mut st = start_compress(scene, &compress, Vec::new());
        let mut engine = Engine::with_threads(crate::contact::ContactEngine::new(), threads);
        let start = Instant::now();
        let mut outcome = "ok".to_string();
        if let Err(e) = finish(&mut st, &relax, &compress, &mut engine, &mut |_, _| {}) {
            outcome = e.to_string();
        }
        let wall = start.elapsed().as_secs_f64();
        let r = crate::analysis::measure::response(&st.series);
        let ok = outcome == "ok";
        let sb = if ok { r.sigma_b_mpa } else { f64::NAN };
        let base = rows.first().map_or(sb, |r0| r0.sigma_b_mpa);
        rows.push(TimestepRow {
            dt_ps: dt,
            outcome,
            modulus_mpa: if ok { r.modulus_mpa } else { f64::NAN },
            sigma_b_mpa: sb,
            sigma_b_rel_change: (sb - base).abs() / base.abs(),
            wall_s: wall,
        });
    }
    Ok(rows)
}

/// One stage of the paper-job benchmark.
#[derive(Debug, Clone, Serialize)]
pub struct JobStageRow {
    /// Stage name (generate, relax, compress, analyse).
    pub stage: &'static str,
    /// Time steps taken (0 for generate and analyse).
    pub steps: u64,
    /// Wall time of the stage, s.
    pub wall_s: f64,
    /// CPU time of the process during the stage (user and system, all its threads), s: the
    /// stage's cost where other programs share the cores and stretch the wall time.
    pub cpu_s: f64,
    /// Simulated time of the stage, us.
    pub simulated_us: f64,
    /// Wall time in the force field (contact, walls), s.
    pub field_s: f64,
    /// Wall time advancing the tubes (bending forces, leapfrog, projection), s.
    pub tubes_s: f64,
    /// Mean projection iterations per tube-step.
    pub iterations_per_tube_step: f64,
    /// Neighbour-list builds.
    pub list_builds: u64,
    /// Of `field_s`, the contact's serial part before its pair loop (gathers, skin check,
    /// list builds, buffers), s.
    pub contact_before_s: f64,
    /// Of `field_s`, the contact's parallel pair loop, s.
    pub contact_pairs_s: f64,
    /// Of `field_s`, the contact's serial part after it (the reactions' scatter, sums), s.
    pub contact_after_s: f64,
    /// Of `tubes_s`, model 6's friction sweeps, s.
    pub friction_s: f64,
    /// Mean friction sweeps per step (model 6; 0 for the explicit law).
    pub sweeps_per_step: f64,
    /// Steps whose friction sweeps stopped at the limit before the tolerance.
    pub unconverged_steps: u64,
    /// Mean contacts per step whose slip the step's last friction sweep still changed by
    /// more than the tolerance (`friction_tol_um_per_us`).
    pub above_tolerance_per_step: f64,
    /// Mean contacts with friction per step.
    pub contacts_per_step: f64,
    /// Mean contact solves per step over the sweeps.
    pub solves_per_step: f64,
    /// Mean colours of the friction contacts per step (each colour is one parallel pass
    /// of a sweep).
    pub colours_per_step: f64,
}

/// Settings of the paper-job benchmark (`turfsim bench job`).
#[derive(Debug, Clone)]
pub struct JobBenchSpec {
    /// Tubes.
    pub tubes: usize,
    /// Elements per tube (0.1 um each).
    pub elements: usize,
    /// Seed density, /um^2.
    pub seed_density: f64,
    /// Cone angle, rad.
    pub cone_angle: f64,
    /// Turf seed.
    pub seed: u64,
    /// Relaxation time, us.
    pub relax_us: f64,
    /// Punch speed, um/us (= m/s).
    pub speed: f64,
    /// Target strain.
    pub strain: f64,
    /// Threads.
    pub threads: usize,
    /// Verlet skin of the contact search, um (None: the default).
    pub skin_um: Option<f64>,
    /// End the relaxation early at the equilibrium criterion (`RelaxSettings`), opt-in.
    pub until_equilibrium: bool,
    /// Constraint tolerance on max |c| / L_e (None: the model's default, 1e-10).
    pub constraint_tol: Option<f64>,
    /// The model (the default, or with the keys of `bench job --set` replaced; its
    /// `friction_scheme` is model 6's implicit default or model 5's explicit law).
    pub model: ModelParams,
}

/// Run one job the way a campaign does (generate, relax, compress, analyse; default model,
/// sampling and snapshots), timing each stage, and return a row per stage.
pub fn job_time(j: &JobBenchSpec) -> Result<Vec<JobStageRow>, BenchError> {
    use crate::sim::stages::{finish, start_compress, start_relax};
    use crate::sim::{CompressSettings, Engine, RelaxSettings};
    let p = j.model.clone();
    let mut spec = crate::turf::TurfSpec::new(j.tubes, j.seed_density, j.cone_angle, j.seed);
    spec.elements_per_tube = j.elements;
    let mut rows = Vec::new();
    let idle = |stage, (wall, cpu): (f64, f64)| JobStageRow {
        stage,
        steps: 0,
        wall_s: wall,
        cpu_s: cpu,
        simulated_us: 0.0,
        field_s: 0.0,
        tubes_s: 0.0,
        iterations_per_tube_step: 0.0,
        list_builds: 0,
        contact_before_s: 0.0,
        contact_pairs_s: 0.0,
        contact_after_s: 0.0,
        friction_s: 0.0,
        sweeps_per_step: 0.0,
        unconverged_steps: 0,
        above_tolerance_per_step: 0.0,
        contacts_per_step: 0.0,
        solves_per_step: 0.0,
        colours_per_step: 0.0,
    };
    let clock = Stopwatch::start();
    let (mut scene, _) = crate::turf::generate(&spec, &p)?;
    rows.push(idle("generate", clock.read()));
    // The tolerance of the dynamics only: the generated turf is the default's.
    if let Some(tol) = j.constraint_tol {
        scene.params.constraint_tol = tol;
    }
    let relax = RelaxSettings {
        time_us: j.relax_us,
        until_equilibrium: j.until_equilibrium,
        ..Default::default()
    };
    let compress = CompressSettings {
        speed_um_per_us: Some(j.speed),
        max_strain: j.strain,
        ..Default::default()
    };
    let mut state = start_relax(scene, &relax, Vec::new());
    for (name, stage) in [("relax", 0), ("compress", 1)] {
        if stage == 1 {
            state = start_compress(state.scene, &compress, state.snapshots);
        }
        // A fresh engine per stage, as the campaign's stage runner builds one.
        let mut contact = crate::contact::ContactConfig::default();
        if let Some(skin) = j.skin_um {
            contact.skin_um = skin;
        }
        let field = crate::contact::ContactEngine::with_config(contact);
        let mut engine = Engine::with_threads(field, j.threads);
        let t0 = state.scene.time;
        let clock = Stopwatch::start();
        finish(&mut state, &relax, &compress, &mut engine, &mut |_, _| {})?;
        let (wall_s, cpu_s) = clock.read();
        let c = engine.counters;
        let ph = engine.field.phases();
        rows.push(JobStageRow {
            stage: name,
            steps: c.steps,
            wall_s,
            cpu_s,
            simulated_us: state.scene.time - t0,
            field_s: c.field_s,
            tubes_s: c.tubes_s,
            iterations_per_tube_step: c.iterations as f64 / c.tube_steps.max(1) as f64,
            list_builds: engine.field.list_builds(),
            contact_before_s: ph.before_s,
            contact_pairs_s: ph.pairs_s,
            contact_after_s: ph.after_s,
            friction_s: c.friction_s,
            sweeps_per_step: c.friction_sweeps as f64 / c.steps.max(1) as f64,
            unconverged_steps: c.friction_unconverged,
            above_tolerance_per_step: c.friction_above as f64 / c.steps.max(1) as f64,
            contacts_per_step: c.friction_contacts as f64 / c.steps.max(1) as f64,
            solves_per_step: c.friction_solves as f64 / c.steps.max(1) as f64,
            colours_per_step: c.friction_colours as f64 / c.steps.max(1) as f64,
        });
    }
    let clock = Stopwatch::start();
    let m = crate::analysis::measure::measure_compression(&state);
    let stats = crate::analysis::stats::turf_stats(&state.scene);
    std::hint::black_box((m, stats));
    rows.push(idle("analyse", clock.read()));
    Ok(rows)
}

/// Wall and process CPU time since [`Stopwatch::start`].
struct Stopwatch {
    wall: Instant,
    cpu_s: f64,
}

impl Stopwatch {
    fn start() -> Self {
        Stopwatch {
            wall: Instant::now(),
            cpu_s: process_cpu_s(),
        }
    }

    /// (wall, CPU) seconds so far.
    fn read(&self) -> (f64, f64) {
        (
            self.wall.elapsed().as_secs_f64(),
            process_cpu_s() - self.cpu_s,
        )
    }
}

/// CPU time this process has used so far (user and system, all threads), s; NaN where
/// the system does not say.
fn process_cpu_s() -> f64 {
    let mut u = std::mem::MaybeUninit::<libc::rusage>::uninit();
    // SAFETY: getrusage writes a whole rusage into the pointer it is given on success.
    if unsafe { libc::getrusage(libc::RUSAGE_SELF, u.as_mut_ptr()) } != 0 {
        return f64::NAN;
    }
    // SAFETY: initialised by the successful call above.
    let u = unsafe { u.assume_init() };
    let s = |t: libc::timeval| t.tv_sec as f64 + t.tv_usec as f64 * 1e-6;
    s(u.ru_utime) + s(u.ru_stime)
}
