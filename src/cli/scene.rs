//! `turfsim scene ...`: single-scene commands for users who want one turf.

use std::path::{Path, PathBuf};

use anyhow::Context;
use clap::{Args, Subcommand};
use indicatif::{ProgressBar, ProgressStyle};
use serde::Serialize;

use crate::analysis::measure::{coarsen, measure_compression};
use crate::analysis::stats::turf_stats;
use crate::contact::{ContactEngine, count_contacts};
use crate::io;
use crate::model::units::density_to_g_per_cm3;
use crate::model::{ModelParams, Scene};
use crate::sim::equilibrium::{EquilibriumCriterion, summarize};
use crate::sim::stages::{finish, start_compress, start_relax};
use crate::sim::{CompressSettings, Engine, RelaxSettings, StageKind, StageState};
use crate::turf::{TurfSpec, generate};

/// Single-scene commands.
#[derive(Debug, Subcommand)]
pub enum SceneCmd {
    /// Generate a virtual turf by the constrained random walk.
    Generate(GenerateArgs),
    /// Relax a scene under bending and van der Waals forces.
    Relax(RelaxArgs),
    /// Turf statistics: tortuosity K, line density l, connectivity gamma, height, density.
    Stats(StatsArgs),
    /// Compress a relaxed scene with the flat punch.
    Compress(CompressArgs),
    /// Measurements of a compression: E, first peak, sigma_b, wavelength, binormals.
    Measure(MeasureArgs),
    /// Figures of a compression: stress-strain, energies, rose plots, pictures of the turf.
    Plot(PlotArgs),
    /// VTK files for ParaView / OVITO: the tubes of a scene or state and of each of its
    /// snapshots (.vtp), substrate and punch (.vtp), and .pvd time series of both.
    Export(ExportArgs),
    /// Paired compressions of the same relaxed turfs, one per value of a model parameter,
    /// with per-value ensembles and paired differences (intervals).
    Sweep(super::sweep::SweepArgs),
}

/// Options of `scene generate`.
#[derive(Debug, Args)]
pub struct GenerateArgs {
    /// Number of tubes.
    #[arg(long)]
    pub tubes: usize,
    /// Seed density rho_S, tubes per um^2.
    #[arg(long)]
    pub seed_density: f64,
    /// Limiting cone angle alpha, degrees (0, 180].
    #[arg(long)]
    pub cone_angle: f64,
    /// Random seed.
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// Elements per tube.
    #[arg(long, default_value_t = 100)]
    pub elements: usize,
    /// Element length, um.
    #[arg(long, default_value_t = 0.1)]
    pub element_length_um: f64,
    /// Random-walk step w, um.
    #[arg(long, default_value_t = 1.0)]
    pub walk_step_um: f64,
    /// How the walk's polar angle is drawn: uniform_phi (eq. 16 as written) or uniform_cone
    /// (uniform over the cone's solid angle).
    #[arg(long, default_value = "uniform_phi", value_parser = ["uniform_phi", "uniform_cone"])]
    pub walk_angles: String,
    /// Model parameters (TOML with ModelParams keys); defaults are the paper's.
    #[arg(long)]
    pub params: Option<PathBuf>,
    /// Output scene (HDF5).
    #[arg(long)]
    pub out: PathBuf,
}

/// Options of `scene relax`.
#[derive(Debug, Args)]
pub struct RelaxArgs {
    /// Input scene.
    pub input: PathBuf,
    /// Output state (HDF5: relaxed scene plus the energy series).
    #[arg(long)]
    pub out: PathBuf,
    /// Relaxation time, us.
    #[arg(long, default_value_t = 0.2)]
    pub time: f64,
    /// Stop at the first sample where the equilibrium criterion holds (potential-energy
    /// drift and kinetic energy over a 0.02 us window both below 1e-3 of the bending energy;
    /// docs/model.md, "When a relaxation is done"); --time is then the cap.
    #[arg(long)]
    pub until_equilibrium: bool,
    /// Threads (0: all cores).
    #[arg(long, default_value_t = 0)]
    pub threads: usize,
    /// Relax with a model parameter other than the input's (repeatable), e.g.
    /// `--set constraint_tol=1e-8`: the same turf relaxed under another setting. The
    /// output's scene carries the changed value.
    #[arg(long = "set", value_name = "KEY=VALUE")]
    pub set: Vec<String>,
}

