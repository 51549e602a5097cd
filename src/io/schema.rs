//! What the file layout ([`super::layout`]) and the content hash ([`super::hash`]) agree
//! on: the series columns of a [`Sample`] in their one order, the boundary-condition codes,
//! and (from [`crate::model::ModelParams::fields`]) the model parameters as `(key, value)`
//! pairs. Changing anything here changes the
//! files and the hashes (see `docs/files.md`).

use crate::model::EndBc;
use crate::sim::Sample;

/// Number of series columns (fields of [`Sample`]).
pub(super) const N_SERIES: usize = 20;

/// Series columns: dataset name and units, in [`Sample`] field order. Columns named
/// `*_mean` are interval means (see [`Sample`]); the others are instantaneous.
pub(super) const SERIES_COLUMNS: [(&str, &str); N_SERIES] = [
    ("time_us", "us"),
    ("bending_energy_aJ", "aJ"),
    ("lj_energy_aJ", "aJ"),
    ("kinetic_energy_aJ", "aJ"),
    ("punch_z_um", "um"),
    ("punch_force_pN", "pN"),
    ("strain", "1"),
    ("stress_Pa", "Pa"),
    ("constraint_residual", "1"),
    ("support_force_pN", "pN"),
    ("bending_energy_mean_aJ", "aJ"),
    ("lj_energy_mean_aJ", "aJ"),
    ("kinetic_energy_mean_aJ", "aJ"),
    ("punch_force_mean_pN", "pN"),
    ("support_force_mean_pN", "pN"),
    ("strain_mean", "1"),
    ("stress_mean_Pa", "Pa"),
    ("stuck_ends", "count"),
    ("punch_attachments", "count"),
    ("punch_detachments", "count"),
];

/// Description of the boundary-condition codes, stored with `base_bc` and `top_bc`.
pub(super) const BC_CODES: &str = "0 = free, 1 = clamped (position and tangent fixed), 2 = held (position prescribed), 3 = stuck (x, y fixed, z free)";

/// A sample's columns in file order (also the order the content hash uses).
pub(super) fn sample_to_row(s: &Sample) -> [f64; N_SERIES] {
    let Sample {
        time,
        bending_energy,
        lj_energy,
        kinetic_energy,
        punch_z,
        punch_force,
        strain,
        stress,
        constraint_residual,
        support_force,
        bending_energy_mean,
        lj_energy_mean,
        kinetic_energy_mean,
        punch_force_mean,
        support_force_mean,
        strain_mean,
        stress_mean,
        stuck_ends,
        punch_attachments,
        punch_detachments,
    } = *s;
    [
        time,
        bending_energy,
        lj_energy,
        kinetic_energy,
        punch_z,
        punch_force,
        strain,
        stress,
        constraint_residual,
        support_force,
        bending_energy_mean,
        lj_energy_mean,
        kinetic_energy_mean,
        punch_force_mean,
        support_force_mean,
        strain_mean,
        stress_mean,
        stuck_ends,
        punch_attachments,
        punch_detachments,
    ]
}

pub(super) fn row_to_sample(r: [f64; N_SERIES]) -> Sample {
    Sample {
        time: r[0],
        bending_energy: r[1],
        lj_energy: r[2],
        kinetic_energy: r[3],
        punch_z: r[4],
        punch_force: r[5],
        strain: r[6],
        stress: r[7],
        constraint_residual: r[8],
        support_force: r[9],
        bending_energy_mean: r[10],
        lj_energy_mean: r[11],
        kinetic_energy_mean: r[12],
        punch_force_mean: r[13],
        support_force_mean: r[14],
        strain_mean: r[15],
        stress_mean: r[16],
        stuck_ends: r[17],
        punch_attachments: r[18],
        punch_detachments: r[19],
    }
}

/// Names of the [`Sample`] fields in hashing and storage order.
pub(super) const SAMPLE_FIELDS: [&str; N_SERIES] = [
    "time",
    "bending_energy",
    "lj_energy",
    "kinetic_energy",
    "punch_z",
    "punch_force",
    "strain",
    "stress",
    "constraint_residual",
    "support_force",
    "bending_energy_mean",
    "lj_energy_mean",
    "kinetic_energy_mean",
    "punch_force_mean",
    "support_force_mean",
    "strain_mean",
    "stress_mean",
    "stuck_ends",
    "punch_attachments",
    "punch_detachments",
];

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
