//! Stages addressed by content (issue 28, item 1) and campaign series (item 2), with the
//! fake executor through the binary: a speed series relaxes each turf once and every
//! compression ends at the bits of a campaign that relaxes for itself; kill -9 while a
//! shared relaxation is computed, then resume, gives the same bits and still one
//! relaxation per turf; a time-step series of the compression alone shares the
//! relaxations; a ledger of schema 6 is migrated with stage ids; the report prints the
//! paired tables.

use std::path::Path;
use std::process::{Child, Stdio};

use turfsim::campaign::Store;
use turfsim::campaign::identity::stage_identities;
use turfsim::campaign::spec::CampaignSpec;
use turfsim::campaign::store::{CheckpointRow, MIGRATIONS, SCHEMA_VERSION};
use turfsim::sim::StageKind;

mod common;
use common::{Camp, FakeCampaign, fake_reference, final_hashes, ok, wait_for};

const SPEEDS: [&str; 4] = ["10.0", "3.0", "1.0", "0.3"];

fn series_text(name: &str, realizations: u32, key: &str, values: &[&str]) -> String {
    let sampling = format!("realizations = {realizations}");
    let tail = format!(
        "\n[series]\nkey = \"{key}\"\nvalues = [{}]\n",
        values.join(", ")
    );
    FakeCampaign {
        name,
        sampling: &sampling,
        tail: &tail,
        ..Default::default()
    }
    .toml()
}

/// The campaign of one speed, without a series: it relaxes its own turfs.
fn single_speed_text(realizations: u32, speed: &str) -> String {
    let sampling = format!("realizations = {realizations}");
    FakeCampaign {
        name: "one",
        sampling: &sampling,
        ..Default::default()
    }
    .toml()
    .replace(
        "speed_um_per_us = 1.0",
        &format!("speed_um_per_us = {speed}"),
    )
}

/// (stage, done, reused) of `campaign status --json`.
fn stage_counts(c: &Camp) -> Vec<(String, u64, u64)> {
    let out = ok(c.cmd(&["status", "--json"]).output().unwrap());
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    v["stages"]
        .as_array()
        .unwrap()
        .iter()
        .map(|s| {
            (
                s["stage"].as_str().unwrap().to_string(),
                s["done"].as_u64().unwrap(),
                s["reused"].as_u64().unwrap(),
            )
        })
        .collect()
}

fn counts_of(c: &Camp, stage: &str) -> (u64, u64) {
    stage_counts(c)
        .into_iter()
        .find(|(s, _, _)| s == stage)
        .map(|(_, d, r)| (d, r))
        .unwrap()
}

/// Every checkpoint row of every job.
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

/// The relaxation-end files the ledger's jobs start their compressions from (distinct).
fn relax_end_files(c: &Camp) -> std::collections::BTreeSet<String> {
    checkpoints(c)
        .into_iter()
        .filter(|(_, r)| r.stage == StageKind::Relax && r.stage_done)
        .map(|(_, r)| r.path)
        .collect()
}

