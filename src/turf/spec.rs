//! What a virtual turf is generated from ([`TurfSpec`]), its validation, and the errors of
//! the generator ([`TurfError`]).
//!
//! Every field name carries its unit. Unknown keys are rejected by serde; [`TurfSpec::validate`]
//! rejects non-physical or infeasible values with a message that names the field.

use serde::{Deserialize, Serialize};

use super::walk::WalkAngles;
use crate::integrate::StepError;
use crate::model::ParamError;

/// Random sequential adsorption of disks jams at this coverage (fraction of the area covered
/// by disks of diameter = the minimum spacing). Beyond it a spacing can never be met.
pub const RSA_JAMMING_COVERAGE: f64 = 0.547;

/// Direction of the clamped base tangent r'(0) (the spline's start condition).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "snake_case")]
pub enum BaseTangent {
    /// Along the first random-walk step (the default): the first span is nearly straight,
    /// and the unrelaxed curvature matches the paper's Table 1 best (docs/turf.md: vertical
    /// adds 5-10 % to K).
    #[default]
    FirstStep,
    /// Vertical (+z): tubes leave the substrate perpendicular to it; all bases are parallel,
    /// so bases spaced by the minimum seed spacing never touch near z = 0.
    Vertical,
}

fn default_walk_step() -> f64 {
    1.0
}
fn default_elements() -> usize {
    100
}
fn default_element_length() -> f64 {
    0.1
}
fn default_min_spacing() -> f64 {
    0.025
}
fn default_strict_redraws() -> u32 {
    100
}
fn default_max_redraws() -> u32 {
    2000
}

/// Input of the turf generator (paper section 3 as read by SPEC section 6).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TurfSpec {
    /// Number of tubes N in the periodic cell.
    pub n_tubes: usize,
    /// Seed density rho_S, tubes per um^2. The cell is square, Lx = Ly = sqrt(N / rho_S).
    pub seed_density_per_um2: f64,
    /// Limiting cone angle alpha, rad, in (0, pi]: every walk step makes an angle of at most
    /// alpha / 2 with the vertical.
    pub cone_angle_rad: f64,
    /// Random-walk step w (3D length of each step between control points), um. Default 1.0
    /// (SPEC 6: the paper's fits (18) only make sense with w = 1 um).
    #[serde(default = "default_walk_step")]
    pub walk_step_um: f64,
    /// Elements per tube (default 100).
    #[serde(default = "default_elements")]
    pub elements_per_tube: usize,
    /// Arc length of every element, um (default 0.1, so tubes are 10 um long).
    #[serde(default = "default_element_length")]
    pub element_length_um: f64,
    /// Minimum distance between two seeds (periodic minimum image), um. Default 0.025
    /// (SPEC 6; the paper's 0.2 um is infeasible at its own densities).
    #[serde(default = "default_min_spacing")]
    pub min_seed_spacing_um: f64,
    /// Direction of the clamped base tangent (default: first step direction).
    #[serde(default)]
    pub base_tangent: BaseTangent,
    /// How the walk's polar angle is drawn (default: uniform phi, eq. 16 as written).
    #[serde(default)]
    pub walk_angles: WalkAngles,
    /// Walk redraws per tube that rely on rejection alone; after them every failed attempt
    /// is first offered to the local repair push (see [`mod@crate::turf::generate`]; default 100).
    #[serde(default = "default_strict_redraws")]
    pub strict_redraws_per_tube: u32,
    /// Total budget of walk redraws per tube before the generator gives up with
    /// [`TurfError::OverlapUnresolved`] (default 2000).
    #[serde(default = "default_max_redraws")]
    pub max_redraws_per_tube: u32,
    /// Random seed (64 bits; in campaigns derived from the job's content hash).
    pub seed: u64,
}

