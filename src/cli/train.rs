//! `tactile-grasp train`: a bias model from a free-motion CSV or recording.

use std::path::PathBuf;

use anyhow::Context;
use clap::Args;
use tg_app::calibrate::calibrate_parallel_until;
use tg_calibration::{BiasKind, TrainConfig};

use super::holdout_args::HoldoutArgs;
use super::shared::{self, Kind};

#[derive(Debug, Args)]
pub(crate) struct TrainArgs {
    /// Free-motion data: a CSV with header `t,q1..qN,qd1..qdN,tau1..tauN` and optionally
    /// `qdd1..qddN` (SI units, N the arm's joints), a recording with `/joint_states`, or a ROS 2
    /// bag (MCAP file or rosbag2 directory) of sensor_msgs/msg/JointState with the joint torques
    /// in `effort` (docs/REAL_ARM.md).
    #[arg(long)]
    pub(crate) data: PathBuf,
    #[command(flatten)]
    pub(crate) log: shared::LogArgs,
    /// The arm (stored in the model file, so that `estimate` uses it and refuses another).
    #[command(flatten)]
    pub(crate) arm: shared::ArmArgs,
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
    /// Seed of the initialisation and the shuffle (not of the held-out data: see --holdout).
    #[arg(long, default_value_t = 0)]
    pub(crate) seed: u64,
    #[command(flatten)]
    pub(crate) holdout: HoldoutArgs,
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
    // The arm before the data: a URDF mistake should not wait for a large log to load.
    let (robot, source) = args.arm.arm()?;
    let dataset = shared::load_dataset(&args.data, &args.log, &robot, cancel)?;
    if dataset.dof() != robot.dof() {
        anyhow::bail!(
            "{} has {} joints, the arm '{}' ({}) has {}: {}",
            args.data.display(),
            dataset.dof(),
            robot.name(),
            args.arm
                .urdf
                .as_ref()
                .map_or("the bundled Mico".to_string(), |p| p.display().to_string()),
            robot.dof(),
            if args.arm.is_given() {
                "check --urdf, --base and --tip"
            } else {
                "name the arm with --urdf PATH --tip LINK"
            }
        );
    }
    // Before the split: the split's blocks assume time order too, and the file is named here.
    dataset
        .check_time_order("data set")
        .with_context(|| format!("training data {}", args.data.display()))?;
    let (train_set, val_set) = args.holdout.holdout().split(&dataset)?;
    if !quiet {
        // Also where the bars are hidden (a pipe, a log): what runs, and what Ctrl-C does.
        eprintln!(
            "training {} on {} samples (validating on {}: {}); Ctrl-C stops it and writes no model",
            kind.name(),
            train_set.len(),
            val_set.len(),
            args.holdout.holdout().describe()
        );
    }
    let bars = shared::TrainBars::new(quiet);
    let runs = calibrate_parallel_until(
        &[kind],
        &train_set,
        &val_set,
        &cfg,
        &robot,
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
    // The model file names its robot: the bundled Mico, or the URDF text and chain given.
    let model = run.model.clone().with_robot(&robot, source)?;
    model.save(&args.out)?;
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

#[cfg(test)]
mod tests {
    use clap::Parser;
    use tg_calibration::FreeMotionDataset;

    use crate::cli::{Args, Command};

    /// 30 s of a 2-joint log at 100 Hz.
    fn log() -> FreeMotionDataset {
        let t: Vec<f64> = (0..3000).map(|k| k as f64 / 100.0).collect();
        let q: Vec<f64> = t.iter().flat_map(|s| [s.sin(), s.cos()]).collect();
        let qd: Vec<f64> = t.iter().flat_map(|s| [s.cos(), -s.sin()]).collect();
        let tau = q.clone();
        FreeMotionDataset::from_columns(2, t, q, qd, tau).unwrap()
    }

    fn split_with(line: &str) -> (FreeMotionDataset, FreeMotionDataset) {
        let Command::Train(args) = Args::try_parse_from(line.split_whitespace())
            .unwrap()
            .command
        else {
            panic!("not train: {line}");
        };
        args.holdout.holdout().split(&log()).unwrap()
    }

    #[test]
    fn the_validation_rows_are_the_same_for_every_seed() {
        let base = "tactile-grasp train --data x.csv --kind residual-mlp --out m.safetensors";
        let (train1, val1) = split_with(&format!("{base} --seed 1"));
        for seed in [2, 3, 17] {
            let (train, val) = split_with(&format!("{base} --seed {seed}"));
            assert_eq!(val, val1, "seed {seed}");
            assert_eq!(train, train1, "seed {seed}");
        }
        assert_eq!(val1.len(), 600);
        // The seeded block shuffle that train used before did move them: the test can fail.
        let data = log();
        let (_, old1) = data.split(0.2, 500, 1).unwrap();
        let (_, old2) = data.split(0.2, 500, 2).unwrap();
        assert_ne!(old1.t(), old2.t());
        // --holdout last holds out the end of the log.
        let (_, last) = split_with(&format!("{base} --seed 1 --holdout last"));
        assert!(last.t().iter().all(|t| *t >= 0.8 * 29.99));
    }
}
