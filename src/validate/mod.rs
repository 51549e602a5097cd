//! Validation of the elastica core against exact solutions: the clamped-free elastica under
//! a dead end load (paper Table A.2), the cantilever under a constant end moment (a circular
//! arc), and the first bending frequency of a clamped-free tube (Euler-Bernoulli).
//!
//! Geometry of all three: the tube stands on the origin along +z, clamped at the base; the
//! lateral direction is x. Reported tip coordinates are normalised by the length L:
//! `x_tip` = lateral deflection / L, `y_tip` = axial (vertical) position / L.
//!
//! Beside them: [`elliptic`] (the exact solutions' elliptic integrals), [`mod@bench`]
//! (benchmarks of the kernels and of whole turfs) and [`table1`] (the turf generator
//! against the paper's Table 1 before relaxation).

pub mod bench;
pub mod elliptic;
pub mod table1;

use std::f64::consts::PI;
use std::time::Instant;

use serde::Serialize;

use crate::integrate::leapfrog::{StepConfig, TubeWork, advance_tube, project_to_constraints};
use crate::integrate::statics::{NewtonError, solve_static};
use crate::integrate::{EndLoads, StepError};
use crate::model::{ElementMatrices, ModelParams, Tube, Vec3};

fn rel(a: f64, b: f64) -> f64 {
    (a - b).abs() / b.abs()
}

/// A tube whose tangent angle in the x-z plane is `theta(s)`, integrated with Simpson's rule.
fn tube_from_angle(n: usize, len: f64, theta: impl Fn(f64) -> f64) -> Tube {
    let le = len / n as f64;
    let mut t = Tube::straight(Vec3::zeros(), Vec3::z(), n, le);
    let mut r = Vec3::zeros();
    let sub = 64;
    let h = le / sub as f64;
    for i in 0..=n {
        let s = i as f64 * le;
        let th = theta(s);
        t.q[2 * i] = r;
        t.q[2 * i + 1] = Vec3::new(crate::detmath::sin(th), 0.0, crate::detmath::cos(th));
        if i < n {
            for j in 0..sub {
                let s0 = s + j as f64 * h;
                let f = |s: f64| {
                    Vec3::new(
                        crate::detmath::sin(theta(s)),
                        0.0,
                        crate::detmath::cos(theta(s)),
                    )
                };
                r += (f(s0) + f(s0 + 0.5 * h) * 4.0 + f(s0 + h)) * (h / 6.0);
            }
        }
    }
    t
}

/// Result of `validate elastica` (angles in degrees, tip coordinates / L).
#[derive(Debug, Clone, Serialize)]
pub struct ElasticaResult {
    /// P / Pcr.
    pub load_ratio: f64,
    /// Number of elements.
    pub elements: usize,
    /// Computed end angle, deg.
    pub theta0_deg: f64,
    /// Exact end angle, deg.
    pub theta0_exact_deg: f64,
    /// |theta0 - exact| / exact (dimensionless).
    pub theta0_rel_error: f64,
    /// Computed pi - theta0, deg.
    pub pi_minus_theta0_deg: f64,
    /// Exact pi - theta0, deg.
    pub pi_minus_theta0_exact_deg: f64,
    /// Relative error of pi - theta0 (dimensionless).
    pub pi_minus_theta0_rel_error: f64,
    /// Computed lateral tip deflection / L (dimensionless).
    pub x_tip: f64,
    /// Exact lateral tip deflection / L (dimensionless).
    pub x_tip_exact: f64,
    /// Relative error of x_tip (dimensionless).
    pub x_tip_rel_error: f64,
    /// Computed axial tip position / L (dimensionless).
    pub y_tip: f64,
    /// Exact axial tip position / L (dimensionless).
    pub y_tip_exact: f64,
    /// |y_tip - exact|, of the tip position / L (absolute: y_tip crosses zero near
    /// P/Pcr = 2.18).
    pub y_tip_abs_error: f64,
    /// Load steps of the continuation.
    pub continuation_steps: u32,
    /// Newton iterations, all steps.
    pub newton_iterations: u32,
    /// Wall time, s.
    pub wall_s: f64,
}

