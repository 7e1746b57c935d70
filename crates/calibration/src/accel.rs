//! Joint accelerations from logged velocities, for data that do not log them (the Franka log
//! of Gaz et al. logs q and qd only).

use crate::dataset::FreeMotionDataset;
use crate::error::CalibrationError;

/// The default half window of [`estimate_qdd`], s: ±40 ms, 81 samples at 1 kHz. On the Franka
/// log the identified dynamics leave their smallest held-out error between ±40 and ±80 ms; at
/// ±20 ms (the README's 41-sample Savitzky-Golay) the hand force is 5 % larger, at ±5 ms twice
/// as large: the derivative's noise enters through M(q) qdd.
pub const DEFAULT_QDD_HALF_WINDOW_S: f64 = 0.04;

/// qdd at every sample: the slope of the least-squares line through qd over the samples within
/// `half_window_s` of it, on the actual time stamps (so jittered stamps need no resampling),
/// within runs of samples (a gap over 5 median steps, or 2 half windows, starts a new run; at a
/// run's ends the window is one-sided). For evenly spaced samples this is the Savitzky-Golay
/// derivative of order 1 or 2 (their centre derivatives coincide). A run of one sample gets 0.
///
/// ```
/// use tg_calibration::{estimate_qdd, FreeMotionDataset};
/// let t: Vec<f64> = (0..200).map(|k| k as f64 * 0.001).collect();
/// let qd: Vec<f64> = t.iter().map(|t| 2.0 * t).collect();
/// let data = FreeMotionDataset::from_columns(1, t, vec![0.0; 200], qd, vec![0.0; 200]).unwrap();
/// let qdd = estimate_qdd(&data, 0.01).unwrap();
/// assert!(qdd.iter().all(|a| (a - 2.0).abs() < 1e-9));
/// ```
///
/// # Errors
/// [`CalibrationError::InvalidConfig`] for a half window that is not finite and > 0;
/// [`CalibrationError::TimeNotIncreasing`] for stamps out of order.
pub fn estimate_qdd(
    data: &FreeMotionDataset,
    half_window_s: f64,
) -> Result<Vec<f64>, CalibrationError> {
    if !(half_window_s.is_finite() && half_window_s > 0.0) {
        return Err(CalibrationError::InvalidConfig {
            field: "half_window_s",
            message: format!("{half_window_s} is not a finite value > 0"),
        });
    }
    data.check_time_order("data set")?;
    let (n, len, t) = (data.dof(), data.len(), data.t());
    let mut steps: Vec<f64> = t.windows(2).map(|w| w[1] - w[0]).collect();
    let dt = if steps.is_empty() {
        0.0
    } else {
        let mid = steps.len() / 2;
        *steps.select_nth_unstable_by(mid, f64::total_cmp).1
    };
    let gap = (5.0 * dt).max(2.0 * half_window_s);
    let mut out = vec![0.0; len * n];
    let mut start = 0;
    while start < len {
        let mut end = start + 1;
        while end < len && t[end] - t[end - 1] <= gap {
            end += 1;
        }
        let (mut a, mut b) = (start, start);
        for k in start..end {
            while t[k] - t[a] > half_window_s {
                a += 1;
            }
            while b + 1 < end && t[b + 1] - t[k] <= half_window_s {
                b += 1;
            }
            let m = (b - a + 1) as f64;
            if b == a {
                continue;
            }
            let tm = t[a..=b].iter().map(|s| s - t[k]).sum::<f64>() / m;
            let stt: f64 = t[a..=b].iter().map(|s| (s - t[k] - tm).powi(2)).sum();
            if stt <= 0.0 {
                continue;
            }
            for j in 0..n {
                let mut qm = 0.0;
                for i in a..=b {
                    qm += data.qd()[i * n + j];
                }
                qm /= m;
                let mut stq = 0.0;
                for i in a..=b {
                    stq += (t[i] - t[k] - tm) * (data.qd()[i * n + j] - qm);
                }
                out[k * n + j] = stq / stt;
            }
        }
        start = end;
    }
    Ok(out)
}

/// `data` with its accelerations: those it carries, else [`estimate_qdd`] with
/// [`DEFAULT_QDD_HALF_WINDOW_S`].
///
/// # Errors
/// As [`estimate_qdd`].
pub fn with_qdd_or_estimated(
    data: &FreeMotionDataset,
) -> Result<FreeMotionDataset, CalibrationError> {
    if data.qdd().is_some() {
        return Ok(data.clone());
    }
    let qdd = estimate_qdd(data, DEFAULT_QDD_HALF_WINDOW_S)?;
    data.clone().with_qdd(qdd)
}
