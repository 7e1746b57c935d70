//! The physics baseline's fit ([`fit_physical`]): regularised linear least squares per joint
//! over gravity, friction, the once-per-turn error and the gear ripple, whose order is chosen
//! on held-out blocks.

use tg_kinematics::nalgebra::{DMatrix, DVector};
use tg_kinematics::Robot;

use super::config::GAIN_HOLDOUT_BLOCK;
use super::TrainConfig;
use crate::dataset::FreeMotionDataset;
use crate::direction::Direction;
use crate::error::CalibrationError;
use crate::models::{harmonic, PhysicalParams};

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
pub(super) fn fit_physical(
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
        } else if c <= FIRST_EXTENDED && c != 0 {
            // (A gravity torque that is zero everywhere is the arm's geometry, a joint with a
            // vertical axis, not a fault of the data: nothing to warn about.)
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
