//! A workspace belongs to one model, and every result comes from the call that returned it.

use nalgebra::{DMatrix, DVector, Isometry3, Matrix6xX, Vector3, Vector6};
use tg_kinematics::{mico, Damping, Description, Frame, IkOptions, KinematicsError, Robot};

const QA: [f64; 6] = [4.8, 2.9, 1.0, 4.2, 1.4, 1.3];
const QB: [f64; 6] = [0.3, 2.5, 1.5, -1.0, 0.8, 0.3];

/// A six-joint arm that is not the Mico: same dof, another model.
fn six_link_arm() -> Robot {
    let mut urdf = String::from(r#"<robot name="six"><link name="l0"/>"#);
    for i in 1..=6 {
        let axis = ["0 0 1", "0 1 0", "1 0 0"][i % 3];
        urdf += &format!(
            r#"<link name="l{i}"><inertial><origin xyz="0 0 0.05"/><mass value="0.5"/>
            <inertia ixx="0.01" iyy="0.01" izz="0.01" ixy="0" ixz="0" iyz="0"/></inertial></link>
            <joint name="j{i}" type="revolute"><parent link="l{p}"/><child link="l{i}"/>
            <origin xyz="0 0 0.1"/><axis xyz="{axis}"/>
            <limit lower="-3" upper="3" effort="10" velocity="1"/></joint>"#,
            p = i - 1
        );
    }
    urdf += "</robot>";
    Robot::from_urdf_str(&urdf, "l0", "l6").unwrap()
}

/// Asserts that `err` is the foreign-workspace error naming both robots.
fn assert_foreign(err: KinematicsError, made_by: &Robot, called_with: &Robot, call: &str) {
    let message = err.to_string();
    match &err {
        KinematicsError::ForeignWorkspace {
            workspace_robot,
            workspace_dof,
            workspace_fingerprint,
            robot,
            dof,
            fingerprint,
        } => {
            assert_eq!(workspace_robot, made_by.name(), "{call}");
            assert_eq!(*workspace_dof, made_by.dof(), "{call}");
            assert_eq!(*workspace_fingerprint, made_by.fingerprint(), "{call}");
            assert_eq!(robot, called_with.name(), "{call}");
            assert_eq!(*dof, called_with.dof(), "{call}");
            assert_eq!(*fingerprint, called_with.fingerprint(), "{call}");
        }
        other => panic!("{call}: expected ForeignWorkspace, got {other:?}"),
    }
    let expected_start = format!(
        "workspace was made for robot '{}' (6 joints, model {:016x}), called with robot '{}' (6 joints, model {:016x})",
        made_by.name(),
        made_by.fingerprint(),
        called_with.name(),
        called_with.fingerprint()
    );
    assert!(message.starts_with(&expected_start), "{call}: {message}");
}

/// Calls every public algorithm of `robot` with `other`'s workspace; each must refuse it and
/// leave the caller's outputs untouched.
fn every_algorithm_refuses(robot: &Robot, other: &Robot) {
    assert_eq!(robot.dof(), other.dof());
    assert_ne!(robot.fingerprint(), other.fingerprint());
    let mut ws = other.workspace();
    let damping = Damping::default();
    let sentinel = [7.0; 6];
    let mut out = sentinel;

    assert_foreign(
        robot.forward(&QA, &mut ws).unwrap_err(),
        other,
        robot,
        "forward",
    );
    assert_foreign(
        robot.joint_frames(&QA, &mut ws).unwrap_err(),
        other,
        robot,
        "joint_frames",
    );
    for frame in [Frame::Base, Frame::Hand] {
        assert_foreign(
            robot.jacobian(&QA, frame, &mut ws).unwrap_err(),
            other,
            robot,
            "jacobian",
        );
    }
    assert_foreign(
        robot.gravity_torques(&QA, &mut ws, &mut out).unwrap_err(),
        other,
        robot,
        "gravity_torques",
    );
    assert_eq!(out, sentinel, "gravity_torques wrote its output");
    assert_foreign(
        robot
            .inverse_dynamics(&QA, &QB, &QA, &mut ws, &mut out)
            .unwrap_err(),
        other,
        robot,
        "inverse_dynamics",
    );
    assert_eq!(out, sentinel, "inverse_dynamics wrote its output");
    assert_foreign(
        robot
            .wrench_from_torques(&QA, &[0.1; 6], &damping, &mut ws)
            .unwrap_err(),
        other,
        robot,
        "wrench_from_torques",
    );
    assert_foreign(
        robot
            .wrench_from_torques_with_uncertainty(&QA, &[0.1; 6], &[0.05; 6], &damping, &mut ws)
            .unwrap_err(),
        other,
        robot,
        "wrench_from_torques_with_uncertainty",
    );
    assert_foreign(
        robot
            .joint_velocities_from_twist(
                &QA,
                &Vector6::new(0.0, 0.0, 0.01, 0.0, 0.0, 0.0),
                Frame::Hand,
                &damping,
                &mut ws,
                &mut out,
            )
            .unwrap_err(),
        other,
        robot,
        "joint_velocities_from_twist",
    );
    assert_eq!(
        out, sentinel,
        "joint_velocities_from_twist wrote its output"
    );
    let target = robot.forward(&QA, &mut robot.workspace()).unwrap();
    assert_foreign(
        robot
            .inverse_kinematics(&target, &QA, &IkOptions::default(), &mut ws, &mut out)
            .unwrap_err(),
        other,
        robot,
        "inverse_kinematics",
    );
    assert_eq!(out, sentinel, "inverse_kinematics wrote its output");
}

#[test]
fn a_workspace_of_another_six_joint_robot_is_refused_by_every_algorithm() {
    let mico = Robot::mico();
    let six = six_link_arm();
    every_algorithm_refuses(&mico, &six);
    every_algorithm_refuses(&six, &mico);
}

#[test]
fn a_workspace_of_the_same_robot_under_other_gravity_is_refused() {
    // Same name, same joints, another model: the gravity torques differ.
    let mico = Robot::mico();
    let tilted = mico.with_gravity(Vector3::new(1.0, 0.0, -9.7));
    assert_eq!(tilted.name(), mico.name());
    every_algorithm_refuses(&tilted, &mico);
    every_algorithm_refuses(&mico, &tilted);
}

#[test]
fn a_chain_cut_between_other_links_is_another_model() {
    // The same URDF cut one link short of the hand: same six joints, another tip.
    let d = Description::mico();
    let hand = d.chain(mico::BASE_LINK, mico::HAND_LINK).unwrap();
    let wrist = d.chain(mico::BASE_LINK, "m1n6s200_link_6").unwrap();
    assert_eq!(wrist.dof(), 6);
    every_algorithm_refuses(&hand, &wrist);
}

#[test]
fn equal_models_accept_each_others_workspaces() {
    // Clones, separate builds of the bundled arm, a rebuild from the URDF text (what a
    // calibration file or an unpickled Python Arm does), and gravity set to what it was.
    let mico = Robot::mico();
    let same = [
        mico.clone(),
        Robot::mico(),
        Robot::from_urdf_str(mico::URDF, mico::BASE_LINK, mico::HAND_LINK).unwrap(),
        mico.with_gravity(mico.gravity()),
    ];
    let mut fresh = mico.workspace();
    let mut g_ref = [0.0; 6];
    mico.gravity_torques(&QA, &mut fresh, &mut g_ref).unwrap();
    for (k, r) in same.iter().enumerate() {
        assert_eq!(r.fingerprint(), mico.fingerprint(), "robot {k}");
        let mut ws = r.workspace();
        let mut g = [0.0; 6];
        mico.gravity_torques(&QA, &mut ws, &mut g).unwrap();
        assert_eq!(g, g_ref, "robot {k}");
        r.gravity_torques(&QA, &mut fresh, &mut g).unwrap();
        assert_eq!(g, g_ref, "robot {k}");
    }
}

#[test]
fn the_fingerprint_is_deterministic_and_sees_every_number() {
    let mico = Robot::mico();
    // Equal models built separately agree (nothing per-build or per-process in it).
    assert_eq!(mico.fingerprint(), Robot::mico().fingerprint());
    // The last link's mass changed by 1e-8 kg is another model.
    let heavier = mico::URDF.replacen("<mass value=\"0.78\"/>", "<mass value=\"0.78000001\"/>", 1);
    assert_ne!(heavier, mico::URDF);
    let heavier = Robot::from_urdf_str(&heavier, mico::BASE_LINK, mico::HAND_LINK).unwrap();
    assert_ne!(heavier.fingerprint(), mico.fingerprint());
    // Gravity changed by one ulp is another model too.
    let g = mico.gravity();
    let nudged = mico.with_gravity(Vector3::new(g.x, g.y, f64::from_bits(g.z.to_bits() + 1)));
    assert_ne!(nudged.fingerprint(), mico.fingerprint());
}

/// What each algorithm gives at `q` in a workspace no other call has touched.
struct Fresh {
    hand: Isometry3<f64>,
    frames: Vec<Isometry3<f64>>,
    jacobian_base: Matrix6xX<f64>,
    jacobian_hand: Matrix6xX<f64>,
    gravity: [f64; 6],
    wrench_hand: Vector6<f64>,
    std_hand: Vector6<f64>,
    wrench_map: Matrix6xX<f64>,
    qd: [f64; 6],
}

const TAU: [f64; 6] = [0.1, -0.4, 0.3, 0.05, -0.02, 0.01];
const SIGMA: [f64; 6] = [0.05, 0.2, 0.1, 0.04, 0.03, 0.02];

fn twist() -> Vector6<f64> {
    Vector6::new(0.004, -0.003, 0.0055, 0.02, -0.01, -0.06)
}

fn fresh(robot: &Robot, q: &[f64; 6]) -> Fresh {
    let d = Damping::default();
    let mut gravity = [0.0; 6];
    robot
        .gravity_torques(q, &mut robot.workspace(), &mut gravity)
        .unwrap();
    let mut qd = [0.0; 6];
    robot
        .joint_velocities_from_twist(
            q,
            &twist(),
            Frame::Hand,
            &d,
            &mut robot.workspace(),
            &mut qd,
        )
        .unwrap();
    let mut ws = robot.workspace();
    let u = robot
        .wrench_from_torques_with_uncertainty(q, &TAU, &SIGMA, &d, &mut ws)
        .unwrap();
    let (wrench_hand, std_hand, wrench_map) = (u.estimate.hand, u.std_hand, u.wrench_map.clone());
    Fresh {
        hand: robot.forward(q, &mut robot.workspace()).unwrap(),
        frames: robot
            .joint_frames(q, &mut robot.workspace())
            .unwrap()
            .iter()
            .collect(),
        jacobian_base: robot
            .jacobian(q, Frame::Base, &mut robot.workspace())
            .unwrap()
            .clone(),
        jacobian_hand: robot
            .jacobian(q, Frame::Hand, &mut robot.workspace())
            .unwrap()
            .clone(),
        gravity,
        wrench_hand,
        std_hand,
        wrench_map,
        qd,
    }
}

#[test]
fn each_result_is_that_of_its_own_call_in_a_shared_workspace() {
    let robot = Robot::mico();
    let (a, b) = (fresh(&robot, &QA), fresh(&robot, &QB));
    // The two poses differ in every result, so a value left over from the other q would show.
    assert!(a.hand.translation.vector != b.hand.translation.vector);
    assert!(a.jacobian_base != b.jacobian_base && a.wrench_map != b.wrench_map);
    assert!((0..6).all(|i| a.frames[i] != b.frames[i]));
    assert!(a.gravity != b.gravity && a.qd != b.qd && a.wrench_hand != b.wrench_hand);

    // One workspace, the calls interleaved between the two poses and between algorithms: each
    // returned value equals (bit for bit) the one computed fresh at its own q.
    let d = Damping::default();
    let mut ws = robot.workspace();
    for (q, want, other_q) in [(&QA, &a, &QB), (&QB, &b, &QA), (&QA, &a, &QB)] {
        let mut scratch = [0.0; 6];
        robot
            .inverse_dynamics(other_q, &QA, &QB, &mut ws, &mut scratch)
            .unwrap();
        let frames = robot.joint_frames(q, &mut ws).unwrap();
        assert_eq!(frames.len(), 6);
        assert_eq!(frames.hand(), want.hand);
        assert_eq!(frames.iter().collect::<Vec<_>>(), want.frames);
        assert_eq!(
            (0..6).map(|i| frames.joint(i)).collect::<Vec<_>>(),
            want.frames
        );
        assert_eq!(frames.get(6), None);

        robot.forward(other_q, &mut ws).unwrap();
        assert_eq!(
            robot.jacobian(q, Frame::Hand, &mut ws).unwrap(),
            &want.jacobian_hand
        );
        robot.jacobian(other_q, Frame::Hand, &mut ws).unwrap();
        assert_eq!(
            robot.jacobian(q, Frame::Base, &mut ws).unwrap(),
            &want.jacobian_base
        );

        robot
            .wrench_from_torques_with_uncertainty(other_q, &SIGMA, &TAU, &d, &mut ws)
            .unwrap();
        let u = robot
            .wrench_from_torques_with_uncertainty(q, &TAU, &SIGMA, &d, &mut ws)
            .unwrap();
        assert_eq!(u.estimate.hand, want.wrench_hand);
        assert_eq!(u.std_hand, want.std_hand);
        assert_eq!(u.wrench_map, &want.wrench_map);
        assert_eq!(u.hand_pose(), want.hand);
        // The map is the one this estimate was solved with: F_base = M tau.
        let m = DMatrix::from_column_slice(6, 6, u.wrench_map.as_slice());
        let f = &m * DVector::from_column_slice(&TAU);
        assert!(
            (f - DVector::from_column_slice(u.estimate.base.as_slice())).norm() < 1e-12,
            "M tau != F_base"
        );

        let mut g = [0.0; 6];
        robot
            .joint_velocities_from_twist(other_q, &twist(), Frame::Base, &d, &mut ws, &mut scratch)
            .unwrap();
        robot.gravity_torques(q, &mut ws, &mut g).unwrap();
        assert_eq!(g, want.gravity);
        let mut qd = [0.0; 6];
        robot.forward(other_q, &mut ws).unwrap();
        robot
            .joint_velocities_from_twist(q, &twist(), Frame::Hand, &d, &mut ws, &mut qd)
            .unwrap();
        assert_eq!(qd, want.qd);
    }
}

#[test]
fn the_wrench_map_is_the_damped_inverse_at_the_calls_q() {
    // Independent check at a regular pose (no damping): M = (J J^T)^-1 J = J^-T for a square J.
    let robot = Robot::mico();
    let mut ws = robot.workspace();
    let j = DMatrix::from_column_slice(
        6,
        6,
        robot
            .jacobian(&QB, Frame::Base, &mut ws)
            .unwrap()
            .as_slice(),
    );
    let j_inv_t = j.transpose().try_inverse().unwrap();
    let u = robot
        .wrench_from_torques_with_uncertainty(&QB, &TAU, &SIGMA, &Damping::default(), &mut ws)
        .unwrap();
    assert!(!u.estimate.conditioning.near_singular);
    let m = DMatrix::from_column_slice(6, 6, u.wrench_map.as_slice());
    assert!(
        (&m - &j_inv_t).norm() < 1e-9 * j_inv_t.norm(),
        "{m} vs {j_inv_t}"
    );
}
