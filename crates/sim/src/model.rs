//! The arm and gripper as rapier bodies: the URDF tree of [`Description::mico`] turned into one
//! multibody (reduced coordinates, fixed root), with the URDF inertials set explicitly and the
//! URDF collision primitives.

use nalgebra::{Isometry3, Matrix3, Point3, Translation3, UnitQuaternion, Vector3};
use rapier3d::math::{Mat3, Pose, Rot3, Vec3};
use rapier3d::prelude::{
    CoefficientCombineRule, ColliderBuilder, GenericJoint, GenericJointBuilder, Group,
    InteractionGroups, InteractionTestMode, JointAxesMask, JointAxis, MassProperties, MotorModel,
    MultibodyJointHandle, RigidBodyBuilder, RigidBodyHandle,
};
use tg_kinematics::{
    Description, Inertial, JointDescription, JointKind, LinkDescription, Robot, Shape,
};

use crate::error::SimError;

/// Collision groups: robot links, the object, fixtures (table, backstop).
pub(crate) const GROUP_ROBOT: Group = Group::GROUP_1;
pub(crate) const GROUP_OBJECT: Group = Group::GROUP_2;
pub(crate) const GROUP_FIXTURE: Group = Group::GROUP_3;

/// The robot never collides with itself (the primitives overlap at every joint).
pub(crate) fn robot_groups() -> InteractionGroups {
    InteractionGroups::new(
        GROUP_ROBOT,
        GROUP_OBJECT | GROUP_FIXTURE,
        InteractionTestMode::And,
    )
}

pub(crate) fn to_vec3(v: &Vector3<f64>) -> Vec3 {
    Vec3::new(v.x as f32, v.y as f32, v.z as f32)
}

pub(crate) fn from_vec3(v: Vec3) -> Vector3<f64> {
    Vector3::new(v.x as f64, v.y as f64, v.z as f64)
}

pub(crate) fn to_pose(iso: &Isometry3<f64>) -> Pose {
    let q = iso.rotation.quaternion();
    Pose::from_parts(
        to_vec3(&iso.translation.vector),
        Rot3::from_xyzw(q.i as f32, q.j as f32, q.k as f32, q.w as f32).normalize(),
    )
}

pub(crate) fn from_pose(p: &Pose) -> Isometry3<f64> {
    let r = p.rotation;
    Isometry3::from_parts(
        Translation3::from(from_vec3(p.translation)),
        UnitQuaternion::from_quaternion(nalgebra::Quaternion::new(
            r.w as f64, r.x as f64, r.y as f64, r.z as f64,
        )),
    )
}

pub(crate) fn to_mat3(m: &Matrix3<f64>) -> Mat3 {
    Mat3::from_cols(
        Vec3::new(m[(0, 0)] as f32, m[(1, 0)] as f32, m[(2, 0)] as f32),
        Vec3::new(m[(0, 1)] as f32, m[(1, 1)] as f32, m[(2, 1)] as f32),
        Vec3::new(m[(0, 2)] as f32, m[(1, 2)] as f32, m[(2, 2)] as f32),
    )
}

/// The rotation that maps the x axis onto `axis` (rapier revolute joints turn about their
/// frame's x axis).
fn x_to(axis: &Vector3<f64>) -> UnitQuaternion<f64> {
    UnitQuaternion::rotation_between(&Vector3::x(), axis).unwrap_or_else(|| {
        UnitQuaternion::from_axis_angle(&Vector3::z_axis(), std::f64::consts::PI)
    })
}

/// What a body is in the robot.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(crate) enum Role {
    /// The fixed base.
    Base,
    /// Moved by arm joint i (0-based).
    Arm(usize),
    /// Proximal phalanx of finger f (0 or 1).
    Finger(usize),
    /// Distal phalanx of finger f.
    Tip(usize),
}

/// The joint that moves a body.
#[derive(Clone, Debug)]
pub(crate) struct BodyJoint {
    /// Placement of the joint frame (at q = 0) in the parent body frame.
    pub(crate) origin: Isometry3<f64>,
    /// Unit axis in the joint (= child body) frame.
    pub(crate) axis: Vector3<f64>,
    pub(crate) lower: f64,
    pub(crate) upper: f64,
    pub(crate) effort: f64,
}

