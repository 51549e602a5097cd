//! What the file layout ([`super::layout`]) and the content hash ([`super::hash`]) agree
//! on: the series columns of a [`Sample`] in their one order, the boundary-condition codes,
//! and (from [`crate::model::ModelParams::fields`]) the model parameters as `(key, value)`
//! pairs. Changing anything here changes the
//! files and the hashes (see `docs/files.md`).

use crate::model::EndBc;
use crate::sim::{IntervalSums, Sample};

/// The series columns, listed once: each [`Sample`] field with its dataset name and unit,
/// in file (and hashing) order. Defines [`N_SERIES`], [`SERIES_COLUMNS`],
/// [`SAMPLE_FIELDS`], [`sample_to_row`] and [`row_to_sample`]; the destructuring in
/// `sample_to_row` makes the compiler refuse a list that misses a field.
macro_rules! series_columns {
    ($($field:ident => ($name:literal, $unit:literal)),* $(,)?) => {
        /// Number of series columns (fields of [`Sample`]).
        pub(super) const N_SERIES: usize = [$($name),*].len();

        /// Series columns: dataset name and units, in [`Sample`] field order. Columns
        /// named `*_mean` are interval means (see [`Sample`]); the others are
        /// instantaneous.
        pub(super) const SERIES_COLUMNS: [(&str, &str); N_SERIES] = [$(($name, $unit)),*];

        /// Names of the [`Sample`] fields in hashing and storage order.
        pub(super) const SAMPLE_FIELDS: [&str; N_SERIES] = [$(stringify!($field)),*];

        /// A sample's columns in file order (also the order the content hash uses).
        pub(super) fn sample_to_row(s: &Sample) -> [f64; N_SERIES] {
            let Sample { $($field),* } = *s;
            [$($field),*]
        }

        /// The sample of a row of columns in file order.
        pub(super) fn row_to_sample(r: [f64; N_SERIES]) -> Sample {
            let [$($field),*] = r;
            Sample { $($field),* }
        }
    };
}

series_columns!(
    time => ("time_us", "us"),
    bending_energy => ("bending_energy_aJ", "aJ"),
    lj_energy => ("lj_energy_aJ", "aJ"),
    kinetic_energy => ("kinetic_energy_aJ", "aJ"),
    punch_z => ("punch_z_um", "um"),
    punch_force => ("punch_force_pN", "pN"),
    strain => ("strain", "1"),
    stress => ("stress_Pa", "Pa"),
    constraint_residual => ("constraint_residual", "1"),
    support_force => ("support_force_pN", "pN"),
    bending_energy_mean => ("bending_energy_mean_aJ", "aJ"),
    lj_energy_mean => ("lj_energy_mean_aJ", "aJ"),
    kinetic_energy_mean => ("kinetic_energy_mean_aJ", "aJ"),
    punch_force_mean => ("punch_force_mean_pN", "pN"),
    support_force_mean => ("support_force_mean_pN", "pN"),
    strain_mean => ("strain_mean", "1"),
    stress_mean => ("stress_mean_Pa", "Pa"),
    stuck_ends => ("stuck_ends", "count"),
    punch_attachments => ("punch_attachments", "count"),
    punch_detachments => ("punch_detachments", "count"),
);

/// The sums of an [`IntervalSums`] after its step count, listed once: each field with its
/// attribute name in the file's `interval` group, in file (and hashing) order. Defines
/// [`INTERVAL_SUMS`], [`interval_to_row`] and [`row_to_interval`].
macro_rules! interval_sums {
    ($($field:ident => $name:literal),* $(,)?) => {
        /// Attribute names of the sums, in file and hashing order.
        pub(super) const INTERVAL_SUMS: [&str; [$($name),*].len()] = [$($name),*];

        /// The step count and the sums in file order.
        pub(super) fn interval_to_row(i: &IntervalSums) -> (u64, [f64; INTERVAL_SUMS.len()]) {
            let IntervalSums { steps, $($field),* } = *i;
            (steps, [$($field),*])
        }

        /// The interval sums of a step count and the sums in file order.
        pub(super) fn row_to_interval(steps: u64, r: [f64; INTERVAL_SUMS.len()]) -> IntervalSums {
            let [$($field),*] = r;
            IntervalSums { steps, $($field),* }
        }
    };
}

interval_sums!(
    bending_energy => "bending_energy_sum_aJ",
    lj_energy => "lj_energy_sum_aJ",
    kinetic_energy => "kinetic_energy_sum_aJ",
    punch_force => "punch_force_sum_pN",
    support_force => "support_force_sum_pN",
    strain => "strain_sum",
    max_residual => "max_residual",
);

/// Description of the boundary-condition codes, stored with `base_bc` and `top_bc`.
pub(super) const BC_CODES: &str = "0 = free, 1 = clamped (position and tangent fixed), 2 = held (position prescribed), 3 = stuck (x, y fixed, z free)";

/// Integer code of a boundary condition in files and hashes: 0 free, 1 clamped, 2 held,
/// 3 stuck.
pub(super) fn bc_code(bc: EndBc) -> u8 {
    match bc {
        EndBc::Free => 0,
        EndBc::Clamped => 1,
        EndBc::Held => 2,
        EndBc::Stuck => 3,
    }
}

/// Inverse of [`bc_code`].
pub(super) fn bc_from_code(c: u8) -> Option<EndBc> {
    match c {
        0 => Some(EndBc::Free),
        1 => Some(EndBc::Clamped),
        2 => Some(EndBc::Held),
        3 => Some(EndBc::Stuck),
        _ => None,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn bc_codes_round_trip() {
        for bc in [EndBc::Free, EndBc::Clamped, EndBc::Held, EndBc::Stuck] {
            assert_eq!(bc_from_code(bc_code(bc)), Some(bc));
        }
        assert_eq!(bc_from_code(4), None);
    }
}
