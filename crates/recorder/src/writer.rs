//! The recorder: payloads in on the control thread, MCAP out on a logger thread.

use std::collections::{BTreeMap, HashSet};
use std::fs::File;
use std::io::{BufWriter, Write};
use std::path::{Path, PathBuf};
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

use crossbeam_channel::{Receiver, SendTimeoutError, Sender, TryRecvError, TrySendError};
use mcap::records::{MessageHeader, Metadata};
use mcap::{Compression, WriteOptions};

use crate::encode;
use crate::error::RecorderError;
use crate::messages::{
    check_same_len, ControllerStateSample, FramePoses, GraspEvent, JointStatesSample,
    JointTorquesSample, SceneEntity, WrenchSample, MAX_FRAMES, MAX_JOINTS,
};
use crate::topics::{self, SCHEMAS};

/// Tuning of a [`Recorder`]. The defaults suit a 1 kHz loop.
#[derive(Debug, Clone, PartialEq)]
pub struct RecorderOptions {
    /// Capacity of the channel to the logger thread, in messages (default 4096, about 0.7 s of
    /// a 1 kHz run with all topics). Preallocated: about 1 kB per slot, so this is the bound of
    /// the writer's queue memory ([`Recorder::queue_bytes`]).
    pub channel_capacity: usize,
    /// What a `record_*` call does when the channel is full (default [`OnFull::Wait`]: it waits
    /// for room, however long that takes, so no message is ever lost).
    pub on_full: OnFull,
    /// With [`OnFull::Drop`] only: how long a `record_*` call waits for room before it drops
    /// the message and counts it (default 20 ms). Ignored with [`OnFull::Wait`].
    pub max_block: Duration,
    /// Close the open chunk at least this often in wall time (default 0.5 s), so that a kill
    /// loses at most this much of what the logger has received.
    pub flush_interval_wall: Duration,
    /// Close the open chunk at least every this much simulation time (default 1 s), which
    /// bounds the loss when the simulation runs faster than real time.
    pub flush_interval_sim_ns: u64,
    /// Target uncompressed chunk size in bytes (default 1 MiB).
    pub chunk_size: u64,
    /// Minimum simulation time between two `/tf` messages (default 10 ms = 100 Hz): the 3D
    /// view needs no more, and transforms are the largest topic. 0 records every call.
    pub tf_period_ns: u64,
    /// Simulation time between re-publications of `/scene` (default 2 s), so that seeking in
    /// Foxglove shows the table and the object.
    pub scene_period_ns: u64,
    /// Write on a logger thread (default). `false` serialises and writes inside each
    /// `record_*` call instead: deterministic, but every chunk close then stalls the caller
    /// for milliseconds. Meant for tests, tools and the benchmark's comparison.
    pub threaded: bool,
}

impl Default for RecorderOptions {
    fn default() -> Self {
        Self {
            channel_capacity: 4096,
            on_full: OnFull::Wait,
            max_block: Duration::from_millis(20),
            flush_interval_wall: Duration::from_millis(500),
            flush_interval_sim_ns: 1_000_000_000,
            chunk_size: 1024 * 1024,
            tf_period_ns: 10_000_000,
            scene_period_ns: 2_000_000_000,
            threaded: true,
        }
    }
}

/// What a `record_*` call does when the logger thread has fallen behind and the channel is full.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum OnFull {
    /// Wait for room (back-pressure): the caller, i.e. the simulation, slows down to the
    /// logger's pace and the file holds every message. Memory stays bounded by the channel
    /// capacity; time is not bounded. The default.
    #[default]
    Wait,
    /// Real-time mode, opt-in: wait at most [`RecorderOptions::max_block`], then drop the
    /// message. Drops are counted per topic in [`RecordingStats::dropped`] and
    /// [`RecordingStats::dropped_by_topic`], and written to the file's `recorder_stats` metadata
    /// record, so a lossy file says so.
    Drop,
}

/// Configures and creates a [`Recorder`]; see [`Recorder::builder`].
#[derive(Debug, Clone)]
#[must_use = "a builder does nothing until create() is called"]
pub struct RecorderBuilder {
    joint_names: Vec<String>,
    hand_frame: String,
    frames: Vec<(String, String)>,
    scene: Vec<SceneEntity>,
    run_info: BTreeMap<String, String>,
    options: RecorderOptions,
}

