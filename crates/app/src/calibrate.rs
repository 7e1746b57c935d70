//! Training and evaluating the bias models.

use std::ops::ControlFlow;

use tg_calibration::{
    evaluate, train, AnyBiasModel, BiasKind, BiasModel, EpochReport, Evaluation, FreeMotionDataset,
    TrainConfig, TrainReport,
};
use tg_kinematics::Robot;

use crate::error::PipelineError;
use crate::Cancel;

/// Validation blocks of contiguous samples (0.5 s at 1 kHz) for
/// [`FreeMotionDataset::split`]: neighbouring samples are nearly equal, so a per-sample split
/// would leak the training data into the validation score.
pub const SPLIT_BLOCK: usize = 500;

/// What [`calibrate_parallel`] reports while it trains, for progress bars.
#[derive(Debug, Clone, Copy)]
pub enum TrainProgress<'a> {
    /// Training of `kind` starts, for `epochs` epochs (none for [`BiasKind::None`], which is
    /// not trained).
    Start {
        /// The kind.
        kind: BiasKind,
        /// Its number of epochs.
        epochs: usize,
    },
    /// `kind` finished an epoch.
    Epoch {
        /// The kind being trained.
        kind: BiasKind,
        /// The epoch's figures.
        report: &'a EpochReport,
    },
    /// `kind` is trained and evaluated (or failed).
    Done {
        /// The kind.
        kind: BiasKind,
    },
}

/// One trained and evaluated bias model.
#[derive(Debug, Clone)]
pub struct CalibrationRun {
    /// The model.
    pub model: AnyBiasModel,
    /// Training figures (none for [`BiasKind::None`]).
    pub train: Option<TrainReport>,
    /// Held-out evaluation.
    pub evaluation: Evaluation,
}

/// Trains each requested kind on `train_set`, evaluates it on `val_set` (without the inertial
/// torque when `cfg.remove_inertia`, as the quasi-static models were trained: see
/// [`tg_calibration::FreeMotionDataset::without_inertia`]; the motion-aware kinds train on the
/// torques as logged and are scored on their whole prediction, q̈ included). `progress` sees every epoch of
/// every kind.
///
/// # Errors
/// Training or evaluation errors.
pub fn calibrate(
    kinds: &[BiasKind],
    train_set: &FreeMotionDataset,
    val_set: &FreeMotionDataset,
    cfg: &TrainConfig,
    robot: &Robot,
    progress: &mut dyn FnMut(&EpochReport),
) -> Result<Vec<CalibrationRun>, PipelineError> {
    calibrate_until(
        kinds,
        train_set,
        val_set,
        cfg,
        robot,
        &Cancel::new(),
        progress,
    )
}

/// [`calibrate`] that stops training at the end of the epoch during which `cancel` was
/// cancelled: the run then comes back with [`TrainReport::cancelled`] set (the model is the
/// one after the last completed epoch); a kind that starts after the request stops after its
/// first epoch.
fn calibrate_until(
    kinds: &[BiasKind],
    train_set: &FreeMotionDataset,
    val_set: &FreeMotionDataset,
    cfg: &TrainConfig,
    robot: &Robot,
    cancel: &Cancel,
    progress: &mut dyn FnMut(&EpochReport),
) -> Result<Vec<CalibrationRun>, PipelineError> {
    // The measured torques as logged: once the inertia is out, an unfilled (zero) effort no
    // longer reads as constant, so `train`'s own check would not see it; its warnings (one
    // joint constant) go into each report below for the same reason.
    let effort_warnings =
        tg_calibration::plausibility::check_dataset("the training set", train_set)
            .map_err(tg_calibration::CalibrationError::from)?;
    // The inertia comes out once here, for training and scoring alike, rather than once more
    // inside every `train` call. Only for the quasi-static kinds: the motion-aware ones model
    // the torque of motion themselves and train on the torques as logged.
    let quasi_static;
    let (fit_set, scored, cfg_static) = if cfg.remove_inertia {
        quasi_static = (
            train_set.without_inertia(robot)?,
            val_set.without_inertia(robot)?,
            TrainConfig {
                remove_inertia: false,
                ..cfg.clone()
            },
        );
        (&quasi_static.0, &quasi_static.1, &quasi_static.2)
    } else {
        (train_set, val_set, cfg)
    };
    kinds
        .iter()
        .map(|&kind| {
            let (fit_set, scored, cfg) = if kind.is_motion_aware() {
                (train_set, val_set, cfg)
            } else {
                (fit_set, scored, cfg_static)
            };
            let (model, report) = if kind == BiasKind::None {
                let raw = evaluate(
                    &tg_calibration::NoBias::new(vec![0.0; train_set.dof()]),
                    train_set,
                    None,
                )?;
                let model = AnyBiasModel::None(tg_calibration::NoBias::new(raw.raw_rmse.clone()));
                (model, None)
            } else {
                let (m, mut r) = train(kind, fit_set, scored, cfg, Some(robot), &mut |e| {
                    progress(e);
                    if cancel.is_cancelled() {
                        ControlFlow::Break(())
                    } else {
                        ControlFlow::Continue(())
                    }
                })?;
                for w in &effort_warnings {
                    if !r.warnings.contains(w) {
                        r.warnings.push(w.clone());
                    }
                }
                (m, Some(r))
            };
            let evaluation = if kind.is_motion_aware() {
                evaluate(
                    model.as_dyn(),
                    &without_model_motion(&model, scored)?,
                    Some(robot),
                )?
            } else {
                evaluate(model.as_dyn(), scored, Some(robot))?
            };
            Ok(CalibrationRun {
                model,
                train: report,
                evaluation,
            })
        })
        .collect()
}

