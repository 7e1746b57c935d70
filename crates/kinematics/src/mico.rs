//! The bundled Kinova Mico m1n6s200: its two URDF files (`crates/kinematics/data/mico/`, with
//! their licence notice and README) and the links of its arm chain. [`Robot::mico`] and
//! [`Description::mico`] build from them.
//!
//! [`Robot::mico`]: crate::Robot::mico
//! [`Description::mico`]: crate::Description::mico

/// The URDF (`m1n6s200.urdf`), standard URDF 1.0 that urdfdom, Pinocchio, yourdfpy and
/// urdf_parser_py load: collision capsules are written as a cylinder and two spheres.
pub const URDF: &str = include_str!("../data/mico/m1n6s200.urdf");
/// The simulation's variant of [`URDF`] (`m1n6s200.sim.urdf`): the same links, joints and
/// inertials, with urdf-rs `<capsule>` collision shapes (one rapier capsule each, where the
/// standard file needs three shapes).
pub const SIM_URDF: &str = include_str!("../data/mico/m1n6s200.sim.urdf");
/// The base link.
pub const BASE_LINK: &str = "m1n6s200_link_base";
/// The hand (tool) link: z along the fingers, toward the object.
pub const HAND_LINK: &str = "m1n6s200_end_effector";
