//! Scene geometry: the table, the object and its fixtures, and the start configuration of the
//! arm found by inverse kinematics so that the open hand faces the object.

use nalgebra::{Isometry3, Matrix3, Rotation3, Translation3, UnitQuaternion, Vector3};
use rapier3d::prelude::{
    CoefficientCombineRule, ColliderBuilder, InteractionGroups, InteractionTestMode,
    MassProperties, PhysicsWorld, RigidBodyBuilder, RigidBodyHandle,
};
use tg_kinematics::{Damping, IkOptions, JointKind, Robot, Workspace};

use crate::error::SimError;
use crate::model::{
    primitive_collider, to_mat3, to_pose, to_vec3, RobotLayout, GROUP_FIXTURE, GROUP_OBJECT,
    GROUP_ROBOT,
};
use crate::object::{ApproachDirection, ObjectShape, ObjectSpec, StartSample};

/// Collider user-data tags of the non-robot colliders (robot colliders carry body index + 1).
pub(crate) const TAG_OBJECT: u128 = 1000;
pub(crate) const TAG_TABLE: u128 = 1001;
pub(crate) const TAG_BACKSTOP: u128 = 1002;

/// The table top is the plane z = 0 of the base frame: the Mico's base stands on the table.
pub const TABLE_TOP: f64 = 0.0;

/// Smallest clearance between the arm and the table accepted for a start or excitation pose, m.
pub const MIN_CLEARANCE: f64 = 0.005;

/// Overlap between two bodies accepted at a reset, m: the table carries the base and the
/// object touching it (distance 0 up to f32 rounding), and a backstop may touch its object.
/// Anything deeper is a scene that starts inside a body.
pub const START_PENETRATION_TOLERANCE: f64 = 1e-3;

/// Every pair of colliders that can collide (robot vs object and fixtures, object vs fixtures)
/// and overlap by more than [`START_PENETRATION_TOLERANCE`] in the world as built, before the
/// first step, as `"a / b (depth mm)"`, deepest first.
pub(crate) fn start_contacts(physics: &PhysicsWorld, layout: &RobotLayout) -> Vec<String> {
    let name = |tag: u128| -> String {
        match tag {
            TAG_OBJECT => "object".into(),
            TAG_TABLE => "table".into(),
            TAG_BACKSTOP => "backstop".into(),
            i => layout
                .bodies
                .get((i as usize).wrapping_sub(1))
                .map_or_else(|| format!("robot body {i}"), |b| b.name.clone()),
        }
    };
    let is_robot = |tag: u128| tag < TAG_OBJECT;
    let colliders: Vec<_> = physics
        .colliders
        .iter()
        .map(|(_, c)| {
            // The world pose from the parent, which the builder placed: a collider's own
            // position is only synchronised by the first step.
            let pose = match (c.parent(), c.position_wrt_parent()) {
                (Some(h), Some(rel)) => physics
                    .bodies
                    .get(h)
                    .map_or(*c.position(), |b| *b.position() * *rel),
                _ => *c.position(),
            };
            (c.user_data, pose, c)
        })
        .collect();
    let mut found: Vec<(f64, String)> = Vec::new();
    for (i, (tag_a, pose_a, a)) in colliders.iter().enumerate() {
        for (tag_b, pose_b, b) in &colliders[i + 1..] {
            let fixtures = !is_robot(*tag_a)
                && !is_robot(*tag_b)
                && *tag_a != TAG_OBJECT
                && *tag_b != TAG_OBJECT;
            if (is_robot(*tag_a) && is_robot(*tag_b)) || fixtures {
                continue;
            }
            if !a.collision_groups().test(b.collision_groups()) {
                continue;
            }
            if let Ok(Some(c)) =
                rapier3d::parry::query::contact(pose_a, a.shape(), pose_b, b.shape(), 0.0)
            {
                let depth = -f64::from(c.dist);
                if depth > START_PENETRATION_TOLERANCE {
                    found.push((
                        depth,
                        format!(
                            "{} / {} ({:.1} mm)",
                            name(*tag_a),
                            name(*tag_b),
                            depth * 1e3
                        ),
                    ));
                }
            }
        }
    }
    found.sort_by(|x, y| y.0.total_cmp(&x.0));
    found.into_iter().map(|(_, s)| s).collect()
}

