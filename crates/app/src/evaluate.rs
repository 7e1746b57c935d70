//! A bias model on a free-motion log (`tactile-grasp evaluate`, Python `tactile_grasp.evaluate`):
//! per-joint torque RMS and nMSE, the hand wrench the residual reads as in free motion, and how
//! often the model's sigma covers the residual; written as `evaluation.json`.
//!
//! In free motion nothing touches the arm, so every newton the estimator reports at the hand is
//! error. The torque the sensors should read is predicted by [`predict_torques`]: the bias
//! model's output at (q, q̇), which for the physics baseline already holds the URDF gravity
//! (scaled per joint) and the friction, plus the rigid-body inertial torque M(q) q̈ of the robot
//! that training took out of the data ([`FreeMotionDataset::without_inertia`]: q̈ from the log
//! when it has one, else a difference of q̇; [`Inertia`]). The residual r = τ − τ̂ is scored per joint and as
//! the damped least-squares wrench F = (J Jᵀ + λ² I)⁻¹ J r at the hand (the paper's eqs. 9-10,
//! with a constant λ, the data README's 1e-3 by default, over every sample: no sample is left out
//! near a singularity, so that figures compare with the published ones). That per-sample wrench is
//! what the published figures measure; the controller reads it through the estimator's
//! first-order low-pass (`estimator.low_pass_hz`, 20 Hz by default), which the report scores too
//! ([`LogEvaluation::hand_force_low_passed_rms_n`]): on a real arm's sensors the content above the
//! cutoff is noise and vibration that no model of (q, q̇, q̈) predicts.

use std::path::Path;

use serde::{Deserialize, Serialize};
use tg_calibration::{
    AnyBiasModel, BiasModel, Direction, FreeMotionDataset, ModelBasedBias, PhysicalParams,
};
use tg_kinematics::{Damping, Robot};

use crate::error::PipelineError;

/// The damping λ of the hand wrench (J Jᵀ + λ² I)⁻¹ J r by default: the data README's 1e-3.
pub const DEFAULT_DAMPING: f64 = 1e-3;

/// The name of the report file in the output folder.
pub const EVALUATION_FILE: &str = "evaluation.json";

/// How [`evaluate_log`] scores.
#[derive(Clone, Debug, PartialEq)]
pub struct EvaluateConfig {
    /// λ of the damped least-squares hand wrench (constant, not the estimator's adaptive one).
    pub damping: f64,
    /// The robot's motion torque added to the model's output ([`Inertia`]).
    pub inertia: Inertia,
    /// What the data are, for the report (a path, "last 20 % of ...").
    pub data_label: String,
    /// Cutoff of the first-order low-pass of the low-passed hand wrench, Hz (0: none): by
    /// default the estimator's own ([`tg_controller::EstimatorParams::low_pass_hz`]).
    pub low_pass_hz: f64,
}

impl Default for EvaluateConfig {
    fn default() -> Self {
        EvaluateConfig {
            damping: DEFAULT_DAMPING,
            inertia: Inertia::Mass,
            data_label: String::new(),
            low_pass_hz: default_low_pass_hz(),
        }
    }
}

/// The estimator's default low-pass cutoff, Hz: what the controller reads the hand wrench through.
pub fn default_low_pass_hz() -> f64 {
    tg_controller::ControllerParams::default()
        .estimator
        .low_pass_hz
}

/// The robot's motion torque that [`predict_torques`] adds to a bias model's output.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Inertia {
    /// M(q) q̈, exactly what training takes out of the data
    /// ([`FreeMotionDataset::without_inertia`], `TrainConfig::remove_inertia`, the default): the
    /// Coriolis and centrifugal torque C(q, q̇) q̇ stays in the bias the models learn, so it is
    /// not added again. For trained models.
    #[default]
    Mass,
    /// M(q) q̈ + C(q, q̇) q̇ = RNEA(q, q̇, q̈) − g(q): with the URDF's gravity, the whole
    /// rigid-body prediction. For the robot alone ([`urdf_only_model`]), as the data README's
    /// URDF lines are computed.
    RigidBody,
    /// Nothing: the model's output alone (a model trained on the whole torque,
    /// `remove_inertia = false`).
    None,
}

impl Inertia {
    /// `mass`, `rigid-body` or `none`.
    pub fn name(self) -> &'static str {
        match self {
            Inertia::Mass => "mass",
            Inertia::RigidBody => "rigid-body",
            Inertia::None => "none",
        }
    }
}

