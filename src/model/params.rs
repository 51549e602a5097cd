//! Model parameters (paper Table B.1 with the corrections of SPEC section 3), in internal
//! units (see [`crate::model::units`]).
//!
//! The TOML form uses exactly the field names below; every name carries its unit. Unknown
//! keys are rejected by the parser, and [`ModelParams::validate`] rejects non-physical values
//! (NaN, infinite, zero or negative where a positive number is required) with a message
//! that names the key.

use serde::{Deserialize, Serialize};

use super::fields::{Scalar, flatten};

/// Why a parameter set was refused.
#[derive(Debug, thiserror::Error, PartialEq)]
pub enum ParamError {
    /// A value that must be finite and strictly positive is not.
    #[error("parameter `{key}` = {value} must be a finite number > 0 ({unit})")]
    NotPositive {
        /// TOML key.
        key: &'static str,
        /// Offending value.
        value: f64,
        /// Unit of the key.
        unit: &'static str,
    },
    /// A value that must be finite and non-negative is not.
    #[error("parameter `{key}` = {value} must be a finite number >= 0 ({unit})")]
    Negative {
        /// TOML key.
        key: &'static str,
        /// Offending value.
        value: f64,
        /// Unit of the key.
        unit: &'static str,
    },
    /// A value outside its admissible range.
    #[error("parameter `{key}` = {value} is out of range: {why}")]
    OutOfRange {
        /// TOML key.
        key: &'static str,
        /// Offending value.
        value: f64,
        /// What the range is.
        why: &'static str,
    },
    /// The TOML text could not be parsed (syntax, unknown key, wrong type).
    #[error("{0}")]
    Parse(String),
}

