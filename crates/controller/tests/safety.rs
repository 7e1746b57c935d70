//! Every safety rule, and the twist -> joint velocity mapping with its limits.

mod common;

use common::{controller, torques_for_wrench, GravityBias, Q0};
use tg_calibration::BiasModel;
use tg_controller::{
    Command, ControllerParams, ControllerState, FailureReason, FaultReason, GraspStatus,
    JointVelocityMapper, SensorSample, TactileController,
};
use tg_kinematics::nalgebra::{DVector, Vector6};
use tg_kinematics::{Frame, Robot};

/// Steps a controller with a constant wrench on the hand (held still, q fixed at `q`).
fn hold_wrench<B: BiasModel>(
    ctrl: &mut TactileController<B>,
    q: &[f64],
    w_hand: Vector6<f64>,
    t0: f64,
    ticks: usize,
    cmd: &mut Command,
) -> ControllerState {
    let tau = torques_for_wrench(ctrl.robot(), q, &w_hand);
    let dt = 1.0 / ctrl.rate_hz();
    let mut state = None;
    for k in 0..ticks {
        let s = SensorSample {
            t: t0 + k as f64 * dt,
            q,
            qd: &[0.0; 6],
            tau_s: &tau,
            finger_closure: 0.0,
        };
        state = Some(ctrl.step(&s, cmd).clone());
    }
    state.unwrap()
}

fn assert_stopped(cmd: &Command) {
    assert!(
        cmd.joint_velocity.iter().all(|v| *v == 0.0),
        "{:?}",
        cmd.joint_velocity
    );
}

#[test]
fn over_force_backs_off_along_the_reaction_then_stops() {
    let p = ControllerParams::named("table1").unwrap();
    let mut ctrl = controller(p.clone(), 1000.0);
    let mut cmd = Command::new(6);
    // 20 N pushing back on the hand (against its approach) and a little sideways.
    let w = Vector6::new(3.0, 0.0, -20.0, 0.0, 0.0, 0.0);
    let state = hold_wrench(&mut ctrl, &Q0, w, 0.0, 100, &mut cmd);
    let GraspStatus::Retreating { force, .. } = state.status else {
        panic!("{}", state.status)
    };
    assert!(force > p.safety.force_limit);
    // Moving along the reaction: away from the object, at the retreat speed.
    let v = state.twist_hand.fixed_rows::<3>(0).into_owned();
    let f = w.fixed_rows::<3>(0).into_owned();
    assert!((v.normalize() - f.normalize()).norm() < 0.02, "{v}");
    assert!((v.norm() - p.safety.retreat_speed).abs() < 1e-9);
    assert!(cmd.joint_velocity.iter().any(|v| *v != 0.0));
    // After retreat_time: stopped, failed with the reason.
    let state = hold_wrench(&mut ctrl, &Q0, Vector6::zeros(), 0.1, 500, &mut cmd);
    assert!(
        matches!(
            state.status,
            GraspStatus::Failed {
                reason: FailureReason::ForceLimit { .. }
            }
        ),
        "{}",
        state.status
    );
    assert_stopped(&cmd);
}

#[test]
fn over_torque_backs_off_rotating_along_the_reaction() {
    let p = ControllerParams::named("table1").unwrap();
    let mut ctrl = controller(p.clone(), 1000.0);
    let mut cmd = Command::new(6);
    let w = Vector6::new(0.0, 0.0, -1.0, 2.0, 0.0, 0.0);
    let state = hold_wrench(&mut ctrl, &Q0, w, 0.0, 100, &mut cmd);
    assert_eq!(state.status.name(), "retreating");
    let omega = state.twist_hand.fixed_rows::<3>(3).into_owned();
    assert!(
        omega.x > 0.0 && (omega.norm() - p.safety.retreat_angular_speed).abs() < 1e-3,
        "{omega}"
    );
    // The force was under its limit: the linear part backs off proportionally slower.
    let v = state.twist_hand.fixed_rows::<3>(0).into_owned();
    assert!(v.z < 0.0 && v.norm() < p.safety.retreat_speed * 0.1, "{v}");
}

