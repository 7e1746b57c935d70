//! The model-based baseline recovers known parameters from synthetic Mico data, and the
//! evaluation reports joint-space and hand-wrench errors consistently.

use tg_calibration::{evaluate, AnyBiasModel, BiasKind, BiasModel, Direction, NoBias, TrainConfig};
use tg_kinematics::{Damping, Robot};
use tg_test_support::synthetic::{free_motion, SyntheticBias};
use tg_test_support::training::train_to_end;

#[test]
fn least_squares_recovers_every_physical_term() {
    let robot = Robot::mico();
    let direction = Direction::Tanh { eps: 0.01 };
    let mut truth = SyntheticBias::mico_like();
    truth.friction_ripple = vec![0.0; 6];
    // The simulated Mico's asymmetric friction and once-per-turn sensor error, in size.
    truth.physical.coulomb_asymmetry = vec![0.04, 0.05, 0.025, 0.01, 0.015, 0.005];
    truth.physical.eccentricity_sin = vec![0.04, -0.08, 0.12, -0.04, -0.02, 0.02];
    truth.physical.eccentricity_cos = vec![0.11, -0.2, 0.13, 0.03, 0.045, 0.02];
    // A gear ripple of the simulated Mico's size on four joints, none on the other two.
    truth.physical.ripple_order = vec![4.0, 0.0, 5.0, 8.0, 0.0, 9.0];
    truth.physical.ripple_sin = vec![0.05, 0.0, -0.035, 0.018, 0.0, -0.015];
    truth.physical.ripple_cos = vec![0.0, 0.0, 0.049, 0.008, 0.0, 0.004];
    truth.noise_std = 0.02;
    truth.friction_direction = direction;
    let data = free_motion(&robot, &truth, 20_000, 0.01, 4).unwrap();
    let (tr, va) = data.split(0.2, 200, 0).unwrap();
    let cfg = TrainConfig {
        direction,
        gear_ripple: true,
        ..TrainConfig::default()
    };
    let (model, report) = train_to_end(BiasKind::ModelBased, &tr, &va, &cfg, Some(&robot)).unwrap();
    let AnyBiasModel::ModelBased(m) = &model else {
        panic!("wrong kind")
    };
    let (got, want) = (m.params(), &truth.physical);
    // RMS of each joint's URDF gravity torque over the training data: the wrist joints carry
    // little gravity, so their scale is only determined to (torque error) / (g RMS).
    let mut ws = robot.workspace();
    let mut g_rms = [0.0; 6];
    let mut g = [0.0; 6];
    for k in 0..tr.len() {
        robot.gravity_torques(tr.q_row(k), &mut ws, &mut g).unwrap();
        for j in 0..6 {
            g_rms[j] += g[j] * g[j] / tr.len() as f64;
        }
    }
    let g_rms = g_rms.map(f64::sqrt);
    assert!(
        g_rms[0] < 1e-9 && g_rms[1] > 1.0 && g_rms[2] > 0.5,
        "{g_rms:?}"
    );
    for j in 0..6 {
        // Joint 1 turns about the vertical: gravity never loads it, its scale is unidentifiable
        // and stays at the nominal 1 (with a warning).
        if j > 0 {
            let torque_error = (got.gravity_scale[j] - want.gravity_scale[j]).abs() * g_rms[j];
            assert!(
                torque_error < 2e-3,
                "joint {j}: gravity term off by {torque_error} N m: {got:?}"
            );
        }
        if g_rms[j] > 0.5 {
            assert!(
                (got.gravity_scale[j] - want.gravity_scale[j]).abs() < 1e-3,
                "joint {j}: {got:?}"
            );
        }
        assert!(
            (got.offset[j] - want.offset[j]).abs() < 5e-3,
            "joint {j} offset: {got:?}"
        );
        assert!(
            (got.coulomb[j] - want.coulomb[j]).abs() < 5e-3,
            "joint {j} coulomb: {got:?}"
        );
        assert!(
            (got.viscous[j] - want.viscous[j]).abs() < 2e-2,
            "joint {j} viscous: {got:?}"
        );
        assert!(
            (got.coulomb_asymmetry[j] - want.coulomb_asymmetry[j]).abs() < 5e-3,
            "joint {j} asymmetry: {got:?}"
        );
        // The once-per-turn error as an amplitude at the joint's angles: within 5 mN m.
        for q in [-1.0f64, 0.0, 1.0, 2.0] {
            let e = |p: &tg_calibration::PhysicalParams| {
                p.eccentricity_sin[j] * q.sin() + p.eccentricity_cos[j] * q.cos()
            };
            assert!(
                (e(got) - e(want)).abs() < 5e-3,
                "joint {j} eccentricity: {got:?}"
            );
        }
        // The ripple's order is found on the held-out blocks, its amplitude within 3 mN m; a
        // joint without one gets none.
        assert_eq!(
            got.ripple_order[j], want.ripple_order[j],
            "joint {j}: {got:?}"
        );
        assert!(
            (got.ripple_sin[j] - want.ripple_sin[j]).abs() < 3e-3
                && (got.ripple_cos[j] - want.ripple_cos[j]).abs() < 3e-3,
            "joint {j} ripple: {got:?}"
        );
    }
    // Joint 1's axis is vertical: no gravity torque, the scale stays nominal. That is the
    // arm's geometry, not a fault of the data, so it is not a warning (the command line prints
    // every warning, and one on every Mico training would teach users to ignore them).
    assert_eq!(got.gravity_scale[0], 1.0);
    assert!(
        !report
            .warnings
            .iter()
            .any(|w| w.contains("joint 1") && w.contains("gravity_scale")),
        "{:?}",
        report.warnings
    );
    // What is left is the sensor noise.
    for s in model.residual_std() {
        assert!((s - 0.02).abs() < 0.003, "{:?}", model.residual_std());
    }
    // The ripple is fitted only when asked for: the default leaves it out, and joints 1 and
    // 3's ripples (0.05 and 0.06 N m) are then in the residual.
    let (plain, _) = train_to_end(
        BiasKind::ModelBased,
        &tr,
        &va,
        &TrainConfig {
            direction,
            ..TrainConfig::default()
        },
        Some(&robot),
    )
    .unwrap();
    let AnyBiasModel::ModelBased(p) = &plain else {
        panic!("wrong kind")
    };
    assert_eq!(p.params().ripple_order, vec![0.0; 6]);
    let left = plain.residual_std();
    assert!(left[0] > 0.03 && left[2] > 0.03, "{left:?}");
}

