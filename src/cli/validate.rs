//! `turfsim validate ...`: the elastica core against exact solutions.

use clap::{Args, Subcommand};

use crate::validate;

/// Validation problems.
#[derive(Debug, Subcommand)]
pub enum ValidateCmd {
    /// Clamped-free elastica under a dead vertical end load R * Pcr (paper Table A.2).
    Elastica(ElasticaArgs),
    /// Cantilever under a constant end moment M L / B = m (exact: a circular arc).
    Moment(MomentArgs),
    /// First bending frequency of a clamped-free tube from a time-integrated free vibration.
    Vibration(VibrationArgs),
    /// Convergence of the elastica (theta0 and tip) over N = 2, 4, ..., with observed orders.
    Convergence(ConvergenceArgs),
}

/// Options of `validate convergence`.
#[derive(Debug, Args)]
pub struct ConvergenceArgs {
    /// Load ratio P / Pcr (> 1).
    #[arg(long, default_value_t = 2.54)]
    pub load_ratio: f64,
    /// Element counts (each should double the previous).
    #[arg(long, value_delimiter = ',', default_value = "2,4,8,16,32")]
    pub elements: Vec<usize>,
    /// Print JSON lines instead of the table.
    #[arg(long)]
    pub json: bool,
}

/// Options of `validate elastica`.
#[derive(Debug, Args)]
pub struct ElasticaArgs {
    /// Load ratio P / Pcr (> 1), Pcr = pi^2 B / (4 L^2).
    #[arg(long, default_value_t = 2.54)]
    pub load_ratio: f64,
    /// Number of elements.
    #[arg(long, default_value_t = 10)]
    pub elements: usize,
    /// Print one JSON object instead of the table.
    #[arg(long)]
    pub json: bool,
}

/// Options of `validate moment`.
#[derive(Debug, Args)]
pub struct MomentArgs {
    /// Moment ratio M L / B (the end angle in radians of the exact arc).
    #[arg(long, default_value_t = 1.0)]
    pub moment_ratio: f64,
    /// Number of elements.
    #[arg(long, default_value_t = 10)]
    pub elements: usize,
    /// Print one JSON object instead of the table.
    #[arg(long)]
    pub json: bool,
}

/// Options of `validate vibration`.
#[derive(Debug, Args)]
pub struct VibrationArgs {
    /// Number of elements.
    #[arg(long, default_value_t = 10)]
    pub elements: usize,
    /// Tube length, um.
    #[arg(long, default_value_t = 10.0)]
    pub length_um: f64,
    /// Time step, us (default: 0.02 L_e^2 sqrt(rho/B), about a third of the stability limit).
    #[arg(long)]
    pub dt_us: Option<f64>,
    /// Number of periods to integrate.
    #[arg(long, default_value_t = 5.0)]
    pub periods: f64,
    /// Print one JSON object instead of the table.
    #[arg(long)]
    pub json: bool,
}

fn check_elements(n: usize) -> anyhow::Result<()> {
    anyhow::ensure!(
        (1..=400).contains(&n),
        "--elements must be between 1 and 400 (got {n})"
    );
    Ok(())
}

/// Run a validation command.
pub fn run(cmd: ValidateCmd) -> anyhow::Result<()> {
    match cmd {
        ValidateCmd::Elastica(a) => validate_elastica(a),
        ValidateCmd::Moment(a) => validate_moment(a),
        ValidateCmd::Convergence(a) => validate_convergence(a),
        ValidateCmd::Vibration(a) => validate_vibration(a),
    }
}

/// `validate elastica`: the clamped-free elastica under a dead end load (Table A.2).
fn validate_elastica(a: ElasticaArgs) -> anyhow::Result<()> {
    check_elements(a.elements)?;
    anyhow::ensure!(
        a.load_ratio.is_finite() && a.load_ratio > 1.0 && a.load_ratio < 1000.0,
        "--load-ratio must be in (1, 1000): at or below 1 the straight column is the only equilibrium (got {})",
        a.load_ratio
    );
    let r = validate::elastica(a.load_ratio, a.elements)?;
    if a.json {
        outln!("{}", serde_json::to_string(&r)?);
    } else {
        outln!(
            "clamped-free elastica, dead end load P = {} Pcr, {} elements (L = 1 um, B = 1650 pN um^2)",
            r.load_ratio,
            r.elements
        );
        outln!(
            "{:<22} {:>20} {:>20} {:>12}",
            "quantity",
            "computed",
            "exact",
            "rel. error"
        );
        outln!(
            "{:<22} {:>20.12} {:>20.12} {:>12.3e}",
            "theta0 (deg)",
            r.theta0_deg,
            r.theta0_exact_deg,
            r.theta0_rel_error
        );
        outln!(
            "{:<22} {:>20.12} {:>20.12} {:>12.3e}",
            "pi - theta0 (deg)",
            r.pi_minus_theta0_deg,
            r.pi_minus_theta0_exact_deg,
            r.pi_minus_theta0_rel_error
        );
        outln!(
            "{:<22} {:>20.12} {:>20.12} {:>12.3e}",
            "x_tip / L",
            r.x_tip,
            r.x_tip_exact,
            r.x_tip_rel_error
        );
        outln!(
            "{:<22} {:>20.12} {:>20.12} {:>12.3e} (abs)",
            "y_tip / L",
            r.y_tip,
            r.y_tip_exact,
            r.y_tip_abs_error
        );
        outln!(
            "{} load steps, {} Newton iterations, {:.3} s",
            r.continuation_steps,
            r.newton_iterations,
            r.wall_s
        );
    }
    Ok(())
}

