//! `tg-app`, the application library: the pieces that turn the crates into runs on the one
//! control loop ([`tg_plant::ControlLoop`]: the controller is its policy, the simulation or a
//! replayed log its plant, the trace, the recording and the grader its observers), the
//! run pipeline (collect → train → evaluate → grasp), the benchmark and its grading against the
//! simulation's truth, offline estimation from logs, recordings, reports and, with the feature
//! `plots`, figures. The command line (the root package `tactile-grasp`) and the Python module
//! (`crates/py`) both call these; neither holds logic of its own beyond its interface.
//!
//! ```no_run
//! use tg_app::{grasp::GraspSetup, grasp::grasp};
//! let setup = GraspSetup::new(tg_sim::ObjectSpec::bundled("soda_can_backstop").unwrap());
//! let run = grasp(&setup, tg_calibration::AnyBiasModel::None(tg_calibration::NoBias::new(vec![0.0; 6])), None).unwrap();
//! println!("success: {}", run.report.metrics.success);
//! ```
#![warn(missing_docs, unreachable_pub)]

pub mod bench;
pub mod bench_real;
pub mod calibrate;
pub mod cancel;
pub mod collect;
pub mod demo;
pub mod error;
pub mod estimate;
pub mod evaluate;
pub mod grade;
pub mod grasp;
pub mod live;
pub mod live_grade;
pub mod oracle;
pub mod output;
#[cfg(feature = "plots")]
pub mod plots;
pub mod recording;
pub mod report;
pub mod stats;
pub mod trace;

pub use cancel::Cancel;
pub use error::PipelineError;

/// The program version, recorded in every run's metadata.
pub const VERSION: &str = env!("CARGO_PKG_VERSION");
