//! `turfsim scene sweep`: paired compressions. The same relaxed turfs are compressed once per
//! value of one model parameter, everything else equal, and the observables are compared
//! turf by turf. A compressed turf is chaotic (realizations of one grid point spread by tens
//! of per cent), so an effect of the parameter is only visible in paired differences over
//! several turfs, with their intervals; that is what the table prints.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::sync::Mutex;
use std::sync::atomic::{AtomicUsize, Ordering};

use anyhow::{Context, bail};
use clap::Args;
use serde::Serialize;

use crate::analysis::ensemble::{Interval, t_interval};
use crate::analysis::measure::{Measurements, measure_compression};
use crate::contact::ContactEngine;
use crate::io;
use crate::model::ModelParams;
use crate::model::fields::Scalar;
use crate::sim::stages::{finish, start_compress};
use crate::sim::{CompressSettings, Engine, RelaxSettings, StageKind, StageState};

/// Options of `scene sweep`.
#[derive(Debug, Args)]
pub struct SweepArgs {
    /// Relaxed scenes or relax states, one per turf (for a campaign's turfs:
    /// runs/<name>/jobs/<id>/1-relax-*.ckpt).
    #[arg(required = true)]
    pub inputs: Vec<PathBuf>,
    /// The model parameter to vary and its values, KEY=V1,V2,... (a ModelParams key, as in a
    /// campaign's [model] table). The first value is the reference the others are paired
    /// against. Several keys varied together: K1/K2=A1/B1,A2/B2 (for example
    /// `friction_projected_passes/friction_sweeps=0/4,16/1`).
    #[arg(long)]
    pub set: String,
    /// Parameters held at another value than the inputs' in every run of the sweep,
    /// KEY=VALUE, repeatable (for example the punch speed while the friction is varied).
    #[arg(long = "with", value_name = "KEY=VALUE")]
    pub with: Vec<String>,
    /// Folder for the compression states and sweep.csv. A state already there for the same
    /// turf and parameters is reused, so an interrupted sweep continues where it stopped.
    #[arg(long)]
    pub out_dir: PathBuf,
    /// Target nominal strain.
    #[arg(long, default_value_t = 0.11)]
    pub strain: f64,
    /// Finished compressions of the same turfs at the reference value (for example a
    /// campaign's final runs/<name>/jobs/<id>/2-compress-*.ckpt), one per input in the same
    /// order, used instead of recomputing the reference. Each is checked: a finished
    /// compression whose relaxed snapshot is the input's scene, with the same parameters.
    #[arg(long, num_args = 1..)]
    pub reference_states: Vec<PathBuf>,
    /// Compressions run at once, each on one thread.
    #[arg(long, default_value_t = 2)]
    pub jobs: usize,
    /// Print one JSON object (docs/json.md) instead of the tables.
    #[arg(long)]
    pub json: bool,
}

/// `scene sweep --json` output.
#[derive(Debug, Serialize)]
pub struct SweepOut {
    /// The varied model parameter (a ModelParams key).
    pub parameter: String,
    /// Its values as given to `--set`, the reference first.
    pub values: Vec<String>,
    /// Parameters held at another value in every run (`--with KEY=VALUE`), KEY -> VALUE.
    pub held: BTreeMap<String, String>,
    /// Target nominal strain (dimensionless).
    pub strain: f64,
    /// The turfs, in input order: first 12 hex digits of each input file's blake3.
    pub turfs: Vec<String>,
    /// The per-run CSV written beside the states.
    pub csv: String,
    /// Every compression that finished, by input then value (the rows of the CSV).
    pub runs: Vec<SweepRunOut>,
    /// Per value and observable: the mean over the turfs with its 95 % Student-t interval
    /// (the first table).
    pub means: Vec<SweepMeanOut>,
    /// Per value after the reference and observable: the mean paired difference against
    /// the reference value, turf by turf, with its 95 % Student-t interval (the second
    /// table).
    pub differences: Vec<SweepDiffOut>,
    /// Compressions that failed, `state file: error` (the command then exits with 1).
    pub failures: Vec<String>,
}

