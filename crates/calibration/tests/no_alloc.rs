//! `BiasModel::predict` and `predict_with_std` of every kind (checked or not, with a workspace made
//! once before the loop; also when refusing a foreign workspace), `Trainer::step` and
//! `Trainer::epoch` allocate nothing, checked with the shared counting allocator. Only the test
//! thread's allocations are counted, so the harness's threads do not interfere.

use tg_calibration::{BiasKind, BiasModel, Mlp, NoBias, Optimizer, TrainConfig, Trainer};
use tg_kinematics::Robot;
use tg_test_support::alloc::{count_allocations, counter_is_installed, CountingAllocator};
use tg_test_support::synthetic::{free_motion, SyntheticBias};
use tg_test_support::training::train_to_end;

#[global_allocator]
static GLOBAL: CountingAllocator = CountingAllocator;

/// Allocations made by `f` on this thread.
fn allocations(f: impl FnOnce()) -> u64 {
    count_allocations(f).1
}

#[test]
fn the_counter_sees_allocations() {
    assert!(counter_is_installed());
}

#[test]
fn predict_does_not_allocate_for_any_kind() {
    let robot = Robot::mico();
    let data = free_motion(&robot, &SyntheticBias::mico_like(), 600, 0.01, 5).unwrap();
    let (tr, va) = data.split(0.25, 50, 0).unwrap();
    let cfg = TrainConfig {
        epochs: 1,
        residual_epochs: 1,
        ..TrainConfig::default()
    };
    for kind in BiasKind::ALL {
        let (model, _) = train_to_end(kind, &tr, &va, &cfg, Some(&robot)).unwrap();
        // The workspace is made once, before the loop; the model is only read.
        let mut ws = model.workspace();
        let mut out = [0.0; 6];
        model.predict(va.q_row(0), va.qd_row(0), &mut ws, &mut out);
        let n = allocations(|| {
            for k in 0..va.len() {
                model.predict(va.q_row(k), va.qd_row(k), &mut ws, &mut out);
                std::hint::black_box(&out);
            }
        });
        assert_eq!(
            n,
            0,
            "{kind} allocated {n} times in {} predictions",
            va.len()
        );
        let n = allocations(|| {
            model
                .predict_checked(va.q_row(1), va.qd_row(1), &mut ws, &mut out)
                .unwrap()
        });
        assert_eq!(n, 0, "{kind}: predict_checked allocated");
        let mut sigma = [0.0; 6];
        model.predict_with_std(va.q_row(0), va.qd_row(0), &mut ws, &mut out, &mut sigma);
        let n = allocations(|| {
            for k in 0..va.len() {
                model.predict_with_std(va.q_row(k), va.qd_row(k), &mut ws, &mut out, &mut sigma);
                std::hint::black_box((&out, &sigma));
            }
            model
                .predict_with_std_checked(va.q_row(2), va.qd_row(2), &mut ws, &mut out, &mut sigma)
                .unwrap();
        });
        assert_eq!(n, 0, "{kind}: predict_with_std allocated {n} times");
        // The torque of motion (issue 32), with the URDF's inertia for the quasi-static kinds.
        let mut kin = robot.workspace();
        let qdd = [0.7, -0.4, 1.1, 0.2, -0.9, 0.5];
        let n = allocations(|| {
            for k in 0..va.len() {
                model.predict_torques_with_std(
                    va.q_row(k),
                    va.qd_row(k),
                    &qdd,
                    &mut ws,
                    Some((&robot, &mut kin)),
                    &mut out,
                    &mut sigma,
                );
                std::hint::black_box((&out, &sigma));
            }
        });
        assert_eq!(n, 0, "{kind}: predict_torques_with_std allocated {n} times");
        assert!(out.iter().all(|v| v.is_finite()), "{kind}: {out:?}");
        assert!(
            sigma.iter().all(|s| s.is_finite() && *s >= 0.0),
            "{kind}: {sigma:?}"
        );
        // A foreign workspace on the unchecked path: NaN, no panic and no allocation either.
        let other = if kind == BiasKind::None {
            NoBias::new(vec![0.0; 5]).workspace()
        } else {
            NoBias::new(vec![0.0; 6]).workspace()
        };
        let mut other = other;
        let n = allocations(|| {
            model.predict(va.q_row(0), va.qd_row(0), &mut other, &mut out);
            model.predict_with_std(va.q_row(0), va.qd_row(0), &mut other, &mut out, &mut sigma);
        });
        assert_eq!(n, 0, "{kind}: refusing a workspace allocated");
        assert!(out.iter().all(|v| v.is_nan()), "{kind}: {out:?}");
    }
}

#[test]
fn training_steps_and_epochs_do_not_allocate() {
    let sizes = [18, 64, 64, 6];
    let mut mlp = Mlp::new(&sizes, 1).unwrap();
    let x: Vec<f64> = (0..200 * 18).map(|k| (k as f64 * 0.01).sin()).collect();
    let y: Vec<f64> = (0..200 * 6).map(|k| (k as f64 * 0.02).cos()).collect();
    for opt in [Optimizer::default(), Optimizer::sgd(0.01, 0.9)] {
        let mut trainer = Trainer::new(&mlp, opt, 20, 1).unwrap();
        trainer.epoch(&mut mlp, &x, &y).unwrap();
        let n = allocations(|| {
            for _ in 0..10 {
                trainer.step(&mut mlp, &x[..20 * 18], &y[..20 * 6]).unwrap();
            }
            trainer.epoch(&mut mlp, &x, &y).unwrap();
        });
        assert_eq!(n, 0, "{opt:?}: {n} allocations");
    }
}