#[test]
fn a_speed_series_relaxes_each_turf_once_with_the_bits_of_its_own_relaxation() {
    let text = series_text("speeds", 3, "compress.speed_um_per_us", &SPEEDS);
    let spec = CampaignSpec::from_str_named(&text, Path::new("s.toml")).unwrap();
    assert_eq!(spec.jobs.len(), 12);
    // One relaxation identity per turf, four compression identities per turf.
    let relax: std::collections::BTreeSet<String> = spec
        .jobs
        .iter()
        .map(|j| stage_identities(&j.params)[1].id.clone())
        .collect();
    let compress: std::collections::BTreeSet<String> = spec
        .jobs
        .iter()
        .map(|j| stage_identities(&j.params)[2].id.clone())
        .collect();
    assert_eq!((relax.len(), compress.len()), (3, 12));

    let c = Camp::planned("s.toml", &text);
    ok(c.cmd(&["run", "--workers", "2"]).output().unwrap());
    assert_eq!(counts_of(&c, "relax"), (12, 9), "3 computed, 9 reused");
    assert_eq!(counts_of(&c, "generate"), (12, 9));
    assert_eq!(counts_of(&c, "compress"), (12, 0));
    assert_eq!(relax_end_files(&c).len(), 3, "three relaxations computed");
    let text_status = ok(c.cmd(&["status"]).output().unwrap());
    assert!(String::from_utf8_lossy(&text_status.stdout).contains("reused"));

    // Each compression ends where the campaign of its speed alone ends (same job ids: the
    // variant label is not hashed).
    let got = final_hashes(&c.ledger);
    for speed in SPEEDS {
        for (id, hash) in fake_reference(&single_speed_text(3, speed)) {
            let mine = got.iter().find(|(i, _)| *i == id).unwrap_or_else(|| {
                panic!("the series has no job {id} of speed {speed}");
            });
            assert_eq!(&mine.1, &hash, "speed {speed}, job {id}");
        }
    }

    // The report prints the paired tables of the series.
    let out = c.ledger.parent().unwrap().join("report");
    ok(c.cmd(&["report"]).arg("--out").arg(&out).output().unwrap());
    let md = std::fs::read_to_string(out.join("report.md")).unwrap();
    assert!(
        md.contains("## Variants: compressions against the reference \"speed_um_per_us=10.0\""),
        "{md}"
    );
    assert!(md.contains("Paired differences between neighbours"), "{md}");
    let csv = std::fs::read_to_string(out.join("variants_compression.csv")).unwrap();
    assert!(
        csv.lines()
            .any(|l| l.contains(",vs_reference,speed_um_per_us=0.3,"))
    );
    assert!(
        csv.lines()
            .any(|l| l.contains(",vs_previous,speed_um_per_us=0.3,speed_um_per_us=1.0,3,"))
    );
}

#[test]
fn a_second_campaign_in_the_same_ledger_reuses_the_first_ones_relaxations() {
    let a = single_speed_text(2, "1.0");
    let c = Camp::planned("a.toml", &a);
    ok(c.cmd(&["run"]).output().unwrap());
    let b = single_speed_text(2, "3.0").replace("name = \"one\"", "name = \"two\"");
    let fb = c.dir.path().join("b.toml");
    std::fs::write(&fb, &b).unwrap();
    ok(c.cmd(&["plan"]).arg(&fb).output().unwrap());
    ok(c.cmd(&["run"]).output().unwrap());
    assert_eq!(counts_of(&c, "relax"), (4, 2));
    assert_eq!(relax_end_files(&c).len(), 2);
    let want = fake_reference(&b);
    let got = final_hashes(&c.ledger);
    for w in &want {
        assert!(got.contains(w), "job {} of the second campaign", w.0);
    }
}

#[test]
fn a_time_step_series_of_the_compression_shares_the_relaxations() {
    let values = ["0.001", "0.0005"];
    let text = series_text("dt", 2, "compress.model.time_step_us", &values);
    let spec = CampaignSpec::from_str_named(&text, Path::new("s.toml")).unwrap();
    // The reference value is [model]'s: its jobs are the jobs of the file without series.
    let plain =
        CampaignSpec::from_str_named(&single_speed_text(2, "1.0"), Path::new("p.toml")).unwrap();
    let ids: Vec<&str> = spec
        .jobs
        .iter()
        .filter(|j| j.params.variant == "time_step_us=0.001")
        .map(|j| j.identity.id.as_str())
        .collect();
    let plain_ids: Vec<&str> = plain.jobs.iter().map(|j| j.identity.id.as_str()).collect();
    assert_eq!(ids, plain_ids);
    let half = spec
        .jobs
        .iter()
        .find(|j| j.params.variant == "time_step_us=0.0005")
        .unwrap();
    assert!(
        half.identity
            .canonical
            .contains("compress.model.time_step_us=f64:")
    );
    assert_eq!(half.params.relax_model().time_step_us, 0.001);
    assert_eq!(half.params.compress_model().time_step_us, 0.0005);

    let c = Camp::planned("s.toml", &text);
    ok(c.cmd(&["run"]).output().unwrap());
    assert_eq!(counts_of(&c, "relax"), (4, 2));
    let got = final_hashes(&c.ledger);
    let distinct: std::collections::BTreeSet<&String> = got.iter().map(|(_, h)| h).collect();
    assert_eq!(distinct.len(), 4, "the step changes the compression");
}

