//! `tg_app::evaluate`: figures that are known by construction, the report's keys, and the real
//! KUKA log against the data README's rigid-body figures.

use tg_app::evaluate::{
    evaluate_log, predict_torques, urdf_only_model, write_evaluation, EvaluateConfig, Inertia,
};
use tg_calibration::{AnyBiasModel, FreeMotionDataset, NoBias};
use tg_kinematics::Robot;

/// 2 s of Mico free motion at 1 kHz whose torques are exactly the URDF's g(q) + M(q) q̈ plus
/// `offset` on joint 1, with q̈ attached.
fn mico_motion(offset: f64) -> FreeMotionDataset {
    mico_motion_with(|_| offset)
}

/// As [`mico_motion`], with the offset on joint 1 a function of the sample's index.
fn mico_motion_with(offset: impl Fn(usize) -> f64) -> FreeMotionDataset {
    let robot = Robot::mico();
    let mut ws = robot.workspace();
    let (mut t, mut q, mut qd, mut qdd, mut tau) = (vec![], vec![], vec![], vec![], vec![]);
    let (mut with, mut without) = ([0.0; 6], [0.0; 6]);
    for k in 0..2000 {
        let s = k as f64 * 1e-3;
        let qk: Vec<f64> = (0..6)
            .map(|j| 2.5 + 0.6 * (1.3 * s + j as f64).sin())
            .collect();
        let qdk: Vec<f64> = (0..6).map(|j| 0.78 * (1.3 * s + j as f64).cos()).collect();
        let qddk: Vec<f64> = (0..6)
            .map(|j| -1.014 * (1.3 * s + j as f64).sin())
            .collect();
        robot
            .inverse_dynamics(&qk, &qdk, &qddk, &mut ws, &mut with)
            .unwrap();
        robot
            .inverse_dynamics(&qk, &qdk, &[0.0; 6], &mut ws, &mut without)
            .unwrap();
        let mut g = [0.0; 6];
        robot.gravity_torques(&qk, &mut ws, &mut g).unwrap();
        t.push(s);
        tau.extend(
            (0..6).map(|j| g[j] + with[j] - without[j] + if j == 0 { offset(k) } else { 0.0 }),
        );
        q.extend(qk);
        qd.extend(qdk);
        qdd.extend(qddk);
    }
    FreeMotionDataset::from_columns(6, t, q, qd, tau)
        .unwrap()
        .with_qdd(qdd)
        .unwrap()
}

#[test]
fn the_urdf_alone_explains_its_own_rigid_body_torques() {
    let robot = Robot::mico();
    let data = mico_motion(0.0);
    let model = urdf_only_model(&robot).unwrap();
    let e = evaluate_log(&model, "urdf", &data, &robot, &EvaluateConfig::default()).unwrap();
    assert!(
        e.torque_rms_nm.iter().all(|r| *r < 1e-9),
        "{:?}",
        e.torque_rms_nm
    );
    assert!(e.hand_force_rms_n < 1e-8, "{}", e.hand_force_rms_n);
    // Without the inertial torque the same model leaves M(q) q̈: the step is not a no-op.
    let cfg = EvaluateConfig {
        inertia: Inertia::None,
        ..EvaluateConfig::default()
    };
    let quasi = evaluate_log(&model, "urdf", &data, &robot, &cfg).unwrap();
    assert!(
        quasi.torque_rms_nm.iter().any(|r| *r > 1e-3),
        "{:?}",
        quasi.torque_rms_nm
    );
}

