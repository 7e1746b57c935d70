//! `Arm`: the kinematics and dynamics of a serial arm (tg-kinematics' `Robot` plus a
//! preallocated `Workspace`, lent to one call at a time).

use std::sync::{Mutex, TryLockError};

use numpy::{PyArray1, PyArray2};
use pyo3::prelude::*;
use pyo3::types::PyTuple;
use tg_kinematics::nalgebra::Vector6;
use tg_kinematics::{
    read_urdf_file, Damping, Description, Frame, KinematicsError, Robot, UrdfLimits, Workspace,
};

use crate::arrays::{matrix_out, read_into, vec_out, JointBuf};
use crate::errors::{guard, input_error, kinematics_error, urdf_warning, Checked};

/// Where an arm came from: what `repr` shows and what pickling rebuilds it from.
#[derive(Clone, Debug)]
pub(crate) enum ArmSource {
    Mico,
    Urdf {
        /// The URDF text, so a pickled arm does not depend on the file still existing.
        text: String,
        /// The file it was read from, for `repr` only.
        path: Option<String>,
        base_link: String,
        tip_link: String,
    },
}

/// A serial arm: forward kinematics, Jacobians, gravity, inverse dynamics and the wrench
/// estimate from joint torques.
///
/// Frames: "base" is the base link's frame (z up for the Mico), "hand" the tip link's frame. All
/// Jacobians, wrenches and twists refer to the hand-frame origin, linear part first:
/// wrenches are [f_x, f_y, f_z, tau_x, tau_y, tau_z] (N, N m), twists [v; omega] (m/s, rad/s).
/// Arrays are float64 numpy arrays; joint vectors have `dof` entries.
///
/// `Arm()` with no argument is the bundled Kinova Mico, the same as `Arm.mico()`.
///
/// An arm is immutable and can be shared by threads: each call computes in a preallocated
/// workspace, or in one of its own when another thread's call is using that one.
///
/// Example:
///     >>> import numpy as np, tactile_grasp as tg
///     >>> arm = tg.Arm.mico()
///     >>> q = np.array([4.8, 2.9, 1.0, 4.2, 1.4, 1.3])
///     >>> arm.forward(q).shape, arm.jacobian(q, frame="hand").shape
///     ((4, 4), (6, 6))
#[pyclass(module = "tactile_grasp", frozen, from_py_object)]
#[derive(Debug)]
pub struct Arm {
    pub(crate) robot: Robot,
    /// The workspace of the calls (the robot is immutable data; this is its only scratch).
    ws: Mutex<Workspace>,
    pub(crate) source: ArmSource,
}

impl Clone for Arm {
    fn clone(&self) -> Self {
        Arm::from_robot(self.robot.clone(), self.source.clone())
    }
}

impl Arm {
    pub(crate) fn from_robot(robot: Robot, source: ArmSource) -> Self {
        let ws = Mutex::new(robot.workspace());
        Arm { robot, ws, source }
    }

    /// Runs `f` in the arm's workspace or, while another thread's call holds it (possible only
    /// without a GIL, as the calls never release it), in a new one: sharing an arm never
    /// raises. A poisoned lock (a panic inside `f`, caught by `guard`) is taken over: every
    /// algorithm overwrites the workspace before reading it.
    fn with_ws<R>(&self, f: impl FnOnce(&mut Workspace) -> R) -> R {
        match self.ws.try_lock() {
            Ok(mut ws) => f(&mut ws),
            Err(TryLockError::Poisoned(p)) => f(&mut p.into_inner()),
            Err(TryLockError::WouldBlock) => f(&mut self.robot.workspace()),
        }
    }

    pub(crate) fn mico_arm() -> Self {
        Arm::from_robot(Robot::mico(), ArmSource::Mico)
    }