fn spawn_run(c: &Camp, args: &[&str]) -> Child {
    let mut k = c.cmd(&["run", "--lease-secs", "1"]);
    k.args(args)
        .env("TURFSIM_FAKE_STEP_SLEEP_US", "1500")
        .stdout(Stdio::null())
        .stderr(Stdio::piped());
    k.spawn().unwrap()
}

#[test]
fn kill9_during_a_shared_relaxation_then_resume_gives_the_same_bits_and_one_relaxation() {
    let text = series_text("k", 1, "compress.speed_um_per_us", &SPEEDS[..3]);
    let want = fake_reference(&text);
    let c = Camp::planned("s.toml", &text);
    // Two workers: one computes the shared relaxation, the other finds every job waiting
    // for it.
    let mut ch = spawn_run(&c, &["--workers", "2"]);
    wait_for(&mut ch, "3 relax checkpoints", || {
        checkpoints(&c)
            .iter()
            .filter(|(_, r)| r.stage == StageKind::Relax)
            .count()
            >= 3
    });
    ch.kill().unwrap();
    let _ = ch.wait_with_output().unwrap();
    let relaxing: std::collections::BTreeSet<String> = checkpoints(&c)
        .into_iter()
        .filter(|(_, r)| r.stage == StageKind::Relax)
        .map(|(id, _)| id)
        .collect();
    assert_eq!(
        relaxing.len(),
        1,
        "only one job computes the shared relaxation"
    );

    ok(c.cmd(&["resume", "--lease-secs", "1", "--workers", "2"])
        .output()
        .unwrap());
    assert_eq!(
        final_hashes(&c.ledger),
        want,
        "interrupted + resumed = uninterrupted"
    );
    assert_eq!(counts_of(&c, "relax"), (3, 2));
    assert_eq!(relax_end_files(&c).len(), 1);
}

