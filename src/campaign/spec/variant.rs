//! `[[variant]]`: the campaign once per variant, each validated as the whole file with its
//! overrides, the jobs interleaved (grid point, realization, then variant).

use std::collections::BTreeMap;
use std::path::Path;

use toml::Spanned;

use super::ctx::Ctx;
use super::raw::{RawFile, RawVariant};
use super::{CampaignSpec, MAX_JOBS, MAX_NAME_LEN, PlannedJob, SpecError};
use crate::sim::StageKind;

impl CampaignSpec {
    /// A campaign with `[[variant]]` tables: the file is expanded once per variant, with the
    /// variant's `model` and `turf` entries laid over `[model]` and `[turf]`, and every
    /// variant is validated as the whole campaign would be. Jobs are interleaved (grid
    /// point, realization, then variant), so a partly run campaign has every variant at the
    /// same realizations. Model-only variants share their turfs with the first variant:
    /// the generator's seed does not depend on model parameters that do not shape the turf
    /// (`campaign::physics::turf_seed`), so the variants are paired turf by turf.
    pub(super) fn with_variants(
        cx: &Ctx,
        raw: &RawFile,
        text: &str,
        path: &Path,
    ) -> Result<CampaignSpec, SpecError> {
        let first = &raw.variant[0].name;
        if raw.ensemble.is_some() {
            return cx.err(
                Some(first.span()),
                "variant",
                "[[variant]] and [ensemble] together are not supported yet (an ensemble point would mix variants): use grid.realizations".into(),
            );
        }
        let names = variant_names(cx, raw)?;
        let doc: toml::Table = toml::from_str(text).expect("the file parsed once already");
        let mut specs: Vec<CampaignSpec> = Vec::new();
        for v in &raw.variant {
            let name = v.name.get_ref();
            let spec = Self::variant_spec(cx, &doc, v, path)?;
            if let Some(s0) = specs.first()
                && s0.checkpoint_every != spec.checkpoint_every
            {
                return cx.err(
                    Some(v.name.span()),
                    "variant",
                    format!(
                        "in variant \"{name}\": checkpoints every {} steps, the first variant every {}; set [checkpoint] every_steps to a multiple of every variant's model.jacobian_refresh_steps",
                        spec.checkpoint_every, s0.checkpoint_every
                    ),
                );
            }
            specs.push(spec);
        }
        let n_jobs: usize = specs.iter().map(|s| s.jobs.len()).sum();
        if n_jobs as u64 > MAX_JOBS {
            return cx.err(
                Some(first.span()),
                "variant",
                format!(
                    "{} variants make {n_jobs} jobs, more than the {MAX_JOBS} one campaign may plan; split the campaign",
                    specs.len()
                ),
            );
        }
        let jobs = interleave_variant_jobs(cx, raw, &specs, &names, n_jobs)?;
        let mut spec = specs.swap_remove(0);
        spec.source_blake3 = blake3::hash(text.as_bytes()).to_hex().to_string();
        let relaxations: std::collections::BTreeSet<String> = jobs
            .iter()
            .filter_map(|j| {
                crate::campaign::identity::stage_identities(&j.params)
                    .into_iter()
                    .find(|s| s.kind == StageKind::Relax)
                    .map(|s| s.id)
            })
            .collect();
        if relaxations.len() < jobs.len() {
            spec.notes.push(format!(
                "{} jobs relax {} distinct turfs: each relaxation is computed once and shared (stages addressed by content)",
                jobs.len(),
                relaxations.len()
            ));
        }
        spec.jobs = jobs;
        Ok(spec)
    }

