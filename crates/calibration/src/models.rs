//! The four trained bias models and [`AnyBiasModel`], the enum that is passed around, saved
//! and loaded.

use serde::{Deserialize, Serialize};
use tg_kinematics::{Robot, Workspace};

use crate::bias::{refuse, BiasModel, BiasWorkspace, NoBias, WorkspaceShape};
use crate::direction::Direction;
use crate::error::CalibrationError;
use crate::mlp::{Mlp, Normalization, NormalizedMlp};
use crate::robot_source::RobotSource;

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
    shape: WorkspaceShape,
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
        // One buffer serves every joint's network in turn.
        let buffer = nets.iter().map(|n| n.scratch_len()).max().unwrap_or(0);
        let shape = nets.iter().fold(
            WorkspaceShape::new("paper-mlp", nets.len()).with_buffer(buffer),
            |shape, net| shape.with_network(net.mlp.sizes()),
        );
        Ok(PaperMlpBias {
            nets,
            direction,
            residual_std,
            joint_names: None,
            shape,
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

    fn workspace_shape(&self) -> &WorkspaceShape {
        &self.shape
    }

    fn predict(&self, q: &[f64], qd: &[f64], ws: &mut BiasWorkspace, tau_bias: &mut [f64]) {
        let Some((scratch, _)) = ws.parts_for(&self.shape) else {
            return refuse(tau_bias);
        };
        for (j, net) in self.nets.iter().enumerate() {
            let x = paper_features(q[j], qd[j], &self.direction);
            net.predict_unchecked(&x, &mut tau_bias[j..j + 1], scratch);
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
    shape: WorkspaceShape,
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
        // The 3 n features, then the network's scratch.
        let shape = WorkspaceShape::new("full-state-mlp", n)
            .with_buffer(3 * n + net.scratch_len())
            .with_network(net.mlp.sizes());
        Ok(FullStateMlpBias {
            shape,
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

    fn workspace_shape(&self) -> &WorkspaceShape {
        &self.shape
    }

    fn predict(&self, q: &[f64], qd: &[f64], ws: &mut BiasWorkspace, tau_bias: &mut [f64]) {
        let Some((buffer, _)) = ws.parts_for(&self.shape) else {
            return refuse(tau_bias);
        };
        let (features, scratch) = buffer.split_at_mut(3 * self.dof());
        full_state_features(q, qd, &self.direction, features);
        self.net.predict_unchecked(features, tau_bias, scratch);
    }

    fn residual_std(&self) -> &[f64] {
        &self.residual_std
    }

    fn kind_name(&self) -> &'static str {
        "full-state-mlp"
    }
}

/// Parameters of the model-based baseline, one value per joint:
///
/// ```text
/// tau_bias_i = gravity_scale_i g_i(q) + offset_i
///            + coulomb_i dir(qd_i) + coulomb_asymmetry_i |dir(qd_i)| + viscous_i qd_i
///            + eccentricity_sin_i sin(q_i) + eccentricity_cos_i cos(q_i)
///            + ripple_sin_i sin(n_i q_i) + ripple_cos_i cos(n_i q_i),  n_i = ripple_order_i
/// ```
///
/// The gravity scale absorbs a sensor gain error and wrong URDF masses; offset, Coulomb and
/// viscous friction are the classic friction model; the asymmetry is the difference between the
/// friction in the two directions (F+ != F-, which no odd function of qd expresses); the
/// eccentricity terms are a once-per-turn sensor error a sin(q + phi) = a cos(phi) sin(q) +
/// a sin(phi) cos(q), which strain-gauge joint torque sensors on a strain-wave gear show; the
/// ripple is the gear meshing's error, n_i cycles per turn of the joint (an integer for an error
/// that repeats every turn; 0 = none). Given the orders, every term enters linearly, so they are
/// fitted by (regularised) least squares; the orders are chosen on held-out data.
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
    /// Half the difference of the Coulomb friction moving up and down (F+ - F-) / 2, N m.
    #[serde(default)]
    pub coulomb_asymmetry: Vec<f64>,
    /// Once-per-turn sensor error, the coefficient of sin(q_i), N m.
    #[serde(default)]
    pub eccentricity_sin: Vec<f64>,
    /// Once-per-turn sensor error, the coefficient of cos(q_i), N m.
    #[serde(default)]
    pub eccentricity_cos: Vec<f64>,
    /// Order n of the gear ripple: cycles per turn of the joint, 0 for none.
    #[serde(default)]
    pub ripple_order: Vec<f64>,
    /// Gear ripple, the coefficient of sin(n_i q_i), N m.
    #[serde(default)]
    pub ripple_sin: Vec<f64>,
    /// Gear ripple, the coefficient of cos(n_i q_i), N m.
    #[serde(default)]
    pub ripple_cos: Vec<f64>,
}

impl PhysicalParams {
    /// Nominal parameters: the URDF gravity exactly, no offset, no friction.
    pub fn nominal(dof: usize) -> Self {
        PhysicalParams {
            gravity_scale: vec![1.0; dof],
            offset: vec![0.0; dof],
            coulomb: vec![0.0; dof],
            viscous: vec![0.0; dof],
            coulomb_asymmetry: vec![0.0; dof],
            eccentricity_sin: vec![0.0; dof],
            eccentricity_cos: vec![0.0; dof],
            ripple_order: vec![0.0; dof],
            ripple_sin: vec![0.0; dof],
            ripple_cos: vec![0.0; dof],
        }
    }

    /// The classic four-term model (gravity scale, offset, Coulomb, viscous), the other terms
    /// zero: what model files of format 1 without the extended baseline hold.
    pub fn classic(
        gravity_scale: Vec<f64>,
        offset: Vec<f64>,
        coulomb: Vec<f64>,
        viscous: Vec<f64>,
    ) -> Self {
        let n = gravity_scale.len();
        PhysicalParams {
            gravity_scale,
            offset,
            coulomb,
            viscous,
            ..PhysicalParams::nominal(n)
        }
    }

    /// The baseline torque of joint `j` from its regressors: the URDF gravity torque `g`,
    /// `sin q`, `cos q`, the direction feature `dir(qd)` and `qd`. One function serves the
    /// model-based model and the residual model's inline baseline, so both compute it with the
    /// same operations in the same order.
    #[inline]
    pub(crate) fn torque(
        &self,
        j: usize,
        g: f64,
        sin_q: f64,
        cos_q: f64,
        dir: f64,
        qd: f64,
    ) -> f64 {
        let ripple = if self.ripple_order[j] == 0.0 {
            0.0
        } else {
            // validate() admits only integer orders up to MAX_RIPPLE_ORDER_IN_FILE.
            let (s, c) = harmonic(self.ripple_order[j] as u32, sin_q, cos_q);
            self.ripple_sin[j] * s + self.ripple_cos[j] * c
        };
        self.gravity_scale[j] * g
            + self.offset[j]
            + self.coulomb[j] * dir
            + self.coulomb_asymmetry[j] * dir.abs()
            + self.viscous[j] * qd
            + self.eccentricity_sin[j] * sin_q
            + self.eccentricity_cos[j] * cos_q
            + ripple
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
            ("coulomb_asymmetry", &self.coulomb_asymmetry),
            ("eccentricity_sin", &self.eccentricity_sin),
            ("eccentricity_cos", &self.eccentricity_cos),
            ("ripple_order", &self.ripple_order),
            ("ripple_sin", &self.ripple_sin),
            ("ripple_cos", &self.ripple_cos),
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
            ("coulomb_asymmetry", &self.coulomb_asymmetry),
            ("eccentricity_sin", &self.eccentricity_sin),
            ("eccentricity_cos", &self.eccentricity_cos),
            ("ripple_order", &self.ripple_order),
            ("ripple_sin", &self.ripple_sin),
            ("ripple_cos", &self.ripple_cos),
        ] {
            if let Some(j) = v.iter().position(|x| !x.is_finite()) {
                return Err(CalibrationError::NonFiniteData {
                    field,
                    sample: 0,
                    joint: j,
                });
            }
        }
        if let Some(fault) = self.ripple_fault() {
            return Err(CalibrationError::InvalidConfig {
                field: fault.field,
                message: format!(
                    "joint {}: {} = {}: {}",
                    fault.joint + 1,
                    fault.field,
                    fault.value,
                    fault.message
                ),
            });
        }
        Ok(())
    }
}

/// A ripple entry of [`PhysicalParams`] that breaks the rules ([`PhysicalParams::ripple_fault`]).
pub(crate) struct RippleFault {
    /// `ripple_order`, `ripple_sin` or `ripple_cos`.
    pub(crate) field: &'static str,
    /// 0-based joint.
    pub(crate) joint: usize,
    pub(crate) value: f64,
    /// Why it is refused.
    pub(crate) message: &'static str,
}

impl PhysicalParams {
    /// The first ripple entry that breaks the rules: an order that is not a whole number in
    /// 0..=[`MAX_RIPPLE_ORDER_IN_FILE`], or a coefficient where the order is 0 (no ripple;
    /// cos(0 q) would be a second offset, which the baseline's evaluation skips). One check
    /// serves [`PhysicalParams`]'s validation and the file reader, which names the tensor.
    pub(crate) fn ripple_fault(&self) -> Option<RippleFault> {
        for (joint, &order) in self.ripple_order.iter().enumerate() {
            if !valid_ripple_order(order) {
                return Some(RippleFault {
                    field: "ripple_order",
                    joint,
                    value: order,
                    message:
                        "a ripple order is a whole number of cycles per turn, 0 (no ripple) to 4096",
                });
            }
            if order == 0.0 {
                for (field, value) in [
                    ("ripple_sin", self.ripple_sin[joint]),
                    ("ripple_cos", self.ripple_cos[joint]),
                ] {
                    if value != 0.0 {
                        return Some(RippleFault {
                            field,
                            joint,
                            value,
                            message: "must be 0 where ripple_order is 0 (no ripple)",
                        });
                    }
                }
            }
        }
        None
    }
}

/// The highest gear-ripple order a model may hold, cycles per turn: far above what a calibration
/// resolves (the fit tries up to [`crate::MAX_RIPPLE_ORDER`]), and it bounds the cost of
/// [`harmonic`] at 12 squarings.
pub const MAX_RIPPLE_ORDER_IN_FILE: f64 = 4096.0;

/// Whether `n` is a ripple order a model may hold: a whole number in
/// 0..=[`MAX_RIPPLE_ORDER_IN_FILE`]. A sensor error that repeats every turn of the joint has
/// whole orders, and they let [`harmonic`] evaluate the ripple from sin q and cos q.
pub(crate) fn valid_ripple_order(n: f64) -> bool {
    (0.0..=MAX_RIPPLE_ORDER_IN_FILE).contains(&n) && n.fract() == 0.0
}

/// (sin n q, cos n q) from (sin q, cos q): (cos q + i sin q)^n by squaring, a few multiplications
/// instead of a second `sin_cos` per joint and tick (the tick's budget is 2 µs for the whole
/// model). Exact to a few ulp times log2 n.
#[inline]
pub(crate) fn harmonic(n: u32, sin_q: f64, cos_q: f64) -> (f64, f64) {
    let (mut s, mut c) = (0.0, 1.0);
    let (mut bs, mut bc) = (sin_q, cos_q);
    let mut n = n;
    while n > 0 {
        if n & 1 == 1 {
            (s, c) = (s * bc + c * bs, c * bc - s * bs);
        }
        n >>= 1;
        if n > 0 {
            (bs, bc) = (2.0 * bs * bc, bc * bc - bs * bs);
        }
    }
    (s, c)
}

/// The physics baseline the paper does not have: URDF gravity plus per-joint offset, Coulomb
/// friction and its asymmetry, viscous friction, a once-per-turn sensor error and the gear ripple
/// ([`PhysicalParams`]), fitted by regularised linear least squares. Holds a [`Robot`]; its
/// [`BiasModel::workspace`] holds the robot's kinematics [`Workspace`] and the gravity torques,
/// so that [`BiasModel::predict`] does not allocate.
#[derive(Clone, Debug)]
pub struct ModelBasedBias {
    robot: Robot,
    source: RobotSource,
    params: PhysicalParams,
    direction: Direction,
    residual_std: Vec<f64>,
    joint_names: Option<Vec<String>>,
    shape: WorkspaceShape,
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
            // The gravity torques g(q), and the kinematics workspace they are computed in.
            shape: WorkspaceShape::new("model-based", n)
                .with_buffer(n)
                .with_kinematics(),
            source: RobotSource::detect(robot),
            robot: robot.clone(),
            params,
            direction,
            residual_std,
            joint_names: Some(robot.joints().iter().map(|j| j.name.clone()).collect()),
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

    fn workspace_shape(&self) -> &WorkspaceShape {
        &self.shape
    }

    fn workspace(&self) -> BiasWorkspace {
        BiasWorkspace::new(self.shape.clone(), Some(&self.robot))
    }

    fn predict(&self, q: &[f64], qd: &[f64], ws: &mut BiasWorkspace, tau_bias: &mut [f64]) {
        let Some((g, Some(kin))) = ws.parts_for(&self.shape) else {
            return refuse(tau_bias);
        };
        // The caller validated q, so this cannot fail; NaN makes a violated contract visible.
        if self.robot.gravity_torques(q, kin, g).is_err() {
            tau_bias.fill(f64::NAN);
            return;
        }
        let p = &self.params;
        for j in 0..tau_bias.len() {
            let (s, c) = q[j].sin_cos();
            tau_bias[j] = p.torque(j, g[j], s, c, self.direction.apply(qd[j]), qd[j]);
        }
    }

    fn residual_std(&self) -> &[f64] {
        &self.residual_std
    }

    fn kind_name(&self) -> &'static str {
        "model-based"
    }
}

/// The physics baseline plus a deep ensemble trained on what it leaves:
/// `tau_bias = baseline(q, qd) + mean_k net_k(x)`, with `x` the `5 n` features
/// `[sin q, cos q, dir(qd), |dir(qd)|, qd]` of every joint (so the networks see the coupling
/// between joints) and each `net_k` an [`Mlp`] between one shared input and output
/// normalisation.
///
/// The baseline ([`ModelBasedBias`], fitted by least squares) carries what physics explains and
/// extrapolates (gravity, friction, the sensor's once-per-turn error and gear ripple); the
/// networks only learn the rest, so far from the training data the model falls back on physics
/// rather than on an unconstrained network.
///
/// [`BiasModel::predict_with_std`] reports, per joint,
/// `sqrt(aleatoric_j^2 + var_k(net_k,j(x)))`: the irreducible noise estimated on held-out data
/// plus the members' spread at this input (the unbiased sample variance over the K members,
/// because with K = 5 the plain variance understates the spread by a factor 4/5). The spread
/// grows where the members extrapolate differently, so the sigma is larger away from the
/// training data.
///
/// ```
/// use tg_calibration::{BiasModel, Direction, Mlp, ModelBasedBias, Normalization, PhysicalParams, ResidualMlpBias};
/// use tg_kinematics::Robot;
/// let robot = Robot::mico();
/// let baseline = ModelBasedBias::new(&robot, PhysicalParams::nominal(6), Direction::default(), vec![0.0; 6]).unwrap();
/// let members = vec![Mlp::new(&[30, 8, 6], 1).unwrap(), Mlp::new(&[30, 8, 6], 2).unwrap()];
/// let model = ResidualMlpBias::new(baseline, members, Normalization::identity(30),
///     Normalization::identity(6), vec![0.05; 6], vec![0.06; 6]).unwrap();
/// let mut ws = model.workspace();
/// let (mut tau_bias, mut tau_std) = ([0.0; 6], [0.0; 6]);
/// model.predict_with_std(&[3.0; 6], &[0.1; 6], &mut ws, &mut tau_bias, &mut tau_std);
/// assert!(tau_std.iter().all(|s| *s >= 0.05));
/// ```
#[derive(Clone, Debug)]
pub struct ResidualMlpBias {
    baseline: ModelBasedBias,
    members: Vec<Mlp>,
    input: Normalization,
    output: Normalization,
    aleatoric_std: Vec<f64>,
    residual_std: Vec<f64>,
    joint_names: Option<Vec<String>>,
    /// Every member's first layer stacked into one `[5 n -> K h1]` layer with the input
    /// normalisation folded in: the members share their input, so one wide matrix-vector
    /// product replaces K narrow ones (derived from `members`, not stored in files).
    first: Mlp,
    /// The members without their first layer (`[h1, ..., n]`), run on the fused pre-activations
    /// after ReLU; `None` for a member without hidden layers, whose output is `first`'s block.
    tails: Vec<Option<Mlp>>,
    /// The workspace: the baseline's gravity torques (`n`) and kinematics workspace, the
    /// features of the current input (`5 n`, not normalised: `first` does that), the fused
    /// first layer's output (`K h1`), every member's normalised output (`[K, n]`), then the
    /// networks' scratch.
    shape: WorkspaceShape,
}

impl ResidualMlpBias {
    /// A residual model from its baseline, its members (all of the same widths
    /// `[5 n, ..., n]`), the shared normalisations, the per-joint aleatoric std (N m) and the
    /// per-joint [`BiasModel::residual_std`] (N m). The direction convention is the baseline's.
    ///
    /// # Errors
    /// [`CalibrationError::InvalidConfig`] naming `members` (none, or widths that differ or do
    /// not fit `5 n -> n`), `input` / `output` (normalisation of the wrong size or a std that is
    /// not > 0), `aleatoric_std` or `residual_std` (negative or non-finite);
    /// [`CalibrationError::DimensionMismatch`] for std vectors of the wrong length.
    pub fn new(
        baseline: ModelBasedBias,
        members: Vec<Mlp>,
        input: Normalization,
        output: Normalization,
        aleatoric_std: Vec<f64>,
        residual_std: Vec<f64>,
    ) -> Result<Self, CalibrationError> {
        let n = baseline.dof();
        let Some(first) = members.first() else {
            return Err(CalibrationError::InvalidConfig {
                field: "members",
                message: "a residual model needs at least one member network".into(),
            });
        };
        let sizes = first.sizes().to_vec();
        if first.n_inputs() != 5 * n || first.n_outputs() != n {
            return Err(CalibrationError::InvalidConfig {
                field: "members",
                message: format!(
                    "member widths {sizes:?}; a residual model of {n} joints maps {} inputs to {n} outputs",
                    5 * n
                ),
            });
        }
        if let Some(k) = members.iter().position(|m| m.sizes() != sizes.as_slice()) {
            return Err(CalibrationError::InvalidConfig {
                field: "members",
                message: format!(
                    "member {k} has widths {:?}, member 0 {sizes:?}; all members share one architecture",
                    members[k].sizes()
                ),
            });
        }
        for (field, norm, dim) in [("input", &input, 5 * n), ("output", &output, n)] {
            if norm.dim() != dim || norm.std.len() != dim {
                return Err(CalibrationError::InvalidConfig {
                    field,
                    message: format!("normalisation of {} features, expected {dim}", norm.dim()),
                });
            }
            if norm.std.iter().any(|s| !(s.is_finite() && *s > 0.0))
                || norm.mean.iter().any(|m| !m.is_finite())
            {
                return Err(CalibrationError::InvalidConfig {
                    field,
                    message: "normalisation means must be finite and stds finite and > 0".into(),
                });
            }
        }
        check_std("aleatoric_std", &aleatoric_std, n)?;
        check_residual_std(&residual_std, n)?;
        let h1 = sizes[1];
        let k = members.len();
        let mut weights: Vec<f64> = members.iter().flat_map(|m| m.torch_weight(0)).collect();
        let mut biases: Vec<f64> = members.iter().flat_map(|m| m.bias(0).to_vec()).collect();
        // The input normalisation folded into the fused layer, W' = W / std and
        // b' = b - W (mean / std), so that a tick does no per-feature division. (The result
        // differs from normalising first by rounding only, ~1e-16 relative.)
        for (row, b) in weights.chunks_exact_mut(5 * n).zip(&mut biases) {
            for ((w, m), sd) in row.iter_mut().zip(&input.mean).zip(&input.std) {
                *b -= *w * m / sd;
                *w /= sd;
            }
        }
        let mut fused = Mlp::zeros(&[5 * n, k * h1])?;
        fused.set_torch_layer(0, &weights, &biases)?;
        let tails = members
            .iter()
            .map(|m| {
                if m.n_layers() == 1 {
                    return Ok(None);
                }
                let sizes = &m.sizes()[1..];
                let w: Vec<Vec<f64>> = (1..m.n_layers()).map(|l| m.torch_weight(l)).collect();
                let w: Vec<&[f64]> = w.iter().map(Vec::as_slice).collect();
                let b: Vec<&[f64]> = (1..m.n_layers()).map(|l| m.bias(l)).collect();
                Mlp::from_torch_layers(sizes, &w, &b).map(Some)
            })
            .collect::<Result<Vec<_>, CalibrationError>>()?;
        let scratch_len = tails
            .iter()
            .flatten()
            .map(Mlp::scratch_len)
            .chain([fused.scratch_len()])
            .max()
            .unwrap_or(0);
        let shape = members.iter().fold(
            WorkspaceShape::new("residual-mlp", n)
                .with_buffer(n + 5 * n + k * h1 + k * n + scratch_len)
                .with_kinematics(),
            |shape, m| shape.with_network(m.sizes()),
        );
        Ok(ResidualMlpBias {
            joint_names: baseline.joint_names.clone(),
            first: fused,
            tails,
            shape,
            baseline,
            members,
            input,
            output,
            aleatoric_std,
            residual_std,
        })
    }

    /// The physics baseline.
    pub fn baseline(&self) -> &ModelBasedBias {
        &self.baseline
    }

    /// The ensemble members (normalised units; see [`ResidualMlpBias::input`] and
    /// [`ResidualMlpBias::output`]).
    pub fn members(&self) -> &[Mlp] {
        &self.members
    }

    /// The input normalisation shared by the members (`5 n` features).
    pub fn input(&self) -> &Normalization {
        &self.input
    }

    /// The output normalisation shared by the members (`n` residual torques).
    pub fn output(&self) -> &Normalization {
        &self.output
    }

    /// Per-joint aleatoric (irreducible) standard deviation, N m.
    pub fn aleatoric_std(&self) -> &[f64] {
        &self.aleatoric_std
    }

    /// The direction convention (the baseline's).
    pub fn direction(&self) -> Direction {
        self.baseline.direction
    }

    pub(crate) fn set_uncertainty(&mut self, aleatoric_std: Vec<f64>, residual_std: Vec<f64>) {
        self.aleatoric_std = aleatoric_std;
        self.residual_std = residual_std;
    }

    /// The workspace's buffer and kinematics workspace, if `ws` fits this model.
    #[inline]
    fn parts<'w>(&self, ws: &'w mut BiasWorkspace) -> Option<(&'w mut [f64], &'w mut Workspace)> {
        match ws.parts_for(&self.shape) {
            Some((buffer, Some(kin))) => Some((buffer, kin)),
            _ => None,
        }
    }

    /// Baseline into `tau_bias`; returns every member's normalised output at this input
    /// (`[K, n]`, in `buffer`). `buffer` and `kin` are the parts of a workspace of this
    /// model's shape.
    #[inline]
    fn run_members<'w>(
        &self,
        q: &[f64],
        qd: &[f64],
        buffer: &'w mut [f64],
        kin: &mut Workspace,
        tau_bias: &mut [f64],
    ) -> &'w [f64] {
        let n = self.baseline.dof();
        let k = self.members.len();
        let h1 = self.first.n_outputs() / k;
        let (g, rest) = buffer.split_at_mut(n);
        let (features, rest) = rest.split_at_mut(5 * n);
        let (hidden, rest) = rest.split_at_mut(k * h1);
        let (outputs, scratch) = rest.split_at_mut(k * n);
        residual_features(q, qd, &self.baseline.direction, features);
        // The baseline inline, reusing the features' sin, cos and direction instead of a second
        // sin_cos and tanh per joint; PhysicalParams::torque keeps it bit-identical to
        // ModelBasedBias::predict.
        let b = &self.baseline;
        if b.robot.gravity_torques(q, kin, g).is_err() {
            tau_bias.fill(f64::NAN);
        } else {
            let p = &b.params;
            for j in 0..n {
                tau_bias[j] = p.torque(
                    j,
                    g[j],
                    features[j],
                    features[n + j],
                    features[2 * n + j],
                    qd[j],
                );
            }
        }
        self.first.forward_unchecked(features, 1, hidden, scratch);
        for ((tail, h), out) in self
            .tails
            .iter()
            .zip(hidden.chunks_exact_mut(h1))
            .zip(outputs.chunks_exact_mut(n))
        {
            match tail {
                // One output layer (the default architecture): a plain loop over W^T's rows
                // costs less than a kernel call for a 32 x 6 matrix.
                Some(t) if t.n_layers() == 1 => {
                    let (w, bias) = t.params().split_at(h1 * n);
                    out.copy_from_slice(bias);
                    for (hi, row) in h.iter().zip(w.chunks_exact(n)) {
                        // As the kernels' ReLU (NaN and -0 become +0).
                        let a = if *hi > 0.0 { *hi } else { 0.0 };
                        for (o, wv) in out.iter_mut().zip(row) {
                            *o += a * wv;
                        }
                    }
                }
                Some(t) => {
                    for v in h.iter_mut() {
                        *v = if *v > 0.0 { *v } else { 0.0 };
                    }
                    t.forward_unchecked(h, 1, out, scratch);
                }
                None => out.copy_from_slice(h),
            }
        }
        outputs
    }
}