#[test]
fn evaluation_reports_raw_and_calibrated_errors_in_joint_space_and_at_the_hand() {
    let robot = Robot::mico();
    let data = free_motion(&robot, &SyntheticBias::mico_like(), 4000, 0.01, 9).unwrap();
    let (tr, va) = data.split(0.25, 100, 3).unwrap();
    let cfg = TrainConfig {
        epochs: 5,
        ..TrainConfig::default()
    };
    // Scored as trained: on the quasi-static torque (the free motion's inertia taken out).
    let va = va.without_inertia(&robot).unwrap();
    let mut evals = vec![];
    for kind in BiasKind::ALL {
        let (model, _) = train_to_end(kind, &tr, &va, &cfg, Some(&robot)).unwrap();
        let e = evaluate(&model, &va, Some(&robot)).unwrap();
        assert_eq!(e.kind, kind.name());
        assert_eq!(e.samples, va.len());
        evals.push(e);
    }
    let none = &evals[0];
    // Without calibration the residual is the raw torque.
    assert_eq!(none.raw_rmse, none.residual_rmse);
    assert_eq!(none.raw_wrench, none.residual_wrench);
    // Every model removes much of the bias (gravity alone is several N m on joints 2 and 3);
    // the paper model cannot see that joint 3's gravity depends on joint 2, so only the total
    // is compared.
    let total = |v: &[f64]| v.iter().map(|r| r * r).sum::<f64>();
    for e in &evals[1..] {
        assert!(
            total(&e.residual_rmse) < 0.25 * total(&e.raw_rmse),
            "{}: {:?} vs {:?}",
            e.kind,
            e.residual_rmse,
            e.raw_rmse
        );
        let (raw, res) = (e.raw_wrench.unwrap(), e.residual_wrench.unwrap());
        assert!(
            res.force_rms < raw.force_rms && res.torque_rms < raw.torque_rms,
            "{}",
            e.kind
        );
        assert_eq!(res.samples + res.near_singular_samples, va.len());
        assert!(
            res.samples > va.len() / 2,
            "most of the motion is well conditioned"
        );
        // The norm's RMS is the root of the summed per-axis mean squares.
        let f2: f64 = res.axis_rms[..3].iter().map(|a| a * a).sum();
        assert!((f2.sqrt() - res.force_rms).abs() < 1e-9 * (1.0 + res.force_rms));
    }
    // The model-based baseline has the truth's structure apart from the friction ripple: its
    // residual is that ripple plus noise (0.06-0.12 N m RMS), and on joint 1 0.19: in 40 s the
    // joint sweeps each stretch of its range in one direction, the fit absorbs the ripple there
    // as a function of q, and held-out blocks that move the other way see it twice.
    let mb = &evals[1];
    assert!(
        mb.residual_rmse.iter().all(|r| *r < 0.22),
        "{:?}",
        mb.residual_rmse
    );
    let json = serde_json::to_string(&evals).unwrap();
    assert!(json.contains("residual_wrench"));
}