/// Clamped-free elastica of length 1 um (CNT bending stiffness) under a dead vertical end
/// load `ratio` Pcr, N elements, by Newton with load continuation. The first buckled branch
/// is picked by the initial guess theta(s) = theta_g sin(pi s / 2L) plus a lateral tip
/// imperfection of 1e-4 P, which is removed for the final solve.
pub fn elastica(ratio: f64, n: usize) -> Result<ElasticaResult, NewtonError> {
    assert!(ratio > 1.0 && n >= 1);
    let start = Instant::now();
    let b = ModelParams::default().bending_stiffness_pn_um2;
    let len = 1.0;
    let pcr = PI * PI * b / (4.0 * len * len);
    let mats = ElementMatrices::new(len / n as f64);
    let r0 = ratio.min(1.02);
    let theta_g = (8.0 * (r0 - 1.0)).sqrt().min(1.2);
    let mut tube = tube_from_angle(n, len, |s| {
        theta_g * crate::detmath::sin(0.5 * PI * s / len)
    });
    let loads_at = |r: f64, imperfection: f64| EndLoads {
        force: Vec3::new(imperfection * r * pcr, 0.0, -r * pcr),
        ..Default::default()
    };
    let tol = |r: f64| 1e-10 * r * pcr;
    let mut iters = 0;
    let mut steps = 1;
    iters += solve_static(&mut tube, &mats, b, &loads_at(r0, 1e-4), tol(r0), 50)?.iterations;
    let mut r = r0;
    let mut dr = 0.05;
    while r < ratio {
        let next = (r + dr).min(ratio);
        let saved = tube.clone();
        match solve_static(&mut tube, &mats, b, &loads_at(next, 1e-4), tol(next), 30) {
            Ok(st) => {
                iters += st.iterations;
                steps += 1;
                r = next;
                dr *= 1.5;
            }
            Err(e) => {
                tube = saved;
                dr *= 0.5;
                if dr < 1e-6 {
                    return Err(e);
                }
            }
        }
    }
    iters += solve_static(&mut tube, &mats, b, &loads_at(ratio, 0.0), tol(ratio), 50)?.iterations;
    let exact = elliptic::elastica_exact(ratio);
    let t = tube.tan(n);
    let theta0 = crate::detmath::atan2(t.xy().norm(), t.z);
    let pmt = crate::detmath::atan2(t.xy().norm(), -t.z);
    let tip = tube.pos(n);
    Ok(ElasticaResult {
        load_ratio: ratio,
        elements: n,
        theta0_deg: theta0.to_degrees(),
        theta0_exact_deg: exact.theta0.to_degrees(),
        theta0_rel_error: rel(theta0, exact.theta0),
        pi_minus_theta0_deg: pmt.to_degrees(),
        pi_minus_theta0_exact_deg: exact.pi_minus_theta0.to_degrees(),
        pi_minus_theta0_rel_error: rel(pmt, exact.pi_minus_theta0),
        x_tip: tip.x / len,
        x_tip_exact: exact.x_tip,
        x_tip_rel_error: rel(tip.x / len, exact.x_tip),
        y_tip: tip.z / len,
        y_tip_exact: exact.y_tip,
        y_tip_abs_error: (tip.z / len - exact.y_tip).abs(),
        continuation_steps: steps,
        newton_iterations: iters,
        wall_s: start.elapsed().as_secs_f64(),
    })
}