/// A WAL ledger at schema `version`, as that turfsim left it.
fn ledger_at_version(path: &Path, version: u32) -> rusqlite::Connection {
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

#[test]
fn a_schema_6_ledger_is_migrated_with_stage_ids_and_then_shares() {
    let text = series_text("old", 1, "compress.speed_um_per_us", &["1.0", "3.0"]);
    let spec = CampaignSpec::from_str_named(&text, Path::new("s.toml")).unwrap();
    let dir = tempfile::tempdir().unwrap();
    let file = dir.path().join("s.toml");
    std::fs::write(&file, &text).unwrap();
    let ledger = dir.path().join("run").join("ledger.sqlite");
    std::fs::create_dir_all(ledger.parent().unwrap()).unwrap();
    {
        // The jobs as a schema-6 plan wrote them.
        let c = ledger_at_version(&ledger, 6);
        c.execute(
            "INSERT INTO campaigns (name, spec_path, spec_blake3, planned_at) VALUES ('old', 's.toml', 'x', 0)",
            [],
        )
        .unwrap();
        for j in &spec.jobs {
            let mut p = j.params.clone();
            p.variant.clear();
            c.execute(
                "INSERT INTO jobs (id, canonical, params_json, ckpt_every, ckpt_keep, created_at)
                 VALUES (?1, ?2, ?3, 24, 3, 0)",
                rusqlite::params![
                    j.identity.id,
                    j.identity.canonical,
                    serde_json::to_string(&p).unwrap()
                ],
            )
            .unwrap();
            for (ord, s) in j.params.stages.iter().enumerate() {
                c.execute(
                    "INSERT INTO job_stages (job_id, ord, stage) VALUES (?1, ?2, ?3)",
                    rusqlite::params![j.identity.id, ord as i64, s.name()],
                )
                .unwrap();
            }
            c.execute(
                "INSERT INTO campaign_jobs (campaign, job_id, variant) VALUES ('old', ?1, ?2)",
                rusqlite::params![j.identity.id, j.params.variant],
            )
            .unwrap();
        }
    }
    let s = Store::open(&ledger).unwrap();
    assert_eq!(s.schema_version().unwrap(), SCHEMA_VERSION);
    drop(s);
    let c = rusqlite::Connection::open(&ledger).unwrap();
    let unset: i64 = c
        .query_row(
            "SELECT COUNT(*) FROM job_stages WHERE stage_id IS NULL",
            [],
            |r| r.get(0),
        )
        .unwrap();
    assert_eq!(unset, 0, "every planned stage has its id");
    let for_job: String = c
        .query_row(
            "SELECT stage_id FROM job_stages WHERE job_id = ?1 AND ord = 1",
            [&spec.jobs[0].identity.id],
            |r| r.get(0),
        )
        .unwrap();
    assert_eq!(for_job, stage_identities(&spec.jobs[0].params)[1].id);
    drop(c);
    let camp = Camp { dir, file, ledger };
    ok(camp.cmd(&["run"]).output().unwrap());
    assert_eq!(counts_of(&camp, "relax"), (2, 1));
    assert_eq!(final_hashes(&camp.ledger), fake_reference(&text));
}

#[test]
fn a_job_of_an_old_ledger_started_at_another_punch_speed_keeps_its_stages_to_itself() {
    let text = series_text("old", 1, "compress.speed_um_per_us", &["1.0", "3.0"]);
    let spec = CampaignSpec::from_str_named(&text, Path::new("s.toml")).unwrap();
    let dir = tempfile::tempdir().unwrap();
    let ledger = dir.path().join("l.sqlite");
    {
        let c = ledger_at_version(&ledger, 6);
        for j in &spec.jobs {
            c.execute(
                "INSERT INTO jobs (id, canonical, params_json, ckpt_every, ckpt_keep, created_at)
                 VALUES (?1, ?2, ?3, 24, 3, 0)",
                rusqlite::params![
                    j.identity.id,
                    j.identity.canonical,
                    serde_json::to_string(&j.params).unwrap()
                ],
            )
            .unwrap();
            for (ord, s) in j.params.stages.iter().enumerate() {
                c.execute(
                    "INSERT INTO job_stages (job_id, ord, stage) VALUES (?1, ?2, ?3)",
                    rusqlite::params![j.identity.id, ord as i64, s.name()],
                )
                .unwrap();
            }
            c.execute(
                "INSERT INTO checkpoints (job_id, ord, stage, step, path, blake3, content_hash, stage_done, created_at)
                 VALUES (?1, 0, 'generate', 0, 'x', 'y', 'z', 1, 0)",
                [&j.identity.id],
            )
            .unwrap();
        }
    }
    let _ = Store::open(&ledger).unwrap();
    let c = rusqlite::Connection::open(&ledger).unwrap();
    let ids: Vec<(String, Option<String>)> = {
        let mut q = c
            .prepare("SELECT job_id, stage_id FROM job_stages WHERE ord = 1")
            .unwrap();
        q.query_map([], |r| Ok((r.get(0)?, r.get(1)?)))
            .unwrap()
            .collect::<Result<_, _>>()
            .unwrap()
    };
    for (id, stage) in ids {
        let j = spec.jobs.iter().find(|j| j.identity.id == id).unwrap();
        // Started at 1 m/s before stage identities: its relaxation state carried the speed.
        assert_eq!(
            stage.is_none(),
            j.params.compress.as_ref().unwrap().speed_um_per_us != 3.0,
            "{}",
            j.params.variant
        );
    }
}

/// Write `text` as `<d>/<name>.toml`, plan it into `<d>/<name>/l.sqlite` and run it with the
/// physics executor; the ledger's path.
fn physics_plan_run(d: &Path, name: &str, text: &str) -> std::path::PathBuf {
    let file = d.join(format!("{name}.toml"));
    std::fs::write(&file, text).unwrap();
    let db = d.join(name).join("l.sqlite");
    let dbs = db.to_str().unwrap();
    common::turfsim_physics(
        d,
        &["campaign", "plan", file.to_str().unwrap(), "--db", dbs],
    );
    common::turfsim_physics(d, &["campaign", "run", "--db", dbs]);
    db
}

/// The physics executor: a punch-speed series shares its relaxation, and the compression at
/// 10 m/s ends at the bits of a campaign at 10 m/s that relaxes for itself (the relaxed
/// state carries no punch speed; the compression sets its own).
#[test]
fn physics_a_shared_relaxation_gives_the_bits_of_an_own_one() {
    use common::PhysicsCampaign;
    let at = |speed: &str| {
        PhysicsCampaign {
            name: "p",
            densities: "[50]",
            relax_time_us: "0.004",
            compress_speed: Some(speed),
            every_steps: 200,
            wants: r#"["modulus"]"#,
        }
        .toml()
    };
    let series =
        at("3.0") + "\n[series]\nkey = \"compress.speed_um_per_us\"\nvalues = [3.0, 10.0]\n";
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let hashes = |name: &str, text: &str| final_hashes(&physics_plan_run(d, name, text));
    let got = hashes("series", &series);
    let db = d.join("series").join("l.sqlite");
    let st = Store::open_existing(&db).unwrap().status().unwrap();
    let relax = st.stages.iter().find(|s| s.stage == "relax").unwrap();
    assert_eq!((relax.done, relax.reused), (2, 1));
    for speed in ["3.0", "10.0"] {
        for w in hashes(&format!("own{}", speed.replace('.', "_")), &at(speed)) {
            assert!(
                got.contains(&w),
                "speed {speed}: job {} of its own campaign",
                w.0
            );
        }
    }
}

/// A shared stage end whose file was damaged after it was written: the job that would start
/// from it finds it unusable (blake3), computes the stage itself, and ends at the bits of
/// its own campaign; the damaged file is no stage's end any more.
#[test]
fn a_damaged_shared_relaxation_is_computed_again_with_the_same_bits() {
    let a = single_speed_text(1, "1.0");
    let c = Camp::planned("a.toml", &a);
    ok(c.cmd(&["run"]).output().unwrap());
    let files = relax_end_files(&c);
    assert_eq!(files.len(), 1);
    let p = c
        .ledger
        .parent()
        .unwrap()
        .join(files.iter().next().unwrap());
    let mut bytes = std::fs::read(&p).unwrap();
    let i = bytes.len() / 2;
    bytes[i] ^= 0x40;
    std::fs::write(&p, bytes).unwrap();

    let b = single_speed_text(1, "3.0").replace("name = \"one\"", "name = \"two\"");
    let fb = c.dir.path().join("b.toml");
    std::fs::write(&fb, &b).unwrap();
    ok(c.cmd(&["plan"]).arg(&fb).output().unwrap());
    let out = ok(c.cmd(&["run"]).output().unwrap());
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("blake3 mismatch"), "{err}");
    let want = fake_reference(&b);
    let got = final_hashes(&c.ledger);
    assert!(got.contains(&want[0]), "{got:?} vs {want:?}");
    assert_eq!(
        counts_of(&c, "relax"),
        (2, 0),
        "the second job relaxed itself"
    );
    assert_eq!(relax_end_files(&c).len(), 2);
}

