//! Training: a network learns the paper's kind of curve, runs are reproducible for a seed,
//! cancelling works, bad settings are rejected.

use std::ops::ControlFlow;

use tg_calibration::{
    train, BiasKind, BiasModel, CalibrationError, Direction, FreeMotionDataset, Optimizer,
    TrainConfig,
};
use tg_test_support::training::train_to_end;

/// The paper's Figs. 3-8 in miniature: a joint swept back and forth whose bias is a sinusoid
/// in q with a different offset and phase for each direction of motion.
fn truth(q: f64, direction: f64) -> f64 {
    if direction > 0.0 {
        0.6 * q.sin() + 0.25
    } else {
        0.6 * (q + 0.3).sin() - 0.25
    }
}

fn sweep(samples: usize, dt: f64) -> FreeMotionDataset {
    let (mut t, mut q, mut qd, mut tau) = (vec![], vec![], vec![], vec![]);
    for k in 0..samples {
        let s = k as f64 * dt;
        // Triangle-like sweep over [-2.5, 2.5] rad at about 0.3 rad/s.
        let qk = 2.5 * (0.12 * s).sin();
        let qdk = 0.3 * (0.12 * s).cos();
        t.push(s);
        q.push(qk);
        qd.push(qdk);
        tau.push(truth(qk, qdk));
    }
    FreeMotionDataset::from_columns(1, t, q, qd, tau).unwrap()
}

#[test]
fn paper_model_learns_a_direction_dependent_sinusoid() {
    let data = sweep(5000, 0.05);
    let (tr, va) = data.split(0.2, 25, 1).unwrap();
    let (model, report) =
        train_to_end(BiasKind::PaperMlp, &tr, &va, &TrainConfig::default(), None).unwrap();
    assert_eq!(report.epochs_run, 50);
    assert!(report.history[49].train_loss < 0.02 * report.history[0].train_loss);
    // Both branches on a dense grid, away from standstill (where the direction is undefined).
    let mut worst = 0.0_f64;
    let mut sq = 0.0;
    let mut count = 0;
    let mut ws = model.workspace();
    for i in 0..=200 {
        let q = -2.4 + 4.8 * i as f64 / 200.0;
        for qd in [0.2, -0.2] {
            let mut out = [0.0];
            model.predict(&[q], &[qd], &mut ws, &mut out);
            let e = out[0] - truth(q, qd);
            worst = worst.max(e.abs());
            sq += e * e;
            count += 1;
        }
    }
    let rmse = (sq / count as f64).sqrt();
    // Stated accuracy: RMSE below 0.02 N m and no point off by more than 0.06 N m, for a curve
    // of amplitude 0.85 N m.
    assert!(rmse < 0.02, "grid RMSE {rmse}");
    assert!(worst < 0.06, "worst grid error {worst}");
    assert!(model.residual_std()[0] < 0.03, "{:?}", model.residual_std());
}

#[test]
fn same_seed_gives_bit_identical_weights_and_another_seed_does_not() {
    let data = sweep(800, 0.1);
    let (tr, va) = data.split(0.25, 20, 2).unwrap();
    let cfg = TrainConfig {
        epochs: 3,
        seed: 11,
        ..TrainConfig::default()
    };
    let weights = |kind: BiasKind, cfg: &TrainConfig| -> Vec<u64> {
        let (model, _) = train_to_end(kind, &tr, &va, cfg, None).unwrap();
        match model {
            tg_calibration::AnyBiasModel::PaperMlp(m) => m
                .nets()
                .iter()
                .flat_map(|n| {
                    n.mlp
                        .params()
                        .iter()
                        .map(|p| p.to_bits())
                        .collect::<Vec<_>>()
                })
                .collect(),
            tg_calibration::AnyBiasModel::FullStateMlp(m) => {
                m.net().mlp.params().iter().map(|p| p.to_bits()).collect()
            }
            _ => unreachable!(),
        }
    };
    for kind in [BiasKind::PaperMlp, BiasKind::FullStateMlp] {
        let a = weights(kind, &cfg);
        let b = weights(kind, &cfg);
        assert_eq!(a, b, "{kind}: same seed, different weights");
        let other = TrainConfig {
            seed: 12,
            ..cfg.clone()
        };
        assert_ne!(a, weights(kind, &other), "{kind}: the seed has no effect");
    }
}

#[test]
fn callback_sees_every_epoch_and_can_cancel() {
    let data = sweep(400, 0.1);
    let (tr, va) = data.split(0.25, 20, 2).unwrap();
    let cfg = TrainConfig {
        epochs: 10,
        ..TrainConfig::default()
    };
    let mut seen = vec![];
    let (_, report) = train(BiasKind::PaperMlp, &tr, &va, &cfg, None, &mut |r| {
        seen.push((r.epoch, r.epochs, r.val_rmse.len()));
        if r.epoch == 3 {
            ControlFlow::Break(())
        } else {
            ControlFlow::Continue(())
        }
    })
    .unwrap();
    assert_eq!(seen, vec![(1, 10, 1), (2, 10, 1), (3, 10, 1)]);
    assert!(report.cancelled);
    assert_eq!(report.epochs_run, 3);
    assert_eq!(report.history.len(), 3);
    // Steps: ceil(train / batch) per epoch.
    assert_eq!(report.optimizer_steps, 3 * tr.len().div_ceil(20) as u64);
}