/// One row of a convergence study: errors at N elements and the observed order against the
/// previous row (log2 of the error ratio when N doubles).
#[derive(Debug, Clone, Serialize)]
pub struct ConvergenceRow {
    /// Elements.
    pub elements: usize,
    /// Relative error of theta0 (dimensionless).
    pub theta0_rel_error: f64,
    /// Observed order of the theta0 error (dimensionless; None, null in JSON, for the
    /// first row).
    pub theta0_order: Option<f64>,
    /// Tip position error |r_tip - exact| / L (dimensionless).
    pub tip_error: f64,
    /// Observed order of the tip error (dimensionless; None for the first row).
    pub tip_order: Option<f64>,
}

/// Convergence of the elastica at P = `ratio` Pcr over the element counts `ns` (each the
/// double of the previous for the orders to mean what they say).
pub fn convergence(ratio: f64, ns: &[usize]) -> Result<Vec<ConvergenceRow>, NewtonError> {
    let mut rows: Vec<ConvergenceRow> = Vec::new();
    for &n in ns {
        let r = elastica(ratio, n)?;
        let tip = ((r.x_tip - r.x_tip_exact).powi(2) + (r.y_tip - r.y_tip_exact).powi(2)).sqrt();
        let order = |prev: f64, now: f64, nprev: usize| {
            crate::detmath::ln(prev / now) / crate::detmath::ln(n as f64 / nprev as f64)
        };
        let (to, po) = match rows.last() {
            Some(p) => (
                Some(order(p.theta0_rel_error, r.theta0_rel_error, p.elements)),
                Some(order(p.tip_error, tip, p.elements)),
            ),
            None => (None, None),
        };
        rows.push(ConvergenceRow {
            elements: n,
            theta0_rel_error: r.theta0_rel_error,
            theta0_order: to,
            tip_error: tip,
            tip_order: po,
        });
    }
    Ok(rows)
}

/// Result of `validate moment`.
#[derive(Debug, Clone, Serialize)]
pub struct MomentResult {
    /// M L / B (dimensionless; the exact arc's end angle in radians).
    pub moment_ratio: f64,
    /// Number of elements.
    pub elements: usize,
    /// Computed lateral tip position / L (dimensionless).
    pub x_tip: f64,
    /// Exact (1 - cos m) / m (dimensionless).
    pub x_tip_exact: f64,
    /// Computed axial tip position / L (dimensionless).
    pub y_tip: f64,
    /// Exact sin(m) / m (dimensionless).
    pub y_tip_exact: f64,
    /// Distance between computed and exact tip / L (dimensionless).
    pub tip_error: f64,
    /// Computed end angle, deg.
    pub theta_tip_deg: f64,
    /// Exact end angle m, deg.
    pub theta_tip_exact_deg: f64,
    /// Newton iterations, all steps.
    pub newton_iterations: u32,
    /// Wall time, s.
    pub wall_s: f64,
}

/// Cantilever of length 1 um under a constant end moment M = m B / L about y, N elements,
/// Newton with moment continuation in steps of at most 0.25 in m.
pub fn moment(m: f64, n: usize) -> Result<MomentResult, NewtonError> {
    let start = Instant::now();
    let b = ModelParams::default().bending_stiffness_pn_um2;
    let len = 1.0;
    let mats = ElementMatrices::new(len / n as f64);
    let mut tube = Tube::straight(Vec3::zeros(), Vec3::z(), n, len / n as f64);
    let steps = (m.abs() / 0.25).ceil().max(1.0) as u32;
    let mut iters = 0;
    for k in 1..=steps {
        let mk = m * k as f64 / steps as f64;
        let loads = EndLoads {
            moment: Vec3::new(0.0, mk * b / len, 0.0),
            ..Default::default()
        };
        iters += solve_static(&mut tube, &mats, b, &loads, 1e-10 * b / len, 50)?.iterations;
    }
    let tip = tube.pos(n);
    let (xe, ye) = if m.abs() < 1e-12 {
        (0.0, 1.0)
    } else {
        (
            (1.0 - crate::detmath::cos(m)) / m,
            crate::detmath::sin(m) / m,
        )
    };
    let t = tube.tan(n);
    Ok(MomentResult {
        moment_ratio: m,
        elements: n,
        x_tip: tip.x / len,
        x_tip_exact: xe,
        y_tip: tip.z / len,
        y_tip_exact: ye,
        tip_error: ((tip.x / len - xe).powi(2) + (tip.z / len - ye).powi(2)).sqrt(),
        theta_tip_deg: crate::detmath::atan2(t.x, t.z).to_degrees(),
        theta_tip_exact_deg: m.to_degrees(),
        newton_iterations: iters,
        wall_s: start.elapsed().as_secs_f64(),
    })
}