/// One compression of [`SweepOut`].
#[derive(Debug, Serialize)]
pub struct SweepRunOut {
    /// The input file (relaxed scene or relax state).
    pub input: String,
    /// The turf: first 12 hex digits of the input's blake3.
    pub turf: String,
    /// The value of the varied parameter.
    pub value: String,
    /// Initial modulus E, MPa (null when the measurement failed).
    pub modulus_mpa: f64,
    /// First stress peak, MPa.
    pub peak_stress_mpa: f64,
    /// Nominal strain of the first peak (dimensionless).
    pub peak_strain: f64,
    /// Relative load drop after the first peak (dimensionless fraction).
    pub load_drop: f64,
    /// Post-buckling stress sigma_b at strain 0.1, MPa (null when the run ends before).
    pub sigma_b_mpa: f64,
    /// Mean buckling wavelength lambda, um.
    pub lambda_um: f64,
    /// Wall time of the compression, s (null for a reused state without its side file).
    pub wall_s: f64,
    /// Failed measurements, each with its cause.
    pub flags: Vec<String>,
}

/// One cell of the first table of [`SweepOut`].
#[derive(Debug, Serialize)]
pub struct SweepMeanOut {
    /// The value of the varied parameter.
    pub value: String,
    /// Observable: the field of [`SweepRunOut`] it averages (`modulus_mpa`, ...).
    pub observable: &'static str,
    /// Its unit (`MPa`, `um`, `s`; `1` for a dimensionless one).
    pub unit: &'static str,
    /// Compressions that finished at this value.
    pub runs: usize,
    /// Of those, the ones with a finite value of this observable.
    pub n: usize,
    /// Mean over the turfs, in `unit` (null when n = 0).
    pub mean: f64,
    /// Sample standard deviation, in `unit` (null when n < 2).
    pub std: f64,
    /// Lower end of the 95 % Student-t interval of the mean, in `unit` (null when n < 2).
    pub lo: f64,
    /// Upper end of that interval, in `unit` (null when n < 2).
    pub hi: f64,
}

/// One cell of the second table of [`SweepOut`].
#[derive(Debug, Serialize)]
pub struct SweepDiffOut {
    /// The value of the varied parameter (never the reference).
    pub value: String,
    /// Observable: the field of [`SweepRunOut`] it differences (`modulus_mpa`, ...).
    pub observable: &'static str,
    /// Its unit (`MPa`, `um`, `s`; `1` for a dimensionless one).
    pub unit: &'static str,
    /// Pairs: turfs with a finite value at both this value and the reference.
    pub n: usize,
    /// Mean of (value at this parameter value - value at the reference), in `unit`.
    pub mean: f64,
    /// Sample standard deviation of the differences, in `unit` (null when n < 2).
    pub std: f64,
    /// Lower end of the 95 % Student-t interval of the mean difference, in `unit`.
    pub lo: f64,
    /// Upper end of that interval, in `unit`.
    pub hi: f64,
    /// The mean difference over the pairs' reference mean (dimensionless; 0.1 = +10 %).
    pub relative: f64,
}

/// One compression of the sweep.
struct Run {
    input: usize,
    value: usize,
    out: PathBuf,
    params: ModelParams,
}

/// What one compression gave.
#[derive(Clone)]
struct Outcome {
    m: Measurements,
    wall_s: f64,
}

/// The observables compared, with their units and print precision.
const COLUMNS: [(&str, &str, usize); 7] = [
    ("E", "MPa", 2),
    ("first peak", "MPa", 3),
    ("peak strain", "1", 4),
    ("load drop", "1", 3),
    ("sigma_b", "MPa", 4),
    ("lambda", "um", 3),
    ("wall", "s", 0),
];

