//! Diagnostic: why the physics baseline extrapolates short on the far split. The model-based
//! calibration is fitted on the inner 80 % of the demo's data (`split_far`), and scored on the
//! outer 20 % with its fitted terms replaced, one group at a time, by the simulated sensor's
//! true values (given the ripple's order, the sensor model is linear in the baseline's terms):
//! which term the data did not determine. A last row fits the optional gear ripple
//! (`TrainConfig::gear_ripple`).
//!
//! `cargo run --release -p tg-app --example diag_far_split_terms -- [collect_seconds=300]`
//!
//! Writes nothing; prints a markdown table.

use tg_app::calibrate::calibrate;
use tg_app::oracle::OracleBias;
use tg_calibration::{
    evaluate, AnyBiasModel, BiasKind, ModelBasedBias, PhysicalParams, TrainConfig,
};
use tg_kinematics::Robot;
use tg_sim::{ObjectSet, SimConfig};

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let duration: f64 = std::env::args()
        .nth(1)
        .map_or(Ok(tg_app::collect::CALIBRATION_SESSION_SECONDS), |a| {
            a.parse()
        })?;
    let set = ObjectSet::bundled("bench")?;
    let sim = SimConfig::default();
    let data = tg_app::collect::collect_covering(&sim, &set, duration, 0, &tg_app::Cancel::new())?;
    let robot = Robot::mico();
    let (train_set, far) = data.split_far(0.2)?;
    let cfg = TrainConfig::default();
    let fit = |cfg: &TrainConfig| -> Result<PhysicalParams, Box<dyn std::error::Error>> {
        let runs = calibrate(
            &[BiasKind::ModelBased],
            &train_set,
            &far,
            cfg,
            &robot,
            &mut |_| {},
        )?;
        match &runs[0].model {
            AnyBiasModel::ModelBased(m) => Ok(m.params().clone()),
            _ => Err("not a model-based model".into()),
        }
    };
    let fitted_params = fit(&cfg)?;
    let far_at_rest = far.without_inertia(&robot)?;
    let score = |p: &PhysicalParams| -> Result<f64, Box<dyn std::error::Error>> {
        let m = ModelBasedBias::new(&robot, p.clone(), cfg.direction, vec![0.0; 6])?;
        let e = evaluate(&m, &far_at_rest, Some(&robot))?;
        Ok(e.residual_wrench.map_or(f64::NAN, |w| w.force_rms))
    };
    let oracle = OracleBias::new(robot.clone(), sim.bias.clone())?;
    let truth = oracle.physical_params();
    let floor = evaluate(&oracle, &far_at_rest, Some(&robot))?
        .residual_wrench
        .map_or(f64::NAN, |w| w.force_rms);
    type Swap = fn(&mut PhysicalParams, &PhysicalParams);
    let swaps: [(&str, Swap); 7] = [
        ("fitted (model-based)", |_, _| {}),
        ("true gravity scale (1 + gain error)", |p, t| {
            p.gravity_scale.clone_from(&t.gravity_scale)
        }),
        ("true offset", |p, t| p.offset.clone_from(&t.offset)),
        ("true eccentricity", |p, t| {
            p.eccentricity_sin.clone_from(&t.eccentricity_sin);
            p.eccentricity_cos.clone_from(&t.eccentricity_cos);
        }),
        ("true ripple (order and amplitude)", |p, t| {
            p.ripple_order.clone_from(&t.ripple_order);
            p.ripple_sin.clone_from(&t.ripple_sin);
            p.ripple_cos.clone_from(&t.ripple_cos);
        }),
        ("true gravity scale, offset and eccentricity", |p, t| {
            p.gravity_scale.clone_from(&t.gravity_scale);
            p.offset.clone_from(&t.offset);
            p.eccentricity_sin.clone_from(&t.eccentricity_sin);
            p.eccentricity_cos.clone_from(&t.eccentricity_cos);
        }),
        (
            "every term true (the oracle but for k τ's inertial part)",
            |p, t| *p = t.clone(),
        ),
    ];
    println!("{duration:.0} s of covering free motion x 4 sessions; fitted on the inner 80 %, scored on the far 20 %\n");
    println!("| baseline | far-split hand force RMS [N] | × oracle |");
    println!("|---|---|---|");
    for (name, swap) in swaps {
        let mut p = fitted_params.clone();
        swap(&mut p, &truth);
        let f = score(&p)?;
        println!("| {name} | {f:.3} | {:.2} |", f / floor);
    }
    // The optional gear ripple, fitted with its order chosen on held-out blocks.
    let with_ripple = TrainConfig {
        gear_ripple: true,
        ..cfg.clone()
    };
    let rippled = fit(&with_ripple)?;
    let f = score(&rippled)?;
    println!(
        "| fitted with `gear_ripple` (orders {:?}) | {f:.3} | {:.2} |",
        rippled.ripple_order,
        f / floor
    );
    println!("| oracle | {floor:.3} | 1.00 |");
    println!("\nper joint, fitted / true:");
    for j in 0..6 {
        println!(
            "joint {}: gravity scale {:.4} / {:.4}, offset {:+.3} / {:+.3}, ecc sin {:+.3} / {:+.3}, ecc cos {:+.3} / {:+.3}, ripple order {} / {}, sin {:+.3} / {:+.3}, cos {:+.3} / {:+.3}",
            j + 1,
            fitted_params.gravity_scale[j],
            truth.gravity_scale[j],
            fitted_params.offset[j],
            truth.offset[j],
            fitted_params.eccentricity_sin[j],
            truth.eccentricity_sin[j],
            fitted_params.eccentricity_cos[j],
            truth.eccentricity_cos[j],
            fitted_params.ripple_order[j],
            truth.ripple_order[j],
            fitted_params.ripple_sin[j],
            truth.ripple_sin[j],
            fitted_params.ripple_cos[j],
            truth.ripple_cos[j]
        );
    }
    Ok(())
}
