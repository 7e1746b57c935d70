//! `tactile-grasp collect`: free-motion calibration data from the simulation.

use std::path::PathBuf;

use clap::{Args, ValueEnum};
use tactile_grasp::pipeline;
use tg_sim::{scene_configurations, ExcitationPlan, ObjectSet, SimConfig};

use super::shared::{self, Rate};

/// Which excitation to run.
#[derive(Clone, Copy, Debug, PartialEq, Eq, ValueEnum)]
pub enum Excitation {
    /// Sweeps about the grasp pose, then random multi-joint moves (`ExcitationPlan::default`).
    Default,
    /// Single-joint sweeps about the grasp pose only: the paper's per-joint assumption.
    Sweeps,
    /// Sweeps about representative scene configurations of `--objects`, a tour through every
    /// start, contact and lift configuration at the approach's slow speeds, then random moves.
    Covering,
}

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
    /// The excitation.
    #[arg(long, value_enum, default_value = "default")]
    pub excitation: Excitation,
    /// Object set whose scenes `--excitation covering` covers.
    #[arg(long)]
    pub objects: Option<PathBuf>,
}

pub fn run(args: CollectArgs, quiet: bool) -> anyhow::Result<()> {
    let config = SimConfig {
        control_rate_hz: args.rate.hz(),
        ..Default::default()
    };
    let plan = match args.excitation {
        Excitation::Default => ExcitationPlan {
            duration: args.duration,
            ..Default::default()
        },
        Excitation::Sweeps => ExcitationPlan::single_joint_sweeps(args.duration),
        Excitation::Covering => {
            let path = args
                .objects
                .clone()
                .unwrap_or_else(|| shared::data_file("objects/bench.toml"));
            let set = ObjectSet::from_file(&path)?;
            let objects: Vec<_> = set.entries.iter().map(|e| e.object.clone()).collect();
            ExcitationPlan::covering(
                &scene_configurations(&objects, 4, args.seed)?,
                args.duration,
            )?
        }
    };
    let plan = ExcitationPlan {
        seed: args.seed,
        ..plan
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
