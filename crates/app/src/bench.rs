//! The benchmark: every calibration, closing rule, start condition, z-rotation law and rate over an object set.

use rayon::prelude::*;
use serde::Serialize;
use tg_controller::{ClosingRule, ControllerParams, ZRotationLaw};
use tg_sim::{ObjectSpec, SimConfig};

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

/// One benchmark episode: which cell, which scene and seed, and its graded outcome.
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
    /// The controller's final status.
    pub final_status: String,
    /// The graded outcome.
    pub outcome: GraspOutcome,
}

/// The aggregate of a group of benchmark episodes.
#[derive(Debug, Clone, Serialize)]
pub struct BenchRow {
    /// Object scene ("all" for a summary over scenes).
    pub object: String,
    /// "attainable", "hard" or "all".
    pub category: String,
    /// Calibration kind.
    pub calibration: String,
    /// z-rotation law.
    pub z_law: String,
    /// Control rate, Hz.
    pub rate_hz: u32,
    /// Closing rule.
    pub rule: String,
    /// Start condition.
    pub condition: String,
    /// Episodes played.
    pub trials: usize,
    /// Lifted and held (the simulation's verdict).
    pub successes: usize,
    /// Successes that began with a real, felt contact and closed on the object: the headline.
    pub tactile_successes: usize,
    /// Contacts detected before anything touched.
    pub false_contacts: usize,
    /// ... of which while the arm struck the table or the backstop (a real force).
    pub false_contacts_on_fixture: usize,
    /// Contacts detected after the touch with too little true force to feel
    /// ([`GraspOutcome::unfelt_contact`]).
    pub unfelt_contacts: usize,
    /// Episodes the controller refused at the start: it sensed a contact before the hand had
    /// moved (the estimate off at rest). Failures, counted apart from the false contacts.
    pub refused_at_start: usize,
    /// Fingers that started closing with nothing touching.
    pub closings_on_air: usize,
    /// Episodes that ended in a controller fault.
    pub faults: usize,
    /// Median detection latency over the real detections, s.
    pub median_latency_s: Option<f64>,
    /// Median true first-contact time, s.
    pub median_true_contact_s: Option<f64>,
    /// Median closing time after the detected contact, s.
    pub median_closing_after_contact_s: Option<f64>,
    /// Episodes whose regulated rule found a settled window.
    pub settled: usize,
    /// Episodes whose regulated rule closed on its timeout.
    pub timed_out: usize,
    /// Episodes whose window f_z (estimated) is within 5 % of the set force.
    pub fz_estimated_within_5pct: usize,
    /// Episodes whose window f_z (true) is within 10 % of the set force.
    pub fz_true_within_10pct: usize,
    /// Median window f_z, estimated and true, N.
    pub median_window_fz: Option<[f64; 2]>,
    /// Median window |f_x, f_y|, estimated and true, N.
    pub median_window_lateral: Option<[f64; 2]>,
    /// Median window |tau_x, tau_y|, estimated and true, N m.
    pub median_window_tilt: Option<[f64; 2]>,
    /// Median RMS |f_est - f_true| after the true contact, N.
    #[serde(rename = "median_estimate_error_N")]
    pub median_estimate_error_n: Option<f64>,
    /// Median |mass estimate - true mass| over the lifted episodes, g.
    pub median_mass_error_g: Option<f64>,
}

/// The median of `v` (`None` when empty).
pub fn median(mut v: Vec<f64>) -> Option<f64> {
    if v.is_empty() {
        return None;
    }
    v.sort_by(f64::total_cmp);
    let n = v.len();
    Some(if n % 2 == 1 {
        v[n / 2]
    } else {
        0.5 * (v[n / 2 - 1] + v[n / 2])
    })
}

