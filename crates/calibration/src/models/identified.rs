//! The motion-aware models: [`IdentifiedBias`], the arm's rigid-body dynamics with identified
//! inertial parameters plus friction, and [`MotionResidualBias`], that baseline plus an
//! ensemble on what it leaves, which falls back on the baseline away from its training data.
//!
//! Both predict the whole joint torque of free motion, tau(q, qd, qdd)
//! ([`IdentifiedBias::predict_torques`]); through [`BiasModel::predict`] (the controller's
//! (q, qd) interface) they predict it at qdd = 0, the quasi-static bias a grasp needs.

use tg_kinematics::{Robot, Workspace, PARAMS_PER_BODY};

use super::{check_residual_std, ModelBasedBias};
use crate::bias::{refuse, BiasModel, BiasWorkspace, WorkspaceShape};
use crate::direction::Direction;
use crate::error::CalibrationError;
use crate::mlp::{Mlp, Normalization};
use crate::robot_source::RobotSource;

/// Number of features per joint of [`MotionResidualBias`]:
/// `[sin q, cos q, dir(qd), |dir(qd)|, qd, qdd]`.
pub const MOTION_FEATURES_PER_JOINT: usize = 6;

/// The features of [`MotionResidualBias`], in blocks of `n`:
/// `[sin q, cos q, dir(qd), |dir(qd)|, qd, qdd]`.
#[inline]
pub(crate) fn motion_features(
    q: &[f64],
    qd: &[f64],
    qdd: &[f64],
    direction: &Direction,
    out: &mut [f64],
) {
    let n = q.len();
    for j in 0..n {
        let (s, c) = q[j].sin_cos();
        let d = direction.apply(qd[j]);
        out[j] = s;
        out[n + j] = c;
        out[2 * n + j] = d;
        out[3 * n + j] = d.abs();
        out[4 * n + j] = qd[j];
        out[5 * n + j] = qdd[j];
    }
}

/// Identified rigid-body dynamics plus friction (Gaz et al., RA-L 2019, eqs. 1 and 11; the
/// friction terms of [`crate::PhysicalParams`]):
/// `tau_j = [Y(q, qd, qdd) theta]_j + offset_j + coulomb_j dir(qd_j) +
/// asymmetry_j |dir(qd_j)| + viscous_j qd_j + e_sin_j sin q_j + e_cos_j cos q_j`, the last two
/// terms the sensor's once-per-turn error.
///
/// `theta` holds ten inertial parameters per body
/// ([`tg_kinematics::Robot::inertial_parameters`]); they are fitted by least squares with a
/// ridge penalty towards the URDF's values (a physically plausible prior, as Gaz et al.'s
/// penalty method), so that what the excitation does not determine stays at the URDF. The
/// friction and the robot (its kinematics, its [`RobotSource`] for the model file) live in an
/// inner [`ModelBasedBias`] whose gravity term is replaced by the identified dynamics.
#[derive(Clone, Debug)]
pub struct IdentifiedBias {
    pub(super) friction: ModelBasedBias,
    theta: Vec<f64>,
    pub(super) residual_std: Vec<f64>,
    pub(super) joint_names: Option<Vec<String>>,
    /// `n` zeros (the qdd of the quasi-static prediction), then the `n` dynamics torques.
    shape: WorkspaceShape,
}

