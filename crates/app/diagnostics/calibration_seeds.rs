//! The calibration table of `docs/CALIBRATION.md`: every model kind trained with several seeds
//! on the demo's data, scored on the interleaved held-out blocks and on the far split, as a
//! ratio to the oracle (the simulated sensor's exact deterministic bias), with sigma coverage.
//!
//! `cargo run --release -p tg-app --example diag_calibration_seeds -- [seeds=5] [collect_seconds=300] [kinds] [recording_seed=0]`
//!
//! `kinds` is a comma-separated list (default: model-based, paper-mlp, full-state-mlp,
//! residual-mlp). `recording_seed` seeds the free-motion recording (0 is the demo's); the far
//! split's ratio to the oracle depends on it more than on the training seed.
//!
//! Writes nothing; prints a markdown table.

use tg_app::calibrate::calibrate;
use tg_app::oracle::OracleBias;
use tg_calibration::{evaluate, BiasKind, Evaluation, FreeMotionDataset, TrainConfig};
use tg_kinematics::Robot;
use tg_sim::{ObjectSet, SimConfig};

fn force(e: &Evaluation) -> f64 {
    e.residual_wrench.as_ref().map_or(f64::NAN, |w| w.force_rms)
}

fn mean_sd(v: &[f64]) -> (f64, f64) {
    let n = v.len() as f64;
    let m = v.iter().sum::<f64>() / n;
    let var = v.iter().map(|x| (x - m).powi(2)).sum::<f64>() / (n - 1.0).max(1.0);
    (m, var.sqrt())
}

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let seeds: u64 = args.first().map_or(Ok(5), |a| a.parse())?;
    let duration: f64 = args
        .get(1)
        .map_or(Ok(tg_app::collect::CALIBRATION_SESSION_SECONDS), |a| {
            a.parse()
        })?;
    let recording_seed: u64 = args.get(3).map_or(Ok(0), |a| a.parse())?;
    let set = ObjectSet::bundled("bench")?;
    let sim = SimConfig::default();
    let data = tg_app::collect::collect_covering(
        &sim,
        &set,
        duration,
        recording_seed,
        &tg_app::Cancel::new(),
    )?;
    let robot = Robot::mico();

    let splits: [(&str, (FreeMotionDataset, FreeMotionDataset)); 2] = [
        ("interleaved", data.split(0.2, 500, 0)?),
        ("far", data.split_far(0.2)?),
    ];
    let kinds: Vec<BiasKind> = match args.get(2) {
        Some(list) => list.split(',').map(str::parse).collect::<Result<_, _>>()?,
        None => vec![
            BiasKind::ModelBased,
            BiasKind::PaperMlp,
            BiasKind::FullStateMlp,
            BiasKind::ResidualMlp,
        ],
    };
    println!("{duration:.0} s of covering free motion (recording seed {recording_seed}), {seeds} training seeds, 50 epochs\n");
    println!("| split | model | hand force RMS [N], mean ± sd | × oracle | sd / mean | ±1σ coverage | ±2σ coverage |");
    println!("|---|---|---|---|---|---|---|");
    for (name, (train_set, val_set)) in &splits {
        let oracle = OracleBias::new(robot.clone(), sim.bias.clone())?;
        // Scored at rest, as `calibrate` scores the trained models.
        let floor = evaluate(&oracle, &val_set.without_inertia(&robot)?, Some(&robot))?;
        let floor_force = force(&floor);
        for &kind in &kinds {
            let runs: Vec<Evaluation> = (0..seeds)
                .map(|seed| {
                    let cfg = TrainConfig {
                        seed,
                        ..TrainConfig::default()
                    };
                    calibrate(&[kind], train_set, val_set, &cfg, &robot, &mut |_| {})
                        .map(|mut r| r.remove(0).evaluation)
                })
                .collect::<Result<_, _>>()?;
            let f: Vec<f64> = runs.iter().map(force).collect();
            let (m, sd) = mean_sd(&f);
            let cov = |pick: fn(&Evaluation) -> &Vec<f64>| {
                let all: Vec<f64> = runs
                    .iter()
                    .map(|e| pick(e).iter().sum::<f64>() / pick(e).len().max(1) as f64)
                    .collect();
                mean_sd(&all).0
            };
            println!(
                "| {name} | {} | {m:.3} ± {sd:.3} | {:.2} | {:.1} % | {:.0} % | {:.0} % |",
                kind.name(),
                m / floor_force,
                100.0 * sd / m,
                100.0 * cov(|e| &e.coverage_1sigma),
                100.0 * cov(|e| &e.coverage_2sigma),
            );
        }
        let c1 = floor.coverage_1sigma.iter().sum::<f64>() / 6.0;
        let c2 = floor.coverage_2sigma.iter().sum::<f64>() / 6.0;
        println!(
            "| {name} | oracle | {floor_force:.3} | 1.00 | — | {:.0} % | {:.0} % |",
            100.0 * c1,
            100.0 * c2
        );
    }
    Ok(())
}
