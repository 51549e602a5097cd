//! Symmetric positive-definite matrices of half-bandwidth 4: assembly, LDL^T, solve.
//!
//! The constraint Jacobian of one tube, `J = G M^-1 G^T`, couples multiplier k only with
//! multipliers k-4 ..= k+4 (see `integrate::leapfrog`). It is stored as its lower band with
//! four identity rows of padding before and after the matrix, so every loop has a fixed
//! length (no bounds logic in the inner loops) and indices k-4 .. k+4 are always valid.
//! The factorisation is LDL^T (no square roots, one division per row) with a fixed operation
//! order, hence deterministic to the bit.

/// Half-bandwidth.
pub const HW: usize = 4;

/// A symmetric band matrix of size n, half-bandwidth [`HW`].
#[derive(Debug, Clone, Default)]
pub struct Band4 {
    /// Row r (storage index r = k + HW) holds [A(k, k), A(k, k-1), ..., A(k, k-4)]; after
    /// factorisation [1/D_k, L(k, k-1), ..., L(k, k-4)].
    rows: Vec<[f64; HW + 1]>,
    n: usize,
}

impl Band4 {
    /// A zero matrix of size n.
    pub fn zeros(n: usize) -> Self {
        let mut b = Band4::default();
        b.reset(n);
        b
    }

    /// Size.
    pub fn len(&self) -> usize {
        self.n
    }

    /// True when empty.
    pub fn is_empty(&self) -> bool {
        self.n == 0
    }

    /// Reset to zero with size n (no reallocation when the size is unchanged).
    pub fn reset(&mut self, n: usize) {
        self.n = n;
        self.rows.clear();
        self.rows.resize(n + 2 * HW, [0.0; HW + 1]);
        for r in (0..HW).chain(n + HW..n + 2 * HW) {
            self.rows[r][0] = 1.0;
        }
    }

    /// Add `v` to entry (i, j) in *padded* indices (i = k + HW), i >= j >= i - HW.
    #[inline(always)]
    pub fn add_padded(&mut self, i: usize, j: usize, v: f64) {
        self.rows[i][i - j] += v;
    }

    /// The stored lower band of padded row i: [A(i, i), A(i, i-1), ..., A(i, i-4)].
    #[inline(always)]
    pub fn row_mut(&mut self, i: usize) -> &mut [f64; HW + 1] {
        &mut self.rows[i]
    }

    /// Add `v` to entry (i, j) (and its mirror); |i - j| must be <= HW.
    pub fn add(&mut self, i: usize, j: usize, v: f64) {
        let (r, c) = if i >= j { (i, j) } else { (j, i) };
        assert!(r - c <= HW, "entry outside the band");
        self.add_padded(r + HW, c + HW, v);
    }

    /// Entry (i, j) of the (unfactored) matrix.
    pub fn get(&self, i: usize, j: usize) -> f64 {
        let (r, c) = if i >= j { (i, j) } else { (j, i) };
        if r - c > HW {
            0.0
        } else {
            self.rows[r + HW][r - c]
        }
    }

    /// In-place LDL^T factorisation. Returns the index of the first non-positive pivot if
    /// the matrix is not positive definite.
    pub fn factor(&mut self) -> Result<(), usize> {
        for r in HW..self.n + HW {
            // w[jj] = L(k, j) D_j for the columns j = k - 4 + jj.
            let mut w = [0.0; HW];
            for jj in 0..HW {
                let j = r - HW + jj;
                let mut s = self.rows[r][HW - jj];
                for ii in 0..jj {
                    // Column i = r - HW + ii; L(j, i) sits at distance j - i = jj - ii.
                    s -= w[ii] * self.rows[j][jj - ii];
                }
                w[jj] = s;
            }
            let mut d = self.rows[r][0];
            for jj in 0..HW {
                let j = r - HW + jj;
                let l = w[jj] * self.rows[j][0];
                self.rows[r][HW - jj] = l;
                d -= l * w[jj];
            }
            if !(d > 0.0) {
                return Err(r - HW);
            }
            self.rows[r][0] = 1.0 / d;
        }
        Ok(())
    }