impl TurfSpec {
    /// A spec with the defaults of SPEC 6 for the given N, rho_S (1/um^2), alpha (rad), seed.
    pub fn new(n_tubes: usize, seed_density_per_um2: f64, cone_angle_rad: f64, seed: u64) -> Self {
        TurfSpec {
            n_tubes,
            seed_density_per_um2,
            cone_angle_rad,
            walk_step_um: default_walk_step(),
            elements_per_tube: default_elements(),
            element_length_um: default_element_length(),
            min_seed_spacing_um: default_min_spacing(),
            base_tangent: BaseTangent::default(),
            walk_angles: WalkAngles::default(),
            strict_redraws_per_tube: default_strict_redraws(),
            max_redraws_per_tube: default_max_redraws(),
            seed,
        }
    }

    /// Side of the square periodic cell, sqrt(N / rho_S), um.
    pub fn cell_side_um(&self) -> f64 {
        (self.n_tubes as f64 / self.seed_density_per_um2).sqrt()
    }

    /// Tube arc length, elements_per_tube x element_length_um, um.
    pub fn tube_length_um(&self) -> f64 {
        self.elements_per_tube as f64 * self.element_length_um
    }

    /// Fraction of the cell covered by disks of diameter min_seed_spacing_um around the
    /// seeds: N pi (s / 2)^2 / A = rho_S pi s^2 / 4.
    pub fn seed_coverage(&self) -> f64 {
        self.seed_density_per_um2 * std::f64::consts::PI * self.min_seed_spacing_um.powi(2) / 4.0
    }

    /// Reject non-physical or infeasible values, naming the field.
    pub fn validate(&self) -> Result<(), TurfError> {
        let bad = |field: &'static str, value: f64, why: &'static str| {
            Err(TurfError::InvalidSpec { field, value, why })
        };
        if self.n_tubes == 0 {
            return bad("n_tubes", 0.0, "at least one tube is needed");
        }
        if !(self.seed_density_per_um2.is_finite() && self.seed_density_per_um2 > 0.0) {
            return bad(
                "seed_density_per_um2",
                self.seed_density_per_um2,
                "must be a finite number > 0 (tubes per um^2)",
            );
        }
        let a = self.cone_angle_rad;
        if !(a.is_finite() && a > 0.0 && a <= std::f64::consts::PI) {
            return bad("cone_angle_rad", a, "must lie in (0, pi] (rad)");
        }
        if !(self.walk_step_um.is_finite() && self.walk_step_um > 0.0) {
            return bad(
                "walk_step_um",
                self.walk_step_um,
                "must be a finite number > 0 (um)",
            );
        }
        if self.elements_per_tube == 0 {
            return bad("elements_per_tube", 0.0, "at least one element is needed");
        }
        if !(self.element_length_um.is_finite() && self.element_length_um > 0.0) {
            return bad(
                "element_length_um",
                self.element_length_um,
                "must be a finite number > 0 (um)",
            );
        }
        if !(self.min_seed_spacing_um.is_finite() && self.min_seed_spacing_um >= 0.0) {
            return bad(
                "min_seed_spacing_um",
                self.min_seed_spacing_um,
                "must be a finite number >= 0 (um)",
            );
        }
        if self.max_redraws_per_tube == 0 {
            return bad("max_redraws_per_tube", 0.0, "must be at least 1");
        }
        let coverage = self.seed_coverage();
        if coverage >= RSA_JAMMING_COVERAGE {
            return Err(TurfError::InfeasibleSpacing {
                spacing_um: self.min_seed_spacing_um,
                density_per_um2: self.seed_density_per_um2,
                coverage,
                max_density_per_um2: RSA_JAMMING_COVERAGE * 4.0
                    / (std::f64::consts::PI * self.min_seed_spacing_um.powi(2)),
            });
        }
        Ok(())
    }
}