/// Options of `scene stats` and `scene measure`.
#[derive(Debug, Args)]
pub struct StatsArgs {
    /// Input scene or state.
    pub input: PathBuf,
    /// Print one JSON object.
    #[arg(long)]
    pub json: bool,
}

/// Options of `scene measure`.
#[derive(Debug, Args)]
pub struct MeasureArgs {
    /// Input compression state.
    #[arg(required_unless_present = "curve")]
    pub input: Option<PathBuf>,
    /// Measure a stress-strain curve from any source instead of a state: a CSV file with a
    /// header line naming a column `strain` (nominal strain from first contact) and one
    /// `stress_Pa` (or `stress`, in Pa; or `stress_MPa`); other columns are ignored. The
    /// same E, first-peak, load-drop and sigma_b estimators; no balance, wavelength or
    /// binormals (they need the turf).
    #[arg(long, value_name = "FILE.csv", conflicts_with_all = ["input", "coarsen"])]
    pub curve: Option<PathBuf>,
    /// Measure the series as if it had been sampled every K intervals (consecutive groups
    /// of K samples merged, interval means averaged): a sample-interval study on a run
    /// already made (docs/convergence.md). 1 = as recorded.
    #[arg(long, default_value_t = 1, value_name = "K")]
    pub coarsen: usize,
    /// Print one JSON object.
    #[arg(long)]
    pub json: bool,
}

/// Options of `scene compress`.
#[derive(Debug, Args)]
pub struct CompressArgs {
    /// Relaxed scene or relax state.
    pub input: PathBuf,
    /// Output state (HDF5: final scene, series, snapshots).
    #[arg(long)]
    pub out: PathBuf,
    /// Target nominal strain.
    #[arg(long, default_value_t = 0.11)]
    pub strain: f64,
    /// Punch speed, m/s (= um/us); default the model's 3 m/s.
    #[arg(long)]
    pub speed: Option<f64>,
    /// Threads (0: all cores).
    #[arg(long, default_value_t = 0)]
    pub threads: usize,
    /// Compress with a model parameter other than the input's (repeatable), e.g. model 8's
    /// friction on a state relaxed under model 7 (`--set friction_linear_passes=true`; on
    /// one relaxed before model 7 also `--set friction_projected_passes=16 --set
    /// friction_sweeps=1 --set friction_anderson_depth=4`): a scene runs under the
    /// parameters it carries. The output's scene carries the changed values.
    #[arg(long = "set", value_name = "KEY=VALUE")]
    pub set: Vec<String>,
}

/// Options of `scene export`.
#[derive(Debug, Args)]
pub struct ExportArgs {
    /// Scene or state (a state's snapshots are exported too, in time order).
    pub input: PathBuf,
    /// Output folder: `NN-<label>.vtp`, `NN-<label>-walls.vtp`, `turf.pvd`, `walls.pvd`.
    #[arg(long)]
    pub out: PathBuf,
    /// Points per element along the Hermite centre line.
    #[arg(long, default_value_t = 8)]
    pub samples: usize,
}

/// Options of `scene plot`.
#[derive(Debug, Args)]
pub struct PlotArgs {
    /// Compression state.
    pub input: PathBuf,
    /// Output directory.
    #[arg(long)]
    pub out: PathBuf,
    /// Tile the periodic cell n x n in the turf pictures (Fig. 12 uses 3).
    #[arg(long, default_value_t = 1)]
    pub tile: usize,
}