/// The start of an episode: the drawn offsets, the arm configuration and the object's pose.
#[derive(Clone, Debug, PartialEq)]
pub struct StartState {
    /// The drawn start offsets (zero for a free-space scene).
    pub sample: StartSample,
    /// Arm joint angles at the start, rad.
    pub q: [f64; 6],
    /// The hand (tool) frame at the start, base frame.
    pub hand_pose: Isometry3<f64>,
    /// The object's pose (its frame: bottom centre, z up), base frame; `None` without object.
    pub object_pose: Option<Isometry3<f64>>,
    /// Lowest point of the arm above the table at the start, m.
    pub clearance: f64,
    /// Condition-number estimate of the Jacobian at the start.
    pub condition: f64,
}

/// The hand pose that faces the object as drawn, and the object's pose.
pub(crate) fn start_poses(
    spec: &ObjectSpec,
    s: &StartSample,
    palm_offset: f64,
    hand_y_up: bool,
) -> (Isometry3<f64>, Isometry3<f64>) {
    let p = &spec.placement;
    let object_yaw = p.heading + s.yaw;
    let object_pose = Isometry3::from_parts(
        Translation3::new(p.x, p.y, TABLE_TOP),
        UnitQuaternion::from_axis_angle(&Vector3::z_axis(), object_yaw),
    );
    let heading = p.heading + s.approach_yaw;
    let ahead = Vector3::new(heading.cos(), heading.sin(), 0.0);
    match spec.approach.direction {
        ApproachDirection::Horizontal => {
            let z = ahead;
            let y = if hand_y_up {
                Vector3::z()
            } else {
                -Vector3::z()
            };
            let x = y.cross(&z);
            let rot = Rotation3::from_matrix_unchecked(Matrix3::from_columns(&[x, y, z]));
            // Support distance of the object along the approach direction, seen from the hand.
            let depth = support_depth(&spec.shape, object_yaw - heading);
            let height = spec
                .approach
                .height
                .unwrap_or_else(|| default_height(&spec.shape));
            let axis_point = Vector3::new(p.x, p.y, TABLE_TOP + height);
            let local = Vector3::new(s.lateral, s.vertical, palm_offset + s.gap + depth);
            let hand = Isometry3::from_parts(
                Translation3::from(axis_point - rot * local),
                UnitQuaternion::from_rotation_matrix(&rot),
            );
            (hand, object_pose)
        }
        ApproachDirection::Above => {
            let z = -Vector3::z();
            let y = ahead;
            let x = y.cross(&z);
            let rot = Rotation3::from_matrix_unchecked(Matrix3::from_columns(&[x, y, z]));
            let top = TABLE_TOP + spec.shape.height();
            let local = Vector3::new(s.lateral, s.vertical, palm_offset + s.gap);
            let top_point = Vector3::new(p.x, p.y, top);
            let hand = Isometry3::from_parts(
                Translation3::from(top_point - rot * local),
                UnitQuaternion::from_rotation_matrix(&rot),
            );
            (hand, object_pose)
        }
    }
}

/// Default height of the hand axis above the table for a horizontal approach: the middle of
/// the part of the object the fingers can wrap (the body of a bottle).
fn default_height(shape: &ObjectShape) -> f64 {
    match shape {
        ObjectShape::Cylinder { height, .. } => 0.5 * height,
        ObjectShape::Box { size } => 0.5 * size[2],
        ObjectShape::Sphere { radius } => *radius,
        ObjectShape::Bottle {
            height,
            neck_height,
            ..
        } => 0.5 * (height - neck_height),
    }
}

