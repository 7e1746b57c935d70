//! `tactile-grasp demo`: the paper end to end.

use std::path::PathBuf;
use std::time::Instant;

use anyhow::Context;
use clap::Args;
use tg_app::grasp::GraspSetup;
use tg_app::oracle::OracleBias;
use tg_app::plots;
use tg_app::report::{self, CalibrationSummary, ModelSummary, PaperValues, SimSummary, Summary};
use tg_calibration::{evaluate, BiasKind, Evaluation, TrainConfig, TrainReport};
use tg_controller::ClosingRule;
use tg_kinematics::Robot;
use tg_sim::{ExcitationPlan, ObjectSpec, SimConfig};

use super::shared::{self, Kind, Rate};

/// The demo scene: see `docs/DEMO.md` for why this one.
pub const DEMO_OBJECT: &str = "soda_can_backstop";

#[derive(Debug, Args)]
pub struct DemoArgs {
    /// Output directory.
    #[arg(long, default_value = "tactile-grasp-out")]
    pub out: PathBuf,
    /// A shortened run (short data collection, few epochs): for tests and a first look.
    #[arg(long)]
    pub quick: bool,
    /// Seed of the data collection, the training and the grasp.
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    /// Control rate of the grasp.
    #[arg(long, value_enum, default_value = "1000")]
    pub rate: Rate,
    /// The calibration the grasp uses (all kinds are trained and reported); default: the
    /// learned kind with the smallest held-out hand-force error.
    #[arg(long, value_enum)]
    pub calibration: Option<Kind>,
    /// Object scene: a bundled scene's name or a TOML file (default: the paper's 0.35 kg can against a low stop rail, which takes the
    /// paper's 2.5 N push; see docs/DEMO.md).
    #[arg(long)]
    pub object: Option<PathBuf>,
    /// Controller parameter set name or TOML file.
    #[arg(long, default_value = "default")]
    pub params: String,
    /// Closing rule of the grasp: `regulated` (the paper's experiment: approach, overshoot,
    /// force regulation, then closing once it has settled) or `latched` (close on the first
    /// contact, the fast rule for objects that cannot take the force).
    #[arg(long, default_value = "regulated", value_parser = ["regulated", "latched", "params"])]
    pub rule: String,
    /// Simulated seconds of free-motion data per session (default 300, or 20 with --quick).
    #[arg(long)]
    pub collect_seconds: Option<f64>,
    /// Training epochs (default: the paper's 50, or 5 with --quick).
    #[arg(long)]
    pub epochs: Option<usize>,
}

