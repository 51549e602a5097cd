//! The scalar contact laws: Lennard-Jones wall-to-wall force P(r) and its energy V(r), the
//! pseudo-normal force P_m(r) used by friction, and the regularised friction speed law.
//!
//! Sign convention (SPEC 3): P > 0 attracts. The energy obeys dV/dr = P and is shifted so
//! that V(r2) = 0; the force is cut sharply at r2 (a jump of P(r2) = 447 pN, 4.1 % of the
//! peak attraction, for the default parameters; the energy is continuous there). Below
//! `r_min` the force is continued linearly with the slope at `r_min` (energy quadratic), so
//! it stays finite for any wall distance, including negative ones (overlap).

use crate::detmath::PowFixed;
use crate::model::ModelParams;

/// Result of one evaluation of the normal law.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LjEval {
    /// Force P(r), pN (positive attracts).
    pub force: f64,
    /// Energy V(r), aJ, with V(r2) = 0.
    pub energy: f64,
    /// True when r < r_min (linear continuation used): a diagnostic event.
    pub capped: bool,
}

/// The Lennard-Jones law with its cut-off, linear continuation and pseudo-normal force,
/// precomputed from [`ModelParams`]. All lengths are wall distances in um.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LjLaw {
    /// 24 eps / sigma, pN.
    pub k: f64,
    /// sigma, um.
    pub sigma: f64,
    /// Cut-off r2, um.
    pub r2: f64,
    /// Start of the linear continuation r_min, um.
    pub r_min: f64,
    /// Maximum attraction distance r0 = (26/7)^(1/6) sigma, um.
    pub r0: f64,
    /// Inflection distance r1 = 6.5^(1/6) sigma, um.
    pub r1: f64,
    /// Energy shift: the unshifted energy at r2, aJ.
    v_shift: f64,
    /// P(r_min), pN, and P'(r_min), pN/um.
    p_min: f64,
    dp_min: f64,
    /// Unshifted energy at r_min, aJ.
    v_min: f64,
    /// P(r0), P(r1), pN.
    p_r0: f64,
    p_r1: f64,
}

impl LjLaw {
    /// Build from the model parameters.
    pub fn new(p: &ModelParams) -> Self {
        let sigma = p.lj_sigma_um;
        let k = 24.0 * p.lj_eps_over_sigma_pn;
        let mut law = LjLaw {
            k,
            sigma,
            r2: p.cutoff_um,
            r_min: p.lj_r_min_um,
            r0: crate::detmath::pow(26.0f64 / 7.0, 1.0 / 6.0) * sigma,
            r1: crate::detmath::pow(6.5f64, 1.0 / 6.0) * sigma,
            v_shift: 0.0,
            p_min: 0.0,
            dp_min: 0.0,
            v_min: 0.0,
            p_r0: 0.0,
            p_r1: 0.0,
        };
        law.v_shift = law.raw_energy(law.r2);
        law.p_min = law.raw_force(law.r_min);
        law.dp_min = law.raw_slope(law.r_min);
        law.v_min = law.raw_energy(law.r_min);
        law.p_r0 = law.raw_force(law.r0);
        law.p_r1 = law.raw_force(law.r1);
        law
    }

    /// The uncut law (13), pN.
    pub fn raw_force(&self, r: f64) -> f64 {
        let s = self.sigma / r;
        let s2 = s * s;
        let s6 = s2 * s2 * s2;
        let s7 = s6 * s;
        self.k * (s7 - 2.0 * s7 * s6)
    }

    /// dP/dr of the uncut law, pN/um.
    pub fn raw_slope(&self, r: f64) -> f64 {
        let s = self.sigma / r;
        let s2 = s * s;
        let s6 = s2 * s2 * s2;
        let s7 = s6 * s;
        (self.k / r) * (26.0 * s7 * s6 - 7.0 * s7)
    }

