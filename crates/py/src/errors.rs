//! The one place where Rust errors become Python exceptions, and where panics are stopped.
//!
//! The exception classes live in `tactile_grasp/exceptions.py` (a class with two bases such as
//! `InputError(TactileGraspError, ValueError)` cannot be declared with `create_exception!`); they
//! are imported here once, lazily, by `import_exception!`. Each Rust error type of the workspace
//! has exactly one mapping function below.

use std::any::Any;
use std::io;
use std::panic::{catch_unwind, AssertUnwindSafe};
use std::path::Path;

use pyo3::prelude::*;
use pyo3::types::{PyDict, PyString, PyTuple};
use pyo3::PyClass;
use tg_app::PipelineError;
use tg_calibration::CalibrationError;
use tg_controller::ControllerError;
use tg_kinematics::KinematicsError;
use tg_recorder::RecorderError;
use tg_ros::RosError;
use tg_sim::SimError;

pyo3::import_exception!(tactile_grasp.exceptions, TactileGraspError);
pyo3::import_exception!(tactile_grasp.exceptions, InputError);
pyo3::import_exception!(tactile_grasp.exceptions, LiveInputError);
pyo3::import_exception!(tactile_grasp.exceptions, InputTypeError);
pyo3::import_exception!(tactile_grasp.exceptions, InputOverflowError);
pyo3::import_exception!(tactile_grasp.exceptions, ModelError);
pyo3::import_exception!(tactile_grasp.exceptions, FileFormatError);
pyo3::import_exception!(tactile_grasp.exceptions, FileError);
pyo3::import_exception!(tactile_grasp.exceptions, MissingFileError);
pyo3::import_exception!(tactile_grasp.exceptions, SimulationError);
pyo3::import_exception!(tactile_grasp.exceptions, PanicError);
pyo3::import_exception!(tactile_grasp.exceptions, ConcurrentUseError);
pyo3::import_exception!(tactile_grasp.exceptions, UrdfWarning);
pyo3::import_exception!(tactile_grasp.exceptions, LogWarning);
pyo3::import_exception!(tactile_grasp.exceptions, TruncatedInputWarning);
pyo3::import_exception!(tactile_grasp.exceptions, TrainingWarning);

/// `warnings.warn(message, UrdfWarning)`: a URDF that loads but is physically doubtful. Returns
/// the error when a filter turned the warning into one.
pub(crate) fn urdf_warning(py: Python<'_>, message: &str) -> PyResult<()> {
    warn_as::<UrdfWarning>(py, message, 1)
}

/// `warnings.warn(message, TrainingWarning)`: training data that determine only part of the
/// model, or a setting the kind ignores. Returns the error when a filter turned the warning
/// into one.
pub(crate) fn training_warning(py: Python<'_>, message: &str) -> PyResult<()> {
    // Level 2: past the package's boundary wrapper (`_boundary.py`), at the caller's line.
    warn_as::<TrainingWarning>(py, message, 2)
}

/// Each [`tg_ros::LogWarning`] of a read as `warnings.warn`: a truncation as
/// `TruncatedInputWarning`, the others as `LogWarning`.
pub(crate) fn log_warnings(py: Python<'_>, warnings: &[tg_ros::LogWarning]) -> PyResult<()> {
    for w in warnings {
        if w.is_truncation() {
            warn_as::<TruncatedInputWarning>(py, &w.to_string(), 1)?;
        } else {
            warn_as::<LogWarning>(py, &w.to_string(), 1)?;
        }
    }
    Ok(())
}

/// `warnings.warn(message, W, stacklevel)`.
fn warn_as<W: pyo3::PyTypeInfo>(py: Python<'_>, message: &str, stacklevel: i32) -> PyResult<()> {
    let message = std::ffi::CString::new(message.replace('\0', " "))
        .map_err(|e| TactileGraspError::new_err(e.to_string()))?;
    PyErr::warn(py, &py.get_type::<W>(), &message, stacklevel)
}

