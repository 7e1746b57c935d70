//! `tactile-grasp train`: a bias model from a free-motion CSV or recording.

use std::path::PathBuf;

use clap::Args;
use tg_app::calibrate::{calibrate_parallel, SPLIT_BLOCK};
use tg_calibration::{BiasKind, TrainConfig};

use super::shared::{self, Kind};

#[derive(Debug, Args)]
pub(crate) struct TrainArgs {
    /// Free-motion data: a CSV with header `t,q1..q6,qd1..qd6,tau1..tau6` (SI units), a
    /// recording with `/joint_states`, or a ROS 2 bag (MCAP file or rosbag2 directory) of
    /// sensor_msgs/msg/JointState with the joint torques in `effort` (docs/REAL_ARM.md).
    #[arg(long)]
    pub(crate) data: PathBuf,
    #[command(flatten)]
    pub(crate) log: shared::LogArgs,
    /// Model kind.
    #[arg(long, value_enum, default_value = "paper-mlp")]
    pub(crate) kind: Kind,
    /// Output model (safetensors, PyTorch `nn.Sequential` layout; see crates/calibration/FORMAT.md).
    #[arg(long)]
    pub(crate) out: PathBuf,
    /// Training configuration (TOML, fields of `TrainConfig`); defaults: the paper's 50 epochs, batch 20, Adam.
    #[arg(long)]
    pub(crate) config: Option<PathBuf>,
    /// Epochs (overrides the configuration).
    #[arg(long)]
    pub(crate) epochs: Option<usize>,
    /// Seed of the split, the initialisation and the shuffle.
    #[arg(long, default_value_t = 0)]
    pub(crate) seed: u64,
    /// Held-out fraction for validation.
    #[arg(long, default_value_t = 0.2)]
    pub(crate) validation: f64,
}

pub(crate) fn run(args: TrainArgs, quiet: bool, cancel: &tg_app::Cancel) -> anyhow::Result<()> {
    let Some(kind) = args.kind.bias_kind() else {
        anyhow::bail!(
            "--kind oracle is the simulation's exact sensor model, not something to train"
        );
    };
    if kind == BiasKind::None {
        anyhow::bail!(
            "--kind none has nothing to train; choose model-based, paper-mlp or full-state-mlp"
        );
    }
    // The output first: a FIFO there would block only after the training, and the data file
    // named again as --out would be lost.
    let mut inputs = vec![(args.data.as_path(), "the training data given with --data")];
    if let Some(config) = &args.config {
        inputs.push((config, "the training configuration given with --config"));
    }
    tg_app::output::check_out_file(&args.out, "the model", &inputs)?;
    // The configuration next: a mistake in it should not wait for a large log to load.
    let mut cfg = match &args.config {
        // The errors name the file and the field.
        Some(path) => TrainConfig::from_toml_file(path)?,
        None => TrainConfig::default(),
    };
    let dataset = shared::load_dataset(&args.data, &args.log, cancel)?;
    cfg.seed = args.seed;
    if let Some(e) = args.epochs {
        cfg.epochs = e;
        cfg.validate()?;
    }
    let (train_set, val_set) = dataset.split(args.validation, SPLIT_BLOCK, args.seed)?;
    let bars = shared::TrainBars::new(quiet);
    let runs = calibrate_parallel(
        &[kind],
        &train_set,
        &val_set,
        &cfg,
        &tg_kinematics::Robot::mico(),
        &|event| bars.update(event),
    )?;
    let run = &runs[0];
    run.model.save(&args.out)?;
    let e = &run.evaluation;
    println!("{} model written to {}", kind.name(), args.out.display());
    print!("{}", e.rms_summary());
    if let Some(t) = &run.train {
        println!(
            "{} samples, {} epochs in {:.1} s ({:.0} samples/s)",
            t.train_samples, t.epochs_run, t.train_seconds, t.samples_per_second
        );
    }
    Ok(())
}
