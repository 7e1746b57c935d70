//! The epoch loop shared by every network kind ([`EpochLog`], [`EpochTrainer`]), its divergence
//! check, and the networks of the paper's and the full-state models ([`NetJob`]).

use std::ops::ControlFlow;
use std::time::Instant;

use super::{EpochReport, TrainConfig};
use crate::dataset::FreeMotionDataset;
use crate::error::CalibrationError;
use crate::limits;
use crate::mlp::{Mlp, Normalization, NormalizedMlp};
use crate::models::{full_state_features, paper_features, BiasKind};
use crate::optim::Trainer;
use crate::rng;

/// Detects a diverging run after every epoch: a non-finite training loss or validation MSE,
/// or a validation MSE past [`limits::DIVERGENCE_FACTOR`] times the reference (the larger of
/// the untrained model's validation MSE and the raw torques' mean square), whatever the
/// optimiser.
struct DivergenceWatch {
    kind: BiasKind,
    reference: f64,
}

impl DivergenceWatch {
    fn new(kind: BiasKind, start_rmse: &[f64], val: &FreeMotionDataset) -> Self {
        let n = val.dof().max(1) as f64;
        let start = start_rmse.iter().map(|r| r * r).sum::<f64>() / n;
        let raw = val.tau().iter().map(|t| t * t).sum::<f64>() / (val.tau().len().max(1) as f64);
        // A floor for data that is all zeros: any real torque residual is far above it.
        let reference = if start.is_finite() { start } else { 0.0 }
            .max(raw)
            .max(1e-12);
        DivergenceWatch { kind, reference }
    }

    fn check(&self, r: &EpochReport) -> Result<(), CalibrationError> {
        let limit = limits::DIVERGENCE_FACTOR * self.reference;
        let message = if !r.train_loss.is_finite() {
            format!("the training loss is {}", r.train_loss)
        } else if !r.val_mse.is_finite() {
            format!("the validation MSE is {}", r.val_mse)
        } else if r.val_mse > limit {
            format!(
                "the validation MSE {:.3e} N^2 m^2 is over {} x its reference {:.3e}",
                r.val_mse,
                limits::DIVERGENCE_FACTOR,
                self.reference
            )
        } else {
            return Ok(());
        };
        Err(CalibrationError::Diverged {
            kind: self.kind.name(),
            epoch: r.epoch,
            message,
        })
    }
}

/// The epochs of a residual training, which may run two ensembles in turn (the gain's pilot,
/// then the one kept): one numbering, one history, one cancellation.
pub(super) struct EpochLog {
    started: Instant,
    /// Epochs planned over every ensemble.
    total: usize,
    pub(super) train_seconds: f64,
    /// Optimiser steps of the ensembles finished before the current one.
    pub(super) steps: u64,
    /// Training rows passed through the ensembles (one row per sample and epoch).
    pub(super) rows: usize,
    pub(super) history: Vec<EpochReport>,
}

impl EpochLog {
    /// A log of `total` planned epochs, started at `started`, after `train_seconds` of fitting.
    pub(super) fn new(started: Instant, total: usize, train_seconds: f64) -> Self {
        EpochLog {
            started,
            total,
            train_seconds,
            steps: 0,
            rows: 0,
            history: Vec::new(),
        }
    }

