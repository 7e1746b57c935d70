//! Training the residual kind: the ensemble on what the baseline leaves ([`ResidualJob`]), the
//! gain holdout and the calibration of its uncertainty on held-out data.

use super::config::{GAIN_HOLDOUT_BLOCK, GAIN_HOLDOUT_SEED};
use super::epochs::{sizes_with, EpochTrainer};
use super::TrainConfig;
use crate::bias::BiasModel;
use crate::dataset::FreeMotionDataset;
use crate::direction::Direction;
use crate::error::CalibrationError;
use crate::mlp::{Mlp, Normalization};
use crate::models::{residual_features, ModelBasedBias, ResidualMlpBias};
use crate::optim::Trainer;
use crate::rng;

/// Estimates the aleatoric std of a trained residual model on held-out data `val` and sets it
/// with the model's `residual_std`.
///
/// Per joint, with r the residual of the ensemble mean and v the members' variance at each
/// sample: aleatoric^2 = max(0, mean(r^2) - mean(v)). If the members' spread were the whole
/// error the held-out residual would have mean square mean(v); what it has beyond that is noise
/// (and systematic error the spread does not see), which is charged to every input alike.
/// `residual_std` = sqrt(aleatoric^2 + mean(v)) = the held-out RMS (floored at the mean
/// spread), the figure a caller without per-input sigma should use.
pub(super) fn calibrate_uncertainty(model: &mut ResidualMlpBias, val: &FreeMotionDataset) {
    let n = val.dof();
    let (mut r2, mut v) = (vec![0.0; n], vec![0.0; n]);
    // Zero aleatoric first, so that predict_with_std returns the members' spread alone.
    model.set_uncertainty(vec![0.0; n], model.residual_std().to_vec());
    let (mut bias, mut std) = (vec![0.0; n], vec![0.0; n]);
    let mut ws = model.workspace();
    for k in 0..val.len() {
        model.predict_with_std(val.q_row(k), val.qd_row(k), &mut ws, &mut bias, &mut std);
        for j in 0..n {
            let e = val.tau_row(k)[j] - bias[j];
            r2[j] += e * e;
            v[j] += std[j] * std[j];
        }
    }
    let len = val.len().max(1) as f64;
    let aleatoric: Vec<f64> = (0..n)
        .map(|j| ((r2[j] - v[j]) / len).max(0.0).sqrt())
        .collect();
    let total = (0..n)
        .map(|j| (aleatoric[j].powi(2) + v[j] / len).sqrt())
        .collect();
    model.set_uncertainty(aleatoric, total);
}

/// The smallest input std of the residual model's features ([`Normalization::fit_floored`]), in
/// blocks of `n`: a quarter of the range of sin q, cos q, dir and |dir| (each within [-1, 1]),
/// and 0.1 rad/s for q̇ (the excitation moves at up to 0.63 rad/s). A joint that the data move
/// over 0.4 rad has a sin q spread of about 0.1; normalised by that, a grasp pose 0.3 rad away
/// would sit six units out, where the members' ReLU extrapolations disagree by newtons.
fn residual_feature_floor(n: usize) -> Vec<f64> {
    let mut floor = vec![0.25; 5 * n];
    floor[4 * n..].fill(0.1);
    floor
}

/// The residual model's raw (not normalised) features of every sample of `set`, row-major
/// `[len, 5 n]`, and its targets tau - baseline, `[len, n]`.
fn residual_inputs(
    baseline: &ModelBasedBias,
    direction: &Direction,
    set: &FreeMotionDataset,
) -> (Vec<f64>, Vec<f64>) {
    let n = set.dof();
    let mut ws = baseline.workspace();
    let mut x = vec![0.0; set.len() * 5 * n];
    let mut y = set.tau().to_vec();
    let mut b = vec![0.0; n];
    for k in 0..set.len() {
        let (q, qd) = (set.q_row(k), set.qd_row(k));
        residual_features(q, qd, direction, &mut x[k * 5 * n..(k + 1) * 5 * n]);
        baseline.predict(q, qd, &mut ws, &mut b);
        for j in 0..n {
            y[k * n + j] -= b[j];
        }
    }
    (x, y)
}

