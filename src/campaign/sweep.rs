//! Paired compressions (`turfsim scene sweep`, whose options, tables and JSON are
//! `cli/sweep.rs`'s): the same relaxed turfs compressed once per value of one model
//! parameter (or of several keys varied together), everything else equal, and the
//! observables compared turf by turf. A compressed turf is chaotic, so an effect of the
//! parameter shows only in paired differences over several turfs, with their intervals:
//! [`tables`].
//!
//! A run's state file is named by its turf's content hash and what its parameters change
//! ([`plan_runs`]), and a finished state of the same turf and parameters is reused
//! ([`reusable`]), so an interrupted sweep goes on where it stopped. The compressions run
//! on the shared pool ([`super::pool::queue`]), one thread each.

use std::path::{Path, PathBuf};

use crate::analysis::ensemble::{Interval, t_interval};
use crate::analysis::measure::{Measurements, measure_compression};
use crate::contact::ContactEngine;
use crate::io::{self, IoError};
use crate::model::fields::Scalar;
use crate::model::{ModelParams, ParamError};
use crate::sim::stages::{finish, start_compress};
use crate::sim::{CompressSettings, Engine, RelaxSettings, SimError, StageKind, StageState};

use super::pool::{self, Panicked};

/// Why a sweep, or one of its compressions, failed. The messages and their causes (the
/// `source` chain) are what the command prints, `{:#}`.
#[derive(Debug, thiserror::Error)]
pub enum SweepError {
    /// An input that neither a scene nor a state file could be read from.
    #[error("{} is neither a scene nor a state", path.display())]
    NotAScene {
        /// The input.
        path: PathBuf,
        /// Why it could not be read as a scene.
        #[source]
        cause: IoError,
    },
    /// A held (`--with`) or varied (`--set`) value the model refuses; `what` names it and
    /// the input (`--set KEY=VALUE on FILE`).
    #[error("{what}")]
    Setting {
        /// The setting and the input.
        what: String,
        /// Why the model refuses it.
        #[source]
        cause: ParamError,
    },
    /// A `--reference-states` file that is not the reference compression of its input.
    #[error("{0}")]
    Reference(String),
    /// A compression that failed; `what` names the input and the state.
    #[error("{what}")]
    Compress {
        /// `compressing INPUT for STATE`.
        what: String,
        /// Why.
        #[source]
        cause: SimError,
    },
    /// A state that could not be written; `what` names it.
    #[error("{what}")]
    Write {
        /// `writing STATE`.
        what: String,
        /// Why.
        #[source]
        cause: IoError,
    },
    /// A file operation that failed; `what` says which (`copying A to B`, `writing FILE`).
    #[error("{what}")]
    File {
        /// The operation.
        what: String,
        /// Why.
        #[source]
        cause: std::io::Error,
    },
    /// A scene or state file that could not be read or hashed.
    #[error(transparent)]
    Io(#[from] IoError),
    /// A side file that could not be written.
    #[error(transparent)]
    Os(#[from] std::io::Error),
    /// A compression that panicked (a bug).
    #[error(transparent)]
    Panicked(#[from] Panicked),
}

/// One compression of the sweep: input `input` at value `value`, written to `out`.
#[derive(Debug, Clone)]
pub struct Run {
    /// The input's index.
    pub input: usize,
    /// The value's index (0: the reference).
    pub value: usize,
    /// The state file.
    pub out: PathBuf,
    /// The parameters it runs with (the input's, with the held and varied ones set).
    pub params: ModelParams,
}

/// What one compression gave.
#[derive(Debug, Clone)]
pub struct Outcome {
    /// The measurements of the compressed state.
    pub m: Measurements,
    /// Wall time of the compression, s (NaN for a reused state without its side file).
    pub wall_s: f64,
}

/// The observables compared, with their units and print precision.
pub const COLUMNS: [(&str, &str, usize); 7] = [
    ("E", "MPa", 2),
    ("first peak", "MPa", 3),
    ("peak strain", "1", 4),
    ("load drop", "1", 3),
    ("sigma_b", "MPa", 4),
    ("lambda", "um", 3),
    ("wall", "s", 0),
];

/// The names of [`COLUMNS`] in JSON (the fields of a run's row) and in the CSV's header.
pub const OBSERVABLE_FIELDS: [&str; 7] = [
    "modulus_mpa",
    "peak_stress_mpa",
    "peak_strain",
    "load_drop",
    "sigma_b_mpa",
    "lambda_um",
    "wall_s",
];

/// The values of [`COLUMNS`] of one outcome.
pub fn values_of(o: &Outcome) -> [f64; 7] {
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

/// The (key, value) assignments of one value: one, or one per key of a joint
/// `K1/K2=A1/B1` series.
pub fn assignments(key: &str, value: &str) -> Vec<(String, String)> {
    key.split('/')
        .zip(value.split('/'))
        .map(|(k, v)| (k.trim().to_string(), v.trim().to_string()))
        .collect()
}

/// A file-name-safe form of a parameter value.
pub fn tag(v: &str) -> String {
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
pub fn reusable(path: &Path, params: &ModelParams, strain: f64) -> Option<StageState> {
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
pub fn sample_every_for(p: &ModelParams) -> u64 {
    let d = ModelParams::default();
    let reference =
        CompressSettings::default().sample_every as f64 * d.punch_speed_um_per_us * d.time_step_us;
    ((reference / (p.punch_speed_um_per_us * p.time_step_us)).round() as u64).max(1)
}

fn wall_file(out: &Path) -> PathBuf {
    out.with_extension("wall_s")
}

/// The scene of a relaxed scene or relax state file.
fn read_input(input: &Path) -> Result<crate::model::scene::Scene, IoError> {
    match io::read_state(input) {
        Ok(s) => Ok(s.scene),
        Err(_) => io::read_scene(input),
    }
}

/// The compressions of a sweep of `key` over `values` with `with` held, input by input and
/// value by value, each named by the input's content hash and what differs from it and
/// written under `out_dir`; with the turfs' names (the first 12 hex digits of each
/// input's blake3).
pub fn plan_runs(
    inputs: &[PathBuf],
    out_dir: &Path,
    key: &str,
    values: &[String],
    with: &[(String, String)],
) -> Result<(Vec<String>, Vec<Run>), SweepError> {
    // Each turf is named by its content hash: the same turf reuses its states whatever its
    // path or its place on the command line.
    let mut names = Vec::new();
    let mut runs = Vec::new();
    for (i, input) in inputs.iter().enumerate() {
        let scene = read_input(input).map_err(|cause| SweepError::NotAScene {
            path: input.clone(),
            cause,
        })?;
        let hash = io::file_blake3(input)?;
        let name = hash[..12].to_string();
        let setting = |flag: &str, k: &str, v: &str| {
            let what = format!("{flag} {k}={v} on {}", input.display());
            move |cause| SweepError::Setting { what, cause }
        };
        let mut held = scene.params.clone();
        for (k, v) in with {
            held = held.with_override(k, v).map_err(setting("--with", k, v))?;
        }
        let before = scene.params.fields();
        for (j, v) in values.iter().enumerate() {
            // Keys a run leaves unread go back to their defaults, so a value under which
            // a `--with` key is unread (Anderson mixing at 0 projected passes) is the same
            // run, with the same name, as without it.
            let set = assignments(key, v);
            let mut params = held.clone();
            for (k, x) in &set {
                params = params.with_override(k, x).map_err(setting("--set", k, x))?;
            }
            let params = params.unread_at_default();
            let out = out_dir.join(format!(
                "{name}.{}.h5",
                run_name(&before, &params, with, &set)
            ));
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

/// A run's name: what differs from the input, so a run with the same parameters is found
/// again by any sweep ("input" when nothing differs): each given key whose value differs
/// from the input's (`before`), with the value as it was written, in key order.
fn run_name(
    before: &[(String, Scalar)],
    params: &ModelParams,
    with: &[(String, String)],
    set: &[(String, String)],
) -> String {
    let after = params.fields();
    let differs = |k: &str| {
        let of = |f: &[(String, Scalar)]| f.iter().find(|(n, _)| n == k).map(|(_, v)| v.clone());
        of(before) != of(&after)
    };
    let mut parts: Vec<String> = with
        .iter()
        .chain(set)
        .filter(|(k, _)| differs(k))
        .map(|(k, lit)| format!("{}-{}", tag(k), tag(lit)))
        .collect();
    // In key order, so the same parameters give the same name whichever were held and
    // which varied.
    parts.sort();
    if parts.is_empty() {
        parts.push("input".to_string());
    }
    parts.join(".")
}

/// Check that `src` is the reference compression of `input` under `run`'s parameters and
/// copy it to `run.out` (nothing to do when a reusable state is there already).
pub fn adopt_reference(src: &Path, input: &Path, run: &Run, strain: f64) -> Result<(), SweepError> {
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
    let st = reusable(src, &run.params, strain).ok_or_else(|| {
        SweepError::Reference(format!(
            "{}: not a finished compression to strain {strain} with the reference parameters",
            what()
        ))
    })?;
    let mut scene = read_input(input)?;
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
    if relaxed.as_deref() != Some(io::scene_content_hash(&scene).as_str()) {
        return Err(SweepError::Reference(format!(
            "{}: its relaxed snapshot is not the input's scene (another turf?)",
            what()
        )));
    }
    std::fs::copy(src, &run.out).map_err(|cause| SweepError::File {
        what: format!("copying {} to {}", src.display(), run.out.display()),
        cause,
    })?;
    Ok(())
}

/// Compress `scene_in` as `run` says to `strain` on one thread (or reuse the state already
/// at `run.out`), writing the state and its wall time beside it; `log` hears the progress.
pub fn compress_one(
    scene_in: &Path,
    run: &Run,
    strain: f64,
    log: &dyn Fn(String),
) -> Result<Outcome, SweepError> {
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
    .map_err(|cause| SweepError::Compress {
        what: format!(
            "compressing {} for {}",
            scene_in.display(),
            run.out.display()
        ),
        cause,
    })?;
    // Kept as written to the side file, so a reused state prints the same table.
    let wall_s: f64 = format!("{:.3}", t0.elapsed().as_secs_f64())
        .parse()
        .expect("a formatted number parses");
    io::write_state_atomic(&run.out, &st).map_err(|cause| SweepError::Write {
        what: format!("writing {}", run.out.display()),
        cause,
    })?;
    std::fs::write(wall_file(&run.out), format!("{wall_s}\n"))?;
    log(format!("{}: done in {wall_s:.0} s", run.out.display()));
    Ok(Outcome {
        m: measure_compression(&st),
        wall_s,
    })
}

/// Outcomes by input, then value (None where the compression failed).
pub type Outcomes = Vec<Vec<Option<Outcome>>>;

/// Run every compression of `runs` (of `inputs` at `n_values` values) to `strain`, `jobs`
/// at once on the pool, each on one thread; the outcomes by input and value, and the
/// failures (run index, why), in run order.
pub fn compress_all(
    inputs: &[PathBuf],
    runs: &[Run],
    n_values: usize,
    strain: f64,
    jobs: usize,
    log: &(dyn Fn(String) + Sync),
) -> (Outcomes, Vec<(usize, SweepError)>) {
    let results = pool::queue(jobs, runs.len(), |k| {
        compress_one(&inputs[runs[k].input], &runs[k], strain, log)
    });
    let mut outcomes: Outcomes = vec![vec![None; n_values]; inputs.len()];
    let mut failures = Vec::new();
    for (k, (run, r)) in runs.iter().zip(results).enumerate() {
        match r.map_err(SweepError::from).and_then(|r| r) {
            Ok(o) => outcomes[run.input][run.value] = Some(o),
            Err(e) => failures.push((k, e)),
        }
    }
    (outcomes, failures)
}

/// The per-run table `sweep.csv` in `out_dir`, rows by input then value (the turfs named
/// `names`, the values `values`); returns its path.
pub fn write_runs_csv(
    inputs: &[PathBuf],
    out_dir: &Path,
    names: &[String],
    values: &[String],
    outcomes: &[Vec<Option<Outcome>>],
) -> Result<PathBuf, SweepError> {
    let mut csv = format!("input,turf,value,{},flags\n", OBSERVABLE_FIELDS.join(","));
    for (i, per) in outcomes.iter().enumerate() {
        for (j, o) in per.iter().enumerate() {
            if let Some(o) = o {
                let v = values_of(o);
                let flags = o.m.response.flags.join("; ").replace(',', ";");
                csv.push_str(&format!(
                    "{},{},{},{}\n",
                    inputs[i].display(),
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
    let csv_path = out_dir.join("sweep.csv");
    std::fs::write(&csv_path, csv).map_err(|cause| SweepError::File {
        what: format!("writing {}", csv_path.display()),
        cause,
    })?;
    Ok(csv_path)
}

/// The intervals of both tables.
#[derive(Debug, Clone)]
pub struct Tables {
    /// Per value, per column of [`COLUMNS`]: the mean over the turfs.
    pub means: Vec<Vec<Interval>>,
    /// Per value after the first, per column: the paired difference against the first
    /// value, the mean difference relative to the reference mean, and the pairs.
    pub diffs: Vec<Vec<(Interval, f64, usize)>>,
    /// Per value: the compressions that finished.
    pub runs: Vec<usize>,
}

/// The intervals of the tables, from the outcomes by input and value.
pub fn tables(n_values: usize, outcomes: &[Vec<Option<Outcome>>]) -> Tables {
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

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn names_and_sample_intervals() {
        assert_eq!(tag("\"rigid\""), "_rigid_");
        assert_eq!(
            assignments("a/b", "1/ 2"),
            vec![("a".into(), "1".into()), ("b".into(), "2".into())]
        );
        let d = ModelParams::default();
        assert_eq!(sample_every_for(&d), 200);
        let fast = d.with_override("punch_speed_um_per_us", "10").unwrap();
        assert_eq!(sample_every_for(&fast), 60);
        let fine = d.with_override("time_step_us", "1e-6").unwrap();
        assert_eq!(sample_every_for(&fine), 400);
    }
}
