//! Estimate the hand wrench from a log with a trained model, offline.
//!
//! ```text
//! cargo run -p tg-app --example estimate_from_log
//! ```
//!
//! A real arm's session arrives as a log: a ROS 2 bag of `sensor_msgs/JointState` (the
//! torques in `effort`) or a recording of this project. `estimate` replays it through the
//! controller's own estimator: the calibration removes each joint's bias, the rest is mapped to
//! the wrench at the hand with its uncertainty, and the contact test marks where a touch is
//! confirmed. This example makes its log first: a short simulated grasp, recorded. It then
//! forgets the simulation and estimates from the file alone, as you would from your arm's bag.

use tg_app::collect::collect;
use tg_app::estimate::{estimate, read_joint_log};
use tg_app::grasp::{grasp, GraspSetup};
use tg_app::Cancel;
use tg_calibration::{train, AnyBiasModel, BiasKind, TrainConfig};
use tg_controller::ControllerParams;
use tg_kinematics::Robot;
use tg_sim::{ExcitationPlan, ObjectSpec, SimConfig};

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let robot = Robot::mico();
    let dir = std::env::temp_dir().join("tactile-grasp-examples");
    std::fs::create_dir_all(&dir)?;

    // 1. A trained model: the physics model fitted to 20 s of simulated free motion, saved as
    //    a file (with a real arm: `tactile-grasp train --data free_motion_bag ...`).
    let sim = SimConfig::default();
    let plan = ExcitationPlan {
        duration: 20.0,
        ..ExcitationPlan::default()
    };
    let (data, _) = collect(&sim, &plan, &Cancel::new())?;
    let (train_set, val_set) = data.split(0.2, 500, 0)?;
    let (model, _) = train(
        BiasKind::ModelBased,
        &train_set,
        &val_set,
        &TrainConfig::default(),
        Some(&robot),
        &mut |_| std::ops::ControlFlow::Continue(()),
    )?;
    let model_file = dir.join("model_model-based.safetensors");
    model.save(&model_file)?;

    // 2. A log: a grasp of a packed box, at most 15 s, recorded as MCAP
    //    (joint states, torques, the truth).
    let object = ObjectSpec::from_toml_str(
        r#"
        name = "box"
        category = "attainable"
        [object]
        shape = "box"
        size = [0.06, 0.07, 0.14]   # along the approach, across it, up; m
        mass = 0.7
        [friction]
        table = 0.5                 # 3.4 N of table friction: the box stays put under the push
        hand = 0.9
        [approach]
        direction = "horizontal"
        height = 0.05
        gap = [0.025, 0.035]
        "#,
        "the example's box",
    )?;
    let log_file = dir.join("session.mcap");
    let setup = GraspSetup {
        seed: 1,
        max_time: 15.0,
        ..GraspSetup::new(object)
    };
    let run = grasp(&setup, model, Some(&log_file))?;
    let touched = run.outcome.true_contact_time_s;

    // 3. Offline: the log and the model file, nothing else. The joints are matched by the
    //    URDF's names; the estimator runs at the log's own rate.
    let log = read_joint_log(&log_file, None, Default::default())?;
    let model = AnyBiasModel::load_with_robot(&model_file, &robot)?;
    let params = ControllerParams::default();
    let est = estimate(&log, model, robot, &params)?;
    println!(
        "{}: {} samples at {:.0} Hz, tared over the first {} samples",
        log_file.display(),
        est.t.len(),
        est.rate_hz,
        est.tare_samples
    );
    for event in &est.events {
        println!("  {:>8.3} s  {:?}", event.t, event.kind);
    }
    if let (Some(first), Some(t_true)) = (est.events.first(), touched) {
        // The hand-frame force where the contact was confirmed, and its 1-sigma uncertainty.
        let k = est.t.partition_point(|&t| t < first.t);
        let (f, s) = (est.wrench_filtered[k], est.sigma_hand[k]);
        println!(
            "contact confirmed {:.0} ms after the true touch; f = ({:.2}, {:.2}, {:.2}) N, sigma ({:.2}, {:.2}, {:.2}) N",
            (first.t - t_true) * 1e3,
            f[0], f[1], f[2], s[0], s[1], s[2]
        );
    }
    Ok(())
}
