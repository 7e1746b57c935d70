//! `LiveEstimator` (tg-app's live estimate on tg-live's arm as the sample source): the native
//! estimator behind the ROS 2 estimator node, with the transport in Python.

use numpy::PyArray1;
use pyo3::prelude::*;
use pyo3::types::PyDict;
use tg_app::estimate::LiveEstimator as RsLiveEstimator;
use tg_calibration::AnyBiasModel;
use tg_live::{LiveArm, LiveConfig, MAX_NAMES};
use tg_plant::Plant as _;

use crate::arm::Arm;
use crate::arrays::vec_out;
use crate::errors::{exclusive, guard, pipeline_error, Checked, LiveInputError};
use crate::live::read_values;
use crate::recording::{model_and_arm, params_arg};

/// `tactile_grasp.estimate` one joint state at a time: the same bias model, estimator and
/// contact test, ticked by the same control loop on each new sample, so that on the same
/// messages it gives `estimate`'s rows (to the last bit: the tests compare within 1e-9).
///
/// The arm is the one the model stores (`BiasModel.arm`: the Mico for a model fitted to it, a
/// URDF's chain for one trained with `arm=`), any number of joints; `arm` is needed only for a
/// model that stores none, and a model that stores another arm than `arm` is refused
/// (`ModelError`, the robot mismatch naming both).
///
/// Each message goes through the live arm's rules first (tg-live, as `LiveLoop`'s): matched to
/// the robot's joints by name, checked (finite, within a real arm's ranges, lengths that
/// agree: a bad message raises `LiveInputError` naming the joint and the field), and kept only
/// if its stamp is newer than the newest (`"duplicate"`, `"out_of_order"` returned and
/// counted otherwise). `rate_hz` is the joint states' nominal rate (offline, `estimate` takes
/// the log's median interval). The tare averages the first `estimator.tare_time` s.
///
/// Example:
///     >>> est = tg.LiveEstimator(model, rate_hz=1000.0)                      # doctest: +SKIP
///     >>> r = est.update(sec, nanosec, names, position, velocity, effort)     # doctest: +SKIP
///     >>> r["wrench_filtered"], r["contact"]                                  # doctest: +SKIP
#[pyclass(module = "tactile_grasp")]
#[derive(Debug)]
pub struct LiveEstimator {
    arm: LiveArm,
    est: RsLiveEstimator<AnyBiasModel>,
    joint_names: Vec<String>,
    base_link: String,
    hand_link: String,
    position: Vec<f64>,
    velocity: Vec<f64>,
    effort: Vec<f64>,
}

#[pymethods]
impl LiveEstimator {
    #[new]
    #[pyo3(signature = (model, *, rate_hz, params = None, arm = None))]
    fn py_new(
        model: &Bound<'_, PyAny>,
        rate_hz: Checked<f64>,
        params: Option<&Bound<'_, PyAny>>,
        arm: Option<PyRef<'_, Arm>>,
    ) -> PyResult<Self> {
        guard(|| {
            let (model, robot) = model_and_arm(model, arm.as_deref().map(|a| &a.robot))?;
            let params = params_arg(params)?;
            let rate_hz = rate_hz.0;
            let joint_names: Vec<String> = robot.joints().iter().map(|j| j.name.clone()).collect();
            let limits = robot.joints().iter().map(|j| j.limits.velocity).collect();
            let mut config = LiveConfig::new(joint_names.clone(), 1.0 / rate_hz, limits);
            // The arm is only the estimator's sample source: no motion to guard, so no effort
            // check (estimate checks a whole log's efforts; live, a constant effort shows as a
            // constant wrench).
            config.effort_check_time = 0.0;
            let base_link = robot.base_link().to_string();
            let hand_link = robot.tip_link().to_string();
            let est =
                RsLiveEstimator::new(robot, model, &params, rate_hz).map_err(pipeline_error)?;
            let arm = LiveArm::new(config).map_err(crate::errors::input_error)?;
            Ok(LiveEstimator {
                arm,
                est,
                joint_names,
                base_link,
                hand_link,
                position: Vec::with_capacity(MAX_NAMES),
                velocity: Vec::with_capacity(MAX_NAMES),
                effort: Vec::with_capacity(MAX_NAMES),
            })
        })
    }

    /// The robot's joint names, in the order of `tau_int` and `tau_bias`.
    #[getter]
    fn joint_names(&self) -> Vec<String> {
        self.joint_names.clone()
    }

