//! Evaluation of a bias model on held-out free-motion data, in joint space and at the hand.

use serde::{Deserialize, Serialize};
use tg_kinematics::{Damping, Robot};

use crate::bias::BiasModel;
use crate::dataset::FreeMotionDataset;
use crate::error::CalibrationError;

/// A torque error expressed as a wrench error at the hand through
/// [`Robot::wrench_from_torques`] (the paper's eqs. 9-10): RMS over samples, hand frame.
///
/// Samples where the Jacobian is near singular (the damped inverse is in use) are left out of
/// the RMS and counted instead: there the wrench estimate is not valid (the paper excludes
/// singular configurations too) and a few of them would dominate the figure.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct WrenchError {
    /// RMS of the force norm |f|, N. (With no well-conditioned sample there is no
    /// `WrenchError`: [`Evaluation::residual_wrench`] is `None`.)
    pub force_rms: f64,
    /// RMS of the torque norm |tau|, N m.
    pub torque_rms: f64,
    /// RMS per axis `[fx, fy, fz, tx, ty, tz]` in the hand frame (N, N m).
    pub axis_rms: [f64; 6],
    /// Samples in the RMS.
    pub samples: usize,
    /// Samples left out because the Jacobian was near singular.
    pub near_singular_samples: usize,
}

/// How well a bias model removes the bias from free-motion data it was not trained on.
///
/// In free motion the whole sensed torque is bias, so `raw_rmse` (the RMS of tau_s) is the
/// error without calibration and `residual_rmse` (the RMS of tau_s - tau_bias) the error left
/// after it.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Evaluation {
    /// Model kind ([`BiasModel::kind_name`]).
    pub kind: String,
    /// Number of samples evaluated.
    pub samples: usize,
    /// Per-joint RMS of the raw sensed torque, N m.
    pub raw_rmse: Vec<f64>,
    /// Per-joint RMS of the calibrated residual tau_s - tau_bias, N m.
    pub residual_rmse: Vec<f64>,
    /// Per-joint mean of the calibrated residual (its systematic part), N m.
    pub residual_mean: Vec<f64>,
    /// Per-joint standard deviation of the calibrated residual, N m.
    pub residual_std: Vec<f64>,
    /// The raw torques as a hand wrench error (when a robot was given and at least one sample
    /// is well conditioned: an RMS over no sample would be NaN).
    pub raw_wrench: Option<WrenchError>,
    /// The calibrated residual as a hand wrench error (as `raw_wrench`, `None` without a robot
    /// or without a well-conditioned sample).
    pub residual_wrench: Option<WrenchError>,
    /// Per joint, the fraction of samples whose residual |tau_s - tau_bias| is at most the
    /// predicted standard deviation of [`BiasModel::predict_with_std`] (0.683 for a calibrated
    /// Gaussian sigma).
    #[serde(default)]
    pub coverage_1sigma: Vec<f64>,
    /// As `coverage_1sigma` for twice the predicted sigma (0.954 for a calibrated Gaussian).
    #[serde(default)]
    pub coverage_2sigma: Vec<f64>,
    /// Per hand-frame force axis `[fx, fy, fz]`, the fraction of well-conditioned samples whose
    /// residual force is within the sigma propagated from the joints' predicted sigmas
    /// (independent joints, [`Robot::wrench_from_torques_with_uncertainty`]); with a robot only.
    #[serde(default)]
    pub force_coverage_1sigma: Option<[f64; 3]>,
    /// As `force_coverage_1sigma` for twice the sigma.
    #[serde(default)]
    pub force_coverage_2sigma: Option<[f64; 3]>,
}

