//! Episodes graded against the simulation's truth: the oracle calibration reproduces the
//! simulated sensor's deterministic bias, a deliberately wrong calibration is caught as a false
//! contact, and a lifted object of known mass is weighed.

use tg_app::oracle::{Calibration, OracleBias};
use tg_app::pipeline::{grasp, GraspSetup};
use tg_calibration::BiasModel;
use tg_controller::{ClosingRule, ControllerParams};
use tg_kinematics::Robot;
use tg_sim::{
    collect_free_motion, ExcitationPlan, FreeMotionLog, ObjectSpec, SensorBias, SimConfig,
};

fn object(name: &str) -> ObjectSpec {
    ObjectSpec::from_file(format!(
        "{}/data/objects/{name}.toml",
        env!("CARGO_MANIFEST_DIR")
    ))
    .unwrap()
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
    let run = grasp(
        &setup("soda_can_heavy", ClosingRule::Latched, false),
        model,
        None,
    )
    .unwrap();
    let o = &run.outcome;
    let t_true = o.true_contact_time_s.expect("the hand does reach the can");
    let t_detected = o
        .detected_contact_time_s
        .expect("a contact is (wrongly) felt");
    assert!(
        t_detected < t_true - tg_app::pipeline::FALSE_CONTACT_TOLERANCE,
        "{t_detected} vs {t_true}"
    );
    assert!(o.false_contact);
    assert!(o.detection_latency_s.is_none());
    assert!(!o.tactile_success);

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
