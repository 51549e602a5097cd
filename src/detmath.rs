//! Elementary functions with the same bits on every machine.
//!
//! `f64::powf`, `sin`, `cos`, `acos` and the rest call the host's C math library, whose
//! results are within an ulp of exact but not the same everywhere: glibc picks an FMA or an
//! SSE2 variant of `pow` and `sin` by the CPU it runs on, and other versions and other
//! libraries round differently. Measured on this project's machine (docs/determinism.md):
//! with glibc told the CPU has no FMA (`GLIBC_TUNABLES=glibc.cpu.hwcaps=-FMA,-AVX2`),
//! 2 863 of 2 000 000 `pow(x, 0.1)` results differ in the last bit, three of five
//! generated 50-tube turfs differ, and a compression's positions differ by 31 nm after
//! strain 0.01. A chaotic trajectory amplifies one such bit to everything, so a job run on
//! a cluster node would not repeat the same job run here.
//!
//! The physics (turf generation, contact and friction laws, reference solutions, analysis)
//! therefore calls these instead (the `disallowed-methods` list in `clippy.toml` enforces
//! it): the `libm` crate's pure-Rust implementations, which use only IEEE additions,
//! multiplications, divisions and square roots (never contracted into FMA by Rust), and
//! [`PowFixed`], a table-driven x^beta for the friction law's hot loop built from them.

/// sin x (the `libm` crate's, platform-independent).
#[inline]
pub fn sin(x: f64) -> f64 {
    libm::sin(x)
}

/// cos x (platform-independent).
#[inline]
pub fn cos(x: f64) -> f64 {
    libm::cos(x)
}

/// arccos x in [0, pi] (platform-independent; NaN outside [-1, 1]).
#[inline]
pub fn acos(x: f64) -> f64 {
    libm::acos(x)
}

/// arcsin x in [-pi/2, pi/2] (platform-independent; NaN outside [-1, 1]).
#[inline]
pub fn asin(x: f64) -> f64 {
    libm::asin(x)
}

/// tan x (platform-independent).
#[inline]
pub fn tan(x: f64) -> f64 {
    libm::tan(x)
}

/// arctan(y / x) in (-pi, pi] by quadrant (platform-independent).
#[inline]
pub fn atan2(y: f64, x: f64) -> f64 {
    libm::atan2(y, x)
}

/// e^x (platform-independent).
#[inline]
pub fn exp(x: f64) -> f64 {
    libm::exp(x)
}

/// Natural logarithm (platform-independent).
#[inline]
pub fn ln(x: f64) -> f64 {
    libm::log(x)
}

/// Base-2 logarithm (platform-independent).
#[inline]
pub fn log2(x: f64) -> f64 {
    libm::log2(x)
}

/// Base-10 logarithm (platform-independent).
#[inline]
pub fn log10(x: f64) -> f64 {
    libm::log10(x)
}

/// x^y (platform-independent).
#[inline]
pub fn pow(x: f64, y: f64) -> f64 {
    libm::pow(x, y)
}

/// Mantissa intervals of [`PowFixed`]'s table: [1, 2) in 2^MANT_BITS equal parts.
const MANT_BITS: u32 = 8;
const N_INTERVALS: usize = 1 << MANT_BITS;
/// Binary exponents of x covered by the table; outside, [`pow`] is called.
const E_MIN: i64 = -64;
const E_MAX: i64 = 63;
/// Taylor terms per interval (degree 5).
const TERMS: usize = 6;
/// Largest |beta| the table serves (beyond, every call is [`pow`]): the degree-5 Taylor
/// remainder |binom(beta, 6)| (2^-9)^6 stays below 6e-17 (a quarter ulp) for |beta| <= 1,
/// and is 7e-19 at the friction law's beta = 0.1.
const BETA_MAX: f64 = 1.0;

/// x^beta for a fixed exponent beta and x > 0, the friction law's rate factor: the same
/// bits on every machine (only IEEE arithmetic at evaluation, a table built with [`pow`])
/// and 3.3x faster than glibc's `pow` here (criterion, docs/determinism.md).
///
/// With x = 2^e m, m in [1, 2): x^beta = (2^e)^beta m^beta. The first factor comes from a
/// table over e in [-64, 63]; the second from a degree-5 Taylor polynomial of m^beta about
/// the centre c of m's interval (256 intervals, |m - c| <= 2^-9, so m - c is exact and the
/// remainder below a quarter ulp). Error within a few ulps of the exact power (tested).
/// Outside the table's range, for subnormal, infinite or NaN x, and for |beta| > 1, it is
/// [`pow`].
#[derive(Debug, Clone, PartialEq)]
pub struct PowFixed {
    beta: f64,
    /// (2^e)^beta for e = E_MIN..=E_MAX.
    scale: Vec<f64>,
    /// Taylor coefficients of m^beta about each interval's centre.
    coef: Vec<[f64; TERMS]>,
}

impl PowFixed {
    /// The table for exponent `beta` (any finite value; |beta| > 1 is served by [`pow`]).
    pub fn new(beta: f64) -> Self {
        if !(beta.abs() <= BETA_MAX) {
            return PowFixed {
                beta,
                scale: Vec::new(),
                coef: Vec::new(),
            };
        }
        let scale = (E_MIN..=E_MAX)
            .map(|e| pow(pow(2.0, e as f64), beta))
            .collect();
        let coef = (0..N_INTERVALS)
            .map(|j| {
                let c = centre(j);
                let mut a = [0.0; TERMS];
                a[0] = pow(c, beta);
                for k in 1..TERMS {
                    // binom(beta, k) c^(beta - k) from the term before.
                    a[k] = a[k - 1] * (beta - (k - 1) as f64) / (k as f64 * c);
                }
                a
            })
            .collect();
        PowFixed { beta, scale, coef }
    }

