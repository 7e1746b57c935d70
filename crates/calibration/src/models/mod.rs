//! The four trained bias models and [`AnyBiasModel`], the enum that is passed around, saved
//! and loaded. By concern: `networks` (the paper's and the full-state MLPs), `physical` (the
//! baseline's parameters and [`ModelBasedBias`]), `residual` ([`ResidualMlpBias`]); here the
//! features the networks see, the kinds and the enum.

mod identified;
mod networks;
mod physical;
mod residual;

pub(crate) use identified::motion_features;
pub use identified::{IdentifiedBias, MotionResidualBias, Support, MOTION_FEATURES_PER_JOINT};
pub use networks::{FullStateMlpBias, PaperMlpBias};
pub(crate) use physical::harmonic;
pub use physical::{ModelBasedBias, PhysicalParams, MAX_RIPPLE_ORDER_IN_FILE};
pub use residual::ResidualMlpBias;

use serde::{Deserialize, Serialize};

use crate::bias::{BiasModel, BiasWorkspace, NoBias, WorkspaceShape};
use crate::direction::Direction;
use crate::error::CalibrationError;

/// The input features of the paper model for joint `i`: `[q_i, dir(qd_i)]`.
#[inline]
pub(crate) fn paper_features(q: f64, qd: f64, direction: &Direction) -> [f64; 2] {
    [q, direction.apply(qd)]
}

/// The input features of the full-state model: `[sin q_1..n, cos q_1..n, dir(qd_1)..dir(qd_n)]`.
#[inline]
pub(crate) fn full_state_features(q: &[f64], qd: &[f64], direction: &Direction, out: &mut [f64]) {
    let n = q.len();
    for j in 0..n {
        let (s, c) = q[j].sin_cos();
        out[j] = s;
        out[n + j] = c;
        out[2 * n + j] = direction.apply(qd[j]);
    }
}

/// The input features of the residual model, in blocks of `n`:
/// `[sin q_1..n, cos q_1..n, dir(qd_1..n), |dir(qd_1..n)|, qd_1..n]`. `|dir|` is the branch of
/// the asymmetric Coulomb term 0.5 (F+ - F-) |s| that no odd function of qd can express.
#[inline]
pub(crate) fn residual_features(q: &[f64], qd: &[f64], direction: &Direction, out: &mut [f64]) {
    let n = q.len();
    for j in 0..n {
        let (s, c) = q[j].sin_cos();
        let d = direction.apply(qd[j]);
        out[j] = s;
        out[n + j] = c;
        out[2 * n + j] = d;
        out[3 * n + j] = d.abs();
        out[4 * n + j] = qd[j];
    }
}

fn check_residual_std(residual_std: &[f64], dof: usize) -> Result<(), CalibrationError> {
    if residual_std.len() != dof {
        return Err(CalibrationError::DimensionMismatch {
            argument: "residual_std",
            expected: dof,
            actual: residual_std.len(),
        });
    }
    if let Some(j) = residual_std
        .iter()
        .position(|s| !(s.is_finite() && *s >= 0.0))
    {
        return Err(CalibrationError::InvalidConfig {
            field: "residual_std",
            message: format!("joint {j}: {} is not a finite value >= 0", residual_std[j]),
        });
    }
    Ok(())
}

fn check_names(names: &Option<Vec<String>>, dof: usize) -> Result<(), CalibrationError> {
    match names {
        Some(n) if n.len() != dof => Err(CalibrationError::DimensionMismatch {
            argument: "joint_names",
            expected: dof,
            actual: n.len(),
        }),
        _ => Ok(()),
    }
}

/// The kinds of bias model.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum BiasKind {
    /// No calibration ([`NoBias`]).
    None,
    /// URDF gravity + offset + Coulomb friction and its asymmetry + viscous friction +
    /// once-per-turn sensor error + gear ripple ([`ModelBasedBias`]).
    ModelBased,
    /// One MLP per joint on (q_i, dir_i), the paper's model ([`PaperMlpBias`]).
    PaperMlp,
    /// One MLP on all joints' (sin q, cos q, dir) ([`FullStateMlpBias`]).
    FullStateMlp,
    /// The model-based baseline plus an MLP ensemble on its residual, with a per-input sigma
    /// ([`ResidualMlpBias`]).
    ResidualMlp,
    /// Identified rigid-body dynamics (inertial parameters fitted towards the URDF's) plus
    /// friction, a function of (q, qd, qdd) ([`IdentifiedBias`]).
    Identified,
    /// The identified baseline plus an ensemble on (q, qd, qdd) that falls back on the
    /// baseline away from its training data, with a sigma that grows there
    /// ([`MotionResidualBias`]).
    MotionResidual,
}

