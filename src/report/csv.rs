//! The CSV writer of the report's head and paper files, from [`ReportData`]'s parts:
//! `jobs.csv`, `table1.csv` and the fits' rows of `fits.csv` (its head, the fits (18), and
//! the row format of every fit with intervals, which the compression and buckling sections
//! write with it). Numbers in full precision (`{:.6e}`); NaN where a value is missing.

use std::fmt::Write as _;

use super::data::{Fits18, JobRow, Table1};
use crate::analysis::ensemble::FitInterval;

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