/// The names of [`COLUMNS`] in JSON (the fields of [`SweepRunOut`] and the CSV columns).
const OBSERVABLE_FIELDS: [&str; 7] = [
    "modulus_mpa",
    "peak_stress_mpa",
    "peak_strain",
    "load_drop",
    "sigma_b_mpa",
    "lambda_um",
    "wall_s",
];

fn values_of(o: &Outcome) -> [f64; 7] {
    let r = &o.m.response;
    [
        r.modulus_mpa,
        r.peak_stress_mpa,
        r.peak_strain,
        r.load_drop,
        r.sigma_b_mpa,
        o.m.wavelength_um,
        o.wall_s,
    ]
}

/// Parse KEY=V1,V2,... (or K1/K2=A1/B1,A2/B2,...: several keys varied together).
fn parse_set(s: &str) -> anyhow::Result<(String, Vec<String>)> {
    let Some((key, vals)) = s.split_once('=') else {
        bail!("--set must read KEY=V1,V2,... (got `{s}`)");
    };
    let values: Vec<String> = vals
        .split(',')
        .map(|v| v.trim().to_string())
        .filter(|v| !v.is_empty())
        .collect();
    if values.len() < 2 {
        bail!("--set {key}=...: give at least two values, the reference first (got `{vals}`)");
    }
    let key = key.trim().to_string();
    let n = key.split('/').count();
    for v in &values {
        anyhow::ensure!(
            v.split('/').count() == n,
            "--set {key}=...: the value `{v}` does not give one value (separated by `/`) for each of the {n} keys"
        );
    }
    Ok((key, values))
}

/// The (key, value) assignments of one `--set` value: one, or one per key of a joint
/// `K1/K2=A1/B1` series.
fn assignments(key: &str, value: &str) -> Vec<(String, String)> {
    key.split('/')
        .zip(value.split('/'))
        .map(|(k, v)| (k.trim().to_string(), v.trim().to_string()))
        .collect()
}

/// A file-name-safe form of a parameter value.
fn tag(v: &str) -> String {
    v.chars()
        .map(|c| {
            if c.is_ascii_alphanumeric() || c == '.' || c == '-' {
                c
            } else {
                '_'
            }
        })
        .collect()
}

/// A finished compression state at `path` made with `params`, if there is one.
fn reusable(path: &Path, params: &ModelParams, strain: f64) -> Option<StageState> {
    let st = io::read_state(path).ok()?;
    // Like with like: a state written under a key its run leaves unread (model 6's files
    // have Anderson depth 0, model 7's default is 4) is the run without it.
    (st.kind == StageKind::Compress
        && st.done
        && st.scene.params.clone().unread_at_default() == *params)
        .then_some(st)
        .filter(|st| st.series.last().is_some_and(|s| s.strain >= strain - 1e-9))
}

/// Steps between samples that keep the strain per sample of the defaults (200 steps of 2 ps
/// at 3 m/s): at another speed or step the E window and the sigma_b window then hold the
/// same number of samples, and only the parameter under study differs.
fn sample_every_for(p: &ModelParams) -> u64 {
    let d = ModelParams::default();
    let reference =
        CompressSettings::default().sample_every as f64 * d.punch_speed_um_per_us * d.time_step_us;
    ((reference / (p.punch_speed_um_per_us * p.time_step_us)).round() as u64).max(1)
}

fn wall_file(out: &Path) -> PathBuf {
    out.with_extension("wall_s")
}