#[test]
fn a_force_just_under_the_limit_does_not_trip_it() {
    let p = ControllerParams::named("table1").unwrap();
    let mut ctrl = controller(p.clone(), 1000.0);
    let mut cmd = Command::new(6);
    let w = Vector6::new(0.0, 0.0, -0.99 * p.safety.force_limit, 0.0, 0.0, 0.0);
    let state = hold_wrench(&mut ctrl, &Q0, w, 0.0, 300, &mut cmd);
    assert_eq!(state.status.name(), "closing");
}

fn good_sample<'a>(t: f64, q: &'a [f64], tau: &'a [f64]) -> SensorSample<'a> {
    SensorSample {
        t,
        q,
        qd: &[0.0; 6],
        tau_s: tau,
        finger_closure: 0.0,
    }
}

#[test]
fn non_finite_input_gives_a_zero_command_and_a_latched_fault() {
    let robot = Robot::mico();
    let tau = torques_for_wrench(&robot, &Q0, &Vector6::zeros());
    let mut nan_q = Q0;
    nan_q[2] = f64::NAN;
    let mut inf_qd = [0.0; 6];
    inf_qd[4] = f64::INFINITY;
    let mut nan_tau = tau.clone();
    nan_tau[5] = f64::NAN;
    let cases = [
        ("t", 0),
        ("q", 2),
        ("qd", 4),
        ("tau_s", 5),
        ("finger_closure", 0),
    ];
    for (argument, index) in cases {
        let mut ctrl = controller(ControllerParams::named("table1").unwrap(), 1000.0);
        let mut cmd = Command::new(6);
        for k in 0..10 {
            ctrl.step(&good_sample(k as f64 * 1e-3, &Q0, &tau), &mut cmd);
        }
        assert!(
            cmd.joint_velocity.iter().any(|v| *v != 0.0),
            "moving before the fault"
        );
        let good = good_sample(0.010, &Q0, &tau);
        let bad = match argument {
            "t" => SensorSample {
                t: f64::NAN,
                ..good
            },
            "q" => SensorSample { q: &nan_q, ..good },
            "qd" => SensorSample {
                qd: &inf_qd,
                ..good
            },
            "tau_s" => SensorSample {
                tau_s: &nan_tau,
                ..good
            },
            _ => SensorSample {
                finger_closure: f64::NEG_INFINITY,
                ..good
            },
        };
        let state = ctrl.step(&bad, &mut cmd);
        assert_eq!(
            state.status,
            GraspStatus::Fault {
                reason: FaultReason::NonFinite { argument, index }
            }
        );
        assert_stopped(&cmd);
        assert!(cmd.finger.is_finite() && state.twist_hand.iter().all(|v| *v == 0.0));
        // Latched: good samples afterwards do not move the arm, and a fresh command keeps the
        // finger target.
        let finger = cmd.finger;
        let mut fresh = Command::new(6);
        fresh.joint_velocity.fill(1.0);
        fresh.finger = -1.0;
        let state = ctrl.step(&good_sample(0.011, &Q0, &tau), &mut fresh);
        assert_eq!(state.status.name(), "fault");
        assert_stopped(&fresh);
        assert_eq!(fresh.finger, finger);
        // reset() starts a new attempt.
        ctrl.reset();
        let state = ctrl.step(&good_sample(0.012, &Q0, &tau), &mut cmd);
        assert_eq!(state.status, GraspStatus::Approaching);
        assert!(cmd.joint_velocity.iter().any(|v| *v != 0.0));
    }
}

#[test]
fn wrong_lengths_fault() {
    let robot = Robot::mico();
    let tau = torques_for_wrench(&robot, &Q0, &Vector6::zeros());
    let mut ctrl = controller(ControllerParams::named("table1").unwrap(), 1000.0);
    let mut cmd = Command::new(6);
    let state = ctrl.step(
        &SensorSample {
            q: &Q0[..5],
            ..good_sample(0.0, &Q0, &tau)
        },
        &mut cmd,
    );
    assert_eq!(
        state.status,
        GraspStatus::Fault {
            reason: FaultReason::WrongLength {
                argument: "q",
                expected: 6,
                actual: 5
            }
        }
    );
    assert_stopped(&cmd);

    let mut ctrl = controller(ControllerParams::named("table1").unwrap(), 1000.0);
    let state = ctrl.step(
        &SensorSample {
            tau_s: &[0.0; 7],
            ..good_sample(0.0, &Q0, &tau)
        },
        &mut cmd,
    );
    assert_eq!(
        state.status,
        GraspStatus::Fault {
            reason: FaultReason::WrongLength {
                argument: "tau_s",
                expected: 6,
                actual: 7
            }
        }
    );

    let mut ctrl = controller(ControllerParams::named("table1").unwrap(), 1000.0);
    let mut short = Command::new(5);
    short.joint_velocity.fill(1.0);
    let state = ctrl.step(&good_sample(0.0, &Q0, &tau), &mut short);
    assert_eq!(state.status.name(), "fault");
    assert!(short.joint_velocity.iter().all(|v| *v == 0.0));
}

