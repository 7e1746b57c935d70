//! A model knows its robot: the file stores it (every kind but `none`), and a model used with
//! another arm, or whose stored robot description cannot be read, is refused with an error
//! naming both robots.

mod common;

use common::parts;
use tg_calibration::BiasModel;
use tg_calibration::{
    AnyBiasModel, BiasKind, CalibrationError, FreeMotionDataset, RobotSource, TrainConfig,
};
use tg_kinematics::{mico, Robot};
use tg_test_support::synthetic::{free_motion, SyntheticBias};
use tg_test_support::training::train_to_end;

/// Free motion with a known bias: the synthetic Mico-like one for 6 joints, 1.1 x gravity plus
/// Coulomb friction for other arms.
fn motion(robot: &Robot) -> FreeMotionDataset {
    if robot.dof() == 6 {
        return free_motion(robot, &SyntheticBias::mico_like(), 600, 0.01, 2).unwrap();
    }
    let n = robot.dof();
    let mut ws = robot.workspace();
    let (mut t, mut q, mut qd, mut tau) = (vec![], vec![], vec![], vec![]);
    let mut g = vec![0.0; n];
    for k in 0..600 {
        let s = k as f64 * 0.01;
        let qk: Vec<f64> = (0..n).map(|j| 0.8 * (0.7 * s + j as f64).sin()).collect();
        let qdk: Vec<f64> = (0..n).map(|j| 0.56 * (0.7 * s + j as f64).cos()).collect();
        robot.gravity_torques(&qk, &mut ws, &mut g).unwrap();
        t.push(s);
        tau.extend((0..n).map(|j| 1.1 * g[j] + 0.3 * qdk[j].signum() + 0.05 * j as f64));
        q.extend(qk);
        qd.extend(qdk);
    }
    FreeMotionDataset::from_columns(n, t, q, qd, tau).unwrap()
}

fn trained(kind: BiasKind, robot: &Robot) -> AnyBiasModel {
    let all = motion(robot);
    let (tr, va) = all.split(0.25, 50, 0).unwrap();
    let cfg = TrainConfig {
        epochs: 1,
        residual_epochs: 1,
        residual_members: 2,
        ..TrainConfig::default()
    };
    train_to_end(kind, &tr, &va, &cfg, Some(robot)).unwrap().0
}

/// The Mico with one link 10 g heavier: the same joints and chain, other inertials.
fn heavier_mico() -> (String, Robot) {
    let urdf = mico::URDF.replacen("<mass value=\"0.7477\"/>", "<mass value=\"0.7577\"/>", 1);
    assert_ne!(urdf, mico::URDF);
    let robot = Robot::from_urdf_str(&urdf, mico::BASE_LINK, mico::HAND_LINK).unwrap();
    (urdf, robot)
}

/// A 7-joint arm: a column of seven revolute joints with 1 kg links.
fn seven_urdf() -> String {
    let mut s = String::from("<robot name='seven'><link name='base'/>");
    for j in 1..=7 {
        s += &format!(
            "<link name='l{j}'><inertial><mass value='1'/><origin xyz='0 0 0.1'/>\
             <inertia ixx='0.01' iyy='0.01' izz='0.005' ixy='0' ixz='0' iyz='0'/></inertial></link>\
             <joint name='j{j}' type='revolute'><parent link='{}'/><child link='l{j}'/>\
             <origin xyz='0 0 0.2'/><axis xyz='{}'/><limit lower='-3' upper='3' effort='50' velocity='2'/></joint>",
            if j == 1 { "base".to_string() } else { format!("l{}", j - 1) },
            if j % 2 == 0 { "0 1 0" } else { "0 0 1" }
        );
    }
    s + "</robot>"
}

fn mismatch(e: &CalibrationError) -> &str {
    match e {
        CalibrationError::RobotMismatch { message } => message,
        other => panic!("expected a robot mismatch, got {other}"),
    }
}