/// Check that `src` is the reference compression of `input` under `run`'s parameters and
/// copy it to `run.out` (nothing to do when a reusable state is there already).
fn adopt_reference(src: &Path, input: &Path, run: &Run, strain: f64) -> anyhow::Result<()> {
    if reusable(&run.out, &run.params, strain).is_some() {
        return Ok(());
    }
    let what = || {
        format!(
            "--reference-states {} for {}",
            src.display(),
            input.display()
        )
    };
    let st = reusable(src, &run.params, strain).with_context(|| {
        format!(
            "{}: not a finished compression to strain {strain} with the reference parameters",
            what()
        )
    })?;
    let mut scene = match io::read_state(input) {
        Ok(s) => s.scene,
        Err(_) => io::read_scene(input)?,
    };
    // The run's parameters replace the input's before the compression starts, so its
    // relaxed snapshot carries them (`compress_one`); compare like with like, or a reference
    // made under `--with` would never match its own turf. The reference's own parameters
    // (equal to the run's up to keys it leaves unread, `reusable`).
    scene.params = st.scene.params.clone();
    let relaxed = st
        .snapshots
        .iter()
        .find(|(label, _)| label == "relaxed")
        .map(|(_, s)| io::scene_content_hash(s));
    anyhow::ensure!(
        relaxed.as_deref() == Some(io::scene_content_hash(&scene).as_str()),
        "{}: its relaxed snapshot is not the input's scene (another turf?)",
        what()
    );
    std::fs::copy(src, &run.out)
        .with_context(|| format!("copying {} to {}", src.display(), run.out.display()))?;
    Ok(())
}

fn compress_one(
    scene_in: &Path,
    run: &Run,
    strain: f64,
    log: &dyn Fn(String),
) -> anyhow::Result<Outcome> {
    if let Some(st) = reusable(&run.out, &run.params, strain) {
        let wall_s = std::fs::read_to_string(wall_file(&run.out))
            .ok()
            .and_then(|t| t.trim().parse().ok())
            .unwrap_or(f64::NAN);
        log(format!("{}: reused", run.out.display()));
        return Ok(Outcome {
            m: measure_compression(&st),
            wall_s,
        });
    }
    let (mut scene, snaps) = match io::read_state(scene_in) {
        Ok(st) => (st.scene, st.snapshots),
        Err(_) => (io::read_scene(scene_in)?, Vec::new()),
    };
    scene.params = run.params.clone();
    let compress = CompressSettings {
        max_strain: strain,
        sample_every: sample_every_for(&run.params),
        ..Default::default()
    };
    let mut st = start_compress(scene, &compress, snaps);
    let mut engine = Engine::with_threads(ContactEngine::new(), 1);
    let t0 = std::time::Instant::now();
    let mut next = 0.0;
    finish(
        &mut st,
        &RelaxSettings::default(),
        &compress,
        &mut engine,
        &mut |k, total| {
            let f = k as f64 / total.max(1) as f64;
            if f >= next {
                log(format!(
                    "{}: step {k}/{total} ({:.0} steps/s)",
                    run.out.display(),
                    k as f64 / t0.elapsed().as_secs_f64().max(1e-9)
                ));
                next += 0.25;
            }
        },
    )
    .with_context(|| {
        format!(
            "compressing {} for {}",
            scene_in.display(),
            run.out.display()
        )
    })?;
    // Kept as written to the side file, so a reused state prints the same table.
    let wall_s: f64 = format!("{:.3}", t0.elapsed().as_secs_f64())
        .parse()
        .expect("a formatted number parses");
    io::write_state_atomic(&run.out, &st)
        .with_context(|| format!("writing {}", run.out.display()))?;
    std::fs::write(wall_file(&run.out), format!("{wall_s}\n"))?;
    log(format!("{}: done in {wall_s:.0} s", run.out.display()));
    Ok(Outcome {
        m: measure_compression(&st),
        wall_s,
    })
}

