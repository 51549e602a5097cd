//! Campaign engine through the binary: kill -9 at several points (inside a checkpoint write
//! too) then resume gives the bits of an uninterrupted run; damaged checkpoints are skipped
//! with a message; two `campaign run` processes never run a job twice; failures are reported.
//! All with the fake executor (`TURFSIM_EXECUTOR=fake`).

use std::path::{Path, PathBuf};
use std::process::{Child, Command, Output, Stdio};

use turfsim::campaign::Store;
use turfsim::campaign::store::{CheckpointRow, JobState};
use turfsim::sim::StageKind;

mod common;
use common::{Camp, FakeCampaign, fake_reference, final_hashes, ok, wait_for};

fn campaign_text(densities: &str, angles: &str, keep: u32) -> String {
    FakeCampaign {
        name: "k",
        densities,
        angles,
        keep,
        ..Default::default()
    }
    .toml()
}

fn spawn_run(c: &Camp, args: &[&str], env: &[(&str, &str)]) -> Child {
    let mut k = c.cmd(&["run", "--lease-secs", "1"]);
    k.args(args).stdout(Stdio::null()).stderr(Stdio::piped());
    for (a, b) in env {
        k.env(a, b);
    }
    k.spawn().unwrap()
}

fn finish(c: &Camp, verb: &str, args: &[&str]) -> Output {
    let lease: &[&str] = if matches!(verb, "run" | "resume") {
        &["--lease-secs", "1"]
    } else {
        &[]
    };
    let out = c.cmd(&[verb]).args(lease).args(args).output().unwrap();
    assert!(
        out.status.success(),
        "{verb} failed: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    out
}

fn checkpoints(c: &Camp) -> Vec<(String, CheckpointRow)> {
    let s = Store::open_existing(&c.ledger).unwrap();
    let mut all = Vec::new();
    for j in s.job_summaries().unwrap() {
        for r in s.checkpoints(&j.id).unwrap() {
            all.push((j.id.clone(), r));
        }
    }
    all
}

fn tmp_files(c: &Camp) -> Vec<PathBuf> {
    let jobs = c.ledger.parent().unwrap().join("jobs");
    let mut v = Vec::new();
    for d in std::fs::read_dir(jobs).into_iter().flatten().flatten() {
        for f in std::fs::read_dir(d.path()).into_iter().flatten().flatten() {
            if f.file_name().to_string_lossy().contains(".tmp-") {
                v.push(f.path());
            }
        }
    }
    v
}

/// The campaign folder's report folder (`<ledger folder>/report`).
fn report_dir(c: &Camp) -> PathBuf {
    c.ledger.parent().unwrap().join("report")
}

/// `campaign report --out` [`report_dir`], its output whatever the exit status.
fn report(c: &Camp) -> Output {
    c.cmd(&["report"])
        .arg("--out")
        .arg(report_dir(c))
        .output()
        .unwrap()
}

/// `campaign report`, which must succeed.
fn report_ok(c: &Camp) -> Output {
    let out = report(c);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    out
}

fn kill9(mut child: Child) -> String {
    child.kill().unwrap(); // SIGKILL on Unix
    let out = child.wait_with_output().unwrap();
    String::from_utf8_lossy(&out.stderr).into_owned()
}

#[test]
fn kill9_at_several_points_then_resume_gives_identical_bits() {
    let text = campaign_text("[50, 100]", "[\"pi/3\"]", 3);
    let want = fake_reference(&text);
    let c = Camp::planned("c.toml", &text);
    let slow = [("TURFSIM_FAKE_STEP_SLEEP_US", "1500")];

    // 1. Mid-relax, after a few checkpoints.
    let mut ch = spawn_run(&c, &[], &slow);
    wait_for(&mut ch, "3 relax checkpoints", || {
        checkpoints(&c)
            .iter()
            .filter(|(_, r)| r.stage == StageKind::Relax)
            .count()
            >= 3
    });
    kill9(ch);

    // 2. Inside a checkpoint write: the temporary file exists, the rename has not happened.
    let mut ch = spawn_run(
        &c,
        &["--workers", "2"],
        &[slow[0], ("TURFSIM_CKPT_PAUSE_MS", "5000")],
    );
    wait_for(&mut ch, "a checkpoint write in progress", || {
        !tmp_files(&c).is_empty()
    });
    kill9(ch);
    let orphans = tmp_files(&c);
    assert!(!orphans.is_empty(), "the kill left a temporary file");

    // 3. Mid-compression (stage boundary crossed), with another thread count.
    let mut ch = spawn_run(&c, &["--threads", "2"], &slow);
    wait_for(&mut ch, "a compress checkpoint", || {
        checkpoints(&c)
            .iter()
            .any(|(_, r)| r.stage == StageKind::Compress && !r.stage_done)
    });
    let err3 = kill9(ch);

    // Resume with two workers and two threads each; leases of the dead run expire first.
    let out = finish(&c, "resume", &["--workers", "2", "--threads", "2"]);
    let err = format!("{err3}{}", String::from_utf8_lossy(&out.stderr));
    assert!(err.contains("removed orphaned temporary file"), "{err}");
    assert!(err.contains("taking the job over"), "{err}");
    for o in &orphans {
        assert!(!o.exists(), "orphan {} still there", o.display());
    }
    assert!(tmp_files(&c).is_empty());
    assert_eq!(
        final_hashes(&c.ledger),
        want,
        "interrupted + resumed must equal uninterrupted"
    );
    // Every checkpoint recorded verifies against its file.
    for (_, r) in checkpoints(&c) {
        let p = c.ledger.parent().unwrap().join(&r.path);
        assert_eq!(turfsim::campaign::ckpt::file_blake3(&p).unwrap(), r.blake3);
    }
}

#[test]
fn truncated_bitflipped_and_missing_checkpoints_are_skipped_with_a_message() {
    let text = campaign_text("[50]", "[\"pi/3\"]", 5);
    let want = fake_reference(&text);
    let c = Camp::planned("c.toml", &text);
    let mut ch = spawn_run(&c, &[], &[("TURFSIM_FAKE_STEP_SLEEP_US", "1500")]);
    wait_for(&mut ch, "5 relax checkpoints", || {
        checkpoints(&c)
            .iter()
            .filter(|(_, r)| r.stage == StageKind::Relax)
            .count()
            >= 5
    });
    kill9(ch);
    let rows: Vec<CheckpointRow> = checkpoints(&c).into_iter().map(|(_, r)| r).collect();
    assert!(rows.len() >= 4);
    let root = c.ledger.parent().unwrap();
    let (newest, second, third, fourth) = (&rows[0], &rows[1], &rows[2], &rows[3]);
    let p0 = root.join(&newest.path);
    let len = std::fs::metadata(&p0).unwrap().len();
    std::fs::OpenOptions::new()
        .write(true)
        .open(&p0)
        .unwrap()
        .set_len(len / 2)
        .unwrap();
    let p1 = root.join(&second.path);
    let mut b = std::fs::read(&p1).unwrap();
    let i = b.len() / 3;
    b[i] ^= 0x10;
    std::fs::write(&p1, b).unwrap();
    let p2 = root.join(&third.path);
    std::fs::remove_file(&p2).unwrap();

    let out = finish(&c, "resume", &[]);
    let err = String::from_utf8_lossy(&out.stderr);
    for (p, why) in [
        (&p0, "blake3 mismatch"),
        (&p1, "blake3 mismatch"),
        (&p2, "file is missing"),
    ] {
        let line = err
            .lines()
            .find(|l| l.contains(&*p.display().to_string()))
            .unwrap_or_else(|| panic!("no message names {}:\n{err}", p.display()));
        assert!(line.contains(why), "{line}");
        assert!(
            line.contains("falling back to the previous checkpoint"),
            "{line}"
        );
    }
    let out = String::from_utf8_lossy(&out.stdout);
    assert!(
        out.contains(&format!("resuming from relax step {}", fourth.step)),
        "should resume from the fourth newest: {out}"
    );
    assert_eq!(final_hashes(&c.ledger), want);
}

#[test]
fn two_processes_never_run_a_job_twice() {
    let text = campaign_text("[25, 50, 100]", "[\"pi/3\", \"pi/4\"]", 3);
    let want = fake_reference(&text);
    let c = Camp::planned("c.toml", &text);
    let env = [("TURFSIM_FAKE_STEP_SLEEP_US", "300")];
    let a = spawn_run(&c, &["--workers", "2"], &env);
    let b = spawn_run(&c, &["--workers", "2"], &env);
    for ch in [a, b] {
        let out = ch.wait_with_output().unwrap();
        assert!(
            out.status.success(),
            "{}",
            String::from_utf8_lossy(&out.stderr)
        );
    }
    let s = Store::open_existing(&c.ledger).unwrap();
    let jobs = s.job_summaries().unwrap();
    assert_eq!(jobs.len(), 6);
    for j in &jobs {
        assert_eq!(j.state, JobState::Done);
        assert_eq!(j.attempt, 1, "job {} was claimed {} times", j.id, j.attempt);
    }
    assert_eq!(final_hashes(&c.ledger), want);
}

#[test]
fn a_failing_job_is_reported_and_can_be_retried() {
    let text = campaign_text("[50]", "[\"pi/3\"]", 3);
    let want = fake_reference(&text);
    let c = Camp::planned("c.toml", &text);
    let out = c
        .cmd(&["run"])
        .env("TURFSIM_FAKE_FAIL", "relax@45")
        .output()
        .unwrap();
    assert!(!out.status.success());
    let st = c.cmd(&["status", "--json"]).output().unwrap();
    assert!(st.status.success());
    let v: serde_json::Value = serde_json::from_slice(&st.stdout).unwrap();
    assert_eq!(v["jobs"]["failed"], 1);
    assert_eq!(v["failed"][0]["stage"], "relax");
    let e = v["failed"][0]["error"].as_str().unwrap();
    assert!(
        e.contains("relax at step 45") && e.contains("injected failure"),
        "{e}"
    );
    let relax = v["stages"]
        .as_array()
        .unwrap()
        .iter()
        .find(|s| s["stage"] == "relax")
        .unwrap();
    assert_eq!(relax["failed"], 1);
    assert_eq!(v["stages"][0]["done"], 1, "generate finished");
    let text_status = c.cmd(&["status"]).output().unwrap();
    assert!(String::from_utf8_lossy(&text_status.stdout).contains("injected failure"));
    // Not retried by default; retried (from its checkpoints) on request.
    finish(&c, "resume", &[]);
    assert_eq!(
        Store::open_existing(&c.ledger)
            .unwrap()
            .status()
            .unwrap()
            .jobs["failed"],
        1
    );
    finish(&c, "run", &["--retry-failed"]);
    assert_eq!(final_hashes(&c.ledger), want);
}

#[test]
fn dry_run_writes_nothing_and_run_refuses_without_a_plan_or_with_an_unknown_executor() {
    let dir = tempfile::tempdir().unwrap();
    let file = dir.path().join("c.toml");
    std::fs::write(&file, campaign_text("[50]", "[\"pi/3\"]", 3)).unwrap();
    let ledger = dir.path().join("x").join("ledger.sqlite");
    let out = Command::new(env!("CARGO_BIN_EXE_turfsim"))
        .args(["campaign", "plan", "--dry-run"])
        .arg(&file)
        .arg("--db")
        .arg(&ledger)
        .output()
        .unwrap();
    assert!(out.status.success());
    let s = String::from_utf8_lossy(&out.stdout);
    assert!(
        s.contains("1 new")
            && s.contains("generate -> relax -> compress(to strain 0.11) -> analyse"),
        "{s}"
    );
    assert!(!Path::new(&ledger).exists());
    let out = Command::new(env!("CARGO_BIN_EXE_turfsim"))
        .args(["campaign", "run", "--db"])
        .arg(&ledger)
        .env_remove("TURFSIM_EXECUTOR")
        .output()
        .unwrap();
    assert!(!out.status.success());
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("campaign plan"), "{err}");
    let out = Command::new(env!("CARGO_BIN_EXE_turfsim"))
        .args(["campaign", "run", "--db"])
        .arg(&ledger)
        .env("TURFSIM_EXECUTOR", "bogus")
        .output()
        .unwrap();
    assert!(!out.status.success());
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("unknown executor"), "{err}");
}

