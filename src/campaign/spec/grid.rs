//! `[grid]` and `[turf]`: the densities and cone angles (angles with a unit), the
//! realizations and the number of jobs they plan, the turf's parameters, and the checks of
//! the periodic cell and of one job's size that need both sections.

use super::ctx::{Ctx, short_num};
use super::raw::{RawGrid, RawTurf};
use super::{
    CompressParams, DEFAULT_MIN_SEED_SPACING_UM, Ensemble, MAX_ELEMENT_LENGTH_UM, MAX_JOBS,
    MAX_SEED_COVERAGE, MIN_CONE_ANGLE_DEG, MIN_ELEMENT_LENGTH_UM, RSA_JAMMING_COVERAGE, SpecError,
    TurfParams,
};
use crate::model::ModelParams;
use crate::turf::WalkAngles;

/// Parse an angle with a unit into degrees.
pub fn parse_angle_deg(v: &toml::Value) -> Result<f64, String> {
    let s = match v {
        toml::Value::String(s) => s.trim().to_string(),
        toml::Value::Integer(_) | toml::Value::Float(_) => {
            return Err(format!(
                "{v} has no unit: write it as a string such as \"60deg\", \"pi/3\" or \"1.0472rad\""
            ));
        }
        other => {
            return Err(format!(
                "expected an angle string such as \"pi/3\", got {other}"
            ));
        }
    };
    let bad = || {
        format!("cannot read angle \"{s}\": use \"60deg\", \"pi/3\", \"2pi/3\" or \"1.0472rad\"")
    };
    let num = |t: &str| -> Result<f64, String> {
        let t = t.trim();
        let x: f64 = t.parse().map_err(|_| bad())?;
        if x.is_finite() { Ok(x) } else { Err(bad()) }
    };
    let compact: String = s.chars().filter(|c| !c.is_whitespace()).collect();
    if let Some(d) = compact.strip_suffix("deg") {
        return num(d);
    }
    if let Some(r) = compact.strip_suffix("rad") {
        return Ok(num(r)?.to_degrees());
    }
    if let Some(i) = compact.find("pi") {
        let (k, rest) = compact.split_at(i);
        let rest = &rest[2..];
        let k = k.strip_suffix('*').unwrap_or(k);
        let k = if k.is_empty() { 1.0 } else { num(k)? };
        let n = if rest.is_empty() {
            1.0
        } else if let Some(n) = rest.strip_prefix('/') {
            num(n)?
        } else {
            return Err(bad());
        };
        if n == 0.0 {
            return Err(bad());
        }
        return Ok(180.0 * k / n);
    }
    Err(bad())
}

/// `[grid] seed_density_per_um2`: finite, positive, distinct.
pub(super) fn parse_densities(cx: &Ctx, g: &RawGrid) -> Result<Vec<f64>, SpecError> {
    let mut densities = Vec::new();
    if g.seed_density_per_um2.get_ref().is_empty() {
        return cx.err(
            Some(g.seed_density_per_um2.span()),
            "grid.seed_density_per_um2",
            "is empty".into(),
        );
    }
    for d in g.seed_density_per_um2.get_ref() {
        let x = cx.positive(d, "grid.seed_density_per_um2", "1/um^2")?;
        if densities.contains(&x) {
            return cx.err(
                Some(d.span()),
                "grid.seed_density_per_um2",
                format!("{x} is listed twice"),
            );
        }
        densities.push(x);
    }
    Ok(densities)
}

/// `[grid] cone_angle`: angles with a unit, in degrees, within range, distinct.
pub(super) fn parse_angles(cx: &Ctx, g: &RawGrid) -> Result<Vec<f64>, SpecError> {
    let mut angles = Vec::new();
    if g.cone_angle.get_ref().is_empty() {
        return cx.err(
            Some(g.cone_angle.span()),
            "grid.cone_angle",
            "is empty".into(),
        );
    }
    for a in g.cone_angle.get_ref() {
        let deg = match parse_angle_deg(a.get_ref()) {
            Ok(d) => d,
            Err(m) => return cx.err(Some(a.span()), "grid.cone_angle", m),
        };
        if !(MIN_CONE_ANGLE_DEG..=180.0).contains(&deg) {
            return cx.err(
                Some(a.span()),
                "grid.cone_angle",
                format!(
                    "{} is {} deg, outside [{MIN_CONE_ANGLE_DEG}, 180] deg",
                    a.get_ref(),
                    short_num(deg)
                ),
            );
        }
        if angles.contains(&deg) {
            return cx.err(
                Some(a.span()),
                "grid.cone_angle",
                format!("{deg} deg is listed twice"),
            );
        }
        angles.push(deg);
    }
    Ok(angles)
}