/// `scene stats` output (units in the field names).
#[derive(Debug, Serialize)]
pub struct StatsOut {
    /// Tortuosity K = (1/L) int |kappa| ds, 1/um.
    #[serde(rename = "K")]
    pub k: f64,
    /// Line density l: tube length per volume, 1/um^2.
    pub line_density: f64,
    /// Connectivity gamma: contacts per unit length of a tube (2 x contacts / total tube
    /// length: every contact lies on two tubes), 1/um.
    pub connectivity: f64,
    /// Contacts counted (merged runs of close segment pairs, each once): a count.
    pub contacts: usize,
    /// Close segment pairs before merging (wall distance below the cut-off r2): a count.
    pub close_pairs: usize,
    /// Total tube length in the cell, um (gamma = 2 contacts / this).
    pub tube_length_um: f64,
    /// Mean tube height (over tubes, of the top node's height above its base), um.
    pub mean_height: f64,
    /// Mass density, g/cm^3.
    pub mass_density: f64,
    /// Number of tubes.
    pub tubes: usize,
    /// Side lengths (x, y) of the periodic cell, um.
    pub cell_um: [f64; 2],
    /// For a relaxation's state: the first time its series met the equilibrium criterion
    /// (`sim::equilibrium`, default tolerances), us; None if it never did or for
    /// another file.
    pub equilibrium_us: Option<f64>,
    /// For a relaxation's state: the criterion's potential-energy drift at its last sample
    /// (relative to the bending energy); None without a full window.
    pub equilibrium_drift: Option<f64>,
    /// For a relaxation's state: the criterion's kinetic ratio at its last sample; None
    /// without a full window.
    pub equilibrium_kinetic: Option<f64>,
}

fn load_params(path: &Option<PathBuf>) -> anyhow::Result<ModelParams> {
    match path {
        None => Ok(ModelParams::default()),
        Some(p) => {
            let text =
                std::fs::read_to_string(p).with_context(|| format!("reading {}", p.display()))?;
            ModelParams::from_toml_str(&text).with_context(|| format!("in {}", p.display()))
        }
    }
}

/// Statistics of a scene.
pub fn stats_of(scene: &Scene) -> StatsOut {
    let s = turf_stats(scene);
    let c = count_contacts(scene);
    StatsOut {
        k: s.tortuosity_per_um,
        line_density: s.line_density_per_um2,
        connectivity: c.per_tube_length(),
        contacts: c.contacts,
        close_pairs: c.close_pairs,
        tube_length_um: c.tube_length_um,
        mean_height: s.mean_height_um,
        mass_density: density_to_g_per_cm3(s.mass_density_fg_per_um3),
        tubes: scene.tubes.len(),
        cell_um: scene.cell,
        equilibrium_us: None,
        equilibrium_drift: None,
        equilibrium_kinetic: None,
    }
}

fn bar(total: u64, what: &str) -> ProgressBar {
    let pb = ProgressBar::new(total);
    pb.set_style(
        ProgressStyle::with_template("{msg} [{bar:30}] {pos}/{len} steps, {per_sec}, ETA {eta}")
            .expect("valid template")
            .progress_chars("=> "),
    );
    pb.set_message(what.to_string());
    pb
}

fn run_stage(
    mut st: StageState,
    relax: &RelaxSettings,
    compress: &CompressSettings,
    threads: usize,
    out: &Path,
) -> anyhow::Result<StageState> {
    let mut engine = Engine::with_threads(ContactEngine::new(), threads);
    let pb = bar(st.stage_steps_total, st.kind.name());
    let t0 = std::time::Instant::now();
    finish(&mut st, relax, compress, &mut engine, &mut |k, total| {
        pb.set_length(total);
        pb.set_position(k);
    })
    .context("the stage stopped")?;
    pb.finish_and_clear();
    let wall = t0.elapsed().as_secs_f64();
    io::write_state_atomic(out, &st).with_context(|| format!("writing {}", out.display()))?;
    eprintln!(
        "{}: {} steps, t = {:.4} us, {:.1} s wall ({:.0} steps/s), written to {}",
        st.kind.name(),
        st.stage_step,
        st.scene.time,
        wall,
        st.stage_step as f64 / wall,
        out.display()
    );
    Ok(st)
}

