//! `Sim` and `SimBatch` (tg-sim), the grasp episode of the run pipeline, free-motion collection,
//! and reading MCAP recordings (tg-recorder).

use std::path::PathBuf;

use pyo3::prelude::*;
use pyo3::types::{PyDict, PyTuple};
use tg_app::grasp::{grasp_observed, GraspSetup};
use tg_sim::excitation::GRASP_WORKSPACE_CENTER;
use tg_sim::{ExcitationPlan, ObjectSpec, Scene, SimConfig};

use crate::arm::ArmSource;
use crate::arrays::{finite_scalar, matrix_out, read_into, read_vec, vec_out};
use crate::callback::TickCallback;
use crate::controller::TactileController;
use crate::dicts::{grasp_dict, metrics_dict, observation_dict, truth_dict};
use crate::driven::Driven;
use crate::errors::{exclusive, guard, input_error, pipeline_error, shared, sim_error, Checked};
use crate::pickle::{commands_from_bytes, f64_bytes, reduce_to_from_state};
use crate::scene::{
    bundled_objects, config_for, pickled_scene, resolve_scene, unpickled_scene, SceneSource,
};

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
    /// The simulation, its grader (`metrics`) and its command log since the last reset.
    env: Driven,
    object: Option<ObjectSpec>,
    /// What pickling rebuilds the scene from.
    scene: Option<SceneSource>,
    config: SimConfig,
    /// The free-space start pose.
    start: [f64; 6],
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
            env: Driven::new(sim),
            object,
            scene,
            config,
            start,
        })
    }

    fn repr(&self) -> String {
        let object = match &self.object {
            Some(o) => crate::arm::py_quote(&o.name),
            None => "None".into(),
        };
        format!(
            "Sim(object={object}, seed={}, control_rate_hz={})",
            self.env.sim.seed(),
            self.config.control_rate_hz
        )
    }
}

/// Reads a command, checking it: the joint velocities and the finger target.
fn command(joint_velocity: &Bound<'_, PyAny>, finger: f64) -> PyResult<([f64; 6], f64)> {
    let mut v = [0.0; 6];
    read_into("joint_velocity", joint_velocity, &mut v)?;
    Ok((v, finite_scalar("finger", finger)?))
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
    /// bit-identically). Costs 56 bytes and one simulation step per step since the reset; the
    /// commands are kept for at most 120,000 steps (2 min at 1 kHz, 6.7 MB), after which
    /// pickling raises SimulationError until the next `reset()`: a Sim stepped for hours holds
    /// bounded memory.
    fn __reduce__<'py>(slf: &Bound<'py, Self>) -> PyResult<Bound<'py, PyTuple>> {
        let py = slf.py();
        let me = shared(slf)?;
        let (name, text, source) = pickled_scene(me.scene.as_ref());
        let args = (
            name,
            text,
            source,
            me.start.to_vec(),
            me.env.sim.seed(),
            me.config.control_rate_hz,
            f64_bytes(py, me.env.replay_log()?.iter().flatten().copied()),
        );
        reduce_to_from_state(slf, args)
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
            let scene = unpickled_scene(object_name, object_toml, object_source)?;
            let log = commands_from_bytes("commands", commands)?;
            let mut sim = Sim::build(scene, start, config_for(control_rate_hz)?, seed)?;
            py.detach(|| sim.env.replay(&log)).map_err(sim_error)?;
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
            let seed = seed.unwrap_or(me.env.sim.seed());
            me.env.reset(seed).map_err(sim_error)?;
            observation_dict(py, me.env.sim.observation())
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
            let (joint_velocity, finger) = command(joint_velocity, finger)?;
            me.env.step(&joint_velocity, finger).map_err(sim_error)?;
            observation_dict(py, me.env.sim.observation())
        })
    }

    /// The last observation.
    #[getter]
    fn observation<'py>(slf: &Bound<'_, Self>, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        let me = shared(slf)?;
        observation_dict(py, me.env.sim.observation())
    }

    /// What the simulation knows and a real arm does not, at the last observation:
    /// `contact_wrench_hand` / `contact_wrench_base` (the true wrench ON the hand, [f; tau]
    /// about the hand origin), `tau_true`, `tau_ext`, `sensor_bias`, `finger_force`,
    /// `hand_pose` and `object_pose` (4x4 in the base frame), `penetration`, `contacts`.
    #[getter]
    fn ground_truth<'py>(slf: &Bound<'_, Self>, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        let me = shared(slf)?;
        truth_dict(py, me.env.sim.ground_truth())
    }

    /// The episode metrics so far (success, times to contact / grasp / lift-off, peak force,
    /// object displacement and tilt, ...).
    #[getter]
    fn metrics<'py>(slf: &Bound<'_, Self>, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        let me = shared(slf)?;
        metrics_dict(py, &me.env.grader.metrics())
    }

    /// Simulated time since the reset, s.
    #[getter]
    fn time(slf: &Bound<'_, Self>) -> PyResult<f64> {
        let me = shared(slf)?;
        Ok(me.env.sim.time())
    }

    /// The seed of the current episode.
    #[getter]
    fn seed(slf: &Bound<'_, Self>) -> PyResult<u64> {
        let me = shared(slf)?;
        Ok(me.env.sim.seed())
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
    ///
    /// `on_tick`, if given, is called with every tick's record as it runs (the same tick the
    /// trace and the recording see): a dict with `t`, the sample the controller acted on (`q`,
    /// `qd`, `tau_s`, `finger_closure`), its command (`joint_velocity`, `finger`), its `status`
    /// and estimate (`wrench_hand`, `wrench_sigma`), and the truth at the sample
    /// (`contact_wrench_hand`, `contact`). A truthy return ends the episode after that tick; an
    /// exception ends it and is raised here.
    #[pyo3(signature = (controller, *, seed = None, max_time = 60.0, record = None, on_tick = None))]
    #[allow(clippy::too_many_arguments)]
    fn run_grasp<'py>(
        slf: &Bound<'py, Self>,
        py: Python<'py>,
        controller: &Bound<'py, TactileController>,
        seed: Option<u64>,
        max_time: f64,
        record: Option<PathBuf>,
        on_tick: Option<Py<PyAny>>,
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
            // Finite here; > 0 checked by `grasp_observed` itself (InputError).
            let max_time = finite_scalar("max_time", max_time)?;
            let setup = GraspSetup {
                object: object.clone(),
                seed: seed.unwrap_or(me.env.sim.seed()),
                sim: me.config.clone(),
                params: controller.ctrl.params().clone(),
                max_time,
            };
            let model = controller.ctrl.estimator().bias().clone();
            drop(controller);
            // Ctrl-C ends the episode at its next control period (the recording finished) and
            // raises KeyboardInterrupt here.
            let (cancel, raised) = crate::interrupt::signal_cancel();
            let mut callback = on_tick.as_ref().map(TickCallback::new);
            let run = py.detach(|| {
                grasp_observed(
                    &setup,
                    model,
                    record.as_deref(),
                    &[],
                    &cancel,
                    &mut [&mut callback],
                )
            });
            if let Some(e) = crate::interrupt::take_raised(&raised) {
                return Err(e);
            }
            if let Some(callback) = callback {
                callback.finish()?;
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
