//! Contact simulation of the Kinova Mico m1n6s200 on rapier3d, for the tactile-grasp project.
//!
//! The arm and gripper come from the same URDF the kinematics crate loads
//! ([`tg_kinematics::Description::mico`]): one multibody in reduced coordinates with a fixed
//! root, the URDF inertials set explicitly, the URDF collision primitives, no self contacts.
//! The 6 arm joints take joint-velocity commands like the real Mico, through a servo on the
//! integrated velocity reference with the URDF effort limits; the two underactuated fingers
//! take a closure target with a grip-force limit.
//!
//! The joint torque sensors are computed by recursive Newton-Euler over the rapier link states
//! plus the contact forces read back from the solver, and returned side by side: the true
//! transmitted torque, the part due to contacts, and the measured torque = true + a seeded bias
//! model ([`SensorBias`]). The true contact wrench on the hand scores every estimate in newtons.
//!
//! A scene is an object file, bundled (`crates/sim/data/objects/`, [`ObjectSpec::bundled`]) or the user's ([`ObjectSpec`]), and a seed; sets of scenes
//! for benchmarks are [`ObjectSet`]s. [`collect_free_motion`] produces the calibration data;
//! [`Sim`] is a [`tg_plant::Plant`] (its truth per period is a [`SimTruth`]), so the one control
//! loop drives it; [`run_episode`] and [`run_batch`] play episodes on that loop with any
//! [`tg_plant::Policy`], graded by an [`EpisodeGrader`] among the loop's observers that sees
//! the ground truth of every physics step ([`StepTruth`], [`Sim::step_observed`]) from outside
//! the simulation. The model, the defaults and the
//! deviations from a real Mico are documented in `docs/SIMULATION.md`.
//!
//! ```
//! use tg_sim::{JointCommand, ObjectSpec, Sim, SimConfig};
//! let can = ObjectSpec::bundled("soda_can").unwrap();
//! let mut sim = Sim::with_object(SimConfig::default(), can).unwrap();
//! sim.reset(3).unwrap();
//! let cmd = JointCommand { joint_velocity: [0.0; 6], finger: 0.0 };
//! let obs = *sim.step(&cmd).unwrap();
//! let truth = sim.ground_truth();
//! assert_eq!(obs.t, 0.001);
//! assert!(truth.contact_wrench_hand.norm() < 1e-9); // the palm starts ~30 mm from the can
//! ```
#![warn(missing_docs, unreachable_pub)]

mod bias;
mod bundled;
pub mod coverage;
mod episode;
mod error;
pub mod excitation;
pub mod grading;
mod model;
pub mod object;
pub mod scene;
mod sim;

pub use bias::SensorBias;
pub use coverage::{
    coverage_distances, joint_distance, sample_configurations, scene_configurations, scene_samples,
    GraspPhase, SceneConfiguration,
};
pub use episode::{run_batch, run_episode, run_episode_with, EpisodeReport};
pub use error::SimError;
pub use excitation::{
    collect_free_motion, collect_free_motion_streamed, collect_free_motion_until, ExcitationPlan,
    FreeMotionLog, RowSink, Waypoint,
};
pub use grading::{EpisodeGrader, EpisodeMetrics};
pub use model::{finger, DriveConfig};
pub use object::{
    read_scene_file, Approach, ApproachDirection, Backstop, Category, Friction, Limit, ObjectSet,
    ObjectShape, ObjectSpec, Placement, Range, SetEntry, StartSample,
};
pub use scene::{object_parts, StartState};
pub use sim::{
    ContactFlags, GroundTruth, JointCommand, Observation, Scene, Sim, SimConfig, SimTruth,
    StepTruth, PHYSICS_DT,
};
