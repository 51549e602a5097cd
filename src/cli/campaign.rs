//! `turfsim campaign plan|run|resume|status|report|submit|collect|task`.
//!
//! Which ledger: `--db PATH` if given; else the campaign FILE's default
//! `runs/<name>/ledger.sqlite` (relative to the current folder); else, when `runs/` holds
//! exactly one campaign, that one.

use std::io::IsTerminal;
use std::path::PathBuf;
use std::time::Duration;

use anyhow::{Context, bail};
use clap::{Args, Subcommand};

use crate::campaign::identity::short;
use crate::campaign::slurm::{
    self, ledger::SlurmTaskStatus, options::SlurmSettings, task::TaskOutcome,
};
use crate::campaign::store::{JobState, PlanClass, Status};
use crate::campaign::{self, CampaignSpec, RunOptions, Store, resources};

/// Campaign commands.
#[derive(Debug, Subcommand)]
pub enum CampaignCmd {
    /// Expand a campaign file into jobs in the ledger (idempotent).
    Plan(PlanArgs),
    /// Run every unfinished job (resuming those with checkpoints).
    Run(RunArgs),
    /// Continue every unfinished job from its newest good checkpoint (same as run).
    Resume(RunArgs),
    /// Per-stage counts, running jobs and failures.
    Status(StatusArgs),
    /// Tables, fits and figures of the finished jobs, into `results/<campaign>/`.
    Report(ReportArgs),
    /// Differences of every compression observable between two campaigns (or ledgers) at
    /// each grid point they share, with 95 % Welch intervals (read only).
    Compare(CompareArgs),
    /// Submit the runnable jobs to a cluster scheduler as a job array (docs/slurm.md).
    Submit(SubmitArgs),
    /// Merge what Slurm array tasks wrote, and what Slurm says of them, into the ledger.
    Collect(CollectArgs),
    /// Run one Slurm array task (called by the sbatch script that `submit` writes).
    Task(TaskArgs),
    /// Verify checkpoint files and queue jobs to be redone from their newest good
    /// checkpoint (a damaged stage-end file of a finished job; then `run`).
    Redo(RedoArgs),
}

/// Options of `campaign redo`.
#[derive(Debug, Args)]
pub struct RedoArgs {
    /// Which ledger.
    #[command(flatten)]
    pub target: Target,
    /// Redo this job (its id, or a unique prefix of 6 or more characters); repeatable.
    #[arg(long = "job", value_name = "ID")]
    pub jobs: Vec<String>,
    /// Redo every finished job with a damaged or missing checkpoint file.
    #[arg(long, conflicts_with = "jobs")]
    pub damaged: bool,
}

/// Options of `campaign submit`.
#[derive(Debug, Args)]
pub struct SubmitArgs {
    /// Which ledger.
    #[command(flatten)]
    pub target: Target,
    /// Submit to Slurm as a job array (the one scheduler supported).
    #[arg(long)]
    pub slurm: bool,
    /// --partition (overrides [slurm] partition).
    #[arg(long)]
    pub partition: Option<String>,
    /// --time limit of each task, Slurm format ("30", "2:00:00", "1-00:00:00").
    #[arg(long)]
    pub time: Option<String>,
    /// Array throttle: at most M tasks at once.
    #[arg(long)]
    pub max_parallel: Option<u32>,
    /// --account.
    #[arg(long)]
    pub account: Option<String>,
    /// --cpus-per-task, also the threads each job uses.
    #[arg(long)]
    pub cpus_per_task: Option<u32>,
    /// Seconds before the time limit at which tasks get SIGUSR1 (checkpoint and stop).
    #[arg(long)]
    pub warn_secs: Option<u32>,
    /// Print the sbatch script and the jobs it would run; write and submit nothing.
    #[arg(long)]
    pub dry_run: bool,
    /// Also submit failed jobs (resumed from their newest good checkpoint).
    #[arg(long)]
    pub retry_failed: bool,
}

/// Options of `campaign collect`.
#[derive(Debug, Args)]
pub struct CollectArgs {
    /// Which ledger.
    #[command(flatten)]
    pub target: Target,
    /// Keep collecting until Slurm runs none of the tasks any more.
    #[arg(long)]
    pub wait: bool,
    /// Seconds between rounds with --wait.
    #[arg(long, default_value_t = 10.0)]
    pub poll_secs: f64,
    /// With --wait: give up (exit 1) after this many seconds.
    #[arg(long)]
    pub timeout_secs: Option<f64>,
}

/// Options of `campaign task` (written into the sbatch script by `submit`).
#[derive(Debug, Args)]
pub struct TaskArgs {
    /// Campaign folder (the ledger's folder).
    #[arg(long)]
    pub dir: PathBuf,
    /// Submission number (`slurm/<n>/`).
    #[arg(long)]
    pub submission: i64,
    /// Array index (SLURM_ARRAY_TASK_ID).
    #[arg(long)]
    pub index: u32,
    /// Threads for the job.
    #[arg(long, default_value_t = 1)]
    pub threads: usize,
}

/// Options of `campaign report`.
#[derive(Debug, Args)]
pub struct ReportArgs {
    /// Which ledger.
    #[command(flatten)]
    pub target: Target,
    /// Output folder (default `results/<campaign name>`).
    #[arg(long)]
    pub out: Option<PathBuf>,
}

/// Options of `campaign compare`.
#[derive(Debug, Args)]
pub struct CompareArgs {
    /// Ledger A (the reference).
    pub a: PathBuf,
    /// Ledger B (may be A's file, with another --campaign-b).
    pub b: PathBuf,
    /// Campaign of A (needed when A's ledger holds several).
    #[arg(long)]
    pub campaign_a: Option<String>,
    /// Campaign of B (needed when B's ledger holds several).
    #[arg(long)]
    pub campaign_b: Option<String>,
    /// Print one JSON object.
    #[arg(long)]
    pub json: bool,
}

