//! `ControllerParams` and `TactileController` (tg-controller).

use std::path::PathBuf;

use numpy::{PyArray1, PyArrayMethods, PyUntypedArrayMethods};
use pyo3::prelude::*;
use pyo3::types::{PyBool, PyDict, PyFloat, PyList, PyString, PyTuple};
use tg_calibration::AnyBiasModel;
use tg_controller::{
    Command, ControllerParams as RsParams, ControllerState, Param, ParamKind, ParamValue,
    SensorSample, FINGER_CLOSURE_RANGE,
};
use tg_kinematics::nalgebra::Vector6;

use crate::arm::Arm;
use crate::arrays::{finite_scalar, read_into, vec_out, JointBuf};
use crate::bias::BiasModel;
use crate::errors::{
    controller_error, exclusive, extract_arg, guard, input_error, into_tree, shared, Checked,
    Signature,
};
use crate::pickle::reduce_to_from_state;

/// The controller's parameter set: the paper's Table I gains, the estimator filter, damping,
/// finger closing, lift and safety limits (SI units; docs/CONTROLLER.md explains each).
///
/// Bundled sets: "default" (Table I, corrected z-rotation sign, latched closing), "table1",
/// "table1-published" (the z-rotation law as printed) and "experiment" (eq. 45,
/// alpha_wx = 0.0025). `ControllerParams()` is the default set.
///
/// Example:
///     >>> p = tg.ControllerParams.named("default").replace({"laws.v_dz": 0.01})
///     >>> p.to_dict()["laws"]["v_dz"]
///     0.01
// The `>>>` lines are Python and this text is the class's docstring (pyo3): `["v_dz"]` is no
// link.
#[allow(rustdoc::broken_intra_doc_links)]
#[pyclass(module = "tactile_grasp", frozen, from_py_object)]
#[derive(Clone, Debug, PartialEq)]
pub struct ControllerParams {
    pub(crate) params: RsParams,
}

/// A Python value as the parameter's value: a number (not a bool), a sequence of 3 numbers,
/// a bool or a choice's name, by the parameter's kind. The range is checked by `Param::set`.
fn py_to_value(param: &Param, value: &Bound<'_, PyAny>) -> PyResult<ParamValue> {
    let wrong = |what: &str| {
        input_error(format!(
            "parameter '{}' must be {what}, got {}",
            param.key(),
            value
                .repr()
                .map(|r| r.to_string())
                .unwrap_or_else(|_| "?".into())
        ))
    };
    let number = |v: &Bound<'_, PyAny>| -> PyResult<f64> {
        if v.is_instance_of::<PyBool>() {
            return Err(wrong("a number"));
        }
        v.extract().map_err(|_| wrong("a number"))
    };
    Ok(match param.kind() {
        ParamKind::Number => ParamValue::Number(number(value)?),
        ParamKind::Triple => {
            let seq: Vec<Bound<'_, PyAny>> = value
                .try_iter()
                .map_err(|_| wrong("a sequence of 3 values"))?
                .collect::<PyResult<_>>()?;
            let [a, b, c] = seq.as_slice() else {
                return Err(wrong("a sequence of 3 values"));
            };
            ParamValue::Triple([number(a)?, number(b)?, number(c)?])
        }
        ParamKind::Flag => {
            if !value.is_instance_of::<PyBool>() {
                return Err(wrong("a bool"));
            }
            ParamValue::Flag(value.extract()?)
        }
        ParamKind::Choice(_) => ParamValue::Choice(value.extract().map_err(|_| wrong("a string"))?),
    })
}

fn value_to_py<'py>(py: Python<'py>, v: &ParamValue) -> PyResult<Bound<'py, PyAny>> {
    Ok(match v {
        ParamValue::Number(x) => PyFloat::new(py, *x).into_any(),
        ParamValue::Triple(x) => PyList::new(py, x)?.into_any(),
        ParamValue::Flag(b) => PyBool::new(py, *b).to_owned().into_any(),
        ParamValue::Choice(s) => PyString::new(py, s).into_any(),
    })
}

/// As Python writes the value, for `__repr__`.
fn repr_value(v: &ParamValue) -> String {
    match v {
        ParamValue::Number(x) => format!("{x:?}"),
        ParamValue::Triple([a, b, c]) => format!("[{a:?}, {b:?}, {c:?}]"),
        ParamValue::Flag(b) => if *b { "True" } else { "False" }.to_owned(),
        ParamValue::Choice(s) => format!("'{s}'"),
    }
}

