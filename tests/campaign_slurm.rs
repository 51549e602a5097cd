//! Campaigns on Slurm without Slurm: `campaign submit` against a stand-in for the Slurm
//! commands ([`SlurmCli`]), array tasks run as real `turfsim campaign task` processes (as
//! the sbatch script would run them), stopped by SIGUSR1/SIGTERM and resumed; then
//! reconciliation of what tasks wrote and what Slurm says. The same flow against a real
//! Slurm is in .ci/slurm (run by .ci/run).

use std::cell::RefCell;
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::time::Duration;

use turfsim::campaign::slurm::manifest::{Manifest, TaskSpec, TaskState, manifest_path, task_path};
use turfsim::campaign::slurm::options::SlurmSettings;
use turfsim::campaign::slurm::queue::SlurmCli;
use turfsim::campaign::slurm::{self, task::tasks_path};
use turfsim::campaign::{CampaignSpec, Store};

mod common;
use common::{FakeCampaign, PhysicsCampaign, fake_reference, turfsim_physics, wait_for};

fn campaign_text(densities: &str, relax_time: &str, slurm: &str) -> String {
    FakeCampaign {
        name: "s",
        densities,
        relax_time_us: relax_time,
        tail: &format!("{slurm}\n"),
        ..Default::default()
    }
    .toml()
}

/// (array, task) -> (state, reason, restarts).
type Queue = BTreeMap<(String, u32), (String, String, u32)>;

/// A stand-in for sbatch/squeue/scontrol/sacct: sbatch hands out array ids 100, 200, ...;
/// the queue answers what the test put into `states` ((array, task) -> squeue line fields).
#[derive(Default)]
struct FakeSlurm {
    next: RefCell<u32>,
    scripts: RefCell<Vec<PathBuf>>,
    states: RefCell<Queue>,
    down: RefCell<bool>,
    max_array: RefCell<Option<u32>>,
    /// Run once when the queue is next asked (a task that ends at that very moment).
    on_squeue: RefCell<Option<Box<dyn FnOnce()>>>,
}

impl FakeSlurm {
    fn set(&self, array: &str, task: u32, state: &str, reason: &str, restarts: u32) {
        self.states.borrow_mut().insert(
            (array.to_string(), task),
            (state.into(), reason.into(), restarts),
        );
    }
}

impl SlurmCli for FakeSlurm {
    fn squeue(&self, arrays: &[String]) -> Result<String, String> {
        if let Some(f) = self.on_squeue.borrow_mut().take() {
            f();
        }
        if *self.down.borrow() {
            return Err("squeue: Unable to contact slurm controller (connect failure)".into());
        }
        let mut out = String::new();
        for ((a, t), (state, reason, _)) in self.states.borrow().iter() {
            if arrays.contains(a) {
                out.push_str(&format!(
                    "{a}|{t}|{}|{state}|{reason}|node1|0:05\n",
                    1000 + t
                ));
            }
        }
        Ok(out)
    }
    fn scontrol(&self, array: &str) -> Result<String, String> {
        let mut out = String::new();
        for ((a, t), (state, _, restarts)) in self.states.borrow().iter() {
            if a == array {
                let exit = if state == "FAILED" { "127:0" } else { "0:0" };
                out.push_str(&format!(
                    "JobId={} ArrayJobId={a} ArrayTaskId={t} JobState={state} Restarts={restarts} ExitCode={exit} NodeList=node1\n",
                    1000 + t
                ));
            }
        }
        Ok(out)
    }
    fn sacct(&self, _: &[String]) -> Result<String, String> {
        Err("Slurm accounting storage is disabled".into())
    }
    fn max_array_size(&self) -> Option<u32> {
        *self.max_array.borrow()
    }
    fn sbatch(&self, script: &Path) -> Result<String, String> {
        let mut n = self.next.borrow_mut();
        *n += 100;
        self.scripts.borrow_mut().push(script.to_path_buf());
        Ok(format!("{}", *n))
    }
}

struct Camp {
    _dir: tempfile::TempDir,
    root: PathBuf,
    ledger: PathBuf,
    spec: CampaignSpec,
}

