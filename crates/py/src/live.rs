//! `LiveLoop` (tg-app's live session on tg-live's arm): the native loop behind the live ROS
//! node, with the transport in Python.

use std::path::PathBuf;
use std::sync::Mutex;

use numpy::PyArray1;
use pyo3::prelude::*;
use pyo3::types::{PyDict, PyList, PyString};
use tg_app::live::LiveSession;
use tg_live::{LiveConfig, LiveInputError as RsLiveInputError, MAX_NAMES};

use crate::arrays::vec_out;
use crate::controller::TactileController;
use crate::errors::{exclusive, guard, pipeline_error, shared, Checked, LiveInputError};

/// The native live loop: joint states in as they arrive, one controller tick per control
/// period, the command out; the rules that make a live arm fail safe (stamps, values, the
/// watchdog, the effort check, stop, a latched fault) and the loop's timing in between.
///
/// The transport (the ROS node) calls `offer_joint_state` for each message, `tick(now)` from
/// its own timer once per period, sends the command and calls `mark_sent`. Times are seconds
/// on the node's clock (ROS time): the stamps, `arrival`, `now` and `sent` must share it. The
/// controller is the same object as `controller` (its wrench and status can be read between
/// ticks). Calls from several threads (a subscriber's, a timer's) are serialised by the GIL:
/// every call holds it throughout, and a tick borrows the controller only while it runs.
///
/// Example:
///     >>> loop = tg.LiveLoop(ctrl, finger_joints=["m1n6s200_joint_finger_1"])  # doctest: +SKIP
///     >>> loop.offer_joint_state(stamp, names, q, qd, tau, arrival=now)        # doctest: +SKIP
///     >>> qd_cmd, finger = loop.tick(now)                                      # doctest: +SKIP
#[pyclass(module = "tactile_grasp")]
#[derive(Debug)]
pub struct LiveLoop {
    controller: Py<TactileController>,
    /// In a mutex only because the recorder's compressor is `Send` but not `Sync`, which a
    /// class must be: every method borrows the loop exclusively (`exclusive`), and
    /// [`Mutex::get_mut`] reaches the session without locking.
    session: Mutex<LiveSession>,
    /// The message's values, reused from message to message.
    position: Vec<f64>,
    velocity: Vec<f64>,
    effort: Vec<f64>,
}

/// The `LiveInputError` of `e` (a `TactileGraspError` and a `ValueError`).
fn live_input_error(e: &RsLiveInputError) -> PyErr {
    LiveInputError::new_err(e.to_string())
}

/// A message field as float64 values into `out` (its length is the field's): a float64
/// numpy array is copied, any other sequence of numbers converted. Finiteness and ranges are
/// the arm's to check (it names the joint).
pub(crate) fn read_values(field: &str, obj: &Bound<'_, PyAny>, out: &mut Vec<f64>) -> PyResult<()> {
    out.clear();
    if let Ok(arr) = obj.cast::<PyArray1<f64>>() {
        // SAFETY: the GIL is held and the data is copied out at once.
        if let Ok(slice) = unsafe { numpy::PyArrayMethods::as_slice(arr) } {
            out.extend_from_slice(slice);
            return Ok(());
        }
    }
    let not_numbers = || {
        LiveInputError::new_err(format!(
            "joint state: {field} must be a sequence of numbers"
        ))
    };
    for item in obj.try_iter().map_err(|_| not_numbers())? {
        out.push(item?.extract::<f64>().map_err(|_| not_numbers())?);
    }
    Ok(())
}

/// The session, without locking (the loop is borrowed exclusively).
fn inner(session: &mut Mutex<LiveSession>) -> &mut LiveSession {
    // A panic inside a tick is caught by `guard` and leaves the session as it was then.
    session.get_mut().unwrap_or_else(|p| p.into_inner())
}

