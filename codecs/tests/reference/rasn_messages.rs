//! The five messages of `codecs/asn1/coop.asn` as rasn types: a second, independent UPER
//! implementation on the same ASN.1 types, which the tests compare byte for byte with the
//! hand-written codec and the benchmarks measure it against.

#![allow(missing_docs, unreachable_pub, dead_code)]

use coop_core::Bounded;
use coop_core::message::{self as coop, DenmMessageType, Message, PROTOCOL_VERSION};
use rasn::prelude::*;

// ---------------------------------------------------------------- header and common types

#[derive(AsnType, Encode, Decode, Debug, Clone, PartialEq)]
#[rasn(automatic_tags)]
pub struct ItsPduHeader {
    #[rasn(value("0..=255"))]
    pub protocol_version: u8,
    #[rasn(value("0..=255"))]
    pub message_id: u8,
    #[rasn(value("0..=4294967295"))]
    pub station_id: u32,
}

#[derive(AsnType, Encode, Decode, Debug, Clone, PartialEq)]
#[rasn(automatic_tags)]
pub struct ReferencePosition {
    #[rasn(value("-10000000..=10000000"))]
    pub x: i32,
    #[rasn(value("-10000000..=10000000"))]
    pub y: i32,
    #[rasn(value("-100000..=100000"))]
    pub z: Option<i32>,
}

#[derive(AsnType, Encode, Decode, Debug, Clone, PartialEq)]
#[rasn(automatic_tags)]
pub struct RelativePosition {
    #[rasn(value("-200000..=200000"))]
    pub dx: i32,
    #[rasn(value("-200000..=200000"))]
    pub dy: i32,
}

#[derive(AsnType, Encode, Decode, Debug, Clone, PartialEq)]
#[rasn(automatic_tags)]
#[non_exhaustive]
pub struct BasicContainer {
    #[rasn(value("0..=255"))]
    pub station_type: u8,
    pub current_position: ReferencePosition,
}

#[derive(AsnType, Encode, Decode, Debug, Clone, PartialEq)]
#[rasn(automatic_tags)]
#[non_exhaustive]
pub struct ManeuverContainer {
    #[rasn(value("0..=65535"))]
    pub id_intersection: u16,
    #[rasn(value("0..=255"))]
    pub direction: u8,
    #[rasn(value("0..=255"))]
    pub entry_arm: u8,
}

// ---------------------------------------------------------------- CAM

#[derive(AsnType, Encode, Decode, Debug, Clone, PartialEq)]
#[rasn(automatic_tags)]
#[non_exhaustive]
pub struct MotionContainer {
    #[rasn(value("0..=3599"))]
    pub heading: u16,
    #[rasn(value("-2000..=2000"))]
    pub speed: i16,
    #[rasn(value("-3600..=3600"))]
    pub yaw_rate: i16,
    #[rasn(value("-2000..=2000"))]
    pub longitudinal_acceleration: i16,
}

#[derive(AsnType, Encode, Decode, Debug, Clone, PartialEq)]
#[rasn(automatic_tags)]
#[non_exhaustive]
pub struct CamParameters {
    #[rasn(value("0..=65535"))]
    pub generation_time: u16,
    pub basic_container: BasicContainer,
    pub motion_container: Option<MotionContainer>,
}

#[derive(AsnType, Encode, Decode, Debug, Clone, PartialEq)]
#[rasn(automatic_tags)]
pub struct Cam {
    pub header: ItsPduHeader,
    pub cam: CamParameters,
}

// ---------------------------------------------------------------- DENM

#[derive(AsnType, Encode, Decode, Debug, Clone, Copy, PartialEq, Eq)]
#[rasn(enumerated)]
pub enum DenmType {
    Trigger = 1,
    Update = 2,
    Terminate = 3,
}

#[derive(AsnType, Encode, Decode, Debug, Clone, Copy, PartialEq, Eq)]
#[rasn(enumerated)]
pub enum Termination {
    IsCancellation = 0,
    IsNegation = 1,
}