    /// Trains `job` for `epochs` epochs, reporting each; true when the callback stopped it
    /// (before the last planned epoch of the whole training). Checks the weights afterwards.
    pub(super) fn run(
        &mut self,
        job: &mut dyn EpochTrainer,
        kind: BiasKind,
        epochs: usize,
        val: &FreeMotionDataset,
        progress: &mut dyn FnMut(&EpochReport) -> ControlFlow<()>,
    ) -> Result<bool, CalibrationError> {
        let n = val.dof();
        let watch = DivergenceWatch::new(kind, &job.validate()?, val);
        let steps_before = self.steps;
        let mut stopped = false;
        for _ in 0..epochs {
            let t0 = Instant::now();
            let loss = job.epoch()?;
            self.train_seconds += t0.elapsed().as_secs_f64();
            self.rows += job.rows();
            let val_rmse = job.validate()?;
            let report = EpochReport {
                kind,
                epoch: self.history.len() + 1,
                epochs: self.total,
                train_loss: loss,
                val_mse: val_rmse.iter().map(|r| r * r).sum::<f64>() / n as f64,
                val_rmse,
                optimizer_steps: steps_before + job.steps(),
                elapsed_s: self.started.elapsed().as_secs_f64(),
            };
            watch.check(&report)?;
            let flow = progress(&report);
            let epoch = report.epoch;
            self.history.push(report);
            if flow.is_break() {
                stopped = epoch < self.total;
                break;
            }
        }
        self.steps = steps_before + job.steps();
        // A learning rate that is too large makes the weights overflow; say so instead of
        // returning a model that predicts NaN.
        job.check_finite()?;
        Ok(stopped)
    }
}

/// What [`EpochLog::run`] trains: one or more networks, an epoch at a time.
pub(super) trait EpochTrainer {
    /// One epoch of every network; the mean of their losses.
    fn epoch(&mut self) -> Result<f64, CalibrationError>;
    /// Optimiser steps so far, summed over the networks.
    fn steps(&self) -> u64;
    /// Training samples of one epoch.
    fn rows(&self) -> usize;
    /// Per-joint validation RMSE of the model being trained, N m.
    fn validate(&self) -> Result<Vec<f64>, CalibrationError>;
    /// [`CalibrationError::FitFailed`] when a weight is not finite.
    fn check_finite(&self) -> Result<(), CalibrationError>;
}

/// The paper's per-joint networks or the full-state network, with the validation set.
pub(super) struct NetJobs<'v> {
    pub(super) jobs: Vec<NetJob>,
    pub(super) val: &'v FreeMotionDataset,
    pub(super) rows: usize,
}

impl EpochTrainer for NetJobs<'_> {
    fn epoch(&mut self) -> Result<f64, CalibrationError> {
        let mut loss = 0.0;
        for job in &mut self.jobs {
            loss += job.trainer.epoch(&mut job.mlp, &job.x, &job.y)?;
        }
        Ok(loss / self.jobs.len() as f64)
    }

    fn steps(&self) -> u64 {
        self.jobs.iter().map(|j| j.trainer.steps()).sum()
    }

    fn rows(&self) -> usize {
        self.rows
    }

    fn validate(&self) -> Result<Vec<f64>, CalibrationError> {
        validate_jobs(&self.jobs, self.val)
    }

    fn check_finite(&self) -> Result<(), CalibrationError> {
        match self
            .jobs
            .iter()
            .find(|j| j.mlp.first_non_finite().is_some())
        {
            Some(job) => Err(CalibrationError::FitFailed {
                joint: job.first_joint,
                message: "training diverged (non-finite weights); lower the learning rate".into(),
            }),
            None => Ok(()),
        }
    }
}

/// One network being trained, with its normalised data.
pub(super) struct NetJob {
    mlp: Mlp,
    trainer: Trainer,
    input: Normalization,
    output: Normalization,
    /// Normalised training inputs and targets, row-major.
    x: Vec<f64>,
    y: Vec<f64>,
    /// Normalised validation inputs.
    x_val: Vec<f64>,
    /// The network's outputs are the biases of joints `first_joint..first_joint + outputs`.
    first_joint: usize,
}

impl NetJob {
    fn new(
        sizes: &[usize],
        mut x: Vec<f64>,
        mut y: Vec<f64>,
        mut x_val: Vec<f64>,
        first_joint: usize,
        cfg: &TrainConfig,
        stream: u64,
    ) -> Result<Self, CalibrationError> {
        let (ni, no) = (sizes[0], sizes[sizes.len() - 1]);
        let input = Normalization::fit(&x, ni);
        let output = Normalization::fit(&y, no);
        for row in x.chunks_exact_mut(ni).chain(x_val.chunks_exact_mut(ni)) {
            input.normalize(row);
        }
        for row in y.chunks_exact_mut(no) {
            output.normalize(row);
        }
        let seed = rng::derive(cfg.seed, stream);
        let mlp = Mlp::new(sizes, seed)?;
        let trainer = Trainer::new(&mlp, cfg.optimizer, cfg.batch_size, seed)?;
        Ok(NetJob {
            mlp,
            trainer,
            input,
            output,
            x,
            y,
            x_val,
            first_joint,
        })
    }

