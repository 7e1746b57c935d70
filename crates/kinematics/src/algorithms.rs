//! The kernels: forward kinematics, Jacobians, gravity, inverse dynamics, and the damped static
//! maps between joint space and hand wrenches and twists. None allocates.

use nalgebra::{Isometry3, Matrix3, Matrix6, Matrix6xX, Vector3, Vector6};

use crate::error::{check_input, check_output, KinematicsError};
use crate::robot::{to_isometry, JointFrames, Placement, Robot, Workspace};

/// The frame a Jacobian, wrench or twist is expressed in. The reference point is always the
/// origin of the hand (tip) frame.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
pub enum Frame {
    /// Axes of the base frame.
    #[default]
    Base,
    /// Axes of the hand (tip) frame.
    Hand,
}

/// How the damped least-squares inverse reacts to the conditioning of the Jacobian.
///
/// The damping follows Nakamura and Hanafusa (1986): with manipulability
/// w = sqrt(det(J J^T)), lambda^2 = `max_damping` * (1 - w / `manipulability_threshold`)^2 when
/// w < threshold, else 0. Away from singularities the inverse is exact (the paper's eq. 9); near
/// them it stays bounded.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Damping {
    /// Manipulability below which damping starts. Units m^3 for a 6-joint arm. The default,
    /// 1e-4, is about the 3rd percentile of the Mico's manipulability over its joint range (median
    /// 3.6e-3), so ordinary poses are solved exactly.
    pub manipulability_threshold: f64,
    /// lambda^2 at a singularity.
    pub max_damping: f64,
}

impl Default for Damping {
    fn default() -> Self {
        Damping {
            manipulability_threshold: 1e-4,
            max_damping: 1e-3,
        }
    }
}

/// Conditioning of the last damped solve, reported with every wrench and twist.
#[derive(Clone, Copy, Debug, PartialEq, Default)]
pub struct Conditioning {
    /// w = sqrt(det(J J^T)); 0 at a singularity.
    pub manipulability: f64,
    /// The lambda^2 that was applied.
    pub damping: f64,
    /// An estimate of the condition number of J: sqrt(max/min) of the pivots of the Cholesky
    /// factor of J J^T (a lower bound of the true value; infinite at a singularity).
    pub condition_estimate: f64,
    /// True when damping was applied: the result is approximate and should be trusted less.
    pub near_singular: bool,
}

/// A wrench estimated from joint torques.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct WrenchEstimate {
    /// [f; tau] in the base frame, about the hand origin (N, N m).
    pub base: Vector6<f64>,
    /// [f; tau] in the hand frame, about the hand origin (N, N m).
    pub hand: Vector6<f64>,
    /// How well-posed the solve was.
    pub conditioning: Conditioning,
}

/// What [`Robot::wrench_from_torques_with_uncertainty`] computed at one `q`: the estimate, its
/// uncertainty, the damped map it solved with and the hand pose. The map is borrowed from the
/// workspace the call filled, so it cannot outlive the call's borrow nor be read after another
/// call.
#[derive(Clone, Copy, Debug)]
pub struct WrenchWithUncertainty<'w> {
    /// The wrench, as [`Robot::wrench_from_torques`] gives it.
    pub estimate: WrenchEstimate,
    /// Standard deviation of each hand-frame wrench component (N, N m).
    pub std_hand: Vector6<f64>,
    /// The damped map M = (J J^T + lambda^2 I)^-1 J (6 x n, base frame) from joint torques to
    /// the base-frame wrench: F_base = M tau. Column i is the base wrench per unit torque at
    /// joint i; M^T is also the damped inverse that maps a base twist to joint velocities.
    pub wrench_map: &'w Matrix6xX<f64>,
    hand: Placement,
}

impl WrenchWithUncertainty<'_> {
    /// Pose of the hand frame in the base frame at the call's `q` (what [`Robot::forward`]
    /// returns there).
    pub fn hand_pose(&self) -> Isometry3<f64> {
        to_isometry(&self.hand)
    }
}