/// Run `scene sweep`.
pub fn run(a: SweepArgs) -> anyhow::Result<()> {
    let (key, values) = parse_set(&a.set)?;
    let with: Vec<(String, String)> = a
        .with
        .iter()
        .map(|w| {
            w.split_once('=')
                .map(|(k, v)| (k.trim().to_string(), v.trim().to_string()))
                .with_context(|| format!("--with must read KEY=VALUE (got `{w}`)"))
        })
        .collect::<anyhow::Result<_>>()?;
    for k in key.split('/') {
        anyhow::ensure!(
            with.iter().all(|(w, _)| w != k.trim()),
            "--with {k}=... and --set {key}=...: a parameter is either held or varied"
        );
    }
    anyhow::ensure!(
        a.strain > 0.0 && a.strain < 0.9,
        "--strain must be in (0, 0.9) (got {})",
        a.strain
    );
    anyhow::ensure!(a.jobs >= 1, "--jobs must be at least 1");
    std::fs::create_dir_all(&a.out_dir)
        .with_context(|| format!("creating {}", a.out_dir.display()))?;
    let (names, runs) = plan_runs(&a, &key, &values, &with)?;
    if !a.reference_states.is_empty() {
        anyhow::ensure!(
            a.reference_states.len() == a.inputs.len(),
            "--reference-states: {} file(s) for {} input(s); give one per input, in order",
            a.reference_states.len(),
            a.inputs.len()
        );
        for run in runs.iter().filter(|r| r.value == 0) {
            let src = &a.reference_states[run.input];
            adopt_reference(src, &a.inputs[run.input], run, a.strain)?;
        }
    }
    let n_runs = runs.len();
    eprintln!(
        "sweep: {} turf(s) x {} value(s) of {key} = {} compressions to strain {}, {} at once",
        a.inputs.len(),
        values.len(),
        n_runs,
        a.strain,
        a.jobs.min(n_runs)
    );
    let (outcomes, failures) = compress_all(&a, &runs, names.len(), values.len());
    let csv_path = write_runs_csv(&a, &names, &values, &outcomes)?;
    let t = tables(values.len(), &outcomes);
    if a.json {
        let out = SweepOut {
            parameter: key.clone(),
            values: values.clone(),
            held: with.iter().cloned().collect(),
            strain: a.strain,
            turfs: names.clone(),
            csv: csv_path.display().to_string(),
            runs: run_rows(&a, &names, &values, &outcomes),
            means: mean_rows(&values, &t),
            differences: difference_rows(&values, &t),
            failures: failures.clone(),
        };
        outln!("{}", serde_json::to_string(&out)?);
    } else {
        print_tables(&a, &key, &values, &with, &names, &outcomes, &t);
        outln!(
            "\nPer run: {} (turf = first 12 hex digits of the input's blake3).",
            csv_path.display()
        );
    }
    if !failures.is_empty() {
        bail!(
            "{} of {} compressions failed:\n  {}",
            failures.len(),
            n_runs,
            failures.join("\n  ")
        );
    }
    Ok(())
}

/// The compressions of a sweep, input by input and value by value, each named by the
/// input's content hash and what differs from it; with the turfs' names.
fn plan_runs(
    a: &SweepArgs,
    key: &str,
    values: &[String],
    with: &[(String, String)],
) -> anyhow::Result<(Vec<String>, Vec<Run>)> {
    // Each turf is named by its content hash: the same turf reuses its states whatever its
    // path or its place on the command line.
    let mut names = Vec::new();
    let mut runs = Vec::new();
    for (i, input) in a.inputs.iter().enumerate() {
        let scene = match io::read_state(input) {
            Ok(st) => st.scene,
            Err(_) => io::read_scene(input)
                .with_context(|| format!("{} is neither a scene nor a state", input.display()))?,
        };
        let hash = io::file_blake3(input)?;
        let name = hash[..12].to_string();
        let mut held = scene.params.clone();
        for (k, v) in with {
            held = held
                .with_override(k, v)
                .with_context(|| format!("--with {k}={v} on {}", input.display()))?;
        }
        let before = scene.params.fields();
        for (j, v) in values.iter().enumerate() {
            // Keys a run leaves unread go back to their defaults, so a value under which
            // a `--with` key is unread (Anderson mixing at 0 projected passes) is the same
            // run, with the same name, as without it.
            let set = assignments(key, v);
            let mut params = held.clone();
            for (k, x) in &set {
                params = params
                    .with_override(k, x)
                    .with_context(|| format!("--set {k}={x} on {}", input.display()))?;
            }
            let params = params.unread_at_default();
            // Named by what differs from the input, so a run with the same parameters is
            // found again by any sweep ("input" when nothing differs): each given key whose
            // value differs from the input's, with the value as it was written.
            let after = params.fields();
            let differs = |k: &str| {
                let of =
                    |f: &[(String, Scalar)]| f.iter().find(|(n, _)| n == k).map(|(_, v)| v.clone());
                of(&before) != of(&after)
            };
            let mut parts: Vec<String> = with
                .iter()
                .chain(&set)
                .filter(|(k, _)| differs(k))
                .map(|(k, lit)| format!("{}-{}", tag(k), tag(lit)))
                .collect();
            // In key order, so the same parameters give the same name whichever were held
            // and which varied.
            parts.sort();
            if parts.is_empty() {
                parts.push("input".to_string());
            }
            let out = a.out_dir.join(format!("{name}.{}.h5", parts.join(".")));
            runs.push(Run {
                input: i,
                value: j,
                out,
                params,
            });
        }
        names.push(name);
    }
    Ok((names, runs))
}

