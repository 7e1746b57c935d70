//! The three trained bias models and [`AnyBiasModel`], the enum that is passed around, saved
//! and loaded.

use serde::{Deserialize, Serialize};
use tg_kinematics::{Robot, Workspace};

use crate::bias::{BiasModel, NoBias};
use crate::direction::Direction;
use crate::error::CalibrationError;
use crate::mlp::NormalizedMlp;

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

/// The paper's model (Sec. II-C): one small MLP per joint on `(q_i, dir(qd_i))` predicting
/// `tau_bias_i`, so each joint's bias is a curve over its own angle with one branch per
/// direction of motion (the paper's Figs. 3-8). It cannot see that gravity on joint 2 depends on
/// joints 3-6; [`FullStateMlpBias`] can.
#[derive(Clone, Debug)]
pub struct PaperMlpBias {
    nets: Vec<NormalizedMlp>,
    direction: Direction,
    residual_std: Vec<f64>,
    joint_names: Option<Vec<String>>,
    scratch: Vec<f64>,
}

impl PaperMlpBias {
    /// A paper model from one network per joint, each with 2 inputs and 1 output.
    ///
    /// # Errors
    /// [`CalibrationError::InvalidConfig`] for no networks, a network of another input or output
    /// width, normalisations of the wrong size, or a bad `direction`;
    /// [`CalibrationError::DimensionMismatch`] for `residual_std` of the wrong length.
    pub fn new(
        nets: Vec<NormalizedMlp>,
        direction: Direction,
        residual_std: Vec<f64>,
    ) -> Result<Self, CalibrationError> {
        direction.validate()?;
        if nets.is_empty() {
            return Err(CalibrationError::InvalidConfig {
                field: "nets",
                message: "a paper model needs one network per joint".into(),
            });
        }
        for (j, net) in nets.iter().enumerate() {
            if net.mlp.n_inputs() != 2
                || net.mlp.n_outputs() != 1
                || net.input.dim() != 2
                || net.output.dim() != 1
            {
                return Err(CalibrationError::InvalidConfig {
                    field: "nets",
                    message: format!(
                        "joint {j}: network {:?} with normalisations {}/{}; the paper model needs 2 inputs (q, direction) and 1 output",
                        net.mlp.sizes(),
                        net.input.dim(),
                        net.output.dim()
                    ),
                });
            }
        }
        check_residual_std(&residual_std, nets.len())?;
        let scratch = vec![0.0; nets.iter().map(|n| n.scratch_len()).max().unwrap_or(0)];
        Ok(PaperMlpBias {
            nets,
            direction,
            residual_std,
            joint_names: None,
            scratch,
        })
    }

    /// The per-joint networks.
    pub fn nets(&self) -> &[NormalizedMlp] {
        &self.nets
    }

    /// The direction convention.
    pub fn direction(&self) -> Direction {
        self.direction
    }
}

impl BiasModel for PaperMlpBias {
    fn dof(&self) -> usize {
        self.nets.len()
    }

    fn predict(&mut self, q: &[f64], qd: &[f64], tau_bias: &mut [f64]) {
        for (j, net) in self.nets.iter().enumerate() {
            let x = paper_features(q[j], qd[j], &self.direction);
            net.predict_unchecked(&x, &mut tau_bias[j..j + 1], &mut self.scratch);
        }
    }

    fn residual_std(&self) -> &[f64] {
        &self.residual_std
    }

    fn kind_name(&self) -> &'static str {
        "paper-mlp"
    }
}

/// One MLP on every joint's `(sin q, cos q, dir(qd))` predicting every joint's bias, since the
/// gravity torque on a joint depends on the angles of the joints after it. Features are ordered
/// `[sin q_1..n, cos q_1..n, dir(qd_1..n)]`.
#[derive(Clone, Debug)]
pub struct FullStateMlpBias {
    net: NormalizedMlp,
    direction: Direction,
    residual_std: Vec<f64>,
    joint_names: Option<Vec<String>>,
    features: Vec<f64>,
    scratch: Vec<f64>,
}

