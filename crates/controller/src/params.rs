//! Controller parameters: the paper's gains (Table I), the estimator, finger closing, lift and
//! safety, loaded from TOML files (`data/params/*.toml`).

use std::path::Path;

use serde::{Deserialize, Serialize};
use tg_kinematics::{nalgebra, Damping};

use crate::error::ControllerError;

/// Upper bound of `safety.max_linear_speed`, m/s: the Mico's commonly quoted maximum Cartesian
/// speed (20 cm/s; `FACTS.md` section 6, not verified against a Kinova document). Every other
/// hand speed (`laws.v_dz`, `lift.speed`, `safety.retreat_speed`) is bounded by the cap itself.
pub const MAX_HAND_LINEAR_SPEED: f64 = 0.2;
/// Upper bound of `safety.max_angular_speed`, rad/s: the wrist joints' URDF velocity limit
/// (48 deg/s); one wrist joint alone turns the hand this fast.
pub const MAX_HAND_ANGULAR_SPEED: f64 = 0.8378;
/// Upper bound of `estimator.tare_time`, s.
pub const MAX_TARE_TIME: f64 = 1.0;
/// Lower bound of a non-zero `estimator.zero_tracking_time`, s: a faster zero would follow the
/// first rise of a touch itself (the tracking stops at half the contact threshold, and a 1 s
/// time constant follows a rise that takes 50 ms to get there by under 5 %).
pub const MIN_ZERO_TRACKING_TIME: f64 = 1.0;
/// Upper bound of `estimator.zero_tracking_time`, s: the sensors' drift (120 s time constant
/// in the simulation) must still be followed.
pub const MAX_ZERO_TRACKING_TIME: f64 = 60.0;
/// Upper bound of `closing.contact_hold_time`, s: a touch confirmed later than this has already
/// pressed for a second at the approach speed.
pub const MAX_CONTACT_HOLD_TIME: f64 = 1.0;
/// Upper bound of `closing.contact_sustained_time`, s: a sixth of the default approach
/// timeout, so a steady push is still confirmed before the approach gives up.
pub const MAX_CONTACT_SUSTAINED_TIME: f64 = 10.0;
/// The farthest the hand may travel during the tare, m: `tare_time * v_dz` must not exceed it.
/// Every start must leave at least [`MIN_START_GAP`] between the palm and the object, so the
/// tare window always closes before the hand can touch anything (on a real arm too: place the
/// hand at least that far from the object).
pub const MAX_TARE_TRAVEL: f64 = 0.005;
/// The smallest palm-to-object gap a start may have, m (twice [`MAX_TARE_TRAVEL`]). The
/// simulation's object files are checked against the same figure (`tg_sim::MIN_START_GAP`).
pub const MIN_START_GAP: f64 = 0.01;
/// Upper bound of `closing.contact_min_travel`, m (half of [`MIN_START_GAP`]): the check must
/// end before the approach can reach an object placed by the rules.
pub const MAX_CONTACT_MIN_TRAVEL: f64 = 0.005;
/// Upper bound of `safety.force_limit`, N: about what the 80 N m shoulder can push at the
/// Mico's 0.7 m reach (114 N), and below the fingers' 120 N actuator.
pub const MAX_FORCE_LIMIT: f64 = 100.0;
/// Upper bound of `safety.torque_limit`, N m: the wrist joints' effort limit.
pub const MAX_TORQUE_LIMIT: f64 = 20.0;
/// Upper bound of the feedback gains `alpha_*` (per N or per N m). At the force limit a gain of
/// 10 asks for 1000 m/s^2; the speed caps bound the result anyway, larger gains only chatter.
pub const MAX_GAIN: f64 = 10.0;
/// Upper bound of |beta_wz|, m: a lever arm larger than the hand is not a torque-per-force.
pub const MAX_BETA_WZ: f64 = 0.5;
/// Upper bound of the damping-to-inertia ratios `b_v`, `b_w`, 1/s: at the real Mico's 100 Hz
/// command rate b dt stays at or below 1, where the discretised velocity dynamics are well damped.
pub const MAX_DAMPING_RATIO: f64 = 100.0;
/// Upper bound of `estimator.low_pass_hz`: the Nyquist frequency of 1 kHz sampling.
pub const MAX_LOW_PASS_HZ: f64 = 500.0;
/// Upper bound of `safety.retreat_time`, s (at most 5 cm of retreat at 1 cm/s).
pub const MAX_RETREAT_TIME: f64 = 5.0;
/// Upper bound of `lift.height`, m.
pub const MAX_LIFT_HEIGHT: f64 = 0.5;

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
    /// [[`MIN_ZERO_TRACKING_TIME`], [`MAX_ZERO_TRACKING_TIME`]].
    #[serde(default)]
    pub zero_tracking_time: f64,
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
    /// still. Every start leaves at least [`MIN_START_GAP`] before anything can be touched, so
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
    (
        "experiment",
        include_str!("../data/params/experiment.toml"),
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
    /// [`ControllerError::InputFile`], [`ControllerError::ParamsSyntax`] (unknown, missing or mistyped
    /// field, naming it), [`ControllerError::InvalidParameter`].
    pub fn from_toml_file(path: impl AsRef<Path>) -> Result<Self, ControllerError> {
        let path = path.as_ref();
        let text = tg_input::read_text(path, tg_input::MAX_CONFIG_BYTES, "parameter file")?;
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
        // The speed caps first: other fields are bounded by them.
        let checks: &[(&str, f64, Requirement)] = &[
            (
                "safety.max_linear_speed",
                s.max_linear_speed,
                PositiveAtMost(MAX_HAND_LINEAR_SPEED, "finite, in (0, 0.2] m/s"),
            ),
            (
                "safety.max_angular_speed",
                s.max_angular_speed,
                PositiveAtMost(MAX_HAND_ANGULAR_SPEED, "finite, in (0, 0.8378] rad/s"),
            ),
            (
                "laws.v_dz",
                l.v_dz,
                In(
                    0.0,
                    s.max_linear_speed,
                    "finite, in [0, safety.max_linear_speed] m/s",
                ),
            ),
            (
                "laws.alpha_vx",
                l.alpha_vx,
                In(0.0, MAX_GAIN, "finite, in [0, 10]"),
            ),
            (
                "laws.alpha_vy",
                l.alpha_vy,
                In(0.0, MAX_GAIN, "finite, in [0, 10]"),
            ),
            (
                "laws.alpha_vz",
                l.alpha_vz,
                PositiveAtMost(MAX_GAIN, "finite, in (0, 10] 1/N"),
            ),
            (
                "laws.alpha_wx",
                l.alpha_wx,
                In(0.0, MAX_GAIN, "finite, in [0, 10]"),
            ),
            (
                "laws.alpha_wy",
                l.alpha_wy,
                In(0.0, MAX_GAIN, "finite, in [0, 10]"),
            ),
            (
                "laws.alpha_wz",
                l.alpha_wz,
                In(0.0, MAX_GAIN, "finite, in [0, 10]"),
            ),
            (
                "laws.beta_wz",
                l.beta_wz,
                In(-MAX_BETA_WZ, MAX_BETA_WZ, "finite, in [-0.5, 0.5] m"),
            ),
            (
                "laws.b_v[0]",
                l.b_v[0],
                In(0.0, MAX_DAMPING_RATIO, "finite, in [0, 100] 1/s"),
            ),
            (
                "laws.b_v[1]",
                l.b_v[1],
                In(0.0, MAX_DAMPING_RATIO, "finite, in [0, 100] 1/s"),
            ),
            (
                "laws.b_v[2]",
                l.b_v[2],
                In(0.0, MAX_DAMPING_RATIO, "finite, in [0, 100] 1/s"),
            ),
            (
                "laws.b_w[0]",
                l.b_w[0],
                In(0.0, MAX_DAMPING_RATIO, "finite, in [0, 100] 1/s"),
            ),
            (
                "laws.b_w[1]",
                l.b_w[1],
                In(0.0, MAX_DAMPING_RATIO, "finite, in [0, 100] 1/s"),
            ),
            (
                "laws.b_w[2]",
                l.b_w[2],
                In(0.0, MAX_DAMPING_RATIO, "finite, in [0, 100] 1/s"),
            ),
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
            (
                "estimator.low_pass_hz",
                e.low_pass_hz,
                In(0.0, MAX_LOW_PASS_HZ, "finite, in [0, 500] Hz"),
            ),
            (
                "estimator.tare_time",
                e.tare_time,
                In(0.0, MAX_TARE_TIME, "finite, in [0, 1] s"),
            ),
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
                "closing.contact_hold_time",
                c.contact_hold_time,
                In(0.0, MAX_CONTACT_HOLD_TIME, "finite, in [0, 1] s"),
            ),
            (
                "closing.contact_sustained_time",
                c.contact_sustained_time,
                In(0.0, MAX_CONTACT_SUSTAINED_TIME, "finite, in [0, 10] s"),
            ),
            (
                "closing.contact_min_travel",
                c.contact_min_travel,
                In(0.0, MAX_CONTACT_MIN_TRAVEL, "finite, in [0, 0.005] m"),
            ),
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
                "closing.settle_low_pass_hz",
                c.settle_low_pass_hz,
                In(0.0, MAX_LOW_PASS_HZ, "finite, in [0, 500] Hz"),
            ),
            (
                "closing.regulation_timeout",
                c.regulation_timeout,
                PositiveOrInfinite,
            ),
            (
                "closing.speed",
                c.speed,
                PositiveAtMost(10.0, "finite, in (0, 10] per second"),
            ),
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
            (
                "lift.speed",
                self.lift.speed,
                In(
                    0.0,
                    s.max_linear_speed,
                    "finite, in [0, safety.max_linear_speed] m/s",
                ),
            ),
            (
                "lift.height",
                self.lift.height,
                In(0.0, MAX_LIFT_HEIGHT, "finite, in [0, 0.5] m"),
            ),
            ("lift.weigh_delay", self.lift.weigh_delay, NonNegative),
            (
                "safety.force_limit",
                s.force_limit,
                PositiveAtMost(MAX_FORCE_LIMIT, "finite, in (0, 100] N"),
            ),
            (
                "safety.torque_limit",
                s.torque_limit,
                PositiveAtMost(MAX_TORQUE_LIMIT, "finite, in (0, 20] N m"),
            ),
            (
                "safety.retreat_speed",
                s.retreat_speed,
                In(
                    0.0,
                    s.max_linear_speed,
                    "finite, in [0, safety.max_linear_speed] m/s",
                ),
            ),
            (
                "safety.retreat_angular_speed",
                s.retreat_angular_speed,
                In(
                    0.0,
                    s.max_angular_speed,
                    "finite, in [0, safety.max_angular_speed] rad/s",
                ),
            ),
            (
                "safety.retreat_time",
                s.retreat_time,
                In(0.0, MAX_RETREAT_TIME, "finite, in [0, 5] s"),
            ),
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
        if e.zero_tracking_time != 0.0
            && !(MIN_ZERO_TRACKING_TIME..=MAX_ZERO_TRACKING_TIME).contains(&e.zero_tracking_time)
        {
            return Err(ControllerError::InvalidParameter {
                file: file.to_string(),
                field: "estimator.zero_tracking_time".to_string(),
                value: e.zero_tracking_time,
                requirement: "0 (off) or finite, in [1, 60] s",
            });
        }
        // The tare must end before the hand can reach anything: the approach moves the hand at
        // most v_dz (the speed cap bounds it too) while the estimator reads zero, and a contact
        // made then would be averaged into the offset and subtracted from every later reading.
        let tare_travel = e.tare_time * l.v_dz.min(s.max_linear_speed);
        if tare_travel > MAX_TARE_TRAVEL {
            return Err(ControllerError::InvalidParameter {
                file: file.to_string(),
                field: "estimator.tare_time".to_string(),
                value: e.tare_time,
                requirement: "short enough that the hand travels at most MAX_TARE_TRAVEL = 5 mm \
                              during the tare (tare_time * laws.v_dz <= 0.005 m)",
            });
        }
        // The regulated contact force must be one the safety limit lets the hand reach.
        if 1.0 / l.alpha_vz >= s.force_limit {
            return Err(ControllerError::InvalidParameter {
                file: file.to_string(),
                field: "laws.alpha_vz".to_string(),
                value: l.alpha_vz,
                requirement: "large enough that the set force 1/alpha_vz is below \
                              safety.force_limit",
            });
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
    NonNegative,
    Positive,
    PositiveOrInfinite,
    Fraction,
    /// Finite and in `[lo, hi]`; the text says so in the field's units.
    In(f64, f64, &'static str),
    /// Finite and in `(0, hi]`.
    PositiveAtMost(f64, &'static str),
}

impl Requirement {
    fn holds(self, v: f64) -> bool {
        match self {
            Requirement::In(lo, hi, _) => v.is_finite() && v >= lo && v <= hi,
            Requirement::PositiveAtMost(hi, _) => v.is_finite() && v > 0.0 && v <= hi,
            Requirement::NonNegative => v.is_finite() && v >= 0.0,
            Requirement::Positive => v.is_finite() && v > 0.0,
            Requirement::PositiveOrInfinite => v > 0.0,
            Requirement::Fraction => v.is_finite() && (0.0..=1.0).contains(&v),
        }
    }

    fn text(self) -> &'static str {
        match self {
            Requirement::In(_, _, text) | Requirement::PositiveAtMost(_, text) => text,
            Requirement::NonNegative => "finite and >= 0",
            Requirement::Positive => "finite and > 0",
            Requirement::PositiveOrInfinite => "> 0 (inf allowed)",
            Requirement::Fraction => "in [0, 1]",
        }
    }
}
