//! The real arms' logs from Python: `read_log` (the readers of `tg_logs`) and `evaluate` (the
//! command line's `evaluate`, [`tg_app::evaluate`]).

use std::path::PathBuf;

use pyo3::prelude::*;
use pyo3::types::PyDict;
use tg_app::evaluate::{evaluate_log, urdf_only_model, EvaluateConfig, Inertia};
use tg_calibration::FreeMotionDataset;
use tg_kinematics::Robot;

use crate::arm::Arm;
use crate::arrays::{matrix_out, read_matrix, read_vec, vec_out};
use crate::errors::{guard, input_error, pipeline_error};
use crate::pyjson::to_py;

/// The dict of a data set: `t` (N), `q`, `qd`, `tau` (N x dof), `qdd` (N x dof, or None),
/// `joint_names` (or None).
fn dataset_dict<'py>(py: Python<'py>, d: &FreeMotionDataset) -> PyResult<Bound<'py, PyDict>> {
    let (n, len) = (d.dof(), d.len());
    let out = PyDict::new(py);
    out.set_item("t", vec_out(py, d.t()))?;
    for (key, buf) in [("q", d.q()), ("qd", d.qd()), ("tau", d.tau())] {
        out.set_item(key, matrix_out(py, len, n, |r, j| buf[r * n + j]))?;
    }
    match d.qdd() {
        Some(a) => out.set_item("qdd", matrix_out(py, len, n, |r, j| a[r * n + j]))?,
        None => out.set_item("qdd", py.None())?,
    }
    out.set_item("joint_names", d.joint_names().map(<[String]>::to_vec))?;
    Ok(out)
}

/// A free-motion log: `{"t", "q", "qd", "tau", "qdd", "joint_names", "format"}` (float64
/// arrays, N and N x dof; `qdd` None when the log has none). `path`: a CSV data set
/// (`t,q1..qN,qd1..qdN,tau1..tauN`), a folder of the Franka log of Gaz et al. 2019 (q̈
/// estimated by a 41-sample Savitzky-Golay derivative of q̇ on a 1 ms grid) or a FloBaRoID
/// `.npz` (KUKA LWR4+, with the logged q̈; stamps from 0). Malformed files raise
/// `FileFormatError` (or `MissingFileError`) naming the file and the field.
#[pyfunction]
pub(crate) fn read_log<'py>(py: Python<'py>, path: PathBuf) -> PyResult<Bound<'py, PyDict>> {
    guard(|| {
        let format = tg_logs::detect(&path).map_err(|e| pipeline_error(e.into()))?;
        let data = py
            .detach(|| tg_logs::load_any(&path))
            .map_err(|e| pipeline_error(e.into()))?;
        let d = dataset_dict(py, &data)?;
        d.set_item("format", format.name())?;
        Ok(d)
    })
}

/// A data set from `read_log`'s dict (or any mapping with `t`, `q`, `qd`, `tau` and optional
/// `qdd`, `joint_names`).
fn dataset_from_dict(d: &Bound<'_, PyDict>) -> PyResult<FreeMotionDataset> {
    let get = |key: &str| -> PyResult<Bound<'_, PyAny>> {
        d.get_item(key)?
            .ok_or_else(|| input_error(format!("argument 'data' has no key '{key}'")))
    };
    let t = read_vec("data['t']", &get("t")?)?;
    let q_obj = get("q")?;
    let dof = q_obj
        .getattr("shape")
        .ok()
        .and_then(|s| s.extract::<Vec<usize>>().ok())
        .and_then(|s| s.get(1).copied())
        .ok_or_else(|| input_error("argument data['q'] must be an N x dof array"))?;
    let (rows, q) = read_matrix("data['q']", &q_obj, dof)?;
    let (rows_qd, qd) = read_matrix("data['qd']", &get("qd")?, dof)?;
    let (rows_tau, tau) = read_matrix("data['tau']", &get("tau")?, dof)?;
    for (name, r) in [("t", t.len()), ("qd", rows_qd), ("tau", rows_tau)] {
        if r != rows {
            return Err(input_error(format!(
                "argument data['{name}'] has {r} rows, data['q'] has {rows}"
            )));
        }
    }
    let mut data = FreeMotionDataset::from_columns(dof, t, q, qd, tau)
        .map_err(crate::errors::calibration_error)?;
    if let Some(qdd) = d.get_item("qdd")?.filter(|v| !v.is_none()) {
        let (r, a) = read_matrix("data['qdd']", &qdd, dof)?;
        if r != rows {
            return Err(input_error(format!(
                "argument data['qdd'] has {r} rows, data['q'] has {rows}"
            )));
        }
        data = data.with_qdd(a).map_err(crate::errors::calibration_error)?;
    }
    if let Some(names) = d.get_item("joint_names")?.filter(|v| !v.is_none()) {
        data = data
            .with_joint_names(names.extract()?)
            .map_err(crate::errors::calibration_error)?;
    }
    Ok(data)
}

