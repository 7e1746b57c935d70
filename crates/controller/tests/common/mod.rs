//! Test fixtures shared by the test binaries: a bias model that knows gravity exactly, the
//! spring contact environment of the paper's Sec. III-B around the Mico, and a finger model.
#![allow(dead_code)]

use tg_calibration::{BiasModel, BiasWorkspace, WorkspaceShape};
use tg_controller::{Command, ControllerParams, ControllerState, SensorSample, TactileController};
use tg_kinematics::nalgebra::{DVector, Isometry3, Matrix3, Rotation3, Vector3, Vector6};
use tg_kinematics::{Frame, Robot, Workspace};

/// A well-conditioned Mico pose (manipulability 7.6e-3) with the hand z axis nearly horizontal.
pub const Q0: [f64; 6] = [4.8, 3.3, 1.3, 4.2, 1.4, 1.3];

/// tau_bias = g(q): the exact gravity torques, so tau_int = -J^T F holds exactly at rest.
/// [`GravityBias::rigid_body`] adds the velocity product C(q, qd) qd: the exact bias of free
/// motion in the project's convention (what training leaves once M(q) qdd is taken out).
#[derive(Debug)]
pub struct GravityBias {
    pub robot: Robot,
    pub std: Vec<f64>,
    pub shape: WorkspaceShape,
    pub velocity_product: bool,
}

impl GravityBias {
    pub fn new(robot: &Robot) -> Self {
        GravityBias {
            robot: robot.clone(),
            std: vec![0.05; robot.dof()],
            shape: WorkspaceShape::new("test-gravity", robot.dof()).with_kinematics(),
            velocity_product: false,
        }
    }

    /// g(q) + C(q, qd) qd = RNEA(q, qd, 0), for a 6-joint robot.
    pub fn rigid_body(robot: &Robot) -> Self {
        GravityBias {
            velocity_product: true,
            ..Self::new(robot)
        }
    }
}

impl BiasModel for GravityBias {
    fn dof(&self) -> usize {
        self.robot.dof()
    }
    fn workspace_shape(&self) -> &WorkspaceShape {
        &self.shape
    }
    fn workspace(&self) -> BiasWorkspace {
        BiasWorkspace::new(self.shape.clone(), Some(&self.robot))
    }
    fn predict(&self, q: &[f64], qd: &[f64], ws: &mut BiasWorkspace, tau_bias: &mut [f64]) {
        let Some((_, Some(kin))) = ws.parts_for(&self.shape) else {
            tau_bias.fill(f64::NAN);
            return;
        };
        if self.velocity_product {
            self.robot
                .inverse_dynamics(q, qd, &[0.0; 6], kin, tau_bias)
                .unwrap();
        } else {
            self.robot.gravity_torques(q, kin, tau_bias).unwrap();
        }
    }
    fn residual_std(&self) -> &[f64] {
        &self.std
    }
    fn kind_name(&self) -> &'static str {
        "test-gravity"
    }
}

/// The torsional resistance about the approach axis: the paper's tau_z = d mu_z f_z (eq. 36)
/// with the sign of the torque the hand applies, so the reaction on the hand is -d mu f_z.
/// mu grows past an "edge" as the hand turns toward negative angles (the direction beta_wz
/// f_z < 0 drives it), so the rotation stops where d mu = beta_wz.
#[derive(Clone, Copy, Debug)]
pub struct Torsion {
    pub d: f64,
    pub mu0: f64,
    pub kappa: f64,
}

impl Torsion {
    /// Stops at theta = -0.2 rad with beta_wz = 0.025: d = 0.033 m (can radius), mu0 = 0.3.
    pub const CAN: Torsion = Torsion {
        d: 0.033,
        mu0: 0.3,
        kappa: (0.025 / 0.033 - 0.3) / 0.2,
    };

    pub fn mu(&self, theta_z: f64) -> f64 {
        self.mu0 + self.kappa * (-theta_z).max(0.0)
    }

    /// Reaction torque on the hand about its z axis.
    pub fn reaction(&self, theta_z: f64, f_z: f64) -> f64 {
        -self.d * self.mu(theta_z) * f_z
    }

    /// Where the corrected law stops: d mu(theta) = beta.
    pub fn stop_angle(&self, beta: f64) -> f64 {
        -(beta / self.d - self.mu0) / self.kappa
    }
}

/// A spring contact in the frame of the hand's initial pose: a surface `gap` ahead along hand z
/// (f_z = -K_z (z - gap) when penetrating), and, while in contact, lateral springs toward an
/// offset contact centre, tilt springs toward an offset alignment, and the torsion model.
#[derive(Clone, Copy, Debug)]
pub struct SpringContact {
    pub gap: f64,
    pub k_z: f64,
    pub k_lateral: f64,
    pub lateral_offset: [f64; 2],
    pub k_tilt: [f64; 2],
    pub tilt_offset: [f64; 2],
    pub torsion: Option<Torsion>,
}