/// The error for `p.laws.x` with no such field: an `AttributeError`, so `hasattr` and
/// `getattr(.., default)` work, with the table's message.
fn no_attribute(e: tg_controller::ControllerError) -> PyErr {
    pyo3::exceptions::PyAttributeError::new_err(e.to_string())
}

impl ControllerParams {
    /// Resolves the `params` argument of the controller and the simulation: a
    /// `ControllerParams`, a bundled set's name, or a TOML file path.
    pub(crate) fn from_arg(obj: &Bound<'_, PyAny>) -> PyResult<RsParams> {
        if let Ok(p) = obj.cast::<ControllerParams>() {
            return Ok(p.get().params.clone());
        }
        if let Ok(name) = obj.extract::<String>() {
            let is_bundled = RsParams::bundled_names().any(|n| n == name);
            let looks_like_path =
                name.ends_with(".toml") || name.contains(std::path::MAIN_SEPARATOR);
            return if is_bundled || !looks_like_path {
                RsParams::named(&name).map_err(controller_error)
            } else {
                RsParams::from_toml_file(&name).map_err(controller_error)
            };
        }
        if let Ok(path) = obj.extract::<PathBuf>() {
            return RsParams::from_toml_file(&path).map_err(controller_error);
        }
        Err(input_error(
            "argument 'params' must be a ControllerParams, a bundled set's name or a TOML file path",
        ))
    }
}

#[pymethods]
impl ControllerParams {
    #[new]
    #[pyo3(signature = (name = Checked("default".to_owned())), text_signature = "(name='default')")]
    fn py_new(name: Checked<String>) -> PyResult<Self> {
        Self::named(&name.0)
    }

    /// A bundled parameter set by name (see `bundled_names()`).
    #[staticmethod]
    fn named(name: &str) -> PyResult<Self> {
        guard(|| {
            Ok(ControllerParams {
                params: RsParams::named(name).map_err(controller_error)?,
            })
        })
    }