fn camp(text: &str) -> Camp {
    let dir = tempfile::tempdir().unwrap();
    let root = dir.path().join("runs").join("s");
    let ledger = root.join("ledger.sqlite");
    let file = dir.path().join("c.toml");
    std::fs::write(&file, text).unwrap();
    let spec = CampaignSpec::from_file(&file).unwrap();
    Store::open(&ledger).unwrap().plan(&spec).unwrap();
    Camp {
        _dir: dir,
        root,
        ledger,
        spec,
    }
}

fn settings(c: &Camp) -> SlurmSettings {
    c.spec.slurm.overridden_by(&SlurmSettings {
        turfsim: Some(env!("CARGO_BIN_EXE_turfsim").into()),
        ..Default::default()
    })
}

fn submit(c: &Camp, fake: &FakeSlurm) -> Vec<slurm::Submitted> {
    submit_as(c, fake, "fake")
}

/// Submit for `executor` (recorded with the jobs; the tasks must run that one).
fn submit_as(c: &Camp, fake: &FakeSlurm, executor: &str) -> Vec<slurm::Submitted> {
    let mut s = Store::open_existing(&c.ledger).unwrap();
    slurm::submit(&mut s, "s", &settings(c), false, fake, executor)
        .unwrap()
        .1
}

fn collect(c: &Camp, fake: &FakeSlurm) -> slurm::CollectReport {
    let mut s = Store::open_existing(&c.ledger).unwrap();
    slurm::collect(&mut s, fake).unwrap()
}

/// Start array task `index` of `submission` as the sbatch script would.
fn task(c: &Camp, submission: i64, index: u32, array: &str, env: &[(&str, &str)]) -> Child {
    let mut k = Command::new(env!("CARGO_BIN_EXE_turfsim"));
    k.args(["campaign", "task", "--dir"])
        .arg(&c.root)
        .args(["--submission", &submission.to_string()])
        .args(["--index", &index.to_string()])
        .env("TURFSIM_EXECUTOR", "fake")
        .env_remove("TURFSIM_FAKE_STEP_SLEEP_US")
        .env_remove("TURFSIM_FAKE_FAIL")
        .env_remove("TURFSIM_FAULT_WRITES")
        .env("SLURM_ARRAY_JOB_ID", array)
        .env("SLURM_ARRAY_TASK_ID", index.to_string())
        .env("SLURM_JOB_ID", format!("{}", 1000 + index))
        .stdout(Stdio::piped())
        .stderr(Stdio::piped());
    for (a, b) in env {
        k.env(a, b);
    }
    k.spawn().unwrap()
}

fn finish(ch: Child) -> String {
    let out = ch.wait_with_output().unwrap();
    let text = format!(
        "{}{}",
        String::from_utf8_lossy(&out.stdout),
        String::from_utf8_lossy(&out.stderr)
    );
    assert!(out.status.success(), "task failed: {text}");
    text
}

fn job_ids(c: &Camp) -> Vec<String> {
    c.spec.jobs.iter().map(|j| j.identity.id.clone()).collect()
}

fn manifest(c: &Camp, id: &str) -> Option<Manifest> {
    Manifest::read(&manifest_path(&c.root, id)).unwrap()
}

/// (job id, state as stored, final content hash) of every job.
fn states(c: &Camp) -> Vec<(String, String, Option<String>)> {
    let s = Store::open_existing(&c.ledger).unwrap();
    s.job_summaries()
        .unwrap()
        .into_iter()
        .map(|j| (j.id, j.state.name().to_string(), j.final_hash))
        .collect()
}

fn signal(ch: &Child, sig: &str) {
    let ok = Command::new("kill")
        .args([sig, &ch.id().to_string()])
        .status()
        .unwrap();
    assert!(ok.success());
}

fn relax_checkpoints(m: &Option<Manifest>) -> usize {
    m.as_ref().map_or(0, |m| {
        m.checkpoints
            .iter()
            .filter(|c| c.row.stage.name() == "relax")
            .count()
    })
}