/// `scene export`: VTK files of a scene or state and its snapshots.
fn export(a: &ExportArgs) -> anyhow::Result<()> {
    anyhow::ensure!(
        (1..=64).contains(&a.samples),
        "--samples must be 1..64 points per element (got {})",
        a.samples
    );
    let mut scenes: Vec<(String, Scene)> = match io::read_state(&a.input) {
        Ok(st) => {
            let mut v = st.snapshots;
            v.push((format!("{}-final", st.kind.name()), st.scene));
            v
        }
        Err(_) => vec![(
            "scene".to_string(),
            io::read_scene(&a.input)
                .with_context(|| format!("{} is neither a scene nor a state", a.input.display()))?,
        )],
    };
    // Stable in time order: snapshots are kept in the order they were taken.
    scenes.sort_by(|x, y| x.1.time.total_cmp(&y.1.time));
    std::fs::create_dir_all(&a.out).with_context(|| format!("creating {}", a.out.display()))?;
    let (mut tubes, mut walls) = (Vec::new(), Vec::new());
    for (i, (label, scene)) in scenes.iter().enumerate() {
        let safe: String = label
            .chars()
            .map(|c| {
                if c.is_ascii_alphanumeric() || c == '.' || c == '-' {
                    c
                } else {
                    '_'
                }
            })
            .collect();
        let (ft, fw) = (
            format!("{i:02}-{safe}.vtp"),
            format!("{i:02}-{safe}-walls.vtp"),
        );
        io::write_bytes_atomic(
            &a.out.join(&ft),
            io::vtk::tubes_vtp(scene, a.samples).as_bytes(),
        )?;
        io::write_bytes_atomic(&a.out.join(&fw), io::vtk::walls_vtp(scene).as_bytes())?;
        tubes.push((scene.time, ft));
        walls.push((scene.time, fw));
    }
    io::write_bytes_atomic(&a.out.join("turf.pvd"), io::vtk::pvd(&tubes).as_bytes())?;
    io::write_bytes_atomic(&a.out.join("walls.pvd"), io::vtk::pvd(&walls).as_bytes())?;
    eprintln!(
        "{} state(s) written to {} (open turf.pvd and walls.pvd in ParaView; time in us)",
        scenes.len(),
        a.out.display()
    );
    Ok(())
}

/// Run a scene command.
pub fn run(cmd: SceneCmd) -> anyhow::Result<()> {
    match cmd {
        SceneCmd::Generate(a) => scene_generate(a),
        SceneCmd::Relax(a) => scene_relax(a),
        SceneCmd::Stats(a) => scene_stats(a),
        SceneCmd::Sweep(a) => super::sweep::run(a),
        SceneCmd::Export(a) => export(&a),
        SceneCmd::Compress(a) => scene_compress(a),
        SceneCmd::Measure(a) => scene_measure(a),
        SceneCmd::Plot(a) => scene_plot(a),
    }
}

/// `scene generate`: a virtual turf by the constrained random walk.
fn scene_generate(a: GenerateArgs) -> anyhow::Result<()> {
    let params = load_params(&a.params)?;
    anyhow::ensure!(
        a.seed_density > 0.0,
        "--seed-density must be > 0 (seeds/um^2), got {}",
        a.seed_density
    );
    let mut spec = TurfSpec::new(a.tubes, a.seed_density, a.cone_angle.to_radians(), a.seed);
    spec.elements_per_tube = a.elements;
    spec.element_length_um = a.element_length_um;
    spec.walk_step_um = a.walk_step_um;
    spec.walk_angles =
        crate::turf::WalkAngles::from_name(&a.walk_angles).expect("clap checked the name");
    let (scene, report) = generate(&spec, &params)?;
    io::write_scene_atomic(&a.out, &scene)
        .with_context(|| format!("writing {}", a.out.display()))?;
    let s = stats_of(&scene);
    eprintln!(
        "generated {} tubes x {} elements in a {:.4} x {:.4} um cell: K = {:.4} /um, l = {:.2} /um^2, gamma = {:.4} /um; {:?}",
        s.tubes,
        a.elements,
        s.cell_um[0],
        s.cell_um[1],
        s.k,
        s.line_density,
        s.connectivity,
        report
    );
    Ok(())
}