/// Runs a binding body and turns a Rust panic into `PanicError`, so that pyo3's
/// `PanicException` (a `BaseException`, which `except Exception` misses) never reaches Python.
/// `catch_unwind` costs nothing on the path that does not panic.
pub(crate) fn guard<T>(f: impl FnOnce() -> PyResult<T>) -> PyResult<T> {
    match catch_unwind(AssertUnwindSafe(f)) {
        Ok(result) => result,
        Err(payload) => Err(PanicError::new_err(format!(
            "internal error (a Rust panic, please report it): {}",
            panic_message(payload.as_ref())
        ))),
    }
}

fn panic_message(payload: &(dyn Any + Send)) -> &str {
    if let Some(s) = payload.downcast_ref::<&str>() {
        s
    } else if let Some(s) = payload.downcast_ref::<String>() {
        s
    } else {
        "(no message)"
    }
}

/// A constructor argument converted by pyo3 with pyo3's errors mapped into the package's tree:
/// `TypeError` -> `InputTypeError`, `OverflowError` -> `InputOverflowError`, other `ValueError`s
/// -> `InputError`. The methods and functions get the same mapping from the Python package's
/// one wrapper (`tactile_grasp/_boundary.py`), which a native type's `__new__` cannot have
/// (and the few methods that bind their own call, [`Signature`], skip).
#[derive(Debug, Clone, Copy)]
pub(crate) struct Checked<T>(pub T);

impl<'a, 'py, T: FromPyObject<'a, 'py>> FromPyObject<'a, 'py> for Checked<T> {
    type Error = PyErr;

    fn extract(obj: pyo3::Borrowed<'a, 'py, PyAny>) -> PyResult<Self> {
        let py = obj.py();
        T::extract(obj)
            .map(Checked)
            .map_err(|e| into_tree(py, e.into()))
    }
}

/// pyo3's conversion errors as the package's exceptions (see [`Checked`]).
pub(crate) fn into_tree(py: Python<'_>, e: PyErr) -> PyErr {
    retag(py, e, |message| message)
}

/// [`into_tree`] with the message rewritten by `message` (which gets pyo3's).
fn retag(py: Python<'_>, e: PyErr, message: impl FnOnce(String) -> String) -> PyErr {
    use pyo3::exceptions::{PyOverflowError, PyRuntimeError, PyTypeError, PyValueError};
    if e.is_instance_of::<TactileGraspError>(py) {
        e
    } else if e.is_instance_of::<PyOverflowError>(py) {
        InputOverflowError::new_err(message(e.value(py).to_string()))
    } else if e.is_instance_of::<PyTypeError>(py) {
        InputTypeError::new_err(message(e.value(py).to_string()))
    } else if e.is_instance_of::<PyValueError>(py) {
        InputError::new_err(message(e.value(py).to_string()))
    } else if e.is_instance_of::<PyRuntimeError>(py) && e.value(py).to_string().contains("borrowed")
    {
        // pyo3's PyBorrowError: the object is in a call (GIL released) on another thread. A
        // backstop: the classes that cannot be shared borrow through `exclusive` / `shared`,
        // which raise ConcurrentUseError themselves, and the others are frozen.
        ConcurrentUseError::new_err(format!(
            "{}: the object is in use by another thread; each thread should make its own",
            message(e.value(py).to_string())
        ))
    } else {
        e
    }
}

