//! Decoded messages of one topic as columns, with the column limits checked as they grow.

use std::collections::HashMap;

use super::json::flatten_json;
use super::options::ReadLimits;

/// Which limit a message broke, before the reader names the file and the place: what a
/// [`LeafSink`] returns when it refuses a leaf. A [`MessageDecoder`](super::MessageDecoder)
/// stops there and returns it unchanged ([`DecodeError::Limit`](super::DecodeError::Limit)).
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct LimitHit {
    pub(crate) what: &'static str,
    pub(crate) actual: u64,
    pub(crate) limit: u64,
    pub(crate) setting: &'static str,
}

impl LimitHit {
    /// A sequence of `count` elements over [`ReadLimits::max_sequence_len`], if it is: what a
    /// [`MessageDecoder`](super::MessageDecoder) checks on a sequence's count before it reads
    /// an element.
    pub fn sequence(count: u64, limits: &ReadLimits) -> Result<(), LimitHit> {
        if count > limits.max_sequence_len as u64 {
            return Err(LimitHit {
                what: "elements of a sequence",
                actual: count,
                limit: limits.max_sequence_len as u64,
                setting: "max_sequence_len",
            });
        }
        Ok(())
    }

    /// The [`ReadLimits`] field that was hit, e.g. `"max_string_bytes"`.
    pub fn setting(&self) -> &'static str {
        self.setting
    }
}

/// One value of a message on its way into [`Columns`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Leaf<'a> {
    /// A number (booleans are 0/1, `null` is NaN): a numeric column.
    Number(f64),
    /// A string: a text column.
    Text(&'a str),
}

/// Where a message's leaves go, each with its column path (`force.z`, `position[2]`). It
/// refuses a leaf that would break a column limit; the decoder must then stop.
pub type LeafSink<'s> = dyn FnMut(&str, Leaf<'_>) -> Result<(), LimitHit> + 's;

/// Why [`Columns::push`] refused a message.
#[derive(Debug)]
pub(crate) enum PushError {
    Json(serde_json::Error),
    Limit(LimitHit),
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
    pub(crate) fn cells(&self) -> u64 {
        self.t_ns.len() as u64 * (self.numeric.len() + self.text.len()) as u64
    }

    #[cfg(test)]
    fn push(&mut self, t_ns: u64, json: &[u8]) -> Result<(), PushError> {
        self.push_limited(t_ns, json, &ReadLimits::default(), RowCaps::NONE)
            .map(|_| ())
    }

    /// Appends one message as a row, within `caps`; returns its decoded bytes.
    pub(crate) fn push_limited(
        &mut self,
        t_ns: u64,
        json: &[u8],
        limits: &ReadLimits,
        caps: RowCaps,
    ) -> Result<u64, PushError> {
        self.push_with(t_ns, limits, caps, |sink| flatten_json(json, limits, sink))
    }

    /// Appends one row whose leaves `fill` hands to its sink (a JSON walk, a decoded CDR
    /// message), and returns its decoded bytes (8 per number, a string's length). The sink
    /// refuses, before copying anything, a new column over the column limits or `caps.cells`
    /// (a new column costs a value per earlier row), a string over
    /// [`ReadLimits::max_string_bytes`], and a leaf that brings the row's decoded bytes over
    /// [`ReadLimits::max_message_decoded_bytes`] or `caps.bytes`.
    pub(crate) fn push_with<E>(
        &mut self,
        t_ns: u64,
        limits: &ReadLimits,
        caps: RowCaps,
        fill: impl FnOnce(&mut LeafSink<'_>) -> Result<(), E>,
    ) -> Result<u64, E> {
        let max_cells = caps.cells;
        let mut decoded = 0u64;
        let row = self.t_ns.len();
        let result = fill(&mut |p, leaf| {
            let size = match leaf {
                Leaf::Number(_) => 8,
                Leaf::Text(s) => {
                    if s.len() > limits.max_string_bytes {
                        return Err(LimitHit {
                            what: "length of a string (bytes)",
                            actual: s.len() as u64,
                            limit: limits.max_string_bytes as u64,
                            setting: "max_string_bytes",
                        });
                    }
                    s.len() as u64
                }
            };
            decoded += size;
            if decoded > limits.max_message_decoded_bytes {
                return Err(LimitHit {
                    what: "decoded bytes of the message",
                    actual: decoded,
                    limit: limits.max_message_decoded_bytes,
                    setting: "max_message_decoded_bytes",
                });
            }
            if decoded > caps.bytes {
                return Err(LimitHit {
                    what: "decoded bytes (all messages, all topics)",
                    actual: caps.bytes_used + decoded,
                    limit: caps.bytes_used + caps.bytes,
                    setting: caps.bytes_setting,
                });
            }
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
        result.map(|()| decoded)
    }
}

/// What is left of a read's budgets for one row: decoded values (rows x columns) of the topic
/// after the push, and decoded bytes of the row, with how much of the latter the read used
/// already and the [`ReadLimits`] field that set it (for the error).
#[derive(Debug, Clone, Copy)]
pub(crate) struct RowCaps {
    pub(crate) cells: u64,
    pub(crate) bytes: u64,
    pub(crate) bytes_used: u64,
    pub(crate) bytes_setting: &'static str,
}

impl RowCaps {
    /// No caps beyond the per-message limits.
    #[cfg(test)]
    const NONE: RowCaps = RowCaps {
        cells: u64::MAX,
        bytes: u64::MAX,
        bytes_used: 0,
        bytes_setting: "max_decoded_bytes",
    };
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
