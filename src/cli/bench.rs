//! `turfsim bench ...`: measurements printed as tables (never asserted in tests).

use clap::{Args, Subcommand};

use crate::model::ModelParams;
use crate::validate::bench;

/// Benchmarks.
#[derive(Debug, Subcommand)]
pub enum BenchCmd {
    /// Element-steps per second of one tube stepped with the constraint enforced.
    Step(StepArgs),
    /// Lumped against consistent mass: first-mode accuracy and explicit stability limit.
    Mass(JsonArg),
    /// Work against precision: elastica tip error of dynamic relaxation vs wall time over N, dt.
    WorkPrecision(WorkPrecisionArgs),
    /// Whole-scene steps per second with contact and friction, and the scaling with size
    /// (each size in its own process so the peak memory is its own).
    Forest(ForestArgs),
    /// sigma_b and E against the time step on a reduced turf, with wall time.
    Timestep(TimestepArgs),
    /// Wall time of one whole job per stage (generate, relax, compress, analyse), by
    /// default the paper's: 50 tubes x 100 elements, relax 0.2 us, 3 m/s to strain 0.11.
    Job(JobArgs),
    /// One size of `bench forest` (used by it; prints one JSON line).
    #[command(hide = true)]
    ForestOne(ForestOneArgs),
}

/// Options of `bench forest`.
#[derive(Debug, Args)]
pub struct ForestArgs {
    /// Tube counts.
    #[arg(long, value_delimiter = ',', default_value = "25,50,100,200,450")]
    pub tubes: Vec<usize>,
    /// Elements per tube.
    #[arg(long, default_value_t = 100)]
    pub elements: usize,
    /// Steps timed per size.
    #[arg(long, default_value_t = 1000)]
    pub steps: u64,
    /// Threads.
    #[arg(long, default_value_t = 2)]
    pub threads: usize,
    /// Friction scheme: `implicit` (the default, model 8's passes) or `explicit` (model
    /// 5's law, to compare with code before model 6).
    #[arg(long, default_value = "implicit", value_parser = ["implicit", "explicit"])]
    pub friction_scheme: String,
    /// Steps taken before the timed ones (the scene settles out of its generated state);
    /// fewer make an instruction profile of a large cell affordable.
    #[arg(long, default_value_t = 500)]
    pub warmup: u64,
    /// Print JSON lines (one object per size, as each finishes) instead of a table.
    #[arg(long)]
    pub json: bool,
}

/// Options of `bench job`.
#[derive(Debug, Args)]
pub struct JobArgs {
    /// Tubes.
    #[arg(long, default_value_t = 50)]
    pub tubes: usize,
    /// Elements per tube (0.1 um each).
    #[arg(long, default_value_t = 100)]
    pub elements: usize,
    /// Seed density rho_S, /um^2.
    #[arg(long, default_value_t = 50.0)]
    pub seed_density: f64,
    /// Cone angle alpha, degrees.
    #[arg(long, default_value_t = 60.0)]
    pub cone_angle: f64,
    /// Turf seed.
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// Relaxation time, us.
    #[arg(long, default_value_t = 0.2)]
    pub relax: f64,
    /// Punch speed, m/s.
    #[arg(long, default_value_t = 3.0)]
    pub speed: f64,
    /// Target nominal strain.
    #[arg(long, default_value_t = 0.11)]
    pub strain: f64,
    /// Threads.
    #[arg(long, default_value_t = 2)]
    pub threads: usize,
    /// Verlet skin of the contact search, nm (default: the contact engine's); results do
    /// not depend on it, only the cost does.
    #[arg(long)]
    pub skin_nm: Option<f64>,
    /// End the relaxation at the equilibrium criterion (potential-energy drift and kinetic
    /// energy over a 0.02 us window both below 1e-3 of the bending energy) if it holds
    /// before --relax.
    #[arg(long)]
    pub until_equilibrium: bool,
    /// Constraint tolerance of the relaxation and compression, max |c| / L_e (default: the
    /// model's 1e-10; the generated turf is the same either way): run time against error.
    #[arg(long)]
    pub constraint_tol: Option<f64>,
    /// Friction scheme: `implicit` (the default: model 8's passes; model 7's with `--set
    /// friction_linear_passes=false`, model 6's sweeps with `--set
    /// friction_projected_passes=0 --set friction_sweeps=4`), `explicit` (model 5's
    /// law), or
    /// `both` (the same job under each, explicit first, and the ratio of their wall times).
    #[arg(long, default_value = "implicit", value_parser = ["implicit", "explicit", "both"])]
    pub friction_scheme: String,
    /// A model parameter at another value than its default, KEY=VALUE (a `[model]` key and
    /// a TOML literal), repeatable; for example `--set friction_sweeps=8`. The friction
    /// scheme is `--friction-scheme`'s.
    #[arg(long = "set", value_name = "KEY=VALUE")]
    pub set: Vec<String>,
    /// Print JSON lines instead of a table.
    #[arg(long)]
    pub json: bool,
}

