//! Recordings and ROS logs from Python: `read_recording`, `recording_info`, `read_joint_states`
//! and `estimate` (the hand wrench and contact events of a recorded session).

use std::path::PathBuf;

use numpy::PyArray1;
use pyo3::prelude::*;
use pyo3::types::{PyDict, PyList};
// `as app`: #[pyfunction] makes a module named after the function `estimate`.
use tg_app::estimate::{self as app, EstimateRun};
use tg_calibration::AnyBiasModel;
use tg_kinematics::Robot;
use tg_recorder::{ReadOptions, Recording};
use tg_ros::{JointLog, RosError, TimeSource};

use crate::arm::Arm;
use crate::arrays::{matrix_out, vec_out};
use crate::bias::BiasModel;
use crate::controller::ControllerParams;
use crate::errors::{
    calibration_error, guard, input_error, log_warnings, pipeline_error, ros_error,
};
use crate::interrupt::{signal_cancel, take_raised};

/// Runs a log read with the GIL released and Ctrl-C polled inside it: the read ends at the
/// interrupt, which is raised (`KeyboardInterrupt`) in place of the read's own error.
fn read_interruptible<T, E: Send>(
    py: Python<'_>,
    read: impl FnOnce(&tg_app::Cancel) -> Result<T, E> + Send,
    error: impl FnOnce(E) -> PyErr,
) -> PyResult<T>
where
    T: Send,
{
    let (cancel, raised) = signal_cancel();
    let result = py.detach(|| read(&cancel));
    if let Some(e) = take_raised(&raised) {
        return Err(e);
    }
    result.map_err(error)
}

fn rows_out<'py>(py: Python<'py>, rows: &[[f64; 6]]) -> Bound<'py, numpy::PyArray2<f64>> {
    matrix_out(py, rows.len(), 6, |r, c| rows[r][c])
}

fn time_source(time: &str) -> PyResult<TimeSource> {
    TimeSource::from_name(time).ok_or_else(|| {
        input_error(format!(
            "argument 'time' is '{time}', expected 'header' or 'log'"
        ))
    })
}

/// The recording with the asked topics decoded, refusing a topic that cannot be (an empty
/// array would look like a topic without messages) and a truncated file with no message (an
/// empty dict would look like a recording without topics), with what the read left out.
fn read_decoded(
    path: &PathBuf,
    topics: Option<Vec<String>>,
    cancel: &tg_app::Cancel,
) -> Result<(Recording, Vec<tg_ros::LogWarning>), RosError> {
    let options = ReadOptions {
        decode: true,
        topics: topics.clone(),
    };
    let (rec, warnings) =
        tg_ros::read_log_with_warnings(path, &options, &|| cancel.is_cancelled())?;
    tg_ros::bag::require_messages(&rec)?;
    let check = |name: &str| -> Result<(), RosError> {
        let d = rec.require(name)?;
        if d.info.decodable {
            Ok(())
        } else {
            Err(RosError::Undecodable {
                path: rec.path.clone(),
                topic: name.to_string(),
                schema: d.info.schema_name.clone(),
                encoding: d.info.message_encoding.clone(),
            })
        }
    };
    match &topics {
        Some(t) => t.iter().try_for_each(|n| check(n))?,
        None => rec.topics.keys().try_for_each(|n| check(n))?,
    }
    Ok((rec, warnings))
}

