//! Numerical building blocks shared by the physics modules (turf generation, analysis):
//! composite Gauss-Legendre quadrature. Pure functions of their arguments; physics only.

/// 8-point Gauss-Legendre on [-1, 1]: positive abscissae and weights (symmetric).
const GL8: [(f64, f64); 4] = [
    (0.183_434_642_495_649_8, 0.362_683_783_378_362),
    (0.525_532_409_916_329, 0.313_706_645_877_887_3),
    (0.796_666_477_413_626_7, 0.222_381_034_453_374_5),
    (0.960_289_856_497_536_3, 0.101_228_536_290_376_3),
];

/// Integrate f over [a, b] with 8-point Gauss-Legendre on `n` equal sub-intervals.
pub fn gauss8<F: Fn(f64) -> f64>(f: F, a: f64, b: f64, n: usize) -> f64 {
    let h = (b - a) / n as f64;
    let mut sum = 0.0;
    for k in 0..n {
        let c = a + (k as f64 + 0.5) * h;
        let r = 0.5 * h;
        for &(x, w) in &GL8 {
            sum += w * (f(c - r * x) + f(c + r * x));
        }
    }
    sum * 0.5 * h
}
