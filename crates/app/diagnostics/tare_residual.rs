//! Diagnostic: the part of a calibration's error that a zero taken at the start pose cannot
//! remove. For every configuration the benchmark's grasps pass through
//! (`tg_sim::scene_configurations`, four start samples per scene besides the corners), the
//! calibration's error at rest (its prediction minus the oracle's, the simulated sensor's exact
//! deterministic bias) is taken relative to the same grasp's start pose and mapped to the hand:
//! what remains of it at the contact and at the lift after a tare at the start. The zero tracking
//! also follows the error along the approach, so this bounds what it leaves at the contact.
//!
//! `cargo run --release -p tg-app --example diag_tare_residual -- MODELS_DIR` scores the models of a
//! demo's output folder; `... -- fit [seconds=300] [random-move speed=0.2] [no-drift]` first fits
//! model-based on the covering excitation of `bench.toml` (the demo's four sessions), with the
//! random moves at the given speed (rad/s), and the sensor's drift off during the collection
//! with `no-drift`, and prints the fitted gravity scales and once-per-turn terms beside the
//! sensor's.
//!
//! Writes nothing; prints a markdown table.

use tg_app::calibrate::calibrate;
use tg_app::oracle::OracleBias;
use tg_calibration::{AnyBiasModel, BiasKind, BiasModel, TrainConfig};
use tg_kinematics::{Damping, Robot};
use tg_sim::{GraspPhase, ObjectSet, SceneConfiguration, SimConfig};

/// RMS and largest |f| at the hand over every configuration of `phase` of (model − oracle) at
/// rest, relative to its grasp's start configuration.
fn since_start(
    model: &dyn BiasModel,
    oracle: &OracleBias,
    robot: &Robot,
    configs: &[SceneConfiguration],
    phase: GraspPhase,
) -> Result<(f64, f64, usize), Box<dyn std::error::Error>> {
    let (mut mws, mut ows, mut kws) = (model.workspace(), oracle.workspace(), robot.workspace());
    let mut error = |q: &[f64; 6]| {
        let (mut m, mut o) = ([0.0; 6], [0.0; 6]);
        model.predict(q, &[0.0; 6], &mut mws, &mut m);
        oracle.predict(q, &[0.0; 6], &mut ows, &mut o);
        std::array::from_fn::<f64, 6, _>(|i| m[i] - o[i])
    };
    let (mut sum_sq, mut worst, mut count) = (0.0, 0.0f64, 0);
    for c in configs.iter().filter(|c| c.phase == phase) {
        let Some(start) = configs.iter().find(|s| {
            s.scene == c.scene && s.sample_index == c.sample_index && s.phase == GraspPhase::Start
        }) else {
            continue;
        };
        let (here, there) = (error(&c.q), error(&start.q));
        let change: [f64; 6] = std::array::from_fn(|i| here[i] - there[i]);
        let f = robot
            .wrench_from_torques(&c.q, &change, &Damping::default(), &mut kws)?
            .hand;
        let norm = f.fixed_rows::<3>(0).norm();
        sum_sq += norm * norm;
        worst = worst.max(norm);
        count += 1;
    }
    Ok(((sum_sq / count.max(1) as f64).sqrt(), worst, count))
}

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let first = args.first().ok_or("MODELS_DIR or fit")?;
    let set = ObjectSet::bundled("bench")?;
    let objects: Vec<_> = set.entries.iter().map(|e| e.object.clone()).collect();
    let robot = Robot::mico();
    let sim = SimConfig::default();
    let oracle = OracleBias::new(robot.clone(), sim.bias.clone())?;
    // Other start samples than the excitation's own (its seed is 0).
    let configs = tg_sim::scene_configurations(&objects, 4, 7)?;
    let mut models: Vec<(String, AnyBiasModel)> = Vec::new();
    if first == "fit" {
        let duration: f64 = args
            .get(1)
            .map_or(Ok(tg_app::collect::CALIBRATION_SESSION_SECONDS), |a| {
                a.parse()
            })?;
        let speed: f64 = args.get(2).map_or(Ok(0.2), |a| a.parse())?;
        let mut sim = sim.clone();
        if args.iter().any(|a| a == "no-drift") {
            sim.bias.drift_std = [0.0; 6];
        }
        let mut plan = tg_app::collect::covering_plan(&objects, duration, 0)?;
        plan.speeds = vec![speed];
        let data = tg_app::collect::collect_sessions(
            &sim,
            &plan,
            tg_app::collect::CALIBRATION_SESSIONS,
            &tg_app::Cancel::new(),
        )?;
        let (train, val) = data.split(0.2, 500, 0)?;
        let runs = calibrate(
            &[BiasKind::ModelBased],
            &train,
            &val,
            &TrainConfig::default(),
            &robot,
            &mut |_| {},
        )?;
        for run in runs {
            if let AnyBiasModel::ModelBased(m) = &run.model {
                let fmt = |v: &[f64]| {
                    v.iter()
                        .map(|x| format!("{x:.3}"))
                        .collect::<Vec<_>>()
                        .join(", ")
                };
                println!("fitted gravity scale: {}", fmt(&m.params().gravity_scale));
                // The drift, which `no-drift` switches off, is not among these terms.
                let truth = oracle.physical_params();
                println!("the sensor's 1 + k:   {}", fmt(&truth.gravity_scale));
                let p = m.params();
                println!("fitted once-per-turn, sin q: {}", fmt(&p.eccentricity_sin));
                println!(
                    "the sensor's,         sin q: {}",
                    fmt(&truth.eccentricity_sin)
                );
                println!("fitted once-per-turn, cos q: {}", fmt(&p.eccentricity_cos));
                println!(
                    "the sensor's,         cos q: {}",
                    fmt(&truth.eccentricity_cos)
                );
            }
            models.push((
                format!("model-based, fitted here ({speed} rad/s)"),
                run.model,
            ));
        }
    } else {
        let dir = std::path::PathBuf::from(first);
        for kind in [BiasKind::ModelBased, BiasKind::ResidualMlp] {
            let path = dir.join(format!("model_{}.safetensors", kind.name()));
            models.push((
                kind.name().to_string(),
                AnyBiasModel::load_with_robot(&path, &robot)?,
            ));
        }
    }
    println!();
    println!("| calibration | at the contact: RMS / largest [N] | at the lift: RMS / largest [N] | grasps |");
    println!("|---|---|---|---|");
    for (name, model) in &models {
        let (c_rms, c_worst, count) =
            since_start(model, &oracle, &robot, &configs, GraspPhase::Contact)?;
        let (l_rms, l_worst, _) = since_start(model, &oracle, &robot, &configs, GraspPhase::Lift)?;
        println!("| {name} | {c_rms:.3} / {c_worst:.3} | {l_rms:.3} / {l_worst:.3} | {count} |");
    }
    Ok(())
}