/// `params` with each `--set KEY=VALUE` laid over it (validated, in order).
pub(super) fn with_sets(params: &ModelParams, sets: &[String]) -> anyhow::Result<ModelParams> {
    let mut p = params.clone();
    for kv in sets {
        let (k, v) = kv
            .split_once('=')
            .with_context(|| format!("--set must read KEY=VALUE (got `{kv}`)"))?;
        p = p
            .with_override(k.trim(), v.trim())
            .with_context(|| format!("--set {kv}"))?;
    }
    Ok(p)
}

/// `scene relax`: relax a scene under bending and van der Waals forces.
fn scene_relax(a: RelaxArgs) -> anyhow::Result<()> {
    anyhow::ensure!(
        a.time > 0.0 && a.time.is_finite(),
        "--time must be > 0 us (got {})",
        a.time
    );
    let mut scene = io::read_scene(&a.input)?;
    scene.params = with_sets(&scene.params, &a.set)?;
    let relax = RelaxSettings {
        time_us: a.time,
        until_equilibrium: a.until_equilibrium,
        ..Default::default()
    };
    let st = start_relax(scene, &relax, Vec::new());
    run_stage(st, &relax, &CompressSettings::default(), a.threads, &a.out)?;
    Ok(())
}

/// `scene stats`: turf statistics of a scene or state.
fn scene_stats(a: StatsArgs) -> anyhow::Result<()> {
    let scene = io::read_scene(&a.input)?;
    let mut s = stats_of(&scene);
    // A relaxation's state carries its series: say whether and when it reached equilibrium.
    let criterion = EquilibriumCriterion::default();
    let relaxed = io::read_state(&a.input)
        .ok()
        .filter(|st| st.kind == StageKind::Relax);
    if let Some(st) = &relaxed {
        let e = summarize(&st.series, &criterion);
        s.equilibrium_us = e.reached_us;
        s.equilibrium_drift = e.last.map(|p| p.drift);
        s.equilibrium_kinetic = e.last.map(|p| p.kinetic);
    }
    if a.json {
        outln!("{}", serde_json::to_string(&s)?);
    } else {
        outln!("tortuosity K          {:.5} 1/um", s.k);
        outln!("line density l        {:.4} 1/um^2", s.line_density);
        outln!(
            "connectivity gamma    {:.5} 1/um ({} contacts, {} close segment pairs, {:.2} um of tube)",
            s.connectivity,
            s.contacts,
            s.close_pairs,
            s.tube_length_um
        );
        outln!("mean height           {:.4} um", s.mean_height);
        outln!("mass density          {:.5} g/cm^3", s.mass_density);
        outln!(
            "tubes                 {} in a {:.4} x {:.4} um cell",
            s.tubes,
            s.cell_um[0],
            s.cell_um[1]
        );
        if let Some(st) = &relaxed {
            let at = st.series.last().map_or(0.0, |x| x.time);
            let crit = format!(
                "potential-energy drift <= {:e} and kinetic energy <= {:e} of the bending energy over {} us",
                criterion.drift_tol, criterion.kinetic_tol, criterion.window_us
            );
            match s.equilibrium_us {
                Some(t) => outln!("equilibrium           reached at {t:.4} us ({crit})"),
                None => outln!("equilibrium           not reached by {at:.4} us ({crit})"),
            }
            if let (Some(d), Some(k)) = (s.equilibrium_drift, s.equilibrium_kinetic) {
                outln!("  at {at:.4} us           drift {d:.2e}, kinetic {k:.2e}");
            }
        }
    }
    Ok(())
}

