//! The three roles of the loop: the plant, the policy, the observers; and the tick record they
//! share.

use crate::sample::{Command, SensorSample};

/// What the controller drives: a sensor sample out, a command in, a clock.
///
/// The sample describes the plant at [`Plant::time`]; [`Plant::apply`] holds a command for one
/// period and samples again. A plant that knows more than its sensors (a simulation) says so
/// through [`Plant::truth`], which observers read and policies never do.
pub trait Plant {
    /// The ground truth of one applied period, for observers (grading, recording): `()` for a
    /// plant that knows none (a real arm, a log replay).
    type Truth;
    /// Why a command could not be applied.
    type Error;

    /// Number of arm joints: the length of every sample's vectors and of the command's joint
    /// velocities.
    fn dof(&self) -> usize;

    /// The control period, s: how long [`Plant::apply`] holds a command.
    fn period(&self) -> f64;

    /// The time of the current sample, s.
    fn time(&self) -> f64;

    /// The current sensor sample.
    fn sample(&self) -> SensorSample<'_>;

    /// Holds `command` for one period, then samples the sensors.
    ///
    /// # Errors
    /// The plant's own (a non-finite or mis-sized command, a lost connection).
    fn apply(&mut self, command: &Command) -> Result<(), Self::Error>;

    /// The ground truth of the last applied period, where the plant knows it.
    fn truth(&self) -> Option<&Self::Truth> {
        None
    }

    /// True once the plant has nothing more to give (the end of a replayed log).
    fn ended(&self) -> bool {
        false
    }
}

/// Turns sensor samples into commands. The tactile controller is one.
pub trait Policy {
    /// What the policy exposes of itself for the record (the controller's state).
    type State: ?Sized;

    /// Writes the command for the next period from the current sample.
    fn act(&mut self, sample: &SensorSample<'_>, command: &mut Command);

    /// The state after the last [`Policy::act`].
    fn state(&self) -> &Self::State;

    /// True when the policy wants the run to end.
    fn done(&self) -> bool {
        false
    }
}

/// A policy whose command is set from outside the loop (a Python `step(...)`, a Gymnasium
/// agent): the loop's tick code, with the caller as the controller.
#[derive(Clone, Debug, PartialEq)]
pub struct ExternalCommand {
    /// The command the next tick sends.
    pub command: Command,
}

impl ExternalCommand {
    /// A zero command for `dof` joints.
    pub fn new(dof: usize) -> Self {
        ExternalCommand {
            command: Command::new(dof),
        }
    }
}

impl Policy for ExternalCommand {
    type State = ();

    fn act(&mut self, _sample: &SensorSample<'_>, command: &mut Command) {
        command.joint_velocity.clear();
        command
            .joint_velocity
            .extend_from_slice(&self.command.joint_velocity);
        command.finger = self.command.finger;
    }

    fn state(&self) -> &() {
        &()
    }
}

/// One tick's record, handed to every observer after the command was applied.
#[derive(Debug)]
pub struct Tick<'a, S: ?Sized, T> {
    /// Ticks before this one since the loop was made.
    pub index: u64,
    /// The sample the policy acted on (its time is the tick's time).
    pub sample: SensorSample<'a>,
    /// The command sent.
    pub command: &'a Command,
    /// The policy's state after acting.
    pub state: &'a S,
    /// The plant's truth of the period the command was held, where it knows it.
    pub truth: Option<&'a T>,
}

/// Whether the run goes on after a tick.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Flow {
    /// Go on.
    Continue,
    /// End the run after this tick.
    Stop,
}

/// Gets each tick's record; can end the run. Closures `FnMut(&Tick) -> Flow` are observers.
pub trait Observer<S: ?Sized, T> {
    /// Takes one tick's record.
    fn observe(&mut self, tick: &Tick<'_, S, T>) -> Flow;
}

impl<S: ?Sized, T, F: FnMut(&Tick<'_, S, T>) -> Flow> Observer<S, T> for F {
    fn observe(&mut self, tick: &Tick<'_, S, T>) -> Flow {
        self(tick)
    }
}

/// An observer that may be absent (a recording that was not asked for): `None` observes nothing.
impl<S: ?Sized, T, O: Observer<S, T>> Observer<S, T> for Option<O> {
    fn observe(&mut self, tick: &Tick<'_, S, T>) -> Flow {
        match self {
            Some(o) => o.observe(tick),
            None => Flow::Continue,
        }
    }
}

/// A list of observers as one: each gets the tick in order, and the list stops the run if any
/// of them does (all of them still see the tick). For a runner that adds its own observers to
/// a caller's list without copying it.
pub struct ObserverList<'a, 'b, S: ?Sized, T>(pub &'a mut [&'b mut dyn Observer<S, T>]);

impl<S: ?Sized, T> std::fmt::Debug for ObserverList<'_, '_, S, T> {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "ObserverList({} observers)", self.0.len())
    }
}

impl<S: ?Sized, T> Observer<S, T> for ObserverList<'_, '_, S, T> {
    fn observe(&mut self, tick: &Tick<'_, S, T>) -> Flow {
        let mut flow = Flow::Continue;
        for observer in self.0.iter_mut() {
            if observer.observe(tick) == Flow::Stop {
                flow = Flow::Stop;
            }
        }
        flow
    }
}
