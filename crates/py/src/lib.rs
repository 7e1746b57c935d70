//! Python bindings of tactile-grasp: the private native module `tactile_grasp._native`.
//!
//! The public package is `crates/py/python/tactile_grasp/`, which re-exports these classes
//! (pydantic-core and polars work the same way). Every binding body runs inside
//! `errors::guard`, so a Rust panic surfaces as `tactile_grasp.PanicError`, and every Rust
//! error type is mapped to the package's exceptions by one function in `errors`.
//!
//! Arrays cross the boundary as float64 numpy arrays, validated in `arrays` with messages
//! that name the argument.
#![warn(missing_docs, unreachable_pub)]

mod arm;
mod arrays;
mod batch;
mod bench;
mod bias;
mod callback;
mod controller;
mod dicts;
mod driven;
mod errors;
mod interrupt;
mod live;
mod live_estimator;
mod logs;
mod pickle;
mod pyjson;
mod recording;
mod scene;
mod sim;
mod workflows;

pub use arm::Arm;
pub use batch::SimBatch;
pub use bias::BiasModel;
pub use controller::{ControllerParams, ParamsSection, TactileController};
pub use live::LiveLoop;
pub use live_estimator::LiveEstimator;
pub use sim::Sim;

use pyo3::prelude::*;

/// Raises `PanicError` by panicking inside Rust: proves that panics never escape as
/// `pyo3_runtime.PanicException`. For the package's own tests.
#[pyfunction]
fn _debug_panic(message: &str) -> PyResult<()> {
    errors::guard(|| panic!("{message}"))
}

/// The native extension module. Users import `tactile_grasp`, not this.
#[pymodule]
#[pyo3(name = "_native")]
pub mod native {
    #[pymodule_export]
    use super::bench::{_bench_episode, _bench_set};
    #[pymodule_export]
    use super::live::grade_live;
    #[pymodule_export]
    use super::logs::{evaluate, read_log};
    #[pymodule_export]
    use super::recording::{estimate, read_joint_states, read_recording, recording_info};
    #[pymodule_export]
    use super::workflows::{run_bench, run_demo};
    #[pymodule_export]
    use super::{
        _debug_panic, Arm, BiasModel, ControllerParams, LiveEstimator, LiveLoop, ParamsSection,
        Sim, SimBatch, TactileController,
    };

    use pyo3::prelude::*;

    #[pymodule_init]
    fn init(m: &Bound<'_, PyModule>) -> PyResult<()> {
        m.add("__version__", env!("CARGO_PKG_VERSION"))
    }
}