/// `validate moment`: the cantilever under a constant end moment.
fn validate_moment(a: MomentArgs) -> anyhow::Result<()> {
    check_elements(a.elements)?;
    anyhow::ensure!(
        a.moment_ratio.is_finite() && a.moment_ratio.abs() <= 2.0 * std::f64::consts::PI,
        "--moment-ratio must be finite with |m| <= 2 pi (a full circle) (got {})",
        a.moment_ratio
    );
    let r = validate::moment(a.moment_ratio, a.elements)?;
    if a.json {
        outln!("{}", serde_json::to_string(&r)?);
    } else {
        outln!(
            "cantilever under constant end moment M L / B = {}, {} elements",
            r.moment_ratio,
            r.elements
        );
        outln!("{:<22} {:>20} {:>20}", "quantity", "computed", "exact");
        outln!(
            "{:<22} {:>20.12} {:>20.12}",
            "x_tip / L",
            r.x_tip,
            r.x_tip_exact
        );
        outln!(
            "{:<22} {:>20.12} {:>20.12}",
            "y_tip / L",
            r.y_tip,
            r.y_tip_exact
        );
        outln!(
            "{:<22} {:>20.12} {:>20.12}",
            "end angle (deg)",
            r.theta_tip_deg,
            r.theta_tip_exact_deg
        );
        outln!(
            "tip error / L = {:.3e}, {} Newton iterations",
            r.tip_error,
            r.newton_iterations
        );
    }
    Ok(())
}

/// `validate convergence`: the elastica over N = 2, 4, ..., with observed orders.
fn validate_convergence(a: ConvergenceArgs) -> anyhow::Result<()> {
    for &n in &a.elements {
        check_elements(n)?;
    }
    anyhow::ensure!(
        a.load_ratio.is_finite() && a.load_ratio > 1.0,
        "--load-ratio must be > 1 (got {})",
        a.load_ratio
    );
    let rows = validate::convergence(a.load_ratio, &a.elements)?;
    let fmt = |o: Option<f64>| o.map_or("-".to_string(), |v| format!("{v:.2}"));
    if !a.json {
        outln!("elastica convergence, P = {} Pcr", a.load_ratio);
        outln!(
            "{:>8} {:>16} {:>8} {:>16} {:>8}",
            "elements",
            "theta0 rel.err",
            "order",
            "tip err / L",
            "order"
        );
    }
    for r in rows {
        if a.json {
            outln!("{}", serde_json::to_string(&r)?);
        } else {
            outln!(
                "{:>8} {:>16.3e} {:>8} {:>16.3e} {:>8}",
                r.elements,
                r.theta0_rel_error,
                fmt(r.theta0_order),
                r.tip_error,
                fmt(r.tip_order)
            );
        }
    }
    Ok(())
}

/// `validate vibration`: the first bending frequency of a clamped-free tube.
fn validate_vibration(a: VibrationArgs) -> anyhow::Result<()> {
    check_elements(a.elements)?;
    anyhow::ensure!(
        a.length_um > 0.0 && a.length_um.is_finite(),
        "--length-um must be > 0 (got {})",
        a.length_um
    );
    anyhow::ensure!(
        a.periods >= 1.5,
        "--periods must be at least 1.5 (got {})",
        a.periods
    );
    if let Some(dt) = a.dt_us {
        anyhow::ensure!(dt > 0.0 && dt.is_finite(), "--dt-us must be > 0 (got {dt})");
    }
    let setup = validate::VibrationSetup {
        elements: a.elements,
        length_um: a.length_um,
        dt_us: a.dt_us,
        periods: a.periods,
        ..Default::default()
    };
    let r = validate::vibration(&setup)?;
    if a.json {
        outln!("{}", serde_json::to_string(&r)?);
    } else {
        outln!(
            "free vibration of a clamped-free tube, L = {} um, {} elements, dt = {:.3e} us, {} steps",
            r.length_um,
            r.elements,
            r.dt_us,
            r.steps
        );
        outln!(
            "omega = {:.9} rad/us, Euler-Bernoulli {:.9} rad/us, rel. error {:.3e}",
            r.omega,
            r.omega_exact,
            r.rel_error
        );
        outln!(
            "worst constraint residual {:.2e}, energy drift {:.2e}, {} crossings, {:.2} s",
            r.max_constraint_residual,
            r.energy_drift,
            r.crossings,
            r.wall_s
        );
    }
    Ok(())
}
