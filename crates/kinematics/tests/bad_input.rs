//! Every kind of bad input gets a typed error that names the culprit, never a panic.

use tg_kinematics::{mico, Damping, Description, Frame, KinematicsError, Robot, UrdfWarning};

fn mico_with(from: &str, to: &str) -> String {
    assert!(mico::URDF.contains(from), "fixture text not found: {from}");
    mico::URDF.replacen(from, to, 1)
}

#[test]
fn malformed_xml_is_reported_with_the_file() {
    let dir = std::path::Path::new(env!("CARGO_TARGET_TMPDIR")).join("tg-kin-bad-input");
    std::fs::create_dir_all(&dir).unwrap();
    let path = dir.join("broken.urdf");
    std::fs::write(&path, "<robot name='x'><link name='a'></robot>").unwrap();
    let err = Description::from_urdf_file(&path).unwrap_err();
    assert!(
        matches!(err, KinematicsError::MalformedUrdf { file: Some(_), .. }),
        "{err}"
    );
    assert!(err.to_string().contains("broken.urdf"), "{err}");
    let missing = Description::from_urdf_file(dir.join("nope.urdf")).unwrap_err();
    assert!(
        matches!(missing, KinematicsError::Io { .. }) && missing.to_string().contains("nope.urdf")
    );
}

#[test]
fn misspelled_links_are_named() {
    let d = Description::mico();
    let err = d
        .chain("m1n6s200_link_base", "m1n6s200_end_efector")
        .unwrap_err();
    assert!(
        matches!(&err, KinematicsError::UnknownLink { link, .. } if link == "m1n6s200_end_efector")
    );
    assert!(
        err.to_string().contains("m1n6s200_end_effector"),
        "lists the real names: {err}"
    );
}

#[test]
fn links_that_do_not_form_a_chain_are_rejected() {
    let d = Description::mico();
    let err = d
        .chain("m1n6s200_link_finger_1", "m1n6s200_end_effector")
        .unwrap_err();
    assert!(matches!(err, KinematicsError::NotAChain { .. }), "{err}");
    let err = d
        .chain("m1n6s200_end_effector", "m1n6s200_link_base")
        .unwrap_err();
    assert!(matches!(err, KinematicsError::NotAChain { .. }), "{err}");
}

#[test]
fn a_joint_naming_an_unknown_link_is_rejected() {
    let text = mico_with(
        r#"<parent link="m1n6s200_link_2"/>"#,
        r#"<parent link="m1n6s200_link_two"/>"#,
    );
    let err = Description::from_urdf_str(&text).unwrap_err();
    assert!(
        err.to_string().contains("m1n6s200_link_two")
            && err.to_string().contains("m1n6s200_joint_3"),
        "{err}"
    );
}

#[test]
fn unsupported_joint_types_are_named() {
    let text = mico_with(
        r#"name="m1n6s200_joint_4" type="continuous""#,
        r#"name="m1n6s200_joint_4" type="floating""#,
    );
    let err = Description::from_urdf_str(&text).unwrap_err();
    assert!(
        matches!(&err, KinematicsError::UnsupportedJoint { joint, kind } if joint == "m1n6s200_joint_4" && kind == "floating"),
        "{err}"
    );
}