/// Physical and numerical parameters of the CNT model. Defaults are the paper's values.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ModelParams {
    /// Outer tube diameter D, um (20 nm). Wall distance = centre distance - D.
    pub outer_diameter_um: f64,
    /// Bending stiffness B, pN um^2 (1.65e-21 N m^2).
    pub bending_stiffness_pn_um2: f64,
    /// Mass per unit length rho, fg/um (1.86e-13 kg/m).
    pub mass_per_length_fg_per_um: f64,
    /// Lennard-Jones force scale eps/sigma, pN (4.5 nN).
    pub lj_eps_over_sigma_pn: f64,
    /// Lennard-Jones length sigma, um (1.163 nm).
    pub lj_sigma_um: f64,
    /// Cut-off wall distance r2 for LJ force, pseudo-normal force and contact counting, um.
    pub cutoff_um: f64,
    /// Below this wall distance the LJ force is continued linearly (and the event counted), um.
    pub lj_r_min_um: f64,
    /// Coulomb friction coefficient mu.
    pub friction_mu: f64,
    /// Friction rate exponent beta (paper: 0.1). Zero gives rate-independent Coulomb.
    pub friction_beta: f64,
    /// Friction reference speed v0, um/us (= m/s).
    pub friction_v0_um_per_us: f64,
    /// Below this sliding speed the friction law is linear in speed (regularisation), um/us.
    pub friction_v_reg_um_per_us: f64,
    /// Mass-proportional damping rate a (force -a m v), 1/us. Default 2 * 0.05 * 331 rad/us:
    /// damping ratio 0.05 at the first clamped-free bending frequency of a 1 um segment
    /// (the random-walk step), see docs/model.md.
    pub damping_rate_per_us: f64,
    /// Time step, us (paper: 2e-12 s).
    pub time_step_us: f64,
    /// The relaxation's warm-up, us: while the scene's time is below it, a relaxation step
    /// is `relax_warmup_substeps` steps of `time_step_us / relax_warmup_substeps` (model 6;
    /// docs/model.md "The relaxation's warm-up": generated tubes release their bending
    /// energy in the first nanoseconds, and at 2 ps 3 of 230 paper turfs heated up on the
    /// stiff branch of the contact law and failed). 0 = none.
    pub relax_warmup_us: f64,
    /// Substeps of a relaxation step during the warm-up (1 = none).
    pub relax_warmup_substeps: u64,
    /// Constraint tolerance: max |integral P^m (r'.r' - 1) ds| / element length.
    pub constraint_tol: f64,
    /// Punch speed, um/us (= m/s).
    pub punch_speed_um_per_us: f64,
    /// Steps between refactorisations of each tube's projection matrix (1 = every step;
    /// see `integrate::leapfrog::advance_tube`). A numerical setting: the converged states
    /// differ only within `constraint_tol`. Checkpoints of a campaign fall on multiples of it.
    pub jacobian_refresh_steps: u64,
    /// How a free tube end that reaches the punch sticks to it (SPEC 4): `lateral` (the
    /// paper: no slip in x, y; z under the LJ wall law, so it can detach and stick again)
    /// or `rigid` (x, y and z held at the punch, the rule of model 3, kept for comparison).
    pub punch_stick: PunchStick,
    /// Lumped mass of each tube's top node as a multiple of its HRZ value (half an interior
    /// node's), dimensionless. The top node alone meets the punch; at 1 its contact with a
    /// wall on the LJ linear branch has omega dt = 2.77 at 2 ps (beyond the leapfrog's 2),
    /// at 2 (an interior node's mass) 1.96. Measured in docs/compression.md.
    pub top_mass_factor: f64,
    /// Limit each contact's friction so that one step removes at most half of the pair's
    /// relative sliding velocity and never reverses it: mu P_m g(|v_s|) is capped at
    /// m_eff / (2 dt), with m_eff the pair's reduced (interior-node) mass. Off (model 4):
    /// at 2 ps the friction impulse of one step (mu P_m dt / m ~ 1.5 m/s) overshoots the
    /// regularisation speed (1 mm/s) by three orders, so contacts never stick; they chatter,
    /// sliding at ~2.6 m/s in a turf at rest (docs/compression.md). The cap tends to
    /// infinity as dt -> 0, so it converges to the same law; but at 2 ps it also binds on
    /// contacts that really slide slower than ~3 m/s, replacing Coulomb's mu P_m by the
    /// viscous m_eff |v_s| / (2 dt): an experiment, not a fix (a Coulomb projection of the
    /// predicted sliding velocity would be one). Left out of job identities and files when
    /// off.
    #[serde(skip_serializing_if = "std::ops::Not::not")]
    pub friction_stick_limit: bool,
    /// How friction enters the step (docs/contact.md): `implicit` (models 6 and 7: each
    /// contact's friction impulse solved by backward Euler on the law at its end-of-step
    /// slip, after the inextensibility projection, warm-started from the last step; model
    /// 7 solves it with the constraints in projected passes) or `explicit` (the
    /// force from the lagged half-step velocity, models 1-5, kept for comparison; only
    /// `explicit` reads `friction_stick_limit`).
    pub friction_scheme: FrictionScheme,
    /// Most coloured Gauss-Seidel sweeps over the contacts in each pass of the implicit
    /// friction (a numerical setting of `friction_scheme = "implicit"`; docs/contact.md):
    /// the sweeps stop earlier once no contact's correction changes its slip by more than
    /// `friction_tol_um_per_us`. Model 7: 1 (one sweep a pass, then the projection); model
    /// 6's friction was 4 sweeps and no projected pass.
    pub friction_sweeps: u64,
    /// Tolerance of the implicit friction's sweeps, um/us (= m/s): the largest change of a
    /// contact's slip speed in the last sweep. Default 1e-4 (a tenth of v_reg).
    pub friction_tol_um_per_us: f64,
    /// Passes of the implicit friction that end on the constraints (docs/contact.md,
    /// "Ending the step on the constraints"): up to N passes, each the sweeps (up to
    /// `friction_sweeps`) from the current velocities, the impulses applied and the
    /// inextensibility projection, so that the step ends on friction and constraints
    /// solved together (fewer passes when one's sweeps change no contact's slip by more
    /// than `friction_tol_um_per_us`). Model 7: 16, which holds the contacts of a paper
    /// turf under compression at a median 0.73 / 0.54 / 0.50 mm/s at 2 / 1 / 0.5 ps
    /// (below v_reg). 0 is model 6's friction (the sweeps' impulses applied once, without
    /// a projection after them: the next step's projection reflects the part the
    /// constraints resist, and the friction of a paper turf's contacts reverses every ~9
    /// steps), kept for comparison with `friction_sweeps = 4`. Files and ledgers written
    /// before model 7 leave the key out when it is 0 ([`ModelParams::ABSENT_BEFORE_MODEL_7`]).
    pub friction_projected_passes: u64,
    /// Anderson mixing of the projected passes (docs/contact.md, "Ending the step on the
    /// constraints"): each pass's result is combined with those of up to this many earlier
    /// passes of the step, which speeds up the passes' slow convergence to friction and
    /// constraints solved together. Model 7: 4. 0: plain passes. Read only with
    /// `friction_projected_passes` >= 2.
    pub friction_anderson_depth: u64,
    /// Answer the projected passes to first order (docs/contact.md, "Linear passes (model
    /// 8)"): every pass but the last changes only the contacts' nodes' velocities, by the
    /// constrained tubes' linear response to its impulses (one band solve of the step's
    /// factor of J per tube; no position moved, no constraint evaluated), and the last
    /// pass applies all the step's impulses and projects, so that the step ends on the
    /// constraints. The fixed point is the one of the projected passes; on a paper turf
    /// under compression the held contacts slip as under model 7 (0.53 / 0.50 / 0.49 mm/s
    /// at 2 / 1 / 0.5 ps) for 0.70-0.76x its compression step and 0.51-0.64x its
    /// relaxation step.
    /// Model 8: on. Off: model 7's passes, each projected. Read with
    /// `friction_projected_passes` >= 3. Texts written before model 8 leave the key out,
    /// and mean off ([`ModelParams::ABSENT_BEFORE_MODEL_8`]).
    pub friction_linear_passes: bool,
}

