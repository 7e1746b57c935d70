//! Free-motion data sets: construction checks, CSV round trips and errors, splits, statistics.

use tg_calibration::{CalibrationError, FreeMotionDataset};

fn small() -> FreeMotionDataset {
    let n = 10;
    let t = (0..n).map(|k| k as f64 * 0.001).collect();
    let q = (0..2 * n).map(|k| 0.1 * k as f64 + 1.0 / 3.0).collect();
    let qd = (0..2 * n)
        .map(|k| if k % 3 == 0 { 0.0 } else { -0.05 * k as f64 })
        .collect();
    let tau = (0..2 * n).map(|k| (k as f64).sin() * 1e-7 + 2.5).collect();
    FreeMotionDataset::from_columns(2, t, q, qd, tau).unwrap()
}

fn csv_error(text: &str) -> (usize, String, String) {
    match FreeMotionDataset::read_csv(text.as_bytes(), "rec.csv").unwrap_err() {
        CalibrationError::Csv {
            path,
            line,
            column,
            message,
        } => {
            assert_eq!(path.to_str(), Some("rec.csv"));
            (line, column, message)
        }
        other => panic!("unexpected {other}"),
    }
}

#[test]
fn csv_round_trip_is_bit_exact() {
    let data = small();
    let mut buf = Vec::new();
    data.write_csv(&mut buf).unwrap();
    let back = FreeMotionDataset::read_csv(buf.as_slice(), "mem").unwrap();
    assert_eq!(back, data);
    let path =
        std::env::temp_dir().join(format!("tg-calibration-dataset-{}.csv", std::process::id()));
    data.save_csv(&path).unwrap();
    assert_eq!(FreeMotionDataset::load_csv(&path).unwrap(), data);
    std::fs::remove_file(&path).unwrap();
}

#[test]
fn csv_columns_may_come_in_any_order_and_n_is_inferred() {
    let text = "tau1, qd1 ,q1,t\n\n0.5,0.1,0.2,0.0\n0.6,0.1,0.3,0.001\n";
    let d = FreeMotionDataset::read_csv(text.as_bytes(), "x.csv").unwrap();
    assert_eq!((d.dof(), d.len()), (1, 2));
    assert_eq!(
        (d.q(), d.qd(), d.tau(), d.t()),
        (
            &[0.2, 0.3][..],
            &[0.1, 0.1][..],
            &[0.5, 0.6][..],
            &[0.0, 0.001][..]
        )
    );
    assert_eq!(
        FreeMotionDataset::csv_header(3),
        "t,q1,q2,q3,qd1,qd2,qd3,tau1,tau2,tau3"
    );
}

#[test]
fn bad_csv_names_file_line_and_column() {
    let header = "t,q1,q2,qd1,qd2,tau1,tau2\n";
    let (line, column, msg) = csv_error(&format!("{header}0,1,2,3,4,5,6\n0,1,x2,3,4,5,6\n"));
    assert_eq!((line, column.as_str()), (3, "q2"));
    assert!(msg.contains("x2"), "{msg}");
    let (line, column, _) = csv_error(&format!("{header}0,1,2,3,4,5\n"));
    assert_eq!((line, column.as_str()), (2, "tau2"));
    let (line, _, msg) = csv_error(&format!("{header}0,1,2,3,4,5,6,7\n"));
    assert_eq!(line, 2);
    assert!(msg.contains("8 fields"), "{msg}");
    let (line, column, _) = csv_error(&format!("{header}0,1,2,3,4,NaN,6\n"));
    assert_eq!((line, column.as_str()), (2, "tau1"));
    let (line, column, _) = csv_error("t,q1,q2,qd1,qd2,tau1\n");
    assert_eq!((line, column.as_str()), (1, "tau2"));
    let (_, column, msg) = csv_error("t,q1,qd1,tau1,force\n");
    assert_eq!(column, "5");
    assert!(msg.contains("force"), "{msg}");
    let (_, column, _) = csv_error("t,q1,q1,qd1,tau1\n");
    assert_eq!(column, "q1");
    let (_, column, _) = csv_error("t,qd1,tau1\n");
    assert_eq!(column, "q1");
    let (line, _, _) = csv_error("");
    assert_eq!(line, 1);
    let err = FreeMotionDataset::load_csv("/nonexistent/dir/rec.csv").unwrap_err();
    assert!(
        matches!(&err, CalibrationError::InputFile(f) if f.io_error().is_some())
            && err.to_string().contains("/nonexistent/dir/rec.csv")
    );
}

