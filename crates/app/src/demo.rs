//! The demo: the paper end to end. Free-motion data, every calibration kind trained and scored,
//! the grasp of one scene with the best learned model, recorded, and its summary and report.
//! The command line's `demo` and Python's `tactile_grasp.run_demo` are this function.

use std::path::PathBuf;
use std::time::Instant;

use tg_calibration::{evaluate, BiasKind, Evaluation, FreeMotionDataset, TrainConfig, TrainReport};
use tg_controller::{ClosingRule, ControllerParams};
use tg_kinematics::Robot;
use tg_sim::{ExcitationPlan, ObjectSpec, SimConfig};

use crate::calibrate::{calibrate_parallel, CalibrationRun, TrainProgress, SPLIT_BLOCK};
use crate::cancel::Cancel;
use crate::collect::{collect_sessions, covering_plan};
use crate::error::PipelineError;
use crate::grasp::{grasp_with_run_info, GraspRun, GraspSetup};
use crate::oracle::OracleBias;
use crate::output::claim_out_dir;
use crate::report::{
    self, CalibrationSummary, Interruption, ModelSummary, PaperValues, SimSummary, Summary,
};

/// The demo's bundled scene: the paper's 0.35 kg can against a
/// low stop rail, which takes the paper's 2.5 N push (`docs/DEMO.md` says why this one).
pub const DEMO_OBJECT: &str = "soda_can_backstop";

/// Every kind the demo trains, in the report's order.
pub const DEMO_KINDS: [BiasKind; 5] = [
    BiasKind::None,
    BiasKind::ModelBased,
    BiasKind::PaperMlp,
    BiasKind::FullStateMlp,
    BiasKind::ResidualMlp,
];

/// What a demo run does. [`DemoConfig::new`] gives the command line's defaults.
#[derive(Debug, Clone)]
pub struct DemoConfig {
    /// The output folder (claimed for "demo": see [`claim_out_dir`]).
    pub out: PathBuf,
    /// The scene to grasp.
    pub object: ObjectSpec,
    /// The scenes whose start, contact and lift configurations the full run's excitation covers
    /// (the benchmark set's, so that the models serve a later `bench --models`); unused with
    /// `quick`, which sweeps about the grasp pose.
    pub coverage: Vec<ObjectSpec>,
    /// Controller parameters.
    pub params: ControllerParams,
    /// The closing rule, in place of the parameters' own (`None` keeps theirs).
    pub rule: Option<ClosingRule>,
    /// A shortened run: one 20 s session, 5 epochs, a 40 s grasp.
    pub quick: bool,
    /// Seed of the collection, the split, the training and the grasp.
    pub seed: u64,
    /// Control rate of the grasp, Hz.
    pub rate_hz: u32,
    /// The calibration the grasp uses (every kind is trained and reported); `None`: the learned
    /// kind with the smallest held-out hand-force error.
    pub calibration: Option<BiasKind>,
    /// Simulated seconds of free motion per session (default 300, or 20 with `quick`).
    pub collect_seconds: Option<f64>,
    /// Training epochs (default the paper's 50, or 5 with `quick`).
    pub epochs: Option<usize>,
}

impl DemoConfig {
    /// The command line's defaults for `object`: the regulated rule, seed 0, 1 kHz, the
    /// default parameters, the full run (set `coverage` for it, or `quick`).
    pub fn new(out: impl Into<PathBuf>, object: ObjectSpec) -> Self {
        DemoConfig {
            out: out.into(),
            object,
            coverage: Vec::new(),
            params: ControllerParams::default(),
            rule: Some(ClosingRule::Regulated),
            quick: false,
            seed: 0,
            rate_hz: 1000,
            calibration: None,
            collect_seconds: None,
            epochs: None,
        }
    }

    fn session_seconds(&self) -> f64 {
        self.collect_seconds.unwrap_or(if self.quick {
            20.0
        } else {
            crate::collect::CALIBRATION_SESSION_SECONDS
        })
    }

    fn sessions(&self) -> usize {
        if self.quick {
            1
        } else {
            crate::collect::CALIBRATION_SESSIONS
        }
    }

    fn train_config(&self) -> TrainConfig {
        TrainConfig {
            epochs: self.epochs.unwrap_or(if self.quick {
                5
            } else {
                TrainConfig::default().epochs
            }),
            seed: self.seed,
            ..TrainConfig::default()
        }
    }
}

