//! The real-data benchmark (`tactile-grasp bench-real`): every bias kind trained and scored on
//! held-out data of two real arms' free-motion logs, beside the published anchors
//! ([`anchors::ANCHORS`]), with a learning curve (error against seconds of training data: how
//! much free motion a new arm needs); `bench_real.json`, a table and (feature `plots`) SVG
//! figures.
//!
//! - Franka Emika Panda (Gaz et al. 2019, read by [`tg_logs::franka_gaz2019`]): trained on the
//!   first 80 % of the log's time, scored on the last 20 % (t ≥ 16.8 s: the split of the
//!   published figures, [`HoldoutPlacement::Last`]), with the Panda URDF bundled from
//!   `data/panda/` ([`PANDA_URDF`]) or another one, at `panda_hand_tcp`.
//! - KUKA LWR4+ (FloBaRoID, [`tg_logs::kuka_flobaroid`]): trained on run 1, scored on run 2
//!   (the same trajectory again), with the log folder's identified URDF; the nominal URDF's
//!   rigid-body figures and physics baseline are reported too, and the sensors' non-repeatable
//!   part (run 2 − run 1) is computed from the data.
//!
//! Each trained model's σ is calibrated on the last 10 % (by time) of its training data, never
//! on the scored data. Scoring is [`evaluate_log`] (torque RMS and nMSE per joint, the hand
//! wrench (J Jᵀ + λ² I)⁻¹ J r with a constant λ, σ coverage). Every seed is fixed
//! ([`RealBenchConfig::seed`]) and recorded.

#[path = "bench_real_anchors.rs"]
pub mod anchors;
#[cfg(feature = "plots")]
#[path = "bench_real_plots.rs"]
mod figures;

use std::ops::ControlFlow;
use std::path::{Path, PathBuf};
use std::time::Instant;

use serde::Serialize;
use tg_calibration::{
    train, AnyBiasModel, BiasKind, FreeMotionDataset, HoldoutPlacement, TimeBlockHoldout,
    TrainConfig,
};
use tg_kinematics::{Description, Robot};

use crate::cancel::Cancel;
use crate::error::PipelineError;
use crate::evaluate::{evaluate_log, urdf_only_model, EvaluateConfig, Inertia, LogEvaluation};

/// The Panda URDF the Franka log is scored with by default: example-robot-data's Panda reduced
/// to its inertials and joints (Apache-2.0; `data/panda/README.md`).
pub const PANDA_URDF: &str = include_str!("../../../data/panda/panda_dynamics.urdf");
/// The Panda's chain.
pub const PANDA_BASE: &str = "panda_link0";
/// The Panda's hand link, where the hand wrench is expressed.
pub const PANDA_TIP: &str = "panda_hand_tcp";
/// The KUKA's last link (the base is the URDF's root link).
pub const KUKA_TIP: &str = "lwr_7_link";
/// The Franka log's folder in the real logs' folder.
pub const FRANKA_DIR: &str = "franka-panda-gaz2019";
/// The KUKA logs' folder in the real logs' folder.
pub const KUKA_DIR: &str = "kuka-lwr4-flobaroid";
/// The KUKA URDF the models are trained with.
pub const KUKA_IDENTIFIED_URDF: &str = "kuka_lwr4_identified.urdf";
/// The KUKA's nominal URDF (its rigid-body figures and physics baseline are reported too).
pub const KUKA_NOMINAL_URDF: &str = "kuka_lwr4.urdf";
/// The report's file name.
pub const BENCH_REAL_FILE: &str = "bench_real.json";
/// The kinds trained by default: the physics baseline first.
pub const DEFAULT_KINDS: [BiasKind; 6] = [
    BiasKind::Identified,
    BiasKind::ModelBased,
    BiasKind::PaperMlp,
    BiasKind::FullStateMlp,
    BiasKind::ResidualMlp,
    BiasKind::MotionResidual,
];
/// The physics baseline: the URDF's regressor with fitted inertials, friction and offsets.
pub const BASELINE: BiasKind = BiasKind::Identified;
/// Fraction of the Franka log held out (its last part).
pub const FRANKA_TEST_FRACTION: f64 = 0.2;
/// Fraction of each training set (its last part) that calibrates σ and stops training.
pub const SIGMA_FRACTION: f64 = 0.1;
/// Seconds of Franka training data of the learning curve (the last: all of the first 80 %).
pub const CURVE_SECONDS: [f64; 5] = [2.0, 4.0, 8.0, 12.0, 16.8];
/// The learning curve of `--quick`.
pub const QUICK_CURVE_SECONDS: [f64; 2] = [4.0, 16.8];
/// Every `QUICK_STRIDE`-th sample with `--quick`.
pub const QUICK_STRIDE: usize = 4;