/// Options of `bench timestep`.
#[derive(Debug, Args)]
pub struct TimestepArgs {
    /// Tubes of the reduced turf.
    #[arg(long, default_value_t = 12)]
    pub tubes: usize,
    /// Elements per tube (0.1 um each).
    #[arg(long, default_value_t = 30)]
    pub elements: usize,
    /// Time steps, ps (the first is the reference).
    #[arg(long, value_delimiter = ',', default_value = "1,2,4,8,16")]
    pub dt_ps: Vec<f64>,
    /// Threads.
    #[arg(long, default_value_t = 2)]
    pub threads: usize,
    /// Print JSON lines (one object per time step) instead of a table.
    #[arg(long)]
    pub json: bool,
}

/// Options of `bench forest-one`.
#[derive(Debug, Args)]
pub struct ForestOneArgs {
    /// Tubes.
    #[arg(long)]
    pub tubes: usize,
    /// Elements per tube.
    #[arg(long)]
    pub elements: usize,
    /// Steps timed.
    #[arg(long)]
    pub steps: u64,
    /// Threads.
    #[arg(long)]
    pub threads: usize,
    /// Friction scheme (`implicit` or `explicit`).
    #[arg(long, default_value = "implicit", value_parser = ["implicit", "explicit"])]
    pub friction_scheme: String,
    /// Steps before the timed ones.
    #[arg(long, default_value_t = 500)]
    pub warmup: u64,
}

/// Options of `bench step`.
#[derive(Debug, Args)]
pub struct StepArgs {
    /// Elements per tube (comma-separated list).
    #[arg(long, value_delimiter = ',', default_value = "10,50,100,200")]
    pub elements: Vec<usize>,
    /// Steps timed per row.
    #[arg(long, default_value_t = 20000)]
    pub steps: u64,
    /// Steps between refactorisations of J (comma-separated list; default: the model's).
    #[arg(long, value_delimiter = ',')]
    pub refresh: Vec<u64>,
    /// Timed repeats per row; the table gives the fastest and the median.
    #[arg(long, default_value_t = 3)]
    pub repeats: u32,
    /// Print JSON lines instead of a table.
    #[arg(long)]
    pub json: bool,
}

/// Only a `--json` switch.
#[derive(Debug, Args)]
pub struct JsonArg {
    /// Print JSON lines instead of a table.
    #[arg(long)]
    pub json: bool,
}

/// Options of `bench work-precision`.
#[derive(Debug, Args)]
pub struct WorkPrecisionArgs {
    /// Load ratio P / Pcr.
    #[arg(long, default_value_t = 2.54)]
    pub load_ratio: f64,
    /// Element counts.
    #[arg(long, value_delimiter = ',', default_value = "4,8,16")]
    pub elements: Vec<usize>,
    /// Time steps as fractions of the explicit stability limit.
    #[arg(long, value_delimiter = ',', default_value = "0.8,0.4,0.2")]
    pub dt_fractions: Vec<f64>,
    /// Print JSON lines instead of a table.
    #[arg(long)]
    pub json: bool,
}

