//! The training entry point the command line and Python call: [`train`].

use std::ops::ControlFlow;
use std::time::Instant;

use serde::{Deserialize, Serialize};
use tg_kinematics::nalgebra::{DMatrix, DVector};
use tg_kinematics::Robot;

use crate::bias::BiasModel;
use crate::bias::NoBias;
use crate::dataset::FreeMotionDataset;
use crate::direction::Direction;
use crate::error::CalibrationError;
use crate::eval::{residuals, stats};
use crate::limits;
use crate::mlp::{Mlp, Normalization, NormalizedMlp};
use crate::models::{
    full_state_features, harmonic, paper_features, residual_features, AnyBiasModel, BiasKind,
    FullStateMlpBias, ModelBasedBias, PaperMlpBias, PhysicalParams, ResidualMlpBias,
};
use crate::optim::{Optimizer, Trainer};
use crate::rng;

/// Training settings. `Default` is the paper's setup (Sec. IV-A): 50 epochs, batch size 20,
/// MSE loss, ReLU, "three-layer" networks (three `Linear` layers: 2 -> 32 -> 32 -> 1 per joint
/// for the paper model, 3n -> 64 -> 64 -> n for the full-state model), with Adam at PyTorch's
/// default learning rate (the paper names no optimiser).
///
/// Deserialises from TOML with every field optional:
///
/// ```
/// use tg_calibration::{TrainConfig, Optimizer};
/// let cfg: TrainConfig = toml::from_str("epochs = 10\noptimizer = { kind = \"sgd\", lr = 0.05 }").unwrap();
/// assert_eq!(cfg.epochs, 10);
/// assert_eq!(cfg.batch_size, 20);
/// assert_eq!(cfg.optimizer, Optimizer::sgd(0.05, 0.0));
/// ```
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct TrainConfig {
    /// Passes over the training set.
    pub epochs: usize,
    /// Samples per optimiser step.
    pub batch_size: usize,
    /// Optimiser and learning rate.
    pub optimizer: Optimizer,
    /// Seed of the weight initialisation and the shuffles: equal seeds give bit-identical
    /// models.
    pub seed: u64,
    /// Direction convention at qd = 0.
    pub direction: Direction,
    /// Hidden widths of each joint's network in the paper model.
    pub paper_hidden: Vec<usize>,
    /// Hidden widths of the full-state network.
    pub full_state_hidden: Vec<usize>,
    /// Hidden widths of each member of the residual ensemble (`5 n -> hidden -> n`).
    pub residual_hidden: Vec<usize>,
    /// Members of the residual ensemble (at least 2: one network has no spread to measure).
    /// Member k is seeded with `seed + k`.
    pub residual_members: usize,
    /// Passes over the training set of each residual member.
    pub residual_epochs: usize,
    /// Samples per optimiser step of the residual members.
    pub residual_batch_size: usize,
    /// Fraction of the training set (in blocks of [`GAIN_HOLDOUT_BLOCK`] samples) that the
    /// residual members do not train on and that fits each joint's residual gain in [0, 1]
    /// instead: the ensemble's correction is added only as far as data it has not seen
    /// confirm it (`docs/CALIBRATION.md`, "A residual that must earn its place"). 0 trains on
    /// everything and adds the correction whole (gain 1).
    pub residual_gain_holdout: f64,
    /// Train on the quasi-static torque: take the URDF's inertial torque M(q) q̈ out of the
    /// targets first ([`FreeMotionDataset::without_inertia`]; needs the robot, so the kinds
    /// trained without one ignore it). On by default: the models predict the torque at rest,
    /// and the excitation's accelerations would otherwise be a target they can only memorise.
    pub remove_inertia: bool,
    /// Fit the gear ripple of the physics baseline (the `model-based` kind and the residual
    /// model's baseline): each joint's order chosen on held-out blocks among those whose period
    /// the data cover ([`MAX_RIPPLE_ORDER`]). Off by default, by measurement: on the simulated
    /// Mico it found the wrist's ripples exactly but left the held-out error where it was and
    /// added false contacts at untared starts in the benchmark (`docs/CALIBRATION.md`, "The gear
    /// ripple in the baseline"). Worth trying on an arm whose calibration sweeps cover whole
    /// periods of its gears' ripple.
    pub gear_ripple: bool,
}

/// Default hidden widths of a residual member, chosen by measurement (`docs/perf/calibration.md`,
/// example `residual_timing`): one hidden layer of 32 reached the noise floor on the synthetic
/// Mico where two layers of 16 did not, and keeps the five members' inference near 1.5 us.
const DEFAULT_RESIDUAL_HIDDEN: [usize; 1] = [32];
/// Default epochs of a residual member (30 x 57,600 samples x 5 members: about 8 s on one
/// loaded core).
const DEFAULT_RESIDUAL_EPOCHS: usize = 30;
/// Default batch of a residual member.
const DEFAULT_RESIDUAL_BATCH: usize = 50;
/// Default [`TrainConfig::residual_gain_holdout`]: the fraction the pipeline also scores on.
const DEFAULT_GAIN_HOLDOUT: f64 = 0.2;
/// Block length of the gain holdout, samples: contiguous blocks, because neighbouring samples
/// of a recording are nearly equal and a per-sample holdout would confirm what was memorised.
pub const GAIN_HOLDOUT_BLOCK: usize = 500;
/// Seed of the gain holdout's block shuffle.
const GAIN_HOLDOUT_SEED: u64 = 0x6761_696e;

