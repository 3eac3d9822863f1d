//! CPM ::= SEQUENCE { header, cpm CpmParameters }.

use coop_core::ids::StationId;
use coop_core::message::Cpm;
use coop_core::message::{PerceivedObject, PerceivedObjects, SensorInformation};

use super::bits::{BitReader, BitWriter, range_bits, within, within_element};
use super::common::{
    read_basic_container, read_offset, skip_extensions_if, write_basic_container,
    write_no_extensions, write_offset,
};
use crate::{DecodeError, DecodeErrorKind};

/// PerceivedObjects ::= SEQUENCE (SIZE (0..128)) OF PerceivedObject: the count is a
/// constrained whole number.
const COUNT_BITS: u32 = range_bits(0, PerceivedObjects::MAX as i64);

pub(super) fn encode(w: &mut BitWriter<'_>, cpm: &Cpm) {
    let Cpm {
        station_id: _, // in the header
        generation_time,
        station_type,
        current_position,
        sensor_information,
        perceived_objects,
    } = cpm;
    write_no_extensions(w);
    w.bounded(*generation_time);
    write_basic_container(w, *station_type, current_position);
    write_sensor_information(w, sensor_information);
    // PerceivedObjects holds at most 128, so the count fits its field.
    w.bits(perceived_objects.len() as u64, COUNT_BITS);
    for object in perceived_objects {
        write_object(w, object);
    }
}

pub(super) fn decode(r: &mut BitReader<'_>, station_id: StationId) -> Result<Cpm, DecodeError> {
    let extended = r.bool("extension")?;
    let generation_time = r.bounded("generation_time")?;
    let (station_type, current_position) = read_basic_container(r)?;
    let sensor_information = read_sensor_information(r).map_err(within("sensor_information"))?;
    let perceived_objects = read_objects(r)?;
    skip_extensions_if(r, extended)?;
    Ok(Cpm {
        station_id,
        generation_time,
        station_type,
        current_position,
        sensor_information,
        perceived_objects,
    })
}

fn write_sensor_information(w: &mut BitWriter<'_>, sensor: &SensorInformation) {
    let SensorInformation {
        sensor_type,
        confidence,
    } = sensor;
    write_no_extensions(w);
    w.bounded(*sensor_type);
    w.bounded(*confidence);
}

fn read_sensor_information(r: &mut BitReader<'_>) -> Result<SensorInformation, DecodeError> {
    let extended = r.bool("extension")?;
    let sensor = SensorInformation {
        sensor_type: r.bounded("sensor_type")?,
        confidence: r.bounded("confidence")?,
    };
    skip_extensions_if(r, extended)?;
    Ok(sensor)
}

fn write_object(w: &mut BitWriter<'_>, object: &PerceivedObject) {
    let PerceivedObject {
        track_id,
        object_class,
        distance,
        acceleration,
        yaw_angle,
        relative_position,
    } = object;
    write_no_extensions(w);
    w.bounded(*track_id);
    w.bounded(*object_class);
    w.bounded(*distance);
    w.bounded(*acceleration);
    w.bounded(*yaw_angle);
    write_offset(w, relative_position);
}

fn read_objects(r: &mut BitReader<'_>) -> Result<PerceivedObjects, DecodeError> {
    let read_count = |r: &mut BitReader<'_>| {
        let at_bit = r.position();
        let count = r.bits(COUNT_BITS, "count")?;
        if count > PerceivedObjects::MAX as u64 {
            return Err(r.error(DecodeErrorKind::LengthTooLarge {
                field: r.field("count"),
                length: count,
                max: PerceivedObjects::MAX as u64,
                at_bit,
            }));
        }
        Ok(count as usize)
    };
    let count = read_count(r).map_err(within("perceived_objects"))?;
    // At most 128 objects: the allocation is bounded whatever the input says.
    let mut objects = Vec::with_capacity(count);
    for index in 0..count {
        objects.push(read_object(r).map_err(within_element("perceived_objects", index))?);
    }
    // The count was checked against MAX above.
    PerceivedObjects::try_from(objects).map_err(|error| {
        r.error(DecodeErrorKind::Invalid {
            field: r.field("perceived_objects"),
            reason: error.to_string(),
        })
    })
}

fn read_object(r: &mut BitReader<'_>) -> Result<PerceivedObject, DecodeError> {
    let extended = r.bool("extension")?;
    let object = PerceivedObject {
        track_id: r.bounded("track_id")?,
        object_class: r.bounded("object_class")?,
        distance: r.bounded("distance")?,
        acceleration: r.bounded("acceleration")?,
        yaw_angle: r.bounded("yaw_angle")?,
        relative_position: read_offset(r, "relative_position")?,
    };
    skip_extensions_if(r, extended)?;
    Ok(object)
}
