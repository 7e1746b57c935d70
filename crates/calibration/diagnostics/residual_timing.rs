//! Chooses the residual ensemble's defaults by measurement: training time of all members on
//! 72,000 samples of 6 joints, single-tick inference of the whole ensemble with its sigma, and
//! the held-out error, for a few hidden widths / epochs / batches.
//!
//! `cargo run -p tg-calibration --example diag_residual_timing -- [hidden=24,24] [epochs=20] [batch=50]`
//! (the dev profile builds this crate at opt-level 3, as the tests run).

use std::time::Instant;

use tg_calibration::{evaluate, BiasKind, BiasModel, TrainConfig};
use tg_kinematics::Robot;
use tg_test_support::synthetic::{free_motion, SyntheticBias};
use tg_test_support::training::{min_time, train_to_end};

fn main() {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let mut cfg = TrainConfig::default();
    if let Some(h) = args.first() {
        cfg.residual_hidden = h.split(',').map(|v| v.parse().expect("width")).collect();
    }
    if let Some(e) = args.get(1) {
        cfg.residual_epochs = e.parse().expect("epochs");
    }
    if let Some(b) = args.get(2) {
        cfg.residual_batch_size = b.parse().expect("batch");
    }
    let robot = Robot::mico();
    let data = free_motion(&robot, &SyntheticBias::mico_like(), 72_000, 0.01, 2026).unwrap();
    let (tr, va) = data.split(0.2, 1000, 7).unwrap();
    let t0 = Instant::now();
    let (model, report) =
        train_to_end(BiasKind::ResidualMlp, &tr, &va, &cfg, Some(&robot)).unwrap();
    let wall = t0.elapsed().as_secs_f64();
    let (base, _) = train_to_end(BiasKind::ModelBased, &tr, &va, &cfg, Some(&robot)).unwrap();
    let eval = evaluate(&model, &va, Some(&robot)).unwrap();
    let eval_base = evaluate(&base, &va, Some(&robot)).unwrap();
    let (mut ws, mut ws_base) = (model.workspace(), base.workspace());
    // Inference: minimum over chunks of 1000 ticks, robust to the shared machine's load.
    let (mut b, mut s) = ([0.0; 6], [0.0; 6]);
    let best = min_time(1000, |k| {
        let k = k % va.len();
        model.predict_with_std(va.q_row(k), va.qd_row(k), &mut ws, &mut b, &mut s);
        std::hint::black_box(&b);
    });
    let best_base = min_time(1000, |k| {
        let k = k % va.len();
        base.predict(va.q_row(k), va.qd_row(k), &mut ws_base, &mut b);
        std::hint::black_box(&b);
    });
    println!("model-based predict alone: {:.3} us", best_base * 1e6);
    println!(
        "hidden {:?} epochs {} batch {}: train {:.2} s (wall {:.2} s), predict_with_std {:.3} us",
        cfg.residual_hidden,
        cfg.residual_epochs,
        cfg.residual_batch_size,
        report.train_seconds,
        wall,
        best * 1e6
    );
    let fmt = |v: &[f64]| {
        v.iter()
            .map(|x| format!("{x:.4}"))
            .collect::<Vec<_>>()
            .join(" ")
    };
    println!("  baseline rmse  {}", fmt(&eval_base.residual_rmse));
    println!("  residual rmse  {}", fmt(&eval.residual_rmse));
    println!("  residual_std   {}", fmt(model.residual_std()));
}