impl BiasKind {
    /// Every kind, in the order of the evaluation tables.
    pub const ALL: [BiasKind; 7] = [
        BiasKind::None,
        BiasKind::ModelBased,
        BiasKind::PaperMlp,
        BiasKind::FullStateMlp,
        BiasKind::ResidualMlp,
        BiasKind::Identified,
        BiasKind::MotionResidual,
    ];

    /// Whether the kind models the whole torque of motion, tau(q, qd, qdd), and trains on
    /// the sensed torque with the data's accelerations (no inertia taken out first).
    pub fn is_motion_aware(self) -> bool {
        matches!(self, BiasKind::Identified | BiasKind::MotionResidual)
    }

    /// The stable name ("none", "model-based", "paper-mlp", "full-state-mlp", "residual-mlp"),
    /// as returned by
    /// [`BiasModel::kind_name`] and stored in model files.
    pub fn name(self) -> &'static str {
        match self {
            BiasKind::None => "none",
            BiasKind::ModelBased => "model-based",
            BiasKind::PaperMlp => "paper-mlp",
            BiasKind::FullStateMlp => "full-state-mlp",
            BiasKind::ResidualMlp => "residual-mlp",
            BiasKind::Identified => "identified",
            BiasKind::MotionResidual => "motion-residual",
        }
    }
}

impl std::fmt::Display for BiasKind {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}

impl std::str::FromStr for BiasKind {
    type Err = CalibrationError;

    fn from_str(s: &str) -> Result<Self, Self::Err> {
        BiasKind::ALL
            .into_iter()
            .find(|k| k.name() == s)
            .ok_or_else(|| CalibrationError::InvalidConfig {
                field: "kind",
                message: format!(
                    "unknown bias model kind '{s}' (none, model-based, paper-mlp, full-state-mlp, residual-mlp, identified, motion-residual)"
                ),
            })
    }
}

/// Any bias model: what is trained, saved, loaded, pickled and handed to the controller. It
/// implements [`BiasModel`] by dispatching to the variant.
///
/// ```
/// use tg_calibration::{AnyBiasModel, BiasModel, NoBias};
/// let model = AnyBiasModel::from(NoBias::new(vec![0.1; 6]));
/// let bytes = model.to_bytes().unwrap();
/// let back = AnyBiasModel::from_bytes(&bytes).unwrap();
/// let mut ws = back.workspace();
/// let mut tau_bias = [1.0; 6];
/// back.predict(&[0.0; 6], &[0.0; 6], &mut ws, &mut tau_bias);
/// assert_eq!(tau_bias, [0.0; 6]);
/// assert_eq!(back.kind_name(), model.kind_name());
/// ```
#[derive(Clone, Debug)]
#[non_exhaustive]
// A model is built once and then used in place; the size difference between the variants
// never costs a copy in the control loop.
#[allow(clippy::large_enum_variant)]
pub enum AnyBiasModel {
    /// No calibration.
    None(NoBias),
    /// The physics baseline.
    ModelBased(ModelBasedBias),
    /// The paper's per-joint MLPs.
    PaperMlp(PaperMlpBias),
    /// The full-state MLP.
    FullStateMlp(FullStateMlpBias),
    /// The baseline plus the residual ensemble.
    ResidualMlp(ResidualMlpBias),
    /// Identified dynamics plus friction.
    Identified(IdentifiedBias),
    /// The identified baseline plus the ensemble that knows where its data were.
    MotionResidual(MotionResidualBias),
}

impl From<IdentifiedBias> for AnyBiasModel {
    fn from(m: IdentifiedBias) -> Self {
        AnyBiasModel::Identified(m)
    }
}

