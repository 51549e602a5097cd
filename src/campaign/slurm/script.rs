//! The sbatch script of one submission (`slurm/<n>/submit.sbatch`).
//!
//! One job array over the submission's tasks (`--array=0-<n-1>%<M>`), a log per task
//! (`logs/%A_%a.log`, appended to when Slurm requeues the task), the warning signal
//! `B:USR1@<warn>` to the batch shell, and the task command run with `exec`, so that the
//! batch shell *is* turfsim and the signal reaches it directly.

use std::fmt::Write as _;
use std::path::Path;

use super::options::SlurmSettings;

/// What the script needs.
#[derive(Debug, Clone)]
pub struct ScriptInput<'a> {
    /// Campaign name.
    pub campaign: &'a str,
    /// Submission number.
    pub submission: i64,
    /// Tasks in the array.
    pub n_tasks: usize,
    /// Campaign folder, absolute.
    pub root: &'a Path,
    /// The submission's folder, absolute.
    pub dir: &'a Path,
    /// turfsim binary the tasks run, absolute.
    pub turfsim: &'a Path,
    /// `TURFSIM_EXECUTOR` to pass on, when set at submission.
    pub executor: Option<&'a str>,
    /// Options (file, then command line).
    pub settings: &'a SlurmSettings,
}

/// Quote for the shell (single quotes).
pub fn sh_quote(s: &str) -> String {
    format!("'{}'", s.replace('\'', r"'\''"))
}

/// A path that can stand in an `#SBATCH` line (sbatch splits those on white space).
pub fn check_directive_path(p: &Path) -> Result<String, String> {
    let s = p
        .to_str()
        .ok_or_else(|| format!("{}: not UTF-8", p.display()))?;
    if s.chars()
        .any(|c| c.is_whitespace() || c == '"' || c == '\'' || c == '%')
    {
        return Err(format!(
            "{s}: the campaign folder's path must not contain white space, quotes or % (it goes into #SBATCH lines); move it or use --db"
        ));
    }
    Ok(s.to_string())
}

