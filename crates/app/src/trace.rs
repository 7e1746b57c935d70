//! The per-tick trace of a grasp episode: what the controller estimated beside what the simulation knows.

use serde::Serialize;
use tg_controller::ControllerState;
use tg_plant::{Flow, Observer, Tick};
use tg_sim::SimTruth;

/// Per-tick record of an episode, at the control rate: what the controller estimated beside
/// what the simulation knows.
#[derive(Debug, Clone, Default, Serialize)]
pub struct GraspTrace {
    /// Time, s.
    pub t: Vec<f64>,
    /// Estimated hand wrench [f; tau] (hand frame, reaction on the hand), N and N m.
    pub wrench_estimated: Vec<[f64; 6]>,
    /// The same before the threshold filter (low-passed only): what the regulated rule and the
    /// force limits watch, and the honest value of a component the deadband reads as zero.
    pub wrench_filtered: Vec<[f64; 6]>,
    /// Its propagated standard deviation.
    pub wrench_sigma: Vec<[f64; 6]>,
    /// True contact wrench on the hand, same frame and sign.
    pub wrench_true: Vec<[f64; 6]>,
    /// Controller status name.
    pub status: Vec<&'static str>,
    /// Finger target closure.
    pub finger_target: Vec<f64>,
    /// Measured finger closure (mean of both fingers).
    pub finger_closure: Vec<f64>,
    /// Object height of its frame above its start, m (0 without object).
    pub object_rise: Vec<f64>,
    /// Manipulability of the arm.
    pub manipulability: Vec<f64>,
    /// Whether any robot link touched the object at the end of the period (the truth).
    pub contact_true: Vec<bool>,
    /// Whether any robot link touches the table or the backstop (simulation truth).
    pub fixture_true: Vec<bool>,
}

impl GraspTrace {
    /// Index of the first sample at or after `t`.
    pub fn index_at(&self, t: f64) -> usize {
        self.t.partition_point(|x| *x < t)
    }

    /// When the controller first detected contact (status left `approaching`).
    pub fn contact_time(&self) -> Option<f64> {
        self.status
            .iter()
            .position(|s| *s != "approaching")
            .map(|i| self.t[i])
    }

    /// When the finger target first rose (closing started).
    pub fn closing_time(&self) -> Option<f64> {
        self.finger_target
            .iter()
            .position(|f| *f > 1e-3)
            .map(|i| self.t[i])
    }

    /// The paper's "final" regulation values: the mean estimated and true hand wrench over the
    /// last `window` seconds before the fingers started closing (or before the end, when they
    /// never closed), and not before the first contact. `None` without contact.
    pub fn regulation_window(&self, window: f64) -> Option<(f64, f64, [f64; 6], [f64; 6])> {
        let contact = self.contact_time()?;
        let end = self.closing_time().unwrap_or(*self.t.last()?);
        let start = (end - window).max(contact);
        let (i0, i1) = (
            self.index_at(start),
            self.index_at(end).max(self.index_at(start) + 1),
        );
        let i1 = i1.min(self.t.len());
        if i0 >= i1 {
            return None;
        }
        let mean = |rows: &[[f64; 6]]| {
            let mut m = [0.0; 6];
            for r in &rows[i0..i1] {
                for k in 0..6 {
                    m[k] += r[k];
                }
            }
            m.map(|v| v / (i1 - i0) as f64)
        };
        Some((
            start,
            end,
            mean(&self.wrench_estimated),
            mean(&self.wrench_true),
        ))
    }

    /// Whether any of the per-sample `flags` (one of the trace's truth columns) is set in the
    /// `window` s up to and including the sample at `t`.
    pub fn any_before(&self, flags: &[bool], t: f64, window: f64) -> bool {
        flags[self.window_before(t, window, flags.len())]
            .iter()
            .any(|f| *f)
    }

    /// The largest |f| (the force part of `rows`, one of the trace's wrench columns) in the
    /// `window` s up to and including the sample at `t`, N (0 with no sample).
    pub fn max_force_before(&self, rows: &[[f64; 6]], t: f64, window: f64) -> f64 {
        rows[self.window_before(t, window, rows.len())]
            .iter()
            .map(force_norm)
            .fold(0.0, f64::max)
    }

