//! `BiasModel::predict` and `predict_with_std` of every kind (checked or not, with a workspace made
//! once before the loop; also when refusing a foreign workspace), `Trainer::step` and `Trainer::epoch` allocate nothing,
//! checked with a counting global allocator (own test binary). Only the test thread's
//! allocations are counted, so the harness's threads do not interfere.

use std::alloc::{GlobalAlloc, Layout, System};
use std::cell::Cell;
use std::ops::ControlFlow;
use std::sync::atomic::{AtomicUsize, Ordering};

use tg_calibration::synthetic::{free_motion, SyntheticBias};
use tg_calibration::{train, BiasKind, BiasModel, Mlp, NoBias, Optimizer, TrainConfig, Trainer};
use tg_kinematics::Robot;

struct Counting;

static ALLOCATIONS: AtomicUsize = AtomicUsize::new(0);

thread_local! {
    static ACTIVE: Cell<bool> = const { Cell::new(false) };
}

unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        if ACTIVE.with(Cell::get) {
            ALLOCATIONS.fetch_add(1, Ordering::Relaxed);
        }
        unsafe { System.alloc(layout) }
    }

    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        unsafe { System.dealloc(ptr, layout) }
    }

    unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
        if ACTIVE.with(Cell::get) {
            ALLOCATIONS.fetch_add(1, Ordering::Relaxed);
        }
        unsafe { System.realloc(ptr, layout, new_size) }
    }
}

#[global_allocator]
static GLOBAL: Counting = Counting;

/// Allocations made by `f` on this thread.
fn allocations(f: impl FnOnce()) -> usize {
    let before = ALLOCATIONS.load(Ordering::Relaxed);
    ACTIVE.with(|a| a.set(true));
    f();
    ACTIVE.with(|a| a.set(false));
    ALLOCATIONS.load(Ordering::Relaxed) - before
}

#[test]
fn the_counter_sees_allocations() {
    assert!(allocations(|| drop(std::hint::black_box(vec![1u8; 64]))) >= 1);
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
        let (model, _) = train(kind, &tr, &va, &cfg, Some(&robot), &mut |_| {
            ControlFlow::Continue(())
        })
        .unwrap();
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