impl Evaluation {
    /// The per-joint raw and calibrated RMS, then the calibrated residual as a hand wrench
    /// error (when a robot was given), one newline-terminated line each: the summary that
    /// `tactile-grasp train` and the evaluation diagnostic print, written once so that they
    /// read alike.
    ///
    /// ```
    /// use tg_calibration::{evaluate, FreeMotionDataset, NoBias};
    /// let data = FreeMotionDataset::from_columns(1, vec![0.0, 1.0], vec![0.0, 0.1], vec![0.2, 0.2], vec![0.3, -0.3]).unwrap();
    /// let eval = evaluate(&NoBias::new(vec![0.0]), &data, None).unwrap();
    /// assert_eq!(
    ///     eval.rms_summary(),
    ///     "held-out RMS per joint [N m]:\n  joint 1: raw 0.3000 -> calibrated 0.3000\n"
    /// );
    /// ```
    pub fn rms_summary(&self) -> String {
        let mut out = String::from("held-out RMS per joint [N m]:\n");
        for (j, (raw, cal)) in self.raw_rmse.iter().zip(&self.residual_rmse).enumerate() {
            out += &format!("  joint {}: raw {raw:.4} -> calibrated {cal:.4}\n", j + 1);
        }
        if let Some(w) = &self.residual_wrench {
            out += &format!(
                "as a hand wrench error: force {:.3} N, torque {:.4} N m (RMS)\n",
                w.force_rms, w.torque_rms
            );
        }
        out
    }
}

/// Per-joint mean, std and RMS of tau_s - tau_bias (`predict = false`: of tau_s alone).
pub(crate) struct ResidualStats {
    pub(crate) mean: Vec<f64>,
    pub(crate) std: Vec<f64>,
    pub(crate) rms: Vec<f64>,
}

/// Residuals of `model` over `data`: one `predict` per sample, in order.
pub(crate) fn residuals(model: &dyn BiasModel, data: &FreeMotionDataset) -> Vec<f64> {
    let n = data.dof();
    let mut out = data.tau().to_vec();
    let mut bias = vec![0.0; n];
    let mut ws = model.workspace();
    for k in 0..data.len() {
        model.predict(data.q_row(k), data.qd_row(k), &mut ws, &mut bias);
        for j in 0..n {
            out[k * n + j] -= bias[j];
        }
    }
    out
}

pub(crate) fn stats(values: &[f64], dof: usize) -> ResidualStats {
    let len = (values.len() / dof).max(1) as f64;
    let mut mean = vec![0.0; dof];
    let mut sq = vec![0.0; dof];
    for row in values.chunks_exact(dof) {
        for j in 0..dof {
            mean[j] += row[j];
            sq[j] += row[j] * row[j];
        }
    }
    let mut std = vec![0.0; dof];
    let mut rms = vec![0.0; dof];
    for j in 0..dof {
        mean[j] /= len;
        rms[j] = (sq[j] / len).sqrt();
        // Two-pass variance: exact mean first, then squared deviations.
        std[j] = (values
            .chunks_exact(dof)
            .map(|r| (r[j] - mean[j]).powi(2))
            .sum::<f64>()
            / len)
            .sqrt();
    }
    ResidualStats { mean, std, rms }
}

/// Residuals and predicted sigmas of `model` over `data`: one `predict_with_std` per sample.
fn residuals_with_std(model: &dyn BiasModel, data: &FreeMotionDataset) -> (Vec<f64>, Vec<f64>) {
    let n = data.dof();
    let mut out = data.tau().to_vec();
    let mut sigma = vec![0.0; data.len() * n];
    let mut bias = vec![0.0; n];
    let mut ws = model.workspace();
    for k in 0..data.len() {
        model.predict_with_std(
            data.q_row(k),
            data.qd_row(k),
            &mut ws,
            &mut bias,
            &mut sigma[k * n..(k + 1) * n],
        );
        for j in 0..n {
            out[k * n + j] -= bias[j];
        }
    }
    (out, sigma)
}

/// Per-column fraction of `|residual| <= k sigma`, for k = 1 and 2.
fn coverage(residual: &[f64], sigma: &[f64], dim: usize) -> (Vec<f64>, Vec<f64>) {
    let (mut c1, mut c2) = (vec![0.0; dim], vec![0.0; dim]);
    let rows = residual.len() / dim;
    for (r, s) in residual.chunks_exact(dim).zip(sigma.chunks_exact(dim)) {
        for j in 0..dim {
            let e = r[j].abs();
            c1[j] += f64::from(u8::from(e <= s[j]));
            c2[j] += f64::from(u8::from(e <= 2.0 * s[j]));
        }
    }
    let len = rows.max(1) as f64;
    (
        c1.iter().map(|c| c / len).collect(),
        c2.iter().map(|c| c / len).collect(),
    )
}

