//! Slurm options: the campaign file's `[slurm]` table, command-line overrides, and the
//! checks both go through (time limits, directive lines).
//!
//! None of this enters a job's identity: where and how a job runs does not change its
//! results.

use serde::{Deserialize, Serialize};

/// Default lead of the warning signal before the time limit, s.
pub const DEFAULT_WARN_SECS: u32 = 300;
/// Slurm's largest `--signal` lead (`sig_time` is 16 bits).
pub const MAX_WARN_SECS: u32 = 65535;

/// sbatch options that the script we write sets itself, so a site directive may not.
pub const MANAGED_DIRECTIVES: &[&str] = &[
    "array",
    "output",
    "error",
    "open-mode",
    "signal",
    "chdir",
    "job-name",
    "cpus-per-task",
    "time",
    "partition",
    "account",
    "requeue",
    "no-requeue",
    "parsable",
    "wait",
];

/// How `campaign submit --slurm` asks for resources: the `[slurm]` table of the campaign
/// file, then command-line overrides ([`SlurmSettings::overridden_by`]).
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct SlurmSettings {
    /// `--account`.
    pub account: Option<String>,
    /// `--partition`.
    pub partition: Option<String>,
    /// `--time`, in a Slurm time format (`30`, `1:00:00`, `2-00:00:00`, ...).
    pub time: Option<String>,
    /// `--cpus-per-task`; also the threads each task hands the executor (default 1).
    pub cpus_per_task: Option<u32>,
    /// Array throttle `%M`: at most this many tasks at once (default: no throttle).
    pub max_parallel: Option<u32>,
    /// Seconds before the time limit at which Slurm sends SIGUSR1 (default 300).
    pub warn_secs: Option<u32>,
    /// `--requeue` (default true): let Slurm requeue a task after preemption or a node
    /// failure; a requeued task resumes from its checkpoint.
    pub requeue: Option<bool>,
    /// `--job-name` (default `turfsim-<campaign>`).
    pub job_name: Option<String>,
    /// The turfsim binary the tasks run (default: the one submitting, by absolute path).
    pub turfsim: Option<String>,
    /// Shell lines run before the task (`module load hdf5`, ...).
    pub setup: Vec<String>,
    /// Further `#SBATCH` options, each as written on the command line (`--mem=4G`).
    pub directives: Vec<String>,
}

impl SlurmSettings {
    /// `self` with every option that `over` sets replaced (lists are appended).
    pub fn overridden_by(&self, over: &SlurmSettings) -> SlurmSettings {
        fn pick<T: Clone>(a: &Option<T>, b: &Option<T>) -> Option<T> {
            b.clone().or_else(|| a.clone())
        }
        SlurmSettings {
            account: pick(&self.account, &over.account),
            partition: pick(&self.partition, &over.partition),
            time: pick(&self.time, &over.time),
            cpus_per_task: pick(&self.cpus_per_task, &over.cpus_per_task),
            max_parallel: pick(&self.max_parallel, &over.max_parallel),
            warn_secs: pick(&self.warn_secs, &over.warn_secs),
            requeue: pick(&self.requeue, &over.requeue),
            job_name: pick(&self.job_name, &over.job_name),
            turfsim: pick(&self.turfsim, &over.turfsim),
            setup: self.setup.iter().chain(&over.setup).cloned().collect(),
            directives: self
                .directives
                .iter()
                .chain(&over.directives)
                .cloned()
                .collect(),
        }
    }

    /// Threads per task.
    pub fn threads(&self) -> u32 {
        self.cpus_per_task.unwrap_or(1).max(1)
    }

    /// Warning lead, s.
    pub fn warn(&self) -> u32 {
        self.warn_secs.unwrap_or(DEFAULT_WARN_SECS)
    }

    /// Check the combination (each value was checked on its own already): the warning must
    /// come before the time limit starts.
    pub fn validate(&self) -> Result<(), String> {
        for (k, v) in [
            ("account", &self.account),
            ("partition", &self.partition),
            ("job_name", &self.job_name),
        ] {
            if let Some(v) = v {
                check_word(v).map_err(|m| format!("{k}: {m}"))?;
            }
        }
        if let Some(t) = &self.time {
            let secs = parse_time(t).map_err(|m| format!("time: {m}"))?;
            if let Some(s) = secs
                && u64::from(self.warn()) >= s
            {
                return Err(format!(
                    "time: the warning signal comes {} s before the end, which is not inside a time limit of {t} ({s} s); lower warn_secs",
                    self.warn()
                ));
            }
        }
        for d in &self.directives {
            check_directive(d).map_err(|m| format!("directives: {m}"))?;
        }
        for l in &self.setup {
            check_line(l).map_err(|m| format!("setup: {m}"))?;
        }
        if let Some(t) = &self.turfsim {
            check_line(t).map_err(|m| format!("turfsim: {m}"))?;
        }
        for (k, v) in [
            ("cpus_per_task", self.cpus_per_task),
            ("max_parallel", self.max_parallel),
        ] {
            if v == Some(0) {
                return Err(format!("{k}: must be >= 1"));
            }
        }
        if let Some(w) = self.warn_secs
            && !(1..=MAX_WARN_SECS).contains(&w)
        {
            return Err(format!(
                "warn_secs: must be in 1..={MAX_WARN_SECS} s, got {w}"
            ));
        }
        Ok(())
    }
}

