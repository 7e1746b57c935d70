//! The simulation: [`Sim`] owns one rapier world with the arm, the gripper, the table and the
//! object, advances it one control period per [`Sim::step`], and samples the joint torque
//! sensors. Each physics step's ground truth ([`StepTruth`]) goes to an observer
//! ([`Sim::step_observed`]); what the truth means for the episode (grading) is not the
//! simulation's business.

use nalgebra::{Isometry3, Vector3};
use rapier3d::prelude::{MultibodyJointHandle, PhysicsWorld, RigidBodyHandle};
use tg_kinematics::{Description, Robot, Workspace};

use crate::bias::BiasState;
use crate::error::SimError;
use crate::model::{RobotHandles, RobotLayout};
use crate::object::{ObjectSpec, StartSample};
use crate::scene::{solve_start, start_contacts, StartState};

mod config;
mod plant;
mod sensing;
mod signals;
mod world;

pub use config::{Scene, SimConfig, PHYSICS_DT};
pub use plant::SimTruth;
use sensing::SensorScratch;
use signals::StepState;
pub use signals::{ContactFlags, GroundTruth, JointCommand, Observation, StepTruth};
use world::World;

#[cfg(test)]
mod patch_check;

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
    /// The plant's truth of the last period applied through the loop (`plant.rs`).
    tick_truth: SimTruth,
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
            tick_truth: SimTruth::with_capacity(substeps),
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
                check_start_in_limits(&self.robot, start)?;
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
        self.tick_truth.steps_cleared(self.truth);
        Ok(&self.obs)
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

/// The widest start a continuous joint may be given, rad: every angle has a representative
/// within one turn each way, and far beyond it the simulation loses the angle's precision.
const CONTINUOUS_START_LIMIT: f64 = 2.0 * std::f64::consts::PI;

/// A free-space start inside each joint's limits (a continuous joint within one turn each way):
/// outside them the joint-limit constraint fires at the first step and the torque sensors read
/// the constraint's impulse (-1703 N m for a start 1 rad past a limit), or NaN for 1e308.
fn check_start_in_limits(robot: &Robot, start: &[f64; 6]) -> Result<(), SimError> {
    for (j, q) in robot.joints().iter().zip(start) {
        let (lower, upper) = (
            j.limits.lower.max(-CONTINUOUS_START_LIMIT),
            j.limits.upper.min(CONTINUOUS_START_LIMIT),
        );
        if !(lower..=upper).contains(q) {
            return Err(SimError::InvalidConfig {
                setting: "start",
                message: format!(
                    "joint '{}' starts at {q} rad, outside its range [{lower}, {upper}] rad",
                    j.name
                ),
            });
        }
    }
    Ok(())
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

#[cfg(test)]
mod start_tests {
    use super::*;

    /// A free-space start outside a joint's range (1e308 gave NaN torques, a start past a limit
    /// -1703 N m) is refused by the constructor, naming the joint and its range.
    #[test]
    fn a_free_space_start_outside_the_joint_ranges_is_refused() {
        let good = [4.8, 2.9, 1.0, 4.2, 1.4, 1.3];
        assert!(Sim::new(SimConfig::default(), Scene::FreeSpace { start: good }).is_ok());
        for (joint, value) in [(0, 1e308), (1, 0.0), (2, 7.0), (5, -7.0)] {
            let mut start = good;
            start[joint] = value;
            let Err(e) = Sim::new(SimConfig::default(), Scene::FreeSpace { start }) else {
                panic!(
                    "a start of {value} rad for joint {} was accepted",
                    joint + 1
                )
            };
            let text = e.to_string();
            assert!(
                text.contains(&format!("joint_{}' starts at {value} rad", joint + 1))
                    && text.contains("outside its range"),
                "{text}"
            );
        }
    }
}