    /// Where the arm came from, as a model file stores it.
    pub(crate) fn robot_source(&self) -> tg_calibration::RobotSource {
        match &self.source {
            ArmSource::Mico => tg_calibration::RobotSource::BundledMico,
            ArmSource::Urdf {
                text,
                base_link,
                tip_link,
                ..
            } => tg_calibration::RobotSource::Urdf {
                urdf: text.clone(),
                base_link: base_link.clone(),
                tip_link: tip_link.clone(),
            },
        }
    }

    /// The arm of a model's stored robot: `None` for an external one (no URDF to rebuild it
    /// from when pickled).
    pub(crate) fn from_stored(robot: &Robot, source: &tg_calibration::RobotSource) -> Option<Self> {
        let source = match source {
            tg_calibration::RobotSource::BundledMico => ArmSource::Mico,
            tg_calibration::RobotSource::Urdf {
                urdf,
                base_link,
                tip_link,
            } => ArmSource::Urdf {
                text: urdf.clone(),
                path: None,
                base_link: base_link.clone(),
                tip_link: tip_link.clone(),
            },
            _ => return None,
        };
        Some(Arm::from_robot(robot.clone(), source))
    }

    /// URDF text to an arm, warnings emitted (also what unpickling runs).
    pub(crate) fn from_urdf_text(
        py: Python<'_>,
        text: &str,
        base_link: &str,
        tip_link: &str,
    ) -> PyResult<Self> {
        let description = Description::from_urdf_str(text).map_err(kinematics_error)?;
        let source = ArmSource::Urdf {
            text: text.to_owned(),
            path: None,
            base_link: base_link.to_owned(),
            tip_link: tip_link.to_owned(),
        };
        Arm::from_description(py, &description, source)
    }

    /// The chain of a parsed URDF, its warnings (each naming its link) passed to
    /// `warnings.warn` as `UrdfWarning`s before the arm is returned.
    fn from_description(
        py: Python<'_>,
        description: &Description,
        source: ArmSource,
    ) -> PyResult<Self> {
        let (base_link, tip_link) = match &source {
            ArmSource::Urdf {
                base_link,
                tip_link,
                ..
            } => (base_link.as_str(), tip_link.as_str()),
            ArmSource::Mico => (
                tg_kinematics::mico::BASE_LINK,
                tg_kinematics::mico::HAND_LINK,
            ),
        };
        let robot = description
            .chain(base_link, tip_link)
            .map_err(kinematics_error)?;
        for w in description.warnings() {
            urdf_warning(py, &w.to_string())?;
        }
        Ok(Arm::from_robot(robot, source))
    }
}

/// Parses the `frame` argument.
pub(crate) fn parse_frame(frame: &str) -> PyResult<Frame> {
    match frame {
        "base" => Ok(Frame::Base),
        "hand" => Ok(Frame::Hand),
        other => Err(input_error(format!(
            "argument 'frame' must be 'base' or 'hand', got '{other}'"
        ))),
    }
}

impl Arm {
    fn joint_arg(&self, argument: &str, obj: &Bound<'_, PyAny>) -> PyResult<JointBuf> {
        let mut buf = JointBuf::new(self.robot.dof());
        read_into(argument, obj, &mut buf)?;
        Ok(buf)
    }
}

#[pymethods]
impl Arm {
    #[new]
    #[pyo3(signature = (urdf = None, base_link = None, tip_link = None))]
    fn py_new(
        py: Python<'_>,
        urdf: Option<Checked<String>>,
        base_link: Option<Checked<String>>,
        tip_link: Option<Checked<String>>,
    ) -> PyResult<Self> {
        guard(|| match (urdf, base_link, tip_link) {
            (None, None, None) => Ok(Arm::mico_arm()),
            (Some(Checked(text)), Some(Checked(base)), Some(Checked(tip))) => {
                Arm::from_urdf_text(py, &text, &base, &tip)
            }
            _ => Err(input_error(
                "Arm() takes either no argument (the bundled Mico) or all of urdf, base_link \
                 and tip_link (URDF text); use Arm.from_urdf(path, base_link, tip_link) for a file",
            )),
        })
    }