impl IdentifiedBias {
    /// The model from its friction terms (a [`ModelBasedBias`] whose `gravity_scale` must be
    /// 1: the identified dynamics replace the URDF's gravity) and the inertial parameters.
    ///
    /// # Errors
    /// [`CalibrationError::DimensionMismatch`] for `theta` not of `10 n` values or a
    /// `residual_std` of another length; [`CalibrationError::InvalidConfig`] for a non-finite
    /// `theta` or a gravity scale other than 1.
    pub fn new(
        friction: ModelBasedBias,
        theta: Vec<f64>,
        residual_std: Vec<f64>,
    ) -> Result<Self, CalibrationError> {
        let n = friction.dof();
        if theta.len() != PARAMS_PER_BODY * n {
            return Err(CalibrationError::DimensionMismatch {
                argument: "theta",
                expected: PARAMS_PER_BODY * n,
                actual: theta.len(),
            });
        }
        if let Some(i) = theta.iter().position(|v| !v.is_finite()) {
            return Err(CalibrationError::InvalidConfig {
                field: "theta",
                message: format!("parameter {i} (body {}) is {}", i / 10, theta[i]),
            });
        }
        if friction.params.gravity_scale.iter().any(|g| *g != 1.0) {
            return Err(CalibrationError::InvalidConfig {
                field: "gravity_scale",
                message: "an identified model's dynamics carry gravity; the scale must be 1".into(),
            });
        }
        check_residual_std(&residual_std, n)?;
        Ok(IdentifiedBias {
            joint_names: friction.joint_names.clone(),
            shape: WorkspaceShape::new("identified", n)
                .with_buffer(2 * n)
                .with_kinematics(),
            friction,
            theta,
            residual_std,
        })
    }

    /// The inertial parameters, ten per body.
    pub fn theta(&self) -> &[f64] {
        &self.theta
    }

    /// The friction terms and the robot, as a model-based model (gravity scale 1).
    pub fn friction(&self) -> &ModelBasedBias {
        &self.friction
    }

    /// The robot.
    pub fn robot(&self) -> &Robot {
        &self.friction.robot
    }

    /// Where the robot came from.
    pub fn source(&self) -> &RobotSource {
        self.friction.source()
    }

    /// Records where the robot came from (stored in the model file).
    pub(crate) fn set_robot_source(&mut self, source: RobotSource) {
        self.friction = self.friction.clone().with_source(source);
    }

    /// The direction convention.
    pub fn direction(&self) -> Direction {
        self.friction.direction
    }

    /// The whole joint torque at (q, qd, qdd) into `out`, with `dyn_out` (`n`) and `kin` as
    /// scratch. NaN when the dynamics fail (inputs the caller did not validate).
    #[inline]
    fn torques_into(
        &self,
        q: &[f64],
        qd: &[f64],
        qdd: &[f64],
        kin: &mut Workspace,
        dyn_out: &mut [f64],
        out: &mut [f64],
    ) {
        let robot = &self.friction.robot;
        if robot
            .inverse_dynamics_with_parameters(q, qd, qdd, &self.theta, kin, dyn_out)
            .is_err()
        {
            out.fill(f64::NAN);
            return;
        }
        let p = &self.friction.params;
        let d = &self.friction.direction;
        for j in 0..out.len() {
            let (s, c) = q[j].sin_cos();
            out[j] = p.torque(j, dyn_out[j], s, c, d.apply(qd[j]), qd[j]);
        }
    }

    /// The whole joint torque of free motion at (q, qd, qdd), allocation-free. A workspace of
    /// another shape gives NaN.
    pub fn predict_torques(
        &self,
        q: &[f64],
        qd: &[f64],
        qdd: &[f64],
        ws: &mut BiasWorkspace,
        out: &mut [f64],
    ) {
        let n = self.dof();
        let Some((buffer, Some(kin))) = ws.parts_for(&self.shape) else {
            return refuse(out);
        };
        self.torques_into(q, qd, qdd, kin, &mut buffer[n..2 * n], out);
    }

    /// As [`IdentifiedBias::predict_torques`], reusing sin q, cos q and dir(qd) from the
    /// motion features `feats` (blocks of n) instead of a second sin_cos and tanh per joint.
    pub(super) fn torques_with_features(
        &self,
        q: &[f64],
        qd: &[f64],
        qdd: &[f64],
        feats: &[f64],
        kin: &mut Workspace,
        scratch: &mut [f64],
        out: &mut [f64],
    ) {
        let n = out.len();
        let robot = &self.friction.robot;
        if robot
            .inverse_dynamics_with_parameters(q, qd, qdd, &self.theta, kin, scratch)
            .is_err()
        {
            out.fill(f64::NAN);
            return;
        }
        let p = &self.friction.params;
        for j in 0..n {
            out[j] = p.torque(
                j,
                scratch[j],
                feats[j],
                feats[n + j],
                feats[2 * n + j],
                qd[j],
            );
        }
    }
}

