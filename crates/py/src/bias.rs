//! `BiasModel`: tg-calibration's `AnyBiasModel` (train, predict, evaluate, safetensors files).

use std::ops::ControlFlow;
use std::path::PathBuf;
use std::sync::Mutex;

use numpy::{PyArray1, PyArray2, PyArrayMethods, PyUntypedArray, PyUntypedArrayMethods};
use pyo3::prelude::*;
use pyo3::types::{PyBytes, PyTuple, PyType};
use tg_calibration::{
    evaluate, train, AnyBiasModel, BiasKind, BiasModel as _, BiasWorkspace, Direction,
    FreeMotionDataset, NoBias, Optimizer, TensorDtype, TrainConfig, TrainReport,
};
use tg_kinematics::Robot;

use crate::arm::Arm;
use crate::arrays::{read_into, read_matrix, read_vec, vec_out, JointBuf};
use crate::errors::{calibration_error, guard, input_error, training_warning, TactileGraspError};
use crate::pyjson::to_py;

/// A model of the joint torque sensors' motion bias tau_bias(q, qd) (the paper's deep
/// calibration, Sec. II-C), so that the interaction torque is tau_int = tau_s - tau_bias.
///
/// Kinds (`kind`):
///
/// - ``"paper-mlp"``: the paper's model, one ReLU MLP per joint on (q_i, dir(qd_i)).
/// - ``"full-state-mlp"``: one MLP on every joint's (sin q, cos q, dir(qd)).
/// - ``"model-based"``: URDF gravity with per-joint scale, offset, Coulomb friction (with its
///   up/down asymmetry), viscous friction, a once-per-turn sensor error and, with
///   `gear_ripple=True`, the gear ripple, fitted by
///   regularised least squares (a physics baseline). Every trained kind learns the torque at
///   rest: the arm's inertial torque M(q) qdd is taken out of the data first (qdd from qd and
///   ``t``).
/// - ``"residual-mlp"``: the model-based baseline plus an ensemble of 5 MLPs on what it leaves,
///   with a per-input sigma that grows away from the training data (its own epochs and batch:
///   ``epochs`` and ``batch_size`` do not apply; ``hidden`` sets each member's widths).
/// - ``"identified"``: the arm's rigid-body dynamics with inertial parameters identified by
///   least squares towards the URDF's (Gaz et al. 2019) plus friction; trained on the sensed
///   torque with qdd (estimated from qd and ``t``), it predicts at qdd = 0 here.
/// - ``"motion-residual"``: the identified baseline plus an ensemble on (q, qd, qdd) that falls
///   back on the baseline away from its training data, with a sigma that grows there.
/// - ``"none"``: tau_bias = 0.
///
/// dir(qd) is the smooth sign tanh(qd / eps) (default eps = 0.01 rad/s) or a deadband sign.
///
/// Model files are safetensors with PyTorch ``nn.Sequential`` state-dict names, so a network
/// trained in PyTorch loads here (see docs/PYTHON.md and the calibration crate's FORMAT.md).
///
/// A model is immutable: every method only reads it, so one model can be shared by threads
/// (their `predict` batches run at once, the GIL released, each in its own workspace).
///
/// Example:
///     >>> model = tg.BiasModel.train("paper-mlp", q, qd, tau, epochs=20)  # doctest: +SKIP
///     >>> model.predict(q[0], qd[0])                                    # doctest: +SKIP
// The `>>>` lines are Python and this text is the class's docstring (pyo3): `q[0]` is no link.
#[allow(rustdoc::broken_intra_doc_links)]
#[pyclass(module = "tactile_grasp", frozen, from_py_object)]
#[derive(Debug)]
pub struct BiasModel {
    pub(crate) model: AnyBiasModel,
    report: Option<TrainReport>,
    workspaces: WorkspacePool,
}

impl Clone for BiasModel {
    fn clone(&self) -> Self {
        BiasModel {
            model: self.model.clone(),
            report: self.report.clone(),
            workspaces: WorkspacePool::default(),
        }
    }
}

impl BiasModel {
    pub(crate) fn new(model: AnyBiasModel) -> Self {
        BiasModel::with_report(model, None)
    }

    fn with_report(model: AnyBiasModel, report: Option<TrainReport>) -> Self {
        BiasModel {
            model,
            report,
            workspaces: WorkspacePool::default(),
        }
    }