impl RecorderBuilder {
    /// The hand frame that wrenches and twists are expressed in (default
    /// `m1n6s200_end_effector`, the Mico's tool frame).
    pub fn hand_frame(mut self, name: impl Into<String>) -> Self {
        self.hand_frame = name.into();
        self
    }

    /// Adds a frame to `/tf`: [`FramePoses`] then carries the pose of `child` relative to
    /// `parent`, in the order the frames were added.
    pub fn frame(mut self, parent: impl Into<String>, child: impl Into<String>) -> Self {
        self.frames.push((parent.into(), child.into()));
        self
    }

    /// Adds a scene entity (the table, the object) to `/scene`.
    pub fn scene_entity(mut self, entity: SceneEntity) -> Self {
        self.scene.push(entity);
        self
    }

    /// Adds a key to the `run_info` metadata record. Recommended keys: `program_version`,
    /// `seed`, `calibration_model`, and `param.<name>` for each parameter. `time_base` says
    /// what the timestamps count (default `simulation time, ns`; `wall clock (UNIX), ns` for
    /// the timestamps of a real arm's log), which [`Recording::clock`](crate::Recording::clock)
    /// reads.
    pub fn run_info(mut self, key: impl Into<String>, value: impl Into<String>) -> Self {
        self.run_info.insert(key.into(), value.into());
        self
    }

    /// Replaces the options.
    pub fn options(mut self, options: RecorderOptions) -> Self {
        self.options = options;
        self
    }

    /// Creates the file, writes the schemas, channels and `run_info`, and starts the logger
    /// thread.
    ///
    /// # Errors
    /// [`RecorderError::Config`] for an empty or too long joint list, too many frames, duplicate
    /// names or a zero channel capacity; [`RecorderError::Io`] when the file cannot be created;
    /// [`RecorderError::Write`] when the header cannot be written.
    pub fn create(self, path: impl AsRef<Path>) -> Result<Recorder, RecorderError> {
        let path = path.as_ref().to_path_buf();
        self.validate()?;
        let file = File::create(&path).map_err(|source| RecorderError::Io {
            action: "create",
            path: path.clone(),
            source,
        })?;
        let mut run_info = self.run_info;
        run_info
            .entry("recorder_version".into())
            .or_insert_with(|| env!("CARGO_PKG_VERSION").into());
        // A caller replaying a real arm's log sets "wall clock (UNIX), ns" with run_info().
        run_info
            .entry("time_base".into())
            .or_insert_with(|| "simulation time, ns".into());
        run_info.insert("joint_names".into(), self.joint_names.join(","));
        let logger = Logger::new(
            path.clone(),
            file,
            self.joint_names.clone(),
            self.hand_frame,
            self.frames.clone(),
            self.scene,
            run_info,
            &self.options,
        )?;
        let backend = if self.options.threaded {
            let (tx, rx) = crossbeam_channel::bounded(self.options.channel_capacity);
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
            n_joints: self.joint_names.len(),
            n_frames: self.frames.len(),
            tf_period_ns: self.options.tf_period_ns,
            next_tf_ns: 0,
            max_block: self.options.max_block,
            on_full: self.options.on_full,
            channel_capacity: if self.options.threaded {
                self.options.channel_capacity
            } else {
                0
            },
            backend,
            counters: Counters::default(),
        })
    }

    fn validate(&self) -> Result<(), RecorderError> {
        let config = |message: String| Err(RecorderError::Config { message });
        if self.joint_names.is_empty() || self.joint_names.len() > MAX_JOINTS {
            return config(format!(
                "{} joint names given, need 1 to {MAX_JOINTS}",
                self.joint_names.len()
            ));
        }
        if self.frames.len() > MAX_FRAMES {
            return config(format!(
                "{} frames given, at most {MAX_FRAMES} fit in one /tf message",
                self.frames.len()
            ));
        }
        if self.options.channel_capacity == 0 {
            return config("channel_capacity must be at least 1".into());
        }
        let mut seen = HashSet::new();
        if let Some(dup) = self.joint_names.iter().find(|n| !seen.insert(n.as_str())) {
            return config(format!("joint name '{dup}' given twice"));
        }
        let mut seen = HashSet::new();
        if let Some((_, dup)) = self.frames.iter().find(|(_, c)| !seen.insert(c.as_str())) {
            return config(format!("frame '{dup}' given twice as a child"));
        }
        let mut seen = HashSet::new();
        if let Some(dup) = self.scene.iter().find(|e| !seen.insert(e.id.as_str())) {
            return config(format!("scene entity id '{}' given twice", dup.id));
        }
        Ok(())
    }
}