#[test]
fn an_offset_is_scored_per_joint_and_at_the_hand_with_the_damping_stated() {
    let robot = Robot::mico();
    let data = mico_motion(0.25);
    let model = urdf_only_model(&robot).unwrap();
    let cfg = EvaluateConfig {
        data_label: "synthetic".into(),
        ..EvaluateConfig::default()
    };
    let e = evaluate_log(&model, "urdf", &data, &robot, &cfg).unwrap();
    assert!(
        (e.torque_rms_nm[0] - 0.25).abs() < 1e-9,
        "{:?}",
        e.torque_rms_nm
    );
    assert!(e.torque_rms_nm[1..].iter().all(|r| *r < 1e-9));
    assert!((e.torque_mean_nm[0] - 0.25).abs() < 1e-9);
    // nMSE = 0.0625 / var(tau_1).
    let n = data.len() as f64;
    let mean = data.tau().iter().step_by(6).sum::<f64>() / n;
    let var = data
        .tau()
        .iter()
        .step_by(6)
        .map(|v| (v - mean).powi(2))
        .sum::<f64>()
        / n;
    assert!((e.nmse[0] - 0.0625 / var).abs() < 1e-9 * (1.0 + e.nmse[0]));
    // The hand wrench of r = [0.25, 0, ...]: the damped solve done here by hand at one sample
    // per 100, then the RMS over those equals the report's to within the sampling.
    let mut ws = robot.workspace();
    let damping = tg_kinematics::Damping {
        manipulability_threshold: f64::INFINITY,
        max_damping: 1e-6,
    };
    let mut sq = 0.0;
    for k in 0..data.len() {
        let w = robot
            .wrench_from_torques(
                data.q_row(k),
                &[0.25, 0.0, 0.0, 0.0, 0.0, 0.0],
                &damping,
                &mut ws,
            )
            .unwrap();
        sq += w.hand[0].powi(2) + w.hand[1].powi(2) + w.hand[2].powi(2);
    }
    assert!(((sq / n).sqrt() - e.hand_force_rms_n).abs() < 1e-9);
    assert!(e.hand_force_rms_n > 0.1);
    // A larger damping shrinks the wrench: lambda is used, and reported.
    let damped = evaluate_log(
        &model,
        "urdf",
        &data,
        &robot,
        &EvaluateConfig {
            damping: 1.0,
            ..cfg.clone()
        },
    )
    .unwrap();
    assert!(damped.hand_force_rms_n < e.hand_force_rms_n);
    assert_eq!((damped.damping, e.damping), (1.0, 1e-3));
    // Sigma 0: joint 1's residual of 0.25 N m is never covered.
    assert!(
        e.coverage_1sigma <= 5.0 / 6.0 + 1e-12,
        "{}",
        e.coverage_1sigma
    );
    assert_eq!(e.coverage_1sigma_per_joint[0], 0.0);
    let wide: AnyBiasModel = NoBias::new(vec![1.0; 6]).into();
    let p = predict_torques(&wide, &data, &robot, Inertia::Mass).unwrap();
    assert!(p.sigma.iter().all(|s| *s == 1.0));
    // The report's file has the contract's keys.
    let dir = std::env::temp_dir().join(format!("tg-evaluate-log-{}", std::process::id()));
    let path = write_evaluation(&dir, &e).unwrap();
    let json: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&path).unwrap()).unwrap();
    for key in [
        "torque_rms_nm",
        "nmse",
        "hand_force_rms_n",
        "hand_torque_rms_nm",
        "coverage_1sigma",
        "coverage_2sigma",
        "damping",
        "samples",
        "model_kind",
        "robot",
        "tip_link",
    ] {
        assert!(json.get(key).is_some(), "{key} missing from {json}");
    }
    assert_eq!(json["torque_rms_nm"].as_array().unwrap().len(), 6);
    assert_eq!(json["samples"], 2000);
    let _ = std::fs::remove_dir_all(&dir);
}

/// The low-passed hand force is the estimator's first-order low-pass: a steady joint error
/// passes it nearly whole (its wrench varies with the Jacobian along the motion), an error that flips sign every sample (500 Hz at 1 kHz) is cut to its gain's
/// share, a(2 - a)^-1 in RMS ratio at a 20 Hz cutoff: 0.068.
#[test]
fn the_low_passed_hand_force_keeps_a_steady_error_and_cuts_a_fast_one() {
    let robot = Robot::mico();
    let model = urdf_only_model(&robot).unwrap();
    let cfg = EvaluateConfig {
        low_pass_hz: 20.0,
        ..EvaluateConfig::default()
    };
    let steady = evaluate_log(&model, "urdf", &mico_motion(0.25), &robot, &cfg).unwrap();
    assert_eq!(steady.low_pass_hz, 20.0);
    let ratio = steady.hand_force_low_passed_rms_n / steady.hand_force_rms_n;
    assert!((0.95..=1.0 + 1e-9).contains(&ratio), "steady: {ratio}");
    let flipping = mico_motion_with(|k| if k % 2 == 0 { 0.25 } else { -0.25 });
    let fast = evaluate_log(&model, "urdf", &flipping, &robot, &cfg).unwrap();
    let a = 1.0 - (-2.0 * std::f64::consts::PI * 20.0 * 1e-3_f64).exp();
    let want = a / (2.0 - a);
    let ratio = fast.hand_force_low_passed_rms_n / fast.hand_force_rms_n;
    assert!(
        (ratio - want).abs() < 0.1 * want,
        "fast: {ratio}, want {want}"
    );
    // 0 turns the low-pass off; a negative cutoff is refused by name.
    let off = EvaluateConfig {
        low_pass_hz: 0.0,
        ..cfg.clone()
    };
    let raw = evaluate_log(&model, "urdf", &flipping, &robot, &off).unwrap();
    assert!((raw.hand_force_low_passed_rms_n - raw.hand_force_rms_n).abs() < 1e-12);
    let bad = EvaluateConfig {
        low_pass_hz: -1.0,
        ..cfg
    };
    let err = evaluate_log(&model, "urdf", &flipping, &robot, &bad).unwrap_err();
    assert!(err.to_string().contains("low-pass"), "{err}");
}