#[test]
fn from_columns_checks_lengths_and_finiteness() {
    let err =
        FreeMotionDataset::from_columns(2, vec![0.0], vec![0.0; 2], vec![0.0; 3], vec![0.0; 2])
            .unwrap_err();
    assert!(
        matches!(
            err,
            CalibrationError::DimensionMismatch {
                argument: "qd",
                expected: 2,
                actual: 3
            }
        ),
        "{err}"
    );
    let err = FreeMotionDataset::from_columns(
        2,
        vec![0.0, 1.0],
        vec![0.0; 4],
        vec![0.0; 4],
        vec![0.0, 0.0, 0.0, f64::NAN],
    )
    .unwrap_err();
    assert!(
        matches!(
            err,
            CalibrationError::NonFiniteData {
                field: "tau",
                sample: 1,
                joint: 1
            }
        ),
        "{err}"
    );
    assert!(FreeMotionDataset::from_columns(0, vec![], vec![], vec![], vec![]).is_err());
    assert!(small().with_joint_names(vec!["a".into()]).is_err());
    let named = small()
        .with_joint_names(vec!["a".into(), "b".into()])
        .unwrap();
    assert_eq!(named.joint_names().unwrap()[1], "b");
}

#[test]
fn split_is_seeded_disjoint_and_complete() {
    let n = 1000;
    let data = FreeMotionDataset::from_columns(
        1,
        (0..n).map(|k| k as f64).collect(),
        (0..n).map(|k| k as f64).collect(),
        vec![0.1; n],
        vec![0.0; n],
    )
    .unwrap();
    for block in [1, 50] {
        let (a, b) = data.split(0.2, block, 7).unwrap();
        assert_eq!(a.len() + b.len(), n);
        assert!((b.len() as f64 - 200.0).abs() <= block as f64);
        let mut all: Vec<f64> = a.t().iter().chain(b.t()).copied().collect();
        all.sort_by(f64::total_cmp);
        assert_eq!(all, data.t());
        // Time order is kept inside each set.
        assert!(a.t().windows(2).all(|w| w[0] < w[1]) && b.t().windows(2).all(|w| w[0] < w[1]));
        let (a2, _) = data.split(0.2, block, 7).unwrap();
        assert_eq!(a, a2);
        let (a3, _) = data.split(0.2, block, 8).unwrap();
        assert_ne!(a, a3);
        if block == 50 {
            // Whole blocks: every validation sample's block-mates are validation samples too.
            assert!(b
                .t()
                .iter()
                .all(|t| b.t().contains(&((*t as usize / 50 * 50) as f64))));
        }
    }
    assert!(data.split(0.0, 1, 0).is_err());
    assert!(data.split(1.0, 1, 0).is_err());
    assert!(data.split(0.5, 0, 0).is_err());
    assert!(data.split(0.5, 1000, 0).is_err());
    assert!(data.select(&[1000]).is_err());
}

#[test]
fn summary_statistics_per_joint() {
    let data = FreeMotionDataset::from_columns(
        2,
        vec![1.0, 2.0, 3.0, 4.0],
        vec![1.0, 0.0, 2.0, 0.0, 3.0, 0.0, 4.0, 0.0],
        vec![0.0, 1.0, 0.005, 1.0, 0.5, 1.0, 0.5, 1.0],
        vec![-1.0, 5.0, 1.0, 5.0, -1.0, 5.0, 1.0, 5.0],
    )
    .unwrap();
    let s = data.summary();
    assert_eq!((s.samples, s.dof, s.duration), (4, 2, 3.0));
    assert_eq!((s.q[0].min, s.q[0].max, s.q[0].mean), (1.0, 4.0, 2.5));
    assert!((s.q[0].std - 1.25f64.sqrt()).abs() < 1e-12);
    assert_eq!((s.tau[0].mean, s.tau[0].std), (0.0, 1.0));
    assert_eq!((s.tau[1].mean, s.tau[1].std), (5.0, 0.0));
    assert_eq!(s.standstill_fraction, vec![0.5, 0.0]);
    assert!(serde_json::to_string(&s)
        .unwrap()
        .contains("standstill_fraction"));
}

