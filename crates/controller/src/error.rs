//! The controller's error type, and the reasons carried by its fault and failure states.

use std::fmt;

use tg_kinematics::KinematicsError;

/// Everything that can go wrong when building a controller or loading its parameters.
///
/// Each variant names its culprit (file, field, joint or argument). Bad input during a control
/// tick is not an error of [`TactileController::step`](crate::TactileController::step): it gives
/// a [`GraspStatus::Fault`](crate::GraspStatus::Fault) state carrying a [`FaultReason`] and a zero
/// joint velocity command.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum ControllerError {
    /// A parameter file could not be read: missing, not a regular file, over
    /// [`tg_input::limits::MAX_CONFIG_BYTES`], or not UTF-8.
    #[error(transparent)]
    InputFile(#[from] tg_input::InputFileError),
    /// A parameter file is not valid TOML, has an unknown or missing field, or a value of the
    /// wrong type. `message` is the TOML parser's, which names the field and the line.
    #[error("invalid parameter file {file}: {message}")]
    ParamsSyntax {
        /// The file path, or `bundled '<name>'` for a bundled set.
        file: String,
        /// The parser's message, naming the field.
        message: String,
    },
    /// A parameter value outside its valid range.
    #[error("invalid parameter {field} = {value} in {file}: must be {requirement}")]
    InvalidParameter {
        /// The file path, `bundled '<name>'`, or `in-memory parameters`.
        file: String,
        /// The dotted field name, e.g. `laws.alpha_vz`.
        field: String,
        /// The value given.
        value: f64,
        /// What the value must satisfy: generated from the parameter's range and unit
        /// ([`Param::requirement`](crate::Param::requirement)), or a cross-field rule.
        requirement: String,
    },
    /// A dotted parameter name that is not one of
    /// [`ControllerParams::parameters`](crate::ControllerParams::parameters).
    #[error("unknown parameter '{key}' ({known})")]
    UnknownParameter {
        /// The name given.
        key: String,
        /// What there is: the section's fields, or the sections.
        known: String,
    },
    /// A value of the wrong kind for a parameter, or a choice that is not one of its names.
    #[error("parameter '{key}' must be {expected}, got {got}")]
    ParameterType {
        /// The dotted name.
        key: String,
        /// What it takes, e.g. `a number` or `one of 'latched', ...`.
        expected: String,
        /// What was given.
        got: String,
    },
    /// [`ControllerParams::named`](crate::ControllerParams::named) with a name that is not bundled.
    #[error("unknown parameter set '{name}' (bundled: {available})")]
    UnknownParameterSet {
        /// The name asked for.
        name: String,
        /// The bundled names, comma separated.
        available: String,
    },
    /// The bias model does not fit the robot.
    #[error("bias model '{kind}': {what} has length {actual}, the robot has {expected} joints")]
    BiasModelDimension {
        /// [`BiasModel::kind_name`](tg_calibration::BiasModel::kind_name).
        kind: &'static str,
        /// `dof` or `residual_std`.
        what: &'static str,
        /// The robot's number of joints.
        expected: usize,
        /// The bias model's.
        actual: usize,
    },
    /// The bias model's workspace ([`BiasModel::workspace`](tg_calibration::BiasModel::workspace))
    /// does not fit the model: a [`BiasModel`](tg_calibration::BiasModel) implementation whose
    /// `workspace()` and `workspace_shape()` disagree.
    #[error("bias model '{kind}': {source}")]
    BiasWorkspace {
        /// [`BiasModel::kind_name`](tg_calibration::BiasModel::kind_name).
        kind: &'static str,
        /// The calibration crate's [`CalibrationError::WorkspaceMismatch`](tg_calibration::CalibrationError::WorkspaceMismatch).
        #[source]
        source: tg_calibration::CalibrationError,
    },
    /// A residual standard deviation that is negative or not finite.
    #[error(
        "bias model '{kind}': residual_std of joint '{joint}' is {value} (must be finite and >= 0)"
    )]
    InvalidResidualStd {
        /// [`BiasModel::kind_name`](tg_calibration::BiasModel::kind_name).
        kind: &'static str,
        /// The joint's URDF name.
        joint: String,
        /// The value.
        value: f64,
    },
    /// A control rate that is not a finite positive number.
    #[error("invalid control rate {rate_hz} Hz (must be finite and > 0)")]
    InvalidRate {
        /// The rate given.
        rate_hz: f64,
    },
    /// Invalid input to a call that reports errors (the estimator or the mapper on their own).
    #[error("invalid input: {reason}")]
    Input {
        /// What is wrong with it.
        reason: FaultReason,
    },
    /// An error of the kinematics crate.
    #[error(transparent)]
    Kinematics(#[from] KinematicsError),
    /// A state snapshot ([`TactileController::restore`](crate::TactileController::restore))
    /// that is not one of this build's format, version or controller.
    #[error("cannot restore the controller's state: {reason}")]
    Snapshot {
        /// What is wrong with it.
        reason: String,
    },
}

