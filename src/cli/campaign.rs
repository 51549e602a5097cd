//! `turfsim campaign plan|run|resume|status`.
//!
//! Which ledger: `--db PATH` if given; else the campaign FILE's default
//! `runs/<name>/ledger.sqlite` (relative to the current folder); else, when `runs/` holds
//! exactly one campaign, that one.

use std::io::IsTerminal;
use std::path::PathBuf;
use std::time::Duration;

use anyhow::{Context, bail};
use clap::{Args, Subcommand};

use crate::campaign::engine::short;
use crate::campaign::store::{PlanClass, Status};
use crate::campaign::{self, CampaignSpec, RunOptions, Store};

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
    /// Tables, fits and figures of the finished jobs, into results/<campaign>/.
    Report(ReportArgs),
}

/// Options of `campaign report`.
#[derive(Debug, Args)]
pub struct ReportArgs {
    /// Which ledger.
    #[command(flatten)]
    pub target: Target,
    /// Output folder (default results/<campaign name>).
    #[arg(long)]
    pub out: Option<PathBuf>,
}

/// Which ledger.
#[derive(Debug, Args)]
pub struct Target {
    /// Campaign file whose default ledger to use (runs/<name>/ledger.sqlite).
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
    /// Ledger file (default runs/<name>/ledger.sqlite).
    #[arg(long)]
    pub db: Option<PathBuf>,
    /// Show which jobs would be new, unchanged or finished, and their stages; write nothing.
    #[arg(long)]
    pub dry_run: bool,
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
    if let Some(db) = &t.db {
        return Ok(db.clone());
    }
    if let Some(f) = &t.file {
        let spec = CampaignSpec::from_file(f)?;
        return Ok(campaign::default_ledger(
            std::path::Path::new("."),
            &spec.name,
        ));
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
    }
}

