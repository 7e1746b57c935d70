//! The training entry point the command line and Python call: [`train`], by concern:
//! `config` (the settings), `epochs` (the epoch loop and the networks of the paper's and the
//! full-state models), `residual` (the residual ensemble), `physical` (the baseline's
//! least-squares fit).

mod config;
mod degenerate;
mod epochs;
mod motion;
mod physical;
mod residual;

use std::ops::ControlFlow;
use std::time::Instant;

use serde::{Deserialize, Serialize};
use tg_kinematics::Robot;

use crate::bias::{BiasModel, NoBias};
use crate::dataset::FreeMotionDataset;
use crate::error::CalibrationError;
use crate::eval::{residuals, stats};
use crate::models::{AnyBiasModel, BiasKind, FullStateMlpBias, ModelBasedBias, PaperMlpBias};

pub use config::TrainConfig;
use degenerate::{check_report_finite, check_trainable};
use epochs::{full_state_job, paper_jobs, EpochLog, NetJob, NetJobs};
pub use motion::{IDENTIFICATION_RIDGE, SUPPORT_WIDTH};
use physical::fit_physical;
pub use physical::MAX_RIPPLE_ORDER;
use residual::{calibrate_uncertainty, gain_holdout, ResidualJob};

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
    /// Things the user should know: joints that do not move, regressors the data do not
    /// separate, settings that do not apply to the kind, a validation set that repeats the
    /// training set. The command line prints each as `warning: ...`, Python raises each as a
    /// `TrainingWarning`.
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
/// Degenerate data are refused before any fit: stamps that do not increase, no joint moving,
/// fewer distinct samples than a joint's baseline has parameters. A joint that does not move,
/// a setting of `cfg` that the kind does not use, and a validation set that repeats the
/// training rows are warned about in [`TrainReport::warnings`]. No figure of the report is
/// NaN or infinite: such a result is an error.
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
/// for an empty training or validation set; [`CalibrationError::Untrainable`] and
/// [`CalibrationError::TimeNotIncreasing`] for degenerate data;
/// [`CalibrationError::NonFiniteResult`] for a figure that came out NaN or infinite;
/// [`CalibrationError::RobotMismatch`] when the sets or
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
    check_sets(train, val, robot)?;
    let constant_efforts = crate::plausibility::check_dataset("the training set", train)?;
    let mut warnings = cfg.unused_settings(kind);
    warnings.extend(constant_efforts);
    check_trainable(train, val, &mut warnings)?;
    if kind.is_motion_aware() {
        let robot = baseline_robot(robot, kind.name())?;
        return motion::train_motion(kind, train, val, cfg, robot, warnings, progress);
    }
    let n = train.dof();
    let quasi_static;
    let (train, val) = match robot {
        Some(r) if cfg.remove_inertia => {
            quasi_static = (train.without_inertia(r)?, val.without_inertia(r)?);
            (&quasi_static.0, &quasi_static.1)
        }
        _ => (train, val),
    };
    let mut run = Run {
        train,
        val,
        cfg,
        started: Instant::now(),
        warnings,
        progress,
    };
    let fitted = match kind {
        BiasKind::None => Fitted::least_squares(NoBias::new(vec![0.0; n]).into(), 0.0),
        BiasKind::ModelBased => {
            let robot = baseline_robot(robot, "model-based")?;
            let t0 = Instant::now();
            let params = fit_physical(robot, train, cfg, &mut run.warnings)?;
            let seconds = t0.elapsed().as_secs_f64();
            let model = ModelBasedBias::new(robot, params, cfg.direction, vec![0.0; n])?;
            Fitted::least_squares(model.into(), seconds)
        }
        BiasKind::ResidualMlp => {
            let robot = baseline_robot(robot, "residual-mlp")?;
            fit_residual(robot, &mut run)?
        }
        BiasKind::PaperMlp | BiasKind::FullStateMlp => fit_networks(kind, &mut run)?,
        BiasKind::Identified | BiasKind::MotionResidual => {
            unreachable!("the motion-aware kinds returned above")
        }
    };
    finish(kind, fitted, robot, run)
}

