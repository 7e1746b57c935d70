//! Finger closing: the closing rate of each rule, and the detection of a grasp (fingers blocked
//! by an object) or of a miss (fingers fully closed) from the measured finger closure.

use tg_kinematics::nalgebra::{Vector3, Vector6};

use crate::estimator::{low_pass_gain, time_constant_gain, WrenchReading};
use crate::params::{ClosingParams, ClosingRule};

/// Slack of the hold-time comparisons, s: ticks land on multiples of the period, up to the
/// rounding of `t`.
const TICK_SLACK: f64 = 5e-7;

/// The convergence measure c = exp(-((f_z - f_zf)/s1)^2 - |f_xy|^2/s2^2 - |tau_xy|^2/s3^2) in
/// [0, 1]: 1 when the contact force sits at its set value and the lateral forces and tilt torques
/// are gone (the state the laws converge to), small otherwise.
pub fn convergence_measure(
    params: &ClosingParams,
    set_force: f64,
    wrench_hand: &Vector6<f64>,
) -> f64 {
    let w = wrench_hand;
    let ez = (w[2] - set_force) / params.convergence_force_scale;
    let fxy2 = (w[0] * w[0] + w[1] * w[1]) / params.convergence_lateral_scale.powi(2);
    let txy2 = (w[3] * w[3] + w[4] * w[4]) / params.convergence_torque_scale.powi(2);
    (-(ez * ez) - fxy2 - txy2).exp()
}

/// The rate of the finger target (fraction of the full range per second) once contact has been
/// detected. `convergence` is [`convergence_measure`].
pub fn closing_rate(params: &ClosingParams, convergence: f64) -> f64 {
    match params.rule {
        ClosingRule::Latched | ClosingRule::Regulated => params.speed,
        ClosingRule::Convergence => params.speed * convergence,
        ClosingRule::Disabled => 0.0,
    }
}

/// What the measured finger closure says.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(crate) enum FingerEvent {
    /// Still closing, or not enough evidence yet.
    None,
    /// No progress for `stall_time` while the target is ahead by more than `stall_margin`.
    Stalled,
    /// At or beyond `full_closure`.
    FullyClosed,
}

/// Watches the measured closure for progress.
#[derive(Clone, Copy, Debug, Default)]
pub(crate) struct FingerMonitor {
    mark: Option<(f64, f64)>,
}

impl FingerMonitor {
    pub(crate) fn update(
        &mut self,
        params: &ClosingParams,
        t: f64,
        target: f64,
        measured: f64,
    ) -> FingerEvent {
        if measured >= params.full_closure {
            return FingerEvent::FullyClosed;
        }
        match self.mark {
            Some((t_mark, closure_mark)) if measured - closure_mark < params.stall_progress => {
                if t - t_mark >= params.stall_time && target - measured > params.stall_margin {
                    FingerEvent::Stalled
                } else {
                    FingerEvent::None
                }
            }
            // First look, or progress since the mark: move the mark.
            _ => {
                self.mark = Some((t, measured));
                FingerEvent::None
            }
        }
    }

    pub(crate) fn reset(&mut self) {
        self.mark = None;
    }

    /// Writes or reads the state, for [`crate::TactileController::snapshot`].
    pub(crate) fn visit_state(&mut self, io: &mut crate::snapshot::StateIo<'_>) {
        io.option(&mut self.mark, |io, (a, b)| {
            io.word(a);
            io.word(b);
        });
    }
}

/// The regulated rule's watch over the tactile state after contact: a window of readings that
/// all stay in their bands (see [`ClosingRule::Regulated`]) and the window's mean contact force.
/// The bands are checked on the readings smoothed once more (`settle_low_pass_hz`), so that the
/// estimator's noise does not break a window whose trend has settled; the mean is the
/// readings' own.
#[derive(Clone, Copy, Debug)]
pub(crate) struct RegulationMonitor {
    /// Start of the current in-band window, and the sum and count of its f_z.
    window: Option<(f64, f64, u64)>,
    /// The smoothed wrench and z-rotation error, from the first reading after contact.
    smoothed: Option<(Vector6<f64>, f64)>,
    /// The smoothing's gain per tick ([`low_pass_gain`] of `settle_low_pass_hz`).
    gain: f64,
}

impl RegulationMonitor {
    /// A monitor for readings every `dt` s.
    pub(crate) fn new(params: &ClosingParams, dt: f64) -> Self {
        RegulationMonitor {
            window: None,
            smoothed: None,
            gain: low_pass_gain(params.settle_low_pass_hz, dt),
        }
    }

    /// Feeds one low-passed hand wrench at time `t` and the z-rotation law's error on it (what
    /// the law drives to zero: beta_wz f_z + tau_z in the corrected form); returns the settled window `[start, t]`
    /// once it has lasted `settle_hold_time` with its mean f_z within `settle_force_tolerance`
    /// of `set_force`. A window that lasted long enough but whose mean is off starts afresh
    /// (tumbling windows), so the verdict always rests on the last `settle_hold_time`.
    pub(crate) fn update(
        &mut self,
        params: &ClosingParams,
        set_force: f64,
        z_rotation_error: f64,
        t: f64,
        filtered: &Vector6<f64>,
    ) -> Option<(f64, f64)> {
        let (w, z) = self.smooth(filtered, z_rotation_error);
        let in_band = (w[2] - set_force).abs() <= params.settle_force_band
            && w[0].abs() <= params.settle_lateral_band
            && w[1].abs() <= params.settle_lateral_band
            && w[3].abs() <= params.settle_tilt_band
            && w[4].abs() <= params.settle_tilt_band
            && z.abs() <= params.settle_twist_band;
        if !in_band {
            self.window = None;
            return None;
        }
        let (start, sum, n) = self.window.get_or_insert((t, 0.0, 0));
        *sum += filtered[2];
        *n += 1;
        if t - *start + TICK_SLACK < params.settle_hold_time {
            return None;
        }
        let mean = *sum / *n as f64;
        let settled = (mean - set_force).abs() <= params.settle_force_tolerance;
        let window = (*start, t);
        self.window = None;
        settled.then_some(window)
    }