impl Default for TrainConfig {
    fn default() -> Self {
        TrainConfig {
            epochs: 50,
            batch_size: 20,
            optimizer: Optimizer::default(),
            seed: 0,
            direction: Direction::default(),
            paper_hidden: vec![32, 32],
            full_state_hidden: vec![64, 64],
            residual_hidden: DEFAULT_RESIDUAL_HIDDEN.to_vec(),
            residual_members: 5,
            residual_epochs: DEFAULT_RESIDUAL_EPOCHS,
            residual_batch_size: DEFAULT_RESIDUAL_BATCH,
            residual_gain_holdout: DEFAULT_GAIN_HOLDOUT,
            remove_inertia: true,
            gear_ripple: false,
        }
    }
}

impl TrainConfig {
    /// Parses and checks a training configuration (TOML, every field optional); `file` names
    /// it in errors.
    ///
    /// ```
    /// use tg_calibration::TrainConfig;
    /// let err = TrainConfig::from_toml_str("batch_size = 1000000000", "big.toml").unwrap_err();
    /// assert!(err.to_string().contains("big.toml") && err.to_string().contains("batch_size"));
    /// ```
    ///
    /// # Errors
    /// [`CalibrationError::ConfigSyntax`] (not TOML, unknown or mistyped field, a negative
    /// count), [`CalibrationError::InvalidConfigFile`] naming the field out of range.
    pub fn from_toml_str(
        text: &str,
        file: impl AsRef<std::path::Path>,
    ) -> Result<Self, CalibrationError> {
        let file = file.as_ref().to_path_buf();
        let cfg: TrainConfig =
            toml::from_str(text).map_err(|e| CalibrationError::ConfigSyntax {
                file: file.clone(),
                message: e.to_string(),
            })?;
        cfg.validate().map_err(|e| match e {
            CalibrationError::InvalidConfig { field, message } => {
                CalibrationError::InvalidConfigFile {
                    file,
                    field,
                    message,
                }
            }
            other => other,
        })?;
        Ok(cfg)
    }

    /// Reads and checks a training configuration file.
    ///
    /// # Errors
    /// [`CalibrationError::Io`], and as [`TrainConfig::from_toml_str`].
    pub fn from_toml_file(path: impl AsRef<std::path::Path>) -> Result<Self, CalibrationError> {
        let path = path.as_ref();
        let text = tg_input::read_text(path, tg_input::MAX_CONFIG_BYTES, "training configuration")?;
        Self::from_toml_str(&text, path)
    }

    /// Checks every field against its range in [`crate::limits`].
    ///
    /// # Errors
    /// [`CalibrationError::InvalidConfig`] naming the field.
    pub fn validate(&self) -> Result<(), CalibrationError> {
        let bad = |field, message: &str| {
            Err(CalibrationError::InvalidConfig {
                field,
                message: message.into(),
            })
        };
        let count = |field, v: usize, max: usize| {
            if (1..=max).contains(&v) {
                Ok(())
            } else {
                bad(field, &format!("{v} is not in 1..={max}"))
            }
        };
        count("epochs", self.epochs, limits::MAX_EPOCHS)?;
        count("batch_size", self.batch_size, limits::MAX_BATCH_SIZE)?;
        for (field, hidden) in [
            ("paper_hidden", &self.paper_hidden),
            ("full_state_hidden", &self.full_state_hidden),
            ("residual_hidden", &self.residual_hidden),
        ] {
            if hidden.len() > limits::MAX_HIDDEN_LAYERS {
                return bad(
                    field,
                    &format!(
                        "{} hidden layers, at most {} are allowed",
                        hidden.len(),
                        limits::MAX_HIDDEN_LAYERS
                    ),
                );
            }
            if let Some(w) = hidden
                .iter()
                .find(|&&w| !(1..=limits::MAX_LAYER_WIDTH).contains(&w))
            {
                return bad(
                    field,
                    &format!("hidden width {w} is not in 1..={}", limits::MAX_LAYER_WIDTH),
                );
            }
        }
        if self.residual_members < 2 {
            return bad(
                "residual_members",
                "must be at least 2 (the ensemble's spread is its uncertainty)",
            );
        }
        count(
            "residual_members",
            self.residual_members,
            limits::MAX_MEMBERS,
        )?;
        count("residual_epochs", self.residual_epochs, limits::MAX_EPOCHS)?;
        count(
            "residual_batch_size",
            self.residual_batch_size,
            limits::MAX_BATCH_SIZE,
        )?;
        if !(0.0..0.9).contains(&self.residual_gain_holdout) {
            return bad(
                "residual_gain_holdout",
                &format!("{} is not in [0, 0.9)", self.residual_gain_holdout),
            );
        }
        self.optimizer.validate()?;
        self.direction.validate()
    }
}