    /// Names of the bundled parameter sets.
    #[staticmethod]
    fn bundled_names() -> Vec<&'static str> {
        RsParams::bundled_names().collect()
    }

    /// Loads and validates a TOML parameter file (every section and field present).
    #[staticmethod]
    fn from_toml(path: PathBuf) -> PyResult<Self> {
        guard(|| {
            Ok(ControllerParams {
                params: RsParams::from_toml_file(&path).map_err(controller_error)?,
            })
        })
    }

    /// Parses and validates TOML text.
    #[staticmethod]
    fn from_toml_string(text: &str) -> PyResult<Self> {
        guard(|| {
            Ok(ControllerParams {
                params: RsParams::from_toml_str(text, "<string>").map_err(controller_error)?,
            })
        })
    }

    /// The parameters as TOML text (the layout of the bundled files).
    fn to_toml_string(&self) -> String {
        self.params.to_toml_string()
    }

    /// Writes the parameters to a TOML file.
    fn save(&self, path: PathBuf) -> PyResult<()> {
        // As the command line's --out: no FIFO, device or directory (InputError).
        tg_app::output::check_out_file(&path, "the parameters", &[])
            .map_err(crate::errors::pipeline_error)?;
        std::fs::write(&path, self.params.to_toml_string()).map_err(|e| {
            crate::errors::io_error(&path, &e, format!("cannot write {}: {e}", path.display()))
        })
    }

    /// The parameters as nested dicts, e.g. `p.to_dict()["laws"]["alpha_vz"]`.
    fn to_dict<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        let d = PyDict::new(py);
        for param in RsParams::parameters() {
            let section = match d.get_item(param.section())? {
                Some(section) => section.cast_into::<PyDict>()?,
                None => {
                    let section = PyDict::new(py);
                    d.set_item(param.section(), &section)?;
                    section
                }
            };
            section.set_item(param.field(), value_to_py(py, &param.get(&self.params))?)?;
        }
        Ok(d)
    }

    /// One value by dotted name: `p["laws.v_dz"]` (also `p.laws.v_dz`).
    ///
    /// Raises:
    ///     InputError: an unknown name.
    fn __getitem__<'py>(&self, py: Python<'py>, key: &str) -> PyResult<Bound<'py, PyAny>> {
        guard(|| {
            let param = RsParams::parameter(key).map_err(controller_error)?;
            value_to_py(py, &param.get(&self.params))
        })
    }

    /// A section's values as attributes: `p.laws.v_dz`, `p.closing.rule`.
    fn __getattr__(slf: &Bound<'_, Self>, name: &str) -> PyResult<ParamsSection> {
        match RsParams::parameters().iter().find(|p| p.section() == name) {
            Some(param) => Ok(ParamsSection {
                params: slf.clone().unbind(),
                section: param.section(),
            }),
            None => Err(pyo3::exceptions::PyAttributeError::new_err(format!(
                "'ControllerParams' object has no attribute '{name}'"
            ))),
        }
    }

    /// Every parameter: `(dotted name, unit, requirement)`, in the order of the TOML files,
    /// e.g. `("closing.contact_force", "N", "finite and > 0 N")`.
    #[staticmethod]
    fn parameters() -> Vec<(&'static str, &'static str, String)> {
        RsParams::parameters()
            .iter()
            .map(|p| (p.key(), p.unit(), p.requirement()))
            .collect()
    }

    /// A copy with some values changed, by dotted name: `p.replace({"laws.v_dz": 0.01})`.
    /// Each value is checked against its range as it is set, and the result as a whole (the
    /// bounds that name another parameter, the cross-field rules) once all are set, so the
    /// changes may come in any order. The parameters are set in place, not through TOML.
    ///
    /// Raises:
    ///     InputError: an unknown name, a value of the wrong type or out of its range.
    fn replace(&self, changes: &Bound<'_, PyDict>) -> PyResult<Self> {
        guard(|| {
            let mut params = self.params.clone();
            for (k, value) in changes.iter() {
                let key: String = k.extract().map_err(|_| {
                    input_error("parameter names must be strings such as 'laws.v_dz'")
                })?;
                let param = RsParams::parameter(&key).map_err(controller_error)?;
                param
                    .set(&mut params, py_to_value(param, &value)?)
                    .map_err(controller_error)?;
            }
            params.validate().map_err(controller_error)?;
            Ok(ControllerParams { params })
        })
    }

    fn __eq__(&self, other: &Bound<'_, PyAny>) -> bool {
        other
            .cast::<ControllerParams>()
            .is_ok_and(|o| o.get().params == self.params)
    }

    /// `ControllerParams.named(<closest bundled set>)` plus a `replace` of what differs, by
    /// dotted name in alphabetical order.
    fn __repr__(&self) -> String {
        let mut best: Option<(&str, Vec<String>)> = None;
        for name in RsParams::bundled_names() {
            let Ok(bundled) = RsParams::named(name) else {
                continue;
            };
            let mut diff: Vec<String> = RsParams::parameters()
                .iter()
                .filter(|p| p.get(&self.params) != p.get(&bundled))
                .map(|p| format!("'{}': {}", p.key(), repr_value(&p.get(&self.params))))
                .collect();
            diff.sort();
            if best.as_ref().is_none_or(|(_, d)| diff.len() < d.len()) {
                best = Some((name, diff));
            }
        }
        match best {
            Some((name, diff)) if diff.is_empty() => format!("ControllerParams.named('{name}')"),
            Some((name, diff)) => {
                format!(
                    "ControllerParams.named('{name}').replace({{{}}})",
                    diff.join(", ")
                )
            }
            None => "ControllerParams(...)".to_owned(),
        }
    }

    /// Pickle support: through the TOML text.
    fn __reduce__<'py>(slf: &Bound<'py, Self>) -> PyResult<Bound<'py, PyTuple>> {
        let py = slf.py();
        let ctor = slf.get_type().getattr("from_toml_string")?;
        let args = PyTuple::new(py, [slf.get().params.to_toml_string()])?;
        PyTuple::new(py, [ctor, args.into_any()])
    }
}

/// One section of a `ControllerParams` (`p.laws`, `p.closing`, ...), read as attributes:
/// `p.laws.v_dz`. A view of its parameters, which are immutable: change them with
/// `p.replace({"laws.v_dz": 0.01})`.
#[pyclass(module = "tactile_grasp", frozen)]
#[derive(Debug)]
pub struct ParamsSection {
    params: Py<ControllerParams>,
    section: &'static str,
}

#[pymethods]
impl ParamsSection {
    fn __getattr__<'py>(&self, py: Python<'py>, name: &str) -> PyResult<Bound<'py, PyAny>> {
        let key = format!("{}.{name}", self.section);
        let param = RsParams::parameter(&key).map_err(no_attribute)?;
        value_to_py(py, &param.get(&self.params.get().params))
    }

    fn __setattr__(&self, name: &str, _value: &Bound<'_, PyAny>) -> PyResult<()> {
        Err(pyo3::exceptions::PyAttributeError::new_err(format!(
            "ControllerParams are immutable: use p.replace({{'{}.{name}': ...}})",
            self.section
        )))
    }

    fn __dir__(&self) -> Vec<&'static str> {
        self.fields().collect()
    }

    fn __repr__(&self) -> String {
        let params = &self.params.get().params;
        let fields: Vec<String> = RsParams::parameters()
            .iter()
            .filter(|p| p.section() == self.section)
            .map(|p| format!("{}={}", p.field(), repr_value(&p.get(params))))
            .collect();
        format!("ParamsSection('{}', {})", self.section, fields.join(", "))
    }
}

