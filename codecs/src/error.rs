//! What a decoder says about input it refuses.

use coop_core::message::MessageKind;

use crate::CodecId;

/// Input that is not exactly one valid message, with the codec that refused it.
///
/// Boxed, so that the `Result` of every field a decoder reads stays two words wide: the
/// error path is rare, the success path is every message.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("{}: {}", .0.0, .0.1)]
pub struct DecodeError(Box<(CodecId, DecodeErrorKind)>);

impl DecodeError {
    #[cold]
    pub(crate) fn new(codec: CodecId, kind: DecodeErrorKind) -> Self {
        Self(Box::new((codec, kind)))
    }

    /// The codec that refused the input.
    pub fn codec(&self) -> CodecId {
        self.0.0
    }

    /// What is wrong, and where.
    pub fn kind(&self) -> &DecodeErrorKind {
        &self.0.1
    }

    /// The same error raised inside `component`: its field path gains that prefix.
    /// Decoders name components on the way out of an error, so that reading a valid
    /// message keeps no path at all.
    #[cfg(any(feature = "uper", feature = "cdr"))]
    #[cold]
    pub(crate) fn within(mut self, component: &str) -> Self {
        if let Some(field) = self.0.1.field_mut() {
            *field = format!("{component}.{field}");
        }
        self
    }
}

/// Names the component an error came from: `read(r).map_err(within("motion"))`. The path
/// is built on the error path only.
#[cfg(any(feature = "uper", feature = "cdr"))]
pub(crate) fn within(component: &'static str) -> impl FnOnce(DecodeError) -> DecodeError {
    move |error| error.within(component)
}

/// Names the element of a sequence an error came from:
/// `read_object(r).map_err(within_element("perceived_objects", 3))` gives
/// `perceived_objects[3].distance`, as JSON's paths do.
#[cfg(any(feature = "uper", feature = "cdr"))]
pub(crate) fn within_element(
    sequence: &'static str,
    index: usize,
) -> impl FnOnce(DecodeError) -> DecodeError {
    move |error| error.within(&format!("{sequence}[{index}]"))
}

/// The path of a field of a `kind` message from serde_path_to_error's path inside it
/// (`.` for the message itself, `[1].x` where a format has no field names).
#[cfg(any(feature = "bincode", feature = "json"))]
pub(crate) fn field_path(kind: MessageKind, inner: &str) -> String {
    match inner {
        "" | "." => kind.name().to_owned(),
        _ if inner.starts_with('[') => format!("{}{inner}", kind.name()),
        _ => format!("{}.{inner}", kind.name()),
    }
}

/// What is wrong with refused input. `field` is a dotted path into the message
/// (`cam.current_position.x`); UPER errors also give the bit offset where the field starts.
///
/// The sender is at fault for all of these (or the link corrupted the bytes): count and log
/// them, drop the input, and never act on part of it.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum DecodeErrorKind {
    /// The input ended inside `field`.
    #[error("input ends inside {field} (bit {at_bit})")]
    Truncated {
        /// The field being read.
        field: String,
        /// Where it starts.
        at_bit: usize,
    },
    /// A value outside the range of its field.
    #[error("{field} is {value}, outside {min}..={max} (bit {at_bit})")]
    OutOfRange {
        /// The field.
        field: String,
        /// The value read.
        value: i64,
        /// Smallest allowed.
        min: i64,
        /// Largest allowed.
        max: i64,
        /// Where the field starts (0 where the codec has no bit offsets).
        at_bit: usize,
    },
    /// A value of a closed enumeration that this version does not define.
    #[error("{field} has no value {value} (bit {at_bit})")]
    UnknownEnumValue {
        /// The field.
        field: String,
        /// The index or tag read.
        value: u64,
        /// Where the field starts (0 where the codec has no bit offsets).
        at_bit: usize,
    },
    /// A length that reaches past the end of the input.
    #[error("{field} claims {length} bytes, only {available} remain (bit {at_bit})")]
    LengthBeyondInput {
        /// The field with the length.
        field: String,
        /// The length claimed.
        length: usize,
        /// Bytes left.
        available: usize,
        /// Where the length starts.
        at_bit: usize,
    },
    /// A length larger than this codec accepts there.
    #[error("{field} claims {length} items or bytes, at most {max} are accepted (bit {at_bit})")]
    LengthTooLarge {
        /// The field with the length.
        field: String,
        /// The length claimed.
        length: u64,
        /// The most accepted.
        max: u64,
        /// Where the length starts.
        at_bit: usize,
    },
    /// Fields that contradict each other.
    #[error("{field}: {reason}")]
    Inconsistent {
        /// The field at fault.
        field: String,
        /// The rule broken.
        reason: &'static str,
    },
    /// Bytes after the end of the message.
    #[error("{extra} bytes after the end of the message")]
    TrailingBytes {
        /// How many.
        extra: usize,
    },
    /// The padding bits of the last byte of a UPER encoding are not zero.
    #[error("padding bits of the last byte are not zero")]
    NonZeroPadding,
    /// The input is larger than this codec accepts.
    #[error("input of {size} bytes is larger than the {limit} accepted")]
    TooLarge {
        /// The input size.
        size: usize,
        /// The limit.
        limit: usize,
    },
    /// A protocol version other than this one's.
    #[error(
        "protocol version {found}, this station speaks {}",
        coop_core::message::PROTOCOL_VERSION
    )]
    UnsupportedVersion {
        /// The version read.
        found: u8,
    },
    /// A message id that is none of the five.
    #[error("unknown message id {found}")]
    UnknownMessageId {
        /// The id read.
        found: u8,
    },
    /// A message of another kind than expected (for instance than its key names).
    #[error("expected a {expected} message, found a {found}")]
    MessageIdMismatch {
        /// The kind expected.
        expected: MessageKind,
        /// The kind found.
        found: MessageKind,
    },
    /// Text that is not JSON.
    #[error("not JSON at line {line} column {column}: {reason}")]
    Syntax {
        /// Line of the fault, from 1.
        line: usize,
        /// Column of the fault, from 1.
        column: usize,
        /// What is wrong.
        reason: String,
    },
    /// A value the codec refused for its field: out of range, an unknown name, a wrong type.
    #[error("{field}: {reason}")]
    Invalid {
        /// The field (a dotted path; bincode gives positions where it has no names).
        field: String,
        /// Why.
        reason: String,
    },
    /// The codec is known but this build leaves it out (its cargo feature is off): a
    /// receiver cannot read what a sender wrote in it.
    #[error("not in this build (its cargo feature is off)")]
    NotBuilt,
}

#[cfg(any(feature = "uper", feature = "cdr"))]
impl DecodeErrorKind {
    /// The dotted path of the field at fault, for the kinds that name one.
    fn field_mut(&mut self) -> Option<&mut String> {
        match self {
            Self::Truncated { field, .. }
            | Self::OutOfRange { field, .. }
            | Self::UnknownEnumValue { field, .. }
            | Self::LengthBeyondInput { field, .. }
            | Self::LengthTooLarge { field, .. }
            | Self::Inconsistent { field, .. }
            | Self::Invalid { field, .. } => Some(field),
            Self::TrailingBytes { .. }
            | Self::NonZeroPadding
            | Self::TooLarge { .. }
            | Self::UnsupportedVersion { .. }
            | Self::UnknownMessageId { .. }
            | Self::MessageIdMismatch { .. }
            | Self::Syntax { .. }
            | Self::NotBuilt => None,
        }
    }
}