/// Hand-force coverage: the residual torques as a hand force against the force sigma propagated
/// from the joint sigmas, over the well-conditioned samples.
fn force_coverage(
    robot: &Robot,
    data: &FreeMotionDataset,
    residual: &[f64],
    sigma: &[f64],
) -> Result<([f64; 3], [f64; 3]), CalibrationError> {
    let n = data.dof();
    let mut ws = robot.workspace();
    let damping = Damping::default();
    let (mut f_res, mut f_sig) = (Vec::new(), Vec::new());
    for k in 0..data.len() {
        let rows = k * n..(k + 1) * n;
        let solve = robot.wrench_from_torques_with_uncertainty(
            data.q_row(k),
            &residual[rows.clone()],
            &sigma[rows],
            &damping,
            &mut ws,
        )?;
        let (est, std) = (solve.estimate, solve.std_hand);
        if est.conditioning.near_singular {
            continue;
        }
        f_res.extend_from_slice(&[est.hand[0], est.hand[1], est.hand[2]]);
        f_sig.extend_from_slice(&[std[0], std[1], std[2]]);
    }
    let (c1, c2) = coverage(&f_res, &f_sig, 3);
    Ok(([c1[0], c1[1], c1[2]], [c2[0], c2[1], c2[2]]))
}

/// The hand wrench error of `torques` over the well-conditioned samples of `data`; `None` when
/// there is none (every sample near a singular configuration), rather than an RMS of 0 / 0.
fn wrench_error(
    robot: &Robot,
    data: &FreeMotionDataset,
    torques: &[f64],
) -> Result<Option<WrenchError>, CalibrationError> {
    let n = data.dof();
    let mut ws = robot.workspace();
    let damping = Damping::default();
    let mut axis_sq = [0.0; 6];
    let (mut f_sq, mut t_sq) = (0.0, 0.0);
    let mut near = 0;
    for k in 0..data.len() {
        let est = robot.wrench_from_torques(
            data.q_row(k),
            &torques[k * n..(k + 1) * n],
            &damping,
            &mut ws,
        )?;
        if est.conditioning.near_singular {
            near += 1;
            continue;
        }
        let h = est.hand;
        for a in 0..6 {
            axis_sq[a] += h[a] * h[a];
        }
        f_sq += h[0] * h[0] + h[1] * h[1] + h[2] * h[2];
        t_sq += h[3] * h[3] + h[4] * h[4] + h[5] * h[5];
    }
    let used = data.len() - near;
    if used == 0 {
        return Ok(None);
    }
    let len = used as f64;
    Ok(Some(WrenchError {
        force_rms: (f_sq / len).sqrt(),
        torque_rms: (t_sq / len).sqrt(),
        axis_rms: axis_sq.map(|s| (s / len).sqrt()),
        samples: used,
        near_singular_samples: near,
    }))
}