impl From<MotionResidualBias> for AnyBiasModel {
    fn from(m: MotionResidualBias) -> Self {
        AnyBiasModel::MotionResidual(m)
    }
}

impl From<NoBias> for AnyBiasModel {
    fn from(m: NoBias) -> Self {
        AnyBiasModel::None(m)
    }
}
impl From<ModelBasedBias> for AnyBiasModel {
    fn from(m: ModelBasedBias) -> Self {
        AnyBiasModel::ModelBased(m)
    }
}
impl From<PaperMlpBias> for AnyBiasModel {
    fn from(m: PaperMlpBias) -> Self {
        AnyBiasModel::PaperMlp(m)
    }
}
impl From<FullStateMlpBias> for AnyBiasModel {
    fn from(m: FullStateMlpBias) -> Self {
        AnyBiasModel::FullStateMlp(m)
    }
}

impl From<ResidualMlpBias> for AnyBiasModel {
    fn from(m: ResidualMlpBias) -> Self {
        AnyBiasModel::ResidualMlp(m)
    }
}

impl AnyBiasModel {
    /// The robot the model was fitted to and where it came from, when the model knows it:
    /// always for the kinds with the physics baseline, for the networks when trained with a
    /// robot or loaded from a file that stores one; never for [`BiasKind::None`].
    pub fn robot(&self) -> Option<(&tg_kinematics::Robot, &crate::RobotSource)> {
        match self {
            AnyBiasModel::None(_) => None,
            AnyBiasModel::ModelBased(m) => Some((m.robot(), m.source())),
            AnyBiasModel::ResidualMlp(m) => Some((m.baseline().robot(), m.baseline().source())),
            AnyBiasModel::PaperMlp(m) => m.arm.as_ref().map(|(r, s)| (r, s)),
            AnyBiasModel::FullStateMlp(m) => m.arm.as_ref().map(|(r, s)| (r, s)),
            AnyBiasModel::Identified(m) => Some((m.robot(), m.source())),
            AnyBiasModel::MotionResidual(m) => Some((m.baseline().robot(), m.baseline().source())),
        }
    }

    /// The model with its robot recorded (what a model file stores, so that loading it with
    /// another arm is refused): for example the URDF the command line was given.
    ///
    /// # Errors
    /// [`CalibrationError::RobotMismatch`] naming both robots when `robot` is not the one the
    /// model's physics baseline was fitted to ([`crate::same_robot`]), or has another joint
    /// count than the model.
    pub fn with_robot(
        mut self,
        robot: &tg_kinematics::Robot,
        source: crate::RobotSource,
    ) -> Result<Self, CalibrationError> {
        let at = std::path::Path::new("<model>");
        if let Some((have, _)) = self.robot() {
            if !crate::same_robot(have, robot) {
                return Err(crate::robot_source::mismatch(at, have, robot));
            }
        }
        if !matches!(self, AnyBiasModel::None(_)) && robot.dof() != self.dof() {
            return Err(CalibrationError::RobotMismatch {
                message: format!(
                    "the model has {} joints, robot {}",
                    self.dof(),
                    crate::robot_source::describe(robot)
                ),
            });
        }
        match &mut self {
            AnyBiasModel::None(_) => {}
            AnyBiasModel::ModelBased(m) => *m = m.clone().with_source(source),
            AnyBiasModel::ResidualMlp(m) => m.set_robot_source(source),
            AnyBiasModel::PaperMlp(m) => m.arm = Some((robot.clone(), source)),
            AnyBiasModel::FullStateMlp(m) => m.arm = Some((robot.clone(), source)),
            AnyBiasModel::Identified(m) => m.set_robot_source(source),
            AnyBiasModel::MotionResidual(m) => m.set_robot_source(source),
        }
        Ok(self)
    }

    /// The model kind.
    pub fn kind(&self) -> BiasKind {
        match self {
            AnyBiasModel::None(_) => BiasKind::None,
            AnyBiasModel::ModelBased(_) => BiasKind::ModelBased,
            AnyBiasModel::PaperMlp(_) => BiasKind::PaperMlp,
            AnyBiasModel::FullStateMlp(_) => BiasKind::FullStateMlp,
            AnyBiasModel::ResidualMlp(_) => BiasKind::ResidualMlp,
            AnyBiasModel::Identified(_) => BiasKind::Identified,
            AnyBiasModel::MotionResidual(_) => BiasKind::MotionResidual,
        }
    }