/// Issue 13, item 4: out-of-range option values are refused with a message naming the
/// option (`--lease-secs 1e20` panicked converting to a Duration, rc 101; `--workers 10000`
/// spent 91 s on a finished campaign).
#[test]
fn out_of_range_run_options_are_refused_not_panicked_on() {
    let dir = tempfile::tempdir().unwrap();
    let file = dir.path().join("c.toml");
    std::fs::write(&file, campaign_text("[50]", "[\"pi/3\"]", 3)).unwrap();
    let ledger = dir.path().join("ledger.sqlite");
    let out = Command::new(env!("CARGO_BIN_EXE_turfsim"))
        .args(["campaign", "plan"])
        .arg(&file)
        .arg("--db")
        .arg(&ledger)
        .output()
        .unwrap();
    assert!(out.status.success());
    for (args, named) in [
        (vec!["--lease-secs", "1e20"], "--lease-secs"),
        (vec!["--lease-secs", "nan"], "--lease-secs"),
        (vec!["--workers", "10000"], "--workers"),
        (vec!["--threads", "100000"], "--threads"),
    ] {
        let out = Command::new(env!("CARGO_BIN_EXE_turfsim"))
            .args(["campaign", "run", "--db"])
            .arg(&ledger)
            .args(&args)
            .env("TURFSIM_EXECUTOR", "fake")
            .output()
            .unwrap();
        let err = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(1), "{args:?}: {err}");
        assert!(
            err.contains(named) && !err.contains("panicked"),
            "{args:?}: {err}"
        );
    }
}