/// Distance from the object's vertical axis to its surface, toward the hand, for an object
/// turned by `relative_yaw` relative to the approach direction.
fn support_depth(shape: &ObjectShape, relative_yaw: f64) -> f64 {
    match shape {
        ObjectShape::Box { size } => {
            0.5 * (size[0] * relative_yaw.cos().abs() + size[1] * relative_yaw.sin().abs())
        }
        other => other.depth(),
    }
}

/// Preferred IK seeds: the configurations the default placement converges to (elbow up,
/// wrist clear of the table), horizontal and from above; then a fixed pseudo-random list.
const PREFERRED_SEEDS: [[f64; 6]; 2] = [
    [1.415, 1.564, 4.263, 0.859, 1.818, 2.134],
    [1.415, 1.564, 4.263, 0.859, 1.818, -1.008],
];

fn seeds(robot: &Robot) -> Vec<[f64; 6]> {
    let mut out: Vec<[f64; 6]> = PREFERRED_SEEDS.to_vec();
    // A fixed LCG, so that the seed list (and with it every start) never changes.
    let mut state: u64 = 0x9e37_79b9_7f4a_7c15;
    let mut next = || {
        state = state
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        (state >> 11) as f64 / (1u64 << 53) as f64
    };
    for _ in 0..40 {
        let mut s = [0.0; 6];
        for (i, j) in robot.joints().iter().enumerate() {
            let (lo, hi) = if j.limits.lower.is_finite() {
                (j.limits.lower, j.limits.upper)
            } else {
                (-std::f64::consts::PI, std::f64::consts::PI)
            };
            s[i] = lo + (hi - lo) * next();
        }
        out.push(s);
    }
    out
}

/// Wraps continuous joints to within pi of `reference`, so that the same pose always has the
/// same joint angles (the calibration learns the bias as a function of q).
pub(crate) fn wrap_continuous(robot: &Robot, q: &mut [f64; 6], reference: &[f64; 6]) {
    let two_pi = 2.0 * std::f64::consts::PI;
    for (i, j) in robot.joints().iter().enumerate() {
        if j.kind == JointKind::Continuous {
            q[i] = reference[i] + (q[i] - reference[i] + std::f64::consts::PI).rem_euclid(two_pi)
                - std::f64::consts::PI;
        }
    }
}

/// Finds the start configuration: IK from the preferred seeds first (the first solution clear
/// of the table with a well-conditioned Jacobian wins), else the best-conditioned of all.
pub(crate) fn solve_start(
    spec: &ObjectSpec,
    sample: &StartSample,
    layout: &RobotLayout,
    robot: &Robot,
    ws: &mut Workspace,
) -> Result<StartState, SimError> {
    let options = IkOptions {
        max_iterations: 300,
        position_tolerance: 1e-7,
        rotation_tolerance: 1e-7,
        ..IkOptions::default()
    };
    let mut best: Option<StartState> = None;
    let mut last_error = String::from("no seed converged");
    for seed in seeds(robot) {
        for hand_y_up in [true, false] {
            let (target, object_pose) = start_poses(spec, sample, layout.palm_offset, hand_y_up);
            let mut q = [0.0; 6];
            match robot.inverse_kinematics(&target, &seed, &options, ws, &mut q) {
                Ok(_) => {}
                Err(e) => {
                    last_error = e.to_string();
                    continue;
                }
            }
            wrap_continuous(robot, &mut q, &PREFERRED_SEEDS[0]);
            let clearance = layout.lowest_point(&q) - TABLE_TOP;
            if clearance < MIN_CLEARANCE {
                last_error = format!("the arm would be {:.1} mm into the table", -clearance * 1e3);
                continue;
            }
            let est = robot.wrench_from_torques(&q, &[0.0; 6], &Damping::default(), ws)?;
            let condition = est.conditioning.condition_estimate;
            let candidate = StartState {
                sample: *sample,
                q,
                hand_pose: target,
                object_pose: Some(object_pose),
                clearance,
                condition,
            };
            let preferred = PREFERRED_SEEDS.contains(&seed);
            if preferred && condition < 20.0 {
                return Ok(candidate);
            }
            if best.as_ref().is_none_or(|b| condition < b.condition) {
                best = Some(candidate);
            }
        }
    }
    best.ok_or_else(|| SimError::Unreachable {
        scene: spec.name.clone(),
        message: last_error,
    })
}