#[test]
fn stale_input_faults() {
    let robot = Robot::mico();
    let tau = torques_for_wrench(&robot, &Q0, &Vector6::zeros());
    let p = ControllerParams::named("table1").unwrap();
    // Time standing still, time going back, and a gap beyond the timeout.
    for (t1, expected) in [
        (
            0.0,
            GraspStatus::Fault {
                reason: FaultReason::TimeNotAdvancing {
                    t: 0.0,
                    previous: 0.0,
                },
            },
        ),
        (
            -0.001,
            GraspStatus::Fault {
                reason: FaultReason::TimeNotAdvancing {
                    t: -0.001,
                    previous: 0.0,
                },
            },
        ),
        (
            0.051,
            GraspStatus::Fault {
                reason: FaultReason::InputTimeout {
                    gap: 0.051,
                    timeout: p.safety.input_timeout,
                },
            },
        ),
    ] {
        let mut ctrl = controller(p.clone(), 1000.0);
        let mut cmd = Command::new(6);
        ctrl.step(&good_sample(0.0, &Q0, &tau), &mut cmd);
        let state = ctrl.step(&good_sample(t1, &Q0, &tau), &mut cmd);
        assert_eq!(state.status, expected);
        assert_stopped(&cmd);
    }
    // A gap within the timeout (a 100 Hz stream with one sample lost) is fine.
    let mut ctrl = controller(p, 100.0);
    let mut cmd = Command::new(6);
    ctrl.step(&good_sample(0.0, &Q0, &tau), &mut cmd);
    let state = ctrl.step(&good_sample(0.02, &Q0, &tau), &mut cmd);
    assert_eq!(state.status, GraspStatus::Approaching);
}

#[derive(Debug)]
struct BrokenBias(GravityBias);

impl BiasModel for BrokenBias {
    fn dof(&self) -> usize {
        6
    }
    fn workspace_shape(&self) -> &tg_calibration::WorkspaceShape {
        self.0.workspace_shape()
    }
    fn workspace(&self) -> tg_calibration::BiasWorkspace {
        self.0.workspace()
    }
    fn predict(
        &self,
        q: &[f64],
        qd: &[f64],
        ws: &mut tg_calibration::BiasWorkspace,
        tau_bias: &mut [f64],
    ) {
        self.0.predict(q, qd, ws, tau_bias);
        tau_bias[1] = f64::NAN;
    }
    fn residual_std(&self) -> &[f64] {
        self.0.residual_std()
    }
    fn kind_name(&self) -> &'static str {
        "broken"
    }
}

#[test]
fn a_non_finite_bias_prediction_faults() {
    let robot = Robot::mico();
    let bias = BrokenBias(GravityBias::new(&robot));
    let tau = torques_for_wrench(&robot, &Q0, &Vector6::zeros());
    let mut ctrl = TactileController::new(
        robot,
        bias,
        ControllerParams::named("table1").unwrap(),
        1000.0,
    )
    .unwrap();
    let mut cmd = Command::new(6);
    let state = ctrl.step(&good_sample(0.0, &Q0, &tau), &mut cmd);
    assert_eq!(
        state.status,
        GraspStatus::Fault {
            reason: FaultReason::NonFinite {
                argument: "tau_bias",
                index: 1
            }
        }
    );
    assert_stopped(&cmd);
}