/// One rigid body of the robot: a URDF link plus the links fixed to it.
#[derive(Clone, Debug)]
pub(crate) struct BodySpec {
    pub(crate) name: String,
    pub(crate) role: Role,
    pub(crate) parent: Option<usize>,
    pub(crate) joint: Option<BodyJoint>,
    /// Mass properties in the body frame.
    pub(crate) inertial: Inertial,
    /// Collision shapes in the body frame.
    pub(crate) shapes: Vec<(Isometry3<f64>, Shape)>,
}

/// The robot's bodies in tree order (parents before children), computed once from the URDF.
#[derive(Clone, Debug)]
pub(crate) struct RobotLayout {
    pub(crate) bodies: Vec<BodySpec>,
    /// Body index of each arm joint's child.
    pub(crate) arm: [usize; 6],
    /// Body index of each finger's proximal and distal phalanx.
    pub(crate) fingers: [[usize; 2]; 2],
    /// Body of the hand (link 6).
    pub(crate) hand_body: usize,
    /// Hand (tool) frame in the hand body frame.
    pub(crate) hand_offset: Isometry3<f64>,
    /// Palm face along hand z, m (negative: behind the tool point).
    pub(crate) palm_offset: f64,
}

/// The [`SimError::InvalidConfig`] of a robot description the simulation cannot use.
fn bad_robot(message: String) -> SimError {
    SimError::InvalidConfig {
        setting: "robot",
        message,
    }
}

impl RobotLayout {
    /// Splits the URDF tree into rigid bodies (fixed joints merged) and names the roles.
    pub(crate) fn new(desc: &Description, robot: &Robot) -> Result<Self, SimError> {
        let base = desc.link_index(robot.base_link())?;
        let arm_names: Vec<&str> = robot.joints().iter().map(|j| j.name.as_str()).collect();
        if arm_names.len() != 6 {
            return Err(bad_robot(format!(
                "expected a 6-joint arm, got {}",
                arm_names.len()
            )));
        }
        let mut layout = RobotLayout {
            bodies: vec![BodySpec {
                name: desc.links[base].name.clone(),
                role: Role::Base,
                parent: None,
                joint: None,
                inertial: desc.links[base].inertial.unwrap_or_else(Inertial::zero),
                shapes: desc.links[base]
                    .collisions
                    .iter()
                    .map(|c| (c.origin, c.shape.clone()))
                    .collect(),
            }],
            arm: [usize::MAX; 6],
            fingers: [[usize::MAX; 2]; 2],
            hand_body: usize::MAX,
            hand_offset: Isometry3::identity(),
            palm_offset: 0.0,
        };
        layout.add_tree(desc, robot, base, &arm_names)?;
        layout.check()?;
        layout.palm_offset = layout.palm()?;
        Ok(layout)
    }

    /// Adds the links below `base`, depth first: each fixed joint merges its child into the
    /// parent's body, each moving joint starts a new body.
    fn add_tree(
        &mut self,
        desc: &Description,
        robot: &Robot,
        base: usize,
        arm_names: &[&str],
    ) -> Result<(), SimError> {
        let mut finger_count = 0;
        let mut tip_count = 0;
        // (link, body it belongs to, link frame in that body frame)
        let mut stack = vec![(base, 0usize, Isometry3::identity())];
        while let Some((link, body, in_body)) = stack.pop() {
            for j in desc.child_joints(link) {
                let child = &desc.links[j.child];
                let origin = in_body * j.origin;
                match j.kind {
                    JointKind::Fixed => {
                        let b = &mut self.bodies[body];
                        if let Some(i) = child.inertial {
                            b.inertial = b.inertial.combined(&i.transformed(&origin));
                        }
                        b.shapes.extend(
                            child
                                .collisions
                                .iter()
                                .map(|c| (origin * c.origin, c.shape.clone())),
                        );
                        if child.name == robot.tip_link() {
                            self.hand_body = body;
                            self.hand_offset = origin;
                        }
                        stack.push((j.child, body, origin));
                    }
                    JointKind::Revolute | JointKind::Continuous => {
                        let role = if let Some(i) = arm_names.iter().position(|n| *n == j.name) {
                            Role::Arm(i)
                        } else if child.name.contains("finger_tip") {
                            tip_count += 1;
                            Role::Tip(tip_count - 1)
                        } else if child.name.contains("finger") {
                            finger_count += 1;
                            Role::Finger(finger_count - 1)
                        } else {
                            return Err(bad_robot(format!(
                                "joint '{}' is neither an arm joint nor a finger joint",
                                j.name
                            )));
                        };
                        if finger_count > 2 || tip_count > 2 {
                            return Err(bad_robot("the gripper must have two fingers".into()));
                        }
                        let index = self.add_moving_body(j, child, role, body, origin);
                        stack.push((j.child, index, Isometry3::identity()));
                    }
                    JointKind::Prismatic => {
                        return Err(bad_robot(format!(
                            "prismatic joint '{}' is not supported",
                            j.name
                        )))
                    }
                }
            }
        }
        Ok(())
    }

