//! The internal unit system, and the only place where SI numbers are converted.
//!
//! turfsim computes in a scaled system that keeps the model's magnitudes near one:
//!
//! | quantity        | internal unit        | SI value of one internal unit |
//! |-----------------|----------------------|-------------------------------|
//! | length          | um                   | 1e-6 m                        |
//! | time            | us                   | 1e-6 s                        |
//! | mass            | fg                   | 1e-18 kg                      |
//! | force           | pN  (= fg um / us^2) | 1e-12 N                       |
//! | energy          | aJ  (= pN um)        | 1e-18 J                       |
//! | stress          | Pa  (= pN / um^2)    | 1 Pa                          |
//! | velocity        | um/us                | 1 m/s                         |
//! | bending stiff.  | pN um^2              | 1e-24 N m^2                   |
//! | mass per length | fg/um                | 1e-12 kg/m                    |
//! | mass density    | fg/um^3              | 1 kg/m^3 = 1e-3 g/cm^3        |
//! | angular freq.   | rad/us               | 1e6 rad/s                     |
//!
//! Every quantity stored in a scene, a checkpoint or a report is in these units and every
//! column or field that leaves the program names its unit. Conversions go through the
//! functions below so that a factor is written exactly once.

/// Metres per internal length unit (um).
pub const LENGTH_SI: f64 = 1e-6;
/// Seconds per internal time unit (us).
pub const TIME_SI: f64 = 1e-6;
/// Kilograms per internal mass unit (fg).
pub const MASS_SI: f64 = 1e-18;
/// Newtons per internal force unit (pN), derived: fg um / us^2.
pub const FORCE_SI: f64 = MASS_SI * LENGTH_SI / (TIME_SI * TIME_SI);
/// Joules per internal energy unit (aJ), derived: pN um.
pub const ENERGY_SI: f64 = FORCE_SI * LENGTH_SI;
/// Pascals per internal stress unit, derived: pN / um^2.
pub const STRESS_SI: f64 = FORCE_SI / (LENGTH_SI * LENGTH_SI);
/// m/s per internal velocity unit (um/us).
pub const VELOCITY_SI: f64 = LENGTH_SI / TIME_SI;
/// N m^2 per internal bending-stiffness unit (pN um^2).
pub const BENDING_SI: f64 = FORCE_SI * LENGTH_SI * LENGTH_SI;
/// kg/m per internal mass-per-length unit (fg/um).
pub const LINE_MASS_SI: f64 = MASS_SI / LENGTH_SI;
/// kg/m^3 per internal mass-density unit (fg/um^3).
pub const DENSITY_SI: f64 = MASS_SI / (LENGTH_SI * LENGTH_SI * LENGTH_SI);

/// Length: metres to um.
pub fn length_from_si(m: f64) -> f64 {
    m / LENGTH_SI
}
/// Length: um to metres.
pub fn length_to_si(um: f64) -> f64 {
    um * LENGTH_SI
}
/// Length: nanometres to um.
pub fn length_from_nm(nm: f64) -> f64 {
    length_from_si(nm * 1e-9)
}
/// Time: seconds to us.
pub fn time_from_si(s: f64) -> f64 {
    s / TIME_SI
}
/// Time: us to seconds.
pub fn time_to_si(us: f64) -> f64 {
    us * TIME_SI
}
/// Time: picoseconds to us.
pub fn time_from_ps(ps: f64) -> f64 {
    time_from_si(ps * 1e-12)
}
/// Force: newtons to pN.
pub fn force_from_si(n: f64) -> f64 {
    n / FORCE_SI
}
/// Force: pN to newtons.
pub fn force_to_si(pn: f64) -> f64 {
    pn * FORCE_SI
}
/// Energy: pN um (aJ) to joules.
pub fn energy_to_si(aj: f64) -> f64 {
    aj * ENERGY_SI
}
/// Stress: internal (Pa) to megapascals.
pub fn stress_to_mpa(pa: f64) -> f64 {
    pa * STRESS_SI * 1e-6
}
/// Velocity: m/s to um/us.
pub fn velocity_from_si(mps: f64) -> f64 {
    mps / VELOCITY_SI
}
/// Bending stiffness: N m^2 to pN um^2.
pub fn bending_from_si(nm2: f64) -> f64 {
    nm2 / BENDING_SI
}
/// Mass per length: kg/m to fg/um.
pub fn line_mass_from_si(kg_per_m: f64) -> f64 {
    kg_per_m / LINE_MASS_SI
}
/// Mass density: fg/um^3 to g/cm^3.
pub fn density_to_g_per_cm3(fg_per_um3: f64) -> f64 {
    fg_per_um3 * DENSITY_SI * 1e-3
}
/// Angular frequency: rad/us to rad/s.
pub fn frequency_to_si(rad_per_us: f64) -> f64 {
    rad_per_us / TIME_SI
}

#[cfg(test)]
mod tests {
    use super::*;

    fn close(a: f64, b: f64) -> bool {
        (a - b).abs() <= 1e-12 * a.abs().max(b.abs())
    }

    #[test]
    fn derived_units_are_the_documented_ones() {
        assert!(close(FORCE_SI, 1e-12), "force unit is pN");
        assert!(close(ENERGY_SI, 1e-18), "energy unit is aJ");
        assert!(close(STRESS_SI, 1.0), "stress unit is Pa");
        assert!(close(VELOCITY_SI, 1.0), "velocity unit is m/s");
        assert!(close(BENDING_SI, 1e-24));
        assert!(close(LINE_MASS_SI, 1e-12));
        assert!(close(DENSITY_SI, 1.0));
    }

    #[test]
    fn paper_parameters_convert_to_the_spec_values() {
        // SPEC section 2: B = 1650 pN um^2, rho = 0.186 fg/um, eps/sigma = 4500 pN,
        // sigma = 1.163e-3 um, dt = 2e-6 us, punch 3 m/s = 3 um/us.
        assert!(close(bending_from_si(1.65e-21), 1650.0));
        assert!(close(line_mass_from_si(1.86e-13), 0.186));
        assert!(close(force_from_si(4.5e-9), 4500.0));
        assert!(close(length_from_nm(1.163), 1.163e-3));
        assert!(close(time_from_si(2e-12), 2e-6));
        assert!(close(time_from_ps(2.0), 2e-6));
        assert!(close(velocity_from_si(3.0), 3.0));
    }

    #[test]
    fn round_trips() {
        for x in [1e-9, 0.37, 12.5, 4.2e7] {
            assert!(close(length_to_si(length_from_si(x)), x));
            assert!(close(time_to_si(time_from_si(x)), x));
            assert!(close(force_to_si(force_from_si(x)), x));
        }
        // 1 fg/um^3 = 1 kg/m^3 = 1e-3 g/cm^3.
        assert!(close(density_to_g_per_cm3(1.0), 1e-3));
        // 3.3e6 rad/s (SPEC's first bending frequency of a 10 um tube) is 3.3 rad/us.
        assert!(close(frequency_to_si(3.3), 3.3e6));
        assert!(close(energy_to_si(1.0), 1e-18));
        assert!(close(stress_to_mpa(1e6), 1.0));
    }
}
