//! Writing recordings: payloads in on the control thread, MCAP out on a logger thread.
//!
//! [`Recorder`] is the control thread's side (length checks, the bounded channel, drop counts);
//! the logger thread (`logger`) owns the MCAP writer, serialises the JSON messages (`encode`)
//! and closes chunks on time; [`RecorderBuilder`] configures a recording and
//! [`RecorderOptions`] tunes its queue and flushing.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::thread::JoinHandle;
use std::time::Duration;

use crossbeam_channel::{SendTimeoutError, Sender, TrySendError};
use mcap::records::Metadata;

use crate::error::RecorderError;
use crate::messages::{
    check_same_len, BaseWrenchSample, ControllerStateSample, FramePoses, GraspEvent,
    JointStatesSample, JointTorquesSample, LoopTimingSample, WrenchSample,
};
use crate::topics::{self, RECORDER_STATS};

mod builder;
mod encode;
mod logger;
mod options;
mod stats;

pub use builder::RecorderBuilder;
pub use options::{OnFull, RecorderOptions};
pub use stats::RecordingStats;

use logger::{Logger, Topic};
use stats::Counters;

/// Records a run into an MCAP file (zstd chunks, JSON messages with `jsonschema` schemas).
///
/// The control thread calls the `record_*` methods with `Copy` payloads; they check lengths,
/// and hand the payload to a logger thread over a bounded, preallocated channel, without
/// allocating. When the logger falls behind and the channel is full, the call waits for room
/// (back-pressure, [`OnFull::Wait`]): the file is lossless and the queue's memory is bounded
/// by [`queue_bytes`](Self::queue_bytes); only the opt-in [`OnFull::Drop`] drops (and counts).
/// The logger thread serialises JSON, owns the `mcap::Writer` (single-threaded zstd) and
/// closes the open chunk every 0.5 s of wall time and every 1 s of simulation time, so a
/// `kill -9` loses about the last half second. [`finish`](Self::finish) (or `Drop`) drains
/// the channel and writes the summary and footer.
///
/// ```
/// use tg_recorder::{read_recording, JointStatesSample, Recorder};
/// let path = std::env::temp_dir().join(format!("tg_recorder_doc_{}.mcap", std::process::id()));
/// let mut rec = Recorder::builder(["j1", "j2"])
///     .run_info("seed", "7")
///     .create(&path)?;
/// for k in 0..100u64 {
///     let t = k * 1_000_000; // 1 kHz, simulation time in ns
///     let q = [0.001 * k as f64, 0.5];
///     rec.record_joint_states(&JointStatesSample::new(t, &q, &[0.0, 0.0], &[0.1, 0.2])?)?;
/// }
/// let stats = rec.finish()?;
/// assert_eq!(stats.topic_counts["/joint_states"], 100);
///
/// let run = read_recording(&path)?;
/// assert!(run.truncated.is_none());
/// assert_eq!(run.metadata["run_info"]["seed"], "7");
/// let js = run.topic("/joint_states").unwrap();
/// assert_eq!(js.info.schema_name, "foxglove.JointStates");
/// assert_eq!(js.columns.get("joints[0].position").unwrap()[99], 0.099);
/// # std::fs::remove_file(&path).ok();
/// # Ok::<(), tg_recorder::RecorderError>(())
/// ```
#[derive(Debug)]
pub struct Recorder {
    path: PathBuf,
    n_joints: usize,
    n_frames: usize,
    tf_period_ns: u64,
    next_tf_ns: u64,
    max_block: Duration,
    on_full: OnFull,
    /// 0 when writing inline.
    channel_capacity: usize,
    backend: Backend,
    counters: Counters,
}

#[derive(Debug)]
enum Backend {
    Thread {
        tx: Option<Sender<Payload>>,
        handle: Option<JoinHandle<Result<RecordingStats, RecorderError>>>,
    },
    Inline(Option<Box<Logger>>),
}

