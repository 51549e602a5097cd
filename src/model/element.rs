//! The inextensible elastica element (paper Appendix A).
//!
//! Centre line: cubic Hermite interpolation of the nodal positions r and tangents r'.
//! Per coordinate the element has four scalar DOFs `a = [r(0), r'(0), r(L), r'(L)]` with the
//! shape functions `phi = [N1, L N2, N3, L N4]` of the paper's (A.5) written in arc length
//! s = xi L. All three coordinates share them, so every element matrix is a 4x4 scalar
//! matrix applied to each coordinate (the paper's 12x12 matrices are these times I3).
//!
//! Multiplier: quadratic lambda with values at s = 0, L/2 and L, shape functions
//! `Q = [1 - 3 xi + 2 xi^2, 4 xi (1 - xi), xi (2 xi - 1)]`. (The paper's (A.4) prints the
//! nodal values as theta and pairs them with the shape functions in a different order; here
//! every shape function is paired with the node at which it is one.)
//!
//! Precomputed once per element length (all integrals exact, 5-point Gauss-Legendre):
//! - `k2[a][b] = int phi_a'' phi_b'' ds`: bending energy U = B/2 sum_xyz a.K2.a;
//! - `k1[m][a][b] = int Q_m phi_a' phi_b' ds`: constraint c_m = sum_xyz a.K1_m.a - `qint[m]`,
//!   where c_m = int Q_m (r'.r' - 1) ds; gradient dc_m/da = 2 K1_m a;
//! - `qint[m] = int Q_m ds = L [1/6, 2/3, 1/6]`;
//! - `mass[a][b] = int phi_a phi_b ds` (consistent mass per unit rho) and its HRZ lumping.
//!
//! Because N1' = -N3', r' and r'' depend on the positions only through the chord
//! D = r(L) - r(0). The matrices used in the hot loops are therefore written in the reduced
//! basis `b = [D, r'(0), r'(L)]` (`k2r`, `k1r`, 3x3): translation invariance is exact, there
//! is no cancellation between large absolute coordinates (a tube 10 um tall with 0.1 um
//! elements would otherwise lose four digits in every constraint value), and they are cheaper.

/// 5-point Gauss-Legendre on [0, 1]: (abscissa, weight). Exact to polynomial degree 9.
const GAUSS5: [(f64, f64); 5] = [
    (0.046_910_077_030_668_0, 0.118_463_442_528_094_5),
    (0.230_765_344_947_158_5, 0.239_314_335_249_683_2),
    (0.5, 0.284_444_444_444_444_4),
    (0.769_234_655_052_841_5, 0.239_314_335_249_683_2),
    (0.953_089_922_969_332, 0.118_463_442_528_094_5),
];

/// Hermite shape functions in xi for the DOFs [r0, r0', r1, r1'] with tangent scaling by L.
pub fn hermite(xi: f64, len: f64) -> [f64; 4] {
    let x2 = xi * xi;
    let x3 = x2 * xi;
    [
        1.0 - 3.0 * x2 + 2.0 * x3,
        len * (xi - 2.0 * x2 + x3),
        3.0 * x2 - 2.0 * x3,
        len * (-x2 + x3),
    ]
}

/// First arc-length derivatives of [`hermite`].
pub fn hermite_d1(xi: f64, len: f64) -> [f64; 4] {
    let x2 = xi * xi;
    [
        (-6.0 * xi + 6.0 * x2) / len,
        1.0 - 4.0 * xi + 3.0 * x2,
        (6.0 * xi - 6.0 * x2) / len,
        -2.0 * xi + 3.0 * x2,
    ]
}

/// Second arc-length derivatives of [`hermite`].
pub fn hermite_d2(xi: f64, len: f64) -> [f64; 4] {
    let l2 = len * len;
    [
        (-6.0 + 12.0 * xi) / l2,
        (-4.0 + 6.0 * xi) / len,
        (6.0 - 12.0 * xi) / l2,
        (-2.0 + 6.0 * xi) / len,
    ]
}