#[test]
fn split_far_holds_out_the_farthest_configurations() {
    use tg_test_support::synthetic::{free_motion, SyntheticBias};
    let robot = tg_kinematics::Robot::mico();
    let data = free_motion(&robot, &SyntheticBias::mico_like(), 3001, 0.01, 9).unwrap();
    let scores = data.far_scores();
    for frac in [0.1, 0.25, 0.5] {
        let (tr, va) = data.split_far(frac).unwrap();
        let n_val = (3001.0 * frac).round() as usize;
        assert_eq!(
            (tr.len(), va.len()),
            (3001 - n_val, n_val),
            "fraction {frac}"
        );
        // Scores of the whole set: every held-out sample is at least as far as every kept one.
        let val_min = (0..data.len())
            .filter(|&k| va.t().contains(&data.t()[k]))
            .map(|k| scores[k])
            .fold(f64::INFINITY, f64::min);
        let train_max = (0..data.len())
            .filter(|&k| tr.t().contains(&data.t()[k]))
            .map(|k| scores[k])
            .fold(f64::NEG_INFINITY, f64::max);
        assert!(val_min >= train_max, "{frac}: {val_min} < {train_max}");
        assert!(val_min > 0.0);
        // Time order is kept.
        assert!(va.t().windows(2).all(|w| w[0] < w[1]));
        assert!(tr.t().windows(2).all(|w| w[0] < w[1]));
    }
    for bad in [0.0, 1.0, -0.2, 1.5, f64::NAN] {
        match data.split_far(bad).unwrap_err() {
            CalibrationError::InvalidConfig { field, .. } => {
                assert_eq!(field, "validation_fraction")
            }
            other => panic!("{bad}: {other}"),
        }
    }
    let one = data.select(&[0]).unwrap();
    assert!(matches!(
        one.split_far(0.5).unwrap_err(),
        CalibrationError::NotEnoughData { .. }
    ));
    // Far from the median means the extremes: a 1-joint sweep holds out its two ends.
    let q: Vec<f64> = (0..200).map(|k| k as f64).collect();
    let line =
        FreeMotionDataset::from_columns(1, q.clone(), q, vec![0.1; 200], vec![0.0; 200]).unwrap();
    let (_, va) = line.split_far(0.2).unwrap();
    assert!(
        va.q().iter().all(|q| *q < 21.0 || *q > 178.0),
        "{:?}",
        va.q()
    );
}

/// A 7-joint log with accelerations, as FloBaRoID's KUKA runs carry them.
fn seven_with_qdd(n: usize) -> FreeMotionDataset {
    let dof = 7;
    let t = (0..n).map(|k| k as f64 * 0.005).collect();
    let q = (0..n * dof).map(|k| 0.01 * k as f64 - 0.3).collect();
    let qd = (0..n * dof)
        .map(|k| 0.02 * ((k % 11) as f64 - 5.0))
        .collect();
    let tau = (0..n * dof)
        .map(|k| ((k % 13) as f64).sqrt() - 1.0)
        .collect();
    let qdd = (0..n * dof).map(|k| 0.1 * ((k % 7) as f64 - 3.0)).collect();
    FreeMotionDataset::from_columns(dof, t, q, qd, tau)
        .unwrap()
        .with_qdd(qdd)
        .unwrap()
}

#[test]
fn seven_joints_with_accelerations_round_trip_through_csv() {
    let data = seven_with_qdd(20);
    let mut csv = Vec::new();
    data.write_csv(&mut csv).unwrap();
    let text = String::from_utf8(csv).unwrap();
    let header = text.lines().next().unwrap();
    assert!(
        header.ends_with(",tau7,qdd1,qdd2,qdd3,qdd4,qdd5,qdd6,qdd7"),
        "{header}"
    );
    let back = FreeMotionDataset::read_csv(text.as_bytes(), "kuka.csv").unwrap();
    assert_eq!(back, data);
    assert_eq!(back.dof(), 7);
    assert_eq!(back.qdd_row(3), data.qdd_row(3));
    // Without the qdd columns the same file reads with qdd = None, and 12 joints read too.
    let no_qdd = FreeMotionDataset::from_columns(
        12,
        vec![0.0, 0.01],
        vec![0.1; 24],
        vec![0.0; 24],
        vec![1.0; 24],
    )
    .unwrap();
    let mut csv = Vec::new();
    no_qdd.write_csv(&mut csv).unwrap();
    let back = FreeMotionDataset::read_csv(&csv[..], "twelve.csv").unwrap();
    assert_eq!((back.dof(), back.qdd()), (12, None));
}

