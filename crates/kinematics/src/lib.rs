//! Kinematics and rigid-body dynamics of a serial arm from its URDF, for joint-torque tactile
//! sensing: forward kinematics, geometric Jacobians, gravity torques, recursive Newton-Euler,
//! the mass matrix and the velocity product C(q, qd) qd,
//! the paper's wrench estimate F = (J J^T)^-1 J tau (damped near singularities) and the inverse
//! map from a hand twist to joint velocities.
//!
//! The design follows Pinocchio's model/data split: a [`Description`] is the parsed and
//! validated URDF tree; [`Robot`] is the immutable serial-chain model extracted from it; a
//! [`Workspace`] holds every buffer the algorithms touch, so the 1 kHz loop allocates nothing.
//! Unlike Pinocchio's `Data`, a workspace is never read for results: every algorithm returns
//! what it computed (a value, a view borrowing the workspace such as [`JointFrames`], or into
//! the caller's output slice), and a workspace is stamped with its model's
//! [`fingerprint`](Robot::fingerprint), so handing it to another robot is an error
//! ([`KinematicsError::ForeignWorkspace`]), not silently accepted.
//!
//! # Conventions (see `docs/FRAMES.md`)
//! - SI units: m, rad, N, N m, s. Gravity defaults to (0, 0, -9.81) m/s^2 in the base frame.
//! - Wrenches are `[f; tau]`, twists `[v; omega]`, Jacobians 6 x n with the linear rows first,
//!   all taken at the origin of the hand (tip) frame, expressed in the base or the hand frame
//!   ([`Frame`]).
//! - `tau = J^T F` maps a wrench F acting *on* the hand to the generalised joint torques it
//!   produces; [`Robot::wrench_from_torques`] inverts that map.
//!
//! ```
//! use tg_kinematics::{Damping, Robot};
//! let robot = Robot::mico();
//! let mut ws = robot.workspace();
//! let q = [4.8, 2.9, 1.0, 4.2, 1.4, 1.3];
//! let mut g = [0.0; 6];
//! robot.gravity_torques(&q, &mut ws, &mut g).unwrap();
//! let estimate = robot.wrench_from_torques(&q, &[0.0, 0.1, 0.0, 0.0, 0.0, 0.0], &Damping::default(), &mut ws).unwrap();
//! assert!(estimate.hand.iter().all(|v| v.is_finite()));
//! ```
#![warn(missing_docs)]
#![warn(unreachable_pub)]

mod algorithms;
mod description;
mod dynamics;
mod error;
mod ik;
mod limits;
pub mod mico;
mod regressor;
mod robot;

pub use algorithms::{
    rotate6, Conditioning, Damping, Frame, WrenchEstimate, WrenchWithUncertainty,
};
pub use description::{
    urdf_pose, Collision, Description, Inertial, JointDescription, JointKind, JointLimits,
    LinkDescription, Shape, UrdfWarning,
};
pub use error::KinematicsError;
pub use ik::{IkOptions, IkReport};
pub use limits::{read_urdf_file, UrdfLimits};
pub use nalgebra;
pub use regressor::PARAMS_PER_BODY;
pub use robot::{ChainJoint, JointFrames, Robot, Workspace, STANDARD_GRAVITY};