/// What [`run_bench_real`] does.
#[derive(Clone, Debug)]
pub struct RealBenchConfig {
    /// The real logs' folder (holding [`FRANKA_DIR`] and [`KUKA_DIR`]).
    pub data: PathBuf,
    /// The Panda URDF; `None`: [`PANDA_URDF`].
    pub panda_urdf: Option<PathBuf>,
    /// The kinds trained (the physics baseline is always trained: it anchors the curve).
    pub kinds: Vec<BiasKind>,
    /// Every [`QUICK_STRIDE`]-th sample, small networks and few epochs, a two-point learning
    /// curve: for tests, seconds instead of a minute.
    pub quick: bool,
    /// λ of the hand wrench.
    pub damping: f64,
    /// Seed of every training (the residual members take `seed + k`).
    pub seed: u64,
    /// The command line, for the report.
    pub command: String,
    /// Output folder.
    pub out: PathBuf,
}

impl RealBenchConfig {
    /// The default benchmark of `data`, written to `out`.
    pub fn new(data: PathBuf, out: PathBuf) -> Self {
        RealBenchConfig {
            data,
            panda_urdf: None,
            kinds: DEFAULT_KINDS.to_vec(),
            quick: false,
            damping: crate::evaluate::DEFAULT_DAMPING,
            seed: 0,
            command: String::new(),
            out,
        }
    }

    /// The training configuration of every model.
    pub fn train_config(&self) -> TrainConfig {
        let base = TrainConfig {
            seed: self.seed,
            ..TrainConfig::default()
        };
        if self.quick {
            TrainConfig {
                epochs: 8,
                paper_hidden: vec![16, 16],
                full_state_hidden: vec![32, 32],
                residual_hidden: vec![16],
                residual_members: 2,
                residual_epochs: 6,
                ..base
            }
        } else {
            base
        }
    }
}

/// A trained (or the URDF's) model's figures on an arm's held-out data.
#[derive(Clone, Debug, Serialize)]
pub struct ModelFigures {
    /// The kind (`urdf`: the URDF's rigid-body dynamics alone, nothing fitted).
    pub kind: String,
    /// The kind and, when it is not the arm's main URDF, the URDF used.
    pub label: String,
    /// The URDF the model was trained (or computed) with.
    pub urdf: String,
    /// Wall time of its training, s (0 for `urdf`).
    pub train_seconds: f64,
    /// Per joint, RMS of τ − τ̂, N m.
    pub torque_rms_nm: Vec<f64>,
    /// Per joint, nMSE.
    pub nmse: Vec<f64>,
    /// Mean over joints of the nMSE.
    pub mean_nmse: f64,
    /// RMS of the hand force in free motion, N.
    pub hand_force_rms_n: f64,
    /// RMS of the hand torque in free motion, N m.
    pub hand_torque_rms_nm: f64,
    /// RMS of the hand force through the estimator's first-order low-pass (the force the
    /// controller reads), N.
    pub hand_force_low_passed_rms_n: f64,
    /// The low-pass's cutoff, Hz.
    pub low_pass_hz: f64,
    /// Fraction of residuals within 1σ (0 for `urdf`: it has no σ).
    pub coverage_1sigma: f64,
    /// Fraction within 2σ.
    pub coverage_2sigma: f64,
}