#[test]
fn submit_writes_script_task_files_and_keeps_local_workers_off_the_jobs() {
    let text = campaign_text(
        "[50, 100]",
        "0.3",
        "[slurm]\npartition = \"short\"\ntime = \"10\"\nwarn_secs = 60\nmax_parallel = 1\ndirectives = [\"--mem=1G\"]",
    );
    let c = camp(&text);
    // [slurm] is not physics: the ids are those of the campaign without it.
    let plain =
        CampaignSpec::from_str_named(&campaign_text("[50, 100]", "0.3", ""), Path::new("p.toml"))
            .unwrap();
    let plain_ids: Vec<String> = plain.jobs.iter().map(|j| j.identity.id.clone()).collect();
    assert_eq!(job_ids(&c), plain_ids);

    let fake = FakeSlurm::default();
    let subs = submit(&c, &fake);
    assert_eq!(subs.len(), 1);
    assert_eq!((subs[0].array_job_id.as_str(), subs[0].n_tasks), ("100", 2));
    let script = std::fs::read_to_string(&fake.scripts.borrow()[0]).unwrap();
    for want in [
        "#SBATCH --array=0-1%1\n",
        "#SBATCH --time=10\n",
        "#SBATCH --signal=B:USR1@60\n",
        "#SBATCH --partition=short\n",
        "#SBATCH --mem=1G\n",
        "/slurm/1/logs/%A_%a.log\n",
        "campaign task --dir",
    ] {
        assert!(script.contains(want), "{want:?} not in\n{script}");
    }
    let list = std::fs::read_to_string(tasks_path(&c.root, 1)).unwrap();
    assert_eq!(list.lines().collect::<Vec<_>>(), job_ids(&c));
    let spec = TaskSpec::read(&task_path(&c.root, &job_ids(&c)[1]))
        .unwrap()
        .unwrap();
    assert_eq!((spec.submission, spec.index, spec.ckpt_every), (1, 1, 24));

    // Held by open Slurm tasks: no local worker claims them, no second submission takes them.
    let mut s = Store::open_existing(&c.ledger).unwrap();
    assert!(
        s.claim("local", Duration::from_secs(30), "fake")
            .unwrap()
            .is_none()
    );
    // Slurm lists them as pending: they stay open, and a second submission takes nothing.
    fake.set("100", 0, "PENDING", "JobArrayTaskLimit", 0);
    fake.set("100", 1, "PENDING", "JobArrayTaskLimit", 0);
    assert!(submit(&c, &fake).is_empty(), "nothing runnable while open");
    let rep = collect(&c, &fake);
    assert_eq!(rep.open, 2);
    let st = s.slurm_status().unwrap();
    assert_eq!(st[0].slurm_state.as_deref(), Some("PENDING"));
    assert_eq!(st[0].reason.as_deref(), Some("JobArrayTaskLimit"));
}

