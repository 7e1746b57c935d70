//! `tactile_grasp`: the pieces that turn the crates into runs: the controller as a policy of
//! the simulation (or of any arm that speaks [`tg_sim::Policy`]), the demo pipeline (collect →
//! train → evaluate → grasp), the benchmark, recordings, figures and reports. The command line
//! (`src/main.rs`) and the Python module call these.
//!
//! ```no_run
//! use tactile_grasp::pipeline::{GraspSetup, grasp};
//! let setup = GraspSetup::new(tg_sim::ObjectSpec::from_file("data/objects/soda_can_backstop.toml").unwrap());
//! let run = grasp(&setup, tg_calibration::AnyBiasModel::None(tg_calibration::NoBias::new(vec![0.0; 6])), None).unwrap();
//! println!("success: {}", run.report.metrics.success);
//! ```
#![warn(missing_docs)]

pub mod estimate;
pub mod oracle;
pub mod pipeline;
pub mod plots;
pub mod policy;
pub mod progress;
pub mod recording;
pub mod report;

pub use pipeline::PipelineError;
pub use policy::ControllerPolicy;

/// The program version, recorded in every run's metadata.
pub const VERSION: &str = env!("CARGO_PKG_VERSION");
