//! The tactile grasp controller of Baghbahari & Behal, "Grasping Using Tactile Sensing and Deep
//! Calibration": the hand wrench estimated from joint torque sensors drives first-order velocity
//! laws that approach an object, hold a contact force, align the hand, and close the fingers,
//! with no vision and no scripted sequence of moves.
//!
//! One control tick (`docs/CONTROLLER.md`):
//! sensors (q, qd, tau_s) -> [`TactileEstimator`] (bias model -> tau_int -> wrench -> hand frame
//! -> low-pass -> threshold) -> [`TactileLaws`] (vdot + b v = u per hand axis) and the closing
//! rule -> [`JointVelocityMapper`] (damped inverse, speed caps, singularity slow-down, joint
//! limits) -> [`Command`]. [`TactileController`] runs them all and tracks the [`GraspStatus`].
//!
//! Conventions: SI units; wrenches `[f; tau]` and twists `[v; omega]` about the hand origin; the
//! sensed wrench is the reaction of the environment on the hand (pushing along hand +z gives
//! f_z < 0). The controller never depends on the simulation: the same code runs on logged data
//! from a real arm.
//!
//! ```
//! use tg_calibration::NoBias;
//! use tg_controller::{Command, ControllerParams, SensorSample, TactileController};
//! use tg_kinematics::Robot;
//!
//! let mut ctrl = TactileController::new(Robot::mico(), NoBias::new(vec![0.02; 6]), ControllerParams::named("table1")?, 100.0)?;
//! let mut cmd = Command::new(6);
//! let q = [4.8, 2.9, 1.0, 4.2, 1.4, 1.3];
//! for k in 0..10 {
//!     let sample = SensorSample { t: k as f64 * 0.01, q: &q, qd: &[0.0; 6], tau_s: &[0.0; 6], finger_closure: 0.0 };
//!     let state = ctrl.step(&sample, &mut cmd);
//!     assert_eq!(state.status.name(), "approaching");
//! }
//! # Ok::<(), tg_controller::ControllerError>(())
//! ```
#![warn(missing_docs, unreachable_pub)]

mod closing;
mod controller;
mod error;
mod estimator;
mod laws;
mod mapping;
mod momentum;
mod params;
mod policy;
mod snapshot;

pub use closing::{closing_rate, convergence_measure, ContactDetector};
pub use controller::{ControllerState, GraspStatus, TactileController, FINGER_CLOSURE_RANGE};
pub use error::{ControllerError, FailureReason, FaultReason};
pub use estimator::{low_pass_gain, TactileEstimator, WrenchReading, FREE_SPACE_FRACTION};
pub use laws::TactileLaws;
pub use mapping::{speed_cap_scale, JointVelocityMapper, MappingReport};
pub use momentum::MomentumObserver;
// The loop's sample and command, defined with the loop so that any plant speaks them.
pub use params::{
    limits, Bound, ClosingParams, ClosingRule, ControllerParams, DampingParams, EstimatorParams,
    LawParams, LiftParams, MotionModel, Param, ParamKind, ParamValue, Range, SafetyParams,
    ZRotationLaw, DEFAULT_OBSERVER_GAIN,
};
pub use snapshot::{MAGIC as SNAPSHOT_MAGIC, VERSION as SNAPSHOT_VERSION};
pub use tg_plant::{Command, SensorSample};