    /// The bundled Kinova Mico (m1n6s200), from `m1n6s200_link_base` to the hand frame
    /// `m1n6s200_end_effector` (z along the fingers).
    #[staticmethod]
    fn mico() -> PyResult<Self> {
        guard(|| Ok(Arm::mico_arm()))
    }

    /// Loads a URDF file and takes the serial chain from `base_link` to `tip_link`.
    ///
    /// What urdfdom accepts loads: visual elements are ignored, and doubtful inertials (point
    /// masses, round-off, tensors no rigid body has) are kept as written, each reported with
    /// `warnings.warn(..., UrdfWarning)` naming the link.
    ///
    /// Raises:
    ///     MissingFileError: the file does not exist.
    ///     FileError: the path is a directory or device, or cannot be read.
    ///     FileFormatError: the file is not a valid URDF document, or exceeds the size (64 MiB),
    ///         nesting (128) or element-count (1,000,000) limit.
    ///     InputError: a link is unknown, or the two links do not bound a chain.
    ///     ModelError: the URDF describes an invalid model (limits, masses, joint types).
    #[staticmethod]
    fn from_urdf(
        py: Python<'_>,
        path: std::path::PathBuf,
        base_link: &str,
        tip_link: &str,
    ) -> PyResult<Self> {
        guard(|| {
            let text = read_urdf_file(&path, &UrdfLimits::default()).map_err(kinematics_error)?;
            let description = Description::from_urdf_str(&text).map_err(|e| {
                kinematics_error(match e {
                    KinematicsError::MalformedUrdf { message, .. } => {
                        KinematicsError::MalformedUrdf {
                            file: Some(path.clone()),
                            message,
                        }
                    }
                    KinematicsError::UrdfLimitExceeded {
                        limit, value, max, ..
                    } => KinematicsError::UrdfLimitExceeded {
                        file: Some(path.clone()),
                        limit,
                        value,
                        max,
                    },
                    other => other,
                })
            })?;
            let source = ArmSource::Urdf {
                text,
                path: Some(path.display().to_string()),
                base_link: base_link.to_owned(),
                tip_link: tip_link.to_owned(),
            };
            Arm::from_description(py, &description, source)
        })
    }

    /// Parses URDF text and takes the serial chain from `base_link` to `tip_link`; the same
    /// tolerances, warnings and limits as `from_urdf`.
    #[staticmethod]
    fn from_urdf_string(
        py: Python<'_>,
        urdf: &str,
        base_link: &str,
        tip_link: &str,
    ) -> PyResult<Self> {
        guard(|| Arm::from_urdf_text(py, urdf, base_link, tip_link))
    }

    /// Total mass moved by the joints, kg (the bodies off the chain lumped in).
    #[getter]
    fn moving_mass(&self) -> f64 {
        self.robot.moving_mass()
    }

    /// Number of actuated joints.
    #[getter]
    fn dof(&self) -> usize {
        self.robot.dof()
    }

    /// Robot name from the URDF.
    #[getter]
    fn name(&self) -> &str {
        self.robot.name()
    }

    /// Base link name (the frame called "base").
    #[getter]
    fn base_link(&self) -> &str {
        self.robot.base_link()
    }

    /// Tip link name (the frame called "hand").
    #[getter]
    fn tip_link(&self) -> &str {
        self.robot.tip_link()
    }

    /// Names of the actuated joints, from the base.
    #[getter]
    fn joint_names(&self) -> Vec<String> {
        self.robot.joints().iter().map(|j| j.name.clone()).collect()
    }