#[test]
fn every_trained_kind_stores_its_robot_and_refuses_another_arm() {
    let mico = Robot::mico();
    let (_, heavier) = heavier_mico();
    let seven = Robot::from_urdf_str(&seven_urdf(), "base", "l7").unwrap();
    for kind in [
        BiasKind::ModelBased,
        BiasKind::PaperMlp,
        BiasKind::FullStateMlp,
        BiasKind::ResidualMlp,
    ] {
        let model = trained(kind, &mico);
        let bytes = model.to_bytes().unwrap();
        assert_eq!(parts(&bytes).meta["robot"], "bundled-mico", "{kind:?}");
        let back = AnyBiasModel::from_bytes(&bytes).unwrap();
        assert!(
            matches!(back.robot(), Some((r, RobotSource::BundledMico)) if r.name() == mico.name())
        );
        // The same robot, and the same with another gravity, load.
        AnyBiasModel::from_bytes_with_robot(&bytes, &mico).unwrap();
        // Another arm: the error names both robots, their joint counts and tip links.
        let e = AnyBiasModel::from_bytes_with_robot(&bytes, &seven).unwrap_err();
        let m = mismatch(&e);
        assert!(
            m.contains("'m1n6s200' (6 joints")
                && m.contains("'seven' (7 joints")
                && m.contains("tip link 'l7'")
                && m.contains("tip link 'm1n6s200_end_effector'"),
            "{kind:?}: {m}"
        );
        // The same joints and chain with other inertials: refused, saying so.
        let e = AnyBiasModel::from_bytes_with_robot(&bytes, &heavier).unwrap_err();
        assert!(mismatch(&e).contains("inertials differ"), "{kind:?}: {e}");
        // The Mico's chain cut at another tip.
        let shorter = tg_kinematics::Description::mico()
            .chain(mico::BASE_LINK, "m1n6s200_link_6")
            .unwrap();
        let e = AnyBiasModel::from_bytes_with_robot(&bytes, &shorter).unwrap_err();
        assert!(
            matches!(e, CalibrationError::RobotMismatch { .. }),
            "{kind:?}: {e}"
        );
    }
    // `none` is robot-agnostic.
    let none = trained(BiasKind::None, &mico);
    assert!(none.robot().is_none());
    AnyBiasModel::from_bytes_with_robot(&none.to_bytes().unwrap(), &seven).unwrap();
}

#[test]
fn a_model_with_an_embedded_urdf_rebuilds_it_and_refuses_the_bundled_mico() {
    let (urdf, heavier) = heavier_mico();
    for kind in [BiasKind::ModelBased, BiasKind::PaperMlp] {
        let model = trained(kind, &heavier)
            .with_robot(
                &heavier,
                RobotSource::Urdf {
                    urdf: urdf.clone(),
                    base_link: mico::BASE_LINK.into(),
                    tip_link: mico::HAND_LINK.into(),
                },
            )
            .unwrap();
        let bytes = model.to_bytes().unwrap();
        assert_eq!(parts(&bytes).meta["robot"], "urdf");
        let back = AnyBiasModel::from_bytes(&bytes).unwrap();
        let (r, _) = back.robot().unwrap();
        assert!(tg_calibration::same_robot(r, &heavier));
        AnyBiasModel::from_bytes_with_robot(&bytes, &heavier).unwrap();
        let e = AnyBiasModel::from_bytes_with_robot(&bytes, &Robot::mico()).unwrap_err();
        assert!(mismatch(&e).contains("inertials differ"), "{e}");
    }
    // Recording a robot other than the one the baseline was fitted to is refused.
    let seven = Robot::from_urdf_str(&seven_urdf(), "base", "l7").unwrap();
    let e = trained(BiasKind::ModelBased, &heavier)
        .with_robot(&seven, RobotSource::External)
        .unwrap_err();
    assert!(mismatch(&e).contains("'seven'"), "{e}");
}

