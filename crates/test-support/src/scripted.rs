//! A scripted grasp: the open-loop baseline for tests, benchmarks and examples.

use nalgebra::Vector6;
use tg_kinematics::{Damping, Frame, Robot, Workspace};

use tg_plant::{Command, Policy, SensorSample};

/// An open-loop grasp that knows the start gap (an oracle: no sensing): approach along hand
/// +z, stop short of the object, close the fingers, lift straight up, hold.
///
/// ```
/// use tg_sim::{run_episode, ObjectSpec, Sim, SimConfig};
/// use tg_test_support::scripted::ScriptedGrasp;
/// let can = ObjectSpec::bundled("soda_can_heavy").unwrap();
/// let mut sim = Sim::with_object(SimConfig::default(), can).unwrap();
/// sim.reset(2).unwrap();
/// let mut policy = ScriptedGrasp::new(sim.start().sample.gap);
/// let report = run_episode(&mut sim, &mut policy, 15.0).unwrap();
/// assert!(report.metrics.success);
/// ```
#[derive(Clone, Debug)]
pub struct ScriptedGrasp {
    /// Palm-to-object gap at the start, m.
    pub gap: f64,
    /// How far short of the object the approach stops, m.
    pub stop_short: f64,
    /// Approach speed along hand z, m/s (default: the paper's v_dz = 5.5 mm/s).
    pub approach_speed: f64,
    /// Time given to the fingers to close, s.
    pub close_time: f64,
    /// Lift speed (base +z), m/s.
    pub lift_speed: f64,
    /// Lift height, m.
    pub lift_height: f64,
    robot: Robot,
    ws: Workspace,
}

impl ScriptedGrasp {
    /// The default script for a start gap (use `sim.start().sample.gap`).
    pub fn new(gap: f64) -> Self {
        let robot = Robot::mico();
        let ws = robot.workspace();
        ScriptedGrasp {
            gap,
            stop_short: 0.005,
            approach_speed: 0.0055,
            close_time: 2.5,
            lift_speed: 0.01,
            lift_height: 0.06,
            robot,
            ws,
        }
    }

    /// End of the approach, s.
    pub fn approach_end(&self) -> f64 {
        ((self.gap - self.stop_short) / self.approach_speed).max(0.0)
    }

    /// End of the lift, s.
    pub fn lift_end(&self) -> f64 {
        self.approach_end() + self.close_time + self.lift_height / self.lift_speed
    }
}

impl Policy for ScriptedGrasp {
    type State = ();

    fn act(&mut self, obs: &SensorSample<'_>, cmd: &mut Command) {
        let t_approach = self.approach_end();
        let t_close = t_approach + self.close_time;
        let (v, frame, finger) = if obs.t < t_approach {
            (self.approach_speed, Frame::Hand, 0.0)
        } else if obs.t < t_close {
            (0.0, Frame::Hand, 1.0)
        } else if obs.t < self.lift_end() {
            (self.lift_speed, Frame::Base, 1.0)
        } else {
            (0.0, Frame::Base, 1.0)
        };
        let twist = Vector6::new(0.0, 0.0, v, 0.0, 0.0, 0.0);
        let ok = self.robot.joint_velocities_from_twist(
            obs.q,
            &twist,
            frame,
            &Damping::default(),
            &mut self.ws,
            &mut cmd.joint_velocity,
        );
        if ok.is_err() {
            cmd.joint_velocity.fill(0.0);
        }
        cmd.finger = finger;
    }

    fn state(&self) -> &() {
        &()
    }
}
