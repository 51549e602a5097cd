//! What Slurm says of our array tasks: `squeue` (what is queued or running), `scontrol show
//! job` (requeue counts, exit codes, and tasks that ended within `MinJobAge`), and `sacct`
//! (tasks that ended earlier, where accounting exists; without slurmdbd it has nothing).
//!
//! The commands are run through a [`SlurmCli`], so the reconciliation can be tested on
//! captured outputs without Slurm installed. Parsers take the text the commands print with
//! the exact options of [`Commands`].

use std::collections::BTreeMap;
use std::process::Command;

/// One array task as Slurm sees it.
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub struct TaskView {
    /// SLURM_ARRAY_JOB_ID.
    pub array_job_id: String,
    /// SLURM_ARRAY_TASK_ID.
    pub task_id: u32,
    /// The task's own job id, once it has one (a pending element shares the array's).
    pub job_id: Option<String>,
    /// Job state (PENDING, RUNNING, COMPLETED, TIMEOUT, ...), first word only.
    pub state: String,
    /// Why pending (squeue/scontrol Reason), when given.
    pub reason: Option<String>,
    /// Node list.
    pub node: Option<String>,
    /// Run time so far.
    pub elapsed: Option<String>,
    /// Requeues (scontrol Restarts).
    pub restarts: Option<u32>,
    /// "code:signal".
    pub exit_code: Option<String>,
    /// Which tool said it.
    pub source: &'static str,
}

/// States in which Slurm may still (re)start or run the task.
pub fn is_active(state: &str) -> bool {
    matches!(
        state,
        "PENDING"
            | "RUNNING"
            | "CONFIGURING"
            | "COMPLETING"
            | "REQUEUED"
            | "REQUEUE_HOLD"
            | "REQUEUE_FED"
            | "RESIZING"
            | "SUSPENDED"
            | "STOPPED"
            | "SIGNALING"
            | "STAGE_OUT"
            | "SPECIAL_EXIT"
            | "RESV_DEL_HOLD"
    )
}

/// Ended states after which a job without a final manifest is a failure (not resumable
/// without `--retry-failed`): the program itself failed, not the allocation.
pub fn is_failure(state: &str) -> bool {
    matches!(state, "FAILED" | "OUT_OF_MEMORY" | "BOOT_FAIL")
}

fn clean(v: &str) -> Option<String> {
    let v = v.trim();
    (!v.is_empty() && v != "(null)" && v != "N/A" && v != "None").then(|| v.to_string())
}

/// Expand a task id list as Slurm prints it: `3`, `[0-3]`, `0-3%2`, `[1,4-5%2]`.
pub fn expand_ids(s: &str) -> Vec<u32> {
    let s = s.trim().trim_start_matches('[').trim_end_matches(']');
    let s = s.split('%').next().unwrap_or("");
    let mut out = Vec::new();
    for part in s.split(',') {
        match part.split_once('-') {
            Some((a, b)) => {
                if let (Ok(a), Ok(b)) = (a.trim().parse::<u32>(), b.trim().parse::<u32>()) {
                    out.extend(a..=b.min(a.saturating_add(1_000_000)));
                }
            }
            None => {
                if let Ok(x) = part.trim().parse() {
                    out.push(x);
                }
            }
        }
    }
    out
}

/// `squeue -h -r -t all -j A,B -o '%F|%K|%A|%T|%r|%N|%M'`: array job id, task id, job id,
/// state, reason, nodes, time used.
pub fn parse_squeue(text: &str) -> Vec<TaskView> {
    let mut out = Vec::new();
    for line in text.lines() {
        let f: Vec<&str> = line.split('|').collect();
        if f.len() < 7 {
            continue;
        }
        for task_id in expand_ids(f[1]) {
            let state = f[3].split_whitespace().next().unwrap_or("").to_string();
            out.push(TaskView {
                array_job_id: f[0].trim().to_string(),
                task_id,
                // A pending element still shows the array's own id.
                job_id: (state != "PENDING").then(|| f[2].trim().to_string()),
                state,
                reason: clean(f[4]),
                node: clean(f[5]),
                elapsed: clean(f[6]),
                restarts: None,
                exit_code: None,
                source: "squeue",
            });
        }
    }
    out
}

