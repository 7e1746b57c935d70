//! The command stage: a hand twist -> joint velocities through the damped inverse, with speed
//! caps, singularity slow-down, and joint velocity and position limits, each applied by scaling
//! the whole command so that the hand keeps its direction.

use tg_kinematics::nalgebra::{Isometry3, Matrix6xX, Vector6};
use tg_kinematics::{Conditioning, Damping, Frame, Robot, Workspace};

use crate::error::ControllerError;
use crate::estimator::{check_rate, check_slice};
use crate::params::ControllerParams;

/// What the command stage did to one twist. All scales are in [0, 1] and multiply the whole
/// twist; `scale` is their product.
#[derive(Clone, Copy, Debug, PartialEq, Default)]
pub struct MappingReport {
    /// The twist the joint velocities realise: the input times `scale` (hand frame, m/s, rad/s).
    pub twist_hand: Vector6<f64>,
    /// The product of the scales below.
    pub scale: f64,
    /// From the hand speed caps `safety.max_linear_speed` and `safety.max_angular_speed`.
    pub speed_scale: f64,
    /// From the manipulability: max(w / `safety.slow_manipulability`, `safety.min_singular_scale`) below it.
    pub singular_scale: f64,
    /// From the joints' URDF velocity limits.
    pub velocity_scale: f64,
    /// From the joints' position limits.
    pub position_scale: f64,
    /// Conditioning of the damped inverse at this q.
    pub conditioning: Conditioning,
}

/// The whole-twist scale that brings `|v| <= max_linear` and `|omega| <= max_angular`.
pub fn speed_cap_scale(twist: &Vector6<f64>, max_linear: f64, max_angular: f64) -> f64 {
    let lin = twist.fixed_rows::<3>(0).norm();
    let ang = twist.fixed_rows::<3>(3).norm();
    let mut s: f64 = 1.0;
    if lin > max_linear {
        s = s.min(max_linear / lin);
    }
    if ang > max_angular {
        s = s.min(max_angular / ang);
    }
    s
}

/// Maps a hand twist to joint velocities: qd = J^T (J J^T + lambda^2 I)^-1 R6 V
/// ([`Robot::joint_velocities_from_twist`]), then scales the whole command so that
///
/// 1. the hand's linear and angular speeds stay under their caps,
/// 2. it slows down near singularities (scale max(w / w_slow, min) below w_slow),
/// 3. no joint exceeds its URDF velocity limit,
/// 4. no joint crosses its position limit: a joint approaches `limit - margin` no faster than
///    (distance left) / `joint_limit_horizon`, so the distance shrinks geometrically and never
///    reaches zero (continuous joints have no position limit).
///
/// Scaling the whole vector, never clipping joints one by one, keeps the hand on its path. The
/// price: one joint at its limit stops the whole hand until the command turns away from it.
///
/// ```
/// use tg_controller::{ControllerParams, JointVelocityMapper};
/// use tg_kinematics::{nalgebra::Vector6, Frame, Robot};
/// let robot = Robot::mico();
/// let mut mapper = JointVelocityMapper::new(robot.clone(), &ControllerParams::default(), 1000.0).unwrap();
/// let q = [4.8, 2.9, 1.0, 4.2, 1.4, 1.3];
/// let twist = Vector6::new(0.0, 0.0, 0.01, 0.0, 0.0, 0.0); // 1 cm/s along hand z
/// let mut qd = [0.0; 6];
/// let report = mapper.map(&q, &twist, &mut qd).unwrap();
/// assert_eq!(report.scale, 1.0);
/// let j = robot.jacobian(&q, Frame::Hand, &mut robot.workspace()).unwrap().clone();
/// let realised = j * tg_kinematics::nalgebra::DVector::from_column_slice(&qd);
/// assert!((realised - tg_kinematics::nalgebra::DVector::from_column_slice(twist.as_slice())).norm() < 1e-9);
/// ```
#[derive(Debug, Clone)]
pub struct JointVelocityMapper {
    robot: Robot,
    ws: Workspace,
    damping: Damping,
    max_linear_speed: f64,
    max_angular_speed: f64,
    slow_manipulability: f64,
    min_singular_scale: f64,
    margin: f64,
    /// max(horizon, dt): a horizon shorter than a tick could step past the limit.
    horizon: f64,
    lower: Vec<f64>,
    upper: Vec<f64>,
    velocity_limit: Vec<f64>,
}

