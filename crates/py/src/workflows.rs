//! The command line's two workflows from Python: `run_demo` and `run_bench` call
//! [`tg_app::demo::run_demo`] and [`tg_app::bench::run_bench`], the functions `tactile-grasp demo`
//! and `tactile-grasp bench` call, so they write the same files and return the same summary and
//! tables. The wheel is built without tg-app's `plots` feature, so they draw no figures.

use std::path::PathBuf;

use pyo3::prelude::*;
use pyo3::types::PyDict;
use tg_app::bench::{run_bench as bench_workflow, BenchConfig, CalibrationChoice, Condition};
use tg_app::demo::{run_demo as demo_workflow, DemoConfig};
use tg_calibration::BiasKind;
use tg_controller::ClosingRule;
use tg_sim::ObjectSet;

use crate::bench::named;
use crate::controller::ControllerParams;
use crate::errors::{guard, input_error, pipeline_error, sim_error};
use crate::pyjson::to_py;
use crate::scene::{bundled_objects, resolve_object};

/// The demo's scene among the bundled ones.
const DEMO_SCENE: &str = "soda_can_backstop";

/// A calibration kind's name ("paper-mlp", ...), naming the argument.
fn kind(argument: &str, name: &str) -> PyResult<BiasKind> {
    name.parse().map_err(|_| {
        input_error(format!(
            "argument '{argument}' must be one of 'none', 'model-based', 'paper-mlp', \
             'full-state-mlp', 'residual-mlp', 'identified', 'motion-residual', got '{name}'"
        ))
    })
}

/// Runs `f` with the GIL released and a token that Ctrl-C cancels; raises what Ctrl-C raised.
fn interruptible<T: Send>(
    py: Python<'_>,
    f: impl FnOnce(&tg_app::Cancel) -> Result<T, tg_app::PipelineError> + Send,
) -> PyResult<T> {
    let (cancel, raised) = crate::interrupt::signal_cancel();
    let result = py.detach(|| f(&cancel));
    if let Some(e) = crate::interrupt::take_raised(&raised) {
        return Err(e);
    }
    result.map_err(pipeline_error)
}

/// The demo: free-motion data, every calibration kind trained and scored against the oracle,
/// the grasp of `object` with the best learned model (or `calibration`), recorded; writes
/// `free_motion.csv`, the models, `run.mcap`, `summary.json` and `report.md` into `out` (no
/// figures: the wheel has no plotting code) and returns the summary as `summary.json` has it.
#[pyfunction]
#[pyo3(signature = (out, *, quick = false, seed = 0, rate_hz = 1000, calibration = None, object = None, params = None, rule = "regulated", collect_seconds = None, epochs = None))]
#[allow(clippy::too_many_arguments)]
pub(crate) fn run_demo<'py>(
    py: Python<'py>,
    out: PathBuf,
    quick: bool,
    seed: u64,
    rate_hz: u32,
    calibration: Option<&str>,
    object: Option<&Bound<'py, PyAny>>,
    params: Option<&Bound<'py, PyAny>>,
    rule: &str,
    collect_seconds: Option<f64>,
    epochs: Option<usize>,
) -> PyResult<Bound<'py, PyAny>> {
    guard(|| {
        let object = match object {
            Some(o) => resolve_object(o)?.0,
            None => bundled_objects()
                .iter()
                .find(|(stem, _)| *stem == DEMO_SCENE)
                .map(|(_, spec)| spec.clone())
                .ok_or_else(|| input_error(format!("no bundled scene '{DEMO_SCENE}'")))?,
        };
        let coverage = if quick {
            Vec::new()
        } else {
            ObjectSet::bundled("bench")
                .map_err(sim_error)?
                .entries
                .into_iter()
                .map(|e| e.object)
                .collect()
        };
        let rule = match rule {
            "regulated" => Some(ClosingRule::Regulated),
            "latched" => Some(ClosingRule::Latched),
            "params" => None,
            other => {
                return Err(input_error(format!(
                    "argument 'rule' must be one of 'regulated', 'latched', 'params', got '{other}'"
                )))
            }
        };
        if let Some(s) = collect_seconds {
            crate::arrays::finite_scalar("collect_seconds", s)?;
        }
        let config = DemoConfig {
            out,
            object,
            coverage,
            params: match params {
                Some(p) => ControllerParams::from_arg(p)?,
                None => tg_controller::ControllerParams::default(),
            },
            rule,
            quick,
            seed,
            rate_hz,
            calibration: calibration.map(|c| kind("calibration", c)).transpose()?,
            collect_seconds,
            epochs,
        };
        let summary = interruptible(py, |cancel| demo_workflow(&config, &|_| {}, cancel))?;
        to_py(py, &summary)
    })
}