/// `scene compress`: compress a relaxed scene with the flat punch.
fn scene_compress(a: CompressArgs) -> anyhow::Result<()> {
    anyhow::ensure!(
        a.strain > 0.0 && a.strain < 0.9,
        "--strain must be in (0, 0.9) (got {})",
        a.strain
    );
    if let Some(v) = a.speed {
        anyhow::ensure!(
            v > 0.0 && v.is_finite(),
            "--speed must be > 0 m/s (got {v})"
        );
    }
    let (mut scene, snaps) = match io::read_state(&a.input) {
        Ok(st) => (st.scene, st.snapshots),
        Err(_) => (io::read_scene(&a.input)?, Vec::new()),
    };
    scene.params = with_sets(&scene.params, &a.set)?;
    let compress = CompressSettings {
        speed_um_per_us: a.speed,
        max_strain: a.strain,
        ..Default::default()
    };
    let st = start_compress(scene, &compress, snaps);
    run_stage(st, &RelaxSettings::default(), &compress, a.threads, &a.out)?;
    Ok(())
}

/// A stress-strain curve from a CSV file (`--curve`): (strain, stress in Pa). Errors name
/// the file, the line and what is wrong.
pub fn read_curve(path: &Path) -> anyhow::Result<(Vec<f64>, Vec<f64>)> {
    let text =
        std::fs::read_to_string(path).with_context(|| format!("reading {}", path.display()))?;
    let mut lines = text
        .lines()
        .enumerate()
        .filter(|(_, l)| !l.trim().is_empty());
    let (_, head) = lines.next().with_context(|| {
        format!(
            "{}: empty file; a header line naming the columns `strain` and `stress_Pa` comes first",
            path.display()
        )
    })?;
    let names: Vec<String> = head
        .split(',')
        .map(|c| c.trim().trim_matches('"').to_ascii_lowercase())
        .collect();
    let find = |n: &str| names.iter().position(|c| c == n);
    let strain_col = find("strain").with_context(|| {
        format!(
            "{}: line 1: no column `strain` in the header `{head}` (columns `strain` and `stress_Pa` are needed)",
            path.display()
        )
    })?;
    let (stress_col, scale) = match (find("stress_pa"), find("stress"), find("stress_mpa")) {
        (Some(c), _, _) | (None, Some(c), _) => (c, 1.0),
        (None, None, Some(c)) => (c, 1e6),
        _ => anyhow::bail!(
            "{}: line 1: no column `stress_Pa` (or `stress` in Pa, or `stress_MPa`) in the header `{head}`",
            path.display()
        ),
    };
    let (mut strain, mut stress) = (Vec::new(), Vec::new());
    for (i, line) in lines {
        let cells: Vec<&str> = line.split(',').map(str::trim).collect();
        let cell = |c: usize, what: &str| -> anyhow::Result<f64> {
            let raw = cells.get(c).copied().unwrap_or("");
            let v: f64 = raw.parse().map_err(|_| {
                anyhow::anyhow!(
                    "{}: line {}: {what} `{raw}` is not a number",
                    path.display(),
                    i + 1
                )
            })?;
            anyhow::ensure!(
                v.is_finite(),
                "{}: line {}: {what} `{raw}` is not finite",
                path.display(),
                i + 1
            );
            Ok(v)
        };
        let e = cell(strain_col, "strain")?;
        let s = cell(stress_col, "stress")? * scale;
        if let Some(&prev) = strain.last() {
            anyhow::ensure!(
                e >= prev,
                "{}: line {}: strain {e} is below the previous line's {prev}; the curve must be sorted by strain",
                path.display(),
                i + 1
            );
        }
        strain.push(e);
        stress.push(s);
    }
    anyhow::ensure!(
        strain.iter().filter(|e| **e > 0.0).count() >= 4,
        "{}: fewer than 4 samples at strain > 0 (the curve after first contact)",
        path.display()
    );
    Ok((strain, stress))
}