impl BiasModel for IdentifiedBias {
    fn dof(&self) -> usize {
        self.friction.dof()
    }

    fn workspace_shape(&self) -> &WorkspaceShape {
        &self.shape
    }

    fn workspace(&self) -> BiasWorkspace {
        BiasWorkspace::new(self.shape.clone(), Some(&self.friction.robot))
    }

    fn predict(&self, q: &[f64], qd: &[f64], ws: &mut BiasWorkspace, tau_bias: &mut [f64]) {
        let n = self.dof();
        let Some((buffer, Some(kin))) = ws.parts_for(&self.shape) else {
            return refuse(tau_bias);
        };
        let (zeros, dyn_out) = buffer.split_at_mut(n);
        zeros.fill(0.0);
        self.torques_into(q, qd, zeros, kin, dyn_out, tau_bias);
    }

    fn residual_std(&self) -> &[f64] {
        &self.residual_std
    }

    fn kind_name(&self) -> &'static str {
        "identified"
    }
}

/// Where the training data were, for the fallback: per raw input `(q, qd, qdd)` of every joint
/// (`3 n` values), the training range `[lo, hi]` and a scale (the training std, floored).
#[derive(Clone, Debug, PartialEq)]
pub struct Support {
    /// Lower ends, `[q_1..n, qd_1..n, qdd_1..n]`.
    pub lo: Vec<f64>,
    /// Upper ends.
    pub hi: Vec<f64>,
    /// Scales (> 0) that distances outside the range are measured in.
    pub scale: Vec<f64>,
    /// The distance (in scales) at which the correction's weight falls to exp(-1).
    pub width: f64,
}

impl Support {
    /// The squared distance of this input from the training ranges, in [`Support::width`]s:
    /// 0 inside every range, else the sum over the `3 n` inputs of the squared distance past
    /// the range, in scales, divided by width^2.
    #[inline]
    pub fn distance2(&self, q: &[f64], qd: &[f64], qdd: &[f64]) -> f64 {
        let n = q.len();
        let mut d2 = 0.0;
        for (block, x) in [q, qd, qdd].into_iter().enumerate() {
            for j in 0..n {
                let i = block * n + j;
                let v = x[j];
                let out = if v < self.lo[i] {
                    self.lo[i] - v
                } else if v > self.hi[i] {
                    v - self.hi[i]
                } else {
                    0.0
                };
                let z = out / self.scale[i];
                d2 += z * z;
            }
        }
        d2 / (self.width * self.width)
    }

    /// The weight in [0, 1] of the learned correction at this input: exp(-distance2), 1 inside
    /// the training ranges.
    #[inline]
    pub fn weight(&self, q: &[f64], qd: &[f64], qdd: &[f64]) -> f64 {
        let d2 = self.distance2(q, qd, qdd);
        if d2 == 0.0 {
            1.0
        } else {
            (-d2).exp()
        }
    }

    fn validate(&self, n: usize) -> Result<(), CalibrationError> {
        for (field, v) in [
            ("support_lo", &self.lo),
            ("support_hi", &self.hi),
            ("support_scale", &self.scale),
        ] {
            if v.len() != 3 * n {
                return Err(CalibrationError::DimensionMismatch {
                    argument: field,
                    expected: 3 * n,
                    actual: v.len(),
                });
            }
            if v.iter().any(|x| !x.is_finite()) {
                return Err(CalibrationError::InvalidConfig {
                    field,
                    message: "values must be finite".into(),
                });
            }
        }
        if self.scale.iter().any(|s| *s <= 0.0)
            || self.lo.iter().zip(&self.hi).any(|(l, h)| l > h)
            || !(self.width.is_finite() && self.width > 0.0)
        {
            return Err(CalibrationError::InvalidConfig {
                field: "support",
                message: "scales and width must be > 0 and lo <= hi".into(),
            });
        }
        Ok(())
    }
}

