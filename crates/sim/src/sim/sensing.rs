//! Sampling the sensors: the contact forces read back from the solver, the joint torques by
//! recursive Newton-Euler over the link states, their average over the control period with the
//! bias model, and each physics step's ground truth.

use nalgebra::{Isometry3, Matrix3, Vector3, Vector6};
use rapier3d::prelude::NEW_CONTACT_BIT;
use rapier3d::utils::OrthonormalBasis;

use super::signals::{ContactFlags, GroundTruth, StepTruth};
use super::{Sim, PHYSICS_DT};
use crate::model::{finger, from_pose, from_vec3, Role};
use crate::scene::{TAG_BACKSTOP, TAG_OBJECT, TAG_TABLE};

/// Scratch of the sensor, sized once.
#[derive(Clone, Debug)]
pub(super) struct SensorScratch {
    pub(super) prev_lin: Vec<Vector3<f64>>,
    pub(super) prev_ang: Vec<Vector3<f64>>,
    pub(super) ext_force: Vec<Vector3<f64>>,
    pub(super) ext_moment: Vec<Vector3<f64>>,
    pub(super) rigid_force: Vec<Vector3<f64>>,
    pub(super) rigid_moment: Vec<Vector3<f64>>,
    pub(super) tau_rigid: Vec<f64>,
    pub(super) tau_ext: Vec<f64>,
}

impl Sim {
    /// The ground truth of the physics step just taken (of the start state after a reset).
    pub(super) fn read_step_truth(&self) -> StepTruth {
        let s = &self.step_state;
        StepTruth {
            time: self.t,
            object_pose: self
                .world
                .object
                .map(|h| from_pose(self.world.physics.bodies[h].position())),
            hand_pose: self.hand_pose(),
            contacts: s.contacts,
            finger_force: s.finger_force,
            hand_force: s.hand_force.norm(),
            penetration: s.penetration,
        }
    }

