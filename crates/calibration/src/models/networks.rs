//! The two pure-network models: the paper's per-joint MLPs ([`PaperMlpBias`]) and the
//! full-state MLP ([`FullStateMlpBias`]).

use super::{check_residual_std, full_state_features, paper_features};
use crate::bias::{refuse, BiasModel, BiasWorkspace, WorkspaceShape};
use crate::direction::Direction;
use crate::error::CalibrationError;
use crate::mlp::NormalizedMlp;

/// The paper's model (Sec. II-C): one small MLP per joint on `(q_i, dir(qd_i))` predicting
/// `tau_bias_i`, so each joint's bias is a curve over its own angle with one branch per
/// direction of motion (the paper's Figs. 3-8). It cannot see that gravity on joint 2 depends on
/// joints 3-6; [`FullStateMlpBias`] can.
#[derive(Clone, Debug)]
pub struct PaperMlpBias {
    nets: Vec<NormalizedMlp>,
    pub(super) direction: Direction,
    pub(super) residual_std: Vec<f64>,
    pub(super) joint_names: Option<Vec<String>>,
    /// The robot the model was fitted to, when known (stored in the model file).
    pub(super) arm: Option<(tg_kinematics::Robot, crate::RobotSource)>,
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
            arm: None,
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
    pub(super) direction: Direction,
    pub(super) residual_std: Vec<f64>,
    pub(super) joint_names: Option<Vec<String>>,
    /// The robot the model was fitted to, when known (stored in the model file).
    pub(super) arm: Option<(tg_kinematics::Robot, crate::RobotSource)>,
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
            arm: None,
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