    /// Uncut, unshifted energy 4 eps [(sigma/r)^12 - (sigma/r)^6] (dV/dr = P), aJ.
    fn raw_energy(&self, r: f64) -> f64 {
        let s = self.sigma / r;
        let s2 = s * s;
        let s6 = s2 * s2 * s2;
        (self.k * self.sigma / 6.0) * (s6 * s6 - s6)
    }

    /// Force and energy at wall distance r (any finite r). Beyond r2 both are zero; callers
    /// skip r >= r2 before calling, so this is only the definition for completeness.
    #[inline]
    pub fn eval(&self, r: f64) -> LjEval {
        if !(r < self.r2) {
            return LjEval {
                force: 0.0,
                energy: 0.0,
                capped: false,
            };
        }
        if r >= self.r_min {
            LjEval {
                force: self.raw_force(r),
                energy: self.raw_energy(r) - self.v_shift,
                capped: false,
            }
        } else {
            let x = r - self.r_min;
            LjEval {
                force: self.p_min + self.dp_min * x,
                energy: self.v_min - self.v_shift + x * (self.p_min + 0.5 * self.dp_min * x),
                capped: true,
            }
        }
    }

    /// Pseudo-normal force P_m(r) (SPEC 5), pN, >= 0 for every r < r2 with default
    /// parameters: |P| on [r1, r2), 0 from r2 on, and below r1 the straight line through
    /// (r1, P(r1)) and (r0, P(r0)) continued to smaller (also negative) r.
    #[inline]
    pub fn pseudo_normal(&self, r: f64) -> f64 {
        if !(r < self.r2) {
            0.0
        } else if r >= self.r1 {
            self.raw_force(r).abs()
        } else {
            self.p_r1 + (self.p_r0 - self.p_r1) / (self.r0 - self.r1) * (r - self.r1)
        }
    }

    /// Peak attraction P(r0), pN.
    pub fn peak_force(&self) -> f64 {
        self.p_r0
    }

    /// Equilibrium (zero-force) distance 2^(1/6) sigma, um.
    pub fn r_eq(&self) -> f64 {
        crate::detmath::pow(2f64, 1.0 / 6.0) * self.sigma
    }
}

/// Regularised friction speed law (SPEC 5): the friction force on a node is
/// `-mu P_m g(|v_s|) v_s`, where `phi(s) = s g(s)` is the dimensionless magnitude factor
/// `(s / v0)^beta` for `s >= v_reg` and the straight line `(v_reg / v0)^beta s / v_reg`
/// below (continuous at v_reg, zero at rest, finite slope). beta = 0 gives plain Coulomb
/// above v_reg. The power is [`PowFixed`]'s (the same bits on every machine, and the
/// friction loop's cost: docs/determinism.md); building the law builds its table (~20 us),
/// so the contact engine keeps one law per parameter set.
#[derive(Debug, Clone, PartialEq)]
pub struct FrictionLaw {
    /// Friction coefficient mu.
    pub mu: f64,
    /// Rate exponent beta.
    pub beta: f64,
    /// Reference speed v0, um/us.
    pub v0: f64,
    /// Regularisation speed v_reg, um/us.
    pub v_reg: f64,
    /// g on [0, v_reg): (v_reg / v0)^beta / v_reg, us/um.
    g_low: f64,
    /// x^beta.
    power: PowFixed,
    /// n when 1 / beta is the integer n (2..=64) to the last bits of beta (the paper's
    /// beta = 0.1: n = 10), else 0: the backward-Euler solve then runs in u = phi(x),
    /// where x = v0 u^n is a polynomial ([`FrictionLaw::implicit_slip_from`]).
    inverse_power: u32,
}

/// Contacts [`FrictionLaw::implicit_slips_from`] solves together.
pub const SLIP_LANES: usize = 4;

/// One contact's state in [`FrictionLaw::implicit_slips_from`]'s interleaved iteration.
#[derive(Debug, Clone, Copy, Default)]
struct PhiLane {
    /// Its place in the caller's slices.
    slot: usize,
    free: f64,
    a: f64,
    lo: f64,
    hi: f64,
    /// The iterate, u = phi(x).
    u: f64,
    done: bool,
}

