//! Agreement with an independent implementation: openrr's `k` 0.32 (its own URDF parser,
//! kinematic chain and Jacobian) loads the bundled Mico and must give the same hand pose and
//! base-frame Jacobian (linear rows first, as ours) at 64 configurations across the joint
//! limits. The benchmark compares their speed; this test keeps the comparison honest.

use tg_kinematics::{mico, Frame, Robot};
use tg_test_support::kinematics::{configurations, urdf_without_collisions};

const TOL: f64 = 1e-9;

#[test]
fn hand_pose_and_jacobian_agree_with_k() {
    let robot = Robot::mico();
    let mut ws = robot.workspace();
    let dir = std::env::temp_dir().join(format!("tg-k-agreement-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let path = dir.join("mico.urdf");
    std::fs::write(&path, urdf_without_collisions(mico::URDF)).unwrap();
    let chain = k::Chain::<f64>::from_urdf_file(&path).unwrap();
    std::fs::remove_dir_all(&dir).unwrap();
    let end = chain
        .find("m1n6s200_joint_end_effector")
        .expect("k finds the Mico's end-effector joint");
    let arm = k::SerialChain::from_end(end);
    assert_eq!(arm.dof(), robot.dof(), "k's chain has another joint count");

    let mut worst_position: f64 = 0.0;
    let mut worst_jacobian: f64 = 0.0;
    for q in configurations(&robot, 64) {
        arm.set_joint_positions_unchecked(&q);
        arm.update_transforms();
        let theirs = arm.end_transform();
        let ours = robot.forward(&q, &mut ws).unwrap();
        for i in 0..3 {
            worst_position = worst_position
                .max((theirs.translation.vector[i] - ours.translation.vector[i]).abs());
        }
        let (r_theirs, r_ours) = (
            theirs.rotation.to_rotation_matrix(),
            ours.rotation.to_rotation_matrix(),
        );
        for r in 0..3 {
            for c in 0..3 {
                assert!(
                    (r_theirs[(r, c)] - r_ours[(r, c)]).abs() < TOL,
                    "hand orientation differs at q = {q:?}"
                );
            }
        }
        let j_theirs = k::jacobian(&arm);
        let j_ours = robot.jacobian(&q, Frame::Base, &mut ws).unwrap();
        assert_eq!((j_theirs.nrows(), j_theirs.ncols()), (6, robot.dof()));
        for r in 0..6 {
            for c in 0..robot.dof() {
                worst_jacobian = worst_jacobian.max((j_theirs[(r, c)] - j_ours[(r, c)]).abs());
            }
        }
    }
    assert!(
        worst_position < TOL,
        "hand positions differ by {worst_position:e} m"
    );
    assert!(
        worst_jacobian < TOL,
        "Jacobians differ by {worst_jacobian:e}"
    );
}
