//! Controller parameters: the paper's gains (Table I), the estimator, finger closing, lift and
//! safety, loaded from TOML files (`data/params/*.toml`).

use std::path::Path;

use serde::{Deserialize, Serialize};
use tg_kinematics::{nalgebra, Damping};

use crate::error::ControllerError;

/// Which sign the z-rotation law gives the sensed torque tau_z (see `docs/CONTROLLER.md`).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "lowercase")]
pub enum ZRotationLaw {
    /// u_wz = alpha_wz (beta_wz f_z + tau_z): the paper's analysis (eqs. 35-37) holds with tau_z
    /// the reaction on the hand, so torsional resistance gives negative feedback.
    #[default]
    Corrected,
    /// u_wz = alpha_wz (beta_wz f_z - tau_z), as printed in the paper. With the sensed wrench the
    /// reaction on the hand this is positive feedback against any passive torsional resistance
    /// (NOTES item 10). Kept to show the difference.
    Published,
}

/// How the finger target closure is driven once the hand is in contact.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "lowercase")]
pub enum ClosingRule {
    /// Close at `closing.speed` from the first detected contact on (latched).
    #[default]
    Latched,
    /// Close at `closing.speed` times the convergence measure
    /// c = exp(-((f_z - f_zf)/s1)^2 - |f_xy|^2/s2^2 - |tau_xy|^2/s3^2), from the first contact on.
    Convergence,
    /// The paper's regulated grasp: after contact the laws regulate the force and align the
    /// hand; the fingers close (latched from then on) once the regulation has settled: over a
    /// window of `settle_hold_time` every low-passed reading stays in its band (f_z about
    /// -1/alpha_vz, f_x and f_y, tau_x and tau_y about zero, the z-rotation law's input about
    /// zero: the reaction tau_z about -beta_wz f_z, the hand applying beta_wz f_z) and the
    /// window's mean f_z is within `settle_force_tolerance` of the set force. If that has not
    /// happened `regulation_timeout` after the first contact, the fingers close anyway (the
    /// object is at the hand, but cannot take the force or the estimate cannot resolve it) and
    /// the state says so.
    Regulated,
    /// Never close: only the approach laws run (log replays, tuning, the Sec. III-B tests).
    Disabled,
}

/// The feedback laws of the paper (Sec. III-A, Table I), all in the hand frame.
///
/// Velocity dynamics per axis: vdot + b v = u, with
/// u_vx = alpha_vx f_x, u_vy = alpha_vy f_y, u_vz = b_z v_dz (1 + alpha_vz f_z),
/// u_wx = alpha_wx tau_x, u_wy = alpha_wy tau_y, and u_wz per [`ZRotationLaw`].
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct LawParams {
    /// Free approach speed along hand z, m/s.
    pub v_dz: f64,
    /// Lateral compliance gain along x, (m/s^2)/N.
    pub alpha_vx: f64,
    /// Lateral compliance gain along y, (m/s^2)/N.
    pub alpha_vy: f64,
    /// Force gain along z, 1/N; the contact force settles at f_zf = -1/alpha_vz.
    pub alpha_vz: f64,
    /// Alignment gain about x, (rad/s^2)/(N m).
    pub alpha_wx: f64,
    /// Alignment gain about y, (rad/s^2)/(N m).
    pub alpha_wy: f64,
    /// Rotation gain about z, (rad/s^2)/(N m).
    pub alpha_wz: f64,
    /// Torque per unit force that ends the z rotation, m.
    pub beta_wz: f64,
    /// Damping-to-inertia ratios b_x, b_y, b_z of the linear velocity dynamics, 1/s.
    pub b_v: [f64; 3],
    /// Damping-to-inertia ratios b_wx, b_wy, b_wz of the angular velocity dynamics, 1/s.
    pub b_w: [f64; 3],
    /// The sign of tau_z in the z-rotation law.
    pub z_rotation: ZRotationLaw,
}

