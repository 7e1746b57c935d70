//! Rust results as Python dicts of floats and numpy arrays: observations, ground truth,
//! metrics, a grasp run and its trace.

use numpy::PyArray2;
use pyo3::prelude::*;
use pyo3::types::{PyDict, PyList};
use tg_app::grasp::GraspRun;
use tg_kinematics::nalgebra::Isometry3;
use tg_sim::{EpisodeMetrics, GroundTruth, Observation};

use crate::arrays::{matrix_out, vec_out};

fn pose_out<'py>(py: Python<'py>, pose: &Isometry3<f64>) -> Bound<'py, PyArray2<f64>> {
    let m = pose.to_homogeneous();
    matrix_out(py, 4, 4, |r, c| m[(r, c)])
}

pub(crate) fn observation_dict<'py>(
    py: Python<'py>,
    obs: &Observation,
) -> PyResult<Bound<'py, PyDict>> {
    let d = PyDict::new(py);
    d.set_item("t", obs.t)?;
    d.set_item("q", vec_out(py, &obs.q))?;
    d.set_item("qd", vec_out(py, &obs.qd))?;
    d.set_item("tau_s", vec_out(py, &obs.tau_measured))?;
    d.set_item("finger_closure", vec_out(py, &obs.finger_closure))?;
    Ok(d)
}

pub(crate) fn truth_dict<'py>(py: Python<'py>, t: &GroundTruth) -> PyResult<Bound<'py, PyDict>> {
    let d = PyDict::new(py);
    d.set_item("tau_true", vec_out(py, &t.tau_true))?;
    d.set_item("tau_ext", vec_out(py, &t.tau_ext))?;
    d.set_item("sensor_bias", vec_out(py, &t.sensor_bias))?;
    d.set_item(
        "contact_wrench_hand",
        vec_out(py, t.contact_wrench_hand.as_slice()),
    )?;
    d.set_item(
        "contact_wrench_base",
        vec_out(py, t.contact_wrench_base.as_slice()),
    )?;
    d.set_item(
        "object_contact_force",
        vec_out(py, t.object_contact_force.as_slice()),
    )?;
    d.set_item("finger_force", vec_out(py, &t.finger_force))?;
    d.set_item("finger_torque", vec_out(py, &t.finger_torque))?;
    d.set_item("hand_pose", pose_out(py, &t.hand_pose))?;
    match &t.object_pose {
        Some(p) => d.set_item("object_pose", pose_out(py, p))?,
        None => d.set_item("object_pose", py.None())?,
    }
    d.set_item("penetration", t.penetration)?;
    let c = PyDict::new(py);
    c.set_item("finger_object", t.contacts.finger_object.to_vec())?;
    c.set_item("palm_object", t.contacts.palm_object)?;
    c.set_item("robot_object", t.contacts.robot_object)?;
    c.set_item("object_table", t.contacts.object_table)?;
    c.set_item("robot_fixture", t.contacts.robot_fixture)?;
    d.set_item("contacts", c)?;
    Ok(d)
}

pub(crate) fn metrics_dict<'py>(
    py: Python<'py>,
    m: &EpisodeMetrics,
) -> PyResult<Bound<'py, PyDict>> {
    let d = PyDict::new(py);
    d.set_item("success", m.success)?;
    d.set_item("duration", m.duration)?;
    d.set_item("time_to_first_contact", m.time_to_first_contact)?;
    d.set_item("time_to_grasp", m.time_to_grasp)?;
    d.set_item("time_to_liftoff", m.time_to_liftoff)?;
    d.set_item("time_of_success", m.time_of_success)?;
    d.set_item("max_lift", m.max_lift)?;
    d.set_item("peak_contact_force", m.peak_contact_force)?;
    d.set_item("max_penetration", m.max_penetration)?;
    d.set_item("object_displacement", m.object_displacement)?;
    d.set_item("max_object_displacement", m.max_object_displacement)?;
    d.set_item("max_object_tilt", m.max_object_tilt)?;
    d.set_item("hold_slip", m.hold_slip)?;
    Ok(d)
}

fn rows_out<'py>(py: Python<'py>, rows: &[[f64; 6]]) -> Bound<'py, PyArray2<f64>> {
    matrix_out(py, rows.len(), 6, |r, c| rows[r][c])
}

pub(crate) fn grasp_dict<'py>(py: Python<'py>, run: &GraspRun) -> PyResult<Bound<'py, PyDict>> {
    let d = PyDict::new(py);
    let r = &run.report;
    d.set_item("success", r.metrics.success)?;
    d.set_item("metrics", metrics_dict(py, &r.metrics)?)?;
    d.set_item("final_status", &run.final_status)?;
    d.set_item("object", &r.object)?;
    d.set_item("seed", r.seed)?;
    d.set_item("control_steps", r.control_steps)?;
    d.set_item("wall_time", r.wall_time)?;
    d.set_item("real_time_factor", r.real_time_factor())?;
    let tr = &run.trace;
    let trace = PyDict::new(py);
    trace.set_item("t", vec_out(py, &tr.t))?;
    trace.set_item("wrench_estimated", rows_out(py, &tr.wrench_estimated))?;
    trace.set_item("wrench_sigma", rows_out(py, &tr.wrench_sigma))?;
    trace.set_item("wrench_true", rows_out(py, &tr.wrench_true))?;
    trace.set_item("status", PyList::new(py, &tr.status)?)?;
    trace.set_item("finger_target", vec_out(py, &tr.finger_target))?;
    trace.set_item("finger_closure", vec_out(py, &tr.finger_closure))?;
    trace.set_item("object_rise", vec_out(py, &tr.object_rise))?;
    trace.set_item("manipulability", vec_out(py, &tr.manipulability))?;
    trace.set_item("wrench_filtered", rows_out(py, &tr.wrench_filtered))?;
    trace.set_item("contact_true", PyList::new(py, &tr.contact_true)?)?;
    d.set_item("trace", trace)?;
    // Graded against the simulation's truth: false contacts, closings on air, the settled
    // window, the mass estimate (see tg_app::grade::GraspOutcome).
    d.set_item("outcome", crate::pyjson::to_py(py, &run.outcome)?)?;
    match &run.recording {
        Some(s) => {
            let rec = PyDict::new(py);
            rec.set_item("path", s.path.display().to_string())?;
            rec.set_item("messages", s.messages)?;
            rec.set_item("bytes", s.bytes)?;
            rec.set_item("chunks", s.chunks)?;
            rec.set_item("dropped", s.dropped)?;
            rec.set_item("topic_counts", s.topic_counts.clone())?;
            d.set_item("recording", rec)?;
        }
        None => d.set_item("recording", py.None())?,
    }
    Ok(d)
}
