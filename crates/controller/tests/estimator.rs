//! The estimator on its own: sign, threshold filter, low-pass, propagated uncertainty.

mod common;

use common::{torques_for_wrench, GravityBias, Q0};
use tg_controller::{ControllerError, ControllerParams, FaultReason, TactileEstimator};
use tg_kinematics::nalgebra::{DMatrix, Matrix3, Vector6};
use tg_kinematics::{Frame, Robot};

fn estimator(low_pass_hz: f64, rate: f64) -> TactileEstimator<GravityBias> {
    let robot = Robot::mico();
    // The paper's thresholds (0.1 N, 0.005 N m) and no tare.
    let mut p = ControllerParams::named("table1").unwrap();
    p.estimator.low_pass_hz = low_pass_hz;
    p.estimator.tare_time = 0.0;
    TactileEstimator::new(robot.clone(), GravityBias::new(&robot), &p, rate).unwrap()
}

/// The default estimator without its low-pass, tared over `tare_time` s, at 1 kHz.
fn unfiltered(tare_time: f64) -> TactileEstimator<GravityBias> {
    let robot = Robot::mico();
    let mut p = ControllerParams::default();
    p.estimator.low_pass_hz = 0.0;
    p.estimator.tare_time = tare_time;
    TactileEstimator::new(robot.clone(), GravityBias::new(&robot), &p, 1000.0).unwrap()
}

#[test]
fn the_tare_removes_a_static_offset_and_reads_zero_while_it_averages() {
    let mut est = unfiltered(0.1);
    // A calibration residual that reads as a constant 0.8 N / 0.03 N m wrench in free space.
    let offset = Vector6::new(0.8, -0.5, 0.3, 0.03, 0.0, -0.02);
    let free = torques_for_wrench(est.robot(), &Q0, &offset);
    for _ in 0..100 {
        assert!(est.taring());
        let r = est.update(&Q0, &[0.0; 6], &free).unwrap();
        assert_eq!(r.hand, Vector6::zeros(), "zero while taring");
        assert!(
            (r.hand_raw - offset).norm() < 1e-9,
            "the raw reading is untared while the tare averages"
        );
    }
    assert!(!est.taring());
    assert!((est.tare() - offset).norm() < 1e-9);
    let contact = Vector6::new(0.0, 0.0, -2.5, 0.0, 0.0, 0.06);
    let tau = torques_for_wrench(est.robot(), &Q0, &(offset + contact));
    let r = est.update(&Q0, &[0.0; 6], &tau).unwrap();
    assert!(
        (r.hand - contact).norm() < 1e-9,
        "only the contact remains: {}",
        r.hand
    );
    est.reset();
    assert!(est.taring(), "a reset tares again");
}

#[test]
fn the_tare_is_per_joint_so_a_sensor_zero_stays_removed_in_another_configuration() {
    let mut est = unfiltered(0.1);
    let robot = est.robot().clone();
    let gravity = |q: &[f64; 6]| {
        let mut g = [0.0; 6];
        robot
            .gravity_torques(q, &mut robot.workspace(), &mut g)
            .unwrap();
        g
    };
    // Each sensor reads its own constant zero error: drift, as a real torque sensor has it.
    let zero = [0.06, -0.08, 0.05, 0.02, -0.02, 0.015];
    let with_zero = |q: &[f64; 6]| {
        let g = gravity(q);
        std::array::from_fn::<f64, 6, _>(|i| g[i] + zero[i])
    };
    for _ in 0..100 {
        est.update(&Q0, &[0.0; 6], &with_zero(&Q0)).unwrap();
    }
    assert!(!est.taring());
    for (tare, z) in est.tare_torques().iter().zip(zero) {
        assert!((tare + z).abs() < 1e-9, "tau_ext = -(tau_s - g) = -zero");
    }
    assert!(
        est.tare().fixed_rows::<3>(0).norm() > 0.05,
        "the zero reads as a hand wrench at the tare pose: {}",
        est.tare()
    );
    // Another configuration: wrist turned, elbow and shoulder moved. The same sensor zeros map
    // to a different hand wrench there, and the per-joint tare still removes them exactly.
    let q1 = [
        Q0[0] + 0.3,
        Q0[1] - 0.2,
        Q0[2] + 0.25,
        Q0[3] + 0.8,
        Q0[4] - 0.4,
        Q0[5] + 1.0,
    ];
    let r = est.update(&q1, &[0.0; 6], &with_zero(&q1)).unwrap();
    assert!(r.hand_filtered.norm() < 1e-9, "{}", r.hand_filtered);
    assert!(r.hand_raw.norm() < 1e-9, "{}", r.hand_raw);
    // What a hand-frame tare would have left there: the zero's wrench at q1 minus at Q0.
    let mut untared = unfiltered(0.0);
    let at_q1 = untared
        .update(&q1, &[0.0; 6], &with_zero(&q1))
        .unwrap()
        .hand_raw;
    assert!(
        (at_q1 - est.tare()).fixed_rows::<3>(0).norm() > 0.05,
        "the configurations differ enough to tell the two tares apart: {}",
        at_q1 - est.tare()
    );
}

