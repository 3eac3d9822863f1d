//! The CAM of `codecs/asn1/coop.asn` as rasn types: the reference implementation the
//! benchmark measures the hand-written UPER codec against, on the same ASN.1 types.

#![allow(missing_docs, unreachable_pub, dead_code)]

use coop_core::message::{Cam as CoopCam, MessageKind, PROTOCOL_VERSION};
use rasn::prelude::*;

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
#[non_exhaustive]
pub struct BasicContainer {
    #[rasn(value("0..=255"))]
    pub station_type: u8,
    pub current_position: ReferencePosition,
}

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

/// The rasn value of a coop CAM.
pub fn from_coop(cam: &CoopCam) -> Cam {
    Cam {
        header: ItsPduHeader {
            protocol_version: PROTOCOL_VERSION,
            message_id: MessageKind::Cam.id(),
            station_id: cam.station_id.0,
        },
        cam: CamParameters {
            generation_time: cam.generation_time.0,
            basic_container: BasicContainer {
                station_type: cam.station_type.code(),
                current_position: ReferencePosition {
                    x: cam.current_position.x.raw(),
                    y: cam.current_position.y.raw(),
                    z: cam.current_position.z.map(|z| z.raw()),
                },
            },
            motion_container: cam.motion.map(|m| MotionContainer {
                heading: m.heading.raw(),
                speed: m.speed.raw(),
                yaw_rate: m.yaw_rate.raw(),
                longitudinal_acceleration: m.longitudinal_acceleration.raw(),
            }),
        },
    }
}
