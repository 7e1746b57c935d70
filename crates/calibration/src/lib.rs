//! Deep calibration of joint torque sensors (the paper's Sec. II-C): models of the motion bias
//! tau_bias(q, qd), so that the interaction torque is tau_int = tau_s - tau_bias.
//!
//! - [`BiasModel`] is the per-tick interface the controller calls; [`AnyBiasModel`] is the
//!   enum of every kind ([`NoBias`], [`ModelBasedBias`], [`PaperMlpBias`],
//!   [`FullStateMlpBias`], [`ResidualMlpBias`]) that is trained, saved, loaded and passed
//!   around. The residual kind adds a per-input sigma ([`BiasModel::predict_with_std`]) that
//!   grows away from the training data. Models are immutable in use: a prediction takes
//!   `&self` and writes only into a caller-owned [`BiasWorkspace`] ([`BiasModel::workspace`]),
//!   so one model serves several threads, each with its own workspace; a workspace of another
//!   [`WorkspaceShape`] is refused.
//! - [`train`] fits any kind to a [`FreeMotionDataset`] with a [`TrainConfig`] (the paper's
//!   50 epochs of batch 20 by default) and reports each epoch to a callback; [`evaluate`]
//!   measures the residual in joint space and as a hand wrench, and how often the predicted
//!   sigma covers it. [`TimeBlockHoldout`] holds out time blocks that no seed moves (what
//!   `tactile-grasp train` validates on); [`FreeMotionDataset::split_far`] holds out the
//!   configurations farthest from the rest, to measure extrapolation.
//! - [`Mlp`] and [`Trainer`] are the pure-Rust network and its mini-batch Adam/SGD trainer,
//!   allocation-free per step and bit-for-bit reproducible for a seed.
//! - Model files are safetensors with PyTorch `nn.Sequential` `state_dict` names; see
//!   `FORMAT.md` in this crate.
//!
//! ```
//! use std::ops::ControlFlow;
//! use tg_calibration::{evaluate, train, AnyBiasModel, BiasKind, BiasModel, FreeMotionDataset, TrainConfig};
//! use tg_kinematics::Robot;
//!
//! // Free motion of a Mico whose sensors read 1.1 x gravity plus 0.3 N m of Coulomb friction.
//! let robot = Robot::mico();
//! let mut ws = robot.workspace();
//! let (mut t, mut q, mut qd, mut tau) = (vec![], vec![], vec![], vec![]);
//! for k in 0..600 {
//!     let s = k as f64 * 0.01;
//!     let qk: Vec<f64> = (0..6).map(|j| 3.0 + 0.8 * (0.7 * s + j as f64).sin()).collect();
//!     let qdk: Vec<f64> = (0..6).map(|j| 0.56 * (0.7 * s + j as f64).cos()).collect();
//!     let mut g = [0.0; 6];
//!     robot.gravity_torques(&qk, &mut ws, &mut g).unwrap();
//!     t.push(s);
//!     tau.extend((0..6).map(|j| 1.1 * g[j] + 0.3 * qdk[j].signum()));
//!     q.extend(qk);
//!     qd.extend(qdk);
//! }
//! let data = FreeMotionDataset::from_columns(6, t, q, qd, tau).unwrap();
//! let (train_set, val_set) = data.split(0.25, 50, 1).unwrap();
//! // These made-up torques carry no inertial part, so there is none to take out.
//! let cfg = TrainConfig { remove_inertia: false, ..TrainConfig::default() };
//! let (model, _) = train(BiasKind::ModelBased, &train_set, &val_set, &cfg,
//!                            Some(&robot), &mut |_| ControlFlow::Continue(())).unwrap();
//! let eval = evaluate(&model, &val_set, Some(&robot)).unwrap();
//! assert!(eval.residual_rmse.iter().all(|r| *r < 0.05));
//! let bytes = model.to_bytes().unwrap();
//! let again = AnyBiasModel::from_bytes(&bytes).unwrap();
//! // The model is immutable data; the caller owns the workspace a prediction runs in.
//! let mut ws = again.workspace();
//! let mut tau_bias = [0.0; 6];
//! again.predict(val_set.q_row(0), val_set.qd_row(0), &mut ws, &mut tau_bias);
//! ```
#![warn(missing_docs, unreachable_pub)]

mod accel;
mod bias;
mod dataset;
mod direction;
mod error;
mod eval;
mod holdout;
mod kernels;
pub mod limits;
mod mlp;
mod models;
mod optim;
mod persist;
pub mod plausibility;
pub mod rng;
mod robot_source;
mod train;

pub use accel::{estimate_qdd, with_qdd_or_estimated, DEFAULT_QDD_HALF_WINDOW_S};
pub use bias::{BiasModel, BiasWorkspace, NoBias, WorkspaceShape};
pub use dataset::{ChannelStats, CsvWarning, DatasetSummary, FreeMotionDataset};
pub use direction::Direction;
pub use error::CalibrationError;
pub use eval::{evaluate, Evaluation, WrenchError};
pub use holdout::{
    HoldoutPlacement, TimeBlockHoldout, DEFAULT_BLOCK_S, DEFAULT_VALIDATION_FRACTION,
};
pub use kernels::{avx2_available, Simd};
pub use mlp::{Mlp, Normalization, NormalizedMlp};
pub use models::{
    AnyBiasModel, BiasKind, FullStateMlpBias, IdentifiedBias, ModelBasedBias, MotionResidualBias,
    PaperMlpBias, PhysicalParams, ResidualMlpBias, Support, MOTION_FEATURES_PER_JOINT,
};
pub use optim::{Optimizer, Trainer};
pub use persist::TensorDtype;
pub use robot_source::{same_robot, RobotSource};
pub use train::{
    train, EpochReport, TrainConfig, TrainReport, IDENTIFICATION_RIDGE, SUPPORT_WIDTH,
};

/// The model file's identity in its metadata (`FORMAT.md`).
pub mod format {
    pub use crate::persist::{FORMAT_NAME, FORMAT_VERSION};
}
