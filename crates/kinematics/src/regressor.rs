//! Rigid-body dynamics linear in the inertial parameters: tau = Y(q, qd, qdd) theta, the form
//! dynamic identification fits (Gaz et al., RA-L 2019, Sec. III; Khalil and Dombre, ch. 12).
//!
//! theta holds ten parameters per body (the body moved by joint i, in joint i's frame, axis z):
//! `[m, m c_x, m c_y, m c_z, I_xx, I_xy, I_yy, I_xz, I_yz, I_zz]`, the inertia taken about the
//! joint frame's origin (not the centre of mass), Pinocchio's `toDynamicParameters` order.
//! In these parameters the Newton-Euler equations are linear, so a fitted theta that is not
//! physically consistent (a negative mass, say) still gives well-defined torques.

use nalgebra::{Matrix3, Vector3};

use crate::algorithms::check_len;
use crate::error::{check_input, check_output, KinematicsError};
use crate::robot::{Robot, Workspace};

/// Number of inertial parameters per body.
pub const PARAMS_PER_BODY: usize = 10;

/// The symmetric basis matrix of inertia entry `p` (0..6: xx, xy, yy, xz, yz, zz).
fn inertia_basis(p: usize) -> Matrix3<f64> {
    let (r, c) = [(0, 0), (0, 1), (1, 1), (0, 2), (1, 2), (2, 2)][p];
    let mut e = Matrix3::zeros();
    e[(r, c)] = 1.0;
    e[(c, r)] = 1.0;
    e
}

fn inertia_from(theta: &[f64]) -> Matrix3<f64> {
    let (xx, xy, yy, xz, yz, zz) = (theta[0], theta[1], theta[2], theta[3], theta[4], theta[5]);
    Matrix3::new(xx, xy, xz, xy, yy, yz, xz, yz, zz)
}

impl Robot {
    /// The URDF's inertial parameters, `10 n` values (see the module docs for the order): the
    /// prior an identification starts from, and `theta` for which
    /// [`Robot::inverse_dynamics_with_parameters`] equals [`Robot::inverse_dynamics`].
    ///
    /// ```
    /// use tg_kinematics::Robot;
    /// let robot = Robot::mico();
    /// let theta = robot.inertial_parameters();
    /// assert_eq!(theta.len(), 60);
    /// assert_eq!(theta[0], robot.body_inertial(0).unwrap().mass);
    /// ```
    pub fn inertial_parameters(&self) -> Vec<f64> {
        let mut out = Vec::with_capacity(PARAMS_PER_BODY * self.dof());
        for k in &self.model.kernels {
            let (m, c) = (k.mass, k.com);
            // Parallel axes: I_o = I_c + m (|c|^2 1 - c c^T).
            let io = k.inertia + (Matrix3::identity() * c.norm_squared() - c * c.transpose()) * m;
            out.extend_from_slice(&[
                m,
                m * c.x,
                m * c.y,
                m * c.z,
                io[(0, 0)],
                io[(0, 1)],
                io[(1, 1)],
                io[(0, 2)],
                io[(1, 2)],
                io[(2, 2)],
            ]);
        }
        out
    }

    /// The forward pass of Newton-Euler: each body's angular velocity, angular acceleration
    /// and origin acceleration (gravity included as a base acceleration -g), in the body's own
    /// frame, into `ws.vec_b`, `ws.vec_c`, `ws.vec_d`.
    fn body_motion(&self, q: &[f64], qd: &[f64], qdd: &[f64], ws: &mut Workspace) {
        self.forward_unchecked(q, ws);
        let mut omega = Vector3::zeros();
        let mut alpha = Vector3::zeros();
        let mut acc = -self.model.gravity;
        let mut prev = Vector3::zeros();
        for (i, k) in self.model.kernels.iter().enumerate() {
            let z = ws.rot[i].column(2).into_owned();
            let r = ws.pos[i] - prev;
            acc += alpha.cross(&r) + omega.cross(&omega.cross(&r));
            if k.prismatic {
                acc += z * qdd[i] + omega.cross(&z) * (2.0 * qd[i]);
            } else {
                alpha += z * qdd[i] + omega.cross(&z) * qd[i];
                omega += z * qd[i];
            }
            prev = ws.pos[i];
            let r_t = ws.rot[i].transpose();
            ws.vec_b[i] = r_t * omega;
            ws.vec_c[i] = r_t * alpha;
            ws.vec_d[i] = r_t * acc;
        }
    }