/// Which ledger.
#[derive(Debug, Args)]
pub struct Target {
    /// Campaign file whose default ledger to use (`runs/<name>/ledger.sqlite`).
    pub file: Option<PathBuf>,
    /// Ledger file (overrides FILE).
    #[arg(long)]
    pub db: Option<PathBuf>,
}

/// Options of `campaign plan`.
#[derive(Debug, Args)]
pub struct PlanArgs {
    /// Campaign file (TOML).
    pub file: PathBuf,
    /// Ledger file (default `runs/<name>/ledger.sqlite`).
    #[arg(long)]
    pub db: Option<PathBuf>,
    /// Show which jobs would be new, unchanged or finished, and their stages; write nothing.
    #[arg(long)]
    pub dry_run: bool,
    /// Print one JSON object (docs/json.md) instead of the job table.
    #[arg(long)]
    pub json: bool,
    /// Plan even when one job needs more memory than this machine has available (a
    /// campaign for a larger machine, `campaign submit --slurm`); a warning says so.
    #[arg(long)]
    pub ignore_memory: bool,
}

/// `campaign plan --json` output: the plan (or, with `--dry-run`, what it would be).
#[derive(Debug, serde::Serialize)]
pub struct PlanOut {
    /// Campaign name (`[campaign] name`).
    pub campaign: String,
    /// True with `--dry-run`: nothing was written, the classes say what planning would do.
    pub dry_run: bool,
    /// Ledger file.
    pub ledger: String,
    /// Jobs by class: `new`, `unchanged`, `finished`, `failed`, and `retired` (jobs the
    /// campaign's previous plan listed and this one does not).
    pub counts: std::collections::BTreeMap<&'static str, usize>,
    /// The campaign's jobs in grid order (density, then angle, then realization).
    pub jobs: Vec<PlanJobOut>,
    /// Ids of the retired jobs (kept in the ledger, no longer run).
    pub retired: Vec<String>,
    /// Settings that change what runs and differ from the previous plan's
    /// (`key: <plan's value> in the plan, <file's> in the file`); the plan takes the file's.
    pub changed: Vec<String>,
    /// Remarks on the campaign file (also printed on standard error as `note: ...`).
    pub notes: Vec<String>,
    /// Peak resident memory the campaign's largest job needs, MiB: the estimate of
    /// `campaign::resources` (docs/performance.md), margin included.
    pub job_memory_mib: u64,
}

/// One job of [`PlanOut`].
#[derive(Debug, serde::Serialize)]
pub struct PlanJobOut {
    /// How the job relates to the ledger: `new` (not in it yet), `unchanged` (in it, not
    /// finished), `finished` (done: left alone), `failed` (needs `--retry-failed`).
    pub class: &'static str,
    /// Job id: blake3 of the job's parameters, 64 hex digits.
    pub id: String,
    /// Seed density rho_S, 1/um^2.
    pub seed_density_per_um2: f64,
    /// Limiting cone angle alpha, degrees.
    pub cone_angle_deg: f64,
    /// Realization index, 0-based.
    pub realization: u32,
    /// Stages the job runs, in order (`generate`, `relax`, `compress`, `analyse`).
    pub stages: Vec<&'static str>,
    /// Nominal strain at which compression stops (dimensionless; null when the job does
    /// not compress).
    pub final_strain: Option<f64>,
    /// The `[[variant]]` the job belongs to (empty without variants).
    pub variant: String,
}

/// Options of `campaign run` / `campaign resume`.
#[derive(Debug, Args)]
pub struct RunArgs {
    /// Which ledger.
    #[command(flatten)]
    pub target: Target,
    /// Jobs run at once by this process.
    #[arg(long, default_value_t = 1)]
    pub workers: usize,
    /// Threads per job.
    #[arg(long, default_value_t = 1)]
    pub threads: usize,
    /// Lease length in seconds: a job whose worker has not sent a heartbeat for this long is
    /// taken over by another worker.
    #[arg(long, default_value_t = 30.0)]
    pub lease_secs: f64,
    /// Also retry failed jobs (from their newest good checkpoint).
    #[arg(long)]
    pub retry_failed: bool,
    /// Run even when the jobs at once need more memory than this machine has available;
    /// a warning says so.
    #[arg(long)]
    pub ignore_memory: bool,
}

/// Options of `campaign status`.
#[derive(Debug, Args)]
pub struct StatusArgs {
    /// Which ledger.
    #[command(flatten)]
    pub target: Target,
    /// Print JSON.
    #[arg(long)]
    pub json: bool,
}

fn ledger_of(t: &Target) -> anyhow::Result<PathBuf> {
    ledger_checked(t, false)
}