/// Each stage's model carries exactly the keys the stage reads (job.rs): the generation's
/// the generator's keys, the relaxation's all but the punch's, the compression's its
/// overrides and the `[compress]` speed.
#[test]
fn each_stage_runs_under_exactly_the_model_keys_it_reads() {
    use turfsim::campaign::job::{COMPRESSION_ONLY_MODEL_KEYS, GENERATION_MODEL_KEYS};
    use turfsim::model::ModelParams;
    let text = single_speed_text(1, "2.0").replace(
        "[model]\ntime_step_us = 0.001",
        "[model]\ntime_step_us = 0.001\nouter_diameter_um = 0.021\nlj_sigma_um = 1.2e-3\n\
         lj_r_min_um = 1.1e-3\ncutoff_um = 2.6e-3\nmass_per_length_fg_per_um = 0.2\n\
         constraint_tol = 1e-9\nfriction_mu = 0.5\npunch_stick = \"rigid\"",
    ) + "";
    let text = text.replace(
        "speed_um_per_us = 2.0",
        "speed_um_per_us = 2.0\nmodel = { damping_rate_per_us = 10.0, time_step_us = 5e-4 }",
    );
    let spec = CampaignSpec::from_str_named(&text, Path::new("m.toml")).unwrap();
    let p = &spec.jobs[0].params;
    let fields = |m: &ModelParams| -> Vec<(String, String)> {
        let t = toml::Table::try_from(m).unwrap();
        t.into_iter().map(|(k, v)| (k, v.to_string())).collect()
    };
    let (job, default) = (fields(&p.model), fields(&ModelParams::default()));
    for ((k, g), (_, d)) in fields(&p.generation_model()).iter().zip(&default) {
        let want = if GENERATION_MODEL_KEYS.contains(&k.as_str()) {
            &job.iter().find(|(j, _)| j == k).unwrap().1
        } else {
            d
        };
        assert_eq!(g, want, "generation, {k}");
    }
    for ((k, r), (_, d)) in fields(&p.relax_model()).iter().zip(&default) {
        let want = if COMPRESSION_ONLY_MODEL_KEYS.contains(&k.as_str()) {
            d
        } else {
            &job.iter().find(|(j, _)| j == k).unwrap().1
        };
        assert_eq!(r, want, "relaxation, {k}");
    }
    let c = p.compress_model();
    assert_eq!(c.punch_speed_um_per_us, 2.0);
    assert_eq!(c.time_step_us, 5e-4);
    assert_eq!(c.damping_rate_per_us, 10.0);
    assert_eq!(c.friction_mu, 0.5);
    assert_eq!(p.relax_model().time_step_us, 0.001);
    assert_eq!(
        p.relax_model().damping_rate_per_us,
        ModelParams::default().damping_rate_per_us
    );
    // The punch speed is in the compression's identity, in no other stage's.
    let ids = stage_identities(p);
    assert!(ids[2].canonical.contains("compress.speed_um_per_us="));
    for s in [&ids[0], &ids[1], &ids[2]] {
        assert!(
            !s.canonical.contains("model.punch_speed_um_per_us"),
            "{}",
            s.canonical
        );
    }
}