/// Progress after one epoch, handed to the callback of [`train`].
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct EpochReport {
    /// The kind being trained.
    pub kind: BiasKind,
    /// 1-based epoch number.
    pub epoch: usize,
    /// Total epochs planned.
    pub epochs: usize,
    /// Mean training loss of the epoch: MSE in normalised output units (what the optimiser
    /// minimises; 1.0 = as bad as predicting the mean).
    pub train_loss: f64,
    /// Per-joint validation RMSE of tau_s - tau_bias after the epoch, N m.
    pub val_rmse: Vec<f64>,
    /// Validation MSE averaged over joints, N^2 m^2.
    pub val_mse: f64,
    /// Optimiser steps so far, summed over the networks.
    pub optimizer_steps: u64,
    /// Wall time since training started, s.
    pub elapsed_s: f64,
}

/// The outcome of [`train`].
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct TrainReport {
    /// The kind trained.
    pub kind: BiasKind,
    /// Epochs completed (less than planned when cancelled).
    pub epochs_run: usize,
    /// True when the callback stopped training early; the model is the one after the last
    /// completed epoch.
    pub cancelled: bool,
    /// Training samples.
    pub train_samples: usize,
    /// Validation samples.
    pub val_samples: usize,
    /// Optimiser steps, summed over the networks (the paper model has one per joint).
    pub optimizer_steps: u64,
    /// Time spent in optimisation (shuffling, forward, backward, updates), s.
    pub train_seconds: f64,
    /// Wall time including feature preparation and validation passes, s.
    pub total_seconds: f64,
    /// Training throughput: data-set rows (one row = one (q, qd, tau) sample, through every
    /// network of the model) per second of `train_seconds`.
    pub samples_per_second: f64,
    /// Final per-joint validation RMSE, N m.
    pub val_rmse: Vec<f64>,
    /// Final per-joint standard deviation of the validation residual, N m (the model's
    /// [`crate::BiasModel::residual_std`]).
    pub residual_std: Vec<f64>,
    /// Per-joint gain of the residual ensemble's correction, fitted on the gain holdout
    /// ([`TrainConfig::residual_gain_holdout`]); `None` for the other kinds.
    #[serde(default)]
    pub residual_gain: Option<Vec<f64>>,
    /// One report per epoch.
    pub history: Vec<EpochReport>,
    /// Things the user should know (unidentifiable parameters, constant features).
    pub warnings: Vec<String>,
}