impl ModelFigures {
    fn new(label: String, urdf: &str, train_seconds: f64, e: &LogEvaluation) -> Self {
        ModelFigures {
            kind: e.model_kind.clone(),
            label,
            urdf: urdf.to_string(),
            train_seconds,
            torque_rms_nm: e.torque_rms_nm.clone(),
            nmse: e.nmse.clone(),
            mean_nmse: e.nmse.iter().sum::<f64>() / e.nmse.len().max(1) as f64,
            hand_force_rms_n: e.hand_force_rms_n,
            hand_torque_rms_nm: e.hand_torque_rms_nm,
            hand_force_low_passed_rms_n: e.hand_force_low_passed_rms_n,
            low_pass_hz: e.low_pass_hz,
            coverage_1sigma: e.coverage_1sigma,
            coverage_2sigma: e.coverage_2sigma,
        }
    }
}

/// A set of samples, for the report.
#[derive(Clone, Debug, Serialize)]
pub struct SetInfo {
    /// Samples.
    pub samples: usize,
    /// First stamp, s (from the log's first).
    pub t_start_s: f64,
    /// Last stamp, s.
    pub t_end_s: f64,
}

impl SetInfo {
    fn of(d: &FreeMotionDataset) -> Self {
        SetInfo {
            samples: d.len(),
            t_start_s: d.t().first().copied().unwrap_or(0.0),
            t_end_s: d.t().last().copied().unwrap_or(0.0),
        }
    }
}

/// One arm's part of the report.
#[derive(Clone, Debug, Serialize)]
pub struct ArmReport {
    /// `franka` or `kuka`.
    pub arm: String,
    /// The log(s), by name and source.
    pub log: String,
    /// The robot's name.
    pub robot: String,
    /// Its URDF.
    pub urdf: String,
    /// Base and tip link.
    pub base_link: String,
    /// The link of the hand wrench.
    pub tip_link: String,
    /// The split, in words.
    pub split: String,
    /// What the models fit on.
    pub training: SetInfo,
    /// What calibrates σ and stops training (the last 10 % of the training time).
    pub sigma_calibration: SetInfo,
    /// What is scored.
    pub test: SetInfo,
    /// Every model's figures: the URDF(s) alone first, then the trained kinds.
    pub models: Vec<ModelFigures>,
}

/// The KUKA sensors' non-repeatable part: run 2 against run 1, sample by sample.
#[derive(Clone, Debug, Serialize)]
pub struct NonRepeatability {
    /// Per joint, RMS of τ₂ − τ₁, N m.
    pub torque_rms_nm: Vec<f64>,
    /// Per joint, mean((τ₂ − τ₁)²) / var(τ₁).
    pub nmse: Vec<f64>,
    /// max |q₂ − q₁| over samples and joints, rad.
    pub max_position_difference_rad: f64,
    /// Samples compared.
    pub samples: usize,
}

/// A point of the learning curve.
#[derive(Clone, Debug, Serialize)]
pub struct CurvePoint {
    /// `franka` or `kuka`.
    pub arm: String,
    /// The kind.
    pub kind: String,
    /// Seconds of the log's beginning used (fit and σ calibration).
    pub seconds: f64,
    /// Samples used.
    pub samples: usize,
    /// The figures on the arm's held-out data; `None` when training failed (`error`).
    pub figures: Option<ModelFigures>,
    /// Why training failed on so little data.
    pub error: Option<String>,
}

/// The seeds of the run.
#[derive(Clone, Debug, Serialize)]
pub struct Seeds {
    /// `TrainConfig::seed` of every model.
    pub train: u64,
    /// How the residual ensembles' members are seeded.
    pub residual_members: String,
}

/// `bench_real.json`.
#[derive(Clone, Debug, Serialize)]
pub struct RealBenchReport {
    /// The command that wrote it.
    pub command: String,
    /// The program's version.
    pub version: String,
    /// `--quick`.
    pub quick: bool,
    /// λ of the hand wrench (J Jᵀ + λ² I)⁻¹ J r.
    pub damping: f64,
    /// The seeds.
    pub seeds: Seeds,
    /// How σ is calibrated.
    pub sigma_calibration: String,
    /// The kinds trained.
    pub kinds: Vec<String>,
    /// Franka, then KUKA.
    pub arms: Vec<ArmReport>,
    /// The kind with the lowest mean nMSE over both arms (the learning curve's).
    pub best_kind: String,
    /// The published anchors (quoted, not measured).
    pub anchors: &'static [anchors::Anchor],
    /// The KUKA sensors' non-repeatable part, measured on the data.
    pub kuka_non_repeatability: NonRepeatability,
    /// Error against seconds of training data, for the best kind and the physics baseline.
    pub learning_curve: Vec<CurvePoint>,
    /// The figures written (file names in the output folder).
    pub figures: Vec<String>,
    /// Wall time of the run, s.
    pub wall_seconds: f64,
}