/// A stored URDF nested far deeper than any robot (or a "billion laughs" document) is refused
/// before parsing, with or without a robot offered: before, a robot passed in was used
/// without reading the stored one.
#[test]
fn a_hostile_stored_urdf_is_refused_even_when_a_robot_is_given() {
    let model = trained(BiasKind::ModelBased, &Robot::mico());
    let deep = format!(
        "<robot name='r'>{}{}</robot>",
        "<a>".repeat(100_000),
        "</a>".repeat(100_000)
    );
    let laughs = "<?xml version='1.0'?><!DOCTYPE robot [<!ENTITY a 'aaaaaaaaaa'>\
                  <!ENTITY b '&a;&a;&a;&a;&a;&a;&a;&a;&a;&a;'><!ENTITY c '&b;&b;&b;&b;&b;&b;&b;&b;&b;&b;'>]>\
                  <robot name='&c;'/>"
        .to_string();
    for (what, urdf, needle) in [("deep", deep, "max_depth"), ("laughs", laughs, "ENTITY")] {
        let mut p = parts(&model.to_bytes().unwrap());
        p.meta.insert("robot".into(), "urdf".into());
        p.meta.insert("urdf".into(), urdf);
        let bytes = p.bytes();
        for given in [None, Some(Robot::mico())] {
            let e = match &given {
                Some(r) => AnyBiasModel::from_bytes_with_robot(&bytes, r),
                None => AnyBiasModel::from_bytes(&bytes),
            }
            .unwrap_err();
            let text = e.to_string();
            assert!(
                matches!(e, CalibrationError::UnreadableRobot { .. }) && text.contains(needle),
                "{what}: {text}"
            );
            assert_eq!(e.category(), "format");
            if given.is_some() {
                assert!(
                    text.contains("not used with robot 'm1n6s200' (6 joints"),
                    "{text}"
                );
            }
        }
    }
    // A stored URDF without the stored chain: unreadable too, naming the links.
    let mut p = parts(&model.to_bytes().unwrap());
    p.meta.insert("robot".into(), "urdf".into());
    p.meta.insert("urdf".into(), mico::URDF.into());
    p.meta.insert("tip_link".into(), "no_such_link".into());
    let e = AnyBiasModel::from_bytes(&p.bytes()).unwrap_err();
    assert!(
        matches!(e, CalibrationError::UnreadableRobot { .. })
            && e.to_string().contains("no_such_link"),
        "{e}"
    );
}

/// A network's file written before it stored a robot still loads, with or without an arm of
/// its joint count and names; an arm with another joint count is refused.
#[test]
fn a_network_file_without_a_robot_is_checked_by_joint_count_and_names() {
    let model = trained(BiasKind::PaperMlp, &Robot::mico());
    let mut p = parts(&model.to_bytes().unwrap());
    for key in [
        "robot",
        "urdf",
        "gravity",
        "base_link",
        "tip_link",
        "robot_name",
    ] {
        p.meta.remove(key);
    }
    let bytes = p.bytes();
    let back = AnyBiasModel::from_bytes(&bytes).unwrap();
    assert!(back.robot().is_none());
    AnyBiasModel::from_bytes_with_robot(&bytes, &Robot::mico()).unwrap();
    let seven = Robot::from_urdf_str(&seven_urdf(), "base", "l7").unwrap();
    let e = AnyBiasModel::from_bytes_with_robot(&bytes, &seven).unwrap_err();
    assert!(
        mismatch(&e).contains("the model has 6 joints, robot 'seven'"),
        "{e}"
    );
}

#[test]
fn a_seven_joint_arm_trains_and_round_trips_with_its_urdf() {
    let urdf = seven_urdf();
    let seven = Robot::from_urdf_str(&urdf, "base", "l7").unwrap();
    let model = trained(BiasKind::ResidualMlp, &seven)
        .with_robot(
            &seven,
            RobotSource::Urdf {
                urdf,
                base_link: "base".into(),
                tip_link: "l7".into(),
            },
        )
        .unwrap();
    let back = AnyBiasModel::from_bytes(&model.to_bytes().unwrap()).unwrap();
    assert_eq!(back.dof(), 7);
    let e = AnyBiasModel::from_bytes_with_robot(&model.to_bytes().unwrap(), &Robot::mico())
        .unwrap_err();
    assert!(mismatch(&e).contains("joint counts differ"), "{e}");
}