/// The identified baseline plus a deep ensemble on its residual, over the features
/// `[sin q, cos q, dir(qd), |dir(qd)|, qd, qdd]` of every joint, that knows where its training
/// data were (issue 32, item 6):
///
/// `tau = baseline(q, qd, qdd) + w(x) mean_k net_k(x)`, with `w = exp(-d^2)` the [`Support`]
/// weight (1 on the training ranges, falling to 0 away from them; d the distance in widths),
/// and per joint
/// `sigma^2 = w^2 (aleatoric^2 + var_k net_k(x)) + (1 - w^2) baseline_std^2 (1 + d^2)^2`: inside
/// the data the ensemble's spread plus the noise the held-out data showed; away from them the
/// baseline's own held-out error, which is larger (the correction would not be needed
/// otherwise), growing with the distance, because identified parameters extrapolate too: what
/// the excitation confounded with them (a sensor error that looks like gravity over part of a
/// joint's range) is wrong elsewhere. Far from the data the model is its physics baseline and
/// says so.
#[derive(Clone, Debug)]
pub struct MotionResidualBias {
    baseline: IdentifiedBias,
    members: Vec<Mlp>,
    input: Normalization,
    output: Normalization,
    aleatoric_std: Vec<f64>,
    baseline_std: Vec<f64>,
    support: Support,
    pub(super) residual_std: Vec<f64>,
    pub(super) joint_names: Option<Vec<String>>,
    /// For members of one hidden layer (the default): their first layers stacked into one
    /// `[6 n -> K h1]` layer with the input normalisation folded in, and their output layers
    /// as `[K, h1, n]` weights then `[K, n]` biases (derived from `members`, not stored), so
    /// that a tick runs one wide matrix-vector product instead of K narrow ones, as
    /// [`crate::ResidualMlpBias`] does.
    fused: Option<(Mlp, Vec<f64>)>,
    /// Buffer: baseline scratch (`2 n`: zeros, dynamics), features (`6 n`), normalised
    /// features (`6 n`), the members' outputs (`K n`), the fused hidden layer (`K h1`), network
    /// scratch.
    shape: WorkspaceShape,
}

/// The fused layers of [`MotionResidualBias`] when every member has one hidden layer.
fn fuse(
    members: &[Mlp],
    input: &Normalization,
) -> Result<Option<(Mlp, Vec<f64>)>, CalibrationError> {
    if members.iter().any(|m| m.n_layers() != 2) {
        return Ok(None);
    }
    let f = members[0].n_inputs();
    let (h1, n) = (members[0].sizes()[1], members[0].n_outputs());
    let mut weights: Vec<f64> = members.iter().flat_map(|m| m.torch_weight(0)).collect();
    let mut biases: Vec<f64> = members.iter().flat_map(|m| m.bias(0).to_vec()).collect();
    for (row, b) in weights.chunks_exact_mut(f).zip(&mut biases) {
        for ((w, m), sd) in row.iter_mut().zip(&input.mean).zip(&input.std) {
            *b -= *w * m / sd;
            *w /= sd;
        }
    }
    let mut first = Mlp::zeros(&[f, members.len() * h1])?;
    first.set_torch_layer(0, &weights, &biases)?;
    let mut out = Vec::with_capacity(members.len() * (h1 + 1) * n);
    for m in members {
        // torch weight of the output layer: [n, h1]; stored here as [h1, n].
        let w = m.torch_weight(1);
        for h in 0..h1 {
            for j in 0..n {
                out.push(w[j * h1 + h]);
            }
        }
    }
    for m in members {
        out.extend_from_slice(m.bias(1));
    }
    Ok(Some((first, out)))
}

