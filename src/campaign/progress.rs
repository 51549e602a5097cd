//! Progress display: indicatif bars on a terminal (one for jobs, one per worker), plain
//! lines otherwise (at most one per worker every few seconds, plus stage and job ends).

use std::sync::Mutex;
use std::sync::atomic::{AtomicU64, Ordering};
use std::time::{Duration, Instant};

use indicatif::{MultiProgress, ProgressBar, ProgressDrawTarget, ProgressStyle};

use super::identity::short;
use crate::sim::StageKind;

const PLAIN_EVERY: Duration = Duration::from_secs(5);

/// Shared progress of one `campaign run` process.
pub struct Progress {
    bars: Option<(MultiProgress, ProgressBar, Vec<ProgressBar>)>,
    /// Jobs of the plans: grows when an adaptive ensemble adds realizations.
    total: AtomicU64,
    done: AtomicU64,
    last_line: Mutex<Vec<Option<Instant>>>,
}

fn eta(remaining: u64, rate: Option<f64>) -> String {
    match rate {
        Some(r) if r > 0.0 => hms(remaining as f64 / r),
        _ => "?".into(),
    }
}

/// Seconds as `h:mm:ss`, rounded to the second.
pub fn hms(seconds: f64) -> String {
    let s = seconds.max(0.0).round() as u64;
    format!("{}:{:02}:{:02}", s / 3600, (s / 60) % 60, s % 60)
}

impl Progress {
    /// `bars`: draw on the terminal; `total`/`done`: job counts at the start.
    pub fn new(bars: bool, total: u64, done: u64, workers: usize) -> Progress {
        let bars = bars.then(|| {
            let multi = MultiProgress::with_draw_target(ProgressDrawTarget::stderr());
            let jobs = multi.add(ProgressBar::new(total));
            jobs.set_style(
                ProgressStyle::with_template(
                    "jobs {pos}/{len} [{bar:30}] {elapsed_precise} elapsed, ETA {eta}",
                )
                .expect("template")
                .progress_chars("=> "),
            );
            jobs.set_position(done);
            let workers = (0..workers)
                .map(|_| {
                    let b = multi.add(ProgressBar::new(1));
                    b.set_style(ProgressStyle::with_template("  {msg}").expect("template"));
                    b
                })
                .collect();
            (multi, jobs, workers)
        });
        Progress {
            bars,
            total: AtomicU64::new(total),
            done: AtomicU64::new(done),
            last_line: Mutex::new(vec![None; workers]),
        }
    }

    fn plain(&self, force: bool, worker: usize, text: &str) {
        // Never poisoned: nothing below panics (a failed write to standard output is
        // remembered by `io::stdout`, not raised), and a poisoned lock is taken as it is.
        let mut last = self.last_line.lock().unwrap_or_else(|p| p.into_inner());
        let due = last
            .get(worker)
            .copied()
            .flatten()
            .is_none_or(|t| t.elapsed() >= PLAIN_EVERY);
        if force || due {
            if let Some(slot) = last.get_mut(worker) {
                *slot = Some(Instant::now());
            }
            outln!("{text}");
        }
    }

    /// A free-form message for worker `worker`.
    pub fn line(&self, worker: usize, text: &str) {
        match &self.bars {
            Some((multi, _, _)) => {
                let _ = multi.println(text);
            }
            None => self.plain(true, worker, &format!("[w{worker}] {text}")),
        }
    }

    /// Progress within a stage.
    pub fn stage(
        &self,
        worker: usize,
        job: &str,
        kind: StageKind,
        step: u64,
        total: u64,
        rate: Option<f64>,
    ) {
        let rate_s = rate.map_or("-".to_string(), |r| format!("{r:.3e}"));
        let text = format!(
            "job {} {} step {step}/{total} ({rate_s} steps/s, stage ETA {}); jobs {}/{}",
            short(job),
            kind.name(),
            eta(total.saturating_sub(step), rate),
            self.done.load(Ordering::Relaxed),
            self.total.load(Ordering::Relaxed)
        );
        match &self.bars {
            Some((_, _, w)) => {
                if let Some(b) = w.get(worker) {
                    b.set_message(format!("[w{worker}] {text}"));
                }
            }
            None => self.plain(
                step == 0 || step >= total,
                worker,
                &format!("[w{worker}] {text}"),
            ),
        }
    }

    /// Worker idle, waiting for leases held by others.
    pub fn idle(&self, worker: usize) {
        if let Some((_, _, w)) = &self.bars
            && let Some(b) = w.get(worker)
        {
            b.set_message(format!(
                "[w{worker}] waiting for jobs leased by other workers"
            ));
        }
    }

    /// A job ended (`ok`: done; else failed or given up).
    pub fn job_finished(&self, worker: usize, job: &str, ok: bool) {
        let d = if ok {
            self.done.fetch_add(1, Ordering::Relaxed) + 1
        } else {
            self.done.load(Ordering::Relaxed)
        };
        if let Some((_, jobs, _)) = &self.bars {
            jobs.set_position(d);
        }
        let what = if ok { "done" } else { "stopped" };
        self.line(
            worker,
            &format!(
                "job {} {what}; jobs {d}/{} done",
                short(job),
                self.total.load(Ordering::Relaxed)
            ),
        );
    }

    /// The plans now have `total` jobs (an adaptive ensemble grew); never below the done.
    pub fn set_total(&self, total: u64) {
        let t = total.max(self.done.load(Ordering::Relaxed));
        self.total.store(t, Ordering::Relaxed);
        if let Some((_, jobs, _)) = &self.bars {
            jobs.set_length(t);
        }
    }

    /// Clear the bars.
    pub fn finish(&self) {
        if let Some((_, jobs, w)) = &self.bars {
            for b in w {
                b.finish_and_clear();
            }
            jobs.finish();
        }
    }
}
