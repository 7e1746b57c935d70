//! What crosses the simulation's boundary: the command in, the sensors' observation out, and
//! the ground truth a real arm does not have (per control period and per physics step).

use nalgebra::{Isometry3, Vector3, Vector6};

use crate::error::SimError;

/// One control command, held over the control period.
#[derive(Clone, Copy, Debug, PartialEq, Default)]
pub struct JointCommand {
    /// Arm joint velocities, rad/s (clamped to the URDF velocity limits).
    pub joint_velocity: [f64; 6],
    /// Target finger closure in [0, 1] of the Kinova range (0 = open, 1 = 6800 units = 80
    /// degrees on the proximal joints); both fingers get it.
    pub finger: f64,
}

impl JointCommand {
    /// The loop's [`tg_plant::Command`] as the simulation takes it.
    ///
    /// # Errors
    /// [`SimError::CommandLength`] unless it has one joint velocity per arm joint (6).
    pub fn from_command(command: &tg_plant::Command) -> Result<Self, SimError> {
        let mut cmd = JointCommand {
            finger: command.finger,
            ..JointCommand::default()
        };
        if command.joint_velocity.len() != cmd.joint_velocity.len() {
            return Err(SimError::CommandLength {
                len: command.joint_velocity.len(),
            });
        }
        cmd.joint_velocity.copy_from_slice(&command.joint_velocity);
        Ok(cmd)
    }
}

/// What the robot's own sensors report, sampled at the control rate.
#[derive(Clone, Copy, Debug, PartialEq, Default)]
pub struct Observation {
    /// Simulation time at the end of the control period, s.
    pub t: f64,
    /// Arm joint angles, rad.
    pub q: [f64; 6],
    /// Arm joint velocities, rad/s.
    pub qd: [f64; 6],
    /// Measured joint torques (true + bias model), N m, averaged over the control period.
    pub tau_measured: [f64; 6],
    /// Measured finger closure per finger (proximal joint angle / 80 degrees; 1 = 6800 Kinova
    /// units; up to 1.08 at the joint limit).
    pub finger_closure: [f64; 2],
}

/// Contacts present at the end of the control period.
#[derive(Clone, Copy, Debug, PartialEq, Default)]
pub struct ContactFlags {
    /// Finger f (either phalanx) touches the object.
    pub finger_object: [bool; 2],
    /// The palm (link 6) touches the object.
    pub palm_object: bool,
    /// Any robot link touches the object.
    pub robot_object: bool,
    /// The object touches the table.
    pub object_table: bool,
    /// Any robot link touches the table or the backstop.
    pub robot_fixture: bool,
}

/// The simulator's ground truth, for scoring estimates; averaged over the control period
/// (like the sensor) unless stated.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct GroundTruth {
    /// True transmitted joint torque tau_s (output side: what the actuator applies to its child
    /// link), N m. `tau_true = tau_rigid - tau_ext`, where tau_rigid is the part from gravity
    /// and the links' motion.
    pub tau_true: [f64; 6],
    /// The part of the transmitted torque due to contacts, sign as the estimator's tau_ext:
    /// `tau_ext = J^T F_hand` when only the hand touches (in general the sum over every contact
    /// on the arm of the torque its force produces about each joint axis). At rest in contact
    /// `tau_true = g(q) - tau_ext`.
    pub tau_ext: [f64; 6],
    /// tau_measured - tau_true: the sensor bias of this sample, N m.
    pub sensor_bias: [f64; 6],
    /// Total contact wrench on the hand (link 6 and the fingers) [f; tau], about the hand
    /// origin, in the hand frame, N and N m. This is the reaction on the hand: pushing into an
    /// object along hand +z gives f_z < 0.
    pub contact_wrench_hand: Vector6<f64>,
    /// The same wrench in the base frame.
    pub contact_wrench_base: Vector6<f64>,
    /// Total contact force on the object (from the table, the hand, the backstop), base
    /// frame, N.
    pub object_contact_force: Vector3<f64>,
    /// Normal contact force between each finger and the object, N.
    pub finger_force: [f64; 2],
    /// Torque transmitted by each proximal finger joint, N m (the grip torque).
    pub finger_torque: [f64; 2],
    /// Hand (tool) frame pose at the end of the period, base frame.
    pub hand_pose: Isometry3<f64>,
    /// Object pose (bottom centre, z up) at the end of the period, base frame.
    pub object_pose: Option<Isometry3<f64>>,
    /// Velocity of the object's centre of mass at the end of the period, base frame, m/s.
    pub object_velocity: Option<Vector3<f64>>,
    /// Deepest penetration of any contact during the period, m (>= 0).
    pub penetration: f64,
    /// Contacts at the end of the period.
    pub contacts: ContactFlags,
    /// Contact points pressing (positive normal impulse) at the last physics step.
    pub contact_points: u32,
}

impl Default for GroundTruth {
    fn default() -> Self {
        GroundTruth {
            tau_true: [0.0; 6],
            tau_ext: [0.0; 6],
            sensor_bias: [0.0; 6],
            contact_wrench_hand: Vector6::zeros(),
            contact_wrench_base: Vector6::zeros(),
            object_contact_force: Vector3::zeros(),
            finger_force: [0.0; 2],
            finger_torque: [0.0; 2],
            hand_pose: Isometry3::identity(),
            object_pose: None,
            object_velocity: None,
            penetration: 0.0,
            contacts: ContactFlags::default(),
            contact_points: 0,
        }
    }
}

/// The ground truth of one physics step (1 ms, not averaged over the control period), handed
/// to the observer of [`Sim::step_observed`](crate::Sim::step_observed) after every physics
/// step, for whoever watches the episode from outside (grading, logging). SI units; poses in
/// the base frame.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct StepTruth {
    /// Simulation time at the end of the physics step, s since the reset.
    pub time: f64,
    /// Object pose (bottom centre, z up), base frame; `None` in free space.
    pub object_pose: Option<Isometry3<f64>>,
    /// Hand (tool) frame pose, base frame.
    pub hand_pose: Isometry3<f64>,
    /// Contacts at this step.
    pub contacts: ContactFlags,
    /// Normal contact force between each finger and the object at this step, N.
    pub finger_force: [f64; 2],
    /// Norm of the total contact force on the hand (link 6 and the fingers) at this step, N.
    pub hand_force: f64,
    /// Deepest penetration of any contact at this step, m (>= 0).
    pub penetration: f64,
}

/// One physics step's contact and sensor state (before averaging).
#[derive(Clone, Copy, Debug, Default)]
pub(crate) struct StepState {
    pub(crate) tau_true: [f64; 6],
    pub(crate) tau_ext: [f64; 6],
    pub(crate) finger_torque: [f64; 2],
    pub(crate) finger_force: [f64; 2],
    /// Contact force and moment (about the world origin) on the hand bodies.
    pub(crate) hand_force: Vector3<f64>,
    pub(crate) hand_moment: Vector3<f64>,
    /// Total contact force on the object.
    pub(crate) object_force: Vector3<f64>,
    pub(crate) penetration: f64,
    pub(crate) contacts: ContactFlags,
    pub(crate) contact_points: u32,
}
