//! The turf generator against paper Table 1 "(before)": mean curvature K of generated,
//! unrelaxed turfs for alpha in {pi/2, pi/3, pi/4} x rho_S in {100, 50, 25} /um^2, 50
//! tubes, beside the paper. It sits here, above the generator ([`crate::turf`]) and the
//! statistics ([`crate::analysis::stats`]) it combines.

use crate::analysis::stats::turf_stats;
use crate::model::ModelParams;
use crate::turf::{TurfError, TurfSpec, generate};

/// Tubes per turf in the table.
pub const TABLE1_TUBES: usize = 50;

/// The grid: (label, alpha in rad), rho_S in 1/um^2, and the paper's unrelaxed K in 1/um
/// (rows alpha, columns rho_S).
pub const TABLE1_ALPHAS: [(&str, f64); 3] = [
    ("pi/2", std::f64::consts::FRAC_PI_2),
    ("pi/3", std::f64::consts::FRAC_PI_3),
    ("pi/4", std::f64::consts::FRAC_PI_4),
];
/// Seed densities of the table, 1/um^2.
pub const TABLE1_DENSITIES: [f64; 3] = [100.0, 50.0, 25.0];
/// Paper Table 1, values in parentheses (before relaxation), 1/um.
pub const TABLE1_PAPER_BEFORE: [[f64; 3]; 3] = [
    [0.644, 0.627, 0.626],
    [0.452, 0.443, 0.440],
    [0.351, 0.336, 0.333],
];

/// One cell of the table.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct Table1Row {
    /// Cone angle label ("pi/2", ...).
    pub cone_angle_label: &'static str,
    /// Cone angle alpha, rad.
    pub cone_angle_rad: f64,
    /// Seed density rho_S, 1/um^2.
    pub seed_density_per_um2: f64,
    /// K of each seed's turf, 1/um.
    pub k_per_seed_per_um: Vec<f64>,
    /// Mean K over the seeds, 1/um.
    pub k_mean_per_um: f64,
    /// Paper's unrelaxed K, 1/um.
    pub paper_before_per_um: f64,
    /// (ours - paper) / paper.
    pub relative_difference: f64,
    /// Walk redraws (overlap removal) summed over the seeds.
    pub redraws_total: u64,
}

/// Generate the nine turfs per seed with the given spec template (its n_tubes, density,
/// angle and seed are overwritten) and measure K.
pub fn table1_with(
    template: &TurfSpec,
    params: &ModelParams,
    seeds: &[u64],
) -> Result<Vec<Table1Row>, TurfError> {
    let mut rows = Vec::with_capacity(9);
    for (ia, &(label, alpha)) in TABLE1_ALPHAS.iter().enumerate() {
        for (id, &rho) in TABLE1_DENSITIES.iter().enumerate() {
            let mut ks = Vec::with_capacity(seeds.len());
            let mut redraws = 0;
            for &seed in seeds {
                let spec = TurfSpec {
                    n_tubes: TABLE1_TUBES,
                    seed_density_per_um2: rho,
                    cone_angle_rad: alpha,
                    seed,
                    ..template.clone()
                };
                let (scene, report) = generate(&spec, params)?;
                redraws += report.redraws_total;
                ks.push(turf_stats(&scene).tortuosity_per_um);
            }
            let mean = ks.iter().sum::<f64>() / ks.len() as f64;
            let paper = TABLE1_PAPER_BEFORE[ia][id];
            rows.push(Table1Row {
                cone_angle_label: label,
                cone_angle_rad: alpha,
                seed_density_per_um2: rho,
                k_per_seed_per_um: ks,
                k_mean_per_um: mean,
                paper_before_per_um: paper,
                relative_difference: (mean - paper) / paper,
                redraws_total: redraws,
            });
        }
    }
    Ok(rows)
}

/// Table 1 "(before)" with the default spec and parameters, one turf per seed and cell.
pub fn table1_unrelaxed(seeds: &[u64]) -> Result<Vec<Table1Row>, TurfError> {
    table1_with(
        &TurfSpec::new(TABLE1_TUBES, 50.0, 1.0, 0),
        &ModelParams::default(),
        seeds,
    )
}

/// The rows as a Markdown table.
pub fn table1_markdown(rows: &[Table1Row]) -> String {
    let mut s = String::from(
        "| alpha | rho_S (1/um^2) | K per seed (1/um) | K mean (1/um) | paper (before) | difference | redraws |\n|---|---|---|---|---|---|---|\n",
    );
    for r in rows {
        let per: Vec<String> = r
            .k_per_seed_per_um
            .iter()
            .map(|k| format!("{k:.4}"))
            .collect();
        s.push_str(&format!(
            "| {} | {} | {} | {:.4} | {:.3} | {:+.1} % | {} |\n",
            r.cone_angle_label,
            r.seed_density_per_um2,
            per.join(", "),
            r.k_mean_per_um,
            r.paper_before_per_um,
            100.0 * r.relative_difference,
            r.redraws_total
        ));
    }
    s
}
