//! `Sim` and `SimBatch` (tg-sim), the grasp episode of the run pipeline, free-motion collection,
//! and reading MCAP recordings (tg-recorder).

use std::path::PathBuf;
use std::sync::OnceLock;

use numpy::PyArray2;
use pyo3::prelude::*;
use pyo3::types::{PyBytes, PyDict, PyList, PyTuple};
use rayon::prelude::*;
use tg_app::{grasp::grasp_with_run_info, grasp::GraspRun, grasp::GraspSetup};
use tg_kinematics::nalgebra::{Isometry3, Vector6};
use tg_sim::{
    EpisodeGrader, EpisodeMetrics, ExcitationPlan, GroundTruth, JointCommand, ObjectSpec,
    Observation, Scene, SimConfig, GRASP_WORKSPACE_CENTER,
};

use crate::arm::ArmSource;
use crate::arrays::{finite_scalar, matrix_out, read_into, read_matrix, read_vec, vec_out};
use crate::controller::TactileController;
use crate::errors::{exclusive, guard, input_error, pipeline_error, shared, sim_error, Checked};

/// The bundled object scenes (`tg_sim`'s), by name.
pub(crate) fn bundled_objects() -> &'static [(&'static str, ObjectSpec)] {
    static OBJECTS: OnceLock<Vec<(&'static str, ObjectSpec)>> = OnceLock::new();
    OBJECTS.get_or_init(|| {
        ObjectSpec::bundled_names()
            .filter_map(|name| ObjectSpec::bundled(name).ok().map(|spec| (name, spec)))
            .collect()
    })
}

/// Where a scene came from: what pickling rebuilds it from (a file need not exist any more).
#[derive(Clone, Debug)]
pub(crate) enum SceneSource {
    /// A bundled scene, by name.
    Bundled(String),
    /// An object TOML file's text and the name it was read under (for errors).
    Toml { text: String, source: String },
}

impl SceneSource {
    pub(crate) fn parse(&self) -> PyResult<ObjectSpec> {
        match self {
            SceneSource::Bundled(name) => bundled_objects()
                .iter()
                .find(|(stem, _)| *stem == name)
                .map(|(_, spec)| spec.clone())
                .ok_or_else(|| input_error(format!("unknown bundled object '{name}'"))),
            SceneSource::Toml { text, source } => {
                ObjectSpec::from_toml_str(text, source).map_err(sim_error)
            }
        }
    }

    /// The pickled form: `(name, None, None)` or `(None, text, source)`.
    pub(crate) fn state(&self) -> (Option<&str>, Option<&str>, Option<&str>) {
        match self {
            SceneSource::Bundled(name) => (Some(name), None, None),
            SceneSource::Toml { text, source } => (None, Some(text), Some(source)),
        }
    }

    pub(crate) fn from_state(
        name: Option<String>,
        text: Option<String>,
        source: Option<String>,
    ) -> PyResult<Option<Self>> {
        Ok(match (name, text) {
            (Some(name), None) => Some(SceneSource::Bundled(name)),
            (None, Some(text)) => Some(SceneSource::Toml {
                text,
                source: source.unwrap_or_else(|| "<pickle>".into()),
            }),
            (None, None) => None,
            (Some(_), Some(_)) => {
                return Err(input_error(
                    "a pickled scene has a bundled name or a TOML text, not both",
                ))
            }
        })
    }
}

/// Resolves the `object` argument: a bundled scene's name, or a path to an object TOML file.
pub(crate) fn resolve_object(obj: &Bound<'_, PyAny>) -> PyResult<(ObjectSpec, SceneSource)> {
    if let Ok(name) = obj.extract::<String>() {
        if let Some((stem, spec)) = bundled_objects().iter().find(|(stem, _)| *stem == name) {
            return Ok((spec.clone(), SceneSource::Bundled((*stem).to_owned())));
        }
        if !(name.ends_with(".toml") || name.contains(std::path::MAIN_SEPARATOR)) {
            let names: Vec<&str> = bundled_objects().iter().map(|(s, _)| *s).collect();
            return Err(input_error(format!(
                "unknown object '{name}' (bundled: {}; or give the path of an object TOML file)",
                names.join(", ")
            )));
        }
    }
    let path: PathBuf = obj.extract().map_err(|_| {
        crate::errors::InputTypeError::new_err(
            "argument 'object' must be a bundled object's name, a file path or None",
        )
    })?;
    let source = path.display().to_string();
    let text = tg_sim::read_scene_file(&path).map_err(sim_error)?;
    let spec = ObjectSpec::from_toml_str(&text, &source).map_err(sim_error)?;
    Ok((spec, SceneSource::Toml { text, source }))
}

/// The optional `object` argument of `Sim` and `SimBatch`.
fn resolve_scene(object: Option<&Bound<'_, PyAny>>) -> PyResult<Option<(ObjectSpec, SceneSource)>> {
    object
        .filter(|o| !o.is_none())
        .map(resolve_object)
        .transpose()
}

/// One joint-velocity command and the finger target, as logged for replay.
type LoggedCommand = [f64; 7];

fn log_entry(cmd: &JointCommand) -> LoggedCommand {
    let mut e = [0.0; 7];
    e[..6].copy_from_slice(&cmd.joint_velocity);
    e[6] = cmd.finger;
    e
}

fn log_command(e: &LoggedCommand) -> JointCommand {
    let mut cmd = JointCommand {
        finger: e[6],
        ..JointCommand::default()
    };
    cmd.joint_velocity.copy_from_slice(&e[..6]);
    cmd
}

/// Little-endian float64 bytes (the pickled command log).
fn f64_bytes<'py>(py: Python<'py>, values: impl Iterator<Item = f64>) -> Bound<'py, PyBytes> {
    let bytes: Vec<u8> = values.flat_map(f64::to_le_bytes).collect();
    PyBytes::new(py, &bytes)
}