/// u^n by squaring, in a fixed order (the same bits everywhere; n >= 1).
#[inline]
fn powi_fixed(u: f64, n: u32) -> f64 {
    let (mut base, mut e, mut acc) = (u, n, 1.0);
    loop {
        if e & 1 == 1 {
            acc *= base;
        }
        e >>= 1;
        if e == 0 {
            return acc;
        }
        base *= base;
    }
}

impl FrictionLaw {
    /// Build from the model parameters.
    pub fn new(p: &ModelParams) -> Self {
        let (beta, v0, v_reg) = (
            p.friction_beta,
            p.friction_v0_um_per_us,
            p.friction_v_reg_um_per_us,
        );
        FrictionLaw {
            mu: p.friction_mu,
            beta,
            v0,
            v_reg,
            g_low: crate::detmath::pow(v_reg / v0, beta) / v_reg,
            power: PowFixed::new(beta),
            inverse_power: Self::integer_inverse(beta),
        }
    }

    /// n if 1 / beta is an integer n in 2..=64 within 1e-12 (so 1 / n is beta to within
    /// a relative 1e-12 / n, below the error of the power table), else 0.
    fn integer_inverse(beta: f64) -> u32 {
        if !(beta > 0.0) {
            return 0;
        }
        let inv = 1.0 / beta;
        let n = inv.round();
        if (2.0..=64.0).contains(&n) && (inv - n).abs() <= 1e-12 * n {
            n as u32
        } else {
            0
        }
    }

    /// Whether this is the law of `p` (the same four parameters, bit for bit).
    pub fn is_for(&self, p: &ModelParams) -> bool {
        [self.mu, self.beta, self.v0, self.v_reg].map(f64::to_bits)
            == [
                p.friction_mu,
                p.friction_beta,
                p.friction_v0_um_per_us,
                p.friction_v_reg_um_per_us,
            ]
            .map(f64::to_bits)
    }

    /// g(s) = phi(s) / s, us/um: multiply by the sliding velocity to get the direction and
    /// the magnitude factor at once (no division by |v_s| near rest).
    #[inline]
    pub fn g(&self, speed: f64) -> f64 {
        if speed < self.v_reg {
            self.g_low
        } else if self.beta == 0.0 {
            1.0 / speed
        } else {
            self.power.eval(speed / self.v0) / speed
        }
    }

    /// The dimensionless magnitude factor phi(s) = |friction| / (mu P_m).
    pub fn phi(&self, speed: f64) -> f64 {
        self.g(speed) * speed
    }

    /// Backward Euler on the law for one contact (model 6, docs/contact.md): the slip speed
    /// x >= 0 at the end of a step whose slip would be `free` (um/us) without friction,
    /// for a contact of mobility w and friction scale c = dt mu P_m, `a` = w c (um/us):
    /// the root of x + a phi(x) = free on [0, free]. The impulse is then
    /// (free - x) / w against the free slip's direction, and the slip keeps its direction.
    ///
    /// With beta = 0 the law is Coulomb's, set-valued at rest, with no regularisation:
    /// x = max(0, free - a), exact stick when the impulse a / w = dt mu P_m can stop the
    /// slip (the Coulomb projection of nonsmooth-contact codes). With beta > 0, phi is the
    /// regularised power law of [`FrictionLaw::g`]: linear below v_reg (solved in closed
    /// form), above it a safeguarded Newton iteration (in u = phi(x) where 1 / beta is an
    /// integer, else in ln x; see [`FrictionLaw::implicit_slip_from`]; the bracket
    /// [v_reg, free] holds the root) to a relative 1e-14 or the round-off of f.
    pub fn implicit_slip(&self, free: f64, a: f64) -> f64 {
        self.implicit_slip_from(free, a, 0.0)
    }