    pub(super) fn into_net(self) -> NormalizedMlp {
        NormalizedMlp {
            mlp: self.mlp,
            input: self.input,
            output: self.output,
        }
    }
}

pub(super) fn sizes_with(inputs: usize, hidden: &[usize], outputs: usize) -> Vec<usize> {
    let mut s = Vec::with_capacity(hidden.len() + 2);
    s.push(inputs);
    s.extend_from_slice(hidden);
    s.push(outputs);
    s
}

pub(super) fn paper_jobs(
    train: &FreeMotionDataset,
    val: &FreeMotionDataset,
    cfg: &TrainConfig,
    warnings: &mut Vec<String>,
) -> Result<Vec<NetJob>, CalibrationError> {
    let n = train.dof();
    let sizes = sizes_with(2, &cfg.paper_hidden, 1);
    let features = |set: &FreeMotionDataset, j: usize| -> Vec<f64> {
        (0..set.len())
            .flat_map(|k| paper_features(set.q_row(k)[j], set.qd_row(k)[j], &cfg.direction))
            .collect()
    };
    (0..n)
        .map(|j| {
            let x = features(train, j);
            // (A joint that does not move at all has its own warning, from `check_trainable`.)
            let still = x.chunks_exact(2).all(|r| r[1] == 0.0);
            if !still
                && (x.chunks_exact(2).all(|r| r[1] >= 0.0) || x.chunks_exact(2).all(|r| r[1] <= 0.0))
            {
                warnings.push(format!(
                    "joint {}: the training data moves in one direction only; the other direction's branch is extrapolated",
                    j + 1
                ));
            }
            let y = train.tau().chunks_exact(n).map(|r| r[j]).collect();
            NetJob::new(&sizes, x, y, features(val, j), j, cfg, j as u64)
        })
        .collect()
}

pub(super) fn full_state_job(
    train: &FreeMotionDataset,
    val: &FreeMotionDataset,
    cfg: &TrainConfig,
    _warnings: &mut Vec<String>,
) -> Result<NetJob, CalibrationError> {
    let n = train.dof();
    let sizes = sizes_with(3 * n, &cfg.full_state_hidden, n);
    let features = |set: &FreeMotionDataset| -> Vec<f64> {
        let mut x = vec![0.0; set.len() * 3 * n];
        for (k, row) in x.chunks_exact_mut(3 * n).enumerate() {
            full_state_features(set.q_row(k), set.qd_row(k), &cfg.direction, row);
        }
        x
    };
    NetJob::new(
        &sizes,
        features(train),
        train.tau().to_vec(),
        features(val),
        0,
        cfg,
        1 << 32,
    )
}

/// Per-joint validation RMSE of the jobs' current networks (batched inference).
fn validate_jobs(jobs: &[NetJob], val: &FreeMotionDataset) -> Result<Vec<f64>, CalibrationError> {
    let n = val.dof();
    let mut sq = vec![0.0; n];
    for job in jobs {
        let no = job.mlp.n_outputs();
        let mut pred = vec![0.0; val.len() * no];
        job.mlp.forward_batch(&job.x_val, &mut pred)?;
        for (k, row) in pred.chunks_exact_mut(no).enumerate() {
            job.output.denormalize(row);
            let tau = val.tau_row(k);
            for (o, p) in row.iter().enumerate() {
                let e = tau[job.first_joint + o] - p;
                sq[job.first_joint + o] += e * e;
            }
        }
    }
    Ok(sq.iter().map(|s| (s / val.len() as f64).sqrt()).collect())
}
