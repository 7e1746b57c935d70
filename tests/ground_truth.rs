//! Episodes graded against the simulation's truth: the oracle calibration reproduces the
//! simulated sensor's deterministic bias, a deliberately wrong calibration is caught as a false
//! contact (told from a real collision with the table), and a lifted object of known mass is
//! weighed.

use tg_app::oracle::{Calibration, OracleBias};
use tg_app::{grasp::grasp, grasp::GraspSetup};
use tg_calibration::BiasModel;
use tg_controller::{ClosingRule, ControllerParams};
use tg_kinematics::Robot;
use tg_sim::{
    collect_free_motion, ExcitationPlan, FreeMotionLog, ObjectSpec, SensorBias, SimConfig,
};

fn object(name: &str) -> ObjectSpec {
    ObjectSpec::bundled(name).unwrap()
}

#[test]
fn the_oracle_reproduces_the_simulated_deterministic_bias() {
    // Only the deterministic part of the sensor model: what the oracle claims to know.
    let sensor = SensorBias::default().deterministic_part();
    let config = SimConfig {
        bias: sensor.clone(),
        ..SimConfig::default()
    };
    let plan = ExcitationPlan {
        duration: 6.0,
        ..ExcitationPlan::default()
    };
    let log: FreeMotionLog = collect_free_motion(&config, &plan).unwrap();
    let robot = Robot::mico();
    let mut ws = robot.workspace();
    let oracle = OracleBias::new(robot.clone(), sensor.clone()).unwrap();
    let mut oracle_ws = oracle.workspace();
    let (mut tau_bias, mut std, mut tau_rigid) = ([0.0; 6], [0.0; 6], [0.0; 6]);
    let (mut worst_sensor, mut worst_oracle): (f64, f64) = (0.0, 0.0);
    for k in 0..log.rows {
        let q = FreeMotionLog::row(&log.q, k);
        let qd = FreeMotionLog::row(&log.qd, k);
        let tau_true = FreeMotionLog::row(&log.tau_true, k);
        let tau_meas = FreeMotionLog::row(&log.tau_measured, k);
        oracle.predict_with_std(q, qd, &mut oracle_ws, &mut tau_bias, &mut std);
        assert!(
            std.iter().all(|s| *s == 0.0),
            "no stochastic terms: {std:?}"
        );
        robot
            .inverse_dynamics(q, qd, &[0.0; 6], &mut ws, &mut tau_rigid)
            .unwrap();
        for i in 0..6 {
            // The simulated sensor is the model the oracle knows, exactly...
            let b = sensor.deterministic(i, q[i], qd[i], tau_true[i]);
            worst_sensor = worst_sensor.max((tau_meas[i] - tau_true[i] - b).abs());
            // ...and the oracle misses only what (q, qd) cannot tell: the inertial torque
            // tau_true - RNEA(q, qd, 0), seen through the sensor's gain error.
            let inertial = (tau_true[i] - tau_rigid[i]) * (1.0 + sensor.gain_error[i]);
            worst_oracle = worst_oracle.max((tau_meas[i] - tau_bias[i] - inertial).abs());
        }
    }
    assert!(worst_sensor < 1e-9, "sensor model mismatch {worst_sensor}");
    assert!(worst_oracle < 1e-9, "oracle mismatch {worst_oracle}");
}

fn setup(name: &str, rule: ClosingRule, tare: bool) -> GraspSetup {
    let mut params = ControllerParams::default();
    params.closing.rule = rule;
    if !tare {
        params.estimator.tare_time = 0.0;
    }
    GraspSetup {
        object: object(name),
        seed: 3,
        sim: SimConfig::default(),
        params,
        max_time: 40.0,
    }
}

fn oracle() -> Calibration {
    Calibration::Oracle(OracleBias::new(Robot::mico(), SimConfig::default().bias).unwrap())
}

