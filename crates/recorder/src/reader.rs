//! Reading recordings back: per-topic columns, metadata, and files cut short by a crash.

use std::collections::{BTreeMap, HashMap};
use std::fmt::Write as _;
use std::fs::File;
use std::io::Read;
use std::path::{Path, PathBuf};

use mcap::records::Record;
use mcap::sans_io::{LinearReadEvent, LinearReader, LinearReaderOptions};
use serde_json::Value;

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
    index: HashMap<String, Slot>,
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

    fn push(&mut self, t_ns: u64, msg: &Value) {
        let row = self.t_ns.len();
        let mut path = String::new();
        flatten(msg, &mut path, &mut |p, leaf| {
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
        for c in &mut self.numeric {
            if c.len() == row {
                c.push(f64::NAN);
            }
        }
        for c in &mut self.text {
            if c.len() == row {
                c.push(String::new());
            }
        }
        self.t_ns.push(t_ns);
    }
}

enum Leaf<'a> {
    Number(f64),
    Text(&'a str),
}

fn flatten<'a>(v: &'a Value, path: &mut String, sink: &mut impl FnMut(&str, Leaf<'a>)) {
    match v {
        Value::Object(map) => {
            for (k, v) in map {
                if k == "timestamp" {
                    continue;
                }
                let len = path.len();
                if len > 0 {
                    path.push('.');
                }
                path.push_str(k);
                flatten(v, path, sink);
                path.truncate(len);
            }
        }
        Value::Array(items) => {
            for (i, v) in items.iter().enumerate() {
                let len = path.len();
                let _ = write!(path, "[{i}]");
                flatten(v, path, sink);
                path.truncate(len);
            }
        }
        Value::Number(n) => sink(path, Leaf::Number(n.as_f64().unwrap_or(f64::NAN))),
        Value::Bool(b) => sink(path, Leaf::Number(if *b { 1.0 } else { 0.0 })),
        Value::Null => sink(path, Leaf::Number(f64::NAN)),
        Value::String(s) => sink(path, Leaf::Text(s)),
    }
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
                        " (after the data section: no message lost)"
                    } else {
                        ""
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
                    let v: Value =
                        serde_json::from_slice(&data).map_err(|source| RecorderError::Decode {
                            path: path.clone(),
                            topic: topic.clone(),
                            log_time_ns: t,
                            source,
                        })?;
                    d.columns.push(t, &v);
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
