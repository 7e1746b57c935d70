//! JSON messages flattened into column paths and leaves, within the depth and leaf limits.

use std::fmt::Write as _;

use serde::de::{DeserializeSeed, Deserializer, IgnoredAny, MapAccess, SeqAccess, Visitor};

use super::columns::{Leaf, LeafSink, LimitHit, PushError};
use super::options::ReadLimits;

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
    max_sequence: usize,
    hit: Option<LimitHit>,
}

impl<F: FnMut(&str, Leaf<'_>) -> Result<(), LimitHit>> Flatten<'_, '_, '_, F> {
    fn leaf<E: serde::de::Error>(self, leaf: Leaf<'_>) -> Result<(), E> {
        let b = self.budget;
        b.leaves += 1;
        b.bound(
            b.leaves,
            b.max_leaves,
            "leaves of a JSON message",
            "max_json_leaves",
        )?;
        (self.sink)(self.path, leaf).map_err(|hit| b.refuse(hit))
    }
}

impl Budget {
    fn refuse<E: serde::de::Error>(&mut self, hit: LimitHit) -> E {
        let e = E::custom(format!("{} over the limit of {}", hit.what, hit.limit));
        self.hit = Some(hit);
        e
    }

    /// Refuses `actual` (of `what`) over `limit`, the [`ReadLimits`] field `setting`.
    fn bound<E: serde::de::Error>(
        &mut self,
        actual: usize,
        limit: usize,
        what: &'static str,
        setting: &'static str,
    ) -> Result<(), E> {
        if actual > limit {
            return Err(self.refuse(LimitHit {
                what,
                actual: actual as u64,
                limit: limit as u64,
                setting,
            }));
        }
        Ok(())
    }

    fn enter<E: serde::de::Error>(&mut self) -> Result<(), E> {
        self.depth += 1;
        self.bound(
            self.depth,
            self.max_depth,
            "nesting depth of a JSON message",
            "max_json_depth",
        )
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
            if i >= budget.max_sequence {
                // One more element is there, or the array ends here: only its end is allowed.
                if seq.next_element::<IgnoredAny>()?.is_none() {
                    break;
                }
                return Err(budget.refuse(LimitHit {
                    what: "elements of a sequence",
                    actual: i as u64 + 1,
                    limit: budget.max_sequence as u64,
                    setting: "max_sequence_len",
                }));
            }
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
pub(crate) fn flatten_json(
    data: &[u8],
    limits: &ReadLimits,
    sink: &mut LeafSink<'_>,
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
        max_sequence: limits.max_sequence_len,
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