/// The benchmark: every calibration x rule x condition x z law x rate over an object set (a
/// set file, or the bundled `bench` set), as `tactile-grasp bench`. Returns `bench.json`'s
/// document (`set`, `episodes_per_cell`, `summary`, `rows`, `episodes`, and `cannot_start` when
/// some start could not be reached) with the text of `bench.md` under `markdown`; with `out`,
/// writes `bench.json` and `bench.md` there (no figures).
#[pyfunction]
#[pyo3(signature = (out = None, *, objects = None, trials = None, calibrations = None, models = None, rules = None, conditions = None, z_laws = None, rates = None, params = None, max_time = 70.0, collect_seconds = None, epochs = None))]
#[allow(clippy::too_many_arguments)]
pub(crate) fn run_bench<'py>(
    py: Python<'py>,
    out: Option<PathBuf>,
    objects: Option<PathBuf>,
    trials: Option<usize>,
    calibrations: Option<Vec<String>>,
    models: Option<PathBuf>,
    rules: Option<Vec<String>>,
    conditions: Option<Vec<String>>,
    z_laws: Option<Vec<String>>,
    rates: Option<Vec<u32>>,
    params: Option<&Bound<'py, PyAny>>,
    max_time: f64,
    collect_seconds: Option<f64>,
    epochs: Option<usize>,
) -> PyResult<Bound<'py, PyAny>> {
    guard(|| {
        let set = match &objects {
            Some(p) => ObjectSet::from_file(p).map_err(sim_error)?,
            None => ObjectSet::bundled("bench").map_err(sim_error)?,
        };
        let mut config = BenchConfig::new(set);
        config.out = out;
        config.trials = trials;
        config.models = models;
        config.max_time = crate::arrays::finite_scalar("max_time", max_time)?;
        if let Some(names) = calibrations {
            config.calibrations = names
                .iter()
                .map(|n| match n.as_str() {
                    "oracle" => Ok(CalibrationChoice::Oracle),
                    other => kind("calibrations", other).map(CalibrationChoice::Trained),
                })
                .collect::<PyResult<_>>()?;
        }
        if let Some(names) = rules {
            config.rules = names
                .iter()
                .map(|r| {
                    named(
                        "rules",
                        r,
                        "'regulated', 'latched', 'convergence', 'disabled'",
                    )
                })
                .collect::<PyResult<_>>()?;
        }
        if let Some(names) = conditions {
            config.conditions = names
                .iter()
                .map(|c| c.parse::<Condition>().map_err(pipeline_error))
                .collect::<PyResult<_>>()?;
        }
        if let Some(names) = z_laws {
            config.z_laws = names
                .iter()
                .map(|l| named("z_laws", l, "'corrected', 'published'"))
                .collect::<PyResult<_>>()?;
        }
        if let Some(rates) = rates {
            config.rates_hz = rates;
        }
        if let Some(p) = params {
            config.params = ControllerParams::from_arg(p)?;
        }
        if let Some(s) = collect_seconds {
            config.collect_seconds = crate::arrays::finite_scalar("collect_seconds", s)?;
        }
        if let Some(e) = epochs {
            config.epochs = e;
        }
        let results = interruptible(py, |cancel| bench_workflow(&config, &|_| {}, cancel))?;
        let doc = to_py(py, &results.to_json())?;
        doc.cast::<PyDict>()?
            .set_item("markdown", results.markdown())?;
        Ok(doc)
    })
}