/// `turfsim campaign ARGS FILE --db LEDGER` with the fake executor, run to completion.
fn campaign_cmd(args: &[&str], file: &Path, ledger: &Path) -> Output {
    Command::new(env!("CARGO_BIN_EXE_turfsim"))
        .args(["campaign"])
        .args(args)
        .arg(file)
        .arg("--db")
        .arg(ledger)
        .env("TURFSIM_EXECUTOR", "fake")
        .output()
        .unwrap()
}

/// Issue 13, item 2: a campaign file edited after `plan` is noticed by every command that
/// reads it (status, run, report exited 0 and answered with the old grid); a comment-only
/// edit is not a change; planning again clears it.
#[test]
fn a_campaign_file_edited_after_plan_is_refused_until_planned_again() {
    let dir = tempfile::tempdir().unwrap();
    let file = dir.path().join("c.toml");
    let ledger = dir.path().join("ledger.sqlite");
    std::fs::write(&file, campaign_text("[50, 100]", "[\"pi/3\"]", 3)).unwrap();
    let cmd = |args: &[&str]| campaign_cmd(args, &file, &ledger);
    assert!(cmd(&["plan"]).status.success());
    // A comment changes the bytes, not the jobs.
    let text = format!("# a note\n{}", campaign_text("[50, 100]", "[\"pi/3\"]", 3));
    std::fs::write(&file, text).unwrap();
    assert!(
        cmd(&["status"]).status.success(),
        "a comment is not a change"
    );
    // A changed grid is.
    std::fs::write(&file, campaign_text("[50, 75]", "[\"pi/3\"]", 3)).unwrap();
    for sub in ["status", "run", "report"] {
        let out = cmd(&[sub]);
        let err = String::from_utf8_lossy(&out.stderr);
        assert!(!out.status.success(), "{sub} accepted an edited file");
        assert!(
            err.contains("no longer matches the plan")
                && err.contains("1 job(s) the plan does not have")
                && err.contains("campaign plan"),
            "{sub}: {err}"
        );
    }
    assert!(cmd(&["plan"]).status.success());
    assert!(cmd(&["status"]).status.success(), "planned again");
}

/// A ledger planned by a binary of another model (model 4's ledgers after the move to
/// model 5, docs/determinism.md) is refused with that reason, not as an edited file, by
/// status and run, and reported read-only with its model named; planning again plans this
/// model's jobs.
#[test]
fn a_ledger_planned_under_another_model_is_refused_with_that_reason() {
    let dir = tempfile::tempdir().unwrap();
    let file = dir.path().join("c.toml");
    let ledger = dir.path().join("ledger.sqlite");
    std::fs::write(&file, campaign_text("[50]", "[\"pi/3\"]", 3)).unwrap();
    let cmd = |args: &[&str]| campaign_cmd(args, &file, &ledger);
    assert!(cmd(&["plan"]).status.success());
    // What an older binary would have written: the same jobs under another model version
    // (and so other ids).
    let ours = turfsim::campaign::identity::MODEL_VERSION;
    {
        let conn = rusqlite::Connection::open(&ledger).unwrap();
        // Every table naming the jobs is rewritten, so the references hold again at the end.
        conn.execute_batch("PRAGMA foreign_keys = OFF").unwrap();
        let n = conn
            .execute(
                "UPDATE jobs SET canonical = replace(canonical, ?1, 'turfsim-model/0'),
                                 id = 'old' || id",
                [ours],
            )
            .unwrap();
        assert!(n > 0);
        for table in ["campaign_jobs", "job_stages"] {
            conn.execute(&format!("UPDATE {table} SET job_id = 'old' || job_id"), [])
                .unwrap();
        }
    }
    // Reporting it is allowed since issue 27, read-only and labelled with its model.
    let out_dir = dir.path().join("report");
    let out = cmd(&["report", "--out", out_dir.to_str().unwrap()]);
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(out.status.success(), "report: {err}");
    assert!(
        err.contains("turfsim-model/0") && err.contains("read-only"),
        "report: {err}"
    );
    let md = std::fs::read_to_string(out_dir.join("report.md")).unwrap();
    assert!(
        md.contains("model version of the ledger's jobs: turfsim-model/0"),
        "{md}"
    );
    for sub in ["status", "run"] {
        let out = cmd(&[sub]);
        let err = String::from_utf8_lossy(&out.stderr);
        assert!(!out.status.success(), "{sub} accepted another model's plan");
        assert!(
            err.contains("turfsim-model/0")
                && err.contains(ours)
                && err.contains("campaign plan")
                && !err.contains("edited after"),
            "{sub}: {err}"
        );
    }
    let out = cmd(&["plan"]);
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(out.status.success(), "{err}");
    assert!(
        err.contains("turfsim-model/0") && err.contains("retired"),
        "plan says why the old jobs are retired: {err}"
    );
    assert!(cmd(&["status"]).status.success(), "planned again");
}