    /// The direction convention (none for [`BiasKind::None`]).
    pub fn direction(&self) -> Option<Direction> {
        match self {
            AnyBiasModel::None(_) => None,
            AnyBiasModel::ModelBased(m) => Some(m.direction),
            AnyBiasModel::PaperMlp(m) => Some(m.direction),
            AnyBiasModel::FullStateMlp(m) => Some(m.direction),
            AnyBiasModel::ResidualMlp(m) => Some(m.direction()),
            AnyBiasModel::Identified(m) => Some(m.direction()),
            AnyBiasModel::MotionResidual(m) => Some(m.direction()),
        }
    }

    /// Joint names, when known (stored in the model file).
    pub fn joint_names(&self) -> Option<&[String]> {
        match self {
            AnyBiasModel::None(_) => None,
            AnyBiasModel::ModelBased(m) => m.joint_names.as_deref(),
            AnyBiasModel::PaperMlp(m) => m.joint_names.as_deref(),
            AnyBiasModel::FullStateMlp(m) => m.joint_names.as_deref(),
            AnyBiasModel::ResidualMlp(m) => m.joint_names.as_deref(),
            AnyBiasModel::Identified(m) => m.joint_names.as_deref(),
            AnyBiasModel::MotionResidual(m) => m.joint_names.as_deref(),
        }
    }

    /// Sets the joint names (ignored for [`BiasKind::None`], which stores none).
    ///
    /// # Errors
    /// [`CalibrationError::DimensionMismatch`] when the count is not the model's dof.
    pub fn set_joint_names(&mut self, names: Option<Vec<String>>) -> Result<(), CalibrationError> {
        check_names(&names, self.dof())?;
        match self {
            AnyBiasModel::None(_) => {}
            AnyBiasModel::ModelBased(m) => m.joint_names = names,
            AnyBiasModel::PaperMlp(m) => m.joint_names = names,
            AnyBiasModel::FullStateMlp(m) => m.joint_names = names,
            AnyBiasModel::ResidualMlp(m) => m.joint_names = names,
            AnyBiasModel::Identified(m) => m.joint_names = names,
            AnyBiasModel::MotionResidual(m) => m.joint_names = names,
        }
        Ok(())
    }

    pub(crate) fn set_residual_std(&mut self, residual_std: Vec<f64>) {
        match self {
            AnyBiasModel::None(m) => m.set_residual_std(residual_std),
            AnyBiasModel::ModelBased(m) => m.residual_std = residual_std,
            AnyBiasModel::PaperMlp(m) => m.residual_std = residual_std,
            AnyBiasModel::FullStateMlp(m) => m.residual_std = residual_std,
            AnyBiasModel::ResidualMlp(m) => m.residual_std = residual_std,
            AnyBiasModel::Identified(m) => m.residual_std = residual_std,
            AnyBiasModel::MotionResidual(m) => m.residual_std = residual_std,
        }
    }

    /// The model as a trait object, for code written against [`BiasModel`].
    pub fn as_dyn(&self) -> &dyn BiasModel {
        match self {
            AnyBiasModel::None(m) => m,
            AnyBiasModel::ModelBased(m) => m,
            AnyBiasModel::PaperMlp(m) => m,
            AnyBiasModel::FullStateMlp(m) => m,
            AnyBiasModel::ResidualMlp(m) => m,
            AnyBiasModel::Identified(m) => m,
            AnyBiasModel::MotionResidual(m) => m,
        }
    }
}

impl BiasModel for AnyBiasModel {
    fn dof(&self) -> usize {
        match self {
            AnyBiasModel::None(m) => m.dof(),
            AnyBiasModel::ModelBased(m) => m.dof(),
            AnyBiasModel::PaperMlp(m) => m.dof(),
            AnyBiasModel::FullStateMlp(m) => m.dof(),
            AnyBiasModel::ResidualMlp(m) => m.dof(),
            AnyBiasModel::Identified(m) => m.dof(),
            AnyBiasModel::MotionResidual(m) => m.dof(),
        }
    }