    /// Adds the body of link `child`, moved by joint `j` from body `parent` (`origin`: the
    /// joint frame in the parent body frame), under its role; returns its index.
    fn add_moving_body(
        &mut self,
        j: &JointDescription,
        child: &LinkDescription,
        role: Role,
        parent: usize,
        origin: Isometry3<f64>,
    ) -> usize {
        let index = self.bodies.len();
        match role {
            Role::Arm(i) => self.arm[i] = index,
            Role::Finger(f) => self.fingers[f][0] = index,
            Role::Tip(f) => self.fingers[f][1] = index,
            Role::Base => {}
        }
        self.bodies.push(BodySpec {
            name: child.name.clone(),
            role,
            parent: Some(parent),
            joint: Some(BodyJoint {
                origin,
                axis: j.axis,
                lower: j.limits.lower,
                upper: j.limits.upper,
                effort: j.limits.effort,
            }),
            inertial: child.inertial.unwrap_or_else(Inertial::zero),
            shapes: child
                .collisions
                .iter()
                .map(|c| (c.origin, c.shape.clone()))
                .collect(),
        });
        index
    }

    /// Every role found and every moving body with a mass.
    fn check(&self) -> Result<(), SimError> {
        // The depth-first order of `add_tree` puts parents before children, which the
        // sensor's backward sweep relies on.
        if self.arm.contains(&usize::MAX) || self.hand_body == usize::MAX {
            return Err(bad_robot(
                "arm joints or the hand frame not found in the tree".into(),
            ));
        }
        if self.fingers.iter().flatten().any(|b| *b == usize::MAX) {
            return Err(bad_robot(
                "expected two fingers with a proximal and a distal joint each".into(),
            ));
        }
        for b in &self.bodies[1..] {
            if b.inertial.mass.is_nan() || b.inertial.mass <= 0.0 {
                return Err(bad_robot(format!("link '{}' has no mass", b.name)));
            }
        }
        Ok(())
    }

    /// The palm face along hand z: the collision box of the hand body closest to the
    /// fingertips.
    fn palm(&self) -> Result<f64, SimError> {
        let to_hand = self.hand_offset.inverse();
        let mut palm = f64::NEG_INFINITY;
        for (pose, shape) in &self.bodies[self.hand_body].shapes {
            if let Shape::Box { size } = shape {
                for c in 0..8 {
                    let s = |k: usize| if c & (1 << k) == 0 { -0.5 } else { 0.5 };
                    let p = Point3::new(s(0) * size.x, s(1) * size.y, s(2) * size.z);
                    palm = palm.max((to_hand * pose * p).z);
                }
            }
        }
        if !palm.is_finite() {
            return Err(bad_robot(
                "the hand link has no box collision shape (the palm)".into(),
            ));
        }
        Ok(palm)
    }

    /// World poses of every body for arm angles `q` and finger angles (proximal, distal) per
    /// finger.
    pub(crate) fn body_poses(
        &self,
        q: &[f64; 6],
        fingers: &[[f64; 2]; 2],
        out: &mut [Isometry3<f64>],
    ) {
        out[0] = Isometry3::identity();
        for (i, b) in self.bodies.iter().enumerate().skip(1) {
            let (j, parent) = (
                b.joint.as_ref().expect("non-root bodies have joints"),
                b.parent.unwrap_or(0),
            );
            let angle = self.angle(b.role, q, fingers);
            let rot = UnitQuaternion::from_scaled_axis(j.axis * angle);
            out[i] = out[parent] * j.origin * Isometry3::from_parts(Translation3::identity(), rot);
        }
    }

    fn angle(&self, role: Role, q: &[f64; 6], fingers: &[[f64; 2]; 2]) -> f64 {
        match role {
            Role::Base => 0.0,
            Role::Arm(i) => q[i],
            Role::Finger(f) => fingers[f][0],
            Role::Tip(f) => fingers[f][1],
        }
    }

