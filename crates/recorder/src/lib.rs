//! Records tactile-grasp runs as MCAP files that Foxglove opens and Python reads, and reads
//! them back.
//!
//! - **Writing** ([`Recorder`]): the control thread hands `Copy` payloads
//!   ([`JointStatesSample`], [`JointTorquesSample`], [`WrenchSample`],
//!   [`ControllerStateSample`], [`FramePoses`], [`GraspEvent`], and a live arm's
//!   [`BaseWrenchSample`] and [`LoopTimingSample`]) to a logger thread over a
//!   bounded channel; nothing on the tick path allocates, and no compression runs there. The
//!   logger thread writes JSON messages with `jsonschema` schemas into zstd chunks, closing a
//!   chunk at least every 0.5 s of wall time so that a killed run loses about that much. A full
//!   channel makes the caller wait ([`OnFull::Wait`]): recordings are lossless, with the
//!   queue's memory bounded; dropping is an opt-in real-time mode that the file records
//!   ([`topics::RECORDER_STATS`]).
//! - **Schemas**: Foxglove's well-known `foxglove.JointStates`, `foxglove.FrameTransforms` and
//!   `foxglove.SceneUpdate`, plus the project's `tactile_grasp.Wrench`, `JointTorques`,
//!   `ControllerState`, `GraspEvent` and `LoopTiming` ([`topics`]; `docs/RECORDING.md` documents every field).
//!   Timestamps are simulation time in ns. A metadata record `run_info` holds the run's
//!   parameters, seed, calibration model identity and program version.
//! - **Reading** ([`read_recording`]): every topic as columns (time + one column per field),
//!   the metadata, and files cut short by a crash read up to the damaged chunk
//!   ([`Recording::truncated`]). [`FreeMotionColumns`] turns a free-motion recording into
//!   training data for the calibration. Reading is bounded ([`ReadLimits`],
//!   [`read_recording_limited`]): record lengths are checked against the file before anything
//!   is allocated for them, and JSON decoding has depth, leaf and column limits, so a hostile
//!   file ends in a typed error.
//!
//! Foreign logs (ROS 2 bags with their CDR messages, rosbag2 directories, the ROS 1 hint) are
//! read by `tg-ros`, which extends this reader ([`read::Reader`]).
//!
//! The crate depends on neither the controller nor the simulation: a real arm's logs can be
//! written and read the same way.
//!
//! ```
//! use tg_recorder::*;
//! let path = std::env::temp_dir().join(format!("tg_recorder_lib_{}.mcap", std::process::id()));
//! let mut rec = Recorder::builder(["j1"]).create(&path)?;
//! rec.record_wrench_estimated(&WrenchSample {
//!     t_ns: secs_to_ns(0.5),
//!     wrench_hand: [0.0, 0.0, -2.5, 0.0, 0.0, -0.0625],
//!     sigma_hand: Some([0.1; 6]),
//! })?;
//! rec.record_event(&GraspEvent { t_ns: secs_to_ns(0.5), kind: GraspEventKind::Contact, detail: "".into() })?;
//! rec.finish()?;
//!
//! let run = read_recording(&path)?;
//! let w = run.require(topics::WRENCH_ESTIMATED)?;
//! assert_eq!(w.info.schema_name, "tactile_grasp.Wrench");
//! assert_eq!(w.columns.get("force.z"), Some(&[-2.5][..]));
//! assert_eq!(run.require(topics::EVENTS)?.columns.text("kind").unwrap()[0], "contact");
//! # std::fs::remove_file(&path).ok();
//! # Ok::<(), RecorderError>(())
//! ```
#![warn(missing_docs)]
#![warn(unreachable_pub)]

mod error;
pub mod messages;
pub mod read;
pub mod topics;
pub mod write;

pub use error::RecorderError;
// The payloads of the writer and the recordings of the reader are this crate's concepts; the
// limits and names they use stay in their modules (`messages::MAX_JOINTS`,
// `topics::RECORDER_STATS`, `read::LimitHit`).
pub use messages::{
    secs_to_ns, BaseWrenchSample, ControllerStateSample, Detail, FramePoses, GraspEvent,
    GraspEventKind, JointStatesSample, JointTorquesSample, JointVector, Label, LoopTimingSample,
    Pose, SceneEntity, Shape, WrenchSample,
};
pub use read::{
    read_recording, read_recording_limited, read_recording_with, Clock, Columns, FreeMotionColumns,
    ReadLimits, ReadOptions, Recording, TopicData, TopicInfo, Truncation,
};
pub use write::{OnFull, Recorder, RecorderBuilder, RecorderOptions, RecordingStats, Tick};
