//! Grading a grasp that ran through ROS: the bench's rules ([`GraspOutcome::rules`]) on the
//! simulated driver's truth (`truth.json`) and the live node's summary and recording, their
//! clocks aligned through the joint states' stamps.
//!
//! Everything is graded in the node's time (a stamp less the summary's `clock.t0_stamp`),
//! the controller's own: each acting tick of the recording (`/wrench/estimated`,
//! `/wrench/filtered`, `/controller`, stamped with the loop's time) is matched to the truth's
//! period with the same stamp (`trace.stamp`, within half a period), and the truth's times
//! (simulation seconds since its reset) are carried to stamps through the truth's own
//! `(t, stamp)` pairs, then to the node's time.

use std::path::Path;

use serde::Deserialize;
use tg_controller::ControllerParams;
use tg_recorder::{read_recording, topics, Columns};

use crate::error::PipelineError;
use crate::grade::{ControllerVerdict, GradeLimits, GraspOutcome, TruthVerdict};
use crate::trace::GraspTrace;

/// The simulated driver's `truth.json`, the fields the grade reads.
#[derive(Debug, Clone, Deserialize)]
pub struct DriverTruth {
    /// The object's mass, kg.
    pub mass_true_kg: Option<f64>,
    /// ROS time of the simulation's t = 0, s.
    pub stamp_at_reset: f64,
    /// The simulation's metrics (times in simulation seconds since the reset).
    pub metrics: TruthMetrics,
    /// Per control period.
    pub trace: TruthTrace,
}

/// The metrics of `truth.json` the grade reads (`Sim.metrics`).
#[derive(Debug, Clone, Deserialize)]
pub struct TruthMetrics {
    /// Lifted and held.
    pub success: bool,
    /// First robot-object contact, s of simulation time.
    pub time_to_first_contact: Option<f64>,
    /// Largest true contact force, N.
    pub peak_contact_force: f64,
}

/// The per-period trace of `truth.json`.
#[derive(Debug, Clone, Deserialize)]
pub struct TruthTrace {
    /// Simulation time, s.
    pub t: Vec<f64>,
    /// The stamp of the joint state published for the period, s (ROS time).
    pub stamp: Vec<f64>,
    /// The true contact wrench on the hand, hand frame.
    pub wrench_true_hand: Vec<[f64; 6]>,
    /// A robot link touched the object.
    pub contact_true: Vec<bool>,
    /// A robot link touched the table or the backstop.
    pub fixture_true: Vec<bool>,
    /// The object's rise above its start, m.
    #[serde(default)]
    pub object_rise: Vec<f64>,
}

/// The live node's `summary.json` (`LiveLoop.finish()`), the fields the grade reads.
#[derive(Debug, Clone, Deserialize)]
struct NodeSummary {
    clock: NodeClock,
    verdict: ControllerVerdict,
}

#[derive(Debug, Clone, Deserialize)]
struct NodeClock {
    t0_stamp: Option<f64>,
}

impl TruthTrace {
    fn check(&self) -> Result<(), PipelineError> {
        let n = self.t.len();
        for (field, len) in [
            ("stamp", self.stamp.len()),
            ("wrench_true_hand", self.wrench_true_hand.len()),
            ("contact_true", self.contact_true.len()),
            ("fixture_true", self.fixture_true.len()),
        ] {
            if len != n {
                return Err(invalid(format!(
                    "truth: trace.{field} has {len} rows, trace.t {n}"
                )));
            }
        }
        if !self.object_rise.is_empty() && self.object_rise.len() != n {
            return Err(invalid(format!(
                "truth: trace.object_rise has {} rows, trace.t {n}",
                self.object_rise.len()
            )));
        }
        let finite = self.t.iter().chain(&self.stamp).all(|v| v.is_finite());
        let increasing = self.stamp.windows(2).all(|w| w[1] > w[0]);
        if !(finite && increasing) {
            return Err(invalid(
                "truth: trace.t and trace.stamp must be finite and the stamps increasing".into(),
            ));
        }
        Ok(())
    }

