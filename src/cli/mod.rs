//! Argument parsing and dispatch, one module per subcommand.

mod bench;
mod bench_real;
mod collect;
mod demo;
mod estimate;
mod evaluate;
mod grasp;
mod holdout_args;
mod inspect;
mod progress;
mod shared;
mod train;

use clap::{Parser, Subcommand};

/// Grasping with joint-torque tactile sensing and deep calibration (Baghbahari & Behal),
/// on a simulated Kinova Mico.
#[derive(Debug, Parser)]
#[command(name = "tactile-grasp", version, about, long_about = None)]
pub(crate) struct Args {
    /// No progress bars (they are off anyway when stderr is not a terminal).
    #[arg(long, global = true)]
    pub(crate) quiet: bool,
    #[command(subcommand)]
    pub(crate) command: Command,
}

/// The subcommands.
#[derive(Debug, Subcommand)]
pub(crate) enum Command {
    /// The whole paper: collect free-motion data, train the deep calibration, report its fit,
    /// grasp the soda can with the tactile controller; figures, recording and report in --out.
    Demo(demo::DemoArgs),
    /// Collect free-motion calibration data in the simulation (CSV or MCAP).
    Collect(collect::CollectArgs),
    /// Train a bias model from a free-motion CSV or recording; write safetensors.
    Train(train::TrainArgs),
    /// One grasp episode with a given model, object and parameters.
    Grasp(grasp::GraspArgs),
    /// Randomised grasp trials over an object set for each calibration mode, z-rotation law and
    /// control rate.
    Bench(bench::BenchArgs),
    /// Every bias kind trained and scored on the real arms' free-motion logs (Franka first
    /// 80 % / last 20 %, KUKA run 1 / run 2), beside the published figures, with a learning
    /// curve; bench_real.json and SVG figures in --out.
    BenchReal(bench_real::BenchRealArgs),
    /// Summarise a recording or a ROS 2 bag.
    Inspect(inspect::InspectArgs),
    /// A bias model on a free-motion log (a CSV, a real arm's log): per-joint torque RMS and
    /// nMSE, the hand wrench in free motion, sigma coverage; evaluation.json in --out.
    Evaluate(evaluate::EvaluateArgs),
    /// The hand wrench (with sigma) and contact events of a recorded session (a ROS 2 bag of
    /// JointState or a recording), from a bias model: MCAP for Foxglove and CSV.
    Estimate(estimate::EstimateArgs),
}

/// Runs a parsed command line. `cancel` (Ctrl-C) ends a running grasp episode or benchmark at its
/// next control period, its recording finished.
pub(crate) fn run(args: Args, cancel: &tg_app::Cancel) -> anyhow::Result<()> {
    match args.command {
        Command::Demo(a) => demo::run(a, args.quiet, cancel),
        Command::Collect(a) => collect::run(a, args.quiet, cancel),
        Command::Train(a) => train::run(a, args.quiet, cancel),
        Command::Grasp(a) => grasp::run(a, args.quiet, cancel),
        Command::Bench(a) => bench::run(a, args.quiet, cancel),
        Command::BenchReal(a) => bench_real::run(a, args.quiet, cancel),
        Command::Inspect(a) => inspect::run(a, cancel),
        Command::Estimate(a) => estimate::run(a, args.quiet, cancel),
        Command::Evaluate(a) => evaluate::run(a, args.quiet, cancel),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_subcommand_parses() {
        for line in [
            "tactile-grasp demo --quick",
            "tactile-grasp collect --out x.csv --duration 5",
            "tactile-grasp train --data x.csv --kind paper-mlp --out m.safetensors",
            "tactile-grasp grasp --object soda_can --calibration none",
            "tactile-grasp grasp --object crates/sim/data/objects/soda_can.toml --calibration none",
            "tactile-grasp bench --objects bench_small --trials 2",
            "tactile-grasp bench-real --out o",
            "tactile-grasp bench-real --out o --data d --panda-urdf p.urdf --kinds identified,residual-mlp --quick",
            "tactile-grasp inspect run.mcap",
            "tactile-grasp inspect --json run.mcap",
            "tactile-grasp train --data bag --topic /m1n6s200_driver/out/joint_state --time log --out m.safetensors",
            "tactile-grasp estimate --data bag.mcap --model m.safetensors --params table1 --out o",
            "tactile-grasp train --data x.csv --urdf panda.urdf --tip panda_hand_tcp --out m.safetensors",
            "tactile-grasp train --data x.csv --urdf kuka.urdf --base lwr_base_link --tip lwr_7_link --out m",
            "tactile-grasp estimate --data b.mcap --model m --urdf kuka.urdf --tip lwr_7_link",
            "tactile-grasp collect --out x.csv --urdf mico.urdf --tip m1n6s200_end_effector",
            "tactile-grasp evaluate --model m.safetensors --data franka/ --out e --urdf panda.urdf --tip panda_hand_tcp --subset validation --holdout last",
            "tactile-grasp train --data x.npz --kind model-based --out m.safetensors --urdf a.urdf --tip hand --holdout last --block-seconds 2",
        ] {
            Args::try_parse_from(line.split_whitespace()).unwrap_or_else(|e| panic!("{line}: {e}"));
        }
    }

    #[test]
    fn bad_arguments_are_rejected() {
        assert!(Args::try_parse_from(["tactile-grasp", "train", "--kind", "paper-mlp"]).is_err());
        assert!(Args::try_parse_from(["tactile-grasp", "grasp", "--rate", "fast"]).is_err());
        assert!(Args::try_parse_from(["tactile-grasp", "fly"]).is_err());
        // --tip and --base name links of --urdf: alone they are refused.
        for flag in ["--tip", "--base"] {
            assert!(Args::try_parse_from([
                "tactile-grasp",
                "train",
                "--data",
                "x.csv",
                "--out",
                "m",
                flag,
                "link"
            ])
            .is_err());
        }
        assert!(Args::try_parse_from(["tactile-grasp", "estimate", "--data", "b.mcap"]).is_err());
        assert!(Args::try_parse_from([
            "tactile-grasp",
            "train",
            "--data",
            "b",
            "--out",
            "m",
            "--time",
            "wall"
        ])
        .is_err());
    }
}