/// What travels over the channel. Large variants are fine: the channel's slots are
/// preallocated (capacity x about 1 kB), and a copy of a kilobyte costs nanoseconds, while
/// boxing `/tf` would allocate on the tick path.
#[derive(Debug)]
#[allow(clippy::large_enum_variant)]
enum Payload {
    JointStates(JointStatesSample),
    Torques(JointTorquesSample),
    WrenchEstimated(WrenchSample),
    WrenchTrue(WrenchSample),
    Controller(ControllerStateSample),
    Frames(FramePoses),
    Event(GraspEvent),
    WrenchFiltered(WrenchSample),
    WrenchDriver(BaseWrenchSample),
    LoopTiming(LoopTimingSample),
    Metadata(Box<Metadata>),
    Flush,
}

impl Payload {
    /// The index in [`topics::TOPICS`] of the topic this payload is written to, if any.
    fn topic_index(&self) -> Option<usize> {
        let t = match self {
            Payload::JointStates(_) => Topic::JointStates,
            Payload::Torques(_) => Topic::JointTorques,
            Payload::WrenchEstimated(_) => Topic::WrenchEstimated,
            Payload::WrenchTrue(_) => Topic::WrenchTrue,
            Payload::Controller(_) => Topic::Controller,
            Payload::Frames(_) => Topic::Tf,
            Payload::Event(_) => Topic::Events,
            Payload::WrenchFiltered(_) => Topic::WrenchFiltered,
            Payload::WrenchDriver(_) => Topic::WrenchDriver,
            Payload::LoopTiming(_) => Topic::LoopTiming,
            Payload::Metadata(_) | Payload::Flush => return None,
        };
        Some(t as usize)
    }
}

impl Recorder {
    /// Runs a recording whose file `logger` has opened: on its own thread, or inline when
    /// the options say so.
    fn start(
        path: PathBuf,
        logger: Logger,
        n_joints: usize,
        n_frames: usize,
        options: &RecorderOptions,
    ) -> Result<Recorder, RecorderError> {
        let backend = if options.threaded {
            let (tx, rx) = crossbeam_channel::bounded(options.channel_capacity);
            let handle = std::thread::Builder::new()
                .name("tg-recorder".into())
                .spawn(move || logger.run(rx))
                .map_err(|source| RecorderError::Io {
                    action: "start the logger thread for",
                    path: path.clone(),
                    source,
                })?;
            Backend::Thread {
                tx: Some(tx),
                handle: Some(handle),
            }
        } else {
            Backend::Inline(Some(Box::new(logger)))
        };
        Ok(Recorder {
            path,
            n_joints,
            n_frames,
            tf_period_ns: options.tf_period_ns,
            next_tf_ns: 0,
            max_block: options.max_block,
            on_full: options.on_full,
            channel_capacity: if options.threaded {
                options.channel_capacity
            } else {
                0
            },
            backend,
            counters: Counters::default(),
        })
    }

    /// The file being written.
    pub fn path(&self) -> &Path {
        &self.path
    }

    /// Messages waiting in the channel for the logger thread (0 when writing inline).
    pub fn queued(&self) -> usize {
        match &self.backend {
            Backend::Thread { tx: Some(tx), .. } => tx.len(),
            _ => 0,
        }
    }

    /// Messages dropped so far because the channel stayed full (only with [`OnFull::Drop`]).
    pub fn dropped(&self) -> u64 {
        self.counters.dropped
    }

    /// Upper bound of the memory the channel to the logger thread holds, in bytes: capacity x
    /// slot size, preallocated, whatever the length of the run (0 when writing inline). The
    /// logger's own buffers (the open chunk, about [`RecorderOptions::chunk_size`]) come on top.
    pub fn queue_bytes(&self) -> usize {
        self.channel_capacity * std::mem::size_of::<Payload>()
    }

    /// Records `/joint_states`.
    ///
    /// # Errors
    /// [`RecorderError::WrongLength`] when a vector's length is not the number of joints;
    /// [`RecorderError::LoggerStopped`] after a write failure.
    pub fn record_joint_states(&mut self, m: &JointStatesSample) -> Result<(), RecorderError> {
        check_same_len(
            topics::JOINT_STATES,
            self.n_joints,
            &[
                ("position", m.position.len()),
                ("velocity", m.velocity.len()),
                ("effort", m.effort.len()),
            ],
        )?;
        self.send(Payload::JointStates(*m), topics::JOINT_STATES)
    }