/// What [`run_demo`] reports as it goes, for a progress display.
#[derive(Debug, Clone, Copy)]
pub enum DemoProgress<'a> {
    /// One of the four stages starts: "[1/4] collecting ...", ready to show.
    Stage(&'a str),
    /// The training of one kind (stage 2), from its thread.
    Training(TrainProgress<'a>),
}

/// Runs the demo and writes into `config.out`: `free_motion.csv`, `model_<kind>.safetensors`
/// for every trained kind, `run.mcap` (the grasp), `summary.json`, `report.md` and, with the
/// feature `plots`, `calibration_fits.svg` and `grasp_profiles.svg` (the summary's `files`
/// lists what was written). Returns the summary.
///
/// A cancelled `cancel` stops the collection (an error: nothing to report), skips the grasp if
/// it came during the training (an error; the data set and the models stay), or ends the grasp
/// at its next control period, whose recording, summary and report are then still written and
/// say so (the summary's `interrupted`, the report's first lines).
///
/// # Errors
/// The output folder cannot be claimed; simulation, training, recording or file errors;
/// `config.calibration` names a kind the demo does not train.
pub fn run_demo(
    config: &DemoConfig,
    progress: &(dyn Fn(DemoProgress<'_>) + Sync),
    cancel: &Cancel,
) -> Result<Summary, PipelineError> {
    let wall = Instant::now();
    let out = &config.out;
    claim_out_dir(out, "demo")?;
    let mut params = config.params.clone();
    if let Some(rule) = config.rule {
        params.closing.rule = rule;
    }
    let stage = |msg: String| progress(DemoProgress::Stage(&msg));

    // 1. Free-motion data, in several sessions so that no single recording's sensor drift is
    // learned as an offset.
    let (duration, sessions) = (config.session_seconds(), config.sessions());
    stage(format!(
        "[1/4] collecting {sessions} x {duration:.0} s of free-motion data in the simulation..."
    ));
    let sim_config = SimConfig::default();
    let collected = Instant::now();
    let dataset = collect_sessions(
        &sim_config,
        &excitation(config, duration)?,
        sessions,
        cancel,
    )?;
    let collect_wall = collected.elapsed().as_secs_f64();
    dataset.save_csv(out.join("free_motion.csv"))?;
    let mut files = vec!["free_motion.csv".to_string()];

    // 2. Deep calibration: every kind, so the report compares them.
    let (train_set, val_set) = dataset.split(0.2, SPLIT_BLOCK, config.seed)?;
    let cfg = config.train_config();
    stage(format!(
        "[2/4] training the bias models on {} samples ({} epochs, batch {})...",
        train_set.len(),
        cfg.epochs,
        cfg.batch_size
    ));
    let robot = Robot::mico();
    let runs = calibrate_parallel(&DEMO_KINDS, &train_set, &val_set, &cfg, &robot, &|p| {
        progress(DemoProgress::Training(p))
    })?;
    // The held-out data as the models were scored on them (quasi-static: the inertial torque
    // taken out), for the figures and the oracle's score.
    let scored_val = if cfg.remove_inertia {
        val_set.without_inertia(&robot)?
    } else {
        val_set.clone()
    };
    for run in runs.iter().filter(|r| r.model.kind() != BiasKind::None) {
        let name = format!("model_{}.safetensors", run.model.kind().name());
        run.model.save(out.join(&name))?;
        files.push(name);
    }
    let chosen_kind = config.calibration.unwrap_or_else(|| best_kind(&runs));
    let chosen = runs
        .iter()
        .position(|r| r.model.kind() == chosen_kind)
        .ok_or_else(|| {
            PipelineError::Invalid(format!(
                "the demo does not train the calibration kind '{}'",
                chosen_kind.name()
            ))
        })?;

    // 3. Figures of the fit (Figs. 3-8).
    stage("[3/4] plotting the calibration fits...".to_string());
    plot_fits(config, &runs, chosen, &scored_val, &mut files)?;

    // 4. The grasp, recorded. A stop asked for during the training (which runs to its end)
    // plays no grasp: a summary of an episode stopped at t = 0 would only look like one.
    if cancel.is_cancelled() {
        return Err(PipelineError::Cancelled);
    }
    stage(format!(
        "[4/4] grasping '{}' at {} Hz with the {} calibration...",
        config.object.name,
        config.rate_hz,
        chosen_kind.name()
    ));
    let setup = GraspSetup {
        object: config.object.clone(),
        seed: config.seed,
        sim: SimConfig {
            control_rate_hz: config.rate_hz,
            ..sim_config.clone()
        },
        params: params.clone(),
        max_time: if config.quick { 40.0 } else { 60.0 },
    };
    let run_info = vec![
        (
            "calibration_model".to_string(),
            chosen_kind.name().to_string(),
        ),
        (
            "calibration_val_rmse_Nm".to_string(),
            format!("{:?}", runs[chosen].evaluation.residual_rmse),
        ),
    ];
    let grasp = grasp_with_run_info(
        &setup,
        runs[chosen].model.clone(),
        Some(&out.join("run.mcap")),
        &run_info,
        cancel,
    )?;
    files.push("run.mcap".into());
    plot_profiles(config, &grasp, &params, &mut files)?;

    // Summary and report.
    let samples = [train_set.len(), val_set.len()];
    let calibration = calibration_summary(&runs, chosen, &sim_config, &scored_val, samples)?;
    files.push("summary.json".into());
    files.push("report.md".into());
    let summary = Summary {
        version: crate::VERSION.to_string(),
        calibration,
        grasp: report::grasp_summary(&grasp, &setup),
        sim: SimSummary {
            real_time_factor: grasp.report.real_time_factor(),
            collect_sim_seconds: duration * sessions as f64,
            collect_wall_seconds: collect_wall,
        },
        paper: Some(paper_values(&params)),
        files,
        wall_seconds: wall.elapsed().as_secs_f64(),
        interrupted: Interruption::of_grasp(&grasp, wall.elapsed().as_secs_f64()).map(|i| {
            Interruption {
                phase: format!("stage 4/4, the {}", i.phase),
                ..i
            }
        }),
    };
    report::write_summary(&out.join("summary.json"), &summary)?;
    report::write_report(&out.join("report.md"), &summary)?;
    Ok(summary)
}

/// The excitation: one that covers every scene of `config.coverage` (docs/CALIBRATION.md), or
/// with `quick` the plain sweeps about the grasp pose.
fn excitation(config: &DemoConfig, duration: f64) -> Result<ExcitationPlan, PipelineError> {
    if config.quick {
        Ok(ExcitationPlan {
            duration,
            seed: config.seed,
            ..Default::default()
        })
    } else {
        covering_plan(&config.coverage, duration, config.seed)
    }
}

/// The paper's per-joint model's fits (its bias of joint i depends on (q_i, direction_i) only,
/// so it draws as one curve per direction), or the chosen model's if that was not trained.
#[cfg(feature = "plots")]
fn plot_fits(
    config: &DemoConfig,
    runs: &[CalibrationRun],
    chosen: usize,
    scored_val: &FreeMotionDataset,
    files: &mut Vec<String>,
) -> Result<(), PipelineError> {
    let paper = runs
        .iter()
        .position(|r| r.model.kind() == BiasKind::PaperMlp)
        .unwrap_or(chosen);
    let title = format!(
        "Measured joint torque and fitted bias per direction ({} model, held-out data)",
        runs[paper].model.kind().name()
    );
    crate::plots::calibration_fits(
        &config.out.join("calibration_fits.svg"),
        &runs[paper].model,
        scored_val,
        &title,
    )?;
    files.push("calibration_fits.svg".into());
    Ok(())
}

/// Without the feature `plots` there are no figures to draw.
#[cfg(not(feature = "plots"))]
fn plot_fits(
    _: &DemoConfig,
    _: &[CalibrationRun],
    _: usize,
    _: &FreeMotionDataset,
    _: &mut Vec<String>,
) -> Result<(), PipelineError> {
    Ok(())
}

/// The grasp's hand-frame wrench profiles (Figs. 9-10).
#[cfg(feature = "plots")]
fn plot_profiles(
    config: &DemoConfig,
    grasp: &GraspRun,
    params: &ControllerParams,
    files: &mut Vec<String>,
) -> Result<(), PipelineError> {
    crate::plots::grasp_profiles(
        &config.out.join("grasp_profiles.svg"),
        grasp,
        params,
        &format!(
            "Grasp of '{}': hand-frame wrench from the joint torque sensors",
            config.object.name
        ),
    )?;
    files.push("grasp_profiles.svg".into());
    Ok(())
}

/// Without the feature `plots` there are no figures to draw.
#[cfg(not(feature = "plots"))]
fn plot_profiles(
    _: &DemoConfig,
    _: &GraspRun,
    _: &ControllerParams,
    _: &mut Vec<String>,
) -> Result<(), PipelineError> {
    Ok(())
}

/// The calibration part of the summary: the chosen model against the raw torques, and every
/// kind beside the oracle (the physical floor) on the same held-out data.
fn calibration_summary(
    runs: &[CalibrationRun],
    chosen: usize,
    sim_config: &SimConfig,
    scored_val: &FreeMotionDataset,
    [train_samples, val_samples]: [usize; 2],
) -> Result<CalibrationSummary, PipelineError> {
    let chosen_eval = &runs[chosen].evaluation;
    let raw = runs
        .iter()
        .find(|r| r.model.kind() == BiasKind::None)
        .map_or(chosen_eval, |r| &r.evaluation);
    let oracle = OracleBias::new(Robot::mico(), sim_config.bias.clone())?;
    let oracle_eval = evaluate(&oracle, scored_val, Some(&Robot::mico()))?;
    let oracle_force = oracle_eval.residual_wrench.as_ref().map(|w| w.force_rms);
    Ok(CalibrationSummary {
        model: runs[chosen].model.kind().name().to_string(),
        rmse_raw_nm: chosen_eval.raw_rmse.clone(),
        rmse_calibrated_nm: chosen_eval.residual_rmse.clone(),
        wrench_force_rms_raw_n: raw.raw_wrench.as_ref().map(|w| w.force_rms),
        wrench_force_rms_calibrated_n: chosen_eval.residual_wrench.as_ref().map(|w| w.force_rms),
        all_models: runs
            .iter()
            .map(|r| {
                model_summary(
                    r.model.kind().name(),
                    &r.evaluation,
                    r.train.as_ref(),
                    oracle_force,
                )
            })
            .chain(std::iter::once(model_summary(
                "oracle",
                &oracle_eval,
                None,
                oracle_force,
            )))
            .collect(),
        train_samples,
        val_samples,
    })
}

fn model_summary(
    kind: &str,
    e: &Evaluation,
    train: Option<&TrainReport>,
    oracle_force: Option<f64>,
) -> ModelSummary {
    let force = e.residual_wrench.as_ref().map(|w| w.force_rms);
    let mean = crate::stats::mean;
    ModelSummary {
        kind: kind.to_string(),
        rmse_calibrated_nm: e.residual_rmse.clone(),
        wrench_force_rms_n: force,
        train_seconds: train.map(|t| t.train_seconds),
        samples_per_second: train.map(|t| t.samples_per_second),
        ratio_to_oracle: force.zip(oracle_force).map(|(f, o)| f / o),
        coverage_sigma: (!e.coverage_1sigma.is_empty())
            .then(|| [mean(&e.coverage_1sigma), mean(&e.coverage_2sigma)]),
    }
}

/// The paper's values with this run's parameters.
fn paper_values(params: &ControllerParams) -> PaperValues {
    PaperValues {
        v_dz: params.laws.v_dz,
        contact_time_s: 6.0,
        f_z_setpoint_n: -1.0 / params.laws.alpha_vz,
        tau_z_expected_nm: params.laws.beta_wz * (-1.0 / params.laws.alpha_vz),
        beta_wz_m: params.laws.beta_wz,
    }
}

/// The learned kind (an MLP, not the physics baseline) whose held-out residual gives the
/// smallest hand force error.
fn best_kind(runs: &[CalibrationRun]) -> BiasKind {
    let force = |r: &CalibrationRun| {
        r.evaluation
            .residual_wrench
            .as_ref()
            .map_or(f64::INFINITY, |w| w.force_rms)
    };
    runs.iter()
        .filter(|r| !matches!(r.model.kind(), BiasKind::None | BiasKind::ModelBased))
        .min_by(|a, b| force(a).total_cmp(&force(b)))
        .map_or(BiasKind::PaperMlp, |r| r.model.kind())
}
