//! Seed points on the substrate: random sequential adsorption (RSA) in the periodic cell.
//!
//! Candidates are uniform in [0, Lx) x [0, Ly); a candidate closer than the minimum spacing
//! to an accepted seed (periodic minimum image) is rejected and redrawn. Infeasibility is
//! caught before any drawing by the coverage check of [`crate::turf::TurfSpec::validate`]
//! (RSA jams at coverage 0.547) and, because RSA slows down long before jamming, the number
//! of candidates is also bounded ([`max_seed_attempts`]), after which placement fails with a
//! clear error instead of looping.

use super::rng::Stream;
use super::spec::TurfError;

/// Attempt budget for `n` seeds: 1000 n + 10000 candidates.
pub fn max_seed_attempts(n: usize) -> u64 {
    1000 * n as u64 + 10_000
}

/// Minimum-image component of a difference in a periodic direction of period `l`.
#[inline]
pub fn min_image(d: f64, l: f64) -> f64 {
    d - l * (d / l).round()
}

/// Periodic minimum-image distance between two points of the cell.
pub fn periodic_distance(a: [f64; 2], b: [f64; 2], cell: [f64; 2]) -> f64 {
    let dx = min_image(b[0] - a[0], cell[0]);
    let dy = min_image(b[1] - a[1], cell[1]);
    (dx * dx + dy * dy).sqrt()
}

/// Result of the seed placement.
#[derive(Debug, Clone, PartialEq)]
pub struct SeedPlacement {
    /// Seeds (x, y) in [0, Lx) x [0, Ly), um, in placement order.
    pub points: Vec<[f64; 2]>,
    /// Candidates drawn (accepted + rejected).
    pub attempts: u64,
}

/// Place `n` seeds in the cell with minimum periodic spacing `spacing`, from `stream`.
/// Brute-force distance check (O(n) per candidate): it runs once per turf.
pub fn place_seeds(
    n: usize,
    cell: [f64; 2],
    spacing: f64,
    stream: &mut Stream,
) -> Result<SeedPlacement, TurfError> {
    let budget = max_seed_attempts(n);
    let s2 = spacing * spacing;
    let mut points: Vec<[f64; 2]> = Vec::with_capacity(n);
    let mut attempts = 0u64;
    while points.len() < n {
        if attempts >= budget {
            return Err(TurfError::SeedPlacementFailed {
                placed: points.len(),
                wanted: n,
                attempts,
                spacing_um: spacing,
            });
        }
        attempts += 1;
        let p = [stream.uniform(0.0, cell[0]), stream.uniform(0.0, cell[1])];
        let clear = points.iter().all(|q| {
            let dx = min_image(p[0] - q[0], cell[0]);
            let dy = min_image(p[1] - q[1], cell[1]);
            dx * dx + dy * dy >= s2
        });
        if clear {
            points.push(p);
        }
    }
    Ok(SeedPlacement { points, attempts })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn min_image_folds_into_half_period() {
        assert!((min_image(0.9, 1.0) + 0.1).abs() < 1e-15);
        assert!((min_image(-0.7, 1.0) - 0.3).abs() < 1e-15);
        assert!((min_image(2.2, 1.0) - 0.2).abs() < 1e-14);
        let d = periodic_distance([0.01, 0.5], [0.99, 0.5], [1.0, 1.0]);
        assert!((d - 0.02).abs() < 1e-14);
    }

    #[test]
    fn near_jamming_gives_up_within_the_budget() {
        // 200 disks of coverage 0.54 (just under jamming): RSA cannot finish in the budget.
        let n = 200;
        let cell = [1.0, 1.0];
        let spacing = (0.54 * 4.0 / (std::f64::consts::PI * n as f64)).sqrt();
        let mut s = Stream::new(1, 0);
        match place_seeds(n, cell, spacing, &mut s) {
            Err(TurfError::SeedPlacementFailed {
                placed, attempts, ..
            }) => {
                assert!(placed < n);
                assert_eq!(attempts, max_seed_attempts(n));
            }
            other => panic!("expected failure, got {other:?}"),
        }
    }
}
