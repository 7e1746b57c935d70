//! The logger thread: it owns the MCAP writer, serialises each payload and closes chunks on
//! time.

use std::collections::BTreeMap;
use std::fs::File;
use std::io::{BufWriter, Write};
use std::path::PathBuf;
use std::time::{Duration, Instant};

use crossbeam_channel::{Receiver, TryRecvError};
use mcap::records::{MessageHeader, Metadata};
use mcap::{Compression, WriteOptions};

use crate::error::RecorderError;
use crate::messages::{SceneEntity, WrenchSample};
use crate::topics::{self, SCHEMAS};

use super::encode;
use super::options::RecorderOptions;
use super::stats::RecordingStats;
use super::Payload;

/// Index of each topic's channel in [`Logger::channels`]; the order of [`topics::TOPICS`].
#[derive(Clone, Copy)]
pub(super) enum Topic {
    JointStates = 0,
    JointTorques,
    WrenchEstimated,
    WrenchTrue,
    Controller,
    Tf,
    Scene,
    Events,
    WrenchFiltered,
    WrenchDriver,
    LoopTiming,
}
pub(super) const N_TOPICS: usize = topics::TOPICS.len();

/// The logger thread's state: it owns the writer.
pub(super) struct Logger {
    path: PathBuf,
    writer: mcap::Writer<BufWriter<File>>,
    buf: Vec<u8>,
    channels: [u16; N_TOPICS],
    sequence: [u32; N_TOPICS],
    joint_names: Vec<String>,
    hand_frame: String,
    base_frame: String,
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
    pub(super) fn new(
        path: PathBuf,
        file: File,
        joint_names: Vec<String>,
        hand_frame: String,
        base_frame: String,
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
            let md = channel_metadata(topic, &joint_names, &hand_frame, &base_frame);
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
            base_frame,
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

    pub(super) fn run(mut self, rx: Receiver<Payload>) -> Result<RecordingStats, RecorderError> {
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

    pub(super) fn handle(&mut self, p: Payload) -> Result<(), RecorderError> {
        let t_ns = match &p {
            Payload::JointStates(m) => m.t_ns,
            Payload::Torques(m) => m.t_ns,
            Payload::WrenchEstimated(m) | Payload::WrenchTrue(m) | Payload::WrenchFiltered(m) => {
                m.t_ns
            }
            Payload::Controller(m) => m.t_ns,
            Payload::Frames(m) => m.t_ns,
            Payload::Event(m) => m.t_ns,
            Payload::WrenchDriver(m) => m.t_ns,
            Payload::LoopTiming(m) => m.t_ns,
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
            Payload::WrenchFiltered(m) => {
                encode::wrench(&mut self.buf, m, &self.hand_frame).map(|_| Topic::WrenchFiltered)
            }
            Payload::WrenchDriver(m) => {
                let w = WrenchSample {
                    t_ns: m.t_ns,
                    wrench_hand: m.wrench_base,
                    sigma_hand: None,
                };
                encode::wrench(&mut self.buf, &w, &self.base_frame).map(|_| Topic::WrenchDriver)
            }
            Payload::LoopTiming(m) => {
                encode::loop_timing(&mut self.buf, m).map(|_| Topic::LoopTiming)
            }
            Payload::Metadata(_) | Payload::Flush => unreachable!("handled above"),
        }
        .map_err(|e| self.json_bug(e))?;
        self.write(topic, t_ns)
    }

    /// Closes the open chunk when the wall-time flush interval has passed.
    pub(super) fn flush_if_due(&mut self) -> Result<(), RecorderError> {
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

    pub(super) fn finish(mut self) -> Result<RecordingStats, RecorderError> {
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
fn channel_metadata(
    topic: &str,
    joints: &[String],
    hand_frame: &str,
    base_frame: &str,
) -> BTreeMap<String, String> {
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
        topics::WRENCH_ESTIMATED | topics::WRENCH_TRUE | topics::WRENCH_FILTERED => {
            put("units", "force N, torque N m");
            put("frame_id", hand_frame);
            put(
                "convention",
                "reaction of the environment on the hand, about the hand origin",
            );
        }
        topics::WRENCH_DRIVER => {
            put("units", "force N, torque N m");
            put("frame_id", base_frame);
            put(
                "convention",
                "the arm driver's own estimate (kinova-ros out/tool_wrench), in its base frame, \
                 as the driver publishes it",
            );
        }
        topics::LOOP_TIMING => {
            put("units", "s");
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