/// Quadratic multiplier shape functions [node 0, mid-node, node 1].
pub fn quadratic(xi: f64) -> [f64; 3] {
    [
        1.0 - 3.0 * xi + 2.0 * xi * xi,
        4.0 * xi * (1.0 - xi),
        xi * (2.0 * xi - 1.0),
    ]
}

/// Constant matrices of one element of length `len` (um).
#[derive(Debug, Clone, PartialEq)]
pub struct ElementMatrices {
    /// Element length L, um.
    pub len: f64,
    /// Bending matrix int phi'' phi'' ds.
    pub k2: [[f64; 4]; 4],
    /// Constraint matrices int Q_m phi' phi' ds, m = node 0, mid, node 1.
    pub k1: [[[f64; 4]; 4]; 3],
    /// int Q_m ds.
    pub qint: [f64; 3],
    /// Consistent mass per unit rho: int phi phi ds.
    pub mass: [[f64; 4]; 4],
    /// HRZ-lumped mass per unit rho for [r0, r0', r1, r1']: L/2, L^3/78, L/2, L^3/78.
    pub lumped: [f64; 4],
    /// Bending matrix in the reduced basis [chord, r'(0), r'(L)].
    pub k2r: [[f64; 3]; 3],
    /// Constraint matrices in the reduced basis.
    pub k1r: [[[f64; 3]; 3]; 3],
}

/// Reduced first derivatives: `r' = psi1[0] D + psi1[1] r'(0) + psi1[2] r'(L)`.
pub fn reduced_d1(xi: f64, len: f64) -> [f64; 3] {
    let d = hermite_d1(xi, len);
    [d[2], d[1], d[3]]
}

/// Reduced second derivatives: `r'' = psi2[0] D + psi2[1] r'(0) + psi2[2] r'(L)`.
pub fn reduced_d2(xi: f64, len: f64) -> [f64; 3] {
    let d = hermite_d2(xi, len);
    [d[2], d[1], d[3]]
}

/// The reduced DOFs [D, r'(0), r'(L)] of an element's blocks [r0, r'0, r1, r'1].
#[inline(always)]
pub fn reduce<T>(a: &[T; 4]) -> [T; 3]
where
    T: Copy + std::ops::Sub<Output = T>,
{
    [a[2] - a[0], a[1], a[3]]
}

impl ElementMatrices {
    /// Integrate all element matrices for length `len`.
    pub fn new(len: f64) -> Self {
        assert!(len.is_finite() && len > 0.0, "element length must be > 0");
        let mut k2 = [[0.0; 4]; 4];
        let mut k1 = [[[0.0; 4]; 4]; 3];
        let mut mass = [[0.0; 4]; 4];
        let mut qint = [0.0; 3];
        let mut k2r = [[0.0; 3]; 3];
        let mut k1r = [[[0.0; 3]; 3]; 3];
        for &(xi, w) in GAUSS5.iter() {
            let ws = w * len;
            let (p1, p2, q) = (reduced_d1(xi, len), reduced_d2(xi, len), quadratic(xi));
            for a in 0..3 {
                for b in 0..3 {
                    k2r[a][b] += ws * p2[a] * p2[b];
                    for m in 0..3 {
                        k1r[m][a][b] += ws * q[m] * p1[a] * p1[b];
                    }
                }
            }
        }
        for &(xi, w) in GAUSS5.iter() {
            let ws = w * len;
            let n = hermite(xi, len);
            let d1 = hermite_d1(xi, len);
            let d2 = hermite_d2(xi, len);
            let q = quadratic(xi);
            for m in 0..3 {
                qint[m] += ws * q[m];
            }
            for a in 0..4 {
                for b in 0..4 {
                    k2[a][b] += ws * d2[a] * d2[b];
                    mass[a][b] += ws * n[a] * n[b];
                    for m in 0..3 {
                        k1[m][a][b] += ws * q[m] * d1[a] * d1[b];
                    }
                }
            }
        }
        // HRZ lumping: diagonal of the consistent mass scaled so the translational entries
        // sum to the element mass (13/35 L each -> L/2, so the factor is 35/26).
        let c = 0.5 * len / mass[0][0];
        let lumped = [
            c * mass[0][0],
            c * mass[1][1],
            c * mass[2][2],
            c * mass[3][3],
        ];
        ElementMatrices {
            len,
            k2,
            k1,
            qint,
            mass,
            lumped,
            k2r,
            k1r,
        }
    }
}

