//! Deep calibration of joint torque sensors (the paper's Sec. II-C).
#![warn(missing_docs)]

mod bias;

pub use bias::{BiasModel, NoBias};