impl FullStateMlpBias {
    /// A full-state model from a network with `3 n` inputs and `n` outputs.
    ///
    /// # Errors
    /// [`CalibrationError::InvalidConfig`] when the widths do not match `3 n -> n` or the
    /// normalisations do not match the network; [`CalibrationError::DimensionMismatch`] for
    /// `residual_std`.
    pub fn new(
        net: NormalizedMlp,
        direction: Direction,
        residual_std: Vec<f64>,
    ) -> Result<Self, CalibrationError> {
        direction.validate()?;
        let n = net.mlp.n_outputs();
        if net.mlp.n_inputs() != 3 * n || net.input.dim() != 3 * n || net.output.dim() != n {
            return Err(CalibrationError::InvalidConfig {
                field: "net",
                message: format!(
                    "network {:?} with normalisations {}/{}; a full-state model for {n} joints needs {} inputs",
                    net.mlp.sizes(),
                    net.input.dim(),
                    net.output.dim(),
                    3 * n
                ),
            });
        }
        check_residual_std(&residual_std, n)?;
        Ok(FullStateMlpBias {
            features: vec![0.0; 3 * n],
            scratch: vec![0.0; net.scratch_len()],
            net,
            direction,
            residual_std,
            joint_names: None,
        })
    }

    /// The network.
    pub fn net(&self) -> &NormalizedMlp {
        &self.net
    }

    /// The direction convention.
    pub fn direction(&self) -> Direction {
        self.direction
    }
}

impl BiasModel for FullStateMlpBias {
    fn dof(&self) -> usize {
        self.net.mlp.n_outputs()
    }

    fn predict(&mut self, q: &[f64], qd: &[f64], tau_bias: &mut [f64]) {
        full_state_features(q, qd, &self.direction, &mut self.features);
        self.net
            .predict_unchecked(&self.features, tau_bias, &mut self.scratch);
    }

    fn residual_std(&self) -> &[f64] {
        &self.residual_std
    }

    fn kind_name(&self) -> &'static str {
        "full-state-mlp"
    }
}

/// Parameters of the model-based baseline, one value per joint:
/// `tau_bias_i = gravity_scale_i * g_i(q) + offset_i + coulomb_i * dir(qd_i) + viscous_i * qd_i`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct PhysicalParams {
    /// Scale of the URDF gravity torque (1 = the URDF's masses are right), dimensionless.
    pub gravity_scale: Vec<f64>,
    /// Constant sensor offset, N m.
    pub offset: Vec<f64>,
    /// Coulomb friction, N m.
    pub coulomb: Vec<f64>,
    /// Viscous friction, N m s / rad.
    pub viscous: Vec<f64>,
}

impl PhysicalParams {
    /// Nominal parameters: the URDF gravity exactly, no offset, no friction.
    pub fn nominal(dof: usize) -> Self {
        PhysicalParams {
            gravity_scale: vec![1.0; dof],
            offset: vec![0.0; dof],
            coulomb: vec![0.0; dof],
            viscous: vec![0.0; dof],
        }
    }

    /// Number of joints.
    pub fn dof(&self) -> usize {
        self.gravity_scale.len()
    }

    fn validate(&self) -> Result<(), CalibrationError> {
        let n = self.dof();
        for (argument, v) in [
            ("offset", &self.offset),
            ("coulomb", &self.coulomb),
            ("viscous", &self.viscous),
        ] {
            if v.len() != n {
                return Err(CalibrationError::DimensionMismatch {
                    argument,
                    expected: n,
                    actual: v.len(),
                });
            }
        }
        for (field, v) in [
            ("gravity_scale", &self.gravity_scale),
            ("offset", &self.offset),
            ("coulomb", &self.coulomb),
            ("viscous", &self.viscous),
        ] {
            if let Some(j) = v.iter().position(|x| !x.is_finite()) {
                return Err(CalibrationError::NonFiniteData {
                    field,
                    sample: 0,
                    joint: j,
                });
            }
        }
        Ok(())
    }
}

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
    /// ([`AnyBiasModel::load_with_robot`]).
    External,
}

/// The physics baseline the paper does not have: URDF gravity plus per-joint offset, Coulomb
/// and viscous friction, fitted by linear least squares. Holds a [`Robot`] and its
/// [`Workspace`] so that [`BiasModel::predict`] does not allocate.
#[derive(Clone, Debug)]
pub struct ModelBasedBias {
    robot: Robot,
    ws: Workspace,
    source: RobotSource,
    params: PhysicalParams,
    direction: Direction,
    residual_std: Vec<f64>,
    joint_names: Option<Vec<String>>,
    g: Vec<f64>,
}