/// Split a `scontrol show job -o` line into its `Key=Value` fields (a token without `=`
/// continues the previous value: values may hold spaces).
pub fn scontrol_fields(line: &str) -> BTreeMap<String, String> {
    let mut m = BTreeMap::new();
    let mut last: Option<String> = None;
    for tok in line.split_whitespace() {
        match tok.split_once('=') {
            Some((k, v))
                if !k.is_empty()
                    && k.chars()
                        .all(|c| c.is_ascii_alphanumeric() || "/:_".contains(c)) =>
            {
                m.insert(k.to_string(), v.to_string());
                last = Some(k.to_string());
            }
            _ => {
                if let Some(k) = &last
                    && let Some(v) = m.get_mut(k)
                {
                    v.push(' ');
                    v.push_str(tok);
                }
            }
        }
    }
    m
}

/// `scontrol show job -o <array job id>`: one line per task (pending elements may share one
/// line with a range in ArrayTaskId).
pub fn parse_scontrol(text: &str) -> Vec<TaskView> {
    let mut out = Vec::new();
    for line in text.lines() {
        let f = scontrol_fields(line);
        let (Some(array), Some(ids)) = (f.get("ArrayJobId"), f.get("ArrayTaskId")) else {
            continue;
        };
        let state = f
            .get("JobState")
            .map(|s| s.split_whitespace().next().unwrap_or("").to_string())
            .unwrap_or_default();
        for task_id in expand_ids(ids) {
            out.push(TaskView {
                array_job_id: array.clone(),
                task_id,
                job_id: (state != "PENDING")
                    .then(|| f.get("JobId").cloned())
                    .flatten(),
                state: state.clone(),
                reason: f.get("Reason").and_then(|r| clean(r)),
                node: f.get("NodeList").and_then(|r| clean(r)),
                elapsed: f.get("RunTime").and_then(|r| clean(r)),
                restarts: f.get("Restarts").and_then(|r| r.parse().ok()),
                exit_code: f.get("ExitCode").and_then(|r| clean(r)),
                source: "scontrol",
            });
        }
    }
    out
}

/// `sacct -n -P -X -j A,B -o JobID,JobIDRaw,State,ExitCode,NodeList,Elapsed`.
pub fn parse_sacct(text: &str) -> Vec<TaskView> {
    let mut out = Vec::new();
    for line in text.lines() {
        let f: Vec<&str> = line.split('|').collect();
        if f.len() < 6 {
            continue;
        }
        let Some((array, ids)) = f[0].trim().split_once('_') else {
            continue;
        };
        let state = f[2].split_whitespace().next().unwrap_or("").to_string();
        for task_id in expand_ids(ids) {
            out.push(TaskView {
                array_job_id: array.to_string(),
                task_id,
                job_id: (state != "PENDING").then(|| f[1].trim().to_string()),
                state: state.clone(),
                reason: None,
                node: clean(f[4]).filter(|n| n != "None assigned"),
                elapsed: clean(f[5]),
                restarts: None,
                exit_code: clean(f[3]),
                source: "sacct",
            });
        }
    }
    out
}

/// Running the Slurm commands (the real ones, or canned answers in tests). Each returns the
/// command's standard output, `Ok("")` when Slurm does not know the ids, or `Err` when
/// Slurm cannot be asked (command missing, controller down, no accounting).
pub trait SlurmCli {
    /// `squeue` over the given array job ids.
    fn squeue(&self, arrays: &[String]) -> Result<String, String>;
    /// `scontrol show job -o` of one array.
    fn scontrol(&self, array: &str) -> Result<String, String>;
    /// `sacct` over the given array job ids.
    fn sacct(&self, arrays: &[String]) -> Result<String, String>;
    /// `sbatch --parsable SCRIPT`: the array job id (and cluster, if any).
    fn sbatch(&self, script: &std::path::Path) -> Result<String, String>;
    /// The cluster's MaxArraySize (`scontrol show config`), when it can be asked.
    fn max_array_size(&self) -> Option<u32> {
        None
    }
}

/// MaxArraySize from `scontrol show config` output.
pub fn parse_max_array_size(config: &str) -> Option<u32> {
    config.lines().find_map(|l| {
        let (k, v) = l.split_once('=')?;
        (k.trim() == "MaxArraySize").then(|| v.trim().parse().ok())?
    })
}

/// The real commands, from PATH (SLURM_CONF and the rest of the environment pass through).
#[derive(Debug, Default, Clone, Copy)]
pub struct Commands;