    /// [`FrictionLaw::implicit_slip`] with a first guess for the Newton iteration:
    /// `guess` is the friction ratio phi of a nearby solution (the contact's ratio in the
    /// last sweep or step; ignored unless it lies above phi(v_reg)). The same root to the
    /// iteration's tolerance, in fewer iterations when the guess is close.
    ///
    /// Where 1 / beta is an integer n (the paper's beta = 0.1), the iteration runs in
    /// u = phi(x) = (x / v0)^beta, where the equation is the polynomial
    /// F(u) = v0 u^n + a u - free: increasing and convex on u > 0, so Newton converges from
    /// any start (monotonically once past the root, after at most one step from its left),
    /// with neither a power nor an exponential per iteration. Otherwise it runs in ln x.
    pub fn implicit_slip_from(&self, free: f64, a: f64, guess: f64) -> f64 {
        if !(free > 0.0) {
            return 0.0;
        }
        if self.beta == 0.0 {
            return (free - a).max(0.0);
        }
        let x = free / (1.0 + a * self.g_low);
        if x < self.v_reg {
            return x;
        }
        if self.inverse_power > 0 {
            self.slip_in_phi(free, a, guess)
        } else {
            self.slip_in_log(free, a, guess)
        }
    }

    /// [`FrictionLaw::implicit_slip_from`] of up to [`SLIP_LANES`] independent contacts at
    /// once: `out[i]` is the root for (`free[i]`, `a[i]`, `guess[i]`), bit for bit what the
    /// one-contact call returns (the same operations on each contact, in the same order).
    /// Why: each Newton iteration of the polynomial solve is a chain of dependent
    /// multiplications and a division, so one contact leaves the core mostly waiting;
    /// iterating several contacts in turn overlaps their chains. The slices must have the
    /// same length, at most [`SLIP_LANES`].
    pub fn implicit_slips_from(&self, free: &[f64], a: &[f64], guess: &[f64], out: &mut [f64]) {
        let m = free.len();
        assert!(m <= SLIP_LANES && a.len() == m && guess.len() == m && out.len() == m);
        if self.inverse_power == 0 || self.beta == 0.0 {
            for i in 0..m {
                out[i] = self.implicit_slip_from(free[i], a[i], guess[i]);
            }
            return;
        }
        // The branches of implicit_slip_from before its Newton iteration, per contact; the
        // contacts left iterate together below.
        let mut newton = [PhiLane::default(); SLIP_LANES];
        let mut k = 0;
        for i in 0..m {
            let (f, ai) = (free[i], a[i]);
            if !(f > 0.0) {
                out[i] = 0.0;
                continue;
            }
            let x = f / (1.0 + ai * self.g_low);
            if x < self.v_reg {
                out[i] = x;
                continue;
            }
            newton[k] = self.phi_lane(i, f, ai, guess[i]);
            k += 1;
        }
        let lanes = &mut newton[..k];
        let n = self.inverse_power;
        let mut live = k;
        for _ in 0..100 {
            for l in lanes.iter_mut().filter(|l| !l.done) {
                let u = l.u;
                let un1 = powi_fixed(u, n - 1);
                let f = self.v0 * un1 * u + l.a * u - l.free;
                let df = n as f64 * self.v0 * un1 + l.a;
                let d = f / df;
                let next = (u - d).clamp(l.lo, l.hi);
                if d.abs() <= 1e-8 * u || d.abs() <= 8.0 * f64::EPSILON * l.free / df || next == u {
                    l.u = next;
                    l.done = true;
                    live -= 1;
                } else {
                    l.u = next;
                }
            }
            if live == 0 {
                break;
            }
        }
        for l in lanes.iter() {
            out[l.slot] = self.v0 * powi_fixed(l.u, n);
        }
    }

