//! `tactile-grasp grasp`: one episode with a chosen model, object and parameters.

use std::path::PathBuf;

use clap::Args;
use tg_app::grasp::GraspSetup;
use tg_app::report::{self, Summary};
use tg_calibration::{AnyBiasModel, NoBias};
use tg_kinematics::Robot;
use tg_sim::{ObjectSpec, SimConfig};

use super::shared::{self, Rate};

#[derive(Debug, Args)]
pub(crate) struct GraspArgs {
    /// Object scene: a bundled scene's name (e.g. `soda_can_backstop`) or a TOML file (see
    /// docs/SIMULATION.md).
    #[arg(long)]
    pub(crate) object: PathBuf,
    /// A trained bias model (safetensors). Without it, `--calibration none` is required.
    #[arg(long, conflicts_with = "calibration")]
    pub(crate) model: Option<PathBuf>,
    /// Run without a model: `none` uses the raw sensor torques.
    #[arg(long, value_parser = ["none"])]
    pub(crate) calibration: Option<String>,
    /// Controller parameter set name (default, table1, table1-published, experiment) or TOML file.
    #[arg(long, default_value = "default")]
    pub(crate) params: String,
    /// Seed of the start pose and the sensor noise.
    #[arg(long, default_value_t = 0)]
    pub(crate) seed: u64,
    /// Control rate.
    #[arg(long, value_enum, default_value = "1000")]
    pub(crate) rate: Rate,
    /// Longest episode, s.
    #[arg(long, default_value_t = 60.0)]
    pub(crate) max_time: f64,
    /// Output directory (run.mcap, grasp_profiles.svg, summary.json, report.md). Default: a
    /// folder per object and seed, `tactile-grasp-out/grasp-<object>-seed<seed>`, beside (never
    /// among) a demo's outputs. A folder of another command's outputs is refused.
    #[arg(long)]
    pub(crate) out: Option<PathBuf>,
}

pub(crate) fn run(args: GraspArgs, _quiet: bool, cancel: &tg_app::Cancel) -> anyhow::Result<()> {
    let wall = std::time::Instant::now();
    let object = ObjectSpec::from_name_or_file(&args.object)?;
    let params = shared::load_params(&args.params)?;
    let model = match (&args.model, args.calibration.as_deref()) {
        (Some(path), _) => AnyBiasModel::load_with_robot(path, &Robot::mico())?,
        (None, Some("none")) => AnyBiasModel::None(NoBias::new(vec![0.0; 6])),
        _ => anyhow::bail!("give --model FILE (from `tactile-grasp train`) or --calibration none"),
    };
    let out = args
        .out
        .clone()
        .unwrap_or_else(|| default_out(&args.object, args.seed));
    tg_app::output::claim_out_dir(&out, "grasp")?;
    let setup = GraspSetup {
        object,
        seed: args.seed,
        sim: SimConfig {
            control_rate_hz: args.rate.hz(),
            ..Default::default()
        },
        params: params.clone(),
        max_time: args.max_time,
    };
    let kind = model.kind().name().to_string();
    let run = tg_app::grasp::grasp_with_run_info(
        &setup,
        model,
        Some(&out.join("run.mcap")),
        &[(
            "calibration_model".to_string(),
            args.model
                .as_ref()
                .map_or(kind.clone(), |p| p.display().to_string()),
        )],
        cancel,
    )?;
    tg_app::plots::grasp_profiles(
        &out.join("grasp_profiles.svg"),
        &run,
        &params,
        &format!("Grasp of '{}'", setup.object.name),
    )?;
    let summary = Summary {
        version: tg_app::VERSION.to_string(),
        grasp: report::grasp_summary(&run, &setup),
        sim: report::SimSummary {
            real_time_factor: run.report.real_time_factor(),
            ..Default::default()
        },
        calibration: report::CalibrationSummary {
            model: kind,
            ..Default::default()
        },
        paper: None,
        files: vec![
            "run.mcap".into(),
            "grasp_profiles.svg".into(),
            "summary.json".into(),
            "report.md".into(),
        ],
        wall_seconds: wall.elapsed().as_secs_f64(),
        interrupted: report::Interruption::of_grasp(&run, wall.elapsed().as_secs_f64()),
    };
    report::write_summary(&out.join("summary.json"), &summary)?;
    report::write_report(&out.join("report.md"), &summary)?;
    let g = &summary.grasp;
    if let Some(i) = &summary.interrupted {
        // main.rs turns the cancelled run into exit code 130.
        eprintln!(
            "interrupted (Ctrl-C) at t = {:.3} s, during {}: the partial results are in {}",
            i.at_sim_time_s,
            i.phase,
            out.display()
        );
        return Ok(());
    }
    println!(
        "{}: success {}, contact {}, grasp {}, controller '{}', real-time factor {:.1}; wrote {}",
        g.object,
        g.success,
        g.contact_time_s.map_or("—".into(), |t| format!("{t:.2} s")),
        g.grasp_time_s.map_or("—".into(), |t| format!("{t:.2} s")),
        g.final_status,
        summary.sim.real_time_factor,
        out.display()
    );
    Ok(())
}

/// `tactile-grasp-out/grasp-<object file stem>-seed<seed>`.
fn default_out(object: &std::path::Path, seed: u64) -> PathBuf {
    let stem = object
        .file_stem()
        .map_or_else(|| "object".into(), |s| s.to_string_lossy().into_owned());
    PathBuf::from("tactile-grasp-out").join(format!("grasp-{stem}-seed{seed}"))
}
