//! docs/json.md documents the `--json` output of every command that has one. This test
//! keeps it from going stale: it finds every subcommand that accepts `--json` from the
//! `--help` texts and requires a section for each in the doc (and no section for a command
//! without it); it runs each on tiny inputs and requires the set of field names the command
//! prints, nested ones included, to equal the set the section's table documents, each value
//! of the documented JSON type, and the output to be what the section's `Output:` line says
//! (one JSON document, or one object per line).
//!
//! The doc's convention, read here: a section is a heading `### turfsim GROUP COMMAND
//! --json`; a line starting with `Output:` says `one object per line` or else one document;
//! the first table after it has the field path in backticks in its first column (`a` at the
//! top, `a.b` a field of object `a`, `a[].b` a field of each object in array `a`) and the
//! JSON type in its second (`number`, `integer`, `string`, `boolean`, `array ...`,
//! `object`; `map ...` for an object whose keys are data, not looked into; `or null` when
//! the value may be null). A number may always be null: JSON has no NaN.

use std::collections::{BTreeMap, BTreeSet};
use std::path::Path;
use std::process::{Command, Output, Stdio};

use serde_json::Value;

mod common;
use common::{FakeCampaign, wait_for};

/// One `### turfsim ... --json` section of docs/json.md.
#[derive(Debug)]
struct Section {
    /// One object per line (JSON lines) rather than one document.
    per_line: bool,
    /// Field path -> documented type.
    fields: BTreeMap<String, String>,
}

/// A section of docs/json.md while it is read.
struct Reading {
    /// Its heading, `turfsim GROUP COMMAND --json`.
    cmd: String,
    /// What its `Output:` line says, once read.
    per_line: Option<bool>,
    /// The rows of its first table so far.
    fields: BTreeMap<String, String>,
    /// Past the end of that table.
    table_done: bool,
}

fn doc_sections() -> BTreeMap<String, Section> {
    let path = concat!(env!("CARGO_MANIFEST_DIR"), "/docs/json.md");
    let text = std::fs::read_to_string(path).expect("docs/json.md");
    let mut out: BTreeMap<String, Section> = BTreeMap::new();
    let mut current: Option<Reading> = None;
    let mut finish = |r: Option<Reading>| {
        if let Some(Reading {
            cmd,
            per_line,
            fields,
            ..
        }) = r
        {
            let per_line = per_line.unwrap_or_else(|| panic!("{cmd}: no `Output:` line"));
            assert!(!fields.is_empty(), "{cmd}: no field table");
            assert!(
                out.insert(cmd.clone(), Section { per_line, fields })
                    .is_none(),
                "{cmd}: two sections"
            );
        }
    };
    for line in text.lines() {
        if line.starts_with('#') {
            finish(current.take());
            if let Some(cmd) = line.strip_prefix("### ")
                && cmd.starts_with("turfsim ")
                && cmd.ends_with(" --json")
            {
                current = Some(Reading {
                    cmd: cmd.to_string(),
                    per_line: None,
                    fields: BTreeMap::new(),
                    table_done: false,
                });
            }
            continue;
        }
        let Some(r) = current.as_mut() else {
            continue;
        };
        if let Some(rest) = line.strip_prefix("Output:") {
            r.per_line = Some(rest.contains("one object per line"));
        } else if let Some(row) = line.strip_prefix('|') {
            if r.table_done {
                continue;
            }
            let cells: Vec<&str> = row.split('|').map(str::trim).collect();
            if cells[0] == "Field" || cells[0].starts_with("---") {
                continue;
            }
            let cmd = &r.cmd;
            let name = cells[0]
                .strip_prefix('`')
                .and_then(|c| c.strip_suffix('`'))
                .unwrap_or_else(|| panic!("{cmd}: field `{}` not in backticks", cells[0]));
            assert!(
                r.fields
                    .insert(name.to_string(), cells[1].to_string())
                    .is_none(),
                "{cmd}: `{name}` documented twice"
            );
        } else if !r.fields.is_empty() {
            r.table_done = true;
        }
    }
    finish(current.take());
    out
}

fn turfsim(dir: &Path, args: &[&str], env: &[(&str, &str)]) -> Output {
    let mut c = Command::new(env!("CARGO_BIN_EXE_turfsim"));
    c.current_dir(dir).args(args);
    c.env_remove("TURFSIM_EXECUTOR")
        .env_remove("TURFSIM_FAKE_STEP_SLEEP_US")
        .env_remove("TURFSIM_CKPT_PAUSE_MS")
        .env_remove("TURFSIM_FAKE_FAIL");
    for (k, v) in env {
        c.env(k, v);
    }
    c.output().expect("turfsim runs")
}

