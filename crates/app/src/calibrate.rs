//! Training and evaluating the bias models.

use std::ops::ControlFlow;

use tg_calibration::{
    evaluate, train, AnyBiasModel, BiasKind, EpochReport, Evaluation, FreeMotionDataset,
    TrainConfig, TrainReport,
};
use tg_kinematics::Robot;

use crate::error::PipelineError;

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
/// torque when `cfg.remove_inertia`, as the models were trained: see
/// [`tg_calibration::FreeMotionDataset::without_inertia`]). `progress` sees every epoch of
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
    // The inertia comes out once here, for training and scoring alike, rather than once more
    // inside every `train` call.
    let quasi_static;
    let (fit_set, scored, cfg) = if cfg.remove_inertia {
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
            let (model, report) = if kind == BiasKind::None {
                let raw = evaluate(
                    &tg_calibration::NoBias::new(vec![0.0; train_set.dof()]),
                    train_set,
                    None,
                )?;
                let model = AnyBiasModel::None(tg_calibration::NoBias::new(raw.raw_rmse.clone()));
                (model, None)
            } else {
                let (m, r) = train(kind, fit_set, scored, cfg, Some(robot), &mut |e| {
                    progress(e);
                    ControlFlow::Continue(())
                })?;
                (m, Some(r))
            };
            let evaluation = evaluate(model.as_dyn(), scored, Some(robot))?;
            Ok(CalibrationRun {
                model,
                train: report,
                evaluation,
            })
        })
        .collect()
}
