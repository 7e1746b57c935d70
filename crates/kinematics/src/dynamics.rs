//! The joint-space dynamics beside inverse dynamics: the mass matrix M(q) and the velocity
//! product C(q, qd) qd, what a generalized momentum observer needs (p = M(q) qd). Neither
//! allocates: both run on the [`Workspace`] and write into the caller's slice.
//!
//! The mass matrix is built from n passes of the recursive Newton-Euler kernel
//! ([`Robot::inverse_dynamics`]'s own), column j = RNEA(q, 0, e_j) without gravity, rather than
//! by the composite-rigid-body algorithm: it reuses the one kernel the tests already check
//! against the regressor and the simulation, it allocates nothing, and at n <= 7 its O(n^2)
//! cost (n forward-backward sweeps after one forward kinematics) is a few microseconds
//! (`docs/PERFORMANCE.md`), well inside a 1 kHz tick. CRBA would save about half of that.
//!
//! The term C(q, qd)^T qd of the continuous-time observer is not computed: the observer in
//! `tg-controller` (`momentum.rs`) is discretised on momentum differences, where
//! p_k - p_{k-1} minus the integral of Mdot qd over the step is, to second order,
//! (M_k + M_{k-1}) / 2 (qd_k - qd_{k-1}); what is left of the Coriolis term is the velocity
//! product C qd, which RNEA gives directly ([`Robot::coriolis_torques`]).

use nalgebra::Vector3;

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
        for (j, column) in out.chunks_exact_mut(n).enumerate() {
            let unit = |i: usize| if i == j { 1.0 } else { 0.0 };
            self.rnea_from_frames(|_| 0.0, unit, Vector3::zeros(), ws, column);
        }
        // The sweeps give M exactly symmetric but for rounding: make it so.
        for j in 0..n {
            for i in j + 1..n {
                let mean = 0.5 * (out[j * n + i] + out[i * n + j]);
                out[j * n + i] = mean;
                out[i * n + j] = mean;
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
