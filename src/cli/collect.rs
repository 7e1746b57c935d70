//! `tactile-grasp collect`: free-motion calibration data from the simulation.

use std::path::PathBuf;

use clap::Args;
use tactile_grasp::pipeline;
use tg_sim::{ExcitationPlan, SimConfig};

use super::shared::Rate;

#[derive(Debug, Args)]
pub struct CollectArgs {
    /// Output CSV (`t,q1..q6,qd1..qd6,tau1..tau6`, SI units).
    #[arg(long)]
    pub out: PathBuf,
    /// Simulated seconds of excitation.
    #[arg(long, default_value_t = 90.0)]
    pub duration: f64,
    /// Seed of the excitation waypoints and the sensor noise.
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    /// Sample rate (the control rate).
    #[arg(long, value_enum, default_value = "1000")]
    pub rate: Rate,
}

pub fn run(args: CollectArgs, quiet: bool) -> anyhow::Result<()> {
    let config = SimConfig {
        control_rate_hz: args.rate.hz(),
        ..Default::default()
    };
    let plan = ExcitationPlan {
        duration: args.duration,
        seed: args.seed,
        ..Default::default()
    };
    if !quiet {
        eprintln!("collecting {:.0} s of free motion...", args.duration);
    }
    let (dataset, log) = pipeline::collect(&config, &plan)?;
    dataset.save_csv(&args.out)?;
    let s = dataset.summary();
    println!(
        "wrote {} samples ({} rows touched the table) to {}",
        dataset.len(),
        log.contact_rows,
        args.out.display()
    );
    if !quiet {
        super::shared::print_summary(&s);
    }
    Ok(())
}