/// The torques [`predict_torques`] predicts for every sample of a log.
#[derive(Clone, Debug, PartialEq)]
pub struct PredictedTorques {
    /// τ̂, row-major `[len, dof]`, N m.
    pub tau: Vec<f64>,
    /// The model's sigma of τ̂ ([`BiasModel::predict_with_std`]), row-major, N m.
    pub sigma: Vec<f64>,
    /// Where the inertial part came from, in words (for the report).
    pub inertia: String,
}

/// The torque a model predicts the sensors read on each sample of `data`, through
/// [`AnyBiasModel::predict_torques_with_std`] (the one prediction in motion): the motion-aware
/// kinds ([`tg_calibration::BiasKind::is_motion_aware`]) model the whole torque themselves; a
/// quasi-static kind predicts its bias at (q, q̇) plus the robot's motion torque of `inertia`:
/// with [`Inertia::Mass`] M(q) q̈ (what training takes out), with [`Inertia::RigidBody`]
/// RNEA(q, q̇, q̈) − g(q), with [`Inertia::None`] nothing. q̈ is the log's own when it has one,
/// else [`tg_calibration::estimate_qdd`] over ±40 ms.
///
/// # Errors
/// [`PipelineError::Calibration`] when the model, the data and the robot disagree on the joints,
/// the stamps are out of order or the dynamics fail.
pub fn predict_torques(
    model: &AnyBiasModel,
    data: &FreeMotionDataset,
    robot: &Robot,
    inertia: Inertia,
) -> Result<PredictedTorques, PipelineError> {
    let n = data.dof();
    check_joints(model, data, robot)?;
    let qdd_source = if data.qdd().is_some() {
        "qdd of the data set (logged, or estimated by the log's reader)"
    } else {
        "qdd by a least-squares slope of qd over 40 ms"
    };
    let data = tg_calibration::with_qdd_or_estimated(data)?;
    let qdd = data.qdd().unwrap_or_default();
    let motion_aware = model.kind().is_motion_aware();
    let inertia_words = if motion_aware {
        format!(
            "the {} model's own (it models the torque of motion), {qdd_source}",
            model.kind().name()
        )
    } else {
        match inertia {
            Inertia::Mass => format!("M(q) qdd of the robot, {qdd_source}"),
            Inertia::RigidBody => format!("M(q) qdd + C(q, qd) qd of the robot, {qdd_source}"),
            Inertia::None => "none (the model's output alone)".into(),
        }
    };
    let mut tau = vec![0.0; data.len() * n];
    let mut sigma = vec![0.0; data.len() * n];
    let mut ws = model.workspace();
    let mut kin = robot.workspace();
    let (mut rnea, mut g) = (vec![0.0; n], vec![0.0; n]);
    for k in 0..data.len() {
        let rows = k * n..(k + 1) * n;
        let (q, qd, a) = (data.q_row(k), data.qd_row(k), &qdd[rows.clone()]);
        let mass = (!motion_aware && inertia == Inertia::Mass).then_some((robot, &mut kin));
        model.predict_torques_with_std(
            q,
            qd,
            a,
            &mut ws,
            mass,
            &mut tau[rows.clone()],
            &mut sigma[rows.clone()],
        );
        if !motion_aware && inertia == Inertia::RigidBody {
            robot.inverse_dynamics(q, qd, a, &mut kin, &mut rnea)?;
            robot.gravity_torques(q, &mut kin, &mut g)?;
            for ((t, r), g) in tau[rows].iter_mut().zip(&rnea).zip(&g) {
                *t += r - g;
            }
        }
    }
    if let Some(k) = tau.iter().position(|v| !v.is_finite()) {
        return Err(PipelineError::Invalid(format!(
            "the predicted torque of sample {} joint {} is not finite (the robot's dynamics \
             failed there)",
            k / n,
            k % n + 1
        )));
    }
    Ok(PredictedTorques {
        tau,
        sigma,
        inertia: inertia_words,
    })
}

