//! The sensor bias model (size at the hand, seeding, the off switch) and the control rates.

mod common;

use common::object;
use tg_kinematics::nalgebra::Vector6;
use tg_kinematics::{Damping, Frame, Robot};
use tg_sim::{
    collect_free_motion, collect_free_motion_until, ExcitationPlan, JointCommand, Scene,
    SensorBias, Sim, SimConfig, SimError,
};

/// The default bias, mapped to the hand like an uncalibrated estimator would, is 1-3 N in the
/// paper's scene, both still and while approaching at the paper's 5.5 mm/s.
#[test]
fn default_bias_is_one_to_three_newtons_at_the_hand() {
    let robot = Robot::mico();
    let mut ws = robot.workspace();
    let mut sim = Sim::with_object(SimConfig::default(), object("soda_can")).unwrap();
    sim.reset(1000).unwrap();
    let (mut still, mut moving) = (Vec::new(), Vec::new());
    let mut cmd = JointCommand::default();
    for k in 0..3000 {
        let obs = *sim.observation();
        let twist = if k < 1000 {
            Vector6::zeros()
        } else {
            Vector6::new(0.0, 0.0, 0.0055, 0.0, 0.0, 0.0)
        };
        robot
            .joint_velocities_from_twist(
                &obs.q,
                &twist,
                Frame::Hand,
                &Damping::default(),
                &mut ws,
                &mut cmd.joint_velocity,
            )
            .unwrap();
        sim.step(&cmd).unwrap();
        let bias = sim.ground_truth().sensor_bias;
        let f = robot
            .wrench_from_torques(&sim.observation().q, &bias, &Damping::default(), &mut ws)
            .unwrap();
        let norm = f.hand.fixed_rows::<3>(0).norm();
        if (200..1000).contains(&k) {
            still.push(norm);
        } else if k >= 1300 {
            moving.push(norm);
        }
        assert!(
            sim.ground_truth().contact_wrench_hand.norm() == 0.0,
            "no contact in this window"
        );
    }
    let mean = |v: &[f64]| v.iter().sum::<f64>() / v.len() as f64;
    let (s, m) = (mean(&still), mean(&moving));
    eprintln!("uncalibrated bias at the hand: still {s:.2} N, approaching {m:.2} N");
    assert!((1.0..=3.0).contains(&s), "still: {s} N");
    assert!((1.0..=3.0).contains(&m), "approaching: {m} N");
}

#[test]
fn bias_off_means_measured_equals_true_and_seeds_change_only_the_random_part() {
    let start = [1.415, 1.7, 4.263, 0.859, 1.818, 2.134];
    let cmd = JointCommand {
        joint_velocity: [0.1, -0.05, 0.1, 0.2, 0.1, -0.2],
        finger: 0.0,
    };
    let mut off = Sim::new(
        SimConfig {
            bias: SensorBias::off(),
            ..Default::default()
        },
        Scene::FreeSpace { start },
    )
    .unwrap();
    for _ in 0..300 {
        off.step(&cmd).unwrap();
        assert_eq!(off.observation().tau_measured, off.ground_truth().tau_true);
    }
    // Deterministic part only: two seeds give the same bias; with noise they differ.
    let det = SimConfig {
        bias: SensorBias::default().deterministic_part(),
        ..Default::default()
    };
    let run = |config: &SimConfig, seed: u64| {
        let mut sim = Sim::new(config.clone(), Scene::FreeSpace { start }).unwrap();
        sim.reset(seed).unwrap();
        for _ in 0..300 {
            sim.step(&cmd).unwrap();
        }
        sim.ground_truth().sensor_bias
    };
    assert_eq!(run(&det, 1), run(&det, 2));
    assert_ne!(run(&det, 1), [0.0; 6]);
    let full = SimConfig::default();
    assert_ne!(run(&full, 1), run(&full, 2));
    assert_eq!(run(&full, 3), run(&full, 3));
}

#[test]
fn the_control_rate_sets_the_period_and_the_sensor_sample() {
    let start = [1.415, 1.7, 4.263, 0.859, 1.818, 2.134];
    let cmd = JointCommand {
        joint_velocity: [0.2, 0.0, 0.0, 0.0, 0.0, 0.0],
        finger: 0.0,
    };
    let mut fast = Sim::new(
        SimConfig {
            bias: SensorBias::off(),
            ..Default::default()
        },
        Scene::FreeSpace { start },
    )
    .unwrap();
    let mut slow = Sim::new(
        SimConfig {
            control_rate_hz: 100,
            bias: SensorBias::off(),
            ..Default::default()
        },
        Scene::FreeSpace { start },
    )
    .unwrap();
    let mut mean = [0.0; 6];
    for _ in 0..10 {
        fast.step(&cmd).unwrap();
        for i in 0..6 {
            mean[i] += fast.observation().tau_measured[i] / 10.0;
        }
    }
    slow.step(&cmd).unwrap();
    assert!((slow.observation().t - 0.01).abs() < 1e-12);
    assert_eq!(slow.physics_steps(), 10);
    // Same physics; the 100 Hz sample is the mean of the ten 1 kHz samples.
    assert_eq!(slow.observation().q, fast.observation().q);
    for i in 0..6 {
        assert!((slow.observation().tau_measured[i] - mean[i]).abs() < 1e-9);
    }
    for rate in [0, 300, 2000] {
        let config = SimConfig {
            control_rate_hz: rate,
            ..Default::default()
        };
        assert!(matches!(
            Sim::new(config, Scene::FreeSpace { start }),
            Err(SimError::InvalidConfig {
                setting: "control_rate_hz",
                ..
            })
        ));
    }
}

