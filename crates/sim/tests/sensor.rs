//! The joint torque sensor against the kinematics crate's model: at rest, in free motion, and
//! pressing a fixed object.

mod common;

use common::{estimate, object, phase, TwistPolicy};
use tg_kinematics::{Frame, Robot};
use tg_sim::{EpisodeGrader, JointCommand, Scene, SensorBias, Sim, SimConfig};

fn no_bias() -> SimConfig {
    SimConfig {
        bias: SensorBias::off(),
        ..Default::default()
    }
}

#[test]
fn at_rest_the_sensor_reads_the_gravity_torques() {
    let robot = Robot::mico();
    let mut ws = robot.workspace();
    let poses = [
        [1.415, 1.564, 4.263, 0.859, 1.818, 2.134],
        [0.3, 2.2, 3.6, 1.5, 2.5, -0.7],
        [4.80469, 2.92482, 1.002, 4.20319, 1.4458, 1.3233],
        [2.0, 3.3, 2.0, -1.0, 1.0, 0.5],
    ];
    for start in poses {
        let mut sim = Sim::new(no_bias(), Scene::FreeSpace { start }).unwrap();
        for _ in 0..1500 {
            sim.step(&JointCommand::default()).unwrap();
        }
        let obs = *sim.observation();
        let mut g = [0.0; 6];
        robot.gravity_torques(&obs.q, &mut ws, &mut g).unwrap();
        for i in 0..6 {
            assert!(
                (obs.tau_measured[i] - g[i]).abs() < 1e-3,
                "pose {start:?} joint {i}: measured {} vs g(q) {}",
                obs.tau_measured[i],
                g[i]
            );
        }
        assert!(
            g.iter().any(|v| v.abs() > 1.0),
            "a pose with real gravity load"
        );
        assert_eq!(sim.ground_truth().tau_ext, [0.0; 6]);
    }
}

#[test]
fn in_free_motion_the_estimated_wrench_is_near_zero() {
    let robot = Robot::mico();
    let mut ws = robot.workspace();
    let start = [1.415, 1.8, 4.263, 0.859, 1.818, 2.134];
    let mut sim = Sim::new(no_bias(), Scene::FreeSpace { start }).unwrap();
    let mut worst_f: f64 = 0.0;
    let mut worst_m: f64 = 0.0;
    let mut prev_qd = sim.observation().qd;
    let mut moved = 0.0;
    for k in 0..3000 {
        let t = k as f64 * 1e-3;
        let s = (2.0 * std::f64::consts::PI * 0.5 * t).sin();
        let cmd = JointCommand {
            joint_velocity: [0.3 * s, -0.2 * s, 0.3 * s, 0.5 * s, -0.4 * s, 0.5 * s],
            finger: 0.0,
        };
        sim.step(&cmd).unwrap();
        let obs = *sim.observation();
        let qdd: Vec<f64> = (0..6).map(|i| (obs.qd[i] - prev_qd[i]) / 1e-3).collect();
        prev_qd = obs.qd;
        moved += obs.qd.iter().map(|v| v.abs()).sum::<f64>() * 1e-3;
        if k < 200 {
            continue; // the servo's start transient
        }
        let mut tau_model = [0.0; 6];
        robot
            .inverse_dynamics(&obs.q, &obs.qd, &qdd, &mut ws, &mut tau_model)
            .unwrap();
        let w = estimate(&robot, &mut ws, &obs.q, &tau_model, &obs.tau_measured);
        worst_f = worst_f.max(w.fixed_rows::<3>(0).norm());
        worst_m = worst_m.max(w.fixed_rows::<3>(3).norm());
        assert_eq!(sim.ground_truth().tau_ext, [0.0; 6]);
    }
    eprintln!(
        "free motion: worst force {worst_f:.2e} N, moment {worst_m:.2e} N m, moved {moved:.2} rad"
    );
    assert!(moved > 1.0, "the arm moved ({moved} rad in total)");
    assert!(
        worst_f < 0.05,
        "largest force estimate in free motion {worst_f} N"
    );
    assert!(
        worst_m < 0.01,
        "largest moment estimate in free motion {worst_m} N m"
    );
}

