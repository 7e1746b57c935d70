//! The one error type of the kinematics crate.

use std::path::PathBuf;

/// Everything that can go wrong when loading a robot or calling an algorithm.
///
/// Each variant names its culprit (file, link, joint or argument) so that a caller can print it
/// as is. Algorithms validate their inputs once, at the public boundary, and never panic.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum KinematicsError {
    /// The URDF file could not be read.
    #[error("cannot read URDF file {path}: {source}")]
    Io {
        /// The file.
        path: PathBuf,
        /// The operating-system error.
        #[source]
        source: std::io::Error,
    },
    /// The URDF text is not well-formed XML or not a valid URDF document.
    #[error("malformed URDF{}: {message}", file_suffix(.file))]
    MalformedUrdf {
        /// The file, when the URDF came from one.
        file: Option<PathBuf>,
        /// What the parser said.
        message: String,
    },
    /// A link name that the robot does not have (misspelled, or from another robot).
    #[error("unknown link '{link}' (the robot has: {available})")]
    UnknownLink {
        /// The name asked for.
        link: String,
        /// The robot's link names, comma separated.
        available: String,
    },
    /// Two links or joints share a name, or a link has two parents.
    #[error("invalid URDF tree: {message}")]
    InvalidTree {
        /// What is wrong, naming the link or joint.
        message: String,
    },
    /// The tip link is not below the base link, so the two do not bound a serial chain.
    #[error(
        "links '{base}' and '{tip}' do not form a chain: '{tip}' is not a descendant of '{base}'"
    )]
    NotAChain {
        /// The base link asked for.
        base: String,
        /// The tip link asked for.
        tip: String,
    },
    /// A joint type this crate does not model (floating, planar, spherical) on the chain.
    #[error("joint '{joint}' has unsupported type '{kind}' (supported: revolute, continuous, prismatic, fixed)")]
    UnsupportedJoint {
        /// The joint.
        joint: String,
        /// Its URDF type.
        kind: String,
    },
    /// A joint axis of zero or non-finite length.
    #[error("joint '{joint}' has an invalid axis {axis:?}")]
    InvalidAxis {
        /// The joint.
        joint: String,
        /// The axis as written.
        axis: [f64; 3],
    },
    /// Joint limits with lower > upper, or negative velocity or effort limits.
    #[error("joint '{joint}' has invalid limits: {message}")]
    InvalidLimits {
        /// The joint.
        joint: String,
        /// What is wrong.
        message: String,
    },
    /// A link declares a zero, negative or non-finite mass.
    #[error("link '{link}' has invalid mass {mass} kg (must be finite and > 0 when an inertia is given)")]
    InvalidMass {
        /// The link.
        link: String,
        /// The mass as written.
        mass: f64,
    },
    /// A link's inertia tensor is unusable. The loader no longer returns it: tensors that are
    /// not positive definite or violate the triangle inequality load, as in urdfdom, with a
    /// [`UrdfWarning`](crate::UrdfWarning). Kept for callers that match on it.
    #[error("link '{link}' has an invalid inertia tensor: {message}")]
    InvalidInertia {
        /// The link.
        link: String,
        /// What is wrong.
        message: String,
    },
    /// A non-finite number in the URDF (origin, axis, geometry).
    #[error("non-finite value in {what}")]
    NonFiniteModel {
        /// Where, naming the link or joint.
        what: String,
    },
    /// An input vector of the wrong length.
    #[error("argument '{argument}' has length {actual}, expected {expected}")]
    DimensionMismatch {
        /// The argument.
        argument: &'static str,
        /// The robot's number of joints (or 6 for a wrench or twist).
        expected: usize,
        /// The length given.
        actual: usize,
    },
    /// A [`Workspace`](crate::Workspace) made by another model of the same dof: each workspace
    /// is stamped with the [`fingerprint`](crate::Robot::fingerprint) of the robot whose
    /// [`workspace`](crate::Robot::workspace) made it. The names may be equal (a copy of the
    /// robot with another gravity is another model); the fingerprints tell the two apart.
    #[error("workspace was made for robot '{workspace_robot}' ({workspace_dof} joints, model {workspace_fingerprint:016x}), called with robot '{robot}' ({dof} joints, model {fingerprint:016x}); make one with that robot's workspace()")]
    ForeignWorkspace {
        /// Name of the robot that made the workspace.
        workspace_robot: String,
        /// Its number of joints.
        workspace_dof: usize,
        /// Its model fingerprint.
        workspace_fingerprint: u64,
        /// Name of the robot the workspace was handed to.
        robot: String,
        /// Its number of joints.
        dof: usize,
        /// Its model fingerprint.
        fingerprint: u64,
    },
    /// Inverse kinematics did not reach the target (unreachable, or a joint limit in the way).
    #[error("inverse kinematics did not converge after {iterations} iterations (position error {position_error:.3e} m, rotation error {rotation_error:.3e} rad)")]
    IkNotConverged {
        /// Iterations run.
        iterations: usize,
        /// Remaining position error, m.
        position_error: f64,
        /// Remaining rotation error, rad.
        rotation_error: f64,
    },
    /// A URDF document over one of its [`UrdfLimits`](crate::UrdfLimits), refused before parsing.
    #[error("URDF{} exceeds {limit} = {max}: {value} (raise UrdfLimits::{limit} to accept it)", file_suffix(.file))]
    UrdfLimitExceeded {
        /// The file, when the URDF came from one.
        file: Option<PathBuf>,
        /// The limit, as the field of `UrdfLimits`: `max_bytes`, `max_depth` or `max_elements`.
        limit: &'static str,
        /// The size, depth or count found (counting stops at the first excess).
        value: usize,
        /// The limit in force.
        max: usize,
    },
    /// A path where a URDF file was expected names a directory, a device or a FIFO.
    #[error("cannot read URDF file {path}: it is {kind}, not a regular file")]
    NotARegularFile {
        /// The path.
        path: PathBuf,
        /// What it is instead.
        kind: &'static str,
    },
    /// An algorithm produced NaN or an infinity from finite inputs (inputs so large that the
    /// arithmetic overflowed).
    #[error(
        "output '{output}' is non-finite at index {index} (the inputs are finite but too large)"
    )]
    NonFiniteOutput {
        /// The output.
        output: &'static str,
        /// The first offending index.
        index: usize,
    },
    /// An input holding NaN or an infinity.
    #[error("argument '{argument}' holds a non-finite value at index {index}")]
    NonFiniteInput {
        /// The argument.
        argument: &'static str,
        /// The first offending index.
        index: usize,
    },
}

fn file_suffix(file: &Option<PathBuf>) -> String {
    file.as_ref()
        .map(|f| format!(" in {}", f.display()))
        .unwrap_or_default()
}

/// Checks length and finiteness of one input slice; the only validation the hot kernels need.
pub(crate) fn check_input(
    argument: &'static str,
    values: &[f64],
    expected: usize,
) -> Result<(), KinematicsError> {
    if values.len() != expected {
        return Err(KinematicsError::DimensionMismatch {
            argument,
            expected,
            actual: values.len(),
        });
    }
    match values.iter().position(|v| !v.is_finite()) {
        Some(index) => Err(KinematicsError::NonFiniteInput { argument, index }),
        None => Ok(()),
    }
}

/// Checks an output slice for NaN and infinities: overflow from huge but finite inputs.
#[inline]
pub(crate) fn check_output(output: &'static str, values: &[f64]) -> Result<(), KinematicsError> {
    // The sum of finite numbers can overflow, so test each: n compares, cheap beside the kernels.
    if values.iter().all(|v| v.is_finite()) {
        return Ok(());
    }
    let index = values.iter().position(|v| !v.is_finite()).unwrap_or(0);
    Err(KinematicsError::NonFiniteOutput { output, index })
}
