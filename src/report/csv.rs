//! The CSV writer of the report's head, paper and compression files, from [`ReportData`]'s
//! parts and [`CompressionData`]: `jobs.csv`, `table1.csv`, `compression_jobs.csv`,
//! `ensembles.csv`, `ensemble_curves.csv`, `lambda_jobs.csv`, `local_strain.csv`,
//! `buckling_jobs.csv` and the rows of `fits.csv` (its head, the fits (18), the
//! compression's and lambda's fits, in one row format for every fit with intervals); and
//! `equilibrium.csv`, `variants.csv`, `variants_fit18.csv` and `variants_compression.csv`
//! from [`EquilibriumData`], [`VariantsData`] and [`CompressionVariants`].
//! Numbers in full precision (`{:.6e}`); NaN where a value is missing.
//!
//! [`ReportData`]: super::data::ReportData

use std::fmt::Write as _;

use super::buckling::LAMBDAS;
use super::common::{PAPER_EQ19, sets_cell};
use super::compression::{Compressed, CompressionData};
use super::data::{Fits18, JobRow, Table1};
use super::equilibrium::EquilibriumData;
use super::series::{COLUMNS, CompressionVariants};
use super::variants::{QUANTITIES, RELATIONS18, VariantsData};
use crate::analysis::ensemble::{FitInterval, Interval};
use crate::analysis::measure::E_SPANS;

/// The head of `fits.csv`. se_*: standard errors of the least-squares fit (18); for the
/// compression fits the spread of the reported interval (the wider of bootstrap and least
/// squares, named in *_interval), with both intervals' ends after it.
pub(crate) const FITS_HEAD: &str = "relation,a,se_a,b,se_b,r2,n,paper_a,paper_b,a_lo95,a_hi95,b_lo95,b_hi95,a_interval,b_interval,a_boot_lo95,a_boot_hi95,b_boot_lo95,b_boot_hi95,a_ls_lo95,a_ls_hi95,b_ls_lo95,b_ls_hi95\n";

/// `jobs.csv`: one line per finished job.
pub(crate) fn jobs(rows: &[JobRow]) -> String {
    let mut csv = String::from(
        "job,rho_s_per_um2,alpha_deg,realization,K_before_per_um,K_after_per_um,line_density_per_um2,connectivity_per_um,mean_height_um,mass_density_g_per_cm3,E_MPa,peak_stress_MPa,peak_strain,sigma_b_MPa,sigma_b_over_E,lambda_um,lambda_std_um\n",
    );
    for r in rows {
        let _ = writeln!(
            csv,
            "{},{},{},{},{:.6e},{:.6e},{:.6e},{:.6e},{:.6e},{:.6e},{:.6e},{:.6e},{:.6e},{:.6e},{:.6e},{:.6e},{:.6e}",
            r.id,
            r.rho,
            r.alpha_deg,
            r.realization,
            r.k_before,
            r.k_after,
            r.l,
            r.gamma,
            r.h,
            r.rho_m,
            r.e,
            r.peak,
            r.peak_strain,
            r.sigma_b,
            r.sigma_b / r.e,
            r.lambda,
            r.lambda_std
        );
    }
    csv
}

/// `table1.csv`: one line per cell (n counts the jobs of the cell).
pub(crate) fn table1(t: &Table1) -> String {
    let mut csv = String::from(
        "alpha_deg,rho_s_per_um2,n,K_before_per_um,K_after_per_um,paper_K_before_per_um,paper_K_after_per_um,K_before_lo95,K_before_hi95,K_after_lo95,K_after_hi95\n",
    );
    for c in t.cells.iter().flatten() {
        let (kb, ka) = (&c.before, &c.after);
        let _ = writeln!(
            csv,
            "{},{},{},{:.6e},{:.6e},{},{},{:.6e},{:.6e},{:.6e},{:.6e}",
            c.alpha_deg,
            c.rho,
            c.n,
            kb.mean,
            ka.mean,
            c.paper.map_or("".to_string(), |p| p.0.to_string()),
            c.paper.map_or("".to_string(), |p| p.1.to_string()),
            kb.lo,
            kb.hi,
            ka.lo,
            ka.hi
        );
    }
    csv
}