/// `[grid] realizations` (or the ensemble's minimum), and the number of jobs the grid may
/// plan, counted before anything is expanded.
pub(super) fn parse_realizations(
    cx: &Ctx,
    g: &RawGrid,
    ensemble: &Option<Ensemble>,
    max_span: Option<std::ops::Range<usize>>,
    densities: &[f64],
    angles: &[f64],
) -> Result<u32, SpecError> {
    let realizations = match (&g.realizations, &ensemble) {
        (Some(r), _) if *r.get_ref() == 0 => {
            return cx.err(Some(r.span()), "grid.realizations", "must be >= 1".into());
        }
        (Some(r), _) => *r.get_ref(),
        (None, Some(e)) => e.min,
        (None, None) => {
            return cx.err(
                None,
                "grid.realizations",
                "missing: how many realizations per grid point (or an [ensemble] section)".into(),
            );
        }
    };
    // Counted before anything is expanded: a typo of 10^7 realizations must not
    // allocate 10^7 jobs to find out (an ensemble counts at its maximum).
    let most = ensemble.as_ref().map_or(realizations, |e| e.max);
    let n_jobs = densities.len() as u64 * angles.len() as u64 * most as u64;
    if n_jobs > MAX_JOBS {
        // The key the file has: grid.realizations, or [ensemble] max (which counts).
        let (span, key) = match (&g.realizations, max_span) {
            (Some(r), _) => (Some(r.span()), "grid.realizations"),
            (None, span) => (span, "ensemble.max"),
        };
        return cx.err(
            span,
            key,
            format!(
                "{} densities x {} angles x {most} realizations = {n_jobs} jobs, more than the {MAX_JOBS} one campaign may plan; split the campaign",
                densities.len(),
                angles.len()
            ),
        );
    }
    Ok(realizations)
}

/// `[turf]`, with the seed spacing checked against every density.
pub(super) fn parse_turf(
    cx: &Ctx,
    t: &RawTurf,
    densities: &[f64],
) -> Result<TurfParams, SpecError> {
    if *t.n_tubes.get_ref() == 0 {
        return cx.err(
            Some(t.n_tubes.span()),
            "turf.n_tubes",
            "must be >= 1".into(),
        );
    }
    if *t.elements_per_tube.get_ref() == 0 {
        return cx.err(
            Some(t.elements_per_tube.span()),
            "turf.elements_per_tube",
            "must be >= 1".into(),
        );
    }
    let element_length_um = cx.positive(&t.element_length_um, "turf.element_length_um", "um")?;
    if !(MIN_ELEMENT_LENGTH_UM..=MAX_ELEMENT_LENGTH_UM).contains(&element_length_um) {
        return cx.err(
            Some(t.element_length_um.span()),
            "turf.element_length_um",
            format!(
                "must be between {MIN_ELEMENT_LENGTH_UM} um (1 nm, a twentieth of the paper's \
                 20 nm tube diameter: a shorter element is no beam, and no time step keeps it \
                 stable) and {MAX_ELEMENT_LENGTH_UM} um (1 mm), got {}",
                short_num(element_length_um)
            ),
        );
    }
    let walk_step_um = cx.positive(&t.walk_step_um, "turf.walk_step_um", "um")?;
    let min_seed_spacing_um = match &t.min_seed_spacing_um {
        None => DEFAULT_MIN_SEED_SPACING_UM,
        Some(s) => {
            let x = *s.get_ref();
            if !(x.is_finite() && x >= 0.0) {
                return cx.err(
                    Some(s.span()),
                    "turf.min_seed_spacing_um",
                    format!("must be a finite number >= 0 (um), got {}", short_num(x)),
                );
            }
            x
        }
    };
    for &rho in densities {
        let coverage = rho * std::f64::consts::PI * (min_seed_spacing_um / 2.0).powi(2);
        if coverage > MAX_SEED_COVERAGE {
            let span = t.min_seed_spacing_um.as_ref().map(|s| s.span());
            return cx.err(
                span,
                "turf.min_seed_spacing_um",
                format!(
                    "infeasible: spacing {min_seed_spacing_um} um at {rho} seeds/um^2 needs disc coverage {coverage:.3} \
                     (random sequential adsorption jams at {RSA_JAMMING_COVERAGE}; at most {MAX_SEED_COVERAGE} is accepted)"
                ),
            );
        }
    }
    let walk_angles = match &t.walk_angles {
        None => WalkAngles::default(),
        Some(a) => match WalkAngles::from_name(a.get_ref()) {
            Some(w) => w,
            None => {
                return cx.err(
                    Some(a.span()),
                    "turf.walk_angles",
                    format!(
                        "\"{}\": one of \"uniform_phi\" (eq. 16 as written, the default) or \"uniform_cone\" (uniform over the cone's solid angle)",
                        a.get_ref()
                    ),
                );
            }
        },
    };
    let turf = TurfParams {
        n_tubes: *t.n_tubes.get_ref(),
        elements_per_tube: *t.elements_per_tube.get_ref(),
        element_length_um,
        walk_step_um,
        min_seed_spacing_um,
        walk_angles,
    };
    Ok(turf)
}

