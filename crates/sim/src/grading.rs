//! Grading an episode from the simulation's ground truth: the success criteria and the
//! [`EpisodeGrader`] that turns a sequence of [`StepTruth`]s into [`EpisodeMetrics`].
//!
//! The grader is an observer of the episode, outside the physics step: the simulation only
//! exposes each physics step's truth ([`Sim::step_observed`], [`Sim::step_truth`]) and knows
//! nothing about what counts as a grasp; whoever plays the episode (`run_episode`, the
//! Python `Sim`, a test) owns a grader and feeds it.
//!
//! ```
//! use tg_sim::{EpisodeGrader, JointCommand, ObjectSpec, Sim, SimConfig};
//! let can = ObjectSpec::bundled("soda_can").unwrap();
//! let mut sim = Sim::with_object(SimConfig::default(), can).unwrap();
//! sim.reset(3).unwrap();
//! let mut grader = EpisodeGrader::begin(sim.step_truth());
//! for _ in 0..10 {
//!     sim.step_observed(&JointCommand::default(), |truth| grader.observe(truth)).unwrap();
//! }
//! let m = grader.metrics();
//! assert_eq!(m.duration, sim.time());
//! assert!(!m.success && m.time_to_first_contact.is_none());
//! ```
//!
//! [`Sim::step_observed`]: crate::Sim::step_observed
//! [`Sim::step_truth`]: crate::Sim::step_truth

use nalgebra::{Point3, Vector3};

use crate::sim::StepTruth;
use criteria::{GRIP_FORCE, GRIP_TIME, HOLD_TIME, LIFT_HEIGHT, MAX_SLIP};

/// The success criteria: the thresholds an [`crate::EpisodeGrader`] applies to the ground truth.
pub mod criteria {
    /// Height the object must rise for a lift to count, m.
    pub const LIFT_HEIGHT: f64 = 0.05;
    /// How long a lifted object must be held, s.
    pub const HOLD_TIME: f64 = 2.0;
    /// Largest slip of the object relative to the hand during the hold, m.
    pub const MAX_SLIP: f64 = 0.01;
    /// Normal force above which a finger counts as gripping, N.
    pub const GRIP_FORCE: f64 = 0.5;
    /// How long both fingers must grip for the grasp to count as formed, s.
    pub const GRIP_TIME: f64 = 0.1;
}

/// What happened in an episode. Times are seconds since the reset.
///
/// Definitions:
/// - first contact: the first physics step with any robot-object contact;
/// - grasp: both fingers press the object with at least [`GRIP_FORCE`] each, continuously for
///   [`GRIP_TIME`]; `time_to_grasp` is the start of that interval;
/// - lift-off: both fingers touch the object and the object does not touch the table;
/// - success: the object's frame rose at least [`LIFT_HEIGHT`] above its start, off the
///   table, and then stayed within [`MAX_SLIP`] of its position in the hand frame for
///   [`HOLD_TIME`], off the table the whole time.
#[derive(Clone, Copy, Debug, PartialEq, Default)]
pub struct EpisodeMetrics {
    /// Simulated time, s.
    pub duration: f64,
    /// First robot-object contact.
    pub time_to_first_contact: Option<f64>,
    /// Grasp formed (see the definitions).
    pub time_to_grasp: Option<f64>,
    /// First lift-off.
    pub time_to_liftoff: Option<f64>,
    /// Success (see the definitions).
    pub success: bool,
    /// End of the successful hold.
    pub time_of_success: Option<f64>,
    /// Largest rise of the object above its start, m.
    pub max_lift: f64,
    /// Largest total contact force on the hand, N (1 kHz samples).
    pub peak_contact_force: f64,
    /// Deepest penetration of any contact, m.
    pub max_penetration: f64,
    /// Horizontal displacement of the object on the table: at the grasp, or at the end when
    /// no grasp formed, m.
    pub object_displacement: f64,
    /// Largest horizontal displacement of the object while it touched the table, m.
    pub max_object_displacement: f64,
    /// Largest tilt of the object's z axis from the vertical, rad.
    pub max_object_tilt: f64,
    /// Slip relative to the hand during the successful hold (or the longest hold), m.
    pub hold_slip: f64,
}

/// The hold in progress: its start time, the object's position in the hand frame at its start,
/// and the largest slip so far.
#[derive(Clone, Copy, Debug)]
struct Hold {
    since: f64,
    in_hand: Vector3<f64>,
    slip: f64,
}

