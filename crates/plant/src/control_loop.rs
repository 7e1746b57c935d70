//! The loop: one tick, and a run of ticks until a stop condition.

use crate::interface::{Flow, Observer, ObserverList, Plant, Policy, Tick};
use crate::sample::{Command, HeldSample};

/// When [`ControlLoop::run`] ends, besides a policy that is done, an observer that stops it and
/// a plant that has ended.
#[derive(Clone, Copy)]
pub struct Stop<'a> {
    /// No tick starts within half a period of this time, s (so `max_time` = 0.05 at 1 kHz plays
    /// 50 ticks).
    pub max_time: f64,
    /// Asked before every tick; true ends the run (a cancellation token's test).
    pub cancelled: Option<&'a dyn Fn() -> bool>,
}

impl Stop<'static> {
    /// Stop at `max_time` s of plant time.
    pub fn at(max_time: f64) -> Self {
        Stop {
            max_time,
            cancelled: None,
        }
    }

    /// No time limit: the run ends by the policy, an observer or the plant (a replayed log).
    pub fn never() -> Self {
        Stop::at(f64::INFINITY)
    }
}

impl<'a> Stop<'a> {
    /// The same limit, also ending when `cancelled()` is true.
    pub fn or_when(self, cancelled: &'a dyn Fn() -> bool) -> Stop<'a> {
        Stop {
            cancelled: Some(cancelled),
            ..self
        }
    }
}

impl std::fmt::Debug for Stop<'_> {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Stop")
            .field("max_time", &self.max_time)
            .field("cancellable", &self.cancelled.is_some())
            .finish()
    }
}

/// Why [`ControlLoop::run`] ended.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Ended {
    /// The time limit of the [`Stop`].
    TimeLimit,
    /// [`Policy::done`].
    PolicyDone,
    /// An observer returned [`Flow::Stop`].
    ObserverStopped,
    /// The [`Stop`]'s cancellation test.
    Cancelled,
    /// [`Plant::ended`] (a replay ran out of samples).
    PlantEnded,
}

/// The control loop: steps a [`Plant`] with a [`Policy`] and hands each tick's [`Tick`] record
/// to a list of [`Observer`]s. It owns the command and its copy of the sample acted on, sized
/// once, so no tick allocates.
#[derive(Debug)]
pub struct ControlLoop {
    held: HeldSample,
    command: Command,
    ticks: u64,
}

impl ControlLoop {
    /// A loop for plants of `dof` joints.
    pub fn new(dof: usize) -> Self {
        ControlLoop {
            held: HeldSample::with_dof(dof),
            command: Command::new(dof),
            ticks: 0,
        }
    }

    /// A loop sized for `plant`.
    pub fn for_plant<P: Plant + ?Sized>(plant: &P) -> Self {
        ControlLoop::new(plant.dof())
    }

    /// Ticks played since the loop was made.
    pub fn ticks(&self) -> u64 {
        self.ticks
    }

    /// The last command sent (zero before the first tick).
    pub fn command(&self) -> &Command {
        &self.command
    }

    /// One tick: the policy acts on the plant's sample, the plant holds the command for a
    /// period, and every observer (all of them, in order) gets the tick's record. Returns
    /// [`Flow::Stop`] if any observer asked to stop.
    ///
    /// # Errors
    /// The plant refused the command; the observers are not called then.
    pub fn tick<P, Q>(
        &mut self,
        plant: &mut P,
        policy: &mut Q,
        observers: &mut [&mut dyn Observer<Q::State, P::Truth>],
    ) -> Result<Flow, P::Error>
    where
        P: Plant + ?Sized,
        Q: Policy + ?Sized,
    {
        {
            let sample = plant.sample();
            policy.act(&sample, &mut self.command);
            self.held.copy_from(&sample);
        }
        plant.apply(&self.command)?;
        let tick = Tick {
            index: self.ticks,
            sample: self.held.view(),
            command: &self.command,
            state: policy.state(),
            truth: plant.truth(),
        };
        self.ticks += 1;
        Ok(ObserverList(observers).observe(&tick))
    }

    /// Ticks until `stop`'s time limit, [`Policy::done`], its cancellation, an observer's
    /// [`Flow::Stop`] or [`Plant::ended`], checked in that order (the plant first) before each
    /// tick and the observers after it.
    ///
    /// # Errors
    /// As [`ControlLoop::tick`]; the run ends at the refused command.
    pub fn run<P, Q>(
        &mut self,
        plant: &mut P,
        policy: &mut Q,
        observers: &mut [&mut dyn Observer<Q::State, P::Truth>],
        stop: &Stop<'_>,
    ) -> Result<Ended, P::Error>
    where
        P: Plant + ?Sized,
        Q: Policy + ?Sized,
    {
        loop {
            if plant.ended() {
                return Ok(Ended::PlantEnded);
            }
            // Written as the condition to go on, so that a NaN time ends the run.
            let in_time = plant.time() + 0.5 * plant.period() < stop.max_time;
            if !in_time {
                return Ok(Ended::TimeLimit);
            }
            if policy.done() {
                return Ok(Ended::PolicyDone);
            }
            if stop.cancelled.is_some_and(|c| c()) {
                return Ok(Ended::Cancelled);
            }
            if self.tick(plant, policy, observers)? == Flow::Stop {
                return Ok(Ended::ObserverStopped);
            }
        }
    }
}