impl MotionResidualBias {
    /// A model from its parts; members all `[6 n, ..., n]`.
    ///
    /// # Errors
    /// [`CalibrationError::InvalidConfig`] naming `members`, `input`, `output`, `support` or
    /// a std vector; [`CalibrationError::DimensionMismatch`] for vectors of the wrong length.
    pub fn new(
        baseline: IdentifiedBias,
        members: Vec<Mlp>,
        input: Normalization,
        output: Normalization,
        aleatoric_std: Vec<f64>,
        baseline_std: Vec<f64>,
        support: Support,
        residual_std: Vec<f64>,
    ) -> Result<Self, CalibrationError> {
        let n = baseline.dof();
        let f = MOTION_FEATURES_PER_JOINT * n;
        let Some(first) = members.first() else {
            return Err(CalibrationError::InvalidConfig {
                field: "members",
                message: "a motion-residual model needs at least one member network".into(),
            });
        };
        let sizes = first.sizes().to_vec();
        if first.n_inputs() != f || first.n_outputs() != n {
            return Err(CalibrationError::InvalidConfig {
                field: "members",
                message: format!(
                    "member widths {sizes:?}; a motion-residual model of {n} joints maps {f} inputs to {n} outputs"
                ),
            });
        }
        if let Some(k) = members.iter().position(|m| m.sizes() != sizes.as_slice()) {
            return Err(CalibrationError::InvalidConfig {
                field: "members",
                message: format!("member {k} has other widths than member 0 {sizes:?}"),
            });
        }
        for (field, norm, dim) in [("input", &input, f), ("output", &output, n)] {
            if norm.dim() != dim
                || norm.std.len() != dim
                || norm.std.iter().any(|s| !(s.is_finite() && *s > 0.0))
                || norm.mean.iter().any(|m| !m.is_finite())
            {
                return Err(CalibrationError::InvalidConfig {
                    field,
                    message: format!(
                        "normalisation of {dim} features with finite means and stds > 0 expected"
                    ),
                });
            }
        }
        check_residual_std(&aleatoric_std, n)?;
        check_residual_std(&baseline_std, n)?;
        check_residual_std(&residual_std, n)?;
        support.validate(n)?;
        let k = members.len();
        let fused = fuse(&members, &input)?;
        let hidden = fused.as_ref().map_or(0, |(first, _)| first.n_outputs());
        let scratch = members
            .iter()
            .map(Mlp::scratch_len)
            .chain(fused.iter().map(|(first, _)| first.scratch_len()))
            .max()
            .unwrap_or(0);
        let shape = members.iter().fold(
            WorkspaceShape::new("motion-residual", n)
                .with_buffer(2 * n + 2 * f + k * n + hidden + scratch)
                .with_kinematics(),
            |shape, m| shape.with_network(m.sizes()),
        );
        Ok(MotionResidualBias {
            joint_names: baseline.joint_names.clone(),
            baseline,
            members,
            input,
            output,
            aleatoric_std,
            baseline_std,
            support,
            residual_std,
            fused,
            shape,
        })
    }

    /// The identified baseline.
    pub fn baseline(&self) -> &IdentifiedBias {
        &self.baseline
    }

    /// Records where the baseline's robot came from (stored in the model file).
    pub(crate) fn set_robot_source(&mut self, source: RobotSource) {
        self.baseline.set_robot_source(source);
    }

    /// The ensemble members (normalised units).
    pub fn members(&self) -> &[Mlp] {
        &self.members
    }

    /// The input normalisation (`6 n` features).
    pub fn input(&self) -> &Normalization {
        &self.input
    }

    /// The output normalisation (`n` residual torques).
    pub fn output(&self) -> &Normalization {
        &self.output
    }

    /// Per-joint aleatoric std, N m.
    pub fn aleatoric_std(&self) -> &[f64] {
        &self.aleatoric_std
    }

    /// Per joint, N m, the sigma far from the data (before its growth with the distance): the
    /// baseline's held-out RMS combined with the RMS of what the identification moved the
    /// torques away from the URDF's (the physics that the data, not the prior, decided).
    pub fn baseline_std(&self) -> &[f64] {
        &self.baseline_std
    }

    /// Where the training data were.
    pub fn support(&self) -> &Support {
        &self.support
    }

    /// The direction convention (the baseline's).
    pub fn direction(&self) -> Direction {
        self.baseline.direction()
    }

    pub(crate) fn set_uncertainty(
        &mut self,
        aleatoric_std: Vec<f64>,
        baseline_std: Vec<f64>,
        residual_std: Vec<f64>,
    ) {
        self.aleatoric_std = aleatoric_std;
        self.baseline_std = baseline_std;
        self.residual_std = residual_std;
    }