/// `data` with the torque of motion that a motion-aware `model` predicts taken out,
/// τ − (τ̂(q, q̇, q̈) − τ̂(q, q̇, 0)): the set on which the model's quasi-static prediction
/// (the [`tg_calibration::BiasModel`] interface, at q̈ = 0) leaves exactly what its whole
/// prediction leaves on `data`, as [`FreeMotionDataset::without_inertia`] does with the URDF's
/// M(q) q̈ for the quasi-static kinds. q̈ is the data's own, else estimated as in training.
fn without_model_motion(
    model: &AnyBiasModel,
    data: &FreeMotionDataset,
) -> Result<FreeMotionDataset, PipelineError> {
    let data = tg_calibration::with_qdd_or_estimated(data)?;
    let n = data.dof();
    let qdd = data.qdd().unwrap_or_default();
    let mut ws = model.workspace();
    let (mut moving, mut still) = (vec![0.0; n], vec![0.0; n]);
    let zero = vec![0.0; n];
    let mut tau = data.tau().to_vec();
    for k in 0..data.len() {
        let (q, qd) = (data.q_row(k), data.qd_row(k));
        model.predict_torques(q, qd, &qdd[k * n..(k + 1) * n], &mut ws, None, &mut moving);
        model.predict_torques(q, qd, &zero, &mut ws, None, &mut still);
        for j in 0..n {
            tau[k * n + j] -= moving[j] - still[j];
        }
    }
    let mut out = FreeMotionDataset::from_columns(
        n,
        data.t().to_vec(),
        data.q().to_vec(),
        data.qd().to_vec(),
        tau,
    )?
    .with_qdd(qdd.to_vec())?;
    if let Some(names) = data.joint_names() {
        out = out.with_joint_names(names.to_vec())?;
    }
    Ok(out)
}

/// [`calibrate`] with the kinds trained in parallel, one thread each (every trainer is
/// single-threaded, and the machine this targets has two cores). The runs come back in the
/// order of `kinds`, each equal to what [`calibrate`] gives for that kind alone. `progress` is
/// called from the training threads.
///
/// # Errors
/// The first kind's error, in the order of `kinds`. A panic in a trainer is a bug and is
/// resumed on the calling thread.
pub fn calibrate_parallel(
    kinds: &[BiasKind],
    train_set: &FreeMotionDataset,
    val_set: &FreeMotionDataset,
    cfg: &TrainConfig,
    robot: &Robot,
    progress: &(dyn Fn(TrainProgress<'_>) + Sync),
) -> Result<Vec<CalibrationRun>, PipelineError> {
    calibrate_parallel_until(
        kinds,
        train_set,
        val_set,
        cfg,
        robot,
        &Cancel::new(),
        progress,
    )
}

/// [`calibrate_parallel`] that every kind's training checks against `cancel` after each epoch:
/// `tactile-grasp train` passes its Ctrl-C token, so that an interrupt stops the training
/// within an epoch. A kind that was stopped has [`TrainReport::cancelled`] set.
///
/// # Errors
/// As [`calibrate_parallel`].
pub fn calibrate_parallel_until(
    kinds: &[BiasKind],
    train_set: &FreeMotionDataset,
    val_set: &FreeMotionDataset,
    cfg: &TrainConfig,
    robot: &Robot,
    cancel: &Cancel,
    progress: &(dyn Fn(TrainProgress<'_>) + Sync),
) -> Result<Vec<CalibrationRun>, PipelineError> {
    let results: Vec<Result<Vec<CalibrationRun>, PipelineError>> = std::thread::scope(|scope| {
        let handles: Vec<_> = kinds
            .iter()
            .map(|&kind| {
                scope.spawn(move || {
                    // The epochs the kind runs (the residual kind's own; its pilot ensemble's
                    // reports then carry the whole count, which the bars follow).
                    let epochs = cfg.epochs_of(kind);
                    progress(TrainProgress::Start { kind, epochs });
                    let run = calibrate_until(
                        &[kind],
                        train_set,
                        val_set,
                        cfg,
                        robot,
                        cancel,
                        &mut |report| progress(TrainProgress::Epoch { kind, report }),
                    );
                    progress(TrainProgress::Done { kind });
                    run
                })
            })
            .collect();
        handles
            .into_iter()
            .map(|h| {
                h.join()
                    .unwrap_or_else(|panic| std::panic::resume_unwind(panic))
            })
            .collect()
    });
    let mut runs = Vec::with_capacity(kinds.len());
    for r in results {
        runs.append(&mut r?);
    }
    Ok(runs)
}
