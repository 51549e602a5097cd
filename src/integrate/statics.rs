//! The static path: Newton's method on the equilibrium and constraint equations of one tube.
//!
//! Unknowns: the free blocks of q and the 2n + 1 multipliers lambda. Equations:
//!   R(q, lambda) = B K2 q + sum_k lambda_k K1_k q - f_ext(q) = 0,   c(q) = 0,
//! (element matrices assembled), solved with the exact Jacobian
//!   [ B K2 + sum lambda_k K1_k - df_ext/dq ,  K1 q ]
//!   [ (K1 q)^T                            ,  0    ]
//! (constraint rows scaled by 1/2, which makes it symmetric), dense LU.
//!
//! Why Newton and not dynamic relaxation: the validation problems have one tube of at most
//! a few dozen elements, where a dense Newton solve converges quadratically to round-off in a
//! handful of iterations, so the reported errors are discretisation errors only, with no
//! relaxation tolerance mixed in. Dynamic relaxation (the leapfrog with damping) is what the
//! turf stages use; the validation of that path is the vibration test.

use nalgebra::{DMatrix, DVector};

use super::leapfrog::EndLoads;
use crate::model::Vec3;
use crate::model::element::ElementMatrices;
use crate::model::tube::{EndBc, Tube};

/// Result of a Newton solve.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct NewtonStats {
    /// Iterations taken.
    pub iterations: u32,
    /// Final max-norm of the force residual, pN.
    pub force_residual: f64,
    /// Final max |c| / L_e.
    pub constraint_residual: f64,
}

/// Why a Newton solve failed.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum NewtonError {
    /// No convergence in the allowed iterations.
    #[error("Newton did not converge in {0} iterations (force residual {1:.3e} pN)")]
    NoConvergence(u32, f64),
    /// The linear system was singular.
    #[error("singular Newton matrix")]
    Singular,
}

/// The unknown displacement directions: per block, the (index, unit direction) of each DOF.
/// Free blocks have x, y, z; a clamped end's tangent only its own axis (its length is free,
/// see `integrate::leapfrog`); fixed positions none.
fn dof_map(tube: &Tube) -> (Vec<Vec<(usize, Vec3)>>, usize) {
    let nb = tube.q.len();
    let mut map: Vec<Vec<(usize, Vec3)>> = vec![Vec::new(); nb];
    let mut axis: Vec<Option<Vec3>> = vec![Some(Vec3::zeros()); nb];
    for (bc, pos, tan) in [(tube.base, 0, 1), (tube.top, nb - 2, nb - 1)] {
        match bc {
            EndBc::Clamped => {
                axis[pos] = None;
                axis[tan] = Some(tube.q[tan].normalize());
            }
            EndBc::Held => axis[pos] = None,
            EndBc::Stuck => axis[pos] = Some(Vec3::z()),
            EndBc::Free => {}
        }
    }
    let mut k = 0;
    for b in 0..nb {
        match axis[b] {
            None => {}
            Some(n) if n != Vec3::zeros() => {
                map[b].push((k, n));
                k += 1;
            }
            Some(_) => {
                for d in 0..3 {
                    let mut e = Vec3::zeros();
                    e[d] = 1.0;
                    map[b].push((k, e));
                    k += 1;
                }
            }
        }
    }
    (map, k)
}

/// Solve the static equilibrium of `tube` under `loads` (held positions are taken from the
/// tube as it is). Updates `tube.q` and `tube.lambda`; the velocities are zeroed.
pub fn solve_static(
    tube: &mut Tube,
    mats: &ElementMatrices,
    b_stiff: f64,
    loads: &EndLoads,
    force_tol: f64,
    max_iter: u32,
) -> Result<NewtonStats, NewtonError> {
    let ne = tube.n_elem();
    let nb = tube.q.len();
    let nc = 2 * ne + 1;
    let (map, nfree) = dof_map(tube);
    let n = nfree + nc;
    let mut jac = DMatrix::<f64>::zeros(n, n);
    let mut rhs = DVector::<f64>::zeros(n);
    let mut c = Vec::new();
    for it in 0..=max_iter {
        jac.fill(0.0);
        rhs.fill(0.0);
        // Force residual R and its Jacobian.
        for e in 0..ne {
            let a = tube.element(e);
            let lam = [
                tube.lambda[2 * e],
                tube.lambda[2 * e + 1],
                tube.lambda[2 * e + 2],
            ];
            for i in 0..4 {
                let di = &map[2 * e + i];
                if di.is_empty() {
                    continue;
                }
                let mut r = Vec3::zeros();
                for j in 0..4 {
                    let mut kij = b_stiff * mats.k2[i][j];
                    for m in 0..3 {
                        kij += lam[m] * mats.k1[m][i][j];
                    }
                    r += a[j] * kij;
                    for &(ki, ei) in di {
                        for &(kj, ej) in &map[2 * e + j] {
                            jac[(ki, kj)] += kij * ei.dot(&ej);
                        }
                    }
                }
                // Constraint columns and rows: dR/dlambda = K1 a, (1/2) dc/dq = K1 a.
                let mut g = [Vec3::zeros(); 3];
                for m in 0..3 {
                    for j in 0..4 {
                        g[m] += a[j] * mats.k1[m][i][j];
                    }
                }
                for &(ki, ei) in di {
                    rhs[ki] += r.dot(&ei);
                    for m in 0..3 {
                        let col = nfree + 2 * e + m;
                        let v = g[m].dot(&ei);
                        jac[(ki, col)] += v;
                        jac[(col, ki)] += v;
                    }
                }
            }
        }
        // External loads on the top node.
        for &(k, e) in &map[nb - 2] {
            rhs[k] -= loads.force.dot(&e);
        }
        let t = tube.q[nb - 1];
        let mq = loads.moment.cross(&t);
        for &(ki, ei) in &map[nb - 1] {
            // d(M x t)/dt = [M]_x; the residual carries -f_ext, so its Jacobian -[M]_x.
            rhs[ki] -= mq.dot(&ei);
            for &(kj, ej) in &map[nb - 1] {
                jac[(ki, kj)] -= ei.dot(&loads.moment.cross(&ej));
            }
        }
        let force_residual = rhs.rows(0, nfree).amax();
        tube.constraints(mats, &mut c);
        for k in 0..nc {
            rhs[nfree + k] = 0.5 * c[k];
        }
        let constraint_residual = c.iter().fold(0.0f64, |m, x| m.max(x.abs())) / mats.len;
        if force_residual <= force_tol && constraint_residual <= 1e-13 {
            tube.v.iter_mut().for_each(|v| *v = Vec3::zeros());
            return Ok(NewtonStats {
                iterations: it,
                force_residual,
                constraint_residual,
            });
        }
        if it == max_iter {
            return Err(NewtonError::NoConvergence(it, force_residual));
        }
        let lu = jac.clone().lu();
        let dx = lu.solve(&rhs).ok_or(NewtonError::Singular)?;
        if !dx.iter().all(|x| x.is_finite()) {
            return Err(NewtonError::Singular);
        }
        for b in 0..nb {
            for &(k, e) in &map[b] {
                tube.q[b] -= e * dx[k];
            }
        }
        for k in 0..nc {
            tube.lambda[k] -= dx[nfree + k];
        }
    }
    unreachable!()
}
