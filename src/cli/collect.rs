//! `tactile-grasp collect`: free-motion calibration data from the simulation.

use std::path::PathBuf;

use clap::{Args, ValueEnum};
use tg_sim::{scene_configurations, ExcitationPlan, SimConfig};

use super::shared::{self, Rate};

/// Which excitation to run.
#[derive(Clone, Copy, Debug, PartialEq, Eq, ValueEnum)]
pub(crate) enum Excitation {
    /// Sweeps about the grasp pose, then random multi-joint moves (`ExcitationPlan::default`).
    Default,
    /// Single-joint sweeps about the grasp pose only: the paper's per-joint assumption.
    Sweeps,
    /// Sweeps about representative scene configurations of `--objects`, a tour through every
    /// start, contact and lift configuration at the approach's slow speeds, then random moves.
    Covering,
}

#[derive(Debug, Args)]
pub(crate) struct CollectArgs {
    /// Output: `.csv` (`t,q1..q6,qd1..qd6,tau1..tau6`, SI units) or `.mcap` (a recording with
    /// `/joint_states` and `/joint_torques`, which `train --data` reads and Foxglove opens).
    #[arg(long)]
    pub(crate) out: PathBuf,
    /// Simulated seconds of excitation.
    #[arg(long, default_value_t = 90.0)]
    pub(crate) duration: f64,
    /// Seed of the excitation waypoints and the sensor noise.
    #[arg(long, default_value_t = 0)]
    pub(crate) seed: u64,
    /// Sample rate (the control rate).
    #[arg(long, value_enum, default_value = "1000")]
    pub(crate) rate: Rate,
    /// The excitation.
    #[arg(long, value_enum, default_value = "default")]
    pub excitation: Excitation,
    /// Object set whose scenes `--excitation covering` covers: a bundled set's name (default
    /// `bench`) or a set file.
    #[arg(long)]
    pub(crate) objects: Option<PathBuf>,
    /// The arm. The simulation models the bundled Kinova Mico only, so another arm is refused
    /// (record its free motion on the real arm instead and give it to `train --data`).
    #[command(flatten)]
    pub(crate) arm: shared::ArmArgs,
}

pub(crate) fn run(args: CollectArgs, quiet: bool, cancel: &tg_app::Cancel) -> anyhow::Result<()> {
    if args.arm.is_given() {
        let robot = args.arm.robot()?;
        tg_app::collect::check_simulated_arm(&robot)?;
    }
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
            let set = shared::object_set(args.objects.as_deref())?;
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
    // Checked before the minutes of simulation, not after.
    let format = tg_app::collect::CollectFormat::of(&args.out)?;
    let objects = args
        .objects
        .as_deref()
        .map(|o| (o, "the object set given with --objects"));
    tg_app::output::check_out_file(&args.out, "the samples", objects.as_slice())?;
    if !quiet {
        eprintln!(
            "collecting {:.0} s of free motion into {}...",
            args.duration,
            args.out.display()
        );
    }
    let run_info = [
        ("program", "tactile-grasp collect".to_string()),
        ("program_version", tg_app::VERSION.to_string()),
        ("seed", args.seed.to_string()),
    ];
    let mut done =
        tg_app::collect::collect_to_file(&config, &plan, cancel, &args.out, format, &run_info)?;
    let Some(log) = done.log.take() else {
        // main.rs turns the cancelled run into exit code 130.
        eprintln!(
            "interrupted after {} samples ({:.3} s of motion, of {:.0} s planned); the samples so \
             far are in {}",
            done.samples,
            done.seconds,
            done.planned_s,
            done.path.display()
        );
        return Ok(());
    };
    println!(
        "wrote {} samples ({} rows touched the table) to {}",
        done.samples,
        log.contact_rows,
        args.out.display()
    );
    if !quiet {
        // The log's columns move into the data set: one copy of the samples at the peak.
        let dataset = tg_app::collect::dataset_from_log_owned(log)?;
        super::shared::print_summary(&dataset.summary());
    }
    Ok(())
}
