//! Campaign engine, in process: job identity, planning, the ledger, campaign-file errors,
//! checkpoints. (Kill, resume and concurrency tests run the binary: tests/campaign_kill.rs.)

use std::path::{Path, PathBuf};
use std::sync::Arc;
use std::time::Duration;

use turfsim::campaign::ckpt;
use turfsim::campaign::fake::FakeExecutor;
use turfsim::campaign::identity::stage_identities;
use turfsim::campaign::store::{JobState, PlanClass, SCHEMA_VERSION, StoreError};
use turfsim::campaign::{self, CampaignSpec, RunOptions, StageExecutor, Store};
use turfsim::sim::StageKind;

mod common;
use common::PhysicsCampaign;

const TINY: &str = r#"
[campaign]
name = "tiny"

[grid]
# 50 first: the golden job id is of the first job. Not 100: 4 tubes at 100 /um^2 make a
# cell below the contact minimum (0.2 against 0.245 um), refused at plan time.
seed_density_per_um2 = [50, 25]
cone_angle = ["pi/3"]
realizations = 1

[turf]
n_tubes = 4
elements_per_tube = 6
element_length_um = 0.1
walk_step_um = 1.0

[model]
time_step_us = 0.001

[relax]
time_us = 0.05

[compress]
speed_um_per_us = 1.0

[checkpoint]
every_steps = 16

[report]
wants = ["sigma_b"]
"#;

fn spec(text: &str) -> CampaignSpec {
    CampaignSpec::from_str_named(text, Path::new("test.toml")).expect("valid campaign")
}

/// One worker, one thread, a 30 s lease: run every job of `ledger` with `exec`.
fn run_with(
    ledger: &Path,
    exec: FakeExecutor,
) -> Result<campaign::workers::RunSummary, campaign::workers::EngineError> {
    let exec: Arc<dyn StageExecutor> = Arc::new(exec);
    let opts = RunOptions {
        workers: 1,
        threads: 1,
        lease: Duration::from_secs(30),
        bars: false,
    };
    campaign::workers::run(ledger, exec, &opts)
}

fn run_all(ledger: &Path) {
    let sum = run_with(ledger, FakeExecutor::default()).expect("run");
    assert_eq!(sum.failed, 0);
}

/// A WAL ledger at schema `version`: the first `version` migrations applied, as the
/// turfsim of that schema left it.
fn ledger_at_version(path: &Path, version: u32) -> rusqlite::Connection {
    use turfsim::campaign::store::MIGRATIONS;
    let c = rusqlite::Connection::open(path).unwrap();
    let _: String = c
        .query_row("PRAGMA journal_mode = WAL", [], |r| r.get(0))
        .unwrap();
    for (v, _, sql) in &MIGRATIONS[..version as usize] {
        c.execute_batch(sql).unwrap();
        c.pragma_update(None, "user_version", v).unwrap();
    }
    c
}

/// Insert planned job `j` into an old ledger's jobs table by hand (parameters as serde
/// writes them, checkpoints every `every` steps, 3 kept).
fn insert_raw_job(c: &rusqlite::Connection, j: &turfsim::campaign::spec::PlannedJob, every: i64) {
    c.execute(
        "INSERT INTO jobs (id, canonical, params_json, ckpt_every, ckpt_keep, created_at)
         VALUES (?1, ?2, ?3, ?4, 3, 0)",
        rusqlite::params![
            j.identity.id,
            j.identity.canonical,
            serde_json::to_string(&j.params).unwrap(),
            every
        ],
    )
    .unwrap();
}

/// GOLDEN VALUE. This id pins the canonical encoding (src/campaign/identity.rs), the model
/// version and the ModelParams defaults. If it changes, every existing ledger's jobs change
/// identity: only update it together with a bump of ENCODING_VERSION or MODEL_VERSION.
#[test]
fn golden_job_id_is_stable() {
    let s = spec(TINY);
    let j = &s.jobs[0];
    assert_eq!(
        j.identity.id, "6024d7588d2b7315b4becbc9c6c2c82d718e1781c125443f25d234e22d5f6dce",
        "job hash changed; canonical:\n{}",
        j.identity.canonical
    );
    assert!(
        j.identity
            .canonical
            .starts_with("turfsim-job-canonical/1\n")
    );
    assert!(
        j.identity
            .canonical
            .contains("grid.seed_density_per_um2=f64:4049000000000000\n")
    );
    assert!(
        j.identity
            .canonical
            .contains("stages=str:\"generate,relax,compress,analyse\"\n")
    );
    let first8 = u64::from_str_radix(&j.identity.id[..16], 16).unwrap();
    assert_eq!(
        j.params.seed,
        first8.swap_bytes(),
        "seed = first 8 hash bytes, little-endian"
    );
}

#[test]
fn identity_ignores_name_paths_and_checkpointing_but_not_physics() {
    let a = spec(TINY);
    let renamed = spec(
        &TINY
            .replace("name = \"tiny\"", "name = \"other\"")
            .replace("every_steps = 16", "every_steps = 24")
            .replace("\"pi/3\"", "\"60deg\""),
    );
    let ids = |s: &CampaignSpec| {
        s.jobs
            .iter()
            .map(|j| j.identity.id.clone())
            .collect::<Vec<_>>()
    };
    assert_eq!(
        ids(&a),
        ids(&renamed),
        "name, interval and angle spelling must not matter"
    );
    let physics = spec(&TINY.replace("time_us = 0.05", "time_us = 0.06"));
    assert_ne!(ids(&a)[0], ids(&physics)[0]);
    let model = spec(&TINY.replace(
        "time_step_us = 0.001",
        "time_step_us = 0.001\nfriction_mu = 0.5",
    ));
    assert_ne!(ids(&a)[0], ids(&model)[0]);
    // A Table-1-only campaign never compresses, and [compress] then does not enter the id.
    let t1 = spec(&TINY.replace("[\"sigma_b\"]", "[\"table1\"]"));
    assert_eq!(
        t1.jobs[0].params.stages,
        vec![StageKind::Generate, StageKind::Relax, StageKind::Analyse]
    );
    assert!(t1.jobs[0].params.compress.is_none());
    assert!(!t1.notes.is_empty(), "an unused [compress] is reported");
    let t1b = spec(
        &TINY
            .replace("[\"sigma_b\"]", "[\"table1\"]")
            .replace("speed_um_per_us = 1.0", "speed_um_per_us = 2.0"),
    );
    assert_eq!(t1.jobs[0].identity.id, t1b.jobs[0].identity.id);
    // Compression stops at the largest need + margin, or at max_strain.
    assert_eq!(
        a.jobs[0].params.compress.as_ref().unwrap().final_strain,
        0.1 + 0.01
    );
    let modulus = spec(&TINY.replace("[\"sigma_b\"]", "[\"modulus\"]"));
    assert_eq!(
        modulus.jobs[0]
            .params
            .compress
            .as_ref()
            .unwrap()
            .final_strain,
        0.05 + 0.01
    );
    let far = spec(&TINY.replace(
        "speed_um_per_us = 1.0",
        "speed_um_per_us = 1.0\nmax_strain = 0.3",
    ));
    assert_eq!(
        far.jobs[0].params.compress.as_ref().unwrap().final_strain,
        0.3
    );
    assert_eq!(far.jobs[0].params.model.punch_speed_um_per_us, 1.0);
}