/// The rows of the fits (18) (least squares: coefficients, standard errors, R^2, points and
/// the paper's; the interval columns empty).
pub(crate) fn fits18(fcsv: &mut String, p: &Fits18) {
    for r in &p.relations {
        if let Some(ft) = &r.fit {
            let _ = writeln!(
                fcsv,
                "{},{:.6e},{:.6e},{:.6e},{:.6e},{:.6},{},{},{},,,,,,,,,,,,,,",
                r.name, ft.a, ft.se_a, ft.b, ft.se_b, ft.r2, ft.n, r.paper.0, r.paper.1
            );
        }
    }
}

/// One fit's row in `fits.csv` (the columns of the fits with intervals): `name_field` as it
/// is written (quoted where it holds commas), `paper` the paper's a and b (or NaN).
pub(crate) fn fit_row(fcsv: &mut String, name_field: &str, paper: [String; 2], fi: &FitInterval) {
    let ((a, ka), (b, kb)) = (fi.a_reported(), fi.b_reported());
    let _ = writeln!(
        fcsv,
        "{name_field},{:.6e},{:.6e},{:.6e},{:.6e},{:.6},{},{},{},{:.6e},{:.6e},{:.6e},{:.6e},{},{},{:.6e},{:.6e},{:.6e},{:.6e},{:.6e},{:.6e},{:.6e},{:.6e}",
        fi.fit.a,
        a.std,
        fi.fit.b,
        b.std,
        fi.fit.r2,
        fi.fit.n,
        paper[0],
        paper[1],
        a.lo,
        a.hi,
        b.lo,
        b.hi,
        ka.name(),
        kb.name(),
        fi.a.lo,
        fi.a.hi,
        fi.b.lo,
        fi.b.hi,
        fi.a_ls.lo,
        fi.a_ls.hi,
        fi.b_ls.lo,
        fi.b_ls.hi
    );
}

/// `compression_jobs.csv`: every measurement of every compressed job.
pub(crate) fn compression_jobs(comp: &[Compressed]) -> String {
    let mut csv = format!(
        "job,rho_s_per_um2,alpha_deg,realization,E_MPa,{},E_steepest_window_MPa,E_fraction_MPa,E_fixed_window_MPa,E_secant_MPa,E_threshold_MPa,peak_stress_MPa,peak_strain,load_drop,sigma_b_MPa,sigma_b_over_E,lambda_mean_um,lambda_q25_um,lambda_median_um,lambda_q75_um,balance,attachments,detachments,flags\n",
        E_SPANS
            .iter()
            .map(|w| format!("E_span_{w}_MPa"))
            .collect::<Vec<_>>()
            .join(",")
    );
    for &(j, st, m) in comp {
        let r = &m.response;
        let d = &st.scene.diagnostics;
        let q = m.wavelength_quartiles_um;
        let _ = writeln!(
            csv,
            "{},{},{},{},{:.6e},{},{:.6e},{:.6e},{:.6e},{:.6e},{:.6e},{:.6e},{:.6e},{:.6e},{:.6e},{:.6e},{:.6e},{:.6e},{:.6e},{:.6e},{:.6e},{},{},\"{}\"",
            j.id,
            j.params.seed_density_per_um2,
            j.params.cone_angle_deg,
            j.params.realization,
            r.modulus_mpa,
            r.modulus_windows
                .iter()
                .map(|w| format!("{:.6e}", w.modulus_mpa))
                .collect::<Vec<_>>()
                .join(","),
            r.modulus_steepest_window_mpa,
            r.modulus_fraction_mpa,
            r.modulus_fixed_window_mpa,
            r.modulus_secant_mpa,
            r.modulus_threshold_mpa,
            r.peak_stress_mpa,
            r.peak_strain,
            r.load_drop,
            r.sigma_b_mpa,
            r.sigma_b_mpa / r.modulus_mpa,
            m.wavelength_um,
            q[0],
            q[1],
            q[2],
            r.balance,
            d.punch_attachments,
            d.punch_detachments,
            r.flags.join("; ").replace('"', "'")
        );
    }
    csv
}

