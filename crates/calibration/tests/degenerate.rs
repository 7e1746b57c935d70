//! Training that says when it cannot train (issue 34, item 5): data from which nothing can be
//! learned is refused with a typed error, data that determine only part of a model train with
//! a warning naming the joint, no figure of a report is NaN or infinite, and a setting that
//! does not apply to the kind is said to be ignored. On `00ec0f1` every case here trained
//! silently ("calibrated 0.0000", "force NaN N", the inertia dropped, 30 epochs for 1).

use tg_calibration::{
    evaluate, BiasKind, BiasModel, CalibrationError, FreeMotionDataset, NoBias, TrainConfig,
    TrainReport,
};
use tg_kinematics::Robot;
use tg_test_support::synthetic::{free_motion, SyntheticBias};
use tg_test_support::training::train_to_end;

/// Every trained kind, with settings small enough for a test.
const KINDS: [BiasKind; 4] = [
    BiasKind::ModelBased,
    BiasKind::PaperMlp,
    BiasKind::FullStateMlp,
    BiasKind::ResidualMlp,
];

fn small() -> TrainConfig {
    TrainConfig {
        epochs: 2,
        paper_hidden: vec![4],
        full_state_hidden: vec![4],
        residual_hidden: vec![4],
        residual_members: 2,
        residual_epochs: 2,
        ..TrainConfig::default()
    }
}

/// `len` six-joint samples 1 ms apart at one pose and speed (`q`, `qd` of each joint), the
/// torques `tau` plus a sensor's reading noise (1 mN m, deterministic): a still arm whose
/// sensors work. Without the noise the data would be refused as an unfilled effort field
/// first (`tg_calibration::plausibility`), not for the missing motion these tests are about.
fn constant(len: usize, q: f64, qd: f64, tau: f64) -> FreeMotionDataset {
    let t = (0..len).map(|k| k as f64 * 1e-3).collect();
    let tau = (0..len * 6)
        .map(|i| tau + 1e-3 * ((i * 7919) % 1000) as f64 / 1000.0)
        .collect();
    FreeMotionDataset::from_columns(6, t, vec![q; len * 6], vec![qd; len * 6], tau).unwrap()
}

fn moving(len: usize, seed: u64) -> FreeMotionDataset {
    free_motion(&Robot::mico(), &SyntheticBias::mico_like(), len, 0.01, seed).unwrap()
}

fn train_all(
    kind: BiasKind,
    data: &FreeMotionDataset,
) -> Result<(tg_calibration::AnyBiasModel, TrainReport), CalibrationError> {
    let (tr, va) = data.split(0.25, 50, 0)?;
    train_to_end(kind, &tr, &va, &small(), Some(&Robot::mico()))
}

/// Every figure of a report is finite (the old least-squares history held a NaN loss).
fn assert_finite(report: &TrainReport) {
    let mut figures = vec![
        report.train_seconds,
        report.total_seconds,
        report.samples_per_second,
    ];
    figures.extend(&report.val_rmse);
    figures.extend(&report.residual_std);
    for e in &report.history {
        figures.extend([e.train_loss, e.val_mse]);
        figures.extend(&e.val_rmse);
    }
    assert!(figures.iter().all(|v| v.is_finite()), "{report:?}");
}

#[test]
fn data_without_motion_is_refused_by_every_kind() {
    // A constant pose (the "perfect 0.000 N model"), and the pose of all zeros (its
    // "force NaN N"), with sensors that read.
    for data in [constant(400, 0.1, 0.0, 0.5), constant(400, 0.0, 0.0, 0.0)] {
        for kind in KINDS {
            let err = train_all(kind, &data).unwrap_err();
            assert!(
                matches!(
                    err,
                    CalibrationError::Untrainable {
                        set: "training set",
                        ..
                    }
                ),
                "{kind:?}: {err}"
            );
            assert!(err.to_string().contains("no joint moves"), "{err}");
            assert_eq!(err.category(), "data");
        }
    }
}

#[test]
fn all_zero_data_is_refused_as_an_unfilled_effort() {
    let t = (0..400).map(|k| k as f64 * 1e-3).collect();
    let zeros = vec![0.0; 400 * 6];
    let data = FreeMotionDataset::from_columns(6, t, zeros.clone(), zeros.clone(), zeros).unwrap();
    for kind in KINDS {
        let err = train_all(kind, &data).unwrap_err();
        assert!(
            matches!(err, CalibrationError::Implausible(_)),
            "{kind:?}: {err}"
        );
        assert!(
            err.to_string().contains("which no torque sensor reads"),
            "{err}"
        );
        assert_eq!(err.category(), "data");
    }
}

#[test]
fn fewer_distinct_samples_than_parameters_are_refused() {
    // Three distinct poses, each repeated (with increasing stamps): 300 samples, 3 distinct.
    let base = moving(3, 1);
    let idx: Vec<usize> = (0..300).map(|k| k % 3).collect();
    let mut rows = base.select(&idx).unwrap();
    rows = FreeMotionDataset::from_columns(
        6,
        (0..300).map(|k| k as f64 * 1e-3).collect(),
        rows.q().to_vec(),
        rows.qd().to_vec(),
        rows.tau().to_vec(),
    )
    .unwrap();
    for kind in KINDS {
        let err = train_all(kind, &rows).unwrap_err();
        assert!(
            err.to_string().contains("3 distinct (q, qd) samples")
                && err.to_string().contains("at least 7"),
            "{kind:?}: {err}"
        );
    }
}