impl BenchRow {
    /// Aggregates `episodes` (all of one cell) under the given object and category labels.
    pub fn aggregate(
        cell: &BenchCell,
        object: &str,
        category: &str,
        episodes: &[&BenchEpisode],
        set_force: f64,
    ) -> Self {
        let o = |f: &dyn Fn(&GraspOutcome) -> Option<f64>| {
            median(episodes.iter().filter_map(|e| f(&e.outcome)).collect())
        };
        let count = |f: &dyn Fn(&BenchEpisode) -> bool| episodes.iter().filter(|e| f(e)).count();
        let pair = |f: &dyn Fn(&[f64; 6]) -> f64| -> Option<[f64; 2]> {
            let est = o(&|g| g.window_estimated.as_ref().map(f))?;
            let tru = o(&|g| g.window_true.as_ref().map(f))?;
            Some([est, tru])
        };
        let within = |w: &Option<[f64; 6]>, tol: f64| {
            w.is_some_and(|w| (w[2] - set_force).abs() <= tol * set_force.abs())
        };
        BenchRow {
            object: object.to_string(),
            category: category.to_string(),
            calibration: cell.calibration.name().to_string(),
            z_law: z_law_name(cell.z_law).to_string(),
            rate_hz: cell.rate_hz,
            rule: rule_name(cell.rule).to_string(),
            condition: cell.condition.name().to_string(),
            trials: episodes.len(),
            successes: count(&|e| e.outcome.success),
            tactile_successes: count(&|e| e.outcome.tactile_success),
            false_contacts: count(&|e| e.outcome.false_contact),
            false_contacts_on_fixture: count(&|e| e.outcome.false_contact_on_fixture),
            unfelt_contacts: count(&|e| e.outcome.unfelt_contact),
            refused_at_start: count(&|e| e.outcome.refused_at_start),
            closings_on_air: count(&|e| e.outcome.closing_on_air),
            faults: count(&|e| e.final_status.starts_with("fault")),
            median_latency_s: o(&|g| g.detection_latency_s),
            median_true_contact_s: o(&|g| g.true_contact_time_s),
            median_closing_after_contact_s: o(&|g| g.closing_after_contact_s),
            settled: count(&|e| e.outcome.settled_window_s.is_some()),
            timed_out: count(&|e| e.outcome.regulation_timed_out),
            fz_estimated_within_5pct: count(&|e| within(&e.outcome.window_estimated, 0.05)),
            fz_true_within_10pct: count(&|e| within(&e.outcome.window_true, 0.10)),
            median_window_fz: pair(&|w| w[2]),
            median_window_lateral: pair(&|w| w[0].hypot(w[1])),
            median_window_tilt: pair(&|w| w[3].hypot(w[4])),
            median_estimate_error_n: o(&|g| g.force_estimate_rms_n),
            median_mass_error_g: o(&|g| if g.success { g.mass_error_g() } else { None }),
        }
    }
}

/// Plays every episode of `episodes` for every cell, in parallel on all cores. `on_done` is
/// called after each episode (progress bars). Returns every episode's graded outcome, in
/// (cell, episode) order.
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
            let played = bench_episode(
                &cells[c],
                c,
                object,
                seed,
                base_sim,
                base_params,
                max_time,
                cancel,
            );
            on_done();
            played
        })
        .collect();
    if cancel.is_cancelled() {
        return Err(PipelineError::Cancelled);
    }
    results.into_iter().collect()
}

/// One episode of [`bench`]: `cell` (its index `c` is recorded) on `object` with `seed`. The
/// Python package's sweeps call this per episode, so their results equal the command line's.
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
    let run = grasp_with_run_info(&setup, cell.calibration.clone(), None, &[], cancel)?;
    if cancel.is_cancelled() {
        return Err(PipelineError::Cancelled);
    }
    Ok(BenchEpisode {
        cell: c,
        object: setup.object.name.clone(),
        category: format!("{:?}", setup.object.category).to_lowercase(),
        seed,
        final_status: run.final_status,
        outcome: run.outcome,
    })
}

/// Aggregates benchmark episodes per (cell, object), in cell order and then object order.
pub fn bench_rows(cells: &[BenchCell], episodes: &[BenchEpisode], set_force: f64) -> Vec<BenchRow> {
    let mut rows = Vec::new();
    for (c, cell) in cells.iter().enumerate() {
        let mut objects: Vec<(&str, &str)> = Vec::new();
        for e in episodes.iter().filter(|e| e.cell == c) {
            if !objects.iter().any(|(o, _)| *o == e.object) {
                objects.push((&e.object, &e.category));
            }
        }
        for (object, category) in objects {
            let group: Vec<&BenchEpisode> = episodes
                .iter()
                .filter(|e| e.cell == c && e.object == object)
                .collect();
            rows.push(BenchRow::aggregate(
                cell, object, category, &group, set_force,
            ));
        }
    }
    rows
}
