//! `[model]` (overrides of the ModelParams defaults) and `[compress] model` (the keys the
//! compression runs with other values), with the keys the compression may not set.

use super::ctx::Ctx;
use super::raw::RawFile;
use super::{CompressParams, SpecError};
use crate::model::{ModelParams, ParamError};

fn param_key(e: &ParamError) -> Option<&'static str> {
    match e {
        ParamError::NotPositive { key, .. }
        | ParamError::Negative { key, .. }
        | ParamError::OutOfRange { key, .. } => Some(key),
        ParamError::Parse(_) => None,
    }
}

/// `[model]`: overrides of the ModelParams defaults by their names, with the punch speed
/// from `[compress]`, validated as a whole. A key the model leaves unread at the others'
/// values ([`ModelParams::unread_at_default`]: the Anderson depth below 2 projected
/// passes, the passes without implicit friction) goes back to its default, with a note,
/// so that the same bits have one job id.
pub(super) fn parse_model(
    cx: &Ctx,
    raw: &RawFile,
    compress: &Option<CompressParams>,
    notes: &mut Vec<String>,
) -> Result<ModelParams, SpecError> {
    let known = ModelParams::keys();
    let mut table = toml::Table::new();
    for (k, v) in &raw.model {
        let key = format!("model.{k}");
        if !known.contains(k) {
            let list: Vec<&str> = known.iter().map(|s| s.as_str()).collect();
            return cx.err(
                Some(v.span()),
                &key,
                format!("unknown model parameter; known: {}", list.join(", ")),
            );
        }
        if k == "punch_speed_um_per_us" {
            return cx.err(
                Some(v.span()),
                &key,
                "set the punch speed as [compress] speed_um_per_us".into(),
            );
        }
        let mut one = toml::Table::new();
        one.insert(k.clone(), v.get_ref().clone());
        if let Err(e) = toml::Value::Table(one).try_into::<ModelParams>() {
            return cx.err(Some(v.span()), &key, e.message().trim().to_string());
        }
        table.insert(k.clone(), v.get_ref().clone());
    }
    let mut model: ModelParams = match toml::Value::Table(table).try_into() {
        Ok(m) => m,
        Err(e) => return cx.err(None, "model", e.message().trim().to_string()),
    };
    if let Some(c) = compress {
        model.punch_speed_um_per_us = c.speed_um_per_us;
    }
    if let Err(e) = model.validate() {
        let key = param_key(&e).unwrap_or("");
        let span = raw.model.get(key).map(|v| v.span());
        let key = if key.is_empty() {
            "model".to_string()
        } else {
            format!("model.{key}")
        };
        return cx.err(span, &key, e.to_string());
    }
    let read = model.clone().unread_at_default();
    let read_fields = read.fields();
    for (key, value) in model.fields() {
        if raw.model.contains_key(&key) && !read_fields.contains(&(key.clone(), value)) {
            notes.push(format!(
                "`model.{key}` is not read by this model (its other keys leave it unused): it is put back at {} and does not enter the job ids",
                if key == "friction_linear_passes" { "false" } else { "its default" }
            ));
        }
    }
    Ok(read)
}

/// Model keys `[compress] model` may not set, and why.
fn compress_model_refusal(key: &str) -> Option<&'static str> {
    if key == "punch_speed_um_per_us" {
        Some("the punch speed's one home is [compress] speed_um_per_us")
    } else if crate::campaign::job::GENERATION_MODEL_KEYS.contains(&key) {
        Some(
            "the generator reads it, so it shapes the turf the compression starts from: set it in [model]",
        )
    } else if key == "jacobian_refresh_steps" {
        Some("checkpoints fall on multiples of it in every stage: set it in [model]")
    } else if key.starts_with("relax_warmup") {
        Some("only the relaxation reads it: set it in [model]")
    } else {
        None
    }
}

/// `[compress] model`: the model keys the compression runs with other values than
/// `[model]` (job.rs: which keys each stage reads), each validated on the model.
pub(super) fn parse_compress_model(
    cx: &Ctx,
    raw: &RawFile,
    model: &ModelParams,
    compress: Option<CompressParams>,
) -> Result<Option<CompressParams>, SpecError> {
    let Some(entries) = raw.compress.as_ref().map(|c| &c.model) else {
        return Ok(compress);
    };
    let Some(mut c) = compress else {
        return Ok(None);
    };
    let known = ModelParams::keys();
    let mut run = model.clone();
    for (k, v) in entries {
        let key = format!("compress.model.{k}");
        if !known.contains(k) {
            return cx.err(
                Some(v.span()),
                &key,
                format!("unknown model parameter; known: {}", known.join(", ")),
            );
        }
        if let Some(why) = compress_model_refusal(k) {
            return cx.err(
                Some(v.span()),
                &key,
                format!("not a compression setting: {why}"),
            );
        }
        let literal = v.get_ref().to_string();
        run = match run.with_override(k, &literal) {
            Ok(m) => m,
            Err(e) => return cx.err(Some(v.span()), &key, e.to_string()),
        };
        // Kept only where it differs from [model]: an override to the same value is the
        // same compression (and the same job id).
        let same = model.with_override(k, &literal).is_ok_and(|m| &m == model);
        if !same {
            c.model.insert(k.clone(), literal);
        }
    }
    Ok(Some(c))
}