    /// The stamp at simulation time `t`, linear between the periods (and beyond the ends, on
    /// the nearest pair); `stamp_at_reset + t` with fewer than two periods.
    fn stamp_at(&self, t: f64, stamp_at_reset: f64) -> f64 {
        let n = self.t.len();
        if n < 2 {
            return stamp_at_reset + t;
        }
        let i = self.t.partition_point(|x| *x < t).clamp(1, n - 1);
        let (t0, t1, s0, s1) = (self.t[i - 1], self.t[i], self.stamp[i - 1], self.stamp[i]);
        if t1 > t0 {
            s0 + (t - t0) * (s1 - s0) / (t1 - t0)
        } else {
            s0
        }
    }

    /// The period whose stamp is nearest `stamp`, if within `tolerance` s.
    fn row_at(&self, stamp: f64, tolerance: f64) -> Option<usize> {
        let i = self.stamp.partition_point(|s| *s < stamp);
        [i.checked_sub(1), (i < self.stamp.len()).then_some(i)]
            .into_iter()
            .flatten()
            .min_by(|a, b| {
                (self.stamp[*a] - stamp)
                    .abs()
                    .total_cmp(&(self.stamp[*b] - stamp).abs())
            })
            .filter(|r| (self.stamp[*r] - stamp).abs() <= tolerance)
    }
}

fn invalid(message: String) -> PipelineError {
    PipelineError::Invalid(message)
}

/// The six components of a `tactile_grasp.Wrench` topic, per message.
fn wrench_rows(topic: &str, c: &Columns) -> Result<Vec<[f64; 6]>, PipelineError> {
    let axes = [
        "force.x", "force.y", "force.z", "torque.x", "torque.y", "torque.z",
    ];
    let mut cols = Vec::with_capacity(6);
    for axis in axes {
        cols.push(
            c.get(axis)
                .ok_or_else(|| invalid(format!("recording: {topic} has no {axis}")))?,
        );
    }
    Ok((0..c.len())
        .map(|r| std::array::from_fn(|k| cols[k][r]))
        .collect())
}

/// The status names of the controller, as the trace holds them.
fn status_name(s: &str) -> &'static str {
    const NAMES: [&str; 9] = [
        "approaching",
        "in_contact",
        "closing",
        "grasped",
        "lifting",
        "lifted",
        "retreating",
        "failed",
        "fault",
    ];
    NAMES.into_iter().find(|n| *n == s).unwrap_or("unknown")
}