/// An adaptive series (a `[series]` with a tolerance) runs the values in order until two
/// neighbours agree within it, records the value that converged, and never makes the jobs
/// of the values after it; with a tolerance nothing meets, every value runs. The outcome is
/// the same for one worker or two (it depends only on the results).
#[test]
fn an_adaptive_series_stops_at_the_value_that_converged_and_records_it() {
    let adaptive = |tol: &str| {
        series_text("ad", 3, "compress.speed_um_per_us", &SPEEDS).replace(
            "values = [10.0, 3.0, 1.0, 0.3]",
            &format!("values = [10.0, 3.0, 1.0, 0.3]\ntolerance = {{ sigma_b = {tol} }}"),
        )
    };
    // Nothing meets 0.1 %: every value runs, none converged.
    let c = Camp::planned("t.toml", &adaptive("0.001"));
    let s = Store::open_existing(&c.ledger).unwrap();
    assert_eq!(
        s.job_summaries().unwrap().len(),
        6,
        "two values planned first"
    );
    drop(s);
    ok(c.cmd(&["run", "--workers", "2"]).output().unwrap());
    let s = Store::open_existing(&c.ledger).unwrap();
    let st = s.series_state("ad").unwrap().unwrap();
    assert_eq!((st.state.as_str(), st.active_values), ("exhausted", 4));
    assert_eq!(s.job_summaries().unwrap().len(), 12);
    let status =
        String::from_utf8_lossy(&ok(c.cmd(&["status"]).output().unwrap()).stdout).into_owned();
    assert!(status.contains("every value ran"), "{status}");

    // 100 %: the outcome (whatever it is) is the one the rule gives on the recorded results,
    // the values after a converged one have no jobs, and one or two workers agree.
    let mut outcomes = Vec::new();
    for workers in ["1", "2"] {
        let c = Camp::planned("t.toml", &adaptive("1.0"));
        ok(c.cmd(&["run", "--workers", workers]).output().unwrap());
        let s = Store::open_existing(&c.ledger).unwrap();
        let st = s.series_state("ad").unwrap().unwrap();
        let n_jobs = s.job_summaries().unwrap().len();
        assert_eq!(n_jobs, 3 * st.active_values);
        match st.converged.as_deref() {
            Some(name) => {
                let k = SPEEDS
                    .iter()
                    .position(|v| name == format!("speed_um_per_us={v}"))
                    .unwrap();
                assert_eq!(st.active_values, k + 2);
                assert!(st.checks.iter().all(|c| c.within || c.n < 2));
            }
            None => assert_eq!(st.active_values, 4),
        }
        let out = c.ledger.parent().unwrap().join("report");
        ok(c.cmd(&["report"]).arg("--out").arg(&out).output().unwrap());
        let md = std::fs::read_to_string(out.join("report.md")).unwrap();
        assert!(
            md.contains("## Adaptive series over `compress.speed_um_per_us`"),
            "{md}"
        );
        outcomes.push((
            st.state,
            st.converged,
            st.active_values,
            final_hashes(&c.ledger),
        ));
    }
    assert_eq!(outcomes[0], outcomes[1]);
}