#[test]
fn sgd_also_trains() {
    let data = sweep(1000, 0.1);
    let (tr, va) = data.split(0.2, 20, 2).unwrap();
    let cfg = TrainConfig {
        epochs: 20,
        optimizer: Optimizer::sgd(0.05, 0.9),
        ..TrainConfig::default()
    };
    let (_, report) = train_to_end(BiasKind::FullStateMlp, &tr, &va, &cfg, None).unwrap();
    let first = report.history[0].val_rmse[0];
    let last = report.history.last().unwrap().val_rmse[0];
    assert!(last < 0.5 * first, "SGD: validation RMSE {first} -> {last}");
}

#[test]
fn divergence_is_an_error_not_a_nan_model() {
    let data = sweep(400, 0.1);
    let (tr, va) = data.split(0.25, 20, 2).unwrap();
    let cfg = TrainConfig {
        epochs: 5,
        optimizer: Optimizer::sgd(1e6, 0.0),
        ..TrainConfig::default()
    };
    let err = train_to_end(BiasKind::FullStateMlp, &tr, &va, &cfg, None).unwrap_err();
    // A learning rate of 1e6 is refused before training (tests/hostile.rs has a run that
    // diverges within the accepted range and ends in Diverged).
    assert!(
        matches!(
            err,
            CalibrationError::InvalidConfig {
                field: "optimizer.lr",
                ..
            }
        ),
        "{err}"
    );
}

#[test]
fn bad_settings_and_inputs_are_typed_errors() {
    let data = sweep(200, 0.1);
    let (tr, va) = data.split(0.25, 10, 2).unwrap();
    let go = |cfg: &TrainConfig| train_to_end(BiasKind::PaperMlp, &tr, &va, cfg, None);
    let field = |e: CalibrationError| match e {
        CalibrationError::InvalidConfig { field, .. } => field,
        other => panic!("unexpected {other}"),
    };
    let d = TrainConfig::default();
    assert_eq!(
        field(
            go(&TrainConfig {
                epochs: 0,
                ..d.clone()
            })
            .unwrap_err()
        ),
        "epochs"
    );
    assert_eq!(
        field(
            go(&TrainConfig {
                batch_size: 0,
                ..d.clone()
            })
            .unwrap_err()
        ),
        "batch_size"
    );
    assert_eq!(
        field(
            go(&TrainConfig {
                paper_hidden: vec![8, 0],
                ..d.clone()
            })
            .unwrap_err()
        ),
        "paper_hidden"
    );
    assert_eq!(
        field(
            go(&TrainConfig {
                optimizer: Optimizer::adam(-1.0),
                ..d.clone()
            })
            .unwrap_err()
        ),
        "optimizer.lr"
    );
    assert_eq!(
        field(
            go(&TrainConfig {
                direction: Direction::Tanh { eps: 0.0 },
                ..d.clone()
            })
            .unwrap_err()
        ),
        "direction.eps"
    );
    // The model-based kind needs a robot; sets must agree on the joints.
    let err = train_to_end(BiasKind::ModelBased, &tr, &va, &d, None).unwrap_err();
    assert!(
        matches!(err, CalibrationError::RobotRequired { .. }),
        "{err}"
    );
    let two =
        FreeMotionDataset::from_columns(2, vec![0.0], vec![0.0; 2], vec![0.0; 2], vec![0.0; 2])
            .unwrap();
    let err = train_to_end(BiasKind::PaperMlp, &tr, &two, &d, None).unwrap_err();
    assert!(
        matches!(err, CalibrationError::RobotMismatch { .. }),
        "{err}"
    );
    let robot = tg_kinematics::Robot::mico();
    let err = train_to_end(BiasKind::ModelBased, &tr, &va, &d, Some(&robot)).unwrap_err();
    assert!(
        matches!(err, CalibrationError::RobotMismatch { .. }),
        "{err}"
    );
}

#[test]
fn config_round_trips_through_toml() {
    let cfg = TrainConfig {
        epochs: 7,
        optimizer: Optimizer::sgd(0.1, 0.5),
        direction: Direction::Deadband { eps: 0.02 },
        ..TrainConfig::default()
    };
    let text = toml::to_string(&cfg).unwrap();
    let back: TrainConfig = toml::from_str(&text).unwrap();
    assert_eq!(back, cfg);
    let defaults: TrainConfig = toml::from_str("").unwrap();
    assert_eq!(defaults, TrainConfig::default());
    assert!(
        toml::from_str::<TrainConfig>("epoch = 3").is_err(),
        "unknown keys must be rejected"
    );
    assert_eq!((defaults.epochs, defaults.batch_size), (50, 20));
}