/// `ensembles.csv`: the ensemble table, one line per quantity and grid point.
pub(crate) fn ensembles(d: &CompressionData) -> String {
    let mut csv = String::from("rho_s_per_um2,alpha_deg,quantity,unit,n,mean,std,lo95,hi95\n");
    for (name, unit, _, ivs) in &d.rows {
        for (p, iv) in d.points.iter().zip(ivs) {
            let _ = writeln!(
                csv,
                "{},{},\"{}\",{},{},{:.6e},{:.6e},{:.6e},{:.6e}",
                p.rho, p.alpha_deg, name, unit, iv.n, iv.mean, iv.std, iv.lo, iv.hi
            );
        }
    }
    csv
}

/// `ensemble_curves.csv`: each grid point's mean curve with its band, also over l.
pub(crate) fn ensemble_curves(d: &CompressionData) -> String {
    let mut csv = String::from(
        "rho_s_per_um2,alpha_deg,strain,stress_mean_MPa,stress_lo95_MPa,stress_hi95_MPa,n,stress_per_l_mean_MPa_um2,stress_per_l_lo95_MPa_um2,stress_per_l_hi95_MPa_um2\n",
    );
    for (p, c) in d.points.iter().zip(&d.curves) {
        for ((e, iv), (_, ivl)) in c.mean.iter().zip(&c.mean_per_l) {
            let _ = writeln!(
                csv,
                "{},{},{:.4},{:.6e},{:.6e},{:.6e},{},{:.6e},{:.6e},{:.6e}",
                p.rho, p.alpha_deg, e, iv.mean, iv.lo, iv.hi, iv.n, ivl.mean, ivl.lo, ivl.hi
            );
        }
    }
    csv
}

/// The rows of (19) and sigma_b against l in `fits.csv`.
pub(crate) fn compression_fits(fcsv: &mut String, d: &CompressionData) {
    for r in &d.fits {
        if let Some(fi) = &r.fit {
            fit_row(
                fcsv,
                r.name,
                [r.paper.0.to_string(), r.paper.1.to_string()],
                fi,
            );
        }
    }
}

/// The rows of Fig. 9a's fits in `fits.csv` (no paper values).
pub(crate) fn fig9a(fcsv: &mut String, d: &CompressionData) {
    let nan_pair = || ["NaN".to_string(), "NaN".to_string()];
    for s in &d.fig9a {
        let label = &s.label;
        if let Some(fi) = &s.line {
            fit_row(
                fcsv,
                &format!("\"sigma_b (MPa) = a + b l, alpha = {label}\""),
                nan_pair(),
                fi,
            );
        }
        if let Some(fi) = &s.power {
            fit_row(
                fcsv,
                &format!("\"ln sigma_b (MPa) = ln c + p ln l, alpha = {label}\""),
                nan_pair(),
                fi,
            );
        }
    }
}

/// `lambda_jobs.csv`: per job every lambda of `buckling::LAMBDAS` (um, with its tube
/// count) and the ends on the punch.
pub(crate) fn lambda_jobs(d: &CompressionData) -> String {
    let mut csv = String::from("job,rho_s_per_um2,alpha_deg,realization");
    for (_, inst, rule) in LAMBDAS {
        let _ = write!(
            csv,
            ",lambda_{}_{inst}_um,tubes_{}_{inst}",
            rule.name(),
            rule.name()
        );
    }
    csv.push_str(",stuck_fraction_first_peak,stuck_fraction_strain_0.1\n");
    for (j, _, m) in d.points.iter().flat_map(|p| &p.jobs) {
        let _ = write!(
            csv,
            "{},{},{},{}",
            j.id, j.params.seed_density_per_um2, j.params.cone_angle_deg, j.params.realization
        );
        for (_, inst, rule) in LAMBDAS {
            let w = m.wavelength_at(inst, rule);
            let _ = write!(
                csv,
                ",{:.6e},{}",
                w.map_or(f64::NAN, |w| w.mean_um),
                w.map_or(0, |w| w.tubes)
            );
        }
        let _ = writeln!(
            csv,
            ",{:.6e},{:.6e}",
            m.stuck_fraction_peak, m.stuck_fraction_0_1
        );
    }
    csv
}

