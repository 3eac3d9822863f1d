//! CAM ::= SEQUENCE { header, cam CamParameters }.

use coop_core::ids::StationId;
use coop_core::message::Cam;
use coop_core::message::Motion;

use super::bits::{BitReader, BitWriter, within};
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
