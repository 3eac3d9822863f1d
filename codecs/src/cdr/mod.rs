//! CDR as ROS 2 sends it (plain CDR, XCDR1, little-endian, with its 4-byte encapsulation
//! header) of the ROS 2 message types in `ros2/coop_msgs/msg`: the bytes that `rosbags` and
//! ROS 2's own type support write for those types, checked by `tests/interop/ros2_cdr.py`.
//!
//! A ROS 2 message carries SI quantities as `float64`; coop rounds each to its wire step as
//! it decodes, the way the model's `from_*` constructors do, and refuses a value that is not
//! finite or out of range. What coop encodes decodes to the same message.

mod messages;
mod stream;

use coop_core::ids::StationId;
use coop_core::message::{Message, MessageKind, PROTOCOL_VERSION};

use crate::codec::check_expected;
use crate::error::within;
use crate::{Codec, CodecId, DecodeError, DecodeErrorKind};
use stream::{CDR_LE, CdrReader, CdrWriter, error};

/// The CDR codec (ROS 2's wire format for `coop_msgs`).
#[derive(Debug, Clone, Copy, Default)]
pub struct Cdr;

impl Cdr {
    /// The ROS 2 type of each message kind, as rmw and rosbags name it.
    pub const fn ros_type(kind: MessageKind) -> &'static str {
        match kind {
            MessageKind::Cam => "coop_msgs/msg/Cam",
            MessageKind::Denm => "coop_msgs/msg/Denm",
            MessageKind::Cpm => "coop_msgs/msg/Cpm",
            MessageKind::Mcm => "coop_msgs/msg/Mcm",
            MessageKind::AckMcm => "coop_msgs/msg/AckMcm",
        }
    }
}

impl Codec for Cdr {
    fn id(&self) -> CodecId {
        CodecId::Cdr
    }

    fn encode_into(&self, message: &Message, out: &mut Vec<u8>) {
        let mut w = CdrWriter::new(out);
        // ItsPduHeader its_header
        w.u8(PROTOCOL_VERSION);
        w.u8(message.kind().id());
        w.u32(message.station_id().0);
        match message {
            Message::Cam(m) => messages::write_cam(&mut w, m),
            Message::Denm(m) => messages::write_denm(&mut w, m),
            Message::Cpm(m) => messages::write_cpm(&mut w, m),
            Message::Mcm(m) => messages::write_mcm(&mut w, m),
            Message::AckMcm(m) => messages::write_ack_mcm(&mut w, m),
        }
    }

    fn decode_message(
        &self,
        bytes: &[u8],
        expected: Option<MessageKind>,
    ) -> Result<Message, DecodeError> {
        decode(bytes, expected)
    }
}

/// The largest input accepted: a CPM of 128 objects is about 6 KiB.
const MAX_INPUT: usize = 64 * 1024;

fn decode(bytes: &[u8], expected: Option<MessageKind>) -> Result<Message, DecodeError> {
    if bytes.len() > MAX_INPUT {
        return Err(error(DecodeErrorKind::TooLarge {
            size: bytes.len(),
            limit: MAX_INPUT,
        }));
    }
    let Some(body) = bytes.strip_prefix(&CDR_LE) else {
        return Err(error(DecodeErrorKind::Invalid {
            field: "encapsulation".to_owned(),
            reason: "not little-endian plain CDR (00 01 00 00)".to_owned(),
        }));
    };
    let mut r = CdrReader::new(body);
    let (kind, station_id) = read_header(&mut r).map_err(within("its_header"))?;
    check_expected(CodecId::Cdr, expected, kind)?;
    let message = match kind {
        MessageKind::Cam => messages::read_cam(&mut r, station_id).map(Message::Cam),
        MessageKind::Denm => messages::read_denm(&mut r, station_id).map(Message::Denm),
        MessageKind::Cpm => messages::read_cpm(&mut r, station_id).map(Message::Cpm),
        MessageKind::Mcm => messages::read_mcm(&mut r, station_id).map(Message::Mcm),
        MessageKind::AckMcm => messages::read_ack_mcm(&mut r, station_id).map(Message::AckMcm),
    }
    .map_err(within(kind.name()))?;
    r.finish()?;
    Ok(message)
}

fn read_header(r: &mut CdrReader<'_>) -> Result<(MessageKind, StationId), DecodeError> {
    let version = r.u8("protocol_version")?;
    if version != PROTOCOL_VERSION {
        return Err(error(DecodeErrorKind::UnsupportedVersion {
            found: version,
        }));
    }
    let id = r.u8("message_id")?;
    let kind =
        MessageKind::from_id(id).ok_or(error(DecodeErrorKind::UnknownMessageId { found: id }))?;
    Ok((kind, StationId(r.u32("station_id")?)))
}
