//! Evaluates a saved bias model on other free-motion data: the held-out blocks of a CSV, split
//! exactly as `tactile-grasp train` splits it (fraction 0.2, 500-sample blocks, seed 0 by
//! default), so that a model trained on one excitation is scored on the same samples as a model
//! trained on the other.
//!
//! `cargo run --release -p tg-calibration --example diag_evaluate -- MODEL.safetensors DATA.csv [fraction=0.2] [block=500] [seed=0]`
//! (fraction 0 scores every sample).

use tg_calibration::{evaluate, AnyBiasModel, FreeMotionDataset};
use tg_kinematics::Robot;

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let (Some(model_path), Some(data_path)) = (args.first(), args.get(1)) else {
        return Err("usage: evaluate MODEL.safetensors DATA.csv [fraction] [block] [seed]".into());
    };
    let fraction: f64 = args.get(2).map_or(Ok(0.2), |a| a.parse())?;
    let block: usize = args.get(3).map_or(Ok(500), |a| a.parse())?;
    let seed: u64 = args.get(4).map_or(Ok(0), |a| a.parse())?;
    let model = AnyBiasModel::load(model_path)?;
    let data = FreeMotionDataset::load_csv(data_path)?;
    let scored = if fraction > 0.0 {
        data.split(fraction, block, seed)?.1
    } else {
        data
    };
    let robot = Robot::mico();
    let e = evaluate(&model, &scored, Some(&robot))?;
    println!(
        "{} model on {} samples of {data_path}",
        model.kind().name(),
        e.samples
    );
    print!("{}", e.rms_summary());
    Ok(())
}
