//! Adaptive ensembles through the binary (fake executor): points grow realizations until
//! their intervals meet the target or the maximum, and the realizations each point ends
//! with, the results and the report are the same for 1 or 3 workers and after a kill -9.

use std::path::Path;
use std::process::Stdio;
use std::time::{Duration, Instant};

use turfsim::campaign::Store;

mod common;
use common::{Camp, FakeCampaign, ok};

/// The campaign: two points growing to sigma_b within 10 % (3 to 12 realizations, 3 at a
/// time).
fn text() -> String {
    FakeCampaign {
        name: "ens",
        densities: "[50, 100]",
        sampling: "\n[ensemble]\ntarget = { sigma_b = 0.1 }\nmin = 3\nmax = 12\nbatch = 3",
        keep: 2,
        ..Default::default()
    }
    .toml()
}

fn camp() -> Camp {
    Camp::planned("ens.toml", &text())
}

/// (active job ids with their final hashes, sorted; report.md).
fn outcome(c: &Camp) -> (Vec<(String, String, String)>, String) {
    let s = Store::open_existing(&c.ledger).unwrap();
    let mut jobs: Vec<(String, String, String)> = s
        .campaign_jobs("ens")
        .unwrap()
        .into_iter()
        .map(|j| {
            (
                format!("{}/{}", j.params.seed_density_per_um2, j.params.realization),
                j.id,
                format!("{} {}", j.state, j.final_hash.unwrap_or_default()),
            )
        })
        .collect();
    jobs.sort();
    let out = c.dir.path().join("report");
    ok(c.cmd(&["report"]).arg("--out").arg(&out).output().unwrap());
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
    let out = ok(one.cmd(&["run", "--workers", "1"]).output().unwrap());
    // Issue 30, item 9: the progress line read "jobs 6/2 done" as the points grew.
    let lines = String::from_utf8_lossy(&out.stdout).into_owned();
    let mut seen = 0;
    for l in lines.lines() {
        if let Some(rest) = l.split("jobs ").nth(1)
            && let Some((d, t)) = rest.split(' ').next().and_then(|x| x.split_once('/'))
            && let (Ok(d), Ok(t)) = (d.parse::<u64>(), t.trim_end_matches(';').parse::<u64>())
        {
            assert!(d <= t, "{l}");
            seen += 1;
        }
    }
    assert!(seen > 0, "no progress line: {lines}");
    let (jobs, report) = outcome(&one);
    assert!(
        jobs.iter().all(|(_, _, s)| s.starts_with("done ")),
        "{jobs:?}"
    );
    let (a, b) = (realizations(&jobs, "50"), realizations(&jobs, "100"));
    assert!(a > 3 || b > 3, "no point grew: {a}, {b}");
    assert!(a <= 12 && b <= 12 && a % 3 == 0 && b % 3 == 0, "{a}, {b}");
    assert!(report.contains("## Adaptive ensembles"), "{report}");
    let status = ok(one.cmd(&["status"]).output().unwrap());
    let text = String::from_utf8_lossy(&status.stdout);
    assert!(
        text.contains("converged") || text.contains("max reached"),
        "{text}"
    );
    let json = ok(one.cmd(&["status", "--json"]).output().unwrap());
    let v: serde_json::Value = serde_json::from_slice(&json.stdout).unwrap();
    assert_eq!(v["ensembles"].as_array().unwrap().len(), 2);

    let three = camp();
    ok(three.cmd(&["run", "--workers", "3"]).output().unwrap());
    assert_eq!(outcome(&three), (jobs.clone(), report.clone()), "3 workers");

    // kill -9 in the middle, then resume.
    let killed = camp();
    let mut ch = killed
        .cmd(&["run", "--workers", "2", "--lease-secs", "1"])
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
    ok(killed
        .cmd(&["resume", "--lease-secs", "1"])
        .output()
        .unwrap());
    assert_eq!(outcome(&killed), (jobs, report), "after kill -9 and resume");
}

#[test]
fn a_replan_with_a_looser_target_keeps_only_the_realizations_it_needs() {
    let c = camp();
    ok(c.cmd(&["run"]).output().unwrap());
    let (before, _) = outcome(&c);
    let file = c.dir.path().join("ens.toml");
    // The same file again: the realizations grown past the plan's first 3 per point are
    // the file's, not retired (the plan's listing once called them retired, and settling
    // then made them active again).
    assert!(before.len() > 6, "the points grew: {before:?}");
    for dry in [true, false] {
        let args: &[&str] = if dry {
            &["plan", "--dry-run"]
        } else {
            &["plan"]
        };
        let out = ok(c.cmd(args).arg(&file).output().unwrap());
        let out = String::from_utf8_lossy(&out.stdout);
        assert!(out.contains("; 0 retired"), "{out}");
        assert!(!out.contains("  retired "), "{out}");
    }
    assert_eq!(outcome(&c).0, before, "re-planned: the same realizations");
    let loose = text().replace("sigma_b = 0.1", "sigma_b = 0.9");
    std::fs::write(&file, loose).unwrap();
    ok(c.cmd(&["plan"]).arg(&file).output().unwrap());
    let (after, report) = outcome(&c);
    // At +-90 % the first 3 realizations of each point suffice; the others stay in the
    // ledger, inactive, and come back if the target is tightened again.
    assert_eq!(realizations(&after, "50"), 3, "{after:?}");
    assert_eq!(realizations(&after, "100"), 3);
    assert!(after.iter().all(|j| before.contains(j)));
    assert!(report.contains("| converged |"), "{report}");
    std::fs::write(&file, text()).unwrap();
    ok(c.cmd(&["plan"]).arg(&file).output().unwrap());
    assert_eq!(
        outcome(&c).0,
        before,
        "tightened again: the same realizations, all done"
    );
    let _ = Path::new(".");
}

