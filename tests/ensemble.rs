//! Adaptive ensembles through the binary (fake executor): points grow realizations until
//! their intervals meet the target or the maximum, and the realizations each point ends
//! with, the results and the report are the same for 1 or 3 workers and after a kill -9.

use std::path::{Path, PathBuf};
use std::process::{Command, Output, Stdio};
use std::time::{Duration, Instant};

use turfsim::campaign::Store;

const TEXT: &str = r#"
[campaign]
name = "ens"

[grid]
seed_density_per_um2 = [50, 100]
cone_angle = ["pi/3"]

[ensemble]
target = { sigma_b = 0.1 }
min = 3
max = 12
batch = 3

[turf]
n_tubes = 8
elements_per_tube = 6
element_length_um = 0.1
walk_step_um = 1.0

[model]
time_step_us = 0.001

[relax]
time_us = 0.3

[compress]
speed_um_per_us = 1.0

[checkpoint]
every_steps = 24
keep = 2

[report]
wants = ["sigma_b"]
"#;

struct Camp {
    dir: tempfile::TempDir,
    ledger: PathBuf,
}

fn cmd(c: &Camp, args: &[&str]) -> Command {
    let mut k = Command::new(env!("CARGO_BIN_EXE_turfsim"));
    k.arg("campaign").args(args).arg("--db").arg(&c.ledger);
    k.env("TURFSIM_EXECUTOR", "fake")
        .env_remove("TURFSIM_FAKE_STEP_SLEEP_US")
        .env_remove("TURFSIM_CKPT_PAUSE_MS");
    k
}

fn ok(out: Output) -> Output {
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    out
}

fn camp() -> Camp {
    let dir = tempfile::tempdir().unwrap();
    let file = dir.path().join("ens.toml");
    std::fs::write(&file, TEXT).unwrap();
    let c = Camp {
        ledger: dir.path().join("run").join("ledger.sqlite"),
        dir,
    };
    ok(cmd(&c, &["plan"]).arg(&file).output().unwrap());
    c
}

/// (active job ids with their final hashes, sorted; report.md).
fn outcome(c: &Camp) -> (Vec<(String, String, String)>, String) {
    let s = Store::open_existing(&c.ledger).unwrap();
    let mut jobs: Vec<(String, String, String)> = s
        .campaign_jobs("ens")
        .unwrap()
        .into_iter()
        .map(|(id, p, state, h)| {
            (
                format!("{}/{}", p.seed_density_per_um2, p.realization),
                id,
                format!("{state} {}", h.unwrap_or_default()),
            )
        })
        .collect();
    jobs.sort();
    let out = c.dir.path().join("report");
    ok(cmd(c, &["report"]).arg("--out").arg(&out).output().unwrap());
    (
        jobs,
        std::fs::read_to_string(out.join("report.md")).unwrap(),
    )
}

fn realizations(jobs: &[(String, String, String)], density: &str) -> usize {
    jobs.iter()
        .filter(|(k, ..)| k.starts_with(&format!("{density}/")))
        .count()
}

#[test]
fn points_grow_to_their_target_the_same_for_any_worker_count_and_after_a_kill() {
    let one = camp();
    ok(cmd(&one, &["run", "--workers", "1"]).output().unwrap());
    let (jobs, report) = outcome(&one);
    assert!(
        jobs.iter().all(|(_, _, s)| s.starts_with("done ")),
        "{jobs:?}"
    );
    let (a, b) = (realizations(&jobs, "50"), realizations(&jobs, "100"));
    assert!(a > 3 || b > 3, "no point grew: {a}, {b}");
    assert!(a <= 12 && b <= 12 && a % 3 == 0 && b % 3 == 0, "{a}, {b}");
    assert!(report.contains("## Adaptive ensembles"), "{report}");
    let status = ok(cmd(&one, &["status"]).output().unwrap());
    let text = String::from_utf8_lossy(&status.stdout);
    assert!(
        text.contains("converged") || text.contains("max reached"),
        "{text}"
    );
    let json = ok(cmd(&one, &["status", "--json"]).output().unwrap());
    let v: serde_json::Value = serde_json::from_slice(&json.stdout).unwrap();
    assert_eq!(v["ensembles"].as_array().unwrap().len(), 2);

    let three = camp();
    ok(cmd(&three, &["run", "--workers", "3"]).output().unwrap());
    assert_eq!(outcome(&three), (jobs.clone(), report.clone()), "3 workers");

    // kill -9 in the middle, then resume.
    let killed = camp();
    let mut ch = cmd(&killed, &["run", "--workers", "2", "--lease-secs", "1"])
        .env("TURFSIM_FAKE_STEP_SLEEP_US", "300")
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .spawn()
        .unwrap();
    let t0 = Instant::now();
    loop {
        let n = Store::open_existing(&killed.ledger)
            .unwrap()
            .status()
            .unwrap()
            .jobs["done"];
        if n >= 4 {
            break;
        }
        assert!(
            ch.try_wait().unwrap().is_none(),
            "run ended before the kill"
        );
        assert!(t0.elapsed() < Duration::from_secs(120));
        std::thread::sleep(Duration::from_millis(20));
    }
    ch.kill().unwrap();
    ch.wait().unwrap();
    ok(cmd(&killed, &["resume", "--lease-secs", "1"])
        .output()
        .unwrap());
    assert_eq!(outcome(&killed), (jobs, report), "after kill -9 and resume");
}

#[test]
fn a_replan_with_a_looser_target_keeps_only_the_realizations_it_needs() {
    let c = camp();
    ok(cmd(&c, &["run"]).output().unwrap());
    let (before, _) = outcome(&c);
    let loose = TEXT.replace("sigma_b = 0.1", "sigma_b = 0.9");
    let file = c.dir.path().join("ens.toml");
    std::fs::write(&file, loose).unwrap();
    ok(cmd(&c, &["plan"]).arg(&file).output().unwrap());
    let (after, report) = outcome(&c);
    // At +-90 % the first 3 realizations of each point suffice; the others stay in the
    // ledger, inactive, and come back if the target is tightened again.
    assert_eq!(realizations(&after, "50"), 3, "{after:?}");
    assert_eq!(realizations(&after, "100"), 3);
    assert!(after.iter().all(|j| before.contains(j)));
    assert!(report.contains("| converged |"), "{report}");
    std::fs::write(&file, TEXT).unwrap();
    ok(cmd(&c, &["plan"]).arg(&file).output().unwrap());
    assert_eq!(
        outcome(&c).0,
        before,
        "tightened again: the same realizations, all done"
    );
    let _ = Path::new(".");
}