/// The ledger of `t`, checked against its file (when given) as [`ledger_of`] does, except
/// that with `other_models_ok` a plan made by another model's binary is accepted (a
/// read-only report of it).
fn ledger_checked(t: &Target, other_models_ok: bool) -> anyhow::Result<PathBuf> {
    if let Some(f) = &t.file {
        let spec = CampaignSpec::from_file(f)?;
        let ledger = match &t.db {
            Some(db) => db.clone(),
            None => campaign::default_ledger(std::path::Path::new("."), &spec.name),
        };
        // A file edited after `plan` must not be answered with the old plan's jobs.
        if ledger.exists() {
            // A read-only report reads the ledger as it is (never migrates it).
            let store = if other_models_ok {
                Store::open_for_reading(&ledger)?
            } else {
                Store::open_existing(&ledger)?
            };
            let d = store.plan_difference(&spec)?;
            let db_arg =
                t.db.as_ref()
                    .map_or(String::new(), |d| format!(" --db {}", d.display()));
            if !d.planned {
                let names = store.campaign_names()?;
                bail!(
                    "campaign {} is not planned in {}{}; run `turfsim campaign plan {}{db_arg}` first",
                    spec.name,
                    ledger.display(),
                    if names.is_empty() {
                        " (it holds no campaign: a first plan that did not finish?)".to_string()
                    } else {
                        format!(" (it holds {})", names.join(", "))
                    },
                    f.display(),
                );
            }
            if !d.other_models.is_empty() && other_models_ok {
                return Ok(ledger);
            }
            if !d.other_models.is_empty() {
                bail!(
                    "the plan in {} was made by a binary of {}, and this one is {}: its jobs have \
                     other identities and their results are not this model's bits \
                     (docs/determinism.md). Read it with a binary of that model, or run \
                     `turfsim campaign plan {}{}` to plan this model's jobs (the old ones stay \
                     in the ledger, inactive)",
                    ledger.display(),
                    d.other_models.join(", "),
                    campaign::identity::MODEL_VERSION,
                    f.display(),
                    t.db.as_ref()
                        .map_or(String::new(), |d| format!(" --db {}", d.display()))
                );
            }
            if !d.is_empty() {
                let mut what = Vec::new();
                if d.unplanned > 0 || d.undescribed > 0 {
                    what.push(format!(
                        "it describes {} job(s) the plan does not have, and the plan has {} the file no longer describes",
                        d.unplanned, d.undescribed
                    ));
                }
                what.extend(d.settings.iter().cloned());
                bail!(
                    "{} no longer matches the plan in {} (edited after `plan`): {}; nothing was run. `turfsim campaign plan {}{db_arg}` says what re-planning does (`--dry-run` to see it first)",
                    f.display(),
                    ledger.display(),
                    what.join("; "),
                    f.display(),
                );
            }
        }
        return Ok(ledger);
    }
    if let Some(db) = &t.db {
        return Ok(db.clone());
    }
    let mut found = Vec::new();
    if let Ok(rd) = std::fs::read_dir("runs") {
        for e in rd.flatten() {
            let p = e.path().join("ledger.sqlite");
            if p.exists() {
                found.push(p);
            }
        }
    }
    found.sort();
    match found.len() {
        1 => Ok(found.remove(0)),
        0 => bail!("no ledger found under runs/; give the campaign FILE or --db PATH"),
        _ => bail!(
            "several ledgers under runs/ ({}); give the campaign FILE or --db PATH",
            found
                .iter()
                .map(|p| p.display().to_string())
                .collect::<Vec<_>>()
                .join(", ")
        ),
    }
}

/// Run a campaign command.
pub fn run(cmd: CampaignCmd) -> anyhow::Result<()> {
    match cmd {
        CampaignCmd::Plan(a) => plan(a),
        CampaignCmd::Run(a) => run_jobs(a, false),
        CampaignCmd::Resume(a) => run_jobs(a, true),
        CampaignCmd::Status(a) => status(a),
        CampaignCmd::Report(a) => report(a),
        CampaignCmd::Compare(a) => compare(a),
        CampaignCmd::Submit(a) => submit(a),
        CampaignCmd::Collect(a) => collect(a),
        CampaignCmd::Task(a) => task(a),
        CampaignCmd::Redo(a) => redo(a),
    }
}

/// The one campaign planned into the ledger, or the FILE's.
fn campaign_name(store: &Store, file: Option<&CampaignSpec>) -> anyhow::Result<String> {
    if let Some(s) = file {
        return Ok(s.name.clone());
    }
    let names = store.campaign_names()?;
    match names.as_slice() {
        [one] => Ok(one.clone()),
        [] => bail!(
            "{}: no campaign planned in this ledger",
            store.path().display()
        ),
        many => bail!(
            "{}: several campaigns ({}); give the campaign FILE",
            store.path().display(),
            many.join(", ")
        ),
    }
}

fn submit(a: SubmitArgs) -> anyhow::Result<()> {
    if !a.slurm {
        bail!("say which scheduler: `campaign submit --slurm` (the one supported)");
    }
    let ledger = ledger_of(&a.target)?;
    let file_spec = match &a.target.file {
        Some(f) => Some(CampaignSpec::from_file(f)?),
        None => None,
    };
    let cli_settings = SlurmSettings {
        account: a.account,
        partition: a.partition,
        time: a.time,
        cpus_per_task: a.cpus_per_task,
        max_parallel: a.max_parallel,
        warn_secs: a.warn_secs,
        ..Default::default()
    };
    let open = |dry: bool| -> anyhow::Result<Store> {
        Ok(if dry {
            Store::open_read_only(&ledger)?
                .ok_or_else(|| campaign::store::StoreError::Missing(ledger.clone()))?
        } else {
            Store::open_existing(&ledger)?
        })
    };
    let mut store = open(a.dry_run)?;
    let name = campaign_name(&store, file_spec.as_ref())?;
    // [slurm] from the FILE, else from the file the plan read (if it is still there).
    let spec = match file_spec {
        Some(s) => Some(s),
        None => match store.campaign_spec_path(&name)?.map(PathBuf::from) {
            Some(p) if p.exists() => Some(CampaignSpec::from_file(&p)?),
            Some(p) => {
                eprintln!(
                    "note: {} (the file campaign {name} was planned from) is not here; no [slurm] table read (give the campaign FILE)",
                    p.display()
                );
                None
            }
            None => None,
        },
    };
    let settings = spec
        .as_ref()
        .map(|s| s.slurm.clone())
        .unwrap_or_default()
        .overridden_by(&cli_settings);
    if a.dry_run {
        let (script, ids) = slurm::dry_run(&store, &name, &settings, a.retry_failed)?;
        outln!(
            "dry run (nothing written, Slurm not asked): campaign {name}: {} job(s) would be submitted",
            ids.len()
        );
        for (i, id) in ids.iter().enumerate() {
            outln!("  task {i}: {}", short(id));
        }
        outln!("--- sbatch script ---");
        out!("{script}");
        return Ok(());
    }
    let (rep, subs) = slurm::submit(
        &mut store,
        &name,
        &settings,
        a.retry_failed,
        &slurm::queue::Commands,
        campaign::executor_name_from_env()?,
    )?;
    for n in &rep.notes {
        eprintln!("{n}");
    }
    if subs.is_empty() {
        let st = store.status()?;
        let n = |k| st.count(k);
        outln!(
            "nothing to submit: {} done, {} running, {} failed{}, {} Slurm task(s) still open",
            n(JobState::Done),
            n(JobState::Running),
            n(JobState::Failed),
            if n(JobState::Failed) > 0 {
                " (--retry-failed submits them)"
            } else {
                ""
            },
            rep.open
        );
        return Ok(());
    }
    for s in &subs {
        outln!(
            "submitted array {} ({} task(s){}): {}",
            s.array_job_id,
            s.n_tasks,
            settings
                .max_parallel
                .map_or(String::new(), |m| format!(", at most {m} at once")),
            s.script.display()
        );
        outln!("  logs: {}/{}_<task>.log", s.logs.display(), s.array_job_id);
    }
    outln!("watch: turfsim campaign status --db {}", ledger.display());
    Ok(())
}