    /// Lower position limits, rad (or m); -inf for continuous joints.
    #[getter]
    fn lower_limits<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        self.limits(py, |l| l.lower)
    }

    /// Upper position limits, rad (or m); +inf for continuous joints.
    #[getter]
    fn upper_limits<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        self.limits(py, |l| l.upper)
    }

    /// Velocity limits, rad/s (or m/s); +inf where the URDF gives none.
    #[getter]
    fn velocity_limits<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        self.limits(py, |l| l.velocity)
    }

    /// Effort limits, N m (or N); +inf where the URDF gives none.
    #[getter]
    fn effort_limits<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        self.limits(py, |l| l.effort)
    }

    /// Gravity in the base frame, m/s^2.
    #[getter]
    fn gravity<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        let g = self.robot.gravity();
        vec_out(py, g.as_slice())
    }

    /// Forward kinematics: the 4x4 homogeneous pose of the hand frame in the base frame.
    ///
    /// Raises:
    ///     InputError: `q` is not a float64 vector of `dof` finite values.
    fn forward<'py>(
        &self,
        py: Python<'py>,
        q: &Bound<'py, PyAny>,
    ) -> PyResult<Bound<'py, PyArray2<f64>>> {
        guard(|| {
            let q = self.joint_arg("q", q)?;
            let pose = self
                .with_ws(|ws| self.robot.forward(&q, ws))
                .map_err(kinematics_error)?;
            let m = pose.to_homogeneous();
            Ok(matrix_out(py, 4, 4, |r, c| m[(r, c)]))
        })
    }

    /// The geometric Jacobian of the hand origin, 6 x dof, linear rows first:
    /// [v; omega] = J(q) qd, expressed in the `frame` ("base" or "hand") axes.
    #[pyo3(signature = (q, frame = "base"))]
    fn jacobian<'py>(
        &self,
        py: Python<'py>,
        q: &Bound<'py, PyAny>,
        frame: &str,
    ) -> PyResult<Bound<'py, PyArray2<f64>>> {
        guard(|| {
            let frame = parse_frame(frame)?;
            let q = self.joint_arg("q", q)?;
            self.with_ws(|ws| {
                let j = self
                    .robot
                    .jacobian(&q, frame, ws)
                    .map_err(kinematics_error)?;
                Ok(matrix_out(py, 6, j.ncols(), |r, c| j[(r, c)]))
            })
        })
    }

    /// Gravity torques g(q), N m: the joint torques that hold the arm still.
    fn gravity_torques<'py>(
        &self,
        py: Python<'py>,
        q: &Bound<'py, PyAny>,
    ) -> PyResult<Bound<'py, PyArray1<f64>>> {
        guard(|| {
            let q = self.joint_arg("q", q)?;
            let mut out = JointBuf::new(self.robot.dof());
            self.with_ws(|ws| self.robot.gravity_torques(&q, ws, &mut out))
                .map_err(kinematics_error)?;
            Ok(vec_out(py, &out))
        })
    }

    /// Inverse dynamics (recursive Newton-Euler): tau = M(q) qdd + C(q, qd) qd + g(q), N m.
    fn inverse_dynamics<'py>(
        &self,
        py: Python<'py>,
        q: &Bound<'py, PyAny>,
        qd: &Bound<'py, PyAny>,
        qdd: &Bound<'py, PyAny>,
    ) -> PyResult<Bound<'py, PyArray1<f64>>> {
        guard(|| {
            let q = self.joint_arg("q", q)?;
            let qd = self.joint_arg("qd", qd)?;
            let qdd = self.joint_arg("qdd", qdd)?;
            let mut out = JointBuf::new(self.robot.dof());
            self.with_ws(|ws| self.robot.inverse_dynamics(&q, &qd, &qdd, ws, &mut out))
                .map_err(kinematics_error)?;
            Ok(vec_out(py, &out))
        })
    }

    /// The wrench F = [f; tau] at the hand origin that produces the generalised joint torques
    /// `tau`, i.e. the (damped) least-squares solution of tau = J(q)^T F (the paper's eqs. 9-10),
    /// in the `frame` ("hand" or "base") axes.
    ///
    /// `tau` is passed straight through: give it the *external* joint torques (for sensed
    /// torques, tau_ext = tau_bias - tau_s; the controller does this for you). Near singularities
    /// the inverse is damped (Nakamura-Hanafusa) so the result stays bounded.
    #[pyo3(signature = (q, tau, frame = "hand"))]
    fn wrench_from_torques<'py>(
        &self,
        py: Python<'py>,
        q: &Bound<'py, PyAny>,
        tau: &Bound<'py, PyAny>,
        frame: &str,
    ) -> PyResult<Bound<'py, PyArray1<f64>>> {
        guard(|| {
            let frame = parse_frame(frame)?;
            let q = self.joint_arg("q", q)?;
            let tau = self.joint_arg("tau", tau)?;
            let est = self
                .with_ws(|ws| {
                    self.robot
                        .wrench_from_torques(&q, &tau, &Damping::default(), ws)
                })
                .map_err(kinematics_error)?;
            let w = match frame {
                Frame::Base => est.base,
                Frame::Hand => est.hand,
            };
            Ok(vec_out(py, w.as_slice()))
        })
    }

    /// Joint velocities (rad/s) that realise the hand twist [v; omega] (m/s, rad/s, about the
    /// hand origin, in the `frame` axes), by the damped least-squares inverse of J.
    #[pyo3(signature = (q, twist, frame = "hand"))]
    fn joint_velocities_from_twist<'py>(
        &self,
        py: Python<'py>,
        q: &Bound<'py, PyAny>,
        twist: &Bound<'py, PyAny>,
        frame: &str,
    ) -> PyResult<Bound<'py, PyArray1<f64>>> {
        guard(|| {
            let frame = parse_frame(frame)?;
            let q = self.joint_arg("q", q)?;
            let mut v = [0.0; 6];
            read_into("twist", twist, &mut v)?;
            let mut out = JointBuf::new(self.robot.dof());
            self.with_ws(|ws| {
                self.robot.joint_velocities_from_twist(
                    &q,
                    &Vector6::from(v),
                    frame,
                    &Damping::default(),
                    ws,
                    &mut out,
                )
            })
            .map_err(kinematics_error)?;
            Ok(vec_out(py, &out))
        })
    }

    fn __repr__(&self) -> String {
        repr(self)
    }

    /// Pickle support: rebuilds the arm from its URDF text (or as the bundled Mico).
    fn __reduce__<'py>(slf: &Bound<'py, Self>) -> PyResult<Bound<'py, PyTuple>> {
        let py = slf.py();
        let cls = slf.get_type();
        let this = slf.get();
        match &this.source {
            ArmSource::Mico => PyTuple::new(py, [cls.into_any(), PyTuple::empty(py).into_any()]),
            ArmSource::Urdf {
                text,
                base_link,
                tip_link,
                ..
            } => {
                let args = (text.as_str(), base_link.as_str(), tip_link.as_str())
                    .into_pyobject(py)?
                    .into_any();
                PyTuple::new(py, [cls.into_any(), args])
            }
        }
    }
}

