//! Straight-line least squares with standard errors and R^2, for the paper's empirical
//! relations (18), (19) and sigma_b against l.

use serde::Serialize;

/// y = a + b x fitted by ordinary least squares.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct LineFit {
    /// Intercept a.
    pub a: f64,
    /// Slope b.
    pub b: f64,
    /// Standard error of a (NaN with fewer than three points).
    pub se_a: f64,
    /// Standard error of b.
    pub se_b: f64,
    /// Coefficient of determination.
    pub r2: f64,
    /// Number of points.
    pub n: usize,
}

/// Fit y = a + b x. Needs at least two points with distinct x; otherwise None.
pub fn fit_line(x: &[f64], y: &[f64]) -> Option<LineFit> {
    let n = x.len();
    if n < 2 || y.len() != n {
        return None;
    }
    let nf = n as f64;
    let mx = x.iter().sum::<f64>() / nf;
    let my = y.iter().sum::<f64>() / nf;
    let sxx: f64 = x.iter().map(|v| (v - mx).powi(2)).sum();
    if !(sxx > 0.0) {
        return None;
    }
    let sxy: f64 = x.iter().zip(y).map(|(u, v)| (u - mx) * (v - my)).sum();
    let syy: f64 = y.iter().map(|v| (v - my).powi(2)).sum();
    let b = sxy / sxx;
    let a = my - b * mx;
    let sse: f64 = x.iter().zip(y).map(|(u, v)| (v - a - b * u).powi(2)).sum();
    let (se_a, se_b) = if n > 2 {
        let s2 = sse / (nf - 2.0);
        ((s2 * (1.0 / nf + mx * mx / sxx)).sqrt(), (s2 / sxx).sqrt())
    } else {
        (f64::NAN, f64::NAN)
    };
    let r2 = if syy > 0.0 { 1.0 - sse / syy } else { 1.0 };
    Some(LineFit {
        a,
        b,
        se_a,
        se_b,
        r2,
        n,
    })
}

/// Groups of (x, y) points mapped to (ln x, ln y) for a power law y = c x^p fitted as the
/// line ln y = ln c + p ln x; points with x <= 0 or y <= 0 (no logarithm) are dropped.
pub fn log_log(groups: &[Vec<(f64, f64)>]) -> Vec<Vec<(f64, f64)>> {
    groups
        .iter()
        .map(|g| {
            g.iter()
                .filter(|(x, y)| *x > 0.0 && *y > 0.0)
                .map(|(x, y)| (crate::detmath::ln(*x), crate::detmath::ln(*y)))
                .collect()
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_power_law_is_a_line_in_log_log() {
        // y = 2 x^1.4 at x = 1..5 (3 points each, a multiplicative spread): the log-log
        // slope is the exponent; a point without a logarithm is dropped.
        let mut groups: Vec<Vec<(f64, f64)>> = (1..=5)
            .map(|i| {
                let x = i as f64;
                [0.95, 1.0, 1.05]
                    .iter()
                    .map(|f| (x, f * 2.0 * crate::detmath::pow(x, 1.4)))
                    .collect()
            })
            .collect();
        groups[0].push((0.0, 1.0));
        let lg = log_log(&groups);
        assert_eq!(lg[0].len(), 3);
        let (x, y): (Vec<f64>, Vec<f64>) = lg.iter().flatten().copied().unzip();
        let f = fit_line(&x, &y).unwrap();
        assert!((f.b - 1.4).abs() < 1e-9, "{f:?}");
        // The same spread at every x: the intercept is ln 2 + the mean of ln f.
        let lf = (crate::detmath::ln(0.95) + crate::detmath::ln(1.05)) / 3.0;
        assert!((f.a - crate::detmath::ln(2.0) - lf).abs() < 1e-9, "{f:?}");
    }

    #[test]
    fn exact_line_is_recovered_with_zero_errors() {
        let x = [1.0, 2.0, 3.0, 4.0];
        let y: Vec<f64> = x.iter().map(|v| 0.5 + 2.0 * v).collect();
        let f = fit_line(&x, &y).unwrap();
        assert!((f.a - 0.5).abs() < 1e-12 && (f.b - 2.0).abs() < 1e-12);
        assert!(f.se_a < 1e-10 && f.se_b < 1e-10 && (f.r2 - 1.0).abs() < 1e-12);
    }

    #[test]
    fn standard_errors_match_a_hand_computation() {
        // x = 0, 1, 2; y = 0, 2, 1: b = 0.5, a = 0.5, sse = 1.5, s2 = 1.5, sxx = 2.
        let f = fit_line(&[0.0, 1.0, 2.0], &[0.0, 2.0, 1.0]).unwrap();
        assert!((f.b - 0.5).abs() < 1e-14 && (f.a - 0.5).abs() < 1e-14);
        assert!((f.se_b - (1.5f64 / 2.0).sqrt()).abs() < 1e-14);
        assert!((f.se_a - (1.5f64 * (1.0 / 3.0 + 1.0 / 2.0)).sqrt()).abs() < 1e-14);
        assert!((f.r2 - 0.25).abs() < 1e-14);
        assert!(fit_line(&[1.0, 1.0], &[0.0, 1.0]).is_none());
    }
}
