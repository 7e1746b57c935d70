//! The simulation as a [`Plant`] of the control loop: the sensors' sample out, a command in,
//! and, what a real arm lacks, the ground truth of every period.

use tg_plant::{Command, Plant, SensorSample};

use super::signals::{GroundTruth, JointCommand, StepTruth};
use super::Sim;
use crate::error::SimError;

/// The simulation's truth of one control period, the [`Plant::Truth`] of [`Sim`]: the ground
/// truth at the sample the command was computed from, and the truth of every physics step the
/// command was then held for (one at 1 kHz control, ten at 100 Hz), for a grader that watches
/// each step. The step buffer is sized once, for the configuration's substeps.
#[derive(Clone, Debug, PartialEq)]
pub struct SimTruth {
    /// The ground truth at the time of the sample acted on (the end of the previous period).
    pub at_sample: GroundTruth,
    steps: Vec<StepTruth>,
}

impl SimTruth {
    pub(super) fn with_capacity(substeps: usize) -> Self {
        SimTruth {
            at_sample: GroundTruth::default(),
            steps: Vec::with_capacity(substeps),
        }
    }

    /// No period yet (after a reset): the truth is that of the start.
    pub(super) fn steps_cleared(&mut self, at_start: GroundTruth) {
        self.at_sample = at_start;
        self.steps.clear();
    }

    /// The physics steps of the period, in order.
    pub fn steps(&self) -> &[StepTruth] {
        &self.steps
    }
}

/// The 6 arm joints; the sample's finger closure is the mean of the two fingers' (the
/// controller closes both together). [`Plant::apply`] refuses a command of another length or a
/// non-finite one ([`SimError::CommandLength`], [`SimError::NonFiniteCommand`]) and leaves the
/// state unchanged then.
impl Plant for Sim {
    type Truth = SimTruth;
    type Error = SimError;

    fn dof(&self) -> usize {
        6
    }

    fn period(&self) -> f64 {
        1.0 / self.config.control_rate_hz as f64
    }

    fn time(&self) -> f64 {
        self.t
    }

    fn sample(&self) -> SensorSample<'_> {
        let obs = &self.obs;
        SensorSample {
            t: obs.t,
            q: &obs.q,
            qd: &obs.qd,
            tau_s: &obs.tau_measured,
            finger_closure: 0.5 * (obs.finger_closure[0] + obs.finger_closure[1]),
        }
    }

    fn apply(&mut self, command: &Command) -> Result<(), SimError> {
        let cmd = JointCommand::from_command(command)?;
        // The buffer leaves `self` while the simulation steps (taking a `Vec` allocates
        // nothing), so that the step can borrow the rest of `self`.
        let mut steps = std::mem::take(&mut self.tick_truth.steps);
        steps.clear();
        let at_sample = self.truth;
        let stepped = self
            .step_observed(&cmd, |truth| steps.push(*truth))
            .map(|_| ());
        self.tick_truth.steps = steps;
        if stepped.is_ok() {
            self.tick_truth.at_sample = at_sample;
        }
        stepped
    }

    fn truth(&self) -> Option<&SimTruth> {
        Some(&self.tick_truth)
    }
}
