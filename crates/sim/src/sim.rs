//! The simulation: [`Sim`] owns one rapier world with the arm, the gripper, the table and the
//! object, advances it one control period per [`Sim::step`], and samples the joint torque
//! sensors. Each physics step's ground truth ([`StepTruth`]) goes to an observer
//! ([`Sim::step_observed`]); what the truth means for the episode (grading) is not the
//! simulation's business.

use nalgebra::{Isometry3, Matrix3, Vector3, Vector6};
use rapier3d::prelude::{
    FrictionModel, IntegrationParameters, JointAxis, MultibodyJointHandle, PhysicsWorld,
    RigidBodyHandle, SpringCoefficients, NEW_CONTACT_BIT,
};
use rapier3d::utils::OrthonormalBasis;
use tg_kinematics::{Description, Robot, Workspace};

use crate::bias::{BiasState, SensorBias};
use crate::error::SimError;
use crate::model::{
    from_pose, from_vec3, insert_robot, DriveConfig, RobotHandles, RobotLayout, Role,
    FINGER_FULL_CLOSURE,
};
use crate::object::{ObjectSpec, StartSample};
use crate::scene::{
    insert_object, insert_table, solve_start, start_contacts, StartState, TAG_BACKSTOP, TAG_OBJECT,
    TAG_TABLE,
};

#[cfg(test)]
mod patch_check;

/// Physics time step, s (1 kHz).
pub const PHYSICS_DT: f64 = 1e-3;

/// Settings of a simulation.
///
/// ```
/// let config = tg_sim::SimConfig { control_rate_hz: 100, ..Default::default() };
/// assert_eq!(config.substeps().unwrap(), 10);
/// ```
#[derive(Clone, Debug, PartialEq)]
pub struct SimConfig {
    /// Control (and sensor sampling) rate: 1000 (the paper) or 100 (the real Mico API). Physics
    /// always runs at 1 kHz; one [`Sim::step`] advances one control period.
    pub control_rate_hz: u32,
    /// Rapier solver iterations per physics step: each is a substep that rebuilds the
    /// multibody's mass matrix, the dominant cost (see `docs/perf/sim.md`).
    pub solver_iterations: usize,
    /// Projected Gauss-Seidel passes per substep: nearly free, they converge the joint motors
    /// and contacts within a substep.
    pub pgs_iterations: usize,
    /// Contact stiffness as a natural frequency, Hz (rapier's default is 30; 300 keeps the
    /// penetration well under a millimetre).
    pub contact_frequency_hz: f64,
    /// Distance below which two shapes get contact constraints before they touch, m. Rapier's
    /// default (2 cm) is sized for game scenes; here the fastest surface moves about 0.1 mm per
    /// 1 ms step, and at 2 cm every link near the can or a neighbouring link carries idle
    /// speculative contacts that cost solver rows (a third of a free-motion step).
    pub prediction_distance: f64,
    /// Arm and gripper drives.
    pub drive: DriveConfig,
    /// Torque sensor bias model.
    pub bias: SensorBias,
}

impl Default for SimConfig {
    fn default() -> Self {
        SimConfig {
            control_rate_hz: 1000,
            solver_iterations: 1,
            pgs_iterations: 4,
            contact_frequency_hz: 300.0,
            prediction_distance: 1e-3,
            drive: DriveConfig::default(),
            bias: SensorBias::default(),
        }
    }
}

impl SimConfig {
    /// Physics steps per control period.
    ///
    /// # Errors
    /// [`SimError::InvalidConfig`] unless the rate divides 1000 Hz (1000 and 100 are the two
    /// rates the project uses; any divisor of 1000 works).
    pub fn substeps(&self) -> Result<usize, SimError> {
        let r = self.control_rate_hz;
        if r == 0 || r > 1000 || 1000 % r != 0 {
            return Err(SimError::InvalidConfig {
                setting: "control_rate_hz",
                message: format!(
                    "{r} Hz does not divide the 1000 Hz physics rate (use 1000 or 100)"
                ),
            });
        }
        Ok((1000 / r) as usize)
    }

