//! The tactile controller driving an arm through [`tg_sim::Policy`].

use tg_calibration::BiasModel;
use tg_controller::{Command, ControllerState, GraspStatus, SensorSample, TactileController};
use tg_sim::{JointCommand, Observation, Policy};

/// Adapts a [`TactileController`] to the simulation's command interface: each control period
/// the observation becomes a [`SensorSample`] and the controller's [`Command`] the
/// [`JointCommand`]. Nothing here allocates.
#[derive(Debug)]
pub struct ControllerPolicy<B: BiasModel> {
    controller: TactileController<B>,
    command: Command,
}

impl<B: BiasModel> ControllerPolicy<B> {
    /// Wraps a controller.
    pub fn new(controller: TactileController<B>) -> Self {
        let command = Command::new(controller.robot().dof());
        ControllerPolicy {
            controller,
            command,
        }
    }

    /// The controller, e.g. to read its state after a period.
    pub fn controller(&self) -> &TactileController<B> {
        &self.controller
    }

    /// The controller's state after the last period.
    pub fn state(&self) -> &ControllerState {
        self.controller.state()
    }

    /// The last command sent.
    pub fn command(&self) -> &Command {
        &self.command
    }

    /// Gives the controller back.
    pub fn into_controller(self) -> TactileController<B> {
        self.controller
    }
}

impl<B: BiasModel> Policy for ControllerPolicy<B> {
    fn act(&mut self, obs: &Observation, cmd: &mut JointCommand) {
        // The Mico reports one closure per finger; the controller closes both together.
        let closure = 0.5 * (obs.finger_closure[0] + obs.finger_closure[1]);
        let sample = SensorSample {
            t: obs.t,
            q: &obs.q,
            qd: &obs.qd,
            tau_s: &obs.tau_measured,
            finger_closure: closure,
        };
        self.controller.step(&sample, &mut self.command);
        cmd.joint_velocity
            .copy_from_slice(&self.command.joint_velocity);
        cmd.finger = self.command.finger;
    }

    /// The episode ends early when the attempt failed or faulted; a lifted object keeps being
    /// held until the simulation has judged the hold.
    fn done(&self) -> bool {
        matches!(
            self.controller.state().status,
            GraspStatus::Failed { .. } | GraspStatus::Fault { .. }
        )
    }
}
