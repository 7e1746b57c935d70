//! The one error type of the calibration crate.

use std::path::PathBuf;

use tg_kinematics::KinematicsError;

/// Everything that can go wrong when loading data or models, training or evaluating.
///
/// Every variant names its culprit: the file, line and column of a CSV, the tensor of a model
/// file, the field of a configuration, the joint of a fit. Model-file errors carry `file`, which
/// is the path given to [`crate::AnyBiasModel::load`] or `<memory>` for
/// [`crate::AnyBiasModel::from_bytes`].
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum CalibrationError {
    /// A file could not be read or written.
    #[error("cannot access {path}: {source}")]
    Io {
        /// The file.
        path: PathBuf,
        /// The operating-system error.
        #[source]
        source: std::io::Error,
    },
    /// A data file could not be read: not a regular file, over its size bound, or an OS error.
    #[error(transparent)]
    InputFile(#[from] tg_input::InputFileError),
    /// A CSV data file is malformed.
    #[error("{path}:{line}: column '{column}': {message}")]
    Csv {
        /// The file (or the name given to the reader).
        path: PathBuf,
        /// 1-based line number (the header is line 1).
        line: usize,
        /// Column name from the header, or its 1-based index when the header itself is at fault.
        column: String,
        /// What is wrong.
        message: String,
    },
    /// An input slice or buffer of the wrong length.
    #[error("argument '{argument}' has length {actual}, expected {expected}")]
    DimensionMismatch {
        /// The argument.
        argument: &'static str,
        /// The length required.
        expected: usize,
        /// The length given.
        actual: usize,
    },
    /// A [`crate::BiasWorkspace`] made for a model of another shape than the one it was given
    /// to (kind, dof, number of networks, layer widths, buffer length or kinematics workspace).
    #[error("bias workspace mismatch in {what}: the model is a {model}, the workspace was made for a {workspace}; make the workspace with this model's workspace()")]
    WorkspaceMismatch {
        /// What differs first: `kind`, `dof`, `number of networks`, `layer widths`,
        /// `buffer length` or `kinematics workspace`.
        what: &'static str,
        /// The model's [`crate::WorkspaceShape`], displayed.
        model: String,
        /// The workspace's shape, displayed.
        workspace: String,
    },
    /// A NaN or infinity in input data.
    #[error("'{field}' holds a non-finite value at sample {sample}, joint {joint}")]
    NonFiniteData {
        /// The buffer ("t", "q", "qd", "tau", or an argument name).
        field: &'static str,
        /// 0-based sample (row) index.
        sample: usize,
        /// 0-based joint (column) index.
        joint: usize,
    },
    /// A value outside its physical range in input data (see [`crate::limits`]).
    #[error("'{field}' value {value} at sample {sample}, joint {joint} is outside its range (|{field}| <= {limit})")]
    OutOfRange {
        /// The buffer ("t", "q", "qd", "tau").
        field: &'static str,
        /// 0-based sample (row) index.
        sample: usize,
        /// 0-based joint (column) index.
        joint: usize,
        /// The value found.
        value: f64,
        /// The largest magnitude accepted.
        limit: f64,
    },
    /// Joint samples that cannot be a real arm's measurements: an effort that never changes
    /// (an unfilled driver field), a value past its physical range
    /// ([`crate::plausibility`]).
    #[error(transparent)]
    Implausible(#[from] crate::plausibility::PlausibilityError),
    /// A data set with too few samples for the operation.
    #[error("{what}: needs at least {needed} samples, has {actual}")]
    NotEnoughData {
        /// What needed the data.
        what: &'static str,
        /// The minimum.
        needed: usize,
        /// What was given.
        actual: usize,
    },
    /// A configuration or constructor argument out of range.
    #[error("invalid '{field}': {message}")]
    InvalidConfig {
        /// The field or argument.
        field: &'static str,
        /// What is wrong.
        message: String,
    },
    /// A training configuration file that is not valid TOML, or has an unknown or mistyped
    /// field (the parser's message names it and the line).
    #[error("invalid training configuration {file}: {message}")]
    ConfigSyntax {
        /// The file.
        file: PathBuf,
        /// The parser's message.
        message: String,
    },
    /// A training configuration file with a value out of its range.
    #[error("invalid training configuration {file}: '{field}': {message}")]
    InvalidConfigFile {
        /// The file.
        file: PathBuf,
        /// The field.
        field: &'static str,
        /// What is wrong.
        message: String,
    },
    /// Training diverged: a non-finite loss, or a validation MSE past
    /// [`crate::limits::DIVERGENCE_FACTOR`] times its reference. The model is discarded.
    #[error("training of the {kind} model diverged at epoch {epoch}: {message}; lower the learning rate")]
    Diverged {
        /// The model kind.
        kind: &'static str,
        /// The 1-based epoch at which it was detected.
        epoch: usize,
        /// What was seen (the loss or the validation MSE and its bound).
        message: String,
    },
    /// A robot is needed (model-based kind) but none was given, or the file names no robot that
    /// can be rebuilt.
    #[error("the {kind} bias model needs a robot: {message}")]
    RobotRequired {
        /// The model kind.
        kind: &'static str,
        /// What to do.
        message: String,
    },
    /// The robot given does not match the data or the model (number or names of joints).
    #[error("robot mismatch: {message}")]
    RobotMismatch {
        /// What differs.
        message: String,
    },
    /// The robot description stored in a model file cannot be read (a URDF that does not
    /// parse, exceeds the URDF limits, or has no chain between the stored links): the model is
    /// refused rather than used with whatever robot the caller has.
    #[error("{file}: the robot stored in the model cannot be read ({message}); {used}")]
    UnreadableRobot {
        /// The model file.
        file: PathBuf,
        /// What the URDF loader said.
        message: String,
        /// The robot the caller offered, or that none was.
        used: String,
    },
    /// The least-squares fit of the model-based baseline failed for one joint.
    #[error("least-squares fit of joint {joint} failed: {message}")]
    FitFailed {
        /// 0-based joint index.
        joint: usize,
        /// What happened.
        message: String,
    },
    /// An error from the kinematics crate (gravity, Jacobians, URDF).
    #[error(transparent)]
    Kinematics(#[from] KinematicsError),
    /// The file is not a readable safetensors file (bad header, truncated data).
    #[error("{file}: not a valid safetensors file: {message}")]
    Safetensors {
        /// The model file.
        file: PathBuf,
        /// What the safetensors parser said.
        message: String,
    },
    /// The file is a safetensors file but not a tactile-grasp bias model, or a metadata entry
    /// is missing or unreadable.
    #[error("{file}: metadata '{key}': {message}")]
    BadMetadata {
        /// The model file.
        file: PathBuf,
        /// The `__metadata__` key.
        key: String,
        /// What is wrong.
        message: String,
    },
    /// A `format_version` this build cannot read.
    #[error("{file}: unsupported format_version '{found}' (this build reads version {supported})")]
    UnsupportedVersion {
        /// The model file.
        file: PathBuf,
        /// The version in the file.
        found: String,
        /// The version this build reads.
        supported: &'static str,
    },
    /// A tensor the model kind needs is not in the file.
    #[error("{file}: missing tensor '{tensor}'")]
    MissingTensor {
        /// The model file.
        file: PathBuf,
        /// The tensor name.
        tensor: String,
    },
    /// A tensor that the architecture in the metadata does not explain (for example an extra
    /// layer): the metadata and the weights disagree.
    #[error("{file}: unexpected tensor '{tensor}' for a {kind} model with layers {layers}")]
    UnexpectedTensor {
        /// The model file.
        file: PathBuf,
        /// The tensor name.
        tensor: String,
        /// The model kind from the metadata.
        kind: String,
        /// The architecture from the metadata.
        layers: String,
    },
    /// A tensor with another shape than the architecture implies.
    #[error("{file}: tensor '{tensor}' has shape {actual:?}, expected {expected:?}")]
    ShapeMismatch {
        /// The model file.
        file: PathBuf,
        /// The tensor name.
        tensor: String,
        /// The shape required.
        expected: Vec<usize>,
        /// The shape in the file.
        actual: Vec<usize>,
    },
    /// A tensor stored in a dtype other than F32 or F64.
    #[error("{file}: tensor '{tensor}' has unsupported dtype {dtype} (F32 and F64 are read)")]
    UnsupportedDtype {
        /// The model file.
        file: PathBuf,
        /// The tensor name.
        tensor: String,
        /// The dtype in the file.
        dtype: String,
    },
    /// A NaN or infinite weight, or a non-positive normalisation scale.
    #[error("{file}: tensor '{tensor}' element {index} is invalid ({value}): {message}")]
    InvalidTensorValue {
        /// The model file.
        file: PathBuf,
        /// The tensor name.
        tensor: String,
        /// Flat (row-major) element index.
        index: usize,
        /// The value found.
        value: f64,
        /// Why it is rejected.
        message: &'static str,
    },
    /// Training data from which nothing can be learned: no joint moves, or fewer distinct
    /// samples than a joint's model has parameters. A fit would "succeed" with a model that
    /// only repeats the data, so it is refused instead.
    #[error("the {set} cannot train a model: {message}")]
    Untrainable {
        /// "training set" or "validation set".
        set: &'static str,
        /// What is degenerate and how to record data that trains.
        message: String,
    },
    /// Time stamps that do not increase: the training derives q̈ from them (the inertial
    /// torque) and draws its validation blocks in time order, so unordered rows would silently
    /// drop the inertia and leak the validation set into training.
    #[error("the {set}'s time stamps do not increase at sample {sample} (t = {t} s after {previous} s); sort the rows by t and drop repeated rows")]
    TimeNotIncreasing {
        /// "training set", "validation set" or "data set".
        set: &'static str,
        /// 0-based sample index of the first stamp not above its predecessor.
        sample: usize,
        /// Its stamp, s.
        t: f64,
        /// The stamp before it, s.
        previous: f64,
    },
    /// A figure of a training or evaluation report came out NaN or infinite: it is refused
    /// rather than printed or returned as a result.
    #[error("{what} is {value}: {cause}")]
    NonFiniteResult {
        /// The figure ("validation RMSE of joint 3", ...).
        what: String,
        /// The value found.
        value: f64,
        /// Why it is not finite.
        cause: String,
    },
}

impl CalibrationError {
    /// A short stable category for programmatic handling (Python maps these to exception
    /// classes): `"io"`, `"data"`, `"config"`, `"robot"`, `"fit"`, `"kinematics"`, `"format"`.
    pub fn category(&self) -> &'static str {
        match self {
            CalibrationError::Io { .. } | CalibrationError::InputFile(_) => "io",
            CalibrationError::Csv { .. }
            | CalibrationError::DimensionMismatch { .. }
            | CalibrationError::WorkspaceMismatch { .. }
            | CalibrationError::NonFiniteData { .. }
            | CalibrationError::OutOfRange { .. }
            | CalibrationError::Implausible(_)
            | CalibrationError::NotEnoughData { .. }
            | CalibrationError::Untrainable { .. }
            | CalibrationError::TimeNotIncreasing { .. } => "data",
            CalibrationError::InvalidConfig { .. }
            | CalibrationError::ConfigSyntax { .. }
            | CalibrationError::InvalidConfigFile { .. } => "config",
            CalibrationError::RobotRequired { .. } | CalibrationError::RobotMismatch { .. } => {
                "robot"
            }
            CalibrationError::FitFailed { .. }
            | CalibrationError::Diverged { .. }
            | CalibrationError::NonFiniteResult { .. } => "fit",
            CalibrationError::Kinematics(_) => "kinematics",
            CalibrationError::Safetensors { .. }
            | CalibrationError::BadMetadata { .. }
            | CalibrationError::UnsupportedVersion { .. }
            | CalibrationError::MissingTensor { .. }
            | CalibrationError::UnexpectedTensor { .. }
            | CalibrationError::ShapeMismatch { .. }
            | CalibrationError::UnsupportedDtype { .. }
            | CalibrationError::UnreadableRobot { .. }
            | CalibrationError::InvalidTensorValue { .. } => "format",
        }
    }
}

/// Checks the length of a slice argument.
pub(crate) fn check_len(
    argument: &'static str,
    values: &[f64],
    expected: usize,
) -> Result<(), CalibrationError> {
    if values.len() == expected {
        Ok(())
    } else {
        Err(CalibrationError::DimensionMismatch {
            argument,
            expected,
            actual: values.len(),
        })
    }
}

/// Checks length and finiteness of one per-joint input slice.
pub(crate) fn check_input(
    argument: &'static str,
    values: &[f64],
    expected: usize,
) -> Result<(), CalibrationError> {
    check_len(argument, values, expected)?;
    match values.iter().position(|v| !v.is_finite()) {
        Some(joint) => Err(CalibrationError::NonFiniteData {
            field: argument,
            sample: 0,
            joint,
        }),
        None => Ok(()),
    }
}