    /// Lowest point of the moving bodies' collision shapes (world z) with the fingers open:
    /// the clearance above a table at z = 0. Used to pick start and excitation poses.
    pub(crate) fn lowest_point(&self, q: &[f64; 6]) -> f64 {
        let mut poses = vec![Isometry3::identity(); self.bodies.len()];
        self.body_poses(q, &[[0.0; 2]; 2], &mut poses);
        let mut lowest = f64::INFINITY;
        for (i, b) in self.bodies.iter().enumerate().skip(1) {
            for (pose, shape) in &b.shapes {
                let p = poses[i] * pose;
                lowest = lowest.min(shape_lowest(&p, shape));
            }
        }
        lowest
    }
}

/// Lowest world z of a primitive at pose `p`.
pub(crate) fn shape_lowest(p: &Isometry3<f64>, shape: &Shape) -> f64 {
    let axis = p.rotation * Vector3::z();
    let c = p.translation.vector;
    match shape {
        Shape::Capsule { radius, length } => c.z - (0.5 * length * axis.z).abs() - radius,
        Shape::Cylinder { radius, length } => {
            c.z - (0.5 * length * axis.z).abs() - radius * (1.0 - axis.z * axis.z).max(0.0).sqrt()
        }
        Shape::Box { size } => {
            let r = p.rotation.to_rotation_matrix();
            let m = r.matrix();
            c.z - 0.5
                * (size.x * m[(2, 0)].abs() + size.y * m[(2, 1)].abs() + size.z * m[(2, 2)].abs())
        }
        Shape::Sphere { radius } => c.z - radius,
        Shape::Mesh { .. } => f64::INFINITY,
    }
}

/// A rapier collider for a URDF primitive, and the pose of the rapier shape in the URDF shape
/// frame; `None` for meshes (not simulated).
pub(crate) fn primitive_collider(shape: &Shape) -> Option<(ColliderBuilder, Pose)> {
    match shape {
        Shape::Box { size } => Some((
            ColliderBuilder::cuboid(
                0.5 * size.x as f32,
                0.5 * size.y as f32,
                0.5 * size.z as f32,
            ),
            Pose::IDENTITY,
        )),
        // Rapier cylinders stand along y; URDF cylinders along z.
        Shape::Cylinder { radius, length } => Some((
            ColliderBuilder::cylinder(0.5 * *length as f32, *radius as f32),
            Pose::from_rotation(Rot3::from_rotation_x(std::f32::consts::FRAC_PI_2)),
        )),
        Shape::Capsule { radius, length } => Some((
            ColliderBuilder::capsule_z(0.5 * *length as f32, *radius as f32),
            Pose::IDENTITY,
        )),
        Shape::Sphere { radius } => Some((ColliderBuilder::ball(*radius as f32), Pose::IDENTITY)),
        Shape::Mesh { .. } => None,
    }
}

/// Drive settings of the arm and gripper.
#[derive(Clone, Debug, PartialEq)]
pub struct DriveConfig {
    /// Position gain of the arm joints' servo on the integrated velocity reference, N m/rad.
    pub arm_stiffness: [f64; 6],
    /// Velocity gain of the arm joints' servo, N m s/rad.
    pub arm_damping: [f64; 6],
    /// Reflected rotor inertia added to each arm joint, kg m^2 (rotor side: the torque sensor
    /// does not see it).
    pub arm_armature: [f64; 6],
    /// Gravity feed-forward, as the Mico's base controller does: the servo's set-point is
    /// offset by g(q_ref)/Kp (the model's gravity torques), so the arm holds its reference
    /// instead of sagging by g/Kp. The actuator torque is then
    /// Kp (q_ref - q) + g(q_ref) + Kd (qd_ref - qd), within the effort limit.
    pub gravity_compensation: bool,
    /// Grip-force limit, N, at [`finger::LEVER_ARM`] from the knuckle: the proximal motor's
    /// torque limit is `grip_force_limit * finger::LEVER_ARM`.
    pub grip_force_limit: f64,
    /// Position gain of the finger joints, N m/rad.
    pub finger_stiffness: f64,
    /// Velocity gain of the finger joints, N m s/rad.
    pub finger_damping: f64,
    /// Reflected inertia of the finger actuator on each finger joint, kg m^2.
    pub finger_armature: f64,
    /// Speed at which the finger reference follows the closure command, rad/s of the proximal
    /// joint (the URDF finger velocity limit).
    pub finger_speed: f64,
    /// Distal torque limit as a fraction of the proximal one.
    pub tip_torque_ratio: f64,
}