impl ModelBasedBias {
    /// A model-based bias for `robot` with the given parameters. The robot source is detected
    /// ([`RobotSource::BundledMico`] when `robot` equals [`Robot::mico`], else
    /// [`RobotSource::External`]); set a URDF with [`ModelBasedBias::with_source`].
    ///
    /// # Errors
    /// Parameter vectors or `residual_std` whose length is not the robot's dof, non-finite
    /// parameters, a bad `direction`.
    pub fn new(
        robot: &Robot,
        params: PhysicalParams,
        direction: Direction,
        residual_std: Vec<f64>,
    ) -> Result<Self, CalibrationError> {
        direction.validate()?;
        params.validate()?;
        let n = robot.dof();
        if params.dof() != n {
            return Err(CalibrationError::RobotMismatch {
                message: format!(
                    "parameters for {} joints, robot '{}' has {n}",
                    params.dof(),
                    robot.name()
                ),
            });
        }
        check_residual_std(&residual_std, n)?;
        Ok(ModelBasedBias {
            ws: robot.workspace(),
            source: if crate::persist::is_bundled_mico(robot) {
                RobotSource::BundledMico
            } else {
                RobotSource::External
            },
            robot: robot.clone(),
            params,
            direction,
            residual_std,
            joint_names: Some(robot.joints().iter().map(|j| j.name.clone()).collect()),
            g: vec![0.0; n],
        })
    }

    /// Records where the robot came from (stored in the model file).
    pub fn with_source(mut self, source: RobotSource) -> Self {
        self.source = source;
        self
    }

    /// The fitted parameters.
    pub fn params(&self) -> &PhysicalParams {
        &self.params
    }

    /// The robot.
    pub fn robot(&self) -> &Robot {
        &self.robot
    }

    /// Where the robot came from.
    pub fn source(&self) -> &RobotSource {
        &self.source
    }

    /// The direction convention.
    pub fn direction(&self) -> Direction {
        self.direction
    }
}

impl BiasModel for ModelBasedBias {
    fn dof(&self) -> usize {
        self.params.dof()
    }

    fn predict(&mut self, q: &[f64], qd: &[f64], tau_bias: &mut [f64]) {
        // The caller validated q, so this cannot fail; NaN makes a violated contract visible.
        if self
            .robot
            .gravity_torques(q, &mut self.ws, &mut self.g)
            .is_err()
        {
            tau_bias.fill(f64::NAN);
            return;
        }
        let p = &self.params;
        for j in 0..tau_bias.len() {
            tau_bias[j] = p.gravity_scale[j] * self.g[j]
                + p.offset[j]
                + p.coulomb[j] * self.direction.apply(qd[j])
                + p.viscous[j] * qd[j];
        }
    }

    fn residual_std(&self) -> &[f64] {
        &self.residual_std
    }

    fn kind_name(&self) -> &'static str {
        "model-based"
    }
}

/// The kinds of bias model.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum BiasKind {
    /// No calibration ([`NoBias`]).
    None,
    /// URDF gravity + offset + Coulomb + viscous friction ([`ModelBasedBias`]).
    ModelBased,
    /// One MLP per joint on (q_i, dir_i), the paper's model ([`PaperMlpBias`]).
    PaperMlp,
    /// One MLP on all joints' (sin q, cos q, dir) ([`FullStateMlpBias`]).
    FullStateMlp,
}

impl BiasKind {
    /// Every kind, in the order of the evaluation tables.
    pub const ALL: [BiasKind; 4] = [
        BiasKind::None,
        BiasKind::ModelBased,
        BiasKind::PaperMlp,
        BiasKind::FullStateMlp,
    ];

    /// The stable name ("none", "model-based", "paper-mlp", "full-state-mlp"), as returned by
    /// [`BiasModel::kind_name`] and stored in model files.
    pub fn name(self) -> &'static str {
        match self {
            BiasKind::None => "none",
            BiasKind::ModelBased => "model-based",
            BiasKind::PaperMlp => "paper-mlp",
            BiasKind::FullStateMlp => "full-state-mlp",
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
                    "unknown bias model kind '{s}' (none, model-based, paper-mlp, full-state-mlp)"
                ),
            })
    }
}

