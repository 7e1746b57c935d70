//! `tactile-grasp demo`: the paper end to end ([`tg_app::demo::run_demo`]); this module parses
//! its arguments, shows its progress and prints its outcome.

use std::path::PathBuf;

use anyhow::Context;
use clap::Args;
use tg_app::demo::{run_demo, DemoConfig, DemoProgress, DEMO_OBJECT};
use tg_app::stats::mean;
use tg_controller::ClosingRule;
use tg_sim::ObjectSpec;

use super::shared::{self, Kind, Rate};

#[derive(Debug, Args)]
pub(crate) struct DemoArgs {
    /// Output directory.
    #[arg(long, default_value = "tactile-grasp-out")]
    pub(crate) out: PathBuf,
    /// A shortened run (short data collection, few epochs): for tests and a first look.
    #[arg(long)]
    pub(crate) quick: bool,
    /// Seed of the data collection, the training and the grasp.
    #[arg(long, default_value_t = 0)]
    pub(crate) seed: u64,
    /// Control rate of the grasp.
    #[arg(long, value_enum, default_value = "1000")]
    pub(crate) rate: Rate,
    /// The calibration the grasp uses (all kinds are trained and reported); default: the
    /// learned kind with the smallest held-out hand-force error.
    #[arg(long, value_enum)]
    pub calibration: Option<Kind>,
    /// Object scene: a bundled scene's name or a TOML file (default: the paper's 0.35 kg can against a low stop rail, which takes the
    /// paper's 2.5 N push; see docs/DEMO.md).
    #[arg(long)]
    pub(crate) object: Option<PathBuf>,
    /// Controller parameter set name or TOML file.
    #[arg(long, default_value = "default")]
    pub(crate) params: String,
    /// Closing rule of the grasp: `regulated` (the paper's experiment: approach, overshoot,
    /// force regulation, then closing once it has settled) or `latched` (close on the first
    /// contact, the fast rule for objects that cannot take the force).
    #[arg(long, default_value = "regulated", value_parser = ["regulated", "latched", "params"])]
    pub(crate) rule: String,
    /// Simulated seconds of free-motion data per session (default 300, or 20 with --quick).
    #[arg(long)]
    pub(crate) collect_seconds: Option<f64>,
    /// Training epochs (default: the paper's 50, or 5 with --quick).
    #[arg(long)]
    pub(crate) epochs: Option<usize>,
}

pub(crate) fn run(args: DemoArgs, quiet: bool, cancel: &tg_app::Cancel) -> anyhow::Result<()> {
    let object_path = args.object.clone().unwrap_or_else(|| DEMO_OBJECT.into());
    let calibration = match args.calibration {
        Some(kind) => Some(kind.bias_kind().context(
            "--calibration oracle is for `bench`; the demo grasps with a trained model",
        )?),
        None => None,
    };
    // The full run's excitation covers every benchmark scene's configurations
    // (docs/CALIBRATION.md); the quick run keeps the plain sweeps about the grasp pose.
    let coverage = if args.quick {
        Vec::new()
    } else {
        let set = shared::object_set(None)?;
        set.entries.into_iter().map(|e| e.object).collect()
    };
    let config = DemoConfig {
        out: args.out.clone(),
        object: ObjectSpec::from_name_or_file(&object_path)?,
        coverage,
        params: shared::load_params(&args.params)?,
        rule: match args.rule.as_str() {
            "regulated" => Some(ClosingRule::Regulated),
            "latched" => Some(ClosingRule::Latched),
            _ => None,
        },
        quick: args.quick,
        seed: args.seed,
        rate_hz: args.rate.hz(),
        calibration,
        collect_seconds: args.collect_seconds,
        epochs: args.epochs,
    };
    let bars = shared::TrainBars::new(quiet);
    let summary = run_demo(
        &config,
        &|event| match event {
            DemoProgress::Stage(message) if !quiet => eprintln!("{message}"),
            DemoProgress::Stage(_) => {}
            DemoProgress::Training(event) => bars.update(event),
        },
        cancel,
    )?;
    let g = &summary.grasp;
    if let Some(i) = &summary.interrupted {
        // main.rs turns the cancelled run into exit code 130.
        eprintln!(
            "interrupted (Ctrl-C) at t = {:.3} s, during {}: the partial results (report.md, \
             summary.json, run.mcap) are in {}",
            i.at_sim_time_s,
            i.phase,
            args.out.display()
        );
        return Ok(());
    }
    let setpoint = summary
        .paper
        .as_ref()
        .map_or(f64::NAN, |p| p.f_z_setpoint_n);
    println!(
        "grasp {}: contact at {}, f_z in the regulation window {} (set-point {setpoint:.2} N), controller ended '{}'",
        if g.success { "succeeded" } else { "FAILED" },
        g.contact_time_s.map_or("—".into(), |t| format!("{t:.2} s")),
        g.final_force_n.map_or("—".into(), |f| format!("{:.3} N", f[2])),
        g.final_status
    );
    println!(
        "calibration ({}): mean joint RMS {:.3} N m raw -> {:.3} N m calibrated",
        summary.calibration.model,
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