/// The parameters of a method that takes its call as `(*args, **kwargs)` and binds it here, so
/// that a wrong call (an argument missing or one too many, an unknown or repeated keyword)
/// raises the package's `InputTypeError` from the binding itself, with pyo3's own messages.
/// Such a method needs no Python wrapper: `tactile_grasp/_boundary.py` lists it in
/// `SELF_CHECKED` and leaves it as it is. For the calls whose cost matters at 1 kHz
/// (`TactileController.step`), where the wrapper's Python frame was a third of the call.
///
/// `R` parameters are required, then `O` have a default; the first `positional` of them may
/// also come by position, the rest by keyword only. The method declares the Python signature
/// with `text_signature`, for `inspect.signature` and the stub check.
#[derive(Debug)]
pub(crate) struct Signature<const R: usize, const O: usize> {
    /// `Class.method()`, as pyo3 and CPython name a function in their messages.
    pub(crate) name: &'static str,
    pub(crate) required: [&'static str; R],
    pub(crate) optional: [&'static str; O],
    pub(crate) positional: usize,
}

/// The arguments of one call as [`Signature::bind`] matched them: the required ones, and each
/// optional one if it was given.
pub(crate) type BoundArgs<'py, const R: usize, const O: usize> =
    ([Bound<'py, PyAny>; R], [Option<Bound<'py, PyAny>>; O]);

impl<const R: usize, const O: usize> Signature<R, O> {
    /// Matches a call's positional and keyword arguments to the parameters, as pyo3 would,
    /// raising `InputTypeError` where pyo3 raises `TypeError`. Allocates nothing unless the
    /// call is refused.
    pub(crate) fn bind<'py>(
        &self,
        args: &Bound<'py, PyTuple>,
        kwargs: Option<&Bound<'py, PyDict>>,
    ) -> PyResult<BoundArgs<'py, R, O>> {
        let given = args.len();
        if given > self.positional {
            return Err(self.too_many_positional(given));
        }
        let mut required: [Option<Bound<'py, PyAny>>; R] = std::array::from_fn(|_| None);
        let mut optional: [Option<Bound<'py, PyAny>>; O] = std::array::from_fn(|_| None);
        for (i, arg) in args.iter().enumerate() {
            *self.slot(i, &mut required, &mut optional) = Some(arg);
        }
        for (key, value) in kwargs.into_iter().flat_map(|d| d.iter()) {
            // CPython passes keywords as str only; a subclass's content is what it matches.
            let key = key.cast_into::<PyString>()?;
            let key = key.to_str()?;
            let Some(i) = self.index(key) else {
                return Err(InputTypeError::new_err(format!(
                    "{} got an unexpected keyword argument '{key}'",
                    self.name
                )));
            };
            let slot = self.slot(i, &mut required, &mut optional);
            if slot.is_some() {
                return Err(InputTypeError::new_err(format!(
                    "{} got multiple values for argument '{key}'",
                    self.name
                )));
            }
            *slot = Some(value);
        }
        if required.iter().any(Option::is_none) {
            return Err(self.missing(&required));
        }
        let py = args.py();
        // Every slot is filled (checked just above): `None` is never used.
        let required = required.map(|a| a.unwrap_or_else(|| py.None().into_bound(py)));
        Ok((required, optional))
    }

    /// The position of parameter `name` in the signature.
    fn index(&self, name: &str) -> Option<usize> {
        self.required
            .iter()
            .chain(&self.optional)
            .position(|p| *p == name)
    }

    /// The slot of the `i`-th parameter.
    fn slot<'s, 'py>(
        &self,
        i: usize,
        required: &'s mut [Option<Bound<'py, PyAny>>; R],
        optional: &'s mut [Option<Bound<'py, PyAny>>; O],
    ) -> &'s mut Option<Bound<'py, PyAny>> {
        match i.checked_sub(R) {
            None => &mut required[i],
            Some(j) => &mut optional[j],
        }
    }

    #[cold]
    fn too_many_positional(&self, given: usize) -> PyErr {
        let was = if given == 1 { "was" } else { "were" };
        let takes = if self.positional == R {
            format!("{R}")
        } else {
            format!("from {R} to {}", self.positional)
        };
        InputTypeError::new_err(format!(
            "{} takes {takes} positional arguments but {given} {was} given",
            self.name
        ))
    }