    /// Sums the contact forces per robot body (force and moment about the world origin), the
    /// hand wrench, penetration and contact flags, from the solver manifolds of this step.
    pub(super) fn read_contacts(&mut self) {
        let n = self.layout.bodies.len();
        let sc = &mut self.scratch;
        for i in 0..n {
            sc.ext_force[i] = Vector3::zeros();
            sc.ext_moment[i] = Vector3::zeros();
        }
        let mut flags = ContactFlags::default();
        let mut finger_force = [0.0; 2];
        let mut penetration: f64 = 0.0;
        let mut object_force = Vector3::zeros();
        let mut points = 0;
        let inv_dt = 1.0 / PHYSICS_DT;
        let physics = &self.world.physics;
        let role_of = |tag: u128| -> Option<Role> {
            if (1..=n as u128).contains(&tag) {
                Some(self.layout.bodies[tag as usize - 1].role)
            } else {
                None
            }
        };
        for pair in physics.narrow_phase.contact_pairs() {
            let (Some(c1), Some(c2)) = (
                physics.colliders.get(pair.collider1),
                physics.colliders.get(pair.collider2),
            ) else {
                continue;
            };
            let (tag1, tag2) = (c1.user_data, c2.user_data);
            let mut touching = false;
            let mut normal_total = 0.0;
            for m in pair.solver_manifolds() {
                let dir1 = -m.data.normal;
                let t1 = dir1.orthonormal_vector();
                let t2 = dir1.cross(t1);
                // Only the points handed to the solver carry this step's impulses: the
                // others (manifold reduction keeps at most 4 of a cylinder's 5) keep values
                // copied from the previous step's matched point, and summing them overcounts.
                for sc_contact in &m.data.solver_contacts {
                    let id = (sc_contact.contact_id[0] & !NEW_CONTACT_BIT) as usize;
                    let Some(pt) = m.points.get(id) else { continue };
                    let d = &pt.data;
                    if pt.dist < 0.0 {
                        penetration = penetration.max(-pt.dist as f64);
                    }
                    if d.impulse <= 0.0 {
                        continue;
                    }
                    touching = true;
                    points += 1;
                    normal_total += d.impulse as f64 * inv_dt;
                    let f1 = from_vec3(
                        dir1 * d.impulse + t1 * d.tangent_impulse[0] + t2 * d.tangent_impulse[1],
                    ) * inv_dt;
                    let p1 = from_vec3(c1.position().transform_point(pt.local_p1));
                    let p2 = from_vec3(c2.position().transform_point(pt.local_p2));
                    for (tag, f, p) in [(tag1, f1, p1), (tag2, -f1, p2)] {
                        if tag == TAG_OBJECT {
                            object_force += f;
                        }
                        if (1..=n as u128).contains(&tag) {
                            let i = tag as usize - 1;
                            sc.ext_force[i] += f;
                            sc.ext_moment[i] += p.cross(&f);
                        }
                    }
                }
            }
            if !touching {
                continue;
            }
            for (a, b) in [(tag1, tag2), (tag2, tag1)] {
                match (role_of(a), b) {
                    (Some(role), TAG_OBJECT) => {
                        flags.robot_object = true;
                        match role {
                            Role::Finger(f) | Role::Tip(f) => {
                                flags.finger_object[f] = true;
                                finger_force[f] += normal_total;
                            }
                            Role::Arm(5) => flags.palm_object = true,
                            _ => {}
                        }
                    }
                    (Some(_), TAG_TABLE | TAG_BACKSTOP) => flags.robot_fixture = true,
                    (None, TAG_TABLE) if a == TAG_OBJECT => flags.object_table = true,
                    _ => {}
                }
            }
        }
        let mut hand_force = Vector3::zeros();
        let mut hand_moment = Vector3::zeros();
        for (i, b) in self.layout.bodies.iter().enumerate() {
            if matches!(b.role, Role::Arm(5) | Role::Finger(_) | Role::Tip(_)) {
                hand_force += sc.ext_force[i];
                hand_moment += sc.ext_moment[i];
            }
        }
        let s = &mut self.step_state;
        s.hand_force = hand_force;
        s.hand_moment = hand_moment;
        s.object_force = object_force;
        s.contact_points = points;
        s.penetration = penetration;
        s.contacts = flags;
        s.finger_force = finger_force;
    }

    /// The joint torque sensor: recursive Newton-Euler over the link states of this step
    /// (finite-difference accelerations), gravity and the contact forces.
    pub(super) fn newton_euler(&mut self) {
        let dt = PHYSICS_DT;
        let g = self.gravity;
        let bodies = &self.layout.bodies;
        let sc = &mut self.scratch;
        let physics = &self.world.physics;
        for (i, b) in bodies.iter().enumerate().skip(1) {
            let rb = &physics.bodies[self.world.robot.bodies[i]];
            let pose = from_pose(rb.position());
            let v = from_vec3(rb.linvel());
            let w = from_vec3(rb.angvel());
            let a = (v - sc.prev_lin[i]) / dt;
            let alpha = (w - sc.prev_ang[i]) / dt;
            let r = pose.rotation.to_rotation_matrix();
            let m = b.inertial.mass;
            let c = pose * nalgebra::Point3::from(b.inertial.com);
            let inertia: Matrix3<f64> = r.matrix() * b.inertial.inertia * r.matrix().transpose();
            let f = (a - g) * m;
            sc.rigid_force[i] = f;
            sc.rigid_moment[i] = c.coords.cross(&f) + inertia * alpha + w.cross(&(inertia * w));
        }
        // Tip to base: each body's subtree wrench (children come after their parents).
        for i in (1..bodies.len()).rev() {
            let pose = from_pose(physics.bodies[self.world.robot.bodies[i]].position());
            let j = bodies[i]
                .joint
                .as_ref()
                .expect("non-root bodies have joints");
            let axis = pose.rotation * j.axis;
            let anchor = pose.translation.vector;
            sc.tau_rigid[i] = axis.dot(&(sc.rigid_moment[i] - anchor.cross(&sc.rigid_force[i])));
            sc.tau_ext[i] = axis.dot(&(sc.ext_moment[i] - anchor.cross(&sc.ext_force[i])));
            if let Some(p) = bodies[i].parent.filter(|p| *p > 0) {
                let (f, n) = (sc.rigid_force[i], sc.rigid_moment[i]);
                sc.rigid_force[p] += f;
                sc.rigid_moment[p] += n;
                let (f, n) = (sc.ext_force[i], sc.ext_moment[i]);
                sc.ext_force[p] += f;
                sc.ext_moment[p] += n;
            }
        }
        let s = &mut self.step_state;
        for k in 0..6 {
            let b = self.layout.arm[k];
            s.tau_ext[k] = sc.tau_ext[b];
            s.tau_true[k] = sc.tau_rigid[b] - sc.tau_ext[b];
        }
        for f in 0..2 {
            let b = self.layout.fingers[f][0];
            s.finger_torque[f] = sc.tau_rigid[b] - sc.tau_ext[b];
        }
    }