#[test]
fn sigusr1_and_a_requeue_stop_tasks_at_a_checkpoint_and_resubmission_resumes_bit_identically() {
    let text = campaign_text("[50, 100]", "0.3", "");
    let want = fake_reference(&text);
    let c = camp(&text);
    let ids = job_ids(&c);
    let fake = FakeSlurm::default();
    submit(&c, &fake);

    // Task 0: the walltime warning. Task 1: SIGTERM (a requeue), then Slurm restarts it.
    let slow = [("TURFSIM_FAKE_STEP_SLEEP_US", "2000")];
    let mut t0 = task(&c, 1, 0, "100", &slow);
    let mut t1 = task(&c, 1, 1, "100", &slow);
    wait_for(&mut t0, "3 relax checkpoints", || {
        relax_checkpoints(&manifest(&c, &ids[0])) >= 3
    });
    signal(&t0, "-USR1");
    wait_for(&mut t1, "2 relax checkpoints", || {
        relax_checkpoints(&manifest(&c, &ids[1])) >= 2
    });
    signal(&t1, "-TERM");
    let out0 = finish(t0);
    assert!(out0.contains("task interrupted by SIGUSR1"), "{out0}");
    let out1 = finish(t1);
    assert!(out1.contains("task interrupted by SIGTERM"), "{out1}");
    let m0 = manifest(&c, &ids[0]).unwrap();
    assert_eq!(m0.state, TaskState::Interrupted);
    assert_eq!(m0.interrupted_by.as_deref(), Some("SIGUSR1"));
    assert_eq!(m0.slurm.array_job_id.as_deref(), Some("100"));
    let stopped_at = m0.stage.as_ref().unwrap().step;
    assert_eq!(stopped_at % 24, 0, "stopped on a checkpoint");

    // Slurm: task 0 completed (exit 0 after the warning), task 1 requeued and pending.
    fake.set("100", 0, "COMPLETED", "None", 0);
    fake.set("100", 1, "PENDING", "BeginTime", 1);
    let rep = collect(&c, &fake);
    assert_eq!(rep.open, 1, "{:?}", rep.notes);
    let st = states(&c);
    assert_eq!(st[0].1, "pending", "interrupted: pending again");
    assert_eq!(st[1].1, "pending");
    let s = Store::open_existing(&c.ledger).unwrap();
    let rows = s.slurm_status().unwrap();
    assert_eq!(rows[1].restarts, 1);
    assert!(rows[1].open, "a requeued task stays open");
    drop(s);

    // Resubmission takes only job 0 (job 1 is still Slurm's).
    let subs = submit(&c, &fake);
    assert_eq!(subs.len(), 1);
    assert_eq!(subs[0].n_tasks, 1);
    let list = std::fs::read_to_string(tasks_path(&c.root, 2)).unwrap();
    assert_eq!(list.trim(), ids[0]);

    // Slurm restarts task 100_1 (same submission, restart 1); the new task 200_0 runs job 0.
    let r1 = finish(task(&c, 1, 1, "100", &[("SLURM_RESTART_COUNT", "1")]));
    assert!(r1.contains("resuming from relax step"), "{r1}");
    let r0 = finish(task(&c, 2, 0, "200", &[]));
    assert!(
        r0.contains(&format!("resuming from relax step {stopped_at}")),
        "{r0}"
    );
    fake.set("100", 1, "COMPLETED", "None", 1);
    fake.set("200", 0, "COMPLETED", "None", 0);
    let rep = collect(&c, &fake);
    assert_eq!(rep.open, 0, "{:?}", rep.notes);
    let got: Vec<(String, String)> = states(&c)
        .into_iter()
        .map(|(id, st, h)| {
            assert_eq!(st, "done", "job {id}");
            (id, h.unwrap())
        })
        .collect();
    assert_eq!(
        got, want,
        "Slurm path, interrupted twice, equals a local run"
    );
    // A stale task of submission 1 for job 0 (handed to submission 2) does nothing.
    let stale = finish(task(&c, 1, 0, "100", &[]));
    assert!(stale.contains("this task does nothing"), "{stale}");
    // Every checkpoint the ledger names verifies.
    let s = Store::open_existing(&c.ledger).unwrap();
    for id in &ids {
        for r in s.checkpoints(id).unwrap() {
            let p = c.root.join(&r.path);
            assert_eq!(turfsim::campaign::ckpt::file_blake3(&p).unwrap(), r.blake3);
        }
    }
}

