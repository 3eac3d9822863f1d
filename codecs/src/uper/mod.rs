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

    fn decode_message(
        &self,
        bytes: &[u8],
        expected: Option<MessageKind>,
    ) -> Result<Message, DecodeError> {
        decode(bytes, expected)
    }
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

fn decode(bytes: &[u8], expected: Option<MessageKind>) -> Result<Message, DecodeError> {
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