/// Splits the gain holdout off the training set: `(members' training set, holdout)`, or `None`
/// (gain 1, with a warning unless the holdout is switched off) when the set is too small to
/// hold out whole blocks.
pub(super) fn gain_holdout(
    train: &FreeMotionDataset,
    cfg: &TrainConfig,
    warnings: &mut Vec<String>,
) -> Result<Option<(FreeMotionDataset, FreeMotionDataset)>, CalibrationError> {
    if cfg.residual_gain_holdout == 0.0 {
        return Ok(None);
    }
    // Five blocks at least, so that the holdout is not one stretch of one motion.
    if train.len() < 5 * GAIN_HOLDOUT_BLOCK {
        warnings.push(format!(
            "residual gain: {} training samples are too few to hold out blocks of {} \
             (at least {} needed); the ensemble's correction is added whole (gain 1)",
            train.len(),
            GAIN_HOLDOUT_BLOCK,
            5 * GAIN_HOLDOUT_BLOCK
        ));
        return Ok(None);
    }
    // The same blocks for every seed: member k stays the network that a run with seed + k
    // trains, on the same samples.
    train
        .split(
            cfg.residual_gain_holdout,
            GAIN_HOLDOUT_BLOCK,
            GAIN_HOLDOUT_SEED,
        )
        .map(Some)
}

/// The residual ensemble being trained: the members, their trainers and the shared normalised
/// data (features and targets = tau - baseline).
pub(super) struct ResidualJob {
    baseline: ModelBasedBias,
    direction: Direction,
    members: Vec<Mlp>,
    trainers: Vec<Trainer>,
    input: Normalization,
    output: Normalization,
    x: Vec<f64>,
    y: Vec<f64>,
    x_val: Vec<f64>,
    /// Validation targets in physical units (tau - baseline).
    y_val: Vec<f64>,
}

impl ResidualJob {
    pub(super) fn new(
        baseline: ModelBasedBias,
        train: &FreeMotionDataset,
        val: &FreeMotionDataset,
        cfg: &TrainConfig,
    ) -> Result<Self, CalibrationError> {
        let n = train.dof();
        let sizes = sizes_with(5 * n, &cfg.residual_hidden, n);
        let (mut x, mut y) = residual_inputs(&baseline, &cfg.direction, train);
        let (mut x_val, y_val) = residual_inputs(&baseline, &cfg.direction, val);
        let input = Normalization::fit_floored(&x, 5 * n, &residual_feature_floor(n));
        let output = Normalization::fit(&y, n);
        for row in x
            .chunks_exact_mut(5 * n)
            .chain(x_val.chunks_exact_mut(5 * n))
        {
            input.normalize(row);
        }
        for row in y.chunks_exact_mut(n) {
            output.normalize(row);
        }
        let mut members = Vec::with_capacity(cfg.residual_members);
        let mut trainers = Vec::with_capacity(cfg.residual_members);
        for k in 0..cfg.residual_members {
            // Member k is the network a single-model run with seed + k would give.
            let seed = rng::derive(cfg.seed.wrapping_add(k as u64), 2 << 32);
            let mlp = Mlp::new(&sizes, seed)?;
            trainers.push(Trainer::new(
                &mlp,
                cfg.optimizer,
                cfg.residual_batch_size,
                seed,
            )?);
            members.push(mlp);
        }
        Ok(ResidualJob {
            baseline,
            direction: cfg.direction,
            members,
            trainers,
            input,
            output,
            x,
            y,
            x_val,
            y_val,
        })
    }

    /// The ensemble mean's correction in N m, `[rows, n]`, for normalised inputs `x`
    /// (batched).
    fn mean_correction(&self, x: &[f64]) -> Result<Vec<f64>, CalibrationError> {
        let n = self.output.dim();
        let rows = x.len() / self.input.dim();
        let mut sum = vec![0.0; rows * n];
        let mut pred = vec![0.0; rows * n];
        for m in &self.members {
            m.forward_batch(x, &mut pred)?;
            for (s, p) in sum.iter_mut().zip(&pred) {
                *s += p;
            }
        }
        let k = self.members.len() as f64;
        for row in sum.chunks_exact_mut(n) {
            for j in 0..n {
                row[j] = row[j] / k * self.output.std[j] + self.output.mean[j];
            }
        }
        Ok(sum)
    }