/// The rows of (19) fitted to each lambda in `fits.csv`.
pub(crate) fn lambda_fits(fcsv: &mut String, d: &CompressionData) {
    for r in &d.buckling.fits {
        if let Some(fi) = &r.fit {
            fit_row(
                fcsv,
                &format!("\"{}\"", r.name),
                [PAPER_EQ19.0.to_string(), PAPER_EQ19.1.to_string()],
                fi,
            );
        }
    }
}

/// `local_strain.csv` (every band of every job with a buckling record, um, at every
/// snapshot) and `buckling_jobs.csv` (a line per such job).
pub(crate) fn buckling(d: &CompressionData) -> (String, String) {
    let mut csv = String::from(
        "job,rho_s_per_um2,alpha_deg,realization,snapshot,nominal_strain,band,z_lo_um,z_hi_um,local_strain,relaxed_extent_um\n",
    );
    let mut jcsv = String::from(
        "job,rho_s_per_um2,alpha_deg,realization,bands,band_height_um,first_buckle_strain,first_buckle_z_lo_um,first_buckle_z_hi_um,first_buckle_local_strain,bands_by_0.1,layers_by_0.1,layer_heights_um,layer_spacing_um,lambda_um,spacing_over_lambda,formed,energy_events\n",
    );
    for (j, _, m) in d.points.iter().flat_map(|p| &p.jobs) {
        let Some(b) = &m.buckling else { continue };
        let pr = &j.params;
        for pf in &b.profiles {
            for (k, (e, d0)) in pf.local.iter().zip(&pf.relaxed_extent_um).enumerate() {
                let (lo, hi) = b.bands.range(k);
                let _ = writeln!(
                    csv,
                    "{},{},{},{},{},{:.6},{k},{lo:.4},{hi:.4},{e:.6e},{d0:.6e}",
                    j.id,
                    pr.seed_density_per_um2,
                    pr.cone_angle_deg,
                    pr.realization,
                    pf.label,
                    pf.strain
                );
            }
        }
        let first = b.first;
        let _ = writeln!(
            jcsv,
            "{},{},{},{},{},{:.6e},{:.6e},{:.6e},{:.6e},{:.6e},{},{},\"{}\",{:.6e},{:.6e},{:.6e},\"{}\",\"{}\"",
            j.id,
            pr.seed_density_per_um2,
            pr.cone_angle_deg,
            pr.realization,
            b.bands.n,
            b.bands.height_um,
            first.map_or(f64::NAN, |f| f.formed_at_strain),
            first.map_or(f64::NAN, |f| f.range_um.0),
            first.map_or(f64::NAN, |f| f.range_um.1),
            first.map_or(f64::NAN, |f| f.local_strain),
            b.bands_by_0_1,
            b.layers_by_0_1,
            b.layer_heights_text(4, " "),
            b.layer_spacing_um,
            m.wavelength_um,
            b.layer_spacing_um / m.wavelength_um,
            b.formed
                .iter()
                .map(|f| format!("{}@{:.4}", f.band, f.formed_at_strain))
                .collect::<Vec<_>>()
                .join(" "),
            b.energy_events
                .iter()
                .map(|e| format!("{:.4}:{:.4e}aJ:{}", e.strain, e.drop_aj, e.new_bands))
                .collect::<Vec<_>>()
                .join(" ")
        );
    }
    (csv, jcsv)
}