impl LawParams {
    /// The force the approach law settles at, f_zf = -1/alpha_vz (N).
    pub fn set_force(&self) -> f64 {
        -1.0 / self.alpha_vz
    }

    /// What the z-rotation law drives to zero for a hand wrench `[f; tau]`: beta_wz f_z + tau_z
    /// ([`ZRotationLaw::Corrected`]; the reaction tau_z settles at -beta_wz f_z) or
    /// beta_wz f_z - tau_z ([`ZRotationLaw::Published`]), N m.
    pub fn z_rotation_error(&self, wrench_hand: &nalgebra::Vector6<f64>) -> f64 {
        let tau_z = match self.z_rotation {
            ZRotationLaw::Corrected => wrench_hand[5],
            ZRotationLaw::Published => -wrench_hand[5],
        };
        self.beta_wz * wrench_hand[2] + tau_z
    }
}

/// The tactile estimator: threshold filter and low-pass on the hand-frame wrench.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct EstimatorParams {
    /// Deadband on f_x, f_y, f_z (hand frame), N: a component below it reads 0, one above it
    /// passes unchanged (the paper's threshold filter). 0 disables.
    pub deadband_force: [f64; 3],
    /// Deadband on tau_x, tau_y, tau_z (hand frame), N m.
    pub deadband_torque: [f64; 3],
    /// Cutoff of the first-order low-pass applied before the deadband, Hz. 0 disables it.
    pub low_pass_hz: f64,
    /// Tare, s: the estimator averages the hand wrench over this long after a reset (the hand
    /// in free space, before any contact) and subtracts that mean from then on, removing the
    /// calibration's static residual at the start pose. The readings are zero while it tares.
    /// 0 disables it (the paper has no tare).
    pub tare_time: f64,
}

impl EstimatorParams {
    /// The threshold filter's deadband per hand-wrench component `[f_x, f_y, f_z, tau_x,
    /// tau_y, tau_z]` (N, N m).
    pub fn deadband(&self) -> [f64; 6] {
        let (f, t) = (self.deadband_force, self.deadband_torque);
        [f[0], f[1], f[2], t[0], t[1], t[2]]
    }
}

/// Damping of the least-squares inverses (wrench estimate and twist mapping); see
/// [`tg_kinematics::Damping`].
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct DampingParams {
    /// Manipulability below which damping starts, m^3.
    pub manipulability_threshold: f64,
    /// lambda^2 at a singularity.
    pub max_damping: f64,
}

impl DampingParams {
    /// As the kinematics crate's type.
    pub fn damping(&self) -> Damping {
        Damping {
            manipulability_threshold: self.manipulability_threshold,
            max_damping: self.max_damping,
        }
    }
}