/// Reads an MCAP recording (from `Sim.run_grasp(..., record=...)` or the command line) or a
/// ROS 2 bag (an MCAP file or a rosbag2 directory) into a dict per topic:
/// `{"/wrench/estimated": {"t": seconds, "force.z": array, ...}, ...}`. `t` / `t_ns` are the
/// log times; numeric fields are float64 arrays (missing values NaN), text fields lists of str.
/// A ROS 2 `sensor_msgs/msg/JointState` topic gives `header.stamp.sec`, `name[0]`,
/// `position[0]`, `effort[0]`, ... (`read_joint_states` matches the names to the arm's).
/// `topics` restricts the read to those topics. A topic that cannot be decoded (neither JSON
/// nor a CDR JointState) raises `FileFormatError` naming it and its schema; pass `topics` to
/// read the others. A ROS 1 bag or a sqlite3 bag raises with the conversion command. A file cut
/// short by a crash is read up to the damaged chunk, with a `TruncatedInputWarning` naming it
/// and how much was read (`recording_info` says it too); one with no complete message raises
/// `FileFormatError`. Files of a rosbag2 directory its `metadata.yaml` does not list are
/// ignored with a `LogWarning`.
#[pyfunction]
#[pyo3(signature = (path, topics=None))]
pub(crate) fn read_recording<'py>(
    py: Python<'py>,
    path: PathBuf,
    topics: Option<Vec<String>>,
) -> PyResult<Bound<'py, PyDict>> {
    guard(|| {
        let (rec, warnings) =
            read_interruptible(py, |c| read_decoded(&path, topics, c), ros_error)?;
        log_warnings(py, &warnings)?;
        let out = PyDict::new(py);
        for (name, topic) in &rec.topics {
            if !topic.info.decoded {
                continue; // not asked for
            }
            let d = PyDict::new(py);
            let c = &topic.columns;
            d.set_item("t", vec_out(py, &c.t_secs()))?;
            d.set_item("t_ns", PyArray1::from_slice(py, c.t_ns()))?;
            for field in c.numeric_names() {
                if let Some(values) = c.get(field) {
                    d.set_item(field, vec_out(py, values))?;
                }
            }
            for field in c.text_names() {
                if let Some(values) = c.text(field) {
                    d.set_item(field, PyList::new(py, values)?)?;
                }
            }
            out.set_item(name, d)?;
        }
        Ok(out)
    })
}

/// What a recording or ROS 2 bag holds besides the messages: `metadata` (e.g.
/// `["run_info"]["seed"]`), `topics` (schema name, message encoding, whether it is decodable,
/// message count, time range, rate per topic), `clock` (`"simulation"`, `"wall"` for UNIX
/// stamps as ROS bags have, or `"relative"`), `library`, and `truncated` (None, or a dict with
/// the `reason` a damaged or cut-short file stopped being read).
#[pyfunction]
pub(crate) fn recording_info<'py>(py: Python<'py>, path: PathBuf) -> PyResult<Bound<'py, PyDict>> {
    guard(|| {
        let options = ReadOptions {
            decode: false,
            topics: None,
        };
        let rec = read_interruptible(
            py,
            |c| tg_ros::read_log_cancellable(&path, &options, &|| c.is_cancelled()),
            ros_error,
        )?;
        let d = PyDict::new(py);
        d.set_item("path", rec.path.display().to_string())?;
        d.set_item("library", &rec.library)?;
        d.set_item("clock", rec.clock().name())?;
        d.set_item("metadata", rec.metadata.clone())?;
        let topics = PyDict::new(py);
        for (name, t) in &rec.topics {
            let info = PyDict::new(py);
            info.set_item("schema_name", &t.info.schema_name)?;
            info.set_item("message_encoding", &t.info.message_encoding)?;
            info.set_item("decodable", t.info.decodable)?;
            info.set_item("count", t.info.count)?;
            info.set_item("time_range_ns", t.info.time_range_ns)?;
            info.set_item("rate_hz", t.info.rate_hz())?;
            topics.set_item(name, info)?;
        }
        d.set_item("topics", topics)?;
        match &rec.truncated {
            Some(tr) => {
                let t = PyDict::new(py);
                t.set_item("reason", &tr.reason)?;
                t.set_item("bytes_read", tr.bytes_read)?;
                t.set_item("after_data_end", tr.after_data_end)?;
                d.set_item("truncated", t)?;
            }
            None => d.set_item("truncated", py.None())?,
        }
        Ok(d)
    })
}

fn joint_log_dict<'py>(py: Python<'py>, log: &JointLog) -> PyResult<Bound<'py, PyDict>> {
    let c = &log.samples;
    let n = c.dof();
    let d = PyDict::new(py);
    d.set_item("t", vec_out(py, &c.t))?;
    d.set_item("start_ns", log.start_ns)?;
    for (key, buf) in [("q", &c.q), ("qd", &c.qd), ("tau", &c.tau)] {
        d.set_item(key, matrix_out(py, c.len(), n, |r, j| buf[r * n + j]))?;
    }
    d.set_item("joint_names", c.joint_names.clone())?;
    d.set_item("skipped", c.skipped)?;
    d.set_item("topic", &log.topic)?;
    d.set_item("schema_name", &log.schema_name)?;
    d.set_item("time", log.time_used.name())?;
    d.set_item("time_note", log.time_note.clone())?;
    Ok(d)
}