    /// Records `/joint_torques`.
    ///
    /// # Errors
    /// As [`record_joint_states`](Self::record_joint_states).
    pub fn record_joint_torques(&mut self, m: &JointTorquesSample) -> Result<(), RecorderError> {
        check_same_len(
            topics::JOINT_TORQUES,
            self.n_joints,
            &[
                ("measured", m.measured.len()),
                ("bias", m.bias.len()),
                ("interaction", m.interaction.len()),
                ("true_transmitted", m.true_transmitted.len()),
                ("true_external", m.true_external.len()),
            ],
        )?;
        self.send(Payload::Torques(*m), topics::JOINT_TORQUES)
    }

    /// Records the estimated hand wrench (`/wrench/estimated`).
    ///
    /// # Errors
    /// [`RecorderError::LoggerStopped`] after a write failure.
    pub fn record_wrench_estimated(&mut self, m: &WrenchSample) -> Result<(), RecorderError> {
        self.send(Payload::WrenchEstimated(*m), topics::WRENCH_ESTIMATED)
    }

    /// Records the true hand contact wrench (`/wrench/true`); any `sigma_hand` is ignored.
    ///
    /// # Errors
    /// [`RecorderError::LoggerStopped`] after a write failure.
    pub fn record_wrench_true(&mut self, m: &WrenchSample) -> Result<(), RecorderError> {
        let mut m = *m;
        m.sigma_hand = None;
        self.send(Payload::WrenchTrue(m), topics::WRENCH_TRUE)
    }

    /// Records the estimated hand wrench before the threshold filter (`/wrench/filtered`).
    ///
    /// # Errors
    /// [`RecorderError::LoggerStopped`] after a write failure.
    pub fn record_wrench_filtered(&mut self, m: &WrenchSample) -> Result<(), RecorderError> {
        self.send(Payload::WrenchFiltered(*m), topics::WRENCH_FILTERED)
    }

    /// Records a live arm driver's own tool wrench, base frame (`/wrench/driver`).
    ///
    /// # Errors
    /// [`RecorderError::LoggerStopped`] after a write failure.
    pub fn record_wrench_driver(&mut self, m: &BaseWrenchSample) -> Result<(), RecorderError> {
        self.send(Payload::WrenchDriver(*m), topics::WRENCH_DRIVER)
    }

    /// Records a live loop's tick timing (`/loop/timing`).
    ///
    /// # Errors
    /// [`RecorderError::LoggerStopped`] after a write failure.
    pub fn record_loop_timing(&mut self, m: &LoopTimingSample) -> Result<(), RecorderError> {
        self.send(Payload::LoopTiming(*m), topics::LOOP_TIMING)
    }

    /// Records `/controller`.
    ///
    /// # Errors
    /// [`RecorderError::WrongLength`] when the joint velocity command's length is not the number
    /// of joints; [`RecorderError::LoggerStopped`] after a write failure.
    pub fn record_controller(&mut self, m: &ControllerStateSample) -> Result<(), RecorderError> {
        check_same_len(
            topics::CONTROLLER,
            self.n_joints,
            &[("joint_velocity_command", m.joint_velocity_command.len())],
        )?;
        self.send(Payload::Controller(*m), topics::CONTROLLER)
    }

    /// Records `/tf`, at most once per [`tf_period_ns`](RecorderOptions::tf_period_ns) of
    /// simulation time (calls in between return `Ok` without recording).
    ///
    /// # Errors
    /// [`RecorderError::WrongLength`] when the number of poses is not the number of configured
    /// frames; [`RecorderError::LoggerStopped`] after a write failure.
    pub fn record_frames(&mut self, m: &FramePoses) -> Result<(), RecorderError> {
        check_same_len(topics::TF, self.n_frames, &[("transforms", m.len())])?;
        if m.t_ns < self.next_tf_ns {
            return Ok(());
        }
        self.next_tf_ns = m.t_ns.saturating_add(self.tf_period_ns);
        self.send(Payload::Frames(*m), topics::TF)
    }

