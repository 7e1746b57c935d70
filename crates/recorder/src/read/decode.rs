//! How a channel's messages become columns: the project's JSON, or a [`MessageDecoder`] of
//! another encoding that a crate beyond this one provides (the CDR of ROS 2 bags in `tg-ros`).

use super::columns::{LeafSink, LimitHit};
use super::options::ReadLimits;

/// A message encoding the reader decodes besides JSON, handed to
/// [`Reader::decoders`](super::Reader::decoders).
///
/// The decoder hands every leaf of a message to the sink with its column path, in the layout
/// of [`Columns`](super::Columns) (`header.stamp.sec`, `position[2]`); the reader bounds the
/// columns, the strings and the decoded bytes as it does for JSON. The decoder itself must
/// allocate nothing for what the message claims: it refuses a sequence whose count is over
/// [`ReadLimits::max_sequence_len`] before reading it ([`LimitHit::sequence`]), and hands
/// strings to the sink borrowed from `data`.
pub trait MessageDecoder: std::fmt::Debug {
    /// Whether this decoder reads the messages of a channel with this message encoding and
    /// schema name.
    fn accepts(&self, message_encoding: &str, schema_name: &str) -> bool;

    /// Decodes one message into `sink`.
    ///
    /// # Errors
    /// [`DecodeError::Invalid`] when the bytes are not a message of the schema (the reader
    /// reports it as [`RecorderError::MessageDecode`](crate::RecorderError::MessageDecode),
    /// naming the file, topic and log time); [`DecodeError::Limit`] with the sink's refusal,
    /// unchanged.
    fn decode(
        &self,
        data: &[u8],
        limits: &ReadLimits,
        sink: &mut LeafSink<'_>,
    ) -> Result<(), DecodeError>;
}

/// Why a [`MessageDecoder`] stopped.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum DecodeError {
    /// The message is not what its schema says; the text says why.
    Invalid(String),
    /// The sink refused a leaf: a column limit of the read.
    Limit(LimitHit),
}

impl From<LimitHit> for DecodeError {
    fn from(hit: LimitHit) -> Self {
        DecodeError::Limit(hit)
    }
}

/// How the reader decodes one channel.
#[derive(Debug, Clone, Copy)]
pub(crate) enum Decoder<'d> {
    /// The project's messages (`json`).
    Json,
    /// Another encoding, by the first decoder that accepts it.
    Other(&'d dyn MessageDecoder),
}

impl<'d> Decoder<'d> {
    /// The decoder of a channel, if any reads it.
    pub(crate) fn of(
        message_encoding: &str,
        schema_name: &str,
        decoders: &[&'d dyn MessageDecoder],
    ) -> Option<Self> {
        if message_encoding == "json" {
            return Some(Decoder::Json);
        }
        decoders
            .iter()
            .find(|d| d.accepts(message_encoding, schema_name))
            .map(|d| Decoder::Other(*d))
    }
}