impl ParamsSection {
    fn fields(&self) -> impl Iterator<Item = &'static str> + '_ {
        RsParams::parameters()
            .iter()
            .filter(|p| p.section() == self.section)
            .map(|p| p.field())
    }
}

/// The paper's tactile grasp controller: joint torques -> bias model -> hand wrench -> velocity
/// laws and finger closing -> joint velocity command. One `step` per control tick.
///
/// `bias` calibrates the torque sensors; `params` is a `ControllerParams`, a bundled set's name
/// or a TOML file; `arm` defaults to the bundled Mico; `rate_hz` is the control rate (1000 in
/// the paper, 100 on a real Mico).
///
/// After each `step`, the estimate and the grasp state are readable: `wrench` (hand frame,
/// filtered and thresholded, what the laws use), `wrench_sigma`, `status`, `twist`, ...
///
/// Bad arguments raise `InputError` and leave the controller untouched. A sample whose time
/// does not advance (or jumps past `safety.input_timeout`) puts the controller in the latched
/// "fault" status with a zero command, as on a real arm, until `reset()`.
///
/// Example:
///     >>> ctrl = tg.TactileController(tg.BiasModel.none(), "default", rate_hz=100.0)
///     >>> qd_cmd, finger = ctrl.step(q, np.zeros(6), tau_s)   # doctest: +SKIP
///
/// A controller is the state of one grasp attempt and cannot be shared by threads: a call
/// while another thread's call is using it raises `ConcurrentUseError` (each thread should make
/// its own controller). Its bias model and parameters are shared freely.
#[pyclass(module = "tactile_grasp")]
#[derive(Debug)]
pub struct TactileController {
    pub(crate) ctrl: tg_controller::TactileController<AnyBiasModel>,
    cmd: Command,
    next_t: f64,
    arm: Arm,
}

impl TactileController {
    pub(crate) fn build(
        bias: &BiasModel,
        params: RsParams,
        arm: Option<&Arm>,
        rate_hz: f64,
    ) -> PyResult<Self> {
        let arm = arm.cloned().unwrap_or_else(Arm::mico_arm);
        let ctrl = tg_controller::TactileController::new(
            arm.robot.clone(),
            bias.model.clone(),
            params,
            rate_hz,
        )
        .map_err(controller_error)?;
        Ok(TactileController {
            cmd: Command::new(arm.robot.dof()),
            ctrl,
            next_t: 0.0,
            arm,
        })
    }

    /// The arguments of `step` / `step_into` checked, then one tick.
    fn step_args(
        &mut self,
        q: &Bound<'_, PyAny>,
        qd: &Bound<'_, PyAny>,
        tau_s: &Bound<'_, PyAny>,
        t: Option<f64>,
        finger_closure: f64,
    ) -> PyResult<()> {
        let n = self.cmd.joint_velocity.len();
        let (mut qv, mut qdv, mut tv) = (JointBuf::new(n), JointBuf::new(n), JointBuf::new(n));
        read_into("q", q, &mut qv)?;
        read_into("qd", qd, &mut qdv)?;
        read_into("tau_s", tau_s, &mut tv)?;
        let finger_closure = finger_closure_in_range(finger_closure)?;
        let t = match t {
            Some(t) => finite_scalar("t", t)?,
            None => self.next_t,
        };
        self.tick(t, &qv, &qdv, &tv, finger_closure);
        Ok(())
    }

    /// One tick on checked inputs.
    fn tick(&mut self, t: f64, q: &[f64], qd: &[f64], tau_s: &[f64], finger_closure: f64) {
        let sample = SensorSample {
            t,
            q,
            qd,
            tau_s,
            finger_closure,
        };
        self.ctrl.step(&sample, &mut self.cmd);
        self.next_t = t + 1.0 / self.ctrl.rate_hz();
    }

    fn state(&self) -> &ControllerState {
        self.ctrl.state()
    }

    pub(crate) fn arm_source(&self) -> &crate::arm::ArmSource {
        &self.arm.source
    }
}

/// `finger_closure` checked as the controller checks it ([`FINGER_CLOSURE_RANGE`]), so that a
/// value in other units raises `InputError` and leaves the controller untouched instead of
/// faulting it.
fn finger_closure_in_range(value: f64) -> PyResult<f64> {
    let value = finite_scalar("finger_closure", value)?;
    let (min, max) = FINGER_CLOSURE_RANGE;
    if (min..=max).contains(&value) {
        Ok(value)
    } else {
        Err(input_error(format!(
            "argument 'finger_closure' must be in [{min}, {max}] (0 open .. 1 = 6800 Kinova \
             units), got {value}"
        )))
    }
}