/// Trains a bias model of `kind` on `train` and validates it on `val` (held-out free motion).
///
/// - [`BiasKind::None`]: nothing to fit; `residual_std` = std of the raw validation torques.
/// - [`BiasKind::ModelBased`]: per-joint linear least squares on
///   `[g_i(q), 1, dir(qd_i), qd_i]` with g from `robot` (required).
/// - [`BiasKind::PaperMlp`], [`BiasKind::FullStateMlp`]: mini-batch training per `cfg`, with
///   input and output normalisation fitted on `train`.
/// - [`BiasKind::ResidualMlp`]: the model-based fit (robot required), then
///   `cfg.residual_members` networks trained for `cfg.residual_epochs` epochs of
///   `cfg.residual_batch_size` on tau - baseline; afterwards the aleatoric std is estimated on
///   `val` (see [`crate::ResidualMlpBias`]) and `residual_std` is the aleatoric plus the mean
///   epistemic variance. `cfg.epochs` and `cfg.batch_size` do not apply to it.
///
/// `progress` is called after every epoch (once for the kinds without epochs); returning
/// `ControlFlow::Break(())` stops training and returns the model as it is, with
/// [`TrainReport::cancelled`] set. Joint names come from `train` (or the robot).
///
/// ```
/// use std::ops::ControlFlow;
/// use tg_calibration::{train, BiasKind, BiasModel, FreeMotionDataset, TrainConfig};
/// // One joint whose bias is 0.5 sin q plus 0.2 N m of friction against the motion.
/// let n = 400;
/// let q: Vec<f64> = (0..n).map(|k| (k as f64 * 0.05).sin() * 2.0).collect();
/// let qd: Vec<f64> = (0..n).map(|k| (k as f64 * 0.05).cos() * 0.1).collect();
/// let tau: Vec<f64> = q.iter().zip(&qd).map(|(q, qd)| 0.5 * q.sin() + 0.2 * qd.signum()).collect();
/// let t: Vec<f64> = (0..n).map(|k| k as f64 * 0.01).collect();
/// let data = FreeMotionDataset::from_columns(1, t, q, qd, tau).unwrap();
/// let (train_set, val_set) = data.split(0.2, 1, 0).unwrap();
/// let cfg = TrainConfig { epochs: 5, ..TrainConfig::default() };
/// let mut epochs_seen = 0;
/// let (model, report) = train(BiasKind::PaperMlp, &train_set, &val_set, &cfg, None, &mut |r| {
///     epochs_seen = r.epoch;
///     ControlFlow::Continue(())
/// })
/// .unwrap();
/// assert_eq!((epochs_seen, report.epochs_run, model.dof()), (5, 5, 1));
/// ```
///
/// # Errors
/// [`CalibrationError::InvalidConfig`] for a bad `cfg`; [`CalibrationError::NotEnoughData`]
/// for an empty training or validation set; [`CalibrationError::RobotMismatch`] when the sets or
/// the robot disagree on the joints; [`CalibrationError::RobotRequired`] for the model-based
/// kind without a robot; [`CalibrationError::FitFailed`] when a least-squares solve fails.
pub fn train(
    kind: BiasKind,
    train: &FreeMotionDataset,
    val: &FreeMotionDataset,
    cfg: &TrainConfig,
    robot: Option<&Robot>,
    progress: &mut dyn FnMut(&EpochReport) -> ControlFlow<()>,
) -> Result<(AnyBiasModel, TrainReport), CalibrationError> {
    cfg.validate()?;
    let n = train.dof();
    if val.dof() != n {
        return Err(CalibrationError::RobotMismatch {
            message: format!(
                "training data has {n} joints, validation data {}",
                val.dof()
            ),
        });
    }
    for (what, set) in [("training set", train), ("validation set", val)] {
        if set.is_empty() {
            return Err(CalibrationError::NotEnoughData {
                what,
                needed: 1,
                actual: 0,
            });
        }
    }
    if let Some(r) = robot {
        if r.dof() != n {
            return Err(CalibrationError::RobotMismatch {
                message: format!("robot '{}' has {} joints, the data {n}", r.name(), r.dof()),
            });
        }
    }
    let quasi_static;
    let (train, val) = match robot {
        Some(r) if cfg.remove_inertia => {
            quasi_static = (train.without_inertia(r)?, val.without_inertia(r)?);
            (&quasi_static.0, &quasi_static.1)
        }
        _ => (train, val),
    };
    let started = Instant::now();
    let mut warnings = Vec::new();
    let mut history = Vec::new();
    let mut cancelled = false;
    let mut steps = 0;
    let mut train_seconds = 0.0;
    // Rows the networks trained on, over every epoch (and the residual kind's pilot).
    let mut trained_rows = None;
    let mut residual_gain = None;
    let mut model: AnyBiasModel = match kind {
        BiasKind::None => NoBias::new(vec![0.0; n]).into(),
        BiasKind::ModelBased => {
            let robot = robot.ok_or_else(|| CalibrationError::RobotRequired {
                kind: "model-based",
                message: "pass the robot whose URDF gravity the baseline uses".into(),
            })?;
            let t0 = Instant::now();
            let params = fit_physical(robot, train, cfg, &mut warnings)?;
            train_seconds = t0.elapsed().as_secs_f64();
            ModelBasedBias::new(robot, params, cfg.direction, vec![0.0; n])?.into()
        }
        BiasKind::ResidualMlp => {
            let robot = robot.ok_or_else(|| CalibrationError::RobotRequired {
                kind: "residual-mlp",
                message: "pass the robot whose URDF gravity the baseline uses".into(),
            })?;
            let t0 = Instant::now();
            let params = fit_physical(robot, train, cfg, &mut warnings)?;
            train_seconds = t0.elapsed().as_secs_f64();
            let baseline = ModelBasedBias::new(robot, params, cfg.direction, vec![0.0; n])?;
            // The gain of the correction is fitted on blocks that a pilot ensemble did not train
            // on; the ensemble kept is then trained on every sample, with the pilot's gain (the
            // pilot saw less data, so its gain errs on the side of the baseline).
            let holdout = gain_holdout(train, cfg, &mut warnings)?;
            let phases = if holdout.is_some() { 2 } else { 1 };
            let mut log = EpochLog::new(started, phases * cfg.residual_epochs, train_seconds);
            let mut gain = vec![1.0; n];
            let mut ens = None;
            if let Some((fit, confirm)) = &holdout {
                let mut pilot = ResidualJob::new(baseline.clone(), fit, val, cfg)?;
                cancelled = log.run(&mut pilot, kind, cfg.residual_epochs, val, progress)?;
                gain = pilot.fit_gain(confirm)?;
                if cancelled {
                    ens = Some(pilot);
                }
            }
            let mut ens = match ens {
                Some(pilot) => pilot,
                None => {
                    let mut full = ResidualJob::new(baseline, train, val, cfg)?;
                    cancelled = log.run(&mut full, kind, cfg.residual_epochs, val, progress)?;
                    full
                }
            };
            (train_seconds, steps, history) = (log.train_seconds, log.steps, log.history);
            trained_rows = Some(log.rows);
            ens.apply_gain(&gain)?;
            residual_gain = Some(gain);
            ens.into_model()?.into()
        }
        BiasKind::PaperMlp | BiasKind::FullStateMlp => {
            let jobs = if kind == BiasKind::PaperMlp {
                paper_jobs(train, val, cfg, &mut warnings)?
            } else {
                vec![full_state_job(train, val, cfg, &mut warnings)?]
            };
            let mut nets = NetJobs {
                jobs,
                val,
                rows: train.len(),
            };
            let mut log = EpochLog::new(started, cfg.epochs, train_seconds);
            cancelled = log.run(&mut nets, kind, cfg.epochs, val, progress)?;
            (train_seconds, steps, history) = (log.train_seconds, log.steps, log.history);
            trained_rows = Some(log.rows);
            let mut jobs = nets.jobs;
            let direction = cfg.direction;
            if kind == BiasKind::PaperMlp {
                let nets = jobs.into_iter().map(NetJob::into_net).collect();
                PaperMlpBias::new(nets, direction, vec![0.0; n])?.into()
            } else {
                let net = jobs.pop().expect("one job").into_net();
                FullStateMlpBias::new(net, direction, vec![0.0; n])?.into()
            }
        }
    };
    // The final numbers come from the model's own predict(), the path the controller runs.
    let res = stats(&residuals(&model, val), n);
    model.set_residual_std(res.std.clone());
    let mut residual_std = res.std.clone();
    if let AnyBiasModel::ResidualMlp(m) = &mut model {
        calibrate_uncertainty(m, val);
        residual_std = m.residual_std().to_vec();
    }
    let names = train
        .joint_names()
        .map(<[String]>::to_vec)
        .or_else(|| robot.map(|r| r.joints().iter().map(|j| j.name.clone()).collect()));
    model.set_joint_names(names)?;
    if history.is_empty() {
        let report = EpochReport {
            kind,
            epoch: 1,
            epochs: 1,
            train_loss: f64::NAN,
            val_mse: res.rms.iter().map(|r| r * r).sum::<f64>() / n as f64,
            val_rmse: res.rms.clone(),
            optimizer_steps: 0,
            elapsed_s: started.elapsed().as_secs_f64(),
        };
        // Nothing is left to cancel, so the answer does not matter.
        let _ = progress(&report);
        history.push(report);
    }
    let epochs_run = history.len();
    // The networks pass every training row once per epoch; the least-squares kinds once.
    let rows = trained_rows.unwrap_or(train.len()) as f64;
    let report = TrainReport {
        kind,
        epochs_run,
        cancelled,
        train_samples: train.len(),
        val_samples: val.len(),
        optimizer_steps: steps,
        train_seconds,
        total_seconds: started.elapsed().as_secs_f64(),
        samples_per_second: if train_seconds > 0.0 {
            rows / train_seconds
        } else {
            f64::INFINITY
        },
        val_rmse: res.rms,
        residual_std,
        residual_gain,
        history,
        warnings,
    };
    Ok((model, report))
}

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

