//! The standard Mico URDF and the simulation's capsule variant describe the same robot
//! (crates/kinematics/data/mico/README.md): same joints and inertials, each capsule written as a cylinder and two
//! end spheres in the standard file, and no capsule there.

use tg_kinematics::nalgebra::{Translation3, Vector3};
use tg_kinematics::{mico, Description, Robot, Shape};

#[test]
fn the_standard_file_has_no_capsule_and_loads_without_warnings() {
    assert!(!mico::URDF.contains("<capsule"));
    let d = Description::mico();
    assert!(d.warnings().is_empty(), "{:?}", d.warnings());
    for link in &d.links {
        for c in &link.collisions {
            assert!(!matches!(c.shape, Shape::Capsule { .. }), "{}", link.name);
        }
    }
}

#[test]
fn the_two_files_describe_the_same_robot() {
    let standard = Description::mico();
    let sim = Description::mico_sim();
    assert_eq!(standard.name, sim.name);
    assert_eq!(standard.joints, sim.joints);
    assert_eq!(standard.links.len(), sim.links.len());
    let mut capsules = 0;
    for (a, b) in standard.links.iter().zip(&sim.links) {
        assert_eq!(a.name, b.name);
        assert_eq!(a.inertial, b.inertial, "{}", a.name);
        let mut expected = Vec::new();
        for c in &b.collisions {
            match c.shape {
                Shape::Capsule { radius, length } => {
                    capsules += 1;
                    expected.push((c.origin, Shape::Cylinder { radius, length }));
                    for s in [0.5, -0.5] {
                        let end = c.origin * Translation3::from(Vector3::z() * (s * length));
                        expected.push((end, Shape::Sphere { radius }));
                    }
                }
                _ => expected.push((c.origin, c.shape.clone())),
            }
        }
        assert_eq!(a.collisions.len(), expected.len(), "{}", a.name);
        for (got, (origin, shape)) in a.collisions.iter().zip(&expected) {
            assert_eq!(&got.shape, shape, "{}", a.name);
            let d = (got.origin.translation.vector - origin.translation.vector).norm();
            assert!(
                d < 1e-12,
                "{}: sphere or cylinder misplaced by {d:e} m",
                a.name
            );
            // Spheres are round: only the cylinder's orientation matters.
            if matches!(shape, Shape::Cylinder { .. }) {
                assert!(
                    got.origin.rotation.angle_to(&origin.rotation) < 1e-12,
                    "{}",
                    a.name
                );
            }
        }
    }
    assert_eq!(capsules, 4);
}

#[test]
fn the_chain_is_bit_identical_from_either_file() {
    let a = Robot::mico();
    let b = Description::mico_sim()
        .chain(mico::BASE_LINK, mico::HAND_LINK)
        .unwrap();
    let (mut wa, mut wb) = (a.workspace(), b.workspace());
    let q = [4.8, 2.9, 1.0, 4.2, 1.4, 1.3];
    let (mut ta, mut tb) = ([0.0; 6], [0.0; 6]);
    a.inverse_dynamics(&q, &q, &q, &mut wa, &mut ta).unwrap();
    b.inverse_dynamics(&q, &q, &q, &mut wb, &mut tb).unwrap();
    assert_eq!(ta, tb);
    assert_eq!(
        a.forward(&q, &mut wa).unwrap(),
        b.forward(&q, &mut wb).unwrap()
    );
}