fn machine() -> String {
    let cpu = std::fs::read_to_string("/proc/cpuinfo")
        .ok()
        .and_then(|s| {
            s.lines()
                .find(|l| l.starts_with("model name"))
                .map(|l| l.split(':').nth(1).unwrap_or("").trim().to_string())
        })
        .unwrap_or_else(|| "unknown CPU".into());
    let native = if cfg!(target_feature = "avx2") {
        "built with AVX2+ (target-cpu=native)"
    } else {
        "portable build"
    };
    let sweeps = if crate::integrate::lanes::enabled() {
        "AVX2 projection sweeps (TURFSIM_SIMD=off for scalar)"
    } else {
        "scalar projection sweeps"
    };
    format!("{cpu}, {native}, {sweeps}, one thread")
}

/// Run a benchmark.
pub fn run(cmd: BenchCmd) -> anyhow::Result<()> {
    match cmd {
        BenchCmd::Step(a) => bench_step(a),
        BenchCmd::Timestep(a) => bench_timestep(a),
        BenchCmd::Job(a) => bench_job(a),
        BenchCmd::ForestOne(a) => bench_forest_one(a),
        BenchCmd::Forest(a) => bench_forest(a),
        BenchCmd::Mass(a) => bench_mass(a),
        BenchCmd::WorkPrecision(a) => bench_work_precision(a),
    }
}

/// `bench step`: element-steps per second of one tube with the constraint enforced.
fn bench_step(a: StepArgs) -> anyhow::Result<()> {
    if !a.json {
        outln!("machine: {}", machine());
        outln!(
            "{:>8} {:>8} {:>10} {:>8} {:>9} {:>16} {:>16} {:>10} {:>10}",
            "elements",
            "steps",
            "dt (us)",
            "refresh",
            "wall (s)",
            "elem-steps/s",
            "median",
            "Newton it",
            "residual"
        );
        outln!(
            "(best and median of {} repeats; wall = the fastest repeat)",
            a.repeats.max(1)
        );
    }
    let refresh = if a.refresh.is_empty() {
        vec![ModelParams::default().jacobian_refresh_steps]
    } else {
        a.refresh.clone()
    };
    for n in a.elements {
        anyhow::ensure!(n >= 1, "--elements must be >= 1");
        anyhow::ensure!(a.repeats >= 1, "--repeats must be >= 1");
        for &k in &refresh {
            anyhow::ensure!(k >= 1, "--refresh must be >= 1");
            let r = bench::step_speed(n, a.steps, k, a.repeats)?;
            if a.json {
                outln!("{}", serde_json::to_string(&r)?);
            } else {
                outln!(
                    "{:>8} {:>8} {:>10.1e} {:>8} {:>9.3} {:>16.3e} {:>16.3e} {:>10.2} {:>10.1e}",
                    r.elements,
                    r.steps,
                    r.dt_us,
                    r.jacobian_refresh,
                    r.wall_s,
                    r.element_steps_per_s,
                    r.element_steps_per_s_median,
                    r.mean_iterations,
                    r.max_residual
                );
            }
        }
    }
    Ok(())
}

/// `bench timestep`: sigma_b and E against the time step on a reduced turf.
fn bench_timestep(a: TimestepArgs) -> anyhow::Result<()> {
    let rows = bench::timestep_study(a.tubes, a.elements, &a.dt_ps, a.threads)?;
    if a.json {
        for r in &rows {
            outln!("{}", serde_json::to_string(r)?);
        }
        return Ok(());
    }
    outln!("machine: {} (threads: {})", machine(), a.threads);
    outln!(
        "reduced turf: {} tubes x {} elements, rho_S = 50 /um^2, alpha = pi/3, compressed at 3 m/s to strain 0.11",
        a.tubes,
        a.elements
    );
    outln!(
        "{:>7} {:>10} {:>12} {:>16} {:>9}  outcome",
        "dt (ps)",
        "E (MPa)",
        "sigma_b MPa",
        "sigma_b change",
        "wall (s)"
    );
    let mut best = None;
    for r in &rows {
        outln!(
            "{:>7} {:>10.3} {:>12.5} {:>16.3e} {:>9.2}  {}",
            r.dt_ps,
            r.modulus_mpa,
            r.sigma_b_mpa,
            r.sigma_b_rel_change,
            r.wall_s,
            r.outcome
        );
        if r.outcome == "ok" && r.sigma_b_rel_change <= 0.01 {
            best = Some(r.dt_ps);
        }
    }
    match best {
        Some(dt) => {
            outln!("largest step with sigma_b within 1 % of the smallest step's: {dt} ps")
        }
        None => outln!("no step keeps sigma_b within 1 %"),
    }
    Ok(())
}