#[derive(AsnType, Encode, Decode, Debug, Clone, PartialEq)]
#[rasn(automatic_tags)]
pub struct ActionId {
    #[rasn(value("0..=4294967295"))]
    pub originating_station_id: u32,
    #[rasn(value("0..=65535"))]
    pub sequence_number: u16,
}

#[derive(AsnType, Encode, Decode, Debug, Clone, PartialEq)]
#[rasn(automatic_tags)]
#[non_exhaustive]
pub struct ManagementContainer {
    #[rasn(value("0..=255"))]
    pub station_type: u8,
    #[rasn(value("0..=18446744073709551615"))]
    pub detection_time: u64,
    #[rasn(value("0..=1000000"))]
    pub distance: u32,
    #[rasn(value("0..=86400"))]
    pub validity_duration: u32,
    pub action_id: ActionId,
    pub event_position: ReferencePosition,
    pub termination: Option<Termination>,
}

#[derive(AsnType, Encode, Decode, Debug, Clone, PartialEq)]
#[rasn(automatic_tags)]
#[non_exhaustive]
pub struct SituationContainer {
    #[rasn(value("0..=255"))]
    pub cause_code: u8,
    #[rasn(value("0..=255"))]
    pub sub_cause_code: u8,
    #[rasn(value("0..=7"))]
    pub information_quality: u8,
}

#[derive(AsnType, Encode, Decode, Debug, Clone, PartialEq)]
#[rasn(automatic_tags)]
#[non_exhaustive]
pub struct DenmParameters {
    pub message_type: DenmType,
    pub management: ManagementContainer,
    pub situation: SituationContainer,
}

#[derive(AsnType, Encode, Decode, Debug, Clone, PartialEq)]
#[rasn(automatic_tags)]
pub struct Denm {
    pub header: ItsPduHeader,
    pub denm: DenmParameters,
}

// ---------------------------------------------------------------- CPM

#[derive(AsnType, Encode, Decode, Debug, Clone, PartialEq)]
#[rasn(automatic_tags)]
#[non_exhaustive]
pub struct SensorInformation {
    #[rasn(value("0..=255"))]
    pub sensor_type: u8,
    #[rasn(value("0..=255"))]
    pub confidence: u8,
}

#[derive(AsnType, Encode, Decode, Debug, Clone, PartialEq)]
#[rasn(automatic_tags)]
#[non_exhaustive]
pub struct PerceivedObject {
    #[rasn(value("0..=65535"))]
    pub track_id: u16,
    #[rasn(value("0..=255"))]
    pub object_class: u8,
    #[rasn(value("0..=1000000"))]
    pub distance: u32,
    #[rasn(value("-2000..=2000"))]
    pub acceleration: i16,
    #[rasn(value("0..=3599"))]
    pub yaw_angle: u16,
    pub relative_position: RelativePosition,
}

#[derive(AsnType, Encode, Decode, Debug, Clone, PartialEq)]
#[rasn(automatic_tags)]
#[non_exhaustive]
pub struct CpmParameters {
    #[rasn(value("0..=65535"))]
    pub generation_time: u16,
    pub basic_container: BasicContainer,
    pub sensor_information: SensorInformation,
    #[rasn(size("0..=128"))]
    pub perceived_objects: SequenceOf<PerceivedObject>,
}

#[derive(AsnType, Encode, Decode, Debug, Clone, PartialEq)]
#[rasn(automatic_tags)]
pub struct Cpm {
    pub header: ItsPduHeader,
    pub cpm: CpmParameters,
}

// ---------------------------------------------------------------- MCM

#[derive(AsnType, Encode, Decode, Debug, Clone, PartialEq)]
#[rasn(automatic_tags)]
#[non_exhaustive]
pub struct McmParameters {
    #[rasn(value("0..=65535"))]
    pub generation_time: u16,
    pub basic_container: BasicContainer,
    pub maneuver: ManeuverContainer,
    #[rasn(value("0..=65535"))]
    pub request_id: u16,
    #[rasn(value("0..=255"))]
    pub phase: u8,
    #[rasn(value("0..=65535"))]
    pub eta: u16,
    #[rasn(value("0..=255"))]
    pub task_priority: u8,
    #[rasn(value("0..=255"))]
    pub urgency: u8,
}

