//! The error every workflow of the application returns.

use std::path::PathBuf;

use crate::recording::RecordingError;

/// Everything that can stop a run, each naming what it was working on.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum PipelineError {
    /// A file could not be read or written.
    #[error("{action} {path}: {source}")]
    Io {
        /// What was being done ("create", "write", ...).
        action: &'static str,
        /// The file.
        path: PathBuf,
        /// The operating-system error.
        #[source]
        source: std::io::Error,
    },
    /// Robot model.
    #[error(transparent)]
    Kinematics(#[from] tg_kinematics::KinematicsError),
    /// Data set, training or model file.
    #[error(transparent)]
    Calibration(#[from] tg_calibration::CalibrationError),
    /// Controller parameters.
    #[error(transparent)]
    Controller(#[from] tg_controller::ControllerError),
    /// Simulation, object file.
    #[error(transparent)]
    Sim(#[from] tg_sim::SimError),
    /// Recording.
    #[error(transparent)]
    Recorder(#[from] tg_recorder::RecorderError),
    /// A log handed in: a ROS 2 bag or a recording read as one (topic, joints, bag format).
    #[error(transparent)]
    Ros(#[from] tg_ros::RosError),
    /// A free-motion log of another tool (the real arms' logs: `tg_logs`).
    #[error(transparent)]
    Log(#[from] tg_logs::LogError),
    /// The run was cancelled ([`Cancel`](crate::Cancel)) before it ended.
    #[error("interrupted: the run was cancelled before it ended")]
    Cancelled,
    /// A figure could not be drawn (feature `plots`).
    #[cfg(feature = "plots")]
    #[error(transparent)]
    Plot(#[from] crate::plots::PlotError),
    /// An argument combination that cannot work.
    #[error("{0}")]
    Invalid(String),
}

impl From<RecordingError> for PipelineError {
    fn from(e: RecordingError) -> Self {
        match e {
            RecordingError::Recorder(e) => PipelineError::Recorder(e),
            RecordingError::Kinematics(e) => PipelineError::Kinematics(e),
        }
    }
}
