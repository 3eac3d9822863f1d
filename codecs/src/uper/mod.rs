//! Unaligned PER (X.691) of the normative module `codecs/asn1/coop.asn`, written by hand
//! for this module: byte-identical to asn1tools (checked by the interop tests and the
//! golden vectors) and fast enough to sit on every message's path.
//!
//! One file per message, mirroring `coop_core::message`; `common` holds the containers
//! several messages share. Encoders destructure their message without `..`, so a field
//! added to the model does not compile until the wire carries it.

mod ack_mcm;
mod bits;
mod cam;
mod common;
mod cpm;
mod denm;
mod mcm;

use coop_core::ids::StationId;
use coop_core::message::{Message, MessageKind, PROTOCOL_VERSION};

use crate::codec::check_expected;
use crate::{Codec, CodecId, DecodeError, DecodeErrorKind};
use bits::{BitReader, BitWriter, within};

/// The UPER codec.
#[derive(Debug, Clone, Copy, Default)]
pub struct Uper;

impl Uper {
    /// The length in bytes of a CAM of the typical shape: motion, no altitude, no
    /// extension (what nearly every moving robot sends).
    pub const TYPICAL_CAM_LEN: usize = cam::TYPICAL_LEN;

    /// [`Codec::decode_message`] called by name ([`CodecId::decode_expecting`]): inlined
    /// where the caller builds on the message. A CAM of the shape nearly every moving robot
    /// sends (motion, no altitude, no extension) is read at fixed places and its fields
    /// then come from registers: behind `dyn Codec` they are written field by field and
    /// read back whole at once, which the CPU cannot forward from its store buffer
    /// (BENCHMARKS.md, "Typed traffic against raw Zenoh").
    #[inline]
    pub(crate) fn decode_inline(
        bytes: &[u8],
        expected: Option<MessageKind>,
    ) -> Result<Message, DecodeError> {
        // A typical CAM where another kind is expected is refused by the general reader,
        // which reads its header.
        if expected.is_none_or(|kind| kind == MessageKind::Cam)
            && let Some(cam) = cam::decode_typical(bytes)
        {
            return Ok(Message::Cam(cam));
        }
        // Not `decode_general`: called only from `decode`, it is inlined there.
        decode(bytes, expected)
    }

    /// The kind of a UPER-encoded message, read from its header without decoding the rest.
    ///
    /// # Errors
    /// When the header is truncated, of another protocol version, or names no known message.
    pub fn peek_kind(bytes: &[u8]) -> Result<MessageKind, DecodeError> {
        read_kind(&mut BitReader::new(bytes))
    }
}

impl Codec for Uper {
    fn id(&self) -> CodecId {
        CodecId::Uper
    }

    fn encode_into(&self, message: &Message, out: &mut Vec<u8>) {
        if let Message::Cam(cam) = message
            && cam::encode_typical(cam, out)
        {
            return;
        }
        encode_general(message, out);
    }

    fn decode_message(
        &self,
        bytes: &[u8],
        expected: Option<MessageKind>,
    ) -> Result<Message, DecodeError> {
        decode(bytes, expected)
    }
}

/// [`Codec::encode_into`] of any message, by [`BitWriter`].
fn encode_general(message: &Message, out: &mut Vec<u8>) {
    let mut w = BitWriter::new(out);
    // ItsPduHeader: protocol version and message id are whole octets, so every
    // encoding starts with them (what `peek_kind` relies on).
    w.bits(u64::from(PROTOCOL_VERSION), 8);
    w.bits(u64::from(message.kind().id()), 8);
    w.bounded(message.station_id());
    match message {
        Message::Cam(m) => cam::encode(&mut w, m),
        Message::Denm(m) => denm::encode(&mut w, m),
        Message::Cpm(m) => cpm::encode(&mut w, m),
        Message::Mcm(m) => mcm::encode(&mut w, m),
        Message::AckMcm(m) => ack_mcm::encode(&mut w, m),
    }
    w.finish();
}

#[inline]
/// The header's first two fields; errors name them inside `header`.
fn read_kind(r: &mut BitReader<'_>) -> Result<MessageKind, DecodeError> {
    read_version_and_id(r).map_err(within("header"))
}

#[inline(always)]
fn read_version_and_id(r: &mut BitReader<'_>) -> Result<MessageKind, DecodeError> {
    // Both fields are 8 bits, so the casts cannot truncate.
    let version = r.bits(8, "protocol_version")? as u8;
    if version != PROTOCOL_VERSION {
        return Err(r.error(DecodeErrorKind::UnsupportedVersion { found: version }));
    }
    let id = r.bits(8, "message_id")? as u8;
    let kind = MessageKind::from_id(id)
        .ok_or_else(|| r.error(DecodeErrorKind::UnknownMessageId { found: id }))?;
    Ok(kind)
}

/// [`Codec::decode_message`]: the typical CAM at fixed places, any other message by
/// [`decode_general`]. Apart from [`Uper::decode_inline`], which other crates inline, so
/// that this one keeps the general reader inlined in it.
fn decode(bytes: &[u8], expected: Option<MessageKind>) -> Result<Message, DecodeError> {
    if let Some(cam) = cam::decode_typical(bytes) {
        check_expected(CodecId::Uper, expected, MessageKind::Cam)?;
        return Ok(Message::Cam(cam));
    }
    decode_general(bytes, expected)
}