    /// Runs `f` with a workspace of the model: one a finished call left in the pool, or a new
    /// one. Several threads at once each get their own.
    fn with_workspace<R>(&self, f: impl FnOnce(&AnyBiasModel, &mut BiasWorkspace) -> R) -> R {
        let mut ws = self
            .workspaces
            .take()
            .unwrap_or_else(|| self.model.workspace());
        let r = f(&self.model, &mut ws);
        self.workspaces.give(ws);
        r
    }
}

/// The workspaces of a Python `BiasModel`'s finished calls, so that a call does not allocate
/// one (a model-based workspace is a dozen buffers) unless several threads predict at once.
/// The lock is held only to pop or push; a poisoned lock (never expected: nothing panics while
/// holding it) just means fresh workspaces.
#[derive(Debug, Default)]
struct WorkspacePool(Mutex<Vec<BiasWorkspace>>);

impl WorkspacePool {
    /// At most this many idle workspaces are kept (threads predicting at once beyond it
    /// allocate their own for the call).
    const KEEP: usize = 16;

    fn take(&self) -> Option<BiasWorkspace> {
        self.0.lock().ok()?.pop()
    }

    fn give(&self, ws: BiasWorkspace) {
        if let Ok(mut idle) = self.0.lock() {
            if idle.len() < Self::KEEP {
                idle.push(ws);
            }
        }
    }
}

fn parse_kind(kind: &str) -> PyResult<BiasKind> {
    kind.parse().map_err(|_| {
        input_error(format!(
            "argument 'kind' must be one of 'paper-mlp', 'full-state-mlp', 'model-based', 'residual-mlp', 'identified', 'motion-residual', 'none', got '{kind}'"
        ))
    })
}

fn parse_dtype(dtype: &str) -> PyResult<TensorDtype> {
    match dtype {
        "float64" | "f64" => Ok(TensorDtype::F64),
        "float32" | "f32" => Ok(TensorDtype::F32),
        other => Err(input_error(format!(
            "argument 'dtype' must be 'float64' or 'float32', got '{other}'"
        ))),
    }
}

fn parse_direction(direction: &str, eps: f64) -> PyResult<Direction> {
    let d = match direction {
        "tanh" => Direction::Tanh { eps },
        "deadband" => Direction::Deadband { eps },
        other => {
            return Err(input_error(format!(
                "argument 'direction' must be 'tanh' or 'deadband', got '{other}'"
            )))
        }
    };
    d.validate().map_err(calibration_error)?;
    Ok(d)
}

/// The robot a call uses: the given arm, else the bundled Mico when the joint count fits.
fn robot_for(arm: Option<&Arm>, dof: usize) -> Option<Robot> {
    match arm {
        Some(a) => Some(a.robot.clone()),
        None if dof == 6 => Some(Robot::mico()),
        None => None,
    }
}

/// Refuses a matrix argument with another number of rows than `q`'s (`q_rows`): `others` are
/// the arguments' names and numbers of rows.
fn rows_as_q(q_rows: usize, others: &[(&str, usize)]) -> PyResult<()> {
    for &(name, rows) in others {
        if rows != q_rows {
            return Err(input_error(format!(
                "argument '{name}' has {rows} rows, 'q' has {q_rows}"
            )));
        }
    }
    Ok(())
}

/// A free-motion data set from (N, dof) arrays q, qd, tau and optional times t (N,).
pub(crate) fn dataset_from_arrays(
    q: &Bound<'_, PyAny>,
    qd: &Bound<'_, PyAny>,
    tau: &Bound<'_, PyAny>,
    t: Option<&Bound<'_, PyAny>>,
) -> PyResult<FreeMotionDataset> {
    let dof = second_dim("q", q)?;
    let (n, q) = read_matrix("q", q, dof)?;
    let (n_qd, qd) = read_matrix("qd", qd, dof)?;
    let (n_tau, tau) = read_matrix("tau", tau, dof)?;
    rows_as_q(n, &[("qd", n_qd), ("tau", n_tau)])?;
    let t = match t {
        Some(t) => {
            let t = read_vec("t", t)?;
            if t.len() != n {
                return Err(input_error(format!(
                    "argument 't' has length {}, 'q' has {n} rows",
                    t.len()
                )));
            }
            t
        }
        None => (0..n).map(|k| k as f64 * 1e-3).collect(),
    };
    FreeMotionDataset::from_columns(dof, t, q, qd, tau).map_err(calibration_error)
}