fn report(a: ReportArgs) -> anyhow::Result<()> {
    let ledger = ledger_of(&a.target)?;
    let store = campaign::Store::open_existing(&ledger)?;
    let names = store.campaign_names()?;
    let name = match names.as_slice() {
        [one] => one.clone(),
        [] => bail!("{}: no campaign planned in this ledger", ledger.display()),
        many => bail!(
            "{}: several campaigns ({}); one ledger per campaign is expected",
            ledger.display(),
            many.join(", ")
        ),
    };
    let out = a
        .out
        .unwrap_or_else(|| PathBuf::from("results").join(&name));
    let files = campaign::report::write_report(&store, &name, &out)?;
    println!(
        "report of campaign {name}: {} files in {}",
        files.len(),
        out.display()
    );
    println!("{}", out.join("report.md").display());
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

fn plan(a: PlanArgs) -> anyhow::Result<()> {
    let spec = CampaignSpec::from_file(&a.file)?;
    let ledger =
        a.db.clone()
            .unwrap_or_else(|| campaign::default_ledger(std::path::Path::new("."), &spec.name));
    for n in &spec.notes {
        eprintln!("note: {n}");
    }
    let report = if a.dry_run {
        match Store::open_read_only(&ledger)? {
            Some(s) => s.classify(&spec)?,
            None => campaign::store::PlanReport {
                jobs: spec
                    .jobs
                    .iter()
                    .map(|j| (j.identity.id.clone(), PlanClass::New))
                    .collect(),
                retired: Vec::new(),
            },
        }
    } else {
        let mut s =
            Store::open(&ledger).with_context(|| format!("opening ledger {}", ledger.display()))?;
        s.plan(&spec)?
    };
    println!(
        "{}campaign {}: {} jobs: {} new, {} unchanged, {} finished, {} failed; {} retired",
        if a.dry_run {
            "dry run (nothing written): "
        } else {
            ""
        },
        spec.name,
        spec.jobs.len(),
        report.count(PlanClass::New),
        report.count(PlanClass::Unchanged),
        report.count(PlanClass::Finished),
        report.count(PlanClass::Failed),
        report.retired.len()
    );
    println!("ledger: {}", ledger.display());
    for (j, (_, class)) in spec.jobs.iter().zip(&report.jobs) {
        let will = match class {
            PlanClass::New | PlanClass::Unchanged => "",
            PlanClass::Finished => " (left alone)",
            PlanClass::Failed => " (needs --retry-failed)",
        };
        println!(
            "  {:<9} {}  {}{will}",
            class.name(),
            short(&j.identity.id),
            describe(j)
        );
    }
    for id in &report.retired {
        println!(
            "  retired   {}  (no longer in this campaign; kept in the ledger)",
            short(id)
        );
    }
    Ok(())
}

fn run_jobs(a: RunArgs, resume: bool) -> anyhow::Result<()> {
    let ledger = ledger_of(&a.target)?;
    if a.workers == 0 || a.threads == 0 {
        bail!("--workers and --threads must be >= 1");
    }
    if !(a.lease_secs.is_finite() && a.lease_secs >= 0.2) {
        bail!("--lease-secs must be >= 0.2");
    }
    let exec = campaign::executor_from_env()?;
    {
        let mut s = Store::open_existing(&ledger)?;
        if a.retry_failed {
            let n = s.retry_failed()?;
            if n > 0 {
                eprintln!("note: {n} failed job(s) set back to pending");
            }
        }
        if resume {
            let st = s.status()?;
            let n = |k: &str| st.jobs.get(k).copied().unwrap_or(0);
            println!(
                "resuming: {} pending, {} running (taken over once their lease expires), {} failed (not retried without --retry-failed)",
                n("pending"),
                n("running"),
                n("failed")
            );
        }
    }
    let opts = RunOptions {
        workers: a.workers,
        threads: a.threads,
        lease: Duration::from_secs_f64(a.lease_secs),
        bars: std::io::stdout().is_terminal(),
    };
    let sum = campaign::engine::run(&ledger, exec, &opts)
        .with_context(|| format!("running jobs of {}", ledger.display()))?;
    println!(
        "this run: {} done, {} failed, {} given up (lease lost)",
        sum.done, sum.failed, sum.lease_lost
    );
    if sum.failed > 0 {
        bail!(
            "{} job(s) failed; see `turfsim campaign status` for the errors",
            sum.failed
        );
    }
    Ok(())
}

fn print_status(st: &Status) {
    let n = |k: &str| st.jobs.get(k).copied().unwrap_or(0);
    println!("ledger: {}", st.ledger);
    println!(
        "jobs: {} pending, {} running, {} done, {} failed{}",
        n("pending"),
        n("running"),
        n("done"),
        n("failed"),
        if n("retired") > 0 {
            format!(" ({} retired, not run)", n("retired"))
        } else {
            String::new()
        }
    );
    println!(
        "{:<10} {:>8} {:>8} {:>8} {:>8}",
        "stage", "pending", "running", "done", "failed"
    );
    for s in &st.stages {
        println!(
            "{:<10} {:>8} {:>8} {:>8} {:>8}",
            s.stage, s.pending, s.running, s.done, s.failed
        );
    }
    if !st.running.is_empty() {
        println!("running:");
        for r in &st.running {
            println!(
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
    if !st.failed.is_empty() {
        println!("failed:");
        for f in &st.failed {
            println!(
                "  {}  {}: {}",
                short(&f.id),
                f.stage.as_deref().unwrap_or("-"),
                f.error
            );
        }
    }
}

fn status(a: StatusArgs) -> anyhow::Result<()> {
    let ledger = ledger_of(&a.target)?;
    let s = Store::open_read_only(&ledger)?
        .ok_or_else(|| campaign::store::StoreError::Missing(ledger.clone()))?;
    let st = s.status()?;
    if a.json {
        println!("{}", serde_json::to_string_pretty(&st)?);
    } else {
        print_status(&st);
    }
    Ok(())
}