/// Estimates the aleatoric std of a trained residual model on held-out data `val` and sets it
/// with the model's `residual_std`.
///
/// Per joint, with r the residual of the ensemble mean and v the members' variance at each
/// sample: aleatoric^2 = max(0, mean(r^2) - mean(v)). If the members' spread were the whole
/// error the held-out residual would have mean square mean(v); what it has beyond that is noise
/// (and systematic error the spread does not see), which is charged to every input alike.
/// `residual_std` = sqrt(aleatoric^2 + mean(v)) = the held-out RMS (floored at the mean
/// spread), the figure a caller without per-input sigma should use.
fn calibrate_uncertainty(model: &mut ResidualMlpBias, val: &FreeMotionDataset) {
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
fn gain_holdout(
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

/// The epochs of a residual training, which may run two ensembles in turn (the gain's pilot,
/// then the one kept): one numbering, one history, one cancellation.
struct EpochLog {
    started: Instant,
    /// Epochs planned over every ensemble.
    total: usize,
    train_seconds: f64,
    /// Optimiser steps of the ensembles finished before the current one.
    steps: u64,
    /// Training rows passed through the ensembles (one row per sample and epoch).
    rows: usize,
    history: Vec<EpochReport>,
}

impl EpochLog {
    /// A log of `total` planned epochs, started at `started`, after `train_seconds` of fitting.
    fn new(started: Instant, total: usize, train_seconds: f64) -> Self {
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
    fn run(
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
trait EpochTrainer {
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
struct NetJobs<'v> {
    jobs: Vec<NetJob>,
    val: &'v FreeMotionDataset,
    rows: usize,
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

/// The residual ensemble being trained: the members, their trainers and the shared normalised
/// data (features and targets = tau - baseline).
struct ResidualJob {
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
    fn new(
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
    fn fit_gain(&self, holdout: &FreeMotionDataset) -> Result<Vec<f64>, CalibrationError> {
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
    fn apply_gain(&mut self, gain: &[f64]) -> Result<(), CalibrationError> {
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

    fn into_model(self) -> Result<ResidualMlpBias, CalibrationError> {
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

/// One network being trained, with its normalised data.
struct NetJob {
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

    fn into_net(self) -> NormalizedMlp {
        NormalizedMlp {
            mlp: self.mlp,
            input: self.input,
            output: self.output,
        }
    }
}

fn sizes_with(inputs: usize, hidden: &[usize], outputs: usize) -> Vec<usize> {
    let mut s = Vec::with_capacity(hidden.len() + 2);
    s.push(inputs);
    s.extend_from_slice(hidden);
    s.push(outputs);
    s
}

fn paper_jobs(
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
            if x.chunks_exact(2).all(|r| r[1] >= 0.0) || x.chunks_exact(2).all(|r| r[1] <= 0.0) {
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

fn full_state_job(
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

/// Names of the baseline's regressors, in the order [`fit_physical`] solves for them.
const REGRESSORS: [&str; 9] = [
    "gravity_scale",
    "offset",
    "coulomb",
    "viscous",
    "coulomb_asymmetry",
    "eccentricity_sin",
    "eccentricity_cos",
    "ripple_sin",
    "ripple_cos",
];

/// The first regressor of the extended baseline; the ones before it are the classic model.
const FIRST_EXTENDED: usize = 4;

/// The first of the two ripple regressors, present only for a joint with a ripple order.
const FIRST_RIPPLE: usize = 7;

/// Ridge weight of the extended regressors, relative to the data, in units where every
/// regressor has unit RMS: a combination of them that the data determine with less than
/// about 3 % of its own scale (sqrt of this) is shrunk towards zero rather than fitted. Over the
/// 0.4-0.8 rad that a joint may cover in a grasp data set, sin q and cos q are nearly collinear
/// with the offset and, for the shoulder and elbow, with the gravity torque; without the ridge
/// their fitted amplitudes cancel inside the data and blow up outside it.
const EXTENDED_RIDGE: f64 = 1e-3;

/// The highest gear-ripple order tried, cycles per turn of the joint. An error that repeats
/// every turn has integer orders; 1 is the eccentricity, already in the baseline. Orders above
/// this have periods under 0.4 rad, which the calibration's excitation resolves poorly.
pub const MAX_RIPPLE_ORDER: u32 = 16;

/// Fraction of the training blocks (of [`GAIN_HOLDOUT_BLOCK`] samples) on which each joint's
/// ripple order is chosen; the baseline is then fitted on every sample with the order chosen.
const RIPPLE_HOLDOUT: f64 = 0.2;
const RIPPLE_HOLDOUT_SEED: u64 = 0x7269_7070;
/// Blocks a data set needs for the ripple's order to be chosen: 25 (12 500 samples), of which
/// 5 are held out.
const RIPPLE_MIN_BLOCKS: usize = 25;

/// A ripple order is kept only if it lowers the held-out mean square of the joint's residual
/// by at least this fraction. On the simulated Mico's free motion the wrist's ripples lower it
/// by 5-28 %, and the best order on a joint without one by 0-1 % (`docs/CALIBRATION.md`).
const RIPPLE_MIN_GAIN: f64 = 0.01;

/// One joint at one sample, as its regressors use it: the URDF gravity torque, sin q, cos q,
/// dir(qd), qd and the sensed torque (the target).
type JointSample = [f64; 6];

/// Joint `j`'s [`JointSample`]s over `data`, with `g` the gravity torques of every sample
/// ([`gravity_rows`]): the trigonometry once, not once per regressor and fit.
fn joint_samples(
    data: &FreeMotionDataset,
    g: &[f64],
    j: usize,
    direction: Direction,
) -> Vec<JointSample> {
    let n = data.dof();
    (0..data.len())
        .map(|k| {
            let (sin_q, cos_q) = data.q_row(k)[j].sin_cos();
            let qd = data.qd_row(k)[j];
            [
                g[k * n + j],
                sin_q,
                cos_q,
                direction.apply(qd),
                qd,
                data.tau_row(k)[j],
            ]
        })
        .collect()
}

/// The value of regressor `c` (of [`REGRESSORS`]) at one sample, with the joint's ripple
/// `order`.
fn regressor(c: usize, s: &JointSample, order: f64) -> f64 {
    match c {
        0 => s[0],
        1 => 1.0,
        2 => s[3],
        3 => s[4],
        4 => s[3].abs(),
        5 => s[1],
        6 => s[2],
        7 => harmonic(order as u32, s[1], s[2]).0,
        _ => harmonic(order as u32, s[1], s[2]).1,
    }
}

/// The URDF gravity torques of every sample, row-major (sample, joint).
fn gravity_rows(robot: &Robot, data: &FreeMotionDataset) -> Result<Vec<f64>, CalibrationError> {
    let n = data.dof();
    let mut g = vec![0.0; data.len() * n];
    let mut ws = robot.workspace();
    for k in 0..data.len() {
        robot.gravity_torques(data.q_row(k), &mut ws, &mut g[k * n..(k + 1) * n])?;
    }
    Ok(g)
}

/// Regularised least-squares fit of the physical parameters, one joint at a time (see
/// [`PhysicalParams`]): the classic terms by plain least squares, the extended ones
/// (asymmetry, eccentricity, ripple) with a small ridge ([`EXTENDED_RIDGE`]), each joint's
/// ripple order chosen first on held-out blocks ([`ripple_order`]) when
/// [`TrainConfig::gear_ripple`] asks for it.
fn fit_physical(
    robot: &Robot,
    data: &FreeMotionDataset,
    cfg: &TrainConfig,
    warnings: &mut Vec<String>,
) -> Result<PhysicalParams, CalibrationError> {
    let n = data.dof();
    let direction = cfg.direction;
    let g = gravity_rows(robot, data)?;
    let holdout = if cfg.gear_ripple {
        ripple_holdout(data, warnings)?
    } else {
        None
    };
    let mut params = PhysicalParams::nominal(n);
    for j in 0..n {
        let samples = joint_samples(data, &g, j, direction);
        let order = match &holdout {
            Some(blocks) => ripple_order(&samples, blocks, j, lowest_resolved_order(data, j))?,
            None => 0.0,
        };
        let x = fit_joint(&samples, j, order, Solver::Svd, warnings)?;
        let targets = [
            &mut params.gravity_scale,
            &mut params.offset,
            &mut params.coulomb,
            &mut params.viscous,
            &mut params.coulomb_asymmetry,
            &mut params.eccentricity_sin,
            &mut params.eccentricity_cos,
            &mut params.ripple_sin,
            &mut params.ripple_cos,
        ];
        for (target, v) in targets.into_iter().zip(x) {
            target[j] = v;
        }
        params.ripple_order[j] = order;
    }
    Ok(params)
}

/// The (training, held-out) sample indices on which the ripple's orders are chosen.
type Holdout = (Vec<usize>, Vec<usize>);

/// The [`Holdout`] of the ripple's orders, or `None` (with a warning) for a data set too short
/// to choose them.
fn ripple_holdout(
    data: &FreeMotionDataset,
    warnings: &mut Vec<String>,
) -> Result<Option<Holdout>, CalibrationError> {
    // Up to fifteen orders compete on the holdout, so it must hold several stretches of motion:
    // with one or two blocks, some order always fits their particular shape (measured: four
    // spurious orders on 3000 samples of synthetic data without any ripple).
    let needed = RIPPLE_MIN_BLOCKS * GAIN_HOLDOUT_BLOCK;
    if data.len() < needed {
        warnings.push(format!(
            "gear ripple: {} samples are too few to choose its order on held-out blocks of {} \
             (at least {needed} needed); the baseline has no ripple term",
            data.len(),
            GAIN_HOLDOUT_BLOCK,
        ));
        return Ok(None);
    }
    data.split_indices(RIPPLE_HOLDOUT, GAIN_HOLDOUT_BLOCK, RIPPLE_HOLDOUT_SEED)
        .map(Some)
}

/// Joint `j`'s gear-ripple order (0 for none) from its `samples`: of the orders from `lowest`
/// ([`lowest_resolved_order`]) up to [`MAX_RIPPLE_ORDER`], the one whose baseline, fitted on
/// the training indices of `holdout`, leaves the smallest mean square residual on its held-out
/// ones, if it beats the baseline without ripple there by [`RIPPLE_MIN_GAIN`].
fn ripple_order(
    samples: &[JointSample],
    holdout: &Holdout,
    j: usize,
    lowest: u32,
) -> Result<f64, CalibrationError> {
    let pick =
        |indices: &[usize]| -> Vec<JointSample> { indices.iter().map(|&k| samples[k]).collect() };
    let (fit_samples, confirm_samples) = (pick(&holdout.0), pick(&holdout.1));
    // The candidates' rank warnings repeat the final fit's, which reports them.
    let mut ignored = Vec::new();
    let mut held_out = |order: f64| -> Result<f64, CalibrationError> {
        let x = fit_joint(
            &fit_samples,
            j,
            order,
            Solver::NormalEquations,
            &mut ignored,
        )?;
        Ok(mean_square_residual(&confirm_samples, order, &x))
    };
    let without = held_out(0.0)?;
    let (mut best, mut best_error) = (0.0, without);
    for candidate in lowest..=MAX_RIPPLE_ORDER {
        let error = held_out(f64::from(candidate))?;
        if error < best_error {
            (best, best_error) = (f64::from(candidate), error);
        }
    }
    Ok(if best_error < (1.0 - RIPPLE_MIN_GAIN) * without {
        best
    } else {
        0.0
    })
}

/// The lowest ripple order whose period the data cover at least once at joint `j` (at least 2:
/// order 1 is the eccentricity). Over less than a period, sin(n q) is a smooth bump that the
/// offset, the eccentricity and the gravity torque express about as well: the holdout then
/// picks whichever order extrapolates the local curvature, with amplitudes the gear does not
/// have, and that bends the estimate wherever a grasp leaves the covered range.
fn lowest_resolved_order(data: &FreeMotionDataset, j: usize) -> u32 {
    let (lo, hi) = (0..data.len())
        .map(|k| data.q_row(k)[j])
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), q| {
            (lo.min(q), hi.max(q))
        });
    let range = hi - lo;
    if range > 0.0 {
        // A tiny range saturates at u32::MAX: then no order is tried.
        ((std::f64::consts::TAU / range).ceil() as u32).max(2)
    } else {
        u32::MAX
    }
}

/// The mean square of one joint's residual tau - baseline over `samples`, with the regressor
/// values `x` ([`fit_joint`]).
fn mean_square_residual(samples: &[JointSample], order: f64, x: &[f64; REGRESSORS.len()]) -> f64 {
    let count = regressor_count(order);
    let sum: f64 = samples
        .iter()
        .map(|s| {
            let model: f64 = (0..count).map(|c| x[c] * regressor(c, s, order)).sum();
            (s[5] - model).powi(2)
        })
        .sum();
    sum / samples.len().max(1) as f64
}

/// The number of regressors of a joint: the ripple's two only with an order.
fn regressor_count(order: f64) -> usize {
    if order == 0.0 {
        FIRST_RIPPLE
    } else {
        REGRESSORS.len()
    }
}

/// How [`fit_joint`] solves its least-squares problem.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum Solver {
    /// The SVD of the scaled regressor matrix: the fit that is kept, with its rank warning.
    Svd,
    /// The normal equations, one pass over the samples and a 9 x 9 solve, accurate to about the
    /// square of the SVD's condition: enough to compare the ripple's candidate orders, and it
    /// made the demo's model-based training 1.7 times faster (10.6 s to 6.1 s, while the other
    /// kinds trained alongside; hoisting the samples' trigonometry then made it 1.8 s).
    NormalEquations,
}

/// Joint `j`'s regressor values, in the order of [`REGRESSORS`] (the nominal value for one the
/// data leave at zero; no ripple for `order` 0), fitted to its `samples` ([`joint_samples`]).
fn fit_joint(
    samples: &[JointSample],
    j: usize,
    order: f64,
    solver: Solver,
    warnings: &mut Vec<String>,
) -> Result<[f64; REGRESSORS.len()], CalibrationError> {
    let len = samples.len();
    let count = regressor_count(order);
    let column = |c: usize, k: usize| -> f64 { regressor(c, &samples[k], order) };
    // Scale every regressor to unit RMS so the singular values compare like with like; drop
    // the ones that are zero on the whole data set (gravity on a vertical joint axis, no
    // motion at all), which keep their nominal value.
    let mut active = Vec::new();
    let mut scale = Vec::new();
    for c in 0..count {
        let rms = ((0..len).map(|k| column(c, k).powi(2)).sum::<f64>() / len as f64).sqrt();
        if rms > 1e-9 {
            active.push(c);
            scale.push(rms);
        } else if c <= FIRST_EXTENDED {
            warnings.push(format!(
                "joint {}: regressor '{}' is zero on every sample, {} kept at its nominal value",
                j + 1,
                REGRESSORS[c],
                REGRESSORS[c]
            ));
        }
    }
    let ridged: Vec<usize> = (0..active.len())
        .filter(|&i| active[i] >= FIRST_EXTENDED)
        .collect();
    let weight = (EXTENDED_RIDGE * len as f64).sqrt();
    let x = match solver {
        Solver::Svd => {
            // The ridge as extra rows sqrt(ridge len) e_i below the data, one per extended
            // column.
            let a = DMatrix::from_fn(len + ridged.len(), active.len(), |k, i| {
                if k < len {
                    column(active[i], k) / scale[i]
                } else if ridged[k - len] == i {
                    weight
                } else {
                    0.0
                }
            });
            let b = DVector::from_fn(len + ridged.len(), |k, _| {
                if k < len {
                    samples[k][5]
                } else {
                    0.0
                }
            });
            let svd = a.svd(true, true);
            let s_max = svd.singular_values.max();
            let tol = 1e-10 * s_max.max(f64::MIN_POSITIVE);
            let rank = svd.singular_values.iter().filter(|s| **s > tol).count();
            if rank < active.len() {
                warnings.push(format!(
                    "joint {}: the regressors {:?} are not independent on this data (rank {rank} of {}); the minimum-norm fit is used (move the joint in both directions and at several speeds)",
                    j + 1,
                    active.iter().map(|&c| REGRESSORS[c]).collect::<Vec<_>>(),
                    active.len()
                ));
            }
            svd.solve(&b, tol)
        }
        Solver::NormalEquations => {
            // A^T A and A^T b in one pass over the samples, the ridge on the diagonal.
            let m = active.len();
            let (mut ata, mut atb) = (DMatrix::<f64>::zeros(m, m), DVector::<f64>::zeros(m));
            let mut row = [0.0; REGRESSORS.len()];
            for k in 0..len {
                for (i, (&c, s)) in active.iter().zip(&scale).enumerate() {
                    row[i] = column(c, k) / s;
                }
                let tau = samples[k][5];
                for i in 0..m {
                    atb[i] += row[i] * tau;
                    for l in 0..=i {
                        ata[(i, l)] += row[i] * row[l];
                    }
                }
            }
            for i in 0..m {
                for l in 0..i {
                    ata[(l, i)] = ata[(i, l)];
                }
            }
            for &i in &ridged {
                ata[(i, i)] += weight * weight;
            }
            let svd = ata.svd(true, true);
            // Singular values of A^T A are those of A squared.
            let tol = 1e-20 * svd.singular_values.max().max(f64::MIN_POSITIVE);
            svd.solve(&atb, tol)
        }
    }
    .map_err(|message| CalibrationError::FitFailed {
        joint: j,
        message: message.to_string(),
    })?;
    let mut values = [0.0; REGRESSORS.len()];
    values[0] = 1.0; // the nominal gravity scale
    for (i, &c) in active.iter().enumerate() {
        let v = x[i] / scale[i];
        if !v.is_finite() {
            return Err(CalibrationError::FitFailed {
                joint: j,
                message: format!("{} came out non-finite", REGRESSORS[c]),
            });
        }
        values[c] = v;
    }
    Ok(values)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn sweep(lo: f64, hi: f64) -> FreeMotionDataset {
        let q: Vec<f64> = (0..101)
            .map(|k| lo + (hi - lo) * k as f64 / 100.0)
            .collect();
        FreeMotionDataset::from_columns(1, q.clone(), q, vec![0.1; 101], vec![0.0; 101]).unwrap()
    }

    #[test]
    fn only_orders_whose_period_the_data_cover_are_tried() {
        // 0.5 rad covers a period of order 13 (0.483 rad), not of order 12 (0.524 rad).
        assert_eq!(lowest_resolved_order(&sweep(1.0, 1.5), 0), 13);
        // A whole turn and more: every order from 2.
        assert_eq!(lowest_resolved_order(&sweep(-3.0, 3.5), 0), 2);
        // A joint that never moves: none.
        assert_eq!(lowest_resolved_order(&sweep(0.7, 0.7), 0), u32::MAX);
        assert!(lowest_resolved_order(&sweep(0.7, 0.7 + 1e-12), 0) > MAX_RIPPLE_ORDER);
    }
}