/// Why the controller is in [`GraspStatus::Fault`](crate::GraspStatus::Fault): the input could not
/// be trusted, so the command is zero joint velocity (the fingers hold their last target).
///
/// A fault latches until [`TactileController::reset`](crate::TactileController::reset).
#[derive(Clone, Copy, Debug, PartialEq)]
#[non_exhaustive]
pub enum FaultReason {
    /// An input slice (`q`, `qd`, `tau_s`), the bias model's `residual_std`, or the command buffer
    /// has the wrong length.
    WrongLength {
        /// The argument.
        argument: &'static str,
        /// The robot's number of joints.
        expected: usize,
        /// The length given.
        actual: usize,
    },
    /// An input holds NaN or an infinity (`t`, `q`, `qd`, `tau_s`, `finger_closure`, or the bias
    /// model's `tau_bias` prediction or `residual_std`).
    NonFinite {
        /// The argument.
        argument: &'static str,
        /// The first offending index (0 for scalars).
        index: usize,
    },
    /// The sample's time did not advance past the previous sample's.
    TimeNotAdvancing {
        /// This sample's time, s.
        t: f64,
        /// The previous sample's time, s.
        previous: f64,
    },
    /// The gap since the previous sample exceeds `safety.input_timeout`.
    InputTimeout {
        /// The gap, s.
        gap: f64,
        /// The allowed gap, s.
        timeout: f64,
    },
    /// The estimate or the command could not be computed as finite numbers (a guard: it should
    /// not happen once the inputs passed their checks).
    NumericalFailure,
    /// A finite input outside the range it can physically have (`finger_closure`), most likely
    /// a value in other units.
    OutOfRange {
        /// The argument.
        argument: &'static str,
        /// The value given.
        value: f64,
        /// The smallest value accepted.
        min: f64,
        /// The largest value accepted.
        max: f64,
    },
}

impl fmt::Display for FaultReason {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            FaultReason::WrongLength {
                argument,
                expected,
                actual,
            } => write!(f, "'{argument}' has length {actual}, expected {expected}"),
            FaultReason::NonFinite { argument, index } => {
                write!(f, "'{argument}' holds a non-finite value at index {index}")
            }
            FaultReason::TimeNotAdvancing { t, previous } => {
                write!(
                    f,
                    "time {t} s does not advance past the previous sample's {previous} s"
                )
            }
            FaultReason::InputTimeout { gap, timeout } => {
                write!(
                    f,
                    "stale input: {gap} s since the previous sample (timeout {timeout} s)"
                )
            }
            FaultReason::NumericalFailure => write!(f, "the estimate or the command is not finite"),
            FaultReason::OutOfRange {
                argument,
                value,
                min,
                max,
            } => write!(f, "'{argument}' is {value}, outside [{min}, {max}]"),
        }
    }
}

/// Why a grasp attempt ended in [`GraspStatus::Failed`](crate::GraspStatus::Failed). The hand holds
/// still (zero joint velocity) until [`TactileController::reset`](crate::TactileController::reset).
#[derive(Clone, Copy, Debug, PartialEq)]
#[non_exhaustive]
pub enum FailureReason {
    /// The fingers closed fully without meeting an object: the object is not between them.
    Missed,
    /// The fingers closed fully after a grasp: the object slipped out.
    Dropped,
    /// The sensed force or torque exceeded its safety limit; the hand backed off first.
    ForceLimit {
        /// |f| when the limit tripped, N.
        force: f64,
        /// |tau| when the limit tripped, N m.
        torque: f64,
    },
    /// No contact within `closing.approach_timeout`.
    NoContact,
    /// No grasp within `closing.grasp_timeout` after the first contact.
    GraspTimeout,
    /// The contact detector fired before the hand had moved `closing.contact_min_travel` from
    /// its start: the estimate at rest is off (tare, or recalibrate), or the hand starts
    /// touching something. Refused rather than acted on.
    SensedAtStart {
        /// |f| of the low-passed hand wrench when the detector fired, N.
        force: f64,
        /// How far the hand had moved from its start, m.
        travel: f64,
    },
}

impl fmt::Display for FailureReason {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            FailureReason::Missed => write!(f, "missed: the fingers closed on nothing"),
            FailureReason::Dropped => {
                write!(f, "dropped: the fingers closed fully after the grasp")
            }
            FailureReason::ForceLimit { force, torque } => write!(
                f,
                "force limit: |f| = {force:.3} N, |tau| = {torque:.4} N m; backed off and stopped"
            ),
            FailureReason::NoContact => write!(f, "no contact within the approach timeout"),
            FailureReason::GraspTimeout => write!(f, "no grasp within the grasp timeout"),
            FailureReason::SensedAtStart { force, travel } => write!(
                f,
                "sensed at start: contact detected at |f| = {force:.3} N after {:.2} mm of \
                 travel, before the hand could reach anything; the estimate at rest is off \
                 (tare, or recalibrate) or the hand starts touching",
                1000.0 * travel
            ),
        }
    }
}