fn collect(a: CollectArgs) -> anyhow::Result<()> {
    let ledger = ledger_of(&a.target)?;
    let mut store = Store::open_existing(&ledger)?;
    let cli = slurm::queue::Commands;
    if a.wait {
        let poll = seconds("--poll-secs", a.poll_secs, 0.1)?;
        let timeout = a
            .timeout_secs
            .map(|t| seconds("--timeout-secs", t, 0.0))
            .transpose()?;
        let rep =
            slurm::collect_until_done(&mut store, &cli, poll, timeout, &mut |l| outln!("{l}"))?;
        outln!(
            "collected: no Slurm task open ({} manifest write(s) merged in the last round)",
            rep.merged
        );
    } else {
        let rep = slurm::collect(&mut store, &cli)?;
        for n in &rep.notes {
            outln!("{n}");
        }
        outln!(
            "collected: {} manifest write(s) merged; {} Slurm task(s) open",
            rep.merged,
            rep.open
        );
    }
    Ok(())
}

fn task(a: TaskArgs) -> anyhow::Result<()> {
    let stop = slurm::task::install_stop_signals()?;
    let exec = campaign::executor_from_env()?;
    let root = a.dir.clone();
    match slurm::task::run_task(&root, a.submission, a.index, a.threads, &*exec, &stop)? {
        TaskOutcome::Done(h) => outln!("task done: final content hash {h}"),
        TaskOutcome::Interrupted(why) => {
            outln!(
                "task interrupted by {why}: checkpoint written; a Slurm requeue, or `campaign submit` after `campaign collect`, resumes it"
            )
        }
        TaskOutcome::Superseded(why) => outln!("{why}"),
        TaskOutcome::Failed(msg) => bail!("job failed: {msg}"),
    }
    Ok(())
}

fn report(a: ReportArgs) -> anyhow::Result<()> {
    // A ledger of another model is reported read-only (never migrated, nothing recorded).
    let ledger = ledger_checked(&a.target, true)?;
    let probe = Store::open_for_reading(&ledger)?;
    // A ledger may hold several campaigns (they share the jobs they have in common): the
    // FILE names the one to report.
    let file_spec = match &a.target.file {
        Some(f) => Some(CampaignSpec::from_file(f)?),
        None => None,
    };
    let name = campaign_name(&probe, file_spec.as_ref())?;
    if !probe.campaign_names()?.contains(&name) {
        bail!(
            "{}: campaign {name} is not planned in this ledger; `campaign plan` it first",
            ledger.display()
        );
    }
    let out = a
        .out
        .unwrap_or_else(|| PathBuf::from("results").join(&name));
    let models = probe.model_versions(&name)?;
    let files = if models
        .iter()
        .any(|m| m != campaign::identity::MODEL_VERSION)
    {
        let notes = crate::report::ReportNotes {
            ledger_models: models,
            not_rerecorded: Some(
                "a read-only report of another model's ledger: its recorded observables are left as they are".into(),
            ),
            ..Default::default()
        };
        eprintln!(
            "note: {} holds jobs of {}; this binary is {}: reporting it read-only",
            ledger.display(),
            notes.ledger_models.join(", "),
            campaign::identity::MODEL_VERSION
        );
        crate::report::write_report_with(&probe, &name, &out, &notes)?
    } else {
        drop(probe);
        let mut store = campaign::Store::open_existing(&ledger)?;
        let notes = crate::report::remeasure_observables(&mut store, &name)?;
        if !notes.remeasured.is_empty() {
            eprintln!(
                "reanalysis: re-measured the observables of {} job(s) from their final checkpoints ({})",
                notes.remeasured.len(),
                crate::analysis::ANALYSIS_VERSION
            );
        }
        crate::report::write_report_with(&store, &name, &out, &notes)?
    };
    outln!(
        "report of campaign {name}: {} files in {}",
        files.len(),
        out.display()
    );
    outln!("{}", out.join("report.md").display());
    Ok(())
}

fn compare(a: CompareArgs) -> anyhow::Result<()> {
    let open = |path: &PathBuf, name: &Option<String>| -> anyhow::Result<(Store, String)> {
        // Read only, whatever the model or schema (from 5 on) of the ledger.
        let store = Store::open_for_reading(path)?;
        let name = match name {
            Some(n) => {
                if !store.campaign_names()?.contains(n) {
                    bail!("{}: no campaign {n} in this ledger", path.display());
                }
                n.clone()
            }
            None => campaign_name(&store, None)?,
        };
        Ok((store, name))
    };
    let (sa, ca) = open(&a.a, &a.campaign_a)?;
    let (sb, cb) = open(&a.b, &a.campaign_b)?;
    let c = crate::report::compare::compare(&sa, &ca, &sb, &cb)?;
    if a.json {
        outln!("{}", serde_json::to_string(&c)?);
    } else {
        out!("{}", c.markdown());
    }
    Ok(())
}