/// The inverse of [`f64_bytes`], in rows of `stride` values.
pub(crate) fn f64_rows(argument: &str, bytes: &[u8], stride: usize) -> PyResult<Vec<f64>> {
    if !bytes.len().is_multiple_of(8 * stride) {
        return Err(input_error(format!(
            "argument '{argument}' has {} bytes, not a whole number of {stride}-value rows",
            bytes.len()
        )));
    }
    Ok(bytes
        .chunks_exact(8)
        .map(|c| f64::from_le_bytes(c.try_into().expect("8 bytes")))
        .collect())
}

/// Replays `log` on a simulation right after its reset, grading it as it goes.
fn replay(
    sim: &mut tg_sim::Sim,
    grader: &mut EpisodeGrader,
    log: &[LoggedCommand],
) -> Result<(), tg_sim::SimError> {
    for e in log {
        sim.step_observed(&log_command(e), |t| grader.observe(t))?;
    }
    Ok(())
}

fn commands_from_bytes(argument: &str, bytes: &[u8]) -> PyResult<Vec<LoggedCommand>> {
    let v = f64_rows(argument, bytes, 7)?;
    Ok(v.chunks_exact(7)
        .map(|c| c.try_into().expect("7 values"))
        .collect())
}

fn config_for(control_rate_hz: u32) -> PyResult<SimConfig> {
    let config = SimConfig {
        control_rate_hz,
        ..SimConfig::default()
    };
    config.substeps().map_err(sim_error)?;
    Ok(config)
}

fn pose_out<'py>(py: Python<'py>, pose: &Isometry3<f64>) -> Bound<'py, PyArray2<f64>> {
    let m = pose.to_homogeneous();
    matrix_out(py, 4, 4, |r, c| m[(r, c)])
}

fn observation_dict<'py>(py: Python<'py>, obs: &Observation) -> PyResult<Bound<'py, PyDict>> {
    let d = PyDict::new(py);
    d.set_item("t", obs.t)?;
    d.set_item("q", vec_out(py, &obs.q))?;
    d.set_item("qd", vec_out(py, &obs.qd))?;
    d.set_item("tau_s", vec_out(py, &obs.tau_measured))?;
    d.set_item("finger_closure", vec_out(py, &obs.finger_closure))?;
    Ok(d)
}

fn truth_dict<'py>(py: Python<'py>, t: &GroundTruth) -> PyResult<Bound<'py, PyDict>> {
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

fn metrics_dict<'py>(py: Python<'py>, m: &EpisodeMetrics) -> PyResult<Bound<'py, PyDict>> {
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

fn grasp_dict<'py>(py: Python<'py>, run: &GraspRun) -> PyResult<Bound<'py, PyDict>> {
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

