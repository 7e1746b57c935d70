//! Finger closing: the closing rate of each rule, and the detection of a grasp (fingers blocked
//! by an object) or of a miss (fingers fully closed) from the measured finger closure.

use tg_kinematics::nalgebra::Vector6;

use crate::params::{ClosingParams, ClosingRule};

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
}

/// The regulated rule's watch over the tactile state after contact: a window of readings that
/// all stay in their bands (see [`ClosingRule::Regulated`]) and the window's mean contact force.
#[derive(Clone, Copy, Debug, Default)]
pub(crate) struct RegulationMonitor {
    /// Start of the current in-band window, and the sum and count of its f_z.
    window: Option<(f64, f64, u64)>,
}

impl RegulationMonitor {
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
        let w = filtered;
        let in_band = (w[2] - set_force).abs() <= params.settle_force_band
            && w[0].abs() <= params.settle_lateral_band
            && w[1].abs() <= params.settle_lateral_band
            && w[3].abs() <= params.settle_tilt_band
            && w[4].abs() <= params.settle_tilt_band
            && z_rotation_error.abs() <= params.settle_twist_band;
        if !in_band {
            self.window = None;
            return None;
        }
        let (start, sum, n) = self.window.get_or_insert((t, 0.0, 0));
        *sum += w[2];
        *n += 1;
        // Half a microsecond of slack: ticks land on multiples of the period.
        if t - *start + 5e-7 < params.settle_hold_time {
            return None;
        }
        let mean = *sum / *n as f64;
        let settled = (mean - set_force).abs() <= params.settle_force_tolerance;
        let window = (*start, t);
        self.window = None;
        settled.then_some(window)
    }

    pub(crate) fn reset(&mut self) {
        self.window = None;
    }
}