/// Mean of the members' outputs for joint `j` (normalised units); `outputs` is `[K, n]`.
#[inline]
fn member_mean(outputs: &[f64], j: usize, n: usize) -> f64 {
    let k = outputs.len() / n;
    (0..k).map(|m| outputs[m * n + j]).sum::<f64>() / k as f64
}

fn check_std(field: &'static str, v: &[f64], dof: usize) -> Result<(), CalibrationError> {
    if v.len() != dof {
        return Err(CalibrationError::DimensionMismatch {
            argument: field,
            expected: dof,
            actual: v.len(),
        });
    }
    if let Some(j) = v.iter().position(|s| !(s.is_finite() && *s >= 0.0)) {
        return Err(CalibrationError::InvalidConfig {
            field,
            message: format!("joint {j}: {} is not a finite value >= 0", v[j]),
        });
    }
    Ok(())
}

impl BiasModel for ResidualMlpBias {
    fn dof(&self) -> usize {
        self.baseline.dof()
    }

    fn workspace_shape(&self) -> &WorkspaceShape {
        &self.shape
    }

    fn workspace(&self) -> BiasWorkspace {
        BiasWorkspace::new(self.shape.clone(), Some(&self.baseline.robot))
    }

    fn predict(&self, q: &[f64], qd: &[f64], ws: &mut BiasWorkspace, tau_bias: &mut [f64]) {
        let Some((buffer, kin)) = self.parts(ws) else {
            return refuse(tau_bias);
        };
        let outputs = self.run_members(q, qd, buffer, kin, tau_bias);
        let n = tau_bias.len();
        for j in 0..n {
            tau_bias[j] += member_mean(outputs, j, n) * self.output.std[j] + self.output.mean[j];
        }
    }

