//! The mass matrix and the velocity product against the recursive Newton-Euler inverse dynamics,
//! on random states of the 6-joint Mico, the 7-joint Panda fixture and a gantry with prismatic
//! joints:
//! M qdd + C qd + g == RNEA(q, qd, qdd), M symmetric positive definite, and Mdot - 2 C skew
//! (C from the Christoffel symbols of finite differences of M).

use nalgebra::DMatrix;
use tg_kinematics::{KinematicsError, Robot};

fn panda() -> Robot {
    let urdf = concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../../data/panda/panda_dynamics.urdf"
    );
    Robot::from_urdf_file(urdf, "panda_link0", "panda_hand_tcp").unwrap()
}

/// A chain with prismatic joints around a revolute one (the mass matrix's other branch).
fn gantry() -> Robot {
    let body = |name: &str, x: f64, m: f64| {
        format!(
            r#"<link name="{name}"><inertial><origin xyz="{x} 0.05 0"/><mass value="{m}"/>
            <inertia ixx="0.02" ixy="0.001" ixz="0" iyy="0.03" iyz="0" izz="0.01"/></inertial></link>"#
        )
    };
    let joint = |name: &str, kind: &str, parent: &str, child: &str, axis: &str| {
        format!(
            r#"<joint name="{name}" type="{kind}"><parent link="{parent}"/><child link="{child}"/>
            <origin xyz="0.1 0 0.2" rpy="0.2 0 0.1"/><axis xyz="{axis}"/>
            <limit lower="-2" upper="2" effort="50" velocity="1"/></joint>"#
        )
    };
    let urdf = format!(
        r#"<robot name="gantry"><link name="base"/>{}{}{}<link name="tool"/>{}{}{}
        <joint name="flange" type="fixed"><parent link="c"/><child link="tool"/></joint></robot>"#,
        body("a", 0.1, 3.0),
        body("b", 0.2, 1.5),
        body("c", 0.05, 0.5),
        joint("x", "prismatic", "base", "a", "1 0 0"),
        joint("yaw", "revolute", "a", "b", "0 0 1"),
        joint("z", "prismatic", "b", "c", "0.6 0 0.8"),
    );
    Robot::from_urdf_str(&urdf, "base", "tool").unwrap()
}

/// A small deterministic generator (xorshift64*): uniform in [lo, hi).
struct Rng(u64);

impl Rng {
    fn uniform(&mut self, lo: f64, hi: f64) -> f64 {
        self.0 ^= self.0 >> 12;
        self.0 ^= self.0 << 25;
        self.0 ^= self.0 >> 27;
        let u = (self.0.wrapping_mul(0x2545_f491_4f6c_dd1d) >> 11) as f64 / (1u64 << 53) as f64;
        lo + (hi - lo) * u
    }

    fn vector(&mut self, n: usize, scale: f64) -> Vec<f64> {
        (0..n).map(|_| self.uniform(-scale, scale)).collect()
    }
}

fn mass(robot: &Robot, q: &[f64]) -> DMatrix<f64> {
    let n = robot.dof();
    let mut m = vec![0.0; n * n];
    robot
        .mass_matrix(q, &mut robot.workspace(), &mut m)
        .unwrap();
    DMatrix::from_column_slice(n, n, &m)
}

#[test]
fn mass_matrix_and_velocity_product_rebuild_inverse_dynamics() {
    for (robot, seed) in [(Robot::mico(), 1), (panda(), 2), (gantry(), 5)] {
        let n = robot.dof();
        let mut ws = robot.workspace();
        let mut rng = Rng(0x9e37_79b9_7f4a_7c15 ^ seed);
        for _ in 0..50 {
            let (q, qd, qdd) = (rng.vector(n, 3.0), rng.vector(n, 2.0), rng.vector(n, 10.0));
            let m = mass(&robot, &q);
            let (mut c, mut g, mut rnea) = (vec![0.0; n], vec![0.0; n], vec![0.0; n]);
            robot.coriolis_torques(&q, &qd, &mut ws, &mut c).unwrap();
            robot.gravity_torques(&q, &mut ws, &mut g).unwrap();
            robot
                .inverse_dynamics(&q, &qd, &qdd, &mut ws, &mut rnea)
                .unwrap();
            let mqdd = &m * DMatrix::from_column_slice(n, 1, &qdd);
            let scale = rnea.iter().fold(1.0_f64, |a, v| a.max(v.abs()));
            for i in 0..n {
                let rebuilt = mqdd[i] + c[i] + g[i];
                assert!(
                    (rebuilt - rnea[i]).abs() < 1e-10 * scale,
                    "{} joint {i}: M qdd + C qd + g = {rebuilt} vs RNEA {}",
                    robot.name(),
                    rnea[i]
                );
            }
            let asym = (&m - m.transpose()).amax();
            assert!(asym == 0.0, "{}: M not symmetric by {asym}", robot.name());
            let eig = m.clone().symmetric_eigen().eigenvalues;
            assert!(
                eig.min() > 0.0,
                "{}: M not positive definite {eig}",
                robot.name()
            );
        }
    }
}