#[test]
fn negative_and_non_finite_masses_are_rejected() {
    for mass in ["-0.5", "-1e-300", "nan", "inf"] {
        let text = mico_with(
            r#"<mass value="0.606"/>"#,
            &format!(r#"<mass value="{mass}"/>"#),
        );
        let err = Description::from_urdf_str(&text).unwrap_err();
        assert!(
            matches!(&err, KinematicsError::InvalidMass { link, .. } if link == "m1n6s200_link_3"),
            "{mass}: {err}"
        );
    }
}

/// Tensors no rigid body has load (urdfdom and Pinocchio load them) with a warning naming the
/// link; the unit tests of each tolerance case are in tests/urdf_tolerances.rs.
#[test]
fn impossible_inertias_load_with_a_warning() {
    let negative = mico_with(r#"iyy="0.0001212""#, r#"iyy="-0.0001212""#);
    let d = Description::from_urdf_str(&negative).unwrap();
    assert!(
        matches!(&d.warnings(), [UrdfWarning::InertiaNotPositive { link, .. }] if link == "m1n6s200_link_3"),
        "{:?}",
        d.warnings()
    );
    // Positive moments that no rigid body can have: Izz > Ixx + Iyy.
    let triangle = mico_with(
        r#"ixx="0.0003837984648" ixy="0" ixz="0" iyy="0.0001212" iyz="0" izz="0.0003837984648""#,
        r#"ixx="0.0001" ixy="0" ixz="0" iyy="0.0001" iyz="0" izz="0.001""#,
    );
    let d = Description::from_urdf_str(&triangle).unwrap();
    assert_eq!(d.warnings().len(), 1);
    assert!(
        d.warnings()[0].to_string().contains("triangle"),
        "{}",
        d.warnings()[0]
    );
    assert!(Description::mico().warnings().is_empty());
}

#[test]
fn invalid_axes_and_limits_are_named() {
    let text = mico_with(r#"<axis xyz="0 0 1.0"/>"#, r#"<axis xyz="0 0 0"/>"#);
    let err = Description::from_urdf_str(&text).unwrap_err();
    assert!(
        matches!(&err, KinematicsError::InvalidAxis { joint, .. } if joint == "m1n6s200_joint_1"),
        "{err}"
    );
    let text = mico_with(
        r#"lower="0.8726646259971648" upper="5.410520681182422""#,
        r#"lower="5.5" upper="0.8""#,
    );
    let err = Description::from_urdf_str(&text).unwrap_err();
    assert!(
        matches!(&err, KinematicsError::InvalidLimits { joint, .. } if joint == "m1n6s200_joint_2"),
        "{err}"
    );
}

#[test]
fn wrong_lengths_and_non_finite_inputs_are_rejected_by_every_algorithm() {
    let robot = Robot::mico();
    let mut ws = robot.workspace();
    let good = [4.8, 2.9, 1.0, 4.2, 1.4, 1.3];
    let short = [0.0; 5];
    let mut bad = good;
    bad[3] = f64::NAN;
    let mut out = [0.0; 6];
    let length = |e: KinematicsError| {
        matches!(
            e,
            KinematicsError::DimensionMismatch {
                argument: "q",
                expected: 6,
                actual: 5
            }
        )
    };
    let nonfinite = |e: KinematicsError| {
        matches!(
            e,
            KinematicsError::NonFiniteInput {
                argument: "q",
                index: 3
            }
        )
    };
    assert!(length(robot.forward(&short, &mut ws).unwrap_err()));
    assert!(nonfinite(robot.forward(&bad, &mut ws).unwrap_err()));
    assert!(length(
        robot.jacobian(&short, Frame::Hand, &mut ws).unwrap_err()
    ));
    assert!(nonfinite(
        robot.gravity_torques(&bad, &mut ws, &mut out).unwrap_err()
    ));
    assert!(nonfinite(
        robot
            .inverse_dynamics(&bad, &good, &good, &mut ws, &mut out)
            .unwrap_err()
    ));
    let mut inf = good;
    inf[0] = f64::INFINITY;
    let err = robot
        .inverse_dynamics(&good, &inf, &good, &mut ws, &mut out)
        .unwrap_err();
    assert!(
        matches!(
            err,
            KinematicsError::NonFiniteInput {
                argument: "qd",
                index: 0
            }
        ),
        "{err}"
    );
    let err = robot
        .wrench_from_torques(&good, &short, &Damping::default(), &mut ws)
        .unwrap_err();
    assert!(
        matches!(
            err,
            KinematicsError::DimensionMismatch {
                argument: "tau",
                ..
            }
        ),
        "{err}"
    );
    let err = robot
        .gravity_torques(&good, &mut ws, &mut [0.0; 7])
        .unwrap_err();
    assert!(
        matches!(
            err,
            KinematicsError::DimensionMismatch {
                argument: "out",
                ..
            }
        ),
        "{err}"
    );
    // A workspace made for another robot is refused, not silently misused.
    let slider = Robot::from_urdf_str(
        r#"<robot name="s"><link name="a"/><link name="b"/><joint name="j" type="prismatic">
        <parent link="a"/><child link="b"/><axis xyz="1 0 0"/><limit lower="0" upper="1" effort="1" velocity="1"/></joint></robot>"#,
        "a",
        "b",
    )
    .unwrap();
    let mut other = slider.workspace();
    let err = robot.forward(&good, &mut other).unwrap_err();
    assert!(
        matches!(
            err,
            KinematicsError::DimensionMismatch {
                argument: "workspace",
                ..
            }
        ),
        "{err}"
    );
}

#[test]
fn huge_finite_inputs_give_a_non_finite_output_error_not_nan() {
    let r = Robot::mico();
    let mut ws = r.workspace();
    let q = [4.8, 2.9, 1.0, 4.2, 1.4, 1.3];
    let huge = [1e308; 6];
    let mut out = [0.0; 6];
    let err = r
        .inverse_dynamics(&q, &huge, &huge, &mut ws, &mut out)
        .unwrap_err();
    assert!(
        matches!(err, KinematicsError::NonFiniteOutput { output: "tau", .. }),
        "{err}"
    );
    let err = r
        .wrench_from_torques(&q, &huge, &Damping::default(), &mut ws)
        .unwrap_err();
    assert!(
        matches!(
            err,
            KinematicsError::NonFiniteOutput {
                output: "wrench",
                ..
            }
        ),
        "{err}"
    );
    let twist = tg_kinematics::nalgebra::Vector6::from_element(1e308);
    let err = r
        .joint_velocities_from_twist(
            &q,
            &twist,
            Frame::Hand,
            &Damping::default(),
            &mut ws,
            &mut out,
        )
        .unwrap_err();
    assert!(
        matches!(err, KinematicsError::NonFiniteOutput { output: "qd", .. }),
        "{err}"
    );
    // Ordinary inputs still pass.
    r.inverse_dynamics(&q, &[0.1; 6], &[0.1; 6], &mut ws, &mut out)
        .unwrap();
}