/// The simulated Kinova Mico (rapier3d) with a table and one object scene, stepped one control
/// period at a time with joint-velocity and finger commands, like the real arm.
///
/// `object` is a bundled scene's name (`Sim.object_names()`: "soda_can", "soda_can_backstop",
/// ...), the path of an object TOML file, or None for free space (the arm alone, starting at
/// `start`). `seed` draws the start pose and the sensor noise; `control_rate_hz` is 1000 (the
/// paper) or 100 (the real Mico API); physics always runs at 1 kHz.
///
/// Observations are dicts of float64 arrays: `t` (s), `q` (rad), `qd` (rad/s), `tau_s` (the
/// measured joint torques, N m: true transmitted torque + the sensor bias model) and
/// `finger_closure` (2 fingers, 0 open .. ~1.08). `ground_truth` holds what a real arm cannot
/// measure (the true contact wrench on the hand, the object pose, contacts).
///
/// A simulation cannot be shared by threads: a call that changes it (`step`, `reset`) while
/// another thread's call is using it (`run_grasp` runs with the GIL released) raises
/// `ConcurrentUseError`; each thread should make its own `Sim`.
///
/// Example:
///     >>> sim = tg.Sim("soda_can", seed=1, control_rate_hz=100)
///     >>> obs = sim.step(np.zeros(6), finger=0.0)
///     >>> round(obs["t"], 3)
///     0.01
#[pyclass(module = "tactile_grasp")]
pub struct Sim {
    sim: tg_sim::Sim,
    /// Grades the episode since the last reset from every physics step's truth (`metrics`).
    grader: EpisodeGrader,
    object: Option<ObjectSpec>,
    /// What pickling rebuilds the scene from.
    scene: Option<SceneSource>,
    config: SimConfig,
    /// The free-space start pose.
    start: [f64; 6],
    /// Every command since the last reset: pickling replays them (the run is deterministic).
    log: Vec<LoggedCommand>,
}

impl std::fmt::Debug for Sim {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(&self.repr())
    }
}

impl Sim {
    /// A new simulation; `seed` 0 is the state right after construction, any other seed a reset.
    fn build(
        scene: Option<(ObjectSpec, SceneSource)>,
        start: [f64; 6],
        config: SimConfig,
        seed: u64,
    ) -> PyResult<Self> {
        let (object, scene) = scene.unzip();
        let world = match &object {
            Some(spec) => Scene::Object(Box::new(spec.clone())),
            None => Scene::FreeSpace { start },
        };
        let mut sim = tg_sim::Sim::new(config.clone(), world).map_err(sim_error)?;
        if seed != 0 {
            sim.reset(seed).map_err(sim_error)?;
        }
        Ok(Sim {
            grader: EpisodeGrader::begin(sim.step_truth()),
            sim,
            object,
            scene,
            config,
            start,
            log: Vec::new(),
        })
    }

    fn repr(&self) -> String {
        let object = match &self.object {
            Some(o) => crate::arm::py_quote(&o.name),
            None => "None".into(),
        };
        format!(
            "Sim(object={object}, seed={}, control_rate_hz={})",
            self.sim.seed(),
            self.config.control_rate_hz
        )
    }
}

/// Reads a command into a `JointCommand`, checking it.
fn command(joint_velocity: &Bound<'_, PyAny>, finger: f64) -> PyResult<JointCommand> {
    let mut cmd = JointCommand::default();
    read_into("joint_velocity", joint_velocity, &mut cmd.joint_velocity)?;
    cmd.finger = finite_scalar("finger", finger)?;
    Ok(cmd)
}