/// Standard output of `turfsim ARGS` in `dir`; panics with its stderr if it fails.
fn ok(dir: &Path, args: &[&str], env: &[(&str, &str)]) -> String {
    let out = turfsim(dir, args, env);
    assert!(
        out.status.success(),
        "turfsim {args:?}: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    String::from_utf8(out.stdout).expect("UTF-8")
}

/// The subcommands listed under `Commands:` in a `--help` text (without `help`).
fn subcommands(help: &str) -> Vec<String> {
    help.lines()
        .skip_while(|l| !l.starts_with("Commands:"))
        .skip(1)
        .take_while(|l| !l.trim().is_empty())
        .filter_map(|l| l.split_whitespace().next())
        .filter(|w| *w != "help")
        .map(str::to_string)
        .collect()
}

/// `turfsim GROUP COMMAND --json` for every subcommand whose `--help` offers `--json`.
fn commands_with_json(dir: &Path) -> BTreeSet<String> {
    let mut found = BTreeSet::new();
    for group in subcommands(&ok(dir, &["--help"], &[])) {
        for cmd in subcommands(&ok(dir, &[&group, "--help"], &[])) {
            let help = ok(dir, &[&group, &cmd, "--help"], &[]);
            if help.contains("--json") {
                found.insert(format!("turfsim {group} {cmd} --json"));
            }
        }
    }
    found
}

/// Does `v` have the documented type `ty`?
fn has_type(v: &Value, ty: &str) -> bool {
    match v {
        Value::Null => ty.contains("null") || ty.starts_with("number"),
        Value::Bool(_) => ty.starts_with("boolean"),
        Value::Number(n) => {
            ty.starts_with("number") || (ty.starts_with("integer") && (n.is_u64() || n.is_i64()))
        }
        Value::String(_) => ty.starts_with("string"),
        Value::Array(_) => ty.starts_with("array"),
        Value::Object(_) => ty.starts_with("object") || ty.starts_with("map"),
    }
}

/// Every field path of `v` under `prefix` into `out`, each value's type checked against
/// the section (a path the section does not document is collected, for the message).
fn paths(cmd: &str, v: &Value, prefix: &str, doc: &Section, out: &mut BTreeSet<String>) {
    let Value::Object(m) = v else {
        panic!("{cmd}: `{prefix}` is not an object: {v}");
    };
    for (k, x) in m {
        let p = format!("{prefix}{k}");
        out.insert(p.clone());
        let Some(ty) = doc.fields.get(&p) else {
            continue;
        };
        assert!(
            has_type(x, ty),
            "{cmd}: `{p}` is documented as {ty}, got {x}"
        );
        if ty.starts_with("map") {
            continue;
        }
        match x {
            Value::Object(_) => paths(cmd, x, &format!("{p}."), doc, out),
            Value::Array(a) => {
                for e in a.iter().filter(|e| e.is_object()) {
                    paths(cmd, e, &format!("{p}[]."), doc, out);
                }
            }
            _ => {}
        }
    }
}

/// Check one command's standard output against its section.
fn check(cmd: &str, stdout: &str, doc: &Section) {
    let mut seen = BTreeSet::new();
    if doc.per_line {
        let lines: Vec<&str> = stdout.lines().collect();
        assert!(!lines.is_empty(), "{cmd}: no output");
        let mut first: Option<BTreeSet<String>> = None;
        for l in lines {
            let v: Value = serde_json::from_str(l)
                .unwrap_or_else(|e| panic!("{cmd}: a line is not one JSON object ({e}): {l}"));
            let mut one = BTreeSet::new();
            paths(cmd, &v, "", doc, &mut one);
            let top: BTreeSet<&String> = one.iter().filter(|p| !p.contains('.')).collect();
            match &first {
                None => first = Some(top.into_iter().cloned().collect()),
                Some(f) => assert_eq!(
                    top,
                    f.iter().collect(),
                    "{cmd}: lines with different fields"
                ),
            }
            seen.extend(one);
        }
    } else {
        let v: Value = serde_json::from_str(stdout)
            .unwrap_or_else(|e| panic!("{cmd}: not one JSON document ({e}): {stdout}"));
        paths(cmd, &v, "", doc, &mut seen);
    }
    let documented: BTreeSet<String> = doc.fields.keys().cloned().collect();
    let undocumented: Vec<&String> = seen.difference(&documented).collect();
    let absent: Vec<&String> = documented.difference(&seen).collect();
    assert!(
        undocumented.is_empty() && absent.is_empty(),
        "{cmd}: docs/json.md is stale: printed but not documented {undocumented:?}; documented but not printed {absent:?}\n{stdout}"
    );
}

/// Stand-ins for the Slurm commands (PATH): sbatch hands out array 100, squeue says its
/// task 0 is running on node1, scontrol and sacct know nothing more.
fn fake_slurm(dir: &Path) -> String {
    use std::os::unix::fs::PermissionsExt;
    let bin = dir.join("fakebin");
    std::fs::create_dir_all(&bin).unwrap();
    for (name, body) in [
        ("sbatch", "echo 100"),
        ("squeue", "echo '100|0|1000|RUNNING|None|node1|0:05'"),
        ("scontrol", "exit 0"),
        ("sacct", "exit 0"),
    ] {
        let p = bin.join(name);
        std::fs::write(&p, format!("#!/bin/sh\n{body}\n")).unwrap();
        std::fs::set_permissions(&p, std::fs::Permissions::from_mode(0o755)).unwrap();
    }
    format!(
        "{}:{}",
        bin.display(),
        std::env::var("PATH").unwrap_or_default()
    )
}

/// `campaign plan --json` and `campaign status --json` of one ledger that holds every
/// kind of entry the status lists: an adaptive ensemble evaluated (campaign e, done), a
/// failed job and a retired one (campaign p, planned with two densities and re-planned
/// with one), a job held by a Slurm task (campaign s, submitted to stand-in Slurm
/// commands) and a job running locally (campaign r, its run killed after the status).
fn campaign_outputs(dir: &Path) -> (String, String) {
    let write = |name: &str, c: FakeCampaign| {
        std::fs::write(dir.join(name), c.toml()).unwrap();
        name.to_string()
    };
    let fake = [("TURFSIM_EXECUTOR", "fake")];
    let db = ["--db", "ledger/ledger.sqlite"];
    let campaign = |args: &[&str], env: &[(&str, &str)]| {
        let mut all = vec!["campaign"];
        all.extend_from_slice(args);
        all.extend_from_slice(&db);
        let mut e = fake.to_vec();
        e.extend_from_slice(env);
        turfsim(dir, &all, &e)
    };
    let must = |o: Output| {
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
        String::from_utf8(o.stdout).unwrap()
    };
    let e = write(
        "e.toml",
        FakeCampaign {
            name: "e",
            sampling: "\n[ensemble]\ntarget = { sigma_b = 0.1 }\nmin = 2\nmax = 4\nbatch = 2",
            ..Default::default()
        },
    );
    must(campaign(&["plan", &e], &[]));
    must(campaign(&["run"], &[]));
    let p2 = write(
        "p2.toml",
        FakeCampaign {
            name: "p",
            densities: "[40, 45]",
            ..Default::default()
        },
    );
    let p = write(
        "p.toml",
        FakeCampaign {
            name: "p",
            densities: "[40]",
            ..Default::default()
        },
    );
    must(campaign(&["plan", &p2], &[]));
    let plan = must(campaign(&["plan", &p, "--json"], &[]));
    let failed = campaign(&["run"], &[("TURFSIM_FAKE_FAIL", "relax@30")]);
    assert!(
        !failed.status.success(),
        "the injected failure fails the run"
    );
    let s = write(
        "s.toml",
        FakeCampaign {
            name: "s",
            densities: "[55]",
            ..Default::default()
        },
    );
    let path = fake_slurm(dir);
    let slurm = [("PATH", path.as_str())];
    must(campaign(&["plan", &s], &[]));
    must(campaign(&["submit", &s, "--slurm"], &slurm));
    let r = write(
        "r.toml",
        FakeCampaign {
            name: "r",
            densities: "[60]",
            ..Default::default()
        },
    );
    must(campaign(&["plan", &r], &[]));
    let mut child = Command::new(env!("CARGO_BIN_EXE_turfsim"))
        .current_dir(dir)
        .args(["campaign", "run"])
        .args(db)
        .env("TURFSIM_EXECUTOR", "fake")
        .env("TURFSIM_FAKE_STEP_SLEEP_US", "20000")
        .env_remove("TURFSIM_FAKE_FAIL")
        .env_remove("TURFSIM_CKPT_PAUSE_MS")
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .spawn()
        .unwrap();
    let ledger = dir.join("ledger/ledger.sqlite");
    wait_for(&mut child, "a running job with a step", || {
        turfsim::campaign::Store::open_read_only(&ledger)
            .ok()
            .flatten()
            .and_then(|s| s.status().ok())
            .is_some_and(|st| st.running.iter().any(|r| r.step.is_some_and(|k| k > 0)))
    });
    let status = campaign(&["status", "--json"], &slurm);
    child.kill().unwrap();
    child.wait().unwrap();
    (plan, must(status))
}

#[test]
fn docs_json_md_documents_every_json_output() {
    let tmp = tempfile::tempdir().unwrap();
    let dir = tmp.path();
    let docs = doc_sections();
    let with_json = commands_with_json(dir);
    let documented: BTreeSet<String> = docs.keys().cloned().collect();
    assert_eq!(
        documented, with_json,
        "docs/json.md sections against the commands whose --help offers --json"
    );

    // Tiny inputs: a turf of 8 tubes x 16 elements, relaxed 1000 steps, compressed to
    // strain 0.03 (under a second in all).
    ok(
        dir,
        &[
            "scene",
            "generate",
            "--tubes",
            "8",
            "--seed-density",
            "50",
            "--cone-angle",
            "60",
            "--elements",
            "16",
            "--out",
            "g.h5",
        ],
        &[],
    );
    ok(
        dir,
        &[
            "scene",
            "relax",
            "g.h5",
            "--time",
            "0.002",
            "--threads",
            "1",
            "--out",
            "r.h5",
        ],
        &[],
    );
    ok(
        dir,
        &[
            "scene",
            "compress",
            "r.h5",
            "--strain",
            "0.03",
            "--threads",
            "1",
            "--out",
            "c.h5",
        ],
        &[],
    );
    let (plan, status) = campaign_outputs(dir);
    // TURFSIM_JSON_DOCS_DUMP=DIR keeps these two outputs, from which the doc's examples of
    // `campaign plan --json` and `campaign status --json` are cut.
    if let Some(d) = std::env::var_os("TURFSIM_JSON_DOCS_DUMP") {
        std::fs::write(Path::new(&d).join("campaign_plan.json"), &plan).unwrap();
        std::fs::write(Path::new(&d).join("campaign_status.json"), &status).unwrap();
    }

    let mut checked = BTreeSet::new();
    for (cmd, doc) in &docs {
        let args: &[&str] = match cmd.as_str() {
            "turfsim scene stats --json" => &["scene", "stats", "r.h5"],
            "turfsim scene measure --json" => &["scene", "measure", "c.h5"],
            "turfsim scene sweep --json" => &[
                "scene",
                "sweep",
                "r.h5",
                "--set",
                "punch_speed_um_per_us=3,6",
                "--with",
                "friction_mu=0.2",
                "--strain",
                "0.03",
                "--out-dir",
                "sweep",
            ],
            "turfsim validate elastica --json" => &["validate", "elastica", "--elements", "2"],
            "turfsim validate moment --json" => &["validate", "moment", "--elements", "2"],
            "turfsim validate vibration --json" => &[
                "validate",
                "vibration",
                "--elements",
                "2",
                "--length-um",
                "1",
                "--periods",
                "1.5",
            ],
            "turfsim validate convergence --json" => {
                &["validate", "convergence", "--elements", "2,4"]
            }
            "turfsim bench step --json" => &[
                "bench",
                "step",
                "--elements",
                "1",
                "--steps",
                "10",
                "--repeats",
                "1",
            ],
            "turfsim bench mass --json" => &["bench", "mass"],
            "turfsim bench work-precision --json" => &[
                "bench",
                "work-precision",
                "--elements",
                "2",
                "--dt-fractions",
                "0.8",
            ],
            "turfsim bench forest --json" => &[
                "bench",
                "forest",
                "--tubes",
                "4,5",
                "--elements",
                "6",
                "--steps",
                "10",
                "--threads",
                "1",
            ],
            "turfsim bench timestep --json" => &[
                "bench",
                "timestep",
                "--tubes",
                "4",
                "--elements",
                "6",
                "--dt-ps",
                "2",
                "--threads",
                "1",
            ],
            "turfsim bench job --json" => &[
                "bench",
                "job",
                "--tubes",
                "4",
                "--elements",
                "10",
                "--relax",
                "0.001",
                "--strain",
                "0.01",
                "--threads",
                "1",
            ],
            "turfsim campaign compare --json" => &[
                "campaign",
                "compare",
                "ledger/ledger.sqlite",
                "ledger/ledger.sqlite",
                "--campaign-a",
                "e",
                "--campaign-b",
                "e",
            ],
            "turfsim campaign plan --json" => {
                check(cmd, &plan, doc);
                checked.insert(cmd.clone());
                continue;
            }
            "turfsim campaign status --json" => {
                check(cmd, &status, doc);
                checked.insert(cmd.clone());
                continue;
            }
            other => panic!("{other}: documented, but this test does not run it"),
        };
        let mut a = args.to_vec();
        a.push("--json");
        check(cmd, &ok(dir, &a, &[]), doc);
        checked.insert(cmd.clone());
    }
    assert_eq!(checked, documented);
}