fn describe(j: &campaign::spec::PlannedJob) -> String {
    let p = &j.params;
    let stages: Vec<String> = p
        .stages
        .iter()
        .map(|s| match (s, &p.compress) {
            (crate::sim::StageKind::Compress, Some(c)) => {
                format!("compress(to strain {})", c.final_strain)
            }
            _ => s.name().to_string(),
        })
        .collect();
    format!(
        "rho_S={} /um^2  alpha={} deg  realization={}  stages: {}",
        p.seed_density_per_um2,
        p.cone_angle_deg,
        p.realization,
        stages.join(" -> ")
    )
}

/// `campaign plan`: expand the file into the ledger (or, with `--dry-run`, say what that
/// would do), as a job table or one JSON object.
fn plan(a: PlanArgs) -> anyhow::Result<()> {
    let spec = CampaignSpec::from_file(&a.file)?;
    let ledger =
        a.db.clone()
            .unwrap_or_else(|| campaign::default_ledger(std::path::Path::new("."), &spec.name));
    for n in &spec.notes {
        eprintln!("note: {n}");
    }
    let (per_job_bytes, available) = plan_memory(&spec, a.ignore_memory)?;
    let changed = plan_changes(&spec, &ledger, a.dry_run);
    let report = plan_report(&spec, &ledger, a.dry_run)?;
    let plan = PlanDone {
        spec: &spec,
        ledger: &ledger,
        report: &report,
        changed: &changed,
        dry_run: a.dry_run,
    };
    if a.json {
        return plan.print_json(per_job_bytes);
    }
    plan.print_table(per_job_bytes, available);
    Ok(())
}

/// The settings edited since the ledger's last plan of `spec` (empty for a new or
/// unreadable ledger); notes, on stderr, a plan made by another model's binary.
fn plan_changes(spec: &CampaignSpec, ledger: &std::path::Path, dry_run: bool) -> Vec<String> {
    let mut changed = Vec::new();
    if let Ok(Some(store)) = Store::open_read_only(ledger)
        && let Ok(d) = store.plan_difference(spec)
    {
        changed = d.settings;
        let other = d.other_models;
        if !other.is_empty() {
            eprintln!(
                "note: the plan in {} was made by a binary of {}; this one is {}, whose jobs \
                 have other identities: the old jobs {} retired (they stay in the ledger, \
                 readable by a binary of that model; docs/determinism.md)",
                ledger.display(),
                other.join(", "),
                campaign::identity::MODEL_VERSION,
                if dry_run { "would be" } else { "are" }
            );
        }
    }
    changed
}

/// The plan of `spec` in `ledger`: made (the ledger written), or with `dry_run` only
/// classified (a missing ledger: every job new).
fn plan_report(
    spec: &CampaignSpec,
    ledger: &std::path::Path,
    dry_run: bool,
) -> anyhow::Result<campaign::store::PlanReport> {
    if dry_run {
        match Store::open_read_only(ledger)? {
            Some(s) => Ok(s.classify(spec)?),
            None => Ok(campaign::store::PlanReport {
                jobs: spec
                    .jobs
                    .iter()
                    .map(|j| (j.identity.id.clone(), PlanClass::New))
                    .collect(),
                retired: Vec::new(),
            }),
        }
    } else {
        let mut s =
            Store::open(ledger).with_context(|| format!("opening ledger {}", ledger.display()))?;
        Ok(s.plan(spec)?)
    }
}

/// A plan made (or classified), for its output.
struct PlanDone<'a> {
    /// The campaign.
    spec: &'a CampaignSpec,
    /// Ledger file.
    ledger: &'a std::path::Path,
    /// Each job's class, and the retired jobs.
    report: &'a campaign::store::PlanReport,
    /// Settings edited since the last plan.
    changed: &'a [String],
    /// True with `--dry-run`.
    dry_run: bool,
}

