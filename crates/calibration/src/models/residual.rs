//! The residual model: the physics baseline plus a deep ensemble on what it leaves, with a
//! per-input sigma ([`ResidualMlpBias`]).

use tg_kinematics::Workspace;

use super::{check_residual_std, residual_features, ModelBasedBias};
use crate::bias::{refuse, BiasModel, BiasWorkspace, WorkspaceShape};
use crate::direction::Direction;
use crate::error::CalibrationError;
use crate::kernels::{self, Simd, OUT_LANES};
use crate::mlp::{Mlp, Normalization};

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
    pub(super) residual_std: Vec<f64>,
    pub(super) joint_names: Option<Vec<String>>,
    /// Every member's first layer stacked into one `[5 n -> K h1]` layer with the input
    /// normalisation folded in: the members share their input, so one wide matrix-vector
    /// product replaces K narrow ones (derived from `members`, not stored in files).
    first: Mlp,
    /// The members without their first layer (`[h1, ..., n]`), run on the fused pre-activations
    /// after ReLU; `None` for a member without hidden layers, whose output is `first`'s block.
    tails: Vec<Option<Mlp>>,
    /// The tails again when every one is a single output layer of at most [`OUT_LANES`]
    /// outputs (the default architecture): member k's W^T rows from `k (h1 + 1)`, its bias
    /// row after them, each padded with zeros to [`OUT_LANES`], so that a member's outputs
    /// accumulate in fixed-width registers. The same products and sums per output, in the same
    /// order, as the generic loop; only the unused lanes are extra.
    padded_outputs: Option<Vec<[f64; OUT_LANES]>>,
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
        let padded_outputs = padded_outputs(&tails, h1, n);
        Ok(ResidualMlpBias {
            joint_names: baseline.joint_names.clone(),
            first: fused,
            tails,
            padded_outputs,
            shape,
            baseline,
            members,
            input,
            output,
            aleatoric_std,
            residual_std,
        })
    }

    /// Records where the baseline's robot came from (stored in the model file).
    pub(crate) fn set_robot_source(&mut self, source: crate::RobotSource) {
        self.baseline = self.baseline.clone().with_source(source);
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
        if let Some(rows) = &self.padded_outputs {
            // As the generic loop below, in AVX2 registers where the CPU has them.
            kernels::output_layers(Simd::Auto, rows, hidden, h1, n, outputs);
            return outputs;
        }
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

/// The rows of `padded_outputs` (see [`ResidualMlpBias`]) when every tail is one output layer of
/// `h1` inputs and `n` <= [`OUT_LANES`] outputs; `None` otherwise (the generic loop runs).
fn padded_outputs(tails: &[Option<Mlp>], h1: usize, n: usize) -> Option<Vec<[f64; OUT_LANES]>> {
    if n > OUT_LANES {
        return None;
    }
    let mut rows = Vec::with_capacity(tails.len() * (h1 + 1));
    for tail in tails {
        let t = tail.as_ref().filter(|t| t.n_layers() == 1)?;
        // W^T as [h1, n] row-major, then the bias [n].
        for row in t.params().chunks_exact(n) {
            let mut padded = [0.0; OUT_LANES];
            padded[..n].copy_from_slice(row);
            rows.push(padded);
        }
    }
    Some(rows)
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

#[cfg(test)]
mod tests {
    use super::*;
    use crate::models::PhysicalParams;
    use tg_kinematics::Robot;

    /// The padded output layers (in AVX2 where the CPU has it) give the bits of the generic
    /// loop, at inputs that make the ReLUs both pass and cut.
    #[test]
    fn the_padded_output_layers_are_the_generic_loop_bit_for_bit() {
        let robot = Robot::mico();
        let baseline = ModelBasedBias::new(
            &robot,
            PhysicalParams::nominal(6),
            Direction::default(),
            vec![0.05; 6],
        )
        .unwrap();
        let members = (0..5).map(|k| Mlp::new(&[30, 32, 6], k).unwrap()).collect();
        let fast = ResidualMlpBias::new(
            baseline,
            members,
            Normalization::identity(30),
            Normalization::identity(6),
            vec![0.05; 6],
            vec![0.05; 6],
        )
        .unwrap();
        assert!(fast.padded_outputs.is_some());
        let generic = ResidualMlpBias {
            padded_outputs: None,
            ..fast.clone()
        };
        let (mut ws_fast, mut ws_generic) = (fast.workspace(), generic.workspace());
        for k in 0..50 {
            let s = k as f64 * 0.37;
            let q: Vec<f64> = (0..6).map(|j| 3.0 + (s + j as f64).sin()).collect();
            let qd: Vec<f64> = (0..6).map(|j| 0.5 * (1.3 * s + j as f64).cos()).collect();
            let (mut b1, mut s1, mut b2, mut s2) = ([0.0; 6], [0.0; 6], [0.0; 6], [0.0; 6]);
            fast.predict_with_std(&q, &qd, &mut ws_fast, &mut b1, &mut s1);
            generic.predict_with_std(&q, &qd, &mut ws_generic, &mut b2, &mut s2);
            assert_eq!(b1.map(f64::to_bits), b2.map(f64::to_bits), "sample {k}");
            assert_eq!(s1.map(f64::to_bits), s2.map(f64::to_bits), "sample {k}");
        }
    }
}