#[test]
fn bad_commands_and_settings_are_rejected() {
    let start = [1.415, 1.7, 4.263, 0.859, 1.818, 2.134];
    let mut sim = Sim::new(SimConfig::default(), Scene::FreeSpace { start }).unwrap();
    let mut cmd = JointCommand::default();
    cmd.joint_velocity[3] = f64::NAN;
    match sim.step(&cmd) {
        Err(SimError::NonFiniteCommand { field }) => assert_eq!(field, "joint_velocity[3]"),
        other => panic!("expected a command error, got {other:?}"),
    }
    assert_eq!(sim.time(), 0.0, "a rejected command does not advance time");
    let bad = SimConfig {
        solver_iterations: 0,
        ..Default::default()
    };
    assert!(matches!(
        Sim::new(bad, Scene::FreeSpace { start }),
        Err(SimError::InvalidConfig { .. })
    ));
    let mut bias = SensorBias::default();
    bias.noise_std[2] = -1.0;
    let bad = SimConfig {
        bias,
        ..Default::default()
    };
    assert!(matches!(
        Sim::new(bad, Scene::FreeSpace { start }),
        Err(SimError::InvalidConfig {
            setting: "bias.noise_std",
            ..
        })
    ));
}

/// The excitation sweeps every joint both ways without touching the table, and logs the
/// measured torque beside the truth.
#[test]
fn excitation_covers_both_directions_of_every_joint_without_contact() {
    let plan = ExcitationPlan {
        duration: 20.0,
        speeds: vec![0.4, 0.15],
        dwell: 0.1,
        ..Default::default()
    };
    let config = SimConfig {
        control_rate_hz: 100,
        ..Default::default()
    };
    let log = collect_free_motion(&config, &plan).unwrap();
    assert_eq!(log.rows, 2000);
    assert_eq!(log.rate_hz, 100);
    assert_eq!(log.contact_rows, 0);
    for i in 0..6 {
        let qd: Vec<f64> = (0..log.rows).map(|r| log.qd[6 * r + i]).collect();
        let up = qd.iter().filter(|v| **v > 0.05).count();
        let down = qd.iter().filter(|v| **v < -0.05).count();
        assert!(
            up > 30 && down > 30,
            "joint {i}: {up} samples up, {down} down"
        );
    }
    let bias_rms: f64 = (0..log.rows * 6)
        .map(|k| (log.tau_measured[k] - log.tau_true[k]).powi(2))
        .sum::<f64>()
        .sqrt();
    assert!(bias_rms > 0.0);
    assert!(log.t.windows(2).all(|w| (w[1] - w[0] - 0.01).abs() < 1e-9));
    assert!(matches!(
        collect_free_motion(
            &config,
            &ExcitationPlan {
                duration: -1.0,
                ..Default::default()
            }
        ),
        Err(SimError::InvalidConfig {
            setting: "excitation.duration",
            ..
        })
    ));
}

#[test]
fn a_collection_stops_when_asked_and_is_unchanged_when_not() {
    let plan = ExcitationPlan {
        duration: 1.0,
        ..Default::default()
    };
    let config = SimConfig::default();
    let whole = collect_free_motion(&config, &plan).unwrap();
    let never = collect_free_motion_until(&config, &plan, &|| false).unwrap();
    assert_eq!(never.tau_measured, whole.tau_measured);
    assert_eq!(never.q, whole.q);
    // Asked on the first tick and every 100 ticks after: stopping at the fourth look ends the
    // collection 0.3 s into the plan's 1800 s.
    let looks = std::cell::Cell::new(0);
    let long = ExcitationPlan {
        duration: 1800.0,
        ..Default::default()
    };
    let stop = || {
        looks.set(looks.get() + 1);
        looks.get() >= 4
    };
    match collect_free_motion_until(&config, &long, &stop) {
        Err(SimError::Cancelled { after_s, of_s }) => {
            assert!((after_s - 0.3).abs() < 1e-9, "stopped at {after_s} s");
            assert_eq!(of_s, 1800.0);
        }
        other => panic!("expected a cancelled collection, got {other:?}"),
    }
}
