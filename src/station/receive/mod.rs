//! What a station does with each sample, from the transport's callback to the
//! subscription's handler, in order:
//!
//! 1. the key's topic: a subscription to one key knows it; one with wildcards finds it in
//!    its key cache, which parses each key once and tells the transport of it
//!    ([`Transport::expect_key`]);
//! 2. the station's own messages stop here (unless it hears its own);
//! 3. a subscription whose reader is behind drops the sample before anything is decoded;
//! 4. with security, the signed envelope must pass the verifier;
//! 5. the codec the encoding names decodes the bytes as the kind the key names
//!    ([`CodecId::decode_expecting`]);
//! 6. the message's own fields must give the key's topic (its sender, intersection,
//!    addressee, event, tile);
//! 7. the handler gets it as a [`Received`].
//!
//! A sample that fails a step is refused whole, with the reason: counted in the station's
//! [`StationStats`](crate::StationStats), logged now and then, never passed on.

use std::sync::{Arc, Mutex, Weak};

use coop_codecs::{CodecId, DecodeError, DecodeErrorKind};
use coop_core::ids::StationId;
use coop_core::keys::{KeyError, Topic};
use coop_core::message::Message;
use coop_core::units::Timestamp;
use coop_security::{SIGNED_CONTENT_TYPE, Verifier, VerifyError};
use coop_transport::{Delivery, Handler, Transport};

use super::stats::{Counters, Refusal};
use super::subscription::{Handed, Received};

// Public only for the benchmark that times a key's look-up alone.
#[cfg_attr(not(feature = "bench-internals"), allow(unreachable_pub))]
mod keys;
// The ROS 2 bridge's subscription to the site keeps one too.
#[cfg(all(feature = "zenoh", not(feature = "bench-internals")))]
pub(crate) use keys::KeyCache;
pub(crate) use keys::SampleKeys;
#[cfg(feature = "bench-internals")]
pub use keys::{KeyCache, MAX_CACHED_KEYS};