/// Every ModelParams key can be set in `[model]`, also one left out of job identities at
/// its default (`friction_stick_limit`, documented in docs/compression.md as a campaign
/// setting and refused as unknown before the campaign parser took its key list from
/// `ModelParams::keys`): off it leaves the id as it was, on it enters the id.
#[test]
fn every_model_key_can_be_set_and_a_default_left_out_of_ids_stays_out() {
    let a = spec(TINY);
    let off = spec(&TINY.replace(
        "time_step_us = 0.001",
        "time_step_us = 0.001\nfriction_stick_limit = false",
    ));
    let on = spec(&TINY.replace(
        "time_step_us = 0.001",
        "time_step_us = 0.001\nfriction_stick_limit = true",
    ));
    assert_eq!(a.jobs[0].identity.id, off.jobs[0].identity.id);
    assert!(
        !a.jobs[0]
            .identity
            .canonical
            .contains("friction_stick_limit")
    );
    assert!(on.jobs[0].params.model.friction_stick_limit);
    assert!(
        on.jobs[0]
            .identity
            .canonical
            .contains("\nmodel.friction_stick_limit=bool:true\n"),
        "{}",
        on.jobs[0].identity.canonical
    );
    assert_ne!(a.jobs[0].identity.id, on.jobs[0].identity.id);
}

#[test]
fn plan_is_idempotent_and_a_changed_parameter_adds_jobs_leaving_finished_ones_alone() {
    let dir = tempfile::tempdir().unwrap();
    let ledger = dir.path().join("ledger.sqlite");
    let s = spec(TINY);
    let mut store = Store::open(&ledger).unwrap();
    let r = store.plan(&s).unwrap();
    assert_eq!(r.count(PlanClass::New), 2);
    let r = store.plan(&s).unwrap();
    assert_eq!(r.count(PlanClass::New), 0);
    assert_eq!(r.count(PlanClass::Unchanged), 2);
    assert_eq!(store.job_summaries().unwrap().len(), 2);
    drop(store);

    run_all(&ledger);
    let store = Store::open_existing(&ledger).unwrap();
    let before = store.job_summaries().unwrap();
    assert!(
        before
            .iter()
            .all(|j| j.state == JobState::Done && j.final_hash.is_some())
    );
    assert_eq!(store.classify(&s).unwrap().count(PlanClass::Finished), 2);
    // Wall time: every stage of both jobs finished, each inside the campaign's span, and
    // the finished stages' time is at most the span times the workers that ran them.
    let st = store.status().unwrap();
    let span = st.span_s.expect("stages finished");
    let busy: f64 = st.stages.iter().map(|c| c.done_wall_s).sum();
    assert!(span > 0.0 && busy > 0.0, "span {span} busy {busy}");
    assert!(busy <= 2.0 * span, "span {span} busy {busy}");
    // The active time (union of the checkpoint intervals) lies within the span.
    let active = st.active_s.expect("checkpoints recorded");
    assert!(
        active > 0.0 && active <= span,
        "span {span} active {active}"
    );
    drop(store);

    // Change one physical parameter: two new jobs, the two finished ones retired but kept.
    let changed = spec(&TINY.replace("time_us = 0.05", "time_us = 0.04"));
    let mut store = Store::open_existing(&ledger).unwrap();
    let dry = store.classify(&changed).unwrap();
    assert_eq!(dry.count(PlanClass::New), 2);
    assert_eq!(
        store.job_summaries().unwrap().len(),
        2,
        "classify writes nothing"
    );
    let r = store.plan(&changed).unwrap();
    assert_eq!(r.count(PlanClass::New), 2);
    assert_eq!(r.retired.len(), 2);
    let after = store.job_summaries().unwrap();
    assert_eq!(after.len(), 4);
    assert_eq!(&after[..2], &before[..], "finished jobs untouched");
    let st = store.status().unwrap();
    assert_eq!(st.jobs["pending"], 2);
    assert_eq!(st.jobs["retired"], 2);
    assert_eq!(
        st.jobs["done"], 0,
        "retired jobs are not counted as this plan's"
    );
    // Planning the original again brings the finished jobs back as finished.
    let r = store.plan(&s).unwrap();
    assert_eq!(r.count(PlanClass::Finished), 2);
    assert_eq!(store.status().unwrap().jobs["done"], 2);
}

/// What `status` counts, job by job and stage by stage, as jobs are claimed and fail; and
/// the lease fence. (How many statements it takes is tested in
/// src/campaign/store/queries.rs, `status_reads_the_ledger_in_two_statements`.)
#[test]
fn status_counts_jobs_and_stages_by_state_and_fences_a_stale_lease() {
    let dir = tempfile::tempdir().unwrap();
    let ledger = dir.path().join("l.sqlite");
    let mut store = Store::open(&ledger).unwrap();
    store.plan(&spec(TINY)).unwrap();
    let st = store.status().unwrap();
    assert_eq!(st.stages.len(), 4);
    assert!(st.stages.iter().all(|c| c.pending == 2 && c.done == 0));
    assert!(st.stages.iter().all(|c| c.done_wall_s == 0.0));
    assert_eq!(st.span_s, None, "no stage finished");
    assert!(st.running.is_empty() && st.failed.is_empty());
    // A claimed job shows up as running.
    let c = store
        .claim("w", Duration::from_secs(30), "fake")
        .unwrap()
        .unwrap();
    store
        .stage_started(&c.lease, Duration::from_secs(30), 0, 0, 0)
        .unwrap();
    let st = store.status().unwrap();
    assert_eq!(st.jobs["running"], 1);
    assert_eq!(st.running.len(), 1);
    assert_eq!(st.running[0].stage.as_deref(), Some("generate"));
    store.job_failed(&c.lease, "boom").unwrap();
    let st = store.status().unwrap();
    assert_eq!(st.failed.len(), 1);
    assert_eq!(st.failed[0].error, "boom");
    assert_eq!(st.failed[0].stage.as_deref(), Some("generate"));
    // The lease fence: a stale lease can write nothing.
    let mut stale = c.lease.clone();
    stale.attempt += 1;
    assert!(matches!(
        store.job_done(&stale, "x", &[]),
        Err(StoreError::LeaseLost(_))
    ));
}

#[test]
fn an_expired_lease_is_reclaimed_and_the_old_holder_is_fenced_out() {
    let dir = tempfile::tempdir().unwrap();
    let ledger = dir.path().join("l.sqlite");
    let mut store = Store::open(&ledger).unwrap();
    store.plan(&spec(TINY)).unwrap();
    let a = store
        .claim("a", Duration::from_millis(200), "fake")
        .unwrap()
        .unwrap();
    let b = store
        .claim("b", Duration::from_secs(30), "fake")
        .unwrap()
        .unwrap();
    assert_ne!(
        a.lease.job_id, b.lease.job_id,
        "a live lease is not handed out twice"
    );
    assert!(
        store
            .claim("c", Duration::from_secs(30), "fake")
            .unwrap()
            .is_none()
    );
    std::thread::sleep(Duration::from_millis(300));
    let c = store
        .claim("c", Duration::from_secs(30), "fake")
        .unwrap()
        .unwrap();
    assert_eq!(c.lease.job_id, a.lease.job_id);
    assert_eq!(c.reclaimed_from.as_deref(), Some("a"));
    assert!(matches!(
        store.heartbeat(&a.lease, Duration::from_secs(30), None),
        Err(StoreError::LeaseLost(_))
    ));
    store
        .heartbeat(&c.lease, Duration::from_secs(30), None)
        .unwrap();
}

