//! The joint-space dynamics beside inverse dynamics: the mass matrix M(q) and the velocity
//! product C(q, qd) qd, what a generalized momentum observer needs (p = M(q) qd). Neither
//! allocates: both run on the [`Workspace`] and write into the caller's slice.
//!
//! The mass matrix comes from the composite-rigid-body algorithm (Walker and Orin 1982;
//! Featherstone, "Rigid Body Dynamics Algorithms", ch. 6), written in the base frame: one
//! backward sweep accumulates each subtree's mass, first moment and rotational inertia about
//! the base origin, and M_ij (i <= j) is joint i's share of the momentum that a unit velocity
//! of joint j gives subtree j. n columns of RNEA(q, 0, e_j) would give the same matrix (the
//! tests check it against RNEA) at the cost of n full sweeps.
//!
//! The term C(q, qd)^T qd of the continuous-time observer is not computed: the observer in
//! `tg-controller` (`momentum.rs`) is discretised on momentum differences, where
//! p_k - p_{k-1} minus the integral of Mdot qd over the step is, to second order,
//! (M_k + M_{k-1}) / 2 (qd_k - qd_{k-1}); what is left of the Coriolis term is the velocity
//! product C qd, which RNEA gives directly ([`Robot::coriolis_torques`]).

use nalgebra::{Matrix3, Vector3};

use crate::algorithms::check_len;
use crate::error::{check_input, check_output, KinematicsError};
use crate::robot::{Robot, Workspace};

impl Robot {
    /// The joint-space mass (inertia) matrix M(q), n x n, symmetric positive definite, written
    /// into `out` (n^2 values, column-major; being symmetric, row-major reads the same).
    /// Kinetic energy is qd^T M qd / 2; RNEA(q, qd, qdd) = M qdd + C(q, qd) qd + g(q).
    ///
    /// ```
    /// use tg_kinematics::Robot;
    /// let robot = Robot::mico();
    /// let mut ws = robot.workspace();
    /// let mut m = [0.0; 36];
    /// robot.mass_matrix(&[4.8, 2.9, 1.0, 4.2, 1.4, 1.3], &mut ws, &mut m).unwrap();
    /// assert!((0..6).all(|i| m[i * 6 + i] > 0.0));
    /// assert_eq!(m[1], m[6]);
    /// ```
    ///
    /// # Errors
    /// `q` non-finite or of the wrong length, `out` not of n^2 values;
    /// [`KinematicsError::NonFiniteOutput`] on overflow; a workspace of another robot
    /// ([`KinematicsError::ForeignWorkspace`]).
    pub fn mass_matrix(
        &self,
        q: &[f64],
        ws: &mut Workspace,
        out: &mut [f64],
    ) -> Result<(), KinematicsError> {
        self.check_workspace(ws)?;
        let n = self.dof();
        check_input("q", q, n)?;
        check_len("out", out, n * n)?;
        self.forward_unchecked(q, ws);
        // Backward sweep: subtree j's mass, first moment h = sum m c and rotational inertia
        // about the base origin J_O = sum (R I R^T + m (|c|^2 1 - c c^T)), base frame.
        let mut mass = 0.0;
        let mut moment = Vector3::zeros();
        let mut inertia = Matrix3::zeros();
        for (j, k) in self.model.kernels.iter().enumerate().rev() {
            let rot = &ws.rot[j];
            let c = ws.pos[j] + rot * k.com;
            mass += k.mass;
            moment += c * k.mass;
            inertia += rot * k.inertia * rot.transpose()
                + (Matrix3::identity() * c.norm_squared() - c * c.transpose()) * k.mass;
            // The subtree's momentum for a unit velocity of joint j: angular velocity w and the
            // velocity v of the point at the base origin moving with the subtree.
            let z = ws.rot[j].column(2).into_owned();
            let (w, v) = if k.prismatic {
                (Vector3::zeros(), z)
            } else {
                (z, ws.pos[j].cross(&z))
            };
            let linear = v * mass + w.cross(&moment);
            let angular = inertia * w + moment.cross(&v);
            // Joint i <= j moves with its own unit twist: its share is the power of the momentum.
            for (i, ki) in self.model.kernels.iter().enumerate().take(j + 1) {
                let zi = ws.rot[i].column(2);
                let m_ij = if ki.prismatic {
                    zi.dot(&linear)
                } else {
                    zi.dot(&(angular - ws.pos[i].cross(&linear)))
                };
                out[j * n + i] = m_ij;
                out[i * n + j] = m_ij;
            }
        }
        check_output("mass_matrix", out)
    }

    /// The velocity product C(q, qd) qd (Coriolis and centrifugal torques, no gravity), N m:
    /// RNEA(q, qd, 0) with the base at rest.
    ///
    /// # Errors
    /// Inputs non-finite or of the wrong length; [`KinematicsError::NonFiniteOutput`] on
    /// overflow; a workspace of another robot ([`KinematicsError::ForeignWorkspace`]).
    pub fn coriolis_torques(
        &self,
        q: &[f64],
        qd: &[f64],
        ws: &mut Workspace,
        out: &mut [f64],
    ) -> Result<(), KinematicsError> {
        self.check_workspace(ws)?;
        let n = self.dof();
        check_input("q", q, n)?;
        check_input("qd", qd, n)?;
        check_len("out", out, n)?;
        self.forward_unchecked(q, ws);
        self.rnea_from_frames(|i| qd[i], |_| 0.0, Vector3::zeros(), ws, out);
        check_output("coriolis_torques", out)
    }
}