#[test]
fn a_run_paused_past_its_lease_gives_the_job_up_and_its_live_temporary_file_is_kept() {
    let text = campaign_text("[50]", "[\"pi/3\"]", 3);
    let want = fake_reference(&text);
    let c = Camp::planned("c.toml", &text);
    // A pauses 2 s inside each checkpoint write (after the temporary file is complete,
    // before the rename); it is stopped there, so its lease (1 s) expires.
    let mut a = c
        .cmd(&["run", "--lease-secs", "1"])
        .env("TURFSIM_FAKE_STEP_SLEEP_US", "1500")
        .env("TURFSIM_CKPT_PAUSE_MS", "2000")
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    wait_for(&mut a, "a temporary checkpoint file", || {
        !tmp_files(&c).is_empty()
    });
    let pid = a.id() as libc::pid_t;
    // SAFETY: signals to our own child process.
    assert_eq!(unsafe { libc::kill(pid, libc::SIGSTOP) }, 0);
    let live_tmp = tmp_files(&c);
    // B takes the job over once A's lease has expired, and finishes it.
    let out = finish(&c, "run", &[]);
    let err_b = String::from_utf8_lossy(&out.stderr).into_owned();
    assert!(err_b.contains("taking the job over"), "{err_b}");
    assert!(err_b.contains("kept temporary file"), "{err_b}");
    for p in &live_tmp {
        assert!(
            p.exists(),
            "B deleted A's live temporary file {}",
            p.display()
        );
    }
    assert_eq!(final_hashes(&c.ledger), want);
    assert_eq!(unsafe { libc::kill(pid, libc::SIGCONT) }, 0);
    let out = a.wait_with_output().unwrap();
    let (so, se) = (
        String::from_utf8_lossy(&out.stdout),
        String::from_utf8_lossy(&out.stderr),
    );
    assert!(out.status.success(), "A failed:\n{so}\n{se}");
    assert!(se.contains("lease lost"), "{se}");
    assert!(so.contains("0 failed, 1 given up"), "{so}");
    assert!(tmp_files(&c).is_empty(), "{:?}", tmp_files(&c));
    assert_eq!(
        final_hashes(&c.ledger),
        want,
        "A's give-up changed nothing in the ledger"
    );
}

#[test]
fn a_physics_run_on_a_ledger_of_fake_results_is_refused() {
    let text = campaign_text("[50]", "[\"pi/3\"]", 3);
    let c = Camp::planned("c.toml", &text);
    finish(&c, "run", &[]);
    let out = c
        .cmd(&["run"])
        .env_remove("TURFSIM_EXECUTOR")
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(!out.status.success(), "{err}");
    assert!(
        err.contains("holds jobs run by the `fake` executor; this run uses `physics`"),
        "{err}"
    );
    report_ok(&c);
    let md = std::fs::read_to_string(report_dir(&c).join("report.md")).unwrap();
    assert!(
        md.contains("executor: fake: not simulation results"),
        "{md}"
    );
}

#[test]
fn a_report_that_cannot_be_written_whole_leaves_the_old_one_and_otherwise_replaces_it_whole() {
    let text = campaign_text("[50]", "[\"pi/3\"]", 3);
    let c = Camp::planned("c.toml", &text);
    finish(&c, "run", &[]);
    let dir = report_dir(&c);
    report_ok(&c);
    let first: Vec<(String, Vec<u8>)> = {
        let mut v: Vec<_> = std::fs::read_dir(&dir)
            .unwrap()
            .flatten()
            .map(|e| {
                (
                    e.file_name().to_string_lossy().into_owned(),
                    std::fs::read(e.path()).unwrap(),
                )
            })
            .collect();
        v.sort();
        v
    };
    // One of the report's own names taken by a folder (the last one written in name
    // order): writing file by file in place failed there, after the other files had been
    // replaced. Now the new report is written aside and swapped in whole; the old folder,
    // holding something that is not a report file, is kept beside it.
    let last = first.last().unwrap().0.clone();
    std::fs::remove_file(dir.join(&last)).unwrap();
    std::fs::create_dir(dir.join(&last)).unwrap();
    let out = report(&c);
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(out.status.success(), "{err}");
    assert!(err.contains("it is kept as"), "{err}");
    assert!(dir.join(&last).is_file());
    let mut names: Vec<String> = std::fs::read_dir(&dir)
        .unwrap()
        .flatten()
        .map(|e| e.file_name().to_string_lossy().into_owned())
        .collect();
    names.sort();
    let want: Vec<String> = first.iter().map(|(n, _)| n.clone()).collect();
    assert_eq!(names, want);
    let parent: Vec<String> = std::fs::read_dir(dir.parent().unwrap())
        .unwrap()
        .flatten()
        .map(|e| e.file_name().to_string_lossy().into_owned())
        .filter(|n| n.starts_with("report"))
        .collect();
    assert_eq!(
        parent.len(),
        2,
        "the report and the kept old one: {parent:?}"
    );
    assert!(!parent.iter().any(|n| n.contains(".tmp-")), "{parent:?}");
}

