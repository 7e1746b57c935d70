//! ROS 2 message definitions in CDR: `builtin_interfaces/msg/Time`, `std_msgs/msg/Header` and
//! `sensor_msgs/msg/JointState`, as a Kinova arm's driver publishes them (`kinova-ros`: joint
//! torques in `effort`), with the decoder that turns them into a recording's columns
//! ([`JointStateDecoder`]).
//!
//! The messages are decoded with `cdr-encoding` (RustDDS's serde CDR). A live ROS 2 node reads
//! and writes the same types.

use std::fmt::Write as _;

use byteorder::{BigEndian, LittleEndian};
use serde::{Deserialize, Serialize};
use tg_recorder::read::{DecodeError, Leaf, LeafSink, LimitHit, MessageDecoder};
use tg_recorder::ReadLimits;

/// The ROS 2 schema name of joint states.
pub const SCHEMA_JOINT_STATE: &str = "sensor_msgs/msg/JointState";
/// The MCAP message encoding of ROS 2 messages.
pub const ENCODING_CDR: &str = "cdr";

/// `builtin_interfaces/msg/Time`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
pub struct Time {
    /// Seconds.
    pub sec: i32,
    /// Nanoseconds within the second.
    pub nanosec: u32,
}

impl Time {
    /// The stamp in ns since its epoch, `None` before it (a negative time).
    pub fn to_ns(self) -> Option<u64> {
        let ns = i64::from(self.sec) * 1_000_000_000 + i64::from(self.nanosec);
        u64::try_from(ns).ok()
    }

    /// A stamp from ns; saturates past 2038 (ROS 2's `int32` seconds).
    pub fn from_ns(ns: u64) -> Self {
        Time {
            sec: i32::try_from(ns / 1_000_000_000).unwrap_or(i32::MAX),
            nanosec: (ns % 1_000_000_000) as u32,
        }
    }
}

/// `std_msgs/msg/Header`.
#[derive(Debug, Clone, PartialEq, Eq, Default, Serialize, Deserialize)]
pub struct Header {
    /// When the data was taken.
    pub stamp: Time,
    /// The frame the data is in (empty for joint states).
    pub frame_id: String,
}

/// `sensor_msgs/msg/JointState`: per named joint, position (rad), velocity (rad/s) and effort
/// (N m for revolute joints; the Kinova driver puts the measured joint torques there). Each array
/// is either empty or as long as `name`.
///
/// ```
/// use tg_ros::msg::{JointState, Header};
/// let msg = JointState {
///     header: Header::default(),
///     name: vec!["j1".into()],
///     position: vec![0.5],
///     velocity: vec![0.0],
///     effort: vec![-1.25],
/// };
/// let cdr = msg.to_cdr();
/// assert_eq!(&cdr[..4], &[0, 1, 0, 0]); // CDR little endian
/// assert_eq!(JointState::from_cdr(&cdr).unwrap(), msg);
/// ```
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
pub struct JointState {
    /// Stamp and frame.
    pub header: Header,
    /// Joint names.
    pub name: Vec<String>,
    /// Positions.
    pub position: Vec<f64>,
    /// Velocities.
    pub velocity: Vec<f64>,
    /// Efforts.
    pub effort: Vec<f64>,
}

impl JointState {
    /// Decodes a CDR message as ROS 2 writes it: a 4-byte encapsulation header (representation
    /// `0x0000` CDR big endian or `0x0001` little endian, then two option bytes), then the
    /// plain-CDR body, aligned from its own start.
    ///
    /// # Errors
    /// A message shorter than its header, another representation (XCDR2, parameter lists), or
    /// a body that is not a JointState; the text says which.
    pub fn from_cdr(data: &[u8]) -> Result<Self, String> {
        if data.len() < 4 {
            return Err(format!(
                "{} bytes, fewer than the 4-byte CDR encapsulation header",
                data.len()
            ));
        }
        let body = &data[4..];
        let decoded = match (data[0], data[1]) {
            (0, 0) => cdr_encoding::from_bytes::<JointState, BigEndian>(body),
            (0, 1) => cdr_encoding::from_bytes::<JointState, LittleEndian>(body),
            (a, b) => {
                return Err(format!(
                    "CDR representation {a:#04x}{b:02x} is not plain CDR (0x0000 or 0x0001)"
                ))
            }
        };
        decoded
            .map(|(msg, _)| msg)
            .map_err(|e| format!("not a sensor_msgs/msg/JointState in CDR: {e}"))
    }

