//! Reading recordings back: per-topic columns, metadata, and files cut short by a crash.

use std::collections::{BTreeMap, HashMap};
use std::fmt::Write as _;
use std::fs::File;
use std::io::Read;
use std::path::{Path, PathBuf};

use mcap::records::Record;
use mcap::sans_io::{LinearReadEvent, LinearReader, LinearReaderOptions};
use serde::de::{DeserializeSeed, Deserializer, IgnoredAny, MapAccess, SeqAccess, Visitor};

use crate::error::RecorderError;
use crate::topics;

/// What [`read_recording_with`] decodes.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct ReadOptions {
    /// Decode JSON messages into [`Columns`] (default true). With `false` only counts, time
    /// ranges, schemas and metadata are gathered, which is what `inspect` needs.
    pub decode: bool,
    /// Decode only these topics (default: all). Others are still counted.
    pub topics: Option<Vec<String>>,
}

impl Default for ReadOptions {
    fn default() -> Self {
        Self {
            decode: true,
            topics: None,
        }
    }
}

/// A recording read back by [`read_recording`].
#[derive(Debug, Clone, PartialEq)]
pub struct Recording {
    /// The file.
    pub path: PathBuf,
    /// The writing library from the MCAP header (e.g. `tg-recorder/0.1.0`).
    pub library: String,
    /// Metadata records by name, e.g. `metadata["run_info"]["seed"]`.
    pub metadata: BTreeMap<String, BTreeMap<String, String>>,
    /// Every topic, by name.
    pub topics: BTreeMap<String, TopicData>,
    /// Set when the file ends early (a killed run) or is damaged: everything before that
    /// point is in `topics`.
    pub truncated: Option<Truncation>,
}

/// Where and why reading stopped early.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Truncation {
    /// What the MCAP reader said, e.g. "MCAP file ended in the middle of a record".
    pub reason: String,
    /// Bytes of the file consumed before the stop.
    pub bytes_read: u64,
    /// Whether the stop came after the data section ended (then no message is lost, only the
    /// summary or footer is damaged).
    pub after_data_end: bool,
}

/// One topic: its description and its decoded messages.
#[derive(Debug, Clone, PartialEq)]
pub struct TopicData {
    /// Channel, schema, count and time range.
    pub info: TopicInfo,
    /// The decoded messages (empty when not decoded).
    pub columns: Columns,
}

/// The description of a topic, as `inspect` shows it.
#[derive(Debug, Clone, PartialEq)]
pub struct TopicInfo {
    /// The topic name.
    pub topic: String,
    /// The schema's registered name, e.g. `foxglove.JointStates`.
    pub schema_name: String,
    /// The schema encoding, e.g. `jsonschema`.
    pub schema_encoding: String,
    /// The message encoding, e.g. `json`.
    pub message_encoding: String,
    /// The channel's metadata (units, frames).
    pub channel_metadata: BTreeMap<String, String>,
    /// Messages read.
    pub count: u64,
    /// Earliest and latest log time (ns).
    pub time_range_ns: Option<(u64, u64)>,
    /// Whether the messages were decoded into columns.
    pub decoded: bool,
}

impl TopicInfo {
    /// Mean message rate over the time range (Hz), if there are at least two messages.
    pub fn rate_hz(&self) -> Option<f64> {
        let (a, b) = self.time_range_ns?;
        (self.count > 1 && b > a).then(|| (self.count - 1) as f64 / ((b - a) as f64 * 1e-9))
    }
}

/// Decoded messages of one topic as columns: a time vector and one column per leaf field.
///
/// Column names are paths in the message in FoxQL style, without the `timestamp` fields (the
/// log time is the timestamp): `force.z`, `joints[2].velocity`, `measured[0]`. Numbers and
/// booleans (0/1) go into numeric columns, `null` and missing values are NaN; strings go into
/// text columns (missing: empty).
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Columns {
    t_ns: Vec<u64>,
    numeric_names: Vec<String>,
    numeric: Vec<Vec<f64>>,
    text_names: Vec<String>,
    text: Vec<Vec<String>>,
    index: HashMap<String, Slot, BuildFnv>,
}