/// The simulated gripper's finger geometry: the lever arm of the grip-force limit and the
/// closure scale shared with the Kinova driver's finger units.
pub mod finger {
    /// Lever arm of the nominal grip force: from the knuckle to the middle of the distal phalanx
    /// at half closure, m.
    pub const LEVER_ARM: f64 = 0.05;

    /// Proximal joint angle at closure 1 (6800 Kinova units = 80 degrees), rad.
    pub const FULL_CLOSURE: f64 = 80.0 * std::f64::consts::PI / 180.0;

    /// Kinova finger units at closure 1.
    pub const UNITS_FULL: f64 = 6800.0;
}

impl Default for DriveConfig {
    fn default() -> Self {
        DriveConfig {
            arm_stiffness: [3000.0, 3000.0, 2000.0, 500.0, 500.0, 500.0],
            arm_damping: [80.0, 80.0, 36.0, 2.0, 5.0, 1.0],
            arm_armature: [0.0; 6],
            gravity_compensation: true,
            grip_force_limit: 10.0,
            finger_stiffness: 20.0,
            finger_damping: 0.1,
            finger_armature: 1e-4,
            finger_speed: 1.0,
            tip_torque_ratio: 0.5,
        }
    }
}

impl DriveConfig {
    pub(crate) fn validate(&self) -> Result<(), SimError> {
        let bad =
            |setting: &'static str, message: String| SimError::InvalidConfig { setting, message };
        for (name, v) in [
            ("drive.arm_stiffness", &self.arm_stiffness),
            ("drive.arm_damping", &self.arm_damping),
            ("drive.arm_armature", &self.arm_armature),
        ] {
            if v.iter().any(|x| !(x.is_finite() && *x >= 0.0)) {
                return Err(bad(name, format!("{v:?} must be finite and >= 0")));
            }
        }
        for (name, v) in [
            ("drive.grip_force_limit", self.grip_force_limit),
            ("drive.finger_stiffness", self.finger_stiffness),
            ("drive.finger_speed", self.finger_speed),
        ] {
            if !(v.is_finite() && v > 0.0) {
                return Err(bad(name, format!("{v} must be finite and > 0")));
            }
        }
        for (name, v) in [
            ("drive.finger_damping", self.finger_damping),
            ("drive.finger_armature", self.finger_armature),
            ("drive.tip_torque_ratio", self.tip_torque_ratio),
        ] {
            if !(v.is_finite() && v >= 0.0) {
                return Err(bad(name, format!("{v} must be finite and >= 0")));
            }
        }
        Ok(())
    }

    /// Proximal finger motor torque limit, N m.
    pub fn finger_torque_limit(&self) -> f64 {
        self.grip_force_limit * finger::LEVER_ARM
    }
}

/// Handles of the robot in one rapier world.
#[derive(Clone, Debug)]
pub(crate) struct RobotHandles {
    pub(crate) bodies: Vec<RigidBodyHandle>,
    /// Joint handle of each non-root body (None for the base).
    pub(crate) joints: Vec<Option<MultibodyJointHandle>>,
    /// Multibody link id of each body.
    pub(crate) link_ids: Vec<usize>,
}