/// Settings of `validate vibration`.
#[derive(Debug, Clone, Copy)]
pub struct VibrationSetup {
    /// Elements.
    pub elements: usize,
    /// Tube length, um.
    pub length_um: f64,
    /// Time step, us (None: 0.02 L_e^2 sqrt(rho / B), about a third of the stability limit).
    pub dt_us: Option<f64>,
    /// Periods to measure over.
    pub periods: f64,
    /// Initial tip amplitude / L.
    pub amplitude: f64,
}

impl Default for VibrationSetup {
    fn default() -> Self {
        VibrationSetup {
            elements: 10,
            length_um: 10.0,
            dt_us: None,
            periods: 5.0,
            amplitude: 1e-3,
        }
    }
}

/// Result of `validate vibration`.
#[derive(Debug, Clone, Serialize)]
pub struct VibrationResult {
    /// Elements.
    pub elements: usize,
    /// Tube length, um.
    pub length_um: f64,
    /// Time step, us.
    pub dt_us: f64,
    /// Steps integrated.
    pub steps: u64,
    /// Measured first bending frequency, rad/us.
    pub omega: f64,
    /// Euler-Bernoulli 1.8751^2 sqrt(B / (rho L^4)), rad/us.
    pub omega_exact: f64,
    /// |omega - exact| / exact (dimensionless).
    pub rel_error: f64,
    /// Worst constraint residual max |c| / L_e over the run (dimensionless).
    pub max_constraint_residual: f64,
    /// Largest |E - E0| / E0 of kinetic + bending energy over the run (dimensionless;
    /// undamped; kinetic energy from the mean of the two half-step velocities around each
    /// step).
    pub energy_drift: f64,
    /// Zero crossings of the tip deflection used (a count).
    pub crossings: usize,
    /// Wall time, s.
    pub wall_s: f64,
}

/// Kinetic energy with the mean of two half-step velocity sets, aJ.
fn mean_kinetic_energy(mats: &ElementMatrices, rho: f64, v0: &[Vec3], v1: &[Vec3]) -> f64 {
    let ne = v0.len() / 2 - 1;
    let mut ke = 0.0;
    for e in 0..ne {
        for k in 0..4 {
            let v = (v0[2 * e + k] + v1[2 * e + k]) * 0.5;
            ke += 0.5 * rho * mats.lumped[k] * v.norm_squared();
        }
    }
    ke
}

/// The clamped-free Euler-Bernoulli first mode shape w(s) / w(L) and its slope.
fn first_mode(s: f64, len: f64) -> (f64, f64) {
    let bl = 1.875_104_068_711_961;
    let beta = bl / len;
    let sigma = (bl.cosh() + crate::detmath::cos(bl)) / (bl.sinh() + crate::detmath::sin(bl));
    let w = |x: f64| {
        (beta * x).cosh()
            - crate::detmath::cos(beta * x)
            - sigma * ((beta * x).sinh() - crate::detmath::sin(beta * x))
    };
    let dw = |x: f64| {
        beta * ((beta * x).sinh() + crate::detmath::sin(beta * x)
            - sigma * ((beta * x).cosh() - crate::detmath::cos(beta * x)))
    };
    let wl = w(len);
    (w(s) / wl, dw(s) / wl)
}