/// `bench job`: wall time of one whole job per stage.
fn bench_job(a: JobArgs) -> anyhow::Result<()> {
    if let Some(tol) = a.constraint_tol {
        anyhow::ensure!(
            tol > 0.0 && tol.is_finite(),
            "--constraint-tol must be > 0 (got {tol})"
        );
    }
    anyhow::ensure!(
        a.cone_angle > 0.0 && a.cone_angle <= 180.0,
        "--cone-angle must be in (0, 180] degrees"
    );
    use crate::model::FrictionScheme;
    let schemes: Vec<FrictionScheme> = match a.friction_scheme.as_str() {
        "explicit" => vec![FrictionScheme::Explicit],
        "both" => vec![FrictionScheme::Explicit, FrictionScheme::Implicit],
        _ => vec![FrictionScheme::Implicit],
    };
    anyhow::ensure!(
        a.set.iter().all(|kv| kv
            .split_once('=')
            .is_none_or(|(k, _)| k.trim() != "friction_scheme")),
        "--set friction_scheme: use --friction-scheme"
    );
    let model = super::scene::with_sets(&ModelParams::default(), &a.set)?;
    let mut totals = Vec::new();
    for scheme in schemes {
        let model = ModelParams {
            friction_scheme: scheme,
            ..model.clone()
        };
        totals.push((scheme, bench_job_one(&a, model)?));
    }
    if let [(_, explicit), (_, implicit)] = totals[..]
        && !a.json
    {
        outln!(
            "implicit friction ({}) / explicit (model 5): {:.2}x the wall time of the whole job",
            implicit_label(&model),
            implicit / explicit
        );
    }
    Ok(())
}

/// One `bench job` run under `scheme`; returns its total wall time, s.
fn bench_job_one(a: &JobArgs, model: ModelParams) -> anyhow::Result<f64> {
    let scheme = model.friction_scheme;
    let spec = bench::JobBenchSpec {
        model,
        tubes: a.tubes,
        elements: a.elements,
        seed_density: a.seed_density,
        cone_angle: a.cone_angle.to_radians(),
        seed: a.seed,
        relax_us: a.relax,
        speed: a.speed,
        strain: a.strain,
        threads: a.threads,
        skin_um: a.skin_nm.map(|nm| nm * 1e-3),
        until_equilibrium: a.until_equilibrium,
        constraint_tol: a.constraint_tol,
    };
    let rows = bench::job_time(&spec)?;
    let total: f64 = rows.iter().map(|r| r.wall_s).sum();
    if a.json {
        for r in &rows {
            outln!("{}", serde_json::to_string(r)?);
        }
        return Ok(total);
    }
    print_job_header(a, scheme, &spec.model);
    print_stage_rows(&rows);
    Ok(total)
}

/// The implicit friction's setting, as the tables name it: model 8's or model 7's passes
/// or model 6's sweeps, with the keys.
fn implicit_label(p: &ModelParams) -> String {
    let d = ModelParams::default();
    let setting = (
        p.friction_projected_passes,
        p.friction_sweeps,
        p.friction_anderson_depth,
    );
    let passes = (
        d.friction_projected_passes,
        d.friction_sweeps,
        d.friction_anderson_depth,
    );
    let model = if setting == passes && p.friction_linear_passes {
        "model 8"
    } else if setting == passes {
        "model 7"
    } else if setting == (0, 4, 0) {
        "model 6"
    } else {
        "another setting"
    };
    let linear = if p.friction_linear_passes && p.friction_projected_passes >= 3 {
        ", all but the last linear"
    } else {
        ""
    };
    format!(
        "{model}: {} projected passes{linear} of up to {} sweep(s), Anderson depth {}",
        p.friction_projected_passes, p.friction_sweeps, p.friction_anderson_depth
    )
}

