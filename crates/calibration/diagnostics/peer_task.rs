//! The PyTorch peer's benchmark task (`shared/reference/performance-peers.md` section 5),
//! reproduced with this crate's trainer for a like-for-like comparison of time per step and
//! final MSE: MLP 12 -> H -> H -> 6 with ReLU, MSE, Adam (lr 1e-3), batch 20, 100,000 samples
//! x ~ U(-1, 1)^12, y = sin(x W) with W ~ N(0, 1) 12 x 6, plus 20,000 held-out samples from
//! the same distribution for a validation MSE. (The random numbers cannot match torch's.)
//!
//! `cargo run --release -p tg-calibration --example diag_peer_task -- [epochs=50] [hidden=128]`

use std::time::Instant;

use rand::{Rng, SeedableRng};
use rand_distr::StandardNormal;
use tg_calibration::{Mlp, Optimizer, Trainer};

fn main() {
    let args: Vec<usize> = std::env::args()
        .skip(1)
        .map(|a| a.parse().expect("integer argument"))
        .collect();
    let epochs = args.first().copied().unwrap_or(50);
    let hidden = args.get(1).copied().unwrap_or(128);
    let (n_train, n_val, ni, no) = (100_000, 20_000, 12, 6);
    let mut rng = rand_pcg::Pcg64::seed_from_u64(0);
    let w: Vec<f64> = (0..ni * no).map(|_| rng.sample(StandardNormal)).collect();
    let mut make = |n: usize| -> (Vec<f64>, Vec<f64>) {
        let x: Vec<f64> = (0..n * ni).map(|_| rng.random_range(-1.0..1.0)).collect();
        let mut y = vec![0.0; n * no];
        for r in 0..n {
            for o in 0..no {
                let s: f64 = (0..ni).map(|i| x[r * ni + i] * w[i * no + o]).sum();
                y[r * no + o] = s.sin();
            }
        }
        (x, y)
    };
    let (x, y) = make(n_train);
    let (xv, yv) = make(n_val);
    let sizes = [ni, hidden, hidden, no];
    let mut mlp = Mlp::new(&sizes, 0).unwrap();
    let mut trainer = Trainer::new(&mlp, Optimizer::adam(1e-3), 20, 0).unwrap();
    let mut pred = vec![0.0; n_val * no];
    let mut train_time = 0.0;
    println!("MLP {sizes:?}, {n_train} samples, batch 20, Adam lr 1e-3, {epochs} epochs");
    for epoch in 1..=epochs {
        let t = Instant::now();
        let loss = trainer.epoch(&mut mlp, &x, &y).unwrap();
        let dt = t.elapsed().as_secs_f64();
        train_time += dt;
        mlp.forward_batch(&xv, &mut pred).unwrap();
        let val: f64 = pred
            .iter()
            .zip(&yv)
            .map(|(p, t)| (p - t).powi(2))
            .sum::<f64>()
            / pred.len() as f64;
        if epoch == 1 || epoch % 5 == 0 || epoch == epochs {
            println!(
                "epoch {epoch:>3}: train MSE {loss:.3e}, validation MSE {val:.3e}, {dt:.2} s ({:.1} us/step)",
                dt * 1e6 / n_train.div_ceil(20) as f64
            );
        }
    }
    let steps = trainer.steps() as f64;
    println!(
        "total: {train_time:.1} s for {steps} steps = {:.1} us/step, {:.0} samples/s",
        train_time * 1e6 / steps,
        epochs as f64 * n_train as f64 / train_time
    );
}