#[derive(AsnType, Encode, Decode, Debug, Clone, PartialEq)]
#[rasn(automatic_tags)]
pub struct Mcm {
    pub header: ItsPduHeader,
    pub mcm: McmParameters,
}

// ---------------------------------------------------------------- ACK_MCM

#[derive(AsnType, Encode, Decode, Debug, Clone, PartialEq)]
#[rasn(automatic_tags)]
#[non_exhaustive]
pub struct DestinaterContainer {
    #[rasn(value("0..=255"))]
    pub station_type: u8,
    #[rasn(value("0..=4294967295"))]
    pub station_id: u32,
}

#[derive(AsnType, Encode, Decode, Debug, Clone, PartialEq)]
#[rasn(automatic_tags)]
#[non_exhaustive]
pub struct AckMcmParameters {
    #[rasn(value("0..=65535"))]
    pub generation_time: u16,
    pub basic_container: BasicContainer,
    pub destinater: DestinaterContainer,
    pub maneuver: ManeuverContainer,
    pub ack_mcm_response: bool,
    #[rasn(value("0..=65535"))]
    pub request_id: u16,
    #[rasn(value("0..=255"))]
    pub reason: Option<u8>,
}

#[derive(AsnType, Encode, Decode, Debug, Clone, PartialEq)]
#[rasn(automatic_tags)]
pub struct AckMcm {
    pub header: ItsPduHeader,
    pub ack_mcm: AckMcmParameters,
}

// ---------------------------------------------------------------- from coop's model

/// A message of the module as rasn types.
#[derive(Debug, Clone, PartialEq)]
pub enum Reference {
    Cam(Cam),
    Denm(Denm),
    Cpm(Cpm),
    Mcm(Mcm),
    AckMcm(AckMcm),
}

impl Reference {
    /// rasn's UPER encoding.
    pub fn encode(&self) -> Vec<u8> {
        match self {
            Self::Cam(m) => rasn::uper::encode(m),
            Self::Denm(m) => rasn::uper::encode(m),
            Self::Cpm(m) => rasn::uper::encode(m),
            Self::Mcm(m) => rasn::uper::encode(m),
            Self::AckMcm(m) => rasn::uper::encode(m),
        }
        .expect("rasn encodes every value of the module")
    }

    /// rasn's UPER decoding of `bytes` as a message of the same type as `self`.
    pub fn decode_like(&self, bytes: &[u8]) -> Result<Self, rasn::error::DecodeError> {
        Ok(match self {
            Self::Cam(_) => Self::Cam(rasn::uper::decode(bytes)?),
            Self::Denm(_) => Self::Denm(rasn::uper::decode(bytes)?),
            Self::Cpm(_) => Self::Cpm(rasn::uper::decode(bytes)?),
            Self::Mcm(_) => Self::Mcm(rasn::uper::decode(bytes)?),
            Self::AckMcm(_) => Self::AckMcm(rasn::uper::decode(bytes)?),
        })
    }
}

/// The wire integer of a model field, as the rasn field's type.
fn wire<T: Bounded, U: TryFrom<i64>>(value: T) -> U
where
    U::Error: core::fmt::Debug,
{
    U::try_from(value.to_wire()).expect("a model value fits its ASN.1 type")
}

fn header(message: &Message) -> ItsPduHeader {
    ItsPduHeader {
        protocol_version: PROTOCOL_VERSION,
        message_id: message.kind().id(),
        station_id: wire(message.station_id()),
    }
}

fn position(position: &coop_core::position::Position) -> ReferencePosition {
    ReferencePosition {
        x: wire(position.x),
        y: wire(position.y),
        z: position.z.map(wire),
    }
}

fn basic(
    station_type: coop_core::codes::StationType,
    at: &coop_core::position::Position,
) -> BasicContainer {
    BasicContainer {
        station_type: wire(station_type),
        current_position: position(at),
    }
}

fn maneuver(maneuver: &coop::ManeuverContainer) -> ManeuverContainer {
    ManeuverContainer {
        id_intersection: wire(maneuver.id_intersection),
        direction: wire(maneuver.direction),
        entry_arm: wire(maneuver.entry_arm),
    }
}