use super::vec3::Vec3;

impl ElementMatrices {
    /// Constraint values int Q_m (r'.r' - 1) ds of one element from its reduced DOFs, um.
    #[inline(always)]
    pub fn constraint_values(&self, b: &[Vec3; 3]) -> [f64; 3] {
        let d = [
            b[0].dot(&b[0]),
            b[1].dot(&b[1]),
            b[2].dot(&b[2]),
            b[0].dot(&b[1]),
            b[0].dot(&b[2]),
            b[1].dot(&b[2]),
        ];
        let mut c = [0.0; 3];
        for (m, cm) in c.iter_mut().enumerate() {
            let k = &self.k1r[m];
            *cm = k[0][0] * d[0]
                + k[1][1] * d[1]
                + k[2][2] * d[2]
                + 2.0 * (k[0][1] * d[3] + k[0][2] * d[4] + k[1][2] * d[5])
                - self.qint[m];
        }
        c
    }

    /// Gradients of the three constraint values with respect to the reduced DOFs:
    /// `g[m][i] = 2 sum_j k1r[m][i][j] b_j`.
    #[inline(always)]
    pub fn constraint_gradients(&self, b: &[Vec3; 3]) -> [[Vec3; 3]; 3] {
        let mut g = [[Vec3::zeros(); 3]; 3];
        for (m, gm) in g.iter_mut().enumerate() {
            let k = &self.k1r[m];
            for (i, gi) in gm.iter_mut().enumerate() {
                // (2 k) b: the same bits as 2 (k b), since doubling is exact.
                *gi = b[0] * (2.0 * k[i][0]) + b[1] * (2.0 * k[i][1]) + b[2] * (2.0 * k[i][2]);
            }
        }
        g
    }

    /// `K2r b` for one element: the bending force is -B times this (in the reduced basis).
    #[inline(always)]
    pub fn bending_action(&self, b: &[Vec3; 3]) -> [Vec3; 3] {
        let k = &self.k2r;
        [
            b[0] * k[0][0] + b[1] * k[0][1] + b[2] * k[0][2],
            b[0] * k[1][0] + b[1] * k[1][1] + b[2] * k[1][2],
            b[0] * k[2][0] + b[1] * k[2][1] + b[2] * k[2][2],
        ]
    }
}

/// Spread a reduced-basis vector [on D, on r'(0), on r'(L)] onto the element's four blocks
/// [r0, r'0, r1, r'1] (the transpose of [`reduce`]).
#[inline(always)]
pub fn expand(g: &[Vec3; 3]) -> [Vec3; 4] {
    [-g[0], g[1], g[0], g[2]]
}

#[cfg(test)]
mod tests {
    use super::*;

    fn close(a: f64, b: f64, tol: f64) -> bool {
        (a - b).abs() <= tol * (1.0 + b.abs())
    }