    fn validate(&self) -> Result<(), SimError> {
        self.substeps()?;
        if !(1..=16).contains(&self.solver_iterations) {
            return Err(SimError::InvalidConfig {
                setting: "solver_iterations",
                message: format!("{} must be in 1..=16", self.solver_iterations),
            });
        }
        if !(1..=16).contains(&self.pgs_iterations) {
            return Err(SimError::InvalidConfig {
                setting: "pgs_iterations",
                message: format!("{} must be in 1..=16", self.pgs_iterations),
            });
        }
        if !(self.contact_frequency_hz > 0.0 && self.contact_frequency_hz.is_finite()) {
            return Err(SimError::InvalidConfig {
                setting: "contact_frequency_hz",
                message: format!("{} must be > 0", self.contact_frequency_hz),
            });
        }
        if !(self.prediction_distance > 0.0 && self.prediction_distance <= 0.1) {
            return Err(SimError::InvalidConfig {
                setting: "prediction_distance",
                message: format!("{} m must be in (0, 0.1]", self.prediction_distance),
            });
        }
        self.drive.validate()?;
        self.bias.validate()
    }
}

/// What the scene holds besides the arm and the table.
#[derive(Clone, Debug, PartialEq)]
pub enum Scene {
    /// No object: free motion from the given arm configuration (excitation, calibration data).
    FreeSpace {
        /// Arm joint angles at reset, rad.
        start: [f64; 6],
    },
    /// An object scene from a file; the start pose is drawn from it by the reset seed.
    Object(Box<ObjectSpec>),
}

/// One control command, held over the control period.
#[derive(Clone, Copy, Debug, PartialEq, Default)]
pub struct JointCommand {
    /// Arm joint velocities, rad/s (clamped to the URDF velocity limits).
    pub joint_velocity: [f64; 6],
    /// Target finger closure in [0, 1] of the Kinova range (0 = open, 1 = 6800 units = 80
    /// degrees on the proximal joints); both fingers get it.
    pub finger: f64,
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
/// to the observer of [`Sim::step_observed`] after every physics step, for whoever watches the
/// episode from outside (grading, logging). SI units; poses in the base frame.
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

/// The rapier world of one episode, rebuilt by every reset so that episodes never share
/// solver state (bit-identical replays).
struct World {
    physics: PhysicsWorld,
    robot: RobotHandles,
    first_joint: MultibodyJointHandle,
    object: Option<RigidBodyHandle>,
}

/// Scratch of the sensor, sized once.
#[derive(Clone, Debug)]
struct SensorScratch {
    prev_lin: Vec<Vector3<f64>>,
    prev_ang: Vec<Vector3<f64>>,
    ext_force: Vec<Vector3<f64>>,
    ext_moment: Vec<Vector3<f64>>,
    rigid_force: Vec<Vector3<f64>>,
    rigid_moment: Vec<Vector3<f64>>,
    tau_rigid: Vec<f64>,
    tau_ext: Vec<f64>,
}

/// The Mico contact simulation.
///
/// ```
/// use tg_sim::{JointCommand, Scene, Sim, SimConfig};
/// let start = [1.415, 2.2, 4.3, 0.86, 1.8, 2.1];
/// let mut sim = Sim::new(SimConfig::default(), Scene::FreeSpace { start }).unwrap();
/// sim.reset(1).unwrap();
/// let cmd = JointCommand { joint_velocity: [0.1, 0.0, 0.0, 0.0, 0.0, 0.0], finger: 0.0 };
/// for _ in 0..100 {
///     sim.step(&cmd).unwrap();
/// }
/// let obs = sim.observation();
/// assert!((obs.t - 0.1).abs() < 1e-9);
/// assert!((obs.q[0] - (start[0] + 0.01)).abs() < 2e-3);
/// ```
pub struct Sim {
    config: SimConfig,
    substeps: usize,
    robot: Robot,
    ws: Workspace,
    layout: RobotLayout,
    scene: Scene,
    world: World,
    start: StartState,
    seed: u64,
    q_ref: [f64; 6],
    finger_ref: f64,
    t: f64,
    steps: u64,
    obs: Observation,
    truth: GroundTruth,
    bias_state: BiasState,
    step_truth: StepTruth,
    scratch: SensorScratch,
    step_state: StepState,
    gravity: Vector3<f64>,
    limits: [(f64, f64, f64); 6],
}

impl std::fmt::Debug for Sim {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Sim")
            .field("config", &self.config)
            .field("scene", &self.scene)
            .field("seed", &self.seed)
            .field("t", &self.t)
            .finish_non_exhaustive()
    }
}