    /// Solve L D L^T x = b in place after [`Band4::factor`]; `b` has length n.
    ///
    /// The last four unknowns live in registers, and the operation on the nearest one comes
    /// last, so the chain from row to row is one multiply-add long.
    pub fn solve(&self, b: &mut [f64]) {
        let n = self.n;
        debug_assert_eq!(b.len(), n);
        let rows = &self.rows[HW..HW + n];
        // Forward: y_k = b_k - sum_d L(k, k-d) y_{k-d} (zeros before the start).
        let (mut y1, mut y2, mut y3, mut y4) = (0.0, 0.0, 0.0, 0.0);
        for (row, bk) in rows.iter().zip(b.iter_mut()) {
            let s = *bk - row[4] * y4 - row[3] * y3 - row[2] * y2 - row[1] * y1;
            (y4, y3, y2, y1) = (y3, y2, y1, s);
            *bk = s;
        }
        // Diagonal and back substitution: x_k = y_k / D_k - sum_d L(k+d, k) x_{k+d}, with
        // L(k+d, k) in row k+d at distance d (the padding rows beyond n hold zeros there).
        let (mut x1, mut x2, mut x3, mut x4) = (0.0, 0.0, 0.0, 0.0);
        for (w, bk) in self.rows[HW..].windows(HW + 1).zip(b.iter_mut()).rev() {
            let s = *bk * w[0][0] - w[4][4] * x4 - w[3][3] * x3 - w[2][2] * x2 - w[1][1] * x1;
            (x4, x3, x2, x1) = (x3, x2, x1, s);
            *bk = s;
        }
    }
}

/// Factor K matrices of the same size at once: [`Band4::factor`] for each, with the rows
/// of the K matrices interleaved so that their dependency chains (through the pivot's
/// division) overlap. Each matrix sees exactly the operations of `factor`, in the same
/// order, and one that is not positive definite stops where `factor` stops: the same bits
/// and the same error.
pub fn factor_many<const K: usize>(mats: [&mut Band4; K]) -> [Result<(), usize>; K] {
    let n = mats[0].n;
    assert!(
        mats.iter().all(|m| m.n == n),
        "factor_many needs matrices of one size"
    );
    let rows = mats.map(|m| &mut m.rows[..n + 2 * HW]);
    let mut out = [Ok(()); K];
    for r in HW..n + HW {
        for j in 0..K {
            if out[j].is_err() {
                continue;
            }
            let rows = &mut *rows[j];
            let mut w = [0.0; HW];
            for jj in 0..HW {
                let c = r - HW + jj;
                let mut s = rows[r][HW - jj];
                for ii in 0..jj {
                    s -= w[ii] * rows[c][jj - ii];
                }
                w[jj] = s;
            }
            let mut d = rows[r][0];
            for jj in 0..HW {
                let c = r - HW + jj;
                let l = w[jj] * rows[c][0];
                rows[r][HW - jj] = l;
                d -= l * w[jj];
            }
            if !(d > 0.0) {
                out[j] = Err(r - HW);
                continue;
            }
            rows[r][0] = 1.0 / d;
        }
    }
    out
}