#[test]
fn accelerations_are_checked_and_carried_by_select_and_split() {
    let data = seven_with_qdd(40);
    let picked = data.select(&[5, 2]).unwrap();
    assert_eq!(picked.qdd_row(0), data.qdd_row(5));
    assert_eq!(picked.qdd_row(1), data.qdd_row(2));
    let (train, val) = data.split(0.25, 5, 3).unwrap();
    assert_eq!(train.qdd().unwrap().len(), train.len() * 7);
    assert_eq!(val.qdd().unwrap().len(), val.len() * 7);
    // Wrong length, NaN, out of range.
    let base =
        FreeMotionDataset::from_columns(7, vec![0.0], vec![0.0; 7], vec![0.0; 7], vec![0.0; 7])
            .unwrap();
    assert!(matches!(
        base.clone().with_qdd(vec![0.0; 6]),
        Err(CalibrationError::DimensionMismatch {
            argument: "qdd",
            ..
        })
    ));
    let mut bad = vec![0.0; 7];
    bad[4] = f64::NAN;
    assert!(matches!(
        base.clone().with_qdd(bad),
        Err(CalibrationError::NonFiniteData {
            field: "qdd",
            sample: 0,
            joint: 4
        })
    ));
    let mut far = vec![0.0; 7];
    far[6] = 1e6;
    assert!(matches!(
        base.with_qdd(far),
        Err(CalibrationError::OutOfRange {
            field: "qdd",
            joint: 6,
            ..
        })
    ));
}

#[test]
fn bad_acceleration_columns_name_file_line_and_column() {
    // Part of the qdd columns: the first missing one is named, with the rule.
    let (line, column, message) = csv_error("t,q1,q2,qd1,qd2,tau1,tau2,qdd1\n0,0,0,0,0,0,0,0\n");
    assert_eq!((line, column.as_str()), (1, "qdd2"));
    assert!(message.contains("all of qdd1..qddN or none"), "{message}");
    // qdd3 of a 2-joint file is unknown, by position.
    let (line, column, message) =
        csv_error("t,q1,q2,qd1,qd2,tau1,tau2,qdd1,qdd2,qdd3\n0,0,0,0,0,0,0,0,0,0\n");
    assert_eq!((line, column.as_str()), (1, "10"));
    assert!(message.contains("qdd3"), "{message}");
    // A bad value on line 3, column qdd2.
    let (line, column, message) = csv_error(
        "t,q1,q2,qd1,qd2,tau1,tau2,qdd1,qdd2\n0,0,0,0,0,0,0,0,0\n0.1,0,0,0,0,0,0,0,fast\n",
    );
    assert_eq!((line, column.as_str()), (3, "qdd2"));
    assert!(message.contains("'fast' is not a number"), "{message}");
    let (line, column, message) = csv_error("t,q1,qd1,tau1,qdd1\n0,0,0,0,2e9\n");
    assert_eq!((line, column.as_str()), (2, "qdd1"));
    assert!(message.contains("physical range"), "{message}");
}

/// With logged accelerations `without_inertia` takes them rather than differentiating qd: a
/// log whose qd is constant but whose qdd says 1 rad/s² on joint 1 gets the inertial torque
/// of that acceleration removed.
#[test]
fn without_inertia_uses_logged_accelerations() {
    let robot = tg_kinematics::Robot::mico();
    let n = 50;
    let t: Vec<f64> = (0..n).map(|k| k as f64 * 0.001).collect();
    let q: Vec<f64> = (0..n)
        .flat_map(|_| [0.0, 2.9, 1.3, -2.1, 1.4, 0.0])
        .collect();
    let qd = vec![0.0; n * 6];
    let tau = vec![0.0; n * 6];
    let data = FreeMotionDataset::from_columns(6, t, q, qd, tau).unwrap();
    let differentiated = data.without_inertia(&robot).unwrap();
    assert!(differentiated.tau().iter().all(|v| *v == 0.0));
    let qdd: Vec<f64> = (0..n)
        .flat_map(|_| [1.0, 0.0, 0.0, 0.0, 0.0, 0.0])
        .collect();
    let logged = data.with_qdd(qdd).unwrap().without_inertia(&robot).unwrap();
    assert!(logged.tau_row(10)[0] < -1e-4, "{:?}", logged.tau_row(10));
}