#[pymethods]
impl Sim {
    #[new]
    #[pyo3(
        signature = (object = None, seed = Checked(0), control_rate_hz = Checked(1000), *, start = None),
        text_signature = "(object=None, seed=0, control_rate_hz=1000, *, start=None)"
    )]
    fn py_new(
        object: Option<&Bound<'_, PyAny>>,
        seed: Checked<u64>,
        control_rate_hz: Checked<u32>,
        start: Option<&Bound<'_, PyAny>>,
    ) -> PyResult<Self> {
        let (Checked(seed), Checked(control_rate_hz)) = (seed, control_rate_hz);
        guard(|| {
            let object = resolve_scene(object)?;
            let mut q0 = GRASP_WORKSPACE_CENTER;
            if let Some(s) = start {
                if object.is_some() {
                    return Err(input_error(
                        "argument 'start' is for free space (object=None); object scenes draw their start pose from the seed",
                    ));
                }
                read_into("start", s, &mut q0)?;
            }
            Sim::build(object, q0, config_for(control_rate_hz)?, seed)
        })
    }

    /// Pickle support: the scene, the seed and the commands since the last reset, which
    /// unpickling replays (the simulation is deterministic, so the copy continues
    /// bit-identically). Costs 56 bytes and one simulation step per step since the reset.
    fn __reduce__<'py>(slf: &Bound<'py, Self>) -> PyResult<Bound<'py, PyTuple>> {
        let py = slf.py();
        let me = shared(slf)?;
        let (name, text, source) = me
            .scene
            .as_ref()
            .map(SceneSource::state)
            .unwrap_or_default();
        let args = (
            name,
            text,
            source,
            me.start.to_vec(),
            me.sim.seed(),
            me.config.control_rate_hz,
            f64_bytes(py, me.log.iter().flatten().copied()),
        )
            .into_pyobject(py)?;
        let ctor = slf.get_type().getattr("_from_state")?;
        PyTuple::new(py, [ctor, args.into_any()])
    }

    /// The inverse of `__reduce__` (not for direct use).
    #[staticmethod]
    #[allow(clippy::too_many_arguments)]
    fn _from_state(
        py: Python<'_>,
        object_name: Option<String>,
        object_toml: Option<String>,
        object_source: Option<String>,
        start: [f64; 6],
        seed: u64,
        control_rate_hz: u32,
        commands: &[u8],
    ) -> PyResult<Self> {
        guard(|| {
            let scene = SceneSource::from_state(object_name, object_toml, object_source)?;
            let scene = match scene {
                Some(s) => Some((s.parse()?, s)),
                None => None,
            };
            let log = commands_from_bytes("commands", commands)?;
            let mut sim = Sim::build(scene, start, config_for(control_rate_hz)?, seed)?;
            py.detach(|| replay(&mut sim.sim, &mut sim.grader, &log))
                .map_err(sim_error)?;
            sim.log = log;
            Ok(sim)
        })
    }

    /// Names of the bundled object scenes.
    #[staticmethod]
    fn object_names() -> Vec<&'static str> {
        bundled_objects().iter().map(|(s, _)| *s).collect()
    }

    /// Starts a new episode (start pose drawn with `seed`, default: the current seed) and
    /// returns the first observation. Same scene + seed + commands = bit-identical run.
    #[pyo3(signature = (seed = None))]
    fn reset<'py>(
        slf: &Bound<'py, Self>,
        py: Python<'py>,
        seed: Option<u64>,
    ) -> PyResult<Bound<'py, PyDict>> {
        let mut me = exclusive(slf)?;
        guard(|| {
            let seed = seed.unwrap_or(me.sim.seed());
            let obs = *me.sim.reset(seed).map_err(sim_error)?;
            me.grader = EpisodeGrader::begin(me.sim.step_truth());
            me.log.clear();
            observation_dict(py, &obs)
        })
    }

    /// Advances one control period holding the command: `joint_velocity` (6 values, rad/s,
    /// clamped to the URDF limits) and `finger` (target closure, 0 open .. 1 closed). Returns
    /// the new observation.
    #[pyo3(signature = (joint_velocity, finger = 0.0))]
    fn step<'py>(
        slf: &Bound<'py, Self>,
        py: Python<'py>,
        joint_velocity: &Bound<'py, PyAny>,
        finger: f64,
    ) -> PyResult<Bound<'py, PyDict>> {
        let mut me = exclusive(slf)?;
        guard(|| {
            let cmd = command(joint_velocity, finger)?;
            let me = &mut *me;
            let grader = &mut me.grader;
            let obs = *me
                .sim
                .step_observed(&cmd, |t| grader.observe(t))
                .map_err(sim_error)?;
            me.log.push(log_entry(&cmd));
            observation_dict(py, &obs)
        })
    }

    /// The last observation.
    #[getter]
    fn observation<'py>(slf: &Bound<'_, Self>, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        let me = shared(slf)?;
        observation_dict(py, me.sim.observation())
    }

    /// What the simulation knows and a real arm does not, at the last observation:
    /// `contact_wrench_hand` / `contact_wrench_base` (the true wrench ON the hand, [f; tau]
    /// about the hand origin), `tau_true`, `tau_ext`, `sensor_bias`, `finger_force`,
    /// `hand_pose` and `object_pose` (4x4 in the base frame), `penetration`, `contacts`.
    #[getter]
    fn ground_truth<'py>(slf: &Bound<'_, Self>, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        let me = shared(slf)?;
        truth_dict(py, me.sim.ground_truth())
    }

    /// The episode metrics so far (success, times to contact / grasp / lift-off, peak force,
    /// object displacement and tilt, ...).
    #[getter]
    fn metrics<'py>(slf: &Bound<'_, Self>, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        let me = shared(slf)?;
        metrics_dict(py, &me.grader.metrics())
    }

    /// Simulated time since the reset, s.
    #[getter]
    fn time(slf: &Bound<'_, Self>) -> PyResult<f64> {
        let me = shared(slf)?;
        Ok(me.sim.time())
    }

    /// The seed of the current episode.
    #[getter]
    fn seed(slf: &Bound<'_, Self>) -> PyResult<u64> {
        let me = shared(slf)?;
        Ok(me.sim.seed())
    }

    /// The control rate, Hz.
    #[getter]
    fn control_rate_hz(slf: &Bound<'_, Self>) -> PyResult<u32> {
        let me = shared(slf)?;
        Ok(me.config.control_rate_hz)
    }

    /// The object scene's name (None in free space).
    #[getter]
    fn object(slf: &Bound<'_, Self>) -> PyResult<Option<String>> {
        let me = shared(slf)?;
        Ok(me.object.as_ref().map(|o| o.name.clone()))
    }

    /// Plays a whole grasp episode with `controller` (its parameters and bias model; its own
    /// state is not used or changed) in Rust with the GIL released: a fresh episode of this
    /// scene with `seed` (default: the current seed), until success, failure or `max_time`
    /// seconds. `record` writes the episode to an MCAP file (Foxglove opens it;
    /// `read_recording` reads it). This simulation's own state is not changed.
    ///
    /// Returns a dict: `success`, `metrics`, `final_status`, `control_steps`, `wall_time`,
    /// `real_time_factor`, `trace` (per-tick arrays: `t`, `wrench_estimated`, `wrench_sigma`,
    /// `wrench_true` (N x 6, hand frame), `status`, `finger_target`, `finger_closure`,
    /// `object_rise`, `manipulability`) and `recording` (statistics, or None).
    #[pyo3(signature = (controller, *, seed = None, max_time = 60.0, record = None))]
    fn run_grasp<'py>(
        slf: &Bound<'py, Self>,
        py: Python<'py>,
        controller: &Bound<'py, TactileController>,
        seed: Option<u64>,
        max_time: f64,
        record: Option<PathBuf>,
    ) -> PyResult<Bound<'py, PyDict>> {
        // Held (shared) for the whole episode: reads of this Sim from other threads go on,
        // calls that change it raise ConcurrentUseError meanwhile.
        let me = shared(slf)?;
        let controller = shared(controller)?;
        guard(|| {
            let Some(object) = &me.object else {
                return Err(input_error(
                    "run_grasp needs an object scene (this Sim is free space)",
                ));
            };
            if !matches!(controller.arm_source(), ArmSource::Mico) {
                return Err(input_error(
                    "run_grasp needs a controller for the bundled Mico (the simulated arm)",
                ));
            }
            let rate = me.config.control_rate_hz as f64;
            if controller.ctrl.rate_hz() != rate {
                return Err(input_error(format!(
                    "the controller runs at {} Hz, the simulation at {rate} Hz",
                    controller.ctrl.rate_hz()
                )));
            }
            let max_time = finite_scalar("max_time", max_time)?;
            let setup = GraspSetup {
                object: object.clone(),
                seed: seed.unwrap_or(me.sim.seed()),
                sim: me.config.clone(),
                params: controller.ctrl.params().clone(),
                max_time,
            };
            let model = controller.ctrl.estimator().bias().clone();
            drop(controller);
            // Ctrl-C ends the episode at its next control period (the recording finished) and
            // raises KeyboardInterrupt here.
            let (cancel, raised) = crate::interrupt::signal_cancel();
            let run =
                py.detach(|| grasp_with_run_info(&setup, model, record.as_deref(), &[], &cancel));
            if let Some(e) = crate::interrupt::take_raised(&raised) {
                return Err(e);
            }
            grasp_dict(py, &run.map_err(pipeline_error)?)
        })
    }

    /// Free-motion data for the calibration (no contact): every joint swept both ways at
    /// `speeds` (rad/s) about `center` (default: the grasp workspace) within `range` (rad),
    /// then random multi-joint moves, for `duration` seconds of simulated time, with the GIL
    /// released. Ctrl-C stops it within 0.1 s of simulated time and raises KeyboardInterrupt.
    ///
    /// Returns a dict of arrays: `t` (N,), `q`, `qd`, `tau` (the measured torques, N x 6),
    /// `tau_true` (without the sensor bias), and `rate_hz`, `contact_rows` (rows with arm-table
    /// contact; 0). `q`, `qd` and `tau` go straight into `BiasModel.train`.
    #[staticmethod]
    #[pyo3(signature = (duration = 60.0, *, seed = 0, control_rate_hz = 1000, speeds = None, center = None, range = None))]
    fn collect_free_motion<'py>(
        py: Python<'py>,
        duration: f64,
        seed: u64,
        control_rate_hz: u32,
        speeds: Option<&Bound<'py, PyAny>>,
        center: Option<&Bound<'py, PyAny>>,
        range: Option<&Bound<'py, PyAny>>,
    ) -> PyResult<Bound<'py, PyDict>> {
        guard(|| {
            let mut plan = ExcitationPlan {
                duration: finite_scalar("duration", duration)?,
                seed,
                ..ExcitationPlan::default()
            };
            if let Some(s) = speeds {
                plan.speeds = read_vec("speeds", s)?;
            }
            if let Some(c) = center {
                read_into("center", c, &mut plan.center)?;
            }
            if let Some(r) = range {
                read_into("range", r, &mut plan.range)?;
            }
            let config = config_for(control_rate_hz)?;
            // Ctrl-C stops the collection within 0.1 s of simulated time and raises
            // KeyboardInterrupt here.
            let (cancel, raised) = crate::interrupt::signal_cancel();
            let log = py.detach(|| {
                tg_sim::collect_free_motion_until(&config, &plan, &|| cancel.is_cancelled())
            });
            if let Some(e) = crate::interrupt::take_raised(&raised) {
                return Err(e);
            }
            let log = log.map_err(sim_error)?;
            let d = PyDict::new(py);
            let m = |v: &[f64]| matrix_out(py, log.rows, 6, |r, c| v[r * 6 + c]);
            d.set_item("t", vec_out(py, &log.t))?;
            d.set_item("q", m(&log.q))?;
            d.set_item("qd", m(&log.qd))?;
            d.set_item("tau", m(&log.tau_measured))?;
            d.set_item("tau_true", m(&log.tau_true))?;
            d.set_item("rate_hz", log.rate_hz)?;
            d.set_item("contact_rows", log.contact_rows)?;
            Ok(d)
        })
    }

    fn __repr__(slf: &Bound<'_, Self>) -> PyResult<String> {
        let me = shared(slf)?;
        Ok(me.repr())
    }
}