/// What a finished recording holds, from [`Recorder::finish`].
#[derive(Debug, Clone, PartialEq, Default)]
pub struct RecordingStats {
    /// The file.
    pub path: PathBuf,
    /// Messages written, all topics.
    pub messages: u64,
    /// Messages written per topic.
    pub topic_counts: BTreeMap<String, u64>,
    /// Chunks in the file.
    pub chunks: usize,
    /// Explicit chunk closes by the durability timer (wall or simulation time).
    pub flushes: u64,
    /// File size in bytes.
    pub bytes: u64,
    /// Earliest and latest message time (ns), if any message was written.
    pub time_range_ns: Option<(u64, u64)>,
    /// Messages dropped because the channel stayed full for
    /// [`max_block`](RecorderOptions::max_block); always 0 with the default [`OnFull::Wait`].
    pub dropped: u64,
    /// Dropped messages per topic (only topics with drops appear).
    pub dropped_by_topic: BTreeMap<String, u64>,
    /// `record_*` calls that found the channel full and had to wait.
    pub blocked: u64,
}

/// Name of the metadata record that [`Recorder::finish`] writes last: the drop policy and
/// the drop and wait counts (`on_full`, `dropped`, `dropped.<topic>`, `blocked`,
/// `channel_capacity`).
pub const RECORDER_STATS: &str = "recorder_stats";

/// Tick-side counters: fixed arrays, so counting a drop does not allocate.
#[derive(Debug, Default, Clone, Copy)]
struct Counters {
    dropped: u64,
    dropped_by_topic: [u64; N_TOPICS],
    blocked: u64,
}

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
            Payload::Metadata(_) | Payload::Flush => return None,
        };
        Some(t as usize)
    }
}

impl Recorder {
    /// Starts configuring a recording of an arm with these joints (in chain order; at most
    /// [`MAX_JOINTS`]).
    pub fn builder<I, S>(joint_names: I) -> RecorderBuilder
    where
        I: IntoIterator<Item = S>,
        S: Into<String>,
    {
        RecorderBuilder {
            joint_names: joint_names.into_iter().map(Into::into).collect(),
            hand_frame: "m1n6s200_end_effector".into(),
            frames: Vec::new(),
            scene: Vec::new(),
            run_info: BTreeMap::new(),
            options: RecorderOptions::default(),
        }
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

/// Index of each topic's channel in [`Logger::channels`]; the order of [`topics::TOPICS`].
#[derive(Clone, Copy)]
enum Topic {
    JointStates = 0,
    JointTorques,
    WrenchEstimated,
    WrenchTrue,
    Controller,
    Tf,
    Scene,
    Events,
}
const N_TOPICS: usize = topics::TOPICS.len();

/// The logger thread's state: it owns the writer.
struct Logger {
    path: PathBuf,
    writer: mcap::Writer<BufWriter<File>>,
    buf: Vec<u8>,
    channels: [u16; N_TOPICS],
    sequence: [u32; N_TOPICS],
    joint_names: Vec<String>,
    hand_frame: String,
    frames: Vec<(String, String)>,
    scene: Vec<SceneEntity>,
    scene_period_ns: u64,
    next_scene_ns: Option<u64>,
    flush_interval_sim_ns: u64,
    flush_interval_wall: Duration,
    last_flush_wall: Instant,
    last_flush_sim_ns: u64,
    unflushed: u64,
    flushes: u64,
    time_range_ns: Option<(u64, u64)>,
}

impl std::fmt::Debug for Logger {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Logger")
            .field("path", &self.path)
            .finish_non_exhaustive()
    }
}

impl Logger {
    #[allow(clippy::too_many_arguments)]
    fn new(
        path: PathBuf,
        file: File,
        joint_names: Vec<String>,
        hand_frame: String,
        frames: Vec<(String, String)>,
        scene: Vec<SceneEntity>,
        run_info: BTreeMap<String, String>,
        options: &RecorderOptions,
    ) -> Result<Self, RecorderError> {
        let wr = |source| RecorderError::Write {
            path: path.clone(),
            topic: None,
            source,
        };
        let mut writer = WriteOptions::new()
            .compression(Some(Compression::Zstd))
            .chunk_size(Some(options.chunk_size))
            // Multithreaded zstd makes each chunk close wait for its workers (ms stalls).
            .compression_threads(0)
            .profile("")
            .library(concat!("tg-recorder/", env!("CARGO_PKG_VERSION")))
            .create(BufWriter::new(file))
            .map_err(wr)?;
        let mut schema_ids = BTreeMap::new();
        for s in SCHEMAS {
            let id = writer
                .add_schema(s.name, "jsonschema", s.json.as_bytes())
                .map_err(wr)?;
            schema_ids.insert(s.name, id);
        }
        let mut channels = [0u16; N_TOPICS];
        for (i, (topic, schema)) in topics::TOPICS.iter().enumerate() {
            let md = channel_metadata(topic, &joint_names, &hand_frame);
            channels[i] = writer
                .add_channel(schema_ids[schema], topic, "json", &md)
                .map_err(wr)?;
        }
        // Writing metadata closes the chunk holding the schema and channel records, so even a
        // file killed right after this point can be read.
        writer
            .write_metadata(&Metadata {
                name: topics::RUN_INFO.into(),
                metadata: run_info,
            })
            .map_err(wr)?;
        writer.flush().map_err(wr)?;
        Ok(Self {
            path,
            writer,
            buf: Vec::with_capacity(64 * 1024),
            channels,
            sequence: [0; N_TOPICS],
            joint_names,
            hand_frame,
            frames,
            scene,
            scene_period_ns: options.scene_period_ns.max(1),
            next_scene_ns: None,
            flush_interval_sim_ns: options.flush_interval_sim_ns.max(1),
            flush_interval_wall: options.flush_interval_wall,
            last_flush_wall: Instant::now(),
            last_flush_sim_ns: 0,
            unflushed: 0,
            flushes: 0,
            time_range_ns: None,
        })
    }

