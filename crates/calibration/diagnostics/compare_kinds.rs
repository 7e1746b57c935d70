//! Trains every bias model kind with the paper's setup on synthetic Mico free motion with a
//! known bias (`tg_test_support::synthetic`) and evaluates them on held-out motion: joint RMSE
//! before and after calibration and the residual as a wrench error at the hand.
//!
//! `cargo run --release -p tg-calibration --example diag_compare_kinds -- [samples=100000] [epochs=50]`

use tg_calibration::{evaluate, BiasKind, TrainConfig};
use tg_kinematics::Robot;
use tg_test_support::synthetic::{free_motion, SyntheticBias};
use tg_test_support::training::train_to_end;

fn main() {
    let args: Vec<usize> = std::env::args()
        .skip(1)
        .map(|a| a.parse().expect("integer argument"))
        .collect();
    let samples = args.first().copied().unwrap_or(100_000);
    let epochs = args.get(1).copied().unwrap_or(50);
    let robot = Robot::mico();
    // 100 Hz for 1000 s of sweeping motion; validation = whole 10 s blocks.
    let data = free_motion(&robot, &SyntheticBias::mico_like(), samples, 0.01, 2026).unwrap();
    let (tr, va) = data.split(0.2, 1000, 7).unwrap();
    let cfg = TrainConfig {
        epochs,
        ..TrainConfig::default()
    };
    println!(
        "{} training / {} validation samples, {epochs} epochs, batch {}",
        tr.len(),
        va.len(),
        cfg.batch_size
    );
    println!(
        "{:<15} {:>8} {:>10} {:>12}  {:<44} {:>9} {:>9}",
        "kind",
        "train s",
        "samples/s",
        "steps",
        "validation RMSE per joint (N m)",
        "|f| N",
        "|tau| N m"
    );
    let mut excluded = 0;
    for kind in BiasKind::ALL {
        let (model, report) = train_to_end(kind, &tr, &va, &cfg, Some(&robot)).unwrap();
        let e = evaluate(&model, &va, Some(&robot)).unwrap();
        let w = e.residual_wrench.unwrap();
        excluded = w.near_singular_samples;
        let rmse: Vec<String> = e.residual_rmse.iter().map(|r| format!("{r:.3}")).collect();
        println!(
            "{:<15} {:>8.2} {:>10.0} {:>12} [{}] {:>9.3} {:>9.4}",
            kind.name(),
            report.train_seconds,
            report.samples_per_second,
            report.optimizer_steps,
            rmse.join(", "),
            w.force_rms,
            w.torque_rms
        );
        for warning in &report.warnings {
            println!("    note: {warning}");
        }
    }
    println!(
        "wrench RMS over {} well-conditioned samples ({excluded} near-singular ones excluded)",
        va.len() - excluded
    );
}