/// The model, data and robot have one joint count.
fn check_joints(
    model: &AnyBiasModel,
    data: &FreeMotionDataset,
    robot: &Robot,
) -> Result<(), PipelineError> {
    let n = data.dof();
    let mismatch = |message: String| {
        PipelineError::Calibration(tg_calibration::CalibrationError::RobotMismatch { message })
    };
    if model.dof() != n {
        return Err(mismatch(format!(
            "the {} model has {} joints, the log {n}",
            model.kind().name(),
            model.dof()
        )));
    }
    if robot.dof() != n {
        return Err(mismatch(format!(
            "robot '{}' ({} -> {}) has {} joints, the log {n}",
            robot.name(),
            robot.base_link(),
            robot.tip_link(),
            robot.dof()
        )));
    }
    Ok(())
}

/// The evaluation of a model on a log: `evaluation.json`.
///
/// The first keys are the contract; the rest say what was scored and how.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct LogEvaluation {
    /// Per joint, the RMS of τ − τ̂, N m.
    pub torque_rms_nm: Vec<f64>,
    /// Per joint, mean((τ − τ̂)²) / var(τ): 0 is perfect, 1 as good as the log's mean torque.
    pub nmse: Vec<f64>,
    /// RMS over the samples of |f| of the hand wrench (J Jᵀ + λ² I)⁻¹ J (τ − τ̂), N.
    pub hand_force_rms_n: f64,
    /// The same for the wrench's moment about the tip link's origin, N m.
    pub hand_torque_rms_nm: f64,
    /// RMS over the samples of |f| of the hand wrench after the estimator's first-order
    /// low-pass at [`low_pass_hz`](Self::low_pass_hz) on the log's stamps, started from the
    /// first sample as the estimator starts: the force the controller reads in free motion, N.
    pub hand_force_low_passed_rms_n: f64,
    /// The same for the moment, N m.
    pub hand_torque_low_passed_rms_nm: f64,
    /// The low-pass's cutoff, Hz (0: none, the low-passed figures equal the per-sample ones).
    pub low_pass_hz: f64,
    /// Fraction of all joints' samples with |τ − τ̂| ≤ σ (0.683 for a calibrated Gaussian σ).
    pub coverage_1sigma: f64,
    /// The same for 2σ (0.954).
    pub coverage_2sigma: f64,
    /// λ of the hand wrench.
    pub damping: f64,
    /// Samples scored.
    pub samples: usize,
    /// The model's kind (`model-based`, `residual-mlp`, ...; `urdf` for the robot alone).
    pub model_kind: String,
    /// The robot's name.
    pub robot: String,
    /// The link the hand wrench is expressed at.
    pub tip_link: String,
    /// The chain's base link.
    pub base_link: String,
    /// The log's joint names (`joint1..` when it has none).
    pub joint_names: Vec<String>,
    /// Per joint, the mean of τ − τ̂ (its constant part), N m.
    pub torque_mean_nm: Vec<f64>,
    /// Per joint, the RMS of the measured τ, N m.
    pub measured_rms_nm: Vec<f64>,
    /// Per joint, the 1σ coverage.
    pub coverage_1sigma_per_joint: Vec<f64>,
    /// Per joint, the 2σ coverage.
    pub coverage_2sigma_per_joint: Vec<f64>,
    /// The inertial torque added to the model's output.
    pub inertia: String,
    /// What was scored (the log, and the part of it).
    pub data: String,
    /// Last minus first stamp of the samples scored, s.
    pub duration_s: f64,
}

impl LogEvaluation {
    /// The figures as lines for a terminal.
    pub fn summary(&self) -> String {
        let joints = |v: &[f64], digits: usize| -> String {
            v.iter()
                .map(|x| format!("{x:.digits$}"))
                .collect::<Vec<_>>()
                .join(" ")
        };
        let mut out = format!(
            "{} on {} ({} samples, {:.1} s), robot {} at {}\n",
            self.model_kind, self.data, self.samples, self.duration_s, self.robot, self.tip_link
        );
        out += &format!(
            "  torque RMS per joint [N m]: {}\n",
            joints(&self.torque_rms_nm, 3)
        );
        out += &format!("  nMSE per joint:             {}\n", joints(&self.nmse, 4));
        out += &format!(
            "  hand wrench in free motion (lambda = {:e}): force {:.2} N, torque {:.3} N m (RMS)\n",
            self.damping, self.hand_force_rms_n, self.hand_torque_rms_nm
        );
        out += &format!(
            "  through the estimator's {} Hz low-pass:           force {:.2} N, torque {:.3} N m (RMS)\n",
            self.low_pass_hz, self.hand_force_low_passed_rms_n, self.hand_torque_low_passed_rms_nm
        );
        out += &format!(
            "  sigma coverage: {:.1} % at 1 sigma, {:.1} % at 2 sigma\n",
            100.0 * self.coverage_1sigma,
            100.0 * self.coverage_2sigma
        );
        out += &format!("  inertia added: {}\n", self.inertia);
        out
    }
}

