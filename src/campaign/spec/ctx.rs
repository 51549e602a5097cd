//! Where in the campaign file an error is: the line of a span and the dotted key of a
//! line (`grid.cone_angle`, `variant[2].compress`); and numbers as messages print them.

use toml::Spanned;

use super::SpecError;

pub(super) struct Ctx<'a> {
    pub(super) file: &'a str,
    pub(super) text: &'a str,
}

impl Ctx<'_> {
    pub(super) fn line(&self, span: std::ops::Range<usize>) -> usize {
        let end = span.start.min(self.text.len());
        self.text[..end].bytes().filter(|&b| b == b'\n').count() + 1
    }

    /// Dotted key of the `key = value` line holding byte `pos` (section from the last
    /// `[header]` above it); empty when the line is not an assignment.
    pub(super) fn key_at(&self, pos: usize) -> String {
        let pos = pos.min(self.text.len());
        let start = self.text[..pos].rfind('\n').map_or(0, |i| i + 1);
        let line = self.text[start..].lines().next().unwrap_or("");
        let Some((k, _)) = line.split_once('=') else {
            return String::new();
        };
        let k = k.trim();
        if k.is_empty() || k.starts_with('#') || k.starts_with('[') {
            return String::new();
        }
        let header = self.text[..start]
            .lines()
            .rev()
            .map(str::trim)
            .find(|l| l.starts_with('['));
        // A key of an array of tables is named with the table's index (1-based):
        // `variant[2].compress`, not the key of the table before it.
        let section = header.map(|l| {
            let name = l.trim_matches(|c| c == '[' || c == ']').trim();
            if l.starts_with("[[") {
                let n = self.text[..start].lines().filter(|x| x.trim() == l).count();
                format!("{name}[{n}]")
            } else {
                name.to_string()
            }
        });
        match section {
            Some(sec) if !sec.is_empty() => format!("{sec}.{k}"),
            _ => k.to_string(),
        }
    }

    pub(super) fn err<T>(
        &self,
        span: Option<std::ops::Range<usize>>,
        key: &str,
        msg: String,
    ) -> Result<T, SpecError> {
        Err(SpecError::Invalid {
            file: self.file.to_string(),
            line: span.map(|s| self.line(s)),
            key: key.to_string(),
            message: msg,
        })
    }

    pub(super) fn positive(
        &self,
        v: &Spanned<f64>,
        key: &str,
        unit: &str,
    ) -> Result<f64, SpecError> {
        let x = *v.get_ref();
        if x.is_finite() && x > 0.0 {
            Ok(x)
        } else {
            self.err(
                Some(v.span()),
                key,
                format!("must be a finite number > 0 ({unit}), got {}", short_num(x)),
            )
        }
    }
}

/// A number for a message: plain when short, in exponent form when it would print as
/// hundreds of digits (1e300).
pub fn short_num(x: f64) -> String {
    let plain = format!("{x}");
    if plain.len() <= 16 {
        plain
    } else {
        format!("{x:e}")
    }
}