/// Rotates a `[linear; angular]` 6-vector by `r` (both halves).
pub fn rotate6(r: &Matrix3<f64>, v: &Vector6<f64>) -> Vector6<f64> {
    let lin = r * v.fixed_rows::<3>(0);
    let ang = r * v.fixed_rows::<3>(3);
    Vector6::new(lin.x, lin.y, lin.z, ang.x, ang.y, ang.z)
}

impl Robot {
    /// Forward kinematics: the pose of the hand (tip) frame in the base frame.
    /// [`Robot::joint_frames`] returns every joint frame as well.
    ///
    /// # Errors
    /// `q` of the wrong length or non-finite; a workspace of another robot
    /// ([`KinematicsError::ForeignWorkspace`]).
    pub fn forward(
        &self,
        q: &[f64],
        ws: &mut Workspace,
    ) -> Result<Isometry3<f64>, KinematicsError> {
        self.check_workspace(ws)?;
        check_input("q", q, self.dof())?;
        self.forward_unchecked(q, ws);
        Ok(to_isometry(&ws.tip))
    }

    /// Forward kinematics with every joint frame: the moving frame of each joint (axis = local
    /// z) and the hand frame, in the base frame, at `q`. The view borrows `ws`.
    ///
    /// # Errors
    /// `q` of the wrong length or non-finite; a workspace of another robot
    /// ([`KinematicsError::ForeignWorkspace`]).
    pub fn joint_frames<'w>(
        &self,
        q: &[f64],
        ws: &'w mut Workspace,
    ) -> Result<JointFrames<'w>, KinematicsError> {
        self.check_workspace(ws)?;
        check_input("q", q, self.dof())?;
        self.forward_unchecked(q, ws);
        let ws: &'w Workspace = ws;
        Ok(JointFrames::new(&ws.rot, &ws.pos, ws.tip))
    }

    pub(crate) fn forward_unchecked(&self, q: &[f64], ws: &mut Workspace) {
        let mut rot = Matrix3::identity();
        let mut pos = Vector3::zeros();
        for (i, k) in self.model.kernels.iter().enumerate() {
            pos += rot * k.origin_pos;
            rot = k.origin_rot.right_multiply(&rot);
            if k.prismatic {
                pos += rot.column(2) * q[i];
                ws.pos[i] = pos;
            } else {
                ws.pos[i] = pos;
                let (s, c) = q[i].sin_cos();
                let c0 = rot.column(0).into_owned();
                let c1 = rot.column(1).into_owned();
                rot.set_column(0, &(c0 * c + c1 * s));
                rot.set_column(1, &(c1 * c - c0 * s));
            }
            ws.rot[i] = rot;
        }
        let tip = &self.model.tip;
        ws.tip = Placement {
            pos: pos + rot * tip.pos,
            rot: rot * tip.rot,
        };
    }

    /// The geometric Jacobian (6 x n, linear rows first) of the hand origin, in the base or the
    /// hand frame: [v; omega] = J qd. The matrix is borrowed from `ws`: clone it to keep it
    /// past the next call.
    ///
    /// # Errors
    /// `q` of the wrong length or non-finite; a workspace of another robot
    /// ([`KinematicsError::ForeignWorkspace`]).
    pub fn jacobian<'w>(
        &self,
        q: &[f64],
        frame: Frame,
        ws: &'w mut Workspace,
    ) -> Result<&'w Matrix6xX<f64>, KinematicsError> {
        self.check_workspace(ws)?;
        check_input("q", q, self.dof())?;
        self.forward_unchecked(q, ws);
        self.jacobian_from_frames(frame, ws);
        Ok(&ws.jacobian)
    }

    fn jacobian_from_frames(&self, frame: Frame, ws: &mut Workspace) {
        let tip = ws.tip.pos;
        let to_hand = ws.tip.rot.transpose();
        for (i, k) in self.model.kernels.iter().enumerate() {
            let z = ws.rot[i].column(2).into_owned();
            let (mut lin, mut ang) = if k.prismatic {
                (z, Vector3::zeros())
            } else {
                (z.cross(&(tip - ws.pos[i])), z)
            };
            if frame == Frame::Hand {
                lin = to_hand * lin;
                ang = to_hand * ang;
            }
            let mut col = ws.jacobian.column_mut(i);
            col.fixed_rows_mut::<3>(0).copy_from(&lin);
            col.fixed_rows_mut::<3>(3).copy_from(&ang);
        }
    }

    /// Gravity torques g(q): the joint torques (N m, or N for prismatic joints) that hold the arm
    /// still against gravity.
    ///
    /// # Errors
    /// `q` or `out` of the wrong length, `q` non-finite; [`KinematicsError::NonFiniteOutput`]
    /// on overflow. A workspace of another robot
    /// ([`KinematicsError::ForeignWorkspace`]).
    pub fn gravity_torques(
        &self,
        q: &[f64],
        ws: &mut Workspace,
        out: &mut [f64],
    ) -> Result<(), KinematicsError> {
        self.check_workspace(ws)?;
        check_input("q", q, self.dof())?;
        check_len("out", out, self.dof())?;
        self.forward_unchecked(q, ws);
        let g = self.model.gravity;
        // Backward sweep of the subtree mass and first moment (both in the base frame).
        let mut mass = 0.0;
        let mut moment = Vector3::zeros();
        for (i, k) in self.model.kernels.iter().enumerate().rev() {
            mass += k.mass;
            moment += (ws.pos[i] + ws.rot[i] * k.com) * k.mass;
            let z = ws.rot[i].column(2);
            out[i] = if k.prismatic {
                -z.dot(&(g * mass))
            } else {
                -z.dot(&(moment - ws.pos[i] * mass).cross(&g))
            };
        }
        check_output("gravity_torques", out)
    }

    /// Inverse dynamics by recursive Newton-Euler: tau = M(q) qdd + C(q, qd) qd + g(q).
    ///
    /// # Errors
    /// Inputs of the wrong length or non-finite; [`KinematicsError::NonFiniteOutput`] when
    /// finite but huge inputs (say 1e308) overflow. A workspace of another robot
    /// ([`KinematicsError::ForeignWorkspace`]).
    pub fn inverse_dynamics(
        &self,
        q: &[f64],
        qd: &[f64],
        qdd: &[f64],
        ws: &mut Workspace,
        out: &mut [f64],
    ) -> Result<(), KinematicsError> {
        self.check_workspace(ws)?;
        let n = self.dof();
        check_input("q", q, n)?;
        check_input("qd", qd, n)?;
        check_input("qdd", qdd, n)?;
        check_len("out", out, n)?;
        self.forward_unchecked(q, ws);
        self.rnea_from_frames(|i| qd[i], |i| qdd[i], -self.model.gravity, ws, out);
        check_output("tau", out)
    }

    /// The paper's wrench estimate (eqs. 9-10): solves tau = J^T F for the wrench F at the hand
    /// origin, F = (J J^T + lambda^2 I)^-1 J tau, and rotates it into the hand frame.
    ///
    /// Sign: if `tau` holds the generalised external torques (the joint torques an external
    /// wrench F on the hand produces, tau = J^T F), the result is that wrench.
    ///
    /// # Errors
    /// Inputs of the wrong length or non-finite; [`KinematicsError::NonFiniteOutput`] when
    /// finite but huge inputs overflow. A workspace of another robot
    /// ([`KinematicsError::ForeignWorkspace`]).
    pub fn wrench_from_torques(
        &self,
        q: &[f64],
        tau: &[f64],
        damping: &Damping,
        ws: &mut Workspace,
    ) -> Result<WrenchEstimate, KinematicsError> {
        self.check_workspace(ws)?;
        check_input("q", q, self.dof())?;
        check_input("tau", tau, self.dof())?;
        self.forward_unchecked(q, ws);
        self.jacobian_from_frames(Frame::Base, ws);
        let (chol, conditioning) = damped_factor(&ws.jacobian, damping);
        let mut base = Vector6::zeros();
        for (col, t) in ws.jacobian.column_iter().zip(tau) {
            base += col * *t;
        }
        chol.solve_mut(&mut base);
        // The hand-frame wrench is a rotation of this one: finite exactly when it is.
        check_output("wrench", base.as_slice())?;
        Ok(WrenchEstimate {
            base,
            hand: rotate6(&ws.tip.rot.transpose(), &base),
            conditioning,
        })
    }

    /// [`Robot::wrench_from_torques`] plus the standard deviation of each hand-frame wrench
    /// component, propagated from independent joint-torque errors of standard deviation
    /// `tau_sigma`: Cov F = R6 M diag(sigma^2) M^T R6^T with M = (J J^T + lambda^2 I)^-1 J.
    /// The result also carries M (base frame, borrowed from `ws`) and the hand pose, for callers
    /// that propagate other torque uncertainties or reuse the damped inverse at the same `q`.
    ///
    /// # Errors
    /// Inputs of the wrong length or non-finite; [`KinematicsError::NonFiniteOutput`] when
    /// finite but huge inputs overflow. A workspace of another robot
    /// ([`KinematicsError::ForeignWorkspace`]).
    pub fn wrench_from_torques_with_uncertainty<'w>(
        &self,
        q: &[f64],
        tau: &[f64],
        tau_sigma: &[f64],
        damping: &Damping,
        ws: &'w mut Workspace,
    ) -> Result<WrenchWithUncertainty<'w>, KinematicsError> {
        self.check_workspace(ws)?;
        check_input("q", q, self.dof())?;
        check_input("tau", tau, self.dof())?;
        check_input("tau_sigma", tau_sigma, self.dof())?;
        self.forward_unchecked(q, ws);
        self.jacobian_from_frames(Frame::Base, ws);
        let (chol, conditioning) = damped_factor(&ws.jacobian, damping);
        let to_hand = ws.tip.rot.transpose();
        let hand = ws.tip;
        let Workspace {
            jacobian,
            wrench_map,
            ..
        } = ws;
        wrench_map.copy_from(jacobian);
        let mut base = Vector6::zeros();
        let mut variance = Vector6::zeros();
        for ((mut col, t), s) in wrench_map.column_iter_mut().zip(tau).zip(tau_sigma) {
            let mut m = Vector6::from(col.fixed_rows::<6>(0));
            chol.solve_mut(&mut m);
            col.copy_from(&m);
            base += m * *t;
            let m_hand = rotate6(&to_hand, &m);
            variance += m_hand.component_mul(&m_hand) * (s * s);
        }
        check_output("wrench", base.as_slice())?;
        check_output("wrench_std", variance.as_slice())?;
        Ok(WrenchWithUncertainty {
            estimate: WrenchEstimate {
                base,
                hand: rotate6(&to_hand, &base),
                conditioning,
            },
            std_hand: variance.map(f64::sqrt),
            wrench_map,
            hand,
        })
    }

    /// Joint velocities that realise a hand twist [v; omega] (m/s, rad/s, about the hand origin),
    /// by the damped least-squares inverse qd = J^T (J J^T + lambda^2 I)^-1 V.
    ///
    /// # Errors
    /// Inputs of the wrong length or non-finite; [`KinematicsError::NonFiniteOutput`] when
    /// finite but huge inputs overflow. A workspace of another robot
    /// ([`KinematicsError::ForeignWorkspace`]).
    pub fn joint_velocities_from_twist(
        &self,
        q: &[f64],
        twist: &Vector6<f64>,
        frame: Frame,
        damping: &Damping,
        ws: &mut Workspace,
        qd_out: &mut [f64],
    ) -> Result<Conditioning, KinematicsError> {
        self.check_workspace(ws)?;
        check_input("q", q, self.dof())?;
        check_input("twist", twist.as_slice(), 6)?;
        check_len("qd_out", qd_out, self.dof())?;
        self.forward_unchecked(q, ws);
        self.jacobian_from_frames(Frame::Base, ws);
        let base_twist = match frame {
            Frame::Base => *twist,
            Frame::Hand => rotate6(&ws.tip.rot, twist),
        };
        let (chol, conditioning) = damped_factor(&ws.jacobian, damping);
        let mut y = base_twist;
        chol.solve_mut(&mut y);
        for (i, out) in qd_out.iter_mut().enumerate() {
            *out = ws.jacobian.column(i).dot(&y);
        }
        check_output("qd", qd_out)?;
        Ok(conditioning)
    }
}

