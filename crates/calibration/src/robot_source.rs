//! Where the robot of a model-based bias came from, and the bundled Mico it is compared with.
//!
//! Both the models (which detect the source when built) and the model files (which store it and
//! rebuild the robot from it) use this module; it depends on neither, so data flows one way:
//! `persist` -> `models` -> `robot_source`.

use std::sync::OnceLock;

use tg_kinematics::Robot;

/// Where the robot of a model came from, so a saved model can rebuild it (and refuse another
/// arm).
#[derive(Clone, Debug, PartialEq)]
#[non_exhaustive]
pub enum RobotSource {
    /// The bundled Kinova Mico ([`Robot::mico`]).
    BundledMico,
    /// A URDF document and the chain's base and tip links.
    Urdf {
        /// The URDF text.
        urdf: String,
        /// Base link of the chain.
        base_link: String,
        /// Tip (hand) link of the chain.
        tip_link: String,
    },
    /// Unknown: loading the saved model needs the robot passed in
    /// ([`crate::AnyBiasModel::load_with_robot`]).
    External,
}

impl RobotSource {
    /// [`RobotSource::BundledMico`] when `robot` is the bundled Mico (gravity aside), else
    /// [`RobotSource::External`].
    pub(crate) fn detect(robot: &Robot) -> Self {
        if is_bundled_mico(robot) {
            RobotSource::BundledMico
        } else {
            RobotSource::External
        }
    }
}

/// The bundled Mico, built once per process.
pub(crate) fn bundled_mico() -> &'static Robot {
    static MICO: OnceLock<Robot> = OnceLock::new();
    MICO.get_or_init(Robot::mico)
}

/// Whether `robot` is the bundled Mico (same chain, inertias and kinematics; gravity may
/// differ, it is stored separately).
pub(crate) fn is_bundled_mico(robot: &Robot) -> bool {
    let mico = bundled_mico();
    if robot.dof() != mico.dof()
        || robot.name() != mico.name()
        || robot.base_link() != mico.base_link()
        || robot.tip_link() != mico.tip_link()
        || robot.joints() != mico.joints()
    {
        return false;
    }
    if (0..robot.dof()).any(|i| robot.body_inertial(i) != mico.body_inertial(i)) {
        return false;
    }
    let q = [0.3, 2.5, 1.5, -1.0, 0.8, 0.3];
    let (mut wa, mut wb) = (robot.workspace(), mico.workspace());
    matches!(
        (robot.forward(&q, &mut wa), mico.forward(&q, &mut wb)),
        (Ok(a), Ok(b)) if a == b
    )
}

/// Whether `a` and `b` are the same robot model, gravity aside (it is stored separately):
/// the same name, links, joints (names, kinds, limits), placements and inertials, bit for bit
/// ([`Robot::fingerprint`]).
///
/// ```
/// use tg_calibration::same_robot;
/// use tg_kinematics::{nalgebra::Vector3, Robot};
/// let mico = Robot::mico();
/// assert!(same_robot(&mico, &mico.with_gravity(Vector3::new(0.0, 0.0, -9.7))));
/// ```
pub fn same_robot(a: &Robot, b: &Robot) -> bool {
    a.fingerprint() == b.with_gravity(a.gravity()).fingerprint()
}

/// `'name' (n joints, base -> tip)`: how errors name a robot.
pub(crate) fn describe(robot: &Robot) -> String {
    format!(
        "'{}' ({} joints, base link '{}', tip link '{}')",
        robot.name(),
        robot.dof(),
        robot.base_link(),
        robot.tip_link()
    )
}

/// The first thing that tells two different robots apart, for an error message.
pub(crate) fn difference(stored: &Robot, given: &Robot) -> String {
    let names = |r: &Robot| -> Vec<String> { r.joints().iter().map(|j| j.name.clone()).collect() };
    if stored.dof() != given.dof() {
        "their joint counts differ".into()
    } else if names(stored) != names(given) {
        format!(
            "their joints differ: {:?} against {:?}",
            names(stored),
            names(given)
        )
    } else if stored.base_link() != given.base_link() || stored.tip_link() != given.tip_link() {
        "their chains run between other links".into()
    } else if let Some(i) =
        (0..stored.dof()).find(|&i| stored.body_inertial(i) != given.body_inertial(i))
    {
        format!(
            "their inertials differ (first at the body of joint '{}')",
            stored.joints()[i].name
        )
    } else if stored.name() != given.name() {
        "their URDFs name the robot differently".into()
    } else {
        "their joint placements, axes or limits differ".into()
    }
}

/// The error for a model fitted to `stored` and used with `given`.
pub(crate) fn mismatch(
    file: &std::path::Path,
    stored: &Robot,
    given: &Robot,
) -> crate::CalibrationError {
    crate::CalibrationError::RobotMismatch {
        message: format!(
            "{}: the model was fitted to robot {}, not to robot {}: {}",
            file.display(),
            describe(stored),
            describe(given),
            difference(stored, given)
        ),
    }
}