    /// The start of [`FrictionLaw::slip_in_phi`]'s iteration for contact `slot`: the
    /// bracket [phi(v_reg), hi] and the first iterate.
    #[inline]
    fn phi_lane(&self, slot: usize, free: f64, a: f64, guess: f64) -> PhiLane {
        let lo = self.g_low * self.v_reg; // phi(v_reg)
        // Right of the root: F(free / a) = v0 (free / a)^n > 0 and F(phi(free)) = a phi > 0;
        // the smaller of the two when the guess is not usable.
        // (Not below lo, which it could undercut by an ulp of the power table at
        // free = v_reg: `clamp` needs lo <= hi.)
        let hi = (free / a).min(self.power.eval(free / self.v0)).max(lo);
        let u = if guess > lo && guess < hi { guess } else { hi };
        PhiLane {
            slot,
            free,
            a,
            lo,
            hi,
            u,
            done: false,
        }
    }

    /// The root for 1 / beta = n (see [`FrictionLaw::implicit_slip_from`]), x >= v_reg.
    fn slip_in_phi(&self, free: f64, a: f64, guess: f64) -> f64 {
        let n = self.inverse_power;
        let PhiLane { lo, hi, mut u, .. } = self.phi_lane(0, free, a, guess);
        for _ in 0..100 {
            let un1 = powi_fixed(u, n - 1);
            let f = self.v0 * un1 * u + a * u - free;
            let df = n as f64 * self.v0 * un1 + a;
            let d = f / df;
            let next = (u - d).clamp(lo, hi);
            // Newton's error after this step is about (F'' / 2 F') d^2 <= (n / 2u) d^2
            // (the root of the convex F lies within |d| of u): below 1e-14 u once
            // |d| <= 1e-8 u (n <= 64), so `next` is returned without another evaluation.
            // Or the step is within the round-off of f (a few ulps of `free`).
            if d.abs() <= 1e-8 * u || d.abs() <= 8.0 * f64::EPSILON * free / df || next == u {
                return self.v0 * powi_fixed(next, n);
            }
            u = next;
        }
        self.v0 * powi_fixed(u, n)
    }