/// What every kind's fit and the common end of [`train`] share: the sets (quasi-static when
/// the inertia is removed) and the settings they read, the clock of the whole call, and where
/// they report (the warnings, the caller's progress callback).
struct Run<'a, 'p> {
    train: &'a FreeMotionDataset,
    val: &'a FreeMotionDataset,
    cfg: &'a TrainConfig,
    started: Instant,
    warnings: Vec<String>,
    progress: &'p mut dyn FnMut(&EpochReport) -> ControlFlow<()>,
}

/// The sets agree with each other and with the robot on the joints, and neither is empty.
fn check_sets(
    train: &FreeMotionDataset,
    val: &FreeMotionDataset,
    robot: Option<&Robot>,
) -> Result<(), CalibrationError> {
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
    Ok(())
}

/// The robot a kind with the physics baseline needs.
fn baseline_robot<'r>(
    robot: Option<&'r Robot>,
    kind: &'static str,
) -> Result<&'r Robot, CalibrationError> {
    robot.ok_or_else(|| CalibrationError::RobotRequired {
        kind,
        message: "pass the robot whose URDF gravity the baseline uses".into(),
    })
}

/// What one kind's fit hands to the common end of [`train`].
struct Fitted {
    model: AnyBiasModel,
    cancelled: bool,
    /// Optimiser steps over every network.
    steps: u64,
    train_seconds: f64,
    /// One report per epoch (empty for the least-squares kinds).
    history: Vec<EpochReport>,
    /// Rows the networks trained on, over every epoch (and the residual kind's pilot).
    trained_rows: Option<usize>,
    residual_gain: Option<Vec<f64>>,
}

impl Fitted {
    /// A model fitted in one pass (no epochs), in `train_seconds`.
    fn least_squares(model: AnyBiasModel, train_seconds: f64) -> Self {
        Fitted {
            model,
            cancelled: false,
            steps: 0,
            train_seconds,
            history: Vec::new(),
            trained_rows: None,
            residual_gain: None,
        }
    }

    /// A model trained in epochs, with what `log` counted over them.
    fn trained(
        model: AnyBiasModel,
        cancelled: bool,
        log: EpochLog,
        residual_gain: Option<Vec<f64>>,
    ) -> Self {
        Fitted {
            model,
            cancelled,
            steps: log.steps,
            train_seconds: log.train_seconds,
            history: log.history,
            trained_rows: Some(log.rows),
            residual_gain,
        }
    }
}

/// The residual kind: the baseline by least squares, then the ensemble on what it leaves.
fn fit_residual(robot: &Robot, run: &mut Run<'_, '_>) -> Result<Fitted, CalibrationError> {
    let (train, val, cfg) = (run.train, run.val, run.cfg);
    let kind = BiasKind::ResidualMlp;
    let n = train.dof();
    let t0 = Instant::now();
    let params = fit_physical(robot, train, cfg, &mut run.warnings)?;
    let train_seconds = t0.elapsed().as_secs_f64();
    let baseline = ModelBasedBias::new(robot, params, cfg.direction, vec![0.0; n])?;
    // The gain of the correction is fitted on blocks that a pilot ensemble did not train
    // on; the ensemble kept is then trained on every sample, with the pilot's gain (the
    // pilot saw less data, so its gain errs on the side of the baseline).
    let holdout = gain_holdout(train, cfg, &mut run.warnings)?;
    let phases = if holdout.is_some() { 2 } else { 1 };
    let mut log = EpochLog::new(run.started, phases * cfg.residual_epochs, train_seconds);
    let mut gain = vec![1.0; n];
    let mut cancelled = false;
    let mut ens = None;
    if let Some((fit, confirm)) = &holdout {
        let mut pilot = ResidualJob::new(baseline.clone(), fit, val, cfg)?;
        cancelled = log.run(&mut pilot, kind, cfg.residual_epochs, val, run.progress)?;
        gain = pilot.fit_gain(confirm)?;
        if cancelled {
            ens = Some(pilot);
        }
    }
    let mut ens = match ens {
        Some(pilot) => pilot,
        None => {
            let mut full = ResidualJob::new(baseline, train, val, cfg)?;
            cancelled = log.run(&mut full, kind, cfg.residual_epochs, val, run.progress)?;
            full
        }
    };
    ens.apply_gain(&gain)?;
    let model = ens.into_model()?.into();
    Ok(Fitted::trained(model, cancelled, log, Some(gain)))
}