    fn predict_with_std(
        &self,
        q: &[f64],
        qd: &[f64],
        ws: &mut BiasWorkspace,
        tau_bias: &mut [f64],
        tau_std: &mut [f64],
    ) {
        let Some((buffer, kin)) = self.parts(ws) else {
            refuse(tau_std);
            return refuse(tau_bias);
        };
        let outputs = self.run_members(q, qd, buffer, kin, tau_bias);
        let n = tau_bias.len();
        let k = self.members.len();
        for j in 0..n {
            let mean = member_mean(outputs, j, n);
            // Two passes (mean first) so that a small spread is not lost to cancellation.
            let var = if k > 1 {
                (0..k)
                    .map(|m| (outputs[m * n + j] - mean).powi(2))
                    .sum::<f64>()
                    / (k - 1) as f64
            } else {
                0.0
            };
            let s = self.output.std[j];
            tau_bias[j] += mean * s + self.output.mean[j];
            let a = self.aleatoric_std[j];
            tau_std[j] = (a * a + var * s * s).sqrt();
        }
    }

    fn residual_std(&self) -> &[f64] {
        &self.residual_std
    }

    fn kind_name(&self) -> &'static str {
        "residual-mlp"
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
}

impl BiasKind {
    /// Every kind, in the order of the evaluation tables.
    pub const ALL: [BiasKind; 5] = [
        BiasKind::None,
        BiasKind::ModelBased,
        BiasKind::PaperMlp,
        BiasKind::FullStateMlp,
        BiasKind::ResidualMlp,
    ];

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
                    "unknown bias model kind '{s}' (none, model-based, paper-mlp, full-state-mlp, residual-mlp)"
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
    /// The model kind.
    pub fn kind(&self) -> BiasKind {
        match self {
            AnyBiasModel::None(_) => BiasKind::None,
            AnyBiasModel::ModelBased(_) => BiasKind::ModelBased,
            AnyBiasModel::PaperMlp(_) => BiasKind::PaperMlp,
            AnyBiasModel::FullStateMlp(_) => BiasKind::FullStateMlp,
            AnyBiasModel::ResidualMlp(_) => BiasKind::ResidualMlp,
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
        }
    }

