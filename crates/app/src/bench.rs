//! The benchmark: every calibration, closing rule, start condition, z-rotation law and rate over
//! an object set. This module plays the episodes ([`bench()`], [`bench_episode`]) and finds the
//! starts that cannot be reached ([`check_starts`]); [`BenchTables`] aggregates them into the
//! rows and the markdown of `bench.md`, and [`run_bench`] is the whole `bench` command
//! (models, episodes, tables, files), which the command line and Python both call.

mod tables;
mod workflow;

pub use tables::{
    bench_rows, markdown, success_matrix, summary_rows, tactile_matrix, BenchRow, BenchTables,
    CannotStart, SuccessMatrix,
};
pub use workflow::{
    bench_cells, run_bench, set_episodes, BenchConfig, BenchProgress, BenchResults,
    CalibrationChoice,
};

use std::collections::HashMap;

use rayon::prelude::*;
use serde::Serialize;
use tg_controller::{ClosingRule, ControllerParams, ZRotationLaw};
use tg_sim::{ObjectSpec, Sim, SimConfig, SimError};

use crate::cancel::Cancel;
use crate::error::PipelineError;
use crate::grade::GraspOutcome;
use crate::grasp::{grasp_with_run_info, GraspSetup};
use crate::oracle::Calibration;

/// The conditions a grasp starts under. A real arm does not start 3 cm from the object with a
/// fresh tare: it comes from a pre-grasp pose, its tare ages, and the paper uses none.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum Condition {
    /// The scene's own start (palm 2.5-3.5 cm from the object for most scenes) with the
    /// parameters' tare of the free-space joint torques there.
    Near,
    /// The paper's setup: the same start, and the estimator zeroes nothing (no tare, no zero
    /// tracking: `estimator.tare_time = 0`, `estimator.zero_tracking_time = 0`).
    NoTare,
    /// From a pre-grasp pose [`FAR_EXTRA_GAP`] farther out, tared there before the arm moves:
    /// a ~20 s approach over which the arm's configuration changes and the sensors drift (what
    /// the parameters' zero tracking follows, when it is on).
    Far,
}

/// How much farther out the [`Condition::Far`] approach starts, m.
pub const FAR_EXTRA_GAP: f64 = 0.09;

impl Condition {
    /// Every condition, in the tables' order.
    pub const ALL: [Condition; 3] = [Condition::Near, Condition::NoTare, Condition::Far];

    /// The stable name: "near", "no-tare", "far".
    pub fn name(self) -> &'static str {
        match self {
            Condition::Near => "near",
            Condition::NoTare => "no-tare",
            Condition::Far => "far",
        }
    }

    /// The scene and parameters of this condition, from the scene's own.
    pub fn apply(self, object: &mut ObjectSpec, params: &mut ControllerParams) {
        match self {
            Condition::Near => {}
            Condition::NoTare => {
                params.estimator.tare_time = 0.0;
                params.estimator.zero_tracking_time = 0.0;
            }
            Condition::Far => {
                object.approach.gap.lo += FAR_EXTRA_GAP;
                object.approach.gap.hi += FAR_EXTRA_GAP;
            }
        }
    }
}

impl std::str::FromStr for Condition {
    type Err = PipelineError;

    fn from_str(s: &str) -> Result<Self, Self::Err> {
        Condition::ALL
            .into_iter()
            .find(|c| c.name() == s)
            .ok_or_else(|| {
                PipelineError::Invalid(format!("unknown condition '{s}' (near, no-tare, far)"))
            })
    }
}

/// One benchmark configuration to play over the set.
#[derive(Debug, Clone)]
pub struct BenchCell {
    /// The calibration.
    pub calibration: Calibration,
    /// z-rotation law.
    pub z_law: ZRotationLaw,
    /// Control rate, Hz.
    pub rate_hz: u32,
    /// Closing rule.
    pub rule: ClosingRule,
    /// Start condition.
    pub condition: Condition,
}

impl BenchCell {
    /// "calibration / rule / condition / z law / rate".
    pub fn label(&self) -> String {
        format!(
            "{} / {} / {} / {} / {} Hz",
            self.calibration.name(),
            rule_name(self.rule),
            self.condition.name(),
            z_law_name(self.z_law),
            self.rate_hz
        )
    }
}

/// The closing rule's name as in the parameter files.
pub fn rule_name(rule: ClosingRule) -> &'static str {
    match rule {
        ClosingRule::Latched => "latched",
        ClosingRule::Regulated => "regulated",
        ClosingRule::Convergence => "convergence",
        ClosingRule::Disabled => "disabled",
    }
}

