//! `[slurm]`: the settings of `campaign submit --slurm`, each checked where it is written
//! (words, times, one-line entries, directives).

use toml::Spanned;

use super::SpecError;
use super::ctx::Ctx;
use super::raw::RawSlurm;
use crate::campaign::slurm::options::{SlurmSettings, check_directive, check_word, parse_time};

pub(super) fn slurm_settings(cx: &Ctx, r: &RawSlurm) -> Result<SlurmSettings, SpecError> {
    let word = |v: &Option<Spanned<String>>, key: &str| -> Result<Option<String>, SpecError> {
        match v {
            None => Ok(None),
            Some(v) => match check_word(v.get_ref()) {
                Ok(()) => Ok(Some(v.get_ref().clone())),
                Err(m) => cx.err(Some(v.span()), key, m),
            },
        }
    };
    let at_least_1 = |v: &Option<Spanned<u32>>, key: &str| -> Result<Option<u32>, SpecError> {
        match v {
            Some(x) if *x.get_ref() == 0 => cx.err(Some(x.span()), key, "must be >= 1".into()),
            _ => Ok(v.as_ref().map(|x| *x.get_ref())),
        }
    };
    let lines = |v: &[Spanned<String>], key: &str| -> Result<Vec<String>, SpecError> {
        let mut out = Vec::new();
        for l in v {
            if l.get_ref().trim().is_empty() || l.get_ref().contains(['\n', '\r']) {
                return cx.err(
                    Some(l.span()),
                    key,
                    "each entry must be one non-empty line".into(),
                );
            }
            if key == "slurm.directives"
                && let Err(m) = check_directive(l.get_ref())
            {
                return cx.err(Some(l.span()), key, m);
            }
            out.push(l.get_ref().clone());
        }
        Ok(out)
    };
    if let Some(t) = &r.time
        && let Err(m) = parse_time(t.get_ref())
    {
        return cx.err(Some(t.span()), "slurm.time", m);
    }
    let s = SlurmSettings {
        account: word(&r.account, "slurm.account")?,
        partition: word(&r.partition, "slurm.partition")?,
        time: r.time.as_ref().map(|t| t.get_ref().clone()),
        cpus_per_task: at_least_1(&r.cpus_per_task, "slurm.cpus_per_task")?,
        max_parallel: at_least_1(&r.max_parallel, "slurm.max_parallel")?,
        warn_secs: at_least_1(&r.warn_secs, "slurm.warn_secs")?,
        requeue: r.requeue,
        job_name: word(&r.job_name, "slurm.job_name")?,
        turfsim: match &r.turfsim {
            Some(t) if t.get_ref().trim().is_empty() || t.get_ref().contains('\n') => {
                return cx.err(Some(t.span()), "slurm.turfsim", "must be a path".into());
            }
            t => t.as_ref().map(|t| t.get_ref().clone()),
        },
        setup: lines(&r.setup, "slurm.setup")?,
        directives: lines(&r.directives, "slurm.directives")?,
    };
    if let Err(m) = s.validate() {
        // The combination (warning lead against the time limit): point at the time.
        let (key, span) = if m.starts_with("warn_secs") {
            ("slurm.warn_secs", r.warn_secs.as_ref().map(|w| w.span()))
        } else {
            ("slurm.time", r.time.as_ref().map(|t| t.span()))
        };
        let m = m.split_once(": ").map_or(m.clone(), |(_, b)| b.to_string());
        return cx.err(span, key, m);
    }
    Ok(s)
}