/// How friction is integrated (see [`ModelParams::friction_scheme`]).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "lowercase")]
pub enum FrictionScheme {
    /// Backward Euler on the friction law at the end-of-step slip, held after the
    /// projection (models 6 and 7).
    #[default]
    Implicit,
    /// The force -mu P_m g(|v_s|) v_s of the lagged half-step velocity, in the kick
    /// (models 1-5).
    Explicit,
}

/// The stick rule at the punch (see [`ModelParams::punch_stick`]).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "lowercase")]
pub enum PunchStick {
    /// No slip in x, y; the normal force is the LJ wall law (the paper's rule).
    #[default]
    Lateral,
    /// The end is held in x, y and z at the punch (model 3's rule).
    Rigid,
}

impl Default for ModelParams {
    fn default() -> Self {
        ModelParams {
            outer_diameter_um: 0.020,
            bending_stiffness_pn_um2: 1650.0,
            mass_per_length_fg_per_um: 0.186,
            lj_eps_over_sigma_pn: 4500.0,
            lj_sigma_um: 1.163e-3,
            cutoff_um: 2.54e-3,
            lj_r_min_um: 1.0e-3,
            friction_mu: 1.0,
            friction_beta: 0.1,
            friction_v0_um_per_us: 1.0,
            friction_v_reg_um_per_us: 1.0e-3,
            damping_rate_per_us: 2.0 * 0.05 * 331.0,
            time_step_us: 2.0e-6,
            relax_warmup_us: 0.02,
            relax_warmup_substeps: 2,
            constraint_tol: 1.0e-10,
            punch_speed_um_per_us: 3.0,
            jacobian_refresh_steps: 8,
            punch_stick: PunchStick::Lateral,
            top_mass_factor: 2.0,
            friction_stick_limit: false,
            friction_scheme: FrictionScheme::Implicit,
            friction_sweeps: 1,
            friction_tol_um_per_us: 1e-4,
            friction_projected_passes: 16,
            friction_anderson_depth: 4,
            friction_linear_passes: true,
        }
    }
}

fn positive(key: &'static str, value: f64, unit: &'static str) -> Result<(), ParamError> {
    if value.is_finite() && value > 0.0 {
        Ok(())
    } else {
        Err(ParamError::NotPositive { key, value, unit })
    }
}

fn non_negative(key: &'static str, value: f64, unit: &'static str) -> Result<(), ParamError> {
    if value.is_finite() && value >= 0.0 {
        Ok(())
    } else {
        Err(ParamError::Negative { key, value, unit })
    }
}

impl ModelParams {
    /// Every field as an exact `(TOML key, value)` pair, in declaration order: the one
    /// reflection of the struct, from which job ids, content hashes and the typed HDF5
    /// attributes are built (f64 bits untouched, u64 whole). A field skipped at its default
    /// (`friction_stick_limit` when off) is left out, so adding such a field changes no
    /// id.
    ///
    /// `ModelParams` is by design a flat struct of scalars (its file form is a TOML table),
    /// so this cannot fail for any value of it; a field of another shape would fail every
    /// round-trip test at once.
    pub(crate) fn fields(&self) -> Vec<(String, Scalar)> {
        flatten(self).expect("ModelParams is a flat struct of scalar fields")
    }