/// Evaluates `model` on held-out free-motion `data`: per-joint RMS of the raw and calibrated
/// torques and, with a `robot`, both as hand wrench errors over the well-conditioned samples
/// ([`Damping::default`] decides which are near singular), and how often the sigma of
/// [`BiasModel::predict_with_std`] covers the residual, per joint and (with a robot) per hand
/// force axis.
///
/// ```
/// use tg_calibration::{evaluate, FreeMotionDataset, NoBias};
/// let data = FreeMotionDataset::from_columns(1, vec![0.0, 1.0], vec![0.0, 0.1], vec![0.2, 0.2], vec![0.3, -0.3]).unwrap();
/// let eval = evaluate(&NoBias::new(vec![0.0]), &data, None).unwrap();
/// assert!((eval.raw_rmse[0] - 0.3).abs() < 1e-12);
/// assert_eq!(eval.residual_rmse, eval.raw_rmse);
/// ```
///
/// # Errors
/// [`CalibrationError::RobotMismatch`] when the model, data and robot disagree on the number of
/// joints; [`CalibrationError::NotEnoughData`] for an empty data set.
pub fn evaluate(
    model: &dyn BiasModel,
    data: &FreeMotionDataset,
    robot: Option<&Robot>,
) -> Result<Evaluation, CalibrationError> {
    let n = data.dof();
    if model.dof() != n {
        return Err(CalibrationError::RobotMismatch {
            message: format!(
                "the {} model has {} joints, the data {n}",
                model.kind_name(),
                model.dof()
            ),
        });
    }
    if let Some(r) = robot {
        if r.dof() != n {
            return Err(CalibrationError::RobotMismatch {
                message: format!("robot '{}' has {} joints, the data {n}", r.name(), r.dof()),
            });
        }
    }
    if data.is_empty() {
        return Err(CalibrationError::NotEnoughData {
            what: "evaluation",
            needed: 1,
            actual: 0,
        });
    }
    // predict_with_std gives the same tau_bias as predict, so one pass serves both.
    let (residual, sigma) = residuals_with_std(model, data);
    let raw = stats(data.tau(), n);
    let res = stats(&residual, n);
    let (coverage_1sigma, coverage_2sigma) = coverage(&residual, &sigma, n);
    let (raw_wrench, residual_wrench, force_cov) = match robot {
        Some(r) => {
            let residual_wrench = wrench_error(r, data, &residual)?;
            // Coverage over no well-conditioned sample would read 0 %: none instead.
            let cov = match residual_wrench {
                Some(_) => Some(force_coverage(r, data, &residual, &sigma)?),
                None => None,
            };
            (wrench_error(r, data, data.tau())?, residual_wrench, cov)
        }
        None => (None, None, None),
    };
    let evaluation = Evaluation {
        kind: model.kind_name().to_string(),
        samples: data.len(),
        raw_rmse: raw.rms,
        residual_rmse: res.rms,
        residual_mean: res.mean,
        residual_std: res.std,
        raw_wrench,
        residual_wrench,
        coverage_1sigma,
        coverage_2sigma,
        force_coverage_1sigma: force_cov.map(|c| c.0),
        force_coverage_2sigma: force_cov.map(|c| c.1),
    };
    evaluation.check_finite()?;
    Ok(evaluation)
}

impl Evaluation {
    /// [`CalibrationError::NonFiniteResult`] for the first figure that is NaN or infinite:
    /// [`evaluate`] returns no such evaluation, so no summary prints one.
    fn check_finite(&self) -> Result<(), CalibrationError> {
        let joints = [
            ("raw RMS", &self.raw_rmse),
            ("calibrated RMS", &self.residual_rmse),
            ("residual mean", &self.residual_mean),
            ("residual std", &self.residual_std),
            ("1-sigma coverage", &self.coverage_1sigma),
            ("2-sigma coverage", &self.coverage_2sigma),
        ];
        for (what, values) in joints {
            if let Some(j) = values.iter().position(|v| !v.is_finite()) {
                return Err(CalibrationError::NonFiniteResult {
                    what: format!("the evaluation's {what} of joint {}", j + 1),
                    value: values[j],
                    cause: format!("the {} model predicts a non-finite torque", self.kind),
                });
            }
        }
        for (what, w) in [
            ("raw", &self.raw_wrench),
            ("calibrated", &self.residual_wrench),
        ] {
            let Some(w) = w else { continue };
            if let Some(v) = [w.force_rms, w.torque_rms]
                .into_iter()
                .chain(w.axis_rms)
                .find(|v| !v.is_finite())
            {
                return Err(CalibrationError::NonFiniteResult {
                    what: format!("the evaluation's {what} hand wrench error"),
                    value: v,
                    cause: "the hand wrench of a well-conditioned sample is not finite".into(),
                });
            }
        }
        Ok(())
    }
}
