//! `[ensemble]`: the targets (known observables, relative half-widths) and the
//! realizations a point starts with, grows by and may reach.

use std::collections::BTreeMap;

use super::ctx::{Ctx, short_num};
use super::raw::RawFile;
use super::{Ensemble, OBSERVABLES, SpecError};

/// `[ensemble]` (None without one); read before the realizations, which it sets.
pub(super) fn parse_ensemble(cx: &Ctx, raw: &RawFile) -> Result<Option<Ensemble>, SpecError> {
    let g = &raw.grid;
    let ensemble = match &raw.ensemble {
        None => None,
        Some(e) => {
            if let Some(r) = &g.realizations {
                return cx.err(
                    Some(r.span()),
                    "grid.realizations",
                    "with [ensemble] the realizations are [ensemble] min to max; remove grid.realizations".into(),
                );
            }
            let min = *e.min.get_ref();
            let max = *e.max.get_ref();
            if min < 2 {
                return cx.err(
                    Some(e.min.span()),
                    "ensemble.min",
                    "must be >= 2 (an interval needs two realizations)".into(),
                );
            }
            if max < min {
                return cx.err(
                    Some(e.max.span()),
                    "ensemble.max",
                    format!("must be >= ensemble.min ({min})"),
                );
            }
            let batch = match &e.batch {
                None => 2,
                Some(b) if *b.get_ref() == 0 => {
                    return cx.err(Some(b.span()), "ensemble.batch", "must be >= 1".into());
                }
                Some(b) => *b.get_ref(),
            };
            if e.target.get_ref().is_empty() {
                return cx.err(
                    Some(e.target.span()),
                    "ensemble.target",
                    format!(
                        "name at least one observable: {}",
                        OBSERVABLES
                            .iter()
                            .map(|o| o.0)
                            .collect::<Vec<_>>()
                            .join(", ")
                    ),
                );
            }
            let mut target = BTreeMap::new();
            for (k, v) in e.target.get_ref() {
                if !OBSERVABLES.iter().any(|o| o.0 == k) {
                    return cx.err(
                        Some(v.span()),
                        "ensemble.target",
                        format!(
                            "unknown observable \"{k}\"; known: {}",
                            OBSERVABLES
                                .iter()
                                .map(|o| o.0)
                                .collect::<Vec<_>>()
                                .join(", ")
                        ),
                    );
                }
                let x = *v.get_ref();
                if !(x > 0.0 && x <= 1.0) {
                    return cx.err(
                        Some(v.span()),
                        "ensemble.target",
                        format!(
                            "{k}: a relative half-width in (0, 1] (0.1 = +-10 % of the mean), got {}",
                            short_num(x)
                        ),
                    );
                }
                target.insert(k.clone(), x);
            }
            if raw.compress.is_none() {
                return cx.err(
                    Some(e.target.span()),
                    "ensemble.target",
                    "the observables are measured in compression: add a [compress] section".into(),
                );
            }
            Some(Ensemble {
                target,
                min,
                max,
                batch,
            })
        }
    };
    Ok(ensemble)
}