    /// Every field, also those [`ModelParams::fields`] leaves out at their default.
    fn all_fields() -> Vec<(String, Scalar)> {
        ModelParams {
            friction_stick_limit: true,
            ..ModelParams::default()
        }
        .fields()
    }

    /// The TOML key of every field, sorted (for messages that list them).
    pub fn keys() -> Vec<String> {
        let mut keys: Vec<String> = Self::all_fields().into_iter().map(|(k, _)| k).collect();
        keys.sort();
        keys
    }

    /// Parse from TOML text (unknown keys rejected) and validate.
    pub fn from_toml_str(text: &str) -> Result<Self, ParamError> {
        let p: ModelParams = toml::from_str(text).map_err(|e| ParamError::Parse(e.to_string()))?;
        p.validate()?;
        Ok(p)
    }

    /// A copy with one key replaced by a TOML literal (`time_step_us`, `1e-6`; `punch_stick`,
    /// `"rigid"` or `rigid`), validated. Unknown keys and ill-typed values are refused with
    /// the parser's message.
    pub fn with_override(&self, key: &str, value: &str) -> Result<Self, ParamError> {
        let mut table =
            toml::Table::try_from(self).map_err(|e| ParamError::Parse(e.to_string()))?;
        let Some(kind) = Self::all_fields()
            .into_iter()
            .find_map(|(k, v)| (k == key).then_some(v))
        else {
            return Err(ParamError::Parse(format!(
                "unknown model parameter `{key}` (one of: {})",
                Self::keys().join(", ")
            )));
        };
        let parse = |text: &str| {
            toml::from_str::<toml::Table>(&format!("v = {text}"))
                .ok()
                .and_then(|mut t| t.remove("v"))
        };
        // A bare word (`rigid`) is read as a string.
        let v = parse(value)
            .or_else(|| parse(&format!("\"{value}\"")))
            .ok_or_else(|| ParamError::Parse(format!("`{value}` is not a value for `{key}`")))?;
        // Integers where floats are expected (`punch_speed_um_per_us = 10`) become floats.
        let v = match (kind, v) {
            (Scalar::F64(_), toml::Value::Integer(i)) => toml::Value::Float(i as f64),
            (_, v) => v,
        };
        table.insert(key.to_string(), v);
        let p: ModelParams = table
            .try_into()
            .map_err(|e: toml::de::Error| ParamError::Parse(format!("`{key} = {value}`: {e}")))?;
        p.validate()?;
        Ok(p)
    }

    /// The same parameters with the keys they leave unread put back at their defaults:
    /// `friction_projected_passes` and `friction_anderson_depth` without implicit
    /// friction (explicit scheme, or mu = 0), `friction_anderson_depth` with fewer than
    /// 2 projected passes, and `friction_linear_passes` with fewer than 3 (or without
    /// implicit friction: none of its passes would be linear), which is put back at false,
    /// the value files leave out (so that files written before model 8 keep their content
    /// hashes). The bits of a run are the same either way; normalised, a run
    /// that sets an unread key has the identity and the files of the run that does not
    /// (so `scene sweep --set friction_projected_passes=0,16` pairs model 6's friction,
    /// whatever the depth, with model 7's own states).
    pub fn unread_at_default(mut self) -> Self {
        let d = ModelParams::default();
        if self.friction_mu <= 0.0 || self.friction_scheme != FrictionScheme::Implicit {
            self.friction_projected_passes = d.friction_projected_passes;
            self.friction_anderson_depth = d.friction_anderson_depth;
            self.friction_linear_passes = false;
        }
        if self.friction_projected_passes < 2 {
            self.friction_anderson_depth = d.friction_anderson_depth;
        }
        if self.friction_projected_passes < 3 {
            self.friction_linear_passes = false;
        }
        self
    }

    /// The same parameters with model 6's friction (kept for comparison, and for tests of
    /// other parts that need friction but not its cost): no projected pass, up to 4
    /// sweeps, no mixing. A model-8 compression step costs about 3.5 model-6 steps
    /// (docs/contact.md).
    pub fn with_model6_friction(self) -> Self {
        ModelParams {
            friction_projected_passes: 0,
            friction_sweeps: 4,
            friction_anderson_depth: 0,
            ..self
        }
    }

