//! `tactile-grasp train`: a bias model from a free-motion CSV or recording.

use std::path::PathBuf;

use anyhow::Context;
use clap::Args;
use tg_app::calibrate::{calibrate_parallel_until, SPLIT_BLOCK};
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
    /// Epochs of the kind trained (overrides the configuration): `epochs` of paper-mlp and
    /// full-state-mlp, `residual_epochs` of residual-mlp; an error for model-based, which is
    /// fitted in one pass.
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
    if let Some(e) = args.epochs {
        set_epochs(&mut cfg, kind, e)?;
    }
    cfg.seed = args.seed;
    let dataset = shared::load_dataset(&args.data, &args.log, cancel)?;
    // Before the split: the split's blocks assume time order too, and the file is named here.
    dataset
        .check_time_order("data set")
        .with_context(|| format!("training data {}", args.data.display()))?;
    let (train_set, val_set) = dataset.split(args.validation, SPLIT_BLOCK, args.seed)?;
    if !quiet {
        // Also where the bars are hidden (a pipe, a log): what runs, and what Ctrl-C does.
        eprintln!(
            "training {} on {} samples (validating on {}); Ctrl-C stops it and writes no model",
            kind.name(),
            train_set.len(),
            val_set.len()
        );
    }
    let bars = shared::TrainBars::new(quiet);
    let runs = calibrate_parallel_until(
        &[kind],
        &train_set,
        &val_set,
        &cfg,
        &tg_kinematics::Robot::mico(),
        cancel,
        &|event| bars.update(event),
    )
    .with_context(|| format!("training on {}", args.data.display()))?;
    let run = &runs[0];
    let report = run.train.as_ref();
    // A model stopped between epochs is complete but not the one asked for: nothing is
    // written, so that a file at --out is always a finished training.
    if cancel.is_cancelled() || report.is_some_and(|t| t.cancelled) {
        let done = report.map_or(0, |t| t.epochs_run);
        let planned = report
            .and_then(|t| t.history.last())
            .map_or(cfg.epochs_of(kind), |e| e.epochs);
        anyhow::bail!(
            "interrupted after epoch {done} of {planned}: no model written to {}",
            args.out.display()
        );
    }
    for w in report.iter().flat_map(|t| &t.warnings) {
        eprintln!("warning: {w}");
    }
    run.model.save(&args.out)?;
    let e = &run.evaluation;
    println!("{} model written to {}", kind.name(), args.out.display());
    print!("{}", e.rms_summary());
    if e.residual_wrench.is_none() {
        println!(
            "as a hand wrench error: not available (all {} validation samples are near a singular configuration)",
            e.samples
        );
    }
    if let Some(t) = report {
        // The residual kind may train a pilot ensemble (for the gain of its correction) before
        // the one kept: its epochs then count twice.
        let pilot = if kind == BiasKind::ResidualMlp && t.epochs_run > cfg.residual_epochs {
            format!(
                " ({} of a pilot ensemble for the residual gain, then {})",
                t.epochs_run - cfg.residual_epochs,
                cfg.residual_epochs
            )
        } else {
            String::new()
        };
        println!(
            "{} samples, {} epochs{pilot} in {:.1} s ({:.0} samples/s)",
            t.train_samples, t.epochs_run, t.train_seconds, t.samples_per_second
        );
    }
    Ok(())
}

/// `--epochs` sets the epochs of the kind being trained, and is refused where there are none:
/// a flag that does not apply must not be ignored.
fn set_epochs(cfg: &mut TrainConfig, kind: BiasKind, epochs: usize) -> anyhow::Result<()> {
    match kind {
        BiasKind::PaperMlp | BiasKind::FullStateMlp => cfg.epochs = epochs,
        BiasKind::ResidualMlp | BiasKind::MotionResidual => cfg.residual_epochs = epochs,
        BiasKind::ModelBased | BiasKind::None | BiasKind::Identified => anyhow::bail!(
            "--epochs does not apply to --kind {}: it is a least-squares fit in one pass, without epochs",
            kind.name()
        ),
    }
    cfg.validate().context("--epochs")?;
    Ok(())
}