    /// Records a grasp event (`/events`).
    ///
    /// # Errors
    /// [`RecorderError::LoggerStopped`] after a write failure.
    pub fn record_event(&mut self, m: &GraspEvent) -> Result<(), RecorderError> {
        self.send(Payload::Event(*m), topics::EVENTS)
    }

    /// Records everything of one control tick; `None` skips a topic (e.g. no ground truth on a
    /// real arm). This is what the benchmark `record_tick` measures.
    ///
    /// # Errors
    /// As the individual `record_*` methods; the first error stops the call.
    pub fn record_tick(&mut self, tick: &Tick<'_>) -> Result<(), RecorderError> {
        self.record_joint_states(tick.joint_states)?;
        if let Some(m) = tick.joint_torques {
            self.record_joint_torques(m)?;
        }
        if let Some(m) = tick.wrench_estimated {
            self.record_wrench_estimated(m)?;
        }
        if let Some(m) = tick.wrench_true {
            self.record_wrench_true(m)?;
        }
        if let Some(m) = tick.controller {
            self.record_controller(m)?;
        }
        if let Some(m) = tick.frames {
            self.record_frames(m)?;
        }
        Ok(())
    }

    /// Writes another metadata record (e.g. the run's results at the end). Allocates; not for
    /// the tick path.
    ///
    /// # Errors
    /// [`RecorderError::LoggerStopped`] after a write failure.
    pub fn add_metadata(
        &mut self,
        name: impl Into<String>,
        entries: BTreeMap<String, String>,
    ) -> Result<(), RecorderError> {
        let m = Metadata {
            name: name.into(),
            metadata: entries,
        };
        self.send(Payload::Metadata(Box::new(m)), "(metadata)")
    }

    /// Asks the logger to close the open chunk now (it does so by itself at the flush
    /// intervals).
    ///
    /// # Errors
    /// [`RecorderError::LoggerStopped`] after a write failure.
    pub fn flush(&mut self) -> Result<(), RecorderError> {
        self.send(Payload::Flush, "(flush)")
    }

    /// Drains the channel, writes the summary and footer, and reports what the file holds.
    ///
    /// # Errors
    /// The logger thread's write error, if it had one.
    pub fn finish(mut self) -> Result<RecordingStats, RecorderError> {
        self.finish_inner()
    }

    fn finish_inner(&mut self) -> Result<RecordingStats, RecorderError> {
        // The counts go into the file itself, so that a lossy recording says so to any reader.
        // Sent as an ordinary (waiting) message, behind everything already queued.
        if !self.is_finished() {
            let payload = Payload::Metadata(Box::new(self.stats_metadata()));
            let sent = match &mut self.backend {
                Backend::Thread { tx: Some(tx), .. } => tx.send(payload).is_ok(),
                Backend::Inline(Some(logger)) => logger.handle(payload).is_ok(),
                _ => false,
            };
            // On failure the logger has stopped; its own error is reported below.
            let _ = sent;
        }
        let result = match &mut self.backend {
            Backend::Thread { tx, handle } => {
                // Dropping the sender lets the logger drain what is queued and then stop.
                drop(tx.take());
                match handle.take() {
                    Some(h) => h.join().unwrap_or_else(|_| {
                        Err(RecorderError::LoggerStopped {
                            path: self.path.clone(),
                        })
                    }),
                    None => Err(RecorderError::LoggerStopped {
                        path: self.path.clone(),
                    }),
                }
            }
            Backend::Inline(logger) => match logger.take() {
                Some(l) => l.finish(),
                None => Err(RecorderError::LoggerStopped {
                    path: self.path.clone(),
                }),
            },
        };
        result.map(|mut stats| {
            stats.dropped = self.counters.dropped;
            stats.dropped_by_topic = self.dropped_by_topic().collect();
            stats.blocked = self.counters.blocked;
            stats
        })
    }