/// The column count of a 2-D argument (the joint count of a data set).
fn second_dim(argument: &str, obj: &Bound<'_, PyAny>) -> PyResult<usize> {
    if let Ok(arr) = obj.cast::<PyUntypedArray>() {
        if arr.ndim() == 2 && arr.shape()[1] > 0 {
            return Ok(arr.shape()[1]);
        }
    }
    Err(input_error(format!(
        "argument '{argument}' must be a 2-D float64 array of shape (N, dof)"
    )))
}

#[pymethods]
impl BiasModel {
    /// No calibration: tau_bias = 0 for `dof` joints. `residual_std` (N m per joint, default 0)
    /// is the uncertainty the controller then assumes for the raw torques.
    #[staticmethod]
    #[pyo3(signature = (dof = 6, residual_std = None))]
    fn none(dof: usize, residual_std: Option<&Bound<'_, PyAny>>) -> PyResult<Self> {
        guard(|| {
            if dof == 0 {
                return Err(input_error("argument 'dof' must be at least 1"));
            }
            // The range check comes before the allocation: `none(2**40)` must not try 8 TB.
            tg_calibration::limits::check_dof("dof", dof).map_err(calibration_error)?;
            let mut std = vec![0.0; dof];
            if let Some(s) = residual_std {
                read_into("residual_std", s, &mut std)?;
                if let Some(j) = std.iter().position(|v| *v < 0.0) {
                    return Err(input_error(format!(
                        "argument 'residual_std' is negative at index {j}"
                    )));
                }
            }
            Ok(BiasModel::new(NoBias::new(std).into()))
        })
    }