/// An arm's joint samples (`arm`, default the bundled Mico) from a ROS 2 bag (MCAP file or
/// rosbag2 directory) of `sensor_msgs/msg/JointState`, or from a recording: `q`, `qd`, `tau`
/// (N x dof, the URDF's joint order, matched by name; other joints such as fingers ignored), `t` (s since the first sample), `start_ns`,
/// `topic`, `time` (`"header"` or `"log"`, what was used) and `time_note` (why, when it is not
/// what was asked: zero header stamps). `topic` defaults to the bag's only JointState topic;
/// `time="header"` uses the message stamps, `"log"` the bag's receive time. Feed `q, qd, tau`
/// to `BiasModel.train`. The stamps are checked: strictly increasing, at 10 Hz to 10 kHz, and
/// header stamps in the log time's unit; a joint named twice in a message is refused
/// (`FileFormatError` naming the topic, the message and the `time=` that fixes it). A truncated
/// file warns (`TruncatedInputWarning`).
#[pyfunction]
#[pyo3(signature = (path, topic=None, time="header", arm=None))]
pub(crate) fn read_joint_states<'py>(
    py: Python<'py>,
    path: PathBuf,
    topic: Option<String>,
    time: &str,
    arm: Option<PyRef<'py, Arm>>,
) -> PyResult<Bound<'py, PyDict>> {
    guard(|| {
        let time = time_source(time)?;
        let robot = arm.as_deref().map_or_else(Robot::mico, |a| a.robot.clone());
        let log = read_interruptible(
            py,
            |c| app::read_robot_joint_log(&path, topic.as_deref(), time, &robot, c),
            pipeline_error,
        )?;
        log_warnings(py, &log.warnings)?;
        joint_log_dict(py, &log)
    })
}

fn estimate_dict<'py>(
    py: Python<'py>,
    log: &JointLog,
    run: &EstimateRun,
) -> PyResult<Bound<'py, PyDict>> {
    let d = PyDict::new(py);
    d.set_item("t", vec_out(py, &run.t))?;
    d.set_item("start_ns", run.start_ns)?;
    d.set_item("wrench_hand", rows_out(py, &run.wrench_hand))?;
    d.set_item("wrench_filtered", rows_out(py, &run.wrench_filtered))?;
    d.set_item("sigma_hand", rows_out(py, &run.sigma_hand))?;
    d.set_item("contact", PyArray1::from_slice(py, &run.contact))?;
    let events = PyList::empty(py);
    for e in &run.events {
        let ev = PyDict::new(py);
        ev.set_item("t", e.t)?;
        ev.set_item("kind", e.kind.as_str())?;
        events.append(ev)?;
    }
    d.set_item("events", events)?;
    d.set_item("rate_hz", run.rate_hz)?;
    d.set_item("tare", run.tare.to_vec())?;
    d.set_item("tare_torques", vec_out(py, &run.tare_torques))?;
    d.set_item("tare_samples", run.tare_samples)?;
    d.set_item("topic", &log.topic)?;
    d.set_item("time", log.time_used.name())?;
    d.set_item("time_note", log.time_note.clone())?;
    Ok(d)
}

/// The `model` argument with the `arm` argument of `estimate` and `LiveEstimator`: the arm is the one the model
/// stores; `arm` is needed only for a model that stores none (the bundled Mico otherwise), and a
/// model that stores another arm than `arm` is refused (`ModelError` naming both).
pub(crate) fn model_and_arm(
    model: &Bound<'_, PyAny>,
    given: Option<&Robot>,
) -> PyResult<(AnyBiasModel, Robot)> {
    let model: AnyBiasModel = if let Ok(m) = model.cast::<BiasModel>() {
        let model = m.borrow().model.clone();
        if let Some(g) = given {
            // Only the check: the model keeps the source it has.
            model
                .clone()
                .with_robot(g, tg_calibration::RobotSource::External)
                .map_err(calibration_error)?;
        }
        model
    } else if let Ok(path) = model.extract::<PathBuf>() {
        match given {
            Some(g) => AnyBiasModel::load_with_robot(&path, g),
            None => AnyBiasModel::load(&path),
        }
        .map_err(calibration_error)?
    } else {
        return Err(input_error(
            "argument 'model' must be a BiasModel or the path of a model file",
        ));
    };
    let robot = match (model.robot(), given) {
        (Some((r, _)), _) => r.clone(),
        (None, Some(g)) => g.clone(),
        (None, None) => Robot::mico(),
    };
    Ok((model, robot))
}