/// An arm's data, split, and robot.
struct Arm {
    name: &'static str,
    log: String,
    robot: Robot,
    urdf: String,
    /// Training data including its σ-calibration tail.
    fit: FreeMotionDataset,
    test: FreeMotionDataset,
    split: String,
}

/// Every `stride`-th sample.
fn thin(d: &FreeMotionDataset, stride: usize) -> Result<FreeMotionDataset, PipelineError> {
    if stride <= 1 {
        return Ok(d.clone());
    }
    let idx: Vec<usize> = (0..d.len()).step_by(stride).collect();
    Ok(d.select(&idx)?)
}

/// The samples with `t - t0 < seconds`.
fn first_seconds(d: &FreeMotionDataset, seconds: f64) -> Result<FreeMotionDataset, PipelineError> {
    let t0 = d.t().first().copied().unwrap_or(0.0);
    let idx: Vec<usize> = (0..d.len())
        .filter(|&k| d.t()[k] - t0 < seconds - 1e-9)
        .collect();
    Ok(d.select(&idx)?)
}

fn last(fraction: f64) -> TimeBlockHoldout {
    TimeBlockHoldout {
        validation_fraction: fraction,
        placement: HoldoutPlacement::Last,
        ..TimeBlockHoldout::default()
    }
}

fn load_franka(cfg: &RealBenchConfig) -> Result<Arm, PipelineError> {
    let (robot, urdf) = match &cfg.panda_urdf {
        Some(path) => (
            Robot::from_urdf_file(path, PANDA_BASE, PANDA_TIP)?,
            path.display().to_string(),
        ),
        None => (
            Robot::from_urdf_str(PANDA_URDF, PANDA_BASE, PANDA_TIP)?,
            "data/panda/panda_dynamics.urdf".to_string(),
        ),
    };
    // The reader's q̈ is the least-squares slope of q̇ over ±40 ms on the actual stamps, where
    // the identified dynamics leave their smallest held-out error.
    let data = tg_logs::franka_gaz2019(cfg.data.join(FRANKA_DIR))?;
    let stride = if cfg.quick { QUICK_STRIDE } else { 1 };
    let data = thin(&data, stride)?;
    let holdout = last(FRANKA_TEST_FRACTION);
    let (fit, test) = holdout.split(&data)?;
    Ok(Arm {
        name: "franka",
        log: "Franka Emika Panda, exciting trajectory of Gaz et al. 2019 (GitHub \
              marcocognetti/FrankaEmikaPandaDynModel)"
            .into(),
        robot,
        urdf,
        fit,
        test,
        split: format!(
            "first 80 % / last 20 % of the time ({}){}",
            holdout.describe(),
            if stride > 1 {
                format!(", every {stride}th sample (--quick)")
            } else {
                String::new()
            }
        ),
    })
}

fn kuka_robot(path: &Path) -> Result<Robot, PipelineError> {
    let d = Description::from_urdf_file(path)?;
    let root = d.root_link()?.to_string();
    Ok(d.chain(&root, KUKA_TIP)?)
}

/// The KUKA arm (thinned with `--quick`) and its two runs as logged.
fn load_kuka(
    cfg: &RealBenchConfig,
) -> Result<(Arm, FreeMotionDataset, FreeMotionDataset), PipelineError> {
    let dir = cfg.data.join(KUKA_DIR);
    let urdf = dir.join(KUKA_IDENTIFIED_URDF);
    let robot = kuka_robot(&urdf)?;
    let run1 = tg_logs::kuka_flobaroid(dir.join("measurements_1.npz"))?;
    let run2 = tg_logs::kuka_flobaroid(dir.join("measurements_2.npz"))?;
    let stride = if cfg.quick { QUICK_STRIDE / 2 } else { 1 };
    let arm = Arm {
        name: "kuka",
        log: "KUKA LWR4+, two runs of one exciting trajectory of FloBaRoID (GitHub \
              kjyv/FloBaRoID)"
            .into(),
        robot,
        urdf: format!("{KUKA_DIR}/{KUKA_IDENTIFIED_URDF}"),
        fit: thin(&run1, stride)?,
        test: thin(&run2, stride)?,
        split: format!(
            "trained on run 1, scored on run 2{}",
            if stride > 1 {
                format!(", every {stride}th sample (--quick)")
            } else {
                String::new()
            }
        ),
    };
    Ok((arm, run1, run2))
}