/// The script text.
pub fn sbatch_script(i: &ScriptInput) -> Result<String, String> {
    let root = check_directive_path(i.root)?;
    let dir = check_directive_path(i.dir)?;
    let s = i.settings;
    let mut t = String::new();
    let _ = writeln!(t, "#!/bin/bash");
    let _ = writeln!(
        t,
        "# turfsim campaign {}, submission {}: {} job(s) as one Slurm job array.",
        i.campaign, i.submission, i.n_tasks
    );
    let _ = writeln!(
        t,
        "# Written by `turfsim campaign submit --slurm`. Task i runs the job on line i+1 of"
    );
    let _ = writeln!(
        t,
        "# tasks.txt; it writes only into that job's folder (checkpoints, manifest.json)."
    );
    let _ = writeln!(
        t,
        "#SBATCH --job-name={}",
        s.job_name
            .clone()
            .unwrap_or_else(|| format!("turfsim-{}", i.campaign))
    );
    let throttle = s.max_parallel.map(|m| format!("%{m}")).unwrap_or_default();
    let _ = writeln!(
        t,
        "#SBATCH --array=0-{}{throttle}",
        i.n_tasks.saturating_sub(1)
    );
    let _ = writeln!(t, "#SBATCH --output={dir}/logs/%A_%a.log");
    let _ = writeln!(t, "#SBATCH --open-mode=append");
    let _ = writeln!(t, "#SBATCH --chdir={root}");
    let _ = writeln!(t, "#SBATCH --cpus-per-task={}", s.threads());
    let _ = writeln!(t, "#SBATCH --signal=B:USR1@{}", s.warn());
    if s.requeue.unwrap_or(true) {
        let _ = writeln!(t, "#SBATCH --requeue");
    } else {
        let _ = writeln!(t, "#SBATCH --no-requeue");
    }
    if let Some(v) = &s.time {
        let _ = writeln!(t, "#SBATCH --time={v}");
    }
    if let Some(v) = &s.partition {
        let _ = writeln!(t, "#SBATCH --partition={v}");
    }
    if let Some(v) = &s.account {
        let _ = writeln!(t, "#SBATCH --account={v}");
    }
    for d in &s.directives {
        let _ = writeln!(t, "#SBATCH {d}");
    }
    let _ = writeln!(t, "set -euo pipefail");
    let _ = writeln!(
        t,
        "echo \"turfsim task ${{SLURM_ARRAY_JOB_ID}}_${{SLURM_ARRAY_TASK_ID}} (job ${{SLURM_JOB_ID}}) on $(hostname), restart ${{SLURM_RESTART_COUNT:-0}}, $(date -u +%Y-%m-%dT%H:%M:%SZ)\""
    );
    for l in &s.setup {
        let _ = writeln!(t, "{l}");
    }
    if let Some(e) = i.executor {
        let _ = writeln!(t, "export TURFSIM_EXECUTOR={}", sh_quote(e));
    }
    let _ = writeln!(
        t,
        "# exec: turfsim becomes the batch shell, so Slurm's B:USR1 warning reaches it."
    );
    let bin = i
        .turfsim
        .to_str()
        .ok_or_else(|| format!("{}: not UTF-8", i.turfsim.display()))?;
    let _ = writeln!(
        t,
        "exec {} campaign task --dir {} --submission {} --index \"$SLURM_ARRAY_TASK_ID\" --threads \"${{SLURM_CPUS_PER_TASK:-1}}\"",
        sh_quote(bin),
        sh_quote(&root),
        i.submission
    );
    Ok(t)
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::path::PathBuf;

    #[test]
    fn script_has_the_array_throttle_logs_signal_and_site_options() {
        let settings = SlurmSettings {
            account: Some("proj7".into()),
            partition: Some("short".into()),
            time: Some("1:00:00".into()),
            cpus_per_task: Some(2),
            max_parallel: Some(3),
            warn_secs: Some(120),
            setup: vec!["module load hdf5".into()],
            directives: vec!["--mem=2G".into()],
            ..Default::default()
        };
        let root = PathBuf::from("/scratch/me/runs/demo");
        let dir = root.join("slurm/4");
        let t = sbatch_script(&ScriptInput {
            campaign: "demo",
            submission: 4,
            n_tasks: 10,
            root: &root,
            dir: &dir,
            turfsim: Path::new("/home/me/bin/turfsim"),
            executor: None,
            settings: &settings,
        })
        .unwrap();
        for want in [
            "#SBATCH --job-name=turfsim-demo\n",
            "#SBATCH --array=0-9%3\n",
            "#SBATCH --output=/scratch/me/runs/demo/slurm/4/logs/%A_%a.log\n",
            "#SBATCH --open-mode=append\n",
            "#SBATCH --cpus-per-task=2\n",
            "#SBATCH --signal=B:USR1@120\n",
            "#SBATCH --requeue\n",
            "#SBATCH --time=1:00:00\n",
            "#SBATCH --partition=short\n",
            "#SBATCH --account=proj7\n",
            "#SBATCH --mem=2G\n",
            "module load hdf5\n",
            "exec '/home/me/bin/turfsim' campaign task --dir '/scratch/me/runs/demo' --submission 4 --index \"$SLURM_ARRAY_TASK_ID\"",
        ] {
            assert!(t.contains(want), "missing {want:?} in\n{t}");
        }
        // All directives come before the first command (sbatch stops reading at it).
        let first_cmd = t.find("set -euo").unwrap();
        assert!(t.rfind("#SBATCH").unwrap() < first_cmd);
        assert!(!t.contains("TURFSIM_EXECUTOR"));
    }

    #[test]
    fn paths_that_cannot_go_into_directives_are_refused() {
        assert!(check_directive_path(Path::new("/a b/c")).is_err());
        assert!(check_directive_path(Path::new("/a/50%")).is_err());
        assert!(check_directive_path(Path::new("/a/b")).is_ok());
        assert_eq!(sh_quote("it's"), r"'it'\''s'");
    }
}