    pub(super) fn hand_pose(&self) -> Isometry3<f64> {
        let h = self.world.robot.bodies[self.layout.hand_body];
        from_pose(self.world.physics.bodies[h].position()) * self.layout.hand_offset
    }

    pub(super) fn read_state_into_obs(&mut self) {
        let (mb, _) = self
            .world
            .physics
            .multibody_joints
            .get(self.world.first_joint)
            .expect("the arm multibody exists");
        let ids = &self.world.robot.link_ids;
        for i in 0..6 {
            if let Some(link) = mb.link(ids[self.layout.arm[i]]) {
                self.obs.q[i] = self.start.q[i] + link.joint.coords()[3] as f64;
                self.obs.qd[i] = mb.joint_velocity(link)[0] as f64;
            }
        }
        for f in 0..2 {
            if let Some(link) = mb.link(ids[self.layout.fingers[f][0]]) {
                self.obs.finger_closure[f] = link.joint.coords()[3] as f64 / finger::FULL_CLOSURE;
            }
        }
        self.obs.t = self.t;
    }

    /// Averages the accumulated step state with `weight` (1/substeps), applies the bias model.
    pub(super) fn finish_sample(&mut self, weight: f64) {
        let s = &self.step_state;
        let mut tau_true = [0.0; 6];
        let mut tau_ext = [0.0; 6];
        for i in 0..6 {
            tau_true[i] = s.tau_true[i] * weight;
            tau_ext[i] = s.tau_ext[i] * weight;
        }
        let hand = self.hand_pose();
        let force = s.hand_force * weight;
        let moment_origin = s.hand_moment * weight;
        // Shift the moment from the world origin to the hand origin.
        let moment = moment_origin - hand.translation.vector.cross(&force);
        let base = Vector6::new(force.x, force.y, force.z, moment.x, moment.y, moment.z);
        let hand_wrench = tg_kinematics::rotate6(
            &hand.rotation.to_rotation_matrix().matrix().transpose(),
            &base,
        );
        let mut bias = [0.0; 6];
        let dt = 1.0 / self.config.control_rate_hz as f64;
        self.bias_state.sample(
            &self.config.bias,
            self.t,
            dt,
            &self.obs.q,
            &self.obs.qd,
            &tau_true,
            &mut bias,
        );
        for i in 0..6 {
            self.obs.tau_measured[i] = tau_true[i] + bias[i];
        }
        self.truth = GroundTruth {
            tau_true,
            tau_ext,
            sensor_bias: bias,
            contact_wrench_hand: hand_wrench,
            contact_wrench_base: base,
            object_contact_force: s.object_force * weight,
            finger_force: s.finger_force.map(|v| v * weight),
            finger_torque: s.finger_torque.map(|v| v * weight),
            hand_pose: hand,
            object_pose: self
                .world
                .object
                .map(|h| from_pose(self.world.physics.bodies[h].position())),
            object_velocity: self
                .world
                .object
                .map(|h| from_vec3(self.world.physics.bodies[h].linvel())),
            penetration: s.penetration,
            contacts: s.contacts,
            contact_points: s.contact_points,
        };
    }
}