/// FNV-1a: the column index is looked up once per leaf of every message, with short keys, where
/// SipHash's DoS resistance buys nothing.
#[derive(Debug, Clone, Copy, Default)]
struct BuildFnv;

struct Fnv(u64);

impl std::hash::BuildHasher for BuildFnv {
    type Hasher = Fnv;
    fn build_hasher(&self) -> Fnv {
        Fnv(0xcbf2_9ce4_8422_2325)
    }
}

impl std::hash::Hasher for Fnv {
    fn finish(&self) -> u64 {
        self.0
    }
    fn write(&mut self, bytes: &[u8]) {
        for &b in bytes {
            self.0 = (self.0 ^ u64::from(b)).wrapping_mul(0x0100_0000_01b3);
        }
    }
}

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Slot {
    Numeric(usize),
    Text(usize),
}

impl Columns {
    /// Log times (ns), one per message.
    pub fn t_ns(&self) -> &[u64] {
        &self.t_ns
    }

    /// Log times in seconds.
    pub fn t_secs(&self) -> Vec<f64> {
        self.t_ns.iter().map(|&t| t as f64 * 1e-9).collect()
    }

    /// Number of messages.
    pub fn len(&self) -> usize {
        self.t_ns.len()
    }

    /// Whether there are no messages.
    pub fn is_empty(&self) -> bool {
        self.t_ns.is_empty()
    }

    /// A numeric column, e.g. `get("force.z")`.
    pub fn get(&self, path: &str) -> Option<&[f64]> {
        match self.index.get(path)? {
            Slot::Numeric(i) => Some(&self.numeric[*i]),
            Slot::Text(_) => None,
        }
    }

    /// A text column, e.g. `text("status")`.
    pub fn text(&self, path: &str) -> Option<&[String]> {
        match self.index.get(path)? {
            Slot::Text(i) => Some(&self.text[*i]),
            Slot::Numeric(_) => None,
        }
    }

    /// Names of the numeric columns, in order of first appearance.
    pub fn numeric_names(&self) -> &[String] {
        &self.numeric_names
    }

    /// Names of the text columns, in order of first appearance.
    pub fn text_names(&self) -> &[String] {
        &self.text_names
    }

    fn push(&mut self, t_ns: u64, json: &[u8]) -> serde_json::Result<()> {
        let row = self.t_ns.len();
        let result = flatten_json(json, &mut |p, leaf| {
            let slot = match self.index.get(p) {
                Some(s) => *s,
                None => {
                    let s = match leaf {
                        Leaf::Number(_) => {
                            self.numeric_names.push(p.to_string());
                            self.numeric.push(vec![f64::NAN; row]);
                            Slot::Numeric(self.numeric.len() - 1)
                        }
                        Leaf::Text(_) => {
                            self.text_names.push(p.to_string());
                            self.text.push(vec![String::new(); row]);
                            Slot::Text(self.text.len() - 1)
                        }
                    };
                    self.index.insert(p.to_string(), s);
                    s
                }
            };
            // A path keeps its first kind; a value of the other kind counts as missing.
            match (slot, leaf) {
                (Slot::Numeric(i), Leaf::Number(v)) if self.numeric[i].len() == row => {
                    self.numeric[i].push(v)
                }
                (Slot::Text(i), Leaf::Text(s)) if self.text[i].len() == row => {
                    self.text[i].push(s.to_string())
                }
                _ => {}
            }
        });
        // Fill what this message lacks; after a syntax error, also what it had (the row is
        // dropped by the caller's error anyway, but the columns stay rectangular).
        for c in &mut self.numeric {
            c.truncate(row + usize::from(result.is_ok()));
            if c.len() == row {
                c.push(f64::NAN);
            }
        }
        for c in &mut self.text {
            c.truncate(row + usize::from(result.is_ok()));
            if c.len() == row {
                c.push(String::new());
            }
        }
        self.t_ns.push(t_ns);
        result
    }
}

enum Leaf<'a> {
    Number(f64),
    Text(&'a str),
}

/// Walks one JSON document and hands every leaf to `sink` with its path, without building a
/// `serde_json::Value` (that tree of maps and strings cost three quarters of the read time).
struct Flatten<'p, 's, F> {
    path: &'p mut String,
    sink: &'s mut F,
}