/// `scene measure`: the measurements of a compression, or of a curve (`--curve`).
fn scene_measure(a: MeasureArgs) -> anyhow::Result<()> {
    anyhow::ensure!(a.coarsen >= 1, "--coarsen must be >= 1 (got 0)");
    let m = if let Some(curve) = &a.curve {
        let (strain, stress) = read_curve(curve)?;
        crate::analysis::measure::measure_curve(&strain, &stress)
    } else {
        let input = a
            .input
            .as_ref()
            .expect("clap requires input without --curve");
        let mut st = io::read_state(input)?;
        anyhow::ensure!(
            st.kind == StageKind::Compress,
            "{} holds a {} state; measure needs a compression (run `scene compress` first)",
            input.display(),
            st.kind.name()
        );
        st.series = coarsen(&st.series, a.coarsen);
        measure_compression(&st)
    };
    if a.json {
        outln!("{}", serde_json::to_string(&m)?);
    } else {
        print_measurements(&m, a.curve.is_some());
    }
    Ok(())
}

/// The text output of `scene measure`; `curve`: a curve without a turf (no balance,
/// wavelength or binormals).
fn print_measurements(m: &crate::analysis::measure::Measurements, curve: bool) {
    let r = &m.response;
    print_response(r);
    if curve {
        outln!("(a curve without a turf: no quasi-static balance, wavelength or binormals)");
        for f in &r.flags {
            outln!("failed measurement      {f}");
        }
        return;
    }
    print_turf_measures(m);
    if let Some(b) = &m.buckling {
        print_buckling(b);
    }
    for f in &r.flags {
        outln!("failed measurement      {f}");
    }
}

/// A measured value with `d` decimals, or the note that its measurement failed.
fn measured(v: f64, d: usize) -> String {
    if v.is_finite() {
        format!("{v:.d$}")
    } else {
        "- (failed, see below)".to_string()
    }
}

/// The stress response's lines of `scene measure`: moduli (MPa), the first peak, sigma_b.
fn print_response(r: &crate::analysis::measure::Response) {
    outln!(
        "initial modulus E       {} MPa (least-squares slope over nominal strain {} .. {} from the first stick)",
        measured(r.modulus_mpa, 3),
        r.modulus_strains.0,
        r.modulus_strains.1
    );
    let spans: Vec<String> = r
        .modulus_windows
        .iter()
        .map(|w| format!("{}..{}: {:.3}", w.start, w.end, w.modulus_mpa))
        .collect();
    outln!("  other windows (MPa)   {}", spans.join(", "));
    outln!(
        "  other definitions     steepest 0.005 window before the peak: {:.3} MPa (strain {:.4} .. {:.4}; a maximum over windows, biased upward), 20..60 % of the peak: {:.3} MPa, fixed window 0.0025..0.02: {:.3} MPa, secant to the peak: {:.3} MPa, 0.01 from 10 % of the peak: {:.3} MPa",
        r.modulus_steepest_window_mpa,
        r.modulus_steepest_window_strains.0,
        r.modulus_steepest_window_strains.1,
        r.modulus_fraction_mpa,
        r.modulus_fixed_window_mpa,
        r.modulus_secant_mpa,
        r.modulus_threshold_mpa
    );
    outln!(
        "first stress peak       {} MPa at strain {:.4}{}, load drop after it {:.1} %",
        measured(r.peak_stress_mpa, 4),
        r.peak_strain,
        if r.peak_dropped {
            ""
        } else {
            " (no drop followed)"
        },
        r.load_drop * 100.0
    );
    outln!(
        "sigma_b (strain 0.1)    {} MPa (mean over strain 0.095 .. 0.105), sigma_b / E = {}",
        measured(r.sigma_b_mpa, 4),
        measured(r.sigma_b_mpa / r.modulus_mpa, 4)
    );
}