#[test]
fn wrench_error_of_one_sample_is_the_kinematics_wrench() {
    let robot = Robot::mico();
    let data = free_motion(&robot, &SyntheticBias::mico_like(), 1, 0.01, 1).unwrap();
    let e = evaluate(&NoBias::new(vec![0.0; 6]), &data, Some(&robot)).unwrap();
    let mut ws = robot.workspace();
    let w = robot
        .wrench_from_torques(data.q_row(0), data.tau_row(0), &Damping::default(), &mut ws)
        .unwrap();
    let raw = e.raw_wrench.unwrap();
    assert!(
        !w.conditioning.near_singular,
        "pick a well-conditioned sample"
    );
    assert_eq!((raw.samples, raw.near_singular_samples), (1, 0));
    for a in 0..6 {
        assert!((raw.axis_rms[a] - w.hand[a].abs()).abs() < 1e-12);
    }
    assert!((raw.force_rms - w.hand.fixed_rows::<3>(0).norm()).abs() < 1e-12);
    assert!((raw.torque_rms - w.hand.fixed_rows::<3>(3).norm()).abs() < 1e-12);
    // Without a robot there is no wrench; mismatched sizes are errors.
    assert!(evaluate(&NoBias::new(vec![0.0; 6]), &data, None)
        .unwrap()
        .raw_wrench
        .is_none());
    assert!(evaluate(&NoBias::new(vec![0.0; 5]), &data, None).is_err());
}

#[test]
fn without_inertia_leaves_the_quasi_static_bias_also_across_split_gaps() {
    let robot = Robot::mico();
    let mut truth = SyntheticBias::mico_like();
    truth.noise_std = 0.0;
    let data = free_motion(&robot, &truth, 4000, 0.001, 5).unwrap();
    // Blocks of 0.2 s in shuffled order: every block edge is a gap to difference across.
    let (blocks, _) = data.split(0.5, 200, 1).unwrap();
    for set in [&data, &blocks] {
        let quasi_static = set.without_inertia(&robot).unwrap();
        let mut ws = robot.workspace();
        let (mut g, mut b) = ([0.0; 6], [0.0; 6]);
        let (mut raw_err, mut left) = (0.0f64, 0.0f64);
        for k in 0..set.len() {
            robot
                .gravity_torques(set.q_row(k), &mut ws, &mut g)
                .unwrap();
            truth.evaluate(set.q_row(k), set.qd_row(k), &g, &mut b);
            for j in 0..6 {
                raw_err = raw_err.max((set.tau_row(k)[j] - b[j]).abs());
                left = left.max((quasi_static.tau_row(k)[j] - b[j]).abs());
            }
        }
        // The free motion's inertial torque is tens of mN m; what the differences leave of it
        // is a thousandth of that.
        assert!(raw_err > 0.01, "the data carry inertia: {raw_err}");
        assert!(
            left < 1e-4,
            "inertia left after removal: {left} of {raw_err}"
        );
    }
}
