//! `[series]`: one `[[variant]]` per value of one key, named `<key's last part>=<value>`,
//! the first the reference; with a tolerance, adaptive ([`crate::campaign::series`]).

use std::collections::BTreeMap;
use std::path::Path;

use toml::Spanned;

use super::ctx::{Ctx, short_num};
use super::raw::{RawFile, RawSeries};
use super::{CampaignSpec, OBSERVABLES, Series, SpecError};
use crate::model::ModelParams;

impl CampaignSpec {
    /// A campaign with a `[series]`: one `[[variant]]` per value, named `<key's last
    /// part>=<value>`, setting the key (`model.<k>`, `compress.<k>` or
    /// `compress.model.<k>`); the first value is the reference the others are paired with.
    pub(super) fn with_series(
        cx: &Ctx,
        raw: &RawFile,
        series: &RawSeries,
        text: &str,
        path: &Path,
    ) -> Result<CampaignSpec, SpecError> {
        let key = series.key.get_ref().as_str();
        if !raw.variant.is_empty() {
            return cx.err(
                Some(series.key.span()),
                "series",
                "[series] and [[variant]] together are not supported: a series is a list of variants".into(),
            );
        }
        let parts = series_key_parts(cx, series)?;
        let values = series.values.get_ref();
        if values.len() < 2 {
            return cx.err(
                Some(series.values.span()),
                "series.values",
                "a series needs at least two values (the first is the reference)".into(),
            );
        }
        let tolerance = series_tolerance(cx, series)?;
        let mut doc: toml::Table = toml::from_str(text).expect("the file parsed once already");
        doc.remove("series");
        let variants = series_variants(&parts, values);
        let names: Vec<String> = variants
            .iter()
            .filter_map(|v| v.get("name").and_then(|n| n.as_str()).map(str::to_string))
            .collect();
        doc.insert("variant".into(), toml::Value::Array(variants));
        let sub = toml::to_string(&doc).expect("a TOML table serialises");
        let mut spec = match Self::from_str_named(&sub, path) {
            Ok(s) => s,
            Err(SpecError::Invalid {
                key: k, message, ..
            }) => {
                return cx.err(
                    Some(series.values.span()),
                    &format!("series ({k})"),
                    message,
                );
            }
            Err(e) => return Err(e),
        };
        spec.source_blake3 = blake3::hash(text.as_bytes()).to_hex().to_string();
        if !tolerance.is_empty() && spec.jobs[0].params.compress.is_none() {
            return cx.err(
                series.tolerance.as_ref().map(|t| t.span()),
                "series.tolerance",
                "the observables are measured in compression, and this campaign never compresses: want a compression item (sigma_b, modulus, ...) or remove the tolerance".into(),
            );
        }
        if !tolerance.is_empty() {
            spec.notes.push(format!(
                "adaptive series: runs {} and {} first, then each next value until neighbours agree within the tolerance",
                names[0], names[1]
            ));
        }
        spec.series = Some(Series {
            key: key.to_string(),
            names,
            tolerance,
        });
        Ok(spec)
    }
}

/// The `[series] key`'s dotted parts, checked to name a key a series can vary
/// (`model.<k>`, `compress.speed_um_per_us`, `compress.max_strain`, `compress.model.<k>`).
fn series_key_parts<'s>(cx: &Ctx, series: &'s RawSeries) -> Result<Vec<&'s str>, SpecError> {
    let key = series.key.get_ref().as_str();
    let parts: Vec<&str> = key.split('.').collect();
    let ok = match parts.as_slice() {
        ["model", k] => ModelParams::keys().iter().any(|x| x.as_str() == *k),
        ["compress", "speed_um_per_us" | "max_strain"] => true,
        ["compress", "model", k] => ModelParams::keys().iter().any(|x| x.as_str() == *k),
        _ => false,
    };
    if !ok {
        return cx.err(
            Some(series.key.span()),
            "series.key",
            format!(
                "\"{key}\" is not a key a series can vary: model.<key>, compress.speed_um_per_us, compress.max_strain or compress.model.<key> (model keys: {})",
                ModelParams::keys().join(", ")
            ),
        );
    }
    Ok(parts)
}

/// The `[series] tolerance` table, checked (known observables, relative tolerances in
/// (0, 1]); empty without one.
fn series_tolerance(cx: &Ctx, series: &RawSeries) -> Result<BTreeMap<String, f64>, SpecError> {
    let mut tolerance = BTreeMap::new();
    if let Some(t) = &series.tolerance {
        if t.get_ref().is_empty() {
            return cx.err(
                Some(t.span()),
                "series.tolerance",
                "an empty tolerance: name the observables and their relative tolerances, or leave the key out".into(),
            );
        }
        for (k, v) in t.get_ref() {
            if !OBSERVABLES.iter().any(|(n, _)| n == k) {
                let names: Vec<&str> = OBSERVABLES.iter().map(|(n, _)| *n).collect();
                return cx.err(
                    Some(v.span()),
                    &format!("series.tolerance.{k}"),
                    format!("unknown observable; known: {}", names.join(", ")),
                );
            }
            let x = *v.get_ref();
            if !(x.is_finite() && x > 0.0 && x <= 1.0) {
                return cx.err(
                    Some(v.span()),
                    &format!("series.tolerance.{k}"),
                    format!("a relative tolerance in (0, 1], got {}", short_num(x)),
                );
            }
            tolerance.insert(k.clone(), x);
        }
    }
    Ok(tolerance)
}

/// One `[[variant]]` table a series value, named `<leaf>=<value>`, setting the key whose
/// dotted `parts` are given.
fn series_variants(parts: &[&str], values: &[Spanned<toml::Value>]) -> Vec<toml::Value> {
    let leaf = parts[parts.len() - 1];
    let mut variants = Vec::new();
    for v in values {
        let shown = match v.get_ref() {
            toml::Value::String(s) => s.clone(),
            other => other.to_string(),
        };
        let mut t = toml::Table::new();
        t.insert(
            "name".into(),
            toml::Value::String(format!("{leaf}={shown}")),
        );
        let mut inner = toml::Table::new();
        inner.insert(leaf.to_string(), v.get_ref().clone());
        let entry = match parts {
            ["compress", "model", _] => {
                let mut m = toml::Table::new();
                m.insert("model".into(), toml::Value::Table(inner));
                ("compress", m)
            }
            [section, _] => (*section, inner),
            _ => unreachable!("checked above"),
        };
        t.insert(entry.0.to_string(), toml::Value::Table(entry.1));
        variants.push(toml::Value::Table(t));
    }
    variants
}