/// The rasn value of a coop message.
pub fn from_coop(message: &Message) -> Reference {
    let header = header(message);
    match message {
        Message::Cam(cam) => Reference::Cam(Cam {
            header,
            cam: CamParameters {
                generation_time: wire(cam.generation_time),
                basic_container: basic(cam.station_type, &cam.current_position),
                motion_container: cam.motion.map(|m| MotionContainer {
                    heading: wire(m.heading),
                    speed: wire(m.speed),
                    yaw_rate: wire(m.yaw_rate),
                    longitudinal_acceleration: wire(m.longitudinal_acceleration),
                }),
            },
        }),
        Message::Denm(denm) => {
            let management = &denm.management_container;
            let situation = &denm.situation_container;
            let (message_type, termination) = match denm.message_type {
                DenmMessageType::Trigger => (DenmType::Trigger, None),
                DenmMessageType::Update => (DenmType::Update, None),
                DenmMessageType::Terminate(coop::Termination::Cancellation) => {
                    (DenmType::Terminate, Some(Termination::IsCancellation))
                }
                DenmMessageType::Terminate(coop::Termination::Negation) => {
                    (DenmType::Terminate, Some(Termination::IsNegation))
                }
            };
            Reference::Denm(Denm {
                header,
                denm: DenmParameters {
                    message_type,
                    management: ManagementContainer {
                        station_type: wire(management.station_type),
                        detection_time: management.detection_time.millis(),
                        distance: wire(management.distance),
                        validity_duration: wire(management.validity_duration),
                        action_id: ActionId {
                            originating_station_id: wire(
                                management.action_id.originating_station_id,
                            ),
                            sequence_number: wire(management.action_id.sequence_number),
                        },
                        event_position: position(&management.event_position),
                        termination,
                    },
                    situation: SituationContainer {
                        cause_code: wire(situation.cause_code),
                        sub_cause_code: wire(situation.sub_cause_code),
                        information_quality: wire(situation.information_quality),
                    },
                },
            })
        }
        Message::Cpm(cpm) => Reference::Cpm(Cpm {
            header,
            cpm: CpmParameters {
                generation_time: wire(cpm.generation_time),
                basic_container: basic(cpm.station_type, &cpm.current_position),
                sensor_information: SensorInformation {
                    sensor_type: wire(cpm.sensor_information.sensor_type),
                    confidence: wire(cpm.sensor_information.confidence),
                },
                perceived_objects: cpm
                    .perceived_objects
                    .iter()
                    .map(|object| PerceivedObject {
                        track_id: wire(object.track_id),
                        object_class: wire(object.object_class),
                        distance: wire(object.distance),
                        acceleration: wire(object.acceleration),
                        yaw_angle: wire(object.yaw_angle),
                        relative_position: RelativePosition {
                            dx: wire(object.relative_position.dx),
                            dy: wire(object.relative_position.dy),
                        },
                    })
                    .collect(),
            },
        }),
        Message::Mcm(mcm) => Reference::Mcm(Mcm {
            header,
            mcm: McmParameters {
                generation_time: wire(mcm.generation_time),
                basic_container: basic(mcm.station_type, &mcm.current_position),
                maneuver: maneuver(&mcm.maneuver),
                request_id: wire(mcm.request_id),
                phase: wire(mcm.phase),
                eta: wire(mcm.eta),
                task_priority: wire(mcm.task_priority),
                urgency: wire(mcm.urgency),
            },
        }),
        Message::AckMcm(ack) => Reference::AckMcm(AckMcm {
            header,
            ack_mcm: AckMcmParameters {
                generation_time: wire(ack.generation_time),
                basic_container: basic(ack.station_type, &ack.current_position),
                destinater: DestinaterContainer {
                    station_type: wire(ack.destinater.station_type),
                    station_id: wire(ack.destinater.station_id),
                },
                maneuver: maneuver(&ack.maneuver),
                ack_mcm_response: ack.ack_mcm_response,
                request_id: wire(ack.request_id),
                reason: ack.reason.map(wire),
            },
        }),
    }
}
