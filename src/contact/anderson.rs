//! Anderson mixing of the projected passes of one step (`friction_anderson_depth`;
//! docs/contact.md, "Friction in models 7 and 8"), its history kept from pass to
//! pass.
//!
//! A pass maps the contacts' impulses it starts from, x, to the sweeps' result x + r. With
//! the differences dX_j = x_{j+1} - x_j and dR_j = r_{j+1} - r_j of the last `depth` + 1
//! passes, the next iterate is x_k + r_k - sum_j g_j (dX_j + dR_j), g minimising
//! |r_k - sum_j g_j dR_j| (least squares over all contacts' components, summed in the
//! contacts' order, so any thread count gives the same bits).
//!
//! What each pass adds is computed once: the differences are kept (not formed again from
//! the iterates every pass) and so are the dot products dR_x . dR_y of the normal
//! equations, and the vectors are reused from pass to pass and step to step. Every number
//! is the one the plain formulation computes, in the same order: the same bits.

use std::collections::VecDeque;

use crate::model::Vec3;

/// The passes of one step as Anderson mixing needs them.
#[derive(Debug, Clone, Default)]
pub(super) struct AndersonHistory {
    /// The last pass's iterate x and residual r.
    last: Option<(Vec<Vec3>, Vec<Vec3>)>,
    /// dX_j, oldest first (at most `depth`).
    dx: VecDeque<Vec<Vec3>>,
    /// dR_j, oldest first.
    dr: VecDeque<Vec<Vec3>>,
    /// gram\[a\]\[b\] = dR_a . dR_b for the differences held.
    gram: VecDeque<VecDeque<f64>>,
    /// Vectors to reuse.
    spare: Vec<Vec<Vec3>>,
}

/// a . b summed over contacts in their order.
fn dot(a: &[Vec3], b: &[Vec3]) -> f64 {
    a.iter().zip(b).map(|(x, y)| x.dot(y)).sum()
}

impl AndersonHistory {
    /// Forget the passes (a new step): the vectors are kept for reuse.
    pub(super) fn clear(&mut self) {
        if let Some((x, r)) = self.last.take() {
            self.spare.extend([x, r]);
        }
        self.spare.extend(self.dx.drain(..));
        self.spare.extend(self.dr.drain(..));
        self.gram.clear();
    }

    /// A vector of `n` entries to fill (a reused one where there is one).
    pub(super) fn vector(&mut self, n: usize) -> Vec<Vec3> {
        let mut v = self.spare.pop().unwrap_or_default();
        v.clear();
        v.resize(n, Vec3::zeros());
        v
    }

    /// Add a pass (the iterate `x` it started from and its residual `r`, one entry per
    /// contact) and return the mixing's change of every contact's impulse,
    /// -sum_j (dX_j + dR_j) g_j, into `change`; false (and `change` untouched) when there
    /// is nothing to mix yet or the least-squares problem has no finite solution.
    pub(super) fn push(
        &mut self,
        x: Vec<Vec3>,
        r: Vec<Vec3>,
        depth: usize,
        change: &mut [Vec3],
    ) -> bool {
        let n = x.len();
        if let Some((x0, r0)) = self.last.take() {
            let mut dx = self.vector(n);
            let mut dr = self.vector(n);
            for i in 0..n {
                dx[i] = x[i] - x0[i];
                dr[i] = r[i] - r0[i];
            }
            self.spare.extend([x0, r0]);
            if self.dr.len() == depth {
                self.spare.extend(self.dx.pop_front());
                self.spare.extend(self.dr.pop_front());
                self.gram.pop_front();
                for row in &mut self.gram {
                    row.pop_front();
                }
            }
            let mut row: VecDeque<f64> = self.dr.iter().map(|d| dot(d, &dr)).collect();
            let own = dot(&dr, &dr);
            for (g, &v) in self.gram.iter_mut().zip(&row) {
                g.push_back(v);
            }
            row.push_back(own);
            self.gram.push_back(row);
            self.dx.push_back(dx);
            self.dr.push_back(dr);
        }
        let m = self.dr.len();
        let mixed = m > 0
            && self.coefficients(&r).is_some_and(|g| {
                for (i, c) in change.iter_mut().enumerate() {
                    let mut s = Vec3::zeros();
                    for j in 0..m {
                        s -= (self.dx[j][i] + self.dr[j][i]) * g[j];
                    }
                    *c = s;
                }
                true
            });
        self.last = Some((x, r));
        mixed
    }

    /// g minimising |r - sum_j g_j dR_j| from the normal equations, with a tiny ridge that
    /// keeps them solvable when two passes' residual changes are parallel.
    fn coefficients(&self, r: &[Vec3]) -> Option<nalgebra::DVector<f64>> {
        let m = self.dr.len();
        let a = nalgebra::DMatrix::from_fn(m, m, |x, y| self.gram[x][y]);
        let b = nalgebra::DVector::from_fn(m, |x, _| dot(&self.dr[x], r));
        let ridge = a.trace() * 1e-12 + f64::MIN_POSITIVE;
        let a = a + nalgebra::DMatrix::identity(m, m) * ridge;
        let g = a.lu().solve(&b)?;
        g.iter().all(|x| x.is_finite()).then_some(g)
    }
}