    /// The whole joint torque and its sigma at (q, qd, qdd), allocation-free (`std` may be
    /// skipped). A workspace of another shape gives NaN.
    pub fn predict_torques_with_std(
        &self,
        q: &[f64],
        qd: &[f64],
        qdd: &[f64],
        ws: &mut BiasWorkspace,
        out: &mut [f64],
        std: Option<&mut [f64]>,
    ) {
        let n = self.baseline.dof();
        let f = MOTION_FEATURES_PER_JOINT * n;
        let k = self.members.len();
        let Some((buffer, Some(kin))) = ws.parts_for(&self.shape) else {
            if let Some(s) = std {
                refuse(s);
            }
            return refuse(out);
        };
        let (scratch_b, rest) = buffer.split_at_mut(2 * n);
        let (raw, rest) = rest.split_at_mut(f);
        let (x, rest) = rest.split_at_mut(f);
        let (outputs, rest) = rest.split_at_mut(k * n);
        let hidden_len = self
            .fused
            .as_ref()
            .map_or(0, |(first, _)| first.n_outputs());
        let (hidden, scratch) = rest.split_at_mut(hidden_len);
        motion_features(q, qd, qdd, &self.baseline.direction(), raw);
        self.baseline
            .torques_with_features(q, qd, qdd, raw, kin, &mut scratch_b[n..], out);
        let d2 = self.support.distance2(q, qd, qdd);
        let w = if d2 == 0.0 { 1.0 } else { (-d2).exp() };
        // The baseline's variance grows as (1 + d^2)^2: its std linearly in d^2.
        let growth = (1.0 + d2) * (1.0 + d2);
        if w < 1e-12 {
            // Far from the data: the baseline alone, without running the networks.
            if let Some(s) = std {
                for (s, b) in s.iter_mut().zip(&self.baseline_std) {
                    *s = b * growth.sqrt();
                }
            }
            return;
        }
        if let Some((first, out_layers)) = &self.fused {
            first.forward_unchecked(raw, 1, hidden, scratch);
            let h1 = hidden_len / k;
            let (w, b) = out_layers.split_at(k * h1 * n);
            outputs.copy_from_slice(b);
            for ((o, hk), wk) in outputs
                .chunks_exact_mut(n)
                .zip(hidden.chunks_exact(h1))
                .zip(w.chunks_exact(h1 * n))
            {
                for (hv, row) in hk.iter().zip(wk.chunks_exact(n)) {
                    // ReLU (NaN and -0 become +0, as the kernels').
                    let a = if *hv > 0.0 { *hv } else { 0.0 };
                    for (ov, wv) in o.iter_mut().zip(row) {
                        *ov += a * wv;
                    }
                }
            }
        } else {
            for i in 0..f {
                x[i] = (raw[i] - self.input.mean[i]) / self.input.std[i];
            }
            for (m, o) in self.members.iter().zip(outputs.chunks_exact_mut(n)) {
                m.forward_unchecked(x, 1, o, scratch);
            }
        }
        let kf = k as f64;
        for j in 0..n {
            let mean = (0..k).map(|m| outputs[m * n + j]).sum::<f64>() / kf;
            let s = self.output.std[j];
            out[j] += w * (mean * s + self.output.mean[j]);
        }
        if let Some(sd) = std {
            for j in 0..n {
                let mean = (0..k).map(|m| outputs[m * n + j]).sum::<f64>() / kf;
                let var = if k > 1 {
                    (0..k)
                        .map(|m| (outputs[m * n + j] - mean).powi(2))
                        .sum::<f64>()
                        / (kf - 1.0)
                } else {
                    0.0
                };
                let s = self.output.std[j];
                let (a, b) = (self.aleatoric_std[j], self.baseline_std[j]);
                let w2 = w * w;
                sd[j] = (w2 * (a * a + var * s * s) + (1.0 - w2) * b * b * growth).sqrt();
            }
        }
    }
}

