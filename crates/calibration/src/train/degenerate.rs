//! What training data must hold before a fit means anything ([`check_trainable`]), and the
//! check that no figure of the report is NaN or infinite ([`check_report_finite`]).
//!
//! A least-squares fit or a network "succeeds" on data that determine nothing: constant samples
//! give a model that repeats them and a held-out error of 0.000 N m on a validation set that is
//! the same samples again. Such data are refused when nothing at all can be learned, and warned
//! about, naming the joints, when only part of the model is undetermined.

use std::collections::HashSet;

use super::TrainReport;
use crate::dataset::FreeMotionDataset;
use crate::error::CalibrationError;

/// A joint whose angle spans at most this (rad) and whose velocity spans at most
/// [`STILL_QD`] over the whole set does not move: 1e-6 rad is far below any encoder's
/// resolution (the Mico's is about 1e-4 rad), so data at or below it are a constant written
/// out, not a motion.
const STILL_Q: f64 = 1e-6;
/// See [`STILL_Q`], rad/s.
const STILL_QD: f64 = 1e-6;

/// The fewest distinct (q, q̇) samples a training set needs: the seven regressors of a joint's
/// physics baseline (gravity, offset, Coulomb, viscous, asymmetry and the once-per-turn pair).
/// With fewer, even that least-squares fit is undetermined on every joint, and a network can
/// only memorise the points.
pub(crate) const MIN_DISTINCT_SAMPLES: usize = 7;

/// A validation set whose rows repeat training rows at least this often scores the training
/// data again, not held-out data (a log written twice, a recording concatenated with itself).
const REPEATED_VALIDATION_WARN: f64 = 0.5;

/// The bit pattern of one sample's inputs (and, with `tau`, its targets): exact duplicates only.
fn row_key(set: &FreeMotionDataset, k: usize, with_tau: bool) -> Vec<u64> {
    let mut key: Vec<u64> = set
        .q_row(k)
        .iter()
        .chain(set.qd_row(k))
        .map(|v| v.to_bits())
        .collect();
    if with_tau {
        key.extend(set.tau_row(k).iter().map(|v| v.to_bits()));
    }
    key
}

/// The joint's name for a message: "joint 3 (m1n6s200_joint_3)" or "joint 3".
fn joint_label(set: &FreeMotionDataset, j: usize) -> String {
    match set.joint_names().and_then(|n| n.get(j)) {
        Some(name) => format!("joint {} ({name})", j + 1),
        None => format!("joint {}", j + 1),
    }
}

/// The span (max - min) of column `j` of a row-major `[len, n]` buffer.
fn span(buf: &[f64], n: usize, j: usize) -> f64 {
    let (lo, hi) = buf
        .chunks_exact(n)
        .map(|r| r[j])
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), v| {
            (lo.min(v), hi.max(v))
        });
    hi - lo
}

/// Refuses training data from which nothing can be learned and warns about what is only
/// partly determined.
///
/// Refused ([`CalibrationError::Untrainable`]): time stamps that do not increase, in either
/// set ([`FreeMotionDataset::check_time_order`]); no joint moving at all in the training set;
/// fewer than [`MIN_DISTINCT_SAMPLES`] distinct (q, q̇) training samples. Warned (pushed to
/// `warnings`): each joint that does not move (its friction and direction terms are not
/// determined, and the model is extrapolated as soon as it moves), and a validation set whose
/// rows mostly repeat training rows.
pub(super) fn check_trainable(
    train: &FreeMotionDataset,
    val: &FreeMotionDataset,
    warnings: &mut Vec<String>,
) -> Result<(), CalibrationError> {
    train.check_time_order("training set")?;
    val.check_time_order("validation set")?;
    let n = train.dof();
    let still: Vec<usize> = (0..n)
        .filter(|&j| span(train.q(), n, j) <= STILL_Q && span(train.qd(), n, j) <= STILL_QD)
        .collect();
    if still.len() == n {
        return Err(CalibrationError::Untrainable {
            set: "training set",
            message: format!(
                "no joint moves in its {} samples (every joint's q spans at most {STILL_Q} rad \
                 and its qd at most {STILL_QD} rad/s): record free motion that moves the joints \
                 in both directions and at several speeds",
                train.len()
            ),
        });
    }
    let distinct: HashSet<Vec<u64>> = (0..train.len()).map(|k| row_key(train, k, false)).collect();
    if distinct.len() < MIN_DISTINCT_SAMPLES {
        return Err(CalibrationError::Untrainable {
            set: "training set",
            message: format!(
                "it has {} distinct (q, qd) samples among {}, at least {MIN_DISTINCT_SAMPLES} \
                 are needed to determine a joint's baseline (gravity, offset, friction, \
                 once-per-turn error)",
                distinct.len(),
                train.len()
            ),
        });
    }
    for &j in &still {
        warnings.push(format!(
            "{} does not move in the training data (q spans at most {STILL_Q} rad, qd at most \
             {STILL_QD} rad/s): its friction and direction terms are not determined and its \
             model is extrapolated as soon as it moves",
            joint_label(train, j)
        ));
    }
    let seen: HashSet<Vec<u64>> = (0..train.len()).map(|k| row_key(train, k, true)).collect();
    let repeated = (0..val.len())
        .filter(|&k| seen.contains(&row_key(val, k, true)))
        .count();
    let fraction = repeated as f64 / val.len().max(1) as f64;
    if fraction >= REPEATED_VALIDATION_WARN {
        warnings.push(format!(
            "{repeated} of the {} validation samples ({:.0} %) repeat training samples exactly: \
             the held-out error scores the training data again, not unseen data (is the log \
             duplicated?)",
            val.len(),
            100.0 * fraction
        ));
    }
    Ok(())
}

/// [`CalibrationError::NonFiniteResult`] for the first figure of `report` that is NaN or
/// infinite: such a figure must never be printed or returned as a result.
pub(super) fn check_report_finite(report: &TrainReport) -> Result<(), CalibrationError> {
    let fail = |what: String, value: f64| {
        Err(CalibrationError::NonFiniteResult {
            what,
            value,
            cause: format!(
                "the {} training produced a non-finite figure from finite data; \
                 the data or the settings make the fit ill-posed",
                report.kind.name()
            ),
        })
    };
    for (what, value) in [
        ("train_seconds", report.train_seconds),
        ("total_seconds", report.total_seconds),
        ("samples_per_second", report.samples_per_second),
    ] {
        if !value.is_finite() {
            return fail(what.to_string(), value);
        }
    }
    let per_joint = [
        ("validation RMSE", &report.val_rmse),
        ("residual std", &report.residual_std),
    ];
    for (what, values) in per_joint
        .into_iter()
        .chain(report.residual_gain.as_ref().map(|g| ("residual gain", g)))
    {
        if let Some(j) = values.iter().position(|v| !v.is_finite()) {
            return fail(format!("the {what} of joint {}", j + 1), values[j]);
        }
    }
    for e in &report.history {
        for (what, value) in [
            ("training loss", e.train_loss),
            ("validation MSE", e.val_mse),
        ] {
            if !value.is_finite() {
                return fail(format!("the {what} of epoch {}", e.epoch), value);
            }
        }
        if let Some(j) = e.val_rmse.iter().position(|v| !v.is_finite()) {
            return fail(
                format!(
                    "the validation RMSE of joint {} at epoch {}",
                    j + 1,
                    e.epoch
                ),
                e.val_rmse[j],
            );
        }
    }
    Ok(())
}