pub(crate) fn check_len(
    argument: &'static str,
    values: &[f64],
    expected: usize,
) -> Result<(), KinematicsError> {
    if values.len() == expected {
        Ok(())
    } else {
        Err(KinematicsError::DimensionMismatch {
            argument,
            expected,
            actual: values.len(),
        })
    }
}

impl Robot {
    /// The recursive Newton-Euler kernel on the frames of the last [`Robot::forward_unchecked`]:
    /// writes into `out` the joint torques for joint velocities `qd(i)`, accelerations `qdd(i)`
    /// and a base accelerating at `base_acc` (-g for gravity, zero without). The velocities and
    /// accelerations are functions of the joint index so that callers pass a unit vector or
    /// zeros without a buffer ([`Robot::mass_matrix`]).
    pub(crate) fn rnea_from_frames(
        &self,
        qd: impl Fn(usize) -> f64,
        qdd: impl Fn(usize) -> f64,
        base_acc: Vector3<f64>,
        ws: &mut Workspace,
        out: &mut [f64],
    ) {
        // Forward pass in the base frame; the base accelerates at -g to account for gravity.
        let mut omega = Vector3::zeros();
        let mut alpha = Vector3::zeros();
        let mut acc = base_acc;
        let mut prev = Vector3::zeros();
        for (i, k) in self.model.kernels.iter().enumerate() {
            let z = ws.rot[i].column(2).into_owned();
            let r = ws.pos[i] - prev;
            acc += alpha.cross(&r) + omega.cross(&omega.cross(&r));
            if k.prismatic {
                // The frame origin slides along z: relative and Coriolis accelerations.
                acc += z * qdd(i) + omega.cross(&z) * (2.0 * qd(i));
            } else {
                alpha += z * qdd(i) + omega.cross(&z) * qd(i);
                omega += z * qd(i);
            }
            prev = ws.pos[i];
            // Force and moment (about the centre of mass) needed by body i.
            let c = ws.rot[i] * k.com;
            let a_c = acc + alpha.cross(&c) + omega.cross(&omega.cross(&c));
            // Euler's equation in the body frame: cheaper than rotating the inertia tensor.
            let r_t = ws.rot[i].transpose();
            let (alpha_local, omega_local) = (r_t * alpha, r_t * omega);
            let spin = k.inertia * omega_local;
            ws.vec_b[i] = a_c * k.mass;
            ws.vec_c[i] = ws.rot[i] * (k.inertia * alpha_local + omega_local.cross(&spin));
            ws.vec_d[i] = c;
        }
        // Backward pass: accumulate the wrench each joint transmits, about its frame origin.
        let mut force = Vector3::zeros();
        let mut moment = Vector3::zeros();
        let mut next_origin = Vector3::zeros();
        for (i, k) in self.model.kernels.iter().enumerate().rev() {
            let origin = ws.pos[i];
            moment += (next_origin - origin).cross(&force);
            moment += ws.vec_c[i] + ws.vec_d[i].cross(&ws.vec_b[i]);
            force += ws.vec_b[i];
            next_origin = origin;
            let z = ws.rot[i].column(2);
            out[i] = if k.prismatic {
                z.dot(&force)
            } else {
                z.dot(&moment)
            };
        }
    }
}

