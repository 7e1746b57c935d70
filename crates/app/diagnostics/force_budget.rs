//! Diagnostic: what keeps the regulated force from the truth. The regulated grasp of every
//! attainable scene, with the oracle calibration, under variants of the simulated sensor that
//! switch one error source off at a time (the oracle is built for each variant, so it stays the
//! exact deterministic bias): the settled window's estimated and true f_z.
//!
//! `cargo run -p tg-app --example diag_force_budget -- [conditions=near,no-tare,far] [seeds=2] [rate=1000]`
//!
//! Writes nothing; prints a markdown table.

use tg_app::oracle::{Calibration, OracleBias};
use tg_app::{bench::Condition, grasp::grasp, grasp::GraspSetup};
use tg_kinematics::Robot;
use tg_sim::{ObjectSet, SensorBias, SimConfig};

/// The sensor variants: a name and how it differs from the default sensor.
fn variants() -> Vec<(&'static str, SensorBias)> {
    let full = SensorBias::default();
    let no_gain = SensorBias {
        gain_error: [0.0; 6],
        ..full.clone()
    };
    let no_drift = SensorBias {
        drift_std: [0.0; 6],
        ..full.clone()
    };
    let neither = SensorBias {
        gain_error: [0.0; 6],
        drift_std: [0.0; 6],
        ..full.clone()
    };
    vec![
        ("the default sensor", full),
        ("no gain error", no_gain),
        ("no drift", no_drift),
        ("no gain error, no drift", neither),
        ("no sensor error at all", SensorBias::off()),
    ]
}

/// The median the tables use, NaN (printed "NaN") when no trial settled.
fn median(v: Vec<f64>) -> f64 {
    tg_app::stats::median(v).unwrap_or(f64::NAN)
}

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let conditions: Vec<Condition> = args
        .first()
        .map_or("near,no-tare,far", String::as_str)
        .split(',')
        .map(str::parse)
        .collect::<Result<_, _>>()?;
    let seeds: u64 = args.get(1).map_or(Ok(2), |a| a.parse())?;
    let rate: u32 = args.get(2).map_or(Ok(1000), |a| a.parse())?;
    let set = ObjectSet::bundled("bench")?;
    let robot = Robot::mico();
    println!("| sensor | condition | settled | est f_z median [N] | true f_z median [N] | true within ±10 % | median true - est [N] |");
    println!("|---|---|---|---|---|---|---|");
    for (name, bias) in variants() {
        let oracle = OracleBias::new(robot.clone(), bias.clone())?;
        for condition in &conditions {
            let (mut est, mut truth, mut gap) = (vec![], vec![], vec![]);
            let (mut within, mut trials) = (0, 0);
            for (i, entry) in set.entries.iter().enumerate() {
                if entry.object.category != tg_sim::Category::Attainable {
                    continue;
                }
                // The bench's seeds: 1000 (i + 1) + trial.
                for seed in (0..seeds).map(|t| 1000 * (i as u64 + 1) + t) {
                    let mut setup = GraspSetup::new(entry.object.clone());
                    setup.seed = seed;
                    setup.sim = SimConfig {
                        bias: bias.clone(),
                        control_rate_hz: rate,
                        ..SimConfig::default()
                    };
                    setup.params.closing.rule = tg_controller::ClosingRule::Regulated;
                    (*condition).apply(&mut setup.object, &mut setup.params);
                    let run = grasp(&setup, Calibration::Oracle(oracle.clone()), None)?;
                    trials += 1;
                    let o = &run.outcome;
                    if let (Some(_), Some(e), Some(t)) =
                        (o.settled_window_s, o.window_estimated, o.window_true)
                    {
                        est.push(e[2]);
                        truth.push(t[2]);
                        gap.push(t[2] - e[2]);
                        if (t[2] + 2.5).abs() <= 0.25 {
                            within += 1;
                        }
                    }
                }
            }
            let settled = est.len();
            println!(
                "| {name} | {} | {settled}/{trials} | {:.3} | {:.3} | {within}/{trials} | {:+.3} |",
                condition.name(),
                median(est),
                median(truth),
                median(gap),
            );
        }
    }
    Ok(())
}