/// Run every compression on `a.jobs` threads; the outcomes by input and value, and the
/// failures.
fn compress_all(
    a: &SweepArgs,
    runs: &[Run],
    n_inputs: usize,
    n_values: usize,
) -> (Vec<Vec<Option<Outcome>>>, Vec<String>) {
    let n_runs = runs.len();
    let next = AtomicUsize::new(0);
    let results: Mutex<Vec<Option<anyhow::Result<Outcome>>>> =
        Mutex::new((0..n_runs).map(|_| None).collect());
    let log = |s: String| eprintln!("[sweep] {s}");
    std::thread::scope(|sc| {
        for _ in 0..a.jobs.min(n_runs) {
            sc.spawn(|| {
                loop {
                    let k = next.fetch_add(1, Ordering::Relaxed);
                    if k >= n_runs {
                        break;
                    }
                    let r = compress_one(&a.inputs[runs[k].input], &runs[k], a.strain, &log);
                    results.lock().expect("no worker panicked")[k] = Some(r);
                }
            });
        }
    });
    let mut outcomes: Vec<Vec<Option<Outcome>>> = vec![vec![None; n_values]; n_inputs];
    let mut failures = Vec::new();
    for (run, r) in runs
        .iter()
        .zip(results.into_inner().expect("no worker panicked"))
    {
        match r.expect("every run was taken") {
            Ok(o) => outcomes[run.input][run.value] = Some(o),
            Err(e) => failures.push(format!("{}: {e:#}", run.out.display())),
        }
    }
    (outcomes, failures)
}

/// The per-run table `sweep.csv` beside the states; returns its path.
fn write_runs_csv(
    a: &SweepArgs,
    names: &[String],
    values: &[String],
    outcomes: &[Vec<Option<Outcome>>],
) -> anyhow::Result<PathBuf> {
    let mut csv = String::from(
        "input,turf,value,modulus_mpa,peak_stress_mpa,peak_strain,load_drop,sigma_b_mpa,lambda_um,wall_s,flags\n",
    );
    for (i, per) in outcomes.iter().enumerate() {
        for (j, o) in per.iter().enumerate() {
            if let Some(o) = o {
                let v = values_of(o);
                let flags = o.m.response.flags.join("; ").replace(',', ";");
                csv.push_str(&format!(
                    "{},{},{},{}\n",
                    a.inputs[i].display(),
                    names[i],
                    values[j],
                    v.iter()
                        .map(|x| format!("{x}"))
                        .chain([flags])
                        .collect::<Vec<_>>()
                        .join(",")
                ));
            }
        }
    }
    let csv_path = a.out_dir.join("sweep.csv");
    std::fs::write(&csv_path, csv).with_context(|| format!("writing {}", csv_path.display()))?;
    Ok(csv_path)
}