/// The `params` argument of `estimate` and `LiveEstimator`: a `ControllerParams`, a bundled
/// set's name or a TOML path; the defaults when absent.
pub(crate) fn params_arg(
    params: Option<&Bound<'_, PyAny>>,
) -> PyResult<tg_controller::ControllerParams> {
    let Some(p) = params else {
        return Ok(tg_controller::ControllerParams::default());
    };
    if let Ok(p) = p.cast::<ControllerParams>() {
        Ok(p.borrow().params.clone())
    } else if let Ok(name) = p.extract::<String>() {
        app::load_params(&name).map_err(pipeline_error)
    } else {
        Err(input_error(
            "argument 'params' must be a ControllerParams, a parameter set name or a TOML path",
        ))
    }
}

/// Offline estimation of a recorded session (`tactile-grasp estimate`): the bias model and the
/// controller's estimator replayed over the log's joint samples at the log's rate, with the
/// controller's contact test. `data`: a ROS 2 bag of JointState or a recording; `model`: a
/// `BiasModel` or a safetensors path; `params`: a `ControllerParams`, a bundled set name or a
/// TOML path. The estimator tares over the first `estimator.tare_time` seconds of the log
/// (start the log with the arm free). Returns `t`, `wrench_hand` (N x 6, hand frame, reaction
/// on the hand, as the controller sees it), `wrench_filtered` (before the threshold),
/// `sigma_hand`, `contact` (bool per sample), `events` (`[{"t", "kind"}]`: contact /
/// released), `rate_hz` (the median sample interval, which must be 10 Hz to 10 kHz), `tare` (the hand wrench the tare removed at its pose), `tare_torques`
/// (the zero per joint at the end, N m: the tare as the tracking moved it until the first
/// contact), `topic`, `time`, `time_note`. A log whose efforts never change on a joint (all
/// zero: a driver that does not fill `effort`) or whose values are out of a real arm's range
/// raises `InputError` naming the joint and the driver topic that fixes it. With `out`, also
/// writes `out/estimate.mcap`
/// (Foxglove) and `out/estimate.csv`.
///
/// The arm is the one the model stores (`BiasModel.arm`); `arm` is needed only for a model that
/// stores none (the bundled Mico otherwise), and a model that stores another arm than `arm` is
/// refused (`ModelError` naming both).
#[pyfunction]
#[pyo3(signature = (data, model, topic=None, time="header", params=None, out=None, arm=None))]
pub(crate) fn estimate<'py>(
    py: Python<'py>,
    data: PathBuf,
    model: &Bound<'py, PyAny>,
    topic: Option<String>,
    time: &str,
    params: Option<&Bound<'py, PyAny>>,
    out: Option<PathBuf>,
    arm: Option<PyRef<'py, Arm>>,
) -> PyResult<Bound<'py, PyDict>> {
    guard(|| {
        let time = time_source(time)?;
        let (model, robot) = model_and_arm(model, arm.as_deref().map(|a| &a.robot))?;
        let params = params_arg(params)?;
        let (log, run) = read_interruptible(
            py,
            |cancel| -> Result<_, tg_app::PipelineError> {
                let log = app::read_robot_joint_log(&data, topic.as_deref(), time, &robot, cancel)?;
                let run = app::estimate(&log, model, robot.clone(), &params)?;
                if let Some(dir) = &out {
                    std::fs::create_dir_all(dir).map_err(|source| tg_app::PipelineError::Io {
                        action: "create",
                        path: dir.clone(),
                        source,
                    })?;
                    run.write_mcap(
                        &dir.join("estimate.mcap"),
                        &log,
                        &robot,
                        &[("source".to_string(), data.display().to_string())],
                    )?;
                    run.write_csv(&dir.join("estimate.csv"))?;
                }
                Ok((log, run))
            },
            pipeline_error,
        )?;
        log_warnings(py, &log.warnings)?;
        estimate_dict(py, &log, &run)
    })
}