    fn run(mut self, rx: Receiver<Payload>) -> Result<RecordingStats, RecorderError> {
        // Poll and sleep rather than block on the channel: a blocked receiver makes every
        // send on the control thread pay a futex wake-up (a syscall, microseconds), a polling
        // one costs the sender a few atomic operations. The 1 ms sleep only delays writing.
        const IDLE: Duration = Duration::from_millis(1);
        loop {
            match rx.try_recv() {
                Ok(p) => self.handle(p)?,
                Err(TryRecvError::Empty) => std::thread::sleep(IDLE),
                Err(TryRecvError::Disconnected) => break,
            }
            self.flush_if_due()?;
        }
        self.finish()
    }

    fn handle(&mut self, p: Payload) -> Result<(), RecorderError> {
        let t_ns = match &p {
            Payload::JointStates(m) => m.t_ns,
            Payload::Torques(m) => m.t_ns,
            Payload::WrenchEstimated(m) | Payload::WrenchTrue(m) => m.t_ns,
            Payload::Controller(m) => m.t_ns,
            Payload::Frames(m) => m.t_ns,
            Payload::Event(m) => m.t_ns,
            Payload::Metadata(m) => {
                return self.writer.write_metadata(m).map_err(|e| self.err(None, e));
            }
            Payload::Flush => return self.flush(),
        };
        if t_ns
            >= self
                .last_flush_sim_ns
                .saturating_add(self.flush_interval_sim_ns)
        {
            self.flush()?;
            self.last_flush_sim_ns = t_ns - t_ns % self.flush_interval_sim_ns;
        }
        if !self.scene.is_empty() && self.next_scene_ns.is_none_or(|next| t_ns >= next) {
            self.next_scene_ns = Some(t_ns.saturating_add(self.scene_period_ns));
            self.buf.clear();
            encode::scene_update(&mut self.buf, t_ns, &self.scene).map_err(|e| self.json_bug(e))?;
            self.write(Topic::Scene, t_ns)?;
        }
        self.buf.clear();
        let topic = match &p {
            Payload::JointStates(m) => encode::joint_states(&mut self.buf, m, &self.joint_names)
                .map(|_| Topic::JointStates),
            Payload::Torques(m) => {
                encode::joint_torques(&mut self.buf, m).map(|_| Topic::JointTorques)
            }
            Payload::WrenchEstimated(m) => {
                encode::wrench(&mut self.buf, m, &self.hand_frame).map(|_| Topic::WrenchEstimated)
            }
            Payload::WrenchTrue(m) => {
                encode::wrench(&mut self.buf, m, &self.hand_frame).map(|_| Topic::WrenchTrue)
            }
            Payload::Controller(m) => {
                encode::controller(&mut self.buf, m, &self.hand_frame).map(|_| Topic::Controller)
            }
            Payload::Frames(m) => {
                encode::frame_transforms(&mut self.buf, m, &self.frames).map(|_| Topic::Tf)
            }
            Payload::Event(m) => encode::event(&mut self.buf, m).map(|_| Topic::Events),
            Payload::Metadata(_) | Payload::Flush => unreachable!("handled above"),
        }
        .map_err(|e| self.json_bug(e))?;
        self.write(topic, t_ns)
    }

