//! The algorithms checked against each other and against finite differences.

use nalgebra::{Vector3, Vector6};
use tg_kinematics::{Damping, Frame, Robot};

const POSES: [[f64; 6]; 4] = [
    [4.80469, 2.92482, 1.002, 4.20319, 1.4458, 1.3233],
    [0.5, 2.5, 1.5, -1.0, 0.8, 0.3],
    [0.0, 2.9, 1.3, 4.2, 1.4, 0.0],
    [1.2, 3.6, 2.2, 0.4, -2.0, 2.5],
];

#[test]
fn jacobian_matches_finite_differences_of_fk_in_both_frames() {
    let robot = Robot::mico();
    let mut ws = robot.workspace();
    let h = 1e-6;
    for q in POSES {
        let pose = robot.forward(&q, &mut ws).unwrap();
        let j_base = robot.jacobian(&q, Frame::Base, &mut ws).unwrap().clone();
        let j_hand = robot.jacobian(&q, Frame::Hand, &mut ws).unwrap().clone();
        let r = pose.rotation.to_rotation_matrix();
        for i in 0..6 {
            let (mut qp, mut qm) = (q, q);
            qp[i] += h;
            qm[i] -= h;
            let pp = robot.forward(&qp, &mut ws).unwrap();
            let pm = robot.forward(&qm, &mut ws).unwrap();
            let v = (pp.translation.vector - pm.translation.vector) / (2.0 * h);
            // The quaternion log (atan2-based) is accurate for tiny rotations; acos of the trace is not.
            let w = (pp.rotation * pm.rotation.inverse()).scaled_axis() / (2.0 * h);
            let fd = Vector6::new(v.x, v.y, v.z, w.x, w.y, w.z);
            let col = j_base.column(i).into_owned();
            assert!(
                (col - fd).norm() < 1e-7,
                "base column {i} at {q:?}: {col} vs {fd}"
            );
            let fd_hand = tg_kinematics::rotate6(&r.matrix().transpose(), &fd);
            let col_h = j_hand.column(i).into_owned();
            assert!((col_h - fd_hand).norm() < 1e-7, "hand column {i}");
        }
    }
}

fn potential_energy(robot: &Robot, q: &[f64; 6]) -> f64 {
    let mut ws = robot.workspace();
    let frames = robot.joint_frames(q, &mut ws).unwrap();
    (0..robot.dof())
        .map(|i| {
            let b = robot.body_inertial(i).unwrap();
            let c = frames.joint(i) * nalgebra::Point3::from(b.com);
            -b.mass * robot.gravity().dot(&c.coords)
        })
        .sum()
}

#[test]
fn gravity_torques_are_the_gradient_of_the_potential_energy() {
    let robot = Robot::mico();
    let mut ws = robot.workspace();
    let h = 1e-6;
    for q in POSES {
        let mut g = [0.0; 6];
        robot.gravity_torques(&q, &mut ws, &mut g).unwrap();
        for i in 0..6 {
            let (mut qp, mut qm) = (q, q);
            qp[i] += h;
            qm[i] -= h;
            let fd = (potential_energy(&robot, &qp) - potential_energy(&robot, &qm)) / (2.0 * h);
            assert!(
                (g[i] - fd).abs() < 1e-6,
                "joint {i} at {q:?}: {} vs {fd}",
                g[i]
            );
        }
    }
}

#[test]
fn inverse_dynamics_at_rest_is_gravity() {
    let robot = Robot::mico();
    let mut ws = robot.workspace();
    for q in POSES {
        let (mut g, mut tau) = ([0.0; 6], [0.0; 6]);
        robot.gravity_torques(&q, &mut ws, &mut g).unwrap();
        robot
            .inverse_dynamics(&q, &[0.0; 6], &[0.0; 6], &mut ws, &mut tau)
            .unwrap();
        for i in 0..6 {
            assert!(
                (g[i] - tau[i]).abs() < 1e-12,
                "joint {i}: {} vs {}",
                g[i],
                tau[i]
            );
        }
    }
}