/// Free vibration of a clamped-free tube released from its first mode shape (amplitude
/// `amplitude` L at the tip), undamped; the frequency is measured from the zero crossings of
/// the tip deflection.
pub fn vibration(setup: &VibrationSetup) -> Result<VibrationResult, StepError> {
    let start = Instant::now();
    let p = ModelParams::default();
    let (b, rho) = (p.bending_stiffness_pn_um2, p.mass_per_length_fg_per_um);
    let n = setup.elements;
    let len = setup.length_um;
    let le = len / n as f64;
    let mats = ElementMatrices::new(le);
    let mut tube = Tube::straight(Vec3::zeros(), Vec3::z(), n, le);
    let a = setup.amplitude * len;
    for i in 0..=n {
        let s = i as f64 * le;
        let (w, dw) = first_mode(s, len);
        tube.q[2 * i] = Vec3::new(a * w, 0.0, s);
        tube.q[2 * i + 1] = Vec3::new(a * dw, 0.0, 1.0);
    }
    let mut work = TubeWork::default();
    project_to_constraints(&mut tube, &mats, rho, 1e-13, 50, &mut work)?;
    let omega_exact = 1.875_104_068_711_961f64.powi(2) * (b / (rho * len.powi(4))).sqrt();
    let dt = setup
        .dt_us
        .unwrap_or_else(|| (0.02 * le * le * (rho / b).sqrt()).min(2.0 * PI / omega_exact / 200.0));
    let cfg = StepConfig {
        dt,
        damping_rate: 0.0,
        bending_stiffness: b,
        rho,
        tol: 1e-12,
        max_iter: 50,
        jacobian_refresh: ModelParams::default().jacobian_refresh_steps,
        // The plain HRZ mass: the discretisation the exact frequency is checked against.
        top_mass_factor: 1.0,
        keep_for_impulses: false,
    };
    let steps = (setup.periods * 2.0 * PI / omega_exact / dt).ceil() as u64 + 2;
    let ext = vec![Vec3::zeros(); tube.q.len()];
    let loads = EndLoads::default();
    let e0 = tube.bending_energy(&mats, b);
    let mut max_res = 0.0f64;
    let mut drift = 0.0f64;
    let mut crossings = Vec::new();
    let mut prev = tube.pos(n).x;
    let mut v_prev = tube.v.clone();
    let mut u_prev = e0;
    for k in 1..=steps {
        v_prev.copy_from_slice(&tube.v);
        let st = advance_tube(&mut tube, &mats, &cfg, &ext, &loads, &mut work, k)?;
        max_res = max_res.max(st.residual);
        let x = tube.pos(n).x;
        if prev > 0.0 && x <= 0.0 {
            // Linear interpolation of the downward crossing time.
            crossings.push((k as f64 - 1.0 + prev / (prev - x)) * dt);
        }
        prev = x;
        // Energy at step k - 1: positions q_{k-1} (bending energy kept from the last step),
        // velocity (v_{k-3/2} + v_{k-1/2}) / 2.
        if k > 1 {
            let ke = mean_kinetic_energy(&mats, rho, &v_prev, &tube.v);
            drift = drift.max((ke + u_prev - e0).abs() / e0);
        }
        u_prev = tube.bending_energy(&mats, b);
    }
    let omega = if crossings.len() >= 2 {
        let period = (crossings[crossings.len() - 1] - crossings[0]) / (crossings.len() - 1) as f64;
        2.0 * PI / period
    } else {
        f64::NAN
    };
    Ok(VibrationResult {
        elements: n,
        length_um: len,
        dt_us: dt,
        steps,
        omega,
        omega_exact,
        rel_error: rel(omega, omega_exact),
        max_constraint_residual: max_res,
        energy_drift: drift,
        crossings: crossings.len(),
        wall_s: start.elapsed().as_secs_f64(),
    })
}