/// The Cholesky factor L (A = L L^T) of a symmetric positive definite 6 x 6 matrix, written out
/// for this one size: nalgebra's generic factorisation costs several times more at 6 x 6, and
/// the wrench estimate runs it every tick.
#[derive(Clone, Copy, Debug)]
struct Cholesky6 {
    l: [[f64; 6]; 6],
}

impl Cholesky6 {
    fn new(a: &Matrix6<f64>) -> Option<Self> {
        let mut l = [[0.0; 6]; 6];
        for j in 0..6 {
            let mut d = a[(j, j)];
            for k in 0..j {
                d -= l[j][k] * l[j][k];
            }
            if !(d > 0.0 && d.is_finite()) {
                return None;
            }
            let ljj = d.sqrt();
            l[j][j] = ljj;
            let inv = 1.0 / ljj;
            for i in j + 1..6 {
                let mut s = a[(i, j)];
                for k in 0..j {
                    s -= l[i][k] * l[j][k];
                }
                l[i][j] = s * inv;
            }
        }
        Some(Cholesky6 { l })
    }

    fn identity() -> Self {
        let mut l = [[0.0; 6]; 6];
        for (i, row) in l.iter_mut().enumerate() {
            row[i] = 1.0;
        }
        Cholesky6 { l }
    }