#[test]
fn recovers_the_wrench_on_the_hand_with_the_reaction_sign() {
    let mut est = estimator(0.0, 1000.0);
    let w = Vector6::new(0.3, -0.4, -2.5, 0.02, -0.03, 0.06);
    let tau = torques_for_wrench(est.robot(), &Q0, &w);
    let r = est.update(&Q0, &[0.0; 6], &tau).unwrap();
    assert!((r.hand_raw - w).norm() < 1e-9, "{}", r.hand_raw);
    assert_eq!(
        r.hand, r.hand_raw,
        "all components above their thresholds pass unchanged"
    );
    // tau_int = tau_s - tau_bias = -J^T F.
    let j = est
        .robot()
        .jacobian(&Q0, Frame::Hand, &mut est.robot().workspace())
        .unwrap()
        .clone();
    for i in 0..6 {
        assert!((est.tau_int()[i] + j.column(i).dot(&w)).abs() < 1e-12);
    }
    // Base frame = R6 hand.
    let r_bh: Matrix3<f64> = *est.hand_pose().rotation.to_rotation_matrix().matrix();
    assert!((tg_kinematics::rotate6(&r_bh, &r.hand_raw) - r.base).norm() < 1e-12);
    assert!(!r.conditioning.near_singular && r.conditioning.manipulability > 5e-3);
}

#[test]
fn threshold_filter_is_hard_zero_below_unchanged_above() {
    let mut est = estimator(0.0, 1000.0);
    // Deadbands 0.1 N and 0.005 N m.
    let w = Vector6::new(0.09, 0.11, -2.5, 0.0049, -0.0051, 0.0);
    let tau = torques_for_wrench(est.robot(), &Q0, &w);
    let r = est.update(&Q0, &[0.0; 6], &tau).unwrap();
    assert_eq!(r.hand[0], 0.0);
    assert!((r.hand[1] - 0.11).abs() < 1e-9);
    assert!((r.hand[2] + 2.5).abs() < 1e-9);
    assert_eq!(r.hand[3], 0.0);
    assert!((r.hand[4] + 0.0051).abs() < 1e-9);
    assert!(
        (r.hand_filtered - w).norm() < 1e-9,
        "the unthresholded wrench is kept"
    );
}

#[test]
fn low_pass_has_the_same_time_constant_at_both_rates() {
    for rate in [1000.0, 100.0] {
        let fc = 2.0;
        let mut est = estimator(fc, rate);
        let zero = torques_for_wrench(est.robot(), &Q0, &Vector6::zeros());
        let w = Vector6::new(0.0, 0.0, -2.0, 0.0, 0.0, 0.0);
        let step = torques_for_wrench(est.robot(), &Q0, &w);
        est.update(&Q0, &[0.0; 6], &zero).unwrap();
        let tau_c = 1.0 / (2.0 * std::f64::consts::PI * fc);
        let n = (tau_c * rate).round() as usize;
        let mut r = None;
        for _ in 0..n {
            r = Some(est.update(&Q0, &[0.0; 6], &step).unwrap());
        }
        let fz = r.unwrap().hand_filtered[2];
        let expected = -2.0 * (1.0 - (-(n as f64) / rate / tau_c).exp());
        assert!(
            (fz - expected).abs() < 1e-9,
            "{rate} Hz: {fz} vs {expected}"
        );
        assert!((fz / -2.0 - 0.632).abs() < 0.03, "{rate} Hz: {fz}");
    }
}

#[test]
fn sigma_is_the_propagated_residual_std() {
    let mut est = estimator(0.0, 1000.0);
    let robot = est.robot().clone();
    let tau = torques_for_wrench(&robot, &Q0, &Vector6::zeros());
    let r = est.update(&Q0, &[0.0; 6], &tau).unwrap();
    // Cov F_hand = R6 M diag(sigma^2) M^T R6^T with M = (J J^T)^-1 J (no damping at this pose):
    // in the hand frame R6 M = (J_h J_h^T)^-1 J_h.
    let j = DMatrix::from_column_slice(
        6,
        6,
        robot
            .jacobian(&Q0, Frame::Hand, &mut robot.workspace())
            .unwrap()
            .as_slice(),
    );
    let m = (&j * j.transpose()).try_inverse().unwrap() * &j;
    let sigma = est.bias().std.clone();
    let cov =
        &m * DMatrix::from_diagonal(
            &DMatrix::from_column_slice(6, 1, &sigma)
                .map(|s| s * s)
                .column(0),
        ) * m.transpose();
    for k in 0..6 {
        let expected = cov[(k, k)].sqrt();
        assert!(
            (r.sigma_hand[k] - expected).abs() < 1e-9 * expected.max(1.0),
            "axis {k}: {} vs {expected}",
            r.sigma_hand[k]
        );
    }
    // Lever arms of ~0.1-0.5 m make a 0.05 N m joint residual worth tenths of a newton.
    assert!(
        r.sigma_hand
            .fixed_rows::<3>(0)
            .iter()
            .all(|s| (0.05..2.0).contains(s)),
        "{}",
        r.sigma_hand
    );
    // Twice the residual, twice the sigma.
    est.bias_mut().std.iter_mut().for_each(|s| *s *= 2.0);
    let r2 = est.update(&Q0, &[0.0; 6], &tau).unwrap();
    assert!((r2.sigma_hand - r.sigma_hand * 2.0).norm() < 1e-12);
}