impl PlanDone<'_> {
    /// `campaign plan --json`: one [`PlanOut`]; `per_job_bytes` the largest job's memory.
    fn print_json(&self, per_job_bytes: f64) -> anyhow::Result<()> {
        let classes = [
            PlanClass::New,
            PlanClass::Unchanged,
            PlanClass::Finished,
            PlanClass::Failed,
        ];
        let mut counts: std::collections::BTreeMap<&'static str, usize> = classes
            .iter()
            .map(|&c| (c.name(), self.report.count(c)))
            .collect();
        counts.insert("retired", self.report.retired.len());
        let out = PlanOut {
            changed: self.changed.to_vec(),
            campaign: self.spec.name.clone(),
            dry_run: self.dry_run,
            ledger: self.ledger.display().to_string(),
            counts,
            jobs: self
                .spec
                .jobs
                .iter()
                .zip(&self.report.jobs)
                .map(|(j, (_, class))| PlanJobOut {
                    class: class.name(),
                    id: j.identity.id.clone(),
                    seed_density_per_um2: j.params.seed_density_per_um2,
                    cone_angle_deg: j.params.cone_angle_deg,
                    realization: j.params.realization,
                    stages: j.params.stages.iter().map(|s| s.name()).collect(),
                    final_strain: j.params.compress.as_ref().map(|c| c.final_strain),
                    variant: j.params.variant.clone(),
                })
                .collect(),
            retired: self.report.retired.clone(),
            notes: self.spec.notes.clone(),
            job_memory_mib: (per_job_bytes / resources::MIB).ceil() as u64,
        };
        outln!("{}", serde_json::to_string(&out)?);
        Ok(())
    }

    /// The job table of `campaign plan`: counts, ledger, memory (`per_job_bytes`, bytes
    /// `available`), changed settings, each job's class and the retired jobs.
    fn print_table(&self, per_job_bytes: f64, available: Option<f64>) {
        outln!(
            "{}campaign {}: {} jobs: {} new, {} unchanged, {} finished, {} failed; {} retired",
            if self.dry_run {
                "dry run (nothing written): "
            } else {
                ""
            },
            self.spec.name,
            self.spec.jobs.len(),
            self.report.count(PlanClass::New),
            self.report.count(PlanClass::Unchanged),
            self.report.count(PlanClass::Finished),
            self.report.count(PlanClass::Failed),
            self.report.retired.len()
        );
        outln!("ledger: {}", self.ledger.display());
        outln!("{}", memory_line(per_job_bytes, available));
        // Settings edited after the last plan: what the plan takes from now on.
        for c in self.changed {
            outln!(
                "  changed   {c}: {} the file's",
                if self.dry_run {
                    "re-planning would take"
                } else {
                    "the plan now takes"
                }
            );
        }
        for (j, (_, class)) in self.spec.jobs.iter().zip(&self.report.jobs) {
            let will = match class {
                PlanClass::New | PlanClass::Unchanged => "",
                PlanClass::Finished => " (left alone)",
                PlanClass::Failed => " (needs --retry-failed)",
            };
            outln!(
                "  {:<9} {}  {}{will}",
                class.name(),
                short(&j.identity.id),
                describe(j)
            );
        }
        for id in &self.report.retired {
            outln!(
                "  retired   {}  (no longer in this campaign; kept in the ledger)",
                short(id)
            );
        }
    }
}

/// One job of `spec` (the largest) against the memory available (the parser never asks the
/// host: issue 29): its need and the bytes available (None: unknown), or the refusal.
fn plan_memory(spec: &CampaignSpec, ignore: bool) -> anyhow::Result<(f64, Option<f64>)> {
    let need = resources::MemoryNeed::one_job(spec.jobs.iter().map(|j| &j.params));
    let available =
        memory_checked(&need, ignore).with_context(|| format!("campaign {}", spec.name))?;
    Ok((need.per_job_bytes, available))
}

/// The plan's line on memory: `memory: about 58 MiB per job (...); 23413 MiB available`.
fn memory_line(per_job_bytes: f64, available: Option<f64>) -> String {
    format!(
        "memory: about {:.0} MiB per job (estimate, docs/performance.md){}",
        (per_job_bytes / resources::MIB).ceil(),
        available.map_or(String::new(), |b| format!(
            "; {:.0} MiB available",
            (b / resources::MIB).floor()
        ))
    )
}

/// Test hook: the memory `campaign plan` and `campaign run` take as available, MiB, instead
/// of what /proc/meminfo says (tests set it to check the refusal on any host).
pub const MEM_AVAILABLE_ENV: &str = "TURFSIM_MEM_AVAILABLE_MIB";

/// Memory available to new jobs: [`MEM_AVAILABLE_ENV`] when set, else `MemAvailable` of
/// /proc/meminfo; None where the host does not say.
fn available_memory() -> anyhow::Result<Option<resources::Available>> {
    if let Some(v) = std::env::var_os(MEM_AVAILABLE_ENV) {
        let text = v.to_string_lossy();
        let mib: f64 = text
            .trim()
            .parse()
            .ok()
            .filter(|m: &f64| m.is_finite() && *m >= 0.0)
            .with_context(|| format!("{MEM_AVAILABLE_ENV}={text}: not a number of MiB >= 0"))?;
        return Ok(Some(resources::Available {
            bytes: mib * resources::MIB,
            source: format!("{MEM_AVAILABLE_ENV}, a test hook"),
        }));
    }
    Ok(
        crate::io::host::mem_available_bytes().map(|b| resources::Available {
            bytes: b as f64,
            source: "MemAvailable in /proc/meminfo".into(),
        }),
    )
}

/// `need` against the memory available: an error with [`resources::MemoryRefusal`]'s
/// message when it does not fit (a warning instead with `ignore`); a note when the host
/// does not say. Returns the bytes available (None: unknown).
fn memory_checked(need: &resources::MemoryNeed, ignore: bool) -> anyhow::Result<Option<f64>> {
    let Some(have) = available_memory()? else {
        eprintln!(
            "note: this host does not say how much memory is available (no MemAvailable in \
             /proc/meminfo): the memory check is skipped; one job needs about {:.0} MiB",
            (need.per_job_bytes / resources::MIB).ceil()
        );
        return Ok(None);
    };
    match resources::check_memory(need, &have) {
        Ok(()) => {}
        Err(r) if ignore => eprintln!("warning: {r} (--ignore-memory: going on)"),
        Err(r) => return Err(r.into()),
    }
    Ok(Some(have.bytes))
}

/// Most workers or threads per job one `campaign run` takes.
const MAX_WORKERS: usize = 256;

/// Longest interval a seconds option takes: one week.
const MAX_SECS: f64 = 7.0 * 86400.0;

/// A seconds option as a Duration, refused outside [min, one week] (a Duration cannot hold
/// every f64, and a lease or poll of years is a typo).
fn seconds(name: &str, v: f64, min: f64) -> anyhow::Result<Duration> {
    if !(v.is_finite() && v >= min && v <= MAX_SECS) {
        bail!("{name} must be between {min} and {MAX_SECS} s (one week); got {v}");
    }
    Ok(Duration::from_secs_f64(v))
}

