//! Grading an episode against the simulation's truth.

use serde::Serialize;
use tg_controller::{ControllerParams, ControllerState};
use tg_sim::EpisodeReport;

use crate::trace::{force_norm, GraspTrace};

/// A detected contact counts as false when it comes more than this before the true first
/// contact (or with no true contact at all), s: two 100 Hz periods, so a detection in the
/// period of the touch is never false.
pub const FALSE_CONTACT_TOLERANCE: f64 = 0.02;

/// What the controller's contact detection answers to, s before it: the detection's hold time
/// and the low-pass's lag, with margin. A false contact counts as a collision with a fixture
/// when a robot link touched the table or the backstop in this window; a detection after the
/// touch counts as felt when the true force in this window was there to feel
/// ([`UNFELT_FORCE_FRACTION`]).
pub const DETECTION_WINDOW: f64 = 0.2;

/// A detection after the true contact is "unfelt" when the true contact force on the hand
/// stayed below this fraction of `closing.contact_force` throughout the [`DETECTION_WINDOW`]
/// before it: more than half of what the estimator reported was its own error. A light object
/// pushed across the table (0.07 N of friction for the empty can) is touched but cannot be
/// felt; a detection there is the estimate swinging while the hand happens to touch.
pub const UNFELT_FORCE_FRACTION: f64 = 0.5;

/// The fingers closed "on air" when no robot link touched the object during this long before
/// the finger target started to grow, s (a bounce off the object is not air).
pub const CLOSING_ON_AIR_WINDOW: f64 = 0.05;

/// One episode graded against the truth: contact detection, closing, the regulation and the
/// weighing. Times are seconds since the reset.
#[derive(Debug, Clone, Default, PartialEq, Serialize)]
pub struct GraspOutcome {
    /// The simulation's verdict: lifted 5 cm and held 2 s.
    pub success: bool,
    /// `success`, and the contact was real and felt, and the fingers closed on the object: the
    /// headline. A success that began with a false or an unfelt contact is luck, not touch.
    pub tactile_success: bool,
    /// First robot-object contact in the simulation.
    pub true_contact_time_s: Option<f64>,
    /// The controller's contact detection.
    pub detected_contact_time_s: Option<f64>,
    /// detected - true, when both happened and the detection is not false.
    pub detection_latency_s: Option<f64>,
    /// Detected while nothing touched: more than [`FALSE_CONTACT_TOLERANCE`] before the true
    /// contact, or with no true contact at all.
    pub false_contact: bool,
    /// A false contact while a robot link touched the table or the backstop (within
    /// [`DETECTION_WINDOW`] before the detection): the estimator felt a real force, on
    /// the wrong thing, not a phantom of its calibration.
    pub false_contact_on_fixture: bool,
    /// The largest true contact force on the hand, |f| in N, in the [`DETECTION_WINDOW`]
    /// before the detected contact: what there was to feel.
    pub true_force_at_detection_n: Option<f64>,
    /// Detected after the touch (not a false contact), but the true force in the
    /// [`DETECTION_WINDOW`] before stayed below [`UNFELT_FORCE_FRACTION`] of
    /// `closing.contact_force`: the estimate's error crossed the threshold while the hand
    /// touched too lightly to feel. Not a tactile success, whatever follows.
    pub unfelt_contact: bool,
    /// The controller refused a contact it sensed before the hand had moved
    /// `closing.contact_min_travel` (failed: sensed at start): the estimate was off at rest.
    /// Not a detection (nothing was approached or closed on), not a success either.
    pub refused_at_start: bool,
    /// When the finger target started to grow.
    pub closing_time_s: Option<f64>,
    /// closing - detected contact.
    pub closing_after_contact_s: Option<f64>,
    /// The fingers started closing with no robot-object contact in the last
    /// [`CLOSING_ON_AIR_WINDOW`].
    pub closing_on_air: bool,
    /// The regulated rule's settled window `[start, end]` that released the fingers.
    pub settled_window_s: Option<[f64; 2]>,
    /// The regulated rule closed on its timeout.
    pub regulation_timed_out: bool,
    /// The window before closing: the regulated rule's settled window, or the last second
    /// before closing and after contact for the other rules, s.
    pub window_s: Option<[f64; 2]>,
    /// Mean estimated hand wrench over that window (low-passed, before the threshold
    /// filter), hand frame.
    pub window_estimated: Option<[f64; 6]>,
    /// Mean true contact wrench on the hand over the same window.
    pub window_true: Option<[f64; 6]>,
    /// RMS |f_estimated - f_true| from the true contact on, N.
    pub force_estimate_rms_n: Option<f64>,
    /// The controller's estimate of the held object's mass, kg.
    pub mass_estimate_kg: Option<f64>,
    /// The object's true mass, kg.
    pub mass_true_kg: Option<f64>,
    /// The true contact force on the hand exceeded `safety.force_limit` at some physics step
    /// (1 kHz), whatever the estimator reported.
    pub force_limit_exceeded: bool,
    /// ... at a control sample where the estimate (low-passed |f|, what the limit watches) was
    /// at or below the limit: the safety stop could not have tripped. An unsafe run the
    /// controller did not see.
    pub force_limit_unseen: bool,
}