    fn workspace_shape(&self) -> &WorkspaceShape {
        match self {
            AnyBiasModel::None(m) => m.workspace_shape(),
            AnyBiasModel::ModelBased(m) => m.workspace_shape(),
            AnyBiasModel::PaperMlp(m) => m.workspace_shape(),
            AnyBiasModel::FullStateMlp(m) => m.workspace_shape(),
            AnyBiasModel::ResidualMlp(m) => m.workspace_shape(),
        }
    }

    fn workspace(&self) -> BiasWorkspace {
        match self {
            AnyBiasModel::None(m) => m.workspace(),
            AnyBiasModel::ModelBased(m) => m.workspace(),
            AnyBiasModel::PaperMlp(m) => m.workspace(),
            AnyBiasModel::FullStateMlp(m) => m.workspace(),
            AnyBiasModel::ResidualMlp(m) => m.workspace(),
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
        }
    }

    fn residual_std(&self) -> &[f64] {
        match self {
            AnyBiasModel::None(m) => m.residual_std(),
            AnyBiasModel::ModelBased(m) => m.residual_std(),
            AnyBiasModel::PaperMlp(m) => m.residual_std(),
            AnyBiasModel::FullStateMlp(m) => m.residual_std(),
            AnyBiasModel::ResidualMlp(m) => m.residual_std(),
        }
    }

    fn kind_name(&self) -> &'static str {
        self.kind().name()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_harmonic_is_sin_and_cos_of_the_multiple_angle() {
        for n in [1u32, 2, 3, 4, 5, 8, 9, 16, 17, 255, 4096] {
            for q in [-3.1, -1.0, -0.2, 0.0, 0.3, 1.57, 2.9, 6.0] {
                let (s, c) = harmonic(n, f64::sin(q), f64::cos(q));
                let (ws, wc) = (f64::from(n) * q).sin_cos();
                // Squaring multiplies the input's rounding error by up to n.
                let tol = 1e-15 * f64::from(n).max(4.0) * 4.0;
                assert!(
                    (s - ws).abs() < tol && (c - wc).abs() < tol,
                    "n {n}, q {q}: {s} {c} vs {ws} {wc}"
                );
            }
        }
        assert_eq!(harmonic(0, 0.3, 0.9), (0.0, 1.0));
        assert!(valid_ripple_order(0.0) && valid_ripple_order(9.0) && valid_ripple_order(4096.0));
        for bad in [-1.0, 2.5, 4097.0, f64::NAN, f64::INFINITY] {
            assert!(!valid_ripple_order(bad), "{bad}");
        }
    }
}