/// The robot alone as a model: the URDF's gravity (scale 1), no offset, no friction, sigma 0.
/// With [`Inertia::RigidBody`] it is the URDF's rigid-body prediction RNEA(q, q̇, q̈).
///
/// # Errors
/// [`PipelineError::Calibration`] if the robot has no joint.
pub fn urdf_only_model(robot: &Robot) -> Result<AnyBiasModel, PipelineError> {
    let n = robot.dof();
    Ok(ModelBasedBias::new(
        robot,
        PhysicalParams::nominal(n),
        Direction::default(),
        vec![0.0; n],
    )?
    .into())
}

/// Scores `model` on `data` with `robot` (see the module's documentation).
///
/// # Errors
/// [`PipelineError::Invalid`] for an empty log or a damping that is not a finite number ≥ 0;
/// the errors of [`predict_torques`] and of the robot's wrench solve;
/// [`PipelineError::Invalid`] for a figure that comes out NaN or infinite.
pub fn evaluate_log(
    model: &AnyBiasModel,
    model_kind: &str,
    data: &FreeMotionDataset,
    robot: &Robot,
    cfg: &EvaluateConfig,
) -> Result<LogEvaluation, PipelineError> {
    if data.is_empty() {
        return Err(PipelineError::Invalid(
            "the log has no sample to score".into(),
        ));
    }
    if !(cfg.low_pass_hz.is_finite() && cfg.low_pass_hz >= 0.0) {
        return Err(PipelineError::Invalid(format!(
            "low-pass cutoff {} Hz is not a finite number >= 0",
            cfg.low_pass_hz
        )));
    }
    if !(cfg.damping.is_finite() && cfg.damping >= 0.0) {
        return Err(PipelineError::Invalid(format!(
            "damping {} is not a finite number >= 0",
            cfg.damping
        )));
    }
    let n = data.dof();
    let len = data.len();
    let predicted = predict_torques(model, data, robot, cfg.inertia)?;
    let residual: Vec<f64> = data
        .tau()
        .iter()
        .zip(&predicted.tau)
        .map(|(a, b)| a - b)
        .collect();
    let per_joint = |f: &dyn Fn(usize, usize) -> f64| -> Vec<f64> {
        (0..n)
            .map(|j| (0..len).map(|k| f(k, j)).sum::<f64>() / len as f64)
            .collect()
    };
    let mse = per_joint(&|k, j| residual[k * n + j].powi(2));
    let mean = per_joint(&|k, j| residual[k * n + j]);
    let tau_mean = per_joint(&|k, j| data.tau()[k * n + j]);
    let var = per_joint(&|k, j| (data.tau()[k * n + j] - tau_mean[j]).powi(2));
    let measured = per_joint(&|k, j| data.tau()[k * n + j].powi(2));
    let cov1 = per_joint(&|k, j| {
        f64::from(u8::from(
            residual[k * n + j].abs() <= predicted.sigma[k * n + j],
        ))
    });
    let cov2 = per_joint(&|k, j| {
        f64::from(u8::from(
            residual[k * n + j].abs() <= 2.0 * predicted.sigma[k * n + j],
        ))
    });
    // A constant lambda: the adaptive rule's threshold at infinity applies max_damping always.
    let damping = Damping {
        manipulability_threshold: f64::INFINITY,
        max_damping: cfg.damping * cfg.damping,
    };
    let mut ws = robot.workspace();
    let (mut f_sq, mut m_sq) = (0.0, 0.0);
    let (mut lf_sq, mut lm_sq) = (0.0, 0.0);
    let mut low_passed = None;
    for k in 0..len {
        let w = robot.wrench_from_torques(
            data.q_row(k),
            &residual[k * n..(k + 1) * n],
            &damping,
            &mut ws,
        )?;
        let h = w.hand;
        f_sq += h[0] * h[0] + h[1] * h[1] + h[2] * h[2];
        m_sq += h[3] * h[3] + h[4] * h[4] + h[5] * h[5];
        let y = match low_passed {
            None => h,
            Some(y) => {
                let dt = data.t()[k] - data.t()[k - 1];
                y + (h - y) * tg_controller::low_pass_gain(cfg.low_pass_hz, dt)
            }
        };
        low_passed = Some(y);
        lf_sq += y.fixed_rows::<3>(0).norm_squared();
        lm_sq += y.fixed_rows::<3>(3).norm_squared();
    }
    let mean_all = |v: &[f64]| v.iter().sum::<f64>() / n as f64;
    let evaluation = LogEvaluation {
        torque_rms_nm: mse.iter().map(|m| m.sqrt()).collect(),
        nmse: mse
            .iter()
            .zip(&var)
            .map(|(m, v)| if *v > 0.0 { m / v } else { f64::INFINITY })
            .collect(),
        hand_force_rms_n: (f_sq / len as f64).sqrt(),
        hand_torque_rms_nm: (m_sq / len as f64).sqrt(),
        hand_force_low_passed_rms_n: (lf_sq / len as f64).sqrt(),
        hand_torque_low_passed_rms_nm: (lm_sq / len as f64).sqrt(),
        low_pass_hz: cfg.low_pass_hz,
        coverage_1sigma: mean_all(&cov1),
        coverage_2sigma: mean_all(&cov2),
        damping: cfg.damping,
        samples: len,
        model_kind: model_kind.to_string(),
        robot: robot.name().to_string(),
        tip_link: robot.tip_link().to_string(),
        base_link: robot.base_link().to_string(),
        joint_names: match data.joint_names() {
            Some(names) => names.to_vec(),
            None => (1..=n).map(|j| format!("joint{j}")).collect(),
        },
        torque_mean_nm: mean,
        measured_rms_nm: measured.iter().map(|m| m.sqrt()).collect(),
        coverage_1sigma_per_joint: cov1,
        coverage_2sigma_per_joint: cov2,
        inertia: predicted.inertia,
        data: cfg.data_label.clone(),
        duration_s: data.t()[len - 1] - data.t()[0],
    };
    check_finite(&evaluation)?;
    Ok(evaluation)
}