/// N independent simulations of one object scene stepped together in one call, in parallel on
/// all cores with the GIL released: the per-call cost of the Python boundary is paid once for N
/// environments (reinforcement learning). Environment i starts with seed `seed + i`.
///
/// `step(joint_velocity (N, 6), finger (N,))` returns stacked observations: `t` (N,), `q`, `qd`,
/// `tau_s` (N, 6), `finger_closure` (N, 2), and the true `contact_wrench_hand` (N, 6).
///
/// A batch cannot be shared by threads: any call while another thread's `step` or `reset`
/// runs (the GIL released) raises `ConcurrentUseError`; each thread should make its own.
#[pyclass(module = "tactile_grasp")]
pub struct SimBatch {
    sims: Vec<tg_sim::Sim>,
    /// Per environment, the grader of its episode since its last reset (`metrics`).
    graders: Vec<EpisodeGrader>,
    /// Per environment, the commands since its last reset (pickling replays them).
    logs: Vec<Vec<LoggedCommand>>,
    object: Option<ObjectSpec>,
    scene: Option<SceneSource>,
    config: SimConfig,
    first_seed: u64,
}

/// The most environments one `SimBatch` holds (each is a full simulation, about 1 MB).
pub const MAX_ENVS: usize = 4096;

impl SimBatch {
    /// `seeds.len()` environments of one scene, environment i reset with `seeds[i]`.
    fn build(
        py: Python<'_>,
        scene: Option<(ObjectSpec, SceneSource)>,
        config: SimConfig,
        seeds: &[u64],
        first_seed: u64,
    ) -> PyResult<Self> {
        let (object, scene) = scene.unzip();
        let world = match &object {
            Some(spec) => Scene::Object(Box::new(spec.clone())),
            None => Scene::FreeSpace {
                start: GRASP_WORKSPACE_CENTER,
            },
        };
        let sims = py
            .detach(|| {
                seeds
                    .par_iter()
                    .map(|&seed| {
                        let mut sim = tg_sim::Sim::new(config.clone(), world.clone())?;
                        sim.reset(seed)?;
                        Ok(sim)
                    })
                    .collect::<Result<Vec<_>, tg_sim::SimError>>()
            })
            .map_err(sim_error)?;
        Ok(SimBatch {
            logs: vec![Vec::new(); sims.len()],
            graders: sims
                .iter()
                .map(|s| EpisodeGrader::begin(s.step_truth()))
                .collect(),
            sims,
            object,
            scene,
            config,
            first_seed,
        })
    }
}