#[test]
fn hand_speed_is_capped_and_the_velocity_state_does_not_wind_up() {
    let mut p = ControllerParams::named("table1").unwrap();
    p.laws.alpha_vx = 10.0; // 5 N would ask for 50 m/s
    let cap = p.safety.max_linear_speed;
    let mut ctrl = controller(p, 1000.0);
    let mut cmd = Command::new(6);
    let state = hold_wrench(
        &mut ctrl,
        &Q0,
        Vector6::new(5.0, 0.0, 0.0, 0.0, 0.0, 0.0),
        0.0,
        2000,
        &mut cmd,
    );
    let v = state.twist_hand.fixed_rows::<3>(0).norm();
    assert!((v - cap).abs() < 1e-9, "|v| = {v}");
    assert!(state.velocity_hand.fixed_rows::<3>(0).norm() <= cap + 1e-12);
    // The cap scales the whole twist: the approach component shrank with the lateral one.
    assert!(
        state.twist_hand[0] > 0.0
            && state.twist_hand[2] > 0.0
            && state.twist_hand[2] < 0.0055 * 0.02
    );
}

fn jacobian(robot: &Robot, q: &[f64]) -> tg_kinematics::nalgebra::Matrix6xX<f64> {
    robot
        .jacobian(q, Frame::Hand, &mut robot.workspace())
        .unwrap()
        .clone()
}

fn realised(robot: &Robot, q: &[f64], qd: &[f64]) -> Vector6<f64> {
    Vector6::from_column_slice((jacobian(robot, q) * DVector::from_column_slice(qd)).as_slice())
}

#[test]
fn commanded_twists_are_realised_by_the_joint_velocities() {
    let robot = Robot::mico();
    let mut mapper = JointVelocityMapper::new(
        robot.clone(),
        &ControllerParams::named("table1").unwrap(),
        1000.0,
    )
    .unwrap();
    let poses = [
        Q0,
        [4.80469, 2.92482, 1.002, 4.20319, 1.4458, 1.3233],
        [0.0, 2.9, 1.3, 4.2, 1.4, 0.0],
    ];
    let twists = [
        Vector6::new(0.0, 0.0, 0.0055, 0.0, 0.0, 0.0),
        Vector6::new(0.01, -0.004, 0.002, 0.05, -0.02, 0.1),
        Vector6::new(0.0, 0.0, 0.0, 0.0, 0.0, -0.0625),
    ];
    for q in &poses {
        for v in &twists {
            let mut qd = [0.0; 6];
            let r = mapper.map(q, v, &mut qd).unwrap();
            assert_eq!(r.scale, 1.0, "{r:?}");
            assert!((realised(&robot, q, &qd) - v).norm() < 1e-9);
            assert_eq!(r.twist_hand, *v);
        }
    }
}

#[test]
fn joint_velocity_limits_scale_the_whole_twist() {
    let robot = Robot::mico();
    let mut p = ControllerParams::named("table1").unwrap();
    // The largest caps the parameters accept, and a twist under them: the joints bind.
    p.safety.max_linear_speed = tg_controller::limits::MAX_HAND_LINEAR_SPEED;
    p.safety.max_angular_speed = tg_controller::limits::MAX_HAND_ANGULAR_SPEED;
    let mut mapper = JointVelocityMapper::new(robot.clone(), &p, 1000.0).unwrap();
    let v = Vector6::new(0.12, -0.08, 0.1, 0.3, 0.0, -0.75);
    let mut qd = [0.0; 6];
    let r = mapper.map(&Q0, &v, &mut qd).unwrap();
    assert!(r.velocity_scale < 1.0, "{r:?}");
    // The binding joint runs exactly at its limit, none beyond.
    let ratios: Vec<f64> = qd
        .iter()
        .zip(robot.joints())
        .map(|(w, j)| w.abs() / j.limits.velocity)
        .collect();
    let worst = ratios.iter().cloned().fold(0.0, f64::max);
    assert!((worst - 1.0).abs() < 1e-12, "{ratios:?}");
    // Direction preserved: the joints realise the scaled twist, not a bent one.
    assert!((realised(&robot, &Q0, &qd) - v * r.scale).norm() < 1e-9);
    assert!((r.twist_hand - v * r.scale).norm() < 1e-15);
}