    /// Trains a bias model on free-motion data (no contact: the whole sensed torque is bias).
    ///
    /// `q`, `qd`, `tau` are (N, dof) float64 arrays of joint angles (rad), velocities (rad/s)
    /// and sensed torques (N m); `t` (N,) the sample times (default 1 ms apart). The data is
    /// split into training and validation sets by shuffled blocks of `block_len` consecutive
    /// samples (`validation_fraction` of them validate), so that neighbouring 1 kHz samples do
    /// not leak across the split.
    ///
    /// The defaults are the paper's: 50 epochs of batch 20 with Adam (lr 1e-3), hidden layers
    /// [32, 32] for the paper model and [64, 64] for the full-state model. `arm` (default: the
    /// bundled Mico for 6-joint data) gives the gravity of the model-based kind and the joint
    /// names. The GIL is released while training.
    ///
    /// With `remove_inertia` (the default, when there is an arm) the models learn the torque at
    /// rest: the arm's inertial torque M(q) qdd is taken out of `tau` first, with qdd the
    /// difference of `qd` over about 5 ms of `t` (pass `t` for data not sampled at 1 kHz).
    ///
    /// For "residual-mlp", `residual_gain_holdout` (default 0.2) is the fraction of the training
    /// blocks a pilot ensemble leaves out to fit each joint's gain of the correction in [0, 1]
    /// (the report's `residual_gain`); 0 adds the correction whole.
    ///
    /// `gear_ripple` (default False) fits the physics baseline's gear ripple (of "model-based"
    /// and of the residual model's baseline): each joint's order is chosen on held-out blocks
    /// among those whose period the data cover. Off by default: on the simulated Mico it did not
    /// lower the held-out error and added false contacts at untared starts (docs/CALIBRATION.md).
    ///
    /// `progress(report)` is called after every epoch with a dict (`epoch`, `epochs`,
    /// `train_loss`, `val_rmse`, `val_mse`, `elapsed_s`, ...). Returning False stops training
    /// early and keeps the model of the last epoch; an exception raised by the callback (or a
    /// KeyboardInterrupt) stops training and propagates.
    ///
    /// Data from which nothing can be learned are refused: no joint moving, fewer than 7
    /// distinct (q, qd) samples, `t` that does not increase (the inertia's qdd and the
    /// validation blocks need time order). What is only partly determined trains, with one
    /// `TrainingWarning` per fact (a joint that does not move, regressors the data do not
    /// separate, a validation set that repeats the training samples, a setting the kind does
    /// not use, such as `epochs` or `batch_size` for "residual-mlp" or "model-based"); the
    /// report's `warnings` keeps them. No figure of the report is NaN.
    ///
    /// Raises:
    ///     InputError: bad arrays or settings, too little data for the split, data that
    ///         cannot train (no motion, too few distinct samples, unordered `t`).
    ///     ModelError: training diverged or gave a non-finite figure, or the arm does not fit
    ///         the data.
    ///
    /// Warns:
    ///     TrainingWarning: for each entry of the report's `warnings`.
    #[staticmethod]
    #[pyo3(signature = (
        kind, q, qd, tau, *, t = None, arm = None, epochs = 50, batch_size = 20,
        learning_rate = 1e-3, optimizer = "adam", momentum = 0.0, seed = 0,
        validation_fraction = 0.2, block_len = 1000, hidden = None, direction = "tanh",
        direction_eps = 0.01, remove_inertia = true, residual_gain_holdout = 0.2,
        gear_ripple = false, progress = None
    ))]
    fn train(
        py: Python<'_>,
        kind: &str,
        q: &Bound<'_, PyAny>,
        qd: &Bound<'_, PyAny>,
        tau: &Bound<'_, PyAny>,
        t: Option<&Bound<'_, PyAny>>,
        arm: Option<PyRef<'_, Arm>>,
        epochs: usize,
        batch_size: usize,
        learning_rate: f64,
        optimizer: &str,
        momentum: f64,
        seed: u64,
        validation_fraction: f64,
        block_len: usize,
        hidden: Option<Vec<usize>>,
        direction: &str,
        direction_eps: f64,
        remove_inertia: bool,
        residual_gain_holdout: f64,
        gear_ripple: bool,
        progress: Option<Py<PyAny>>,
    ) -> PyResult<Self> {
        guard(|| {
            let kind = parse_kind(kind)?;
            let data = dataset_from_arrays(q, qd, tau, t)?;
            let robot = robot_for(arm.as_deref(), data.dof());
            let data = match &robot {
                Some(r) if r.dof() == data.dof() => data
                    .with_joint_names(r.joints().iter().map(|j| j.name.clone()).collect())
                    .map_err(calibration_error)?,
                _ => data,
            };
            let optimizer = match optimizer {
                "adam" => Optimizer::adam(learning_rate),
                "sgd" => Optimizer::sgd(learning_rate, momentum),
                other => {
                    return Err(input_error(format!(
                        "argument 'optimizer' must be 'adam' or 'sgd', got '{other}'"
                    )))
                }
            };
            let mut cfg = TrainConfig {
                epochs,
                batch_size,
                optimizer,
                seed,
                direction: parse_direction(direction, direction_eps)?,
                remove_inertia,
                residual_gain_holdout,
                gear_ripple,
                ..TrainConfig::default()
            };
            if let Some(h) = hidden {
                match kind {
                    BiasKind::FullStateMlp => cfg.full_state_hidden = h,
                    BiasKind::ResidualMlp | BiasKind::MotionResidual => cfg.residual_hidden = h,
                    _ => cfg.paper_hidden = h,
                }
            }
            let (train_set, val_set) = data
                .split(validation_fraction, block_len, seed)
                .map_err(calibration_error)?;
            let mut callback_error: Option<PyErr> = None;
            let result = py.detach(|| {
                // Every epoch, with or without a callback: Ctrl-C stops the training.
                let mut on_epoch = |report: &tg_calibration::EpochReport| {
                    Python::attach(|py| {
                        let outcome = py.check_signals().and_then(|()| match &progress {
                            Some(cb) => cb.call1(py, (to_py(py, report)?,)).map(Some),
                            None => Ok(None),
                        });
                        match outcome {
                            Ok(Some(v)) if v.bind(py).is(pyo3::types::PyBool::new(py, false)) => {
                                ControlFlow::Break(())
                            }
                            Ok(_) => ControlFlow::Continue(()),
                            Err(e) => {
                                callback_error = Some(e);
                                ControlFlow::Break(())
                            }
                        }
                    })
                };
                train(
                    kind,
                    &train_set,
                    &val_set,
                    &cfg,
                    robot.as_ref(),
                    &mut on_epoch,
                )
            });
            if let Some(e) = callback_error {
                return Err(e);
            }
            let (model, report) = result.map_err(calibration_error)?;
            // The model file names the arm (the URDF text and chain of `Arm.from_urdf`), so
            // that loading it with another arm is refused.
            let model = match &arm {
                Some(a) if kind != BiasKind::None => model
                    .with_robot(&a.robot, a.robot_source())
                    .map_err(calibration_error)?,
                _ => model,
            };
            // What the data leave undetermined, loudly: one TrainingWarning per warning of
            // the report (which keeps them in `training_report['warnings']` too).
            for w in &report.warnings {
                training_warning(py, w)?;
            }
            Ok(BiasModel::with_report(model, Some(report)))
        })
    }

    /// The predicted bias torques (N m). `q` and `qd` are one sample (dof,) or a batch
    /// (N, dof); the result has the same shape.
    fn predict<'py>(
        &self,
        py: Python<'py>,
        q: &Bound<'py, PyAny>,
        qd: &Bound<'py, PyAny>,
    ) -> PyResult<Bound<'py, PyAny>> {
        guard(|| {
            let n = self.model.dof();
            let batch = q.cast::<PyUntypedArray>().is_ok_and(|a| a.ndim() == 2);
            if !batch {
                let (mut qv, mut qdv, mut out) =
                    (JointBuf::new(n), JointBuf::new(n), JointBuf::new(n));
                read_into("q", q, &mut qv)?;
                read_into("qd", qd, &mut qdv)?;
                self.with_workspace(|model, ws| model.predict(&qv, &qdv, ws, &mut out));
                return Ok(vec_out(py, &out).into_any());
            }
            let (rows, qv) = read_matrix("q", q, n)?;
            let (rows_qd, qdv) = read_matrix("qd", qd, n)?;
            rows_as_q(rows, &[("qd", rows_qd)])?;
            let out = PyArray2::<f64>::zeros(py, [rows, n], false);
            // SAFETY: a new array nobody else sees yet, C-contiguous.
            let data = unsafe { out.as_slice_mut() }?;
            py.detach(|| {
                self.with_workspace(|model, ws| {
                    for k in 0..rows {
                        let s = k * n..(k + 1) * n;
                        model.predict(&qv[s.clone()], &qdv[s.clone()], ws, &mut data[s]);
                    }
                })
            });
            Ok(out.into_any())
        })
    }

    /// The predicted bias torques and, per joint, their predictive standard deviation (N m),
    /// as a tuple `(tau_bias, tau_std)`. The residual-mlp kind adds its ensemble's spread at
    /// this input to the held-out noise level (larger far from the training data); the other
    /// kinds return their `residual_std` for every input. Shapes as for `predict`.
    fn predict_with_std<'py>(
        &self,
        py: Python<'py>,
        q: &Bound<'py, PyAny>,
        qd: &Bound<'py, PyAny>,
    ) -> PyResult<(Bound<'py, PyAny>, Bound<'py, PyAny>)> {
        guard(|| {
            let n = self.model.dof();
            let batch = q.cast::<PyUntypedArray>().is_ok_and(|a| a.ndim() == 2);
            if !batch {
                let (mut qv, mut qdv) = (JointBuf::new(n), JointBuf::new(n));
                let (mut out, mut std) = (JointBuf::new(n), JointBuf::new(n));
                read_into("q", q, &mut qv)?;
                read_into("qd", qd, &mut qdv)?;
                self.with_workspace(|model, ws| {
                    model.predict_with_std(&qv, &qdv, ws, &mut out, &mut std)
                });
                return Ok((vec_out(py, &out).into_any(), vec_out(py, &std).into_any()));
            }
            let (rows, qv) = read_matrix("q", q, n)?;
            let (rows_qd, qdv) = read_matrix("qd", qd, n)?;
            rows_as_q(rows, &[("qd", rows_qd)])?;
            let out = PyArray2::<f64>::zeros(py, [rows, n], false);
            let std = PyArray2::<f64>::zeros(py, [rows, n], false);
            // SAFETY: new arrays nobody else sees yet, C-contiguous.
            let data = unsafe { out.as_slice_mut() }?;
            let sd = unsafe { std.as_slice_mut() }?;
            py.detach(|| {
                self.with_workspace(|model, ws| {
                    for k in 0..rows {
                        let s = k * n..(k + 1) * n;
                        model.predict_with_std(
                            &qv[s.clone()],
                            &qdv[s.clone()],
                            ws,
                            &mut data[s.clone()],
                            &mut sd[s],
                        );
                    }
                })
            });
            Ok((out.into_any(), std.into_any()))
        })
    }

    /// How well the model removes the bias from free-motion data (ideally held out): a dict
    /// with per-joint `raw_rmse`, `residual_rmse`, `residual_mean`, `residual_std` (N m) and, in
    /// the hand frame, `raw_wrench` / `residual_wrench` (force and torque RMS, N and N m), and
    /// how often the predicted sigma covers the residual: `coverage_1sigma`, `coverage_2sigma`
    /// per joint and `force_coverage_1sigma`, `force_coverage_2sigma` per hand force axis.
    /// With `remove_inertia` (default, when there is an arm) the data are scored at rest, as
    /// `BiasModel.train` trains: the arm's inertial torque is taken out of `tau` first.
    #[pyo3(signature = (q, qd, tau, *, t = None, arm = None, remove_inertia = true))]
    fn evaluate<'py>(
        &self,
        py: Python<'py>,
        q: &Bound<'py, PyAny>,
        qd: &Bound<'py, PyAny>,
        tau: &Bound<'py, PyAny>,
        t: Option<&Bound<'py, PyAny>>,
        arm: Option<PyRef<'py, Arm>>,
        remove_inertia: bool,
    ) -> PyResult<Bound<'py, PyAny>> {
        guard(|| {
            let data = dataset_from_arrays(q, qd, tau, t)?;
            let robot = robot_for(arm.as_deref(), data.dof());
            let data = match &robot {
                Some(r) if remove_inertia && r.dof() == data.dof() => {
                    data.without_inertia(r).map_err(calibration_error)?
                }
                _ => data,
            };
            let eval = py
                .detach(|| evaluate(&self.model, &data, robot.as_ref()))
                .map_err(calibration_error)?;
            to_py(py, &eval)
        })
    }

    /// Saves the model as a safetensors file (float64 tensors by default; "float32" is what
    /// PyTorch uses and halves the size).
    #[pyo3(signature = (path, dtype = "float64"))]
    fn save(&self, path: PathBuf, dtype: &str) -> PyResult<()> {
        guard(|| {
            let dtype = parse_dtype(dtype)?;
            // As the command line's --out: no FIFO, device or directory (InputError).
            tg_app::output::check_out_file(&path, "the model", &[])
                .map_err(crate::errors::pipeline_error)?;
            self.model.save_as(&path, dtype).map_err(calibration_error)
        })
    }

    /// Loads a model file written by `save`, by the command line, or by PyTorch
    /// (`safetensors.torch.save_file` with the metadata of docs/PYTHON.md). A model-based model
    /// fitted to a robot other than the bundled Mico or an embedded URDF needs `arm`. A model
    /// knows its robot: with `arm`, a file that stores another robot (other joints, chain or
    /// inertials) is refused.
    ///
    /// Raises:
    ///     MissingFileError: no such file.
    ///     FileFormatError: not a tactile-grasp bias model (the message names the tensor or
    ///         metadata key at fault), or its stored robot description cannot be read.
    ///     ModelError: `arm` is not the robot the model stores (the message names both).
    #[staticmethod]
    #[pyo3(signature = (path, arm = None))]
    fn load(path: PathBuf, arm: Option<PyRef<'_, Arm>>) -> PyResult<Self> {
        guard(|| {
            let model = match arm {
                Some(a) => AnyBiasModel::load_with_robot(&path, &a.robot),
                None => AnyBiasModel::load(&path),
            }
            .map_err(calibration_error)?;
            Ok(BiasModel::new(model))
        })
    }

    /// The model file's bytes (what `save` writes).
    #[pyo3(signature = (dtype = "float64"))]
    fn to_bytes<'py>(&self, py: Python<'py>, dtype: &str) -> PyResult<Bound<'py, PyBytes>> {
        guard(|| {
            let bytes = self
                .model
                .to_bytes_as(parse_dtype(dtype)?)
                .map_err(calibration_error)?;
            Ok(PyBytes::new(py, &bytes))
        })
    }

    /// A model from the bytes of a model file.
    #[classmethod]
    #[pyo3(signature = (data, arm = None))]
    fn from_bytes(
        _cls: &Bound<'_, PyType>,
        data: &[u8],
        arm: Option<PyRef<'_, Arm>>,
    ) -> PyResult<Self> {
        guard(|| {
            let model = match arm {
                Some(a) => AnyBiasModel::from_bytes_with_robot(data, &a.robot),
                None => AnyBiasModel::from_bytes(data),
            }
            .map_err(calibration_error)?;
            Ok(BiasModel::new(model))
        })
    }

    /// "none", "model-based", "paper-mlp", "full-state-mlp", "residual-mlp", "identified" or
    /// "motion-residual".
    #[getter]
    fn kind(&self) -> &'static str {
        self.model.kind().name()
    }

    /// Number of joints.
    #[getter]
    fn dof(&self) -> usize {
        self.model.dof()
    }

    /// The arm the model was fitted to, as the model file stores it (the bundled Mico or the
    /// URDF and chain given to `train`), or None when it does not name one (kind "none", a file
    /// written without it, or a robot known only by reference).
    #[getter]
    fn arm(&self) -> Option<Arm> {
        self.model
            .robot()
            .and_then(|(robot, source)| Arm::from_stored(robot, source))
    }

    /// Joint names stored with the model, if any.
    #[getter]
    fn joint_names(&self) -> Option<Vec<String>> {
        self.model.joint_names().map(<[String]>::to_vec)
    }

    /// Per-joint standard deviation of the calibrated residual on the validation data (N m):
    /// the uncertainty the controller propagates into the wrench estimate.
    #[getter]
    fn residual_std<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        vec_out(py, self.model.residual_std())
    }

    /// The direction convention, e.g. {"kind": "tanh", "eps": 0.01} (None for "none").
    #[getter]
    fn direction<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        match self.model.direction() {
            Some(d) => to_py(py, &d),
            None => Ok(py.None().into_bound(py)),
        }
    }

    /// The report of `train` (epochs, timings, validation RMSE, the per-epoch history), or None
    /// for a loaded model.
    #[getter]
    fn training_report<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        match &self.report {
            Some(r) => to_py(py, r),
            None => Ok(py.None().into_bound(py)),
        }
    }

    pub(crate) fn __repr__(&self) -> String {
        let std: Vec<String> = self
            .model
            .residual_std()
            .iter()
            .map(|s| format!("{s:.4}"))
            .collect();
        format!(
            "BiasModel(kind='{}', dof={}, residual_std=[{}])",
            self.model.kind().name(),
            self.model.dof(),
            std.join(", ")
        )
    }

    /// Pickle support: through the model file's bytes (float64, exact) and the training
    /// report as JSON (None for a loaded model), so that `training_report` survives.
    fn __reduce__<'py>(slf: &Bound<'py, Self>) -> PyResult<Bound<'py, PyTuple>> {
        let py = slf.py();
        let bytes = slf.get().model.to_bytes().map_err(calibration_error)?;
        let report = match &slf.get().report {
            Some(r) => Some(serde_json::to_string(r).map_err(|e| {
                TactileGraspError::new_err(format!("training report not serialisable: {e}"))
            })?),
            None => None,
        };
        let ctor = slf.get_type().getattr("_from_pickle")?;
        let args = (PyBytes::new(py, &bytes), report).into_pyobject(py)?;
        PyTuple::new(py, [ctor, args.into_any()])
    }

    /// The inverse of `__reduce__`: the model from its file bytes, with its training report.
    #[staticmethod]
    #[pyo3(signature = (data, report = None))]
    fn _from_pickle(data: &[u8], report: Option<&str>) -> PyResult<Self> {
        guard(|| {
            let model = AnyBiasModel::from_bytes(data).map_err(calibration_error)?;
            let report = match report {
                Some(text) => Some(serde_json::from_str(text).map_err(|e| {
                    input_error(format!("pickled training report is not valid: {e}"))
                })?),
                None => None,
            };
            Ok(BiasModel::with_report(model, report))
        })
    }
}