impl JointVelocityMapper {
    /// A mapper for `robot` with `params.damping` and `params.safety`, at `rate_hz`.
    ///
    /// # Errors
    /// Invalid parameters or rate.
    pub fn new(
        robot: Robot,
        params: &ControllerParams,
        rate_hz: f64,
    ) -> Result<Self, ControllerError> {
        params.validate()?;
        check_rate(rate_hz)?;
        let s = &params.safety;
        let joints = robot.joints();
        Ok(JointVelocityMapper {
            ws: robot.workspace(),
            damping: params.damping.damping(),
            max_linear_speed: s.max_linear_speed,
            max_angular_speed: s.max_angular_speed,
            slow_manipulability: s.slow_manipulability,
            min_singular_scale: s.min_singular_scale,
            margin: s.joint_limit_margin,
            horizon: s.joint_limit_horizon.max(1.0 / rate_hz),
            lower: joints.iter().map(|j| j.limits.lower).collect(),
            upper: joints.iter().map(|j| j.limits.upper).collect(),
            velocity_limit: joints.iter().map(|j| j.limits.velocity).collect(),
            robot,
        })
    }

    /// Joint velocities (rad/s) into `qd_out` that realise `twist_hand` (hand frame, `[v; omega]`
    /// about the hand origin) at joint angles `q`, scaled as described on the type.
    ///
    /// # Errors
    /// [`ControllerError::Input`]: `q` or `qd_out` of the wrong length, non-finite `q` or twist.
    pub fn map(
        &mut self,
        q: &[f64],
        twist_hand: &Vector6<f64>,
        qd_out: &mut [f64],
    ) -> Result<MappingReport, ControllerError> {
        let n = self.robot.dof();
        let checked = check_slice("q", q, n)
            .and(check_slice("twist_hand", twist_hand.as_slice(), 6))
            .and(if qd_out.len() == n {
                Ok(())
            } else {
                Err(crate::FaultReason::WrongLength {
                    argument: "qd_out",
                    expected: n,
                    actual: qd_out.len(),
                })
            });
        checked.map_err(|reason| ControllerError::Input { reason })?;
        Ok(self.map_checked(q, twist_hand, qd_out))
    }

    /// [`JointVelocityMapper::map`] for inputs already checked.
    pub(crate) fn map_checked(
        &mut self,
        q: &[f64],
        twist_hand: &Vector6<f64>,
        qd_out: &mut [f64],
    ) -> MappingReport {
        let speed_scale =
            speed_cap_scale(twist_hand, self.max_linear_speed, self.max_angular_speed);
        let twist = twist_hand * speed_scale;
        match self.robot.joint_velocities_from_twist(
            q,
            &twist,
            Frame::Hand,
            &self.damping,
            &mut self.ws,
            qd_out,
        ) {
            Ok(conditioning) => self.limit(q, twist, speed_scale, conditioning, qd_out),
            Err(_) => {
                // Unreachable after the checks; a zero command is the safe answer anyway.
                qd_out.fill(0.0);
                MappingReport::default()
            }
        }
    }

    /// The same map, reusing the damped inverse the estimator factored this tick at the same q:
    /// with A = J J^T + lambda^2 I and the wrench map M = A^-1 J, the twist map is
    /// J^T A^-1 = M^T, so qd = M^T R6 V. This saves the second factorisation per tick.
    pub(crate) fn map_with_wrench_map(
        &self,
        q: &[f64],
        twist_hand: &Vector6<f64>,
        hand_pose: &Isometry3<f64>,
        wrench_map: &Matrix6xX<f64>,
        conditioning: Conditioning,
        qd_out: &mut [f64],
    ) -> MappingReport {
        let speed_scale =
            speed_cap_scale(twist_hand, self.max_linear_speed, self.max_angular_speed);
        let twist = twist_hand * speed_scale;
        let v = hand_pose.rotation * twist.fixed_rows::<3>(0).into_owned();
        let w = hand_pose.rotation * twist.fixed_rows::<3>(3).into_owned();
        let twist_base = Vector6::new(v.x, v.y, v.z, w.x, w.y, w.z);
        for (out, col) in qd_out.iter_mut().zip(wrench_map.column_iter()) {
            *out = col.dot(&twist_base);
        }
        self.limit(q, twist, speed_scale, conditioning, qd_out)
    }

