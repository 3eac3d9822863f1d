//! The codec trait and the codec names and content types.

use core::fmt;
use core::str::FromStr;

use coop_core::message::MessageType;
use coop_core::message::{Message, MessageKind};

use crate::{DecodeError, DecodeErrorKind};

/// A way to put messages into bytes and back.
pub trait Codec: Send + Sync {
    /// Which codec this is.
    fn id(&self) -> CodecId;

    /// Appends the encoding of `message` to `out`.
    fn encode_into(&self, message: &Message, out: &mut Vec<u8>);

    /// Decodes one whole message; with `expected`, a message of another kind is refused
    /// (before its body is decoded, where the codec can tell the kind from a header).
    ///
    /// # Errors
    /// [`DecodeError`] for anything but exactly one valid message of the expected kind.
    fn decode_message(
        &self,
        bytes: &[u8],
        expected: Option<MessageKind>,
    ) -> Result<Message, DecodeError>;

    /// The encoding of `message`.
    fn encode(&self, message: &Message) -> Vec<u8> {
        let mut out = Vec::with_capacity(64);
        self.encode_into(message, &mut out);
        out
    }

    /// Decodes one whole message of any kind.
    ///
    /// # Errors
    /// [`DecodeError`] for anything but exactly one valid message.
    fn decode(&self, bytes: &[u8]) -> Result<Message, DecodeError> {
        self.decode_message(bytes, None)
    }

    /// Decodes one whole message that must be of kind `expected` (for instance the kind
    /// its key expression names).
    ///
    /// # Errors
    /// [`DecodeErrorKind::MessageIdMismatch`] when the bytes hold another kind, and every
    /// error of [`Codec::decode`].
    fn decode_expecting(
        &self,
        bytes: &[u8],
        expected: MessageKind,
    ) -> Result<Message, DecodeError> {
        self.decode_message(bytes, Some(expected))
    }
}

/// Refuses a message of kind `found` where `expected` was asked for.
#[cfg(any(
    feature = "uper",
    feature = "bincode",
    feature = "json",
    feature = "cdr"
))]
pub(crate) fn check_expected(
    codec: CodecId,
    expected: Option<MessageKind>,
    found: MessageKind,
) -> Result<(), DecodeError> {
    match expected {
        Some(expected) if expected != found => Err(DecodeError::new(
            codec,
            DecodeErrorKind::MessageIdMismatch { expected, found },
        )),
        _ => Ok(()),
    }
}

/// Refuses input larger than `limit` bytes before reading any of it.
#[cfg(any(feature = "bincode", feature = "json"))]
pub(crate) fn check_size(codec: CodecId, bytes: &[u8], limit: usize) -> Result<(), DecodeError> {
    if bytes.len() > limit {
        return Err(DecodeError::new(
            codec,
            DecodeErrorKind::TooLarge {
                size: bytes.len(),
                limit,
            },
        ));
    }
    Ok(())
}

/// Decodes one whole message of type `T`.
///
/// # Errors
/// As [`Codec::decode_expecting`].
pub fn decode_as<T: MessageType>(codec: &dyn Codec, bytes: &[u8]) -> Result<T, DecodeError> {
    let message = codec.decode_expecting(bytes, T::KIND)?;
    // decode_expecting checked the kind, so this is always Ok.
    T::try_from_message(message).map_err(|other| {
        DecodeError::new(
            codec.id(),
            DecodeErrorKind::MessageIdMismatch {
                expected: T::KIND,
                found: other.kind(),
            },
        )
    })
}

/// The codecs coop knows, whether or not this build includes them.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum CodecId {
    /// Unaligned PER.
    Uper,
    /// bincode 2.
    Bincode,
    /// JSON.
    Json,
    /// CDR of the ROS 2 types (`ros2/coop_msgs`).
    Cdr,
}

impl CodecId {
    /// All codecs.
    pub const ALL: [CodecId; 4] = [Self::Uper, Self::Bincode, Self::Json, Self::Cdr];

