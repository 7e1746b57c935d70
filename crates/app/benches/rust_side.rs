//! The Rust-side cost of the calls `scripts/bench_python.py` times from Python, so the per-call
//! overhead of the bindings is the difference of the two (same machine, same profile):
//!
//! ```text
//! cargo bench -p tg-app --bench rust_side --profile dev -- --warm-up-time 1 --measurement-time 3
//! ```
//!
//! (`--profile dev` matches the wheel `pip install .` builds; see `docs/perf/python.md`.)

use std::hint::black_box;

use criterion::{criterion_group, criterion_main, Criterion};
use tg_calibration::{train, AnyBiasModel, BiasKind, FreeMotionDataset, NoBias, TrainConfig};
use tg_controller::{Command, ControllerParams, SensorSample, TactileController};
use tg_kinematics::{Frame, Robot};

const HOME: [f64; 6] = [4.80469, 2.92482, 1.002, 4.20319, 1.4458, 1.3233];

/// Free motion whose sensors read gravity plus friction: enough to fit the model kinds.
fn dataset(robot: &Robot) -> FreeMotionDataset {
    let mut ws = robot.workspace();
    let (mut t, mut q, mut qd, mut tau) = (vec![], vec![], vec![], vec![]);
    for k in 0..4000 {
        let s = k as f64 * 1e-3;
        let qk: Vec<f64> = (0..6)
            .map(|j| HOME[j] + 0.5 * (2.0 * s + j as f64).sin())
            .collect();
        let qdk: Vec<f64> = (0..6).map(|j| (2.0 * s + j as f64).cos()).collect();
        let mut g = [0.0; 6];
        robot.gravity_torques(&qk, &mut ws, &mut g).unwrap();
        t.push(s);
        tau.extend((0..6).map(|j| 1.1 * g[j] + 0.3 * (qdk[j] / 0.01).tanh()));
        q.extend(qk);
        qd.extend(qdk);
    }
    FreeMotionDataset::from_columns(6, t, q, qd, tau).unwrap()
}

fn bench(c: &mut Criterion) {
    let robot = Robot::mico();
    let mut ws = robot.workspace();
    let mut out = [0.0; 36];
    c.bench_function("rust/jacobian_base_into_array", |b| {
        b.iter(|| {
            let j = robot
                .jacobian(black_box(&HOME), Frame::Base, &mut ws)
                .unwrap();
            for r in 0..6 {
                for col in 0..6 {
                    out[r * 6 + col] = j[(r, col)];
                }
            }
            black_box(&out);
        })
    });
    c.bench_function("rust/forward", |b| {
        b.iter(|| black_box(robot.forward(black_box(&HOME), &mut ws).unwrap()))
    });

    let data = dataset(&robot);
    let (tr, val) = data.split(0.2, 500, 0).unwrap();
    let cfg = TrainConfig {
        epochs: 1,
        ..TrainConfig::default()
    };
    let trained = |kind| {
        train(kind, &tr, &val, &cfg, Some(&robot), &mut |_| {
            std::ops::ControlFlow::Continue(())
        })
        .unwrap()
        .0
    };
    let models: Vec<(&str, AnyBiasModel)> = vec![
        ("none", NoBias::new(vec![0.05; 6]).into()),
        ("model-based", trained(BiasKind::ModelBased)),
        ("paper-mlp", trained(BiasKind::PaperMlp)),
    ];
    let mut g = [0.0; 6];
    robot.gravity_torques(&HOME, &mut ws, &mut g).unwrap();
    for (name, model) in models {
        let mut ctrl =
            TactileController::new(robot.clone(), model, ControllerParams::default(), 1000.0)
                .unwrap();
        let mut cmd = Command::new(6);
        let mut k = 0u64;
        c.bench_function(&format!("rust/controller_step/{name}"), |b| {
            b.iter(|| {
                k += 1;
                let sample = SensorSample {
                    t: k as f64 * 1e-3,
                    q: &HOME,
                    qd: &[0.0; 6],
                    tau_s: &g,
                    finger_closure: 0.0,
                };
                black_box(ctrl.step(black_box(&sample), &mut cmd));
            })
        });
    }
}

criterion_group!(benches, bench);
criterion_main!(benches);