#[pymethods]
impl LiveLoop {
    #[new]
    #[pyo3(
        signature = (
            controller, *, joint_names = None, finger_joints = Checked(Vec::new()),
            finger_angle_closed = Checked(80f64.to_radians()), watchdog_periods = Checked(2.0),
            effort_check_time = Checked(0.5), effort_hint = Checked(String::new()),
            record = None, run_info = None
        ),
        text_signature = "(controller, *, joint_names=None, finger_joints=(), finger_angle_closed=1.3962634015954636, watchdog_periods=2.0, effort_check_time=0.5, effort_hint='', record=None, run_info=None)"
    )]
    #[allow(clippy::too_many_arguments)]
    fn py_new(
        controller: Checked<Bound<'_, TactileController>>,
        joint_names: Option<Checked<Vec<String>>>,
        finger_joints: Checked<Vec<String>>,
        finger_angle_closed: Checked<f64>,
        watchdog_periods: Checked<f64>,
        effort_check_time: Checked<f64>,
        effort_hint: Checked<String>,
        record: Option<Checked<PathBuf>>,
        run_info: Option<Checked<std::collections::BTreeMap<String, String>>>,
    ) -> PyResult<Self> {
        let controller = controller.0;
        let ctrl = shared(&controller)?;
        guard(|| {
            let robot = ctrl.ctrl.robot();
            let names = match joint_names {
                Some(Checked(n)) => n,
                None => robot.joints().iter().map(|j| j.name.clone()).collect(),
            };
            let limits = robot.joints().iter().map(|j| j.limits.velocity).collect();
            let mut config = LiveConfig::new(names, 1.0 / ctrl.ctrl.rate_hz(), limits);
            config.finger_joints = finger_joints.0;
            config.finger_angle_closed = finger_angle_closed.0;
            config.watchdog_periods = watchdog_periods.0;
            config.effort_check_time = effort_check_time.0;
            config.effort_hint = effort_hint.0;
            let run_info: Vec<(String, String)> = run_info
                .map(|r| r.0.into_iter().collect())
                .unwrap_or_default();
            if let Some(path) = &record {
                tg_app::output::check_out_file(&path.0, "the recording", &[])
                    .map_err(pipeline_error)?;
            }
            let session = LiveSession::new(
                &ctrl.ctrl,
                config,
                record.as_ref().map(|p| p.0.as_path()),
                &run_info,
            )
            .map_err(pipeline_error)?;
            Ok(LiveLoop {
                controller: controller.clone().unbind(),
                session: Mutex::new(session),
                position: Vec::with_capacity(MAX_NAMES),
                velocity: Vec::with_capacity(MAX_NAMES),
                effort: Vec::with_capacity(MAX_NAMES),
            })
        })
    }

    /// The control period, s: 1 / controller.rate_hz.
    #[getter]
    fn period(slf: &Bound<'_, Self>) -> PyResult<f64> {
        Ok(inner(&mut exclusive(slf)?.session).period())
    }

    /// The controller the loop ticks (the same object).
    #[getter]
    fn controller(slf: &Bound<'_, Self>) -> PyResult<Py<TactileController>> {
        let me = exclusive(slf)?;
        Ok(me.controller.clone_ref(slf.py()))
    }

    /// Offers one joint-state message: `stamp` its header stamp, `names` its joint names with
    /// one `position` (rad), `velocity` (rad/s) and `effort` (N m) value each, `arrival` when
    /// it was received (the same clock, s). Returns None when it became the newest sample,
    /// else why it was ignored (and counted): "duplicate", "out_of_order" or "stale".
    ///
    /// Raises LiveInputError (naming the joint and the field) for a NaN or infinite value, one
    /// out of a real arm's range, a missing joint, or lengths that disagree; the fault is
    /// latched (zero velocity from then on).
    #[pyo3(signature = (stamp, names, position, velocity, effort, arrival))]
    fn offer_joint_state(
        slf: &Bound<'_, Self>,
        stamp: f64,
        names: &Bound<'_, PyAny>,
        position: &Bound<'_, PyAny>,
        velocity: &Bound<'_, PyAny>,
        effort: &Bound<'_, PyAny>,
        arrival: f64,
    ) -> PyResult<Option<&'static str>> {
        let mut guard_me = exclusive(slf)?;
        let me = &mut *guard_me;
        // The names as &str borrowed from the message's own strings, from a stack array: no
        // allocation per message.
        let mut held: [Option<Bound<'_, PyString>>; MAX_NAMES] = std::array::from_fn(|_| None);
        let mut count = 0usize;
        const NOT_NAMES: &str = "joint state: name must be a sequence of str";
        let items = match names.try_iter() {
            Ok(items) => items,
            Err(_) => {
                inner(&mut me.session).refuse_message(NOT_NAMES.to_string());
                return Err(LiveInputError::new_err(NOT_NAMES));
            }
        };
        for item in items {
            let Ok(item) = item.and_then(|i| Ok(i.cast_into::<PyString>()?)) else {
                inner(&mut me.session).refuse_message(NOT_NAMES.to_string());
                return Err(LiveInputError::new_err(NOT_NAMES));
            };
            if count == MAX_NAMES {
                let e = RsLiveInputError::TooManyNames {
                    names: names.len().unwrap_or(count + 1),
                    max: MAX_NAMES,
                };
                inner(&mut me.session).refuse(e.clone());
                return Err(live_input_error(&e));
            }
            held[count] = Some(item);
            count += 1;
        }
        let mut strs: [&str; MAX_NAMES] = [""; MAX_NAMES];
        for (s, h) in strs.iter_mut().zip(&held[..count]) {
            // A str that is not valid UTF-8 (a lone surrogate) names no joint of the arm.
            match h.as_ref().map(|h| h.to_str()) {
                Some(Ok(name)) => *s = name,
                _ => {
                    inner(&mut me.session).refuse_message(NOT_NAMES.to_string());
                    return Err(LiveInputError::new_err(NOT_NAMES));
                }
            }
        }
        for (field, obj, buf) in [
            ("position", position, &mut me.position),
            ("velocity", velocity, &mut me.velocity),
            ("effort", effort, &mut me.effort),
        ] {
            if let Err(e) = read_values(field, obj, buf) {
                inner(&mut me.session).refuse_message(e.value(slf.py()).to_string());
                return Err(e);
            }
        }
        guard(|| {
            match inner(&mut me.session).offer(
                stamp,
                arrival,
                &strs[..count],
                &me.position,
                &me.velocity,
                &me.effort,
            ) {
                Ok(Ok(())) => Ok(None),
                Ok(Err(ignored)) => Ok(Some(ignored.as_str())),
                Err(e) => Err(live_input_error(&e)),
            }
        })
    }

    /// The driver's own tool wrench (kinova-ros `out/tool_wrench`), base frame [f; tau] (N,
    /// N m), at `stamp` (s): recorded on `/wrench/driver` beside the estimate.
    fn offer_driver_wrench(
        slf: &Bound<'_, Self>,
        stamp: f64,
        wrench_base: &Bound<'_, PyAny>,
    ) -> PyResult<()> {
        let mut me = exclusive(slf)?;
        let mut w = [0.0; 6];
        crate::arrays::read_into("wrench_base", wrench_base, &mut w)?;
        let stamp = crate::arrays::finite_scalar("stamp", stamp)?;
        inner(&mut me.session).offer_driver_wrench(stamp, w);
        Ok(())
    }

    /// One control period at `now` (s, the stamps' clock): (joint velocities, rad/s, within
    /// the arm's limits; the finger target closure). Zero velocity (the finger target held)
    /// while waiting for the first sample, while checking the efforts, after a fault and
    /// after `stop`; the controller's tick on the newest sample otherwise (the last command
    /// again when no sample arrived since the last tick). No fresh sample for
    /// `watchdog_periods` periods latches a fault, with a zero command at once.
    fn tick<'py>(slf: &Bound<'py, Self>, now: f64) -> PyResult<(Bound<'py, PyArray1<f64>>, f64)> {
        let py = slf.py();
        let mut me = exclusive(slf)?;
        let controller = me.controller.bind(py).clone();
        let mut ctrl = exclusive(&controller)?;
        guard(|| {
            let cmd = inner(&mut me.session).tick(&mut ctrl.ctrl, now);
            Ok((vec_out(py, &cmd.joint_velocity), cmd.finger))
        })
    }

    /// Stops the loop from outside (a stop topic or service, SIGINT, SIGTERM): latched, zero
    /// velocity from then on.
    fn stop(slf: &Bound<'_, Self>, reason: &str) -> PyResult<()> {
        inner(&mut exclusive(slf)?.session).stop(reason);
        Ok(())
    }

    /// The last tick's command left at `sent` (s, the stamps' clock): the latency from the
    /// stamp of the sample it was computed from.
    fn mark_sent(slf: &Bound<'_, Self>, sent: f64) -> PyResult<()> {
        inner(&mut exclusive(slf)?.session).mark_sent(sent);
        Ok(())
    }

    /// "waiting", "checking", the controller's status name, "fault" or "stopped".
    #[getter]
    fn status(slf: &Bound<'_, Self>) -> PyResult<&'static str> {
        let mut me = exclusive(slf)?;
        let controller = me.controller.bind(slf.py()).clone();
        let ctrl = shared(&controller)?;
        Ok(inner(&mut me.session).status(&ctrl.ctrl))
    }

    /// The latched fault's message (None without a fault).
    #[getter]
    fn fault(slf: &Bound<'_, Self>) -> PyResult<Option<String>> {
        Ok(inner(&mut exclusive(slf)?.session)
            .arm()
            .fault()
            .map(ToString::to_string))
    }

    /// The controller is final (lifted, failed), or a fault is latched, or the loop stopped.
    #[getter]
    fn done(slf: &Bound<'_, Self>) -> PyResult<bool> {
        let mut me = exclusive(slf)?;
        let controller = me.controller.bind(slf.py()).clone();
        let ctrl = shared(&controller)?;
        Ok(inner(&mut me.session).done(&ctrl.ctrl))
    }

    /// The events since the last call, as (t, kind, detail): t the loop's time (s since the
    /// first stamp); kind "contact", "closing", "grasped", "lifting", "lifted", "failed",
    /// "fault", "stopped" or "info".
    fn take_events<'py>(slf: &Bound<'py, Self>) -> PyResult<Bound<'py, PyList>> {
        let mut me = exclusive(slf)?;
        let events: Vec<(f64, &str, String)> = inner(&mut me.session)
            .take_events()
            .into_iter()
            .map(|e| (e.t, e.kind, e.detail))
            .collect();
        PyList::new(slf.py(), events)
    }

    /// The session so far: {"grasp": the demo's summary.json "grasp" keys (those only the
    /// simulation knows None), "loop": rate_hz, ticks, acted, period_ms, jitter_ms,
    /// latency_ms, sample_age_ms (each p50, p99, max), "input": accepted, duplicate,
    /// out_of_order, stale, "fault", "stopped", "clock": {"t0_stamp"}, "recording"}.
    fn summary<'py>(slf: &Bound<'py, Self>) -> PyResult<Bound<'py, PyDict>> {
        let py = slf.py();
        let mut me = exclusive(slf)?;
        let controller = me.controller.bind(py).clone();
        let ctrl = shared(&controller)?;
        let summary = inner(&mut me.session).summary(&ctrl.ctrl);
        Ok(crate::pyjson::to_py(py, &summary)?.cast_into::<PyDict>()?)
    }

    /// Finishes the recording (idempotent) and returns `summary()`.
    fn finish<'py>(slf: &Bound<'py, Self>) -> PyResult<Bound<'py, PyDict>> {
        let py = slf.py();
        {
            let mut me = exclusive(slf)?;
            let controller = me.controller.bind(py).clone();
            let ctrl = shared(&controller)?;
            guard(|| {
                inner(&mut me.session)
                    .finish(&ctrl.ctrl)
                    .map_err(pipeline_error)
            })?;
        }
        Self::summary(slf)
    }

    fn __repr__(slf: &Bound<'_, Self>) -> PyResult<String> {
        let mut me = exclusive(slf)?;
        let c = inner(&mut me.session).arm().config();
        Ok(format!(
            "LiveLoop(joint_names={:?}, finger_joints={:?}, period={:?}, watchdog_periods={:?})",
            c.joint_names, c.finger_joints, c.period, c.watchdog_periods
        ))
    }
}

