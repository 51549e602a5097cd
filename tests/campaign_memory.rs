//! The memory check of `campaign plan` and `campaign run` (campaign::resources): a plan
//! whose job needs more than the memory available is refused with how much it needs, what
//! is available and what to do, and writes nothing; a run refuses as many workers as do not
//! fit. The memory available comes from the test hook `TURFSIM_MEM_AVAILABLE_MIB`, so the
//! same answers come on every host (nothing skips).

use std::path::Path;
use std::process::{Command, Output};

use turfsim::campaign::Store;
use turfsim::campaign::store::JobState;

mod common;
use common::PhysicsCampaign;

/// The paper's cell (50 tubes x 100 elements) compressed to strain 0.11: about 58 MiB a job
/// by the estimate. Two realizations.
const PAPER_CELL: &str = r#"
[campaign]
name = "mem"

[grid]
seed_density_per_um2 = [50]
cone_angle = ["pi/3"]
realizations = 2

[turf]
n_tubes = 50
elements_per_tube = 100
element_length_um = 0.1
walk_step_um = 1.0

[relax]
time_us = 0.004

[compress]
speed_um_per_us = 30

[report]
wants = ["sigma_b"]
"#;

/// The ledger of the tests, in their temporary folder.
const DB: &str = "l/ledger.sqlite";

/// `turfsim campaign ARGS` in `dir`, the physics executor, `mib` MiB taken as available.
fn campaign(dir: &Path, mib: &str, args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_turfsim"))
        .current_dir(dir)
        .arg("campaign")
        .args(args)
        .env_remove("TURFSIM_EXECUTOR")
        .env("TURFSIM_MEM_AVAILABLE_MIB", mib)
        .output()
        .unwrap()
}

fn text(b: &[u8]) -> String {
    String::from_utf8_lossy(b).into_owned()
}

/// A temporary folder holding `toml` as `c.toml`.
fn folder_with(toml: &str) -> tempfile::TempDir {
    let dir = tempfile::tempdir().unwrap();
    std::fs::write(dir.path().join("c.toml"), toml).unwrap();
    dir
}

/// [`folder_with`] `toml`, planned into `l/ledger.sqlite` (1000 MiB available).
fn planned(toml: &str) -> tempfile::TempDir {
    let dir = folder_with(toml);
    let out = campaign(dir.path(), "1000", &["plan", "c.toml", "--db", DB]);
    assert!(out.status.success(), "{}", text(&out.stderr));
    dir
}

/// `campaign run` of the campaign [`planned`] in `dir` on `workers` workers, `mib` MiB
/// available.
fn run(dir: &Path, mib: &str, workers: &str) -> Output {
    campaign(
        dir,
        mib,
        &["run", "c.toml", "--db", DB, "--workers", workers],
    )
}

/// `out` failed, and its standard error says every one of `parts`.
fn refused_saying(out: &Output, parts: &[&str]) {
    let err = text(&out.stderr);
    assert!(!out.status.success(), "not refused: {err}");
    for part in parts {
        assert!(err.contains(part), "{part:?} not in: {err}");
    }
}

#[test]
fn a_plan_that_does_not_fit_is_refused_with_what_it_needs() {
    let dir = folder_with(PAPER_CELL);
    let out = campaign(dir.path(), "40", &["plan", "c.toml", "--db", DB]);
    refused_saying(
        &out,
        &[
            "error: campaign mem: one job needs about 58 MiB",
            "50 tubes x 100 elements, 5050 nodes, 13 snapshot(s) kept",
            "more than the 40 MiB available (TURFSIM_MEM_AVAILABLE_MIB, a test hook)",
            "Plan a smaller turf",
            "pass --ignore-memory",
        ],
    );
    assert!(
        !dir.path().join(DB).exists(),
        "a refused plan writes no ledger"
    );
    // The dry run refuses the same way.
    let out = campaign(dir.path(), "40", &["plan", "c.toml", "--dry-run"]);
    refused_saying(&out, &["needs about 58 MiB"]);

    // --ignore-memory plans it, with the refusal as a warning.
    let out = campaign(
        dir.path(),
        "40",
        &["plan", "c.toml", "--db", DB, "--ignore-memory"],
    );
    assert!(out.status.success(), "{}", text(&out.stderr));
    assert!(text(&out.stderr).contains("warning: one job needs about 58 MiB"));
    assert!(text(&out.stderr).contains("(--ignore-memory: going on)"));

    // A value the hook cannot take is an error, not a silent skip.
    let out = campaign(dir.path(), "lots", &["plan", "c.toml", "--dry-run"]);
    refused_saying(&out, &["TURFSIM_MEM_AVAILABLE_MIB=lots: not a number"]);
}

#[test]
fn a_plan_that_fits_says_its_need_and_plans() {
    let dir = folder_with(PAPER_CELL);
    let out = campaign(dir.path(), "1000", &["plan", "c.toml", "--db", DB]);
    assert!(out.status.success(), "{}", text(&out.stderr));
    let stdout = text(&out.stdout);
    assert!(
        stdout.contains(
            "memory: about 58 MiB per job (estimate, docs/performance.md); 1000 MiB available"
        ),
        "{stdout}"
    );
    let out = campaign(
        dir.path(),
        "1000",
        &["plan", "c.toml", "--db", DB, "--json"],
    );
    assert!(
        text(&out.stdout).contains("\"job_memory_mib\":58"),
        "{}",
        text(&out.stdout)
    );
}

#[test]
fn a_run_refuses_the_workers_that_do_not_fit() {
    let dir = planned(PAPER_CELL);
    // Two jobs at once need about 86 MiB (the program's part once); one fits in 80.
    let out = run(dir.path(), "80", "2");
    refused_saying(
        &out,
        &[
            "error: --workers 2 runs 2 job(s) at once, which need about 86 MiB",
            "one job needs about 58 MiB",
            "80 MiB are available (TURFSIM_MEM_AVAILABLE_MIB, a test hook)",
            "Run fewer workers (--workers 1 fits)",
            "pass --ignore-memory",
        ],
    );
    // Nothing ran.
    let s = Store::open_existing(&dir.path().join(DB)).unwrap();
    let st = s.status().unwrap();
    assert_eq!(st.count(JobState::Pending), 2);
}

#[test]
fn a_run_that_fits_runs() {
    // 8 tubes of 16 elements that only relax: a second.
    let tiny = PhysicsCampaign {
        name: "mem_tiny",
        densities: "[50]",
        relax_time_us: "0.002",
        compress_speed: None,
        every_steps: 1000,
        wants: r#"["table1"]"#,
    };
    let dir = planned(&tiny.toml());
    // --workers 4 on one tiny job: it fits in 100 MiB.
    let out = run(dir.path(), "100", "4");
    assert!(out.status.success(), "{}", text(&out.stderr));
    assert!(
        text(&out.stdout).contains("this run: 1 done"),
        "{}",
        text(&out.stdout)
    );
}
