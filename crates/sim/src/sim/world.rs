//! The rapier world of an episode: building it at a reset, and one physics step with the arm's
//! servo and the underactuated fingers driven from the held command.

use rapier3d::prelude::{JointAxis, MultibodyJointHandle, PhysicsWorld, RigidBodyHandle};

use super::config::integration_parameters;
use super::signals::JointCommand;
use super::{Scene, Sim, PHYSICS_DT};
use crate::model::{finger, from_vec3, insert_robot, RobotHandles, Role};
use crate::scene::{insert_object, insert_table};

/// The rapier world of one episode, rebuilt by every reset so that episodes never share
/// solver state (bit-identical replays).
pub(super) struct World {
    pub(super) physics: PhysicsWorld,
    pub(super) robot: RobotHandles,
    pub(super) first_joint: MultibodyJointHandle,
    pub(super) object: Option<RigidBodyHandle>,
}

impl Sim {
    pub(super) fn build_world(&mut self) {
        let mut physics = PhysicsWorld::new();
        physics.gravity = crate::model::to_vec3(&self.gravity);
        physics.integration_parameters = integration_parameters(&self.config);
        let spec = match &self.scene {
            Scene::Object(spec) => Some(spec.as_ref()),
            Scene::FreeSpace { .. } => None,
        };
        let table_mu = spec.map(|s| s.friction.table).unwrap_or(0.5);
        insert_table(&mut physics, table_mu);
        let friction = |role: Role| match (spec, role) {
            (Some(s), Role::Finger(_) | Role::Tip(_)) => s.friction.fingers,
            (Some(s), Role::Arm(5)) => s.friction.palm,
            _ => 0.5,
        };
        let robot = insert_robot(
            &mut physics,
            &self.layout,
            &self.config.drive,
            &self.start.q,
            friction,
            |i| i as u128 + 1,
        );
        let object = match (spec, &self.start.object_pose) {
            (Some(s), Some(pose)) => Some(insert_object(&mut physics, s, pose)),
            _ => None,
        };
        let first_joint = robot.joints[1].expect("the arm has joints");
        self.world = World {
            physics,
            robot,
            first_joint,
            object,
        };
    }

    pub(super) fn physics_step(&mut self, cmd: &JointCommand) {
        let dt = PHYSICS_DT;
        let drive = &self.config.drive;
        // Integrated velocity reference: the arm's servo tracks q_ref = q0 + integral of qd_cmd.
        let mut qd_ref = [0.0; 6];
        for i in 0..6 {
            let (lo, hi, vmax) = self.limits[i];
            let v = cmd.joint_velocity[i].clamp(-vmax, vmax);
            let next = (self.q_ref[i] + v * dt).clamp(lo, hi);
            qd_ref[i] = (next - self.q_ref[i]) / dt;
            self.q_ref[i] = next;
        }
        let finger_upper = self.layout.bodies[self.layout.fingers[0][0]]
            .joint
            .as_ref()
            .map(|j| j.upper)
            .unwrap_or(finger::FULL_CLOSURE);
        let finger_target = (cmd.finger * finger::FULL_CLOSURE).clamp(0.0, finger_upper);
        let max_move = drive.finger_speed * dt;
        let finger_next =
            self.finger_ref + (finger_target - self.finger_ref).clamp(-max_move, max_move);
        let finger_vel = (finger_next - self.finger_ref) / dt;
        self.finger_ref = finger_next;

        // Gravity compensation, as the Mico's base controller does: the servo's set-point is
        // offset by g(q_ref)/Kp so that the PD holds the arm on its reference instead of
        // sagging by g/Kp (and dropping for the first milliseconds after a reset).
        let mut hold = [0.0; 6];
        if drive.gravity_compensation
            && self
                .robot
                .gravity_torques(&self.q_ref, &mut self.ws, &mut hold)
                .is_err()
        {
            hold = [0.0; 6];
        }
        let world = &mut self.world;
        let layout = &self.layout;
        let handles = &world.robot;
        {
            let (mb, _) = world
                .physics
                .multibody_joints
                .get_mut(world.first_joint)
                .expect("the arm multibody exists");
            for i in 0..6 {
                let b = layout.arm[i];
                if let Some(link) = mb.link_mut(handles.link_ids[b]) {
                    link.joint.data.set_motor(
                        JointAxis::AngX,
                        (self.q_ref[i] - self.start.q[i] + hold[i] / drive.arm_stiffness[i]) as f32,
                        qd_ref[i] as f32,
                        drive.arm_stiffness[i] as f32,
                        drive.arm_damping[i] as f32,
                    );
                }
            }
            for f in 0..2 {
                let [prox, tip] = layout.fingers[f];
                let q_prox = mb
                    .link(handles.link_ids[prox])
                    .map(|l| l.joint.coords()[3] as f64)
                    .unwrap_or(0.0);
                // Underactuated finger: the actuator travel the proximal phalanx cannot take
                // (blocked by the object) goes into the distal one.
                let tip_upper = layout.bodies[tip]
                    .joint
                    .as_ref()
                    .map(|j| j.upper)
                    .unwrap_or(2.0);
                let tip_target = (self.finger_ref - q_prox).clamp(0.0, tip_upper);
                if let Some(link) = mb.link_mut(handles.link_ids[prox]) {
                    link.joint.data.set_motor(
                        JointAxis::AngX,
                        self.finger_ref as f32,
                        finger_vel as f32,
                        drive.finger_stiffness as f32,
                        drive.finger_damping as f32,
                    );
                }
                if let Some(link) = mb.link_mut(handles.link_ids[tip]) {
                    link.joint.data.set_motor(
                        JointAxis::AngX,
                        tip_target as f32,
                        0.0,
                        drive.finger_stiffness as f32,
                        drive.finger_damping as f32,
                    );
                }
            }
        }
        for (i, h) in handles.bodies.iter().enumerate() {
            let rb = &world.physics.bodies[*h];
            self.scratch.prev_lin[i] = from_vec3(rb.linvel());
            self.scratch.prev_ang[i] = from_vec3(rb.angvel());
        }
        world.physics.step();
        self.t += dt;
        self.steps += 1;
        self.read_contacts();
        self.newton_euler();
    }
}