/// Solve K systems of the same size at once: [`Band4::solve`] for each, with the rows of
/// the K systems interleaved so that their substitution chains (each a multiply and a
/// subtraction long per row) overlap in the processor. Each system sees exactly the
/// operations of `solve`, in the same order: the same bits.
pub fn solve_many<const K: usize>(mats: [&Band4; K], bs: [&mut [f64]; K]) {
    let n = mats[0].n;
    assert!(
        mats.iter().all(|m| m.n == n) && bs.iter().all(|b| b.len() == n),
        "solve_many needs systems of one size"
    );
    let rows = mats.map(|m| &m.rows[..n + 2 * HW]);
    let mut y = [[0.0f64; HW]; K];
    for k in 0..n {
        for j in 0..K {
            let row = &rows[j][HW + k];
            let [y1, y2, y3, y4] = y[j];
            let s = bs[j][k] - row[4] * y4 - row[3] * y3 - row[2] * y2 - row[1] * y1;
            y[j] = [s, y1, y2, y3];
            bs[j][k] = s;
        }
    }
    let mut x = [[0.0f64; HW]; K];
    for k in (0..n).rev() {
        for j in 0..K {
            let w = &rows[j][HW + k..HW + k + HW + 1];
            let [x1, x2, x3, x4] = x[j];
            let s = bs[j][k] * w[0][0] - w[4][4] * x4 - w[3][3] * x3 - w[2][2] * x2 - w[1][1] * x1;
            x[j] = [s, x1, x2, x3];
            bs[j][k] = s;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn solves_a_banded_spd_system_like_a_dense_solver() {
        for n in [1usize, 2, 5, 23] {
            let mut band = Band4::zeros(n);
            let mut dense = nalgebra::DMatrix::<f64>::zeros(n, n);
            for i in 0..n {
                for j in i.saturating_sub(4)..=i {
                    let v = if i == j {
                        10.0 + i as f64 * 0.1
                    } else {
                        ((i * 7 + j * 3) % 5) as f64 * 0.3 - 0.6
                    };
                    band.add(i, j, v);
                    dense[(i, j)] += v;
                    if i != j {
                        dense[(j, i)] += v;
                    }
                }
            }
            assert_eq!(band.get(n - 1, n - 1), dense[(n - 1, n - 1)]);
            let b: Vec<f64> = (0..n)
                .map(|i| crate::detmath::sin(i as f64 + 0.3))
                .collect();
            let mut x = b.clone();
            band.factor().unwrap();
            band.solve(&mut x);
            let xd = dense
                .cholesky()
                .unwrap()
                .solve(&nalgebra::DVector::from_vec(b));
            for i in 0..n {
                assert!(
                    (x[i] - xd[i]).abs() < 1e-13,
                    "n={n} i={i}: {} vs {}",
                    x[i],
                    xd[i]
                );
            }
        }
    }

    #[test]
    fn solving_several_systems_at_once_gives_each_one_s_bits() {
        let n = 37;
        let make = |seed: f64| {
            let mut band = Band4::zeros(n);
            for i in 0..n {
                for j in i.saturating_sub(4)..=i {
                    let v = if i == j {
                        9.0 + crate::detmath::sin(i as f64 * seed)
                    } else {
                        crate::detmath::cos((i * 7 + j * 3) as f64 * seed) * 0.7
                    };
                    band.add(i, j, v);
                }
            }
            band.factor().unwrap();
            band
        };
        let bands = [make(0.3), make(0.7), make(1.1), make(1.9)];
        let rhs = |j: usize| {
            (0..n)
                .map(|i| crate::detmath::sin(i as f64 * 0.37 + j as f64))
                .collect::<Vec<f64>>()
        };
        let single: Vec<Vec<f64>> = (0..4)
            .map(|j| {
                let mut x = rhs(j);
                bands[j].solve(&mut x);
                x
            })
            .collect();
        let bits = |v: &[f64]| v.iter().map(|x| x.to_bits()).collect::<Vec<u64>>();
        let [mut a, mut b, mut c, mut d] = [rhs(0), rhs(1), rhs(2), rhs(3)];
        solve_many(
            [&bands[0], &bands[1], &bands[2], &bands[3]],
            [&mut a, &mut b, &mut c, &mut d],
        );
        for (j, x) in [a, b, c, d].iter().enumerate() {
            assert_eq!(bits(x), bits(&single[j]), "system {j} of 4");
        }
        let [mut a, mut b] = [rhs(0), rhs(1)];
        solve_many([&bands[0], &bands[1]], [&mut a, &mut b]);
        assert_eq!(bits(&a), bits(&single[0]));
        assert_eq!(bits(&b), bits(&single[1]));
    }

    #[test]
    fn factoring_several_matrices_at_once_gives_each_one_s_bits() {
        let n = 29;
        let make = |seed: f64, bad: Option<usize>| {
            let mut band = Band4::zeros(n);
            for i in 0..n {
                for j in i.saturating_sub(4)..=i {
                    let v = if i == j {
                        if bad == Some(i) {
                            -1.0
                        } else {
                            9.0 + crate::detmath::sin(i as f64 * seed)
                        }
                    } else {
                        crate::detmath::cos((i * 7 + j * 3) as f64 * seed) * 0.7
                    };
                    band.add(i, j, v);
                }
            }
            band
        };
        let specs = [(0.3, None), (0.7, Some(11)), (1.1, None), (1.9, None)];
        let bits = |b: &Band4| {
            b.rows
                .iter()
                .flatten()
                .map(|x| x.to_bits())
                .collect::<Vec<u64>>()
        };
        let single: Vec<(Result<(), usize>, Vec<u64>)> = specs
            .iter()
            .map(|&(s, bad)| {
                let mut b = make(s, bad);
                let r = b.factor();
                (r, bits(&b))
            })
            .collect();
        assert_eq!(
            single[1].0,
            Err(11),
            "the indefinite matrix fails where expected"
        );
        let mut ms: Vec<Band4> = specs.iter().map(|&(s, bad)| make(s, bad)).collect();
        let [a, b, c, d] = &mut ms[..] else {
            unreachable!()
        };
        let res = factor_many([a, b, c, d]);
        for j in 0..4 {
            assert_eq!(res[j], single[j].0, "matrix {j}: result");
            assert_eq!(bits(&ms[j]), single[j].1, "matrix {j}: bits");
        }
    }

    #[test]
    fn indefinite_matrix_is_reported() {
        let mut band = Band4::zeros(3);
        band.add(0, 0, 1.0);
        band.add(1, 1, -1.0);
        band.add(2, 2, 1.0);
        assert_eq!(band.factor(), Err(1));
    }
}