    /// The frame of `wrench_base`: the robot's base link.
    #[getter]
    fn base_link(&self) -> &str {
        &self.base_link
    }

    /// The frame of `wrench_hand`, `wrench_filtered` and `sigma_hand`: the hand (tip) link.
    #[getter]
    fn hand_link(&self) -> &str {
        &self.hand_link
    }

    /// The joint states' nominal rate, Hz.
    #[getter]
    fn rate_hz(&self) -> f64 {
        1.0 / self.est.period()
    }

    /// Samples estimated so far.
    #[getter]
    fn samples(&self) -> u64 {
        self.est.samples()
    }

    /// Estimates one joint state: its header stamp (`sec`, `nanosec`), the names and the
    /// position (rad), velocity (rad/s) and effort (N m) arrays as the message has them.
    /// Returns a dict (`t` s since the first sample; `wrench_hand`, `wrench_filtered`,
    /// `wrench_base`, `sigma_hand` (6,); `tau_int`, `tau_bias` (dof,) N m; `contact`; `event`:
    /// `"contact"`, `"released"` or None; `taring`), or the reason the message was ignored
    /// (`"duplicate"`, `"out_of_order"`).
    ///
    /// Raises:
    ///     LiveInputError: a missing joint, lengths that disagree, a non-finite or out-of-range
    ///         value, a negative or out-of-range stamp; the estimator's state is untouched.
    #[pyo3(signature = (sec, nanosec, names, position, velocity, effort))]
    #[allow(clippy::too_many_arguments)]
    fn update<'py>(
        slf: &Bound<'py, Self>,
        sec: i64,
        nanosec: u32,
        names: Vec<String>,
        position: &Bound<'py, PyAny>,
        velocity: &Bound<'py, PyAny>,
        effort: &Bound<'py, PyAny>,
    ) -> PyResult<Py<PyAny>> {
        let py = slf.py();
        let mut this = exclusive(slf)?;
        let me = &mut *this;
        guard(|| {
            if nanosec >= 1_000_000_000 {
                return Err(LiveInputError::new_err(format!(
                    "joint state: header.stamp.nanosec {nanosec} is not below 10^9"
                )));
            }
            read_values("position", position, &mut me.position)?;
            read_values("velocity", velocity, &mut me.velocity)?;
            read_values("effort", effort, &mut me.effort)?;
            let stamp_ns = i128::from(sec) * 1_000_000_000 + i128::from(nanosec);
            let stamp = stamp_ns as f64 * 1e-9;
            let names: Vec<&str> = names.iter().map(String::as_str).collect();
            // Arrival = stamp: the estimator has no watchdog, so no sample is stale.
            let offered = me
                .arm
                .offer(stamp, stamp, &names, &me.position, &me.velocity, &me.effort)
                .map_err(|e| LiveInputError::new_err(e.to_string()))?;
            if let Err(ignored) = offered {
                return Ok(ignored.as_str().into_pyobject(py)?.into_any().unbind());
            }
            let sample = me.arm.sample();
            let r = me
                .est
                .update(stamp_ns, sample.q, sample.qd, sample.tau_s)
                .map_err(|e| LiveInputError::new_err(format!("joint state: {e}")))?;
            let d = PyDict::new(py);
            d.set_item("t", r.t)?;
            d.set_item("wrench_hand", PyArray1::from_slice(py, &r.wrench_hand))?;
            d.set_item(
                "wrench_filtered",
                PyArray1::from_slice(py, &r.wrench_filtered),
            )?;
            d.set_item("wrench_base", PyArray1::from_slice(py, &r.wrench_base))?;
            d.set_item("sigma_hand", PyArray1::from_slice(py, &r.sigma_hand))?;
            d.set_item("tau_int", vec_out(py, me.est.tau_int()))?;
            d.set_item("tau_bias", vec_out(py, me.est.tau_bias()))?;
            d.set_item("contact", r.contact)?;
            d.set_item("event", r.event.map(|e| e.as_str()))?;
            d.set_item("taring", r.taring)?;
            Ok(d.into_any().unbind())
        })
    }

    /// Messages the arm's rules counted: `accepted`, `duplicate`, `out_of_order`.
    fn counts<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        let c = self.arm.counts();
        let d = PyDict::new(py);
        d.set_item("accepted", c.accepted)?;
        d.set_item("duplicate", c.duplicate)?;
        d.set_item("out_of_order", c.out_of_order)?;
        Ok(d)
    }
}