#[test]
fn reconciliation_failed_timed_out_vanished_and_unreachable_tasks() {
    let text = campaign_text("[25, 50, 100]", "0.3", "");
    let c = camp(&text);
    let ids = job_ids(&c);
    let fake = FakeSlurm::default();
    submit(&c, &fake);
    // Task 1 ran a while and was killed at its time limit (no final manifest).
    let mut t1 = task(&c, 1, 1, "100", &[("TURFSIM_FAKE_STEP_SLEEP_US", "2000")]);
    wait_for(&mut t1, "a relax checkpoint", || {
        relax_checkpoints(&manifest(&c, &ids[1])) >= 1
    });
    t1.kill().unwrap(); // SIGKILL, as after KillWait
    t1.wait().unwrap();
    assert_eq!(manifest(&c, &ids[1]).unwrap().state, TaskState::Running);

    // Slurm down: nothing is concluded.
    *fake.down.borrow_mut() = true;
    let rep = collect(&c, &fake);
    assert_eq!(rep.open, 3);
    assert!(rep.unavailable.is_some());
    assert!(rep.notes.iter().any(|n| n.contains("cannot ask Slurm")));
    assert_eq!(states(&c)[1].1, "running", "the manifest said running");
    *fake.down.borrow_mut() = false;

    // 100_0 failed without a word (say the binary was missing), 100_1 timed out, 100_2 is
    // known to no tool any more.
    fake.set("100", 0, "FAILED", "NonZeroExitCode", 0);
    fake.set("100", 1, "TIMEOUT", "TimeLimit", 0);
    let rep = collect(&c, &fake);
    assert_eq!(rep.open, 0);
    let st = states(&c);
    assert_eq!(st[0].1, "failed");
    assert_eq!(st[1].1, "pending");
    assert_eq!(st[2].1, "pending");
    let s = Store::open_existing(&c.ledger).unwrap();
    let status = s.status().unwrap();
    let err = &status.failed[0].error;
    assert!(
        err.contains("100_0 ended FAILED (exit 127:0)") && err.contains("slurm/1/logs/100_0.log"),
        "{err}"
    );
    assert!(
        rep.notes.iter().any(|n| n.contains("100_1 ended TIMEOUT")),
        "{:?}",
        rep.notes
    );
    assert!(
        rep.notes
            .iter()
            .any(|n| n.contains("no longer known to Slurm"))
    );
    drop(s);
    // Pending jobs go to the next submission; the failed one only with --retry-failed.
    let subs = submit(&c, &fake);
    assert_eq!(subs[0].n_tasks, 2);
    let spec1 = TaskSpec::read(&task_path(&c.root, &ids[1]))
        .unwrap()
        .unwrap();
    assert!(
        !spec1.checkpoints.is_empty(),
        "the killed task's checkpoints are handed on"
    );
    fake.set("200", 0, "PENDING", "Priority", 0);
    fake.set("200", 1, "PENDING", "Priority", 0);
    let mut s = Store::open_existing(&c.ledger).unwrap();
    let (_, more) = slurm::submit(&mut s, "s", &settings(&c), true, &fake, "fake").unwrap();
    assert_eq!(more[0].n_tasks, 1, "--retry-failed");
}

#[test]
fn a_real_physics_task_interrupted_by_sigusr1_resumes_to_the_local_bits() {
    // Tiny real turf (as tests/campaign_report.rs): one job, relax + compress.
    let text = PhysicsCampaign {
        name: "s",
        densities: "[50]",
        relax_time_us: "0.004",
        compress_speed: None,
        every_steps: 200,
        wants: r#"["table1"]"#,
    }
    .toml();
    let dir = tempfile::tempdir().unwrap();
    let file = dir.path().join("c.toml");
    std::fs::write(&file, &text).unwrap();
    let local = dir.path().join("local").join("l.sqlite");
    let db = local.to_str().unwrap();
    turfsim_physics(
        dir.path(),
        &["campaign", "plan", file.to_str().unwrap(), "--db", db],
    );
    turfsim_physics(dir.path(), &["campaign", "run", "--db", db]);
    let want = Store::open_existing(&local)
        .unwrap()
        .job_summaries()
        .unwrap()[0]
        .final_hash
        .clone()
        .unwrap();

    let c = camp(&text);
    let id = job_ids(&c)[0].clone();
    let fake = FakeSlurm::default();
    submit_as(&c, &fake, "physics");
    let physics = |sub: i64, array: &str| {
        let mut k = Command::new(env!("CARGO_BIN_EXE_turfsim"));
        k.args(["campaign", "task", "--dir"])
            .arg(&c.root)
            .args(["--submission", &sub.to_string(), "--index", "0"])
            .env_remove("TURFSIM_EXECUTOR")
            // Slow checkpoints (a pause before each rename) so the signal lands mid-stage.
            .env("TURFSIM_CKPT_PAUSE_MS", "150")
            .env("SLURM_ARRAY_JOB_ID", array)
            .stdout(Stdio::piped())
            .stderr(Stdio::piped());
        k.spawn().unwrap()
    };
    let mut t = physics(1, "100");
    wait_for(&mut t, "a relax checkpoint", || {
        relax_checkpoints(&manifest(&c, &id)) >= 1
    });
    signal(&t, "-USR1");
    let out = finish(t);
    let m = manifest(&c, &id).unwrap();
    assert_eq!(m.state, TaskState::Interrupted, "{out}");
    fake.set("100", 0, "COMPLETED", "None", 0);
    collect(&c, &fake);
    submit_as(&c, &fake, "physics");
    let out = finish(physics(2, "200"));
    assert!(out.contains("resuming from relax step"), "{out}");
    fake.set("200", 0, "COMPLETED", "None", 0);
    collect(&c, &fake);
    let st = states(&c);
    assert_eq!(st[0].1, "done");
    assert_eq!(st[0].2.as_deref(), Some(want.as_str()));
}