/// Why a received sample is not passed on.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum ReceiveError {
    /// The key is not a coop message key.
    #[error("key: {0}")]
    Key(#[from] KeyError),
    /// The key is a presence token's, which carries no message.
    #[error("{0:?} is a presence key, not a message key")]
    PresenceKey(String),
    /// The sample's encoding is no coop codec.
    #[error("unknown encoding {0:?}")]
    UnknownEncoding(String),
    /// The codec is known but this build leaves it out.
    #[error("this build has no {0} codec")]
    CodecNotBuilt(CodecId),
    /// The bytes are not one valid message of the key's kind.
    #[error("{0}")]
    Decode(DecodeError),
    /// A receiver that verifies signatures was handed an unsigned sample.
    #[error("unsigned ({0}): this station accepts only signed messages")]
    Unsigned(String),
    /// A signed sample failed verification (docs/security.md).
    #[error("verification: {0}")]
    Verify(#[from] VerifyError),
    /// The message says another station sent it than the key does.
    #[error("message from station {in_message} on a key of station {in_key}")]
    WrongSender {
        /// The station the key names.
        in_key: StationId,
        /// The station the message names.
        in_message: StationId,
    },
    /// The message belongs on another key of its sender (another intersection, addressee or
    /// event).
    #[error("message of topic {of_message:?} on the key of {in_key:?}")]
    TopicMismatch {
        /// The topic of the key.
        in_key: Topic,
        /// The topic the message's own fields give.
        of_message: Topic,
    },
}

impl ReceiveError {
    /// How a station's stats count it.
    fn refusal(&self) -> Refusal {
        match self {
            Self::Key(_) | Self::PresenceKey(_) => Refusal::BadKey,
            Self::UnknownEncoding(_) | Self::CodecNotBuilt(_) => Refusal::UnknownEncoding,
            Self::Decode(_) => Refusal::Undecodable,
            Self::WrongSender { .. } | Self::TopicMismatch { .. } => Refusal::WrongTopic,
            Self::Unsigned(_) => Refusal::Unsigned,
            Self::Verify(_) => Refusal::Unverified,
        }
    }
}

/// Counts a sample `station` refused on `key`, and logs it now and then, so that a hostile
/// peer cannot flood the log.
pub(crate) fn refuse(counters: &Counters, station: StationId, key: &str, error: &ReceiveError) {
    if let Some(total) = counters.refuse(error.refusal()) {
        tracing::warn!(%station, key, %error, total, "refused a received sample");
    }
}

impl From<DecodeError> for ReceiveError {
    fn from(error: DecodeError) -> Self {
        match error.kind() {
            DecodeErrorKind::NotBuilt => Self::CodecNotBuilt(error.codec()),
            _ => Self::Decode(error),
        }
    }
}

/// A sample that passed every check.
#[derive(Debug, Clone, PartialEq)]
pub struct Decoded {
    /// Where it was published.
    pub topic: Topic,
    /// The codec it came in.
    pub codec: CodecId,
    /// The message.
    pub message: Message,
}

/// Checks and decodes one sample: what a tool that reads a site's raw samples does with
/// each (`coop spy`, the ROS 2 bridge).
///
/// # Errors
/// [`ReceiveError`] for anything but one valid message that belongs on `key`.
pub fn decode_sample(key: &str, encoding: &str, payload: &[u8]) -> Result<Decoded, ReceiveError> {
    decode_for(parse_key(key)?, encoding, payload)
}

/// The topic of a message key (not a presence key).
///
/// # Errors
/// [`ReceiveError::Key`] for a key that is no coop key, [`ReceiveError::PresenceKey`] for
/// a presence token's.
pub fn parse_key(key: &str) -> Result<Topic, ReceiveError> {
    let (_site, topic) = Topic::parse(key)?;
    match topic.kind() {
        Some(_) => Ok(topic),
        None => Err(ReceiveError::PresenceKey(key.to_owned())),
    }
}

/// What a station's subscription does with the samples of its key expressions: the steps
/// of the module docs, ending in `sink`.
pub(crate) struct Reception<C, R, S> {
    pub(crate) station: StationId,
    pub(crate) hear_own: bool,
    pub(crate) counters: Arc<Counters>,
    /// Told of each new key; a `Weak`, since the transport holds the handler.
    pub(crate) transport: Weak<dyn Transport>,
    /// The message as the subscription hands it on (its type's, for a typed one).
    pub(crate) convert: C,
    /// Whether the sink has room now.
    pub(crate) room: R,
    pub(crate) sink: S,
}

impl<T, C, R, S> Reception<C, R, S>
where
    T: Send + 'static,
    C: Fn(Message) -> Option<T> + Send + Sync + 'static,
    R: Fn() -> bool + Send + Sync + 'static,
    S: Fn(Received<T>) -> Handed + Send + Sync + 'static,
{
    /// The transport's handler for a subscription to `key_expr`, with its own copy of the
    /// station's verifier: each subscription is handed its own copy of a sample, so each
    /// checks replays on its own (a copy for another is no replay).
    pub(crate) fn handler(self: &Arc<Self>, key_expr: &str, verifier: Option<Verifier>) -> Handler {
        let keys = SampleKeys::of_subscription(key_expr);
        let verifier = verifier.map(Mutex::new);
        let reception = Arc::clone(self);
        Arc::new(move |delivery: Delivery<'_>| {
            reception.receive(&delivery, &keys, verifier.as_ref());
        })
    }

    /// One sample, through every step. The delivery is lent, not moved: moved, it was
    /// copied whole from the transport's stack right after the transport wrote it field
    /// by field, and the CPU cannot forward those writes to the copy's wider reads.
    #[inline]
    fn receive(
        &self,
        delivery: &Delivery<'_>,
        keys: &SampleKeys,
        verifier: Option<&Mutex<Verifier>>,
    ) {
        let topic = match keys.topic(delivery.key, |key| self.first_seen(key)) {
            Ok(topic) => topic,
            Err(error) => return refuse(&self.counters, self.station, delivery.key, &error),
        };
        let sender = topic.publisher();
        if sender == self.station && !self.hear_own {
            // Zenoh hands a session its own messages; they need no decoding.
            self.counters.count_own();
            return;
        }
        if !(self.room)() {
            return self.counters.overflow(self.station, delivery.key);
        }
        let decoded = match open(topic, delivery, verifier) {
            Ok(decoded) => decoded,
            Err(error) => return refuse(&self.counters, self.station, delivery.key, &error),
        };
        // The key expression already chose the kind; the conversion cannot fail.
        let Some(message) = (self.convert)(decoded.message) else {
            return;
        };
        let received = Received {
            message,
            sender,
            topic: decoded.topic,
            codec: decoded.codec,
            received_at: delivery.received_at,
        };
        match (self.sink)(received) {
            Handed::Taken => self.counters.count_received(),
            Handed::Full => self.counters.overflow(self.station, delivery.key),
            // Nothing to do until the subscription's declarations are dropped.
            Handed::ReaderGone => {}
        }
    }

    /// A key seen for the first time: the transport may route it faster from now on.
    #[cold]
    fn first_seen(&self, key: &str) {
        if let Some(transport) = self.transport.upgrade() {
            transport.expect_key(key);
        }
    }
}