/// The intervals of both tables.
struct Tables {
    /// Per value, per column of [`COLUMNS`]: the mean over the turfs.
    means: Vec<Vec<Interval>>,
    /// Per value after the first, per column: the paired difference against the first
    /// value, the mean difference relative to the reference mean, and the pairs.
    diffs: Vec<Vec<(Interval, f64, usize)>>,
    /// Per value: the compressions that finished.
    runs: Vec<usize>,
}

/// The intervals of the tables, from the outcomes by input and value.
fn tables(n_values: usize, outcomes: &[Vec<Option<Outcome>>]) -> Tables {
    let means = (0..n_values)
        .map(|j| {
            (0..COLUMNS.len())
                .map(|c| {
                    let xs: Vec<f64> = outcomes
                        .iter()
                        .filter_map(|per| per[j].as_ref().map(|o| values_of(o)[c]))
                        .collect();
                    t_interval(&xs)
                })
                .collect()
        })
        .collect();
    let diffs = (1..n_values)
        .map(|j| {
            (0..COLUMNS.len())
                .map(|c| {
                    let (mut d, mut base) = (Vec::new(), Vec::new());
                    for per in outcomes {
                        if let (Some(o0), Some(o)) = (&per[0], &per[j]) {
                            let (x0, x) = (values_of(o0)[c], values_of(o)[c]);
                            if x0.is_finite() && x.is_finite() {
                                d.push(x - x0);
                                base.push(x0);
                            }
                        }
                    }
                    let i = t_interval(&d);
                    let rel = i.mean / (base.iter().sum::<f64>() / base.len() as f64);
                    (i, rel, d.len())
                })
                .collect()
        })
        .collect();
    let runs = (0..n_values)
        .map(|j| outcomes.iter().filter(|per| per[j].is_some()).count())
        .collect();
    Tables { means, diffs, runs }
}

/// The tables on standard output: per-value means, paired differences against the first
/// value, and the runs whose measurements carry flags.
fn print_tables(
    a: &SweepArgs,
    key: &str,
    values: &[String],
    with: &[(String, String)],
    names: &[String],
    outcomes: &[Vec<Option<Outcome>>],
    t: &Tables,
) {
    let head: Vec<String> = COLUMNS
        .iter()
        .map(|(n, u, _)| format!("{n} ({u})"))
        .collect();
    let held_text = if with.is_empty() {
        String::new()
    } else {
        let w: Vec<String> = with.iter().map(|(k, v)| format!("`{k} = {v}`")).collect();
        format!(", all with {}", w.join(", "))
    };
    outln!(
        "Paired compressions of {} relaxed turf(s) to strain {}{held_text}, differing only in `{key}`. Each cell: mean [95 % Student-t interval of the mean] over the turfs; failed measurements left out.\n",
        names.len(),
        a.strain
    );
    outln!("| {key} | runs | {} |", head.join(" | "));
    outln!("|---|---|{}", "---|".repeat(COLUMNS.len()));
    for (j, v) in values.iter().enumerate() {
        let row: Vec<String> = (0..COLUMNS.len())
            .map(|c| t.means[j][c].cell(COLUMNS[c].2))
            .collect();
        outln!("| {v} | {} | {} |", t.runs[j], row.join(" | "));
    }
    print_differences(key, values, &head, t);
    for (i, per) in outcomes.iter().enumerate() {
        for (j, o) in per.iter().enumerate() {
            if let Some(o) = o.as_ref().filter(|o| !o.m.response.flags.is_empty()) {
                outln!(
                    "\nmeasurement flag, turf {} at {key} = {}: {}",
                    names[i],
                    values[j],
                    o.m.response.flags.join("; ")
                );
            }
        }
    }
}