/// A Python value (dicts, lists, numbers, strings) as JSON, through `json.dumps`: `what`
/// names it in the error (a NaN, or an object JSON cannot hold).
fn to_json(what: &str, obj: &Bound<'_, PyAny>) -> PyResult<serde_json::Value> {
    let py = obj.py();
    let kwargs = PyDict::new(py);
    kwargs.set_item("allow_nan", false)?;
    let text: String = py
        .import("json")?
        .call_method("dumps", (obj,), Some(&kwargs))
        .map_err(|e| {
            crate::errors::input_error(format!(
                "argument '{what}' is not JSON data: {}",
                e.value(py)
            ))
        })?
        .extract()?;
    serde_json::from_str(&text)
        .map_err(|e| crate::errors::input_error(format!("argument '{what}': {e}")))
}

/// Grades a grasp that ran through ROS with the bench's rules (tactile success, false,
/// unfelt contact, closing on air, the settled window's estimated and true force): `truth`
/// is the simulated driver's truth.json (parsed), `summary` the live node's summary.json
/// (parsed: its `clock` and `verdict`), `recording` the node's run.mcap. The clocks are
/// aligned through the joint states' stamps; times in the result are the node's (s since its
/// first joint state). Returns the outcome as a dict (the keys of the bench's grade).
#[pyfunction]
pub(crate) fn grade_live<'py>(
    truth: &Bound<'py, PyAny>,
    summary: &Bound<'py, PyAny>,
    recording: PathBuf,
) -> PyResult<Bound<'py, PyDict>> {
    let py = truth.py();
    let (truth, summary) = (to_json("truth", truth)?, to_json("summary", summary)?);
    let outcome = py.detach(|| {
        guard(|| {
            tg_app::live_grade::grade_live(&truth, &summary, &recording).map_err(pipeline_error)
        })
    })?;
    Ok(crate::pyjson::to_py(py, &outcome)?.cast_into::<PyDict>()?)
}
