//! Complete elliptic integrals by the arithmetic-geometric mean, and the exact clamped-free
//! elastica under a dead end load (Timoshenko and Gere, Theory of Elastic Stability, 2.7).

use std::f64::consts::PI;

/// Complete elliptic integrals (K(k), E(k)) of modulus k, given the complementary modulus
/// k' = sqrt(1 - k^2) (passing k' keeps full precision as k -> 1).
pub fn complete_ke(kp: f64) -> (f64, f64) {
    assert!(
        kp > 0.0 && kp <= 1.0,
        "complementary modulus must be in (0, 1]"
    );
    let k2 = 1.0 - kp * kp;
    let (mut a, mut b) = (1.0f64, kp);
    // E = K (1 - sum_{n>=0} 2^(n-1) c_n^2), c_0 = k, c_{n+1} = (a_n - b_n) / 2.
    let mut sum = 0.5 * k2;
    let mut pow = 0.5;
    for _ in 0..64 {
        let c = 0.5 * (a - b);
        let an = 0.5 * (a + b);
        b = (a * b).sqrt();
        a = an;
        pow *= 2.0;
        sum += pow * c * c;
        // c converges quadratically; once it is 1e-10 the next term (~2^n c^4) is far
        // below round-off. (Iterating further adds 2^n * (round-off)^2, which grows.)
        if c.abs() <= 1e-10 * a {
            break;
        }
    }
    let k = PI / (2.0 * a);
    (k, k * (1.0 - sum))
}

/// Exact clamped-free elastica under a dead compressive end load P = ratio * Pcr,
/// Pcr = pi^2 B / (4 L^2), on its first buckled branch (ratio > 1).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ElasticaExact {
    /// Modulus k = sin(theta0 / 2).
    pub k: f64,
    /// End angle theta0 between the free-end tangent and the original axis, rad.
    pub theta0: f64,
    /// pi - theta0, computed without cancellation, rad.
    pub pi_minus_theta0: f64,
    /// Lateral tip deflection / L = 2k / K(k).
    pub x_tip: f64,
    /// Axial tip position / L = 2 E(k) / K(k) - 1.
    pub y_tip: f64,
}

/// Solve K(k) = (pi / 2) sqrt(ratio) for k (bisection on log k'), then the tip.
pub fn elastica_exact(ratio: f64) -> ElasticaExact {
    assert!(
        ratio > 1.0,
        "no buckled branch at or below the critical load"
    );
    let target = 0.5 * PI * ratio.sqrt();
    // K decreases monotonically in k' on (0, 1]: K(1) = pi/2 < target.
    let (mut lo, mut hi) = (-745.0f64, 0.0f64); // ln k'
    for _ in 0..200 {
        let mid = 0.5 * (lo + hi);
        let (kk, _) = complete_ke(crate::detmath::exp(mid));
        if kk > target {
            lo = mid;
        } else {
            hi = mid;
        }
    }
    let kp = crate::detmath::exp(0.5 * (lo + hi));
    let (kk, ee) = complete_ke(kp);
    let k = (1.0 - kp * kp).sqrt();
    ElasticaExact {
        k,
        theta0: 2.0 * crate::detmath::asin(k),
        pi_minus_theta0: 2.0 * crate::detmath::asin(kp),
        x_tip: 2.0 * k / kk,
        y_tip: 2.0 * ee / kk - 1.0,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn known_values_of_k_and_e() {
        // k = 0: K = E = pi/2. k^2 = 1/2: K = 1.854074677301372, E = 1.350643881047675
        // (Abramowitz and Stegun, table 17.1).
        let (k0, e0) = complete_ke(1.0);
        assert!((k0 - PI / 2.0).abs() < 1e-15 && (e0 - PI / 2.0).abs() < 1e-15);
        let (k, e) = complete_ke(0.5f64.sqrt());
        assert!((k - 1.854_074_677_301_372).abs() < 1e-14);
        assert!((e - 1.350_643_881_047_675_5).abs() < 1e-14, "{e}");
    }

    #[test]
    fn elastica_limits_and_a_textbook_point() {
        // Just above Pcr: theta0 ~ sqrt(8 (R - 1)) and the tip barely moves.
        let s = elastica_exact(1.0 + 1e-6);
        assert!((s.theta0 - (8e-6f64).sqrt()).abs() < 1e-6);
        assert!((s.y_tip - 1.0).abs() < 1e-5);
        // End angle theta0 against P/Pcr (Timoshenko and Gere, Table 2-5, which prints them
        // to four digits); the reference ratios here are mpmath's ellipk at 30 digits.
        for (deg, ratio) in [
            (20.0f64, 1.015_396_865_539_681_3),
            (40.0, 1.063_663_266_399_414),
            (60.0, 1.151_719_620_469_138_4),
            (80.0, 1.293_889_323_882_277_5),
            (100.0, 1.518_388_793_292_393_1),
            (120.0, 1.884_800_868_978_091_8),
            (140.0, 2.542_258_369_559_263_6),
            (160.0, 4.030_085_966_049_937),
            (176.0, 9.116_218_297_824_27),
        ] {
            let k = crate::detmath::sin(deg.to_radians() / 2.0);
            let (kk, _) = complete_ke((1.0 - k * k).sqrt());
            let r = (2.0 * kk / PI).powi(2);
            assert!((r - ratio).abs() < 1e-13 * ratio, "{deg}: {r} vs {ratio}");
            let s = elastica_exact(r);
            assert!((s.theta0.to_degrees() - deg).abs() < 1e-9, "{deg}");
        }
        let s = elastica_exact(9.11);
        assert!((s.pi_minus_theta0 + s.theta0 - PI).abs() < 1e-14);
    }
}
