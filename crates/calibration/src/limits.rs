//! The documented ranges of every size, count and rate the crate takes from a file or an
//! argument, checked at the boundary before anything is allocated (`docs/RELIABILITY.md`,
//! "Sizes and ranges", explains each figure).
//!
//! ```
//! use tg_calibration::{limits, Mlp};
//! assert!(Mlp::zeros(&[2, 32, 32, 1]).is_ok());
//! // A claimed width of 2^40 is refused before the 16 TB of weights are allocated.
//! assert!(Mlp::zeros(&[2, 1 << 40, 1]).is_err());
//! assert!(Mlp::zeros(&[2, limits::MAX_LAYER_WIDTH + 1, 1]).is_err());
//! ```

use crate::error::CalibrationError;

pub use crate::models::MAX_RIPPLE_ORDER_IN_FILE;
pub use crate::train::MAX_RIPPLE_ORDER;

/// Most joints of a robot, a data set or a model (the Mico has 6; a 7-dof arm with a gripper
/// stays far below).
pub const MAX_DOF: usize = 64;
/// Widest layer of a network (the defaults are 32 and 64).
pub const MAX_LAYER_WIDTH: usize = 4096;
/// Most hidden layers of a network (the defaults have 1 or 2).
pub const MAX_HIDDEN_LAYERS: usize = 16;
/// Most parameters (weights and biases) of one network: 32 MiB of f64; a trainer holds four
/// copies (weights, gradient, two Adam moments).
pub const MAX_PARAMETERS: usize = 1 << 22;
/// Largest mini-batch (the paper's is 20; the residual default 50).
pub const MAX_BATCH_SIZE: usize = 65_536;
/// Most activation values a trainer holds for one batch (batch size x the sum of the layer
/// widths): 128 MiB of f64.
pub const MAX_BATCH_VALUES: usize = 1 << 24;
/// Most epochs of a run (the paper's 50; a run this long takes days).
pub const MAX_EPOCHS: usize = 100_000;
/// Most members of a residual ensemble (the default is 5).
pub const MAX_MEMBERS: usize = 64;
/// Largest learning rate. The inputs and targets are normalised to unit variance, so a step of
/// more than 1 per parameter overshoots any minimum (PyTorch's Adam default is 1e-3).
pub const MAX_LEARNING_RATE: f64 = 1.0;
/// A run has diverged when an epoch's validation MSE exceeds this factor times its reference:
/// the larger of the untrained network's validation MSE and the raw torques' mean square (what
/// no calibration at all would score). Ten times the RMS of either is no longer a calibration.
pub const DIVERGENCE_FACTOR: f64 = 100.0;
/// Largest |q| accepted in a data set, rad (160 turns of a continuous joint): anything beyond
/// is a unit error (degrees) or garbage.
pub const MAX_ABS_Q: f64 = 1000.0;
/// Largest |qd| accepted in a data set, rad/s: 12 times the Mico's fastest URDF joint speed
/// (0.84 rad/s), room for the firmware's factor-2 velocity quirk and for other arms.
pub const MAX_ABS_QD: f64 = 10.0;
/// Largest |tau| accepted in a data set, N m: 6 times the Mico's largest effort limit (80 N m)
/// plus the sensors' +-10 N m offsets.
pub const MAX_ABS_TAU: f64 = 500.0;
/// Largest |qdd| accepted in a data set, rad/s^2: far above an arm's (the Franka log of
/// `../shared/data/real` peaks at 6.3 rad/s^2, Franka's documented limits are 10-20).
pub const MAX_ABS_QDD: f64 = 1000.0;
/// Largest time stamp magnitude in a data set, s (about 31 years).
pub const MAX_ABS_T: f64 = 1e9;

/// Checks a joint count against `1..=`[`MAX_DOF`].
///
/// # Errors
/// [`CalibrationError::InvalidConfig`] naming `field`.
pub fn check_dof(field: &'static str, dof: usize) -> Result<(), CalibrationError> {
    if (1..=MAX_DOF).contains(&dof) {
        Ok(())
    } else {
        Err(CalibrationError::InvalidConfig {
            field,
            message: format!("{dof} joints is not in 1..={MAX_DOF}"),
        })
    }
}

/// The largest magnitude accepted in data buffer `field` ("t", "q", "qd", "qdd", "tau").
pub(crate) fn data_limit(field: &str) -> f64 {
    match field {
        "t" => MAX_ABS_T,
        "q" => MAX_ABS_Q,
        "qd" => MAX_ABS_QD,
        "qdd" => MAX_ABS_QDD,
        _ => MAX_ABS_TAU,
    }
}