#[test]
fn a_database_from_a_newer_schema_is_refused_and_left_untouched() {
    let dir = tempfile::tempdir().unwrap();
    let ledger = dir.path().join("l.sqlite");
    drop(Store::open(&ledger).unwrap());
    {
        let c = rusqlite::Connection::open(&ledger).unwrap();
        c.pragma_update(None, "user_version", SCHEMA_VERSION + 1)
            .unwrap();
    }
    let err = Store::open(&ledger).err().expect("refused");
    assert!(matches!(err, StoreError::TooNew { found, .. } if found == SCHEMA_VERSION + 1));
    let msg = err.to_string();
    assert!(msg.contains("newer than this turfsim knows"), "{msg}");
    assert!(Store::open_read_only(&ledger).is_err());
    let c = rusqlite::Connection::open(&ledger).unwrap();
    let v: u32 = c
        .pragma_query_value(None, "user_version", |r| r.get(0))
        .unwrap();
    assert_eq!(v, SCHEMA_VERSION + 1);
    // Through the binary: a clear message, non-zero exit.
    let f = dir.path().join("c.toml");
    std::fs::write(&f, TINY).unwrap();
    let out = std::process::Command::new(env!("CARGO_BIN_EXE_turfsim"))
        .args(["campaign", "plan"])
        .arg(&f)
        .arg("--db")
        .arg(&ledger)
        .output()
        .unwrap();
    assert!(!out.status.success());
    let err = String::from_utf8_lossy(&out.stderr);
    let want = format!(
        "schema version {}, newer than this turfsim knows ({SCHEMA_VERSION})",
        SCHEMA_VERSION + 1
    );
    assert!(err.contains(&want), "{err}");
}

#[test]
fn fresh_ledger_is_wal_with_all_migrations() {
    let dir = tempfile::tempdir().unwrap();
    let ledger = dir.path().join("l.sqlite");
    let s = Store::open(&ledger).unwrap();
    assert_eq!(s.schema_version().unwrap(), SCHEMA_VERSION);
    let c = rusqlite::Connection::open(&ledger).unwrap();
    let mode: String = c
        .query_row("PRAGMA journal_mode", [], |r| r.get(0))
        .unwrap();
    assert_eq!(mode, "wal");
}

#[test]
fn bad_campaign_files_give_their_messages() {
    let dir = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("tests/campaigns/bad");
    let mut n = 0;
    let mut entries: Vec<_> = std::fs::read_dir(&dir)
        .unwrap()
        .flatten()
        .map(|e| e.path())
        .collect();
    entries.sort();
    for p in entries {
        if p.extension().is_none_or(|e| e != "toml") {
            continue;
        }
        let text = std::fs::read_to_string(&p).unwrap();
        let expected = text
            .lines()
            .next()
            .and_then(|l| l.strip_prefix("# error: "))
            .unwrap_or_else(|| {
                panic!("{}: first line must be `# error: <substring>`", p.display())
            });
        let err = CampaignSpec::from_file(&p)
            .err()
            .unwrap_or_else(|| panic!("{} was accepted", p.display()))
            .to_string();
        assert!(
            err.contains(expected),
            "{}:\n  expected: {expected}\n  got:      {err}",
            p.display()
        );
        assert!(
            err.contains(&p.display().to_string()),
            "message names the file: {err}"
        );
        n += 1;
    }
    assert!(n >= 20, "corpus has {n} files");
}

/// Every file of `tests/campaigns/good/` parses, and means what its header says: lines
/// `# expect KEY: VALUE` at the top, `jobs` required (see [`check_expectation`]).
#[test]
fn good_campaign_files_parse_and_mean_what_they_say() {
    let dir = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("tests/campaigns/good");
    let mut entries: Vec<_> = std::fs::read_dir(&dir)
        .unwrap()
        .flatten()
        .map(|e| e.path())
        .filter(|p| p.extension().is_some_and(|e| e == "toml"))
        .collect();
    entries.sort();
    for p in &entries {
        let text = std::fs::read_to_string(p).unwrap();
        let spec = CampaignSpec::from_file(p)
            .unwrap_or_else(|e| panic!("{} was refused: {e}", p.display()));
        let expectations: Vec<(&str, &str)> = text
            .lines()
            .map_while(|l| l.strip_prefix("# expect "))
            .map(|l| {
                l.split_once(": ")
                    .unwrap_or_else(|| panic!("{}: `# expect KEY: VALUE`, got {l}", p.display()))
            })
            .collect();
        assert!(
            expectations.first().is_some_and(|(k, _)| *k == "jobs"),
            "{}: the first line must be `# expect jobs: N`",
            p.display()
        );
        for (key, value) in expectations {
            check_expectation(&spec, &dir, key, value);
        }
        // Parsing is deterministic: the same jobs, ids and seeds again.
        let again = CampaignSpec::from_file(p).unwrap();
        let ids = |s: &CampaignSpec| -> Vec<(String, u64)> {
            s.jobs
                .iter()
                .map(|j| (j.identity.id.clone(), j.params.seed))
                .collect()
        };
        assert_eq!(ids(&spec), ids(&again), "{}", p.display());
    }
    assert!(entries.len() >= 10, "corpus has {} files", entries.len());
}

