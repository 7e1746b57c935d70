//! The movement-direction feature qd/|qd| and its convention at qd = 0.

use serde::{Deserialize, Serialize};

use crate::error::CalibrationError;

/// How the movement direction qd/|qd| of a joint is computed, since the paper leaves it
/// undefined at qd = 0.
///
/// The default is [`Direction::Tanh`] with `eps = 0.01` rad/s: about 1.6 % of the Mico's
/// 0.63 rad/s joint speed limit, so any deliberate motion (|qd| > 0.03 rad/s) sees the sign to
/// within 0.5 %, while velocity noise around standstill produces a small input that moves the
/// prediction continuously between the two direction branches instead of flipping it.
///
/// The convention is part of a trained model and is stored in its file.
///
/// ```
/// use tg_calibration::Direction;
/// let smooth = Direction::default();
/// assert_eq!(smooth.apply(0.0), 0.0);
/// assert!((smooth.apply(0.2) - 1.0).abs() < 1e-6);
/// let deadband = Direction::Deadband { eps: 0.005 };
/// assert_eq!(deadband.apply(0.004), 0.0);
/// assert_eq!(deadband.apply(-0.3), -1.0);
/// ```
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "kebab-case", deny_unknown_fields)]
pub enum Direction {
    /// Smooth sign tanh(qd / eps); `eps` > 0 in rad/s.
    Tanh {
        /// Velocity scale of the transition, rad/s.
        eps: f64,
    },
    /// 0 inside |qd| < eps, else sign(qd); `eps` >= 0 in rad/s (`eps = 0` is the plain sign
    /// with sign(0) = 0).
    Deadband {
        /// Half-width of the deadband, rad/s.
        eps: f64,
    },
}

impl Default for Direction {
    fn default() -> Self {
        Direction::Tanh { eps: 0.01 }
    }
}

impl Direction {
    /// The direction feature of one joint velocity (rad/s), in [-1, 1].
    #[inline]
    pub fn apply(&self, qd: f64) -> f64 {
        match *self {
            Direction::Tanh { eps } => {
                let x = qd / eps;
                // tanh(x) rounds to exactly ±1 in f64 beyond |x| = 19.1; skipping libm there
                // saves most of its cost during deliberate motion.
                if x.abs() >= 20.0 {
                    x.signum()
                } else {
                    x.tanh()
                }
            }
            Direction::Deadband { eps } => {
                if qd.abs() < eps || qd == 0.0 {
                    0.0
                } else {
                    qd.signum()
                }
            }
        }
    }

    /// Checks the parameter range.
    ///
    /// # Errors
    /// [`CalibrationError::InvalidConfig`] naming `direction.eps`.
    pub fn validate(&self) -> Result<(), CalibrationError> {
        let (eps, ok) = match *self {
            Direction::Tanh { eps } => (eps, eps.is_finite() && eps > 0.0),
            Direction::Deadband { eps } => (eps, eps.is_finite() && eps >= 0.0),
        };
        if ok {
            Ok(())
        } else {
            Err(CalibrationError::InvalidConfig {
                field: "direction.eps",
                message: format!("{eps} is out of range (tanh needs eps > 0, deadband eps >= 0)"),
            })
        }
    }
}