/// Contact detection, finger closing and grasp detection.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ClosingParams {
    /// The closing rule.
    pub rule: ClosingRule,
    /// Contact is detected (and latched) when |f| of the thresholded hand wrench exceeds this, N.
    pub contact_force: f64,
    /// ... or when |tau| exceeds this, N m.
    pub contact_torque: f64,
    /// Evidence factor k of the contact detector: contact needs |f| > contact_force +
    /// k |sigma_excess_f| (and likewise for the torque), where sigma_excess is the bias model's
    /// predictive uncertainty beyond its typical residual at this (q, qd), propagated to the
    /// hand. An uncertain model waits instead of closing on air. 0 = the fixed thresholds.
    pub contact_sigma: f64,
    /// Regulated rule: the settled window's mean f_z must be within this of -1/alpha_vz, N.
    pub settle_force_tolerance: f64,
    /// Regulated rule: every low-passed f_z of the window within this of -1/alpha_vz, N.
    pub settle_force_band: f64,
    /// Regulated rule: every low-passed |f_x|, |f_y| of the window below this, N.
    pub settle_lateral_band: f64,
    /// Regulated rule: every low-passed |tau_x|, |tau_y| of the window below this, N m.
    pub settle_tilt_band: f64,
    /// Regulated rule: every low-passed z-rotation error ([`LawParams::z_rotation_error`],
    /// |tau_z + beta_wz f_z| with the corrected law) of the window below this, N m.
    pub settle_twist_band: f64,
    /// Regulated rule: how long the readings must stay settled before the fingers close, s.
    pub settle_hold_time: f64,
    /// Regulated rule: close anyway this long after the first contact, s (inf: never).
    pub regulation_timeout: f64,
    /// Closing speed of the finger target, fraction of the full range per second.
    pub speed: f64,
    /// Highest finger target, fraction of the full range (1 = 6800 Kinova units).
    pub max_closure: f64,
    /// s1 of the convergence measure, N.
    pub convergence_force_scale: f64,
    /// s2 of the convergence measure, N.
    pub convergence_lateral_scale: f64,
    /// s3 of the convergence measure, N m.
    pub convergence_torque_scale: f64,
    /// Whether the feedback laws keep moving the hand while the fingers close (else it holds).
    pub approach_while_closing: bool,
    /// The fingers count as stalled when the measured closure gained less than `stall_progress`
    /// during this long, s.
    pub stall_time: f64,
    /// See `stall_time`; fraction of the full range.
    pub stall_progress: f64,
    /// ... and the target is ahead of the measured closure by more than this (they are blocked).
    pub stall_margin: f64,
    /// Fingers stalled at or above this closure (and below `full_closure`) hold an object.
    pub min_grasp_closure: f64,
    /// A measured closure at or above this means the fingers closed on nothing.
    pub full_closure: f64,
    /// Time the hand holds still after the grasp is detected, before lifting, s.
    pub settle_time: f64,
    /// Failed (no contact) when no contact is detected this long after the first tick, s (inf allowed).
    pub approach_timeout: f64,
    /// Failed (grasp timeout) when no grasp forms this long after the first contact, s (inf allowed).
    pub grasp_timeout: f64,
}

/// The lift after a grasp: a base-frame +z hand velocity until the hand rose `height`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct LiftParams {
    /// m/s.
    pub speed: f64,
    /// m.
    pub height: f64,
    /// Weighing: the controller averages the base-frame vertical force into a mass estimate
    /// over the second half of the lift (constant speed) and, once lifted, from this long after
    /// the stop (the stop's transient), s.
    pub weigh_delay: f64,
}

/// Safety limits. Each has a safe default; see `docs/CONTROLLER.md`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SafetyParams {
    /// |f| of the sensed hand wrench beyond which the hand stops and backs off, N.
    pub force_limit: f64,
    /// |tau| beyond which the hand stops and backs off, N m.
    pub torque_limit: f64,
    /// Linear speed of the back-off along the sensed reaction force, m/s.
    pub retreat_speed: f64,
    /// Angular speed of the back-off along the sensed reaction torque, rad/s.
    pub retreat_angular_speed: f64,
    /// Duration of the back-off, s; then the controller stops (Failed).
    pub retreat_time: f64,
    /// Cap on the hand's linear speed, m/s (the whole twist is scaled).
    pub max_linear_speed: f64,
    /// Cap on the hand's angular speed, rad/s (the whole twist is scaled).
    pub max_angular_speed: f64,
    /// Largest allowed gap between two samples, s; beyond it the input is stale (Fault).
    pub input_timeout: f64,
    /// Below this manipulability (m^3) the command is scaled by w / this.
    pub slow_manipulability: f64,
    /// The smallest singularity scale, so the hand can still move out of a singularity.
    pub min_singular_scale: f64,
    /// Joints stop this far (rad or m) before their position limits.
    pub joint_limit_margin: f64,
    /// A joint may approach its limit no faster than (distance left) / this, s.
    pub joint_limit_horizon: f64,
}