impl<'de, F: FnMut(&str, Leaf<'_>)> DeserializeSeed<'de> for Flatten<'_, '_, F> {
    type Value = ();
    fn deserialize<D: Deserializer<'de>>(self, d: D) -> Result<(), D::Error> {
        d.deserialize_any(self)
    }
}

impl<'de, F: FnMut(&str, Leaf<'_>)> Visitor<'de> for Flatten<'_, '_, F> {
    type Value = ();

    fn expecting(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str("a JSON value")
    }
    fn visit_bool<E>(self, v: bool) -> Result<(), E> {
        (self.sink)(self.path, Leaf::Number(if v { 1.0 } else { 0.0 }));
        Ok(())
    }
    fn visit_i64<E>(self, v: i64) -> Result<(), E> {
        (self.sink)(self.path, Leaf::Number(v as f64));
        Ok(())
    }
    fn visit_u64<E>(self, v: u64) -> Result<(), E> {
        (self.sink)(self.path, Leaf::Number(v as f64));
        Ok(())
    }
    fn visit_f64<E>(self, v: f64) -> Result<(), E> {
        (self.sink)(self.path, Leaf::Number(v));
        Ok(())
    }
    fn visit_str<E>(self, v: &str) -> Result<(), E> {
        (self.sink)(self.path, Leaf::Text(v));
        Ok(())
    }
    fn visit_unit<E>(self) -> Result<(), E> {
        (self.sink)(self.path, Leaf::Number(f64::NAN));
        Ok(())
    }
    fn visit_seq<A: SeqAccess<'de>>(self, mut seq: A) -> Result<(), A::Error> {
        let Flatten { path, sink } = self;
        let len = path.len();
        for i in 0.. {
            let _ = write!(path, "[{i}]");
            let more = seq.next_element_seed(Flatten {
                path: &mut *path,
                sink: &mut *sink,
            })?;
            path.truncate(len);
            if more.is_none() {
                break;
            }
        }
        Ok(())
    }
    fn visit_map<A: MapAccess<'de>>(self, mut map: A) -> Result<(), A::Error> {
        let Flatten { path, sink } = self;
        let len = path.len();
        loop {
            if len > 0 {
                path.push('.');
            }
            let key_start = path.len();
            if map.next_key_seed(Key(&mut *path))?.is_none() {
                path.truncate(len);
                return Ok(());
            }
            if &path[key_start..] == "timestamp" {
                map.next_value::<IgnoredAny>()?;
            } else {
                map.next_value_seed(Flatten {
                    path: &mut *path,
                    sink: &mut *sink,
                })?;
            }
            path.truncate(len);
        }
    }
}

/// Appends a map key to the path.
struct Key<'p>(&'p mut String);

impl<'de> DeserializeSeed<'de> for Key<'_> {
    type Value = ();
    fn deserialize<D: Deserializer<'de>>(self, d: D) -> Result<(), D::Error> {
        d.deserialize_str(self)
    }
}

impl<'de> Visitor<'de> for Key<'_> {
    type Value = ();
    fn expecting(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str("a string key")
    }
    fn visit_str<E>(self, v: &str) -> Result<(), E> {
        self.0.push_str(v);
        Ok(())
    }
}