/// The paper's per-joint networks or the full-state network.
fn fit_networks(kind: BiasKind, run: &mut Run<'_, '_>) -> Result<Fitted, CalibrationError> {
    let (train, val, cfg) = (run.train, run.val, run.cfg);
    let n = train.dof();
    let jobs = if kind == BiasKind::PaperMlp {
        paper_jobs(train, val, cfg, &mut run.warnings)?
    } else {
        vec![full_state_job(train, val, cfg, &mut run.warnings)?]
    };
    let mut nets = NetJobs {
        jobs,
        val,
        rows: train.len(),
    };
    let mut log = EpochLog::new(run.started, cfg.epochs, 0.0);
    let cancelled = log.run(&mut nets, kind, cfg.epochs, val, run.progress)?;
    let mut jobs = nets.jobs;
    let direction = cfg.direction;
    let model = if kind == BiasKind::PaperMlp {
        let nets = jobs.into_iter().map(NetJob::into_net).collect();
        PaperMlpBias::new(nets, direction, vec![0.0; n])?.into()
    } else {
        let net = jobs.pop().expect("one job").into_net();
        FullStateMlpBias::new(net, direction, vec![0.0; n])?.into()
    };
    Ok(Fitted::trained(model, cancelled, log, None))
}

/// The common end of [`train`]: the residual std from the model's own predict() (the path the
/// controller runs), the residual kind's uncertainty, the joint names, and the report.
fn finish(
    kind: BiasKind,
    fitted: Fitted,
    robot: Option<&Robot>,
    run: Run<'_, '_>,
) -> Result<(AnyBiasModel, TrainReport), CalibrationError> {
    let Run {
        train,
        val,
        started,
        warnings,
        progress,
        ..
    } = run;
    let n = train.dof();
    let Fitted {
        mut model,
        cancelled,
        steps,
        train_seconds,
        mut history,
        trained_rows,
        residual_gain,
    } = fitted;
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
    // The networks do not need the robot to predict, but their file names it, so that using
    // the model with another arm is refused.
    if let (Some(r), BiasKind::PaperMlp | BiasKind::FullStateMlp) = (robot, kind) {
        model = model.with_robot(r, crate::RobotSource::detect(r))?;
    }
    if history.is_empty() {
        let report = EpochReport {
            kind,
            epoch: 1,
            epochs: 1,
            train_loss: normalized_training_mse(&model, train),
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
        // A fit too fast for the clock has no throughput to report (0, never infinity).
        samples_per_second: if train_seconds > 0.0 {
            rows / train_seconds
        } else {
            0.0
        },
        val_rmse: res.rms,
        residual_std,
        residual_gain,
        history,
        warnings,
    };
    check_report_finite(&report)?;
    Ok((model, report))
}

/// The training loss of a kind fitted in one pass, in the networks' units: per joint the mean
/// square of the training residual over the variance of the joint's torque (1 = as bad as
/// predicting the mean), averaged over joints. A joint whose torque is constant has its
/// variance floored at 1e-12 N^2 m^2, so that the figure stays finite.
fn normalized_training_mse(model: &AnyBiasModel, train: &FreeMotionDataset) -> f64 {
    let n = train.dof();
    let fit = stats(&residuals(model, train), n);
    let raw = stats(train.tau(), n);
    (0..n)
        .map(|j| fit.rms[j].powi(2) / raw.std[j].powi(2).max(1e-12))
        .sum::<f64>()
        / n as f64
}
