//! Reading recordings back: per-topic columns, metadata, and files cut short by a crash.

use std::collections::{BTreeMap, HashMap};
use std::fmt::Write as _;
use std::fs::File;
use std::io::{BufReader, Read, Seek, SeekFrom};
use std::path::{Path, PathBuf};

use mcap::records::Record;
use mcap::sans_io::{LinearReadEvent, LinearReader, LinearReaderOptions};
use mcap::McapError;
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

/// Bounds on what a file may make the reader allocate, checked before allocating, so that a
/// damaged or hostile file ends in [`RecorderError::LimitExceeded`] (or a [`Truncation`])
/// instead of an out-of-memory abort. The defaults are far above what the recorder writes
/// (1 MiB chunks, messages under 64 KiB, 100-odd leaves, depth 6); raise a field and call
/// [`read_recording_limited`] for larger foreign files. `docs/RELIABILITY.md` lists them.
///
/// ```
/// let mut limits = tg_recorder::ReadLimits::default();
/// limits.max_file_bytes = 1 << 40; // a 1 TiB recording
/// ```
#[derive(Debug, Clone, PartialEq, Eq)]
#[non_exhaustive]
pub struct ReadLimits {
    /// Largest file accepted, in bytes (default 16 GiB; a 300 s run at 1 kHz is about 0.3 GB).
    pub max_file_bytes: u64,
    /// Largest record accepted, in bytes: a message, schema, channel or metadata record, in or
    /// out of a chunk (default 64 MiB). Chunks themselves are streamed, so their size is only
    /// checked against the file size. This bounds the reader's buffers.
    pub max_record_bytes: u64,
    /// Deepest nesting of arrays and objects in a JSON message (default 64; serde_json stops
    /// at 128 anyway).
    pub max_json_depth: usize,
    /// Most leaves (numbers, strings, booleans, nulls) in one JSON message (default 100 000).
    pub max_json_leaves: usize,
    /// Most columns in one topic (default 10 000): every new leaf path is a column, and a
    /// column is back-filled with a value per earlier message.
    pub max_columns: usize,
    /// Longest column name (path in the message), in bytes (default 1024).
    pub max_column_name_bytes: usize,
    /// Most decoded values (rows x columns, all topics; default 2^30, 8 GiB of `f64`): bounds
    /// the decoded output when messages keep adding new fields.
    pub max_cells: u64,
    /// Most decoded values per byte of the file (default 16, and never below 2^20 in all):
    /// a small file whose every message adds a field would otherwise decode into
    /// rows x columns values, quadratic in its size. The recorder's files decode into about
    /// 0.12 value per byte (measured on a 300 s run); constant signals compress better and
    /// decode into more values per byte, so raise this for a file it refuses.
    /// The smaller of this and [`max_cells`](Self::max_cells) applies.
    pub max_cells_per_file_byte: u64,
}

impl Default for ReadLimits {
    fn default() -> Self {
        Self {
            max_file_bytes: 16 << 30,
            max_record_bytes: 64 << 20,
            max_json_depth: 64,
            max_json_leaves: 100_000,
            max_columns: 10_000,
            max_column_name_bytes: 1024,
            max_cells: 1 << 30,
            max_cells_per_file_byte: 16,
        }
    }
}

/// Which limit a message broke, before the reader names the file and the place.
#[derive(Debug, Clone, PartialEq, Eq)]
struct LimitHit {
    what: &'static str,
    actual: u64,
    limit: u64,
    setting: &'static str,
}

/// Why [`Columns::push`] refused a message.
#[derive(Debug)]
enum PushError {
    Json(serde_json::Error),
    Limit(LimitHit),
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

    /// Values held (rows x columns), what [`ReadLimits::max_cells`] bounds.
    fn cells(&self) -> u64 {
        self.t_ns.len() as u64 * (self.numeric.len() + self.text.len()) as u64
    }

    #[cfg(test)]
    fn push(&mut self, t_ns: u64, json: &[u8]) -> Result<(), PushError> {
        self.push_limited(t_ns, json, &ReadLimits::default(), u64::MAX)
    }

    /// Appends one message as a row. `max_cells` bounds [`cells`](Self::cells) after the
    /// push; it is checked before a new column is allocated (a new column costs a value per
    /// earlier row).
    fn push_limited(
        &mut self,
        t_ns: u64,
        json: &[u8],
        limits: &ReadLimits,
        max_cells: u64,
    ) -> Result<(), PushError> {
        self.push_with(t_ns, limits, max_cells, |sink| {
            flatten_json(json, limits, sink)
        })
    }

