//! Episodes: the [`Policy`] interface, episode metrics, and the single and batch runners.

use std::time::Instant;

use nalgebra::{Isometry3, Vector3};
use rayon::prelude::*;

use crate::error::SimError;
use crate::object::{Category, ObjectSpec};
use crate::sim::{ContactFlags, JointCommand, Observation, Sim, SimConfig};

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

/// A controller driving the simulation through commands only (as it would drive a real arm).
pub trait Policy {
    /// Writes the command for the next control period from the last observation.
    fn act(&mut self, obs: &Observation, cmd: &mut JointCommand);

    /// True when the policy wants to end the episode early.
    fn done(&self) -> bool {
        false
    }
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

/// Online computation of [`EpisodeMetrics`], updated at every physics step.
#[derive(Clone, Debug, Default)]
pub(crate) struct MetricsTracker {
    m: EpisodeMetrics,
    start: Option<Vector3<f64>>,
    grip_since: Option<f64>,
    hold: Option<(f64, Vector3<f64>, f64)>,
    best_hold: f64,
}

impl MetricsTracker {
    pub(crate) fn begin(&mut self, object: &Isometry3<f64>, _hand: &Isometry3<f64>) {
        self.start = Some(object.translation.vector);
    }

    pub(crate) fn update(
        &mut self,
        t: f64,
        object: &Isometry3<f64>,
        hand: &Isometry3<f64>,
        contacts: &ContactFlags,
        finger_force: &[f64; 2],
        hand_force: f64,
        penetration: f64,
    ) {
        let Some(start) = self.start else { return };
        let m = &mut self.m;
        let p = object.translation.vector;
        m.peak_contact_force = m.peak_contact_force.max(hand_force);
        m.max_penetration = m.max_penetration.max(penetration);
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
        let in_hand = hand
            .inverse_transform_point(&nalgebra::Point3::from(p))
            .coords;
        match self.hold {
            Some((t0, p0, _)) => {
                let slip = (in_hand - p0).norm();
                if slip > MAX_SLIP || !off_table {
                    self.hold = None;
                } else {
                    self.hold = Some((t0, p0, slip.max(self.hold.map(|h| h.2).unwrap_or(0.0))));
                    let held = t - t0;
                    if held > self.best_hold {
                        self.best_hold = held;
                        m.hold_slip = self.hold.map(|h| h.2).unwrap_or(0.0);
                    }
                    if held >= HOLD_TIME - 1e-9 {
                        m.success = true;
                        m.time_of_success = Some(t);
                    }
                }
            }
            None => {
                if lift >= LIFT_HEIGHT && off_table && both {
                    self.hold = Some((t, in_hand, 0.0));
                }
            }
        }
    }

    pub(crate) fn metrics(&self, t: f64) -> EpisodeMetrics {
        EpisodeMetrics {
            duration: t,
            ..self.m
        }
    }
}

/// The outcome of one episode.
#[derive(Clone, Debug, PartialEq)]
pub struct EpisodeReport {
    /// Object scene name.
    pub object: String,
    /// Its category.
    pub category: Option<Category>,
    /// Episode seed.
    pub seed: u64,
    /// The metrics.
    pub metrics: EpisodeMetrics,
    /// Control periods played.
    pub control_steps: u64,
    /// Wall-clock time of the episode, s.
    pub wall_time: f64,
}

impl EpisodeReport {
    /// Simulated seconds per wall-clock second.
    pub fn real_time_factor(&self) -> f64 {
        self.metrics.duration / self.wall_time.max(1e-12)
    }
}

/// Plays one episode from the simulation's current state (call [`Sim::reset`] first): asks
/// the policy for a command every control period, until `max_time` of simulated time, success
/// (the metrics cannot change their verdict any more) or [`Policy::done`].
///
/// ```
/// use tg_sim::{run_episode, JointCommand, Observation, Policy, Scene, Sim, SimConfig};
/// struct Still;
/// impl Policy for Still {
///     fn act(&mut self, _obs: &Observation, cmd: &mut JointCommand) {
///         *cmd = JointCommand::default();
///     }
/// }
/// let start = [1.415, 2.2, 4.3, 0.86, 1.8, 2.1];
/// let mut sim = Sim::new(SimConfig::default(), Scene::FreeSpace { start }).unwrap();
/// let report = run_episode(&mut sim, &mut Still, 0.05).unwrap();
/// assert_eq!(report.control_steps, 50);
/// ```
///
/// # Errors
/// A non-finite command from the policy.
pub fn run_episode(
    sim: &mut Sim,
    policy: &mut dyn Policy,
    max_time: f64,
) -> Result<EpisodeReport, SimError> {
    run_episode_with(sim, policy, max_time, |_| {})
}

/// [`run_episode`] with a callback after every control period (recording, plotting).
///
/// # Errors
/// As [`run_episode`].
pub fn run_episode_with(
    sim: &mut Sim,
    policy: &mut dyn Policy,
    max_time: f64,
    mut on_step: impl FnMut(&Sim),
) -> Result<EpisodeReport, SimError> {
    let wall = Instant::now();
    let mut cmd = JointCommand::default();
    let mut steps = 0;
    let period = 1.0 / sim.config().control_rate_hz as f64;
    while sim.time() + 0.5 * period < max_time && !policy.done() {
        policy.act(sim.observation(), &mut cmd);
        sim.step(&cmd)?;
        steps += 1;
        on_step(sim);
        if sim.metrics().success {
            break;
        }
    }
    let (object, category) = match sim.scene() {
        crate::Scene::Object(spec) => (spec.name.clone(), Some(spec.category)),
        crate::Scene::FreeSpace { .. } => ("free_space".to_string(), None),
    };
    Ok(EpisodeReport {
        object,
        category,
        seed: sim.seed(),
        metrics: sim.metrics(),
        control_steps: steps,
        wall_time: wall.elapsed().as_secs_f64(),
    })
}

/// Plays every (object, seed) episode in parallel on all cores (rayon), each in its own
/// [`Sim`] with a policy made by `make_policy`. Results are in input order and, per episode,
/// independent of the thread count and the scheduling.
///
/// ```no_run
/// use tg_sim::{run_batch, JointCommand, ObjectSet, Observation, Policy, SimConfig};
/// struct Still;
/// impl Policy for Still {
///     fn act(&mut self, _o: &Observation, c: &mut JointCommand) { *c = JointCommand::default(); }
/// }
/// let set = ObjectSet::from_file("data/objects/bench.toml").unwrap();
/// let reports = run_batch(&SimConfig::default(), &set.episodes(), |_, _| Still, 40.0);
/// ```
pub fn run_batch<P, F>(
    config: &SimConfig,
    episodes: &[(&ObjectSpec, u64)],
    make_policy: F,
    max_time: f64,
) -> Vec<Result<EpisodeReport, SimError>>
where
    P: Policy,
    F: Fn(&ObjectSpec, u64) -> P + Sync,
{
    episodes
        .par_iter()
        .map(|(object, seed)| {
            let mut sim = Sim::with_object(config.clone(), (*object).clone())?;
            sim.reset(*seed)?;
            let mut policy = make_policy(object, *seed);
            run_episode(&mut sim, &mut policy, max_time)
        })
        .collect()
}