fn opt_f64<'py>(py: Python<'py>, v: Option<f64>) -> Bound<'py, PyAny> {
    match v {
        Some(x) => PyFloat::new(py, x).into_any(),
        None => py.None().into_bound(py),
    }
}

fn v6<'py>(py: Python<'py>, v: &Vector6<f64>) -> Bound<'py, PyArray1<f64>> {
    vec_out(py, v.as_slice())
}

/// The parameters of `TactileController.step`, bound by the binding itself (see [`Signature`]).
const STEP: Signature<3, 2> = Signature {
    name: "TactileController.step()",
    required: ["q", "qd", "tau_s"],
    optional: ["t", "finger_closure"],
    positional: 3,
};

/// The parameters of `TactileController.step_into`.
const STEP_INTO: Signature<4, 2> = Signature {
    name: "TactileController.step_into()",
    required: ["q", "qd", "tau_s", "out"],
    optional: ["t", "finger_closure"],
    positional: 4,
};

/// The keyword arguments of `step` and `step_into` converted: `t` (None: the default time) and
/// `finger_closure` (default 0.0). Their finiteness is checked with the arrays, in `step_args`.
fn tick_options(
    t: Option<&Bound<'_, PyAny>>,
    finger_closure: Option<&Bound<'_, PyAny>>,
) -> PyResult<(Option<f64>, f64)> {
    Ok((
        extract_arg::<Option<f64>>("t", t, None)?,
        extract_arg("finger_closure", finger_closure, 0.0)?,
    ))
}