    /// Inverse dynamics with the inertial parameters `theta` (`10 n` values, see the module
    /// docs) in place of the URDF's: tau = Y(q, qd, qdd) theta, computed by Newton-Euler in
    /// O(n) without forming Y. Allocation-free.
    ///
    /// ```
    /// use tg_kinematics::Robot;
    /// let robot = Robot::mico();
    /// let mut ws = robot.workspace();
    /// let (q, qd, qdd) = ([4.8, 2.9, 1.0, 4.2, 1.4, 1.3], [0.3; 6], [-0.5; 6]);
    /// let (mut a, mut b) = ([0.0; 6], [0.0; 6]);
    /// robot.inverse_dynamics(&q, &qd, &qdd, &mut ws, &mut a).unwrap();
    /// let theta = robot.inertial_parameters();
    /// robot.inverse_dynamics_with_parameters(&q, &qd, &qdd, &theta, &mut ws, &mut b).unwrap();
    /// assert!(a.iter().zip(&b).all(|(x, y)| (x - y).abs() < 1e-9));
    /// ```
    ///
    /// # Errors
    /// Inputs of the wrong length or non-finite (`theta` included);
    /// [`KinematicsError::NonFiniteOutput`] on overflow; a workspace of another robot.
    pub fn inverse_dynamics_with_parameters(
        &self,
        q: &[f64],
        qd: &[f64],
        qdd: &[f64],
        theta: &[f64],
        ws: &mut Workspace,
        out: &mut [f64],
    ) -> Result<(), KinematicsError> {
        self.check_workspace(ws)?;
        let n = self.dof();
        check_input("q", q, n)?;
        check_input("qd", qd, n)?;
        check_input("qdd", qdd, n)?;
        check_input("theta", theta, PARAMS_PER_BODY * n)?;
        check_len("out", out, n)?;
        self.body_motion(q, qd, qdd, ws);
        let mut force = Vector3::zeros();
        let mut moment = Vector3::zeros();
        let mut next_origin = Vector3::zeros();
        for i in (0..n).rev() {
            let p = &theta[PARAMS_PER_BODY * i..PARAMS_PER_BODY * (i + 1)];
            let (w, a, acc) = (ws.vec_b[i], ws.vec_c[i], ws.vec_d[i]);
            let h = Vector3::new(p[1], p[2], p[3]);
            let inertia = inertia_from(&p[4..]);
            let f_local = acc * p[0] + a.cross(&h) + w.cross(&w.cross(&h));
            let n_local = inertia * a + w.cross(&(inertia * w)) + h.cross(&acc);
            let rot = ws.rot[i];
            let origin = ws.pos[i];
            moment += (next_origin - origin).cross(&force);
            moment += rot * n_local;
            force += rot * f_local;
            next_origin = origin;
            let z = rot.column(2);
            out[i] = if self.model.kernels[i].prismatic {
                z.dot(&force)
            } else {
                z.dot(&moment)
            };
        }
        check_output("tau", out)
    }