impl BiasModel for MotionResidualBias {
    fn dof(&self) -> usize {
        self.baseline.dof()
    }

    fn workspace_shape(&self) -> &WorkspaceShape {
        &self.shape
    }

    fn workspace(&self) -> BiasWorkspace {
        BiasWorkspace::new(self.shape.clone(), Some(self.baseline.robot()))
    }

    /// At qdd = 0 (the quasi-static bias).
    fn predict(&self, q: &[f64], qd: &[f64], ws: &mut BiasWorkspace, tau_bias: &mut [f64]) {
        let zeros = [0.0; crate::limits::MAX_DOF];
        let n = q.len().min(crate::limits::MAX_DOF);
        self.predict_torques_with_std(q, qd, &zeros[..n], ws, tau_bias, None);
    }

    fn predict_with_std(
        &self,
        q: &[f64],
        qd: &[f64],
        ws: &mut BiasWorkspace,
        tau_bias: &mut [f64],
        tau_std: &mut [f64],
    ) {
        let zeros = [0.0; crate::limits::MAX_DOF];
        let n = q.len().min(crate::limits::MAX_DOF);
        self.predict_torques_with_std(q, qd, &zeros[..n], ws, tau_bias, Some(tau_std));
    }

    fn residual_std(&self) -> &[f64] {
        &self.residual_std
    }

    fn kind_name(&self) -> &'static str {
        "motion-residual"
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::models::PhysicalParams;

    /// The fused first layer (normalisation folded in) and the output loop give the member-by-
    /// member result, to rounding, with and without the sigma, inside and outside the support.
    #[test]
    fn the_fused_layers_are_the_members_one_by_one() {
        let robot = Robot::mico();
        let n = 6;
        let friction = ModelBasedBias::new(
            &robot,
            PhysicalParams::nominal(n),
            Direction::default(),
            vec![0.0; n],
        )
        .unwrap();
        let baseline =
            IdentifiedBias::new(friction, robot.inertial_parameters(), vec![0.0; n]).unwrap();
        let members: Vec<Mlp> = (0..4).map(|k| Mlp::new(&[36, 16, 6], k).unwrap()).collect();
        let input = Normalization {
            mean: (0..36).map(|i| 0.01 * i as f64).collect(),
            std: (0..36).map(|i| 0.5 + 0.02 * i as f64).collect(),
        };
        let support = Support {
            lo: vec![2.0; 18],
            hi: vec![4.0; 18],
            scale: vec![0.3; 18],
            width: 1.0,
        };
        let fast = MotionResidualBias::new(
            baseline,
            members,
            input,
            Normalization::identity(n),
            vec![0.05; n],
            vec![0.3; n],
            support,
            vec![0.06; n],
        )
        .unwrap();
        assert!(fast.fused.is_some());
        let slow = MotionResidualBias {
            fused: None,
            ..fast.clone()
        };
        let (mut wf, mut wsl) = (fast.workspace(), slow.workspace());
        for k in 0..40 {
            let s = k as f64 * 0.29;
            let q: Vec<f64> = (0..n).map(|j| 3.0 + 1.5 * (s + j as f64).sin()).collect();
            let qd: Vec<f64> = (0..n).map(|j| (1.3 * s + j as f64).cos()).collect();
            let qdd: Vec<f64> = (0..n).map(|j| 3.0 * (0.7 * s - j as f64).sin()).collect();
            let (mut a, mut sa, mut b, mut sb) = ([0.0; 6], [0.0; 6], [0.0; 6], [0.0; 6]);
            fast.predict_torques_with_std(&q, &qd, &qdd, &mut wf, &mut a, Some(&mut sa));
            slow.predict_torques_with_std(&q, &qd, &qdd, &mut wsl, &mut b, Some(&mut sb));
            for j in 0..n {
                assert!(
                    (a[j] - b[j]).abs() < 1e-9 * (1.0 + b[j].abs()),
                    "{k} {j}: {a:?} {b:?}"
                );
                assert!((sa[j] - sb[j]).abs() < 1e-9 * (1.0 + sb[j].abs()));
            }
        }
    }
}
