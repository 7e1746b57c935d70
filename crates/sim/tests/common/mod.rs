//! Helpers shared by the integration tests: object files, scripted policies, the estimator.
#![allow(dead_code)]

use tg_kinematics::nalgebra::Vector6;
use tg_kinematics::{Damping, Frame, Robot, Workspace};
use tg_plant::{Command, Plant, Policy, SensorSample};
use tg_sim::{JointCommand, ObjectSpec, Sim};

pub fn object(name: &str) -> ObjectSpec {
    ObjectSpec::bundled(name).unwrap()
}

/// The estimator of the conventions: F_hand = wrench_from_torques(q, tau_model - tau_s), in the
/// hand frame.
pub fn estimate(
    robot: &Robot,
    ws: &mut Workspace,
    q: &[f64; 6],
    tau_model: &[f64; 6],
    tau_s: &[f64; 6],
) -> Vector6<f64> {
    let mut tau_ext = [0.0; 6];
    for i in 0..6 {
        tau_ext[i] = tau_model[i] - tau_s[i];
    }
    robot
        .wrench_from_torques(q, &tau_ext, &Damping::default(), ws)
        .unwrap()
        .hand
}

/// One phase of a scripted motion: a twist (about the hand origin) held for a duration in the
/// base or the hand frame, with a finger target.
#[derive(Clone, Copy, Debug)]
pub struct Phase {
    pub duration: f64,
    pub twist: Vector6<f64>,
    pub frame: Frame,
    pub finger: f64,
}

pub fn phase(duration: f64, frame: Frame, v: [f64; 3], finger: f64) -> Phase {
    Phase {
        duration,
        twist: Vector6::new(v[0], v[1], v[2], 0.0, 0.0, 0.0),
        frame,
        finger,
    }
}

/// A scripted policy: the phases in order, the twist turned into joint velocities with the
/// damped Jacobian inverse; still (fingers as in the last phase) after the last phase.
pub struct TwistPolicy {
    pub robot: Robot,
    pub ws: Workspace,
    pub phases: Vec<Phase>,
}

impl TwistPolicy {
    pub fn new(phases: Vec<Phase>) -> Self {
        let robot = Robot::mico();
        let ws = robot.workspace();
        TwistPolicy { robot, ws, phases }
    }
}

/// One manual tick's command: `policy` acts on the simulation's sample, and its command is
/// returned as the simulation takes it (for loops that step the simulation themselves).
pub fn act<P: Policy>(policy: &mut P, sim: &Sim, command: &mut Command) -> JointCommand {
    policy.act(&sim.sample(), command);
    JointCommand::from_command(command).unwrap()
}

impl Policy for TwistPolicy {
    type State = ();

    fn state(&self) -> &() {
        &()
    }

    fn act(&mut self, obs: &SensorSample<'_>, cmd: &mut Command) {
        let mut t0 = 0.0;
        let mut current = None;
        for p in &self.phases {
            if obs.t < t0 + p.duration - 1e-9 {
                current = Some(*p);
                break;
            }
            t0 += p.duration;
        }
        let p = current.unwrap_or(Phase {
            duration: 0.0,
            twist: Vector6::zeros(),
            frame: Frame::Base,
            finger: self.phases.last().map(|p| p.finger).unwrap_or(0.0),
        });
        self.robot
            .joint_velocities_from_twist(
                obs.q,
                &p.twist,
                p.frame,
                &Damping::default(),
                &mut self.ws,
                &mut cmd.joint_velocity,
            )
            .unwrap();
        cmd.finger = p.finger;
    }
}