/// One `# expect KEY: VALUE` of a good campaign file against its parsed `spec`:
/// - `jobs: N`: the number of jobs planned;
/// - `angles_deg: A, B, ...`: the jobs' cone angles in grid order, one per grid angle
///   (first density, first realization), in degrees to 1e-12 relative;
/// - `stages: generate, relax, ...`, `final_strain: X | none`: of every job;
/// - `every_steps: N`, `keep: N`: the checkpoint policy;
/// - `ensemble: MIN MAX BATCH`;
/// - `slurm: key=value, ...`: `[slurm]` settings (lists: their one entry);
/// - `note: TEXT`: some note of the plan contains TEXT;
/// - `variants: A, B, ...`: the `[[variant]]` labels of the first grid point's jobs, in order;
/// - `same_jobs_as: FILE`: the same job ids, in order, as FILE of the corpus.
fn check_expectation(spec: &CampaignSpec, dir: &Path, key: &str, value: &str) {
    let file = spec.source.display();
    let list = |v: &str| -> Vec<String> { v.split(", ").map(str::to_string).collect() };
    match key {
        "jobs" => assert_eq!(spec.jobs.len(), value.parse::<usize>().unwrap(), "{file}"),
        "angles_deg" => {
            let first = &spec.jobs[0].params;
            let got: Vec<f64> = spec
                .jobs
                .iter()
                .map(|j| &j.params)
                .filter(|p| {
                    p.seed_density_per_um2 == first.seed_density_per_um2 && p.realization == 0
                })
                .map(|p| p.cone_angle_deg)
                .collect();
            let want: Vec<f64> = list(value).iter().map(|a| a.parse().unwrap()).collect();
            assert_eq!(got.len(), want.len(), "{file}: {got:?}");
            for (g, w) in got.iter().zip(&want) {
                assert!(
                    (g - w).abs() <= 1e-12 * w.abs(),
                    "{file}: {got:?} vs {want:?}"
                );
            }
        }
        "stages" => {
            for j in &spec.jobs {
                let got: Vec<&str> = j.params.stages.iter().map(|s| s.name()).collect();
                assert_eq!(got.join(", "), value, "{file}");
            }
        }
        "final_strain" => {
            for j in &spec.jobs {
                let got = j.params.compress.as_ref().map(|c| c.final_strain);
                let want = (value != "none").then(|| value.parse::<f64>().unwrap());
                match (got, want) {
                    (Some(g), Some(w)) => assert!((g - w).abs() < 1e-12, "{file}: {g} vs {w}"),
                    (g, w) => assert_eq!(g, w, "{file}"),
                }
            }
        }
        "every_steps" => assert_eq!(spec.checkpoint_every.to_string(), value, "{file}"),
        "keep" => assert_eq!(spec.checkpoint_keep.to_string(), value, "{file}"),
        "ensemble" => {
            let e = spec.ensemble.as_ref().expect("an [ensemble]");
            assert_eq!(format!("{} {} {}", e.min, e.max, e.batch), value, "{file}");
        }
        "slurm" => {
            let s = &spec.slurm;
            let show = |o: &Option<String>| o.clone().unwrap_or_default();
            let num = |o: Option<u32>| o.map(|n| n.to_string()).unwrap_or_default();
            for pair in list(value) {
                let (k, v) = pair.split_once('=').unwrap();
                let got = match k {
                    "account" => show(&s.account),
                    "partition" => show(&s.partition),
                    "time" => show(&s.time),
                    "cpus_per_task" => num(s.cpus_per_task),
                    "max_parallel" => num(s.max_parallel),
                    "warn_secs" => num(s.warn_secs),
                    "requeue" => s.requeue.map(|b| b.to_string()).unwrap_or_default(),
                    "job_name" => show(&s.job_name),
                    "turfsim" => show(&s.turfsim),
                    "setup" => s.setup.join("; "),
                    "directives" => s.directives.join("; "),
                    _ => panic!("{file}: unknown slurm key {k}"),
                };
                assert_eq!(got, v, "{file}: slurm.{k}");
            }
        }
        "note" => assert!(
            spec.notes.iter().any(|n| n.contains(value)),
            "{file}: no note contains {value:?}: {:?}",
            spec.notes
        ),
        "variants" => {
            let first = &spec.jobs[0].params;
            let got: Vec<&str> = spec
                .jobs
                .iter()
                .map(|j| &j.params)
                .filter(|p| {
                    p.seed_density_per_um2 == first.seed_density_per_um2
                        && p.cone_angle_deg == first.cone_angle_deg
                        && p.realization == 0
                })
                .map(|p| p.variant.as_str())
                .collect();
            assert_eq!(got.join(", "), value, "{file}");
        }
        "same_jobs_as" => {
            let other = CampaignSpec::from_file(&dir.join(value)).unwrap();
            let ids = |s: &CampaignSpec| -> Vec<String> {
                s.jobs.iter().map(|j| j.identity.id.clone()).collect()
            };
            assert_eq!(ids(spec), ids(&other), "{file} against {value}");
        }
        _ => panic!("{file}: unknown expectation {key:?}"),
    }
}

/// `[[variant]]` tables: each variant is the whole campaign with its overrides, jobs are
/// interleaved (point, realization, variant) and labelled, the label is not part of a
/// job's identity, model-only variants relax the reference's very turfs, and a default
/// spelled out (`walk_angles = "uniform_phi"`) leaves every id as it was.
#[test]
fn variants_interleave_pair_their_turfs_and_keep_the_reference_ids() {
    let base = TINY.replace("[\"sigma_b\"]", "[\"table1\"]");
    let with = format!(
        "{base}\n[[variant]]\nname = \"reference\"\n\n[[variant]]\nname = \"stiff_lj\"\n\
         model = {{ lj_eps_over_sigma_pn = 9000.0 }}\n\n[[variant]]\nname = \"cone\"\n\
         turf = {{ walk_angles = \"uniform_cone\" }}\n\n[[variant]]\nname = \"long\"\n\
         turf = {{ elements_per_tube = 12, element_length_um = 0.05 }}\n"
    );
    let plain = spec(&base);
    let v = spec(&with);
    assert_eq!(plain.jobs.len(), 2);
    assert_eq!(v.jobs.len(), 2 * 4);
    let names = ["reference", "stiff_lj", "cone", "long"];
    for (i, j) in v.jobs.iter().enumerate() {
        assert_eq!(j.params.variant, names[i % 4], "job {i}");
        let r = &v.jobs[i - i % 4].params;
        assert_eq!(
            (
                j.params.seed_density_per_um2,
                j.params.cone_angle_deg,
                j.params.realization
            ),
            (r.seed_density_per_um2, r.cone_angle_deg, r.realization),
            "a point's variants sit together"
        );
    }
    // The reference is the file without variants, id for id; the label is not hashed.
    for (k, p) in plain.jobs.iter().enumerate() {
        assert_eq!(v.jobs[4 * k].identity.id, p.identity.id);
        assert_eq!(v.jobs[4 * k].identity.canonical, p.identity.canonical);
        assert!(p.params.variant.is_empty());
    }
    let ids: std::collections::BTreeSet<&str> =
        v.jobs.iter().map(|j| j.identity.id.as_str()).collect();
    assert_eq!(ids.len(), v.jobs.len(), "every variant is its own job");
    use turfsim::campaign::physics::turf_seed;
    for k in 0..2 {
        let [r, lj, cone, long] = [0, 1, 2, 3].map(|o| &v.jobs[4 * k + o].params);
        assert_eq!(
            turf_seed(r),
            turf_seed(lj),
            "a model-only variant relaxes the same turf"
        );
        assert_eq!(lj.model.lj_eps_over_sigma_pn, 9000.0);
        assert_eq!(
            r.model.lj_eps_over_sigma_pn,
            plain.jobs[k].params.model.lj_eps_over_sigma_pn
        );
        // The angle reading changes the turf (and so the id) but not the generator's stream.
        assert_eq!(turf_seed(r), turf_seed(cone));
        assert_ne!(r.turf.walk_angles, cone.turf.walk_angles);
        assert_ne!(
            turf_seed(r),
            turf_seed(long),
            "other elements make another turf"
        );
        assert_eq!(
            (long.turf.elements_per_tube, long.turf.element_length_um),
            (12, 0.05)
        );
        let canonical = |o: usize| &v.jobs[4 * k + o].identity.canonical;
        assert!(canonical(2).contains("turf.walk_angles=str:\"uniform_cone\""));
        assert!(!canonical(0).contains("walk_angles"));
    }
    // The default spelled out is the default: same ids.
    let spelled = spec(&base.replace(
        "walk_step_um = 1.0",
        "walk_step_um = 1.0\nwalk_angles = \"uniform_phi\"",
    ));
    let id = |s: &CampaignSpec| {
        s.jobs
            .iter()
            .map(|j| j.identity.id.clone())
            .collect::<Vec<_>>()
    };
    assert_eq!(id(&spelled), id(&plain));
}