/// The z-rotation law's name as in the parameter files.
pub fn z_law_name(law: ZRotationLaw) -> &'static str {
    match law {
        ZRotationLaw::Corrected => "corrected",
        ZRotationLaw::Published => "published",
    }
}

/// One benchmark episode: which cell, which scene and seed, and its graded outcome, or why it
/// could not start.
#[derive(Debug, Clone, Serialize)]
pub struct BenchEpisode {
    /// Index of the cell in the `cells` argument.
    pub cell: usize,
    /// Object scene.
    pub object: String,
    /// "attainable" or "hard".
    pub category: String,
    /// Episode seed.
    pub seed: u64,
    /// The controller's final status; [`CANNOT_START`] for an episode that could not start.
    pub final_status: String,
    /// The graded outcome; `None` (and left out of `bench.json`) when the episode could not
    /// start.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub outcome: Option<GraspOutcome>,
    /// Why the episode could not start (no arm configuration reaches the drawn start pose, or
    /// the start puts the arm inside something); left out of `bench.json` when it started.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub cannot_start: Option<String>,
}

/// The [`BenchEpisode::final_status`] of an episode that could not start.
pub const CANNOT_START: &str = "cannot start";

impl BenchEpisode {
    /// The graded outcome of an episode that was played.
    pub fn played(&self) -> Option<&GraspOutcome> {
        self.outcome.as_ref()
    }

    fn unstarted(c: usize, object: &ObjectSpec, seed: u64, reason: String) -> Self {
        BenchEpisode {
            cell: c,
            object: object.name.clone(),
            category: category_name(object),
            seed,
            final_status: CANNOT_START.to_string(),
            outcome: None,
            cannot_start: Some(reason),
        }
    }
}

fn category_name(object: &ObjectSpec) -> String {
    format!("{:?}", object.category).to_lowercase()
}

/// A start that cannot be reached, found by [`check_starts`].
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct UnreachableStart {
    /// Index of the episode in the `episodes` argument.
    #[serde(skip)]
    pub episode: usize,
    /// Object scene.
    pub object: String,
    /// The start condition.
    pub condition: Condition,
    /// Episode seed.
    pub seed: u64,
    /// Why: the simulation's message (inverse kinematics, reach, a start in contact).
    pub reason: String,
}

/// Whether a simulation error says that the episode cannot start from its drawn pose (rather
/// than that something failed while it ran).
fn start_failure(e: &PipelineError) -> Option<String> {
    match e {
        PipelineError::Sim(
            s @ (SimError::Unreachable { .. } | SimError::StartInContact { .. }),
        ) => Some(s.to_string()),
        _ => None,
    }
}

/// Finds, before anything is played, every (episode, condition) whose start the simulation
/// cannot set up: the arm placed as [`bench_episode`] would place it (the same scene under the
/// condition, the same seed), without a physics step. In episode order, then the order of
/// `conditions`. A start depends on the scene, the condition and the seed only, not on the
/// calibration, rule, law or rate, so one check serves every cell of a condition.
///
/// # Errors
/// Any other simulation error (a bad simulation setting).
pub fn check_starts(
    episodes: &[(&ObjectSpec, u64)],
    conditions: &[Condition],
    base_sim: &SimConfig,
) -> Result<Vec<UnreachableStart>, PipelineError> {
    let mut distinct: Vec<Condition> = Vec::new();
    for &c in conditions {
        if !distinct.contains(&c) {
            distinct.push(c);
        }
    }
    let jobs: Vec<(usize, Condition)> = (0..episodes.len())
        .flat_map(|e| distinct.iter().map(move |&c| (e, c)))
        .collect();
    let found: Vec<Option<UnreachableStart>> = jobs
        .par_iter()
        .map(|&(e, condition)| {
            let (object, seed) = episodes[e];
            let mut object = object.clone();
            condition.apply(&mut object, &mut ControllerParams::default());
            let name = object.name.clone();
            let started = Sim::with_object(base_sim.clone(), object)
                .and_then(|mut sim| sim.reset(seed).map(|_| ()))
                .map_err(PipelineError::Sim);
            match started {
                Ok(()) => Ok(None),
                Err(err) => match start_failure(&err) {
                    Some(reason) => Ok(Some(UnreachableStart {
                        episode: e,
                        object: name,
                        condition,
                        seed,
                        reason,
                    })),
                    None => Err(err),
                },
            }
        })
        .collect::<Result<_, PipelineError>>()?;
    Ok(found.into_iter().flatten().collect())
}

