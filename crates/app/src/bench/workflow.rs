//! The whole `bench` workflow: the calibrations (loaded or trained), the cells, the episodes,
//! the start check, the play, the tables and the files. The command line's `bench` and
//! Python's `tactile_grasp.run_bench` are [`run_bench`].

use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicUsize, Ordering};
use std::time::Instant;

use tg_calibration::{AnyBiasModel, BiasKind, TrainConfig};
use tg_controller::{ClosingRule, ControllerParams, ZRotationLaw};
use tg_kinematics::Robot;
use tg_sim::{ObjectSet, ObjectSpec, SimConfig};

use super::tables::{markdown, BenchTables};
use super::{check_starts, play, BenchCell, BenchEpisode, Condition, UnreachableStart};
use crate::calibrate::{calibrate_parallel, TrainProgress, SPLIT_BLOCK};
use crate::cancel::Cancel;
use crate::collect::collect_covering;
use crate::error::PipelineError;
use crate::oracle::{Calibration, OracleBias};
use crate::output::{claim_out_dir, write_file};

/// A calibration the benchmark compares.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum CalibrationChoice {
    /// A bias model of this kind: loaded from [`BenchConfig::models`], or trained.
    Trained(BiasKind),
    /// The simulated sensor's exact deterministic bias: the physical floor.
    Oracle,
}

/// What a benchmark run plays. [`BenchConfig::new`] gives the command line's defaults.
#[derive(Debug, Clone)]
pub struct BenchConfig {
    /// The output folder (claimed for "bench"); `None` writes nothing (Python's default).
    pub out: Option<PathBuf>,
    /// The object set.
    pub set: ObjectSet,
    /// Trials per object, in place of the set's counts (seeds from each entry's first on).
    pub trials: Option<usize>,
    /// The calibrations, in the tables' order.
    pub calibrations: Vec<CalibrationChoice>,
    /// A folder of `model_<kind>.safetensors` (a demo's output); `None` collects free-motion
    /// data and trains every kind first.
    pub models: Option<PathBuf>,
    /// Closing rules.
    pub rules: Vec<ClosingRule>,
    /// Start conditions.
    pub conditions: Vec<Condition>,
    /// z-rotation laws.
    pub z_laws: Vec<ZRotationLaw>,
    /// Control rates, Hz.
    pub rates_hz: Vec<u32>,
    /// Controller parameters.
    pub params: ControllerParams,
    /// Longest episode, s.
    pub max_time: f64,
    /// Simulated seconds of free motion per session when training here.
    pub collect_seconds: f64,
    /// Training epochs when training here.
    pub epochs: usize,
}

impl BenchConfig {
    /// The command line's defaults over `set`: every calibration kind and the oracle, both
    /// closing rules, every condition, the corrected law, 1 kHz and 100 Hz, 70 s episodes,
    /// training from 300 s sessions for 50 epochs; no output folder.
    pub fn new(set: ObjectSet) -> Self {
        BenchConfig {
            out: None,
            set,
            trials: None,
            calibrations: vec![
                CalibrationChoice::Trained(BiasKind::None),
                CalibrationChoice::Trained(BiasKind::ModelBased),
                CalibrationChoice::Trained(BiasKind::PaperMlp),
                CalibrationChoice::Trained(BiasKind::FullStateMlp),
                CalibrationChoice::Trained(BiasKind::ResidualMlp),
                CalibrationChoice::Oracle,
            ],
            models: None,
            rules: vec![ClosingRule::Regulated, ClosingRule::Latched],
            conditions: Condition::ALL.to_vec(),
            z_laws: vec![ZRotationLaw::Corrected],
            rates_hz: vec![1000, 100],
            params: ControllerParams::default(),
            max_time: 70.0,
            collect_seconds: crate::collect::CALIBRATION_SESSION_SECONDS,
            epochs: 50,
        }
    }
}