    /// The readings smoothed once more, started at the first reading after contact.
    fn smooth(&mut self, wrench: &Vector6<f64>, z_rotation_error: f64) -> (Vector6<f64>, f64) {
        let a = self.gain;
        let smoothed = match self.smoothed {
            Some((w, z)) => (w + (wrench - w) * a, z + (z_rotation_error - z) * a),
            None => (*wrench, z_rotation_error),
        };
        self.smoothed = Some(smoothed);
        smoothed
    }

    pub(crate) fn reset(&mut self) {
        self.window = None;
        self.smoothed = None;
    }

    /// Writes or reads the state (not the gain), for [`crate::TactileController::snapshot`].
    pub(crate) fn visit_state(&mut self, io: &mut crate::snapshot::StateIo<'_>) {
        io.option(&mut self.window, |io, (start, sum, count)| {
            io.word(start);
            io.word(sum);
            io.count(count);
        });
        io.option(&mut self.smoothed, |io, (w, z)| {
            io.vec6(w);
            io.word(z);
        });
    }
}

/// Contact detection with a hold time: [`WrenchReading::contact`] must hold on every tick for
/// `closing.contact_hold_time` before it counts. The arm's own motion lifts the estimate past
/// the threshold for 10-20 ms at a time (a joint reversing under Coulomb friction); a touch
/// holds. A touch too light for that test is confirmed when the hand force, smoothed with a
/// time constant of a fifth of `closing.contact_sustained_time` (so that the 10-20 ms
/// transients of a sliding contact do not restart the wait), stays above
/// [`WrenchReading::steady_push_threshold`] for that long instead. The controller latches the first
/// confirmation; the offline estimator reports every confirmed contact and its release.
///
/// ```
/// use tg_controller::{ContactDetector, ControllerParams, WrenchReading};
///
/// let mut closing = ControllerParams::default().closing;
/// closing.contact_hold_time = 0.01;
/// let mut touch = WrenchReading::default();
/// touch.hand[2] = -3.0; // above the 1.5 N contact force
/// let mut detector = ContactDetector::default();
/// // 1 kHz: the onset tick and 9 more are not yet enough, the 11th tick confirms.
/// let confirmed: Vec<bool> = (0..12)
///     .map(|k| detector.update(&closing, &touch, k as f64 * 1e-3))
///     .collect();
/// assert_eq!(confirmed.iter().position(|c| *c), Some(10));
/// assert!(!detector.update(&closing, &WrenchReading::default(), 0.012));
/// ```
#[derive(Clone, Copy, Debug, Default)]
pub struct ContactDetector {
    /// Since when the contact test has held on every tick.
    onset: Option<f64>,
    /// Since when the steady-push test has held on every tick.
    steady_onset: Option<f64>,
    /// The hand force smoothed for the steady-push test, and the time of its last sample.
    smoothed_force: Option<(Vector3<f64>, f64)>,
}

/// The steady-push test's smoothing time constant, as a fraction of
/// `closing.contact_sustained_time`.
const STEADY_PUSH_SMOOTHING: f64 = 0.2;

impl ContactDetector {
    /// Feeds one reading at time `t`, s; whether the contact test has now held for
    /// `contact_hold_time` (always the test itself when that is 0), or the steady-push test for
    /// `contact_sustained_time`. A tick that fails a test starts its wait again.
    pub fn update(&mut self, params: &ClosingParams, reading: &WrenchReading, t: f64) -> bool {
        let firm = held(
            &mut self.onset,
            reading.contact(params),
            t,
            params.contact_hold_time,
        );
        // Where the steady-push test does not apply (no zero, or switched off) nothing of it
        // runs: the paper's parameter sets pay nothing on the 1 kHz tick.
        let Some(threshold) = reading.steady_push_threshold(params) else {
            self.steady_onset = None;
            self.smoothed_force = None;
            return firm;
        };
        let force = Vector3::from(reading.hand.fixed_rows::<3>(0));
        let smoothed = match self.smoothed_force {
            Some((prev, t_prev)) => {
                // steady_push_threshold is Some only for a sustained time > 0.
                let tau = STEADY_PUSH_SMOOTHING * params.contact_sustained_time;
                prev + (force - prev) * time_constant_gain(tau, (t - t_prev).max(0.0))
            }
            None => force,
        };
        self.smoothed_force = Some((smoothed, t));
        let steady = held(
            &mut self.steady_onset,
            smoothed.norm() > threshold,
            t,
            params.contact_sustained_time,
        );
        firm || steady
    }

    /// Forgets the pending onsets and the smoothed force.
    pub fn reset(&mut self) {
        *self = Self::default();
    }

    /// Writes or reads the state, for [`crate::TactileController::snapshot`].
    pub(crate) fn visit_state(&mut self, io: &mut crate::snapshot::StateIo<'_>) {
        io.opt_f64(&mut self.onset);
        io.opt_f64(&mut self.steady_onset);
        io.option(&mut self.smoothed_force, |io, (f, t)| {
            io.vec3(f);
            io.word(t);
        });
    }
}

/// Whether `test` has held on every tick for `hold` s up to `t`, given since when it has held.
fn held(onset: &mut Option<f64>, test: bool, t: f64, hold: f64) -> bool {
    if !test {
        *onset = None;
        return false;
    }
    let since = *onset.get_or_insert(t);
    t - since + TICK_SLACK >= hold
}