fn run_jobs(a: RunArgs, resume: bool) -> anyhow::Result<()> {
    let ledger = ledger_of(&a.target)?;
    if a.workers == 0 || a.threads == 0 {
        bail!("--workers and --threads must be >= 1");
    }
    if a.workers > MAX_WORKERS || a.threads > MAX_WORKERS {
        bail!(
            "--workers {} --threads {}: at most {MAX_WORKERS} each (this machine has {} core(s); more workers than jobs or cores only add contention)",
            a.workers,
            a.threads,
            std::thread::available_parallelism().map_or(1, |n| n.get())
        );
    }
    let lease = seconds("--lease-secs", a.lease_secs, 0.2)?;
    let exec = campaign::executor_from_env()?;
    {
        let mut s = Store::open_existing(&ledger)?;
        // The jobs run at once against the memory available (the fake executor of the
        // tests holds no turf).
        if exec.name() == "physics"
            && let Some(need) = resources::run_need(&s, a.workers, a.retry_failed)?
        {
            memory_checked(&need, a.ignore_memory)?;
        }
        if a.retry_failed {
            let n = s.retry_failed()?;
            if n > 0 {
                eprintln!("note: {n} failed job(s) set back to pending");
            }
        }
        if resume {
            let st = s.status()?;
            let n = |k| st.count(k);
            outln!(
                "resuming: {} pending, {} running (taken over once their lease expires), {} failed (not retried without --retry-failed)",
                n(JobState::Pending),
                n(JobState::Running),
                n(JobState::Failed)
            );
        }
    }
    let opts = RunOptions {
        workers: a.workers,
        threads: a.threads,
        lease,
        bars: std::io::stdout().is_terminal(),
    };
    let sum = campaign::workers::run(&ledger, exec, &opts)
        .with_context(|| format!("running jobs of {}", ledger.display()))?;
    outln!(
        "this run: {} done, {} failed, {} given up (lease lost), {} stopped by a fault of the machine",
        sum.done,
        sum.failed,
        sum.lease_lost,
        sum.faulted.len()
    );
    if !sum.faulted.is_empty() {
        let jobs: Vec<String> = sum
            .faulted
            .iter()
            .map(|(id, why)| format!("  job {}: {why}", short(id)))
            .collect();
        bail!(
            "{} job(s) stopped by a fault of the machine, not of the physics, {} tries each:\n{}\n\
             nothing was recorded as their result: they stay pending. Fix the cause (free disk \
             space, make the campaign folder writable, check the disk), then run `turfsim campaign \
             resume{}`{}",
            sum.faulted.len(),
            campaign::workers::FAULT_TRIES,
            jobs.join("\n"),
            a.target
                .file
                .as_ref()
                .map_or(String::new(), |f| format!(" {}", f.display())),
            a.target
                .db
                .as_ref()
                .map_or(String::new(), |d| format!(" --db {}", d.display())),
        );
    }
    if sum.failed > 0 {
        bail!(
            "{} job(s) failed; see `turfsim campaign status` for the errors",
            sum.failed
        );
    }
    Ok(())
}

fn print_status(st: &Status) {
    let n = |k| st.count(k);
    outln!("ledger: {}", st.ledger);
    outln!(
        "jobs: {} pending, {} running, {} done, {} failed{}",
        n(JobState::Pending),
        n(JobState::Running),
        n(JobState::Done),
        n(JobState::Failed),
        if st.retired() > 0 {
            format!(" ({} retired, not run)", st.retired())
        } else {
            String::new()
        }
    );
    outln!(
        "{:<10} {:>8} {:>8} {:>8} {:>8} {:>8}",
        "stage",
        JobState::Pending,
        JobState::Running,
        JobState::Done,
        JobState::Failed,
        "reused"
    );
    for s in &st.stages {
        let computed = s.done.saturating_sub(s.reused);
        outln!(
            "{:<10} {:>8} {:>8} {:>8} {:>8} {:>8}{}",
            s.stage,
            s.pending,
            s.running,
            s.done,
            s.failed,
            s.reused,
            if computed > 0 {
                format!(
                    "   {:.1} s wall per computed stage",
                    s.done_wall_s / computed as f64
                )
            } else {
                String::new()
            }
        );
    }
    if let Some(span) = st.span_s {
        let busy: f64 = st.stages.iter().map(|s| s.done_wall_s).sum();
        outln!(
            "elapsed: {} from the first stage start to the last stage end (pauses included); finished stages took {} of worker time",
            campaign::progress::hms(span),
            campaign::progress::hms(busy)
        );
    }
    if let Some(active) = st.active_s {
        outln!(
            "active: {} of wall time with a job computing on local workers (from the checkpoint records; gaps over {}x a job's median and {} s are interruptions)",
            campaign::progress::hms(active),
            campaign::store::ACTIVE_GAP_FACTOR,
            campaign::store::ACTIVE_GAP_FLOOR_S
        );
    }
    if !st.running.is_empty() {
        outln!("running:");
        for r in &st.running {
            outln!(
                "  {}  {} step {}/{}  {} steps/s  worker {}  heartbeat {} s ago{}",
                short(&r.id),
                r.stage.as_deref().unwrap_or("-"),
                r.step.map_or("-".into(), |x| x.to_string()),
                r.steps_total.map_or("-".into(), |x| x.to_string()),
                r.rate.map_or("-".into(), |x| format!("{x:.3e}")),
                r.worker.as_deref().unwrap_or("-"),
                r.heartbeat_age_s.map_or("-".into(), |x| format!("{x:.0}")),
                if r.lease_expired {
                    "  (lease expired: worker presumed dead; `campaign resume` takes it over)"
                } else {
                    ""
                }
            );
        }
    }
    if !st.faulted.is_empty() {
        outln!(
            "stopped by a fault of the machine (pending, not failed; `campaign resume` retries them once the cause is fixed):"
        );
        for f in &st.faulted {
            outln!("  {}  {}", short(&f.id), f.error);
        }
    }
    if !st.failed.is_empty() {
        outln!("failed:");
        for f in &st.failed {
            outln!(
                "  {}  {}: {}",
                short(&f.id),
                f.stage.as_deref().unwrap_or("-"),
                f.error
            );
        }
    }
}