#[test]
fn a_job_failing_in_its_task_is_failed_with_its_own_error_and_a_second_sigterm_exits_at_once() {
    let text = campaign_text("[25, 50, 100]", "0.3", "");
    let c = camp(&text);
    let ids = job_ids(&c);
    let fake = FakeSlurm::default();
    *fake.max_array.borrow_mut() = Some(2);
    let subs = submit(&c, &fake);
    assert_eq!(
        subs.iter().map(|s| s.n_tasks).collect::<Vec<_>>(),
        [2, 1],
        "MaxArraySize 2: two arrays"
    );
    // Task 100_0: the physics fails at relax step 45.
    let out = task(&c, 1, 0, "100", &[("TURFSIM_FAKE_FAIL", "relax@45")])
        .wait_with_output()
        .unwrap();
    assert_eq!(out.status.code(), Some(1));
    let m = manifest(&c, &ids[0]).unwrap();
    assert_eq!(m.state, TaskState::Failed);
    // Task 100_1: SIGTERM twice: the second does not wait for the checkpoint. Every
    // checkpoint write pauses 3 s before its rename, so the interrupt's own checkpoint is
    // still being written when the second signal comes (without the pause the clean exit
    // could win the race under load: exit 0, seen in 1 of 3 runs at load 5).
    let mut t = task(
        &c,
        1,
        1,
        "100",
        &[
            ("TURFSIM_FAKE_STEP_SLEEP_US", "20000"),
            ("TURFSIM_CKPT_PAUSE_MS", "3000"),
        ],
    );
    wait_for(&mut t, "a relax checkpoint", || {
        relax_checkpoints(&manifest(&c, &ids[1])) >= 1
    });
    signal(&t, "-TERM");
    std::thread::sleep(Duration::from_millis(30));
    signal(&t, "-TERM");
    // Exit code 1 (signal-hook's conditional shutdown), not the clean interrupt's 0.
    let st = t.wait().unwrap();
    assert_eq!(st.code(), Some(1));
    assert_eq!(manifest(&c, &ids[1]).unwrap().state, TaskState::Running);
    fake.set("100", 0, "FAILED", "NonZeroExitCode", 0);
    fake.set("100", 1, "CANCELLED", "None", 0);
    fake.set("200", 0, "PENDING", "Priority", 0);
    let rep = collect(&c, &fake);
    assert_eq!(rep.open, 1);
    let s = Store::open_existing(&c.ledger).unwrap();
    let status = s.status().unwrap();
    assert_eq!(status.failed.len(), 1);
    assert!(
        status.failed[0].error.contains("injected failure"),
        "the manifest's error, not Slurm's: {}",
        status.failed[0].error
    );
    assert_eq!(status.failed[0].stage.as_deref(), Some("relax"));
    assert_eq!(
        states(&c)[1].1,
        "pending",
        "cancelled mid-interval: resumable"
    );
}

