//! The plant interface and the one control loop of tactile-grasp.
//!
//! A *plant* is whatever the controller drives: the rapier simulation (`tg-sim`), a replayed log
//! ([`Replay`]), a live arm, a second physics engine. It gives a [`SensorSample`] out (t, q, q̇,
//! τ_s, finger closure: what a real arm's sensors report), takes a [`Command`] in (joint
//! velocities and a finger target, held for one control period), has a clock (its period and
//! time), and, where it knows it, a ground truth of the last period ([`Plant::Truth`]: `()` for a
//! real arm or a log).
//!
//! A *policy* turns samples into commands (the tactile controller is one; it never sees the
//! truth) and exposes its state for the record. *Observers* get each tick's record ([`Tick`]:
//! the sample acted on, the command sent, the policy's state after it, the plant's truth of the
//! period the command was held): a grader, a recorder, an in-memory trace, a Python callback;
//! any of them can end the run ([`Flow::Stop`]).
//!
//! [`ControlLoop`] is the loop: [`ControlLoop::run`] plays a plant with a policy until a
//! [`Stop`] condition, and [`ControlLoop::tick`] is its single tick for loops driven from outside
//! (a Python `step`, a Gymnasium environment), so every consumer runs the same tick code. After
//! construction a tick allocates nothing (`tests/no_alloc.rs`).
//!
//! One tick, in order:
//!
//! ```text
//!   plant.sample() ──► policy.act(sample, command) ──► plant.apply(command)   (one period)
//!                                                         │
//!   observers ◄── Tick { sample acted on, command, policy.state(), plant.truth() }
//! ```
//!
//! A toy plant (one joint that integrates its velocity command) and a policy that drives it to
//! a set point:
//!
//! ```
//! use std::convert::Infallible;
//! use tg_plant::{Command, ControlLoop, Ended, Flow, Plant, Policy, SensorSample, Stop, Tick};
//!
//! struct Joint { t: f64, q: [f64; 1] }
//! impl Plant for Joint {
//!     type Truth = ();
//!     type Error = Infallible;
//!     fn dof(&self) -> usize { 1 }
//!     fn period(&self) -> f64 { 0.01 }
//!     fn time(&self) -> f64 { self.t }
//!     fn sample(&self) -> SensorSample<'_> {
//!         SensorSample { t: self.t, q: &self.q, qd: &[0.0], tau_s: &[0.0], finger_closure: 0.0 }
//!     }
//!     fn apply(&mut self, command: &Command) -> Result<(), Infallible> {
//!         self.q[0] += command.joint_velocity[0] * 0.01;
//!         self.t += 0.01;
//!         Ok(())
//!     }
//! }
//!
//! /// Proportional control towards q = 1; its state is the last error.
//! struct ToOne { error: f64 }
//! impl Policy for ToOne {
//!     type State = f64;
//!     fn act(&mut self, sample: &SensorSample<'_>, command: &mut Command) {
//!         self.error = 1.0 - sample.q[0];
//!         command.joint_velocity[0] = 5.0 * self.error;
//!     }
//!     fn state(&self) -> &f64 { &self.error }
//!     fn done(&self) -> bool { self.error.abs() < 1e-3 }
//! }
//!
//! let mut plant = Joint { t: 0.0, q: [0.0] };
//! let mut policy = ToOne { error: 1.0 };
//! let mut errors = Vec::new();
//! let mut trace = |tick: &Tick<'_, f64, ()>| { errors.push(*tick.state); Flow::Continue };
//! let mut control = ControlLoop::for_plant(&plant);
//! let ended = control.run(&mut plant, &mut policy, &mut [&mut trace], &Stop::at(10.0)).unwrap();
//! assert_eq!(ended, Ended::PolicyDone);
//! assert!(errors.windows(2).all(|e| e[1] < e[0]));
//! assert_eq!(control.ticks() as usize, errors.len());
//! ```
#![warn(missing_docs, unreachable_pub)]

mod control_loop;
mod interface;
mod replay;
mod sample;

pub use control_loop::{ControlLoop, Ended, Stop};
pub use interface::{ExternalCommand, Flow, Observer, ObserverList, Plant, Policy, Tick};
pub use replay::{Replay, ReplayError};
pub use sample::{Command, SensorSample};