/// `campaign status` reads a ledger of schema 6 as it is (not migrated): no stage is
/// reused there.
#[test]
fn status_reads_a_schema_6_ledger_without_migrating_it() {
    let dir = tempfile::tempdir().unwrap();
    let ledger = dir.path().join("l.sqlite");
    {
        let c = ledger_at_version(&ledger, 6);
        let spec = CampaignSpec::from_str_named(&single_speed_text(1, "1.0"), Path::new("o.toml"))
            .unwrap();
        let j = &spec.jobs[0];
        c.execute(
            "INSERT INTO jobs (id, canonical, params_json, ckpt_every, ckpt_keep, created_at)
             VALUES (?1, ?2, ?3, 24, 3, 0)",
            rusqlite::params![
                j.identity.id,
                j.identity.canonical,
                serde_json::to_string(&j.params).unwrap()
            ],
        )
        .unwrap();
        c.execute(
            "INSERT INTO campaigns (name, spec_path, spec_blake3, planned_at) VALUES ('one', 'o.toml', 'x', 0)",
            [],
        )
        .unwrap();
        c.execute(
            "INSERT INTO campaign_jobs (campaign, job_id) VALUES ('one', ?1)",
            [&j.identity.id],
        )
        .unwrap();
        for (ord, s) in j.params.stages.iter().enumerate() {
            c.execute(
                "INSERT INTO job_stages (job_id, ord, stage) VALUES (?1, ?2, ?3)",
                rusqlite::params![j.identity.id, ord as i64, s.name()],
            )
            .unwrap();
        }
    }
    let out = ok(common::fake_campaign_cmd(&ledger, &["status", "--json"])
        .output()
        .unwrap());
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    assert_eq!(v["stages"][1]["reused"], 0);
    ok(common::fake_campaign_cmd(&ledger, &["status"])
        .output()
        .unwrap());
    let c = rusqlite::Connection::open(&ledger).unwrap();
    let version: u32 = c
        .pragma_query_value(None, "user_version", |r| r.get(0))
        .unwrap();
    assert_eq!(version, 6);
}

/// `name`'s value in every job's recorded observables, by job id.
fn recorded(ledger: &Path, name: &str) -> Vec<(String, Option<f64>)> {
    let c = rusqlite::Connection::open(ledger).unwrap();
    let mut q = c
        .prepare(
            "SELECT j.id, (SELECT value FROM job_observables o WHERE o.job_id = j.id AND o.name = ?1)
             FROM jobs j ORDER BY j.id",
        )
        .unwrap();
    q.query_map([name], |r| Ok((r.get(0)?, r.get(1)?)))
        .unwrap()
        .collect::<Result<_, _>>()
        .unwrap()
}