/// The lines of `scene measure` that need a turf: balance, wavelengths (um), binormals
/// and the ends on the punch.
fn print_turf_measures(m: &crate::analysis::measure::Measurements) {
    outln!(
        "quasi-static balance    |punch - support| / punch = {:.2} % past strain 0.01",
        m.response.balance * 100.0
    );
    outln!(
        "wavelength lambda       {:.4} +- {:.4} um over {} tubes (quartiles {:.3} / {:.3} / {:.3} um, at strain {:.4})",
        m.wavelength_um,
        m.wavelength_std_um,
        m.wavelength_tubes,
        m.wavelength_quartiles_um[0],
        m.wavelength_quartiles_um[1],
        m.wavelength_quartiles_um[2],
        m.wavelength_strain
    );
    for o in &m.alignment {
        outln!(
            "binormals {:<12}  alignment {:.3}, mean axis {:.1} deg",
            o.instant,
            o.alignment,
            o.mean_angle_rad.to_degrees()
        );
    }
    for w in &m.wavelengths {
        outln!(
            "lambda {:<12} {:<16} {} um (median {} um, {} tubes, at strain {:.4})",
            w.instant,
            w.rule.name(),
            measured(w.mean_um, 4),
            measured(w.median_um, 4),
            w.tubes,
            w.strain
        );
    }
    outln!(
        "ends on the punch       {} at the first peak, {} at strain 0.1 (fractions of the tubes)",
        measured(m.stuck_fraction_peak, 3),
        measured(m.stuck_fraction_0_1, 3)
    );
}

/// The buckling lines of `scene measure`: local strain per band, the first buckle, the
/// buckled bands and layers (um of relaxed height) and the strain-energy events.
fn print_buckling(b: &crate::analysis::buckling::Buckling) {
    if let Some(p) = b.at(crate::analysis::buckling::BUCKLED_BY) {
        outln!(
            "local strain            base to top at strain {:.4}, {} bands of {:.3} um: {}",
            p.strain,
            b.bands.n,
            b.bands.height_um,
            p.local
                .iter()
                .map(|e| measured(*e, 3))
                .collect::<Vec<_>>()
                .join(" ")
        );
    }
    match b.first {
        Some(f) => outln!(
            "first buckle            band {} ({:.2}-{:.2} um of relaxed height) at strain {:.4}, local strain {:.3}",
            f.band,
            f.range_um.0,
            f.range_um.1,
            f.formed_at_strain,
            f.local_strain
        ),
        None => outln!(
            "first buckle            none (no band reached max(0.05, 1.5 x the mean local strain))"
        ),
    }
    outln!(
        "buckled by strain 0.1   {} bands in {} layers (relaxed heights {} um), layer spacing {} um",
        b.bands_by_0_1,
        b.layers_by_0_1,
        b.layer_heights_text(2, ", "),
        measured(b.layer_spacing_um, 3)
    );
    outln!(
        "strain-energy events    {}",
        if b.energy_events.is_empty() {
            "none".to_string()
        } else {
            b.energy_events
                .iter()
                .map(|e| {
                    format!(
                        "strain {:.4} (fall {:.0} aJ, {} new bands)",
                        e.strain, e.drop_aj, e.new_bands
                    )
                })
                .collect::<Vec<_>>()
                .join("; ")
        }
    );
}

/// `scene plot`: the figures of a compression.
fn scene_plot(a: PlotArgs) -> anyhow::Result<()> {
    let st = io::read_state(&a.input)?;
    std::fs::create_dir_all(&a.out).with_context(|| format!("creating {}", a.out.display()))?;
    let files = crate::io::figures::compression_figures(&st, a.tile.max(1));
    for (name, svg) in files {
        let p = a.out.join(name);
        std::fs::write(&p, svg).with_context(|| format!("writing {}", p.display()))?;
        outln!("{}", p.display());
    }
    Ok(())
}
