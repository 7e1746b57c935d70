//! Load-robust timings on a shared machine: every figure is the minimum over 200 short chunks of
//! repeated calls (as in `shared/reference/performance-peers.md`), next to which the criterion
//! medians of `benches/calibration.rs` can be read.
//!
//! `cargo run --release -p tg-calibration --example diag_timing`

use std::hint::black_box;

use tg_calibration::{avx2_available, BiasKind, BiasModel, Mlp, Optimizer, TrainConfig, Trainer};
use tg_kinematics::Robot;
use tg_test_support::synthetic::{free_motion, SyntheticBias};
use tg_test_support::training::{min_time, step_batch, train_to_end};

fn main() {
    println!("AVX2 kernels: {}", avx2_available());
    let robot = Robot::mico();
    let data = free_motion(&robot, &SyntheticBias::mico_like(), 2000, 0.01, 11).unwrap();
    let (tr, va) = data.split(0.2, 100, 1).unwrap();
    let cfg = TrainConfig {
        epochs: 2,
        ..TrainConfig::default()
    };
    println!("\nper-tick inference of the 6-joint bias (q, qd -> tau_bias):");
    for kind in BiasKind::ALL {
        let (model, _) = train_to_end(kind, &tr, &va, &cfg, Some(&robot)).unwrap();
        let mut ws = model.workspace();
        let mut out = [0.0; 6];
        let mut k = 0;
        let t = min_time(500, |_| {
            k = (k + 1) % va.len();
            model.predict(
                black_box(va.q_row(k)),
                black_box(va.qd_row(k)),
                &mut ws,
                &mut out,
            );
            black_box(out[0]);
        });
        println!("  {:<15} {:>8.0} ns", kind.name(), t * 1e9);
    }
    println!("\none optimiser step (Adam) at batch 20:");
    for sizes in [
        vec![2usize, 32, 32, 1],
        vec![18, 64, 64, 6],
        vec![12, 128, 128, 6],
    ] {
        let mut mlp = Mlp::new(&sizes, 1).unwrap();
        let (x, y) = step_batch(&sizes, 20);
        let mut trainer = Trainer::new(&mlp, Optimizer::default(), 20, 1).unwrap();
        let step = min_time(4, |_| {
            black_box(trainer.step(&mut mlp, &x, &y).unwrap());
        });
        let grad = min_time(4, |_| {
            black_box(trainer.loss_and_gradient(&mlp, &x, &y).unwrap().0);
        });
        println!(
            "  {:<18} {:>7.1} us (forward+backward {:.1} us, update {:.1} us)",
            format!("{sizes:?}"),
            step * 1e6,
            grad * 1e6,
            (step - grad) * 1e6
        );
    }
}
