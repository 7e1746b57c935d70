//! Put the controller in your own loop: a toy plant (the Mico's kinematics, a wall 1 cm ahead
//! of the hand, fingers that stall on an object) implements `Plant`, the tactile controller is
//! the `Policy`, and an observer prints each change of the grasp status.
//!
//! Run with `cargo run -p tg-plant --example own_loop`.

use std::convert::Infallible;

use tg_calibration::NoBias;
use tg_controller::{ControllerParams, ControllerState, TactileController};
use tg_kinematics::nalgebra::{Vector3, Vector6};
use tg_kinematics::{Frame, Robot, Workspace};
use tg_plant::{Command, ControlLoop, Flow, Plant, SensorSample, Stop, Tick};

const RATE_HZ: f64 = 100.0;

/// Joints that do what they are told, torque sensors that feel only the wall (no gravity, so
/// the calibration is `NoBias`), fingers that stop at 55 % closure on the object.
struct ToyArm {
    robot: Robot,
    ws: Workspace,
    t: f64,
    q: Vec<f64>,
    qd: Vec<f64>,
    tau_s: Vec<f64>,
    fingers: f64,
    /// Where the wall is: the hand's start position along its start z, plus 1 cm.
    wall: f64,
    normal: Vector3<f64>,
}

impl ToyArm {
    fn new(q0: [f64; 6]) -> Self {
        let robot = Robot::mico();
        let mut ws = robot.workspace();
        let hand = robot.forward(&q0, &mut ws).expect("a valid pose");
        let z = hand.rotation * Vector3::z();
        ToyArm {
            wall: hand.translation.vector.dot(&z) + 0.01,
            normal: z,
            robot,
            ws,
            t: 0.0,
            q: q0.to_vec(),
            qd: vec![0.0; 6],
            tau_s: vec![0.0; 6],
            fingers: 0.0,
        }
    }

    /// The sensed torques: a 2000 N/m wall pushing the hand back, tau_s = -J^T F.
    fn sense(&mut self) {
        let hand = self
            .robot
            .forward(&self.q, &mut self.ws)
            .expect("a valid pose");
        let depth = hand.translation.vector.dot(&self.normal) - self.wall;
        let push = -2000.0 * depth.max(0.0);
        let f = self.normal * push;
        let wrench = Vector6::new(f.x, f.y, f.z, 0.0, 0.0, 0.0);
        let j = self
            .robot
            .jacobian(&self.q, Frame::Base, &mut self.ws)
            .expect("6 joints");
        for i in 0..6 {
            self.tau_s[i] = -j.column(i).dot(&wrench);
        }
    }
}

impl Plant for ToyArm {
    type Truth = ();
    type Error = Infallible;

    fn dof(&self) -> usize {
        6
    }
    fn period(&self) -> f64 {
        1.0 / RATE_HZ
    }
    fn time(&self) -> f64 {
        self.t
    }
    fn sample(&self) -> SensorSample<'_> {
        SensorSample {
            t: self.t,
            q: &self.q,
            qd: &self.qd,
            tau_s: &self.tau_s,
            finger_closure: self.fingers,
        }
    }
    fn apply(&mut self, command: &Command) -> Result<(), Infallible> {
        let dt = self.period();
        for i in 0..6 {
            self.qd[i] = command.joint_velocity[i];
            self.q[i] += command.joint_velocity[i] * dt;
        }
        self.fingers =
            (self.fingers + (command.finger - self.fingers).clamp(-0.006, 0.006)).min(0.55);
        self.t += dt;
        self.sense();
        Ok(())
    }
}

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let mut arm = ToyArm::new([4.8, 3.3, 1.3, 4.2, 1.4, 1.3]);
    let params = ControllerParams::named("table1")?;
    let mut controller =
        TactileController::new(Robot::mico(), NoBias::new(vec![0.02; 6]), params, RATE_HZ)?;
    let mut last = "";
    let mut print_status = |tick: &Tick<'_, ControllerState, ()>| {
        let status = tick.state.status.name();
        if status != last {
            println!(
                "t = {:5.2} s  {status:<12} hand force z {:+.2} N",
                tick.sample.t, tick.state.wrench.hand[2]
            );
            last = status;
        }
        // Stop once the fingers hold the object.
        if status == "grasped" {
            Flow::Stop
        } else {
            Flow::Continue
        }
    };
    let mut control = ControlLoop::for_plant(&arm);
    let ended = control.run(
        &mut arm,
        &mut controller,
        &mut [&mut print_status],
        &Stop::at(30.0),
    )?;
    println!("{ended:?} after {} ticks", control.ticks());
    Ok(())
}
