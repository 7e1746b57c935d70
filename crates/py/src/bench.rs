//! The benchmark's episodes one at a time, for `tactile_grasp.bench`: the Python package
//! distributes them over any executor; each is played by the run pipeline's
//! [`bench_episode`], the function the command line's `bench` plays, so the results are equal.

use std::path::{Path, PathBuf};

use pyo3::prelude::*;
use pyo3::types::PyTuple;
use serde::de::DeserializeOwned;
use tg_app::oracle::{Calibration, OracleBias};
use tg_app::{bench::bench_episode, bench::BenchCell, bench::Condition};
use tg_kinematics::Robot;
use tg_sim::{ObjectSet, ObjectSpec, SimConfig};

use crate::bias::BiasModel;
use crate::controller::ControllerParams;
use crate::errors::{guard, input_error, pipeline_error, sim_error};
use crate::pyjson::to_py;
use crate::scene::{bundled_objects, SceneSource};

/// A setting's name as its serde name (`"latched"`, `"published"`), naming the argument.
pub(crate) fn named<T: DeserializeOwned>(
    argument: &str,
    value: &str,
    choices: &str,
) -> PyResult<T> {
    serde_json::from_value(serde_json::Value::String(value.to_owned())).map_err(|_| {
        input_error(format!(
            "argument '{argument}' must be one of {choices}, got '{value}'"
        ))
    })
}

/// Plays one benchmark episode and returns it as the command line's `bench.json` has it
/// (`cell`, `object`, `category`, `seed`, `final_status`, `outcome`); an episode whose start
/// cannot be reached has `final_status` "cannot start" and `cannot_start` (the reason) in
/// place of `outcome`.
///
/// `calibration` is a `BiasModel` or "oracle"; `scene` is the state of a scene as
/// `_bench_set` returns it. The GIL is released while the episode plays.
#[pyfunction]
#[pyo3(signature = (cell, calibration, rule, condition, z_law, rate_hz, scene, seed, params, max_time))]
#[allow(clippy::too_many_arguments)]
pub(crate) fn _bench_episode<'py>(
    py: Python<'py>,
    cell: usize,
    calibration: &Bound<'py, PyAny>,
    rule: &str,
    condition: &str,
    z_law: &str,
    rate_hz: u32,
    scene: (Option<String>, Option<String>, Option<String>),
    seed: u64,
    params: PyRef<'py, ControllerParams>,
    max_time: f64,
) -> PyResult<Bound<'py, PyAny>> {
    guard(|| {
        let calibration = match calibration.cast::<BiasModel>() {
            Ok(m) => Calibration::Model(m.borrow().model.clone()),
            Err(_) if calibration.extract::<String>().is_ok_and(|s| s == "oracle") => {
                Calibration::Oracle(
                    OracleBias::new(Robot::mico(), SimConfig::default().bias)
                        .map_err(pipeline_error)?,
                )
            }
            Err(_) => {
                return Err(input_error(
                    "argument 'calibration' must be a BiasModel or 'oracle'",
                ))
            }
        };
        let cell_spec = BenchCell {
            calibration,
            z_law: named("z_law", z_law, "'corrected', 'published'")?,
            rate_hz,
            rule: named(
                "rule",
                rule,
                "'regulated', 'latched', 'convergence', 'disabled'",
            )?,
            condition: condition.parse::<Condition>().map_err(pipeline_error)?,
        };
        let object = SceneSource::from_state(scene.0, scene.1, scene.2)?
            .ok_or_else(|| input_error("argument 'scene' names no scene"))?
            .parse()?;
        let base_params = params.params.clone();
        drop(params);
        crate::arrays::finite_scalar("max_time", max_time)?;
        let (cancel, raised) = crate::interrupt::signal_cancel();
        let episode = py.detach(|| {
            bench_episode(
                &cell_spec,
                cell,
                &object,
                seed,
                &SimConfig::default(),
                &base_params,
                max_time,
                &cancel,
            )
        });
        if let Some(e) = crate::interrupt::take_raised(&raised) {
            return Err(e);
        }
        to_py(py, &episode.map_err(pipeline_error)?)
    })
}

/// The episodes of an object set file (default: the bundled `bench` set, the command line's
/// default): `(name, [(scene, seed), ...])` in the set's order, `trials` per object when given
/// (seeds from each entry's first seed on, as `bench --trials`). A scene equal to a bundled
/// one travels by name, any other as its TOML text, so workers need no files.
#[pyfunction]
#[pyo3(signature = (path = None, trials = None))]
pub(crate) fn _bench_set<'py>(
    py: Python<'py>,
    path: Option<PathBuf>,
    trials: Option<usize>,
) -> PyResult<Bound<'py, PyTuple>> {
    guard(|| {
        let (set, files) = match &path {
            Some(p) => (ObjectSet::from_file(p).map_err(sim_error)?, entry_files(p)?),
            None => (ObjectSet::bundled("bench").map_err(sim_error)?, Vec::new()),
        };
        let scenes = set
            .entries
            .iter()
            .enumerate()
            .map(|(i, entry)| scene_of(&entry.object, files.get(i).map(PathBuf::as_path)))
            .collect::<PyResult<Vec<_>>>()?;
        let mut episodes = Vec::new();
        for (entry, scene) in set.entries.iter().zip(&scenes) {
            let count = trials.unwrap_or(entry.count) as u64;
            for k in 0..count {
                let seed = entry.first_seed.checked_add(k).ok_or_else(|| {
                    input_error(format!("the seeds of '{}' overflow", entry.object.name))
                })?;
                let (n, t, s) = scene.state();
                episodes.push(((n, t, s).into_pyobject(py)?, seed));
            }
        }
        (set.name, episodes).into_pyobject(py)
    })
}

/// The object file of each `[[entry]]` of a set file already read by `ObjectSet::from_file`.
fn entry_files(set_path: &Path) -> PyResult<Vec<PathBuf>> {
    let text = tg_sim::read_scene_file(set_path).map_err(sim_error)?;
    let table: toml::Table =
        toml::from_str(&text).map_err(|e| input_error(format!("{}: {e}", set_path.display())))?;
    let dir = set_path.parent().unwrap_or(Path::new(""));
    Ok(table
        .get("entry")
        .and_then(toml::Value::as_array)
        .map(|entries| {
            entries
                .iter()
                .filter_map(|e| e.get("object").and_then(toml::Value::as_str))
                .map(|f| dir.join(f))
                .collect()
        })
        .unwrap_or_default())
}

/// A set entry's scene: by name when it equals a bundled scene (whatever file it was read
/// from), else its file's text; a bundled set's entries are bundled scenes.
fn scene_of(object: &ObjectSpec, file: Option<&Path>) -> PyResult<SceneSource> {
    let same = |spec: &ObjectSpec| {
        ObjectSpec {
            source: object.source.clone(),
            ..spec.clone()
        } == *object
    };
    if let Some((name, _)) = bundled_objects().iter().find(|(_, spec)| same(spec)) {
        return Ok(SceneSource::Bundled((*name).to_owned()));
    }
    let Some(file) = file else {
        return Err(input_error(format!(
            "scene '{}' is neither bundled nor read from a file",
            object.name
        )));
    };
    // Parsed under the entry's file name, as the set reader did (a spec remembers its source).
    let text = tg_sim::read_scene_file(file).map_err(sim_error)?;
    Ok(SceneSource::Toml {
        text,
        source: file.display().to_string(),
    })
}