    /// The samples of the `window` s up to and including the one at `t`, within a column of
    /// `len` samples.
    fn window_before(&self, t: f64, window: f64, len: usize) -> std::ops::Range<usize> {
        let i1 = (self.index_at(t) + 1).min(len);
        let i0 = self.index_at(t - window).min(i1);
        i0..i1
    }

    /// The mean of `rows` over the samples with `start <= t <= end`; `None` if there are none.
    pub fn mean_between(&self, rows: &[[f64; 6]], start: f64, end: f64) -> Option<[f64; 6]> {
        let i0 = self.index_at(start);
        let i1 = self.t.partition_point(|x| *x <= end).min(rows.len());
        if i0 >= i1 {
            return None;
        }
        let mut m = [0.0; 6];
        for r in &rows[i0..i1] {
            for k in 0..6 {
                m[k] += r[k];
            }
        }
        Some(m.map(|v| v / (i1 - i0) as f64))
    }

    /// RMS of |f_estimated - f_true| (force part, N) from the detected contact to the end.
    pub fn force_estimate_rms(&self) -> Option<f64> {
        self.force_estimate_rms_since(self.contact_time())
    }

    /// RMS of |f_estimated - f_true| (force part, N) from `start` to the end.
    pub fn force_estimate_rms_since(&self, start: Option<f64>) -> Option<f64> {
        let i0 = self.index_at(start?);
        let n = self.t.len() - i0;
        if n == 0 {
            return None;
        }
        let sum: f64 = (i0..self.t.len())
            .map(|i| {
                (0..3)
                    .map(|k| (self.wrench_estimated[i][k] - self.wrench_true[i][k]).powi(2))
                    .sum::<f64>()
            })
            .sum();
        Some((sum / n as f64).sqrt())
    }
}

/// Builds a [`GraspTrace`] as an observer of the control loop: one row per tick, the
/// controller's state beside the simulation's truth at the sample it acted on. A tick without
/// truth (a plant that knows none) adds no row.
#[derive(Debug, Clone, Default)]
pub struct GraspTracer {
    trace: GraspTrace,
    object_start_z: f64,
}

impl GraspTracer {
    /// A tracer whose object rise is measured from `object_start_z`, m (the start pose's
    /// height; 0 without object).
    pub fn new(object_start_z: f64) -> Self {
        GraspTracer {
            trace: GraspTrace::default(),
            object_start_z,
        }
    }

    /// The trace so far.
    pub fn trace(&self) -> &GraspTrace {
        &self.trace
    }

    /// The trace.
    pub fn into_trace(self) -> GraspTrace {
        self.trace
    }
}

impl Observer<ControllerState, SimTruth> for GraspTracer {
    fn observe(&mut self, tick: &Tick<'_, ControllerState, SimTruth>) -> Flow {
        let Some(truth) = tick.truth.map(|t| &t.at_sample) else {
            return Flow::Continue;
        };
        let state = tick.state;
        let t = &mut self.trace;
        t.t.push(tick.sample.t);
        t.wrench_estimated.push(state.wrench.hand.into());
        t.wrench_filtered.push(state.wrench.hand_filtered.into());
        t.wrench_sigma.push(state.wrench.sigma_hand.into());
        t.wrench_true.push(truth.contact_wrench_hand.into());
        t.status.push(state.status.name());
        t.finger_target.push(state.finger_target);
        t.finger_closure.push(tick.sample.finger_closure);
        t.object_rise.push(
            truth
                .object_pose
                .map_or(0.0, |p| p.translation.vector.z - self.object_start_z),
        );
        t.manipulability
            .push(state.wrench.conditioning.manipulability);
        t.contact_true.push(truth.contacts.robot_object);
        t.fixture_true.push(truth.contacts.robot_fixture);
        Flow::Continue
    }
}

/// |f| of a traced wrench `[f; tau]`, N.
pub(crate) fn force_norm(w: &[f64; 6]) -> f64 {
    w[..3].iter().map(|v| v * v).sum::<f64>().sqrt()
}