/// The message of a sample whose key gave `topic`: with a `verifier`, only from a signed
/// envelope that passes it, checked before anything is decoded.
#[inline]
fn open(
    topic: Topic,
    delivery: &Delivery<'_>,
    verifier: Option<&Mutex<Verifier>>,
) -> Result<Decoded, ReceiveError> {
    let Some(verifier) = verifier else {
        return decode_for(topic, delivery.encoding, delivery.payload);
    };
    let mut verifier = verifier
        .lock()
        .unwrap_or_else(|poisoned| poisoned.into_inner());
    let now = Timestamp::from_duration(delivery.received_at);
    decode_signed(
        &mut verifier,
        now,
        topic,
        delivery.encoding,
        delivery.payload,
    )
}

/// Checks and decodes a sample whose key gave `topic` (see [`parse_key`]).
// This and `decode_with` are inlined into a subscription's handler, which is generic over
// the type it hands on: the message is then built where the handler needs it, not moved
// through each return.
#[inline]
pub(crate) fn decode_for(
    topic: Topic,
    encoding: &str,
    payload: &[u8],
) -> Result<Decoded, ReceiveError> {
    let codec_id = CodecId::from_content_type(encoding)
        .ok_or_else(|| ReceiveError::UnknownEncoding(encoding.to_owned()))?;
    decode_with(topic, codec_id, payload)
}

/// Checks and decodes the bytes of a sample whose key gave `topic`, written by `codec_id`
/// (named by the sample's encoding, or by a verified envelope).
#[inline]
fn decode_with(topic: Topic, codec_id: CodecId, payload: &[u8]) -> Result<Decoded, ReceiveError> {
    let kind = topic
        .kind()
        .ok_or_else(|| ReceiveError::PresenceKey(format!("{topic:?}")))?;
    let decoded = codec_id.decode_expecting(payload, kind);
    // The sender and the key's other fields (intersection, addressee, DENM sequence, tile)
    // must agree, or a subscriber to one intersection could be handed another's request.
    // One comparison of topics checks them all (every topic names its publisher); the
    // sender is told apart only for the error. The message is checked where the decoder
    // left it and moved once, after: moved first, it was read back whole right after the
    // decoder's field-by-field writes, which the CPU cannot forward.
    if let Ok(message) = &decoded {
        let own_topic = Topic::of_tiled(message, topic.tiling());
        if own_topic != topic {
            return Err(mismatch(topic, own_topic));
        }
    }
    Ok(Decoded {
        topic,
        codec: codec_id,
        message: decoded?,
    })
}

/// Why a message whose own topic is `of_message` does not belong on `in_key`'s key.
#[cold]
fn mismatch(in_key: Topic, of_message: Topic) -> ReceiveError {
    if of_message.publisher() != in_key.publisher() {
        ReceiveError::WrongSender {
            in_key: in_key.publisher(),
            in_message: of_message.publisher(),
        }
    } else {
        ReceiveError::TopicMismatch { in_key, of_message }
    }
}

/// Verifies, then decodes, a sample whose key gave `topic`, at `now`: only a signed
/// envelope that `verifier` passes is decoded (docs/security.md).
///
/// # Errors
/// [`ReceiveError::Unsigned`] for a sample that is no signed envelope,
/// [`ReceiveError::Verify`] for one the verifier refuses, and those of [`decode_sample`].
pub fn decode_signed(
    verifier: &mut Verifier,
    now: Timestamp,
    topic: Topic,
    encoding: &str,
    payload: &[u8],
) -> Result<Decoded, ReceiveError> {
    if encoding != SIGNED_CONTENT_TYPE {
        return Err(ReceiveError::Unsigned(encoding.to_owned()));
    }
    let kind = topic
        .kind()
        .ok_or_else(|| ReceiveError::PresenceKey(format!("{topic:?}")))?;
    let verified = verifier.verify(now, kind, topic.publisher(), payload)?;
    decode_with(topic, verified.codec, verified.payload)
}

#[cfg(test)]
mod tests;