/// Approach the backstop-supported can along hand +z, press, hold still, and compare the
/// estimate from the sensor torques with the simulator's contact wrench.
#[test]
fn pressing_a_supported_can_the_estimate_matches_the_contact_wrench() {
    let robot = Robot::mico();
    let mut ws = robot.workspace();
    let mut sim = Sim::with_object(no_bias(), object("soda_can_backstop")).unwrap();
    sim.reset(3).unwrap();
    let gap = sim.start().sample.gap;
    // Close the gap at 10 mm/s, push 0.5 mm further, then hold.
    let push = 0.0005;
    let mut policy = TwistPolicy::new(vec![
        phase((gap + push) / 0.01, Frame::Hand, [0.0, 0.0, 0.01], 0.0),
        phase(5.0, Frame::Hand, [0.0, 0.0, 0.0], 0.0),
    ]);
    let mut command = tg_plant::Command::new(6);
    let total = (gap + push) / 0.01 + 1.5;
    let mut sum_est = tg_kinematics::nalgebra::Vector6::zeros();
    let mut sum_true = tg_kinematics::nalgebra::Vector6::zeros();
    let mut n = 0.0;
    let mut grader = EpisodeGrader::begin(sim.step_truth());
    while sim.time() < total {
        let cmd = common::act(&mut policy, &sim, &mut command);
        sim.step_observed(&cmd, |t| grader.observe(t)).unwrap();
        if sim.time() > total - 0.5 {
            let obs = *sim.observation();
            let mut g = [0.0; 6];
            robot.gravity_torques(&obs.q, &mut ws, &mut g).unwrap();
            sum_est += estimate(&robot, &mut ws, &obs.q, &g, &obs.tau_measured);
            sum_true += sim.ground_truth().contact_wrench_hand;
            n += 1.0;
        }
    }
    let (est, truth) = (sum_est / n, sum_true / n);
    // Independent of the sensor: the servo torques kp (q_ref - q) + g(q_ref) (the drive's
    // gravity feed-forward) balance gravity and the contact, so the wrench they imply checks
    // the contact read-back.
    let obs = *sim.observation();
    let kp = sim.config().drive.arm_stiffness;
    let mut feed_forward = [0.0; 6];
    robot
        .gravity_torques(sim.joint_reference(), &mut ws, &mut feed_forward)
        .unwrap();
    let servo: Vec<f64> = (0..6)
        .map(|i| kp[i] * (sim.joint_reference()[i] - obs.q[i]) + feed_forward[i])
        .collect();
    let mut servo_tau = [0.0; 6];
    servo_tau.copy_from_slice(&servo);
    let mut g = [0.0; 6];
    robot.gravity_torques(&obs.q, &mut ws, &mut g).unwrap();
    let from_servo = estimate(&robot, &mut ws, &obs.q, &g, &servo_tau);
    eprintln!("servo {:?}", from_servo.as_slice());
    let f_true = truth.fixed_rows::<3>(0).norm();
    assert!(f_true > 2.0, "the hand presses the can: {truth:?}");
    assert!(
        truth[2] < 0.0,
        "reaction on the hand opposes the approach: f_z = {}",
        truth[2]
    );
    let f_err = (est - truth).fixed_rows::<3>(0).norm();
    eprintln!(
        "press: est {:?}\n       true {:?}",
        est.as_slice(),
        truth.as_slice()
    );
    assert!(
        f_err < 0.03 * f_true,
        "force estimate {est:?} vs true {truth:?}"
    );
    let servo_err = (from_servo - truth).fixed_rows::<3>(0).norm();
    assert!(
        servo_err < 0.05 * f_true,
        "servo-implied force {from_servo:?} vs contact read-back {truth:?}"
    );
    let m_err = (est - truth).fixed_rows::<3>(3).norm();
    assert!(
        m_err < 0.03 * f_true * 0.1 + 1e-3,
        "moment estimate {est:?} vs true {truth:?}"
    );
    assert!(grader.metrics().max_penetration < 1e-3);
}
