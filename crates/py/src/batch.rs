//! `SimBatch`: N simulations of one scene stepped together, in parallel, with the GIL released.

use pyo3::prelude::*;
use pyo3::types::{PyBytes, PyDict, PyTuple};
use rayon::prelude::*;
use tg_sim::excitation::GRASP_WORKSPACE_CENTER;
use tg_sim::{ObjectSpec, Scene, SimConfig};

use crate::arrays::{matrix_out, read_matrix, read_vec, vec_out};
use crate::dicts::{metrics_dict, truth_dict};
use crate::driven::Driven;
use crate::errors::{exclusive, guard, input_error, shared, sim_error, Checked};
use crate::pickle::{commands_from_bytes, f64_bytes, reduce_to_from_state};
use crate::scene::{config_for, pickled_scene, resolve_scene, unpickled_scene, SceneSource};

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
    /// Per environment, the simulation, the grader of its episode since its last reset
    /// (`metrics`) and the commands since then (pickling replays them).
    envs: Vec<Driven>,
    object: Option<ObjectSpec>,
    scene: Option<SceneSource>,
    config: SimConfig,
    first_seed: u64,
}

/// The most environments one `SimBatch` holds (each is a full simulation, about 1 MB).
pub(crate) const MAX_ENVS: usize = 4096;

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
        let envs = py
            .detach(|| {
                seeds
                    .par_iter()
                    .map(|&seed| {
                        let mut sim = tg_sim::Sim::new(config.clone(), world.clone())?;
                        sim.reset(seed)?;
                        Ok(Driven::new(sim))
                    })
                    .collect::<Result<Vec<_>, tg_sim::SimError>>()
            })
            .map_err(sim_error)?;
        Ok(SimBatch {
            envs,
            object,
            scene,
            config,
            first_seed,
        })
    }
}

impl std::fmt::Debug for SimBatch {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "SimBatch(num_envs={})", self.envs.len())
    }
}

fn batch_dict<'py>(py: Python<'py>, envs: &[Driven]) -> PyResult<Bound<'py, PyDict>> {
    let n = envs.len();
    let obs = |i: usize| envs[i].sim.observation();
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
    let w = |i: usize| envs[i].sim.ground_truth().contact_wrench_hand;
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
        let (name, text, source) = pickled_scene(me.scene.as_ref());
        let seeds: Vec<u64> = me.envs.iter().map(|e| e.sim.seed()).collect();
        let logs: Vec<Bound<'py, PyBytes>> = me
            .envs
            .iter()
            .map(|e| Ok(f64_bytes(py, e.replay_log()?.iter().flatten().copied())))
            .collect::<PyResult<_>>()?;
        let args = (
            name,
            text,
            source,
            me.config.control_rate_hz,
            me.first_seed,
            seeds,
            logs,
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
            let scene = unpickled_scene(object_name, object_toml, object_source)?;
            let logs = commands
                .iter()
                .map(|c| commands_from_bytes("commands", c))
                .collect::<PyResult<Vec<_>>>()?;
            let mut batch =
                SimBatch::build(py, scene, config_for(control_rate_hz)?, &seeds, first_seed)?;
            let envs = &mut batch.envs;
            py.detach(|| {
                envs.par_iter_mut()
                    .zip(&logs)
                    .try_for_each(|(env, log)| env.replay(log))
            })
            .map_err(sim_error)?;
            Ok(batch)
        })
    }

    /// Number of environments.
    #[getter]
    fn num_envs(slf: &Bound<'_, Self>) -> PyResult<usize> {
        let me = shared(slf)?;
        Ok(me.envs.len())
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
            let n = me.envs.len();
            match index {
                Some(i) if i >= n => {
                    return Err(input_error(format!(
                        "argument 'index' is {i}, there are {n} environments"
                    )))
                }
                Some(i) => {
                    let env = &mut me.envs[i];
                    env.reset(seed.unwrap_or(env.sim.seed()))
                        .map_err(sim_error)?;
                }
                None => {
                    let envs = &mut me.envs;
                    py.detach(|| {
                        envs.par_iter_mut()
                            .try_for_each(|env| env.reset(seed.unwrap_or(env.sim.seed())))
                    })
                    .map_err(sim_error)?;
                }
            }
            batch_dict(py, &me.envs)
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
            let n = me.envs.len();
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
            let envs = &mut me.envs;
            py.detach(|| {
                envs.par_iter_mut().enumerate().try_for_each(|(i, env)| {
                    let mut joint_velocity = [0.0; 6];
                    joint_velocity.copy_from_slice(&v[6 * i..6 * i + 6]);
                    env.step(&joint_velocity, f[i])
                })
            })
            .map_err(sim_error)?;
            batch_dict(py, &me.envs)
        })
    }

    /// The episode metrics of every environment.
    fn metrics<'py>(slf: &Bound<'_, Self>, py: Python<'py>) -> PyResult<Vec<Bound<'py, PyDict>>> {
        let me = shared(slf)?;
        me.envs
            .iter()
            .map(|e| metrics_dict(py, &e.grader.metrics()))
            .collect()
    }

    /// The ground truth of environment `index` (see `Sim.ground_truth`).
    fn ground_truth<'py>(
        slf: &Bound<'_, Self>,
        py: Python<'py>,
        index: usize,
    ) -> PyResult<Bound<'py, PyDict>> {
        let me = shared(slf)?;
        match me.envs.get(index) {
            Some(e) => truth_dict(py, e.sim.ground_truth()),
            None => Err(input_error(format!(
                "argument 'index' is {index}, there are {} environments",
                me.envs.len()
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
            me.envs.len(),
            me.first_seed,
            me.config.control_rate_hz
        ))
    }
}