    /// The scalings after the speed cap, shared by both ways of getting the raw qd.
    fn limit(
        &self,
        q: &[f64],
        twist: Vector6<f64>,
        speed_scale: f64,
        conditioning: Conditioning,
        qd_out: &mut [f64],
    ) -> MappingReport {
        let w = conditioning.manipulability;
        let singular_scale = if w < self.slow_manipulability {
            (w / self.slow_manipulability).max(self.min_singular_scale)
        } else {
            1.0
        };
        let mut velocity_scale: f64 = 1.0;
        for (qd, limit) in qd_out.iter().zip(&self.velocity_limit) {
            let speed = (qd * singular_scale).abs();
            if speed > *limit {
                velocity_scale = velocity_scale.min(limit / speed);
            }
        }
        let so_far = singular_scale * velocity_scale;
        let mut position_scale: f64 = 1.0;
        for i in 0..qd_out.len() {
            let qd = qd_out[i] * so_far;
            let room = if qd > 0.0 {
                self.upper[i] - self.margin - q[i]
            } else if qd < 0.0 {
                q[i] - (self.lower[i] + self.margin)
            } else {
                continue;
            };
            // Continuous joints: room is infinite and never binds.
            let allowed = room.max(0.0) / self.horizon;
            if qd.abs() > allowed {
                position_scale = position_scale.min(allowed / qd.abs());
            }
        }
        let joint_scale = so_far * position_scale;
        for qd in qd_out.iter_mut() {
            *qd *= joint_scale;
        }
        MappingReport {
            twist_hand: twist * joint_scale,
            scale: speed_scale * joint_scale,
            speed_scale,
            singular_scale,
            velocity_scale,
            position_scale,
            conditioning,
        }
    }

    /// The robot.
    pub fn robot(&self) -> &Robot {
        &self.robot
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn reusing_the_estimators_inverse_gives_the_same_command() {
        let robot = Robot::mico();
        let params = ControllerParams::default();
        let damping = params.damping.damping();
        let mut mapper = JointVelocityMapper::new(robot.clone(), &params, 1000.0).unwrap();
        let mut ws = robot.workspace();
        let twist = Vector6::new(0.004, -0.003, 0.0055, 0.02, -0.01, -0.06);
        // A regular pose and one near the stretched-up singularity, where damping is applied.
        for q in [
            [4.8, 3.3, 1.3, 4.2, 1.4, 1.3],
            [3.1, 3.1, 3.2, 3.1, 3.2, 3.1],
        ] {
            let solve = robot
                .wrench_from_torques_with_uncertainty(&q, &[0.1; 6], &[0.05; 6], &damping, &mut ws)
                .unwrap();
            let mut a = [0.0; 6];
            let mut b = [0.0; 6];
            let ra = mapper.map_checked(&q, &twist, &mut a);
            let rb = mapper.map_with_wrench_map(
                &q,
                &twist,
                &solve.hand_pose(),
                solve.wrench_map,
                solve.estimate.conditioning,
                &mut b,
            );
            for i in 0..6 {
                assert!(
                    (a[i] - b[i]).abs() < 1e-9 * (1.0 + a[i].abs()),
                    "{a:?} vs {b:?}"
                );
            }
            assert_eq!(ra.conditioning, rb.conditioning);
            assert!((ra.scale - rb.scale).abs() < 1e-12);
            if q[0] == 3.1 {
                assert!(ra.conditioning.near_singular, "{:?}", ra.conditioning);
            }
        }
    }
}