#[test]
fn shipped_campaigns_parse() {
    let root = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("campaigns");
    let demo = CampaignSpec::from_file(&root.join("demo.toml")).unwrap();
    assert_eq!(demo.jobs.len(), 8);
    let paper = CampaignSpec::from_file(&root.join("paper.toml")).unwrap();
    // An adaptive ensemble: 4 realizations per point to start with, up to 24.
    assert_eq!(paper.jobs.len(), 3 * 4 * 4);
    let ens = paper
        .ensemble
        .as_ref()
        .expect("paper.toml has an [ensemble]");
    assert_eq!((ens.min, ens.max), (4, 24));
    assert_eq!(paper.described_ids().len(), 3 * 4 * 24);
    let angles: std::collections::BTreeSet<u64> = paper
        .jobs
        .iter()
        .map(|j| j.params.cone_angle_deg.to_bits())
        .collect();
    assert_eq!(angles.len(), 4);
    assert!(paper.jobs.iter().any(|j| j.params.cone_angle_deg == 22.5));
    let p = &paper.jobs[0].params;
    assert_eq!((p.turf.n_tubes, p.turf.elements_per_tube), (50, 100));
    assert_eq!(p.relax.time_us, 0.2);
    assert_eq!(p.compress.as_ref().unwrap().speed_um_per_us, 3.0);
    // The paper grid's subset (issue 27 item 9): 2 densities x 3 angles x 6 realizations,
    // each the paper grid's own job (the same id), so a ledger holding both shares them.
    let subset = CampaignSpec::from_file(&root.join("paper_subset.toml")).unwrap();
    assert_eq!(subset.jobs.len(), 2 * 3 * 6);
    let grid = paper.described_ids();
    for j in &subset.jobs {
        assert!(
            grid.contains(&j.identity.id),
            "the subset's job {} (rho_S {}, {} deg, realization {}) is not a paper-grid job",
            j.identity.id,
            j.params.seed_density_per_um2,
            j.params.cone_angle_deg,
            j.params.realization
        );
    }
    // Issue 15's sensitivity study: 12 variants of 2 angles x 3 realizations.
    let sens = CampaignSpec::from_file(&root.join("sensitivity.toml")).unwrap();
    assert_eq!(sens.jobs.len(), 12 * 2 * 3);
    assert_eq!(sens.jobs[0].params.variant, "reference");
    assert_eq!(sens.jobs[11].params.variant, "elements_200nm");
    // Issue 12's convergence campaigns: one setting each, 4 realizations, compressed.
    for (file, tubes, elements, dt) in [
        ("cell_100.toml", 100, 100, 2e-6),
        ("cell_200.toml", 200, 100, 2e-6),
        ("elem_200nm.toml", 50, 50, 2e-6),
        // 50 nm at 1 ps: the same contact stability as 100 nm at 2 ps (its header).
        ("elem_50nm.toml", 50, 200, 1e-6),
    ] {
        let c = CampaignSpec::from_file(&root.join("convergence").join(file)).unwrap();
        assert_eq!(c.jobs.len(), 4, "{file}");
        let p = &c.jobs[0].params;
        assert_eq!(
            (p.turf.n_tubes, p.turf.elements_per_tube),
            (tubes, elements)
        );
        assert_eq!(
            p.turf.n_tubes as f64 * p.turf.elements_per_tube as f64 * p.turf.element_length_um,
            tubes as f64 * 10.0
        );
        assert!(p.compress.is_some(), "{file}");
        assert_eq!(p.model.time_step_us, dt, "{file}");
    }
    // Issue 26 item 4's series on the time-step series' turfs: each one's reference value
    // is the default, so its jobs there are the time-step series' 2 ps jobs (the same ids:
    // one ledger computes them once), and every other value is a job of its own.
    let conv = |f: &str| CampaignSpec::from_file(&root.join("convergence").join(f)).unwrap();
    let dt_ids: std::collections::BTreeSet<String> = conv("series_dt.toml")
        .jobs
        .iter()
        .map(|j| j.identity.id.clone())
        .collect();
    for (file, values) in [("series_mu.toml", 4), ("series_damping.toml", 3)] {
        let c = conv(file);
        assert_eq!(c.jobs.len(), 4 * values, "{file}");
        let shared = c
            .jobs
            .iter()
            .filter(|j| dt_ids.contains(&j.identity.id))
            .count();
        assert_eq!(
            shared, 4,
            "{file}: the reference value's jobs are the 2 ps jobs"
        );
    }
}

/// Issue 31's size studies (campaigns/size/): the cells and heights they name, relaxed to
/// the equilibrium criterion, and the height study's first realizations relaxed exactly
/// as the relaxation-time study's (the same stage ids, so one ledger computes each once).
#[test]
fn the_size_studies_plan_the_cells_and_heights_they_name() {
    let root = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("campaigns/size");
    let load = |f: &str| CampaignSpec::from_file(&root.join(f)).unwrap();
    // (variant, tubes, elements) of a spec's jobs, in plan order, without repeats.
    let shapes = |c: &CampaignSpec| {
        let mut v: Vec<(String, u32, u32)> = Vec::new();
        for j in &c.jobs {
            let t = &j.params.turf;
            let s = (j.params.variant.clone(), t.n_tubes, t.elements_per_tube);
            if !v.contains(&s) {
                v.push(s);
            }
        }
        v
    };
    let s = |n: &str, t: u32, e: u32| (n.to_string(), t, e);
    let width = load("width.toml");
    assert_eq!(width.jobs.len(), 3 * 2 * 6);
    assert_eq!(
        shapes(&width),
        [
            s("cell_1x1", 50, 100),
            s("cell_2x2", 200, 100),
            s("cell_3x3", 450, 100)
        ]
    );
    // The same seed density: the cell's side grows as the square root of the tubes.
    for j in &width.jobs {
        assert_eq!(j.params.seed_density_per_um2, 50.0);
    }
    let height = load("height.toml");
    assert_eq!(height.jobs.len(), 4 * 6);
    let heights = [
        s("height_10um", 50, 100),
        s("height_05um", 50, 50),
        s("height_20um", 50, 200),
        s("height_40um", 50, 400),
    ];
    assert_eq!(shapes(&height), heights);
    for j in &height.jobs {
        assert_eq!(j.params.turf.element_length_um, 0.1);
        assert_eq!(j.params.compress.as_ref().unwrap().final_strain, 0.21);
    }
    let rh = load("relax_height.toml");
    let tall = load("relax_height_tall.toml");
    assert_eq!(shapes(&rh), heights[..2]);
    assert_eq!(shapes(&tall), heights[2..]);
    for c in [&width, &height, &rh, &tall] {
        for j in &c.jobs {
            assert!(j.params.relax.until_equilibrium, "{}", c.name);
        }
    }
    for c in [&rh, &tall] {
        assert_eq!(c.jobs.len(), 2 * 3);
        assert!(c.jobs.iter().all(|j| j.params.compress.is_none()));
    }
    // Relaxation stage of each relaxation-study job = that of the height job of the same
    // height and realization.
    let relax_of =
        |j: &turfsim::campaign::plan::PlannedJob| stage_identities(&j.params)[1].id.clone();
    for j in rh.jobs.iter().chain(&tall.jobs) {
        let twin = height
            .jobs
            .iter()
            .find(|h| {
                h.params.variant == j.params.variant && h.params.realization == j.params.realization
            })
            .expect("the height study has every relaxation-study job's twin");
        assert_eq!(relax_of(j), relax_of(twin), "{}", j.params.variant);
    }
}