    /// Per joint, the gain g in [0, 1] of the correction c that minimises the holdout's
    /// squared error of (tau - baseline) - g c: the least-squares g = <r, c> / <c, c>,
    /// clamped. A correction the unseen data do not bear out (it only fits the members' own
    /// noise) gets a gain near 0, and the model falls back to its baseline there.
    pub(super) fn fit_gain(
        &self,
        holdout: &FreeMotionDataset,
    ) -> Result<Vec<f64>, CalibrationError> {
        let n = self.output.dim();
        let (mut x, y) = residual_inputs(&self.baseline, &self.direction, holdout);
        for row in x.chunks_exact_mut(self.input.dim()) {
            self.input.normalize(row);
        }
        let correction = self.mean_correction(&x)?;
        let (mut rc, mut cc) = (vec![0.0; n], vec![0.0; n]);
        for (c, r) in correction.chunks_exact(n).zip(y.chunks_exact(n)) {
            for j in 0..n {
                rc[j] += r[j] * c[j];
                cc[j] += c[j] * c[j];
            }
        }
        Ok((0..n)
            .map(|j| {
                let g = rc[j] / cc[j];
                if g.is_finite() {
                    g.clamp(0.0, 1.0)
                } else {
                    0.0
                }
            })
            .collect())
    }

    /// Scales joint j's correction by `gain[j]`: the members' output rows (so that their spread,
    /// the epistemic sigma, shrinks with it) and the output mean. The file format is unchanged:
    /// a gain is folded into weights a PyTorch model would have.
    pub(super) fn apply_gain(&mut self, gain: &[f64]) -> Result<(), CalibrationError> {
        for m in &mut self.members {
            let last = m.n_layers() - 1;
            let mut w = m.torch_weight(last);
            let mut b = m.bias(last).to_vec();
            let inputs = w.len() / b.len();
            for (j, g) in gain.iter().enumerate() {
                w[j * inputs..(j + 1) * inputs]
                    .iter_mut()
                    .for_each(|v| *v *= g);
                b[j] *= g;
            }
            m.set_torch_layer(last, &w, &b)?;
        }
        for (mean, g) in self.output.mean.iter_mut().zip(gain) {
            *mean *= g;
        }
        Ok(())
    }

    pub(super) fn into_model(self) -> Result<ResidualMlpBias, CalibrationError> {
        let n = self.output.dim();
        ResidualMlpBias::new(
            self.baseline,
            self.members,
            self.input,
            self.output,
            vec![0.0; n],
            vec![0.0; n],
        )
    }
}

impl EpochTrainer for ResidualJob {
    fn epoch(&mut self) -> Result<f64, CalibrationError> {
        let mut loss = 0.0;
        for (m, t) in self.members.iter_mut().zip(&mut self.trainers) {
            loss += t.epoch(m, &self.x, &self.y)?;
        }
        Ok(loss / self.members.len() as f64)
    }

    fn steps(&self) -> u64 {
        self.trainers.iter().map(Trainer::steps).sum()
    }

    fn rows(&self) -> usize {
        self.y.len() / self.output.dim()
    }

    /// Baseline + ensemble mean.
    fn validate(&self) -> Result<Vec<f64>, CalibrationError> {
        let n = self.output.dim();
        let rows = self.y_val.len() / n;
        let correction = self.mean_correction(&self.x_val)?;
        let mut sq = vec![0.0; n];
        for (c, y) in correction.chunks_exact(n).zip(self.y_val.chunks_exact(n)) {
            for j in 0..n {
                sq[j] += (y[j] - c[j]).powi(2);
            }
        }
        Ok(sq.iter().map(|s| (s / rows.max(1) as f64).sqrt()).collect())
    }

    fn check_finite(&self) -> Result<(), CalibrationError> {
        if self.members.iter().any(|m| m.first_non_finite().is_some()) {
            return Err(CalibrationError::FitFailed {
                joint: 0,
                message: "residual training diverged (non-finite weights); lower the learning rate"
                    .into(),
            });
        }
        Ok(())
    }
}