    /// Encodes as ROS 2 does: CDR little endian with its encapsulation header.
    pub fn to_cdr(&self) -> Vec<u8> {
        let mut out = vec![0, 1, 0, 0];
        // Serialising owned strings and f64 vectors into a Vec cannot fail.
        out.extend(
            cdr_encoding::to_vec::<JointState, LittleEndian>(self)
                .expect("a JointState always serialises"),
        );
        out
    }

    /// Hands every field to `sink` as a column path and a value, in the layout of a
    /// recording's columns: `header.stamp.sec`, `header.stamp.nanosec`, `header.frame_id`,
    /// `name[i]`, `position[i]`, `velocity[i]`, `effort[i]`.
    ///
    /// # Errors
    /// The sink's refusal (a column limit of the read), unchanged.
    pub fn leaves(&self, sink: &mut LeafSink<'_>) -> Result<(), tg_recorder::read::LimitHit> {
        sink(
            "header.stamp.sec",
            Leaf::Number(f64::from(self.header.stamp.sec)),
        )?;
        sink(
            "header.stamp.nanosec",
            Leaf::Number(f64::from(self.header.stamp.nanosec)),
        )?;
        sink("header.frame_id", Leaf::Text(&self.header.frame_id))?;
        let mut path = String::with_capacity(16);
        for (i, n) in self.name.iter().enumerate() {
            path.clear();
            let _ = write!(path, "name[{i}]");
            sink(&path, Leaf::Text(n))?;
        }
        for (field, values) in [
            ("position", &self.position),
            ("velocity", &self.velocity),
            ("effort", &self.effort),
        ] {
            for (i, v) in values.iter().enumerate() {
                path.clear();
                let _ = write!(path, "{field}[{i}]");
                sink(&path, Leaf::Number(*v))?;
            }
        }
        Ok(())
    }
}

/// The reader's decoder of CDR `sensor_msgs/msg/JointState` channels: each message into the
/// columns of [`JointState::leaves`], walked in place ([`walk_joint_state`]).
#[derive(Debug, Clone, Copy, Default)]
pub struct JointStateDecoder;

impl MessageDecoder for JointStateDecoder {
    fn accepts(&self, message_encoding: &str, schema_name: &str) -> bool {
        message_encoding == ENCODING_CDR && schema_name == SCHEMA_JOINT_STATE
    }

    fn decode(
        &self,
        data: &[u8],
        limits: &ReadLimits,
        sink: &mut LeafSink<'_>,
    ) -> Result<(), DecodeError> {
        walk_joint_state(data, limits, sink)
    }
}

/// Decodes a CDR `sensor_msgs/msg/JointState` (as [`JointState::from_cdr`] reads it) straight
/// into `sink`, in the layout of [`JointState::leaves`], without building the message: strings
/// are handed over borrowed from `data` (the sink bounds their length before copying them), and
/// a sequence's count is checked against [`ReadLimits::max_sequence_len`] before its first
/// element is read, so nothing is allocated for a length the message merely claims.
///
/// # Errors
/// [`DecodeError::Invalid`] for a message that is not a plain-CDR JointState (the text says
/// where it breaks); [`DecodeError::Limit`] for a sequence over the limit or the sink's refusal.
pub fn walk_joint_state(
    data: &[u8],
    limits: &ReadLimits,
    sink: &mut LeafSink<'_>,
) -> Result<(), DecodeError> {
    if data.len() < 4 {
        return Err(DecodeError::Invalid(format!(
            "{} bytes, fewer than the 4-byte CDR encapsulation header",
            data.len()
        )));
    }
    let little = match (data[0], data[1]) {
        (0, 0) => false,
        (0, 1) => true,
        (a, b) => {
            return Err(DecodeError::Invalid(format!(
                "CDR representation {a:#04x}{b:02x} is not plain CDR (0x0000 or 0x0001)"
            )))
        }
    };
    let mut c = Cdr {
        body: &data[4..],
        at: 0,
        little,
    };
    sink("header.stamp.sec", Leaf::Number(f64::from(c.u32()? as i32)))?;
    sink("header.stamp.nanosec", Leaf::Number(f64::from(c.u32()?)))?;
    sink("header.frame_id", Leaf::Text(c.string()?))?;
    let mut path = String::with_capacity(16);
    let count = c.count(limits)?;
    for i in 0..count {
        path.clear();
        let _ = write!(path, "name[{i}]");
        sink(&path, Leaf::Text(c.string()?))?;
    }
    for field in ["position", "velocity", "effort"] {
        let count = c.count(limits)?;
        for i in 0..count {
            path.clear();
            let _ = write!(path, "{field}[{i}]");
            sink(&path, Leaf::Number(c.f64()?))?;
        }
    }
    Ok(())
}