/// Issue 30, item 4: `report --out runs` moved the live campaign folder (ledger and
/// checkpoints) aside as `runs.previous-*`. A folder that holds anything but an earlier
/// report is refused, and left as it was; an earlier report is replaced.
#[test]
fn report_out_refuses_a_folder_that_is_not_an_earlier_report() {
    let text = campaign_text("[50]", "[\"pi/3\"]", 3);
    let c = Camp::planned("c.toml", &text);
    finish(&c, "run", &[]);
    let campaign_dir = c.ledger.parent().unwrap().to_path_buf();
    let notes = c.dir.path().join("notes");
    std::fs::create_dir(&notes).unwrap();
    std::fs::write(notes.join("todo.txt"), "mine\n").unwrap();
    for (dir, said) in [
        (&campaign_dir, "it holds campaign data (jobs, ledger.sqlite"),
        (&notes, "no report.md of an earlier report"),
    ] {
        let before = std::fs::read_dir(dir.parent().unwrap()).unwrap().count();
        let out = c.cmd(&["report"]).arg("--out").arg(dir).output().unwrap();
        let err = String::from_utf8_lossy(&out.stderr);
        assert!(!out.status.success(), "{err}");
        assert!(
            err.contains(said) && err.contains("Nothing was changed"),
            "{err}"
        );
        assert_eq!(
            std::fs::read_dir(dir.parent().unwrap()).unwrap().count(),
            before,
            "nothing moved beside {}",
            dir.display()
        );
    }
    assert!(c.ledger.exists());
    assert_eq!(
        std::fs::read_to_string(notes.join("todo.txt")).unwrap(),
        "mine\n"
    );
    report_ok(&c);
    report_ok(&c);
}

/// Issue 30, item 6: a flipped byte in, or the deletion of, the analyse stage's end
/// (`3-analyse-*.ckpt`), or a flipped byte in a mid-stage compress checkpoint, went
/// unnoticed by `report`. Every checkpoint the ledger keeps is verified.
#[test]
fn report_verifies_every_checkpoint_it_keeps() {
    let text = campaign_text("[50]", "[\"pi/3\"]", 3);
    let c = Camp::planned("c.toml", &text);
    finish(&c, "run", &[]);
    report_ok(&c);
    let root = c.ledger.parent().unwrap().to_path_buf();
    let rows = checkpoints(&c);
    let analyse = rows
        .iter()
        .find(|(_, r)| r.stage == StageKind::Analyse && r.stage_done)
        .map(|(_, r)| root.join(&r.path))
        .expect("an analyse checkpoint");
    let mid = rows
        .iter()
        .find(|(_, r)| r.stage == StageKind::Compress && !r.stage_done)
        .map(|(_, r)| root.join(&r.path))
        .expect("a mid-stage compress checkpoint");
    let flip = |p: &Path| {
        let mut b = std::fs::read(p).unwrap();
        let i = b.len() / 2;
        b[i] ^= 0x10;
        std::fs::write(p, b).unwrap();
    };
    let refused = |p: &Path, said: &str| {
        let out = report(&c);
        let err = String::from_utf8_lossy(&out.stderr);
        assert!(!out.status.success(), "{} unnoticed", p.display());
        assert!(
            err.contains(&p.display().to_string())
                && err.contains(said)
                && err.contains("redo --damaged"),
            "{err}"
        );
    };
    for p in [&analyse, &mid] {
        let good = std::fs::read(p).unwrap();
        flip(p);
        refused(p, "blake3 mismatch");
        std::fs::write(p, good).unwrap();
        report_ok(&c);
    }
    std::fs::remove_file(&analyse).unwrap();
    refused(&analyse, "file is missing");
}

/// The files of the report of `c`'s campaign file (written into `<folder>/report`).
fn report_files(c: &Camp) -> Vec<(String, Vec<u8>)> {
    let out = c
        .cmd(&["report"])
        .arg(&c.file)
        .arg("--out")
        .arg(report_dir(c))
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let mut v: Vec<(String, Vec<u8>)> = std::fs::read_dir(report_dir(c))
        .unwrap()
        .flatten()
        .map(|e| {
            (
                e.file_name().to_string_lossy().into_owned(),
                std::fs::read(e.path()).unwrap(),
            )
        })
        .collect();
    v.sort();
    v
}

/// Issue 30, item 5: the same job hashes gave another report.md when the grid had been
/// extended and re-planned, or when the ledger also held another campaign that planned
/// some of the jobs first (grid-point order, bootstrap intervals, Fig. 14's job). A report
/// is a function of the jobs' results and the campaign file alone.
#[test]
fn a_report_does_not_depend_on_the_planning_history() {
    let text = |densities: &str, name: &str| {
        FakeCampaign {
            name,
            densities,
            sampling: "realizations = 2",
            relax_time_us: "0.05",
            ..Default::default()
        }
        .toml()
    };
    let full = text("[50, 25]", "g");
    // Planned at once.
    let once = Camp::planned("c.toml", &full);
    finish(&once, "run", &[]);
    let want = report_files(&once);
    // 50 planned and run first, then the grid extended by 25 and planned again.
    let extended = Camp::planned("c.toml", &text("[50]", "g"));
    finish(&extended, "run", &[]);
    std::fs::write(&extended.file, &full).unwrap();
    ok(extended
        .cmd(&["plan"])
        .arg(&extended.file)
        .output()
        .unwrap());
    finish(&extended, "run", &[]);
    // The ledger shared with another campaign that planned the 25 jobs first.
    let shared = Camp::planned("o.toml", &text("[25]", "o"));
    std::fs::write(&shared.file, &full).unwrap();
    ok(shared.cmd(&["plan"]).arg(&shared.file).output().unwrap());
    finish(&shared, "run", &[]);
    let sorted = |l: &Path| {
        let mut h = final_hashes(l);
        h.sort();
        h
    };
    assert_eq!(sorted(&once.ledger), sorted(&extended.ledger));
    assert_eq!(sorted(&once.ledger), sorted(&shared.ledger));
    for (how, c) in [("extended and re-planned", &extended), ("shared", &shared)] {
        let got = report_files(c);
        let names = |v: &[(String, Vec<u8>)]| v.iter().map(|f| f.0.clone()).collect::<Vec<_>>();
        assert_eq!(names(&got), names(&want), "{how}");
        for ((n, a), (_, b)) in want.iter().zip(&got) {
            assert!(
                a == b,
                "{how}: {n} differs:\n{}\n---\n{}",
                String::from_utf8_lossy(a),
                String::from_utf8_lossy(b)
            );
        }
    }
}