    fn workspace_shape(&self) -> &WorkspaceShape {
        match self {
            AnyBiasModel::None(m) => m.workspace_shape(),
            AnyBiasModel::ModelBased(m) => m.workspace_shape(),
            AnyBiasModel::PaperMlp(m) => m.workspace_shape(),
            AnyBiasModel::FullStateMlp(m) => m.workspace_shape(),
            AnyBiasModel::ResidualMlp(m) => m.workspace_shape(),
            AnyBiasModel::Identified(m) => m.workspace_shape(),
            AnyBiasModel::MotionResidual(m) => m.workspace_shape(),
        }
    }

    fn workspace(&self) -> BiasWorkspace {
        match self {
            AnyBiasModel::None(m) => m.workspace(),
            AnyBiasModel::ModelBased(m) => m.workspace(),
            AnyBiasModel::PaperMlp(m) => m.workspace(),
            AnyBiasModel::FullStateMlp(m) => m.workspace(),
            AnyBiasModel::ResidualMlp(m) => m.workspace(),
            AnyBiasModel::Identified(m) => m.workspace(),
            AnyBiasModel::MotionResidual(m) => m.workspace(),
        }
    }

    #[inline]
    fn predict(&self, q: &[f64], qd: &[f64], ws: &mut BiasWorkspace, tau_bias: &mut [f64]) {
        match self {
            AnyBiasModel::None(m) => m.predict(q, qd, ws, tau_bias),
            AnyBiasModel::ModelBased(m) => m.predict(q, qd, ws, tau_bias),
            AnyBiasModel::PaperMlp(m) => m.predict(q, qd, ws, tau_bias),
            AnyBiasModel::FullStateMlp(m) => m.predict(q, qd, ws, tau_bias),
            AnyBiasModel::ResidualMlp(m) => m.predict(q, qd, ws, tau_bias),
            AnyBiasModel::Identified(m) => m.predict(q, qd, ws, tau_bias),
            AnyBiasModel::MotionResidual(m) => m.predict(q, qd, ws, tau_bias),
        }
    }

    #[inline]
    fn predict_with_std(
        &self,
        q: &[f64],
        qd: &[f64],
        ws: &mut BiasWorkspace,
        tau_bias: &mut [f64],
        tau_std: &mut [f64],
    ) {
        match self {
            AnyBiasModel::None(m) => m.predict_with_std(q, qd, ws, tau_bias, tau_std),
            AnyBiasModel::ModelBased(m) => m.predict_with_std(q, qd, ws, tau_bias, tau_std),
            AnyBiasModel::PaperMlp(m) => m.predict_with_std(q, qd, ws, tau_bias, tau_std),
            AnyBiasModel::FullStateMlp(m) => m.predict_with_std(q, qd, ws, tau_bias, tau_std),
            AnyBiasModel::ResidualMlp(m) => m.predict_with_std(q, qd, ws, tau_bias, tau_std),
            AnyBiasModel::Identified(m) => m.predict_with_std(q, qd, ws, tau_bias, tau_std),
            AnyBiasModel::MotionResidual(m) => m.predict_with_std(q, qd, ws, tau_bias, tau_std),
        }
    }

    fn residual_std(&self) -> &[f64] {
        match self {
            AnyBiasModel::None(m) => m.residual_std(),
            AnyBiasModel::ModelBased(m) => m.residual_std(),
            AnyBiasModel::PaperMlp(m) => m.residual_std(),
            AnyBiasModel::FullStateMlp(m) => m.residual_std(),
            AnyBiasModel::ResidualMlp(m) => m.residual_std(),
            AnyBiasModel::Identified(m) => m.residual_std(),
            AnyBiasModel::MotionResidual(m) => m.residual_std(),
        }
    }

    fn kind_name(&self) -> &'static str {
        self.kind().name()
    }
}