    #[cold]
    fn missing(&self, required: &[Option<Bound<'_, PyAny>>; R]) -> PyErr {
        let names: Vec<String> = self
            .required
            .iter()
            .zip(required)
            .filter(|(_, a)| a.is_none())
            .map(|(name, _)| format!("'{name}'"))
            .collect();
        // CPython's list: 'a', 'a' and 'b', 'a', 'b', and 'c'.
        let list = match names.as_slice() {
            [] => String::new(),
            [one] => one.clone(),
            [first, second] => format!("{first} and {second}"),
            [init @ .., last] => format!("{}, and {last}", init.join(", ")),
        };
        let (count, plural) = (names.len(), if names.len() == 1 { "" } else { "s" });
        InputTypeError::new_err(format!(
            "{} missing {count} required positional argument{plural}: {list}",
            self.name
        ))
    }
}

/// An argument bound by [`Signature::bind`] converted by pyo3 (`default` when it was not
/// given), a refusal mapped as [`Checked`] does and named as the Python wrapper names it:
/// `argument 't': must be real number, not str`.
pub(crate) fn extract_arg<'py, T>(
    name: &str,
    arg: Option<&Bound<'py, PyAny>>,
    default: T,
) -> PyResult<T>
where
    T: pyo3::conversion::FromPyObjectOwned<'py>,
{
    match arg {
        None => Ok(default),
        Some(obj) => obj.extract::<T>().map_err(|e| {
            retag(obj.py(), e.into(), |message| {
                format!("argument '{name}': {message}")
            })
        }),
    }
}

/// The `ConcurrentUseError` of an object of class `T` that a call on another thread is using.
fn in_use<T: PyClass>() -> PyErr {
    ConcurrentUseError::new_err(format!(
        "this {name} is in use by another thread (a call on it is running); each thread should \
         make its own {name} (or serialise the calls)",
        name = T::NAME
    ))
}

/// `slf` borrowed for a call that changes it, or `ConcurrentUseError` (instead of pyo3's
/// "Already borrowed" `RuntimeError`) when a call on another thread holds it: every method of
/// the classes that cannot be shared (`Sim`, `SimBatch`, `TactileController`) takes `slf`
/// and comes here first, getters and dunders included.
pub(crate) fn exclusive<'py, T>(slf: &Bound<'py, T>) -> PyResult<PyRefMut<'py, T>>
where
    T: PyClass<Frozen = pyo3::pyclass::boolean_struct::False>,
{
    slf.try_borrow_mut().map_err(|_| in_use::<T>())
}

/// `slf` borrowed for a call that only reads it (several may run at once), or
/// `ConcurrentUseError` while a call that changes it runs on another thread.
pub(crate) fn shared<'py, T: PyClass>(slf: &Bound<'py, T>) -> PyResult<PyRef<'py, T>> {
    slf.try_borrow().map_err(|_| in_use::<T>())
}

/// An `InputError` naming the argument.
pub(crate) fn input_error(message: impl Into<String>) -> PyErr {
    InputError::new_err(message.into())
}

/// An I/O failure on `path`: `MissingFileError` (also a `FileNotFoundError`) when the file does
/// not exist, else `FileError` (an `OSError`), with `errno`, `strerror` and `filename` set.
pub(crate) fn io_error(path: &Path, source: &io::Error, message: String) -> PyErr {
    let errno = source.raw_os_error().unwrap_or(0);
    let filename = path.display().to_string();
    if source.kind() == io::ErrorKind::NotFound {
        MissingFileError::new_err((errno, message, filename))
    } else {
        FileError::new_err((errno, message, filename))
    }
}

/// The mapping of a file that could not be read ([`tg_input`], used by every loader).
pub(crate) fn input_file_error(e: &tg_input::InputFileError) -> PyErr {
    use tg_input::InputFileError;
    let message = e.to_string();
    match e {
        InputFileError::Io { path, source, .. } => io_error(path, source, message),
        InputFileError::NotARegularFile { path, .. } => {
            FileError::new_err((0, message, path.display().to_string()))
        }
        _ => FileFormatError::new_err(message),
    }
}