/// Kinetic energy from finite differences of the link frames: independent of the RNEA code.
fn kinetic_energy(robot: &Robot, q: &[f64; 6], qd: &[f64; 6]) -> f64 {
    let h = 1e-6;
    let mut ws = robot.workspace();
    let (mut qp, mut qm) = (*q, *q);
    for i in 0..6 {
        qp[i] += h * qd[i];
        qm[i] -= h * qd[i];
    }
    let frames = |q: &[f64; 6], ws: &mut tg_kinematics::Workspace| {
        let frames = robot.joint_frames(q, ws).unwrap();
        (0..6).map(|i| frames.joint(i)).collect::<Vec<_>>()
    };
    let fp = frames(&qp, &mut ws);
    let fm = frames(&qm, &mut ws);
    let f0 = frames(q, &mut ws);
    (0..6)
        .map(|i| {
            let b = robot.body_inertial(i).unwrap();
            let c = |f: &nalgebra::Isometry3<f64>| (f * nalgebra::Point3::from(b.com)).coords;
            let v = (c(&fp[i]) - c(&fm[i])) / (2.0 * h);
            let dr = fp[i].rotation * fm[i].rotation.inverse();
            let w = dr.scaled_axis() / (2.0 * h);
            let r = f0[i].rotation.to_rotation_matrix();
            let inertia = r.matrix() * b.inertia * r.matrix().transpose();
            0.5 * b.mass * v.dot(&v) + 0.5 * w.dot(&(inertia * w))
        })
        .sum()
}

#[test]
fn inverse_dynamics_conserves_power_along_a_trajectory() {
    // Along q(t), the power of the joint torques equals the rate of change of the total energy:
    // tau . qd = d(T + V)/dt. T and V come from forward kinematics only.
    let robot = Robot::mico();
    let mut ws = robot.workspace();
    let q0 = POSES[1];
    let amp = [0.4, 0.3, 0.5, 0.6, 0.7, 0.8];
    let freq = [0.7, 1.1, 1.3, 0.9, 1.7, 2.1];
    let traj = |t: f64| {
        let mut q = [0.0; 6];
        let mut qd = [0.0; 6];
        let mut qdd = [0.0; 6];
        for i in 0..6 {
            q[i] = q0[i] + amp[i] * (freq[i] * t).sin();
            qd[i] = amp[i] * freq[i] * (freq[i] * t).cos();
            qdd[i] = -amp[i] * freq[i] * freq[i] * (freq[i] * t).sin();
        }
        (q, qd, qdd)
    };
    let energy = |t: f64| {
        let (q, qd, _) = traj(t);
        kinetic_energy(&robot, &q, &qd) + potential_energy(&robot, &q)
    };
    for t in [0.1, 0.6, 1.3, 2.2] {
        let (q, qd, qdd) = traj(t);
        let mut tau = [0.0; 6];
        robot
            .inverse_dynamics(&q, &qd, &qdd, &mut ws, &mut tau)
            .unwrap();
        let power: f64 = tau.iter().zip(&qd).map(|(a, b)| a * b).sum();
        let dt = 1e-4;
        let de = (energy(t + dt) - energy(t - dt)) / (2.0 * dt);
        assert!(
            (power - de).abs() < 2e-5 * (1.0 + power.abs()),
            "t = {t}: power {power} vs dE/dt {de}"
        );
    }
}

#[test]
fn wrench_round_trip_is_exact_away_from_singularities() {
    let robot = Robot::mico();
    let mut ws = robot.workspace();
    let wrench = Vector6::new(1.5, -2.5, 0.7, 0.05, -0.0625, 0.02);
    for q in POSES {
        let j = robot.jacobian(&q, Frame::Base, &mut ws).unwrap().clone();
        let tau = j.transpose() * wrench;
        let est = robot
            .wrench_from_torques(&q, tau.as_slice(), &Damping::default(), &mut ws)
            .unwrap();
        assert!(
            !est.conditioning.near_singular,
            "{q:?}: {:?}",
            est.conditioning
        );
        assert!(
            (est.base - wrench).norm() < 1e-9,
            "{q:?}: {} vs {wrench}",
            est.base
        );
        // The hand-frame wrench is the same wrench in the hand axes.
        let pose = robot.forward(&q, &mut ws).unwrap();
        let r = pose.rotation.to_rotation_matrix();
        let back = tg_kinematics::rotate6(r.matrix(), &est.hand);
        assert!((back - wrench).norm() < 1e-9);
    }
}

