//! Shortcuts for the calibration's tests, benchmarks and diagnostics: a training run that is
//! never cancelled, the deterministic batch the optimiser-step timings use, and the
//! load-robust minimum time of a call.

use std::ops::ControlFlow;
use std::time::Instant;

use tg_calibration::{
    train, AnyBiasModel, BiasKind, CalibrationError, FreeMotionDataset, TrainConfig, TrainReport,
};
use tg_kinematics::Robot;

/// [`train`] with a progress callback that never stops it: what a caller that only wants the
/// trained model and its report passes.
///
/// # Errors
/// Those of [`train`].
pub fn train_to_end(
    kind: BiasKind,
    train_set: &FreeMotionDataset,
    val_set: &FreeMotionDataset,
    cfg: &TrainConfig,
    robot: Option<&Robot>,
) -> Result<(AnyBiasModel, TrainReport), CalibrationError> {
    train(kind, train_set, val_set, cfg, robot, &mut |_| {
        ControlFlow::Continue(())
    })
}

/// Inputs and targets of `rows` samples for a network of the layer widths `sizes`, row-major:
/// fixed values spread over [-1, 1), so that every timing of an optimiser step runs on the same
/// numbers.
///
/// # Panics
/// When `sizes` is empty.
pub fn step_batch(sizes: &[usize], rows: usize) -> (Vec<f64>, Vec<f64>) {
    let (ni, no) = (sizes[0], sizes[sizes.len() - 1]);
    let x: Vec<f64> = (0..rows * ni)
        .map(|k| ((k * 7919) % 1000) as f64 / 500.0 - 1.0)
        .collect();
    let y: Vec<f64> = (0..rows * no)
        .map(|k| ((k * 104_729) % 1000) as f64 / 500.0 - 1.0)
        .collect();
    (x, y)
}

/// Minimum over 200 short chunks (about a millisecond, shorter than a scheduler time slice) of
/// the mean time of one call, in seconds: on a shared machine the figure least disturbed by
/// other jobs. Each chunk calls `f` `reps` times, with the call's index in the chunk.
pub fn min_time(reps: usize, mut f: impl FnMut(usize)) -> f64 {
    (0..200)
        .map(|_| {
            let t = Instant::now();
            for i in 0..reps {
                f(i);
            }
            t.elapsed().as_secs_f64() / reps as f64
        })
        .fold(f64::INFINITY, f64::min)
}
