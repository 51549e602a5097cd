//! Symmetric positive-definite banded matrices: assembly, Cholesky, solve.
//!
//! The constraint Jacobian of one tube, `J = G M^-1 G^T`, couples multiplier k only with
//! multipliers k-4 ..= k+4 (see `integrate::leapfrog`), so it is stored as its lower band and
//! factored in O(n) with a fixed operation order (deterministic to the bit).

/// Lower band of a symmetric matrix of size `n` with half-bandwidth `HW`.
/// `lo[k][j]` holds entry (k, k - j).
#[derive(Debug, Clone, Default)]
pub struct Band<const HW: usize> {
    lo: Vec<[f64; 9]>,
    n: usize,
}

impl<const HW: usize> Band<HW> {
    /// A zero matrix of size n.
    pub fn zeros(n: usize) -> Self {
        assert!(HW < 9, "half-bandwidth too large for the fixed row storage");
        Band {
            lo: vec![[0.0; 9]; n],
            n,
        }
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
        self.lo.clear();
        self.lo.resize(n, [0.0; 9]);
    }

    /// Add `v` to entry (i, j) (and its mirror); |i - j| must be <= HW.
    #[inline(always)]
    pub fn add(&mut self, i: usize, j: usize, v: f64) {
        let (r, c) = if i >= j { (i, j) } else { (j, i) };
        debug_assert!(r - c <= HW);
        self.lo[r][r - c] += v;
    }

    /// Entry (i, j).
    pub fn get(&self, i: usize, j: usize) -> f64 {
        let (r, c) = if i >= j { (i, j) } else { (j, i) };
        if r - c > HW { 0.0 } else { self.lo[r][r - c] }
    }

    /// In-place Cholesky factorisation J = L L^T. Returns the row index of the first
    /// non-positive pivot if the matrix is not positive definite.
    pub fn cholesky(&mut self) -> Result<(), usize> {
        for k in 0..self.n {
            let j0 = k.saturating_sub(HW);
            // Entries (k, j) for j < k.
            for j in j0..k {
                let mut s = self.lo[k][k - j];
                let i0 = j0.max(j.saturating_sub(HW));
                for i in i0..j {
                    s -= self.lo[k][k - i] * self.lo[j][j - i];
                }
                self.lo[k][k - j] = s / self.lo[j][0];
            }
            let mut d = self.lo[k][0];
            for i in j0..k {
                d -= self.lo[k][k - i] * self.lo[k][k - i];
            }
            if !(d > 0.0) {
                return Err(k);
            }
            self.lo[k][0] = d.sqrt();
        }
        Ok(())
    }

    /// Solve L L^T x = b in place (after [`Band::cholesky`]).
    pub fn solve(&self, b: &mut [f64]) {
        let n = self.n;
        for k in 0..n {
            let mut s = b[k];
            for i in k.saturating_sub(HW)..k {
                s -= self.lo[k][k - i] * b[i];
            }
            b[k] = s / self.lo[k][0];
        }
        for k in (0..n).rev() {
            let mut s = b[k];
            for i in (k + 1)..(k + HW + 1).min(n) {
                s -= self.lo[i][i - k] * b[i];
            }
            b[k] = s / self.lo[k][0];
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn solves_a_banded_spd_system_like_a_dense_solver() {
        let n = 23;
        let mut band = Band::<4>::zeros(n);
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
        let b: Vec<f64> = (0..n).map(|i| (i as f64).sin()).collect();
        let mut x = b.clone();
        band.cholesky().unwrap();
        band.solve(&mut x);
        let xd = dense
            .cholesky()
            .unwrap()
            .solve(&nalgebra::DVector::from_vec(b));
        for i in 0..n {
            assert!((x[i] - xd[i]).abs() < 1e-13, "{i}");
        }
    }

    #[test]
    fn indefinite_matrix_is_reported() {
        let mut band = Band::<4>::zeros(3);
        band.add(0, 0, 1.0);
        band.add(1, 1, -1.0);
        band.add(2, 2, 1.0);
        assert_eq!(band.cholesky(), Err(1));
    }
}