#[test]
fn a_wrong_calibration_is_a_false_contact_and_no_tactile_success() {
    // The oracle of a sensor whose joint-2 offset is 0.8 N m off: several newtons at the hand
    // before anything is touched, with no tare to hide it.
    let mut wrong = SimConfig::default().bias;
    wrong.offset[1] += 0.8;
    let model = Calibration::Oracle(OracleBias::new(Robot::mico(), wrong).unwrap());
    // Without the start check (the paper's setup), the phantom is taken for a contact.
    let mut unchecked = setup("soda_can_heavy", ClosingRule::Latched, false);
    unchecked.params.closing.contact_min_travel = 0.0;
    let run = grasp(&unchecked, model.clone(), None).unwrap();
    let o = &run.outcome;
    let t_true = o.true_contact_time_s.expect("the hand does reach the can");
    let t_detected = o
        .detected_contact_time_s
        .expect("a contact is (wrongly) felt");
    assert!(
        t_detected < t_true - tg_app::grade::FALSE_CONTACT_TOLERANCE,
        "{t_detected} vs {t_true}"
    );
    assert!(o.false_contact);
    // A phantom of the calibration: nothing, the table included, touched the arm.
    assert!(!o.false_contact_on_fixture);
    assert!(o.detection_latency_s.is_none());
    assert!(!o.tactile_success);
    assert!(!o.refused_at_start);

    // With the default check the same phantom, felt before the hand has moved, is refused: no
    // detection, no false contact, a failure, and the hand never reaches the can.
    let run = grasp(
        &setup("soda_can_heavy", ClosingRule::Latched, false),
        model,
        None,
    )
    .unwrap();
    let o = &run.outcome;
    assert!(o.refused_at_start, "{}", run.final_status);
    assert!(
        run.final_status.contains("sensed at start"),
        "{}",
        run.final_status
    );
    assert!(o.detected_contact_time_s.is_none() && !o.false_contact);
    assert!(!o.success && !o.tactile_success);
    assert!(o.true_contact_time_s.is_none());
    assert!(o.closing_time_s.is_none());

    // The right calibration, the same scene: a real contact, felt within milliseconds.
    let run = grasp(
        &setup("soda_can_heavy", ClosingRule::Latched, false),
        oracle(),
        None,
    )
    .unwrap();
    let o = &run.outcome;
    assert!(!o.false_contact, "{o:?}");
    let latency = o.detection_latency_s.expect("a real detection");
    assert!((0.0..0.1).contains(&latency), "latency {latency}");
    assert!(!o.closing_on_air);
}

#[test]
fn a_lifted_object_of_known_mass_is_weighed() {
    let run = grasp(
        &setup("soda_can_heavy", ClosingRule::Latched, true),
        oracle(),
        None,
    )
    .unwrap();
    let o = &run.outcome;
    assert!(o.success, "{}", run.final_status);
    let (estimate, truth) = (o.mass_estimate_kg.unwrap(), o.mass_true_kg.unwrap());
    // 2 kg can: within 100 g (5 %) with the floor calibration.
    assert!(
        (estimate - truth).abs() < 0.1,
        "{estimate} kg vs {truth} kg"
    );
}

/// A graded episode built by hand: 3 s at 1 kHz, the object first touched at 2 s, contact
/// detected at 1.2 s, and the arm on the table over `fixture` (s).
fn grade_synthetic(fixture: std::ops::Range<f64>) -> tg_app::grade::GraspOutcome {
    grade_synthetic_touch(fixture, 1.2, &|_| 0.0)
}

/// As [`grade_synthetic`], with the contact detected at `detected` s and a true contact force
/// of `push(t)` N against the hand (along -z) from the touch on.
fn grade_synthetic_touch(
    fixture: std::ops::Range<f64>,
    detected: f64,
    push: &dyn Fn(f64) -> f64,
) -> tg_app::grade::GraspOutcome {
    use tg_calibration::NoBias;
    use tg_controller::{Command, SensorSample, TactileController};

    let mut trace = tg_app::trace::GraspTrace::default();
    for k in 0..3000 {
        let t = k as f64 * 1e-3;
        trace.t.push(t);
        trace.wrench_estimated.push([0.0; 6]);
        trace.wrench_filtered.push([0.0; 6]);
        trace.wrench_sigma.push([0.0; 6]);
        let touching = t >= 2.0;
        let f_z = if touching { -push(t) } else { 0.0 };
        trace.wrench_true.push([0.0, 0.0, f_z, 0.0, 0.0, 0.0]);
        trace.status.push("approaching");
        trace.finger_target.push(0.0);
        trace.finger_closure.push(0.0);
        trace.object_rise.push(0.0);
        trace.manipulability.push(0.01);
        trace.contact_true.push(touching);
        trace.fixture_true.push(fixture.contains(&t));
    }
    let robot = Robot::mico();
    let mut ctrl = TactileController::new(
        robot,
        NoBias::new(vec![0.02; 6]),
        ControllerParams::default(),
        1000.0,
    )
    .unwrap();
    let q = [4.8, 2.9, 1.0, 4.2, 1.4, 1.3];
    let sample = SensorSample {
        t: 0.0,
        q: &q,
        qd: &[0.0; 6],
        tau_s: &[0.0; 6],
        finger_closure: 0.0,
    };
    let mut state = ctrl.step(&sample, &mut Command::new(6)).clone();
    state.t_contact = Some(detected);
    let report = tg_sim::EpisodeReport {
        object: "synthetic".into(),
        category: None,
        seed: 0,
        metrics: tg_sim::EpisodeMetrics {
            time_to_first_contact: Some(2.0),
            ..Default::default()
        },
        control_steps: 3000,
        wall_time: 0.0,
    };
    tg_app::grade::GraspOutcome::grade(&report, &trace, &state, None, &ControllerParams::default())
}

