//! What a receiver does with a sample before anyone sees it: the key must be a coop topic,
//! the encoding a codec of this build, the bytes exactly one message of the kind the key
//! names, sent by the station the key names. Anything else is refused whole, with the reason.

use coop_codecs::{CodecId, DecodeError};
use coop_core::ids::StationId;
use coop_core::keys::{KeyError, Topic};
use coop_core::message::{Cam, Message, MessageKind};
use coop_core::units::Timestamp;
use coop_security::{SIGNED_CONTENT_TYPE, Verifier, VerifyError};

/// Why a received sample is not passed on.
#[derive(Debug, thiserror::Error)]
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
    Decode(#[from] DecodeError),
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

/// Checks and decodes one sample.
pub fn decode_sample(key: &str, encoding: &str, payload: &[u8]) -> Result<Decoded, ReceiveError> {
    decode_for(parse_key(key)?, encoding, payload)
}

/// The topic of a message key (not a presence key).
pub fn parse_key(key: &str) -> Result<Topic, ReceiveError> {
    let (_site, topic) = Topic::parse(key)?;
    match topic.kind() {
        Some(_) => Ok(topic),
        None => Err(ReceiveError::PresenceKey(key.to_owned())),
    }
}

/// The most keys a [`KeyCache`] holds before it starts over: a site-wide subscriber's
/// CAM keys of a thousand robots, each under its station and under the tile it is in.
pub const MAX_CACHED_KEYS: usize = 2048;

/// The topics of the keys a subscription with wildcards has seen, kept for the next samples:
/// a subscriber to the tiles round a robot hears the same few dozen stations in turn, and
/// finding a key among them costs a fraction of parsing it. Keys are hashed with foldhash,
/// not SipHash, for speed; it is seeded per table too, so that no list of keys collides in
/// every process (it is no defence against a peer that times its own look-ups, and the
/// cache's size bounds what colliding keys can cost). At [`MAX_CACHED_KEYS`] the cache is
/// emptied and fills again (keys of tiles left behind go with it). Shared by the threads
/// that deliver to the subscription; one that finds it in use parses on its own rather
/// than wait.
#[derive(Debug, Default)]
pub struct KeyCache(std::sync::Mutex<foldhash::HashMap<Box<str>, Topic>>);

impl KeyCache {
    /// [`parse_key`], remembering the keys that parsed.
    ///
    /// # Errors
    /// Those of [`parse_key`]; a key that fails is not remembered.
    pub fn parse(&self, key: &str) -> Result<Topic, ReceiveError> {
        let Ok(mut known) = self.0.try_lock() else {
            return parse_key(key);
        };
        if let Some(topic) = known.get(key) {
            return Ok(*topic);
        }
        let topic = parse_key(key)?;
        if known.len() >= MAX_CACHED_KEYS {
            known.clear();
        }
        known.insert(Box::from(key), topic);
        Ok(topic)
    }
}

/// How a subscription learns the topic of each sample's key.
#[derive(Debug)]
pub enum SampleKeys {
    /// A subscription to one key (its key expression has no wildcard), which is the only
    /// key a transport hands it ([`Transport::subscribe`] delivers the keys its expression
    /// includes): the topic is parsed once, when subscribing. The message is still checked
    /// against it, as every sample's is.
    ///
    /// [`Transport::subscribe`]: coop_transport::Transport::subscribe
    One {
        /// The key subscribed to.
        key: String,
        /// Its topic.
        topic: Topic,
    },
    /// A subscription with wildcards: each sample's key is found in a [`KeyCache`], which
    /// parses it the first time.
    Many(KeyCache),
}

impl SampleKeys {
    /// The way for a subscription to `key_expr`.
    pub fn of_subscription(key_expr: &str) -> Self {
        match parse_key(key_expr) {
            Ok(topic) if !key_expr.contains('*') => Self::One {
                key: key_expr.to_owned(),
                topic,
            },
            _ => Self::Many(KeyCache::default()),
        }
    }

    /// The topic of a sample's `key`.
    ///
    /// # Errors
    /// Those of [`parse_key`], for a subscription with wildcards.
    #[inline]
    pub fn topic(&self, key: &str) -> Result<Topic, ReceiveError> {
        match self {
            Self::One {
                key: subscribed,
                topic,
            } => {
                debug_assert_eq!(key, subscribed, "a transport delivered another key");
                Ok(*topic)
            }
            Self::Many(cache) => cache.parse(key),
        }
    }
}

/// Checks and decodes a sample whose key gave `topic` (see [`parse_key`]).
// This and `decode_with` are inlined into a subscription's handler, which is generic over
// the type it hands on: the message is then built where the handler needs it, not moved
// through each return (callgrind: 125 fewer instructions a CAM, with the small functions
// of coop-core and coop-codecs it calls; BENCHMARKS.md).
#[inline]
pub fn decode_for(topic: Topic, encoding: &str, payload: &[u8]) -> Result<Decoded, ReceiveError> {
    let codec_id = CodecId::from_content_type(encoding)
        .ok_or_else(|| ReceiveError::UnknownEncoding(encoding.to_owned()))?;
    decode_with(topic, codec_id, payload)
}

/// Checks and decodes the bytes of a sample whose key gave `topic`, written by `codec_id`
/// (named by the sample's encoding, or by a verified envelope).
#[inline]
pub fn decode_with(
    topic: Topic,
    codec_id: CodecId,
    payload: &[u8],
) -> Result<Decoded, ReceiveError> {
    let kind = topic
        .kind()
        .ok_or_else(|| ReceiveError::PresenceKey(format!("{topic:?}")))?;
    // Not `ok_or`: that builds, then drops, an error for every sample.
    let Some(codec) = codec_id.codec() else {
        return Err(ReceiveError::CodecNotBuilt(codec_id));
    };
    let decoded = match typical_cam(codec_id, kind, payload) {
        Some(cam) => Ok(Message::Cam(cam)),
        None => codec.decode_expecting(payload, kind),
    };
    // The sender and the key's other fields (intersection, addressee, DENM sequence, tile)
    // must agree, or a subscriber to one intersection could be handed another's request.
    // One comparison of topics checks them all (every topic names its publisher); the
    // sender is told apart only for the error. The message is checked where the decoder
    // left it and moved once, after: moved first, it was read back whole right after the
    // decoder's field-by-field writes, which the CPU cannot forward (BENCHMARKS.md).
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

/// The CAM of UPER `payload` on a CAM key, if it has the shape nearly every moving robot
/// sends, decoded inline ([`Uper::decode_typical_cam`]); `None` leaves the sample to the
/// codec, which reads any other shape or refuses it.
///
/// [`Uper::decode_typical_cam`]: coop_codecs::Uper::decode_typical_cam
#[inline]
#[cfg_attr(not(feature = "uper"), expect(unused_variables))]
fn typical_cam(codec_id: CodecId, kind: MessageKind, payload: &[u8]) -> Option<Cam> {
    #[cfg(feature = "uper")]
    if (codec_id, kind) == (CodecId::Uper, MessageKind::Cam) {
        return coop_codecs::Uper::decode_typical_cam(payload);
    }
    None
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
mod tests {
    use super::*;
    use coop_core::keys::Site;

    #[cfg(feature = "uper")]
    #[test]
    fn a_cam_of_the_typical_shape_or_another_is_decoded_and_checked_alike() {
        use coop_codecs::{Codec, Uper};
        use coop_core::codes::StationType;
        use coop_core::message::Motion;
        use coop_core::position::Position;
        use coop_core::units::{Acceleration, GenerationTime, Heading, Speed, YawRate};
        let site = Site::new("hall").unwrap();
        let typical = Cam {
            station_id: StationId(7),
            generation_time: GenerationTime(5),
            station_type: StationType::Iav,
            current_position: Position::from_metres(coop_core::nalgebra::Point2::new(1.5, -2.0))
                .unwrap(),
            motion: Some(Motion {
                heading: Heading::from_radians(0.5).unwrap(),
                speed: Speed::from_metres_per_second(1.0).unwrap(),
                yaw_rate: YawRate::from_radians_per_second(0.0).unwrap(),
                longitudinal_acceleration: Acceleration::from_metres_per_second_squared(0.1)
                    .unwrap(),
            }),
        };
        let still = Cam {
            motion: None,
            ..typical.clone()
        };
        let uper = CodecId::Uper.content_type();
        let key = |topic: Topic| topic.key(&site);
        for (cam, inline) in [(typical, true), (still, false)] {
            let bytes = Uper.encode(&Message::Cam(cam.clone()));
            assert_eq!(Uper::decode_typical_cam(&bytes).is_some(), inline);
            let own = key(Topic::Cam {
                station: StationId(7),
            });
            let decoded = decode_sample(&own, uper, &bytes).unwrap();
            assert_eq!(decoded.message, Message::Cam(cam));
            let of_8 = key(Topic::Cam {
                station: StationId(8),
            });
            assert!(matches!(
                decode_sample(&of_8, uper, &bytes),
                Err(ReceiveError::WrongSender {
                    in_key: StationId(8),
                    in_message: StationId(7)
                })
            ));
            let cpm_key = key(Topic::Cpm {
                station: StationId(7),
            });
            assert!(matches!(
                decode_sample(&cpm_key, uper, &bytes),
                Err(ReceiveError::Decode(_))
            ));
            assert!(matches!(
                decode_sample(&own, uper, &bytes[..bytes.len() - 1]),
                Err(ReceiveError::Decode(_))
            ));
        }
    }

    #[test]
    fn the_key_cache_gives_what_parsing_gives_and_forgets_nothing_wrong() {
        let site = Site::new("hall").unwrap();
        let cam = Topic::Cam {
            station: StationId(7),
        };
        let cpm = Topic::Cpm {
            station: StationId(8),
        };
        let cache = KeyCache::default();
        for topic in [cam, cam, cpm, cam, cpm, cpm] {
            let key = topic.key(&site);
            assert_eq!(cache.parse(&key).unwrap(), parse_key(&key).unwrap());
            assert_eq!(cache.parse(&key).unwrap(), topic);
        }
        // A bad key is refused each time, and the good one before it still parses right.
        let bad = "coop/v1/hall/station/x/cam";
        assert!(cache.parse(bad).is_err());
        assert!(cache.parse(bad).is_err());
        assert_eq!(cache.parse(&cpm.key(&site)).unwrap(), cpm);
        // A presence key is no message key, cached or not.
        assert!(matches!(
            cache.parse("coop/v1/hall/alive/iav/7"),
            Err(ReceiveError::PresenceKey(_))
        ));
    }

    #[test]
    fn the_key_cache_keeps_many_keys_and_starts_over_when_full() {
        let site = Site::new("hall").unwrap();
        let cache = KeyCache::default();
        let keys = |n: u32| Topic::Cam {
            station: StationId(n),
        };
        // Stations heard in turn, twice over the cache's room: each parses right, and the
        // cache never holds more than its room.
        for round in 0..2 {
            for n in 0..(MAX_CACHED_KEYS as u32 + 10) {
                let topic = keys(n);
                assert_eq!(
                    cache.parse(&topic.key(&site)).unwrap(),
                    topic,
                    "round {round}"
                );
                let held = cache.0.lock().unwrap().len();
                assert!((1..=MAX_CACHED_KEYS).contains(&held), "{held} keys held");
            }
        }
        // Once seen, a key is found without parsing: a key the cache holds under another
        // topic (as nothing but the cache could make it) is given back as held.
        let key = keys(3).key(&site);
        cache.parse(&key).unwrap();
        cache
            .0
            .lock()
            .unwrap()
            .insert(Box::from(key.as_str()), keys(4));
        assert_eq!(cache.parse(&key).unwrap(), keys(4));
    }

    #[test]
    fn a_subscription_to_one_key_knows_its_topic_and_one_with_wildcards_parses() {
        let site = Site::new("hall").unwrap();
        let cam = Topic::Cam {
            station: StationId(7),
        };
        let one = SampleKeys::of_subscription(&cam.key(&site));
        assert!(matches!(one, SampleKeys::One { topic, .. } if topic == cam));
        assert_eq!(one.topic(&cam.key(&site)).unwrap(), cam);

        // The tiles a station's CAMs may come under, and every station's DENMs.
        let tiles = SampleKeys::of_subscription("coop/v1/hall/tile/*/*/*/cam/7");
        assert!(matches!(tiles, SampleKeys::Many(_)));
        let tiled = Topic::TileCam {
            tile: coop_core::keys::Tile {
                size: 10,
                x: 3,
                y: -2,
            },
            station: StationId(7),
        };
        assert_eq!(tiles.topic(&tiled.key(&site)).unwrap(), tiled);
        let denms = SampleKeys::of_subscription("coop/v1/hall/station/*/denm/*");
        assert!(denms.topic("coop/v1/hall/station/x/denm/1").is_err());

        // A key expression that is no message key (a presence key) is parsed per sample,
        // which refuses each.
        let presence = SampleKeys::of_subscription("coop/v1/hall/alive/iav/7");
        assert!(matches!(
            presence.topic("coop/v1/hall/alive/iav/7"),
            Err(ReceiveError::PresenceKey(_))
        ));
    }
}