/// Inserts the table: a fixed box whose top is the plane z = 0, around the base.
pub(crate) fn insert_table(world: &mut PhysicsWorld, friction: f64) {
    let h = world.bodies.insert(RigidBodyBuilder::fixed());
    let c = ColliderBuilder::cuboid(0.8, 0.8, 0.025)
        .translation(to_vec3(&Vector3::new(0.3, 0.0, TABLE_TOP - 0.025)))
        .friction(friction as f32)
        .friction_combine_rule(CoefficientCombineRule::Multiply)
        .restitution(0.0)
        .collision_groups(InteractionGroups::new(
            GROUP_FIXTURE,
            GROUP_ROBOT | GROUP_OBJECT,
            InteractionTestMode::And,
        ))
        .user_data(TAG_TABLE);
    world.colliders.insert_with_parent(c, h, &mut world.bodies);
}

/// Inserts the object (dynamic, its frame at the bottom centre) and its backstop wall.
pub(crate) fn insert_object(
    world: &mut PhysicsWorld,
    spec: &ObjectSpec,
    pose: &Isometry3<f64>,
) -> RigidBodyHandle {
    let (com, inertia) = object_inertia(&spec.shape, spec.mass);
    let h = world.bodies.insert(
        RigidBodyBuilder::dynamic()
            .pose(to_pose(pose))
            .additional_mass_properties(MassProperties::with_inertia_matrix(
                to_vec3(&com),
                spec.mass as f32,
                to_mat3(&inertia),
            ))
            .can_sleep(false),
    );
    let groups = InteractionGroups::new(
        GROUP_OBJECT,
        GROUP_ROBOT | GROUP_FIXTURE,
        InteractionTestMode::And,
    );
    for (offset, shape) in object_parts(&spec.shape) {
        if let Some((c, fix)) = primitive_collider(&shape) {
            let c = c
                .position(to_pose(&offset) * fix)
                .density(0.0)
                .friction(1.0)
                .friction_combine_rule(CoefficientCombineRule::Multiply)
                .restitution(0.0)
                .collision_groups(groups)
                .user_data(TAG_OBJECT);
            world.colliders.insert_with_parent(c, h, &mut world.bodies);
        }
    }
    if let Some(b) = &spec.backstop {
        // A wall on the far side of the object, square to the nominal approach direction.
        let heading = spec.placement.heading;
        let ahead = Vector3::new(heading.cos(), heading.sin(), 0.0);
        let depth = support_depth(&spec.shape, spec.placement.heading - heading);
        let thickness = 0.02;
        let centre = pose.translation.vector
            + ahead * (depth + b.gap + 0.5 * thickness)
            + Vector3::new(0.0, 0.0, 0.5 * b.height);
        let wall = world.bodies.insert(RigidBodyBuilder::fixed().pose(to_pose(
            &Isometry3::from_parts(
                Translation3::from(centre),
                UnitQuaternion::from_axis_angle(&Vector3::z_axis(), heading),
            ),
        )));
        let c = ColliderBuilder::cuboid(0.5 * thickness as f32, 0.15, 0.5 * b.height as f32)
            .friction(spec.friction.backstop as f32)
            .friction_combine_rule(CoefficientCombineRule::Multiply)
            .restitution(0.0)
            .collision_groups(InteractionGroups::new(
                GROUP_FIXTURE,
                GROUP_ROBOT | GROUP_OBJECT,
                InteractionTestMode::And,
            ))
            .user_data(TAG_BACKSTOP);
        world
            .colliders
            .insert_with_parent(c, wall, &mut world.bodies);
    }
    h
}