fn print_slurm(tasks: &[SlurmTaskStatus], notes: &[String]) {
    if tasks.is_empty() {
        return;
    }
    outln!("slurm:");
    outln!("  {:<10} {:<12}  {:<32} slurm", "task", "job", "ledger");
    for t in tasks {
        let ours = match (t.job_state, &t.stage) {
            (JobState::Running, Some(stage)) => format!(
                "running {stage} {}/{}",
                t.step.map_or("-".into(), |x| x.to_string()),
                t.steps_total.map_or("-".into(), |x| x.to_string())
            ),
            (s, _) => match t.manifest_state.as_deref() {
                Some("interrupted") if s == JobState::Pending => {
                    "pending (interrupted)".to_string()
                }
                _ => s.to_string(),
            },
        };
        let mut theirs = t.slurm_state.clone().unwrap_or_else(|| "-".into());
        if let Some(r) = &t.reason {
            theirs.push_str(&format!(" ({r})"));
        }
        if let Some(n) = &t.node {
            theirs.push_str(&format!(" on {n}"));
        }
        if let Some(e) = &t.elapsed {
            theirs.push_str(&format!(" {e}"));
        }
        if t.restarts > 0 {
            theirs.push_str(&format!(" restarts {}", t.restarts));
        }
        if let Some(x) = t.exit_code.as_deref().filter(|x| *x != "0:0") {
            theirs.push_str(&format!(" exit {x}"));
        }
        if !t.open {
            theirs.push_str(" [closed]");
        }
        outln!(
            "  {:<10} {:<12}  {:<32} {}",
            format!("{}_{}", t.array_job_id.as_deref().unwrap_or("?"), t.task),
            short(&t.job_id),
            ours,
            theirs
        );
    }
    for n in notes {
        outln!("  note: {n}");
    }
}

fn redo(a: RedoArgs) -> anyhow::Result<()> {
    if a.jobs.is_empty() && !a.damaged {
        bail!("say which jobs: --job ID (repeatable) or --damaged");
    }
    let ledger = ledger_of(&a.target)?;
    let mut store = Store::open_existing(&ledger)?;
    let ids: Vec<String> = store.job_summaries()?.into_iter().map(|j| j.id).collect();
    let mut named = Vec::new();
    for want in &a.jobs {
        if want.len() < 6 {
            bail!("job {want:?}: give at least 6 characters of its id");
        }
        let hits: Vec<&String> = ids
            .iter()
            .filter(|id| id.starts_with(want.as_str()))
            .collect();
        match hits.as_slice() {
            [one] => named.push((*one).clone()),
            [] => bail!("no job {want} in {}", ledger.display()),
            many => bail!("job {want} is ambiguous: {} jobs start so", many.len()),
        }
    }
    let done = campaign::workers::redo(&mut store, (!a.damaged).then_some(named.as_slice()))?;
    if done.is_empty() {
        outln!("every finished job's checkpoint files are intact: nothing to redo");
        return Ok(());
    }
    let mut queued = 0;
    for r in &done {
        for (path, why) in &r.damaged {
            outln!("job {}: {path}: {why}", short(&r.job_id));
        }
        if !r.queued {
            outln!(
                "job {}: held by a running worker or an open Slurm task; not changed",
                short(&r.job_id)
            );
            continue;
        }
        queued += 1;
        match r.resumes_from {
            Some((stage, step)) => outln!(
                "job {}: queued; resumes from {} step {step}",
                short(&r.job_id),
                stage.name()
            ),
            None => outln!(
                "job {}: queued; restarts from its first stage",
                short(&r.job_id)
            ),
        }
    }
    outln!(
        "{queued} job(s) queued: run `turfsim campaign run --db {}` to redo them (each is checked against its recorded final hash)",
        ledger.display()
    );
    Ok(())
}

fn status(a: StatusArgs) -> anyhow::Result<()> {
    let ledger = ledger_of(&a.target)?;
    // Read-only, and an older schema is read as it is (not migrated).
    let s = Store::open_for_reading(&ledger)?;
    // Slurm tasks may have written manifests: merge them first (one writer: this host).
    let mut notes = Vec::new();
    let s = if s.slurm_open_tasks()? > 0 {
        drop(s);
        let mut w = Store::open_existing(&ledger)?;
        let rep = slurm::collect(&mut w, &slurm::queue::Commands)?;
        notes = rep.notes;
        w
    } else {
        s
    };
    let st = s.status()?;
    let tasks = s.slurm_status()?;
    let points = s.ensemble_points()?;
    if a.json {
        let mut v = serde_json::to_value(&st)?;
        v["slurm"] = serde_json::to_value(&tasks)?;
        v["slurm_notes"] = serde_json::to_value(&notes)?;
        v["ensembles"] = serde_json::to_value(&points)?;
        outln!("{}", serde_json::to_string_pretty(&v)?);
    } else {
        print_status(&st);
        print_slurm(&tasks, &notes);
        print_ensembles(&points, &st);
        for (campaign, s) in s.series_states()? {
            outln!(
                "{}",
                crate::report::series::adaptive_status(&s).line(&campaign)
            );
        }
    }
    Ok(())
}

/// The ensembles' status (`report::ensembles`, the function the report's table is made
/// from), one line per point and what is left, at this ledger's pace so far.
fn print_ensembles(points: &[campaign::ensemble::PointReport], st: &Status) {
    let pace = st.active_s.map(|a| (a, st.count(JobState::Done)));
    for line in crate::report::ensembles::ensemble_status(points).lines(pace) {
        outln!("{line}");
    }
}