/// Any bias model: what is trained, saved, loaded, pickled and handed to the controller. It
/// implements [`BiasModel`] by dispatching to the variant.
///
/// ```
/// use tg_calibration::{AnyBiasModel, BiasModel, NoBias};
/// let mut model = AnyBiasModel::from(NoBias::new(vec![0.1; 6]));
/// let bytes = model.to_bytes().unwrap();
/// let mut back = AnyBiasModel::from_bytes(&bytes).unwrap();
/// let mut tau_bias = [1.0; 6];
/// back.predict(&[0.0; 6], &[0.0; 6], &mut tau_bias);
/// assert_eq!(tau_bias, [0.0; 6]);
/// assert_eq!(back.kind_name(), model.kind_name());
/// ```
#[derive(Clone, Debug)]
#[non_exhaustive]
// A model is built once and then used in place; the size difference between the variants (the
// model-based one holds a kinematics workspace) never costs a copy in the control loop.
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

impl AnyBiasModel {
    /// The model kind.
    pub fn kind(&self) -> BiasKind {
        match self {
            AnyBiasModel::None(_) => BiasKind::None,
            AnyBiasModel::ModelBased(_) => BiasKind::ModelBased,
            AnyBiasModel::PaperMlp(_) => BiasKind::PaperMlp,
            AnyBiasModel::FullStateMlp(_) => BiasKind::FullStateMlp,
        }
    }

    /// The direction convention (none for [`BiasKind::None`]).
    pub fn direction(&self) -> Option<Direction> {
        match self {
            AnyBiasModel::None(_) => None,
            AnyBiasModel::ModelBased(m) => Some(m.direction),
            AnyBiasModel::PaperMlp(m) => Some(m.direction),
            AnyBiasModel::FullStateMlp(m) => Some(m.direction),
        }
    }

    /// Joint names, when known (stored in the model file).
    pub fn joint_names(&self) -> Option<&[String]> {
        match self {
            AnyBiasModel::None(_) => None,
            AnyBiasModel::ModelBased(m) => m.joint_names.as_deref(),
            AnyBiasModel::PaperMlp(m) => m.joint_names.as_deref(),
            AnyBiasModel::FullStateMlp(m) => m.joint_names.as_deref(),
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
        }
        Ok(())
    }

    pub(crate) fn set_residual_std(&mut self, residual_std: Vec<f64>) {
        match self {
            AnyBiasModel::None(m) => m.set_residual_std(residual_std),
            AnyBiasModel::ModelBased(m) => m.residual_std = residual_std,
            AnyBiasModel::PaperMlp(m) => m.residual_std = residual_std,
            AnyBiasModel::FullStateMlp(m) => m.residual_std = residual_std,
        }
    }

    /// The model as a trait object, for code written against [`BiasModel`].
    pub fn as_dyn_mut(&mut self) -> &mut dyn BiasModel {
        match self {
            AnyBiasModel::None(m) => m,
            AnyBiasModel::ModelBased(m) => m,
            AnyBiasModel::PaperMlp(m) => m,
            AnyBiasModel::FullStateMlp(m) => m,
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
        }
    }

    #[inline]
    fn predict(&mut self, q: &[f64], qd: &[f64], tau_bias: &mut [f64]) {
        match self {
            AnyBiasModel::None(m) => m.predict(q, qd, tau_bias),
            AnyBiasModel::ModelBased(m) => m.predict(q, qd, tau_bias),
            AnyBiasModel::PaperMlp(m) => m.predict(q, qd, tau_bias),
            AnyBiasModel::FullStateMlp(m) => m.predict(q, qd, tau_bias),
        }
    }

    #[inline]
    fn predict_with_std(
        &mut self,
        q: &[f64],
        qd: &[f64],
        tau_bias: &mut [f64],
        tau_std: &mut [f64],
    ) {
        match self {
            AnyBiasModel::None(m) => m.predict_with_std(q, qd, tau_bias, tau_std),
            AnyBiasModel::ModelBased(m) => m.predict_with_std(q, qd, tau_bias, tau_std),
            AnyBiasModel::PaperMlp(m) => m.predict_with_std(q, qd, tau_bias, tau_std),
            AnyBiasModel::FullStateMlp(m) => m.predict_with_std(q, qd, tau_bias, tau_std),
        }
    }

    fn residual_std(&self) -> &[f64] {
        match self {
            AnyBiasModel::None(m) => m.residual_std(),
            AnyBiasModel::ModelBased(m) => m.residual_std(),
            AnyBiasModel::PaperMlp(m) => m.residual_std(),
            AnyBiasModel::FullStateMlp(m) => m.residual_std(),
        }
    }

    fn kind_name(&self) -> &'static str {
        self.kind().name()
    }
}
