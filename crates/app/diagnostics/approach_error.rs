//! Diagnostic: the estimated hand force during the free approach (before the true first
//! contact) per scene, calibration and condition: what makes a false contact.
//!
//! `cargo run -p tg-app --example diag_approach_error -- MODELS_DIR [condition=no-tare] [seeds=2]
//! [object, or all] [max_time=40]`; env TG_REGULATED=1 plays the regulated rule (else the default's),
//! TG_RATE=100 the 100 Hz rate, TG_SET=FILE another object set (seeds: each entry's own),
//! TG_SENSOR=exact a sensor without any error (the oracle is then exact, and what remains is the
//! arm's own inertial torque, which no calibration from (q, q̇) sees), TG_SENSOR=no-noise or
//! no-vibration the default sensor without that term (the oracle is built for the sensor used).

use tg_app::oracle::{Calibration, OracleBias};
use tg_app::{bench::Condition, grasp::grasp, grasp::GraspSetup};
use tg_calibration::{AnyBiasModel, BiasKind};
use tg_kinematics::Robot;
use tg_sim::{ObjectSet, SimConfig};

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let dir = std::path::PathBuf::from(args.first().ok_or("models directory")?);
    let condition: Condition = args.get(1).map_or("no-tare", String::as_str).parse()?;
    let seeds: u64 = args.get(2).map_or(Ok(2), |a| a.parse())?;
    let set = match std::env::var_os("TG_SET") {
        Some(path) => ObjectSet::from_file(path)?,
        None => ObjectSet::bundled("bench")?,
    };
    let robot = Robot::mico();
    let mut calibrations = vec![];
    if dir.as_os_str() == "train-without-drift" {
        // Trained here, on 120 s of the covering excitation with the sensor drift switched off
        // during the collection only: does the learned offset carry the recording's drift?
        let mut sim = SimConfig::default();
        sim.bias.drift_std = [0.0; 6];
        let objects: Vec<_> = set.entries.iter().map(|e| e.object.clone()).collect();
        let plan = tg_app::collect::covering_plan(&objects, 120.0, 0)?;
        let (data, _) = tg_app::collect::collect(&sim, &plan, &tg_app::Cancel::new())?;
        let (tr, va) = data.split(0.2, 500, 0)?;
        let runs = tg_app::calibrate::calibrate(
            &[BiasKind::ModelBased],
            &tr,
            &va,
            &tg_calibration::TrainConfig::default(),
            &robot,
            &mut |_| {},
        )?;
        calibrations.extend(runs.into_iter().map(|r| Calibration::Model(r.model)));
    } else {
        for kind in [BiasKind::ModelBased, BiasKind::ResidualMlp] {
            let path = dir.join(format!("model_{}.safetensors", kind.name()));
            calibrations.push(Calibration::Model(AnyBiasModel::load_with_robot(
                &path, &robot,
            )?));
        }
    }
    let mut sensor = SimConfig::default().bias;
    match std::env::var("TG_SENSOR").as_deref() {
        Ok("exact") => sensor = tg_sim::SensorBias::off(),
        Ok("no-noise") => sensor.noise_std = [0.0; 6],
        Ok("no-vibration") => sensor.vibration = [0.0; 6],
        Ok(other) => return Err(format!("TG_SENSOR: unknown variant '{other}'").into()),
        Err(_) => {}
    }
    calibrations.push(Calibration::Oracle(OracleBias::new(
        robot.clone(),
        sensor.clone(),
    )?));
    let only: Option<&str> = args.get(3).map(String::as_str).filter(|o| *o != "all");
    let max_time: f64 = args.get(4).map_or(Ok(40.0), |a| a.parse())?;
    println!("| object | seed | calibration | true contact [s] | detected [s] | max |f| before contact [N] | at [s] | f at 0.3 s [N] | sigma_f at max |");
    println!("|---|---|---|---|---|---|---|---|---|");
    for entry in &set.entries {
        if only.is_some_and(|o| o != entry.object.name) {
            continue;
        }
        // The bench's seeds: the entry's first seed + trial.
        for seed in (0..seeds).map(|t| entry.first_seed + t) {
            for cal in &calibrations {
                let mut setup = GraspSetup::new(entry.object.clone());
                setup.seed = seed;
                setup.max_time = max_time;
                setup.sim.bias = sensor.clone();
                if let Some(rate) = std::env::var("TG_RATE").ok().and_then(|r| r.parse().ok()) {
                    setup.sim.control_rate_hz = rate;
                }
                if std::env::var_os("TG_REGULATED").is_some() {
                    setup.params.closing.rule = tg_controller::ClosingRule::Regulated;
                }
                condition.apply(&mut setup.object, &mut setup.params);
                let run = grasp(&setup, cal.clone(), None)?;
                let tr = &run.trace;
                let t_true =
                    tr.t.iter()
                        .zip(&tr.contact_true)
                        .find(|(_, c)| **c)
                        .map_or(f64::INFINITY, |(t, _)| *t);
                let norm = |w: &[f64; 6]| (w[0] * w[0] + w[1] * w[1] + w[2] * w[2]).sqrt();
                let (mut worst, mut at, mut sig) = (0.0, 0.0, 0.0);
                for k in 0..tr.t.len() {
                    if tr.t[k] >= t_true - 0.02 {
                        break;
                    }
                    let f = norm(&tr.wrench_filtered[k]);
                    if f > worst {
                        worst = f;
                        at = tr.t[k];
                        sig = norm(&tr.wrench_sigma[k]);
                    }
                }
                if let Some(spec) = std::env::var_os("TG_TRACE") {
                    // TG_TRACE=from,step[,to] (s): print the trace from `from` every `step`,
                    // until `to` (default: 1 s after the true first contact).
                    let spec = spec.to_string_lossy().to_string();
                    let mut parts = spec.split(',').map(|v| v.parse::<f64>().unwrap_or(0.0));
                    let mut next = parts.next().unwrap_or(0.0);
                    let step = parts.next().filter(|s| *s > 0.0).unwrap_or(0.25);
                    let until = parts.next().unwrap_or(t_true + 1.0);
                    for k in 0..tr.t.len() {
                        if tr.t[k] >= next && tr.t[k] < until {
                            next += step;
                            let (e, t) = (tr.wrench_filtered[k], tr.wrench_true[k]);
                            println!(
                                "  t {:.2} {} est f ({:.2}, {:.2}, {:.2}) tau ({:.3}, {:.3}, {:.3}) true f ({:.2}, {:.2}, {:.2}) sigma {:.2}",
                                tr.t[k], tr.status[k], e[0], e[1], e[2], e[3], e[4], e[5], t[0], t[1], t[2], norm(&tr.wrench_sigma[k])
                            );
                        }
                    }
                }
                let k03 = tr.index_at(0.3).min(tr.t.len().saturating_sub(1));
                let w = tr.wrench_filtered[k03];
                println!(
                    "| {} | {seed} | {} | {t_true:.2} | {} | {worst:.2} | {at:.2} | ({:.2}, {:.2}, {:.2}) | {sig:.2} |",
                    entry.object.name,
                    cal.name(),
                    run.outcome
                        .detected_contact_time_s
                        .map_or("—".into(), |t| format!("{t:.2}")),
                    w[0],
                    w[1],
                    w[2]
                );
            }
        }
    }
    Ok(())
}
