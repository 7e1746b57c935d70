//! Joint accelerations of a log that has none: a Savitzky-Golay derivative of the logged q̇ on a
//! uniform resampling.

use nalgebra::{DMatrix, DVector};

/// How joint accelerations are estimated from logged velocities where the log has none (the
/// Franka log of Gaz et al.).
///
/// q̇ is resampled to a uniform grid of `step_s` (linear interpolation between the stamps, which
/// jitter by 0.7-8.8 ms in the Franka log), differentiated there by a Savitzky-Golay filter (the
/// derivative at each grid point of the least-squares polynomial of degree `order` through the
/// `window` grid points centred on it; at the first and last `window / 2` points, through the
/// first or last `window` points, evaluated off-centre), and interpolated back to the stamps.
/// The filter is non-causal (it looks `window / 2` steps ahead), which an offline calibration
/// can afford.
///
/// The default is the data README's: a 41-sample window on a 1 ms grid (±20 ms), degree 3.
/// Its gain at the trajectory's highest harmonic (5 x 0.075 Hz) is 1 to better than 1e-4, and
/// it attenuates the sensor noise above about 30 Hz.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct AccelerationEstimate {
    /// Samples of the filter window (odd, at least 3).
    pub window: usize,
    /// Degree of the local polynomial (at least 1, less than `window`).
    pub order: usize,
    /// Step of the uniform grid, s.
    pub step_s: f64,
}

impl Default for AccelerationEstimate {
    fn default() -> Self {
        AccelerationEstimate {
            window: 41,
            order: 3,
            step_s: 1e-3,
        }
    }
}

impl AccelerationEstimate {
    /// Why these settings cannot work, if they cannot.
    pub(crate) fn problem(&self) -> Option<String> {
        if self.window < 3 || self.window % 2 == 0 {
            return Some(format!("window {} must be odd and at least 3", self.window));
        }
        if self.order == 0 || self.order >= self.window {
            return Some(format!(
                "order {} must be at least 1 and below the window ({})",
                self.order, self.window
            ));
        }
        if !(self.step_s.is_finite() && self.step_s > 0.0) {
            return Some(format!("step {} s must be positive", self.step_s));
        }
        None
    }
}

/// Weights of the first derivative at offset `x0` (grid steps from the window's centre) of the
/// least-squares polynomial of degree `order` through `window` points, per unit step.
fn weights(window: usize, order: usize, x0: f64) -> Vec<f64> {
    let m = (window / 2) as f64;
    // Abscissae scaled to [-1, 1] for a well-conditioned normal matrix.
    let a = DMatrix::from_fn(window, order + 1, |i, k| {
        ((i as f64 - m) / m).powi(k as i32)
    });
    let u0 = x0 / m;
    // d/du of u^k at u0, then d/dx = d/du / m.
    let e = DVector::from_fn(order + 1, |k, _| {
        if k == 0 {
            0.0
        } else {
            k as f64 * u0.powi(k as i32 - 1) / m
        }
    });
    let ata = a.transpose() * &a;
    // The Vandermonde columns of distinct abscissae are independent: ata is positive definite.
    let solved = match ata.cholesky() {
        Some(ch) => ch.solve(&e),
        None => return vec![0.0; window],
    };
    (a * solved).iter().copied().collect()
}