/// Trains `kind` on `fit` (its last [`SIGMA_FRACTION`] calibrating σ) and times it.
fn fit_model(
    kind: BiasKind,
    fit: &FreeMotionDataset,
    robot: &Robot,
    tc: &TrainConfig,
    cancel: &Cancel,
) -> Result<(AnyBiasModel, f64), PipelineError> {
    if cancel.is_cancelled() {
        return Err(PipelineError::Cancelled);
    }
    let (train_set, val) = last(SIGMA_FRACTION).split(fit)?;
    let t0 = Instant::now();
    let (model, _) = train(kind, &train_set, &val, tc, Some(robot), &mut |_| {
        if cancel.is_cancelled() {
            ControlFlow::Break(())
        } else {
            ControlFlow::Continue(())
        }
    })?;
    if cancel.is_cancelled() {
        return Err(PipelineError::Cancelled);
    }
    Ok((model, t0.elapsed().as_secs_f64()))
}

fn eval_cfg(cfg: &RealBenchConfig, inertia: Inertia, label: &str) -> EvaluateConfig {
    EvaluateConfig {
        damping: cfg.damping,
        inertia,
        data_label: label.to_string(),
        ..EvaluateConfig::default()
    }
}

/// A trained model on the arm's held-out data.
fn score(
    cfg: &RealBenchConfig,
    arm: &Arm,
    model: &AnyBiasModel,
    robot: &Robot,
    label: String,
    urdf: &str,
    seconds: f64,
) -> Result<ModelFigures, PipelineError> {
    let e = evaluate_log(
        model,
        model.kind().name(),
        &arm.test,
        robot,
        &eval_cfg(cfg, Inertia::Mass, &arm.split),
    )?;
    Ok(ModelFigures::new(label, urdf, seconds, &e))
}

/// The URDF alone (RNEA) on the arm's held-out data.
fn score_urdf(
    cfg: &RealBenchConfig,
    arm: &Arm,
    robot: &Robot,
    urdf: &str,
    label: &str,
) -> Result<ModelFigures, PipelineError> {
    let e = evaluate_log(
        &urdf_only_model(robot)?,
        "urdf",
        &arm.test,
        robot,
        &eval_cfg(cfg, Inertia::RigidBody, &arm.split),
    )?;
    Ok(ModelFigures::new(label.to_string(), urdf, 0.0, &e))
}

