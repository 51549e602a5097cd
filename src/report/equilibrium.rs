//! The report's relaxation section: which turfs reached the equilibrium criterion
//! (`sim::equilibrium`, each job's own `relax.equilibrium_*`) by the end of their
//! relaxation, when, and how far from it the others ended (issue 28 item 3). Read from each
//! job's relaxation end state (its series), the same numbers a run records as the job's
//! `equilibrium_us`, `equilibrium_drift`, `equilibrium_kinetic` and `relax_end_us`.

use std::fmt::Write as _;

use super::JobResult;
use super::common::f;
use crate::sim::equilibrium::{EquilibriumSummary, summarize};

/// One relaxed job's reading of the criterion.
struct Row<'a> {
    job: &'a JobResult,
    /// The relaxation's last sample time, us.
    end_us: f64,
    eq: EquilibriumSummary,
}

/// Median of finite values (NaN for none).
fn median(mut v: Vec<f64>) -> f64 {
    v.retain(|x| x.is_finite());
    if v.is_empty() {
        return f64::NAN;
    }
    v.sort_by(|a, b| a.total_cmp(b));
    let n = v.len();
    if n % 2 == 1 {
        v[n / 2]
    } else {
        0.5 * (v[n / 2 - 1] + v[n / 2])
    }
}

/// `median [min, max]` of finite values in scientific notation, or "-".
fn spread(v: &[f64]) -> String {
    let fin: Vec<f64> = v.iter().copied().filter(|x| x.is_finite()).collect();
    if fin.is_empty() {
        return "-".to_string();
    }
    let lo = fin.iter().copied().fold(f64::INFINITY, f64::min);
    let hi = fin.iter().copied().fold(f64::NEG_INFINITY, f64::max);
    format!("{:.1e} [{lo:.1e}, {hi:.1e}]", median(fin.clone()))
}

/// Write the section into `md` (nothing for a campaign without relaxed jobs) and return
/// `equilibrium.csv`, one line per relaxed job.
pub(crate) fn write_equilibrium(md: &mut String, jobs: &[JobResult]) -> Option<String> {
    let rows: Vec<Row> = jobs
        .iter()
        .filter_map(|j| {
            let st = j.relax.as_ref()?;
            Some(Row {
                job: j,
                end_us: st.series.last().map_or(f64::NAN, |s| s.time),
                eq: summarize(&st.series, &j.params.relax.equilibrium),
            })
        })
        .collect();
    if rows.is_empty() {
        return None;
    }
    let _ = writeln!(md, "\n## Relaxation: equilibrium reached?\n");
    let criteria = relax_criteria(&rows);
    let _ = writeln!(
        md,
        "The paper relaxes \"until the kinetic and strain energy are constant\". Criterion (docs/model.md, \"When a relaxation is done\"): {}. Per grid point: turfs relaxed, how many met it by the end of their relaxation, the median time they first did, and the criterion's two values at the relaxation's end (median [min, max]). Per job: equilibrium.csv.\n",
        criteria.join("; or ")
    );
    let (total, reached_all) = point_table(md, &rows);
    let short = rows.iter().filter(|r| r.eq.last.is_none()).count();
    let _ = writeln!(
        md,
        "\n{reached_all} of {total} relaxed turfs met the criterion by the end of their relaxation{}.",
        if short > 0 {
            format!(
                " ({short} relaxed for less than the criterion's window, where it cannot be evaluated)"
            )
        } else {
            String::new()
        }
    );
    Some(equilibrium_csv(&rows))
}

/// The criteria the relaxed jobs used, one sentence each, sorted and without repeats.
fn relax_criteria(rows: &[Row]) -> Vec<String> {
    let mut c: Vec<String> = rows
        .iter()
        .map(|r| {
            let e = &r.job.params.relax.equilibrium;
            format!(
                "potential-energy drift <= {:e} and kinetic energy <= {:e} of the bending energy, between the halves of a {} us window{}",
                e.drift_tol,
                e.kinetic_tol,
                e.window_us,
                if r.job.params.relax.until_equilibrium {
                    "; the relaxation stops there (until_equilibrium)"
                } else {
                    "; the relaxation runs its full time"
                }
            )
        })
        .collect();
    c.sort();
    c.dedup();
    c
}

/// The per-grid-point table (alpha, then rho_S, both descending); returns how many turfs
/// relaxed and how many met the criterion.
fn point_table(md: &mut String, rows: &[Row]) -> (usize, usize) {
    let _ = writeln!(
        md,
        "| alpha (deg) | rho_S (1/um^2) | relaxed | reached | first reached, median (us) | relaxation end, median (us) | drift at the end | kinetic at the end |"
    );
    let _ = writeln!(md, "|---|---|---|---|---|---|---|---|");
    let mut points: Vec<(f64, f64)> = rows
        .iter()
        .map(|r| {
            (
                r.job.params.cone_angle_deg,
                r.job.params.seed_density_per_um2,
            )
        })
        .collect();
    points.sort_by(|a, b| b.0.total_cmp(&a.0).then(b.1.total_cmp(&a.1)));
    points.dedup();
    let (mut total, mut reached_all) = (0usize, 0usize);
    for (al, rh) in points {
        let sel: Vec<&Row> = rows
            .iter()
            .filter(|r| {
                r.job.params.cone_angle_deg == al && r.job.params.seed_density_per_um2 == rh
            })
            .collect();
        let reached: Vec<f64> = sel.iter().filter_map(|r| r.eq.reached_us).collect();
        total += sel.len();
        reached_all += reached.len();
        let drift: Vec<f64> = sel
            .iter()
            .map(|r| r.eq.last.map_or(f64::NAN, |p| p.drift))
            .collect();
        let kin: Vec<f64> = sel
            .iter()
            .map(|r| r.eq.last.map_or(f64::NAN, |p| p.kinetic))
            .collect();
        let _ = writeln!(
            md,
            "| {} | {} | {} | {} | {} | {} | {} | {} |",
            f(al, 2),
            rh,
            sel.len(),
            reached.len(),
            f(median(reached.clone()), 4),
            f(median(sel.iter().map(|r| r.end_us).collect()), 4),
            spread(&drift),
            spread(&kin)
        );
    }
    (total, reached_all)
}

/// `equilibrium.csv`: one line per relaxed job (times in us; empty where not measured).
fn equilibrium_csv(rows: &[Row]) -> String {
    let mut csv = String::from(
        "job,alpha_deg,rho_s_per_um2,realization,variant,relax_end_us,equilibrium_us,equilibrium_drift,equilibrium_kinetic\n",
    );
    let num = |x: f64| {
        if x.is_finite() {
            format!("{x:.6e}")
        } else {
            String::new()
        }
    };
    for r in rows {
        let p = &r.job.params;
        let _ = writeln!(
            csv,
            "{},{},{},{},{},{},{},{},{}",
            r.job.id,
            p.cone_angle_deg,
            p.seed_density_per_um2,
            p.realization,
            p.variant,
            num(r.end_us),
            num(r.eq.reached_us.unwrap_or(f64::NAN)),
            num(r.eq.last.map_or(f64::NAN, |q| q.drift)),
            num(r.eq.last.map_or(f64::NAN, |q| q.kinetic)),
        );
    }
    csv
}