/// The primitive shapes an object is made of, each with its pose in the object's frame (bottom
/// centre, z up): what the simulation collides with, and what a viewer should draw.
pub fn object_parts(shape: &ObjectShape) -> Vec<(Isometry3<f64>, tg_kinematics::Shape)> {
    use tg_kinematics::Shape;
    let at = |z: f64| Isometry3::translation(0.0, 0.0, z);
    match shape {
        ObjectShape::Cylinder { radius, height } => vec![(
            at(0.5 * height),
            Shape::Cylinder {
                radius: *radius,
                length: *height,
            },
        )],
        ObjectShape::Box { size } => vec![(
            at(0.5 * size[2]),
            Shape::Box {
                size: Vector3::new(size[0], size[1], size[2]),
            },
        )],
        ObjectShape::Sphere { radius } => vec![(at(*radius), Shape::Sphere { radius: *radius })],
        ObjectShape::Bottle {
            radius,
            height,
            neck_radius,
            neck_height,
        } => {
            let body = height - neck_height;
            vec![
                (
                    at(0.5 * body),
                    Shape::Cylinder {
                        radius: *radius,
                        length: body,
                    },
                ),
                (
                    at(body + 0.5 * neck_height),
                    Shape::Cylinder {
                        radius: *neck_radius,
                        length: *neck_height,
                    },
                ),
            ]
        }
    }
}

/// Centre of mass and inertia about it (object frame) of a uniform-density object of `mass`.
pub(crate) fn object_inertia(shape: &ObjectShape, mass: f64) -> (Vector3<f64>, Matrix3<f64>) {
    let cylinder = |m: f64, r: f64, h: f64| {
        let ixx = m * (3.0 * r * r + h * h) / 12.0;
        Matrix3::from_diagonal(&Vector3::new(ixx, ixx, 0.5 * m * r * r))
    };
    match shape {
        ObjectShape::Cylinder { radius, height } => (
            Vector3::new(0.0, 0.0, 0.5 * height),
            cylinder(mass, *radius, *height),
        ),
        ObjectShape::Box { size } => {
            let [a, b, c] = *size;
            (
                Vector3::new(0.0, 0.0, 0.5 * c),
                Matrix3::from_diagonal(&Vector3::new(
                    mass * (b * b + c * c) / 12.0,
                    mass * (a * a + c * c) / 12.0,
                    mass * (a * a + b * b) / 12.0,
                )),
            )
        }
        ObjectShape::Sphere { radius } => (
            Vector3::new(0.0, 0.0, *radius),
            Matrix3::identity() * (0.4 * mass * radius * radius),
        ),
        ObjectShape::Bottle {
            radius,
            height,
            neck_radius,
            neck_height,
        } => {
            let body = height - neck_height;
            let v_body = radius * radius * body;
            let v_neck = neck_radius * neck_radius * neck_height;
            let m_body = mass * v_body / (v_body + v_neck);
            let m_neck = mass - m_body;
            let z_body = 0.5 * body;
            let z_neck = body + 0.5 * neck_height;
            let z = (m_body * z_body + m_neck * z_neck) / mass;
            let shift =
                |m: f64, d: f64| Matrix3::from_diagonal(&Vector3::new(m * d * d, m * d * d, 0.0));
            (
                Vector3::new(0.0, 0.0, z),
                cylinder(m_body, *radius, body)
                    + shift(m_body, z_body - z)
                    + cylinder(m_neck, *neck_radius, *neck_height)
                    + shift(m_neck, z_neck - z),
            )
        }
    }
}