fn run(cmd: &mut Command) -> Result<String, String> {
    let name = format!("{:?}", cmd.get_program());
    let out = cmd.output().map_err(|e| format!("{name}: {e}"))?;
    let stdout = String::from_utf8_lossy(&out.stdout).into_owned();
    let stderr = String::from_utf8_lossy(&out.stderr).trim().to_string();
    if out.status.success() {
        return Ok(stdout);
    }
    if stderr.contains("Invalid job id specified") {
        return Ok(String::new());
    }
    Err(format!(
        "{name} exited with {}: {}",
        out.status,
        if stderr.is_empty() {
            "(no message)"
        } else {
            &stderr
        }
    ))
}

impl SlurmCli for Commands {
    fn squeue(&self, arrays: &[String]) -> Result<String, String> {
        run(Command::new("squeue").args([
            "-h",
            "-r",
            "-t",
            "all",
            "-j",
            &arrays.join(","),
            "-o",
            "%F|%K|%A|%T|%r|%N|%M",
        ]))
    }

    fn scontrol(&self, array: &str) -> Result<String, String> {
        run(Command::new("scontrol").args(["show", "job", "-o", array]))
    }

    fn sacct(&self, arrays: &[String]) -> Result<String, String> {
        run(Command::new("sacct").args([
            "-n",
            "-P",
            "-X",
            "-j",
            &arrays.join(","),
            "-o",
            "JobID,JobIDRaw,State,ExitCode,NodeList,Elapsed",
        ]))
    }

    fn sbatch(&self, script: &std::path::Path) -> Result<String, String> {
        run(Command::new("sbatch").arg("--parsable").arg(script)).map(|s| s.trim().to_string())
    }

    fn max_array_size(&self) -> Option<u32> {
        run(Command::new("scontrol").args(["show", "config"]))
            .ok()
            .and_then(|t| parse_max_array_size(&t))
    }
}

/// Tasks by (array job id, task id).
pub type QueueView = BTreeMap<(String, u32), TaskView>;

/// Slurm's view of the given arrays: every task any tool knows, keyed by (array, task).
/// `squeue` decides the state while a task is queued; `scontrol` adds requeue counts and
/// exit codes and knows recently ended tasks; `sacct` fills in the rest where accounting
/// exists. Err when `squeue` cannot be asked (then nothing may be concluded from absence).
pub fn view(cli: &dyn SlurmCli, arrays: &[String]) -> Result<(QueueView, Vec<String>), String> {
    let mut notes = Vec::new();
    let mut m = QueueView::new();
    if arrays.is_empty() {
        return Ok((m, notes));
    }
    for t in parse_squeue(&cli.squeue(arrays)?) {
        m.insert((t.array_job_id.clone(), t.task_id), t);
    }
    for a in arrays {
        match cli.scontrol(a) {
            Ok(text) => {
                for t in parse_scontrol(&text) {
                    let key = (t.array_job_id.clone(), t.task_id);
                    match m.get_mut(&key) {
                        Some(q) => {
                            q.restarts = t.restarts;
                            q.exit_code = t.exit_code;
                            if q.job_id.is_none() {
                                q.job_id = t.job_id;
                            }
                        }
                        None => {
                            m.insert(key, t);
                        }
                    }
                }
            }
            Err(e) => notes.push(format!("scontrol: {e}")),
        }
    }
    let missing: Vec<String> = arrays
        .iter()
        .filter(|a| !m.keys().any(|(x, _)| x == *a))
        .cloned()
        .collect();
    if !missing.is_empty() {
        match cli.sacct(&missing) {
            Ok(text) => {
                for t in parse_sacct(&text) {
                    m.entry((t.array_job_id.clone(), t.task_id)).or_insert(t);
                }
            }
            Err(e) => notes.push(format!("sacct: {e}")),
        }
    }
    Ok((m, notes))
}

#[cfg(test)]
mod tests {
    use super::*;

    // Captured from Slurm 22.05.8 (Debian 12): see tests/slurm/README.md.
    const SQUEUE: &str = include_str!("../../../tests/slurm/squeue_array_running.txt");
    const SCONTROL: &str = include_str!("../../../tests/slurm/scontrol_array_running.txt");
    const REQUEUED: &str = include_str!("../../../tests/slurm/scontrol_array_requeued.txt");
    const FAILED: &str = include_str!("../../../tests/slurm/scontrol_array_failed.txt");
    const ENDED: &str = include_str!("../../../tests/slurm/squeue_arrays_ended.txt");