#[test]
fn checkpoint_files_round_trip_exactly_and_detect_damage() {
    let dir = tempfile::tempdir().unwrap();
    let s = spec(TINY);
    let job = &s.jobs[0].params;
    let exec = FakeExecutor::default();
    let g = exec.start(job, StageKind::Generate, None).unwrap();
    let mut r = exec.start(job, StageKind::Relax, Some(&g)).unwrap();
    exec.advance(job, &mut r, 20, 1).unwrap();
    assert!(
        r.series.iter().all(|x| x.punch_z.is_nan()),
        "NaN must survive the round trip"
    );
    let p = dir.path().join("a.ckpt");
    let h = ckpt::write_state_atomic(&p, &r).unwrap();
    assert_eq!(h, ckpt::file_blake3(&p).unwrap());
    let back = ckpt::read_state(&p).unwrap();
    assert_eq!(
        ckpt::state_content_hash(&back),
        ckpt::state_content_hash(&r)
    );
    assert_eq!(back.series.len(), r.series.len());
    let names: Vec<_> = std::fs::read_dir(dir.path())
        .unwrap()
        .flatten()
        .map(|e| e.file_name())
        .collect();
    assert_eq!(names.len(), 1, "no temporary file left: {names:?}");

    let bytes = std::fs::read(&p).unwrap();
    std::fs::write(&p, &bytes[..bytes.len() - 7]).unwrap();
    assert!(ckpt::read_state(&p).is_err(), "truncation detected");
    let mut flipped = bytes.clone();
    let mid = flipped.len() / 2;
    flipped[mid] ^= 0x04;
    std::fs::write(&p, &flipped).unwrap();
    assert!(ckpt::read_state(&p).is_err(), "bit flip detected");
}

#[test]
fn fake_executor_is_independent_of_chunking_and_threads() {
    let s = spec(TINY);
    let job = &s.jobs[1].params;
    let exec = FakeExecutor::default();
    let g = exec.start(job, StageKind::Generate, None).unwrap();
    let mut a = exec.start(job, StageKind::Relax, Some(&g)).unwrap();
    exec.advance(job, &mut a, u64::MAX, 1).unwrap();
    let mut b = exec.start(job, StageKind::Relax, Some(&g)).unwrap();
    while !b.done {
        exec.advance(job, &mut b, 7, 3).unwrap();
    }
    assert!(a.done);
    assert_eq!(ckpt::state_content_hash(&a), ckpt::state_content_hash(&b));
}

#[test]
fn a_version_1_ledger_is_migrated_in_place_keeping_its_jobs() {
    let dir = tempfile::tempdir().unwrap();
    let ledger = dir.path().join("l.sqlite");
    let s = spec(TINY);
    {
        // A ledger as the schema-1 turfsim left it, with the jobs planned.
        let c = ledger_at_version(&ledger, 1);
        for j in &s.jobs {
            insert_raw_job(&c, j, 10);
        }
    }
    // Read-only opens say what to do; a writable open migrates.
    let err = Store::open_read_only(&ledger)
        .err()
        .expect("needs migration");
    assert!(
        matches!(err, StoreError::NeedsMigration { found: 1, .. }),
        "{err}"
    );
    let mut store = Store::open(&ledger).unwrap();
    assert_eq!(store.schema_version().unwrap(), SCHEMA_VERSION);
    assert_eq!(store.job_summaries().unwrap().len(), 2);
    let r = store.plan(&s).unwrap();
    assert_eq!(r.count(PlanClass::Unchanged), 2);
    assert_eq!(store.slurm_open_tasks().unwrap(), 0);
}

/// A `[[variant]]` label belongs to the campaign, not to the job: a campaign with variants
/// and one without share the reference's jobs (same ids), and each sees its own labels. A
/// schema-4 ledger, which kept the label in the job's parameters, is migrated with the
/// labels moved to the campaign.
#[test]
fn variant_labels_belong_to_the_planning_campaign() {
    let base = TINY.replace("[\"sigma_b\"]", "[\"table1\"]");
    let with = spec(&format!(
        "{}\n[[variant]]\nname = \"reference\"\n\n[[variant]]\nname = \"no_friction\"\n\
         model = {{ friction_mu = 0.0 }}\n",
        base.replace("name = \"tiny\"", "name = \"with\"")
    ));
    let plain = spec(&base);
    let dir = tempfile::tempdir().unwrap();
    let ledger = dir.path().join("l.sqlite");
    let mut store = Store::open(&ledger).unwrap();
    store.plan(&with).unwrap();
    let r = store.plan(&plain).unwrap();
    assert_eq!(
        r.count(PlanClass::Unchanged),
        2,
        "the reference's jobs are shared"
    );
    let labels = |store: &Store, c: &str| -> Vec<(String, String)> {
        store
            .campaign_jobs(c)
            .unwrap()
            .into_iter()
            .map(|j| (j.id, j.params.variant))
            .collect()
    };
    let w = labels(&store, "with");
    let names: Vec<&str> = w.iter().map(|(_, v)| v.as_str()).collect();
    assert_eq!(
        names,
        ["reference", "no_friction", "reference", "no_friction"]
    );
    let p = labels(&store, "tiny");
    assert_eq!(p.len(), 2);
    for (k, (id, v)) in p.iter().enumerate() {
        assert!(v.is_empty(), "{v}");
        assert_eq!(id, &w[2 * k].0);
    }
    drop(store);
    let c = rusqlite::Connection::open(&ledger).unwrap();
    let labelled: i64 = c
        .query_row(
            "SELECT COUNT(*) FROM jobs WHERE params_json LIKE '%variant%'",
            [],
            |r| r.get(0),
        )
        .unwrap();
    assert_eq!(labelled, 0, "no label is stored with a job");
    drop(c);

    // Schema 4 stored the label in params_json; the migration moves it.
    let old = dir.path().join("v4.sqlite");
    {
        let c = ledger_at_version(&old, 4);
        c.execute(
            "INSERT INTO campaigns (name, spec_path, spec_blake3, planned_at) VALUES ('with', 'w.toml', '', 0)",
            [],
        )
        .unwrap();
        for j in &with.jobs {
            // Schema 4 kept the job's parameters whole, its variant label with them.
            insert_raw_job(&c, j, 16);
            c.execute(
                "INSERT INTO campaign_jobs (campaign, job_id, active) VALUES ('with', ?1, 1)",
                [&j.identity.id],
            )
            .unwrap();
        }
    }
    let store = Store::open(&old).unwrap();
    assert_eq!(store.schema_version().unwrap(), SCHEMA_VERSION);
    assert_eq!(labels(&store, "with"), w);
}

/// Issue 13, item 1: a stage's bits may not depend on where its chunks end, and a chunk
/// starts with a fresh refactorisation, so every chunk must end on a multiple of the
/// refresh interval, also with the default checkpoint interval (1000 was not a multiple of a
/// refresh of 16: the same job gave two content hashes for `every_steps` unset and 2000).
#[test]
fn the_default_checkpoint_interval_is_a_multiple_of_the_refresh_interval() {
    for (refresh, expected) in [
        (8u64, 1000u64),
        (16, 1008),
        (7, 1001),
        (1000, 1000),
        (1500, 1500),
    ] {
        let text = TINY
            .replace("[checkpoint]\nevery_steps = 16\n", "")
            .replace(
                "time_step_us = 0.001",
                &format!("time_step_us = 0.001\njacobian_refresh_steps = {refresh}"),
            );
        let s = spec(&text);
        assert_eq!(s.checkpoint_every, expected, "refresh {refresh}");
        assert!(s.checkpoint_every.is_multiple_of(refresh));
    }
}