    #[test]
    fn bending_matrix_is_the_euler_bernoulli_one() {
        let l = 0.37;
        let m = ElementMatrices::new(l);
        // Classical beam stiffness / B with tangent DOFs: [12/L^3, 6/L^2, -12/L^3, 6/L^2; ...].
        let expect = [
            [
                12.0 / l.powi(3),
                6.0 / l.powi(2),
                -12.0 / l.powi(3),
                6.0 / l.powi(2),
            ],
            [6.0 / l.powi(2), 4.0 / l, -6.0 / l.powi(2), 2.0 / l],
            [
                -12.0 / l.powi(3),
                -6.0 / l.powi(2),
                12.0 / l.powi(3),
                -6.0 / l.powi(2),
            ],
            [6.0 / l.powi(2), 2.0 / l, -6.0 / l.powi(2), 4.0 / l],
        ];
        for a in 0..4 {
            for b in 0..4 {
                assert!(close(m.k2[a][b], expect[a][b], 1e-12), "{a}{b}");
            }
        }
    }

    #[test]
    fn consistent_and_lumped_mass() {
        let l = 0.1;
        let m = ElementMatrices::new(l);
        assert!(close(m.mass[0][0], 13.0 * l / 35.0, 1e-13));
        assert!(close(m.mass[1][1], l.powi(3) / 105.0, 1e-13));
        assert!(close(m.mass[0][2], 9.0 * l / 70.0, 1e-13));
        assert!(close(m.lumped[0], l / 2.0, 1e-13));
        assert!(close(m.lumped[1], l.powi(3) / 78.0, 1e-13));
        // Total translational mass of the consistent matrix (rigid translation) is L.
        let n_t = [1.0, 0.0, 1.0, 0.0];
        let mut total = 0.0;
        for a in 0..4 {
            for b in 0..4 {
                total += n_t[a] * m.mass[a][b] * n_t[b];
            }
        }
        assert!(close(total, l, 1e-13));
    }

    #[test]
    fn straight_unit_speed_element_satisfies_the_constraints() {
        // r = s e_z: a = [0, 1, L, 1] in z, zero in x, y; then r'.r' = 1 exactly.
        let l = 0.25;
        let m = ElementMatrices::new(l);
        let a = [0.0, 1.0, l, 1.0];
        for mm in 0..3 {
            let mut c = -m.qint[mm];
            for i in 0..4 {
                for j in 0..4 {
                    c += a[i] * m.k1[mm][i][j] * a[j];
                }
            }
            assert!(c.abs() < 1e-14, "{mm}: {c}");
        }
        assert!(close(m.qint[0], l / 6.0, 1e-14) && close(m.qint[1], 2.0 * l / 3.0, 1e-14));
    }

    #[test]
    fn reduced_matrices_give_the_same_quadratic_forms() {
        let l = 0.21;
        let m = ElementMatrices::new(l);
        let a = [0.3, -0.7, 1.1, 0.4];
        let b = reduce(&a);
        let full = |k: &[[f64; 4]; 4]| {
            let mut s = 0.0;
            for i in 0..4 {
                for j in 0..4 {
                    s += a[i] * k[i][j] * a[j];
                }
            }
            s
        };
        let red = |k: &[[f64; 3]; 3]| {
            let mut s = 0.0;
            for i in 0..3 {
                for j in 0..3 {
                    s += b[i] * k[i][j] * b[j];
                }
            }
            s
        };
        assert!(close(full(&m.k2), red(&m.k2r), 1e-12));
        for mm in 0..3 {
            assert!(close(full(&m.k1[mm]), red(&m.k1r[mm]), 1e-12));
        }
    }

    #[test]
    fn multiplier_functions_partition_unity() {
        for xi in [0.0, 0.13, 0.5, 0.77, 1.0] {
            let q = quadratic(xi);
            assert!((q.iter().sum::<f64>() - 1.0).abs() < 1e-15);
        }
        let m = ElementMatrices::new(0.3);
        // sum_m K1_m = int phi' phi' ds.
        let mut s = [[0.0; 4]; 4];
        for mm in 0..3 {
            for a in 0..4 {
                for b in 0..4 {
                    s[a][b] += m.k1[mm][a][b];
                }
            }
        }
        // int N1' N1' ds = 6/(5L)
        assert!(close(s[0][0], 6.0 / (5.0 * 0.3), 1e-12));
    }
}