impl SpringContact {
    /// Normal spring only.
    pub fn normal(gap: f64, k_z: f64) -> Self {
        SpringContact {
            gap,
            k_z,
            k_lateral: 0.0,
            lateral_offset: [0.0; 2],
            k_tilt: [0.0; 2],
            tilt_offset: [0.0; 2],
            torsion: Some(Torsion::CAN),
        }
    }

    /// All of Sec. III-B: f_x, f_y, tau_x, tau_y start non-zero at contact and the torsion stops
    /// the rotation. Tilt stiffnesses are chosen so that alpha_w K ~ 0.25 for the Table I gains.
    pub fn full(gap: f64, k_z: f64) -> Self {
        SpringContact {
            gap,
            k_z,
            k_lateral: 1000.0,
            lateral_offset: [0.003, -0.002],
            k_tilt: [1.0, 100.0],
            tilt_offset: [0.035, -0.004],
            torsion: Some(Torsion::CAN),
        }
    }

    /// The wrench on the hand, [f; tau] about the hand origin, in the axes of the initial hand
    /// frame, for a hand displaced by `d` (m) and rotated by the rotation vector `phi` (rad)
    /// relative to its initial pose (both in the initial hand frame).
    pub fn wrench(&self, d: &Vector3<f64>, phi: &Vector3<f64>) -> Vector6<f64> {
        let pen = d.z - self.gap;
        if pen <= 0.0 {
            return Vector6::zeros();
        }
        let fz = -self.k_z * pen;
        let fx = -self.k_lateral * (d.x + self.lateral_offset[0]);
        let fy = -self.k_lateral * (d.y + self.lateral_offset[1]);
        let tx = -self.k_tilt[0] * (phi.x + self.tilt_offset[0]);
        let ty = -self.k_tilt[1] * (phi.y + self.tilt_offset[1]);
        let tz = self.torsion.map_or(0.0, |t| t.reaction(phi.z, fz));
        Vector6::new(fx, fy, fz, tx, ty, tz)
    }
}

/// Fingers that follow the target at a limited speed and stop at `block` (an object between them).
#[derive(Clone, Copy, Debug)]
pub struct Fingers {
    pub closure: f64,
    pub speed: f64,
    pub block: Option<f64>,
}

impl Fingers {
    pub fn new(block: Option<f64>) -> Self {
        Fingers {
            closure: 0.0,
            speed: 0.6,
            block,
        }
    }

    pub fn step(&mut self, target: f64, dt: f64) {
        let step = (target - self.closure).clamp(-self.speed * dt, self.speed * dt);
        self.closure += step;
        if let Some(b) = self.block {
            self.closure = self.closure.min(b);
        }
        self.closure = self.closure.clamp(0.0, 1.0);
    }
}

/// The arm under ideal joint velocity tracking, in contact with a spring environment.
pub struct MicoLoop {
    pub robot: Robot,
    pub ws: Workspace,
    pub q: Vec<f64>,
    pub qd: Vec<f64>,
    pub tau_s: Vec<f64>,
    pub gravity: Vec<f64>,
    pub start: Isometry3<f64>,
    pub contact: SpringContact,
    pub fingers: Fingers,
    pub t: f64,
    pub dt: f64,
    /// The true wrench on the hand, in the current hand frame.
    pub true_wrench_hand: Vector6<f64>,
}

impl MicoLoop {
    /// The full attempt's scene: from Q0, a 1000 N/m spring 10 mm ahead, an object the fingers
    /// grip at 0.55.
    pub fn grasp_scene(rate_hz: f64) -> Self {
        MicoLoop::new(
            Q0,
            SpringContact::normal(0.01, 1000.0),
            Fingers::new(Some(0.55)),
            rate_hz,
        )
    }

    pub fn new(q0: [f64; 6], contact: SpringContact, fingers: Fingers, rate_hz: f64) -> Self {
        let robot = Robot::mico();
        let mut ws = robot.workspace();
        let start = robot.forward(&q0, &mut ws).unwrap();
        MicoLoop {
            ws,
            q: q0.to_vec(),
            qd: vec![0.0; 6],
            tau_s: vec![0.0; 6],
            gravity: vec![0.0; 6],
            start,
            contact,
            fingers,
            t: 0.0,
            dt: 1.0 / rate_hz,
            true_wrench_hand: Vector6::zeros(),
            robot,
        }
    }

