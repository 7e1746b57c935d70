//! The controller as the loop's policy: a [`tg_plant::ControlLoop`] drives any plant with it.

use tg_calibration::BiasModel;
use tg_plant::{Command, Policy, SensorSample};

use crate::controller::{ControllerState, GraspStatus, TactileController};

/// [`TactileController::step`] each tick; its [`ControllerState`] is the record's state. The
/// run ends early when the attempt failed or faulted; a lifted object keeps being held until
/// whoever watches the run (a grader) has judged the hold.
impl<B: BiasModel> Policy for TactileController<B> {
    type State = ControllerState;

    fn act(&mut self, sample: &SensorSample<'_>, command: &mut Command) {
        self.step(sample, command);
    }

    fn state(&self) -> &ControllerState {
        TactileController::state(self)
    }

    fn done(&self) -> bool {
        matches!(
            TactileController::state(self).status,
            GraspStatus::Failed { .. } | GraspStatus::Fault { .. }
        )
    }
}