#[test]
fn a_false_contact_while_the_arm_strikes_the_table_is_told_from_a_phantom() {
    // The arm on the table just before the detection: a real force, felt on the wrong thing.
    let struck = grade_synthetic(1.1..1.5);
    assert!(
        struck.false_contact && struck.false_contact_on_fixture,
        "{struck:?}"
    );
    // Nothing touching anything before the detection: a phantom of the calibration.
    let phantom = grade_synthetic(2.5..2.6);
    assert!(
        phantom.false_contact && !phantom.false_contact_on_fixture,
        "{phantom:?}"
    );
    // A table contact long before the detection does not explain it.
    let earlier = grade_synthetic(0.2..0.4);
    assert!(!earlier.false_contact_on_fixture, "{earlier:?}");
}

#[test]
fn a_detection_while_the_hand_touches_too_lightly_to_feel_is_unfelt() {
    let threshold = ControllerParams::default().closing.contact_force;
    // The empty can pushed across the table: its friction, 0.07 N, is all there is to feel.
    let pushed = grade_synthetic_touch(0.0..0.0, 2.5, &|_| 0.07);
    assert!(!pushed.false_contact, "{pushed:?}");
    assert!(
        pushed.unfelt_contact && !pushed.tactile_success,
        "{pushed:?}"
    );
    assert!((pushed.true_force_at_detection_n.unwrap() - 0.07).abs() < 1e-12);
    // A touch that presses with the threshold's force is felt.
    let pressed = grade_synthetic_touch(0.0..0.0, 2.5, &|_| threshold);
    assert!(
        !pressed.unfelt_contact && !pressed.false_contact,
        "{pressed:?}"
    );
    // An impact long before the detection does not explain it: only the window before counts.
    let bounced = grade_synthetic_touch(0.0..0.0, 2.5, &|t| if t < 2.1 { 5.0 } else { 0.0 });
    assert!(bounced.unfelt_contact, "{bounced:?}");
    // A false contact is not also unfelt: it is counted once, as false.
    let phantom = grade_synthetic(0.0..0.0);
    assert!(
        phantom.false_contact && !phantom.unfelt_contact,
        "{phantom:?}"
    );
    assert_eq!(phantom.true_force_at_detection_n, Some(0.0));
}

#[test]
fn the_slim_can_that_slides_under_the_push_is_felt_by_its_steady_push() {
    // Its table friction, 0.9 N, is under the 1.5 N contact force: the hand pushes it along.
    let base = setup("can_slim", ClosingRule::Latched, true);
    let sustained = base.params.closing.contact_sustained_time;
    let run = grasp(&base, oracle(), None).unwrap();
    let o = &run.outcome;
    let t_true = o.true_contact_time_s.expect("the hand reaches the can");
    let t_detected = o.detected_contact_time_s.expect("the push is felt");
    assert!(!o.false_contact && !o.unfelt_contact, "{o:?}");
    // Felt within a few seconds of the touch, as a steady push, not by chance 30 s later.
    assert!(
        t_detected > t_true + sustained && t_detected < t_true + sustained + 3.0,
        "{t_detected} vs {t_true}"
    );
    assert!(o.tactile_success, "{}", run.final_status);

    // Without the steady push the same approach feels nothing for at least as long.
    let mut off = base.clone();
    off.params.closing.contact_sustained_time = 0.0;
    off.max_time = t_detected + 1.0;
    let run = grasp(&off, oracle(), None).unwrap();
    assert_eq!(
        run.outcome.detected_contact_time_s, None,
        "{:?}",
        run.outcome
    );
}