/// Issue 30: a fault of the machine in a task (a checkpoint that cannot be written) is not
/// the job's failure: the manifest says interrupted by the fault, and after `collect` the
/// job is pending again, to be resumed by the next submission.
#[test]
fn a_fault_of_the_machine_in_a_task_leaves_its_job_pending_not_failed() {
    let text = campaign_text("[50]", "0.3", "");
    let c = camp(&text);
    let ids = job_ids(&c);
    let fake = FakeSlurm::default();
    submit(&c, &fake);
    let out = task(&c, 1, 0, "100", &[("TURFSIM_FAULT_WRITES", "enospc@4")])
        .wait_with_output()
        .unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(out.status.success(), "{err}");
    assert!(err.contains("a fault of the machine"), "{err}");
    let m = manifest(&c, &ids[0]).unwrap();
    assert_eq!(m.state, TaskState::Interrupted, "{err}");
    assert!(
        m.interrupted_by
            .as_deref()
            .is_some_and(|w| w.contains("the disk is full")),
        "{:?}",
        m.interrupted_by
    );
    fake.set("100", 0, "COMPLETED", "None", 0);
    collect(&c, &fake);
    let st = Store::open_existing(&c.ledger).unwrap().status().unwrap();
    assert!(st.failed.is_empty(), "{:?}", st.failed);
    assert_eq!(states(&c)[0].1, "pending");
}

/// A task that finishes its job between `collect`'s reading of the manifests and its
/// question to Slurm: Slurm says COMPLETED while the manifest read a moment earlier said
/// running. The job is done, not "unfinished, pending again" (seen in CI's Slurm check
/// under load: the finished job was left pending and the comparison failed).
#[test]
fn a_task_that_ends_while_collect_runs_is_taken_as_finished() {
    let text = campaign_text("[50]", "0.3", "");
    let c = camp(&text);
    let ids = job_ids(&c);
    let fake = FakeSlurm::default();
    submit(&c, &fake);
    let mut t0 = task(&c, 1, 0, "100", &[("TURFSIM_FAKE_STEP_SLEEP_US", "2000")]);
    wait_for(&mut t0, "a relax checkpoint", || {
        relax_checkpoints(&manifest(&c, &ids[0])) >= 1
    });
    // The task ends (and writes its final manifest) when the queue is asked.
    *fake.on_squeue.borrow_mut() = Some(Box::new(move || {
        let out = finish(t0);
        assert!(out.contains("task done"), "{out}");
    }));
    // squeue runs the hook first, then reports the state set here.
    fake.set("100", 0, "COMPLETED", "None", 0);
    let rep = collect(&c, &fake);
    assert_eq!(rep.open, 0, "{:?}", rep.notes);
    assert_eq!(states(&c)[0].1, "done", "{:?}", rep.notes);
}

