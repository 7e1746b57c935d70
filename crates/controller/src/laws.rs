//! The paper's feedback laws (Sec. III-A): first-order velocity dynamics per hand axis driven by
//! the sensed wrench.

use tg_kinematics::nalgebra::Vector6;

use crate::error::ControllerError;
use crate::estimator::check_rate;
use crate::params::LawParams;

/// The velocity dynamics vdot + b v = u of each hand axis `[v_x, v_y, v_z, w_x, w_y, w_z]`,
/// with the commands
///
/// - u_vx = alpha_vx f_x, u_vy = alpha_vy f_y (lateral compliance),
/// - u_vz = b_z v_dz (1 + alpha_vz f_z) (approach, then hold f_z = -1/alpha_vz),
/// - u_wx = alpha_wx tau_x, u_wy = alpha_wy tau_y (alignment about the contact),
/// - u_wz = alpha_wz (beta_wz f_z + tau_z) ([`ZRotationLaw::Corrected`](crate::ZRotationLaw::Corrected)) or
///   alpha_wz (beta_wz f_z - tau_z) ([`ZRotationLaw::Published`](crate::ZRotationLaw::Published)),
///
/// where `[f; tau]` is the sensed wrench in the hand frame, the reaction on the hand.
///
/// Integration is the exact discretisation of the linear first-order system under a command held
/// over the tick (zero-order hold): v_{k+1} = e^{-b dt} v_k + (1 - e^{-b dt}) / b u_k
/// (v_{k+1} = v_k + dt u_k when b = 0). It has no stability limit on dt and gives the same time
/// constants at 1 kHz and 100 Hz.
///
/// ```
/// use tg_controller::{ControllerParams, TactileLaws};
/// use tg_kinematics::nalgebra::Vector6;
/// let p = ControllerParams::default();
/// let mut laws = TactileLaws::new(&p.laws, 1000.0).unwrap();
/// for _ in 0..4000 {
///     laws.step(&Vector6::zeros()); // free approach for 4 / b_z = 4 s
/// }
/// let v = laws.velocity();
/// assert!((v[2] - p.laws.v_dz).abs() < 0.02 * p.laws.v_dz);
/// ```
#[derive(Clone, Debug)]
pub struct TactileLaws {
    params: LawParams,
    decay: Vector6<f64>,
    gain: Vector6<f64>,
    velocity: Vector6<f64>,
}

impl TactileLaws {
    /// Laws with `params` integrated at `rate_hz`, starting at rest.
    ///
    /// # Errors
    /// An invalid rate.
    pub fn new(params: &LawParams, rate_hz: f64) -> Result<Self, ControllerError> {
        check_rate(rate_hz)?;
        let dt = 1.0 / rate_hz;
        let b = [
            params.b_v[0],
            params.b_v[1],
            params.b_v[2],
            params.b_w[0],
            params.b_w[1],
            params.b_w[2],
        ];
        let mut decay = Vector6::zeros();
        let mut gain = Vector6::zeros();
        for k in 0..6 {
            decay[k] = (-b[k] * dt).exp();
            // (1 - e^{-b dt}) / b, written with exp_m1 so that small b dt loses no precision.
            gain[k] = if b[k] > 0.0 {
                -(-b[k] * dt).exp_m1() / b[k]
            } else {
                dt
            };
        }
        Ok(TactileLaws {
            params: params.clone(),
            decay,
            gain,
            velocity: Vector6::zeros(),
        })
    }

    /// The commands u for a sensed hand wrench `[f; tau]` (N, N m).
    pub fn input(&self, wrench_hand: &Vector6<f64>) -> Vector6<f64> {
        let p = &self.params;
        let w = wrench_hand;
        Vector6::new(
            p.alpha_vx * w[0],
            p.alpha_vy * w[1],
            p.b_v[2] * p.v_dz * (1.0 + p.alpha_vz * w[2]),
            p.alpha_wx * w[3],
            p.alpha_wy * w[4],
            p.alpha_wz * p.z_rotation_error(w),
        )
    }

    /// Advances the velocity state by one tick under the wrench sensed this tick and returns the
    /// new hand twist `[v; omega]` (m/s, rad/s, hand frame).
    pub fn step(&mut self, wrench_hand: &Vector6<f64>) -> Vector6<f64> {
        let u = self.input(wrench_hand);
        self.velocity = self.decay.component_mul(&self.velocity) + self.gain.component_mul(&u);
        self.velocity
    }

    /// The velocity state `[v; omega]`, hand frame.
    pub fn velocity(&self) -> Vector6<f64> {
        self.velocity
    }

    /// Scales the velocity state (a speed cap that the state must respect too, so it does not
    /// wind up beyond what the hand can do).
    pub fn scale_velocity(&mut self, s: f64) {
        self.velocity *= s;
    }

    /// Back to rest.
    pub fn reset(&mut self) {
        self.velocity = Vector6::zeros();
    }

    /// Writes or reads the velocity state, for [`crate::TactileController::snapshot`].
    pub(crate) fn visit_state(&mut self, io: &mut crate::snapshot::StateIo<'_>) {
        io.vec6(&mut self.velocity);
    }

    /// The parameters.
    pub fn params(&self) -> &LawParams {
        &self.params
    }
}