    /// One variant's campaign: the file's table `doc` with the variant's `model`, `turf`
    /// and `compress` entries laid over, parsed and validated (errors point at the
    /// variant).
    fn variant_spec(
        cx: &Ctx,
        doc: &toml::Table,
        v: &RawVariant,
        path: &Path,
    ) -> Result<CampaignSpec, SpecError> {
        let name = v.name.get_ref();
        let mut d = doc.clone();
        d.remove("variant");
        for (section, entries) in [
            ("model", &v.model),
            ("turf", &v.turf),
            ("compress", &v.compress),
        ] {
            if entries.is_empty() {
                continue;
            }
            let table = d
                .entry(section)
                .or_insert_with(|| toml::Value::Table(toml::Table::new()))
                .as_table_mut()
                .expect("[model], [turf] and [compress] are tables (the file parsed)");
            for (k, val) in entries {
                // `compress = { model = { ... } }` is laid over [compress] model key by key.
                match (table.get_mut(k), val.get_ref()) {
                    (Some(toml::Value::Table(old)), toml::Value::Table(new)) => {
                        for (kk, vv) in new {
                            old.insert(kk.clone(), vv.clone());
                        }
                    }
                    _ => {
                        table.insert(k.clone(), val.get_ref().clone());
                    }
                }
            }
        }
        let sub = toml::to_string(&d).expect("a TOML table serialises");
        match Self::from_str_named(&sub, path) {
            Ok(spec) => Ok(spec),
            Err(SpecError::Invalid { key, message, .. }) => {
                // Point at the override when the complaint is about one, else at the
                // variant's name (the combination is what fails).
                let own = |prefix: &str, m: &BTreeMap<String, Spanned<toml::Value>>| {
                    key.strip_prefix(prefix)
                        .and_then(|k| m.get(k))
                        .map(|x| x.span())
                };
                let span = own("model.", &v.model)
                    .or_else(|| own("turf.", &v.turf))
                    .or_else(|| own("compress.", &v.compress))
                    .or_else(|| own("compress.model.", &v.compress))
                    .unwrap_or_else(|| v.name.span());
                cx.err(
                    Some(span),
                    &format!("variant.{key}"),
                    format!("in variant \"{name}\": {message}"),
                )
            }
            Err(e) => Err(e),
        }
    }
}

/// The `[[variant]]` names, in file order, checked (allowed characters and length, each
/// used once).
fn variant_names<'r>(cx: &Ctx, raw: &'r RawFile) -> Result<Vec<&'r str>, SpecError> {
    let mut names: Vec<&str> = Vec::new();
    for v in &raw.variant {
        let n = v.name.get_ref().as_str();
        if n.is_empty()
            || n.len() > MAX_NAME_LEN
            || !n
                .chars()
                .all(|c| c.is_ascii_alphanumeric() || "_-.+=".contains(c))
        {
            return cx.err(
                Some(v.name.span()),
                "variant.name",
                format!("\"{n}\" must be 1 to {MAX_NAME_LEN} characters of A-Z a-z 0-9 _ - . + ="),
            );
        }
        if names.contains(&n) {
            return cx.err(
                Some(v.name.span()),
                "variant.name",
                format!("\"{n}\" is used twice"),
            );
        }
        names.push(n);
    }
    Ok(names)
}

/// The variants' jobs interleaved (grid point, realization, then variant), each marked
/// with its variant's name; refused when two variants plan the same job.
fn interleave_variant_jobs(
    cx: &Ctx,
    raw: &RawFile,
    specs: &[CampaignSpec],
    names: &[&str],
    n_jobs: usize,
) -> Result<Vec<PlannedJob>, SpecError> {
    let per = specs[0].jobs.len();
    let mut jobs = Vec::with_capacity(n_jobs);
    let mut owner: BTreeMap<String, &str> = BTreeMap::new();
    for i in 0..per {
        for (spec, name) in specs.iter().zip(names) {
            let mut job = spec.jobs[i].clone();
            if let Some(other) = owner.insert(job.identity.id.clone(), name) {
                let span = raw.variant.iter().find(|v| v.name.get_ref() == name);
                return cx.err(
                    span.map(|v| v.name.span()),
                    "variant",
                    format!(
                        "variants \"{other}\" and \"{name}\" plan the same jobs (their parameters are identical)"
                    ),
                );
            }
            job.params.variant = name.to_string();
            jobs.push(job);
        }
    }
    Ok(jobs)
}
