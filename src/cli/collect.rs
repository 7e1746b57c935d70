//! `tactile-grasp collect`: free-motion calibration data from the simulation.

use std::path::PathBuf;

use std::path::Path;

use clap::{Args, ValueEnum};
use tg_kinematics::Robot;
use tg_recorder::{JointStatesSample, JointTorquesSample, JointVector, Recorder};
use tg_sim::FreeMotionLog;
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
}

pub(crate) fn run(args: CollectArgs, quiet: bool, cancel: &tg_app::Cancel) -> anyhow::Result<()> {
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
    let format = OutFormat::of(&args.out)?;
    let objects = args
        .objects
        .as_deref()
        .map(|o| (o, "the object set given with --objects"));
    tg_app::output::check_out_file(&args.out, "the samples", objects.as_slice())?;
    if !quiet {
        eprintln!("collecting {:.0} s of free motion...", args.duration);
    }
    let (dataset, log) = tg_app::collect::collect(&config, &plan, cancel)?;
    match format {
        OutFormat::Csv => dataset.save_csv(&args.out)?,
        OutFormat::Mcap => write_mcap(&args.out, &log, args.seed)?,
    }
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

/// What `--out` names, by its extension.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum OutFormat {
    Csv,
    Mcap,
}

impl OutFormat {
    fn of(path: &Path) -> anyhow::Result<Self> {
        match path.extension().and_then(|e| e.to_str()) {
            Some("csv") => Ok(OutFormat::Csv),
            Some("mcap") => Ok(OutFormat::Mcap),
            other => anyhow::bail!(
                "--out {}: the extension {} is neither .csv nor .mcap; name the file for the format wanted",
                path.display(),
                other.map_or("(none)".to_string(), |e| format!(".{e}"))
            ),
        }
    }
}

/// The free-motion log as a recording: q, qd, tau_s on `/joint_states`, the measured and the
/// true transmitted torques on `/joint_torques` (no calibration ran: bias and interaction are
/// unknown, and nothing is touched on purpose, so no external torque is claimed either).
fn write_mcap(path: &Path, log: &FreeMotionLog, seed: u64) -> anyhow::Result<()> {
    let robot = Robot::mico();
    let names: Vec<&str> = robot.joints().iter().map(|j| j.name.as_str()).collect();
    let mut rec = Recorder::builder(names.iter().copied())
        .hand_frame(robot.tip_link())
        .run_info("program", "tactile-grasp collect")
        .run_info("program_version", tg_app::VERSION)
        .run_info("seed", seed.to_string())
        .run_info("control_rate_hz", log.rate_hz.to_string())
        .create(path)?;
    let n = names.len();
    for k in 0..log.rows {
        let t_ns = tg_recorder::secs_to_ns(log.t[k]);
        let tau = FreeMotionLog::row(&log.tau_measured, k);
        rec.record_joint_states(&JointStatesSample::new(
            t_ns,
            FreeMotionLog::row(&log.q, k),
            FreeMotionLog::row(&log.qd, k),
            tau,
        )?)?;
        rec.record_joint_torques(&JointTorquesSample {
            t_ns,
            measured: JointVector::from_slice("measured", tau)?,
            bias: JointVector::unknown(n),
            interaction: JointVector::unknown(n),
            true_transmitted: JointVector::from_slice(
                "true_transmitted",
                FreeMotionLog::row(&log.tau_true, k),
            )?,
            true_external: JointVector::unknown(n),
        })?;
    }
    rec.finish()?;
    Ok(())
}
