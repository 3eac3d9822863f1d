//! The five cooperation messages (paper §1.4, Figs. 1.3–1.19) and the [`Message`] sum type.
//!
//! Every message of the paper starts with an `ItsPduHeader` (protocol version, message id,
//! station id). In this model the protocol version and the message id are implied by the
//! Rust type: the codecs write them ([`PROTOCOL_VERSION`], [`MessageKind::id`]) and refuse
//! input whose version is not this one or whose id contradicts the type expected, so a
//! `Cam` value can never claim to be a DENM. The station id is a field of each message.

mod ack_mcm;
mod cam;
mod cpm;
mod denm;
mod mcm;

pub use ack_mcm::{AckMcm, Destinater};
pub use cam::{Cam, Motion};
pub use cpm::{Cpm, PerceivedObject, PerceivedObjects, SensorInformation};
pub use denm::{Denm, DenmMessageType, ManagementContainer, SituationContainer, Termination};
pub use mcm::{ManeuverContainer, Mcm};

use crate::codes::StationType;
use crate::ids::StationId;

/// The `protocol_version` of the paper's ItsPduHeader for this message set.
pub const PROTOCOL_VERSION: u8 = 1;

/// Which of the five messages (paper: ItsPduHeader `message_id`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub enum MessageKind {
    /// Cooperative Awareness Message, id 1.
    Cam,
    /// Decentralized Environmental Notification Message, id 2.
    Denm,
    /// Collective Perception Message, id 3.
    Cpm,
    /// Maneuver Coordination Message, id 4.
    Mcm,
    /// Answer to an MCM, id 5.
    AckMcm,
}

impl MessageKind {
    /// All kinds, in id order.
    pub const ALL: [MessageKind; 5] = [Self::Cam, Self::Denm, Self::Cpm, Self::Mcm, Self::AckMcm];

    /// The paper's message id.
    pub const fn id(self) -> u8 {
        match self {
            Self::Cam => 1,
            Self::Denm => 2,
            Self::Cpm => 3,
            Self::Mcm => 4,
            Self::AckMcm => 5,
        }
    }

    /// The kind with the paper's message id `id`.
    pub const fn from_id(id: u8) -> Option<Self> {
        match id {
            1 => Some(Self::Cam),
            2 => Some(Self::Denm),
            3 => Some(Self::Cpm),
            4 => Some(Self::Mcm),
            5 => Some(Self::AckMcm),
            _ => None,
        }
    }

    /// The lower-case name used in JSON's `"type"` and in key expressions.
    pub const fn name(self) -> &'static str {
        match self {
            Self::Cam => "cam",
            Self::Denm => "denm",
            Self::Cpm => "cpm",
            Self::Mcm => "mcm",
            Self::AckMcm => "ack_mcm",
        }
    }

    /// The kind named `name` (see [`MessageKind::name`]).
    pub fn from_name(name: &str) -> Option<Self> {
        Self::ALL.into_iter().find(|kind| kind.name() == name)
    }
}

impl core::fmt::Display for MessageKind {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        f.pad(self.name())
    }
}

/// Any of the five messages. In JSON it carries its kind as `"type"`.
#[derive(Debug, Clone, PartialEq, Eq, Hash)]
#[cfg_attr(
    feature = "serde",
    derive(serde::Serialize),
    serde(tag = "type", rename_all = "snake_case")
)]
pub enum Message {
    /// A CAM.
    Cam(Cam),
    /// A DENM.
    Denm(Denm),
    /// A CPM.
    Cpm(Cpm),
    /// An MCM.
    Mcm(Mcm),
    /// An ACK_MCM.
    AckMcm(AckMcm),
}

impl Message {
    /// Which message this is.
    pub const fn kind(&self) -> MessageKind {
        match self {
            Self::Cam(_) => MessageKind::Cam,
            Self::Denm(_) => MessageKind::Denm,
            Self::Cpm(_) => MessageKind::Cpm,
            Self::Mcm(_) => MessageKind::Mcm,
            Self::AckMcm(_) => MessageKind::AckMcm,
        }
    }

    /// The sender (the header's station id).
    pub const fn station_id(&self) -> StationId {
        match self {
            Self::Cam(m) => m.station_id,
            Self::Denm(m) => m.station_id,
            Self::Cpm(m) => m.station_id,
            Self::Mcm(m) => m.station_id,
            Self::AckMcm(m) => m.station_id,
        }
    }

    /// The sender's kind (in DENM, from its management container).
    pub const fn station_type(&self) -> StationType {
        match self {
            Self::Cam(m) => m.station_type,
            Self::Denm(m) => m.management_container.station_type,
            Self::Cpm(m) => m.station_type,
            Self::Mcm(m) => m.station_type,
            Self::AckMcm(m) => m.station_type,
        }
    }
}

/// A message type of the five, for code that is generic over them (`decode_as::<Cam>`).
pub trait MessageType: Sized + Into<Message> {
    /// The kind of this type.
    const KIND: MessageKind;

    /// The message, when `message` is of this type.
    ///
    /// # Errors
    /// Gives the message back when it is of another type.
    fn try_from_message(message: Message) -> Result<Self, Message>;
}

macro_rules! message_type {
    ($ty:ident) => {
        impl From<$ty> for Message {
            fn from(message: $ty) -> Self {
                Message::$ty(message)
            }
        }

        impl MessageType for $ty {
            const KIND: MessageKind = MessageKind::$ty;

            #[inline]
            fn try_from_message(message: Message) -> Result<Self, Message> {
                match message {
                    Message::$ty(inner) => Ok(inner),
                    other => Err(other),
                }
            }
        }
    };
}

message_type!(Cam);
message_type!(Denm);
message_type!(Cpm);
message_type!(Mcm);
message_type!(AckMcm);

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn ids_and_names_round_trip() {
        for kind in MessageKind::ALL {
            assert_eq!(MessageKind::from_id(kind.id()), Some(kind));
            assert_eq!(MessageKind::from_name(kind.name()), Some(kind));
        }
        assert_eq!(MessageKind::from_id(0), None);
        assert_eq!(MessageKind::from_id(6), None);
        assert_eq!(MessageKind::AckMcm.id(), 5);
    }
}