/// Issue 13, item 14: the migrations are numbered 1, 2, ... in order, each is a file of
/// schema/ named after its number, every file of schema/ is a migration, and the version
/// this program writes is the last one's.
#[test]
fn migrations_are_consecutive_cover_the_schema_folder_and_set_the_version() {
    use turfsim::campaign::store::MIGRATIONS;
    let dir = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("schema");
    for (i, (n, name, sql)) in MIGRATIONS.iter().enumerate() {
        assert_eq!(*n as usize, i + 1, "{name}");
        assert!(name.starts_with(&format!("{n:04}_")), "{name}");
        assert_eq!(&std::fs::read_to_string(dir.join(name)).unwrap(), sql);
    }
    let mut files: Vec<String> = std::fs::read_dir(&dir)
        .unwrap()
        .flatten()
        .map(|e| e.file_name().to_string_lossy().to_string())
        .filter(|f| f.ends_with(".sql"))
        .collect();
    files.sort();
    let listed: Vec<String> = MIGRATIONS.iter().map(|m| m.1.to_string()).collect();
    assert_eq!(files, listed, "every schema/*.sql file is a migration");
    assert_eq!(SCHEMA_VERSION, MIGRATIONS.last().unwrap().0);
}

/// Issue 13, item 6: a job whose stage panics is marked failed with the panic's message and
/// the run goes on to the next job (the heartbeat thread kept `campaign run` waiting
/// forever). Run in a thread with a deadline, so the old behaviour fails instead of hanging.
#[test]
fn a_panicking_job_fails_with_its_message_and_the_run_goes_on() {
    let dir = tempfile::tempdir().unwrap();
    let ledger = dir.path().join("ledger.sqlite");
    let mut store = Store::open(&ledger).unwrap();
    store.plan(&spec(TINY)).unwrap();
    drop(store);
    let (tx, rx) = std::sync::mpsc::channel();
    let l = ledger.clone();
    std::thread::spawn(move || {
        let exec = FakeExecutor {
            panic_at: Some((StageKind::Relax, 5)),
            ..FakeExecutor::default()
        };
        let _ = tx.send(run_with(&l, exec).map_err(|e| e.to_string()));
    });
    let sum = rx
        .recv_timeout(Duration::from_secs(120))
        .expect("the run ends (it hung on a panicking job before)")
        .expect("the run itself succeeds");
    assert_eq!((sum.done, sum.failed), (0, 2), "both jobs panic in relax");
    let store = Store::open_existing(&ledger).unwrap();
    let summaries = store.job_summaries().unwrap();
    assert!(
        summaries.iter().all(|j| j.state == JobState::Failed),
        "{summaries:?}"
    );
    let conn = rusqlite::Connection::open(&ledger).unwrap();
    let errors: Vec<String> = conn
        .prepare("SELECT error FROM jobs ORDER BY seq")
        .unwrap()
        .query_map([], |r| r.get(0))
        .unwrap()
        .map(|r| r.unwrap())
        .collect();
    for e in &errors {
        assert!(
            e.contains("panicked") && e.contains("injected panic"),
            "{e}"
        );
    }
}

/// Issue 13, item 16: the README shows the real demo campaign file (its old sample lacked
/// keys, and copying it failed with `missing field walk_step_um`).
#[test]
fn the_readme_shows_the_shipped_demo_campaign_file() {
    let root = PathBuf::from(env!("CARGO_MANIFEST_DIR"));
    let readme = std::fs::read_to_string(root.join("README.md")).unwrap();
    let demo = std::fs::read_to_string(root.join("campaigns/demo.toml")).unwrap();
    assert!(
        readme.contains(&format!("```toml\n{demo}```")),
        "README's demo.toml block differs from campaigns/demo.toml"
    );
}

/// Issue 13, item 7: a job folder replaced by a regular file stops that job with a message
/// naming the path (it aborted the whole run with `File exists (os error 17)`); the others
/// run. Issue 30: that is a fault of the machine, not the job's result: the job is tried
/// again, then left pending (not failed) with the fault noted.
#[test]
fn a_job_folder_that_is_a_file_stops_that_job_only_and_does_not_fail_it() {
    let dir = tempfile::tempdir().unwrap();
    let ledger = dir.path().join("ledger.sqlite");
    let s = spec(TINY);
    let mut store = Store::open(&ledger).unwrap();
    store.plan(&s).unwrap();
    drop(store);
    std::fs::create_dir_all(dir.path().join("jobs")).unwrap();
    let blocked = dir.path().join("jobs").join(&s.jobs[0].identity.id);
    std::fs::write(&blocked, "not a folder\n").unwrap();
    let sum = run_with(&ledger, FakeExecutor::default()).expect("the run goes on");
    assert_eq!((sum.done, sum.failed), (1, 0));
    assert_eq!(sum.faulted.len(), 1, "{sum:?}");
    assert_eq!(sum.faulted[0].0, s.jobs[0].identity.id);
    let conn = rusqlite::Connection::open(&ledger).unwrap();
    let (state, err): (String, String) = conn
        .query_row(
            "SELECT state, error FROM jobs WHERE id = ?1",
            [&s.jobs[0].identity.id],
            |r| Ok((r.get(0)?, r.get(1)?)),
        )
        .unwrap();
    assert_eq!(state, "pending");
    assert!(err.contains(&blocked.display().to_string()), "{err}");
    // Once the path is cleared, the next run does the job.
    std::fs::remove_file(&blocked).unwrap();
    let sum = run_with(&ledger, FakeExecutor::default()).unwrap();
    assert_eq!((sum.done, sum.failed, sum.faulted.len()), (1, 0, 0));
}

#[test]
fn a_ledger_takes_the_results_of_one_executor_only() {
    let dir = tempfile::tempdir().unwrap();
    let ledger = dir.path().join("l.sqlite");
    let mut store = Store::open(&ledger).unwrap();
    store.plan(&spec(TINY)).unwrap();
    let name = store.campaign_names().unwrap().remove(0);
    let a = store
        .claim("a", Duration::from_secs(30), "physics")
        .unwrap()
        .unwrap();
    let mix = store.claim("b", Duration::from_secs(30), "fake");
    let Err(StoreError::ExecutorMix { recorded, this, .. }) = mix else {
        panic!("a fake claim on a physics ledger was not refused: {mix:?}");
    };
    assert_eq!((recorded.as_str(), this.as_str()), ("physics", "fake"));
    assert!(matches!(
        store.check_executor("fake"),
        Err(StoreError::ExecutorMix { .. })
    ));
    assert!(matches!(
        store.slurm_reserve(&name, "{}", 10, false, "fake"),
        Err(StoreError::ExecutorMix { .. })
    ));
    let st = store.status().unwrap();
    assert_eq!(st.jobs["pending"], 1, "nothing changed by the refusals");
    assert_eq!(st.jobs["running"], 1);
    // The same executor goes on.
    let b = store
        .claim("b", Duration::from_secs(30), "physics")
        .unwrap()
        .unwrap();
    assert_ne!(a.lease.job_id, b.lease.job_id);
}

#[test]
fn ledger_errors_say_what_happened_and_what_to_do() {
    let err = |code: i32| {
        StoreError::Sql {
            path: PathBuf::from("/data/camp/ledger.sqlite"),
            cause: rusqlite::Error::SqliteFailure(rusqlite::ffi::Error::new(code), None),
        }
        .to_string()
    };
    let ro = err(rusqlite::ffi::SQLITE_READONLY);
    assert!(ro.contains("/data/camp is not writable"), "{ro}");
    assert!(ro.contains("status included"), "{ro}");
    let full = err(rusqlite::ffi::SQLITE_FULL);
    assert!(
        full.contains("the disk holding /data/camp is full"),
        "{full}"
    );
    assert!(full.contains("the ledger is intact"), "{full}");
    // The cause is printed once.
    assert_eq!(full.matches("full").count(), 2, "{full}");
}