#[pymethods]
impl TactileController {
    #[new]
    #[pyo3(
        signature = (bias, params = None, *, arm = None, rate_hz = Checked(1000.0)),
        text_signature = "(bias, params=None, *, arm=None, rate_hz=1000.0)"
    )]
    fn py_new(
        bias: Checked<PyRef<'_, BiasModel>>,
        params: Option<&Bound<'_, PyAny>>,
        arm: Option<Checked<PyRef<'_, Arm>>>,
        rate_hz: Checked<f64>,
    ) -> PyResult<Self> {
        let (Checked(bias), arm, Checked(rate_hz)) = (bias, arm.map(|a| a.0), rate_hz);
        guard(|| {
            let params = match params {
                Some(p) => ControllerParams::from_arg(p)?,
                None => RsParams::default(),
            };
            Self::build(&bias, params, arm.as_deref(), rate_hz)
        })
    }

    /// One control tick. `q` (rad), `qd` (rad/s), `tau_s` (N m, the measured joint torques) are
    /// float64 vectors of `dof` values; `t` is the sample time in s (default: the previous
    /// sample's plus 1 / rate_hz, starting at 0); `finger_closure` the measured finger closure
    /// (0 open .. 1 = 6800 Kinova units).
    ///
    /// Returns (joint_velocity, finger): the joint velocity command (rad/s, within the URDF
    /// limits) and the finger target closure in [0, 1].
    // The call is bound here ([`STEP`]), not by pyo3, so that a wrong call raises the package's
    // errors without the Python wrapper's frame (`_boundary.SELF_CHECKED`).
    #[pyo3(
        signature = (*args, **kwargs),
        text_signature = "($self, q, qd, tau_s, *, t=None, finger_closure=0.0)"
    )]
    fn step<'py>(
        slf: &Bound<'py, Self>,
        args: &Bound<'py, PyTuple>,
        kwargs: Option<&Bound<'py, PyDict>>,
    ) -> PyResult<(Bound<'py, PyArray1<f64>>, f64)> {
        let py = slf.py();
        let ([q, qd, tau_s], [t, finger_closure]) = STEP.bind(args, kwargs)?;
        let (t, finger_closure) = tick_options(t.as_ref(), finger_closure.as_ref())?;
        let mut me = exclusive(slf)?;
        guard(|| {
            me.step_args(&q, &qd, &tau_s, t, finger_closure)?;
            Ok((vec_out(py, &me.cmd.joint_velocity), me.cmd.finger))
        })
        .map_err(|e| into_tree(py, e))
    }

    /// `step` writing the joint velocity command into `out` (a writeable, C-contiguous float64
    /// array of `dof` values, typically made once and reused) instead of a new array; returns
    /// the finger target. The same tick and checks as `step`, without the per-call allocation
    /// of the result, for loops that call it at 1 kHz. `out` is left untouched when an
    /// argument is refused.
    // Bound here as `step` is ([`STEP_INTO`]).
    #[pyo3(
        signature = (*args, **kwargs),
        text_signature = "($self, q, qd, tau_s, out, *, t=None, finger_closure=0.0)"
    )]
    fn step_into<'py>(
        slf: &Bound<'py, Self>,
        args: &Bound<'py, PyTuple>,
        kwargs: Option<&Bound<'py, PyDict>>,
    ) -> PyResult<f64> {
        let py = slf.py();
        let ([q, qd, tau_s, out], [t, finger_closure]) = STEP_INTO.bind(args, kwargs)?;
        let (t, finger_closure) = tick_options(t.as_ref(), finger_closure.as_ref())?;
        let mut me = exclusive(slf)?;
        guard(|| {
            let n = me.cmd.joint_velocity.len();
            let arr = out.cast::<PyArray1<f64>>().map_err(|_| {
                input_error(format!(
                    "argument 'out' must be a float64 numpy array of {n} values"
                ))
            })?;
            if !arr.is_c_contiguous() || arr.len() != n {
                return Err(input_error(format!(
                    "argument 'out' must be a C-contiguous float64 array of {n} values, got {} values",
                    arr.len()
                )));
            }
            // Before the tick, so that a refused `out` leaves the controller untouched.
            let mut writeable = arr.try_readwrite().map_err(|_| {
                input_error("argument 'out' must be writeable (and not borrowed elsewhere)")
            })?;
            me.step_args(&q, &qd, &tau_s, t, finger_closure)?;
            writeable
                .as_slice_mut()
                .map_err(|_| input_error("argument 'out' must be C-contiguous"))?
                .copy_from_slice(&me.cmd.joint_velocity);
            Ok(me.cmd.finger)
        })
        .map_err(|e| into_tree(py, e))
    }

    /// Back to the start of an attempt: status "approaching", fingers open, filters and
    /// velocity state cleared, faults forgotten; the default time restarts at 0.
    fn reset(slf: &Bound<'_, Self>) -> PyResult<()> {
        let mut me = exclusive(slf)?;
        me.ctrl.reset();
        me.next_t = 0.0;
        Ok(())
    }

    /// Pickle support: the bias model, the parameters, the arm, the rate and the controller's
    /// state (its filters, tare, monitors, phase and timers: `tg_controller`'s versioned
    /// snapshot, 2,272 bytes for 6 joints), from which the copy continues bit-identically. The
    /// size does not grow with the steps run; a snapshot of another version is refused.
    fn __reduce__<'py>(slf: &Bound<'py, Self>) -> PyResult<Bound<'py, PyTuple>> {
        let py = slf.py();
        // Exclusive: the snapshot is written by the routine that also restores it (it changes
        // nothing).
        let mut me = exclusive(slf)?;
        let bytes = me.ctrl.snapshot();
        let args = (
            BiasModel::new(me.ctrl.estimator().bias().clone()),
            ControllerParams {
                params: me.ctrl.params().clone(),
            },
            me.arm.clone(),
            me.ctrl.rate_hz(),
            pyo3::types::PyBytes::new(py, &bytes),
            me.next_t,
            me.cmd.joint_velocity.clone(),
            me.cmd.finger,
        );
        reduce_to_from_state(slf, args)
    }

    /// The inverse of `__reduce__` (not for direct use). A pickle of an older version (which
    /// carried the samples since the reset) is refused by the state's header, with InputError.
    #[staticmethod]
    #[pyo3(signature = (bias, params, arm, rate_hz, state, next_t = 0.0, joint_velocity = None, finger = 0.0))]
    #[allow(clippy::too_many_arguments)]
    fn _from_state(
        bias: PyRef<'_, BiasModel>,
        params: PyRef<'_, ControllerParams>,
        arm: PyRef<'_, Arm>,
        rate_hz: f64,
        state: &[u8],
        next_t: f64,
        joint_velocity: Option<Vec<f64>>,
        finger: f64,
    ) -> PyResult<Self> {
        guard(|| {
            let mut ctrl = Self::build(&bias, params.params.clone(), Some(&*arm), rate_hz)?;
            ctrl.ctrl.restore(state).map_err(controller_error)?;
            ctrl.next_t = finite_scalar("next_t", next_t)?;
            if let Some(v) = joint_velocity {
                if v.len() != ctrl.cmd.joint_velocity.len() {
                    return Err(input_error(format!(
                        "argument 'joint_velocity' has {} values, the controller {}",
                        v.len(),
                        ctrl.cmd.joint_velocity.len()
                    )));
                }
                ctrl.cmd.joint_velocity.copy_from_slice(&v);
            }
            ctrl.cmd.finger = finite_scalar("finger", finger)?;
            Ok(ctrl)
        })
    }

    /// Time of the last accepted sample, s.
    #[getter]
    fn t(slf: &Bound<'_, Self>) -> PyResult<f64> {
        let me = shared(slf)?;
        Ok(me.state().t)
    }

    /// The grasp status: "approaching", "in_contact", "closing", "grasped", "lifting",
    /// "lifted", "retreating", "failed" or "fault".
    #[getter]
    fn status(slf: &Bound<'_, Self>) -> PyResult<&'static str> {
        let me = shared(slf)?;
        Ok(me.state().status.name())
    }

    /// The status with its reason, e.g. "fault: 'q' holds a non-finite value at index 0".
    #[getter]
    fn status_detail(slf: &Bound<'_, Self>) -> PyResult<String> {
        let me = shared(slf)?;
        Ok(me.state().status.to_string())
    }

    /// Whether the object is held ("grasped", "lifting" or "lifted").
    #[getter]
    fn is_holding(slf: &Bound<'_, Self>) -> PyResult<bool> {
        let me = shared(slf)?;
        Ok(me.state().status.is_holding())
    }

    /// Whether the attempt is over ("lifted", "failed" or "fault").
    #[getter]
    fn is_final(slf: &Bound<'_, Self>) -> PyResult<bool> {
        let me = shared(slf)?;
        Ok(me.state().status.is_final())
    }

    /// The hand-frame wrench [f; tau] (N, N m) the laws use: low-passed, then thresholded.
    /// The reaction on the hand: pushing along hand +z gives f_z < 0.
    #[getter]
    fn wrench<'py>(slf: &Bound<'_, Self>, py: Python<'py>) -> PyResult<Bound<'py, PyArray1<f64>>> {
        let me = shared(slf)?;
        Ok(v6(py, &me.state().wrench.hand))
    }

    /// The hand-frame wrench low-passed, before the threshold.
    #[getter]
    fn wrench_filtered<'py>(
        slf: &Bound<'_, Self>,
        py: Python<'py>,
    ) -> PyResult<Bound<'py, PyArray1<f64>>> {
        let me = shared(slf)?;
        Ok(v6(py, &me.state().wrench.hand_filtered))
    }

    /// The hand-frame wrench straight from this tick's torques, less the per-joint zero (the
    /// tare, tracked in free space), before the low-pass and the threshold.
    #[getter]
    fn wrench_raw<'py>(
        slf: &Bound<'_, Self>,
        py: Python<'py>,
    ) -> PyResult<Bound<'py, PyArray1<f64>>> {
        let me = shared(slf)?;
        Ok(v6(py, &me.state().wrench.hand_raw))
    }

    /// The wrench in the base frame, straight from this tick's torques less the zero.
    #[getter]
    fn wrench_base<'py>(
        slf: &Bound<'_, Self>,
        py: Python<'py>,
    ) -> PyResult<Bound<'py, PyArray1<f64>>> {
        let me = shared(slf)?;
        Ok(v6(py, &me.state().wrench.base))
    }

    /// Standard deviation of each component of `wrench_raw` (N, N m), from the bias model's
    /// residual_std propagated through the Jacobian.
    #[getter]
    fn wrench_sigma<'py>(
        slf: &Bound<'_, Self>,
        py: Python<'py>,
    ) -> PyResult<Bound<'py, PyArray1<f64>>> {
        let me = shared(slf)?;
        Ok(v6(py, &me.state().wrench.sigma_hand))
    }

    /// The bias model's prediction this tick, N m.
    #[getter]
    fn tau_bias<'py>(
        slf: &Bound<'_, Self>,
        py: Python<'py>,
    ) -> PyResult<Bound<'py, PyArray1<f64>>> {
        let me = shared(slf)?;
        Ok(vec_out(py, &me.state().tau_bias))
    }

    /// tau_int = tau_s - tau_bias, N m.
    #[getter]
    fn tau_int<'py>(slf: &Bound<'_, Self>, py: Python<'py>) -> PyResult<Bound<'py, PyArray1<f64>>> {
        let me = shared(slf)?;
        Ok(vec_out(py, &me.state().tau_int))
    }

    /// The commanded hand twist [v; omega] (m/s, rad/s, hand frame) after speed caps and
    /// singularity/limit scaling.
    #[getter]
    fn twist<'py>(slf: &Bound<'_, Self>, py: Python<'py>) -> PyResult<Bound<'py, PyArray1<f64>>> {
        let me = shared(slf)?;
        Ok(v6(py, &me.state().twist_hand))
    }

    /// The finger target closure sent, [0, 1].
    #[getter]
    fn finger_target(slf: &Bound<'_, Self>) -> PyResult<f64> {
        let me = shared(slf)?;
        Ok(me.state().finger_target)
    }

    /// Time of the first detected contact, s (None before).
    #[getter]
    fn t_contact(slf: &Bound<'_, Self>) -> PyResult<Option<f64>> {
        let me = shared(slf)?;
        Ok(me.state().t_contact)
    }

    /// Time the grasp was detected, s (None before).
    #[getter]
    fn t_grasped(slf: &Bound<'_, Self>) -> PyResult<Option<f64>> {
        let me = shared(slf)?;
        Ok(me.state().t_grasped)
    }

    /// The whole state after the last tick as a dict (for logging): the attributes above plus
    /// `velocity_hand`, `convergence`, `closing_rate`, `lift_height`, `manipulability`,
    /// `near_singular`.
    #[getter]
    fn state_dict<'py>(slf: &Bound<'_, Self>, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        let me = shared(slf)?;
        let s = me.state();
        let d = PyDict::new(py);
        d.set_item("t", s.t)?;
        d.set_item("status", s.status.name())?;
        d.set_item("status_detail", s.status.to_string())?;
        d.set_item("wrench", v6(py, &s.wrench.hand))?;
        d.set_item("wrench_filtered", v6(py, &s.wrench.hand_filtered))?;
        d.set_item("wrench_raw", v6(py, &s.wrench.hand_raw))?;
        d.set_item("wrench_base", v6(py, &s.wrench.base))?;
        d.set_item("wrench_sigma", v6(py, &s.wrench.sigma_hand))?;
        d.set_item("tau_bias", vec_out(py, &s.tau_bias))?;
        d.set_item("tau_int", vec_out(py, &s.tau_int))?;
        d.set_item("velocity_hand", v6(py, &s.velocity_hand))?;
        d.set_item("twist", v6(py, &s.twist_hand))?;
        d.set_item("finger_target", s.finger_target)?;
        d.set_item("convergence", s.convergence)?;
        d.set_item("closing_rate", s.closing_rate)?;
        d.set_item("t_contact", opt_f64(py, s.t_contact))?;
        d.set_item("t_grasped", opt_f64(py, s.t_grasped))?;
        d.set_item("t_closing", opt_f64(py, s.t_closing))?;
        d.set_item("settled_window", s.settled_window.into_pyobject(py)?)?;
        d.set_item("regulation_timed_out", s.regulation_timed_out)?;
        d.set_item("mass_estimate", opt_f64(py, s.mass_estimate))?;
        d.set_item("wrench_sigma_excess", v6(py, &s.wrench.sigma_excess_hand))?;
        d.set_item("lift_height", s.lift_height)?;
        d.set_item("manipulability", s.wrench.conditioning.manipulability)?;
        d.set_item("near_singular", s.wrench.conditioning.near_singular)?;
        Ok(d)
    }

    /// The control rate, Hz.
    #[getter]
    fn rate_hz(slf: &Bound<'_, Self>) -> PyResult<f64> {
        let me = shared(slf)?;
        Ok(me.ctrl.rate_hz())
    }

    /// Number of joints.
    #[getter]
    fn dof(slf: &Bound<'_, Self>) -> PyResult<usize> {
        let me = shared(slf)?;
        Ok(me.cmd.joint_velocity.len())
    }

    /// A copy of the parameters.
    #[getter]
    fn params(slf: &Bound<'_, Self>) -> PyResult<ControllerParams> {
        let me = shared(slf)?;
        Ok(ControllerParams {
            params: me.ctrl.params().clone(),
        })
    }

    /// A copy of the bias model.
    #[getter]
    fn bias(slf: &Bound<'_, Self>) -> PyResult<BiasModel> {
        let me = shared(slf)?;
        Ok(BiasModel::new(me.ctrl.estimator().bias().clone()))
    }

    /// A copy of the arm.
    #[getter]
    fn arm(slf: &Bound<'_, Self>) -> PyResult<Arm> {
        let me = shared(slf)?;
        Ok(me.arm.clone())
    }

    fn __repr__(slf: &Bound<'_, Self>) -> PyResult<String> {
        let me = shared(slf)?;
        let params = ControllerParams {
            params: me.ctrl.params().clone(),
        };
        Ok(format!(
            "TactileController({}, {}, arm={}, rate_hz={:?})",
            BiasModel::new(me.ctrl.estimator().bias().clone()).__repr__(),
            params.__repr__(),
            crate::arm::repr(&me.arm),
            me.ctrl.rate_hz()
        ))
    }
}