/// Flattens one JSON message into `sink`.
fn flatten_json(data: &[u8], sink: &mut impl FnMut(&str, Leaf<'_>)) -> serde_json::Result<()> {
    let mut de = serde_json::Deserializer::from_slice(data);
    let mut path = String::with_capacity(64);
    Flatten {
        path: &mut path,
        sink,
    }
    .deserialize(&mut de)?;
    de.end()
}

impl Recording {
    /// A topic, if present.
    pub fn topic(&self, name: &str) -> Option<&TopicData> {
        self.topics.get(name)
    }

    /// A topic that must be present.
    ///
    /// # Errors
    /// [`RecorderError::MissingTopic`] naming the file, the topic and the topics there are.
    pub fn require(&self, name: &str) -> Result<&TopicData, RecorderError> {
        self.topics
            .get(name)
            .ok_or_else(|| RecorderError::MissingTopic {
                path: self.path.clone(),
                topic: name.to_string(),
                available: self.topics.keys().cloned().collect::<Vec<_>>().join(", "),
            })
    }

    /// Schema name of each topic.
    pub fn schema_names(&self) -> BTreeMap<&str, &str> {
        self.topics
            .iter()
            .map(|(t, d)| (t.as_str(), d.info.schema_name.as_str()))
            .collect()
    }

    /// Earliest and latest log time over all topics (ns).
    pub fn time_range_ns(&self) -> Option<(u64, u64)> {
        self.topics
            .values()
            .filter_map(|d| d.info.time_range_ns)
            .reduce(|(a0, b0), (a1, b1)| (a0.min(a1), b0.max(b1)))
    }

    /// Messages over all topics.
    pub fn message_count(&self) -> u64 {
        self.topics.values().map(|d| d.info.count).sum()
    }

    /// A human-readable summary: topics with schema, count, rate and time range; metadata;
    /// truncation. This is what `tactile-grasp inspect` prints.
    pub fn describe(&self) -> String {
        let mut s = String::new();
        let _ = writeln!(s, "recording {}", self.path.display());
        let _ = writeln!(
            s,
            "  written by {}",
            if self.library.is_empty() {
                "?"
            } else {
                &self.library
            }
        );
        match self.time_range_ns() {
            Some((a, b)) => {
                let _ = writeln!(
                    s,
                    "  {} messages, simulation time {:.3} s .. {:.3} s ({:.3} s)",
                    self.message_count(),
                    a as f64 * 1e-9,
                    b as f64 * 1e-9,
                    (b - a) as f64 * 1e-9
                );
            }
            None => {
                let _ = writeln!(s, "  no messages");
            }
        }
        match &self.truncated {
            None => {
                let _ = writeln!(s, "  complete (summary and footer present)");
            }
            Some(t) => {
                let _ = writeln!(
                    s,
                    "  TRUNCATED after {} bytes{}: {}",
                    t.bytes_read,
                    if t.after_data_end {
                        " (in the summary: no message lost)"
                    } else {
                        " (the writer did not finish: killed or crashed; `mcap recover` rewrites it)"
                    },
                    t.reason
                );
            }
        }
        let _ = writeln!(s, "  topics:");
        let width = self.topics.keys().map(|t| t.len()).max().unwrap_or(0);
        for (topic, d) in &self.topics {
            let i = &d.info;
            let rate = i
                .rate_hz()
                .map(|r| format!("{r:8.1} Hz"))
                .unwrap_or_else(|| "       - Hz".into());
            let range = i
                .time_range_ns
                .map(|(a, b)| format!("{:.3} .. {:.3} s", a as f64 * 1e-9, b as f64 * 1e-9))
                .unwrap_or_default();
            let _ = writeln!(
                s,
                "    {topic:width$}  {:30} {:>8} msgs {rate}  {range}",
                i.schema_name, i.count
            );
        }
        for (name, entries) in &self.metadata {
            let _ = writeln!(s, "  metadata {name}:");
            for (k, v) in entries {
                let _ = writeln!(s, "    {k} = {v}");
            }
        }
        s
    }
}

/// Reads a recording, decoding every JSON topic into [`Columns`].
///
/// The file is read linearly, so a file cut short by a crash or a kill reads up to the damaged
/// chunk: [`Recording::truncated`] then says where and why, instead of an error. The summary
/// section is not needed.
///
/// # Errors
/// [`RecorderError::Io`] when the file cannot be opened or read; [`RecorderError::NotMcap`]
/// when it does not start with an MCAP header; [`RecorderError::Decode`] for a message on a
/// JSON channel that is not JSON.
///
/// ```no_run
/// let run = tg_recorder::read_recording("out/run.mcap")?;
/// let fz = run.require("/wrench/estimated")?.columns.get("force.z");
/// # Ok::<(), tg_recorder::RecorderError>(())
/// ```
pub fn read_recording(path: impl AsRef<Path>) -> Result<Recording, RecorderError> {
    read_recording_with(path, &ReadOptions::default())
}

/// [`read_recording`] with options (skip decoding, or decode only some topics).
///
/// # Errors
/// As [`read_recording`].
pub fn read_recording_with(
    path: impl AsRef<Path>,
    options: &ReadOptions,
) -> Result<Recording, RecorderError> {
    let path = path.as_ref().to_path_buf();
    let io = |action: &'static str, source| RecorderError::Io {
        action,
        path: path.clone(),
        source,
    };
    let mut file = File::open(&path).map_err(|e| io("open", e))?;
    let mut reader = LinearReader::new_with_options(
        LinearReaderOptions::default()
            .with_validate_chunk_crcs(true)
            .with_validate_data_section_crc(false),
    );
    let mut rec = Recording {
        path: path.clone(),
        library: String::new(),
        metadata: BTreeMap::new(),
        topics: BTreeMap::new(),
        truncated: None,
    };
    let mut schemas: HashMap<u16, (String, String)> = HashMap::new();
    let mut channels: HashMap<u16, String> = HashMap::new();
    let mut bytes_read = 0u64;
    let mut seen_header = false;
    let mut seen_data_end = false;
    let wanted = |topic: &str| {
        options.decode
            && options
                .topics
                .as_ref()
                .is_none_or(|t| t.iter().any(|w| w == topic))
    };
    let stop = loop {
        let event = match reader.next_event() {
            None => break None,
            Some(Ok(e)) => e,
            Some(Err(e)) => break Some(e.to_string()),
        };
        let (opcode, data) = match event {
            LinearReadEvent::ReadRequest(n) => {
                let got = file.read(reader.insert(n)).map_err(|e| io("read", e))?;
                reader.notify_read(got);
                bytes_read += got as u64;
                continue;
            }
            LinearReadEvent::Record { opcode, data } => (opcode, data),
        };
        let record = match mcap::parse_record(opcode, data) {
            Ok(r) => r,
            Err(e) => break Some(e.to_string()),
        };
        match record {
            Record::Header(h) => {
                seen_header = true;
                rec.library = h.library;
            }
            Record::Schema { header, .. } => {
                schemas.insert(header.id, (header.name, header.encoding));
            }
            Record::Channel(c) => {
                let (schema_name, schema_encoding) =
                    schemas.get(&c.schema_id).cloned().unwrap_or_default();
                channels.insert(c.id, c.topic.clone());
                rec.topics
                    .entry(c.topic.clone())
                    .or_insert_with(|| TopicData {
                        info: TopicInfo {
                            topic: c.topic.clone(),
                            schema_name,
                            schema_encoding,
                            decoded: c.message_encoding == "json" && wanted(&c.topic),
                            message_encoding: c.message_encoding,
                            channel_metadata: c.metadata,
                            count: 0,
                            time_range_ns: None,
                        },
                        columns: Columns::default(),
                    });
            }
            Record::Message { header, data } => {
                let Some(topic) = channels.get(&header.channel_id) else {
                    break Some(format!(
                        "message on channel {} that has no channel record",
                        header.channel_id
                    ));
                };
                let d = rec
                    .topics
                    .get_mut(topic)
                    .expect("channel records create topics");
                let t = header.log_time;
                d.info.count += 1;
                d.info.time_range_ns = Some(match d.info.time_range_ns {
                    None => (t, t),
                    Some((a, b)) => (a.min(t), b.max(t)),
                });
                if d.info.decoded {
                    d.columns
                        .push(t, &data)
                        .map_err(|source| RecorderError::Decode {
                            path: path.clone(),
                            topic: topic.clone(),
                            log_time_ns: t,
                            source,
                        })?;
                }
            }
            Record::Metadata(m) => {
                rec.metadata.insert(m.name, m.metadata);
            }
            Record::DataEnd(_) => seen_data_end = true,
            _ => {}
        }
    };
    if !seen_header {
        return Err(RecorderError::NotMcap {
            path,
            reason: stop.unwrap_or_else(|| "no header record".into()),
        });
    }
    rec.truncated = stop.map(|reason| Truncation {
        reason,
        bytes_read,
        after_data_end: seen_data_end,
    });
    Ok(rec)
}