/// The Savitzky-Golay derivative of the row-major `[len, dof]` signal `x` stamped at `t`
/// (strictly increasing, checked by the caller), at the stamps. `est` is valid (checked by the
/// caller). Fewer grid points than the window shrink the window to what there is (a line
/// through two points at the least); a single sample has derivative 0.
pub(crate) fn savgol_derivative(
    t: &[f64],
    x: &[f64],
    dof: usize,
    est: &AccelerationEstimate,
) -> Vec<f64> {
    let len = t.len();
    let mut out = vec![0.0; len * dof];
    if len < 2 {
        return out;
    }
    let (t0, span) = (t[0], t[len - 1] - t[0]);
    let grid_len = (span / est.step_s).floor() as usize + 1;
    if grid_len < 2 {
        return out;
    }
    // The window and degree that fit the grid.
    let mut window = est.window.min(grid_len);
    if window % 2 == 0 {
        window -= 1;
    }
    let window = window.max(2);
    let order = est.order.min(window - 1).max(1);
    let (window, half) = if window < 3 {
        (2, 0)
    } else {
        (window, window / 2)
    };
    // Weights: the centred set, and one per off-centre position at each end.
    let centre = if window >= 3 {
        weights(window, order, 0.0)
    } else {
        vec![-1.0, 1.0]
    };
    let head: Vec<Vec<f64>> = (0..half)
        .map(|k| weights(window, order, k as f64 - half as f64))
        .collect();
    let tail: Vec<Vec<f64>> = (0..half)
        .map(|k| weights(window, order, (k + 1) as f64))
        .collect();
    let mut grid = vec![0.0; grid_len];
    let mut deriv = vec![0.0; grid_len];
    for j in 0..dof {
        // Linear interpolation of joint j onto the grid.
        let mut seg = 0;
        for (i, g) in grid.iter_mut().enumerate() {
            let ti = t0 + i as f64 * est.step_s;
            while seg + 2 < len && t[seg + 1] < ti {
                seg += 1;
            }
            let (ta, tb) = (t[seg], t[seg + 1]);
            let (xa, xb) = (x[seg * dof + j], x[(seg + 1) * dof + j]);
            let w = ((ti - ta) / (tb - ta)).clamp(0.0, 1.0);
            *g = xa + w * (xb - xa);
        }
        for i in 0..grid_len {
            let (w, start): (&[f64], usize) = if window == 2 {
                (&centre, i.min(grid_len - 2))
            } else if i < half {
                (&head[i], 0)
            } else if i + half >= grid_len {
                (&tail[i + half - grid_len], grid_len - window)
            } else {
                (&centre, i - half)
            };
            deriv[i] = w
                .iter()
                .zip(&grid[start..start + w.len()])
                .map(|(a, b)| a * b)
                .sum::<f64>()
                / est.step_s;
        }
        // Back to the stamps, linearly between grid points.
        for k in 0..len {
            let u = (t[k] - t0) / est.step_s;
            // Between grid points i and i + 1; past the last one (less than a step), on the
            // line through the last two.
            let i = (u.floor() as usize).min(grid_len - 2);
            let w = u - i as f64;
            let v = deriv[i] + w * (deriv[i + 1] - deriv[i]);
            out[k * dof + j] = v;
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_cubic_is_differentiated_exactly_even_off_centre_and_on_jittered_stamps() {
        // Stamps jittering between 0.7 and 1.6 ms, as a real logger's.
        let mut t = vec![0.0];
        for k in 1..400 {
            t.push(t[k - 1] + 0.0007 + 0.0009 * ((k * 7919) % 13) as f64 / 12.0);
        }
        let f = |s: f64| 2.0 * s * s * s - s * s + 3.0 * s;
        let df = |s: f64| 6.0 * s * s - 2.0 * s + 3.0;
        // The grid values come from linear interpolation: exact on the stamps only, so use a
        // signal sampled on the grid itself to test the filter, and a loose bound elsewhere.
        let x: Vec<f64> = t.iter().map(|&s| f(s)).collect();
        let d = savgol_derivative(&t, &x, 1, &AccelerationEstimate::default());
        for (k, &s) in t.iter().enumerate() {
            assert!((d[k] - df(s)).abs() < 2e-3, "k {k}: {} vs {}", d[k], df(s));
        }
        let grid: Vec<f64> = (0..200).map(|k| k as f64 * 1e-3).collect();
        let x: Vec<f64> = grid.iter().map(|&s| f(s)).collect();
        let d = savgol_derivative(&grid, &x, 1, &AccelerationEstimate::default());
        for (k, &s) in grid.iter().enumerate() {
            assert!((d[k] - df(s)).abs() < 1e-8, "k {k}: {} vs {}", d[k], df(s));
        }
    }

    #[test]
    fn short_signals_shrink_the_window_and_never_panic() {
        let est = AccelerationEstimate::default();
        assert_eq!(
            savgol_derivative(&[0.0], &[1.0, 2.0], 2, &est),
            vec![0.0; 2]
        );
        let d = savgol_derivative(&[0.0, 0.001], &[0.0, 0.002], 1, &est);
        assert!(
            (d[0] - 2.0).abs() < 1e-9 && (d[1] - 2.0).abs() < 1e-9,
            "{d:?}"
        );
        let t: Vec<f64> = (0..5).map(|k| k as f64 * 1e-3).collect();
        let x: Vec<f64> = t.iter().map(|s| 4.0 * s).collect();
        let d = savgol_derivative(&t, &x, 1, &est);
        assert!(d.iter().all(|v| (v - 4.0).abs() < 1e-9), "{d:?}");
    }
}