/// Issue 30, item 9: `status --db DIR` said "disk I/O error"; two first `plan`s of one
/// ledger at once failed one with "database is locked" (no busy wait).
#[test]
fn a_folder_as_ledger_is_named_and_two_first_plans_wait_for_each_other() {
    let dir = tempfile::tempdir().unwrap();
    let out = common::fake_campaign_cmd(dir.path(), &["status"])
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(!out.status.success());
    assert!(
        err.contains("is a folder, not a ledger file") && !err.contains("disk I/O"),
        "{err}"
    );
    let file = dir.path().join("c.toml");
    std::fs::write(&file, campaign_text("[50, 100]", "[\"pi/3\"]", 3)).unwrap();
    for round in 0..6 {
        let ledger = dir.path().join(format!("r{round}")).join("ledger.sqlite");
        let plans: Vec<Child> = (0..2)
            .map(|_| {
                common::fake_campaign_cmd(&ledger, &["plan", &file.display().to_string()])
                    .stdout(Stdio::null())
                    .stderr(Stdio::piped())
                    .spawn()
                    .unwrap()
            })
            .collect();
        for p in plans {
            let out = p.wait_with_output().unwrap();
            assert!(
                out.status.success(),
                "round {round}: {}",
                String::from_utf8_lossy(&out.stderr)
            );
        }
    }
}

/// Issue 30, item 10: a bounded soak (a few seconds). Many short runs of one campaign, each
/// with faults injected at random file writes (a full disk, an I/O error, no permission)
/// and about half of them killed (-9) at a random moment: no run panics, no fault is ever
/// recorded as a job's failure, and the campaign ends at the reference's hashes.
#[test]
fn soak_random_kills_and_write_faults_end_at_the_reference_hashes() {
    let text = campaign_text("[50, 100]", "[\"pi/3\"]", 2);
    let want = fake_reference(&text);
    // splitmix64, seeded: the same rounds every time.
    let mut state = 0x30_u64;
    let mut next = move |n: u64| {
        state = state.wrapping_add(0x9e37_79b9_7f4a_7c15);
        let mut z = state;
        z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
        (z ^ (z >> 31)) % n
    };
    let t0 = std::time::Instant::now();
    let (mut campaigns, mut rounds, mut kills, mut faults_seen) = (0, 0, 0, 0);
    // At least 2 campaigns, more while within 3 s, at most 4.
    while campaigns < 2 || (campaigns < 4 && t0.elapsed() < std::time::Duration::from_secs(3)) {
        campaigns += 1;
        let c = Camp::planned("c.toml", &text);
        for _ in 0..30 {
            rounds += 1;
            let faults: Vec<String> = (0..1 + next(3))
                .map(|_| {
                    let kind = ["enospc", "eio", "eacces"][next(3) as usize];
                    format!("{kind}@{}", 1 + next(12))
                })
                .collect();
            let workers = (1 + next(2)).to_string();
            let child = c
                .cmd(&["run", "--lease-secs", "1", "--workers", &workers])
                .env("TURFSIM_FAULT_WRITES", faults.join(","))
                .env("TURFSIM_FAULT_BACKOFF_MS", "5")
                .env("TURFSIM_FAKE_STEP_SLEEP_US", "40")
                .stdout(Stdio::null())
                .stderr(Stdio::piped())
                .spawn()
                .unwrap();
            let kill = next(2) == 0;
            if kill {
                std::thread::sleep(std::time::Duration::from_millis(20 + next(150)));
                let _ = Command::new("kill")
                    .args(["-9", &child.id().to_string()])
                    .status();
                kills += 1;
            }
            let out = child.wait_with_output().unwrap();
            let err = String::from_utf8_lossy(&out.stderr);
            faults_seen += err.matches("a fault of the machine").count();
            assert!(
                !err.contains("panicked"),
                "round {rounds} ({faults:?}): {err}"
            );
            let st = Store::open_existing(&c.ledger).unwrap().status().unwrap();
            assert_eq!(
                st.jobs["failed"], 0,
                "round {rounds} ({faults:?}, killed: {kill}): a fault became a result: {err}"
            );
            if st.jobs["done"] == want.len() as u64 {
                break;
            }
        }
        finish(&c, "resume", &[]);
        assert_eq!(
            final_hashes(&c.ledger),
            want,
            "campaign {campaigns} after {rounds} rounds"
        );
    }
    assert!(
        kills >= 2 && faults_seen >= 2,
        "{rounds} rounds: {kills} kills, {faults_seen} faults"
    );
}

#[test]
fn an_empty_or_damaged_ledger_is_refused_by_every_command_with_what_to_do() {
    let text = campaign_text("[50, 100]", "[\"pi/3\"]", 3);
    let c = Camp::planned("c.toml", &text);
    finish(&c, "run", &[]);
    let bytes = std::fs::read(&c.ledger).unwrap();
    let page = 4096;
    assert!(bytes.len() >= 4 * page, "ledger of {} bytes", bytes.len());
    let check = |c: &Camp, what: &str| {
        for verb in ["run", "resume", "status", "report"] {
            let out = c.cmd(&[verb]).output().unwrap();
            let err = String::from_utf8_lossy(&out.stderr);
            assert!(!out.status.success(), "{what}: {verb} exited 0: {err}");
            assert!(err.contains("is damaged"), "{what}: {verb}: {err}");
            assert!(err.contains("Nothing was changed"), "{what}: {verb}: {err}");
        }
        let out = c.cmd(&["plan"]).arg(&c.file).output().unwrap();
        assert!(!out.status.success(), "{what}: plan");
    };
    // Garbage over the pages after the first two (the header and schema stay readable).
    let mut bad = bytes.clone();
    let mut x: u32 = 12345;
    for b in &mut bad[2 * page..] {
        x = x.wrapping_mul(1_103_515_245).wrapping_add(12345);
        *b = (x >> 16) as u8;
    }
    std::fs::write(&c.ledger, &bad).unwrap();
    check(&c, "garbage pages");
    assert_eq!(std::fs::read(&c.ledger).unwrap(), bad, "left as it was");
    // Zero bytes: once turned into an empty ledger by `run` ("0 done").
    std::fs::write(&c.ledger, b"").unwrap();
    check(&c, "zero bytes");
    assert_eq!(
        std::fs::metadata(&c.ledger).unwrap().len(),
        0,
        "left as it was"
    );
}

