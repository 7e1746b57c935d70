//! The momentum observer on its own and as the estimator's option: exactness on a known
//! motion, robustness (non-finite input, reset), and the parameters' parsing and validation.

use tg_calibration::NoBias;
use tg_controller::{
    ControllerError, ControllerParams, FaultReason, MomentumObserver, MotionModel, ParamValue,
    TactileEstimator,
};
use tg_kinematics::Robot;

/// A 1-joint "arm" of constant inertia m under a constant external torque, accelerating: the
/// observer's step response is the first-order lag of its gain, with no acceleration given.
#[test]
fn the_residual_converges_to_the_external_torque_at_its_bandwidth() {
    let (m, rate, gain) = (2.0, 1000.0, 50.0);
    let mut obs = MomentumObserver::new(1, gain, rate).unwrap();
    let (tau_ext, tau_s) = (0.7, 0.3);
    // m qdd = tau_s + tau_ext (no gravity, no bias): qd grows linearly.
    let qdd = (tau_s + tau_ext) / m;
    let mut last = 0.0;
    for k in 0..=100 {
        let qd = qdd * k as f64 / rate;
        // The quasi-static estimate b - tau_s with b = 0 misses the inertial torque.
        last = obs.update(&[m], &[qd], &[-tau_s]).unwrap()[0];
        if k == 20 {
            // One time constant after the start (1/K = 20 ms): 63 % of the way from -tau_s.
            let expected = tau_ext + (-tau_s - tau_ext) * (-1.0_f64).exp();
            assert!((last - expected).abs() < 1e-9, "{last} vs {expected}");
        }
    }
    assert!(
        (last - tau_ext).abs() < 1e-2,
        "after 5 time constants: {last}"
    );
}

#[test]
fn bad_input_is_refused_by_name_and_a_reset_starts_afresh() {
    let mut obs = MomentumObserver::new(2, 100.0, 1000.0).unwrap();
    let mass = [1.0, 0.1, 0.1, 1.0];
    obs.update(&mass, &[0.0, 0.0], &[0.2, 0.0]).unwrap();
    let before = obs.residual().to_vec();
    for (mass, qd, e, name) in [
        (
            &[f64::NAN, 0.1, 0.1, 1.0][..],
            &[0.0, 0.0][..],
            &[0.0, 0.0][..],
            "mass",
        ),
        (&mass[..], &[0.0, f64::INFINITY][..], &[0.0, 0.0][..], "qd"),
        (
            &mass[..],
            &[0.0, 0.0][..],
            &[f64::NAN, 0.0][..],
            "quasi_static",
        ),
    ] {
        let err = obs.update(mass, qd, e).unwrap_err();
        assert!(
            matches!(err, FaultReason::NonFinite { argument, .. } if argument == name),
            "{err:?}"
        );
        assert_eq!(obs.residual(), &before[..], "state untouched");
    }
    assert!(matches!(
        obs.update(&mass[..3], &[0.0, 0.0], &[0.0, 0.0]),
        Err(FaultReason::WrongLength {
            argument: "mass",
            expected: 4,
            actual: 3
        })
    ));
    // A finite but huge velocity step overflows: refused, never a non-finite residual.
    assert_eq!(
        obs.update(&[1e300, 0.0, 0.0, 1e300], &[1e300, 0.0], &[0.0, 0.0]),
        Err(FaultReason::NumericalFailure)
    );
    assert!(obs.residual().iter().all(|v| v.is_finite()));
    obs.reset();
    assert_eq!(obs.residual(), &[0.0, 0.0]);
    // After the reset p(0) is taken again: a large velocity is no step.
    assert_eq!(
        obs.update(&mass, &[5.0, 5.0], &[0.1, 0.2]).unwrap(),
        &[0.1, 0.2]
    );
    for gain in [0.0, -1.0, f64::NAN, f64::INFINITY] {
        let err = MomentumObserver::new(2, gain, 1000.0).unwrap_err();
        assert!(err.to_string().contains("estimator.observer_gain"), "{err}");
    }
}

#[test]
fn the_option_is_parsed_validated_and_off_by_default() {
    let d = ControllerParams::default();
    assert_eq!(d.estimator.motion, MotionModel::QuasiStatic);
    for name in ["default", "table1", "experiment"] {
        let p = ControllerParams::named(name).unwrap();
        assert_eq!(p.estimator.motion, MotionModel::QuasiStatic, "{name}");
    }
    let mut p = ControllerParams::default();
    p.set(
        "estimator.motion",
        ParamValue::Choice("momentum-observer".into()),
    )
    .unwrap();
    p.set("estimator.observer_gain", ParamValue::Number(80.0))
        .unwrap();
    let text = p.to_toml_string();
    assert!(text.contains("motion = \"momentum-observer\""), "{text}");
    let back = ControllerParams::from_toml_str(&text, "observer.toml").unwrap();
    assert_eq!(back, p);
    let err = p
        .set("estimator.observer_gain", ParamValue::Number(-3.0))
        .unwrap_err();
    assert!(
        err.to_string().contains("estimator.observer_gain = -3"),
        "{err}"
    );
    let err = p
        .set("estimator.motion", ParamValue::Choice("inertial".into()))
        .unwrap_err();
    assert!(err.to_string().contains("estimator.motion"), "{err}");
    let bad = text.replace("observer_gain = 80.0", "observer_gain = 5000.0");
    assert_ne!(bad, text);
    let err = ControllerParams::from_toml_str(&bad, "observer.toml").unwrap_err();
    assert!(
        matches!(&err, ControllerError::InvalidParameter { field, .. } if field == "estimator.observer_gain"),
        "{err}"
    );
    // Through the estimator: the observer is made, a NaN velocity is a typed error.
    let robot = Robot::mico();
    let mut est = TactileEstimator::new(robot, NoBias::new(vec![0.05; 6]), &p, 1000.0).unwrap();
    assert_eq!(est.motion(), MotionModel::MomentumObserver);
    let q = [4.8, 2.9, 1.0, 4.2, 1.4, 1.3];
    est.update(&q, &[0.0; 6], &[0.0; 6]).unwrap();
    let mut qd = [0.0; 6];
    qd[3] = f64::NAN;
    let err = est.update(&q, &qd, &[0.0; 6]).unwrap_err();
    assert!(
        matches!(
            err,
            ControllerError::Input {
                reason: FaultReason::NonFinite {
                    argument: "qd",
                    index: 3
                }
            }
        ),
        "{err}"
    );
}
