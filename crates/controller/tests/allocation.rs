//! `TactileController::step` allocates nothing, in every state it can reach (the shared counting
//! allocator, this thread's allocations only).

mod common;

use common::{controller, Fingers, MicoLoop, SpringContact, Q0};
use tg_calibration::NoBias;
use tg_controller::{Command, ControllerParams, SensorSample, TactileController};
use tg_kinematics::Robot;
use tg_test_support::alloc::{allocations_on_this_thread, counter_is_installed, CountingAllocator};

#[global_allocator]
static GLOBAL: CountingAllocator = CountingAllocator;

#[test]
fn step_does_not_allocate_in_any_state() {
    assert!(counter_is_installed());
    let mut seen = std::collections::BTreeSet::new();
    let mut allocations = 0;
    let mut ticks = 0;
    for rate in [1000.0, 100.0] {
        // A full successful attempt: approaching, closing, grasped, lifting, lifted.
        let mut ctrl = controller(ControllerParams::named("table1").unwrap(), rate);
        let mut env = MicoLoop::new(
            Q0,
            SpringContact::normal(0.01, 1000.0),
            Fingers::new(Some(0.55)),
            rate,
        );
        let mut cmd = Command::new(6);
        for _ in 0..(15.0 * rate) as usize {
            env.sense();
            let before = allocations_on_this_thread();
            let status = ctrl.step(&env.sample(), &mut cmd).status;
            allocations += allocations_on_this_thread() - before;
            ticks += 1;
            seen.insert(status.name());
            env.apply(&cmd);
        }
        // Over force (starts 0.2 mm into a 1e5 N/m spring: 20 N): retreating, then failed.
        let mut ctrl = controller(ControllerParams::named("table1").unwrap(), rate);
        let mut env = MicoLoop::new(
            Q0,
            SpringContact::normal(-0.0002, 1e5),
            Fingers::new(None),
            rate,
        );
        for _ in 0..(2.0 * rate) as usize {
            env.sense();
            let before = allocations_on_this_thread();
            let status = ctrl.step(&env.sample(), &mut cmd).status;
            allocations += allocations_on_this_thread() - before;
            seen.insert(status.name());
            env.apply(&cmd);
        }
        // Bad input: fault.
        let nan = [f64::NAN; 6];
        let before = allocations_on_this_thread();
        let status = ctrl
            .step(
                &SensorSample {
                    q: &nan,
                    ..env.sample()
                },
                &mut cmd,
            )
            .status;
        allocations += allocations_on_this_thread() - before;
        seen.insert(status.name());
        let before = allocations_on_this_thread();
        ctrl.reset();
        allocations += allocations_on_this_thread() - before;
    }
    // The calibration crate's trivial model, too.
    let mut ctrl = TactileController::new(
        Robot::mico(),
        NoBias::new(vec![0.05; 6]),
        ControllerParams::named("table1").unwrap(),
        1000.0,
    )
    .unwrap();
    let mut cmd = Command::new(6);
    let before = allocations_on_this_thread();
    for k in 0..1000 {
        let s = SensorSample {
            t: k as f64 * 1e-3,
            q: &Q0,
            qd: &[0.0; 6],
            tau_s: &[0.0; 6],
            finger_closure: 0.0,
        };
        ctrl.step(&s, &mut cmd);
    }
    allocations += allocations_on_this_thread() - before;
    assert!(ticks > 10_000);
    let expected = [
        "approaching",
        "closing",
        "grasped",
        "lifting",
        "lifted",
        "retreating",
        "failed",
        "fault",
    ];
    for name in expected {
        assert!(seen.contains(name), "never reached {name}: {seen:?}");
    }
    assert_eq!(allocations, 0, "allocations in step over states {seen:?}");
}

/// The momentum observer's tick (`estimator.motion = "momentum-observer"`) allocates nothing:
/// on its own, inside the estimator, and inside the controller's step, through a reset.
#[test]
fn the_momentum_observer_tick_does_not_allocate() {
    use tg_controller::{MomentumObserver, MotionModel, TactileEstimator};
    assert!(counter_is_installed());
    let robot = Robot::mico();
    let mut ws = robot.workspace();
    let mut obs = MomentumObserver::new(6, 50.0, 1000.0).unwrap();
    let (mut mass, mut coriolis) = ([0.0; 36], [0.0; 6]);
    let mut p = ControllerParams::named("table1").unwrap();
    p.estimator.motion = MotionModel::MomentumObserver;
    let mut est =
        TactileEstimator::new(robot.clone(), NoBias::new(vec![0.05; 6]), &p, 1000.0).unwrap();
    let mut ctrl = controller(p, 1000.0);
    let mut env = MicoLoop::grasp_scene(1000.0);
    let mut cmd = Command::new(6);
    let before = allocations_on_this_thread();
    for k in 0..2000 {
        let qd = [0.1 * (k as f64 * 0.01).sin(); 6];
        robot.mass_matrix(&Q0, &mut ws, &mut mass).unwrap();
        robot
            .coriolis_torques(&Q0, &qd, &mut ws, &mut coriolis)
            .unwrap();
        std::hint::black_box(obs.update(&mass, &qd, &coriolis).unwrap());
        std::hint::black_box(est.update(&Q0, &qd, &[0.0; 6]).unwrap());
        env.sense();
        ctrl.step(&env.sample(), &mut cmd);
        env.apply(&cmd);
        if k == 1000 {
            obs.reset();
            est.reset();
            ctrl.reset();
        }
    }
    assert_eq!(allocations_on_this_thread() - before, 0);
}