    /// Keys that parameter texts written before model 7 (HDF5 `params_toml`, a ledger's
    /// `params_json`) leave out when their value is the one given here: they were skipped
    /// at their model-6 default 0, and model 7's defaults differ. A reader of stored
    /// parameters inserts these where they are absent before decoding; a text written by
    /// model 7 or later always has them.
    pub const ABSENT_BEFORE_MODEL_7: [(&'static str, u64); 2] = [
        ("friction_projected_passes", 0),
        ("friction_anderson_depth", 0),
    ];

    /// Keys that parameter texts written before model 8 (HDF5 `params_toml`, a ledger's
    /// `params_json`) do not have, with the value they mean there: model 7's passes, each
    /// projected, where model 8's default answers all but the last to first order. A
    /// reader of stored parameters inserts these where they are absent before decoding,
    /// and the content hash leaves them out at that value, so a file written before model
    /// 8 still verifies (and one written with `friction_linear_passes = false` hashes as
    /// model 7's); a text written by model 8 always has them.
    pub const ABSENT_BEFORE_MODEL_8: [(&'static str, bool); 1] =
        [("friction_linear_passes", false)];

    /// Reject non-physical values, naming the key.
    pub fn validate(&self) -> Result<(), ParamError> {
        positive("outer_diameter_um", self.outer_diameter_um, "um")?;
        positive(
            "bending_stiffness_pn_um2",
            self.bending_stiffness_pn_um2,
            "pN um^2",
        )?;
        positive(
            "mass_per_length_fg_per_um",
            self.mass_per_length_fg_per_um,
            "fg/um",
        )?;
        non_negative("lj_eps_over_sigma_pn", self.lj_eps_over_sigma_pn, "pN")?;
        positive("lj_sigma_um", self.lj_sigma_um, "um")?;
        positive("cutoff_um", self.cutoff_um, "um")?;
        positive("lj_r_min_um", self.lj_r_min_um, "um")?;
        non_negative("friction_mu", self.friction_mu, "dimensionless")?;
        non_negative("friction_beta", self.friction_beta, "dimensionless")?;
        positive("friction_v0_um_per_us", self.friction_v0_um_per_us, "um/us")?;
        positive(
            "friction_v_reg_um_per_us",
            self.friction_v_reg_um_per_us,
            "um/us",
        )?;
        non_negative("damping_rate_per_us", self.damping_rate_per_us, "1/us")?;
        positive("time_step_us", self.time_step_us, "us")?;
        positive("constraint_tol", self.constraint_tol, "dimensionless")?;
        non_negative("punch_speed_um_per_us", self.punch_speed_um_per_us, "um/us")?;
        if !(self.top_mass_factor.is_finite() && (1.0..=16.0).contains(&self.top_mass_factor)) {
            return Err(ParamError::OutOfRange {
                key: "top_mass_factor",
                value: self.top_mass_factor,
                why: "must be a finite number from 1 (the HRZ mass) to 16",
            });
        }
        let r_eq = crate::detmath::pow(2f64, 1.0 / 6.0) * self.lj_sigma_um;
        if self.lj_r_min_um >= r_eq {
            return Err(ParamError::OutOfRange {
                key: "lj_r_min_um",
                value: self.lj_r_min_um,
                why: "must be below the LJ equilibrium distance 2^(1/6) sigma",
            });
        }
        let r1 = crate::detmath::pow(6.5f64, 1.0 / 6.0) * self.lj_sigma_um;
        if self.cutoff_um <= r1 {
            return Err(ParamError::OutOfRange {
                key: "cutoff_um",
                value: self.cutoff_um,
                why: "must exceed the inflection distance r1 = 6.5^(1/6) sigma",
            });
        }
        if self.jacobian_refresh_steps == 0 {
            return Err(ParamError::OutOfRange {
                key: "jacobian_refresh_steps",
                value: 0.0,
                why: "must be at least 1 (1 = refactor every step)",
            });
        }
        positive(
            "friction_tol_um_per_us",
            self.friction_tol_um_per_us,
            "um/us",
        )?;
        non_negative("relax_warmup_us", self.relax_warmup_us, "us")?;
        if !(1..=64).contains(&self.relax_warmup_substeps) {
            return Err(ParamError::OutOfRange {
                key: "relax_warmup_substeps",
                value: self.relax_warmup_substeps as f64,
                why: "must be from 1 (no warm-up) to 64",
            });
        }
        if self.friction_sweeps == 0 {
            return Err(ParamError::OutOfRange {
                key: "friction_sweeps",
                value: 0.0,
                why: "must be at least 1",
            });
        }
        if self.friction_projected_passes > 64 {
            return Err(ParamError::OutOfRange {
                key: "friction_projected_passes",
                value: self.friction_projected_passes as f64,
                why: "must be from 0 (model 6: no projection after the friction) to 64",
            });
        }
        if self.friction_anderson_depth > 16 {
            return Err(ParamError::OutOfRange {
                key: "friction_anderson_depth",
                value: self.friction_anderson_depth as f64,
                why: "must be from 0 (plain passes) to 16",
            });
        }
        if self.friction_beta >= 1.0 {
            return Err(ParamError::OutOfRange {
                key: "friction_beta",
                value: self.friction_beta,
                why: "must be below 1 (the law is (v/v0)^beta with beta << 1)",
            });
        }
        Ok(())
    }

    /// The contact distance scale: wall-to-wall equilibrium distance r_eq = 2^(1/6) sigma, um.
    pub fn lj_r_eq(&self) -> f64 {
        crate::detmath::pow(2f64, 1.0 / 6.0) * self.lj_sigma_um
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn defaults_are_valid_and_match_the_paper() {
        let p = ModelParams::default();
        p.validate().unwrap();
        assert!((p.lj_r_eq() - 1.3054e-3).abs() < 1e-7);
    }

    #[test]
    fn empty_toml_gives_defaults() {
        assert_eq!(
            ModelParams::from_toml_str("").unwrap(),
            ModelParams::default()
        );
    }

    #[test]
    fn unknown_key_is_named() {
        let e = ModelParams::from_toml_str("bending_stifness_pn_um2 = 3.0\n").unwrap_err();
        let msg = e.to_string();
        assert!(msg.contains("bending_stifness_pn_um2"), "{msg}");
        assert!(msg.contains("unknown field"), "{msg}");
    }

    #[test]
    fn non_physical_values_are_named() {
        for (text, key) in [
            (
                "bending_stiffness_pn_um2 = -1.0",
                "bending_stiffness_pn_um2",
            ),
            ("outer_diameter_um = 0.0", "outer_diameter_um"),
            (
                "mass_per_length_fg_per_um = nan",
                "mass_per_length_fg_per_um",
            ),
            ("time_step_us = inf", "time_step_us"),
            ("friction_mu = -0.5", "friction_mu"),
            ("lj_r_min_um = 0.01", "lj_r_min_um"),
            ("friction_beta = 1.5", "friction_beta"),
            ("jacobian_refresh_steps = 0", "jacobian_refresh_steps"),
        ] {
            let e = ModelParams::from_toml_str(text).unwrap_err();
            assert!(e.to_string().contains(key), "{text}: {e}");
        }
    }

    #[test]
    fn one_key_overridden_the_rest_kept() {
        let base = ModelParams {
            friction_mu: 0.5,
            ..ModelParams::default()
        };
        let p = base.with_override("time_step_us", "1e-6").unwrap();
        assert_eq!(p.time_step_us, 1e-6);
        assert_eq!(
            p.friction_mu, 0.5,
            "a key not named keeps the scene's value"
        );
        // An integer literal for a float key, a bare word for an enum.
        let p = base.with_override("punch_speed_um_per_us", "10").unwrap();
        assert_eq!(p.punch_speed_um_per_us, 10.0);
        let p = base.with_override("friction_stick_limit", "true").unwrap();
        assert!(
            p.friction_stick_limit,
            "a key left out at its default can be set"
        );
        let p = base.with_override("punch_stick", "rigid").unwrap();
        assert_eq!(p.punch_stick, PunchStick::Rigid);
        let p = base.with_override("punch_stick", "\"lateral\"").unwrap();
        assert_eq!(p.punch_stick, PunchStick::Lateral);
        // Refused: an unknown key (named, with the valid ones), a bad enum value, a value
        // outside the valid range.
        let e = base
            .with_override("time_step", "1e-6")
            .unwrap_err()
            .to_string();
        assert!(e.contains("time_step") && e.contains("time_step_us"), "{e}");
        let e = base
            .with_override("punch_stick", "glued")
            .unwrap_err()
            .to_string();
        assert!(e.contains("punch_stick"), "{e}");
        let e = base
            .with_override("time_step_us", "-1e-6")
            .unwrap_err()
            .to_string();
        assert!(e.contains("time_step_us"), "{e}");
    }

    #[test]
    fn wrong_type_is_a_parse_error_naming_the_key() {
        let e = ModelParams::from_toml_str("friction_mu = \"high\"").unwrap_err();
        assert!(e.to_string().contains("friction_mu"), "{e}");
    }
}