/// Paired differences against the first value, turf by turf.
fn print_differences(key: &str, values: &[String], head: &[String], t: &Tables) {
    outln!(
        "\nPaired differences against `{key} = {}`, turf by turf: mean [95 % interval]; in brackets after it, the mean difference relative to the reference mean. An interval that excludes 0 is an effect of `{key}` resolved by these turfs.\n",
        values[0]
    );
    outln!("| {key} | pairs | {} |", head.join(" | "));
    outln!("|---|---|{}", "---|".repeat(COLUMNS.len()));
    for (v, per) in values.iter().skip(1).zip(&t.diffs) {
        let pairs = per.iter().map(|d| d.2).max().unwrap_or(0);
        let row: Vec<String> = per
            .iter()
            .enumerate()
            .map(|(c, (i, rel, _))| {
                if i.mean.is_finite() {
                    format!("{} ({:+.0} %)", i.cell(COLUMNS[c].2), 100.0 * rel)
                } else {
                    "-".into()
                }
            })
            .collect();
        outln!("| {v} | {pairs} | {} |", row.join(" | "));
    }
}

/// The rows of `sweep.csv` for `--json`.
fn run_rows(
    a: &SweepArgs,
    names: &[String],
    values: &[String],
    outcomes: &[Vec<Option<Outcome>>],
) -> Vec<SweepRunOut> {
    let mut rows = Vec::new();
    for (i, per) in outcomes.iter().enumerate() {
        for (j, o) in per.iter().enumerate() {
            let Some(o) = o else { continue };
            let v = values_of(o);
            rows.push(SweepRunOut {
                input: a.inputs[i].display().to_string(),
                turf: names[i].clone(),
                value: values[j].clone(),
                modulus_mpa: v[0],
                peak_stress_mpa: v[1],
                peak_strain: v[2],
                load_drop: v[3],
                sigma_b_mpa: v[4],
                lambda_um: v[5],
                wall_s: v[6],
                flags: o.m.response.flags.clone(),
            });
        }
    }
    rows
}

/// The cells of the first table for `--json`, value by value, observable by observable.
fn mean_rows(values: &[String], t: &Tables) -> Vec<SweepMeanOut> {
    let mut rows = Vec::new();
    for (j, per) in t.means.iter().enumerate() {
        for (c, i) in per.iter().enumerate() {
            rows.push(SweepMeanOut {
                value: values[j].clone(),
                observable: OBSERVABLE_FIELDS[c],
                unit: COLUMNS[c].1,
                runs: t.runs[j],
                n: i.n,
                mean: i.mean,
                std: i.std,
                lo: i.lo,
                hi: i.hi,
            });
        }
    }
    rows
}

/// The cells of the second table for `--json`.
fn difference_rows(values: &[String], t: &Tables) -> Vec<SweepDiffOut> {
    let mut rows = Vec::new();
    for (v, per) in values.iter().skip(1).zip(&t.diffs) {
        for (c, (i, rel, _)) in per.iter().enumerate() {
            rows.push(SweepDiffOut {
                value: v.clone(),
                observable: OBSERVABLE_FIELDS[c],
                unit: COLUMNS[c].1,
                n: i.n,
                mean: i.mean,
                std: i.std,
                lo: i.lo,
                hi: i.hi,
                relative: *rel,
            });
        }
    }
    rows
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn set_is_parsed_and_checked() {
        let (k, v) = parse_set("time_step_us=2e-6, 1e-6").unwrap();
        assert_eq!(k, "time_step_us");
        assert_eq!(v, vec!["2e-6", "1e-6"]);
        assert!(parse_set("time_step_us").is_err());
        assert!(
            parse_set("time_step_us=2e-6").is_err(),
            "one value compares nothing"
        );
        assert_eq!(tag("\"rigid\""), "_rigid_");
        let d = ModelParams::default();
        assert_eq!(sample_every_for(&d), 200);
        let fast = d.with_override("punch_speed_um_per_us", "10").unwrap();
        assert_eq!(sample_every_for(&fast), 60);
        let fine = d.with_override("time_step_us", "1e-6").unwrap();
        assert_eq!(sample_every_for(&fine), 400);
    }
}