/// Every parameter of the controller. Loaded from TOML with every section and field present
/// (start from a bundled file); unknown fields are errors.
///
/// ```
/// use tg_controller::{ControllerParams, ZRotationLaw};
/// let p = ControllerParams::named("experiment").unwrap();
/// assert_eq!(p.laws.alpha_wx, 0.0025);
/// assert_eq!(p.laws.z_rotation, ZRotationLaw::Corrected);
/// assert_eq!(ControllerParams::default(), ControllerParams::named("default").unwrap());
/// let bad = ControllerParams::from_toml_str(
///     &ControllerParams::default().to_toml_string().replace("alpha_vz = 0.4", "alpha_vz = -1.0"),
///     "my.toml",
/// );
/// assert!(bad.unwrap_err().to_string().contains("laws.alpha_vz"));
/// ```
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ControllerParams {
    /// The feedback laws.
    pub laws: LawParams,
    /// The estimator's filter.
    pub estimator: EstimatorParams,
    /// Damping of the least-squares inverses.
    pub damping: DampingParams,
    /// Finger closing and grasp detection.
    pub closing: ClosingParams,
    /// The lift.
    pub lift: LiftParams,
    /// Safety limits.
    pub safety: SafetyParams,
}

/// The bundled parameter sets, `(name, file text)`.
const BUNDLED: &[(&str, &str)] = &[
    ("default", include_str!("../../../data/params/default.toml")),
    ("table1", include_str!("../../../data/params/table1.toml")),
    (
        "table1-published",
        include_str!("../../../data/params/table1-published.toml"),
    ),
    (
        "experiment",
        include_str!("../../../data/params/experiment.toml"),
    ),
];

impl Default for ControllerParams {
    /// The bundled `data/params/default.toml` (Table I, the corrected z-rotation sign, latched
    /// closing; see `docs/CONTROLLER.md` for why).
    fn default() -> Self {
        Self::named("default").expect("the bundled default.toml is valid (tested)")
    }
}

