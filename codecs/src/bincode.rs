//! bincode 2 (standard configuration: little-endian, variable-length integers) behind the
//! same two header octets as UPER: protocol version, then message id.
//!
//! bincode is unmaintained (RUSTSEC-2025-0141) and its 3.0.0 release is an empty
//! `compile_error!` tombstone, so the workspace pins `=2.0.1`; this codec stays behind the
//! `bincode` feature so that builds can leave it out.
//!
//! Bodies carry the wire integers of the model (the serde form of its types in a binary
//! format), so bincode holds exactly what UPER holds and every value is range-checked.

use core::marker::PhantomData;

use ::bincode::config::{self, Configuration, LittleEndian, Varint};
use ::bincode::error::DecodeError as BincodeError;
use coop_core::message::{AckMcm, Cam, Cpm, Denm, Mcm, Message, MessageKind, PROTOCOL_VERSION};
use serde::de::{Deserialize, DeserializeSeed, Deserializer};

use crate::codec::{check_expected, check_size};
use crate::error::field_path;
use crate::{Codec, CodecId, DecodeError, DecodeErrorKind};

/// The largest input accepted: far above any valid message (a CPM with 128 objects is
/// about 2.5 KiB), far below what a hostile length prefix could make a decoder allocate.
const MAX_INPUT: usize = 16 * 1024;

type Config = Configuration<LittleEndian, Varint, ::bincode::config::Limit<MAX_INPUT>>;

const CONFIG: Config = config::standard().with_limit::<MAX_INPUT>();

/// The bincode codec.
#[derive(Debug, Clone, Copy, Default)]
pub struct Bincode;

impl Bincode {
    /// The largest input the decoder accepts.
    pub const MAX_INPUT: usize = MAX_INPUT;
}

impl Codec for Bincode {
    fn id(&self) -> CodecId {
        CodecId::Bincode
    }

    fn encode_into(&self, message: &Message, out: &mut Vec<u8>) {
        out.push(PROTOCOL_VERSION);
        out.push(message.kind().id());
        let written = match message {
            Message::Cam(m) => ::bincode::serde::encode_into_std_write(m, out, CONFIG),
            Message::Denm(m) => ::bincode::serde::encode_into_std_write(m, out, CONFIG),
            Message::Cpm(m) => ::bincode::serde::encode_into_std_write(m, out, CONFIG),
            Message::Mcm(m) => ::bincode::serde::encode_into_std_write(m, out, CONFIG),
            Message::AckMcm(m) => ::bincode::serde::encode_into_std_write(m, out, CONFIG),
        };
        // Writing to a Vec cannot fail, the model's serde forms cannot fail, and the
        // limit only bounds decoding: bincode does not check it on encode.
        written.expect("bincode encoding of a coop message into a Vec");
    }

    fn decode_message(
        &self,
        bytes: &[u8],
        expected: Option<MessageKind>,
    ) -> Result<Message, DecodeError> {
        decode(bytes, expected)
    }
}

fn error(kind: DecodeErrorKind) -> DecodeError {
    DecodeError::new(CodecId::Bincode, kind)
}

fn decode(bytes: &[u8], expected: Option<MessageKind>) -> Result<Message, DecodeError> {
    check_size(CodecId::Bincode, bytes, MAX_INPUT)?;
    let [version, id, body @ ..] = bytes else {
        return Err(error(DecodeErrorKind::Truncated {
            field: "header".into(),
            at_bit: bytes.len() * 8,
        }));
    };
    if *version != PROTOCOL_VERSION {
        return Err(error(DecodeErrorKind::UnsupportedVersion {
            found: *version,
        }));
    }
    let kind = MessageKind::from_id(*id)
        .ok_or_else(|| error(DecodeErrorKind::UnknownMessageId { found: *id }))?;
    check_expected(CodecId::Bincode, expected, kind)?;
    match kind {
        MessageKind::Cam => body_of::<Cam>(kind, body).map(Message::Cam),
        MessageKind::Denm => body_of::<Denm>(kind, body).map(Message::Denm),
        MessageKind::Cpm => body_of::<Cpm>(kind, body).map(Message::Cpm),
        MessageKind::Mcm => body_of::<Mcm>(kind, body).map(Message::Mcm),
        MessageKind::AckMcm => body_of::<AckMcm>(kind, body).map(Message::AckMcm),
    }
}

fn body_of<T: for<'de> Deserialize<'de>>(kind: MessageKind, body: &[u8]) -> Result<T, DecodeError> {
    match ::bincode::serde::decode_from_slice::<T, _>(body, CONFIG) {
        Ok((message, read)) if read == body.len() => Ok(message),
        Ok((_, read)) => Err(error(DecodeErrorKind::TrailingBytes {
            extra: body.len() - read,
        })),
        Err(cause) => Err(error(kind_of(
            cause,
            path_of_error::<T>(kind, body),
            body.len(),
        ))),
    }
}

/// Where in `body` decoding fails: decoded again with path tracking, which costs too much
/// to pay on every message that decodes.
#[cold]
fn path_of_error<T: for<'de> Deserialize<'de>>(kind: MessageKind, body: &[u8]) -> String {
    let mut path = None;
    let seed = PathTracking {
        path: &mut path,
        _type: PhantomData::<T>,
    };
    let _ = ::bincode::serde::seed_decode_from_slice(seed, body, CONFIG);
    field_path(kind, path.as_deref().unwrap_or(""))
}

fn kind_of(cause: BincodeError, field: String, body_len: usize) -> DecodeErrorKind {
    match cause {
        BincodeError::UnexpectedEnd { .. } => DecodeErrorKind::Truncated {
            field,
            at_bit: (body_len + 2) * 8,
        },
        BincodeError::LimitExceeded => DecodeErrorKind::TooLarge {
            size: body_len + 2,
            limit: MAX_INPUT,
        },
        BincodeError::UnexpectedVariant { found, .. } => DecodeErrorKind::UnknownEnumValue {
            field,
            value: u64::from(found),
            at_bit: 0,
        },
        // What the model's serde forms refuse (ranges, sizes, variants).
        BincodeError::OtherString(reason) => DecodeErrorKind::Invalid { field, reason },
        other => DecodeErrorKind::Invalid {
            field,
            reason: other.to_string(),
        },
    }
}

/// Deserializes `T` while recording where in it an error happened (bincode itself does
/// not say): serde_path_to_error wraps the deserializer and the path lands in `path`.
struct PathTracking<'p, T> {
    path: &'p mut Option<String>,
    _type: PhantomData<T>,
}

impl<'de, T: Deserialize<'de>> DeserializeSeed<'de> for PathTracking<'_, T> {
    type Value = T;

    fn deserialize<D: Deserializer<'de>>(self, deserializer: D) -> Result<T, D::Error> {
        serde_path_to_error::deserialize(deserializer).map_err(|error| {
            *self.path = Some(error.path().to_string());
            error.into_inner()
        })
    }
}