/// A stage's measurements are recorded whichever run finished the stage (issue 28 item 3):
/// a job that fails during its compression and is resumed from a compression checkpoint
/// records its relaxation's measurement (the fake executor's `relax_end_step`, read from
/// the relaxation's end checkpoint), as a run without the failure does.
#[test]
fn a_job_resumed_after_its_relaxation_records_its_relaxations_measurements() {
    let text = FakeCampaign::default().toml();
    let clean = Camp::planned("c.toml", &text);
    ok(clean.cmd(&["run"]).output().unwrap());
    let want = recorded(&clean.ledger, "relax_end_step");
    assert_eq!(want.len(), 1);
    assert_eq!(want[0].1, Some(300.0), "0.3 us of 1 ns steps");

    let c = Camp::planned("c.toml", &text);
    let out = c
        .cmd(&["run"])
        .env("TURFSIM_FAKE_FAIL", "compress@30")
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        !out.status.success() && err.contains("compress at step 30"),
        "{err}"
    );
    let st = Store::open_existing(&c.ledger).unwrap().status().unwrap();
    assert_eq!(
        st.failed.len(),
        1,
        "the injected failure in the compression"
    );
    let out = ok(c.cmd(&["resume", "--retry-failed"]).output().unwrap());
    let log =
        String::from_utf8_lossy(&out.stderr).into_owned() + &String::from_utf8_lossy(&out.stdout);
    assert!(log.contains("resuming from compress step 24"), "{log}");
    assert_eq!(recorded(&c.ledger, "relax_end_step"), want);
    assert_eq!(final_hashes(&c.ledger), final_hashes(&clean.ledger));
}

/// The physics executor's relaxation stops where the equilibrium criterion first holds
/// (issue 28 item 3): on one turf, a campaign that relaxes its full 0.02 us records the
/// time t at which the criterion (loose tolerances, so that this small turf meets it within
/// the test's time) first held; the same campaign with `until_equilibrium = true` ends its
/// relaxation at exactly t (the same trajectory up to there), records the same t, and
/// ends within the tolerances. The report counts it.
#[test]
fn physics_until_equilibrium_stops_where_a_full_relaxation_records_equilibrium() {
    use common::{PhysicsCampaign, turfsim_physics};
    let criterion = "0.02\nequilibrium_window_us = 0.004\nequilibrium_drift_tol = 0.3\nequilibrium_kinetic_tol = 0.8";
    let text = |stop: bool| {
        let relax = if stop {
            format!("{criterion}\nuntil_equilibrium = true")
        } else {
            criterion.to_string()
        };
        PhysicsCampaign {
            name: "eq",
            densities: "[50]",
            relax_time_us: &relax,
            compress_speed: None,
            every_steps: 200,
            wants: r#"["table1"]"#,
        }
        .toml()
    };
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let run = |name: &str, text: &str| -> std::collections::BTreeMap<String, f64> {
        let db = physics_plan_run(d, name, text);
        let names = [
            "equilibrium_us",
            "equilibrium_drift",
            "equilibrium_kinetic",
            "relax_end_us",
        ];
        names
            .iter()
            .map(|n| {
                let v = recorded(&db, n);
                assert_eq!(v.len(), 1, "one job");
                (n.to_string(), v[0].1.unwrap_or(f64::NAN))
            })
            .collect()
    };
    let full = run("full", &text(false));
    let t = full["equilibrium_us"];
    assert!(t > 0.005 && t < 0.019, "reached mid-relaxation: {t} us");
    assert!((full["relax_end_us"] - 0.02).abs() < 1e-9, "{full:?}");
    let stopped = run("stopped", &text(true));
    assert_eq!(
        stopped["relax_end_us"].to_bits(),
        t.to_bits(),
        "{stopped:?}"
    );
    assert_eq!(stopped["equilibrium_us"].to_bits(), t.to_bits());
    assert!(stopped["equilibrium_drift"] <= 0.3 && stopped["equilibrium_kinetic"] <= 0.8);
    let out = d.join("report");
    turfsim_physics(
        d,
        &[
            "campaign",
            "report",
            "--db",
            d.join("full/l.sqlite").to_str().unwrap(),
            "--out",
            out.to_str().unwrap(),
        ],
    );
    let md = std::fs::read_to_string(out.join("report.md")).unwrap();
    assert!(md.contains("## Relaxation: equilibrium reached?"), "{md}");
    assert!(
        md.contains("1 of 1 relaxed turfs met the criterion"),
        "{md}"
    );
    let csv = std::fs::read_to_string(out.join("equilibrium.csv")).unwrap();
    assert_eq!(csv.lines().count(), 2, "{csv}");
}