    /// Appends one row whose leaves `fill` hands to its sink (a JSON walk, a decoded CDR
    /// message), with the column limits of [`push_limited`](Self::push_limited).
    fn push_with<E>(
        &mut self,
        t_ns: u64,
        limits: &ReadLimits,
        max_cells: u64,
        fill: impl FnOnce(&mut dyn FnMut(&str, Leaf<'_>) -> Result<(), LimitHit>) -> Result<(), E>,
    ) -> Result<(), E> {
        let row = self.t_ns.len();
        let result = fill(&mut |p, leaf| {
            let slot = match self.index.get(p) {
                Some(s) => *s,
                None => {
                    let width = self.numeric.len() + self.text.len();
                    let hit = |what, actual: usize, limit: usize, setting| LimitHit {
                        what,
                        actual: actual as u64,
                        limit: limit as u64,
                        setting,
                    };
                    if width >= limits.max_columns {
                        return Err(hit(
                            "columns of the topic",
                            width + 1,
                            limits.max_columns,
                            "max_columns",
                        ));
                    }
                    if p.len() > limits.max_column_name_bytes {
                        return Err(hit(
                            "length of a field path (bytes)",
                            p.len(),
                            limits.max_column_name_bytes,
                            "max_column_name_bytes",
                        ));
                    }
                    let cells = (row as u64 + 1).saturating_mul(width as u64 + 1);
                    if cells > max_cells {
                        return Err(LimitHit {
                            what: "decoded values (rows x columns)",
                            actual: cells,
                            limit: max_cells,
                            setting: "max_cells",
                        });
                    }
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
            Ok(())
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

/// One value of a message on its way into [`Columns`].
pub(crate) enum Leaf<'a> {
    Number(f64),
    Text(&'a str),
}

/// Walks one JSON document and hands every leaf to `sink` with its path, without building a
/// `serde_json::Value` (that tree of maps and strings cost three quarters of the read time).
/// `budget` bounds the nesting depth and the leaf count; the sink may refuse a leaf too.
struct Flatten<'p, 's, 'b, F> {
    path: &'p mut String,
    sink: &'s mut F,
    budget: &'b mut Budget,
}

/// The running depth and leaf count of one message against their limits, and the limit that
/// stopped it (serde's error type carries only a message, so the typed cause waits here).
struct Budget {
    depth: usize,
    max_depth: usize,
    leaves: usize,
    max_leaves: usize,
    hit: Option<LimitHit>,
}

impl<F: FnMut(&str, Leaf<'_>) -> Result<(), LimitHit>> Flatten<'_, '_, '_, F> {
    fn leaf<E: serde::de::Error>(self, leaf: Leaf<'_>) -> Result<(), E> {
        let b = self.budget;
        b.leaves += 1;
        if b.leaves > b.max_leaves {
            return Err(b.refuse(LimitHit {
                what: "leaves of a JSON message",
                actual: b.leaves as u64,
                limit: b.max_leaves as u64,
                setting: "max_json_leaves",
            }));
        }
        (self.sink)(self.path, leaf).map_err(|hit| b.refuse(hit))
    }
}

impl Budget {
    fn refuse<E: serde::de::Error>(&mut self, hit: LimitHit) -> E {
        let e = E::custom(format!("{} over the limit of {}", hit.what, hit.limit));
        self.hit = Some(hit);
        e
    }

    fn enter<E: serde::de::Error>(&mut self) -> Result<(), E> {
        self.depth += 1;
        if self.depth > self.max_depth {
            return Err(self.refuse(LimitHit {
                what: "nesting depth of a JSON message",
                actual: self.depth as u64,
                limit: self.max_depth as u64,
                setting: "max_json_depth",
            }));
        }
        Ok(())
    }
}

impl<'de, F: FnMut(&str, Leaf<'_>) -> Result<(), LimitHit>> DeserializeSeed<'de>
    for Flatten<'_, '_, '_, F>
{
    type Value = ();
    fn deserialize<D: Deserializer<'de>>(self, d: D) -> Result<(), D::Error> {
        d.deserialize_any(self)
    }
}

impl<'de, F: FnMut(&str, Leaf<'_>) -> Result<(), LimitHit>> Visitor<'de>
    for Flatten<'_, '_, '_, F>
{
    type Value = ();

    fn expecting(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str("a JSON value")
    }
    fn visit_bool<E: serde::de::Error>(self, v: bool) -> Result<(), E> {
        self.leaf(Leaf::Number(if v { 1.0 } else { 0.0 }))
    }
    fn visit_i64<E: serde::de::Error>(self, v: i64) -> Result<(), E> {
        self.leaf(Leaf::Number(v as f64))
    }
    fn visit_u64<E: serde::de::Error>(self, v: u64) -> Result<(), E> {
        self.leaf(Leaf::Number(v as f64))
    }
    fn visit_f64<E: serde::de::Error>(self, v: f64) -> Result<(), E> {
        self.leaf(Leaf::Number(v))
    }
    fn visit_str<E: serde::de::Error>(self, v: &str) -> Result<(), E> {
        self.leaf(Leaf::Text(v))
    }
    fn visit_unit<E: serde::de::Error>(self) -> Result<(), E> {
        self.leaf(Leaf::Number(f64::NAN))
    }
    fn visit_seq<A: SeqAccess<'de>>(self, mut seq: A) -> Result<(), A::Error> {
        let Flatten { path, sink, budget } = self;
        budget.enter()?;
        let len = path.len();
        for i in 0.. {
            let _ = write!(path, "[{i}]");
            let more = seq.next_element_seed(Flatten {
                path: &mut *path,
                sink: &mut *sink,
                budget: &mut *budget,
            })?;
            path.truncate(len);
            if more.is_none() {
                break;
            }
        }
        budget.depth -= 1;
        Ok(())
    }
    fn visit_map<A: MapAccess<'de>>(self, mut map: A) -> Result<(), A::Error> {
        let Flatten { path, sink, budget } = self;
        budget.enter()?;
        let len = path.len();
        loop {
            if len > 0 {
                path.push('.');
            }
            let key_start = path.len();
            if map.next_key_seed(Key(&mut *path))?.is_none() {
                path.truncate(len);
                budget.depth -= 1;
                return Ok(());
            }
            if &path[key_start..] == "timestamp" {
                map.next_value::<IgnoredAny>()?;
            } else {
                map.next_value_seed(Flatten {
                    path: &mut *path,
                    sink: &mut *sink,
                    budget: &mut *budget,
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

/// Flattens one JSON message into `sink`, within `limits`.
fn flatten_json(
    data: &[u8],
    limits: &ReadLimits,
    sink: &mut dyn FnMut(&str, Leaf<'_>) -> Result<(), LimitHit>,
) -> Result<(), PushError> {
    let mut sink = sink;
    if data.len() as u64 > limits.max_record_bytes {
        return Err(PushError::Limit(LimitHit {
            what: "size of a JSON message (bytes)",
            actual: data.len() as u64,
            limit: limits.max_record_bytes,
            setting: "max_record_bytes",
        }));
    }
    let mut de = serde_json::Deserializer::from_slice(data);
    let mut path = String::with_capacity(64);
    let mut budget = Budget {
        depth: 0,
        max_depth: limits.max_json_depth,
        leaves: 0,
        max_leaves: limits.max_json_leaves,
        hit: None,
    };
    let result = Flatten {
        path: &mut path,
        sink: &mut sink,
        budget: &mut budget,
    }
    .deserialize(&mut de)
    .and_then(|()| de.end());
    match (result, budget.hit) {
        (Ok(()), _) => Ok(()),
        (Err(_), Some(hit)) => Err(PushError::Limit(hit)),
        (Err(e), None) => Err(PushError::Json(e)),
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

    /// What the timestamps count: the `run_info` record's `time_base` when the writer said
    /// (tg-recorder files do: "simulation time, ns", or a wall clock for estimates of real
    /// logs), else judged from the values: stamps after 2001 (above 1e18 ns) are a UNIX wall
    /// clock, as ROS bags have; smaller ones a clock that starts near zero.
    pub fn clock(&self) -> Clock {
        if let Some(base) = self
            .metadata
            .get(topics::RUN_INFO)
            .and_then(|m| m.get("time_base"))
        {
            if base.starts_with("simulation") {
                return Clock::Simulation;
            }
            if base.starts_with("wall") || base.starts_with("UNIX") {
                return Clock::Wall;
            }
        }
        match self.time_range_ns() {
            Some((a, _)) if a >= 1_000_000_000_000_000_000 => Clock::Wall,
            _ => Clock::Relative,
        }
    }

    /// A human-readable summary: topics with schema, encoding, count, rate and time range;
    /// metadata (long values shortened); truncation. This is what `tactile-grasp inspect`
    /// prints ([`summary_json`](Self::summary_json) is the machine form).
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
        let clock = self.clock();
        // Wall-clock stamps are shown from the first message, with its UTC date.
        let origin = match clock {
            Clock::Wall => self.time_range_ns().map_or(0, |(a, _)| a),
            _ => 0,
        };
        let secs = |t: u64| (t.saturating_sub(origin)) as f64 * 1e-9;
        match self.time_range_ns() {
            Some((a, b)) => {
                let what = match clock {
                    Clock::Simulation => "simulation time".to_string(),
                    Clock::Wall => format!("wall-clock time from {} UTC", utc(a)),
                    Clock::Relative => "log time".to_string(),
                };
                let _ = writeln!(
                    s,
                    "  {} messages, {what}: {:.3} s .. {:.3} s ({:.3} s)",
                    self.message_count(),
                    secs(a),
                    secs(b),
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
        let schema_width = self
            .topics
            .values()
            .map(|d| d.info.schema_name.len())
            .max()
            .unwrap_or(0)
            .max(6);
        for (topic, d) in &self.topics {
            let i = &d.info;
            let rate = i
                .rate_hz()
                .map(|r| format!("{r:8.1} Hz"))
                .unwrap_or_else(|| "       - Hz".into());
            let range = i
                .time_range_ns
                .map(|(a, b)| format!("{:.3} .. {:.3} s", secs(a), secs(b)))
                .unwrap_or_default();
            let readable = if i.decodable() {
                ""
            } else {
                "  (not decodable)"
            };
            let _ = writeln!(
                s,
                "    {topic:width$}  {:schema_width$}  {:5} {:>8} msgs {rate}  {range}{readable}",
                if i.schema_name.is_empty() {
                    "-"
                } else {
                    i.schema_name.as_str()
                },
                i.message_encoding,
                i.count
            );
        }
        for (name, entries) in &self.metadata {
            let _ = writeln!(s, "  metadata {name}:");
            for (k, v) in entries {
                let _ = writeln!(s, "    {k} = {}", one_line(v));
            }
        }
        s
    }

    /// The summary as JSON (`tactile-grasp inspect --json`): path, library, clock, time range,
    /// truncation, and per topic its schema, encodings, count, rate, time range, whether it is
    /// decodable, channel metadata; the metadata records in full.
    pub fn summary_json(&self) -> serde_json::Value {
        let topics: serde_json::Map<String, serde_json::Value> = self
            .topics
            .iter()
            .map(|(t, d)| {
                let i = &d.info;
                (
                    t.clone(),
                    serde_json::json!({
                        "schema_name": i.schema_name,
                        "schema_encoding": i.schema_encoding,
                        "message_encoding": i.message_encoding,
                        "count": i.count,
                        "rate_hz": i.rate_hz(),
                        "time_range_ns": i.time_range_ns.map(|(a, b)| [a, b]),
                        "decodable": i.decodable(),
                        "channel_metadata": i.channel_metadata,
                    }),
                )
            })
            .collect();
        serde_json::json!({
            "path": self.path.display().to_string(),
            "library": self.library,
            "clock": self.clock().name(),
            "messages": self.message_count(),
            "time_range_ns": self.time_range_ns().map(|(a, b)| [a, b]),
            "truncated": self.truncated.as_ref().map(|t| serde_json::json!({
                "reason": t.reason,
                "bytes_read": t.bytes_read,
                "after_data_end": t.after_data_end,
            })),
            "topics": topics,
            "metadata": self.metadata,
        })
    }
}

/// What a recording's timestamps count ([`Recording::clock`]).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Clock {
    /// Simulated time from the episode's start.
    Simulation,
    /// A UNIX wall clock (ns since 1970, UTC): ROS bags, estimates of real logs.
    Wall,
    /// Neither said nor recognisable: a clock starting near zero.
    Relative,
}

impl Clock {
    /// `"simulation"`, `"wall"` or `"relative"`.
    pub fn name(self) -> &'static str {
        match self {
            Clock::Simulation => "simulation",
            Clock::Wall => "wall",
            Clock::Relative => "relative",
        }
    }
}

/// A metadata value on one line: short single-line values as they are; a multi-line value
/// (TOML parameters) or a long one (a configuration dump) by its size, pointing to `--json`.
fn one_line(v: &str) -> String {
    let lines = v.lines().count();
    if lines > 1 {
        format!("({lines} lines; `inspect --json` shows them)")
    } else if v.chars().count() > 80 {
        format!(
            "({} characters; `inspect --json` shows it)",
            v.chars().count()
        )
    } else {
        v.to_string()
    }
}

/// `YYYY-MM-DD hh:mm:ss.sss` of a UNIX time in ns (proleptic Gregorian, UTC).
fn utc(t_ns: u64) -> String {
    let secs = t_ns / 1_000_000_000;
    let ms = (t_ns % 1_000_000_000) / 1_000_000;
    let days = (secs / 86_400) as i64;
    let rem = secs % 86_400;
    // Howard Hinnant's civil_from_days.
    let z = days + 719_468;
    let era = z.div_euclid(146_097);
    let doe = z - era * 146_097;
    let yoe = (doe - doe / 1460 + doe / 36_524 - doe / 146_096) / 365;
    let doy = doe - (365 * yoe + yoe / 4 - yoe / 100);
    let mp = (5 * doy + 2) / 153;
    let d = doy - (153 * mp + 2) / 5 + 1;
    let m = if mp < 10 { mp + 3 } else { mp - 9 };
    let y = yoe + era * 400 + i64::from(m <= 2);
    format!(
        "{y:04}-{m:02}-{d:02} {:02}:{:02}:{:02}.{ms:03}",
        rem / 3600,
        rem / 60 % 60,
        rem % 60
    )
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
    read_recording_limited(path, options, &ReadLimits::default())
}

/// Size of the pieces the file is read in: the reader's buffer grows with the data that is
/// actually there, never with a length the file merely claims.
const READ_PIECE: usize = 256 * 1024;

const OP_CHUNK: u8 = 0x06;
const OP_FOOTER: u8 = 0x02;

/// [`read_recording_with`] with explicit [`ReadLimits`], to read files larger than the
/// defaults allow.
///
/// Before the `mcap` crate sees a byte, the file must be a regular file within
/// [`ReadLimits::max_file_bytes`], and a walk over the top-level record headers (opcode u8 +
/// length u64 LE after the 8-byte magic, skipped with buffered seeks) checks every record
/// length against what is left of the file and every non-chunk record against
/// [`ReadLimits::max_record_bytes`]. A record claiming more than the file holds ends the
/// readable prefix (a [`Truncation`], as for a killed run); the `mcap` reader's own record
/// length limit bounds the records inside chunks. The file is streamed in pieces: memory is the
/// decoded columns plus about one chunk and one record.
///
/// # Errors
/// As [`read_recording`], plus [`RecorderError::NotAFile`] for a device, FIFO or directory and
/// [`RecorderError::LimitExceeded`] naming the file, the limit and the [`ReadLimits`] field.
pub fn read_recording_limited(
    path: impl AsRef<Path>,
    options: &ReadOptions,
    limits: &ReadLimits,
) -> Result<Recording, RecorderError> {
    let path = path.as_ref().to_path_buf();
    let mut rec = Recording {
        path: path.clone(),
        library: String::new(),
        metadata: BTreeMap::new(),
        topics: BTreeMap::new(),
        truncated: None,
    };
    // A rosbag2 directory: its split files, read one after the other into one recording.
    let is_dir = std::fs::metadata(&path).is_ok_and(|m| m.is_dir());
    let files = if is_dir {
        crate::ros2::bag_files(&path)?
    } else {
        vec![path.clone()]
    };
    let total: u64 = files
        .iter()
        .filter_map(|f| std::fs::metadata(f).ok())
        .map(|m| m.len())
        .sum();
    let mut budget = CellBudget::new(limits, total);
    for file in &files {
        let truncated = read_file_into(&mut rec, file, options, limits, &mut budget)?;
        if truncated.is_some() {
            rec.truncated = truncated;
            // The later splits would leave a hole in the time line; the reader stops here as
            // it does within a file.
            break;
        }
    }
    Ok(rec)
}

/// The decoded-values budget of a read: [`ReadLimits::max_cells`], or the per-byte limit of the
/// files' total size, whichever is smaller.
struct CellBudget {
    used: u64,
    max: u64,
    setting: &'static str,
}

impl CellBudget {
    fn new(limits: &ReadLimits, total_bytes: u64) -> Self {
        let by_size = limits
            .max_cells_per_file_byte
            .saturating_mul(total_bytes)
            .max(1 << 20);
        let (max, setting) = if limits.max_cells <= by_size {
            (limits.max_cells, "max_cells")
        } else {
            (by_size, "max_cells_per_file_byte")
        };
        CellBudget {
            used: 0,
            max,
            setting,
        }
    }
}

/// How a channel's messages become columns.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Decoder {
    Json,
    Ros2JointState,
}

impl Decoder {
    fn of(message_encoding: &str, schema_name: &str) -> Option<Self> {
        if message_encoding == "json" {
            Some(Decoder::Json)
        } else if crate::ros2::is_ros2_joint_state(message_encoding, schema_name) {
            Some(Decoder::Ros2JointState)
        } else {
            None
        }
    }
}

impl TopicInfo {
    /// Whether this reader can decode the topic's messages: JSON (the project's recordings)
    /// or CDR `sensor_msgs/msg/JointState` (ROS 2 bags). Others are only counted.
    pub fn decodable(&self) -> bool {
        Decoder::of(&self.message_encoding, &self.schema_name).is_some()
    }
}

/// Reads one MCAP file into `rec` (topics of the same name merge, for split bags), returning
/// where it stopped early.
fn read_file_into(
    rec: &mut Recording,
    path: &Path,
    options: &ReadOptions,
    limits: &ReadLimits,
    budget: &mut CellBudget,
) -> Result<Option<Truncation>, RecorderError> {
    let path = path.to_path_buf();
    let io = |action: &'static str, source| RecorderError::Io {
        action,
        path: path.clone(),
        source,
    };
    let (mut file, file_len) = tg_input::open_regular(&path, "recording").map_err(|e| match e {
        tg_input::InputFileError::NotARegularFile { path, kind, .. } => {
            RecorderError::NotAFile { path, kind }
        }
        tg_input::InputFileError::Io { source, .. } => io("open", source),
        other => io("open", std::io::Error::other(other.to_string())),
    })?;
    if file_len > limits.max_file_bytes {
        return Err(RecorderError::LimitExceeded {
            path,
            what: "file size (bytes)".into(),
            actual: file_len,
            limit: limits.max_file_bytes,
            setting: "max_file_bytes",
        });
    }
    let mut head = [0u8; 16];
    let got = file
        .by_ref()
        .take(16)
        .read(&mut head)
        .map_err(|e| io("read", e))?;
    crate::ros2::check_not_foreign_bag(&path, &head[..got])?;
    let scan = scan_records(&mut file, file_len, limits).map_err(|e| match e {
        ScanError::Io(e) => io("read", e),
        ScanError::TooLarge {
            offset,
            opcode,
            len,
        } => RecorderError::LimitExceeded {
            path: path.clone(),
            what: format!("record at byte {offset} (opcode {opcode:#04x}) length (bytes)"),
            actual: len,
            limit: limits.max_record_bytes,
            setting: "max_record_bytes",
        },
    })?;
    file.seek(SeekFrom::Start(0)).map_err(|e| io("read", e))?;
    let mut file = file.take(scan.end);
    let mut reader = LinearReader::new_with_options(
        LinearReaderOptions::default()
            .with_validate_chunk_crcs(true)
            .with_validate_data_section_crc(false)
            .with_record_length_limit(
                usize::try_from(limits.max_record_bytes).unwrap_or(usize::MAX),
            ),
    );
    let mut schemas: HashMap<u16, (String, String)> = HashMap::new();
    let mut channels: HashMap<u16, (String, Option<Decoder>)> = HashMap::new();
    let mut bytes_read = 0u64;
    let mut seen_header = false;
    let mut seen_data_end = false;
    let max_cells = budget.max;
    let cells_setting = budget.setting;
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
            Some(Err(McapError::RecordTooLarge { opcode, len })) => {
                return Err(RecorderError::LimitExceeded {
                    path,
                    what: format!(
                        "record (opcode {opcode:#04x}) before byte {bytes_read} length (bytes)"
                    ),
                    actual: len,
                    limit: limits.max_record_bytes,
                    setting: "max_record_bytes",
                });
            }
            Some(Err(McapError::ChunkTooLarge(len))) => {
                return Err(RecorderError::LimitExceeded {
                    path,
                    what: format!("chunk before byte {bytes_read} buffered data (bytes)"),
                    actual: len,
                    limit: limits.max_record_bytes,
                    setting: "max_record_bytes",
                });
            }
            Some(Err(McapError::UnexpectedEof)) if bytes_read == scan.end => {
                break Some(
                    scan.stop
                        .clone()
                        .unwrap_or_else(|| McapError::UnexpectedEof.to_string()),
                )
            }
            Some(Err(e)) => break Some(e.to_string()),
        };
        let (opcode, data) = match event {
            LinearReadEvent::ReadRequest(n) => {
                let got = file
                    .read(reader.insert(n.min(READ_PIECE)))
                    .map_err(|e| io("read", e))?;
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
                if rec.library.is_empty() {
                    rec.library = h.library;
                }
            }
            Record::Schema { header, .. } => {
                schemas.insert(header.id, (header.name, header.encoding));
            }
            Record::Channel(c) => {
                let (schema_name, schema_encoding) =
                    schemas.get(&c.schema_id).cloned().unwrap_or_default();
                let decoder =
                    Decoder::of(&c.message_encoding, &schema_name).filter(|_| wanted(&c.topic));
                channels.insert(c.id, (c.topic.clone(), decoder));
                rec.topics
                    .entry(c.topic.clone())
                    .or_insert_with(|| TopicData {
                        info: TopicInfo {
                            topic: c.topic.clone(),
                            schema_name,
                            schema_encoding,
                            decoded: decoder.is_some(),
                            message_encoding: c.message_encoding,
                            channel_metadata: c.metadata,
                            count: 0,
                            time_range_ns: None,
                        },
                        columns: Columns::default(),
                    });
            }
            Record::Message { header, data } => {
                let Some((topic, decoder)) = channels.get(&header.channel_id) else {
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
                // A split bag's channel of the same topic but another encoding is not mixed in.
                let Some(decoder) = decoder.filter(|_| d.info.decoded) else {
                    continue;
                };
                let before = d.columns.cells();
                let cap = max_cells.saturating_sub(budget.used - before);
                let pushed = match decoder {
                    Decoder::Json => d.columns.push_limited(t, &data, limits, cap),
                    Decoder::Ros2JointState => {
                        let msg = crate::ros2::JointState::from_cdr(&data).map_err(|reason| {
                            RecorderError::CdrDecode {
                                path: path.clone(),
                                topic: topic.clone(),
                                log_time_ns: t,
                                reason,
                            }
                        })?;
                        d.columns
                            .push_with(t, limits, cap, |sink| msg.leaves(sink))
                            .map_err(PushError::Limit)
                    }
                };
                match pushed {
                    Ok(()) => {}
                    Err(PushError::Json(source)) => {
                        return Err(RecorderError::Decode {
                            path: path.clone(),
                            topic: topic.clone(),
                            log_time_ns: t,
                            source,
                        })
                    }
                    Err(PushError::Limit(mut hit)) => {
                        if hit.setting == "max_cells" {
                            hit.setting = cells_setting;
                        }
                        return Err(RecorderError::LimitExceeded {
                            path: path.clone(),
                            what: format!(
                                "topic {topic}, message at log time {t} ns: {}",
                                hit.what
                            ),
                            actual: hit.actual,
                            limit: hit.limit,
                            setting: hit.setting,
                        });
                    }
                }
                budget.used = budget.used - before + d.columns.cells();
                if budget.used > max_cells {
                    return Err(RecorderError::LimitExceeded {
                        path: path.clone(),
                        what: format!(
                            "topic {topic}, message at log time {t} ns: decoded values (rows x columns, all topics)"
                        ),
                        actual: budget.used,
                        limit: max_cells,
                        setting: cells_setting,
                    });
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
    Ok(stop.map(|reason| Truncation {
        reason,
        bytes_read,
        after_data_end: seen_data_end,
    }))
}

/// The readable prefix of a file by its top-level record headers.
#[derive(Debug)]
struct Scan {
    /// Where the first record that does not fit in the file starts (else the file length).
    end: u64,
    /// Why the prefix ends early, if it does.
    stop: Option<String>,
}

#[derive(Debug)]
enum ScanError {
    Io(std::io::Error),
    TooLarge { offset: u64, opcode: u8, len: u64 },
}

/// Walks the top-level records: opcode u8 + length u64 LE, from byte 8 (after the magic) to
/// the footer. Not a parser: it only checks each length against the bytes left in the file
/// and, for records the `mcap` reader loads whole (all but chunks), against
/// [`ReadLimits::max_record_bytes`]. Checking the magic and the contents is the reader's job.
fn scan_records(file: &mut File, file_len: u64, limits: &ReadLimits) -> Result<Scan, ScanError> {
    const MAGIC_LEN: u64 = 8;
    const HEADER_LEN: u64 = 9;
    let mut r = BufReader::with_capacity(64 * 1024, &*file);
    let mut pos = MAGIC_LEN;
    r.seek(SeekFrom::Start(pos)).map_err(ScanError::Io)?;
    while pos + HEADER_LEN <= file_len {
        let mut h = [0u8; HEADER_LEN as usize];
        r.read_exact(&mut h).map_err(ScanError::Io)?;
        let opcode = h[0];
        let len = u64::from_le_bytes(h[1..].try_into().expect("8 bytes"));
        let left = file_len - pos - HEADER_LEN;
        if len > left {
            let what = if opcode == OP_CHUNK {
                "chunk"
            } else {
                "record"
            };
            return Ok(Scan {
                end: pos,
                stop: Some(format!(
                    "{what} at byte {pos} (opcode {opcode:#04x}) claims {len} bytes, but the file \
                     has {left} left: the file was cut short (a killed writer) or is damaged"
                )),
            });
        }
        if opcode != OP_CHUNK && len > limits.max_record_bytes {
            return Err(ScanError::TooLarge {
                offset: pos,
                opcode,
                len,
            });
        }
        if opcode == OP_FOOTER {
            break; // followed by the end magic only
        }
        let body_start = pos + HEADER_LEN;
        let mut consumed = 0u64;
        if opcode == OP_CHUNK {
            let (read, damage) = scan_chunk(&mut r, body_start, len, limits)?;
            consumed = read;
            if let Some(reason) = damage {
                return Ok(Scan {
                    end: pos,
                    stop: Some(reason),
                });
            }
        }
        // len <= left < file_len <= i64::MAX for any real file.
        let skip = i64::try_from(len - consumed)
            .map_err(|_| ScanError::Io(std::io::Error::other("length")))?;
        r.seek_relative(skip).map_err(ScanError::Io)?;
        pos = body_start + len;
    }
    Ok(Scan {
        end: file_len,
        stop: None,
    })
}

/// Checks a chunk's header, and the records of an uncompressed chunk: the `mcap` reader
/// trusts those lengths (a record longer than what is left of the chunk panics it with an
/// overflow). Compressed chunks' records are bounded by the reader's record limit and by the
/// decompressed size. Returns the bytes of the chunk body read, and why the chunk is damaged.
fn scan_chunk(
    r: &mut BufReader<&File>,
    start: u64,
    len: u64,
    limits: &ReadLimits,
) -> Result<(u64, Option<String>), ScanError> {
    // message start and end time, uncompressed size, uncompressed crc, compression length.
    const FIXED: u64 = 8 + 8 + 8 + 4 + 4;
    let damaged = |what: String| format!("chunk at byte {}: {what}", start - 9);
    if len < FIXED + 8 {
        return Ok((
            0,
            Some(damaged(format!("{len} bytes are too few for a header"))),
        ));
    }
    let mut fixed = [0u8; FIXED as usize];
    r.read_exact(&mut fixed).map_err(ScanError::Io)?;
    let compression_len = u64::from(u32::from_le_bytes(fixed[28..32].try_into().expect("4")));
    if FIXED + compression_len + 8 > len {
        return Ok((
            FIXED,
            Some(damaged(format!(
                "its compression name claims {compression_len} bytes of a {len}-byte chunk"
            ))),
        ));
    }
    // Only the empty name (uncompressed) matters here; others are skipped unread.
    r.seek_relative(compression_len as i64)
        .map_err(ScanError::Io)?;
    let mut size = [0u8; 8];
    r.read_exact(&mut size).map_err(ScanError::Io)?;
    let compressed_size = u64::from_le_bytes(size);
    let mut read = FIXED + compression_len + 8;
    let records_left = len - read;
    if compressed_size > records_left {
        return Ok((
            read,
            Some(damaged(format!(
                "it claims {compressed_size} bytes of records, {records_left} are there"
            ))),
        ));
    }
    if compression_len > 0 {
        return Ok((read, None));
    }
    let mut left = compressed_size;
    while left > 0 {
        let at = start + read;
        if left < 9 {
            return Ok((
                read,
                Some(damaged(format!("{left} stray bytes after its last record"))),
            ));
        }
        let mut h = [0u8; 9];
        r.read_exact(&mut h).map_err(ScanError::Io)?;
        read += 9;
        let inner = u64::from_le_bytes(h[1..].try_into().expect("8 bytes"));
        if inner > limits.max_record_bytes {
            return Err(ScanError::TooLarge {
                offset: at,
                opcode: h[0],
                len: inner,
            });
        }
        if inner > left - 9 {
            return Ok((
                read,
                Some(damaged(format!(
                    "the record at byte {at} (opcode {:#04x}) claims {inner} bytes, the chunk has {} left",
                    h[0],
                    left - 9
                ))),
            ));
        }
        r.seek_relative(inner as i64).map_err(ScanError::Io)?;
        read += inner;
        left -= 9 + inner;
    }
    Ok((read, None))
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

    /// Reads the free-motion samples of a recording, decoding only `/joint_states` and
    /// `/joint_torques`: on a long run that is about half the memory of
    /// [`read_recording`] + [`from_recording`](Self::from_recording), which decodes every topic.
    ///
    /// # Errors
    /// As [`read_recording`] and [`from_recording`](Self::from_recording).
    pub fn read(path: impl AsRef<Path>) -> Result<Self, RecorderError> {
        let options = ReadOptions {
            decode: true,
            topics: Some(vec![
                topics::JOINT_STATES.to_string(),
                topics::JOINT_TORQUES.to_string(),
            ]),
        };
        Self::from_recording(&read_recording_with(path, &options)?)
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
        // Borrowed, not copied: each column of a long run is megabytes.
        fn column(
            cols: &Columns,
            field: String,
            missing: impl FnOnce(String) -> RecorderError,
        ) -> Result<&[f64], RecorderError> {
            cols.get(&field)
                .ok_or_else(|| missing(format!("missing field {field}")))
        }
        let js_missing = |m| bad(topics::JOINT_STATES, m);
        let jt_missing = |m| bad(topics::JOINT_TORQUES, m);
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
            q.push(column(c, format!("joints[{i}].position"), js_missing)?);
            qd.push(column(c, format!("joints[{i}].velocity"), js_missing)?);
            tau.push(match torques {
                None => column(c, format!("joints[{i}].effort"), js_missing)?,
                Some(jt) => column(jt, format!("measured[{i}]"), jt_missing)?,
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
    fn utc_dates() {
        assert_eq!(utc(0), "1970-01-01 00:00:00.000");
        // 2024-02-29 12:34:56.789 UTC
        assert_eq!(utc(1_709_210_096_789_000_000), "2024-02-29 12:34:56.789");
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