#[test]
fn mismatched_joints_and_bad_damping_are_errors() {
    let robot = Robot::mico();
    let data = mico_motion(0.0);
    let seven: AnyBiasModel = NoBias::new(vec![0.0; 7]).into();
    let err = evaluate_log(&seven, "none", &data, &robot, &EvaluateConfig::default()).unwrap_err();
    assert!(err.to_string().contains("7 joints"), "{err}");
    let model = urdf_only_model(&robot).unwrap();
    for bad in [-1.0, f64::NAN] {
        let cfg = EvaluateConfig {
            damping: bad,
            ..EvaluateConfig::default()
        };
        assert!(evaluate_log(&model, "urdf", &data, &robot, &cfg).is_err());
    }
}

/// The identified URDF's rigid-body torques on KUKA run 1 and run 2, against the data README's
/// (RNEA with the logged accelerations, inertials only): a check of the reader and the
/// dynamics together.
#[test]
fn kuka_identified_urdf_reproduces_the_readme_figures() {
    let Some(dir) = tg_test_support::real_data::real_data("kuka-lwr4-flobaroid") else {
        return;
    };
    let robot =
        Robot::from_urdf_file(dir.join("kuka_lwr4_identified.urdf"), "box", "lwr_7_link").unwrap();
    let model = urdf_only_model(&robot).unwrap();
    let readme = [
        [1.32, 0.58, 0.58, 0.66, 1.32, 0.79, 0.31],
        [1.25, 0.52, 0.61, 0.55, 1.30, 0.79, 0.31],
    ];
    for (run, want) in ["measurements_1.npz", "measurements_2.npz"]
        .iter()
        .zip(readme)
    {
        let data = tg_logs::kuka_flobaroid(dir.join(run)).unwrap();
        let cfg = EvaluateConfig {
            inertia: Inertia::RigidBody,
            ..EvaluateConfig::default()
        };
        let e = evaluate_log(&model, "urdf", &data, &robot, &cfg).unwrap();
        let mass_only =
            evaluate_log(&model, "urdf", &data, &robot, &EvaluateConfig::default()).unwrap();
        // Full RNEA, with C(q, q̇) q̇, as the README computed it, by hand.
        let mut ws = robot.workspace();
        let mut tau = [0.0; 7];
        let mut sq = [0.0; 7];
        for k in 0..data.len() {
            robot
                .inverse_dynamics(
                    data.q_row(k),
                    data.qd_row(k),
                    data.qdd_row(k).unwrap(),
                    &mut ws,
                    &mut tau,
                )
                .unwrap();
            for j in 0..7 {
                sq[j] += (data.tau_row(k)[j] - tau[j]).powi(2);
            }
        }
        let rnea: Vec<f64> = sq.iter().map(|s| (s / data.len() as f64).sqrt()).collect();
        eprintln!("{run}: g + M qdd {:?}", mass_only.torque_rms_nm);
        eprintln!("{run}: RNEA      {:?}", e.torque_rms_nm);
        for j in 0..7 {
            assert!((e.torque_rms_nm[j] - rnea[j]).abs() < 1e-9);
        }
        // C(q, q̇) q̇ is not small on this log: 0.05-0.1 N m of RMS on joints 1, 2 and 4.
        assert!((mass_only.torque_rms_nm[1] - e.torque_rms_nm[1]).abs() > 0.03);
        for j in 0..7 {
            assert!(
                (rnea[j] - want[j]).abs() < 0.02,
                "{run} joint {}: RNEA {} vs README {}",
                j + 1,
                rnea[j],
                want[j]
            );
        }
    }
}