    /// The dynamics regressor Y(q, qd, qdd): `out` is `n x 10 n`, row-major (row = joint,
    /// column = parameter of [`Robot::inertial_parameters`]), so that
    /// tau = Y theta. Gravity is in it (the base accelerates at -g). Allocation-free.
    ///
    /// # Errors
    /// Inputs of the wrong length or non-finite; `out` not of `10 n^2` values;
    /// [`KinematicsError::NonFiniteOutput`] on overflow; a workspace of another robot.
    pub fn dynamics_regressor(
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
        let cols = PARAMS_PER_BODY * n;
        check_len("out", out, n * cols)?;
        self.body_motion(q, qd, qdd, ws);
        out.fill(0.0);
        for i in 0..n {
            let (w, a, acc) = (ws.vec_b[i], ws.vec_c[i], ws.vec_d[i]);
            let rot = ws.rot[i];
            for p in 0..PARAMS_PER_BODY {
                let (f_local, n_local) = match p {
                    0 => (acc, Vector3::zeros()),
                    1..=3 => {
                        let mut e = Vector3::zeros();
                        e[p - 1] = 1.0;
                        (a.cross(&e) + w.cross(&w.cross(&e)), e.cross(&acc))
                    }
                    _ => {
                        let e = inertia_basis(p - 4);
                        (Vector3::zeros(), e * a + w.cross(&(e * w)))
                    }
                };
                let (f, m) = (rot * f_local, rot * n_local);
                for j in 0..=i {
                    let z = ws.rot[j].column(2);
                    let v = if self.model.kernels[j].prismatic {
                        z.dot(&f)
                    } else {
                        z.dot(&(m + (ws.pos[i] - ws.pos[j]).cross(&f)))
                    };
                    out[j * cols + PARAMS_PER_BODY * i + p] = v;
                }
            }
        }
        check_output("regressor", out)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Y theta_urdf is the URDF's Newton-Euler torque, and each column of Y is the torque of
    /// a unit parameter alone, at motions where every term (gravity, Coriolis, inertia) counts.
    #[test]
    fn the_regressor_times_the_urdf_parameters_is_newton_euler() {
        let robot = Robot::mico();
        let mut ws = robot.workspace();
        let theta = robot.inertial_parameters();
        let n = robot.dof();
        let mut y = vec![0.0; n * 10 * n];
        for k in 0..20 {
            let s = k as f64 * 0.41;
            let q: Vec<f64> = (0..n).map(|j| 3.0 + (s + j as f64).sin()).collect();
            let qd: Vec<f64> = (0..n).map(|j| 1.5 * (1.3 * s + j as f64).cos()).collect();
            let qdd: Vec<f64> = (0..n).map(|j| 4.0 * (0.7 * s - j as f64).sin()).collect();
            let mut rnea = vec![0.0; n];
            robot
                .inverse_dynamics(&q, &qd, &qdd, &mut ws, &mut rnea)
                .unwrap();
            robot
                .dynamics_regressor(&q, &qd, &qdd, &mut ws, &mut y)
                .unwrap();
            let mut lin = vec![0.0; n];
            robot
                .inverse_dynamics_with_parameters(&q, &qd, &qdd, &theta, &mut ws, &mut lin)
                .unwrap();
            for j in 0..n {
                let yt: f64 = (0..10 * n).map(|c| y[j * 10 * n + c] * theta[c]).sum();
                assert!(
                    (yt - rnea[j]).abs() < 1e-9,
                    "joint {j}: {yt} vs {}",
                    rnea[j]
                );
                assert!((lin[j] - rnea[j]).abs() < 1e-9);
            }
            // A column is the torque of that parameter alone.
            for c in [0, 13, 25, 47, 59] {
                let mut unit = vec![0.0; 10 * n];
                unit[c] = 1.0;
                robot
                    .inverse_dynamics_with_parameters(&q, &qd, &qdd, &unit, &mut ws, &mut lin)
                    .unwrap();
                for j in 0..n {
                    assert!((lin[j] - y[j * 10 * n + c]).abs() < 1e-9);
                }
            }
        }
    }

    #[test]
    fn bad_inputs_are_typed_errors() {
        let robot = Robot::mico();
        let mut ws = robot.workspace();
        let mut out = vec![0.0; 6];
        let err = robot
            .inverse_dynamics_with_parameters(
                &[0.0; 6], &[0.0; 6], &[0.0; 6], &[0.0; 59], &mut ws, &mut out,
            )
            .unwrap_err();
        assert!(err.to_string().contains("theta"), "{err}");
        let mut short = vec![0.0; 10];
        let err = robot
            .dynamics_regressor(&[0.0; 6], &[0.0; 6], &[f64::NAN; 6], &mut ws, &mut short)
            .unwrap_err();
        assert!(err.to_string().contains("qdd"), "{err}");
    }
}