#[test]
fn singular_pose_gives_a_bounded_flagged_estimate() {
    let robot = Robot::mico();
    let mut ws = robot.workspace();
    // Vertical "ready" pose: joints 4 and 6 align, the arm is stretched: J loses rank.
    let q = [270.0_f64, 180.0, 180.0, 0.0, 0.0, 180.0].map(f64::to_radians);
    let tau = [0.0, 0.3, -0.2, 0.1, 0.05, 0.02];
    let est = robot
        .wrench_from_torques(&q, &tau, &Damping::default(), &mut ws)
        .unwrap();
    assert!(est.conditioning.near_singular, "{:?}", est.conditioning);
    assert!(est.conditioning.manipulability < 1e-9);
    assert!(est.base.iter().all(|v| v.is_finite()));
    // Bounded: with lambda^2 = 1e-3 the damped inverse has gain <= 1 / (2 lambda) ~ 16.
    let gain = est.base.norm() / nalgebra::DVector::from_row_slice(&tau).norm();
    assert!(gain < 20.0, "gain {gain}");
    let mut qd = [0.0; 6];
    let twist = Vector6::new(0.0, 0.0, 0.05, 0.0, 0.0, 0.0);
    let cond = robot
        .joint_velocities_from_twist(
            &q,
            &twist,
            Frame::Base,
            &Damping::default(),
            &mut ws,
            &mut qd,
        )
        .unwrap();
    assert!(cond.near_singular);
    assert!(qd.iter().all(|v| v.is_finite() && v.abs() < 10.0), "{qd:?}");
}

#[test]
fn twist_mapping_realises_the_twist() {
    let robot = Robot::mico();
    let mut ws = robot.workspace();
    let twist = Vector6::new(0.01, -0.02, 0.005, 0.05, 0.0, -0.1);
    for q in POSES {
        for frame in [Frame::Base, Frame::Hand] {
            let mut qd = [0.0; 6];
            robot
                .joint_velocities_from_twist(
                    &q,
                    &twist,
                    frame,
                    &Damping::default(),
                    &mut ws,
                    &mut qd,
                )
                .unwrap();
            let j = robot.jacobian(&q, frame, &mut ws).unwrap();
            let realised = j * nalgebra::DVector::from_row_slice(&qd);
            assert!((realised - nalgebra::DVector::from_row_slice(twist.as_slice())).norm() < 1e-9);
        }
    }
}

#[test]
fn inverse_kinematics_reaches_a_reachable_pose() {
    let robot = Robot::mico();
    let mut ws = robot.workspace();
    let target = robot.forward(&POSES[1], &mut ws).unwrap();
    let mut q = [0.0; 6];
    let seed = POSES[0];
    let report = robot
        .inverse_kinematics(&target, &seed, &Default::default(), &mut ws, &mut q)
        .unwrap();
    let reached = robot.forward(&q, &mut ws).unwrap();
    assert!(
        (reached.translation.vector - target.translation.vector).norm() < 1e-6,
        "{report:?}"
    );
    assert!(reached.rotation.angle_to(&target.rotation) < 1e-6);
    let far = nalgebra::Isometry3::translation(2.0, 0.0, 0.5);
    let err = robot.inverse_kinematics(&far, &seed, &Default::default(), &mut ws, &mut q);
    assert!(matches!(
        err,
        Err(tg_kinematics::KinematicsError::IkNotConverged { .. })
    ));
}