#[test]
fn mdot_minus_twice_the_christoffel_coriolis_matrix_is_skew() {
    let h = 1e-6;
    for (robot, seed) in [(Robot::mico(), 3), (panda(), 4)] {
        let n = robot.dof();
        let mut ws = robot.workspace();
        let mut rng = Rng(0x2545_f491_4f6c_dd1d ^ seed);
        for _ in 0..10 {
            let (q, qd) = (rng.vector(n, 3.0), rng.vector(n, 2.0));
            // dM/dq_k by central differences.
            let dm: Vec<DMatrix<f64>> = (0..n)
                .map(|k| {
                    let (mut qp, mut qm) = (q.clone(), q.clone());
                    qp[k] += h;
                    qm[k] -= h;
                    (mass(&robot, &qp) - mass(&robot, &qm)) / (2.0 * h)
                })
                .collect();
            let mut mdot = DMatrix::zeros(n, n);
            for (k, d) in dm.iter().enumerate() {
                mdot += d * qd[k];
            }
            // C_ij = sum_k 1/2 (dM_ij/dq_k + dM_ik/dq_j - dM_jk/dq_i) qd_k.
            let cmat = DMatrix::from_fn(n, n, |i, j| {
                (0..n)
                    .map(|k| 0.5 * (dm[k][(i, j)] + dm[j][(i, k)] - dm[i][(j, k)]) * qd[k])
                    .sum::<f64>()
            });
            let s = &mdot - &cmat * 2.0;
            let skew_error = (&s + s.transpose()).amax();
            let scale = mdot.amax().max(1e-3);
            assert!(
                skew_error < 1e-6 * scale.max(1.0),
                "{}: Mdot - 2C not skew by {skew_error} (|Mdot| {scale})",
                robot.name()
            );
            // The same C times qd is the RNEA velocity product.
            let mut c = vec![0.0; n];
            robot.coriolis_torques(&q, &qd, &mut ws, &mut c).unwrap();
            let cqd = &cmat * DMatrix::from_column_slice(n, 1, &qd);
            for i in 0..n {
                assert!(
                    (cqd[i] - c[i]).abs() < 1e-6 * scale.max(1.0),
                    "{} joint {i}: Christoffel C qd {} vs RNEA {}",
                    robot.name(),
                    cqd[i],
                    c[i]
                );
            }
        }
    }
}

#[test]
fn bad_input_to_the_dynamics_is_a_typed_error() {
    let robot = Robot::mico();
    let mut ws = robot.workspace();
    let q = [0.1; 6];
    let mut m = [0.0; 36];
    let mut nan = q;
    nan[2] = f64::NAN;
    assert!(matches!(
        robot.mass_matrix(&nan, &mut ws, &mut m),
        Err(KinematicsError::NonFiniteInput {
            argument: "q",
            index: 2
        })
    ));
    assert!(matches!(
        robot.mass_matrix(&q, &mut ws, &mut [0.0; 35]),
        Err(KinematicsError::DimensionMismatch {
            argument: "out",
            expected: 36,
            ..
        })
    ));
    let mut c = [0.0; 6];
    assert!(matches!(
        robot.coriolis_torques(&q, &[0.0; 5], &mut ws, &mut c),
        Err(KinematicsError::DimensionMismatch { argument: "qd", .. })
    ));
    assert!(matches!(
        robot.coriolis_torques(&q, &[1e300; 6], &mut ws, &mut c),
        Err(KinematicsError::NonFiniteOutput { .. })
    ));
    let mut panda_ws = panda().workspace();
    assert!(matches!(
        robot.mass_matrix(&q, &mut panda_ws, &mut m),
        Err(KinematicsError::DimensionMismatch { .. } | KinematicsError::ForeignWorkspace { .. })
    ));
}