/// No figure of the report is NaN or infinite (a joint whose torque never varies has no nMSE:
/// that is said by name).
fn check_finite(e: &LogEvaluation) -> Result<(), PipelineError> {
    for (what, values) in [
        ("torque RMS", &e.torque_rms_nm),
        ("nMSE", &e.nmse),
        ("residual mean", &e.torque_mean_nm),
    ] {
        if let Some(j) = values.iter().position(|v| !v.is_finite()) {
            let why = if what == "nMSE" {
                " (the joint's torque is constant over the log: nothing to normalise by)"
            } else {
                " (the model predicts a non-finite torque)"
            };
            return Err(PipelineError::Invalid(format!(
                "the evaluation's {what} of joint {} ({}) is {}{why}",
                j + 1,
                e.joint_names[j],
                values[j]
            )));
        }
    }
    for (what, v) in [
        ("hand force RMS", e.hand_force_rms_n),
        ("hand torque RMS", e.hand_torque_rms_nm),
        ("low-passed hand force RMS", e.hand_force_low_passed_rms_n),
        (
            "low-passed hand torque RMS",
            e.hand_torque_low_passed_rms_nm,
        ),
    ] {
        if !v.is_finite() {
            return Err(PipelineError::Invalid(format!(
                "the evaluation's {what} is {v}"
            )));
        }
    }
    Ok(())
}

/// Writes `evaluation` as `dir/evaluation.json` (creating `dir`), returning the file's path.
///
/// # Errors
/// [`PipelineError::Io`] naming the folder or the file.
pub fn write_evaluation(
    dir: &Path,
    evaluation: &LogEvaluation,
) -> Result<std::path::PathBuf, PipelineError> {
    std::fs::create_dir_all(dir).map_err(|source| PipelineError::Io {
        action: "create the folder",
        path: dir.to_path_buf(),
        source,
    })?;
    let path = dir.join(EVALUATION_FILE);
    let text = serde_json::to_string_pretty(evaluation)
        .map_err(|e| PipelineError::Invalid(format!("evaluation.json: {e}")))?;
    crate::output::write_file(&path, text + "\n")?;
    Ok(path)
}
