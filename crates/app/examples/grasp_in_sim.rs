//! Run one grasp in the simulation and read its outcome.
//!
//! ```text
//! cargo run -p tg-app --example grasp_in_sim
//! ```
//!
//! The simulated Mico approaches a soda can that stands against a low rail, feels the touch
//! through its joint torque sensors alone, regulates the push to 2.5 N, closes the fingers and
//! lifts. The simulation knows the truth (when the hand really touched, the true force), so the
//! outcome says not only whether the can was lifted but whether the controller really felt it.
//! Before the grasp the arm needs a calibration: here a quick one, 20 s of free motion and the
//! physics model fitted to it (the demo records 4 x 300 s and trains every model).

use tg_app::collect::collect;
use tg_app::grasp::{grasp, GraspSetup};
use tg_app::Cancel;
use tg_calibration::{train, BiasKind, TrainConfig};
use tg_controller::{ClosingRule, ControllerParams};
use tg_kinematics::Robot;
use tg_sim::{ExcitationPlan, ObjectSpec, SimConfig};

/// The scene, in the format of the bundled object files (docs/SIMULATION.md, "Objects, scenes
/// and sets"): the paper's 0.35 kg can, with a rail behind it that takes the push.
const CAN_AGAINST_A_RAIL: &str = r#"
name = "can_against_a_rail"
category = "attainable"

[object]
shape = "cylinder"
radius = 0.033
height = 0.122
mass = 0.35

[friction]
table = 0.5
hand = 0.9
palm = 0.5
backstop = 0.3

[approach]
direction = "horizontal"
gap = [0.025, 0.035]          # palm to can at the start, m
lateral = [-0.01, 0.01]
vertical = [-0.005, 0.005]
approach_yaw = [-0.05, 0.05]

[backstop]
gap = 0.0
height = 0.035                # a low rail, below the fingers
"#;

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let robot = Robot::mico();
    let sim = SimConfig::default(); // 1 kHz control, the sensor's bias, drift and noise

    // 1. Calibrate: free motion in the simulation, then the physics model fitted to it.
    let plan = ExcitationPlan {
        duration: 20.0,
        ..ExcitationPlan::default()
    };
    let (data, _log) = collect(&sim, &plan, &Cancel::new())?;
    let (train_set, val_set) = data.split(0.2, 500, 0)?;
    let (model, _) = train(
        BiasKind::ModelBased,
        &train_set,
        &val_set,
        &TrainConfig::default(),
        Some(&robot),
        &mut |_| std::ops::ControlFlow::Continue(()),
    )?;

    // 2. Grasp: the scene, a seed (the start pose and the sensor noise), the default
    //    controller parameters (docs/CONTROLLER.md) with the paper's closing rule (regulate the
    //    force until it settles, then close; the default `latched` closes at first contact),
    //    at most 40 s of simulated time.
    let mut params = ControllerParams::default();
    params.closing.rule = ClosingRule::Regulated;
    let setup = GraspSetup {
        seed: 3,
        max_time: 40.0,
        params,
        ..GraspSetup::new(ObjectSpec::from_toml_str(
            CAN_AGAINST_A_RAIL,
            "the example's can",
        )?)
    };
    let run = grasp(&setup, model, None)?; // Some(path) also records it as MCAP for Foxglove

    // 3. Read the outcome: the simulation's verdict, and what the controller felt.
    let o = &run.outcome;
    let s = |t: Option<f64>| t.map_or("never".to_string(), |t| format!("{t:.2} s"));
    println!("controller's last status: {}", run.final_status);
    println!("true first contact:       {}", s(o.true_contact_time_s));
    println!("contact detected:         {}", s(o.detected_contact_time_s));
    println!("false contact:            {}", o.false_contact);
    println!("fingers closed at:        {}", s(o.closing_time_s));
    if let (Some(est), Some(truth)) = (o.window_estimated, o.window_true) {
        println!(
            "f_z before closing:       {:.2} N estimated, {:.2} N true",
            est[2], truth[2]
        );
    }
    if let Some(m) = o.mass_estimate_kg {
        println!(
            "weighed in the hand:      {m:.3} kg (true {:.3} kg)",
            setup.object.mass
        );
    }
    println!("lifted and held:          {}", o.success);
    println!("tactile success:          {}", o.tactile_success);
    Ok(())
}