/// Scores a bias model on a free-motion log, as `tactile-grasp evaluate`: returns the dict
/// `evaluation.json` holds (`torque_rms_nm`, `nmse`, `hand_force_rms_n`, `hand_torque_rms_nm`,
/// `coverage_1sigma`, `coverage_2sigma`, `damping`, `samples`, `model_kind`, `robot`,
/// `tip_link`, ...) and, with `out`, writes it there as `evaluation.json`.
///
/// `model`: a `BiasModel`, a model file's path, or `"urdf"` (the arm alone:
/// its rigid-body torque). `data`: a log's path (as `read_log`) or `read_log`'s dict. `arm`: the
/// robot (default: the model's own, else the bundled Mico for 6 joints). The torque predicted is
/// the model's output plus the arm's motion torque `inertia`: `"mass"` M(q) q̈ (what training
/// takes out), `"rigid-body"` M(q) q̈ + C(q, q̇) q̇, `"none"`; None: rigid-body for `"urdf"`, else
/// mass. The hand wrench is the damped least-squares (J Jᵀ + λ² I)⁻¹ J r, λ = `damping`;
/// `hand_force_low_passed_rms_n` scores it through a first-order low-pass at `low_pass_hz`
/// (None: the estimator's default, 20 Hz; 0: none), the force the controller reads.
// The signature's default is a literal, so that Python shows it: the library's default.
const _: () = assert!(tg_app::evaluate::DEFAULT_DAMPING == 1e-3);

#[pyfunction]
#[pyo3(signature = (model, data, out = None, *, arm = None, damping = 1e-3, inertia = None, low_pass_hz = None))]
pub(crate) fn evaluate<'py>(
    py: Python<'py>,
    model: &Bound<'py, PyAny>,
    data: &Bound<'py, PyAny>,
    out: Option<PathBuf>,
    arm: Option<PyRef<'py, Arm>>,
    damping: f64,
    inertia: Option<&str>,
    low_pass_hz: Option<f64>,
) -> PyResult<Bound<'py, PyAny>> {
    guard(|| {
        let given: Option<Robot> = arm.as_deref().map(|a| a.robot.clone());
        let (label, dataset) = if let Ok(d) = data.cast::<PyDict>() {
            ("<dict>".to_string(), dataset_from_dict(d)?)
        } else {
            let path: PathBuf = data
                .extract()
                .map_err(|_| input_error("argument 'data' must be a path or read_log's dict"))?;
            let d = py
                .detach(|| tg_logs::load_any(&path))
                .map_err(|e| pipeline_error(e.into()))?;
            (path.display().to_string(), d)
        };
        let urdf = model.extract::<String>().ok().filter(|s| s == "urdf");
        // The robot: the one the model stores (checked against `arm` when both are given), else
        // `arm`, else the bundled Mico (as `estimate`).
        let (m, kind, robot) = if urdf.is_some() {
            let robot = given.ok_or_else(|| {
                input_error("model 'urdf' scores the arm alone: pass arm=Arm.from_urdf(...)")
            })?;
            (
                urdf_only_model(&robot).map_err(pipeline_error)?,
                "urdf".to_string(),
                robot,
            )
        } else {
            let (m, robot) = crate::recording::model_and_arm(model, given.as_ref())?;
            let kind = m.kind().name().to_string();
            (m, kind, robot)
        };
        crate::arrays::finite_scalar("damping", damping)?;
        let inertia = match inertia {
            None if kind == "urdf" => Inertia::RigidBody,
            None | Some("mass") => Inertia::Mass,
            Some("rigid-body") => Inertia::RigidBody,
            Some("none") => Inertia::None,
            Some(other) => {
                return Err(input_error(format!(
                    "argument 'inertia' must be 'mass', 'rigid-body', 'none' or None, got '{other}'"
                )))
            }
        };
        if let Some(hz) = low_pass_hz {
            crate::arrays::finite_scalar("low_pass_hz", hz)?;
        }
        let cfg = EvaluateConfig {
            damping,
            inertia,
            data_label: label,
            low_pass_hz: low_pass_hz.unwrap_or_else(tg_app::evaluate::default_low_pass_hz),
        };
        let evaluation = py
            .detach(|| evaluate_log(&m, &kind, &dataset, &robot, &cfg))
            .map_err(pipeline_error)?;
        if let Some(dir) = out {
            tg_app::evaluate::write_evaluation(&dir, &evaluation).map_err(pipeline_error)?;
        }
        to_py(py, &evaluation)
    })
}