    #[test]
    fn squeue_lines_one_per_task() {
        let v = parse_squeue(SQUEUE);
        assert_eq!(v.len(), 4);
        let by: BTreeMap<u32, &TaskView> = v.iter().map(|t| (t.task_id, t)).collect();
        assert_eq!(by[&2].state, "PENDING");
        assert_eq!(
            by[&2].job_id, None,
            "a pending element has no job id of its own"
        );
        assert_eq!(by[&2].reason.as_deref(), Some("JobArrayTaskLimit"));
        assert_eq!(by[&0].job_id.as_deref(), Some("2"));
        assert_eq!(by[&0].node.as_deref(), Some("localhost"));
        assert_eq!(by[&0].reason, None, "None is no reason");
        let ended = parse_squeue(ENDED);
        assert_eq!(ended.len(), 6);
        assert!(ended.iter().all(|t| !is_active(&t.state)));
        assert!(
            ended
                .iter()
                .filter(|t| t.array_job_id == "11")
                .all(|t| is_failure(&t.state))
        );
    }

    #[test]
    fn scontrol_ranges_restarts_exit_codes_and_values_with_spaces() {
        let f = scontrol_fields("JobId=7 ArrayJobId=7 Command=/tmp/a b/submit.sbatch WorkDir=/tmp");
        assert_eq!(f["Command"], "/tmp/a b/submit.sbatch");
        let v = parse_scontrol(SCONTROL);
        assert_eq!(v.len(), 4, "2-3%2 is two tasks");
        let ids: Vec<u32> = v.iter().map(|t| t.task_id).collect();
        assert_eq!(ids, [2, 3, 1, 0]);
        assert_eq!(v[0].state, "PENDING");
        assert_eq!(v[3].job_id.as_deref(), Some("2"));
        let r = parse_scontrol(REQUEUED);
        let t1 = r.iter().find(|t| t.task_id == 1).unwrap();
        assert_eq!((t1.state.as_str(), t1.restarts), ("COMPLETED", Some(1)));
        let f = parse_scontrol(FAILED);
        assert_eq!(f.len(), 4);
        assert!(f.iter().all(|t| t.exit_code.as_deref() == Some("127:0")));
    }

    #[test]
    fn sacct_states_and_ranges() {
        // sacct -P lines as its manual documents them (no accounting here to capture from).
        let text = "7_0|8|COMPLETED|0:0|localhost|00:00:21\n7_1|9|CANCELLED by 0|0:15|localhost|00:00:05\n7_[2-3]|7|PENDING|0:0|None assigned|00:00:00\n";
        let v = parse_sacct(text);
        assert_eq!(v.len(), 4);
        assert_eq!(v[1].state, "CANCELLED");
        assert_eq!(v[2].node, None);
        assert_eq!(v[3].task_id, 3);
    }

    #[test]
    fn max_array_size_from_the_config() {
        let c = "MaxArraySize            = 10001\nMaxJobCount             = 10000\n";
        assert_eq!(parse_max_array_size(c), Some(10001));
        assert_eq!(parse_max_array_size("x = 1"), None);
    }

    #[test]
    fn id_lists() {
        assert_eq!(expand_ids("3"), [3]);
        assert_eq!(expand_ids("[0-3%2]"), [0, 1, 2, 3]);
        assert_eq!(expand_ids("1,4-5"), [1, 4, 5]);
        assert!(expand_ids("N/A").is_empty());
    }

    struct Canned;
    impl SlurmCli for Canned {
        fn squeue(&self, _: &[String]) -> Result<String, String> {
            Ok(SQUEUE.into())
        }
        fn scontrol(&self, _: &str) -> Result<String, String> {
            Ok(SCONTROL.into())
        }
        fn sacct(&self, _: &[String]) -> Result<String, String> {
            Err("Slurm accounting storage is disabled".into())
        }
        fn sbatch(&self, _: &std::path::Path) -> Result<String, String> {
            unreachable!()
        }
    }

    #[test]
    fn the_view_merges_squeue_and_scontrol() {
        let (m, notes) = view(&Canned, &["1".into(), "5".into()]).unwrap();
        assert_eq!(m.len(), 4);
        let t1 = &m[&("1".to_string(), 1)];
        assert_eq!((t1.source, t1.restarts), ("squeue", Some(0)));
        assert_eq!(t1.exit_code.as_deref(), Some("0:0"), "from scontrol");
        assert!(
            notes
                .iter()
                .any(|n| n.contains("accounting storage is disabled"))
        );
    }
}