/// A plain-CDR body being read: primitives aligned to their size from the body's start, as
/// `cdr-encoding` (and ROS 2) align them.
struct Cdr<'a> {
    body: &'a [u8],
    at: usize,
    little: bool,
}

impl<'a> Cdr<'a> {
    fn take(&mut self, align: usize, n: usize) -> Result<&'a [u8], DecodeError> {
        let start = self.at.next_multiple_of(align);
        let end = start
            .checked_add(n)
            .filter(|&e| e <= self.body.len())
            .ok_or_else(|| {
                DecodeError::Invalid(format!(
                    "not a sensor_msgs/msg/JointState in CDR: {n} bytes wanted at byte {start} \
                     of a {}-byte body",
                    self.body.len()
                ))
            })?;
        self.at = end;
        Ok(&self.body[start..end])
    }

    fn u32(&mut self) -> Result<u32, DecodeError> {
        let b: [u8; 4] = self.take(4, 4)?.try_into().expect("4 bytes");
        Ok(if self.little {
            u32::from_le_bytes(b)
        } else {
            u32::from_be_bytes(b)
        })
    }

    fn f64(&mut self) -> Result<f64, DecodeError> {
        let b: [u8; 8] = self.take(8, 8)?.try_into().expect("8 bytes");
        Ok(if self.little {
            f64::from_le_bytes(b)
        } else {
            f64::from_be_bytes(b)
        })
    }

    /// A sequence's element count, within the limit.
    fn count(&mut self, limits: &ReadLimits) -> Result<u32, DecodeError> {
        let n = self.u32()?;
        LimitHit::sequence(u64::from(n), limits)?;
        Ok(n)
    }

    /// A string: its length (with the terminating NUL, which is dropped), then its bytes,
    /// which must be UTF-8.
    fn string(&mut self) -> Result<&'a str, DecodeError> {
        let len = self.u32()? as usize;
        let bytes = self.take(1, len)?;
        let text = bytes.split_last().map_or(bytes, |(_nul, text)| text);
        std::str::from_utf8(text).map_err(|e| {
            DecodeError::Invalid(format!(
                "not a sensor_msgs/msg/JointState in CDR: a string is not UTF-8: {e}"
            ))
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn msg() -> JointState {
        JointState {
            header: Header {
                stamp: Time {
                    sec: 1_765_324_800,
                    nanosec: 5,
                },
                frame_id: "base".into(),
            },
            name: vec!["a".into(), "bb".into()],
            position: vec![1.5, -2.0],
            velocity: vec![],
            effort: vec![0.25, 1e-300],
        }
    }

    #[test]
    fn cdr_round_trips_in_both_byte_orders() {
        let m = msg();
        let le = m.to_cdr();
        assert_eq!(JointState::from_cdr(&le).unwrap(), m);
        let mut be = vec![0, 0, 0, 0];
        be.extend(cdr_encoding::to_vec::<JointState, BigEndian>(&m).unwrap());
        assert_ne!(be[4..], le[4..]);
        assert_eq!(JointState::from_cdr(&be).unwrap(), m);
        // The body is aligned from its own start: sec (4), nanosec (4), then the frame id.
        assert_eq!(&le[4..8], &1_765_324_800i32.to_le_bytes());
    }

    #[test]
    fn bad_cdr_is_an_error_not_a_panic() {
        let le = msg().to_cdr();
        assert!(JointState::from_cdr(&le[..3])
            .unwrap_err()
            .contains("4-byte"));
        let mut xcdr2 = le.clone();
        xcdr2[1] = 0x07;
        assert!(JointState::from_cdr(&xcdr2)
            .unwrap_err()
            .contains("not plain CDR"));
        for cut in [5, 12, 20, le.len() - 1] {
            assert!(JointState::from_cdr(&le[..cut]).is_err(), "cut at {cut}");
        }
        // A sequence length far beyond the message.
        let mut huge = le.clone();
        let at: usize = 4 + 8 + 4 + 5; // after the stamp and "base\0"
        let at = at.next_multiple_of(4);
        huge[at..at + 4].copy_from_slice(&u32::MAX.to_le_bytes());
        assert!(JointState::from_cdr(&huge).is_err());
    }

    /// The leaves of `data` by the in-place walk, or its error text.
    fn walked(data: &[u8]) -> Result<Vec<String>, String> {
        let mut seen = Vec::new();
        walk_joint_state(data, &ReadLimits::default(), &mut |p, leaf| {
            seen.push(match leaf {
                Leaf::Number(v) => format!("{p}={v:?}"),
                Leaf::Text(s) => format!("{p}={s}"),
            });
            Ok(())
        })
        .map(|()| seen)
        .map_err(|e| format!("{e:?}"))
    }

    #[test]
    fn the_walk_reads_what_from_cdr_reads() {
        let mut odd = msg();
        odd.header.frame_id = "abcde".into(); // misaligns what follows
        odd.name = vec!["x".into(), "yz".into(), String::new()];
        odd.velocity = vec![f64::MAX, -0.0, 3.0];
        let empty = JointState::default();
        for m in [msg(), odd, empty] {
            let le = m.to_cdr();
            let mut be = vec![0, 0, 0, 0];
            be.extend(cdr_encoding::to_vec::<JointState, BigEndian>(&m).unwrap());
            for data in [le, be] {
                let mut want = Vec::new();
                JointState::from_cdr(&data)
                    .unwrap()
                    .leaves(&mut |p, leaf| {
                        want.push(match leaf {
                            Leaf::Number(v) => format!("{p}={v:?}"),
                            Leaf::Text(s) => format!("{p}={s}"),
                        });
                        Ok(())
                    })
                    .unwrap();
                assert_eq!(walked(&data).unwrap(), want);
                // Every cut that from_cdr refuses, the walk refuses too.
                for cut in 0..data.len() {
                    if JointState::from_cdr(&data[..cut]).is_err() {
                        assert!(walked(&data[..cut]).is_err(), "cut at {cut}");
                    }
                }
            }
        }
    }

    #[test]
    fn the_walk_refuses_a_sequence_count_over_the_limit() {
        let mut data = JointState::default().to_cdr();
        // stamp (8), frame id "" (4 + 1, padded to 12), then the name count.
        data.truncate(4 + 8 + 4 + 1);
        data.resize(4 + 16, 0);
        data.extend(100_001u32.to_le_bytes());
        let got = walk_joint_state(&data, &ReadLimits::default(), &mut |_, _| Ok(()));
        match got {
            Err(DecodeError::Limit(hit)) => assert_eq!(hit.setting(), "max_sequence_len"),
            other => panic!("expected a limit, got {other:?}"),
        }
    }

    #[test]
    fn stamps_in_ns() {
        let t = Time::from_ns(1_765_324_800_000_000_123);
        assert_eq!(t.to_ns(), Some(1_765_324_800_000_000_123));
        assert_eq!(
            Time {
                sec: -1,
                nanosec: 0
            }
            .to_ns(),
            None
        );
    }

    #[test]
    fn leaves_name_every_field_in_column_layout() {
        let mut seen = Vec::new();
        msg()
            .leaves(&mut |p, leaf| {
                seen.push(match leaf {
                    Leaf::Number(v) => format!("{p}={v:?}"),
                    Leaf::Text(s) => format!("{p}={s}"),
                });
                Ok(())
            })
            .unwrap();
        assert_eq!(
            seen,
            [
                "header.stamp.sec=1765324800.0",
                "header.stamp.nanosec=5.0",
                "header.frame_id=base",
                "name[0]=a",
                "name[1]=bb",
                "position[0]=1.5",
                "position[1]=-2.0",
                "effort[0]=0.25",
                "effort[1]=1e-300",
            ]
        );
        let decoder = JointStateDecoder;
        assert!(decoder.accepts("cdr", SCHEMA_JOINT_STATE));
        assert!(!decoder.accepts("json", SCHEMA_JOINT_STATE));
        assert!(!decoder.accepts("cdr", "std_msgs/msg/String"));
    }
}