    /// The root for any beta in (0, 1), by Newton in y = ln x (x >= v_reg).
    fn slip_in_log(&self, free: f64, a: f64, guess: f64) -> f64 {
        let (lo, hi) = (self.v_reg, free);
        // F(y) = x + a phi(x) - free is increasing and convex in y (a sum of
        // exponentials), so from any start the iteration converges, monotonically after at
        // most one step past the root (in x itself the curve is concave and steep near
        // v_reg, and the iteration crept, ~20 iterations). Start from the guess's slip
        // when it lies in the bracket, else from one fixed-point step x = free - a phi(free).
        let from_guess = if guess > self.g_low * self.v_reg {
            self.v0 * crate::detmath::pow(guess, 1.0 / self.beta)
        } else {
            0.0
        };
        let mut x = if from_guess > lo && from_guess < hi {
            from_guess
        } else {
            (free - a * self.power.eval(free / self.v0)).clamp(lo, hi)
        };
        for _ in 0..100 {
            let pw = self.power.eval(x / self.v0);
            let f = x + a * pw - free;
            let df = x + a * self.beta * pw;
            let d = f / df;
            // exp(-d), by its Taylor series where that is exact to the last bit.
            let e = if d.abs() < 1e-4 {
                1.0 - d * (1.0 - d * (0.5 - d / 6.0))
            } else {
                crate::detmath::exp(-d)
            };
            let next = (x * e).clamp(lo, hi);
            // Converged to 1e-14, or to the round-off of f itself (x + a phi - free
            // cancels to a few ulps of `free`, which may exceed 1e-14 x for a slow slip).
            if d.abs() <= 1e-14 + 8.0 * f64::EPSILON * free / df || next == x {
                return next;
            }
            x = next;
        }
        x
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn law() -> LjLaw {
        LjLaw::new(&ModelParams::default())
    }

    #[test]
    fn characteristic_points_match_spec() {
        let l = law();
        assert!((l.r_eq() - 1.3054e-3).abs() < 1e-7);
        assert!(l.raw_force(l.r_eq()).abs() < 1e-9 * l.k);
        assert!((l.r0 - 1.4473e-3).abs() < 1e-7);
        assert!((l.r1 - 1.5888e-3).abs() < 1e-7);
        // SPEC 3: P(r0) = 10.784 nN (rounded to 1 pN in the spec).
        assert!((l.peak_force() - 10784.0).abs() < 1.0, "{}", l.peak_force());
        // r0 is the maximum: the slope vanishes there.
        assert!(l.raw_slope(l.r0).abs() < 1e-9 * l.k / l.sigma);
    }

    #[test]
    fn energy_is_shifted_and_force_cut_at_r2() {
        let l = law();
        let just_in = l.eval(l.r2 * (1.0 - 1e-12));
        assert!(just_in.energy.abs() < 1e-9, "{}", just_in.energy);
        assert!(just_in.force > 400.0 && just_in.force < 500.0);
        let out = l.eval(l.r2);
        assert_eq!((out.force, out.energy), (0.0, 0.0));
    }

    #[test]
    fn linear_continuation_is_c1_and_finite() {
        let l = law();
        let dr = 1e-9 * l.r_min;
        let a = l.eval(l.r_min);
        let b = l.eval(l.r_min - dr);
        let c = l.eval(l.r_min + dr);
        assert!(!a.capped && b.capped && !c.capped);
        // Energy and force continuous: the jump over dr is what the slope accounts for.
        assert!((a.energy - b.energy - a.force * dr).abs() < 1e-6 * a.force.abs() * dr);
        // Slope continuous: one-sided difference quotients agree (up to P'' dr ~ 1e-8 rel).
        let (left, right) = ((a.force - b.force) / dr, (c.force - a.force) / dr);
        assert!((left - right).abs() < 1e-5 * left.abs(), "{left} {right}");
        // Round-off of the quotient: 1e-16 |P| / dr ~ 1e-8 of P'.
        assert!((left - l.raw_slope(l.r_min)).abs() < 1e-6 * left.abs());
        for r in [0.0, -0.01, -1.0] {
            let e = l.eval(r);
            assert!(e.force.is_finite() && e.energy.is_finite() && e.capped);
            assert!(e.force < 0.0, "repulsive below r_min");
        }
    }

    #[test]
    fn implicit_slip_solves_the_backward_euler_equation() {
        let mut p = ModelParams::default();
        let f = FrictionLaw::new(&p);
        // Every regime: below v_reg (closed form), above (Newton), no friction, huge a.
        for (free, a) in [
            (1e-4, 0.5),
            (2.0, 1.4),
            (0.3, 1.4),
            (5e-3, 1e-3),
            (1.0, 0.0),
            (1.0, 1e6),
        ] {
            let x = f.implicit_slip(free, a);
            assert!((0.0..=free).contains(&x), "{free} {a} -> {x}");
            let resid = x + a * f.phi(x) - free;
            assert!(
                resid.abs() <= 1e-12 * free,
                "{free} {a}: x {x}, residual {resid}"
            );
        }
        // beta = 0: Coulomb's projection, exact stick below the bound.
        p.friction_beta = 0.0;
        let c = FrictionLaw::new(&p);
        assert_eq!(c.implicit_slip(0.7, 1.4), 0.0);
        assert_eq!(c.implicit_slip(2.0, 1.5), 0.5);
    }

    #[test]
    fn the_polynomial_solve_in_phi_agrees_with_the_solve_in_log_x() {
        // beta = 0.1 takes the iteration in u = phi(x) (1 / beta = 10); the same law forced
        // to the general iteration in ln x must give the same root, from any guess.
        let f = FrictionLaw::new(&ModelParams::default());
        assert_eq!(f.inverse_power, 10);
        let general = FrictionLaw {
            inverse_power: 0,
            ..f.clone()
        };
        let mut worst = 0.0f64;
        for i in 0..60 {
            let free = 1e-3 * 1.25f64.powi(i); // 1 mm/s to 0.6 km/s
            for a in [1e-4, 1e-2, 0.1, 0.5, 1.4, 3.0, 30.0] {
                let x = general.implicit_slip(free, a);
                for guess in [0.0, 0.3, 0.6, 0.9, 1.0, 1.1, 2.0, f64::NAN] {
                    let y = f.implicit_slip_from(free, a, guess);
                    let rel = (y - x).abs() / x.max(1e-300);
                    worst = worst.max(rel);
                    assert!(
                        rel <= 1e-12,
                        "free {free}, a {a}, guess {guess}: {y} against {x}"
                    );
                    let resid = y + a * f.phi(y) - free;
                    assert!(resid.abs() <= 1e-12 * free, "{free} {a}: residual {resid}");
                }
            }
        }
        println!("largest relative difference of the two solves: {worst:e}");
        // Other exponents: 1 / beta integer or not.
        for (beta, n) in [
            (0.5, 2),
            (0.25, 4),
            (0.05, 20),
            (0.3, 0),
            (0.07, 0),
            (0.9, 0),
        ] {
            let p = ModelParams {
                friction_beta: beta,
                ..ModelParams::default()
            };
            assert_eq!(FrictionLaw::new(&p).inverse_power, n, "beta {beta}");
        }
    }

    #[test]
    fn friction_factor_is_continuous_and_handles_beta_zero() {
        let mut p = ModelParams::default();
        let f = FrictionLaw::new(&p);
        let below = f.phi(f.v_reg * (1.0 - 1e-12));
        let above = f.phi(f.v_reg);
        assert!((below - above).abs() < 1e-10, "{below} {above}");
        assert_eq!(f.phi(0.0), 0.0);
        assert!((f.phi(1.0) - 1.0).abs() < 1e-15);
        p.friction_beta = 0.0;
        let f0 = FrictionLaw::new(&p);
        assert_eq!(f0.phi(3.0), 1.0);
        assert!((f0.phi(0.5 * f0.v_reg) - 0.5).abs() < 1e-12);
    }

    #[test]
    fn contacts_solved_together_get_the_bits_of_each_solved_alone() {
        // Every mix of branches in one call (no slip, the linear branch below v_reg, the
        // Newton iteration from a good, a bad and no guess), for the paper's beta (the
        // interleaved iteration), a non-integer 1 / beta and Coulomb (one by one inside).
        for beta in [0.1, 0.3, 0.0] {
            let f = FrictionLaw::new(&ModelParams {
                friction_beta: beta,
                ..ModelParams::default()
            });
            let mut cases = Vec::new();
            for i in 0..40 {
                let free = if i % 7 == 0 {
                    0.0
                } else {
                    1e-4 * 1.4f64.powi(i)
                };
                for (j, a) in [1e-4, 0.05, 1.4, 30.0].into_iter().enumerate() {
                    let guess = [0.0, 0.95, 1.3, f64::NAN][(i as usize + j) % 4];
                    cases.push((free, a, guess));
                }
            }
            for m in 1..=SLIP_LANES {
                for chunk in cases.chunks(m) {
                    let free: Vec<f64> = chunk.iter().map(|c| c.0).collect();
                    let a: Vec<f64> = chunk.iter().map(|c| c.1).collect();
                    let guess: Vec<f64> = chunk.iter().map(|c| c.2).collect();
                    let mut out = vec![f64::NAN; chunk.len()];
                    f.implicit_slips_from(&free, &a, &guess, &mut out);
                    for (c, y) in chunk.iter().zip(&out) {
                        let alone = f.implicit_slip_from(c.0, c.1, c.2);
                        assert_eq!(
                            y.to_bits(),
                            alone.to_bits(),
                            "beta {beta}, {c:?}: {y} against {alone}"
                        );
                    }
                }
            }
        }
    }
}