/// `equilibrium.csv`: one line per relaxed job (times in us; empty where not measured).
pub(crate) fn equilibrium(d: &EquilibriumData) -> String {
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
    for r in &d.jobs {
        let _ = writeln!(
            csv,
            "{},{},{},{},{},{},{},{},{}",
            r.id,
            r.alpha_deg,
            r.rho,
            r.realization,
            r.variant,
            num(r.end_us),
            num(r.reached_us.unwrap_or(f64::NAN)),
            num(r.last.map_or(f64::NAN, |q| q.0)),
            num(r.last.map_or(f64::NAN, |q| q.1)),
        );
    }
    csv
}

/// `,mean,lo,hi` of an interval.
fn interval_fields(csv: &mut String, i: &Interval) {
    let _ = write!(csv, ",{:.6e},{:.6e},{:.6e}", i.mean, i.lo, i.hi);
}

/// `variants.csv`: per grid point and variant, the quantities' means with their
/// intervals, the paired differences from the reference and what the variant sets.
pub(crate) fn variants(d: &VariantsData) -> String {
    let mut csv = String::from("rho_s_per_um2,alpha_deg,variant,n");
    for (k, _) in QUANTITIES {
        let _ = write!(csv, ",{k},{k}_lo95,{k}_hi95");
    }
    csv.push_str(",dK_after_per_um,dK_after_lo95,dK_after_hi95,dK_ratio,dK_ratio_lo95,dK_ratio_hi95,changes\n");
    for p in &d.points {
        for r in &p.rows {
            let _ = write!(csv, "{},{},{},{}", p.rho, p.deg, r.name, r.n);
            for c in &r.cols {
                interval_fields(&mut csv, c);
            }
            match &r.diffs {
                Some((dk, dr)) => {
                    interval_fields(&mut csv, dk);
                    interval_fields(&mut csv, dr);
                }
                None => csv.push_str(",,,,,,"),
            }
            let _ = writeln!(csv, ",\"{}\"", sets_cell(&r.sets).replace('"', "'"));
        }
    }
    csv
}

/// `variants_fit18.csv`: per variant, every fit of eq. (18) it has.
pub(crate) fn variants_fit18(d: &VariantsData) -> String {
    let mut fcsv = String::from("variant,relation,a,a_lo95,a_hi95,b,b_lo95,b_hi95,n\n");
    for v in &d.fits {
        for (name, fit) in RELATIONS18.iter().zip(&v.fits) {
            if let Some(fi) = fit {
                let ((a, _), (b, _)) = (fi.a_reported(), fi.b_reported());
                let _ = writeln!(
                    fcsv,
                    "{},{name},{:.6e},{:.6e},{:.6e},{:.6e},{:.6e},{:.6e},{}",
                    v.name, a.mean, a.lo, a.hi, b.mean, b.lo, b.hi, a.n
                );
            }
        }
    }
    fcsv
}

/// `variants_compression.csv`: per grid point every variant's means (`means`), its paired
/// differences from the reference (`vs_reference`) and from the variant before it
/// (`vs_previous`), each with the interval of every column.
pub(crate) fn compression_variants(d: &CompressionVariants) -> String {
    let mut csv = String::from("rho_s_per_um2,alpha_deg,table,variant,base,n");
    for (k, _, _) in COLUMNS {
        let _ = write!(csv, ",{k},{k}_lo95,{k}_hi95");
    }
    csv.push('\n');
    for p in &d.points {
        let (rho, deg) = (p.rho, p.deg);
        for v in &p.means {
            let _ = write!(csv, "{rho},{deg},means,{},,{}", v.name, v.n);
            for i in &v.means {
                interval_fields(&mut csv, i);
            }
            csv.push('\n');
        }
        let tables = [
            ("vs_reference", Some(&p.vs_reference)),
            ("vs_previous", p.vs_previous.as_ref()),
        ];
        for (table, rows) in tables {
            for r in rows.into_iter().flatten() {
                let _ = write!(csv, "{rho},{deg},{table},{},{},{}", r.name, r.base, r.pairs);
                for (i, _) in &r.diffs {
                    interval_fields(&mut csv, i);
                }
                csv.push('\n');
            }
        }
    }
    csv
}