    /// x^beta (x > 0; for x <= 0, NaN or infinite x, whatever [`pow`] gives).
    #[inline]
    pub fn eval(&self, x: f64) -> f64 {
        let bits = x.to_bits();
        // Sign bit clear and a normal number: the biased exponent is 1..=2046.
        let biased = (bits >> 52) as i64;
        let e = biased - 1023;
        if self.coef.is_empty() || !(1..=2046).contains(&biased) || !(E_MIN..=E_MAX).contains(&e) {
            return pow(x, self.beta);
        }
        let j = ((bits >> (52 - MANT_BITS)) as usize) & (N_INTERVALS - 1);
        let m = f64::from_bits((bits & ((1u64 << 52) - 1)) | (1023u64 << 52));
        // Exact: m and the centre share their exponent and differ by less than 2^-9.
        let t = m - centre(j);
        let a = &self.coef[j];
        let p = a[0] + t * (a[1] + t * (a[2] + t * (a[3] + t * (a[4] + t * a[5]))));
        p * self.scale[(e - E_MIN) as usize]
    }
}

/// Centre of mantissa interval j: 1 + (j + 1/2) / 256, exact in binary.
#[inline]
fn centre(j: usize) -> f64 {
    1.0 + (j as f64 + 0.5) / N_INTERVALS as f64
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Distance in ulps between two positive finite numbers.
    fn ulps(a: f64, b: f64) -> u64 {
        a.to_bits().abs_diff(b.to_bits())
    }

    /// Inputs over many binades: a fixed xorshift sequence (no library randomness).
    fn inputs(n: usize, lo_exp: f64, hi_exp: f64) -> Vec<f64> {
        let mut s: u64 = 0x9E37_79B9_7F4A_7C15;
        (0..n)
            .map(|_| {
                s ^= s << 13;
                s ^= s >> 7;
                s ^= s << 17;
                let u = (s >> 11) as f64 / (1u64 << 53) as f64;
                pow(10.0, lo_exp + (hi_exp - lo_exp) * u)
            })
            .collect()
    }

    #[test]
    fn pow_fixed_is_within_a_few_ulps_of_the_exact_power() {
        // The reference: the host's pow (within 1 ulp of exact) and libm's; the table may
        // add the rounding of a0, of the polynomial's last addition and of the scale
        // product (each half an ulp) to the reference's own: 4 ulps bounds it.
        for beta in [0.1, 0.5, 1.0, -0.3, 0.01, -1.0] {
            let p = PowFixed::new(beta);
            let mut worst = 0;
            for x in inputs(200_000, -12.0, 12.0) {
                #[allow(clippy::disallowed_methods)]
                let host = x.powf(beta);
                worst = worst.max(ulps(p.eval(x), host));
                assert!(ulps(p.eval(x), pow(x, beta)) <= 4, "beta {beta} x {x}");
            }
            assert!(worst <= 4, "beta {beta}: {worst} ulps from the host's pow");
        }
    }

    /// GOLDEN VALUE: a digest of every function here over fixed inputs. The bits of every
    /// trajectory depend on them, so a `libm` update (or an edit here) that changes one
    /// result changes every job's results: update this only together with a bump of
    /// MODEL_VERSION (src/campaign/identity.rs).
    #[test]
    fn golden_digest_of_the_functions_is_stable() {
        let p = PowFixed::new(0.1);
        let mut h: u64 = 0xcbf2_9ce4_8422_2325;
        let mut put = |v: f64| h = (h ^ v.to_bits()).wrapping_mul(0x0100_0000_01b3);
        for (i, x) in inputs(20_000, -4.0, 4.0).into_iter().enumerate() {
            let u = (i as f64 + 0.5) / 20_000.0;
            for v in [
                sin(7.0 * u - 3.5),
                cos(40.0 * u),
                tan(3.0 * u - 1.5),
                asin(2.0 * u - 1.0),
                acos(2.0 * u - 1.0),
                atan2(u - 0.3, 0.5 - u),
                exp(20.0 * u - 10.0),
                ln(x),
                log2(x),
                log10(x),
                pow(x, 1.0 / 6.0),
                p.eval(x),
            ] {
                put(v);
            }
        }
        assert_eq!(
            h, 2517817931183264496,
            "digest of detmath's results changed"
        );
    }

    #[test]
    fn pow_fixed_covers_interval_edges_and_falls_back_outside_its_table() {
        let p = PowFixed::new(0.1);
        // Interval edges and binade edges.
        for e in [-64i32, -10, -1, 0, 1, 13, 63] {
            for j in [0u64, 1, 127, 128, 255] {
                let m = 1.0 + j as f64 / 256.0;
                for x in [
                    m * 2f64.powi(e),
                    f64::from_bits((m * 2f64.powi(e)).to_bits() - 1),
                ] {
                    assert!(ulps(p.eval(x), pow(x, 0.1)) <= 4, "x {x}");
                }
            }
        }
        // Outside the table (2^-65, 2^64, subnormal) and beyond |beta| = 1: pow itself.
        for x in [2f64.powi(-65), 2f64.powi(64) * 1.5, 1e-310] {
            assert_eq!(p.eval(x).to_bits(), pow(x, 0.1).to_bits());
        }
        let q = PowFixed::new(2.5);
        assert_eq!(q.eval(3.7).to_bits(), pow(3.7, 2.5).to_bits());
        assert!(p.eval(f64::NAN).is_nan());
        assert!(ulps(p.eval(1.0), 1.0) <= 2);
    }
}
