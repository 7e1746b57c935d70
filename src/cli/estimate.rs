//! `tactile-grasp estimate`: the hand wrench and contact events of a recorded session.

use std::path::PathBuf;

use clap::Args;
use tg_app::estimate;

use super::shared;

#[derive(Debug, Args)]
pub(crate) struct EstimateArgs {
    /// The log: a ROS 2 bag (MCAP file or rosbag2 directory) of sensor_msgs/msg/JointState, or
    /// a recording of this project.
    #[arg(long)]
    pub(crate) data: PathBuf,
    /// The bias model (safetensors, from `tactile-grasp train`).
    #[arg(long)]
    pub(crate) model: PathBuf,
    #[command(flatten)]
    pub(crate) log: shared::LogArgs,
    /// The arm, when the model does not store it (an older network's file, or a model fitted to
    /// an external robot); a model that stores its robot uses it and refuses another.
    #[command(flatten)]
    pub(crate) arm: shared::ArmArgs,
    /// Controller parameter set name (default, table1, table1-published, experiment) or TOML
    /// file: the estimator's low-pass, threshold and tare, and the contact test's thresholds.
    #[arg(long, default_value = "default")]
    pub(crate) params: String,
    /// Output directory (estimate.mcap, estimate.csv), claimed as `grasp` claims its own: a
    /// folder of another command's outputs or a foreign non-empty one is refused.
    #[arg(long, default_value = "tactile-grasp-estimate")]
    pub(crate) out: PathBuf,
}

pub(crate) fn run(args: EstimateArgs, quiet: bool, cancel: &tg_app::Cancel) -> anyhow::Result<()> {
    let params = shared::load_params(&args.params)?;
    let (model, robot) = shared::model_and_robot(&args.model, &args.arm)?;
    // Claimed before the log is read, as `grasp` does: a demo's folder or a foreign one is
    // refused before the work, and the files in it must not block or overwrite an input.
    tg_app::output::claim_out_dir(&args.out, "estimate")?;
    let mcap = args.out.join("estimate.mcap");
    let csv = args.out.join("estimate.csv");
    let inputs = [
        (args.data.as_path(), "the log given with --data"),
        (args.model.as_path(), "the model given with --model"),
    ];
    tg_app::output::check_out_file(&mcap, "the estimate", &inputs)?;
    tg_app::output::check_out_file(&csv, "the estimate", &inputs)?;
    let log = shared::read_log(&args.data, &args.log, &robot, cancel)?;
    let run = estimate::estimate(&log, model, robot.clone(), &params)?;
    run.write_mcap(
        &mcap,
        &log,
        &robot,
        &[
            ("source".to_string(), args.data.display().to_string()),
            (
                "calibration_model".to_string(),
                args.model.display().to_string(),
            ),
            ("controller_params".to_string(), params.to_toml_string()),
        ],
    )?;
    run.write_csv(&csv)?;
    if !quiet {
        eprintln!(
            "estimator at {:.1} Hz (the median sample interval of the {} time); tare over the first {} samples ({:.2} s)",
            run.rate_hz,
            log.time_used.name(),
            run.tare_samples,
            run.tare_samples as f64 / run.rate_hz
        );
    }
    let contacts = run
        .events
        .iter()
        .filter(|e| e.kind == tg_recorder::GraspEventKind::Contact)
        .count();
    println!(
        "{} samples at {:.1} Hz, {} contact(s){}; wrote {} and {}",
        run.t.len(),
        run.rate_hz,
        contacts,
        run.events
            .first()
            .map_or(String::new(), |e| format!(", first at {:.3} s", e.t)),
        mcap.display(),
        csv.display()
    );
    Ok(())
}
