//! Controller parameters: the paper's gains (Table I), the estimator, finger closing, lift and
//! safety, loaded from TOML files (the bundled sets are `crates/controller/data/params/*.toml`).
//!
//! The structs below are the parameters' shape (and, through serde, the TOML layout); each
//! parameter's unit and allowed range is written once, in the table of `params/table.rs`, which the
//! checks, their messages and access by dotted name all read.

use std::path::Path;

use serde::{Deserialize, Serialize};
use tg_kinematics::{nalgebra, Damping};

use crate::error::ControllerError;

pub mod limits;
mod table;

use limits::MAX_TARE_TRAVEL;
pub use table::{Bound, Param, ParamKind, ParamValue, Range};

/// A 3-vector field: exactly three numbers. serde's `[f64; 3]` takes the first three of a
/// longer TOML array and drops the rest silently.
fn exactly_three<'de, D: serde::Deserializer<'de>>(d: D) -> Result<[f64; 3], D::Error> {
    // The array is bounded by the text already read, so collecting it is safe.
    let v = Vec::<f64>::deserialize(d)?;
    <[f64; 3]>::try_from(v.as_slice())
        .map_err(|_| serde::de::Error::invalid_length(v.len(), &"exactly 3 numbers"))
}

/// Which sign the z-rotation law gives the sensed torque tau_z (see `docs/CONTROLLER.md`).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "lowercase")]
pub enum ZRotationLaw {
    /// u_wz = alpha_wz (beta_wz f_z + tau_z): the paper's analysis (eqs. 35-37) holds with tau_z
    /// the reaction on the hand, so torsional resistance gives negative feedback.
    #[default]
    Corrected,
    /// u_wz = alpha_wz (beta_wz f_z - tau_z), as printed in the paper. With the sensed wrench the
    /// reaction on the hand this is positive feedback against any passive torsional resistance:
    /// friction opposing the rotation raises the command, while the paper's own analysis
    /// (Sec. III-B) takes tau_z with the sign the hand applies. Kept to show the difference.
    Published,
}

impl ZRotationLaw {
    /// The laws, in declaration order (so `ALL[law as usize] == law`).
    const ALL: [Self; 2] = [Self::Corrected, Self::Published];
    /// Their names, as in TOML and Python, in the same order.
    pub const NAMES: [&'static str; 2] = ["corrected", "published"];

    /// The law's name, e.g. `corrected`.
    pub fn name(self) -> &'static str {
        Self::NAMES[self as usize]
    }

    /// The law of this name.
    pub fn from_name(name: &str) -> Option<Self> {
        let i = Self::NAMES.iter().position(|n| *n == name)?;
        Some(Self::ALL[i])
    }
}

/// How the estimator treats the arm's motion (`estimator.motion`, see `docs/CONTROLLER.md`).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "kebab-case")]
pub enum MotionModel {
    /// The arm is taken to be at rest: tau_ext = b(q, qd) - tau_s. Its inertial and Coriolis
    /// torques read as a phantom wrench in fast motion (the paper's estimator, the default).
    #[default]
    QuasiStatic,
    /// The generalized momentum observer ([`crate::MomentumObserver`]) of bandwidth
    /// `estimator.observer_gain`, with the bias model inside it: the arm's inertial and
    /// Coriolis torques are taken out, with no joint acceleration measured.
    MomentumObserver,
}

impl MotionModel {
    /// The models, in declaration order (so `ALL[m as usize] == m`).
    const ALL: [Self; 2] = [Self::QuasiStatic, Self::MomentumObserver];
    /// Their names, as in TOML and Python, in the same order.
    pub const NAMES: [&'static str; 2] = ["quasi-static", "momentum-observer"];

    /// The model's name, e.g. `quasi-static`.
    pub fn name(self) -> &'static str {
        Self::NAMES[self as usize]
    }

