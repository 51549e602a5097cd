//! Grid expansion: the jobs a campaign's grid plans (density x angle x realization), each
//! with its identity and seed ([`super::identity`]).

use super::identity::{self, JobIdentity};
use super::job::JobParams;

/// A job as planned: parameters and identity.
#[derive(Debug, Clone, PartialEq)]
pub struct PlannedJob {
    /// Parameters (with `seed` filled in).
    pub params: JobParams,
    /// Canonical encoding, id and seed.
    pub identity: JobIdentity,
}

impl JobParams {
    /// The job of realization `r` of the same grid point, with its identity and seed.
    pub fn with_realization(&self, r: u32) -> PlannedJob {
        let mut params = JobParams {
            realization: r,
            seed: 0,
            ..self.clone()
        };
        let identity = identity::identity(&params);
        params.seed = identity.seed;
        PlannedJob { params, identity }
    }
}

/// The jobs of a grid in grid order: density (slowest), then angle, then realization
/// `0..realizations`. Every job is `template` at its grid point and realization (the
/// template's density, angle, realization and seed are overwritten).
pub fn expand_grid(
    densities_per_um2: &[f64],
    angles_deg: &[f64],
    realizations: u32,
    template: &JobParams,
) -> Vec<PlannedJob> {
    let mut jobs = Vec::new();
    for &rho in densities_per_um2 {
        for &deg in angles_deg {
            let point = JobParams {
                seed_density_per_um2: rho,
                cone_angle_deg: deg,
                ..template.clone()
            };
            for realization in 0..realizations {
                jobs.push(point.with_realization(realization));
            }
        }
    }
    jobs
}