/// Inserts the robot into `world` with arm angles `q0` (fingers open). Every joint's rapier
/// coordinate is zero at `q0`, so the f32 coordinates stay small during an episode; the arm
/// angle is `q0[i] + coordinate`.
pub(crate) fn insert_robot(
    world: &mut rapier3d::prelude::PhysicsWorld,
    layout: &RobotLayout,
    drive: &DriveConfig,
    q0: &[f64; 6],
    friction: impl Fn(Role) -> f64,
    user_data: impl Fn(usize) -> u128,
) -> RobotHandles {
    let n = layout.bodies.len();
    let mut poses = vec![Isometry3::identity(); n];
    layout.body_poses(q0, &[[0.0; 2]; 2], &mut poses);
    let mut bodies = Vec::with_capacity(n);
    for (i, b) in layout.bodies.iter().enumerate() {
        let builder = if b.parent.is_none() {
            RigidBodyBuilder::fixed()
        } else {
            // Mass properties from the URDF, explicitly: the colliders have zero density.
            let inertial = &b.inertial;
            RigidBodyBuilder::dynamic()
                .additional_mass_properties(MassProperties::with_inertia_matrix(
                    to_vec3(&inertial.com),
                    inertial.mass as f32,
                    to_mat3(&inertial.inertia),
                ))
                .can_sleep(false)
        };
        let h = world
            .bodies
            .insert(builder.pose(to_pose(&poses[i])).user_data(i as u128));
        for (pose, shape) in &b.shapes {
            if let Some((c, fix)) = primitive_collider(shape) {
                let c = c
                    .position(to_pose(pose) * fix)
                    .density(0.0)
                    .friction(friction(b.role) as f32)
                    .friction_combine_rule(CoefficientCombineRule::Multiply)
                    .restitution(0.0)
                    .collision_groups(robot_groups())
                    .user_data(user_data(i));
                world.colliders.insert_with_parent(c, h, &mut world.bodies);
            }
        }
        bodies.push(h);
    }
    let mut joints = vec![None; n];
    for (i, b) in layout.bodies.iter().enumerate().skip(1) {
        let joint = motor_joint(b, drive, q0);
        let parent = b.parent.expect("non-root bodies have parents");
        joints[i] = world
            .multibody_joints
            .insert(bodies[parent], bodies[i], joint, true);
    }
    let mut link_ids = vec![0; n];
    let first = joints[1].expect("the arm has joints");
    if let Some((mb, _)) = world.multibody_joints.get_mut(first) {
        mb.set_self_contacts_enabled(false);
        // Rapier adds 0.1 N m s/rad of joint damping by default; the URDF says 0.
        mb.damping_mut().fill(0.0);
    }
    for i in 1..n {
        if let Some((mb, link)) = joints[i].and_then(|h| world.multibody_joints.get_mut(h)) {
            link_ids[i] = link;
            let dof = mb.link(link).map(|l| l.assembly_id()).unwrap_or(0);
            let armature = match layout.bodies[i].role {
                Role::Arm(k) => drive.arm_armature[k],
                Role::Finger(_) | Role::Tip(_) => drive.finger_armature,
                Role::Base => 0.0,
            };
            mb.armature_mut()[dof] = armature as f32;
        }
    }
    RobotHandles {
        bodies,
        joints,
        link_ids,
    }
}

/// The revolute joint of body `b` to its parent, its coordinate zero at `q0` (fingers: at 0),
/// with the drive's PD motor and the URDF limits.
fn motor_joint(b: &BodySpec, drive: &DriveConfig, q0: &[f64; 6]) -> GenericJoint {
    let j = b.joint.as_ref().expect("non-root bodies have joints");
    let a = x_to(&j.axis);
    let start = match b.role {
        Role::Arm(k) => q0[k],
        _ => 0.0,
    };
    let frame1 = j.origin
        * Isometry3::from_parts(
            Translation3::identity(),
            UnitQuaternion::from_scaled_axis(j.axis * start) * a,
        );
    let frame2 = Isometry3::from_parts(Translation3::identity(), a);
    let (kp, kd, max_torque) = match b.role {
        Role::Arm(k) => (drive.arm_stiffness[k], drive.arm_damping[k], j.effort),
        Role::Finger(_) => (
            drive.finger_stiffness,
            drive.finger_damping,
            drive.finger_torque_limit().min(j.effort),
        ),
        Role::Tip(_) => (
            drive.finger_stiffness,
            drive.finger_damping,
            (drive.finger_torque_limit() * drive.tip_torque_ratio).min(j.effort),
        ),
        Role::Base => (0.0, 0.0, 0.0),
    };
    let mut builder = GenericJointBuilder::new(JointAxesMask::LOCKED_REVOLUTE_AXES)
        .local_frame1(to_pose(&frame1))
        .local_frame2(to_pose(&frame2))
        .contacts_enabled(false)
        .motor_model(JointAxis::AngX, MotorModel::ForceBased)
        .set_motor(JointAxis::AngX, 0.0, 0.0, kp as f32, kd as f32)
        .motor_max_force(JointAxis::AngX, max_torque as f32);
    if j.lower.is_finite() && j.upper.is_finite() {
        builder = builder.limits(
            JointAxis::AngX,
            [(j.lower - start) as f32, (j.upper - start) as f32],
        );
    }
    builder.build()
}