impl Sim {
    /// Builds the simulation of `scene` and resets it with seed 0.
    ///
    /// # Errors
    /// An invalid configuration, or a scene without a reachable start pose.
    pub fn new(config: SimConfig, scene: Scene) -> Result<Self, SimError> {
        config.validate()?;
        let substeps = config.substeps()?;
        let desc = Description::mico_sim();
        let robot = Robot::mico();
        let ws = robot.workspace();
        let layout = RobotLayout::new(&desc, &robot)?;
        let n = layout.bodies.len();
        let mut limits = [(0.0, 0.0, 0.0); 6];
        for (i, j) in robot.joints().iter().enumerate() {
            limits[i] = (j.limits.lower, j.limits.upper, j.limits.velocity);
        }
        let scratch = SensorScratch {
            prev_lin: vec![Vector3::zeros(); n],
            prev_ang: vec![Vector3::zeros(); n],
            ext_force: vec![Vector3::zeros(); n],
            ext_moment: vec![Vector3::zeros(); n],
            rigid_force: vec![Vector3::zeros(); n],
            rigid_moment: vec![Vector3::zeros(); n],
            tau_rigid: vec![0.0; n],
            tau_ext: vec![0.0; n],
        };
        let bias_state = BiasState::new(&config.bias, 0);
        let mut sim = Sim {
            substeps,
            gravity: robot.gravity(),
            robot,
            ws,
            layout,
            world: World {
                physics: PhysicsWorld::new(),
                robot: RobotHandles {
                    bodies: vec![],
                    joints: vec![],
                    link_ids: vec![],
                },
                first_joint: MultibodyJointHandle::invalid(),
                object: None,
            },
            start: StartState {
                sample: zero_sample(),
                q: [0.0; 6],
                hand_pose: Isometry3::identity(),
                object_pose: None,
                clearance: 0.0,
                condition: 0.0,
            },
            scene,
            seed: 0,
            q_ref: [0.0; 6],
            finger_ref: 0.0,
            t: 0.0,
            steps: 0,
            obs: Observation::default(),
            truth: GroundTruth::default(),
            bias_state,
            step_truth: StepTruth {
                time: 0.0,
                object_pose: None,
                hand_pose: Isometry3::identity(),
                contacts: ContactFlags::default(),
                finger_force: [0.0; 2],
                hand_force: 0.0,
                penetration: 0.0,
            },
            scratch,
            step_state: StepState::default(),
            limits,
            config,
        };
        sim.reset(0)?;
        Ok(sim)
    }

    /// A simulation of an object scene.
    ///
    /// # Errors
    /// As [`Sim::new`].
    pub fn with_object(config: SimConfig, object: ObjectSpec) -> Result<Self, SimError> {
        Sim::new(config, Scene::Object(Box::new(object)))
    }

    /// Starts a new episode: draws the start pose from the scene with `seed`, places the arm
    /// by inverse kinematics (fingers open, palm facing the object), rebuilds the physics
    /// world, and seeds the sensor noise. Same scene + seed + commands = bit-identical run.
    ///
    /// # Errors
    /// [`SimError::Unreachable`] when no arm configuration reaches the drawn start pose;
    /// [`SimError::StartInContact`] when the start puts the arm inside the object, the table or
    /// the backstop, or the object inside a fixture (checked with rapier's contact query on the
    /// world as built, before the first tick). After an error, reset again before stepping.
    pub fn reset(&mut self, seed: u64) -> Result<&Observation, SimError> {
        self.start = match &self.scene {
            Scene::FreeSpace { start } => {
                check_finite("start", start)?;
                let clearance = self.layout.lowest_point(start);
                StartState {
                    sample: zero_sample(),
                    q: *start,
                    hand_pose: self.robot.forward(start, &mut self.ws)?,
                    object_pose: None,
                    clearance,
                    condition: f64::NAN,
                }
            }
            Scene::Object(spec) => {
                let sample = spec.sample_start(seed);
                solve_start(spec, &sample, &self.layout, &self.robot, &mut self.ws)?
            }
        };
        self.seed = seed;
        self.build_world();
        if let Scene::Object(spec) = &self.scene {
            let contacts = start_contacts(&self.world.physics, &self.layout);
            if !contacts.is_empty() {
                return Err(SimError::StartInContact {
                    file: spec.source.clone(),
                    scene: spec.name.clone(),
                    seed,
                    contacts: contacts.join(", "),
                });
            }
        }
        self.q_ref = self.start.q;
        self.finger_ref = 0.0;
        self.t = 0.0;
        self.steps = 0;
        self.bias_state = BiasState::new(&self.config.bias, seed);
        self.step_state = StepState::default();
        self.read_state_into_obs();
        // The sample at t = 0: the arm at rest under gravity.
        let mut g = [0.0; 6];
        self.robot
            .gravity_torques(&self.obs.q, &mut self.ws, &mut g)?;
        self.step_state.tau_true = g;
        self.finish_sample(1.0);
        self.step_truth = self.read_step_truth();
        Ok(&self.obs)
    }