#[test]
fn bad_input_is_an_error_naming_the_argument() {
    let mut est = estimator(20.0, 1000.0);
    let err = est.update(&Q0, &[0.0; 5], &[0.0; 6]).unwrap_err();
    assert!(matches!(
        err,
        ControllerError::Input {
            reason: FaultReason::WrongLength {
                argument: "qd",
                expected: 6,
                actual: 5
            }
        }
    ));
    let err = est
        .update(&Q0, &[0.0; 6], &[0.0, f64::NAN, 0.0, 0.0, 0.0, 0.0])
        .unwrap_err();
    assert_eq!(
        err.to_string(),
        "invalid input: 'tau_s' holds a non-finite value at index 1"
    );
}

#[test]
fn a_swapped_bias_model_of_another_shape_faults_until_its_workspace_is_refreshed() {
    use tg_calibration::{AnyBiasModel, Direction, ModelBasedBias, NoBias, PhysicalParams};
    let robot = Robot::mico();
    let mut p = ControllerParams::named("table1").unwrap();
    p.estimator.tare_time = 0.0;
    let none = AnyBiasModel::from(NoBias::new(vec![0.05; 6]));
    let mut est = TactileEstimator::new(robot.clone(), none, &p, 1000.0).unwrap();
    let tau = torques_for_wrench(&robot, &Q0, &Vector6::zeros());
    est.update(&Q0, &[0.0; 6], &tau).unwrap();
    // The URDF gravity itself: with it the gravity-only torques read as no wrench.
    let gravity = ModelBasedBias::new(
        &robot,
        PhysicalParams::nominal(6),
        Direction::default(),
        vec![0.05; 6],
    )
    .unwrap();
    *est.bias_mut() = gravity.into();
    // The estimator still holds the no-bias workspace: the model refuses it (NaN), the update
    // fails by name, nothing panics.
    let err = est.update(&Q0, &[0.0; 6], &tau).unwrap_err();
    assert!(
        matches!(
            err,
            ControllerError::Input {
                reason: FaultReason::NonFinite {
                    argument: "tau_bias",
                    ..
                }
            }
        ),
        "{err}"
    );
    est.refresh_bias_workspace().unwrap();
    assert!(est.bias_workspace().shape().kinematics());
    let r = est.update(&Q0, &[0.0; 6], &tau).unwrap();
    assert!(r.hand_raw.norm() < 1e-9, "{}", r.hand_raw);
    // Refreshing a fitting workspace changes nothing.
    est.refresh_bias_workspace().unwrap();
}

#[test]
fn a_bias_model_whose_workspace_does_not_fit_it_is_refused_at_construction() {
    use tg_calibration::{BiasModel, BiasWorkspace, WorkspaceShape};
    /// Claims a kinematics workspace but keeps the default `workspace()`, which has none.
    #[derive(Debug)]
    struct Forgetful(GravityBias);
    impl BiasModel for Forgetful {
        fn dof(&self) -> usize {
            6
        }
        fn workspace_shape(&self) -> &WorkspaceShape {
            self.0.workspace_shape()
        }
        fn predict(&self, q: &[f64], qd: &[f64], ws: &mut BiasWorkspace, tau_bias: &mut [f64]) {
            self.0.predict(q, qd, ws, tau_bias);
        }
        fn residual_std(&self) -> &[f64] {
            self.0.residual_std()
        }
        fn kind_name(&self) -> &'static str {
            "forgetful"
        }
    }
    let robot = Robot::mico();
    let bias = Forgetful(GravityBias::new(&robot));
    let err = TactileEstimator::new(robot, bias, &ControllerParams::default(), 1000.0).unwrap_err();
    assert!(
        matches!(
            &err,
            ControllerError::BiasWorkspace {
                kind: "forgetful",
                source: tg_calibration::CalibrationError::WorkspaceMismatch {
                    what: "kinematics workspace",
                    ..
                }
            }
        ),
        "{err}"
    );
    assert!(
        err.to_string().contains("mismatch in kinematics workspace"),
        "{err}"
    );
}