    fn diagonal(&self) -> [f64; 6] {
        std::array::from_fn(|i| self.l[i][i])
    }

    /// Solves A x = b in place.
    fn solve_mut(&self, b: &mut Vector6<f64>) {
        let l = &self.l;
        for i in 0..6 {
            let mut s = b[i];
            for k in 0..i {
                s -= l[i][k] * b[k];
            }
            b[i] = s / l[i][i];
        }
        for i in (0..6).rev() {
            let mut s = b[i];
            for k in i + 1..6 {
                s -= l[k][i] * b[k];
            }
            b[i] = s / l[i][i];
        }
    }
}

/// Factors J J^T + lambda^2 I with the damping chosen from the manipulability.
fn damped_factor(jacobian: &Matrix6xX<f64>, damping: &Damping) -> (Cholesky6, Conditioning) {
    // J J^T summed column by column: `jacobian.transpose()` would allocate a dynamic matrix.
    let mut a = Matrix6::zeros();
    for col in jacobian.column_iter() {
        a.ger(1.0, &col, &col, 1.0);
    }
    let undamped = Cholesky6::new(&a);
    let (manipulability, condition_estimate) = match &undamped {
        Some(ch) => {
            let d = ch.diagonal();
            let det_sqrt: f64 = d.iter().product();
            let (mx, mn) = d.iter().fold((0.0_f64, f64::INFINITY), |(mx, mn), v| {
                (mx.max(*v), mn.min(*v))
            });
            (
                det_sqrt.max(0.0),
                if mn > 0.0 { mx / mn } else { f64::INFINITY },
            )
        }
        None => (0.0, f64::INFINITY),
    };
    let w0 = damping.manipulability_threshold;
    let lambda2 = if manipulability < w0 {
        damping.max_damping * (1.0 - manipulability / w0).powi(2)
    } else {
        0.0
    };
    let chol = match undamped {
        // Away from singularities the undamped factor is the answer: no second factorisation.
        Some(ch) if lambda2 == 0.0 => ch,
        // A small floor keeps the factorisation defined exactly at a singularity even when
        // damping is configured off.
        _ => Cholesky6::new(&(a + Matrix6::identity() * lambda2))
            .or_else(|| Cholesky6::new(&(a + Matrix6::identity() * (lambda2 + 1e-9))))
            .unwrap_or_else(Cholesky6::identity),
    };
    (
        chol,
        Conditioning {
            manipulability,
            damping: lambda2,
            condition_estimate,
            near_singular: lambda2 > 0.0,
        },
    )
}
