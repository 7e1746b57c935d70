//! A live arm as one more plant of the control loop ([`tg_plant::ControlLoop`]).
//!
//! A transport (a ROS node, a test driving the simulation from outside) hands each joint-state
//! message it receives to [`LiveArm::offer`], asks [`LiveArm::begin_tick`] at each control
//! period what the tick may do, and sends the command the loop applied
//! ([`LiveArm::command`]). Between them, the arm keeps the rules that make a live loop fail
//! safe, whatever the transport:
//!
//! - **The newest sample.** A message is matched to the arm's joints by name (once per distinct
//!   name list: the steady state allocates nothing), checked (finite, within the physical
//!   ranges of [`tg_calibration::limits`], every joint present, lengths that agree) and kept if
//!   its stamp is newer than the newest one. A duplicate stamp, an older stamp and a message
//!   that arrived more than the watchdog's deadline after its stamp are ignored and counted
//!   ([`Ignored`]). A bad message is a [`LiveInputError`] naming the joint and the field, and
//!   latches a fault.
//! - **The finger closure** is the mean of the finger joints' angles over the angle of a closed
//!   finger (kinova-ros publishes the fingers as joints, in rad).
//! - **The watchdog**: no fresh sample for `watchdog_periods` periods and the arm faults, with
//!   a zero command from that tick on.
//! - **The effort check**: over the first `effort_check_time` s of samples, before any motion, a
//!   joint whose effort never changes is an unfilled field, not a torque sensor: a fault whose
//!   message says where the measured torques are.
//! - **Stop and fault** are latched: zero joint velocity from then on, the finger target held
//!   (opening the hand would drop what it holds).
//! - **The command** is always finite and within the joints' velocity limits.
//! - **Timing** ([`LoopTiming`]): the tick period, its jitter, the latency from a sample's stamp
//!   to the command it caused, and the sample age, as p50 / p99 / max in constant memory.
//!
//! ```
//! use tg_live::{LiveArm, LiveConfig, TickPlan};
//! use tg_plant::Plant;
//! let names = ["j1".to_string(), "j2".to_string()];
//! let mut config = LiveConfig::new(names.to_vec(), 0.01, vec![1.0, 1.0]);
//! config.effort_check_time = 0.0;
//! let mut arm = LiveArm::new(config).expect("a valid configuration");
//! assert_eq!(arm.begin_tick(0.0), TickPlan::Zero); // waiting for a first sample
//! let accepted = arm.offer(100.0, 100.001, &["j1", "j2"], &[0.1, 0.2], &[0.0; 2], &[1.0, 2.0])?;
//! assert!(accepted.is_ok());
//! assert_eq!(arm.begin_tick(100.005), TickPlan::Act);
//! assert_eq!(arm.sample().q, &[0.1, 0.2]);
//! // A second message with the same stamp is a duplicate, counted and ignored.
//! let again = arm.offer(100.0, 100.006, &["j1", "j2"], &[0.3, 0.4], &[0.0; 2], &[1.0, 2.0])?;
//! assert_eq!(again.unwrap_err().as_str(), "duplicate");
//! assert_eq!(arm.counts().duplicate, 1);
//! // Nothing fresh for more than two periods: the watchdog latches a fault.
//! assert_eq!(arm.begin_tick(100.05), TickPlan::Zero);
//! assert!(arm.fault().unwrap().to_string().starts_with("watchdog"));
//! # Ok::<(), tg_live::LiveInputError>(())
//! ```
#![warn(missing_docs, unreachable_pub)]

mod arm;
mod error;
mod timing;

pub use arm::{Ignored, InputCounts, LiveArm, LiveConfig, Phase, TickPlan, TickTiming, MAX_NAMES};
pub use error::{LiveFault, LiveInputError};
pub use timing::{Histogram, LoopTiming, Quantiles};