    /// Closes the open chunk when the wall-time flush interval has passed.
    fn flush_if_due(&mut self) -> Result<(), RecorderError> {
        if self.last_flush_wall.elapsed() >= self.flush_interval_wall {
            self.flush()?;
        }
        Ok(())
    }

    fn write(&mut self, topic: Topic, t_ns: u64) -> Result<(), RecorderError> {
        let i = topic as usize;
        self.sequence[i] = self.sequence[i].wrapping_add(1);
        let header = MessageHeader {
            channel_id: self.channels[i],
            sequence: self.sequence[i],
            log_time: t_ns,
            publish_time: t_ns,
        };
        self.writer
            .write_to_known_channel(&header, &self.buf)
            .map_err(|e| self.err(Some(topics::TOPICS[i].0), e))?;
        self.unflushed += 1;
        self.time_range_ns = Some(match self.time_range_ns {
            None => (t_ns, t_ns),
            Some((a, b)) => (a.min(t_ns), b.max(t_ns)),
        });
        Ok(())
    }

    fn flush(&mut self) -> Result<(), RecorderError> {
        self.last_flush_wall = Instant::now();
        if self.unflushed == 0 {
            return Ok(());
        }
        self.writer.flush().map_err(|e| self.err(None, e))?;
        self.unflushed = 0;
        self.flushes += 1;
        Ok(())
    }

    fn finish(mut self) -> Result<RecordingStats, RecorderError> {
        let summary = self.writer.finish().map_err(|e| self.err(None, e))?;
        let mut stats = RecordingStats {
            path: self.path.clone(),
            chunks: summary.chunk_indexes.len(),
            flushes: self.flushes,
            time_range_ns: self.time_range_ns,
            ..Default::default()
        };
        for (i, (topic, _)) in topics::TOPICS.iter().enumerate() {
            let n = u64::from(self.sequence[i]);
            stats.messages += n;
            stats.topic_counts.insert((*topic).to_string(), n);
        }
        let mut buffered = self.writer.into_inner();
        let io = |source| RecorderError::Io {
            action: "write",
            path: self.path.clone(),
            source,
        };
        buffered.flush().map_err(io)?;
        stats.bytes = buffered.get_ref().metadata().map_err(io)?.len();
        Ok(stats)
    }

    /// Serialising our own structs into a `Vec` cannot fail; if it ever did, report it as a
    /// write error rather than panic.
    fn json_bug(&self, e: serde_json::Error) -> RecorderError {
        self.err(None, mcap::McapError::Io(std::io::Error::other(e)))
    }

    fn err(&self, topic: Option<&'static str>, source: mcap::McapError) -> RecorderError {
        RecorderError::Write {
            path: self.path.clone(),
            topic,
            source,
        }
    }
}

/// Channel metadata: units and frames, so a reader needs no documentation to plot the data.
fn channel_metadata(topic: &str, joints: &[String], hand_frame: &str) -> BTreeMap<String, String> {
    let mut md = BTreeMap::new();
    let mut put = |k: &str, v: &str| {
        md.insert(k.to_string(), v.to_string());
    };
    match topic {
        topics::JOINT_STATES => {
            put(
                "units",
                "position rad, velocity rad/s, effort N m (measured tau_s)",
            );
        }
        topics::JOINT_TORQUES => {
            put("units", "N m");
            put("joint_names", &joints.join(","));
        }
        topics::WRENCH_ESTIMATED | topics::WRENCH_TRUE => {
            put("units", "force N, torque N m");
            put("frame_id", hand_frame);
            put(
                "convention",
                "reaction of the environment on the hand, about the hand origin",
            );
        }
        topics::CONTROLLER => {
            put(
                "units",
                "linear m/s, angular rad/s, joint rad/s, finger fraction of full range",
            );
            put("frame_id", hand_frame);
            put("joint_names", &joints.join(","));
        }
        _ => {}
    }
    md
}