#[test]
fn a_panicking_stage_in_a_task_fails_its_job_with_the_message() {
    let text = campaign_text("[50]", "0.3", "");
    let c = camp(&text);
    let ids = job_ids(&c);
    let fake = FakeSlurm::default();
    submit(&c, &fake);
    // A stage panics (a bug): the task fails the job with the panic's message in its
    // manifest and exits 1, not with Rust's panic code 101 and a manifest saying "running".
    let out = task(&c, 1, 0, "100", &[("TURFSIM_FAKE_PANIC", "relax@30")])
        .wait_with_output()
        .unwrap();
    assert_eq!(
        out.status.code(),
        Some(1),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let m = manifest(&c, &ids[0]).unwrap();
    assert_eq!(m.state, TaskState::Failed);
    let e = m.error.clone().unwrap_or_default();
    assert!(
        e.contains("a stage panicked") && e.contains("injected panic"),
        "{e}"
    );
    fake.set("100", 0, "FAILED", "NonZeroExitCode", 0);
    collect(&c, &fake);
    let st = Store::open_existing(&c.ledger).unwrap().status().unwrap();
    assert_eq!(st.failed.len(), 1);
    assert!(
        st.failed[0].error.contains("a stage panicked"),
        "{}",
        st.failed[0].error
    );
}

#[test]
fn an_adaptive_ensemble_run_as_slurm_arrays_ends_with_the_realizations_and_bits_of_a_local_run() {
    let text = campaign_text("[50, 100]", "0.3", "").replace("realizations = 1\n", "")
        + "\n[ensemble]\ntarget = { sigma_b = 0.1 }\nmin = 3\nmax = 9\nbatch = 3\n";
    let mut want = fake_reference(&text);
    want.sort();
    assert!(want.len() > 6, "the reference grew: {} jobs", want.len());

    // Slurm: submit, run every task, collect (which grows the points), until nothing is left.
    let c = camp(&text);
    let fake = FakeSlurm::default();
    let mut rounds = 0;
    loop {
        let subs = submit(&c, &fake);
        if subs.is_empty() {
            break;
        }
        rounds += 1;
        assert!(rounds <= 5, "more submission rounds than growth steps");
        for s in &subs {
            for i in 0..s.n_tasks as u32 {
                finish(task(&c, s.submission, i, &s.array_job_id, &[]));
                fake.set(&s.array_job_id, i, "COMPLETED", "None", 0);
            }
        }
        collect(&c, &fake);
    }
    assert!(rounds >= 2, "the points grew between submissions");
    // The same jobs (the order of planning differs: a point grows when its tasks end).
    let mut got: Vec<(String, String)> = states(&c)
        .into_iter()
        .map(|(id, state, h)| {
            assert_eq!(state, "done", "job {id}");
            (id, h.unwrap())
        })
        .collect();
    got.sort();
    assert_eq!(got, want);
    // Every job ran as a Slurm task, whose checkpoint records carry the collection's time:
    // the local active time leaves them out rather than report a wrong one.
    let st = Store::open_existing(&c.ledger).unwrap().status().unwrap();
    assert_eq!(st.active_s, None);
    assert!(st.span_s.is_some());
}

/// Stages addressed by content under Slurm: a series planned into a ledger where its first
/// value already ran locally is submitted; each task starts from the relaxation the local
/// run finished (handed to it in its task file), and every job ends at the bits of a local
/// run of the series.
#[test]
fn a_series_submitted_after_its_first_value_ran_locally_starts_from_those_relaxations() {
    let series = campaign_text("[50]", "0.3", "").replace("realizations = 1", "realizations = 2")
        + "\n[series]\nkey = \"compress.speed_um_per_us\"\nvalues = [1.0, 3.0]\n";
    let mut want = fake_reference(&series);
    want.sort();
    // The first value alone (the file without the series, speed 1 m/s), run locally.
    let first = campaign_text("[50]", "0.3", "").replace("realizations = 1", "realizations = 2");
    let c = camp(&first);
    let out = common::fake_campaign_cmd(&c.ledger, &["run"])
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let spec = CampaignSpec::from_str_named(&series, Path::new("c.toml")).unwrap();
    Store::open_existing(&c.ledger)
        .unwrap()
        .plan(&spec)
        .unwrap();

    let fake = FakeSlurm::default();
    let subs = submit(&c, &fake);
    assert_eq!(subs.len(), 1);
    assert_eq!(subs[0].n_tasks, 2, "the two jobs at 3 m/s");
    for i in 0..2 {
        let text = finish(task(&c, subs[0].submission, i, &subs[0].array_job_id, &[]));
        assert!(text.contains("resuming from relax step"), "{text}");
        fake.set(&subs[0].array_job_id, i, "COMPLETED", "None", 0);
    }
    collect(&c, &fake);
    let st = Store::open_existing(&c.ledger).unwrap().status().unwrap();
    let relax = st.stages.iter().find(|s| s.stage == "relax").unwrap();
    assert_eq!((relax.done, relax.reused), (4, 2));
    let mut got: Vec<(String, String)> = states(&c)
        .into_iter()
        .map(|(id, state, h)| {
            assert_eq!(state, "done", "job {id}");
            (id, h.unwrap())
        })
        .collect();
    got.sort();
    assert_eq!(got, want);
}