#[test]
fn a_prismatic_joint_is_handled() {
    let urdf = r#"<robot name="slider">
      <link name="base"/>
      <link name="carriage"><inertial><origin xyz="0.1 0 0"/><mass value="2"/>
        <inertia ixx="0.01" ixy="0" ixz="0" iyy="0.01" iyz="0" izz="0.01"/></inertial></link>
      <link name="arm"><inertial><origin xyz="0.2 0 0"/><mass value="1"/>
        <inertia ixx="0.01" ixy="0" ixz="0" iyy="0.01" iyz="0" izz="0.01"/></inertial></link>
      <link name="tip"/>
      <joint name="lift" type="prismatic"><parent link="base"/><child link="carriage"/>
        <axis xyz="0 0 1"/><limit lower="-1" upper="1" effort="100" velocity="1"/></joint>
      <joint name="swing" type="revolute"><parent link="carriage"/><child link="arm"/>
        <origin xyz="0.2 0 0"/><axis xyz="0 1 0"/><limit lower="-3" upper="3" effort="10" velocity="1"/></joint>
      <joint name="tool" type="fixed"><parent link="arm"/><child link="tip"/><origin xyz="0.4 0 0"/></joint>
    </robot>"#;
    let robot = Robot::from_urdf_str(urdf, "base", "tip").unwrap();
    let mut ws = robot.workspace();
    let q = [0.3, 0.4];
    let pose = robot.forward(&q, &mut ws).unwrap();
    let expected = Vector3::new(0.2 + 0.4 * 0.4_f64.cos(), 0.0, 0.3 - 0.4 * 0.4_f64.sin());
    assert!(
        (pose.translation.vector - expected).norm() < 1e-12,
        "{}",
        pose.translation.vector
    );
    let mut g = [0.0; 2];
    robot.gravity_torques(&q, &mut ws, &mut g).unwrap();
    assert!(
        (g[0] - 3.0 * 9.81).abs() < 1e-12,
        "lift holds both bodies: {}",
        g[0]
    );
    // Gravity pulls the arm toward +y rotation; holding it takes the opposite torque.
    let expected_swing = -9.81 * 0.2 * 0.4_f64.cos();
    assert!(
        (g[1] - expected_swing).abs() < 1e-12,
        "{} vs {expected_swing}",
        g[1]
    );
    let mut tau = [0.0; 2];
    robot
        .inverse_dynamics(&q, &[0.0; 2], &[0.0; 2], &mut ws, &mut tau)
        .unwrap();
    assert!((tau[0] - g[0]).abs() < 1e-12 && (tau[1] - g[1]).abs() < 1e-12);
    let mut tau_acc = [0.0; 2];
    robot
        .inverse_dynamics(&q, &[0.0; 2], &[1.0, 0.0], &mut ws, &mut tau_acc)
        .unwrap();
    assert!(
        (tau_acc[0] - g[0] - 3.0).abs() < 1e-12,
        "F = m a on the slider"
    );
}

#[test]
fn wrench_uncertainty_is_the_propagated_covariance() {
    let robot = Robot::mico();
    let mut ws = robot.workspace();
    let q = POSES[0];
    let tau = [0.1, -0.4, 0.3, 0.05, -0.02, 0.01];
    let sigma = [0.05, 0.2, 0.1, 0.04, 0.03, 0.02];
    let r = robot
        .wrench_from_torques_with_uncertainty(&q, &tau, &sigma, &Damping::default(), &mut ws)
        .unwrap();
    let (est, sigma_hand) = (r.estimate, r.std_hand);
    let plain = robot
        .wrench_from_torques(&q, &tau, &Damping::default(), &mut ws)
        .unwrap();
    assert!((est.hand - plain.hand).norm() < 1e-12);
    // Independent computation with dynamic matrices: J^{-T} for this square, regular Jacobian.
    let j = nalgebra::DMatrix::from_column_slice(
        6,
        6,
        robot.jacobian(&q, Frame::Hand, &mut ws).unwrap().as_slice(),
    );
    let j_inv_t = j.transpose().try_inverse().unwrap();
    let cov = &j_inv_t
        * nalgebra::DMatrix::from_diagonal(&nalgebra::DVector::from_iterator(
            6,
            sigma.iter().map(|s| s * s),
        ))
        * j_inv_t.transpose();
    for k in 0..6 {
        assert!(
            (sigma_hand[k] - cov[(k, k)].sqrt()).abs() < 1e-9,
            "axis {k}: {} vs {}",
            sigma_hand[k],
            cov[(k, k)].sqrt()
        );
    }
}