/// Plays every episode of `episodes` for every cell, in parallel on all cores. `on_done` is
/// called after each episode (progress bars). Returns every episode's graded outcome, in
/// (cell, episode) order.
///
/// The starts are checked first ([`check_starts`]): an episode whose start cannot be reached
/// is not played but returned as [`CANNOT_START`], with the reason, and the rest of the
/// benchmark runs.
///
/// # Errors
/// The first simulation or controller error; [`PipelineError::Cancelled`] once `cancel` is
/// cancelled (the running episodes end at their next control period, no other starts, and no
/// partly played episode is graded).
pub fn bench(
    episodes: &[(&ObjectSpec, u64)],
    cells: &[BenchCell],
    base_sim: &SimConfig,
    base_params: &ControllerParams,
    max_time: f64,
    on_done: &(dyn Fn() + Sync),
    cancel: &Cancel,
) -> Result<Vec<BenchEpisode>, PipelineError> {
    let conditions: Vec<Condition> = cells.iter().map(|c| c.condition).collect();
    let unreachable = check_starts(episodes, &conditions, base_sim)?;
    play(
        episodes,
        cells,
        &unreachable,
        base_sim,
        base_params,
        max_time,
        on_done,
        cancel,
    )
}

/// [`bench`] after its start check: the episodes of `unreachable` are returned unplayed.
fn play(
    episodes: &[(&ObjectSpec, u64)],
    cells: &[BenchCell],
    unreachable: &[UnreachableStart],
    base_sim: &SimConfig,
    base_params: &ControllerParams,
    max_time: f64,
    on_done: &(dyn Fn() + Sync),
    cancel: &Cancel,
) -> Result<Vec<BenchEpisode>, PipelineError> {
    let unstartable: HashMap<(usize, Condition), &str> = unreachable
        .iter()
        .map(|u| ((u.episode, u.condition), u.reason.as_str()))
        .collect();
    let jobs: Vec<(usize, usize)> = (0..cells.len())
        .flat_map(|c| (0..episodes.len()).map(move |e| (c, e)))
        .collect();
    let results: Vec<Result<BenchEpisode, PipelineError>> = jobs
        .par_iter()
        .map(|&(c, e)| {
            if cancel.is_cancelled() {
                return Err(PipelineError::Cancelled);
            }
            let (object, seed) = episodes[e];
            let played = match unstartable.get(&(e, cells[c].condition)) {
                Some(reason) => Ok(BenchEpisode::unstarted(c, object, seed, reason.to_string())),
                None => bench_episode(
                    &cells[c],
                    c,
                    object,
                    seed,
                    base_sim,
                    base_params,
                    max_time,
                    cancel,
                ),
            };
            on_done();
            played
        })
        .collect();
    if cancel.is_cancelled() {
        return Err(PipelineError::Cancelled);
    }
    results.into_iter().collect()
}

/// One episode of [`bench()`]: `cell` (its index `c` is recorded) on `object` with `seed`. The
/// Python package's sweeps call this per episode, so their results equal the command line's.
/// An episode whose start cannot be set up (unreachable, or the arm inside something) is
/// returned as [`CANNOT_START`] with the reason, not as an error.
///
/// # Errors
/// A simulation or controller error; [`PipelineError::Cancelled`] if `cancel` was cancelled
/// before the episode ended (a partly played episode is not graded).
pub fn bench_episode(
    cell: &BenchCell,
    c: usize,
    object: &ObjectSpec,
    seed: u64,
    base_sim: &SimConfig,
    base_params: &ControllerParams,
    max_time: f64,
    cancel: &Cancel,
) -> Result<BenchEpisode, PipelineError> {
    let mut params = base_params.clone();
    params.laws.z_rotation = cell.z_law;
    params.closing.rule = cell.rule;
    let mut object = object.clone();
    cell.condition.apply(&mut object, &mut params);
    let setup = GraspSetup {
        object,
        seed,
        sim: SimConfig {
            control_rate_hz: cell.rate_hz,
            ..base_sim.clone()
        },
        params,
        max_time,
    };
    let run = match grasp_with_run_info(&setup, cell.calibration.clone(), None, &[], cancel) {
        Ok(run) => run,
        Err(e) => {
            return match start_failure(&e) {
                Some(reason) => Ok(BenchEpisode::unstarted(c, &setup.object, seed, reason)),
                None => Err(e),
            }
        }
    };
    if cancel.is_cancelled() {
        return Err(PipelineError::Cancelled);
    }
    Ok(BenchEpisode {
        cell: c,
        object: setup.object.name.clone(),
        category: category_name(&setup.object),
        seed,
        final_status: run.final_status,
        outcome: Some(run.outcome),
        cannot_start: None,
    })
}
