//! Episodes: the single and batch runners, each the control loop ([`tg_plant::ControlLoop`])
//! over the simulation with an [`EpisodeGrader`] among its observers, fed the ground truth of
//! every physics step.

use std::time::Instant;

use rayon::prelude::*;
use tg_plant::{ControlLoop, Flow, Observer, ObserverList, Policy, Stop, Tick};

use crate::error::SimError;
use crate::grading::{EpisodeGrader, EpisodeMetrics};
use crate::object::{Category, ObjectSpec};
use crate::sim::{Sim, SimConfig, SimTruth};

/// The grader as an observer of the loop: every physics step of each tick's period, in order;
/// the run stops once the verdict is success (it cannot change any more).
impl<S: ?Sized> Observer<S, SimTruth> for EpisodeGrader {
    fn observe(&mut self, tick: &Tick<'_, S, SimTruth>) -> Flow {
        for step in tick.truth.map_or(&[][..], SimTruth::steps) {
            EpisodeGrader::observe(self, step);
        }
        if self.succeeded() {
            Flow::Stop
        } else {
            Flow::Continue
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
/// (the metrics cannot change their verdict any more) or [`Policy::done`]. The metrics come
/// from an [`EpisodeGrader`] begun at the current state ([`Sim::step_truth`]) and fed every
/// physics step.
///
/// ```
/// use tg_plant::{Command, Policy, SensorSample};
/// use tg_sim::{run_episode, Scene, Sim, SimConfig};
/// struct Still;
/// impl Policy for Still {
///     type State = ();
///     fn act(&mut self, _sample: &SensorSample<'_>, cmd: &mut Command) {
///         cmd.joint_velocity.fill(0.0);
///     }
///     fn state(&self) -> &() { &() }
/// }
/// let start = [1.415, 2.2, 4.3, 0.86, 1.8, 2.1];
/// let mut sim = Sim::new(SimConfig::default(), Scene::FreeSpace { start }).unwrap();
/// let report = run_episode(&mut sim, &mut Still, 0.05).unwrap();
/// assert_eq!(report.control_steps, 50);
/// ```
///
/// # Errors
/// A command the simulation refuses (non-finite, of another length).
pub fn run_episode<P: Policy + ?Sized>(
    sim: &mut Sim,
    policy: &mut P,
    max_time: f64,
) -> Result<EpisodeReport, SimError> {
    run_episode_with(sim, policy, &mut [], &Stop::at(max_time))
}

/// [`run_episode`] with more `observers` of every tick (a trace, a recording), which see each
/// tick after the grader, and a [`Stop`] that may also cancel the run.
///
/// # Errors
/// As [`run_episode`].
pub fn run_episode_with<P: Policy + ?Sized>(
    sim: &mut Sim,
    policy: &mut P,
    observers: &mut [&mut dyn Observer<P::State, SimTruth>],
    stop: &Stop<'_>,
) -> Result<EpisodeReport, SimError> {
    let wall = Instant::now();
    let mut grader = EpisodeGrader::begin(sim.step_truth());
    let mut control = ControlLoop::for_plant(sim);
    control.run(
        sim,
        policy,
        &mut [&mut grader, &mut ObserverList(observers)],
        stop,
    )?;
    Ok(EpisodeReport::new(
        sim,
        grader.metrics(),
        control.ticks(),
        wall.elapsed().as_secs_f64(),
    ))
}
impl EpisodeReport {
    /// The report of the episode `sim` has played: `control_steps` periods graded as
    /// `metrics`, in `wall_time` s.
    pub fn new(sim: &Sim, metrics: EpisodeMetrics, control_steps: u64, wall_time: f64) -> Self {
        let (object, category) = match sim.scene() {
            crate::Scene::Object(spec) => (spec.name.clone(), Some(spec.category)),
            crate::Scene::FreeSpace { .. } => ("free_space".to_string(), None),
        };
        EpisodeReport {
            object,
            category,
            seed: sim.seed(),
            metrics,
            control_steps,
            wall_time,
        }
    }
}

/// Plays every (object, seed) episode in parallel on all cores (rayon), each in its own
/// [`Sim`] with a policy made by `make_policy`. Results are in input order and, per episode,
/// independent of the thread count and the scheduling.
///
/// ```no_run
/// use tg_plant::{Command, Policy, SensorSample};
/// use tg_sim::{run_batch, ObjectSet, SimConfig};
/// struct Still;
/// impl Policy for Still {
///     type State = ();
///     fn act(&mut self, _s: &SensorSample<'_>, c: &mut Command) { c.joint_velocity.fill(0.0); }
///     fn state(&self) -> &() { &() }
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