impl GraspOutcome {
    /// Grades an episode: its report, its trace and the controller's last state, against the
    /// parameters it ran with (the contact threshold and the force limit).
    pub fn grade(
        report: &EpisodeReport,
        trace: &GraspTrace,
        state: &ControllerState,
        mass_true_kg: Option<f64>,
        params: &ControllerParams,
    ) -> Self {
        let force_limit = params.safety.force_limit;
        let truth = report.metrics.time_to_first_contact;
        let detected = state.t_contact;
        let false_contact = match (detected, truth) {
            (Some(d), Some(t)) => d < t - FALSE_CONTACT_TOLERANCE,
            (Some(_), None) => true,
            (None, _) => false,
        };
        let detection_latency_s = match (detected, truth) {
            (Some(d), Some(t)) if !false_contact => Some(d - t),
            _ => None,
        };
        let false_contact_on_fixture = false_contact
            && detected.is_some_and(|d| trace.any_before(&trace.fixture_true, d, DETECTION_WINDOW));
        let true_force_at_detection_n =
            detected.map(|d| trace.max_force_before(&trace.wrench_true, d, DETECTION_WINDOW));
        let unfelt_contact = !false_contact
            && true_force_at_detection_n
                .is_some_and(|f| f < UNFELT_FORCE_FRACTION * params.closing.contact_force);
        let closing = state.t_closing;
        let closing_on_air = closing
            .is_some_and(|tc| !trace.any_before(&trace.contact_true, tc, CLOSING_ON_AIR_WINDOW));
        let window = match state.settled_window {
            Some((a, b)) => Some((a, b)),
            None => trace.regulation_window(1.0).map(|(a, b, _, _)| (a, b)),
        };
        let (window_estimated, window_true) = match window {
            Some((a, b)) => (
                trace.mean_between(&trace.wrench_filtered, a, b),
                trace.mean_between(&trace.wrench_true, a, b),
            ),
            None => (None, None),
        };
        let success = report.metrics.success;
        GraspOutcome {
            success,
            tactile_success: success && !false_contact && !unfelt_contact && !closing_on_air,
            true_contact_time_s: truth,
            detected_contact_time_s: detected,
            detection_latency_s,
            false_contact,
            false_contact_on_fixture,
            true_force_at_detection_n,
            unfelt_contact,
            refused_at_start: state.status.is_refused_at_start(),
            closing_time_s: closing,
            closing_after_contact_s: closing.zip(detected).map(|(c, d)| c - d),
            closing_on_air,
            settled_window_s: state.settled_window.map(|(a, b)| [a, b]),
            regulation_timed_out: state.regulation_timed_out,
            window_s: window.map(|(a, b)| [a, b]),
            window_estimated,
            window_true,
            force_estimate_rms_n: trace.force_estimate_rms_since(truth),
            mass_estimate_kg: state.mass_estimate,
            mass_true_kg,
            force_limit_exceeded: report.metrics.peak_contact_force > force_limit,
            force_limit_unseen: trace.wrench_true.iter().zip(&trace.wrench_filtered).any(
                |(truth, estimate)| {
                    force_norm(truth) > force_limit && force_norm(estimate) <= force_limit
                },
            ),
        }
    }

    /// |estimated - true| mass, g.
    pub fn mass_error_g(&self) -> Option<f64> {
        self.mass_estimate_kg
            .zip(self.mass_true_kg)
            .map(|(e, t)| 1000.0 * (e - t).abs())
    }
}