/// What [`run_bench`] reports as it goes, for a progress display.
#[derive(Debug, Clone, Copy)]
pub enum BenchProgress<'a> {
    /// A line to show ("collecting ... and training ...").
    Note(&'a str),
    /// A start found unreachable before the play: its episodes will be "cannot start".
    CannotStart(&'a UnreachableStart),
    /// The training of one kind, from its thread.
    Training(TrainProgress<'a>),
    /// The play starts: this many episodes in all.
    Playing {
        /// Episodes over every cell.
        total: usize,
    },
    /// One more episode is done (played or found unable to start), of `done` so far.
    Played {
        /// Episodes done so far.
        done: usize,
    },
}

/// Everything a benchmark run found: `bench.json` ([`BenchResults::to_json`]) and `bench.md`
/// ([`BenchResults::markdown`]).
#[derive(Debug, Clone)]
pub struct BenchResults {
    /// The set's name.
    pub set: String,
    /// Episodes per cell.
    pub episodes_per_cell: usize,
    /// The tables.
    pub tables: BenchTables,
    /// Every episode, in (cell, episode) order.
    pub episodes: Vec<BenchEpisode>,
    /// The starts found unreachable before the play.
    pub unreachable: Vec<UnreachableStart>,
    /// Wall time of the run, s.
    pub wall_seconds: f64,
}

impl BenchResults {
    /// The document of `bench.json`: `set`, `episodes_per_cell`, `summary`, `rows`,
    /// `episodes`, and `cannot_start` when some episode could not start.
    pub fn to_json(&self) -> serde_json::Value {
        let mut doc = serde_json::json!({
            "set": self.set,
            "episodes_per_cell": self.episodes_per_cell,
            "summary": self.tables.summary,
            "rows": self.tables.rows,
            "episodes": self.episodes,
        });
        if !self.tables.cannot_start.is_empty() {
            doc["cannot_start"] = serde_json::json!(self.tables.cannot_start);
        }
        doc
    }

    /// The text of `bench.md`.
    pub fn markdown(&self) -> String {
        markdown(
            &self.tables,
            &self.set,
            self.episodes_per_cell,
            self.wall_seconds,
        )
    }

    /// Writes `bench.json`, `bench.md` and, with the feature `plots`, `tactile_success.svg` and
    /// `success_rates.svg` into `dir`.
    ///
    /// # Errors
    /// A file cannot be written.
    pub fn write(&self, dir: &Path) -> Result<(), PipelineError> {
        let json =
            serde_json::to_string_pretty(&self.to_json()).expect("plain data always serialises");
        write_file(&dir.join("bench.json"), json)?;
        write_file(&dir.join("bench.md"), self.markdown())?;
        self.write_figures(dir)
    }

    #[cfg(feature = "plots")]
    fn write_figures(&self, dir: &Path) -> Result<(), PipelineError> {
        let m = super::tactile_matrix(&self.tables.summary);
        crate::plots::success_rates(
            &dir.join("tactile_success.svg"),
            "Tactile success on the attainable scenes (a real contact, closed on the object, lifted and held)",
            &m.rows,
            &m.columns,
            &m.values,
        )?;
        let m = super::success_matrix(&self.tables.rows);
        crate::plots::success_rates(
            &dir.join("success_rates.svg"),
            "Tactile success rate per object",
            &m.rows,
            &m.columns,
            &m.values,
        )?;
        Ok(())
    }

    #[cfg(not(feature = "plots"))]
    fn write_figures(&self, _: &Path) -> Result<(), PipelineError> {
        Ok(())
    }
}

/// The cells of a benchmark, nested calibration, rule, condition, z law, rate (the tables'
/// order).
pub fn bench_cells(
    calibrations: &[Calibration],
    rules: &[ClosingRule],
    conditions: &[Condition],
    z_laws: &[ZRotationLaw],
    rates_hz: &[u32],
) -> Vec<BenchCell> {
    let mut cells = Vec::new();
    for calibration in calibrations {
        for &rule in rules {
            for &condition in conditions {
                for &z_law in z_laws {
                    for &rate_hz in rates_hz {
                        cells.push(BenchCell {
                            calibration: calibration.clone(),
                            z_law,
                            rate_hz,
                            rule,
                            condition,
                        });
                    }
                }
            }
        }
    }
    cells
}

/// The (scene, seed) episodes of a set: the set's own counts, or `trials` per entry from its
/// first seed on.
pub fn set_episodes(set: &ObjectSet, trials: Option<usize>) -> Vec<(&ObjectSpec, u64)> {
    match trials {
        Some(n) => set
            .entries
            .iter()
            .flat_map(|e| (0..n as u64).map(move |k| (&e.object, e.first_seed + k)))
            .collect(),
        None => set.episodes(),
    }
}

/// Runs the benchmark of `config`: loads or trains the calibrations, checks every start,
/// plays the rest (in parallel), and builds the tables; with `config.out`, writes them there
/// ([`BenchResults::write`]). Episodes whose start cannot be reached are reported
/// ([`BenchProgress::Note`] before the play, "cannot start" in the results) and the rest runs.
///
/// # Errors
/// The output folder cannot be claimed; a model file, the training, a simulation or a file
/// error; [`PipelineError::Cancelled`] when `cancel` fired.
pub fn run_bench(
    config: &BenchConfig,
    progress: &(dyn Fn(BenchProgress<'_>) + Sync),
    cancel: &Cancel,
) -> Result<BenchResults, PipelineError> {
    let wall = Instant::now();
    if let Some(out) = &config.out {
        claim_out_dir(out, "bench")?;
    }
    let calibrations = calibrations(config, progress, cancel)?;
    let cells = bench_cells(
        &calibrations,
        &config.rules,
        &config.conditions,
        &config.z_laws,
        &config.rates_hz,
    );
    let episodes = set_episodes(&config.set, config.trials);
    let base_sim = SimConfig::default();
    let unreachable = check_starts(&episodes, &config.conditions, &base_sim)?;
    for u in &unreachable {
        progress(BenchProgress::CannotStart(u));
    }
    progress(BenchProgress::Playing {
        total: episodes.len() * cells.len(),
    });
    let done = AtomicUsize::new(0);
    let played = play(
        &episodes,
        &cells,
        &unreachable,
        &base_sim,
        &config.params,
        config.max_time,
        &|| {
            let done = done.fetch_add(1, Ordering::Relaxed) + 1;
            progress(BenchProgress::Played { done });
        },
        cancel,
    )?;
    let results = BenchResults {
        set: config.set.name.clone(),
        episodes_per_cell: episodes.len(),
        tables: BenchTables::new(&cells, &played, config.params.laws.set_force()),
        episodes: played,
        unreachable,
        wall_seconds: wall.elapsed().as_secs_f64(),
    };
    if let Some(out) = &config.out {
        results.write(out)?;
    }
    Ok(results)
}

/// The calibrations of `config`, in its order: the models of `config.models`, or trained
/// here on the free motion that covers the set (seed 0).
fn calibrations(
    config: &BenchConfig,
    progress: &(dyn Fn(BenchProgress<'_>) + Sync),
    cancel: &Cancel,
) -> Result<Vec<Calibration>, PipelineError> {
    let robot = Robot::mico();
    let trained: Vec<BiasKind> = config
        .calibrations
        .iter()
        .filter_map(|c| match c {
            CalibrationChoice::Trained(k) => Some(*k),
            CalibrationChoice::Oracle => None,
        })
        .collect();
    let mut models: Vec<AnyBiasModel> = Vec::new();
    if let Some(dir) = &config.models {
        for &k in &trained {
            models.push(load_model(dir, k, &robot)?);
        }
    } else if !trained.is_empty() {
        progress(BenchProgress::Note(&format!(
            "collecting {:.0} s of free motion and training {} model kinds...",
            config.collect_seconds,
            trained.len()
        )));
        let dataset = collect_covering(
            &SimConfig::default(),
            &config.set,
            config.collect_seconds,
            0,
            cancel,
        )?;
        let (train_set, val_set) = dataset.split(0.2, SPLIT_BLOCK, 0)?;
        let cfg = TrainConfig {
            epochs: config.epochs,
            ..Default::default()
        };
        models = calibrate_parallel(&trained, &train_set, &val_set, &cfg, &robot, &|p| {
            progress(BenchProgress::Training(p))
        })?
        .into_iter()
        .map(|r| r.model)
        .collect();
    }
    let mut models = models.into_iter();
    config
        .calibrations
        .iter()
        .map(|c| match c {
            CalibrationChoice::Trained(_) => Ok(Calibration::Model(
                models.next().expect("one model per trained kind"),
            )),
            CalibrationChoice::Oracle => Ok(Calibration::Oracle(OracleBias::new(
                robot.clone(),
                SimConfig::default().bias,
            )?)),
        })
        .collect()
}

/// `model_<kind>.safetensors` of `dir`; no file for the kind "none", which has no parameters.
fn load_model(dir: &Path, kind: BiasKind, robot: &Robot) -> Result<AnyBiasModel, PipelineError> {
    if kind == BiasKind::None {
        return Ok(AnyBiasModel::None(tg_calibration::NoBias::new(vec![
            0.0;
            robot
                .dof(
                )
        ])));
    }
    let path = dir.join(format!("model_{}.safetensors", kind.name()));
    Ok(AnyBiasModel::load_with_robot(&path, robot)?)
}