#[test]
fn joints_never_cross_their_position_limits() {
    let robot = Robot::mico();
    let p = ControllerParams::named("table1").unwrap();
    let mut mapper = JointVelocityMapper::new(robot.clone(), &p, 1000.0).unwrap();
    let upper = robot.joints()[1].limits.upper;
    let mut q = Q0;
    q[1] = upper - 0.03;
    // The twist that turns joint 2 alone, toward its upper limit, at 0.1 rad/s (under the speed caps).
    let j = jacobian(&robot, &q);
    let v = Vector6::from_column_slice(j.column(1).as_slice()) * 0.1;
    let mut qd = [0.0; 6];
    let r = mapper.map(&q, &v, &mut qd).unwrap();
    assert!((qd[1] - 0.1 * r.scale).abs() < 1e-6, "{qd:?}");
    assert!(r.position_scale < 1.0);
    let mut min_room = f64::INFINITY;
    for _ in 0..5000 {
        let v = Vector6::from_column_slice(jacobian(&robot, &q).column(1).as_slice()) * 0.1;
        let r = mapper.map(&q, &v, &mut qd).unwrap();
        assert!(r.position_scale <= 1.0);
        for i in 0..6 {
            q[i] += qd[i] * 1e-3;
        }
        min_room = min_room.min(upper - p.safety.joint_limit_margin - q[1]);
    }
    assert!(min_room > 0.0, "crossed: {min_room}");
    assert!(min_room < 1e-6, "approached the limit: {min_room}");
    // Moving away is not held back.
    let v = Vector6::from_column_slice(jacobian(&robot, &q).column(1).as_slice()) * -0.1;
    let r = mapper.map(&q, &v, &mut qd).unwrap();
    assert_eq!(r.position_scale, 1.0);
    assert!((qd[1] + 0.1).abs() < 1e-6, "{r:?} {qd:?}");
}

#[test]
fn speed_drops_near_singularities() {
    let robot = Robot::mico();
    let v = Vector6::new(0.0, 0.0, 0.01, 0.0, 0.0, 0.0);
    let mut p = ControllerParams::named("table1").unwrap();
    let mut qd_full = [0.0; 6];
    JointVelocityMapper::new(robot.clone(), &p, 1000.0)
        .unwrap()
        .map(&Q0, &v, &mut qd_full)
        .unwrap();
    // A threshold above this pose's manipulability (7.6e-3): scaled by w / threshold.
    p.safety.slow_manipulability = 0.02;
    p.safety.min_singular_scale = 0.0;
    let mut mapper = JointVelocityMapper::new(robot.clone(), &p, 1000.0).unwrap();
    let mut qd = [0.0; 6];
    let r = mapper.map(&Q0, &v, &mut qd).unwrap();
    let expected = r.conditioning.manipulability / 0.02;
    assert!((0.3..0.5).contains(&expected));
    assert!((r.singular_scale - expected).abs() < 1e-12 && (r.scale - expected).abs() < 1e-12);
    for i in 0..6 {
        assert!((qd[i] - qd_full[i] * expected).abs() < 1e-12);
    }
    // At a singularity (all joints at pi: the arm straight up), the floor keeps a finite, slow
    // command so the hand can still move out.
    let p = ControllerParams::named("table1").unwrap();
    let mut mapper = JointVelocityMapper::new(robot.clone(), &p, 1000.0).unwrap();
    let q = [std::f64::consts::PI; 6];
    let r = mapper.map(&q, &v, &mut qd).unwrap();
    assert!(r.conditioning.near_singular);
    assert_eq!(r.singular_scale, p.safety.min_singular_scale);
    assert!(qd.iter().all(|w| w.is_finite()));
}

#[test]
fn mapper_rejects_bad_input_with_an_error() {
    let robot = Robot::mico();
    let mut mapper =
        JointVelocityMapper::new(robot, &ControllerParams::named("table1").unwrap(), 1000.0)
            .unwrap();
    let mut qd = [0.0; 6];
    let err = mapper
        .map(&Q0[..4], &Vector6::zeros(), &mut qd)
        .unwrap_err();
    assert!(
        err.to_string().contains("'q' has length 4, expected 6"),
        "{err}"
    );
    let err = mapper
        .map(&Q0, &Vector6::repeat(f64::NAN), &mut qd)
        .unwrap_err();
    assert!(err.to_string().contains("twist_hand"), "{err}");
    let err = mapper
        .map(&Q0, &Vector6::zeros(), &mut [0.0; 3])
        .unwrap_err();
    assert!(err.to_string().contains("qd_out"), "{err}");
}
