//! Episodes: the [`Policy`] interface and the single and batch runners. An episode owns its
//! [`EpisodeGrader`] and feeds it the ground truth of every physics step.

use std::time::Instant;

use rayon::prelude::*;

use crate::error::SimError;
use crate::grading::{EpisodeGrader, EpisodeMetrics};
use crate::object::{Category, ObjectSpec};
use crate::sim::{JointCommand, Observation, Sim, SimConfig};

/// A controller driving the simulation through commands only (as it would drive a real arm).
pub trait Policy {
    /// Writes the command for the next control period from the last observation.
    fn act(&mut self, obs: &Observation, cmd: &mut JointCommand);

    /// True when the policy wants to end the episode early.
    fn done(&self) -> bool {
        false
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
/// (the metrics cannot change their verdict any more) or [`Policy::done`]. The metrics come
/// from an [`EpisodeGrader`] begun at the current state ([`Sim::step_truth`]) and fed every
/// physics step.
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
    let mut grader = EpisodeGrader::begin(sim.step_truth());
    while sim.time() + 0.5 * period < max_time && !policy.done() {
        policy.act(sim.observation(), &mut cmd);
        sim.step_observed(&cmd, |truth| grader.observe(truth))?;
        steps += 1;
        on_step(sim);
        if grader.succeeded() {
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
        metrics: grader.metrics(),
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
/// let set = ObjectSet::bundled("bench").unwrap();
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
