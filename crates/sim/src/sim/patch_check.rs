//! The vendored rapier's patched multibody code (`vendor/rapier3d/PATCHES.md`) against
//! upstream rapier 0.36.1's dense code, on the Mico's 10-dof multibody in moving states:
//! the same body Jacobians, the same augmented mass matrices (with and without the
//! gyroscopic and Coriolis terms), the same `M^-1 b` and `J^T f`, up to f32 rounding.

use super::*;
use rapier3d::na::{DMatrix, DVector};

/// Largest elementwise difference relative to the largest element of the reference.
fn relative_difference(patched: &DMatrix<f32>, upstream: &DMatrix<f32>) -> f32 {
    assert_eq!(patched.shape(), upstream.shape());
    (patched - upstream).abs().max() / upstream.abs().max().max(f32::MIN_POSITIVE)
}

#[test]
fn patched_multibody_assembly_matches_upstream() {
    let start = crate::excitation::GRASP_WORKSPACE_CENTER;
    let mut sim = Sim::new(SimConfig::default(), Scene::FreeSpace { start }).unwrap();
    sim.reset(0).unwrap();
    let cmd = JointCommand {
        joint_velocity: [0.4, -0.3, 0.5, 0.8, -0.7, 0.9],
        finger: 0.6,
    };
    let mut checked = 0;
    for step in 1..=300 {
        sim.step(&cmd).unwrap();
        if step % 50 != 0 {
            continue;
        }
        let physics = &mut sim.world.physics;
        let (multibody, _) = physics
            .multibody_joints
            .get_mut(sim.world.first_joint)
            .unwrap();
        let n = multibody.ndofs();
        assert_eq!(n, 10, "6 arm joints and 4 finger joints");
        // A moving state, so that the gyroscopic and Coriolis terms are not zero.
        assert!(multibody.generalized_velocity().norm() > 0.3);
        let b = DVector::from_fn(n, |i, _| (1.0 + i as f32 * 0.37).sin());
        let v = multibody.patch_verification(PHYSICS_DT as f32, &physics.bodies, &b);

        for (patched, upstream) in v.jacobians[0].iter().zip(&v.jacobians[1]) {
            let (patched, upstream) = (
                DMatrix::from_column_slice(6, n, patched.as_slice()),
                DMatrix::from_column_slice(6, n, upstream.as_slice()),
            );
            assert!(relative_difference(&patched, &upstream) < 1e-6);
        }
        for (patched, upstream) in v.jacobian_tr_mul[0].iter().zip(&v.jacobian_tr_mul[1]) {
            assert!((patched - upstream).norm() <= 1e-6 * upstream.norm().max(1.0));
        }
        let mass = relative_difference(&v.mass[0], &v.mass[1]);
        let acc_mass = relative_difference(&v.acc_mass[0], &v.acc_mass[1]);
        assert!(mass < 5e-6, "mass matrix differs by {mass}");
        assert!(
            acc_mass < 5e-6,
            "acceleration mass matrix differs by {acc_mass}"
        );
        // The Coriolis and gyroscopic terms are present (3e-4..7e-4 of the largest element,
        // 1000 times the rounding differences above).
        assert!(relative_difference(&v.acc_mass[0], &v.mass[0]) > 1e-4);
        let solve = (&v.solve[0] - &v.solve[1]).norm() / v.solve[1].norm();
        assert!(solve < 1e-5, "explicit inverse and LU differ by {solve}");
        checked += 1;
    }
    assert_eq!(checked, 6);
}