/// [`decode`] of any message, by [`BitReader`].
fn decode_general(bytes: &[u8], expected: Option<MessageKind>) -> Result<Message, DecodeError> {
    let mut r = BitReader::new(bytes);
    let kind = read_kind(&mut r)?;
    check_expected(CodecId::Uper, expected, kind)?;
    let station_id: StationId = r.bounded("station_id").map_err(within("header"))?;
    let read_body = |r: &mut BitReader<'_>| {
        Ok(match kind {
            MessageKind::Cam => Message::Cam(cam::decode(r, station_id)?),
            MessageKind::Denm => Message::Denm(denm::decode(r, station_id)?),
            MessageKind::Cpm => Message::Cpm(cpm::decode(r, station_id)?),
            MessageKind::Mcm => Message::Mcm(mcm::decode(r, station_id)?),
            MessageKind::AckMcm => Message::AckMcm(ack_mcm::decode(r, station_id)?),
        })
    };
    let message = read_body(&mut r).map_err(within(kind.name()))?;
    r.finish()?;
    Ok(message)
}

/// The integration tests' strategies (a quarter of the CAMs they give have the typical
/// shape: motion and altitude are each present in half).
#[cfg(test)]
#[path = "../../tests/common/strategies.rs"]
mod test_strategies;

#[cfg(test)]
mod tests {
    use super::*;
    use coop_core::Bounded;
    use coop_core::message::{Cam, Motion};
    use coop_core::position::Position;
    use proptest::prelude::*;
    use test_strategies as strategies;

    proptest! {
        #![proptest_config(ProptestConfig::with_cases(3000))]

        /// The fixed-place writer of the typical CAM gives the general writer's bytes, and
        /// leaves every other CAM to it.
        #[test]
        fn the_typical_cam_is_written_as_the_general_writer_writes_it(message in strategies::cam()) {
            let shape = message.motion.is_some() && message.current_position.z.is_none();
            let mut typical = vec![0xa5];
            let written = cam::encode_typical(&message, &mut typical);
            let message = Message::Cam(message);
            let mut general = vec![0xa5];
            encode_general(&message, &mut general);
            prop_assert_eq!(written, shape);
            if written {
                prop_assert_eq!(typical, general.clone());
            }
            prop_assert_eq!(Uper.encode(&message), general[1..].to_vec());
        }

        /// Whatever the bytes (an encoded CAM, with bits flipped, cut short or lengthened),
        /// decoding gives what the general reader gives: the same message or the same error.
        #[test]
        fn any_bytes_decode_as_the_general_reader_decodes_them(
            message in strategies::cam(),
            flips in proptest::collection::vec((any::<prop::sample::Index>(), 0u8..8), 0..3),
            cut in proptest::option::weighted(0.1, any::<prop::sample::Index>()),
            extra in proptest::collection::vec(any::<u8>(), 0..2),
        ) {
            let mut bytes = Uper.encode(&Message::Cam(message));
            for (at, bit) in flips {
                let at = at.index(bytes.len());
                bytes[at] ^= 1 << bit;
            }
            if let Some(cut) = cut {
                bytes.truncate(cut.index(bytes.len()));
            }
            bytes.extend(extra);
            for expected in [None, Some(MessageKind::Cam), Some(MessageKind::Mcm)] {
                prop_assert_eq!(decode(&bytes, expected), decode_general(&bytes, expected));
            }
        }
    }

    #[test]
    fn the_typical_cam_is_twenty_two_bytes_and_is_read_by_the_fixed_reader() {
        let typical = Cam {
            station_id: coop_core::ids::StationId(7),
            generation_time: Bounded::from_wire(1234).unwrap(),
            station_type: coop_core::codes::StationType::from_code(10),
            current_position: Position {
                x: Bounded::from_wire(-12_345).unwrap(),
                y: Bounded::from_wire(67_890).unwrap(),
                z: None,
            },
            motion: Some(Motion {
                heading: Bounded::from_wire(900).unwrap(),
                speed: Bounded::from_wire(-150).unwrap(),
                yaw_rate: Bounded::from_wire(30).unwrap(),
                longitudinal_acceleration: Bounded::from_wire(-5).unwrap(),
            }),
        };
        let bytes = Uper.encode(&Message::Cam(typical.clone()));
        assert_eq!(bytes.len(), 22);
        assert_eq!(cam::decode_typical(&bytes), Some(typical));
        // One bit more (an altitude's presence) and it is no longer the typical shape.
        // The bit of z's presence: after the header (48), CamParameters' two bits and
        // generation time (18), the basic container's extension bit and station type (9).
        let has_z = 48 + 18 + 9;
        let mut with_z = bytes.clone();
        with_z[has_z / 8] ^= 0x80 >> (has_z % 8);
        assert_eq!(cam::decode_typical(&with_z), None);
    }
}