    /// The short name (`uper`, `bincode`, `json`, `cdr`).
    pub const fn name(self) -> &'static str {
        match self {
            Self::Uper => "uper",
            Self::Bincode => "bincode",
            Self::Json => "json",
            Self::Cdr => "cdr",
        }
    }

    /// The content type that travels with an encoded sample (Zenoh's `Encoding`).
    pub const fn content_type(self) -> &'static str {
        match self {
            Self::Uper => coop_core::keys::DEFAULT_CONTENT_TYPE,
            Self::Bincode => "application/coop+bincode;v=1",
            Self::Json => "application/coop+json;v=1",
            Self::Cdr => "application/coop+cdr;v=1",
        }
    }

    /// The codec of a content type written by [`CodecId::content_type`].
    #[inline]
    pub fn from_content_type(content_type: &str) -> Option<Self> {
        Self::ALL
            .into_iter()
            .find(|id| id.content_type() == content_type)
    }

    /// The codec's number where a byte names it (a signed envelope's header): 1 UPER,
    /// 2 bincode, 3 JSON, 4 CDR.
    pub const fn code(self) -> u8 {
        match self {
            Self::Uper => 1,
            Self::Bincode => 2,
            Self::Json => 3,
            Self::Cdr => 4,
        }
    }

    /// The codec numbered `code` (see [`CodecId::code`]).
    pub fn from_code(code: u8) -> Option<Self> {
        Self::ALL.into_iter().find(|id| id.code() == code)
    }

    /// Decodes one whole message of kind `expected` written by this codec: a receiver's
    /// path, where the sample's content type named the codec and its key the kind. The
    /// codec is chosen here by name, not through `dyn Codec`, so that its decoder is inlined
    /// into the caller and builds the message where the caller keeps it (UPER reads the
    /// typical CAM at fixed places: see [`Uper`](crate::Uper)).
    ///
    /// # Errors
    /// [`DecodeErrorKind::NotBuilt`] when this build leaves the codec out, and every
    /// error of [`Codec::decode_expecting`].
    #[inline]
    pub fn decode_expecting(
        self,
        bytes: &[u8],
        expected: MessageKind,
    ) -> Result<Message, DecodeError> {
        match self {
            #[cfg(feature = "uper")]
            Self::Uper => crate::Uper::decode_inline(bytes, Some(expected)),
            #[allow(unreachable_patterns)]
            other => match other.codec() {
                Some(codec) => codec.decode_expecting(bytes, expected),
                None => Err(DecodeError::new(other, DecodeErrorKind::NotBuilt)),
            },
        }
    }

    /// The codec itself, when this build includes it.
    pub fn codec(self) -> Option<&'static dyn Codec> {
        match self {
            #[cfg(feature = "uper")]
            Self::Uper => Some(&crate::Uper),
            #[cfg(feature = "bincode")]
            Self::Bincode => Some(&crate::Bincode),
            #[cfg(feature = "json")]
            Self::Json => Some(&crate::Json),
            #[cfg(feature = "cdr")]
            Self::Cdr => Some(&crate::Cdr),
            #[allow(unreachable_patterns)]
            _ => None,
        }
    }
}

impl fmt::Display for CodecId {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.pad(self.name())
    }
}

/// A codec name that is not `uper`, `bincode`, `json` or `cdr`.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("unknown codec {0:?}: expected uper, bincode, json or cdr")]
pub struct UnknownCodec(pub String);

impl FromStr for CodecId {
    type Err = UnknownCodec;

    fn from_str(name: &str) -> Result<Self, UnknownCodec> {
        Self::ALL
            .into_iter()
            .find(|id| id.name() == name)
            .ok_or_else(|| UnknownCodec(name.to_owned()))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn names_and_content_types_round_trip() {
        for id in CodecId::ALL {
            assert_eq!(id.name().parse::<CodecId>(), Ok(id));
            assert_eq!(CodecId::from_content_type(id.content_type()), Some(id));
            assert_eq!(CodecId::from_code(id.code()), Some(id));
            assert_eq!(id.codec().map(Codec::id), Some(id));
        }
        assert!("per".parse::<CodecId>().is_err());
        // Every codec of the build decodes by name what it encodes, and refuses another kind.
        let cam = coop_core::message::Message::Cam(coop_core::message::Cam {
            station_id: coop_core::ids::StationId(7),
            generation_time: coop_core::units::GenerationTime(5),
            station_type: coop_core::codes::StationType::Iav,
            current_position: coop_core::position::Position::from_metres(
                coop_core::nalgebra::Point2::new(1.0, 2.0),
            )
            .unwrap(),
            motion: None,
        });
        for id in CodecId::ALL {
            let Some(codec) = id.codec() else {
                let refused = id.decode_expecting(&[], MessageKind::Cam).unwrap_err();
                assert_eq!(refused.kind(), &DecodeErrorKind::NotBuilt);
                continue;
            };
            let bytes = codec.encode(&cam);
            assert_eq!(
                id.decode_expecting(&bytes, MessageKind::Cam).as_ref(),
                Ok(&cam)
            );
            assert!(id.decode_expecting(&bytes, MessageKind::Cpm).is_err());
        }
        assert_eq!(CodecId::from_content_type("application/json"), None);
        assert_eq!(CodecId::from_code(0), None);
    }
}