    fn build_world(&mut self) {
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

    /// Advances one control period with `cmd` held, and samples the sensors.
    ///
    /// # Errors
    /// [`SimError::NonFiniteCommand`] for NaN or infinite commands (the state is unchanged).
    pub fn step(&mut self, cmd: &JointCommand) -> Result<&Observation, SimError> {
        self.step_observed(cmd, |_| {})
    }

    /// [`Sim::step`], handing the ground truth of every physics step of the control period to
    /// `observer`, in order (one call per physics step: 1 at 1 kHz control, 10 at 100 Hz). No
    /// allocation on the way.
    ///
    /// ```
    /// use tg_sim::{JointCommand, Scene, Sim, SimConfig};
    /// let config = SimConfig { control_rate_hz: 100, ..Default::default() };
    /// let start = [1.415, 2.2, 4.3, 0.86, 1.8, 2.1];
    /// let mut sim = Sim::new(config, Scene::FreeSpace { start }).unwrap();
    /// let mut times = Vec::new();
    /// sim.step_observed(&JointCommand::default(), |truth| times.push(truth.time)).unwrap();
    /// assert_eq!(times.len(), 10);
    /// assert_eq!(*times.last().unwrap(), sim.time());
    /// assert_eq!(sim.step_truth().time, sim.time());
    /// ```
    ///
    /// # Errors
    /// As [`Sim::step`]; the observer is not called then.
    pub fn step_observed(
        &mut self,
        cmd: &JointCommand,
        mut observer: impl FnMut(&StepTruth),
    ) -> Result<&Observation, SimError> {
        for (i, v) in cmd.joint_velocity.iter().enumerate() {
            if !v.is_finite() {
                return Err(SimError::NonFiniteCommand {
                    field: format!("joint_velocity[{i}]"),
                });
            }
        }
        if !cmd.finger.is_finite() {
            return Err(SimError::NonFiniteCommand {
                field: "finger".into(),
            });
        }
        let mut acc = StepState::default();
        for _ in 0..self.substeps {
            self.physics_step(cmd);
            self.step_truth = self.read_step_truth();
            observer(&self.step_truth);
            let s = &self.step_state;
            for i in 0..6 {
                acc.tau_true[i] += s.tau_true[i];
                acc.tau_ext[i] += s.tau_ext[i];
            }
            for f in 0..2 {
                acc.finger_torque[f] += s.finger_torque[f];
                acc.finger_force[f] += s.finger_force[f];
            }
            acc.hand_force += s.hand_force;
            acc.hand_moment += s.hand_moment;
            acc.object_force += s.object_force;
            acc.penetration = acc.penetration.max(s.penetration);
            acc.contacts = s.contacts;
            acc.contact_points = s.contact_points;
        }
        self.step_state = acc;
        self.read_state_into_obs();
        self.finish_sample(1.0 / self.substeps as f64);
        Ok(&self.obs)
    }

    fn physics_step(&mut self, cmd: &JointCommand) {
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
            .unwrap_or(FINGER_FULL_CLOSURE);
        let finger_target = (cmd.finger * FINGER_FULL_CLOSURE).clamp(0.0, finger_upper);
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

    /// The ground truth of the physics step just taken (of the start state after a reset).
    fn read_step_truth(&self) -> StepTruth {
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
    fn read_contacts(&mut self) {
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
    fn newton_euler(&mut self) {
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

    fn hand_pose(&self) -> Isometry3<f64> {
        let h = self.world.robot.bodies[self.layout.hand_body];
        from_pose(self.world.physics.bodies[h].position()) * self.layout.hand_offset
    }

    fn read_state_into_obs(&mut self) {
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
                self.obs.finger_closure[f] = link.joint.coords()[3] as f64 / FINGER_FULL_CLOSURE;
            }
        }
        self.obs.t = self.t;
    }

    /// Averages the accumulated step state with `weight` (1/substeps), applies the bias model.
    fn finish_sample(&mut self, weight: f64) {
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

    /// The last observation.
    pub fn observation(&self) -> &Observation {
        &self.obs
    }

    /// The ground truth of the last control period.
    pub fn ground_truth(&self) -> &GroundTruth {
        &self.truth
    }

    /// The ground truth of the last physics step (after a reset: the start state, no
    /// contacts), as [`Sim::step_observed`] handed it out: where an observer of the episode
    /// starts.
    pub fn step_truth(&self) -> &StepTruth {
        &self.step_truth
    }

    /// Simulation time, s.
    pub fn time(&self) -> f64 {
        self.t
    }

    /// Physics steps since the reset.
    pub fn physics_steps(&self) -> u64 {
        self.steps
    }

    /// The start of the current episode.
    pub fn start(&self) -> &StartState {
        &self.start
    }

    /// The seed of the current episode.
    pub fn seed(&self) -> u64 {
        self.seed
    }

    /// The settings.
    pub fn config(&self) -> &SimConfig {
        &self.config
    }

    /// The scene.
    pub fn scene(&self) -> &Scene {
        &self.scene
    }

    /// The arm's kinematic model (the same one the estimator uses).
    pub fn robot(&self) -> &Robot {
        &self.robot
    }

    /// The arm's integrated velocity reference, rad (what the servo tracks).
    pub fn joint_reference(&self) -> &[f64; 6] {
        &self.q_ref
    }

    /// Lowest point of the arm above the table for arm angles `q` (fingers open), m.
    pub fn clearance(&self, q: &[f64; 6]) -> f64 {
        self.layout.lowest_point(q)
    }

    /// Palm face position along hand z, m (negative: behind the tool point).
    pub fn palm_offset(&self) -> f64 {
        self.layout.palm_offset
    }

    /// A 64-bit hash of the full robot and object state (positions and velocities, bit
    /// patterns), for determinism checks.
    pub fn state_hash(&self) -> u64 {
        use std::hash::{Hash, Hasher};
        let mut h = std::collections::hash_map::DefaultHasher::new();
        let mut handles: Vec<RigidBodyHandle> = self.world.robot.bodies.clone();
        handles.extend(self.world.object);
        for hb in handles {
            let rb = &self.world.physics.bodies[hb];
            let p = rb.position();
            for v in [
                p.translation.x,
                p.translation.y,
                p.translation.z,
                p.rotation.x,
                p.rotation.y,
                p.rotation.z,
                p.rotation.w,
                rb.linvel().x,
                rb.linvel().y,
                rb.linvel().z,
                rb.angvel().x,
                rb.angvel().y,
                rb.angvel().z,
            ] {
                v.to_bits().hash(&mut h);
            }
        }
        for v in self.obs.tau_measured {
            v.to_bits().hash(&mut h);
        }
        h.finish()
    }
}

fn zero_sample() -> StartSample {
    StartSample {
        gap: 0.0,
        lateral: 0.0,
        vertical: 0.0,
        yaw: 0.0,
        approach_yaw: 0.0,
    }
}

fn check_finite(field: &'static str, values: &[f64; 6]) -> Result<(), SimError> {
    if values.iter().all(|v| v.is_finite()) {
        Ok(())
    } else {
        Err(SimError::InvalidConfig {
            setting: field,
            message: format!("{values:?} holds a non-finite value"),
        })
    }
}

/// The solver settings of the rapier-notes: 1 ms, Coulomb friction (per-point friction
/// read-back), no contact recycling (current points and distances), stiff contacts.
fn integration_parameters(config: &SimConfig) -> IntegrationParameters {
    let mut ip = IntegrationParameters {
        num_solver_iterations: config.solver_iterations,
        friction_model: FrictionModel::Coulomb,
        contact_recycling: false,
        ..IntegrationParameters::default()
    };
    ip.dt = PHYSICS_DT as f32;
    ip.num_internal_pgs_iterations = config.pgs_iterations;
    // `length_unit` stays 1 (metres), so the normalised distance is in metres.
    ip.normalized_prediction_distance = config.prediction_distance as f32;
    let defaults = SpringCoefficients::<f32>::contact_defaults();
    ip.contact_softness =
        SpringCoefficients::new(config.contact_frequency_hz as f32, defaults.damping_ratio);
    let static_defaults = SpringCoefficients::<f32>::contact_static_defaults();
    ip.static_contact_softness = SpringCoefficients::new(
        2.0 * config.contact_frequency_hz as f32,
        static_defaults.damping_ratio,
    );
    ip
}