/// Grades a grasp that ran through ROS: `truth` is the simulated driver's `truth.json`,
/// `summary` the live node's `summary.json` (its `clock` and `verdict`), `recording` the
/// node's `run.mcap` (its `/wrench/estimated`, `/wrench/filtered`, `/controller` and the
/// controller parameters in `run_info`). Times in the outcome are the node's (s since its
/// first joint state).
///
/// # Errors
/// A file or a field missing or malformed, named; a recording with no tick the truth covers.
pub fn grade_live(
    truth: &serde_json::Value,
    summary: &serde_json::Value,
    recording: &Path,
) -> Result<GraspOutcome, PipelineError> {
    let truth: DriverTruth =
        serde_json::from_value(truth.clone()).map_err(|e| invalid(format!("truth: {e}")))?;
    truth.trace.check()?;
    let summary: NodeSummary =
        serde_json::from_value(summary.clone()).map_err(|e| invalid(format!("summary: {e}")))?;
    let t0 = summary
        .clock
        .t0_stamp
        .filter(|t| t.is_finite())
        .ok_or_else(|| {
            invalid("summary: clock.t0_stamp is null: the node took no joint state".into())
        })?;
    let run = read_recording(recording)?;
    let params_text = run
        .metadata
        .get(topics::RUN_INFO)
        .and_then(|m| m.get("controller_params"))
        .ok_or_else(|| {
            invalid(format!(
                "recording {}: run_info has no controller_params",
                recording.display()
            ))
        })?;
    let params = ControllerParams::from_toml_str(params_text, "run_info.controller_params")?;
    let estimated = &run.require(topics::WRENCH_ESTIMATED)?.columns;
    let filtered = &run.require(topics::WRENCH_FILTERED)?.columns;
    let controller = &run.require(topics::CONTROLLER)?.columns;
    let n = estimated.len();
    if filtered.len() != n || controller.len() != n {
        return Err(invalid(format!(
            "recording {}: {n} estimates, {} filtered, {} controller messages (one each per tick)",
            recording.display(),
            filtered.len(),
            controller.len()
        )));
    }
    let est = wrench_rows(topics::WRENCH_ESTIMATED, estimated)?;
    let filt = wrench_rows(topics::WRENCH_FILTERED, filtered)?;
    let sigma = estimated.get("force_sigma.x").map(|_| {
        let names = [
            "force_sigma.x",
            "force_sigma.y",
            "force_sigma.z",
            "torque_sigma.x",
            "torque_sigma.y",
            "torque_sigma.z",
        ];
        let cols: Vec<&[f64]> = names
            .iter()
            .map(|a| estimated.get(a).unwrap_or(&[]))
            .collect();
        move |r: usize| -> [f64; 6] {
            std::array::from_fn(|k| cols[k].get(r).copied().unwrap_or(f64::NAN))
        }
    });
    let status = controller
        .text("status")
        .ok_or_else(|| invalid("recording: /controller has no status".into()))?;
    let finger = controller
        .get("finger_command")
        .ok_or_else(|| invalid("recording: /controller has no finger_command".into()))?;
    let manipulability = controller.get("manipulability").unwrap_or(&[]);
    let tt = &truth.trace;
    // Half the truth's period: a tick's stamp is one of the truth's, up to float rounding.
    let period = tt
        .stamp
        .windows(2)
        .map(|w| w[1] - w[0])
        .fold(f64::INFINITY, f64::min);
    let tolerance = if period.is_finite() {
        0.5 * period
    } else {
        0.005
    };
    let mut trace = GraspTrace::default();
    for r in 0..n {
        let t = estimated.t_ns()[r] as f64 * 1e-9;
        let Some(row) = tt.row_at(t0 + t, tolerance) else {
            continue;
        };
        trace.t.push(t);
        trace.wrench_estimated.push(est[r]);
        trace.wrench_filtered.push(filt[r]);
        trace
            .wrench_sigma
            .push(sigma.as_ref().map_or([f64::NAN; 6], |s| s(r)));
        trace.wrench_true.push(tt.wrench_true_hand[row]);
        trace.status.push(status_name(&status[r]));
        trace.finger_target.push(finger[r]);
        trace
            .object_rise
            .push(tt.object_rise.get(row).copied().unwrap_or(0.0));
        trace
            .manipulability
            .push(manipulability.get(r).copied().unwrap_or(f64::NAN));
        trace.contact_true.push(tt.contact_true[row]);
        trace.fixture_true.push(tt.fixture_true[row]);
    }
    if trace.t.is_empty() {
        return Err(invalid(format!(
            "none of the {n} ticks of {} has a stamp in the truth's trace ({} periods): not \
             the same run, or clocks that differ",
            recording.display(),
            tt.t.len()
        )));
    }
    let to_node = |t_sim: f64| tt.stamp_at(t_sim, truth.stamp_at_reset) - t0;
    let verdict = TruthVerdict {
        success: truth.metrics.success,
        first_contact_s: truth.metrics.time_to_first_contact.map(to_node),
        peak_contact_force_n: truth.metrics.peak_contact_force,
        mass_true_kg: truth.mass_true_kg,
    };
    Ok(GraspOutcome::rules(
        &summary.verdict,
        &verdict,
        &trace,
        GradeLimits::of(&params),
    ))
}