impl ControllerParams {
    /// Names of the bundled parameter sets.
    pub fn bundled_names() -> impl Iterator<Item = &'static str> {
        BUNDLED.iter().map(|(name, _)| *name)
    }

    /// A bundled parameter set: `default`, `table1` (Table I as published, alpha_wx = 0.25),
    /// `table1-published` (the same with the z-rotation law as printed) or `experiment` (eq. 45,
    /// alpha_wx = 0.0025).
    ///
    /// # Errors
    /// [`ControllerError::UnknownParameterSet`].
    pub fn named(name: &str) -> Result<Self, ControllerError> {
        match BUNDLED.iter().find(|(n, _)| *n == name) {
            Some((n, text)) => Self::from_toml_str(text, &format!("bundled '{n}'")),
            None => Err(ControllerError::UnknownParameterSet {
                name: name.to_string(),
                available: Self::bundled_names().collect::<Vec<_>>().join(", "),
            }),
        }
    }

    /// Loads and validates a TOML parameter file.
    ///
    /// # Errors
    /// [`ControllerError::Io`], [`ControllerError::ParamsSyntax`] (unknown, missing or mistyped
    /// field, naming it), [`ControllerError::InvalidParameter`].
    pub fn from_toml_file(path: impl AsRef<Path>) -> Result<Self, ControllerError> {
        let path = path.as_ref();
        let text = std::fs::read_to_string(path).map_err(|source| ControllerError::Io {
            path: path.to_path_buf(),
            source,
        })?;
        Self::from_toml_str(&text, &path.display().to_string())
    }

    /// Parses and validates TOML text; `file` names it in errors.
    ///
    /// # Errors
    /// As [`ControllerParams::from_toml_file`], without `Io`.
    pub fn from_toml_str(text: &str, file: &str) -> Result<Self, ControllerError> {
        let params: ControllerParams =
            toml::from_str(text).map_err(|e| ControllerError::ParamsSyntax {
                file: file.to_string(),
                message: e.to_string(),
            })?;
        params.validate_in(file)?;
        Ok(params)
    }

    /// The parameters as TOML text, in the bundled files' layout.
    pub fn to_toml_string(&self) -> String {
        toml::to_string(self).expect("plain numbers, booleans and enums always serialise")
    }

    /// Checks every value's range.
    ///
    /// # Errors
    /// [`ControllerError::InvalidParameter`] naming the first bad field.
    pub fn validate(&self) -> Result<(), ControllerError> {
        self.validate_in("in-memory parameters")
    }

    fn validate_in(&self, file: &str) -> Result<(), ControllerError> {
        use Requirement::*;
        let l = &self.laws;
        let e = &self.estimator;
        let d = &self.damping;
        let c = &self.closing;
        let s = &self.safety;
        let checks: &[(&str, f64, Requirement)] = &[
            ("laws.v_dz", l.v_dz, Finite),
            ("laws.alpha_vx", l.alpha_vx, NonNegative),
            ("laws.alpha_vy", l.alpha_vy, NonNegative),
            ("laws.alpha_vz", l.alpha_vz, Positive),
            ("laws.alpha_wx", l.alpha_wx, NonNegative),
            ("laws.alpha_wy", l.alpha_wy, NonNegative),
            ("laws.alpha_wz", l.alpha_wz, NonNegative),
            ("laws.beta_wz", l.beta_wz, Finite),
            ("laws.b_v[0]", l.b_v[0], NonNegative),
            ("laws.b_v[1]", l.b_v[1], NonNegative),
            ("laws.b_v[2]", l.b_v[2], NonNegative),
            ("laws.b_w[0]", l.b_w[0], NonNegative),
            ("laws.b_w[1]", l.b_w[1], NonNegative),
            ("laws.b_w[2]", l.b_w[2], NonNegative),
            (
                "estimator.deadband_force[0]",
                e.deadband_force[0],
                NonNegative,
            ),
            (
                "estimator.deadband_force[1]",
                e.deadband_force[1],
                NonNegative,
            ),
            (
                "estimator.deadband_force[2]",
                e.deadband_force[2],
                NonNegative,
            ),
            (
                "estimator.deadband_torque[0]",
                e.deadband_torque[0],
                NonNegative,
            ),
            (
                "estimator.deadband_torque[1]",
                e.deadband_torque[1],
                NonNegative,
            ),
            (
                "estimator.deadband_torque[2]",
                e.deadband_torque[2],
                NonNegative,
            ),
            ("estimator.low_pass_hz", e.low_pass_hz, NonNegative),
            ("estimator.tare_time", e.tare_time, NonNegative),
            (
                "damping.manipulability_threshold",
                d.manipulability_threshold,
                NonNegative,
            ),
            ("damping.max_damping", d.max_damping, NonNegative),
            ("closing.contact_force", c.contact_force, Positive),
            ("closing.contact_torque", c.contact_torque, Positive),
            ("closing.contact_sigma", c.contact_sigma, NonNegative),
            (
                "closing.settle_force_tolerance",
                c.settle_force_tolerance,
                Positive,
            ),
            ("closing.settle_force_band", c.settle_force_band, Positive),
            (
                "closing.settle_lateral_band",
                c.settle_lateral_band,
                Positive,
            ),
            ("closing.settle_tilt_band", c.settle_tilt_band, Positive),
            ("closing.settle_twist_band", c.settle_twist_band, Positive),
            ("closing.settle_hold_time", c.settle_hold_time, Positive),
            (
                "closing.regulation_timeout",
                c.regulation_timeout,
                PositiveOrInfinite,
            ),
            ("closing.speed", c.speed, Positive),
            ("closing.max_closure", c.max_closure, Fraction),
            (
                "closing.convergence_force_scale",
                c.convergence_force_scale,
                Positive,
            ),
            (
                "closing.convergence_lateral_scale",
                c.convergence_lateral_scale,
                Positive,
            ),
            (
                "closing.convergence_torque_scale",
                c.convergence_torque_scale,
                Positive,
            ),
            ("closing.stall_time", c.stall_time, Positive),
            ("closing.stall_progress", c.stall_progress, Positive),
            ("closing.stall_margin", c.stall_margin, Positive),
            (
                "closing.min_grasp_closure",
                c.min_grasp_closure,
                NonNegative,
            ),
            ("closing.full_closure", c.full_closure, Positive),
            ("closing.settle_time", c.settle_time, NonNegative),
            (
                "closing.approach_timeout",
                c.approach_timeout,
                PositiveOrInfinite,
            ),
            ("closing.grasp_timeout", c.grasp_timeout, PositiveOrInfinite),
            ("lift.speed", self.lift.speed, NonNegative),
            ("lift.height", self.lift.height, NonNegative),
            ("lift.weigh_delay", self.lift.weigh_delay, NonNegative),
            ("safety.force_limit", s.force_limit, Positive),
            ("safety.torque_limit", s.torque_limit, Positive),
            ("safety.retreat_speed", s.retreat_speed, NonNegative),
            (
                "safety.retreat_angular_speed",
                s.retreat_angular_speed,
                NonNegative,
            ),
            ("safety.retreat_time", s.retreat_time, NonNegative),
            ("safety.max_linear_speed", s.max_linear_speed, Positive),
            ("safety.max_angular_speed", s.max_angular_speed, Positive),
            ("safety.input_timeout", s.input_timeout, PositiveOrInfinite),
            (
                "safety.slow_manipulability",
                s.slow_manipulability,
                NonNegative,
            ),
            ("safety.min_singular_scale", s.min_singular_scale, Fraction),
            (
                "safety.joint_limit_margin",
                s.joint_limit_margin,
                NonNegative,
            ),
            (
                "safety.joint_limit_horizon",
                s.joint_limit_horizon,
                Positive,
            ),
        ];
        for &(field, value, requirement) in checks {
            if !requirement.holds(value) {
                return Err(ControllerError::InvalidParameter {
                    file: file.to_string(),
                    field: field.to_string(),
                    value,
                    requirement: requirement.text(),
                });
            }
        }
        // Cross-field rules: a grasp must be distinguishable from closing on nothing.
        if c.min_grasp_closure >= c.full_closure {
            return Err(ControllerError::InvalidParameter {
                file: file.to_string(),
                field: "closing.min_grasp_closure".to_string(),
                value: c.min_grasp_closure,
                requirement: "below closing.full_closure",
            });
        }
        // The regulated rule must get to close before the attempt gives up.
        if c.rule == ClosingRule::Regulated && c.regulation_timeout > c.grasp_timeout {
            return Err(ControllerError::InvalidParameter {
                file: file.to_string(),
                field: "closing.regulation_timeout".to_string(),
                value: c.regulation_timeout,
                requirement: "at most closing.grasp_timeout",
            });
        }
        Ok(())
    }
}

#[derive(Clone, Copy, Debug)]
enum Requirement {
    Finite,
    NonNegative,
    Positive,
    PositiveOrInfinite,
    Fraction,
}

impl Requirement {
    fn holds(self, v: f64) -> bool {
        match self {
            Requirement::Finite => v.is_finite(),
            Requirement::NonNegative => v.is_finite() && v >= 0.0,
            Requirement::Positive => v.is_finite() && v > 0.0,
            Requirement::PositiveOrInfinite => v > 0.0,
            Requirement::Fraction => v.is_finite() && (0.0..=1.0).contains(&v),
        }
    }

    fn text(self) -> &'static str {
        match self {
            Requirement::Finite => "finite",
            Requirement::NonNegative => "finite and >= 0",
            Requirement::Positive => "finite and > 0",
            Requirement::PositiveOrInfinite => "> 0 (inf allowed)",
            Requirement::Fraction => "in [0, 1]",
        }
    }
}