/// The mapping of the kinematics crate's errors.
pub(crate) fn kinematics_error(e: KinematicsError) -> PyErr {
    let message = e.to_string();
    match &e {
        KinematicsError::Io { path, source } => io_error(path, source, message),
        KinematicsError::MalformedUrdf { .. } | KinematicsError::UrdfLimitExceeded { .. } => {
            FileFormatError::new_err(message)
        }
        KinematicsError::NotARegularFile { path, .. } => {
            FileError::new_err((0, message, path.display().to_string()))
        }
        // Link names are arguments of `Arm.from_urdf`.
        KinematicsError::UnknownLink { .. } | KinematicsError::NotAChain { .. } => {
            InputError::new_err(message)
        }
        // Non-finite outputs come from huge inputs.
        KinematicsError::DimensionMismatch { .. }
        | KinematicsError::NonFiniteInput { .. }
        | KinematicsError::NonFiniteOutput { .. } => InputError::new_err(message),
        KinematicsError::InvalidTree { .. }
        | KinematicsError::UnsupportedJoint { .. }
        | KinematicsError::InvalidAxis { .. }
        | KinematicsError::InvalidLimits { .. }
        | KinematicsError::InvalidMass { .. }
        | KinematicsError::InvalidInertia { .. }
        | KinematicsError::NonFiniteModel { .. }
        | KinematicsError::IkNotConverged { .. } => ModelError::new_err(message),
        _ => TactileGraspError::new_err(message),
    }
}

/// The mapping of the calibration crate's errors.
pub(crate) fn calibration_error(e: CalibrationError) -> PyErr {
    let message = e.to_string();
    match e {
        CalibrationError::Io { path, source } => io_error(&path, &source, message),
        CalibrationError::InputFile(f) => input_file_error(&f),
        CalibrationError::Kinematics(k) => kinematics_error(k),
        CalibrationError::DimensionMismatch { .. }
        | CalibrationError::WorkspaceMismatch { .. }
        | CalibrationError::NonFiniteData { .. }
        | CalibrationError::NotEnoughData { .. }
        | CalibrationError::InvalidConfig { .. }
        | CalibrationError::OutOfRange { .. }
        | CalibrationError::Implausible(_)
        | CalibrationError::Untrainable { .. }
        | CalibrationError::TimeNotIncreasing { .. }
        // A model fitted to an external robot loads only with `arm=`: a missing argument.
        | CalibrationError::RobotRequired { .. } => InputError::new_err(message),
        CalibrationError::RobotMismatch { .. }
        | CalibrationError::FitFailed { .. }
        | CalibrationError::Diverged { .. }
        | CalibrationError::NonFiniteResult { .. } => ModelError::new_err(message),
        CalibrationError::ConfigSyntax { .. } | CalibrationError::InvalidConfigFile { .. } => {
            FileFormatError::new_err(message)
        }
        CalibrationError::Csv { .. }
        | CalibrationError::Safetensors { .. }
        | CalibrationError::BadMetadata { .. }
        | CalibrationError::UnsupportedVersion { .. }
        | CalibrationError::MissingTensor { .. }
        | CalibrationError::UnexpectedTensor { .. }
        | CalibrationError::ShapeMismatch { .. }
        | CalibrationError::UnsupportedDtype { .. }
        | CalibrationError::UnreadableRobot { .. }
        | CalibrationError::InvalidTensorValue { .. } => FileFormatError::new_err(message),
        _ => TactileGraspError::new_err(message),
    }
}

/// The mapping of the controller crate's errors.
pub(crate) fn controller_error(e: ControllerError) -> PyErr {
    let message = e.to_string();
    match e {
        ControllerError::InputFile(f) => input_file_error(&f),
        ControllerError::Kinematics(k) => kinematics_error(k),
        ControllerError::ParamsSyntax { .. } => FileFormatError::new_err(message),
        ControllerError::InvalidParameter { .. }
        | ControllerError::UnknownParameter { .. }
        | ControllerError::ParameterType { .. }
        | ControllerError::UnknownParameterSet { .. }
        | ControllerError::InvalidRate { .. }
        | ControllerError::Input { .. }
        | ControllerError::Snapshot { .. } => InputError::new_err(message),
        ControllerError::BiasModelDimension { .. }
        | ControllerError::InvalidResidualStd { .. }
        | ControllerError::BiasWorkspace { .. } => ModelError::new_err(message),
        _ => TactileGraspError::new_err(message),
    }
}