    /// The model of this name.
    pub fn from_name(name: &str) -> Option<Self> {
        let i = Self::NAMES.iter().position(|n| *n == name)?;
        Some(Self::ALL[i])
    }
}

/// The default `estimator.observer_gain`, 1/s (also for a missing key): a 20 ms time
/// constant, within the 50 ms `closing.contact_hold_time` a contact must hold anyway, and slow
/// enough to smooth the differentiated velocity (`docs/CONTROLLER.md`, `docs/CALIBRATION.md`).
pub const DEFAULT_OBSERVER_GAIN: f64 = 50.0;

fn default_observer_gain() -> f64 {
    DEFAULT_OBSERVER_GAIN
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

impl ClosingRule {
    /// The rules, in declaration order (so `ALL[rule as usize] == rule`).
    const ALL: [Self; 4] = [
        Self::Latched,
        Self::Convergence,
        Self::Regulated,
        Self::Disabled,
    ];
    /// Their names, as in TOML and Python, in the same order.
    pub const NAMES: [&'static str; 4] = ["latched", "convergence", "regulated", "disabled"];

    /// The rule's name, e.g. `latched`.
    pub fn name(self) -> &'static str {
        Self::NAMES[self as usize]
    }

    /// The rule of this name.
    pub fn from_name(name: &str) -> Option<Self> {
        let i = Self::NAMES.iter().position(|n| *n == name)?;
        Some(Self::ALL[i])
    }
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
    #[serde(deserialize_with = "exactly_three")]
    pub b_v: [f64; 3],
    /// Damping-to-inertia ratios b_wx, b_wy, b_wz of the angular velocity dynamics, 1/s.
    #[serde(deserialize_with = "exactly_three")]
    pub b_w: [f64; 3],
    /// The sign of tau_z in the z-rotation law.
    pub z_rotation: ZRotationLaw,
    /// Whether the lateral and rotational laws act before contact is detected. The paper's
    /// laws run all the time, and with a perfect estimate they do nothing in free space; with
    /// a real one they integrate its error (0.05-0.2 N m of tilt torque above the 0.02 N m
    /// deadband turns the hand 10 degrees in a few seconds, until the wrist strikes the
    /// table). `false`: before contact only the approach law acts.
    pub align_before_contact: bool,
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
    #[serde(deserialize_with = "exactly_three")]
    pub deadband_force: [f64; 3],
    /// Deadband on tau_x, tau_y, tau_z (hand frame), N m.
    #[serde(deserialize_with = "exactly_three")]
    pub deadband_torque: [f64; 3],
    /// Cutoff of the first-order low-pass applied before the deadband, Hz. 0 disables it.
    pub low_pass_hz: f64,
    /// Tare, s: the estimator averages the external joint torques over this long after a reset
    /// (the hand in free space, before any contact) and subtracts that mean, per joint, from
    /// then on, removing the sensors' zero and the calibration's static residual at the start
    /// pose. The readings are zero while it tares. 0 disables it (the paper has no tare).
    pub tare_time: f64,
    /// Zero tracking, s: while the hand is in free space (approaching, no contact pending, the
    /// reading under half the contact thresholds) the per-joint zero follows the external
    /// torques with this time constant, removing the sensors' drift since the tare and the
    /// calibration's slowly varying error along the approach. Capped so that it never hides
    /// more than half a contact threshold at the hand. 0 disables it (the paper has none), and
    /// so does a missing key (files written before it); otherwise in
    /// [[`MIN_ZERO_TRACKING_TIME`](limits::MIN_ZERO_TRACKING_TIME), [`MAX_ZERO_TRACKING_TIME`](limits::MAX_ZERO_TRACKING_TIME)].
    #[serde(default)]
    pub zero_tracking_time: f64,
    /// How the arm's motion is treated: `"quasi-static"` (the default, and a missing key) or
    /// `"momentum-observer"` ([`MotionModel`]).
    #[serde(default)]
    pub motion: MotionModel,
    /// Bandwidth K_O of the momentum observer, 1/s (used with `motion = "momentum-observer"`):
    /// the external torque reaches 63 % of a step in 1/K_O. In (0,
    /// [`MAX_OBSERVER_GAIN`](limits::MAX_OBSERVER_GAIN)]; a missing key is
    /// [`DEFAULT_OBSERVER_GAIN`].
    #[serde(default = "default_observer_gain")]
    pub observer_gain: f64,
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
    /// Contact is detected only once the contact test has held on every tick for this long, s
    /// (0: on the first tick). The arm's own motion lifts the estimate past the threshold for
    /// 10-20 ms at a time (a joint reversing, the fingers' vibration); a touch holds.
    pub contact_hold_time: f64,
    /// A touch too light for the contact test is confirmed when the hand force, smoothed over
    /// a fifth of this time, has stayed above [`FREE_SPACE_FRACTION`](crate::FREE_SPACE_FRACTION)
    /// (half) of its threshold
    /// ([`WrenchReading::steady_push_threshold`](crate::WrenchReading::steady_push_threshold))
    /// for this long, s, on a reading zeroed in free space (a tare or zero tracking; without one
    /// the sensors' drift is itself a steady force, and the test is off). A light object that
    /// slides away under the push never reaches the contact force. 0 = off (the paper has none).
    pub contact_sustained_time: f64,
    /// A contact the detector confirms before the hand has moved this far from where the
    /// attempt started, m, is refused: the attempt fails with
    /// [`FailureReason::SensedAtStart`](crate::FailureReason::SensedAtStart) and the hand holds
    /// still. Every start leaves at least [`MIN_START_GAP`](limits::MIN_START_GAP) before anything can be touched, so
    /// such a "contact" is the estimate's error at rest (a calibration that is off there, or the
    /// sensors' drift without a tare), or a hand that starts touching: in neither case is there
    /// anything to approach or close on. 0 disables the check (the paper has none).
    pub contact_min_travel: f64,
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
    /// Regulated rule: the bands are checked on the low-passed readings smoothed once more by
    /// a first-order low-pass at this cutoff, Hz (0: the readings themselves). The mean of
    /// the window is the readings' own.
    pub settle_low_pass_hz: f64,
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
    ("default", include_str!("../data/params/default.toml")),
    ("table1", include_str!("../data/params/table1.toml")),
    (
        "table1-published",
        include_str!("../data/params/table1-published.toml"),
    ),
    ("experiment", include_str!("../data/params/experiment.toml")),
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
    /// [`ControllerError::InputFile`], [`ControllerError::ParamsSyntax`] (unknown, missing or mistyped
    /// field, naming it), [`ControllerError::InvalidParameter`].
    pub fn from_toml_file(path: impl AsRef<Path>) -> Result<Self, ControllerError> {
        let path = path.as_ref();
        let text = tg_input::read_text(path, tg_input::limits::MAX_CONFIG_BYTES, "parameter file")?;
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

    /// Checks every value's range (the table of [`ControllerParams::parameters`]) and the
    /// rules that tie several fields together.
    ///
    /// # Errors
    /// [`ControllerError::InvalidParameter`] naming the first bad field, its value and what it
    /// must be.
    pub fn validate(&self) -> Result<(), ControllerError> {
        self.validate_in(table::IN_MEMORY)
    }

    /// Every parameter, in the order of the TOML files: its dotted key, unit and range.
    ///
    /// ```
    /// use tg_controller::ControllerParams;
    /// let force = ControllerParams::parameters()
    ///     .iter()
    ///     .find(|p| p.key() == "closing.contact_force")
    ///     .unwrap();
    /// assert_eq!((force.unit(), force.requirement().as_str()), ("N", "finite and > 0 N"));
    /// ```
    pub fn parameters() -> &'static [Param] {
        table::PARAMS
    }

    /// The parameter with this dotted key, e.g. `laws.v_dz`.
    ///
    /// # Errors
    /// [`ControllerError::UnknownParameter`], listing the section's fields.
    pub fn parameter(key: &str) -> Result<&'static Param, ControllerError> {
        table::lookup(key)
    }

    /// A parameter's value by dotted key.
    ///
    /// ```
    /// use tg_controller::{ControllerParams, ParamValue};
    /// let p = ControllerParams::named("table1").unwrap();
    /// assert_eq!(p.get("laws.alpha_vz").unwrap(), ParamValue::Number(0.4));
    /// assert_eq!(p.get("closing.rule").unwrap(), ParamValue::Choice("latched".into()));
    /// ```
    ///
    /// # Errors
    /// [`ControllerError::UnknownParameter`].
    pub fn get(&self, key: &str) -> Result<ParamValue, ControllerError> {
        Ok(table::lookup(key)?.get(self))
    }

    /// Sets a parameter by dotted key, checked against its own range ([`Param::set`]); call
    /// [`ControllerParams::validate`] once every change is made, for the bounds that name
    /// another parameter and the cross-field rules.
    ///
    /// ```
    /// use tg_controller::{ControllerParams, ParamValue};
    /// let mut p = ControllerParams::default();
    /// p.set("laws.v_dz", ParamValue::Number(0.01)).unwrap();
    /// assert_eq!(p.laws.v_dz, 0.01);
    /// let err = p.set("closing.contact_force", ParamValue::Number(-1.0)).unwrap_err();
    /// assert!(err.to_string().contains("closing.contact_force = -1"), "{err}");
    /// ```
    ///
    /// # Errors
    /// [`ControllerError::UnknownParameter`], [`ControllerError::InvalidParameter`],
    /// [`ControllerError::ParameterType`]; `self` is unchanged on error.
    pub fn set(&mut self, key: &str, value: ParamValue) -> Result<(), ControllerError> {
        table::lookup(key)?.set(self, value)
    }

    fn validate_in(&self, file: &str) -> Result<(), ControllerError> {
        table::check_ranges(self, file)?;
        let (l, e, c, s) = (&self.laws, &self.estimator, &self.closing, &self.safety);
        // The rules that tie fields together, as (broken, the field named, its value, the rule).
        let rules = [
            // The tare must end before the hand can reach anything: the approach moves the hand
            // at most v_dz (the speed cap bounds it too) while the estimator reads zero, and a
            // contact made then would be averaged into the offset and subtracted from every
            // later reading.
            (
                e.tare_time * l.v_dz.min(s.max_linear_speed) > MAX_TARE_TRAVEL,
                "estimator.tare_time",
                e.tare_time,
                "short enough that the hand travels at most MAX_TARE_TRAVEL = 5 mm during the \
                 tare (tare_time * laws.v_dz <= 0.005 m)",
            ),
            // The regulated contact force must be one the safety limit lets the hand reach.
            (
                1.0 / l.alpha_vz >= s.force_limit,
                "laws.alpha_vz",
                l.alpha_vz,
                "large enough that the set force 1/alpha_vz is below safety.force_limit",
            ),
            // A grasp must be distinguishable from closing on nothing.
            (
                c.min_grasp_closure >= c.full_closure,
                "closing.min_grasp_closure",
                c.min_grasp_closure,
                "below closing.full_closure",
            ),
            // The regulated rule must get to close before the attempt gives up.
            (
                c.rule == ClosingRule::Regulated && c.regulation_timeout > c.grasp_timeout,
                "closing.regulation_timeout",
                c.regulation_timeout,
                "at most closing.grasp_timeout",
            ),
        ];
        match rules.into_iter().find(|rule| rule.0) {
            Some((_, field, value, rule)) => Err(ControllerError::InvalidParameter {
                file: file.to_string(),
                field: field.to_string(),
                value,
                requirement: rule.to_string(),
            }),
            None => Ok(()),
        }
    }
}