/// The URDF's inertial torque M(q) qdd into `out` (`n`), with `scratch` (`n`) and the
/// robot's workspace: what [`crate::FreeMotionDataset::without_inertia`] takes out of the data
/// the quasi-static kinds train on, and so what they need added back to predict a torque of
/// motion.
fn add_urdf_inertia(
    robot: &tg_kinematics::Robot,
    kin: &mut tg_kinematics::Workspace,
    q: &[f64],
    qd: &[f64],
    qdd: &[f64],
    out: &mut [f64],
) {
    let n = out.len().min(crate::limits::MAX_DOF);
    let (mut with, mut without) = ([0.0; crate::limits::MAX_DOF], [0.0; crate::limits::MAX_DOF]);
    let zeros = [0.0; crate::limits::MAX_DOF];
    let ok = robot
        .inverse_dynamics(q, qd, qdd, kin, &mut with[..n])
        .and_then(|()| robot.inverse_dynamics(q, qd, &zeros[..n], kin, &mut without[..n]));
    if ok.is_err() {
        out.fill(f64::NAN);
        return;
    }
    for j in 0..n {
        out[j] += with[j] - without[j];
    }
}

impl AnyBiasModel {
    /// The whole joint torque of free motion at (q, qd, qdd), the acceleration-aware
    /// prediction an evaluation on moving data needs (the controller keeps
    /// [`BiasModel::predict`]). The motion-aware kinds ([`BiasKind::is_motion_aware`]) model
    /// it themselves; the quasi-static kinds, trained with the URDF's inertia taken out
    /// ([`crate::TrainConfig::remove_inertia`]), predict their bias plus the URDF's
    /// M(q) qdd when `inertia` names the robot and a workspace of it (pass `None` for a model
    /// trained without removing inertia). Allocation-free; NaN for a foreign workspace.
    ///
    /// ```
    /// use tg_calibration::{AnyBiasModel, BiasModel, NoBias};
    /// use tg_kinematics::Robot;
    /// let robot = Robot::mico();
    /// let mut kin = robot.workspace();
    /// let model = AnyBiasModel::from(NoBias::new(vec![0.0; 6]));
    /// let mut ws = model.workspace();
    /// let mut tau = [0.0; 6];
    /// let q = [4.8, 2.9, 1.0, 4.2, 1.4, 1.3];
    /// model.predict_torques(&q, &[0.0; 6], &[1.0; 6], &mut ws, Some((&robot, &mut kin)), &mut tau);
    /// assert!(tau[0] > 0.0); // joint 1's inertia about its axis
    /// ```
    pub fn predict_torques(
        &self,
        q: &[f64],
        qd: &[f64],
        qdd: &[f64],
        ws: &mut BiasWorkspace,
        inertia: Option<(&tg_kinematics::Robot, &mut tg_kinematics::Workspace)>,
        out: &mut [f64],
    ) {
        match self {
            AnyBiasModel::Identified(m) => m.predict_torques(q, qd, qdd, ws, out),
            AnyBiasModel::MotionResidual(m) => {
                m.predict_torques_with_std(q, qd, qdd, ws, out, None)
            }
            other => {
                other.predict(q, qd, ws, out);
                if let Some((robot, kin)) = inertia {
                    add_urdf_inertia(robot, kin, q, qd, qdd, out);
                }
            }
        }
    }

    /// [`AnyBiasModel::predict_torques`] with the per-input sigma of
    /// [`BiasModel::predict_with_std`] (the motion-residual kind's grows away from its
    /// training data).
    pub fn predict_torques_with_std(
        &self,
        q: &[f64],
        qd: &[f64],
        qdd: &[f64],
        ws: &mut BiasWorkspace,
        inertia: Option<(&tg_kinematics::Robot, &mut tg_kinematics::Workspace)>,
        out: &mut [f64],
        std: &mut [f64],
    ) {
        match self {
            AnyBiasModel::Identified(m) => {
                m.predict_torques(q, qd, qdd, ws, out);
                std.copy_from_slice(m.residual_std());
            }
            AnyBiasModel::MotionResidual(m) => {
                m.predict_torques_with_std(q, qd, qdd, ws, out, Some(std))
            }
            other => {
                other.predict_with_std(q, qd, ws, out, std);
                if let Some((robot, kin)) = inertia {
                    add_urdf_inertia(robot, kin, q, qd, qdd, out);
                }
            }
        }
    }
}