/// Why a turf could not be generated.
#[derive(Debug, PartialEq, thiserror::Error)]
pub enum TurfError {
    /// A field of the spec is out of range.
    #[error("turf spec field `{field}` = {value} is invalid: {why}")]
    InvalidSpec {
        /// Field name.
        field: &'static str,
        /// Offending value (counts as f64).
        value: f64,
        /// What is required.
        why: &'static str,
    },
    /// The minimum seed spacing cannot be met at this density.
    #[error(
        "min_seed_spacing_um = {spacing_um} is infeasible at seed_density_per_um2 = {density_per_um2}: coverage rho_S pi s^2 / 4 = {coverage:.3} reaches the random-sequential-adsorption jamming limit 0.547 (at this spacing at most ~{max_density_per_um2:.1} seeds/um^2 can be placed)"
    )]
    InfeasibleSpacing {
        /// Spacing asked for, um.
        spacing_um: f64,
        /// Density asked for, 1/um^2.
        density_per_um2: f64,
        /// Coverage it implies.
        coverage: f64,
        /// Largest density placeable at this spacing (jamming), 1/um^2.
        max_density_per_um2: f64,
    },
    /// Random sequential adsorption ran out of attempts (coverage close to jamming).
    #[error(
        "seed placement gave up after {attempts} attempts with {placed} of {wanted} seeds placed at min_seed_spacing_um = {spacing_um}: reduce the spacing or the density"
    )]
    SeedPlacementFailed {
        /// Seeds placed.
        placed: usize,
        /// Seeds wanted.
        wanted: usize,
        /// Attempts made.
        attempts: u64,
        /// Spacing, um.
        spacing_um: f64,
    },
    /// The minimum seed spacing is below the contact clearance: the bases would overlap.
    #[error(
        "min_seed_spacing_um = {spacing_um} is below the tube clearance D + r_eq = {clearance_um:.5} um: tube bases would start inside each other"
    )]
    SpacingBelowClearance {
        /// Spacing, um.
        spacing_um: f64,
        /// Clearance, um.
        clearance_um: f64,
    },
    /// A tube could not be grown without coming closer than the clearance to another tube.
    #[error(
        "tube {tube} could not be grown without overlap within max_redraws_per_tube = {redraws} walk redraws (closest approach {closest_um:.5} um < clearance {clearance_um:.5} um); lower the density or raise the budget"
    )]
    OverlapUnresolved {
        /// Tube index.
        tube: usize,
        /// Redraws used.
        redraws: u32,
        /// Closest centre-line distance of the last attempt, um.
        closest_um: f64,
        /// Required centre-line clearance D + r_eq, um.
        clearance_um: f64,
    },
    /// The periodic cell is narrower than the contact's search needs.
    #[error(
        "the periodic cell sqrt(n_tubes / seed_density_per_um2) = {side_um:.4} um is narrower than the {min_side_um:.4} um the contact code needs (contact::min_cell_side_um: one periodic image of a segment in range): use at least {} tubes at this density", needed_tubes(*n_tubes, *side_um, *min_side_um)
    )]
    CellTooSmall {
        /// Tubes asked for.
        n_tubes: usize,
        /// Cell side, um.
        side_um: f64,
        /// Smallest allowed side, um.
        min_side_um: f64,
    },
    /// The final check of the generated turf with the contact's own neighbour search found
    /// a node-to-chord pair closer than the generator guarantees (an internal error: the
    /// generator and the contact disagree).
    #[error(
        "generated turf fails its final clearance check: a node of tube {node_tube} is {wall_um:.6} um from a chord of tube {seg_tube} (wall distance), below the guaranteed {min_wall_um:.6} um"
    )]
    ClearanceCheckFailed {
        /// Tube of the node.
        node_tube: usize,
        /// Tube of the chord.
        seg_tube: usize,
        /// Wall distance found, um.
        wall_um: f64,
        /// Guaranteed minimum, um.
        min_wall_um: f64,
    },
    /// The inextensibility projection of a generated tube failed.
    #[error(
        "projection of generated tube {tube} onto the inextensibility constraints failed: {source}"
    )]
    Projection {
        /// Tube index.
        tube: usize,
        /// The projection error.
        source: StepError,
    },
    /// The model parameters are invalid.
    #[error(transparent)]
    Params(#[from] ParamError),
}

/// Tubes a cell of `min_side_um` needs at the density at which `n_tubes` made a cell of
/// `side_um` (for the message of [`TurfError::CellTooSmall`]).
fn needed_tubes(n_tubes: usize, side_um: f64, min_side_um: f64) -> u64 {
    (n_tubes as f64 * (min_side_um / side_um).powi(2)).ceil() as u64
}