/// The header of `bench job`'s table: the machine, the friction scheme, the job's turf,
/// relaxation (us) and compression (m/s, strain).
fn print_job_header(a: &JobArgs, scheme: crate::model::FrictionScheme, model: &ModelParams) {
    outln!(
        "machine: {} (threads: {}); friction {}",
        machine(),
        a.threads,
        match scheme {
            crate::model::FrictionScheme::Implicit =>
                format!("implicit ({})", implicit_label(model)),
            crate::model::FrictionScheme::Explicit => "explicit (model 5's law)".to_string(),
        }
    );
    outln!(
        "job: {} tubes x {} elements, rho_S = {} /um^2, alpha = {} deg, seed {}, relax {} us{}, {} m/s to strain {}",
        a.tubes,
        a.elements,
        a.seed_density,
        a.cone_angle,
        a.seed,
        a.relax,
        if a.until_equilibrium {
            " or to equilibrium"
        } else {
            ""
        },
        a.speed,
        a.strain
    );
    if !a.set.is_empty() {
        outln!("model keys set: {}", a.set.join(", "));
    }
}

/// `bench job`'s table: per stage the steps, wall and CPU time (s) and the wall time's parts, then the
/// contact split and (model 6) the friction sweeps.
fn print_stage_rows(rows: &[bench::JobStageRow]) {
    outln!(
        "{:>9} {:>8} {:>9} {:>9} {:>9} {:>10} {:>10} {:>9} {:>9} {:>8} {:>7}",
        "stage",
        "steps",
        "wall (s)",
        "CPU (s)",
        "steps/s",
        "sim us/s",
        "contact s",
        "tubes s",
        "other s",
        "it/tube",
        "lists"
    );
    let mut total = 0.0;
    for r in rows {
        total += r.wall_s;
        let rate = |x: f64| {
            if r.steps > 0 {
                format!("{:.1}", x / r.wall_s)
            } else {
                "-".into()
            }
        };
        outln!(
            "{:>9} {:>8} {:>9.2} {:>9.2} {:>9} {:>10} {:>10.2} {:>9.2} {:>9.2} {:>8.2} {:>7}",
            r.stage,
            r.steps,
            r.wall_s,
            r.cpu_s,
            rate(r.steps as f64),
            if r.steps > 0 {
                format!("{:.4}", r.simulated_us / r.wall_s)
            } else {
                "-".into()
            },
            r.field_s,
            r.tubes_s,
            r.wall_s - r.field_s - r.tubes_s,
            r.iterations_per_tube_step,
            r.list_builds
        );
    }
    outln!("{:>9} {:>8} {:>9.2}", "total", "", total);
    outln!(
        "contact s, split: serial before the pair loop (gathers, skin check, list builds) / parallel pair loop / serial after (scatter of the reactions)"
    );
    for r in rows.iter().filter(|r| r.steps > 0) {
        outln!(
            "{:>9} {:>10.2} {:>10.2} {:>10.2}",
            r.stage,
            r.contact_before_s,
            r.contact_pairs_s,
            r.contact_after_s
        );
    }
    if rows.iter().any(|r| r.sweeps_per_step > 0.0) {
        println!(
            "implicit friction: sweeps s (part of tubes s) / sweeps per step (all passes) / steps ended above the tolerance / contacts per step above it after the last pass / contacts per step / contact solves per step / colours per step"
        );
        for r in rows.iter().filter(|r| r.steps > 0) {
            println!(
                "{:>9} {:>10.2} {:>10.2} {:>10} {:>10.1} {:>10.0} {:>10.0} {:>10.1}",
                r.stage,
                r.friction_s,
                r.sweeps_per_step,
                r.unconverged_steps,
                r.above_tolerance_per_step,
                r.contacts_per_step,
                r.solves_per_step,
                r.colours_per_step
            );
        }
    }
}

/// `bench forest-one`: one size of `bench forest`, as one JSON line.
fn bench_forest_one(a: ForestOneArgs) -> anyhow::Result<()> {
    let scheme = if a.friction_scheme == "explicit" {
        crate::model::FrictionScheme::Explicit
    } else {
        crate::model::FrictionScheme::Implicit
    };
    let r = bench::forest_speed(a.tubes, a.elements, a.warmup, a.steps, a.threads, scheme)?;
    outln!("{}", serde_json::to_string(&r)?);
    Ok(())
}

