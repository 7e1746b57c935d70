//! Where the robot of a model-based bias came from, and the bundled Mico it is compared with.
//!
//! Both the models (which detect the source when built) and the model files (which store it and
//! rebuild the robot from it) use this module; it depends on neither, so data flows one way:
//! `persist` -> `models` -> `robot_source`.

use std::sync::OnceLock;

use tg_kinematics::Robot;

/// Where the robot of a model-based bias came from, so a saved model can rebuild it.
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