pub fn run(args: DemoArgs, quiet: bool, cancel: &tg_app::Cancel) -> anyhow::Result<()> {
    let wall = Instant::now();
    shared::claim_out_dir(&args.out, "demo")?;
    let object =
        ObjectSpec::from_name_or_file(args.object.as_deref().unwrap_or(DEMO_OBJECT.as_ref()))?;
    let mut params = shared::load_params(&args.params)?;
    match args.rule.as_str() {
        "regulated" => params.closing.rule = ClosingRule::Regulated,
        "latched" => params.closing.rule = ClosingRule::Latched,
        _ => {}
    }
    let say = |msg: &str| {
        if !quiet {
            eprintln!("{msg}");
        }
    };

    // 1. Free-motion data.
    let duration = args.collect_seconds.unwrap_or(if args.quick {
        20.0
    } else {
        tg_app::collect::CALIBRATION_SESSION_SECONDS
    });
    let sessions = if args.quick {
        1
    } else {
        tg_app::collect::CALIBRATION_SESSIONS
    };
    say(&format!(
        "[1/4] collecting {sessions} x {duration:.0} s of free-motion data in the simulation..."
    ));
    let sim_config = SimConfig::default();
    let sim_config_bias = sim_config.bias.clone();
    // The excitation covers every benchmark scene's configurations (docs/CALIBRATION.md); the
    // quick run keeps the plain sweeps about the grasp pose.
    let plan = if args.quick {
        ExcitationPlan {
            duration,
            seed: args.seed,
            ..Default::default()
        }
    } else {
        let set = shared::object_set(None)?;
        let objects: Vec<ObjectSpec> = set.entries.iter().map(|e| e.object.clone()).collect();
        tg_app::collect::covering_plan(&objects, duration, args.seed)?
    };
    let t0 = Instant::now();
    // Several sessions, so that no single recording's sensor drift is learned as an offset.
    let dataset = tg_app::collect::collect_sessions(&sim_config, &plan, sessions, cancel)?;
    let collect_wall = t0.elapsed().as_secs_f64();
    let csv = args.out.join("free_motion.csv");
    dataset.save_csv(&csv)?;

    // 2. Deep calibration: every kind, so the report compares them.
    let (train_set, val_set) = dataset.split(0.2, shared::SPLIT_BLOCK, args.seed)?;
    let cfg = TrainConfig {
        epochs: args.epochs.unwrap_or(if args.quick {
            5
        } else {
            TrainConfig::default().epochs
        }),
        seed: args.seed,
        ..TrainConfig::default()
    };
    say(&format!(
        "[2/4] training the bias models on {} samples ({} epochs, batch {})...",
        train_set.len(),
        cfg.epochs,
        cfg.batch_size
    ));
    let kinds = [
        BiasKind::None,
        BiasKind::ModelBased,
        BiasKind::PaperMlp,
        BiasKind::FullStateMlp,
        BiasKind::ResidualMlp,
    ];
    let runs = shared::train_with_progress(&kinds, &train_set, &val_set, &cfg, quiet)?;
    // The held-out data as the models were scored on them (quasi-static: the inertial torque
    // taken out), for the figures and the oracle's score.
    let scored_val = if cfg.remove_inertia {
        val_set.without_inertia(&Robot::mico())?
    } else {
        val_set.clone()
    };
    let mut files = vec!["free_motion.csv".to_string()];
    for run in &runs {
        if run.model.kind() != BiasKind::None {
            let name = format!("model_{}.safetensors", run.model.kind().name());
            run.model.save(args.out.join(&name))?;
            files.push(name);
        }
    }
    let chosen_kind = match args.calibration {
        Some(kind) => kind
            .bias_kind()
            .context("--calibration oracle is for `bench`; the demo grasps with a trained model")?,
        None => best_kind(&runs),
    };
    let chosen = runs
        .iter()
        .position(|r| r.model.kind() == chosen_kind)
        .context("the chosen calibration kind was not trained")?;

    // 3. Figures of the fit (Figs. 3-8): the paper's per-joint model, whose bias of joint i
    // depends on (q_i, direction_i) only, so it draws as one curve per direction.
    say("[3/4] plotting the calibration fits...");
    let paper = runs
        .iter()
        .position(|r| r.model.kind() == BiasKind::PaperMlp)
        .unwrap_or(chosen);
    let title = format!(
        "Measured joint torque and fitted bias per direction ({} model, held-out data)",
        runs[paper].model.kind().name()
    );
    plots::calibration_fits(
        &args.out.join("calibration_fits.svg"),
        &runs[paper].model,
        &scored_val,
        &title,
    )?;
    files.push("calibration_fits.svg".into());

    // 4. The grasp, recorded.
    say(&format!(
        "[4/4] grasping '{}' at {} Hz with the {} calibration...",
        object.name,
        args.rate.hz(),
        chosen_kind.name()
    ));
    let setup = GraspSetup {
        object: object.clone(),
        seed: args.seed,
        sim: SimConfig {
            control_rate_hz: args.rate.hz(),
            ..sim_config
        },
        params: params.clone(),
        max_time: if args.quick { 40.0 } else { 60.0 },
    };
    let model = runs[chosen].model.clone();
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
    let grasp = tg_app::grasp::grasp_with_run_info(
        &setup,
        model,
        Some(&args.out.join("run.mcap")),
        &run_info,
        cancel,
    )?;
    files.push("run.mcap".into());
    shared::grasp_profiles(
        &args.out.join("grasp_profiles.svg"),
        &grasp,
        &params,
        &format!(
            "Grasp of '{}': hand-frame wrench from the joint torque sensors",
            object.name
        ),
    )?;
    files.push("grasp_profiles.svg".into());

    // Summary and report.
    let eval_of = |kind: BiasKind| {
        runs.iter()
            .find(|r| r.model.kind() == kind)
            .map(|r| &r.evaluation)
    };
    let raw = eval_of(BiasKind::None).unwrap_or(&runs[chosen].evaluation);
    // The physical floor on the same held-out data.
    let oracle = OracleBias::new(Robot::mico(), sim_config_bias.clone())?;
    let oracle_eval = evaluate(&oracle, &scored_val, Some(&Robot::mico()))?;
    let oracle_force = oracle_eval.residual_wrench.as_ref().map(|w| w.force_rms);
    let model_summary = |kind: &str, e: &Evaluation, train: Option<&TrainReport>| {
        let force = e.residual_wrench.as_ref().map(|w| w.force_rms);
        let mean = |v: &[f64]| v.iter().sum::<f64>() / v.len().max(1) as f64;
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
    };
    let chosen_eval = &runs[chosen].evaluation;
    let calibration = CalibrationSummary {
        model: chosen_kind.name().to_string(),
        rmse_raw_nm: chosen_eval.raw_rmse.clone(),
        rmse_calibrated_nm: chosen_eval.residual_rmse.clone(),
        wrench_force_rms_raw_n: raw.raw_wrench.as_ref().map(|w| w.force_rms),
        wrench_force_rms_calibrated_n: chosen_eval.residual_wrench.as_ref().map(|w| w.force_rms),
        all_models: runs
            .iter()
            .map(|r| model_summary(r.model.kind().name(), &r.evaluation, r.train.as_ref()))
            .chain(std::iter::once(model_summary("oracle", &oracle_eval, None)))
            .collect(),
        train_samples: train_set.len(),
        val_samples: val_set.len(),
    };
    let summary = Summary {
        version: tg_app::VERSION.to_string(),
        calibration,
        grasp: report::grasp_summary(&grasp, &setup),
        sim: SimSummary {
            real_time_factor: grasp.report.real_time_factor(),
            collect_sim_seconds: duration * sessions as f64,
            collect_wall_seconds: collect_wall,
        },
        paper: Some(PaperValues {
            v_dz: params.laws.v_dz,
            contact_time_s: 6.0,
            f_z_setpoint_n: -1.0 / params.laws.alpha_vz,
            tau_z_expected_nm: params.laws.beta_wz * (-1.0 / params.laws.alpha_vz),
            beta_wz_m: params.laws.beta_wz,
        }),
        files: {
            files.push("summary.json".into());
            files.push("report.md".into());
            files
        },
        wall_seconds: wall.elapsed().as_secs_f64(),
    };
    report::write_summary(&args.out.join("summary.json"), &summary)?;
    report::write_report(&args.out.join("report.md"), &summary)?;
    let g = &summary.grasp;
    println!(
        "grasp {}: contact at {}, f_z in the regulation window {} (set-point {:.2} N), controller ended '{}'",
        if g.success { "succeeded" } else { "FAILED" },
        g.contact_time_s.map_or("—".into(), |t| format!("{t:.2} s")),
        g.final_force_n.map_or("—".into(), |f| format!("{:.3} N", f[2])),
        -1.0 / params.laws.alpha_vz,
        g.final_status
    );
    println!(
        "calibration ({}): mean joint RMS {:.3} N m raw -> {:.3} N m calibrated",
        chosen_kind.name(),
        mean(&summary.calibration.rmse_raw_nm),
        mean(&summary.calibration.rmse_calibrated_nm)
    );
    println!(
        "wrote {} (report.md, summary.json, figures, run.mcap) in {:.0} s",
        args.out.display(),
        summary.wall_seconds
    );
    Ok(())
}

/// The learned kind (an MLP, not the physics baseline) whose held-out residual gives the
/// smallest hand force error.
fn best_kind(runs: &[tg_app::calibrate::CalibrationRun]) -> BiasKind {
    runs.iter()
        .filter(|r| !matches!(r.model.kind(), BiasKind::None | BiasKind::ModelBased))
        .min_by(|a, b| {
            let f = |r: &tg_app::calibrate::CalibrationRun| {
                r.evaluation
                    .residual_wrench
                    .as_ref()
                    .map_or(f64::INFINITY, |w| w.force_rms)
            };
            f(a).total_cmp(&f(b))
        })
        .map_or(BiasKind::PaperMlp, |r| r.model.kind())
}

fn mean(v: &[f64]) -> f64 {
    v.iter().sum::<f64>() / v.len().max(1) as f64
}