/// Online computation of [`EpisodeMetrics`] from the ground truth of every physics step.
///
/// Feed it every physics step's [`StepTruth`] in order (the metrics sample at 1 kHz whatever
/// the control rate): [`Sim::step_observed`](crate::Sim::step_observed) hands them out. It
/// depends on nothing but the truths, so it grades a recorded or hand-made sequence as well as
/// a live simulation. Allocation-free.
#[derive(Clone, Debug)]
pub struct EpisodeGrader {
    m: EpisodeMetrics,
    /// The object's position at the start; `None` in free space (nothing to grade).
    start: Option<Vector3<f64>>,
    /// Time of the last truth seen, s.
    time: f64,
    grip_since: Option<f64>,
    hold: Option<Hold>,
    best_hold: f64,
}

impl EpisodeGrader {
    /// A grader for the episode that starts in the state `start` (the truth right after
    /// [`Sim::reset`](crate::Sim::reset): [`Sim::step_truth`](crate::Sim::step_truth)). Lift is
    /// measured from the object's pose in `start`; without an object (free space) only the
    /// duration is kept.
    pub fn begin(start: &StepTruth) -> Self {
        EpisodeGrader {
            m: EpisodeMetrics::default(),
            start: start.object_pose.map(|p| p.translation.vector),
            time: start.time,
            grip_since: None,
            hold: None,
            best_hold: 0.0,
        }
    }

    /// Takes the ground truth of the next physics step.
    pub fn observe(&mut self, truth: &StepTruth) {
        self.time = truth.time;
        let (Some(start), Some(object)) = (self.start, truth.object_pose.as_ref()) else {
            return;
        };
        let t = truth.time;
        let hand = &truth.hand_pose;
        let contacts = &truth.contacts;
        let finger_force = &truth.finger_force;
        let m = &mut self.m;
        let p = object.translation.vector;
        m.peak_contact_force = m.peak_contact_force.max(truth.hand_force);
        m.max_penetration = m.max_penetration.max(truth.penetration);
        let tilt = (object.rotation * Vector3::z()).z.clamp(-1.0, 1.0).acos();
        m.max_object_tilt = m.max_object_tilt.max(tilt);
        let lift = p.z - start.z;
        m.max_lift = m.max_lift.max(lift);
        let horizontal = ((p.x - start.x).powi(2) + (p.y - start.y).powi(2)).sqrt();
        if contacts.object_table {
            m.max_object_displacement = m.max_object_displacement.max(horizontal);
        }
        if m.time_to_grasp.is_none() {
            m.object_displacement = horizontal;
        }
        if m.time_to_first_contact.is_none() && contacts.robot_object {
            m.time_to_first_contact = Some(t);
        }
        let gripping = finger_force[0] >= GRIP_FORCE && finger_force[1] >= GRIP_FORCE;
        if gripping {
            let since = *self.grip_since.get_or_insert(t);
            if m.time_to_grasp.is_none() && t - since >= GRIP_TIME - 1e-9 {
                m.time_to_grasp = Some(since);
            }
        } else {
            self.grip_since = None;
        }
        let both = contacts.finger_object[0] && contacts.finger_object[1];
        let off_table = !contacts.object_table;
        if m.time_to_liftoff.is_none() && both && off_table {
            m.time_to_liftoff = Some(t);
        }
        if m.success {
            return;
        }
        let in_hand = hand.inverse_transform_point(&Point3::from(p)).coords;
        match self.hold {
            Some(hold) => {
                let slip = (in_hand - hold.in_hand).norm();
                if slip > MAX_SLIP || !off_table {
                    self.hold = None;
                } else {
                    let slip = slip.max(hold.slip);
                    self.hold = Some(Hold { slip, ..hold });
                    let held = t - hold.since;
                    if held > self.best_hold {
                        self.best_hold = held;
                        m.hold_slip = slip;
                    }
                    if held >= HOLD_TIME - 1e-9 {
                        m.success = true;
                        m.time_of_success = Some(t);
                    }
                }
            }
            None => {
                if lift >= LIFT_HEIGHT && off_table && both {
                    self.hold = Some(Hold {
                        since: t,
                        in_hand,
                        slip: 0.0,
                    });
                }
            }
        }
    }

    /// True once the episode succeeded: the verdict cannot change any more.
    pub fn succeeded(&self) -> bool {
        self.m.success
    }

    /// The metrics so far; the duration is the time of the last truth seen.
    pub fn metrics(&self) -> EpisodeMetrics {
        EpisodeMetrics {
            duration: self.time,
            ..self.m
        }
    }
}
