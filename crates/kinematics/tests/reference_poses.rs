//! Forward kinematics of the bundled Mico against reference poses of Kinova's own description:
//! `m1n6s200_end_effector` in `root` by the URDF of kinova-ros (`kinova_description`,
//! `m1n6s200.xacro`, branch noetic-devel at 924781d3), at the zero pose, Kinova's DH document's
//! vertical READY, the maintenance guide's and the README's candles, the MoveIt m1n6s200 SRDF
//! "Home" and the Gazebo start pose.

use tg_kinematics::Robot;

fn deg(v: [f64; 6]) -> [f64; 6] {
    v.map(f64::to_radians)
}

fn check(q: [f64; 6], expected: [f64; 3], tol: f64) -> nalgebra::Isometry3<f64> {
    let robot = Robot::mico();
    let mut ws = robot.workspace();
    let pose = robot.forward(&q, &mut ws).unwrap();
    let p = pose.translation.vector;
    for k in 0..3 {
        assert!(
            (p[k] - expected[k]).abs() < tol,
            "q = {q:?}: position {p:?}, expected {expected:?}"
        );
    }
    pose
}

#[test]
fn zero_pose() {
    let pose = check([0.0; 6], [0.0, 0.06706, 0.39688], 1e-4);
    let r = pose.rotation.to_rotation_matrix();
    let expected = nalgebra::Matrix3::new(0.0, 1.0, 0.0, -1.0, 0.0, 0.0, 0.0, 0.0, 1.0);
    assert!((r.matrix() - expected).norm() < 1e-9, "{r}");
}

#[test]
fn vertical_ready_pose_points_the_hand_up() {
    let pose = check(
        deg([270.0, 180.0, 180.0, 0.0, 0.0, 180.0]),
        [-0.06706, 0.0, 0.97688],
        1e-4,
    );
    let z = pose.rotation * nalgebra::Vector3::z();
    assert!((z - nalgebra::Vector3::z()).norm() < 1e-9, "tool z = {z}");
}

#[test]
fn maintenance_candle_pose() {
    let pose = check(
        deg([180.0, 180.0, 180.0, 180.0, 0.0, 90.0]),
        [0.0, 0.08106, 0.97688],
        1e-4,
    );
    let z = pose.rotation * nalgebra::Vector3::z();
    assert!((z - nalgebra::Vector3::z()).norm() < 1e-9);
}

#[test]
fn readme_candle_bends_the_hand_by_the_wrist() {
    let pose = check(deg([180.0; 6]), [0.0, 0.25666, 0.67274], 1e-4);
    let z = pose.rotation * nalgebra::Vector3::z();
    assert!(
        (z - nalgebra::Vector3::new(0.0, 0.866, -0.5)).norm() < 1e-3,
        "tool z = {z}"
    );
}

#[test]
fn srdf_home_pose() {
    check(
        [4.80469, 2.92482, 1.002, 4.20319, 1.4458, 1.3233],
        [0.21486, -0.20335, 0.41880],
        1e-4,
    );
}

#[test]
fn gazebo_start_pose() {
    check(
        [0.0, 2.9, 1.3, 4.2, 1.4, 0.0],
        [-0.21439, -0.22985, 0.50554],
        1e-4,
    );
}
