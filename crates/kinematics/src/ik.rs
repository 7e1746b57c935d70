//! Inverse kinematics of the hand pose by damped Newton iterations, for placing the arm (a
//! simulation's start pose, a real arm's pre-grasp pose). Not meant for the 1 kHz loop.

use nalgebra::{Isometry3, Vector6};

use crate::algorithms::{Damping, Frame};
use crate::error::{check_input, KinematicsError};
use crate::robot::{Robot, Workspace};

/// Options of [`Robot::inverse_kinematics`].
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct IkOptions {
    /// Iteration limit.
    pub max_iterations: usize,
    /// Position tolerance, m.
    pub position_tolerance: f64,
    /// Rotation tolerance, rad.
    pub rotation_tolerance: f64,
    /// Largest joint step per iteration, rad (or m).
    pub max_step: f64,
    /// Damping of the least-squares step.
    pub damping: Damping,
}

impl Default for IkOptions {
    fn default() -> Self {
        IkOptions {
            max_iterations: 200,
            position_tolerance: 1e-6,
            rotation_tolerance: 1e-6,
            max_step: 0.2,
            damping: Damping {
                manipulability_threshold: 1e-4,
                max_damping: 1e-2,
            },
        }
    }
}

/// Outcome of a converged inverse-kinematics solve.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct IkReport {
    /// Iterations used.
    pub iterations: usize,
    /// Remaining position error, m.
    pub position_error: f64,
    /// Remaining rotation error, rad.
    pub rotation_error: f64,
}

impl Robot {
    /// Finds joint positions that put the hand frame at `target` (a pose in the base frame),
    /// starting from `q_seed` and staying within the joint limits. The result is written to `q_out`.
    ///
    /// # Errors
    /// Bad input lengths or values, a workspace of another robot
    /// ([`KinematicsError::ForeignWorkspace`]), or [`KinematicsError::IkNotConverged`] with the
    /// remaining error.
    pub fn inverse_kinematics(
        &self,
        target: &Isometry3<f64>,
        q_seed: &[f64],
        options: &IkOptions,
        ws: &mut Workspace,
        q_out: &mut [f64],
    ) -> Result<IkReport, KinematicsError> {
        self.check_workspace(ws)?;
        let n = self.dof();
        check_input("q_seed", q_seed, n)?;
        if q_out.len() != n {
            return Err(KinematicsError::DimensionMismatch {
                argument: "q_out",
                expected: n,
                actual: q_out.len(),
            });
        }
        q_out.copy_from_slice(q_seed);
        self.clamp_to_limits(q_out);
        let mut step = vec![0.0; n];
        let mut report = IkReport {
            iterations: 0,
            position_error: f64::INFINITY,
            rotation_error: f64::INFINITY,
        };
        for iteration in 0..=options.max_iterations {
            let pose = self.forward(q_out, ws)?;
            let dp = target.translation.vector - pose.translation.vector;
            let dr = (target.rotation * pose.rotation.inverse()).scaled_axis();
            report = IkReport {
                iterations: iteration,
                position_error: dp.norm(),
                rotation_error: dr.norm(),
            };
            if report.position_error < options.position_tolerance
                && report.rotation_error < options.rotation_tolerance
            {
                return Ok(report);
            }
            let error = Vector6::new(dp.x, dp.y, dp.z, dr.x, dr.y, dr.z);
            self.joint_velocities_from_twist(
                q_out,
                &error,
                Frame::Base,
                &options.damping,
                ws,
                &mut step,
            )?;
            let largest = step.iter().fold(0.0_f64, |m, s| m.max(s.abs()));
            let scale = if largest > options.max_step {
                options.max_step / largest
            } else {
                1.0
            };
            for (qi, si) in q_out.iter_mut().zip(&step) {
                *qi += si * scale;
            }
            self.clamp_to_limits(q_out);
        }
        Err(KinematicsError::IkNotConverged {
            iterations: report.iterations,
            position_error: report.position_error,
            rotation_error: report.rotation_error,
        })
    }
}