/// A small tmpfs mounted for the test (None where this user may not mount: the test then
/// says so, and fails under `CI=true`).
struct SmallDisk(PathBuf, #[allow(dead_code)] tempfile::TempDir);

impl SmallDisk {
    fn mount(bytes: u64) -> Option<SmallDisk> {
        let d = tempfile::tempdir().unwrap();
        let p = d.path().join("disk");
        std::fs::create_dir(&p).unwrap();
        let ok = Command::new("mount")
            .args(["-t", "tmpfs", "-o", &format!("size={bytes}"), "tmpfs"])
            .arg(&p)
            .stderr(Stdio::null())
            .status()
            .is_ok_and(|s| s.success());
        ok.then_some(SmallDisk(p, d))
    }
}

impl Drop for SmallDisk {
    fn drop(&mut self) {
        let _ = Command::new("umount").arg(&self.0).status();
    }
}

/// A full disk is named as such; since issue 30 it is a fault of the machine, not the job's
/// result: the job stays pending (not failed) and `resume` finishes it once there is space.
/// On a real 4 MB tmpfs where this machine can mount one, else (no privileges) with the full
/// disk injected into the checkpoint writer (`TURFSIM_FAULT_WRITES`): never skipped.
#[test]
fn a_full_disk_is_named_as_such_and_the_job_resumes_once_there_is_space() {
    let text = campaign_text("[50]", "[\"pi/3\"]", 3);
    let want = fake_reference(&text);
    let disk = SmallDisk::mount(4 << 20);
    let (c, filler) = match &disk {
        Some(disk) => {
            let file = disk.0.join("c.toml");
            std::fs::write(&file, &text).unwrap();
            let c = Camp {
                dir: tempfile::tempdir().unwrap(),
                file,
                ledger: disk.0.join("run").join("ledger.sqlite"),
            };
            let out = c.cmd(&["plan"]).arg(&c.file).output().unwrap();
            assert!(out.status.success());
            // Fill the disk but for a few kB, then run.
            let free = {
                let o = Command::new("df")
                    .args(["-B1", "--output=avail"])
                    .arg(&disk.0)
                    .output()
                    .unwrap();
                String::from_utf8_lossy(&o.stdout)
                    .lines()
                    .nth(1)
                    .unwrap()
                    .trim()
                    .parse::<u64>()
                    .unwrap()
            };
            let filler = disk.0.join("filler");
            std::fs::write(&filler, vec![0u8; (free - 8192) as usize]).unwrap();
            (c, Some(filler))
        }
        None => {
            eprintln!(
                "NOTICE: cannot mount a tmpfs here; the full disk is injected into the checkpoint writer instead"
            );
            (Camp::planned("c.toml", &text), None)
        }
    };
    let mut run = c.cmd(&["run"]);
    run.env("TURFSIM_FAULT_BACKOFF_MS", "10");
    if filler.is_none() {
        run.env("TURFSIM_FAULT_WRITES", "enospc@3-");
    }
    let out = run.output().unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(!out.status.success(), "{err}");
    assert!(
        err.contains("the disk is full") || err.contains("is full: free some space"),
        "{err}"
    );
    assert!(
        !err.contains("18446744073709551615 ") || err.contains("the disk is full"),
        "{err}"
    );
    assert!(
        err.contains("campaign resume") || err.contains("run the command again"),
        "what to do: {err}"
    );
    // Space again. (On a real full disk the ledger's own write may be the one that fails:
    // the job is then left running under its lease, which `resume` releases.)
    if let Some(f) = &filler {
        std::fs::remove_file(f).unwrap();
    }
    let st = Store::open_existing(&c.ledger).unwrap().status().unwrap();
    assert_eq!(
        (st.jobs["failed"], st.jobs["pending"] + st.jobs["running"]),
        (0, 1),
        "a full disk is no result of the job: {err}"
    );
    // The job runs to the bits of an undisturbed run.
    finish(&c, "resume", &[]);
    assert_eq!(final_hashes(&c.ledger), want);
}

/// Issue 30, item 2: `status`, `plan --dry-run` and `run` with standard output on a full
/// device exited 101 ("failed printing to stdout"); `run` poisoned the progress lock and a
/// worker panicked. Now each ends with an error that says so, and `run` still does its jobs.
#[test]
fn a_full_standard_output_is_an_error_not_a_panic() {
    let full = Path::new("/dev/full");
    if !full.exists() {
        return common::ci::missing_dependency("full-stdout test", "this machine has no /dev/full");
    }
    let text = campaign_text("[50, 100]", "[\"pi/3\"]", 3);
    let want = fake_reference(&text);
    let c = Camp::planned("c.toml", &text);
    let to_full = |mut cmd: Command| {
        let out = cmd
            .stdout(std::fs::OpenOptions::new().write(true).open(full).unwrap())
            .output()
            .unwrap();
        let err = String::from_utf8_lossy(&out.stderr).into_owned();
        assert_eq!(out.status.code(), Some(1), "{err}");
        assert!(!err.contains("panicked"), "{err}");
        assert!(err.contains("cannot write to standard output"), "{err}");
    };
    let mut dry = c.cmd(&["plan", "--dry-run"]);
    dry.arg(&c.file);
    to_full(dry);
    to_full(c.cmd(&["status"]));
    to_full(c.cmd(&["run", "--workers", "2"]));
    assert_eq!(final_hashes(&c.ledger), want, "the run did its jobs");
    to_full(c.cmd(&["status"]));
}

/// Issue 30, item 3: `[ensemble]` and `[checkpoint]` settings edited after `plan` were
/// accepted by `run` without a word (the ledger's were used). `run` refuses before it
/// computes anything, naming each difference; `plan --dry-run` says what re-planning
/// changes; a campaign never planned in the ledger is said to be so, not "edited".
#[test]
fn edited_settings_are_named_by_plan_and_refused_by_run_before_it_computes() {
    let dir = tempfile::tempdir().unwrap();
    let file = dir.path().join("c.toml");
    let ledger = dir.path().join("ledger.sqlite");
    let base = FakeCampaign {
        name: "e",
        sampling: "\n[ensemble]\ntarget = { sigma_b = 0.1 }\nmin = 3\nmax = 12\nbatch = 3",
        ..Default::default()
    }
    .toml();
    std::fs::write(&file, &base).unwrap();
    let cmd = |args: &[&str]| campaign_cmd(args, &file, &ledger);
    assert!(cmd(&["plan"]).status.success());
    let edited = base
        .replace("max = 12", "max = 6")
        .replace("sigma_b = 0.1", "sigma_b = 0.2")
        .replace("every_steps = 24", "every_steps = 16");
    assert_ne!(edited, base);
    std::fs::write(&file, &edited).unwrap();
    let out = cmd(&["run"]);
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(!out.status.success(), "run accepted an edited file: {err}");
    for said in [
        "[ensemble] max: 12 in the plan, 6 in the file",
        "[ensemble] target: {sigma_b:0.1} in the plan, {sigma_b:0.2} in the file",
        "[checkpoint] every_steps: 24 in the plan, 16 in the file",
        "nothing was run",
    ] {
        assert!(err.contains(said), "{said:?} not in: {err}");
    }
    assert!(
        !dir.path().join("jobs").exists(),
        "run computed before refusing"
    );
    let out = cmd(&["plan", "--dry-run"]);
    let text = String::from_utf8_lossy(&out.stdout);
    assert!(out.status.success());
    assert!(
        text.contains("changed   [ensemble] max: 12 in the plan, 6 in the file")
            && text.contains("changed   [checkpoint] every_steps: 24 in the plan, 16 in the file"),
        "{text}"
    );
    assert!(cmd(&["plan"]).status.success());
    assert!(cmd(&["status"]).status.success(), "planned again");
    // Another campaign's file against this ledger: not planned there, not "edited".
    let other = dir.path().join("o.toml");
    std::fs::write(&other, edited.replace("name = \"e\"", "name = \"o\"")).unwrap();
    let out = campaign_cmd(&["run"], &other, &ledger);
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(!out.status.success());
    assert!(
        err.contains("campaign o is not planned in") && err.contains("(it holds e)"),
        "{err}"
    );
    assert!(!err.contains("edited after"), "{err}");
}

#[test]
fn a_damaged_stage_end_of_a_finished_job_is_redone_to_the_same_bits() {
    let text = campaign_text("[50, 100]", "[\"pi/3\"]", 3);
    let want = fake_reference(&text);
    let c = Camp::planned("c.toml", &text);
    finish(&c, "run", &[]);
    report_ok(&c);
    // Damage the relax stage end of the first job (a later stage end stays good: the job
    // must still be redone from before the damaged one).
    let (job, row) = checkpoints(&c)
        .into_iter()
        .find(|(_, r)| r.stage == StageKind::Relax && r.stage_done)
        .unwrap();
    let p = c.ledger.parent().unwrap().join(&row.path);
    let mut b = std::fs::read(&p).unwrap();
    let i = b.len() / 2;
    b[i] ^= 0x01;
    std::fs::write(&p, b).unwrap();
    let out = report(&c);
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(!out.status.success());
    assert!(err.contains("campaign redo --damaged"), "{err}");

    let out = finish(&c, "redo", &["--damaged"]);
    let so = String::from_utf8_lossy(&out.stdout);
    assert!(
        so.contains(&row.path) && so.contains("blake3 mismatch"),
        "{so}"
    );
    assert!(so.contains("1 job(s) queued"), "{so}");
    assert!(
        so.contains(&format!("job {}: queued; resumes from", &job[..12])),
        "{so}"
    );
    let out = finish(&c, "run", &[]);
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(!err.contains("not reproducible"), "{err}");
    assert_eq!(final_hashes(&c.ledger), want);
    report_ok(&c);
    // Nothing left to redo; a named job is redone from its last stage end at once.
    let out = finish(&c, "redo", &["--damaged"]);
    assert!(String::from_utf8_lossy(&out.stdout).contains("nothing to redo"));
    let out = finish(&c, "redo", &["--job", &job[..8]]);
    assert!(String::from_utf8_lossy(&out.stdout).contains("1 job(s) queued"));
    finish(&c, "run", &[]);
    assert_eq!(final_hashes(&c.ledger), want);
}

#[test]
fn a_run_whose_wal_file_is_deleted_under_it_stops_and_another_run_finishes_the_jobs() {
    let text = campaign_text("[50, 100]", "[\"pi/3\"]", 3);
    let want = fake_reference(&text);
    let c = Camp::planned("c.toml", &text);
    let mut a = spawn_run(&c, &[], &[("TURFSIM_FAKE_STEP_SLEEP_US", "1500")]);
    wait_for(&mut a, "a first checkpoint", || !checkpoints(&c).is_empty());
    let mut wal = c.ledger.clone().into_os_string();
    wal.push("-wal");
    std::fs::remove_file(&wal).unwrap();
    let out = a.wait_with_output().unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(!out.status.success(), "A went on without its WAL: {err}");
    assert!(
        err.contains("was deleted or replaced while this run had it open"),
        "{err}"
    );
    finish(&c, "run", &[]);
    assert_eq!(final_hashes(&c.ledger), want);
}