    fn is_finished(&self) -> bool {
        match &self.backend {
            Backend::Thread { tx, .. } => tx.is_none(),
            Backend::Inline(logger) => logger.is_none(),
        }
    }

    fn dropped_by_topic(&self) -> impl Iterator<Item = (String, u64)> + '_ {
        topics::TOPICS
            .iter()
            .zip(self.counters.dropped_by_topic)
            .filter(|(_, n)| *n > 0)
            .map(|((t, _), n)| ((*t).to_string(), n))
    }

    fn stats_metadata(&self) -> Metadata {
        let mut m = BTreeMap::new();
        let policy = match self.on_full {
            OnFull::Wait => "wait".to_string(),
            OnFull::Drop => format!("drop after {} us", self.max_block.as_micros()),
        };
        m.insert("on_full".to_string(), policy);
        m.insert("dropped".to_string(), self.counters.dropped.to_string());
        for (topic, n) in self.dropped_by_topic() {
            m.insert(format!("dropped.{topic}"), n.to_string());
        }
        m.insert("blocked".to_string(), self.counters.blocked.to_string());
        m.insert(
            "channel_capacity".to_string(),
            self.channel_capacity.to_string(),
        );
        Metadata {
            name: RECORDER_STATS.into(),
            metadata: m,
        }
    }

    fn send(&mut self, payload: Payload, topic: &'static str) -> Result<(), RecorderError> {
        match &mut self.backend {
            Backend::Thread { tx: Some(tx), .. } => match tx.try_send(payload) {
                Ok(()) => Ok(()),
                Err(TrySendError::Full(payload)) => {
                    self.counters.blocked += 1;
                    // Metadata and flushes are not on the tick path: they always wait.
                    let lossy = self.on_full == OnFull::Drop && payload.topic_index().is_some();
                    if lossy {
                        match tx.send_timeout(payload, self.max_block) {
                            Ok(()) => Ok(()),
                            Err(SendTimeoutError::Timeout(p)) => {
                                self.counters.dropped += 1;
                                if let Some(i) = p.topic_index() {
                                    self.counters.dropped_by_topic[i] += 1;
                                }
                                Ok(())
                            }
                            Err(SendTimeoutError::Disconnected(_)) => Err(self.stopped()),
                        }
                    } else {
                        // Back-pressure: the simulation waits for the file, never the reverse.
                        tx.send(payload).map_err(|_| self.stopped())
                    }
                }
                Err(TrySendError::Disconnected(_)) => Err(self.stopped()),
            },
            Backend::Inline(Some(logger)) => logger
                .handle(payload)
                .and_then(|()| logger.flush_if_due())
                .map_err(|e| match e {
                    RecorderError::Write { path, source, .. } => RecorderError::Write {
                        path,
                        topic: Some(topic),
                        source,
                    },
                    other => other,
                }),
            _ => Err(self.stopped()),
        }
    }

    fn stopped(&self) -> RecorderError {
        RecorderError::LoggerStopped {
            path: self.path.clone(),
        }
    }
}

impl Drop for Recorder {
    /// Finishes the file (errors are lost: call [`Recorder::finish`] to see them). This also
    /// runs while a panic unwinds, so a panicking control loop still leaves a complete file.
    fn drop(&mut self) {
        let _ = self.finish_inner();
    }
}

/// All topics of one control tick, for [`Recorder::record_tick`].
#[derive(Debug, Clone, Copy)]
pub struct Tick<'a> {
    /// `/joint_states`.
    pub joint_states: &'a JointStatesSample,
    /// `/joint_torques`.
    pub joint_torques: Option<&'a JointTorquesSample>,
    /// `/wrench/estimated`.
    pub wrench_estimated: Option<&'a WrenchSample>,
    /// `/wrench/true`.
    pub wrench_true: Option<&'a WrenchSample>,
    /// `/controller`.
    pub controller: Option<&'a ControllerStateSample>,
    /// `/tf` (decimated to [`RecorderOptions::tf_period_ns`]).
    pub frames: Option<&'a FramePoses>,
}