/// Free-motion samples from a recording, in the row-major layout the calibration trainer eats.
#[derive(Debug, Clone, PartialEq)]
pub struct FreeMotionColumns {
    /// Joint names, in chain order.
    pub joint_names: Vec<String>,
    /// Sample times (s).
    pub t: Vec<f64>,
    /// Joint angles (rad), `t.len() x dof` row-major.
    pub q: Vec<f64>,
    /// Joint velocities (rad/s), row-major.
    pub qd: Vec<f64>,
    /// Measured joint torques tau_s (N m), row-major.
    pub tau: Vec<f64>,
    /// Samples left out because a value was missing or not finite.
    pub skipped: usize,
}

impl FreeMotionColumns {
    /// Number of joints.
    pub fn dof(&self) -> usize {
        self.joint_names.len()
    }

    /// Number of samples.
    pub fn len(&self) -> usize {
        self.t.len()
    }

    /// Whether there are no samples.
    pub fn is_empty(&self) -> bool {
        self.t.is_empty()
    }

    /// Takes q, qd from `/joint_states` and the measured torque from its `effort`, or from
    /// `/joint_torques` `measured` when the joint states carry no effort. Only samples whose
    /// values are all finite are kept (see [`skipped`](Self::skipped)).
    ///
    /// # Errors
    /// [`RecorderError::MissingTopic`] without `/joint_states`; [`RecorderError::BadTopic`]
    /// naming the field when positions or velocities are missing, no torque is available, or the
    /// two topics' times differ.
    ///
    /// ```
    /// use tg_recorder::*;
    /// let path = std::env::temp_dir().join(format!("tg_recorder_fm_{}.mcap", std::process::id()));
    /// let mut rec = Recorder::builder(["j1", "j2"]).create(&path)?;
    /// for k in 0..3u64 {
    ///     let q = [0.1 * k as f64, 0.2];
    ///     rec.record_joint_states(&JointStatesSample::new(k * 1_000_000, &q, &[0.5, -0.5], &[1.0, 2.0])?)?;
    /// }
    /// rec.finish()?;
    /// let only_joints = ReadOptions { decode: true, topics: Some(vec![topics::JOINT_STATES.into()]) };
    /// let data = FreeMotionColumns::from_recording(&read_recording_with(&path, &only_joints)?)?;
    /// assert_eq!((data.dof(), data.len()), (2, 3));
    /// assert_eq!(&data.q[2..4], &[0.1, 0.2]); // row 1, row-major
    /// assert_eq!(data.t[2], 0.002);
    /// # std::fs::remove_file(&path).ok();
    /// # Ok::<(), RecorderError>(())
    /// ```
    pub fn from_recording(rec: &Recording) -> Result<Self, RecorderError> {
        let js = rec.require(topics::JOINT_STATES)?;
        let bad = |topic: &str, message: String| RecorderError::BadTopic {
            path: rec.path.clone(),
            topic: topic.to_string(),
            message,
        };
        let c = &js.columns;
        if !js.info.decoded {
            return Err(bad(
                topics::JOINT_STATES,
                "messages were not decoded".into(),
            ));
        }
        let mut names = Vec::new();
        while let Some(col) = c.text(&format!("joints[{}].name", names.len())) {
            names.push(col.first().cloned().unwrap_or_default());
        }
        if names.is_empty() {
            return Err(bad(topics::JOINT_STATES, "no joints[].name field".into()));
        }
        let column =
            |topic: &str, cols: &'_ Columns, field: String| -> Result<Vec<f64>, RecorderError> {
                cols.get(&field)
                    .map(<[f64]>::to_vec)
                    .ok_or_else(|| bad(topic, format!("missing field {field}")))
            };
        let mut q = Vec::new();
        let mut qd = Vec::new();
        let mut tau = Vec::new();
        let effort_present = (0..names.len()).all(|i| {
            c.get(&format!("joints[{i}].effort"))
                .is_some_and(|col| col.iter().any(|v| v.is_finite()))
        });
        let torques = if effort_present {
            None
        } else {
            let jt = rec.topic(topics::JOINT_TORQUES).ok_or_else(|| {
                bad(
                    topics::JOINT_STATES,
                    format!(
                        "no joints[].effort field and no {} topic",
                        topics::JOINT_TORQUES
                    ),
                )
            })?;
            if jt.columns.t_ns() != c.t_ns() {
                return Err(bad(
                    topics::JOINT_TORQUES,
                    format!(
                        "times differ from {} ({} vs {} messages)",
                        topics::JOINT_STATES,
                        jt.columns.len(),
                        c.len()
                    ),
                ));
            }
            Some(&jt.columns)
        };
        for i in 0..names.len() {
            q.push(column(
                topics::JOINT_STATES,
                c,
                format!("joints[{i}].position"),
            )?);
            qd.push(column(
                topics::JOINT_STATES,
                c,
                format!("joints[{i}].velocity"),
            )?);
            tau.push(match torques {
                None => column(topics::JOINT_STATES, c, format!("joints[{i}].effort"))?,
                Some(jt) => column(topics::JOINT_TORQUES, jt, format!("measured[{i}]"))?,
            });
        }
        let dof = names.len();
        let mut out = Self {
            joint_names: names,
            t: Vec::with_capacity(c.len()),
            q: Vec::with_capacity(c.len() * dof),
            qd: Vec::with_capacity(c.len() * dof),
            tau: Vec::with_capacity(c.len() * dof),
            skipped: 0,
        };
        for (row, &t) in c.t_ns().iter().enumerate() {
            let finite = (0..dof).all(|j| {
                q[j][row].is_finite() && qd[j][row].is_finite() && tau[j][row].is_finite()
            });
            if !finite {
                out.skipped += 1;
                continue;
            }
            out.t.push(t as f64 * 1e-9);
            for j in 0..dof {
                out.q.push(q[j][row]);
                out.qd.push(qd[j][row]);
                out.tau.push(tau[j][row]);
            }
        }
        Ok(out)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn columns_stay_rectangular_when_fields_come_and_go() {
        let mut c = Columns::default();
        c.push(
            0,
            br#"{"timestamp":{"sec":0,"nsec":0},"a":1,"s":"x","v":[1.5,null]}"#,
        )
        .unwrap();
        c.push(1, br#"{"b":{"c":true},"v":[2.5,3.5,4.5]}"#).unwrap();
        c.push(2, br#"{"a":"not a number","s":7,"n":{"k":{"x":-2}}}"#)
            .unwrap();
        assert_eq!(c.t_ns(), &[0, 1, 2]);
        let nan_eq = |a: &[f64], b: &[f64]| {
            a.len() == b.len()
                && a.iter()
                    .zip(b)
                    .all(|(x, y)| x == y || (x.is_nan() && y.is_nan()))
        };
        let n = f64::NAN;
        assert!(
            nan_eq(c.get("a").unwrap(), &[1.0, n, n]),
            "a keeps its numeric kind"
        );
        assert_eq!(c.text("s").unwrap(), &["x", "", ""]);
        assert!(nan_eq(c.get("v[0]").unwrap(), &[1.5, 2.5, n]));
        assert!(nan_eq(c.get("v[1]").unwrap(), &[n, 3.5, n]), "null is NaN");
        assert!(nan_eq(c.get("v[2]").unwrap(), &[n, 4.5, n]));
        assert!(
            nan_eq(c.get("b.c").unwrap(), &[n, 1.0, n]),
            "booleans are 0/1"
        );
        assert!(nan_eq(c.get("n.k.x").unwrap(), &[n, n, -2.0]));
        assert!(
            c.get("timestamp.sec").is_none(),
            "timestamps are the log time"
        );
        assert_eq!(
            c.numeric_names(),
            &["a", "v[0]", "v[1]", "b.c", "v[2]", "n.k.x"]
        );
    }

    #[test]
    fn a_syntax_error_leaves_the_columns_rectangular() {
        let mut c = Columns::default();
        c.push(0, br#"{"a":1,"b":2}"#).unwrap();
        assert!(c.push(1, br#"{"a":3,"b":"#).is_err());
        assert_eq!(c.len(), 2);
        assert_eq!(c.get("a").unwrap().len(), 2);
        assert!(c.get("a").unwrap()[1].is_nan());
    }
}