impl Arm {
    fn limits<'py>(
        &self,
        py: Python<'py>,
        f: impl Fn(&tg_kinematics::JointLimits) -> f64,
    ) -> Bound<'py, PyArray1<f64>> {
        let v: Vec<f64> = self.robot.joints().iter().map(|j| f(&j.limits)).collect();
        vec_out(py, &v)
    }
}

/// The constructor-like repr of an arm.
pub(crate) fn repr(arm: &Arm) -> String {
    match &arm.source {
        ArmSource::Mico => "Arm.mico()".to_owned(),
        ArmSource::Urdf {
            path: Some(path),
            base_link,
            tip_link,
            ..
        } => format!(
            "Arm.from_urdf({}, base_link={}, tip_link={})",
            py_quote(path),
            py_quote(base_link),
            py_quote(tip_link)
        ),
        ArmSource::Urdf {
            text,
            base_link,
            tip_link,
            ..
        } => format!(
            "Arm.from_urdf_string(<{} characters>, base_link={}, tip_link={})",
            text.len(),
            py_quote(base_link),
            py_quote(tip_link)
        ),
    }
}

/// A string as a Python literal in single quotes (what `repr(str)` gives for ordinary text).
pub(crate) fn py_quote(s: &str) -> String {
    format!("'{}'", s.replace('\\', "\\\\").replace('\'', "\\'"))
}