impl std::fmt::Debug for SimBatch {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "SimBatch(num_envs={})", self.sims.len())
    }
}

fn batch_dict<'py>(py: Python<'py>, sims: &[tg_sim::Sim]) -> PyResult<Bound<'py, PyDict>> {
    let n = sims.len();
    let obs = |i: usize| sims[i].observation();
    let d = PyDict::new(py);
    let t: Vec<f64> = (0..n).map(|i| obs(i).t).collect();
    d.set_item("t", vec_out(py, &t))?;
    d.set_item("q", matrix_out(py, n, 6, |r, c| obs(r).q[c]))?;
    d.set_item("qd", matrix_out(py, n, 6, |r, c| obs(r).qd[c]))?;
    d.set_item("tau_s", matrix_out(py, n, 6, |r, c| obs(r).tau_measured[c]))?;
    d.set_item(
        "finger_closure",
        matrix_out(py, n, 2, |r, c| obs(r).finger_closure[c]),
    )?;
    let w = |i: usize| -> Vector6<f64> { sims[i].ground_truth().contact_wrench_hand };
    d.set_item("contact_wrench_hand", matrix_out(py, n, 6, |r, c| w(r)[c]))?;
    Ok(d)
}

#[pymethods]
impl SimBatch {
    #[new]
    #[pyo3(
        signature = (num_envs, object = None, seed = Checked(0), control_rate_hz = Checked(1000)),
        text_signature = "(num_envs, object=None, seed=0, control_rate_hz=1000)"
    )]
    fn py_new(
        py: Python<'_>,
        num_envs: Checked<usize>,
        object: Option<&Bound<'_, PyAny>>,
        seed: Checked<u64>,
        control_rate_hz: Checked<u32>,
    ) -> PyResult<Self> {
        let (Checked(num_envs), Checked(seed)) = (num_envs, seed);
        guard(|| {
            if !(1..=MAX_ENVS).contains(&num_envs) {
                return Err(input_error(format!(
                    "argument 'num_envs' must be in 1..={MAX_ENVS}, got {num_envs}"
                )));
            }
            let Some(last) = seed.checked_add(num_envs as u64 - 1) else {
                return Err(input_error(format!(
                    "argument 'seed' is {seed}: the seeds seed..seed + num_envs - 1 overflow 2**64"
                )));
            };
            let scene = resolve_scene(object)?;
            let config = config_for(control_rate_hz.0)?;
            let seeds: Vec<u64> = (seed..=last).collect();
            SimBatch::build(py, scene, config, &seeds, seed)
        })
    }

    /// Pickle support: the scene, each environment's seed and its commands since its last
    /// reset, which unpickling replays (bit-identical continuation; see `Sim.__reduce__`).
    fn __reduce__<'py>(slf: &Bound<'py, Self>) -> PyResult<Bound<'py, PyTuple>> {
        let py = slf.py();
        let me = shared(slf)?;
        let (name, text, source) = me
            .scene
            .as_ref()
            .map(SceneSource::state)
            .unwrap_or_default();
        let seeds: Vec<u64> = me.sims.iter().map(tg_sim::Sim::seed).collect();
        let logs: Vec<Bound<'py, PyBytes>> = me
            .logs
            .iter()
            .map(|l| f64_bytes(py, l.iter().flatten().copied()))
            .collect();
        let args = (
            name,
            text,
            source,
            me.config.control_rate_hz,
            me.first_seed,
            seeds,
            logs,
        )
            .into_pyobject(py)?;
        let ctor = slf.get_type().getattr("_from_state")?;
        PyTuple::new(py, [ctor, args.into_any()])
    }

    /// The inverse of `__reduce__` (not for direct use).
    #[staticmethod]
    #[allow(clippy::too_many_arguments)]
    fn _from_state(
        py: Python<'_>,
        object_name: Option<String>,
        object_toml: Option<String>,
        object_source: Option<String>,
        control_rate_hz: u32,
        first_seed: u64,
        seeds: Vec<u64>,
        commands: Vec<Vec<u8>>,
    ) -> PyResult<Self> {
        guard(|| {
            if seeds.is_empty() || seeds.len() > MAX_ENVS || commands.len() != seeds.len() {
                return Err(input_error(format!(
                    "a pickled SimBatch needs 1..={MAX_ENVS} seeds and one command log each, got {} and {}",
                    seeds.len(),
                    commands.len()
                )));
            }
            let scene = match SceneSource::from_state(object_name, object_toml, object_source)? {
                Some(s) => Some((s.parse()?, s)),
                None => None,
            };
            let logs = commands
                .iter()
                .map(|c| commands_from_bytes("commands", c))
                .collect::<PyResult<Vec<_>>>()?;
            let mut batch =
                SimBatch::build(py, scene, config_for(control_rate_hz)?, &seeds, first_seed)?;
            let (sims, graders) = (&mut batch.sims, &mut batch.graders);
            py.detach(|| {
                sims.par_iter_mut()
                    .zip(graders)
                    .zip(&logs)
                    .try_for_each(|((sim, grader), log)| replay(sim, grader, log))
            })
            .map_err(sim_error)?;
            batch.logs = logs;
            Ok(batch)
        })
    }

    /// Number of environments.
    #[getter]
    fn num_envs(slf: &Bound<'_, Self>) -> PyResult<usize> {
        let me = shared(slf)?;
        Ok(me.sims.len())
    }

    /// Resets environment `index` (default: all) with `seed` (default: its current seed) and
    /// returns the stacked observations of all environments.
    #[pyo3(signature = (index = None, seed = None))]
    fn reset<'py>(
        slf: &Bound<'py, Self>,
        py: Python<'py>,
        index: Option<usize>,
        seed: Option<u64>,
    ) -> PyResult<Bound<'py, PyDict>> {
        let mut me = exclusive(slf)?;
        let me = &mut *me;
        guard(|| {
            let n = me.sims.len();
            match index {
                Some(i) if i >= n => {
                    return Err(input_error(format!(
                        "argument 'index' is {i}, there are {n} environments"
                    )))
                }
                Some(i) => {
                    let s = seed.unwrap_or(me.sims[i].seed());
                    me.sims[i].reset(s).map_err(sim_error)?;
                    me.graders[i] = EpisodeGrader::begin(me.sims[i].step_truth());
                    me.logs[i].clear();
                }
                None => {
                    let (sims, graders, logs) = (&mut me.sims, &mut me.graders, &mut me.logs);
                    py.detach(|| {
                        sims.par_iter_mut().zip(graders).zip(logs).try_for_each(
                            |((sim, grader), log)| {
                                let s = seed.unwrap_or(sim.seed());
                                log.clear();
                                sim.reset(s)?;
                                *grader = EpisodeGrader::begin(sim.step_truth());
                                Ok::<(), tg_sim::SimError>(())
                            },
                        )
                    })
                    .map_err(sim_error)?;
                }
            }
            batch_dict(py, &me.sims)
        })
    }

    /// Advances every environment one control period: `joint_velocity` is (N, 6) rad/s,
    /// `finger` (N,) target closures (default: all 0). Returns the stacked observations.
    #[pyo3(signature = (joint_velocity, finger = None))]
    fn step<'py>(
        slf: &Bound<'py, Self>,
        py: Python<'py>,
        joint_velocity: &Bound<'py, PyAny>,
        finger: Option<&Bound<'py, PyAny>>,
    ) -> PyResult<Bound<'py, PyDict>> {
        let mut me = exclusive(slf)?;
        let me = &mut *me;
        guard(|| {
            let n = me.sims.len();
            let (rows, v) = read_matrix("joint_velocity", joint_velocity, 6)?;
            if rows != n {
                return Err(input_error(format!(
                    "argument 'joint_velocity' has {rows} rows, there are {n} environments"
                )));
            }
            let f = match finger {
                Some(f) => {
                    let f = read_vec("finger", f)?;
                    if f.len() != n {
                        return Err(input_error(format!(
                            "argument 'finger' has length {}, there are {n} environments",
                            f.len()
                        )));
                    }
                    f
                }
                None => vec![0.0; n],
            };
            let (sims, graders, logs) = (&mut me.sims, &mut me.graders, &mut me.logs);
            py.detach(|| {
                sims.par_iter_mut()
                    .zip(graders)
                    .zip(logs)
                    .enumerate()
                    .try_for_each(|(i, ((sim, grader), log))| {
                        let mut cmd = JointCommand {
                            finger: f[i],
                            ..JointCommand::default()
                        };
                        cmd.joint_velocity.copy_from_slice(&v[6 * i..6 * i + 6]);
                        sim.step_observed(&cmd, |t| grader.observe(t))?;
                        log.push(log_entry(&cmd));
                        Ok::<(), tg_sim::SimError>(())
                    })
            })
            .map_err(sim_error)?;
            batch_dict(py, &me.sims)
        })
    }

    /// The episode metrics of every environment.
    fn metrics<'py>(slf: &Bound<'_, Self>, py: Python<'py>) -> PyResult<Vec<Bound<'py, PyDict>>> {
        let me = shared(slf)?;
        me.graders
            .iter()
            .map(|g| metrics_dict(py, &g.metrics()))
            .collect()
    }

    /// The ground truth of environment `index` (see `Sim.ground_truth`).
    fn ground_truth<'py>(
        slf: &Bound<'_, Self>,
        py: Python<'py>,
        index: usize,
    ) -> PyResult<Bound<'py, PyDict>> {
        let me = shared(slf)?;
        match me.sims.get(index) {
            Some(s) => truth_dict(py, s.ground_truth()),
            None => Err(input_error(format!(
                "argument 'index' is {index}, there are {} environments",
                me.sims.len()
            ))),
        }
    }

    fn __repr__(slf: &Bound<'_, Self>) -> PyResult<String> {
        let me = shared(slf)?;
        let object = match &me.object {
            Some(o) => crate::arm::py_quote(&o.name),
            None => "None".into(),
        };
        Ok(format!(
            "SimBatch({}, object={object}, seed={}, control_rate_hz={})",
            me.sims.len(),
            me.first_seed,
            me.config.control_rate_hz
        ))
    }
}
