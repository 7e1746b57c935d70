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

/// The controller's side of an attempt, what the grade's rules take from it: its own verdict
/// in its own time (s since its first sample). [`ControllerVerdict::of`] reads it from the
/// controller's last state; a live session writes it into its summary (`verdict`).
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, serde::Deserialize)]
pub struct ControllerVerdict {
    /// The contact detection (`ControllerState::t_contact`), s.
    pub contact_time_s: Option<f64>,
    /// When the finger target started to grow, s.
    pub closing_time_s: Option<f64>,
    /// The regulated rule's settled window `[start, end]`, s.
    pub settled_window_s: Option<[f64; 2]>,
    /// The regulated rule closed on its timeout.
    pub regulation_timed_out: bool,
    /// The controller's estimate of the held object's mass, kg.
    pub mass_estimate_kg: Option<f64>,
    /// The attempt was refused at its start (a contact sensed before the hand moved).
    pub refused_at_start: bool,
}

impl ControllerVerdict {
    /// The verdict in a controller's last state.
    pub fn of(state: &ControllerState) -> Self {
        ControllerVerdict {
            contact_time_s: state.t_contact,
            closing_time_s: state.t_closing,
            settled_window_s: state.settled_window.map(|(a, b)| [a, b]),
            regulation_timed_out: state.regulation_timed_out,
            mass_estimate_kg: state.mass_estimate,
            refused_at_start: state.status.is_refused_at_start(),
        }
    }
}

/// The simulation's side of an attempt, in the controller's time: its verdict, when a robot
/// link first touched the object, the peak true contact force, the object's mass.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct TruthVerdict {
    /// Lifted 5 cm and held 2 s.
    pub success: bool,
    /// First robot-object contact, s.
    pub first_contact_s: Option<f64>,
    /// Largest true contact force on the hand at any physics step, N.
    pub peak_contact_force_n: f64,
    /// The object's mass, kg.
    pub mass_true_kg: Option<f64>,
}

/// What the rules compare against: the parameters the controller ran with.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct GradeLimits {
    /// `closing.contact_force`, N: what a felt contact must reach.
    pub contact_force: f64,
    /// `safety.force_limit`, N.
    pub force_limit: f64,
}

impl GradeLimits {
    /// The limits of `params`.
    pub fn of(params: &ControllerParams) -> Self {
        GradeLimits {
            contact_force: params.closing.contact_force,
            force_limit: params.safety.force_limit,
        }
    }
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
        let truth = TruthVerdict {
            success: report.metrics.success,
            first_contact_s: report.metrics.time_to_first_contact,
            peak_contact_force_n: report.metrics.peak_contact_force,
            mass_true_kg,
        };
        GraspOutcome::rules(
            &ControllerVerdict::of(state),
            &truth,
            trace,
            GradeLimits::of(params),
        )
    }

    /// The rules, on plain inputs: the controller's verdict and the truth's, the per-tick
    /// trace (the estimate beside the truth, one time axis for all three), the limits. The
    /// in-process bench ([`GraspOutcome::grade`]) and a run through ROS
    /// ([`crate::live_grade::grade_live`]) both come here.
    pub fn rules(
        controller: &ControllerVerdict,
        truth_verdict: &TruthVerdict,
        trace: &GraspTrace,
        limits: GradeLimits,
    ) -> Self {
        let force_limit = limits.force_limit;
        let truth = truth_verdict.first_contact_s;
        let detected = controller.contact_time_s;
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
                .is_some_and(|f| f < UNFELT_FORCE_FRACTION * limits.contact_force);
        let closing = controller.closing_time_s;
        let closing_on_air = closing
            .is_some_and(|tc| !trace.any_before(&trace.contact_true, tc, CLOSING_ON_AIR_WINDOW));
        let window = match controller.settled_window_s {
            Some([a, b]) => Some((a, b)),
            None => trace.regulation_window(1.0).map(|(a, b, _, _)| (a, b)),
        };
        let (window_estimated, window_true) = match window {
            Some((a, b)) => (
                trace.mean_between(&trace.wrench_filtered, a, b),
                trace.mean_between(&trace.wrench_true, a, b),
            ),
            None => (None, None),
        };
        let success = truth_verdict.success;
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
            refused_at_start: controller.refused_at_start,
            closing_time_s: closing,
            closing_after_contact_s: closing.zip(detected).map(|(c, d)| c - d),
            closing_on_air,
            settled_window_s: controller.settled_window_s,
            regulation_timed_out: controller.regulation_timed_out,
            window_s: window.map(|(a, b)| [a, b]),
            window_estimated,
            window_true,
            force_estimate_rms_n: trace.force_estimate_rms_since(truth),
            mass_estimate_kg: controller.mass_estimate_kg,
            mass_true_kg: truth_verdict.mass_true_kg,
            force_limit_exceeded: truth_verdict.peak_contact_force_n > force_limit,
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