/// A name-like value: non-empty, no white space or quotes.
pub fn check_word(v: &str) -> Result<(), String> {
    if v.is_empty()
        || v.chars()
            .any(|c| c.is_whitespace() || c == '"' || c == '\'')
    {
        return Err(format!(
            "\"{v}\" must be non-empty, without white space or quotes"
        ));
    }
    Ok(())
}

fn check_line(v: &str) -> Result<(), String> {
    if v.trim().is_empty() || v.contains(['\n', '\r']) {
        return Err(format!("\"{v}\" must be one non-empty line"));
    }
    Ok(())
}

/// An `#SBATCH` option as written on the command line: `--name` or `--name=value`, not
/// one of [`MANAGED_DIRECTIVES`].
pub fn check_directive(d: &str) -> Result<(), String> {
    check_line(d)?;
    let Some(body) = d.strip_prefix("--") else {
        return Err(format!(
            "\"{d}\": write the long form, starting with -- (such as \"--mem=4G\")"
        ));
    };
    let name = body.split('=').next().unwrap_or("");
    if name.is_empty() || !name.chars().all(|c| c.is_ascii_alphanumeric() || c == '-') {
        return Err(format!("\"{d}\": not an option name"));
    }
    if MANAGED_DIRECTIVES.contains(&name) {
        return Err(format!(
            "\"{d}\": --{name} is written by turfsim itself (docs/slurm.md lists the [slurm] keys)"
        ));
    }
    Ok(())
}

/// Parse a Slurm time limit into seconds (`None`: `UNLIMITED`/`INFINITE`). Accepted, as
/// sbatch: `M`, `M:S`, `H:M:S`, `D-H`, `D-H:M`, `D-H:M:S`.
pub fn parse_time(t: &str) -> Result<Option<u64>, String> {
    let s = t.trim();
    if s.eq_ignore_ascii_case("unlimited") || s.eq_ignore_ascii_case("infinite") {
        return Ok(None);
    }
    let bad = || {
        format!(
            "cannot read time limit \"{t}\": use minutes (\"30\"), \"H:MM:SS\" or \"D-HH:MM:SS\""
        )
    };
    let num = |x: &str| -> Result<u64, String> {
        if x.is_empty() || !x.bytes().all(|b| b.is_ascii_digit()) {
            return Err(bad());
        }
        x.parse().map_err(|_| bad())
    };
    let (days, rest) = match s.split_once('-') {
        Some((d, r)) => (Some(num(d)?), r),
        None => (None, s),
    };
    let parts: Vec<u64> = rest.split(':').map(num).collect::<Result<_, _>>()?;
    let secs = match (days, parts.as_slice()) {
        (None, [m]) => m * 60,
        (None, [m, s]) => m * 60 + s,
        (None, [h, m, s]) => h * 3600 + m * 60 + s,
        (Some(d), [h]) => d * 86400 + h * 3600,
        (Some(d), [h, m]) => d * 86400 + h * 3600 + m * 60,
        (Some(d), [h, m, s]) => d * 86400 + h * 3600 + m * 60 + s,
        _ => return Err(bad()),
    };
    if secs == 0 {
        return Err(format!("time limit \"{t}\" is zero"));
    }
    Ok(Some(secs))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn slurm_time_formats() {
        assert_eq!(parse_time("30"), Ok(Some(1800)));
        assert_eq!(parse_time("5:30"), Ok(Some(330)));
        assert_eq!(parse_time("1:00:00"), Ok(Some(3600)));
        assert_eq!(parse_time("2-0"), Ok(Some(172_800)));
        assert_eq!(parse_time("1-02:03"), Ok(Some(93_780)));
        assert_eq!(parse_time("1-02:03:04"), Ok(Some(93_784)));
        assert_eq!(parse_time("UNLIMITED"), Ok(None));
        for bad in ["", "1h", "1:2:3:4", "-1", "1-", "0", "a:b"] {
            assert!(parse_time(bad).is_err(), "{bad}");
        }
    }

    #[test]
    fn directives_and_the_warning_lead() {
        assert!(check_directive("--mem=4G").is_ok());
        assert!(check_directive("--exclusive").is_ok());
        assert!(check_directive("-n 4").is_err());
        assert!(
            check_directive("--array=0-3")
                .unwrap_err()
                .contains("written by turfsim")
        );
        let s = SlurmSettings {
            time: Some("5".into()),
            ..Default::default()
        };
        assert!(s.validate().unwrap_err().contains("lower warn_secs"));
        let s = SlurmSettings {
            warn_secs: Some(60),
            ..s
        };
        assert!(s.validate().is_ok());
        let file = SlurmSettings {
            partition: Some("short".into()),
            time: Some("10".into()),
            directives: vec!["--mem=1G".into()],
            ..Default::default()
        };
        let cli = SlurmSettings {
            time: Some("20".into()),
            directives: vec!["--qos=low".into()],
            ..Default::default()
        };
        let m = file.overridden_by(&cli);
        assert_eq!(m.partition.as_deref(), Some("short"));
        assert_eq!(m.time.as_deref(), Some("20"));
        assert_eq!(m.directives, ["--mem=1G", "--qos=low"]);
    }
}
