//! CAM ::= SEQUENCE { header, cam CamParameters }.

use coop_core::codes::StationType;
use coop_core::ids::StationId;
use coop_core::message::{Cam, MessageKind, Motion, PROTOCOL_VERSION};
use coop_core::position::Position;
use coop_core::units::{Acceleration, Coordinate, GenerationTime, Heading, Speed, YawRate};

use super::bits::{BitReader, BitWriter, FixedReader, FixedWriter, bits_of, within};
use super::common::{
    read_basic_container, skip_extensions_if, write_basic_container, write_no_extensions,
};
use crate::DecodeError;

pub(super) fn encode(w: &mut BitWriter<'_>, cam: &Cam) {
    let Cam {
        station_id: _, // in the header
        generation_time,
        station_type,
        current_position,
        motion,
    } = cam;
    // CamParameters: extension bit, then the presence of motionContainer.
    write_no_extensions(w);
    w.bool(motion.is_some());
    w.bounded(*generation_time);
    write_basic_container(w, *station_type, current_position);
    if let Some(motion) = motion {
        write_motion(w, motion);
    }
}

pub(super) fn decode(r: &mut BitReader<'_>, station_id: StationId) -> Result<Cam, DecodeError> {
    let extended = r.bool("extension")?;
    let has_motion = r.bool("motion present")?;
    let generation_time = r.bounded("generation_time")?;
    let (station_type, current_position) = read_basic_container(r)?;
    let motion = if has_motion {
        Some(read_motion(r).map_err(within("motion"))?)
    } else {
        None
    };
    skip_extensions_if(r, extended)?;
    Ok(Cam {
        station_id,
        generation_time,
        station_type,
        current_position,
        motion,
    })
}

/// MotionContainer ::= SEQUENCE { heading, speed, yawRate, longitudinalAcceleration, ... }.
fn write_motion(w: &mut BitWriter<'_>, motion: &Motion) {
    let Motion {
        heading,
        speed,
        yaw_rate,
        longitudinal_acceleration,
    } = motion;
    write_no_extensions(w);
    w.bounded(*heading);
    w.bounded(*speed);
    w.bounded(*yaw_rate);
    w.bounded(*longitudinal_acceleration);
}

#[inline(always)]
fn read_motion(r: &mut BitReader<'_>) -> Result<Motion, DecodeError> {
    let extended = r.bool("extension")?;
    let motion = Motion {
        heading: r.bounded("heading")?,
        speed: r.bounded("speed")?,
        yaw_rate: r.bounded("yaw_rate")?,
        longitudinal_acceleration: r.bounded("longitudinal_acceleration")?,
    };
    skip_extensions_if(r, extended)?;
    Ok(motion)
}

/// The bits of the CAM that nearly every moving robot sends: a motion container, no
/// altitude, no extension in any container. Its fields have fixed places, so it is read
/// and written by [`FixedReader`] and [`FixedWriter`]; any other CAM by the general code
/// above, which gives the same bytes and the same messages (the tests of `uper/mod.rs`
/// check both ways on random values, and on random corruptions of them).
const TYPICAL_BITS: u32 = 8 + 8 + bits_of::<StationId>() // ItsPduHeader
    + 2 + bits_of::<GenerationTime>() // CamParameters: extension bit, motion present
    + 1 + bits_of::<StationType>() // BasicContainer: extension bit
    + 1 + 2 * bits_of::<Coordinate>() // ReferencePosition: z absent
    + 1 + bits_of::<Heading>() + bits_of::<Speed>() + bits_of::<YawRate>() + bits_of::<Acceleration>();

/// Its length in bytes (22).
pub(super) const TYPICAL_LEN: usize = TYPICAL_BITS.div_ceil(8) as usize;
const _: () = assert!(TYPICAL_LEN <= super::bits::FIXED_MAX_BYTES);

/// Writes `cam` whole, header included, if it has the typical shape; returns whether it did.
#[inline]
pub(super) fn encode_typical(cam: &Cam, out: &mut Vec<u8>) -> bool {
    let Cam {
        station_id,
        generation_time,
        station_type,
        current_position: Position { x, y, z: None },
        motion:
            Some(Motion {
                heading,
                speed,
                yaw_rate,
                longitudinal_acceleration,
            }),
    } = cam
    else {
        return false;
    };
    let mut w = FixedWriter::new();
    w.bits(u64::from(PROTOCOL_VERSION), 8);
    w.bits(u64::from(MessageKind::Cam.id()), 8);
    w.bounded(*station_id);
    w.bits(0b01, 2);
    w.bounded(*generation_time);
    w.bool(false);
    w.bounded(*station_type);
    w.bool(false);
    w.bounded(*x);
    w.bounded(*y);
    w.bool(false);
    w.bounded(*heading);
    w.bounded(*speed);
    w.bounded(*yaw_rate);
    w.bounded(*longitudinal_acceleration);
    debug_assert_eq!(w.position(), TYPICAL_BITS);
    w.finish(out);
    true
}

/// The CAM in `bytes` if they hold one of the typical shape, all of it valid (the padding
/// bits zero); `None` for anything else, which the general decoder then reads, and refuses
/// with the reason if it is no valid message.
#[inline]
pub(super) fn decode_typical(bytes: &[u8]) -> Option<Cam> {
    let mut r = FixedReader::new(bytes, TYPICAL_LEN)?;
    if r.bits(8) != u64::from(PROTOCOL_VERSION) || r.bits(8) != u64::from(MessageKind::Cam.id()) {
        return None;
    }
    let station_id = r.bounded()?;
    if r.bits(2) != 0b01 {
        return None;
    }
    let generation_time = r.bounded()?;
    if r.bool() {
        return None;
    }
    let station_type = r.bounded()?;
    if r.bool() {
        return None;
    }
    let current_position = Position {
        x: r.bounded()?,
        y: r.bounded()?,
        z: None,
    };
    if r.bool() {
        return None;
    }
    let motion = Motion {
        heading: r.bounded()?,
        speed: r.bounded()?,
        yaw_rate: r.bounded()?,
        longitudinal_acceleration: r.bounded()?,
    };
    debug_assert_eq!(r.position(), TYPICAL_BITS);
    let padding = 8 * TYPICAL_LEN as u32 - TYPICAL_BITS;
    if padding > 0 && r.bits(padding) != 0 {
        return None;
    }
    Some(Cam {
        station_id,
        generation_time,
        station_type,
        current_position,
        motion: Some(motion),
    })
}