/// The mapping of the simulation crate's errors.
pub(crate) fn sim_error(e: SimError) -> PyErr {
    let message = e.to_string();
    match e {
        SimError::InputFile(f) => input_file_error(&f),
        SimError::Kinematics(k) => kinematics_error(k),
        SimError::Toml { .. }
        | SimError::MissingField { .. }
        | SimError::InvalidField { .. }
        | SimError::UnknownField { .. } => FileFormatError::new_err(message),
        SimError::InvalidConfig { .. }
        | SimError::NonFiniteCommand { .. }
        | SimError::UnknownBundled { .. } => InputError::new_err(message),
        SimError::Unreachable { .. } => SimulationError::new_err(message),
        _ => SimulationError::new_err(message),
    }
}

/// The mapping of the recorder crate's errors.
pub(crate) fn recorder_error(e: RecorderError) -> PyErr {
    let message = e.to_string();
    match e {
        RecorderError::Io { path, source, .. } => io_error(&path, &source, message),
        RecorderError::Write { path, .. } | RecorderError::LoggerStopped { path } => {
            FileError::new_err((0, message, path.display().to_string()))
        }
        RecorderError::NotAFile { path, .. } => {
            FileError::new_err((0, message, path.display().to_string()))
        }
        RecorderError::LimitExceeded { .. } => FileFormatError::new_err(message),
        RecorderError::NotMcap { .. }
        | RecorderError::Decode { .. }
        | RecorderError::MessageDecode { .. }
        | RecorderError::BadTopic { .. } => FileFormatError::new_err(message),
        RecorderError::MissingTopic { .. }
        | RecorderError::WrongLength { .. }
        | RecorderError::Config { .. } => InputError::new_err(message),
        _ => TactileGraspError::new_err(message),
    }
}

/// The mapping of the ROS crate's errors: a bag that must be converted first, or content that
/// is not what it should be, is a file-format problem; a topic or joint the caller picked is an
/// input one.
pub(crate) fn ros_error(e: RosError) -> PyErr {
    let message = e.to_string();
    match e {
        RosError::Recorder(r) => recorder_error(r),
        RosError::Ros1Bag { .. }
        | RosError::Sqlite3Bag { .. }
        | RosError::NotABag { .. }
        | RosError::Undecodable { .. }
        | RosError::Metadata { .. }
        | RosError::NothingReadable { .. }
        | RosError::DuplicateJoint { .. }
        | RosError::Stamps { .. }
        | RosError::MissingJoint { .. } => FileFormatError::new_err(message),
        RosError::Input(f) => input_file_error(&f),
        // ENOENT: a listed split that is not there.
        RosError::MissingSplit { dir, file } => {
            MissingFileError::new_err((2, message, dir.join(file).display().to_string()))
        }
        RosError::NotJointState { .. }
        | RosError::NoJointStateTopic { .. }
        | RosError::SeveralJointStateTopics { .. } => InputError::new_err(message),
        _ => TactileGraspError::new_err(message),
    }
}

/// The mapping of the run pipeline's errors (`tg-app`, the application library): each wrapped
/// crate error goes through its own mapping.
pub(crate) fn pipeline_error(e: PipelineError) -> PyErr {
    let message = e.to_string();
    match e {
        PipelineError::Io { path, source, .. } => io_error(&path, &source, message),
        PipelineError::Kinematics(k) => kinematics_error(k),
        PipelineError::Calibration(c) => calibration_error(c),
        PipelineError::Controller(c) => controller_error(c),
        PipelineError::Sim(s) => sim_error(s),
        PipelineError::Recorder(r) => recorder_error(r),
        PipelineError::Ros(r) => ros_error(r),
        PipelineError::Invalid(_) => InputError::new_err(message),
        PipelineError::Log(l) => log_error(l),
        _ => TactileGraspError::new_err(message),
    }
}

/// The mapping of the real-log readers' errors: a file that cannot be read as its own kind;
/// content that is not what the format says is a file-format problem.
pub(crate) fn log_error(e: tg_logs::LogError) -> PyErr {
    match e {
        tg_logs::LogError::Input(f) => input_file_error(&f),
        other => FileFormatError::new_err(other.to_string()),
    }
}