/// Trained models kept for the figures: (arm, kind, model).
type Kept = Vec<(&'static str, BiasKind, AnyBiasModel)>;

fn run_arm(
    cfg: &RealBenchConfig,
    arm: &Arm,
    extra: &[ModelFigures],
    kept: &mut Kept,
    note: &dyn Fn(&str),
    cancel: &Cancel,
) -> Result<ArmReport, PipelineError> {
    let tc = cfg.train_config();
    let mut models = vec![score_urdf(cfg, arm, &arm.robot, &arm.urdf, "urdf (RNEA)")?];
    models.extend_from_slice(extra);
    for &kind in &kinds_with_baseline(&cfg.kinds) {
        let (model, seconds) = fit_model(kind, &arm.fit, &arm.robot, &tc, cancel)?;
        let f = score(
            cfg,
            arm,
            &model,
            &arm.robot,
            kind.name().into(),
            &arm.urdf,
            seconds,
        )?;
        note(&format!(
            "{:7} {:16} mean nMSE {:.4}, hand {:.2} N, trained in {:.1} s",
            arm.name, f.label, f.mean_nmse, f.hand_force_rms_n, f.train_seconds
        ));
        models.push(f);
        kept.push((arm.name, kind, model));
    }
    let (train_set, val) = last(SIGMA_FRACTION).split(&arm.fit)?;
    Ok(ArmReport {
        arm: arm.name.into(),
        log: arm.log.clone(),
        robot: arm.robot.name().into(),
        urdf: arm.urdf.clone(),
        base_link: arm.robot.base_link().into(),
        tip_link: arm.robot.tip_link().into(),
        split: arm.split.clone(),
        training: SetInfo::of(&train_set),
        sigma_calibration: SetInfo::of(&val),
        test: SetInfo::of(&arm.test),
        models,
    })
}

/// The kinds, the physics baseline first and always.
fn kinds_with_baseline(kinds: &[BiasKind]) -> Vec<BiasKind> {
    let mut out = vec![BASELINE];
    out.extend(kinds.iter().copied().filter(|k| *k != BASELINE));
    out
}

/// Run 2 against run 1, sample by sample.
fn non_repeatability(
    run1: &FreeMotionDataset,
    run2: &FreeMotionDataset,
) -> Result<NonRepeatability, PipelineError> {
    let n = run1.dof();
    let len = run1.len().min(run2.len());
    if len == 0 || run2.dof() != n {
        return Err(PipelineError::Invalid(format!(
            "the KUKA runs differ: {} and {} samples of {} and {} joints",
            run1.len(),
            run2.len(),
            n,
            run2.dof()
        )));
    }
    let (a, b) = (&run1.tau()[..len * n], &run2.tau()[..len * n]);
    let mut rms = Vec::with_capacity(n);
    let mut nmse = Vec::with_capacity(n);
    for j in 0..n {
        let col = |v: &[f64]| -> Vec<f64> { (0..len).map(|k| v[k * n + j]).collect() };
        let (x, y) = (col(a), col(b));
        let mse = x.iter().zip(&y).map(|(p, q)| (q - p).powi(2)).sum::<f64>() / len as f64;
        let mean = x.iter().sum::<f64>() / len as f64;
        let var = x.iter().map(|p| (p - mean).powi(2)).sum::<f64>() / len as f64;
        rms.push(mse.sqrt());
        nmse.push(mse / var);
    }
    let max_dq = run1.q()[..len * n]
        .iter()
        .zip(&run2.q()[..len * n])
        .map(|(p, q)| (q - p).abs())
        .fold(0.0, f64::max);
    Ok(NonRepeatability {
        torque_rms_nm: rms,
        nmse,
        max_position_difference_rad: max_dq,
        samples: len,
    })
}

/// The learning curve of `kinds` on `arm`: trained on the first `seconds` of its fit data.
fn curve(
    cfg: &RealBenchConfig,
    arm: &Arm,
    kinds: &[BiasKind],
    seconds: &[f64],
    cancel: &Cancel,
) -> Result<Vec<CurvePoint>, PipelineError> {
    let tc = cfg.train_config();
    let mut out = Vec::new();
    for &s in seconds {
        let part = first_seconds(&arm.fit, s)?;
        for &kind in kinds {
            let (figures, error) = match fit_model(kind, &part, &arm.robot, &tc, cancel) {
                Ok((model, t)) => (
                    Some(score(
                        cfg,
                        arm,
                        &model,
                        &arm.robot,
                        kind.name().into(),
                        &arm.urdf,
                        t,
                    )?),
                    None,
                ),
                Err(PipelineError::Cancelled) => return Err(PipelineError::Cancelled),
                Err(e) => (None, Some(e.to_string())),
            };
            out.push(CurvePoint {
                arm: arm.name.into(),
                kind: kind.name().into(),
                seconds: part.t().last().copied().unwrap_or(0.0)
                    - part.t().first().copied().unwrap_or(0.0),
                samples: part.len(),
                figures,
                error,
            });
        }
    }
    Ok(out)
}

/// The kind with the lowest mean nMSE over the arms' trained models (main URDF).
fn best_kind(arms: &[ArmReport], kinds: &[BiasKind]) -> BiasKind {
    let score = |k: BiasKind| -> f64 {
        arms.iter()
            .filter_map(|a| a.models.iter().find(|m| m.label == k.name()))
            .map(|m| m.mean_nmse)
            .sum()
    };
    kinds_with_baseline(kinds)
        .into_iter()
        .min_by(|a, b| score(*a).total_cmp(&score(*b)))
        .unwrap_or(BASELINE)
}

/// The whole `bench-real` command: loads both arms' logs, trains and scores every kind, the
/// learning curve, writes `bench_real.json` and the figures into `cfg.out`. `note` gets a line
/// per trained model.
///
/// # Errors
/// [`PipelineError::Log`] naming a missing or malformed log file, [`PipelineError::Kinematics`]
/// naming a URDF that cannot be read, the training's and scoring's errors,
/// [`PipelineError::Cancelled`], and the output folder's.
pub fn run_bench_real(
    cfg: &RealBenchConfig,
    note: &dyn Fn(&str),
    cancel: &Cancel,
) -> Result<RealBenchReport, PipelineError> {
    let start = Instant::now();
    crate::output::claim_out_dir(&cfg.out, "bench-real")?;
    let file = cfg.out.join(BENCH_REAL_FILE);
    crate::output::check_out_file(&file, "the report", &[])?;
    let franka = load_franka(cfg)?;
    let (kuka, kuka_run1, kuka_run2) = load_kuka(cfg)?;
    let nominal_path = cfg.data.join(KUKA_DIR).join(KUKA_NOMINAL_URDF);
    let nominal = kuka_robot(&nominal_path)?;
    let nominal_urdf = format!("{KUKA_DIR}/{KUKA_NOMINAL_URDF}");

    let mut kept = Kept::new();
    let franka_report = run_arm(cfg, &franka, &[], &mut kept, note, cancel)?;
    // The nominal KUKA URDF: its rigid-body figures and its physics baseline.
    let (baseline, seconds) =
        fit_model(BASELINE, &kuka.fit, &nominal, &cfg.train_config(), cancel)?;
    let nominal_figures = [
        score_urdf(
            cfg,
            &kuka,
            &nominal,
            &nominal_urdf,
            &format!("urdf (RNEA, {KUKA_NOMINAL_URDF})"),
        )?,
        score(
            cfg,
            &kuka,
            &baseline,
            &nominal,
            format!("{} ({KUKA_NOMINAL_URDF})", BASELINE.name()),
            &nominal_urdf,
            seconds,
        )?,
    ];
    let kuka_report = run_arm(cfg, &kuka, &nominal_figures, &mut kept, note, cancel)?;
    let arms = vec![franka_report, kuka_report];
    let best = best_kind(&arms, &cfg.kinds);
    let curve_kinds: Vec<BiasKind> = if best == BASELINE {
        vec![BASELINE]
    } else {
        vec![BASELINE, best]
    };
    let seconds: &[f64] = if cfg.quick {
        &QUICK_CURVE_SECONDS
    } else {
        &CURVE_SECONDS
    };
    note(&format!(
        "learning curve of {} on {:?} s of Franka and the same fractions of KUKA run 1",
        curve_kinds
            .iter()
            .map(|k| k.name())
            .collect::<Vec<_>>()
            .join(", "),
        seconds
    ));
    let mut learning_curve = curve(cfg, &franka, &curve_kinds, seconds, cancel)?;
    let franka_span = CURVE_SECONDS[CURVE_SECONDS.len() - 1];
    let kuka_span = kuka.fit.t().last().copied().unwrap_or(0.0) - kuka.fit.t()[0];
    let kuka_seconds: Vec<f64> = seconds
        .iter()
        .map(|s| {
            if *s >= franka_span {
                f64::INFINITY
            } else {
                s / franka_span * kuka_span
            }
        })
        .collect();
    learning_curve.extend(curve(cfg, &kuka, &curve_kinds, &kuka_seconds, cancel)?);

    #[cfg(feature = "plots")]
    let figures = figures::draw(&cfg.out, &[&franka, &kuka], &kept, best, &learning_curve)?;
    #[cfg(not(feature = "plots"))]
    let figures = {
        let _ = &kept;
        Vec::new()
    };

    let report = RealBenchReport {
        command: cfg.command.clone(),
        version: crate::VERSION.into(),
        quick: cfg.quick,
        damping: cfg.damping,
        seeds: Seeds {
            train: cfg.seed,
            residual_members: format!("member k of an ensemble is seeded with {} + k", cfg.seed),
        },
        sigma_calibration: format!(
            "the last {:.0} % of each training set's time (never the scored data)",
            100.0 * SIGMA_FRACTION
        ),
        kinds: kinds_with_baseline(&cfg.kinds)
            .iter()
            .map(|k| k.name().into())
            .collect(),
        arms,
        best_kind: best.name().into(),
        anchors: anchors::ANCHORS,
        kuka_non_repeatability: non_repeatability(&kuka_run1, &kuka_run2)?,
        learning_curve,
        figures,
        wall_seconds: start.elapsed().as_secs_f64(),
    };
    let text = serde_json::to_string_pretty(&report)
        .map_err(|e| PipelineError::Invalid(format!("{BENCH_REAL_FILE}: {e}")))?;
    crate::output::write_file(&file, text + "\n")?;
    Ok(report)
}

fn joints(v: &[f64], digits: usize) -> String {
    v.iter()
        .map(|x| format!("{x:.digits$}"))
        .collect::<Vec<_>>()
        .join(" ")
}

impl RealBenchReport {
    /// The figures as a table for a terminal.
    pub fn table(&self) -> String {
        let mut out = format!(
            "real-data benchmark (lambda = {:e}, seed {}{})\n",
            self.damping,
            self.seeds.train,
            if self.quick { ", --quick" } else { "" }
        );
        for arm in &self.arms {
            out += &format!(
                "\n{} ({}), {}; test {} samples\n",
                arm.arm, arm.urdf, arm.split, arm.test.samples
            );
            out += &format!(
                "  {:30} {:48} {:>7} {:>7} {:>7} {:>7} {:>5} {:>5} {:>6}\n",
                "model",
                "torque RMS per joint [N m]",
                "nMSE",
                "F [N]",
                "F lp [N]",
                "M [Nm]",
                "1sig",
                "2sig",
                "fit s"
            );
            for m in &arm.models {
                out += &format!(
                    "  {:30} {:48} {:7.4} {:7.2} {:7.2} {:7.3} {:5.2} {:5.2} {:6.1}\n",
                    m.label,
                    joints(&m.torque_rms_nm, 3),
                    m.mean_nmse,
                    m.hand_force_rms_n,
                    m.hand_force_low_passed_rms_n,
                    m.hand_torque_rms_nm,
                    m.coverage_1sigma,
                    m.coverage_2sigma,
                    m.train_seconds
                );
            }
        }
        let r = &self.kuka_non_repeatability;
        out += &format!(
            "\nKUKA run 2 - run 1 (measured): RMS {} N m, nMSE {}\n",
            joints(&r.torque_rms_nm, 3),
            joints(&r.nmse, 4)
        );
        out += "\npublished anchors (quoted from the real logs' README, not measured here):\n";
        for a in self.anchors {
            let figures = match (a.torque_rms_nm, a.nmse) {
                (Some(v), _) => format!("RMS {}", joints(v, 3)),
                (None, Some(v)) => format!("nMSE {}", joints(v, 4)),
                _ => String::new(),
            };
            let force = a
                .hand_force_rms_n
                .map(|f| format!(", {f} N"))
                .unwrap_or_default();
            out += &format!("  {} on {}: {figures}{force}\n", a.model, a.data);
        }
        out += &format!(
            "\nlearning curve (best kind {}; mean torque RMS over joints on the held-out data):\n",
            self.best_kind
        );
        for p in &self.learning_curve {
            match &p.figures {
                Some(f) => {
                    out += &format!(
                        "  {:7} {:16} {:5.1} s  mean RMS {:.3} N m, nMSE {:.4}, hand {:.2} N\n",
                        p.arm,
                        p.kind,
                        p.seconds,
                        f.torque_rms_nm.iter().sum::<f64>() / f.torque_rms_nm.len() as f64,
                        f.mean_nmse,
                        f.hand_force_rms_n
                    );
                }
                None => {
                    out += &format!(
                        "  {:7} {:16} {:5.1} s  not trained: {}\n",
                        p.arm,
                        p.kind,
                        p.seconds,
                        p.error.as_deref().unwrap_or("")
                    )
                }
            }
        }
        out += &format!("\nwall time {:.1} s\n", self.wall_seconds);
        out
    }
}
