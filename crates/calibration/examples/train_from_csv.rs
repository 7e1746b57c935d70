//! Train a bias model (the deep calibration) from a CSV of free motion, check it on held-out
//! data, save it and load it back.
//!
//! ```text
//! cargo run -p tg-calibration --example train_from_csv
//! ```
//!
//! A joint torque sensor reads more than the torque of a contact: the arm's own gravity load,
//! friction, offsets. The calibration learns that bias from motion that touches nothing, so that
//! what remains during a grasp is the contact. The data are a CSV with one row per sample:
//! `t,q1..q6,qd1..qd6,tau1..tau6` (s, rad, rad/s, N m), as `tactile-grasp collect` writes it or
//! as you export it from your arm's log. This example writes a small synthetic one first, so
//! that it runs anywhere in a few seconds.

use std::f64::consts::TAU;
use std::io::Write as _;
use std::ops::ControlFlow;

use tg_calibration::{evaluate, train, AnyBiasModel, BiasKind, FreeMotionDataset, TrainConfig};
use tg_kinematics::Robot;

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let robot = Robot::mico();
    let dir = std::env::temp_dir().join("tactile-grasp-examples");
    std::fs::create_dir_all(&dir)?;
    let csv = dir.join("free_motion.csv");
    write_synthetic_csv(&robot, &csv)?;

    // 1. Read the CSV. Every value is checked (finite, in a physical range); an error names
    //    the file, the row and the column.
    let data = FreeMotionDataset::load_csv(&csv)?;
    println!(
        "read {} samples of {} joints from {}",
        data.len(),
        data.dof(),
        csv.display()
    );

    // 2. Hold out a fifth of the data, in blocks of 500 samples so that neighbouring samples
    //    do not land on both sides.
    let (train_set, val_set) = data.split(0.2, 500, 0)?;

    // 3. Train. `model-based` fits the physics (URDF gravity, offsets, friction) by least
    //    squares in well under a second; the paper's per-joint MLP trains a small network
    //    (5 epochs here to keep the example short; the demo trains 50).
    let cfg = TrainConfig {
        epochs: 5,
        ..TrainConfig::default()
    };
    for kind in [BiasKind::ModelBased, BiasKind::PaperMlp] {
        let (model, report) = train(kind, &train_set, &val_set, &cfg, Some(&robot), &mut |_| {
            ControlFlow::Continue(())
        })?;
        // 4. Score it on the held-out samples: per joint, and as the force error at the hand
        //    (what the contact test sees). Scored at rest, as it was trained: the arm's
        //    inertial torque is not a sensor bias.
        let scored = val_set.without_inertia(&robot)?;
        let eval = evaluate(model.as_dyn(), &scored, Some(&robot))?;
        let hand =
            |w: &Option<tg_calibration::WrenchError>| w.as_ref().map_or(f64::NAN, |w| w.force_rms);
        println!(
            "{:>12}: trained in {:.2} s; hand force error (RMS, held out) raw {:.2} N -> {:.3} N",
            kind.name(),
            report.total_seconds,
            hand(&eval.raw_wrench),
            hand(&eval.residual_wrench),
        );

        // 5. Save it (safetensors, the layout of a PyTorch state_dict: crates/calibration/FORMAT.md)
        //    and load it back, checked against the robot it was trained for.
        let file = dir.join(format!("model_{}.safetensors", kind.name()));
        model.save(&file)?;
        let loaded = AnyBiasModel::load_with_robot(&file, &robot)?;
        assert_eq!(loaded.kind(), kind);
        println!("{:>12}  saved to {}", "", file.display());
    }
    Ok(())
}

/// 60 s at 100 Hz of slow, smooth motion about the Mico's home pose, with the torque a sensor
/// would read: the gravity load seen through a 2 % gain error, an offset per joint, Coulomb
/// friction, and a little noise. (A real recording replaces all of this.)
fn write_synthetic_csv(robot: &Robot, path: &std::path::Path) -> std::io::Result<()> {
    let home = [4.80, 2.92, 1.00, 4.20, 1.45, 1.32];
    let offset = [0.30, -0.45, 0.20, 0.10, -0.05, 0.08];
    let mut ws = robot.workspace();
    let mut gravity = [0.0; 6];
    let mut out = std::io::BufWriter::new(std::fs::File::create(path)?);
    writeln!(out, "{}", FreeMotionDataset::csv_header(6))?;
    let mut noise = 12345_u64;
    for k in 0..6000 {
        let t = k as f64 * 0.01;
        let mut q = [0.0; 6];
        let mut qd = [0.0; 6];
        for j in 0..6 {
            // each joint on its own period, 8-18 s, amplitude 0.3 rad
            let w = TAU / (8.0 + 2.0 * j as f64);
            q[j] = home[j] + 0.3 * (w * t + j as f64).sin();
            qd[j] = 0.3 * w * (w * t + j as f64).cos();
        }
        robot
            .gravity_torques(&q, &mut ws, &mut gravity)
            .expect("finite joint angles");
        write!(out, "{t}")?;
        for v in q.iter().chain(&qd) {
            write!(out, ",{v}")?;
        }
        for j in 0..6 {
            // a cheap deterministic noise source, ±0.01 N m
            noise = noise
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            let n = ((noise >> 11) as f64 / (1u64 << 53) as f64 - 0.5) * 0.02;
            let friction = 0.15 * (qd[j] / 0.01).tanh();
            write!(out, ",{}", 1.02 * gravity[j] + offset[j] + friction + n)?;
        }
        writeln!(out)?;
    }
    out.flush()
}