#[test]
fn a_joint_that_never_moves_is_named_in_a_warning() {
    let data = moving(600, 2);
    let n = 6;
    let (mut q, mut qd) = (data.q().to_vec(), data.qd().to_vec());
    for k in 0..data.len() {
        q[k * n + 2] = 1.3;
        qd[k * n + 2] = 0.0;
    }
    let still =
        FreeMotionDataset::from_columns(n, data.t().to_vec(), q, qd, data.tau().to_vec()).unwrap();
    for kind in KINDS {
        let (model, report) = train_all(kind, &still).unwrap();
        assert_finite(&report);
        assert!(
            report
                .warnings
                .iter()
                .any(|w| w.starts_with("joint 3") && w.contains("does not move")),
            "{kind:?}: {:?}",
            report.warnings
        );
        assert!(model.residual_std().iter().all(|s| s.is_finite()));
        // The joints that move are not named.
        assert!(!report
            .warnings
            .iter()
            .any(|w| w.contains("joint 1 ") && w.contains("does not move")));
    }
}

#[test]
fn stamps_that_do_not_increase_are_refused() {
    let data = moving(400, 3);
    // Swap two neighbouring stamps (the shuffled rows, at their smallest), then a
    // repeated stamp (a row logged twice).
    for (k, t_new) in [(150usize, None), (200, Some(()))] {
        let mut t = data.t().to_vec();
        match t_new {
            None => t.swap(k, k + 1),
            Some(()) => t[k + 1] = t[k],
        }
        let bad = FreeMotionDataset::from_columns(
            6,
            t,
            data.q().to_vec(),
            data.qd().to_vec(),
            data.tau().to_vec(),
        )
        .unwrap();
        let err = bad.check_time_order("data set").unwrap_err();
        assert!(
            matches!(err, CalibrationError::TimeNotIncreasing { sample, .. } if sample == k + 1),
            "{err}"
        );
        // The training call refuses it too, in whichever set the fault lands.
        let (tr, va) = bad.split(0.25, 50, 0).unwrap();
        for kind in KINDS {
            let err = train_to_end(kind, &tr, &va, &small(), Some(&Robot::mico())).unwrap_err();
            assert!(
                matches!(err, CalibrationError::TimeNotIncreasing { .. }),
                "{kind:?}: {err}"
            );
        }
    }
}

#[test]
fn a_validation_set_that_repeats_the_training_set_is_warned_about() {
    let data = moving(300, 4);
    let (tr, _) = data.split(0.25, 50, 0).unwrap();
    let (_, report) = train_to_end(
        BiasKind::ModelBased,
        &tr,
        &tr,
        &small(),
        Some(&Robot::mico()),
    )
    .unwrap();
    assert!(
        report
            .warnings
            .iter()
            .any(|w| w.contains("(100 %) repeat training samples")),
        "{:?}",
        report.warnings
    );
    // An honest split does not say so.
    let (_, report) = train_all(BiasKind::ModelBased, &data).unwrap();
    assert!(!report
        .warnings
        .iter()
        .any(|w| w.contains("repeat training")));
}

#[test]
fn reports_of_every_kind_are_finite() {
    let data = moving(400, 5);
    for kind in KINDS {
        let (_, report) = train_all(kind, &data).unwrap();
        assert_finite(&report);
    }
}

#[test]
fn settings_that_do_not_apply_to_the_kind_are_warned_about() {
    let data = moving(400, 6);
    let (tr, va) = data.split(0.25, 50, 0).unwrap();
    let robot = Robot::mico();
    let cfg = TrainConfig {
        epochs: 1,
        ..small()
    };
    let (_, report) = train_to_end(BiasKind::ResidualMlp, &tr, &va, &cfg, Some(&robot)).unwrap();
    assert!(
        report
            .warnings
            .iter()
            .any(|w| w.contains("'epochs'") && w.contains("residual_epochs")),
        "{:?}",
        report.warnings
    );
    // The residual kind ran its own epochs (2 per ensemble), not `epochs`.
    assert!(report.epochs_run >= 2, "{}", report.epochs_run);
    let (_, report) = train_to_end(BiasKind::ModelBased, &tr, &va, &cfg, Some(&robot)).unwrap();
    for field in ["'epochs'", "'paper_hidden'", "'residual_members'"] {
        assert!(
            report.warnings.iter().any(|w| w.contains(field)),
            "{field}: {:?}",
            report.warnings
        );
    }
    // The kind's own settings are not warned about.
    let (_, report) = train_to_end(BiasKind::PaperMlp, &tr, &va, &cfg, Some(&robot)).unwrap();
    assert!(!report.warnings.iter().any(|w| w.contains("'epochs'")));
    assert!(!report.warnings.iter().any(|w| w.contains("'paper_hidden'")));
}

#[test]
fn a_hand_wrench_over_no_well_conditioned_sample_is_absent_not_nan() {
    // Every sample at q = 0, a singular configuration of the Mico.
    let data = constant(50, 0.0, 0.0, 0.3);
    let e = evaluate(&NoBias::new(vec![0.0; 6]), &data, Some(&Robot::mico())).unwrap();
    assert!(
        e.residual_wrench.is_none() && e.raw_wrench.is_none(),
        "{e:?}"
    );
    assert!(e.force_coverage_1sigma.is_none());
    assert!(!e.rms_summary().contains("NaN"), "{}", e.rms_summary());
}
