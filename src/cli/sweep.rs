//! `turfsim scene sweep`: paired compressions. The same relaxed turfs are compressed once per
//! value of one model parameter, everything else equal, and the observables are compared
//! turf by turf. A compressed turf is chaotic (realizations of one grid point spread by tens
//! of per cent), so an effect of the parameter is only visible in paired differences over
//! several turfs, with their intervals; that is what the table prints. The options, the
//! tables and the JSON are here; planning, compressing and the intervals are the library's
//! ([`crate::campaign::sweep`]).

use std::collections::BTreeMap;
use std::path::PathBuf;

use anyhow::{Context, bail};
use clap::Args;
use serde::Serialize;

use crate::campaign::sweep::{
    COLUMNS, OBSERVABLE_FIELDS, Outcome, Tables, adopt_reference, compress_all, plan_runs, tables,
    values_of, write_runs_csv,
};

/// Options of `scene sweep`.
#[derive(Debug, Args)]
pub struct SweepArgs {
    /// Relaxed scenes or relax states, one per turf (for a campaign's turfs:
    /// `runs/<name>/jobs/<id>/1-relax-*.ckpt`).
    #[arg(required = true)]
    pub inputs: Vec<PathBuf>,
    /// The model parameter to vary and its values, KEY=V1,V2,... (a ModelParams key, as in a
    /// campaign's `[model]` table). The first value is the reference the others are paired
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
    /// campaign's final `runs/<name>/jobs/<id>/2-compress-*.ckpt`), one per input in the same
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
    let (names, runs) = plan_runs(&a.inputs, &a.out_dir, &key, &values, &with)?;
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
    let log = |s: String| eprintln!("[sweep] {s}");
    let (outcomes, failures) = compress_all(&a.inputs, &runs, values.len(), a.strain, a.jobs, &log);
    let failures: Vec<String> = failures
        .into_iter()
        .map(|(k, e)| format!("{}: {:#}", runs[k].out.display(), anyhow::Error::from(e)))
        .collect();
    let csv_path = write_runs_csv(&a.inputs, &a.out_dir, &names, &values, &outcomes)?;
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
    }
}