/// The periodic cell at every density against the contact search's minimum.
pub(super) fn check_cell(
    cx: &Ctx,
    grid: &RawGrid,
    t: &RawTurf,
    turf: &TurfParams,
    model: &ModelParams,
    densities: &[f64],
) -> Result<(), SpecError> {
    // The periodic cell at every density, by the contact code's one rule
    // (contact::min_cell_side_um), so no stage refuses later what plan accepted.
    let min_side = crate::contact::min_turf_cell_side_um(model, turf.element_length_um);
    let tube_um = turf.elements_per_tube as f64 * turf.element_length_um;
    for &rho in densities {
        let side = (turf.n_tubes as f64 / rho).sqrt();
        // Two tubes of length L leaning toward each other meet only if their seeds are
        // less than 2 L apart: a sparser grid makes no turf (and a cell too large to search).
        let spacing = 1.0 / rho.sqrt();
        if !(spacing <= 2.0 * tube_um) {
            let span = grid
                .seed_density_per_um2
                .get_ref()
                .iter()
                .find(|d| *d.get_ref() == rho)
                .map(|d| d.span());
            return cx.err(
                span,
                "grid.seed_density_per_um2",
                format!(
                    "{} seeds/um^2 puts the seeds {} um apart on average, more than twice the \
                     tube length ({} um): no two tubes could touch, so there is no turf; use a \
                     density of at least {} /um^2, or longer tubes",
                    short_num(rho),
                    short_num(spacing),
                    short_num(tube_um),
                    short_num(1.0 / (4.0 * tube_um * tube_um))
                ),
            );
        }
        let tubes_needed = (min_side * min_side * rho).ceil();
        if side < min_side && !(tubes_needed <= u32::MAX as f64) {
            return cx.err(
                Some(t.element_length_um.span()),
                "turf.element_length_um",
                format!(
                    "elements of {} um make the contact search need a periodic cell of side {} um, \
                     which no number of tubes at {} seeds/um^2 fills; use shorter elements",
                    short_num(turf.element_length_um),
                    short_num(min_side),
                    short_num(rho)
                ),
            );
        }
        if side < min_side {
            return cx.err(
                Some(t.n_tubes.span()),
                "turf.n_tubes",
                format!(
                    "{} tubes at {} seeds/um^2 make a periodic cell of side {side:.4} um; the contact search needs at least {min_side:.4} um (one periodic image per segment): use at least {} tubes at this density",
                    turf.n_tubes,
                    short_num(rho),
                    tubes_needed
                ),
            );
        }
    }
    Ok(())
}

/// A file-only bound on one job's size: its estimated memory
/// ([`crate::campaign::resources::memory_bytes`]) within
/// [`crate::campaign::resources::MAX_JOB_BYTES`]. The memory of the host is no part of a
/// file's meaning (issue 29): `campaign plan` and `campaign run` check it.
pub(super) fn check_job_size(
    cx: &Ctx,
    t: &RawTurf,
    turf: &TurfParams,
    compress: Option<&CompressParams>,
) -> Result<(), SpecError> {
    use crate::campaign::resources::{MAX_JOB_BYTES, memory_bytes, turf_nodes};
    let need = memory_bytes(turf, compress);
    if need > MAX_JOB_BYTES {
        return cx.err(
            Some(t.elements_per_tube.span()),
            "turf.elements_per_tube",
            format!(
                "{} tubes x {} elements = {} nodes need about {:.0} GiB per job, more than the \
                 {:.0} GiB any job may ask for (and months of computing per stage)",
                turf.n_tubes,
                turf.elements_per_tube,
                short_num(turf_nodes(turf)),
                need / 1024f64.powi(3),
                MAX_JOB_BYTES / 1024f64.powi(3)
            ),
        );
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn angles_with_units() {
        let s = |x: &str| parse_angle_deg(&toml::Value::String(x.into()));
        assert_eq!(s("pi/3").unwrap(), 60.0);
        assert_eq!(s("60deg").unwrap(), 60.0);
        assert_eq!(s("2*pi/3").unwrap(), 120.0);
        assert_eq!(s("2pi/3").unwrap(), 120.0);
        assert_eq!(s("pi").unwrap(), 180.0);
        assert_eq!(s("pi/8").unwrap(), 22.5);
        assert!((s("1.0471975511965976rad").unwrap() - 60.0).abs() < 1e-12);
        assert!(s("pi/0").is_err());
        assert!(s("sixty").is_err());
        assert!(
            parse_angle_deg(&toml::Value::Float(1.047))
                .unwrap_err()
                .contains("no unit")
        );
    }
}