/// `bench forest`: whole-scene steps per second and the scaling with size, each size in
/// its own process.
fn bench_forest(a: ForestArgs) -> anyhow::Result<()> {
    let exe = std::env::current_exe()?;
    if !a.json {
        outln!(
            "machine: {} (threads: {}); friction {}",
            machine(),
            a.threads,
            a.friction_scheme
        );
        outln!(
            "{:>6} {:>9} {:>8} {:>11} {:>14} {:>10} {:>14} {:>10}",
            "tubes",
            "elements",
            "steps",
            "steps/s",
            "ns/elem-step",
            "vs 50",
            "sim us / s",
            "peak MB"
        );
    }
    let mut ref50 = None;
    for n in a.tubes {
        let out = std::process::Command::new(&exe)
            .args([
                "bench",
                "forest-one",
                "--tubes",
                &n.to_string(),
                "--elements",
            ])
            .arg(a.elements.to_string())
            .args([
                "--steps",
                &a.steps.to_string(),
                "--threads",
                &a.threads.to_string(),
                "--friction-scheme",
                &a.friction_scheme,
                "--warmup",
                &a.warmup.to_string(),
            ])
            .output()?;
        anyhow::ensure!(
            out.status.success(),
            "bench forest-one --tubes {n} failed: {}",
            String::from_utf8_lossy(&out.stderr)
        );
        let r: bench::ForestBench = serde_json::from_slice(&out.stdout)?;
        if a.json {
            outln!("{}", serde_json::to_string(&r)?);
            continue;
        }
        if n == 50 {
            ref50 = Some(r.ns_per_element_step);
        }
        let rel = ref50.map_or("-".to_string(), |x| {
            format!("{:.2}", r.ns_per_element_step / x)
        });
        outln!(
            "{:>6} {:>9} {:>8} {:>11.1} {:>14.1} {:>10} {:>14.4} {:>10.1}",
            r.tubes,
            r.tubes * r.elements,
            r.steps,
            r.steps_per_s,
            r.ns_per_element_step,
            rel,
            r.simulated_us_per_s,
            r.peak_rss_mb
        );
    }
    Ok(())
}

/// `bench mass`: lumped against consistent mass.
fn bench_mass(a: JsonArg) -> anyhow::Result<()> {
    let rows = bench::mass_comparison(10.0, &[5, 10, 20, 50, 100]);
    if !a.json {
        outln!("clamped-free tube L = 10 um, lateral bending modes (generalised eigenproblem)");
        outln!(
            "{:>8} {:>11} {:>16} {:>16} {:>16}",
            "elements",
            "mass",
            "omega1 rel.err",
            "omega_max rad/us",
            "2/omega_max us"
        );
    }
    for r in rows {
        if a.json {
            outln!("{}", serde_json::to_string(&r)?);
        } else {
            outln!(
                "{:>8} {:>11} {:>16.3e} {:>16.4e} {:>16.4e}",
                r.elements,
                r.mass,
                r.omega1_rel_error,
                r.omega_max,
                r.dt_stable_us
            );
        }
    }
    Ok(())
}

/// `bench work-precision`: elastica tip error against wall time over N and dt.
fn bench_work_precision(a: WorkPrecisionArgs) -> anyhow::Result<()> {
    anyhow::ensure!(a.load_ratio > 1.0, "--load-ratio must be > 1");
    let rows = bench::work_precision(a.load_ratio, &a.elements, &a.dt_fractions)?;
    if !a.json {
        outln!("machine: {}", machine());
        outln!(
            "dynamic relaxation of the elastica, P = {} Pcr, L = 1 um, damping 2 omega1",
            a.load_ratio
        );
        outln!(
            "{:>8} {:>11} {:>14} {:>10} {:>9}",
            "elements",
            "dt (us)",
            "tip rel.err",
            "steps",
            "wall (s)"
        );
    }
    for r in rows {
        if a.json {
            outln!("{}", serde_json::to_string(&r)?);
        } else {
            outln!(
                "{:>8} {:>11.3e} {:>14.3e} {:>10} {:>9.3}",
                r.elements,
                r.dt_us,
                r.tip_rel_error,
                r.steps,
                r.wall_s
            );
        }
    }
    Ok(())
}