#[test]
fn a_kept_engine_gives_the_bits_of_a_fresh_one_per_chunk() {
    // The physics executor keeps each worker thread's engine between advance calls of the
    // same stage; a resumed job starts with a fresh one. Both must give the same bits.
    let text = PhysicsCampaign {
        name: "keep",
        densities: "[50]",
        relax_time_us: "0.002",
        compress_speed: Some("10.0"),
        every_steps: 96,
        wants: r#"["modulus"]"#,
    }
    .toml();
    let s = spec(&text);
    let job = &s.jobs[0].params;
    let ex = campaign::physics::PhysicsExecutor;
    let generated = ex.start(job, StageKind::Generate, None).unwrap();
    let relax_then_compress = |fresh_every_chunk: bool, threads: usize| {
        campaign::physics::PhysicsExecutor::forget_kept_engine();
        let mut prev = generated.clone();
        let mut hashes = Vec::new();
        for kind in [StageKind::Relax, StageKind::Compress] {
            let mut st = ex.start(job, kind, Some(&prev)).unwrap();
            while !st.done {
                let n = 96 - st.stage_step % 96;
                ex.advance(job, &mut st, n, threads).unwrap();
                if fresh_every_chunk {
                    campaign::physics::PhysicsExecutor::forget_kept_engine();
                }
            }
            hashes.push(ckpt::state_content_hash(&st));
            prev = st;
        }
        hashes
    };
    let kept = relax_then_compress(false, 1);
    assert_eq!(
        kept,
        relax_then_compress(true, 1),
        "kept against fresh, 1 thread"
    );
    assert_eq!(kept, relax_then_compress(false, 2), "kept, 2 threads");
    assert_eq!(kept, relax_then_compress(true, 2), "fresh, 2 threads");
}

/// A run killed a moment ago holds leases that have not expired: the next run on the same
/// host releases those of its dead processes at once and resumes them first, and leaves
/// alone the leases of live processes and of other hosts.
#[test]
fn leases_of_dead_workers_of_this_host_are_released_at_once() {
    let dir = tempfile::tempdir().unwrap();
    let ledger = dir.path().join("l.sqlite");
    let mut store = Store::open(&ledger).unwrap();
    store.plan(&spec(TINY)).unwrap();
    let hour = Duration::from_secs(3600);
    let dead = store.claim("vm:4000000:0", hour, "fake").unwrap().unwrap();
    let elsewhere = store
        .claim("other:4000000:0", hour, "fake")
        .unwrap()
        .unwrap();
    assert!(
        store.claim("vm:7:1", hour, "fake").unwrap().is_none(),
        "both leased"
    );
    // On host "other" nothing is ours; on "vm" a live pid keeps its lease.
    assert!(
        store
            .expire_dead_local_leases("vm", &|_| true)
            .unwrap()
            .is_empty()
    );
    let released = store
        .expire_dead_local_leases("vm", &|pid| pid != 4000000)
        .unwrap();
    assert_eq!(released, vec![dead.lease.job_id.clone()]);
    let again = store.claim("vm:7:0", hour, "fake").unwrap().unwrap();
    assert_eq!(again.lease.job_id, dead.lease.job_id);
    assert_eq!(again.reclaimed_from.as_deref(), Some("vm:4000000:0"));
    assert!(store.claim("vm:7:1", hour, "fake").unwrap().is_none());
    let st = store.status().unwrap();
    assert!(
        st.running
            .iter()
            .any(|r| r.id == elsewhere.lease.job_id
                && r.worker.as_deref() == Some("other:4000000:0"))
    );
}

/// A ledger written before model 7 leaves `friction_projected_passes` and
/// `friction_anderson_depth` out of a job's `params_json` when they were 0 (model 6's
/// friction): decoded, they are 0 again, not model 7's 16 and 4; a text that has them keeps
/// its values.
#[test]
fn a_model_6_ledger_row_decodes_as_model_6_friction() {
    let s = spec(TINY);
    let p = &s.jobs[0].params;
    assert_eq!(p.model.friction_projected_passes, 16);
    let mut v = serde_json::to_value(p).unwrap();
    let model = v["model"].as_object_mut().unwrap();
    model.remove("friction_projected_passes").unwrap();
    model.remove("friction_anderson_depth").unwrap();
    model.insert("friction_sweeps".into(), serde_json::Value::from(4));
    let old = turfsim::campaign::store::decode_params(&v.to_string()).unwrap();
    assert_eq!(old.model.friction_projected_passes, 0);
    assert_eq!(old.model.friction_anderson_depth, 0);
    assert_eq!(old.model.friction_sweeps, 4);
    let new = turfsim::campaign::store::decode_params(&serde_json::to_string(p).unwrap()).unwrap();
    assert_eq!(&new, p);
}

/// A ledger written before model 8 has no `friction_linear_passes` in a job's
/// `params_json`: decoded, it is false (model 7's passes, each projected), not model 8's
/// default; a text written by model 8 has the key, true or false.
#[test]
fn a_model_7_ledger_row_decodes_as_model_7_passes() {
    let s = spec(TINY);
    let p = &s.jobs[0].params;
    assert!(p.model.friction_linear_passes, "model 8's default");
    let mut v = serde_json::to_value(p).unwrap();
    let model = v["model"].as_object_mut().unwrap();
    model
        .remove("friction_linear_passes")
        .expect("written by model 8");
    let old = turfsim::campaign::store::decode_params(&v.to_string()).unwrap();
    assert!(!old.model.friction_linear_passes);
    let mut off = p.clone();
    off.model.friction_linear_passes = false;
    let text = serde_json::to_string(&off).unwrap();
    assert!(text.contains("\"friction_linear_passes\":false"), "{text}");
    assert_eq!(turfsim::campaign::store::decode_params(&text).unwrap(), off);
}

/// A `[model]` key the model leaves unread (the Anderson depth without projected passes,
/// model 6's friction) does not make other jobs: it goes back to its default, with a note,
/// and the ids are those of the file without it.
#[test]
fn a_model_key_left_unread_makes_no_other_job() {
    let model6 = "time_step_us = 0.001\nfriction_projected_passes = 0\nfriction_sweeps = 4";
    let plain = spec(&TINY.replace("time_step_us = 0.001", model6));
    let with_depth = spec(&TINY.replace(
        "time_step_us = 0.001",
        &format!("{model6}\nfriction_anderson_depth = 0"),
    ));
    assert_eq!(plain.jobs[0].identity.id, with_depth.jobs[0].identity.id);
    assert_eq!(with_depth.jobs[0].params.model.friction_anderson_depth, 4);
    assert_eq!(with_depth.jobs[0].params.model.friction_projected_passes, 0);
    assert!(
        with_depth
            .notes
            .iter()
            .any(|n| n.contains("`model.friction_anderson_depth` is not read")),
        "{:?}",
        with_depth.notes
    );
    assert!(plain.notes.iter().all(|n| !n.contains("is not read")));
    // Read where the passes are: another job.
    let passes = spec(&TINY.replace(
        "time_step_us = 0.001",
        "time_step_us = 0.001\nfriction_anderson_depth = 0",
    ));
    assert_ne!(passes.jobs[0].identity.id, spec(TINY).jobs[0].identity.id);
    assert!(passes.notes.iter().all(|n| !n.contains("is not read")));
}
