//! Why a joint-state message was refused, and why the live loop stopped commanding motion.

/// A joint-state message that cannot be a measurement of the arm. Each names the field
/// (`stamp`, `arrival`, `name`, `position`, `velocity`, `effort`) and, where there is one, the
/// joint. Offering one latches a [`LiveFault::Input`].
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum LiveInputError {
    /// The header stamp or the arrival time is not a finite time.
    #[error("joint state: {field} is {value} s, not a finite time")]
    Time {
        /// `stamp` or `arrival`.
        field: &'static str,
        /// The value.
        value: f64,
    },
    /// A value array whose length is not the number of names.
    #[error(
        "joint state: {field} has {got} values for {names} names (joint {joint} has no {field})"
    )]
    Length {
        /// `position`, `velocity` or `effort`.
        field: &'static str,
        /// Its length.
        got: usize,
        /// The number of names.
        names: usize,
        /// The first of the arm's joints the field has no value for.
        joint: String,
    },
    /// One of the arm's (or fingers') joints is not among the message's names.
    #[error("joint state: joint {joint} is missing from name ({names} names: {listed})")]
    MissingJoint {
        /// The joint's name.
        joint: String,
        /// How many names the message has.
        names: usize,
        /// The names, comma-separated (the first few).
        listed: String,
    },
    /// A name given twice.
    #[error("joint state: joint {joint} appears twice in name")]
    DuplicateName {
        /// The joint's name.
        joint: String,
    },
    /// More names than the arm reads ([`crate::MAX_NAMES`]).
    #[error("joint state: {names} names, at most {max} are read")]
    TooManyNames {
        /// How many.
        names: usize,
        /// The most accepted.
        max: usize,
    },
    /// A NaN or an infinity.
    #[error("joint state: {field} of joint {joint} is {value}, not a finite number")]
    NonFinite {
        /// `position`, `velocity` or `effort`.
        field: &'static str,
        /// The joint's name.
        joint: String,
        /// The value.
        value: f64,
    },
    /// A value outside the physical range of a real arm ([`tg_calibration::limits`]).
    #[error(
        "joint state: {field} of joint {joint} is {value} {unit}, outside the range \
         |{field}| <= {limit} {unit} of a real arm (a unit error, such as degrees for radians, \
         or a field that is not what it claims)"
    )]
    OutOfRange {
        /// `position`, `velocity` or `effort`.
        field: &'static str,
        /// Its unit.
        unit: &'static str,
        /// The joint's name.
        joint: String,
        /// The value.
        value: f64,
        /// The largest magnitude accepted.
        limit: f64,
    },
}

impl LiveInputError {
    /// The field at fault: `stamp`, `arrival`, `name`, `position`, `velocity` or `effort`.
    pub fn field(&self) -> &'static str {
        match self {
            LiveInputError::Time { field, .. }
            | LiveInputError::Length { field, .. }
            | LiveInputError::NonFinite { field, .. }
            | LiveInputError::OutOfRange { field, .. } => field,
            LiveInputError::MissingJoint { .. }
            | LiveInputError::DuplicateName { .. }
            | LiveInputError::TooManyNames { .. } => "name",
        }
    }

    /// The joint at fault, if one is.
    pub fn joint(&self) -> Option<&str> {
        match self {
            LiveInputError::Length { joint, .. }
            | LiveInputError::MissingJoint { joint, .. }
            | LiveInputError::DuplicateName { joint }
            | LiveInputError::NonFinite { joint, .. }
            | LiveInputError::OutOfRange { joint, .. } => Some(joint),
            LiveInputError::Time { .. } | LiveInputError::TooManyNames { .. } => None,
        }
    }
}

/// Why the live loop latched a fault: from then on it commands zero joint velocity (the finger
/// target held) until it is made again.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum LiveFault {
    /// A joint-state message that is not a measurement.
    #[error("input: {0}")]
    Input(#[from] LiveInputError),
    /// A message the transport could not read (a field that is not numbers).
    #[error("input: {0}")]
    Malformed(String),
    /// No fresh joint state for longer than the deadline.
    #[error(
        "watchdog: no fresh joint state for {:.1} ms (deadline {:.1} ms: {periods} control \
         periods); the driver stopped publishing or its messages arrive too late",
        age * 1e3,
        deadline * 1e3
    )]
    Watchdog {
        /// Time since the newest fresh sample arrived, s.
        age: f64,
        /// The deadline, s.
        deadline: f64,
        /// The deadline in control periods.
        periods: f64,
    },
    /// A joint's effort did not change over the effort check: no torque sensor reads that.
    #[error(
        "effort of joint {joint} constant at {value} N m over {window} s: no torque sensor \
         reads one value, so the joint state's effort is not the measured joint torque; {hint}"
    )]
    ConstantEffort {
        /// The joint.
        joint: String,
        /// The one value, N m.
        value: f64,
        /// The check's length, s.
        window: f64,
        /// Where the measured torques are (the driver's parameter or topic).
        hint: String,
    },
    /// The policy wrote a command that is not a number.
    #[error("command: {field} of joint {joint} is {value}, not a finite number")]
    Command {
        /// `joint_velocity` or `finger`.
        field: &'static str,
        /// The joint index (0 for the finger).
        joint: usize,
        /// The value.
        value: f64,
    },
    /// The controller faulted on its own input checks.
    #[error("controller: {0}")]
    Controller(String),
}