    /// Displacement and rotation vector of the hand relative to its start, in the start frame.
    pub fn relative_pose(&mut self) -> (Vector3<f64>, Vector3<f64>) {
        let pose = self.robot.forward(&self.q, &mut self.ws).unwrap();
        let r0 = self.start.rotation.to_rotation_matrix();
        let d =
            r0.inverse_transform_vector(&(pose.translation.vector - self.start.translation.vector));
        let rel: Rotation3<f64> = r0.inverse() * pose.rotation.to_rotation_matrix();
        (d, rel.scaled_axis())
    }

    pub fn hand_position(&mut self) -> Vector3<f64> {
        self.robot
            .forward(&self.q, &mut self.ws)
            .unwrap()
            .translation
            .vector
    }

    /// tau_s = g(q) - J^T F for the current contact wrench.
    pub fn sense(&mut self) {
        let (d, phi) = self.relative_pose();
        let w0 = self.contact.wrench(&d, &phi);
        let r0: Matrix3<f64> = *self.start.rotation.to_rotation_matrix().matrix();
        let f_base = r0 * w0.fixed_rows::<3>(0);
        let t_base = r0 * w0.fixed_rows::<3>(3);
        let wb = Vector6::new(f_base.x, f_base.y, f_base.z, t_base.x, t_base.y, t_base.z);
        let pose = self.robot.forward(&self.q, &mut self.ws).unwrap();
        let r: Matrix3<f64> = *pose.rotation.to_rotation_matrix().matrix();
        self.true_wrench_hand = tg_kinematics::rotate6(&r.transpose(), &wb);
        self.robot
            .gravity_torques(&self.q, &mut self.ws, &mut self.gravity)
            .unwrap();
        let j = self
            .robot
            .jacobian(&self.q, Frame::Base, &mut self.ws)
            .unwrap();
        for i in 0..6 {
            self.tau_s[i] = self.gravity[i] - j.column(i).dot(&wb);
        }
    }

    /// Adds to the sensed torques what a phantom wrench `w_hand` (hand frame) would add: an
    /// error of the estimate with nothing touching. Call after `sense`.
    pub fn add_phantom(&mut self, w_hand: &Vector6<f64>) {
        let j = self
            .robot
            .jacobian(&self.q, Frame::Hand, &mut self.ws)
            .unwrap();
        for i in 0..6 {
            self.tau_s[i] -= j.column(i).dot(w_hand);
        }
    }

    pub fn sample(&self) -> SensorSample<'_> {
        SensorSample {
            t: self.t,
            q: &self.q,
            qd: &self.qd,
            tau_s: &self.tau_s,
            finger_closure: self.fingers.closure,
        }
    }

    /// One tick: sense, control, integrate q += qd dt.
    pub fn tick<B: BiasModel>(
        &mut self,
        ctrl: &mut TactileController<B>,
        cmd: &mut Command,
    ) -> ControllerState {
        self.sense();
        let state = ctrl.step(&self.sample(), cmd).clone();
        self.apply(cmd);
        state
    }

    /// Integrates the command (ideal joint velocity tracking) and the fingers.
    pub fn apply(&mut self, cmd: &Command) {
        for i in 0..6 {
            self.qd[i] = cmd.joint_velocity[i];
            self.q[i] += cmd.joint_velocity[i] * self.dt;
        }
        self.fingers.step(cmd.finger, self.dt);
        self.t += self.dt;
    }

    /// J(q) qd in the hand frame.
    pub fn realised_twist(&mut self, qd: &[f64]) -> Vector6<f64> {
        let j = self
            .robot
            .jacobian(&self.q, Frame::Hand, &mut self.ws)
            .unwrap();
        let v = j * DVector::from_column_slice(qd);
        Vector6::from_column_slice(v.as_slice())
    }
}

pub fn controller(params: ControllerParams, rate_hz: f64) -> TactileController<GravityBias> {
    let robot = Robot::mico();
    let bias = GravityBias::new(&robot);
    TactileController::new(robot, bias, params, rate_hz).unwrap()
}

/// tau_s that a wrench `w_hand` (current hand frame, about the hand origin) produces at q, with
/// gravity: g(q) - J^T F.
pub fn torques_for_wrench(robot: &Robot, q: &[f64], w_hand: &Vector6<f64>) -> Vec<f64> {
    let mut ws = robot.workspace();
    let mut g = vec![0.0; robot.dof()];
    robot.gravity_torques(q, &mut ws, &mut g).unwrap();
    let j = robot.jacobian(q, Frame::Hand, &mut ws).unwrap();
    (0..robot.dof())
        .map(|i| g[i] - j.column(i).dot(w_hand))
        .collect()
}