#[test]
fn a_failed_realization_counts_without_a_value_and_its_point_goes_on() {
    // Realization 1 of every point fails in its relaxation, as a turf that blows up does at
    // every attempt. Its point must not wait for it: the rule counts it as a realization
    // without a value, evaluates at k = 3 with 2 values, and grows or stops from there.
    let c = camp();
    let run = c
        .cmd(&["run", "--workers", "1"])
        .env("TURFSIM_FAKE_FAIL", "relax@5")
        .env("TURFSIM_FAKE_FAIL_REALIZATION", "1")
        .output()
        .unwrap();
    assert!(!run.status.success(), "the failed jobs make the run fail");
    let json = ok(c.cmd(&["status", "--json"]).output().unwrap());
    let v: serde_json::Value = serde_json::from_slice(&json.stdout).unwrap();
    assert_eq!(v["jobs"]["failed"], 2, "{v}");
    let points = v["ensembles"].as_array().unwrap();
    assert_eq!(points.len(), 2);
    for p in points {
        let d = &p["decision"];
        assert_eq!(p["failed"], 1, "{p}");
        assert!(d["evaluated_at"].as_u64().unwrap() >= 3, "{p}");
        assert_ne!(d["status"], "waiting", "{p}");
        // The failed realization has no value: one fewer than the realizations evaluated.
        let w = &d["widths"][0];
        assert_eq!(
            w["n"].as_u64().unwrap() + 1,
            d["evaluated_at"].as_u64().unwrap(),
            "{p}"
        );
    }
    let text =
        String::from_utf8_lossy(&ok(c.cmd(&["status"]).output().unwrap()).stdout).to_string();
    assert!(text.contains(", 1 failed (max"), "{text}");
    // Every point has stopped, its failed realization included: nothing is left to run
    // (the total once counted each failed realization as one still to compute).
    assert!(text.contains("projected: nothing left to run"), "{text}");
}

/// Issue 30, item 1: a full disk (ENOSPC) during a checkpoint write failed the job for good
/// like a physics failure, and its point then counted it as a realization without a value
/// and settled "undefined" early. A fault of the machine is retried, then left pending (the
/// run says what to fix), never counted by the ensemble rule; a transient one (EIO, EACCES)
/// is retried to success; `resume` ends at the reference's hashes and report.
#[test]
fn a_fault_of_the_machine_is_retried_never_counted_and_resumed_to_the_reference() {
    // One point, 3 to 6 realizations (the test's time is the runs').
    let text = FakeCampaign {
        name: "ens",
        sampling: "\n[ensemble]\ntarget = { sigma_b = 0.1 }\nmin = 3\nmax = 6\nbatch = 3",
        keep: 2,
        ..Default::default()
    }
    .toml();
    let camp = || Camp::planned("ens.toml", &text);
    let reference = camp();
    ok(reference.cmd(&["run"]).output().unwrap());
    let want = outcome(&reference);

    let c = camp();
    // The 5th, 6th and 7th file writes of the process fail: the first job's three tries.
    let out = c
        .cmd(&["run"])
        .env("TURFSIM_FAULT_WRITES", "enospc@5,enospc@6,enospc@7")
        .env("TURFSIM_FAULT_BACKOFF_MS", "10")
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        !out.status.success(),
        "a run with a stopped job must fail: {err}"
    );
    assert!(err.contains("the disk is full"), "{err}");
    assert!(err.contains("fault of the machine"), "{err}");
    assert!(
        err.contains("resume"),
        "the message must say how to go on: {err}"
    );
    let s = Store::open_existing(&c.ledger).unwrap();
    let st = s.status().unwrap();
    assert_eq!(st.jobs["failed"], 0, "a fault is not a result: {err}");
    assert!(st.jobs["pending"] >= 1, "{:?}", st.jobs);
    assert_eq!(st.faulted.len(), 1, "{:?}", st.faulted);
    assert!(
        st.faulted[0].error.contains("the disk is full"),
        "{:?}",
        st.faulted
    );
    let text = ok(c.cmd(&["status"]).output().unwrap());
    assert!(
        String::from_utf8_lossy(&text.stdout).contains("stopped by a fault of the machine"),
        "{}",
        String::from_utf8_lossy(&text.stdout)
    );
    for p in s.ensemble_points().unwrap() {
        assert_ne!(
            p.decision.status.name(),
            "undefined",
            "a faulted job was counted as a realization: {p:?}"
        );
        assert_eq!(p.failed, 0);
    }
    drop(s);
    // A transient fault (no permission once, then an I/O error once) is retried at once.
    let out = ok(c
        .cmd(&["resume"])
        .env("TURFSIM_FAULT_WRITES", "eacces@2,eio@9")
        .env("TURFSIM_FAULT_BACKOFF_MS", "10")
        .output()
        .unwrap());
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(err.matches("retrying").count(), 2, "{err}");
    assert_eq!(outcome(&c), want, "after the faults and resume");
}
