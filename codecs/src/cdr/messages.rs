//! The five messages as the ROS 2 types of `ros2/coop_msgs/msg`, field by field in their
//! order there. Quantities travel in SI units (`float64`), code lists as their `uint8` code,
//! optional parts as sequences of at most one element.
//!
//! Encoders destructure their message without `..`, so a field added to the model does not
//! compile until the ROS type carries it.

use super::stream::{CdrReader, CdrWriter, error};
use crate::error::{within, within_element};
use crate::{DecodeError, DecodeErrorKind};
use coop_core::codes::{
    AckReason, CauseCode, Direction, ManeuverPhase, ObjectClass, SensorConfidence, SensorType,
    StationType, SubCauseCode,
};
use coop_core::ids::{ActionId, StationId};
use coop_core::message::{
    AckMcm, Cam, Cpm, Denm, DenmMessageType, Destinater, ManagementContainer, ManeuverContainer,
    Mcm, Motion, PerceivedObject, PerceivedObjects, SensorInformation, SituationContainer,
    Termination,
};
use coop_core::position::{Offset, Position};
use coop_core::units::{
    Acceleration, Altitude, Coordinate, Distance, Eta, GenerationTime, Heading, RelativeCoordinate,
    Speed, Timestamp, ValidityDuration, YawRate,
};

// ------------------------------------------------------------------ shared parts

/// `float64[] current_position`: [x, y] or [x, y, z], metres.
fn write_position(w: &mut CdrWriter<'_>, position: &Position) {
    let Position { x, y, z } = position;
    w.count(if z.is_some() { 3 } else { 2 });
    w.f64(x.metres());
    w.f64(y.metres());
    if let Some(z) = z {
        w.f64(z.metres());
    }
}

fn read_position(r: &mut CdrReader<'_>) -> Result<Position, DecodeError> {
    let count = r.count("length", 2, 3)?;
    Ok(Position {
        x: r.si("x", Coordinate::from_metres)?,
        y: r.si("y", Coordinate::from_metres)?,
        z: if count == 3 {
            Some(r.si("z", Altitude::from_metres)?)
        } else {
            None
        },
    })
}

/// `StationType` is a message of one `uint8 value`.
fn read_station_type(r: &mut CdrReader<'_>) -> Result<StationType, DecodeError> {
    r.u8("value").map(StationType::from_code)
}

/// `uint16 generation_time`, `StationType station_type`, `float64[] current_position`: the
/// part that follows the header in four of the messages.
fn write_basic(
    w: &mut CdrWriter<'_>,
    generation_time: GenerationTime,
    station_type: StationType,
    position: &Position,
) {
    w.u16(generation_time.0);
    w.u8(station_type.code());
    write_position(w, position);
}

fn read_basic(
    r: &mut CdrReader<'_>,
) -> Result<(GenerationTime, StationType, Position), DecodeError> {
    let generation_time = GenerationTime(r.u16("generation_time")?);
    let station_type = read_station_type(r).map_err(within("station_type"))?;
    let position = read_position(r).map_err(within("current_position"))?;
    Ok((generation_time, station_type, position))
}

fn write_maneuver(w: &mut CdrWriter<'_>, maneuver: &ManeuverContainer) {
    let ManeuverContainer {
        id_intersection,
        direction,
        entry_arm,
    } = maneuver;
    w.u16(id_intersection.0);
    w.u8(direction.code());
    w.u8(entry_arm.0);
}

fn read_maneuver(r: &mut CdrReader<'_>) -> Result<ManeuverContainer, DecodeError> {
    Ok(ManeuverContainer {
        id_intersection: r.u16("id_intersection")?.into(),
        direction: Direction::from_code(r.u8("direction")?),
        entry_arm: r.u8("entry_arm")?.into(),
    })
}

/// A sequence of at most one element: ROS 2's way to say "optional".
fn read_presence(r: &mut CdrReader<'_>) -> Result<bool, DecodeError> {
    Ok(r.count("length", 0, 1)? == 1)
}

// ------------------------------------------------------------------ CAM

pub(super) fn write_cam(w: &mut CdrWriter<'_>, cam: &Cam) {
    let Cam {
        station_id: _, // in the header
        generation_time,
        station_type,
        current_position,
        motion,
    } = cam;
    write_basic(w, *generation_time, *station_type, current_position);
    w.count(usize::from(motion.is_some()));
    if let Some(motion) = motion {
        let Motion {
            heading,
            speed,
            yaw_rate,
            longitudinal_acceleration,
        } = motion;
        w.f64(heading.radians());
        w.f64(speed.metres_per_second());
        w.f64(yaw_rate.radians_per_second());
        w.f64(longitudinal_acceleration.metres_per_second_squared());
    }
}

pub(super) fn read_cam(r: &mut CdrReader<'_>, station_id: StationId) -> Result<Cam, DecodeError> {
    let (generation_time, station_type, current_position) = read_basic(r)?;
    let motion = if read_presence(r).map_err(within("motion"))? {
        Some(read_motion(r).map_err(within("motion[0]"))?)
    } else {
        None
    };
    Ok(Cam {
        station_id,
        generation_time,
        station_type,
        current_position,
        motion,
    })
}

fn read_motion(r: &mut CdrReader<'_>) -> Result<Motion, DecodeError> {
    Ok(Motion {
        heading: r.si("heading", Heading::from_radians)?,
        speed: r.si("speed", Speed::from_metres_per_second)?,
        yaw_rate: r.si("yaw_rate", YawRate::from_radians_per_second)?,
        longitudinal_acceleration: r.si(
            "longitudinal_acceleration",
            Acceleration::from_metres_per_second_squared,
        )?,
    })
}

// ------------------------------------------------------------------ DENM

pub(super) fn write_denm(w: &mut CdrWriter<'_>, denm: &Denm) {
    let Denm {
        station_id: _,
        message_type,
        management_container,
        situation_container,
    } = denm;
    let ManagementContainer {
        station_type,
        detection_time,
        distance,
        validity_duration,
        action_id,
        event_position,
    } = management_container;
    let SituationContainer {
        cause_code,
        sub_cause_code,
        information_quality,
    } = situation_container;
    w.u8(message_type.code());
    w.u8(station_type.code());
    w.u64(detection_time.millis());
    w.f64(distance.metres());
    w.u32(validity_duration.raw());
    let ActionId {
        originating_station_id,
        sequence_number,
    } = action_id;
    w.u32(originating_station_id.0);
    w.u16(sequence_number.0);
    write_position(w, event_position);
    match message_type {
        DenmMessageType::Terminate(termination) => {
            w.count(1);
            w.u8(termination_code(*termination));
        }
        DenmMessageType::Trigger | DenmMessageType::Update => w.count(0),
    }
    w.u8(cause_code.code());
    w.u8(sub_cause_code.code());
    w.u8(information_quality.code());
}

const fn termination_code(termination: Termination) -> u8 {
    match termination {
        Termination::Cancellation => 0,
        Termination::Negation => 1,
    }
}

pub(super) fn read_denm(r: &mut CdrReader<'_>, station_id: StationId) -> Result<Denm, DecodeError> {
    // Closed on purpose, as in the ASN.1 module: a receiver that does not know a
    // lifecycle step cannot act on it.
    let message_type = r.enumerated("message_type", 1..=3)?;
    let (management_container, termination) =
        read_management(r).map_err(within("management_container"))?;
    let message_type = match (message_type, termination) {
        (1, None) => DenmMessageType::Trigger,
        (2, None) => DenmMessageType::Update,
        (3, Some(termination)) => DenmMessageType::Terminate(termination),
        _ => {
            return Err(error(DecodeErrorKind::Inconsistent {
                field: "management_container.termination".to_owned(),
                reason: "present if and only if message_type is TERMINATE",
            }));
        }
    };
    let situation_container = read_situation(r).map_err(within("situation_container"))?;
    Ok(Denm {
        station_id,
        message_type,
        management_container,
        situation_container,
    })
}

fn read_management(
    r: &mut CdrReader<'_>,
) -> Result<(ManagementContainer, Option<Termination>), DecodeError> {
    let station_type = read_station_type(r).map_err(within("station_type"))?;
    let detection_time = Timestamp::from_millis(r.u64("detection_time")?);
    let distance = r.si("distance", Distance::from_metres)?;
    let validity_duration = r.u32("validity_duration")?;
    let validity_duration: ValidityDuration = r.in_range("validity_duration", validity_duration)?;
    let action_id = ActionId {
        originating_station_id: r.u32("action_id.originating_station_id")?.into(),
        sequence_number: r.u16("action_id.sequence_number")?.into(),
    };
    let event_position = read_position(r).map_err(within("event_position"))?;
    let termination = if read_presence(r).map_err(within("termination"))? {
        Some(match r.enumerated("termination[0]", 0..=1)? {
            0 => Termination::Cancellation,
            _ => Termination::Negation,
        })
    } else {
        None
    };
    let management = ManagementContainer {
        station_type,
        detection_time,
        distance,
        validity_duration,
        action_id,
        event_position,
    };
    Ok((management, termination))
}

fn read_situation(r: &mut CdrReader<'_>) -> Result<SituationContainer, DecodeError> {
    let cause_code = CauseCode::from_code(r.u8("cause_code.value")?);
    let sub_cause_code = SubCauseCode::from_code(r.u8("sub_cause_code.value")?);
    let information_quality = r.u8("information_quality")?;
    Ok(SituationContainer {
        cause_code,
        sub_cause_code,
        information_quality: r.in_range("information_quality", information_quality)?,
    })
}

// ------------------------------------------------------------------ CPM

pub(super) fn write_cpm(w: &mut CdrWriter<'_>, cpm: &Cpm) {
    let Cpm {
        station_id: _,
        generation_time,
        station_type,
        current_position,
        sensor_information,
        perceived_objects,
    } = cpm;
    write_basic(w, *generation_time, *station_type, current_position);
    let SensorInformation {
        sensor_type,
        confidence,
    } = sensor_information;
    w.u8(sensor_type.code());
    w.u8(confidence.code());
    w.count(perceived_objects.len());
    for object in perceived_objects {
        let PerceivedObject {
            track_id,
            object_class,
            distance,
            acceleration,
            yaw_angle,
            relative_position: Offset { dx, dy },
        } = object;
        w.u16(track_id.0);
        w.u8(object_class.code());
        w.f64(distance.metres());
        w.f64(acceleration.metres_per_second_squared());
        w.f64(yaw_angle.radians());
        w.f64(dx.metres());
        w.f64(dy.metres());
    }
}

pub(super) fn read_cpm(r: &mut CdrReader<'_>, station_id: StationId) -> Result<Cpm, DecodeError> {
    let (generation_time, station_type, current_position) = read_basic(r)?;
    let sensor_information = SensorInformation {
        sensor_type: SensorType::from_code(r.u8("sensor_information.type")?),
        confidence: SensorConfidence::from_code(r.u8("sensor_information.confidence")?),
    };
    let count = r
        .count("length", 0, PerceivedObjects::MAX)
        .map_err(within("perceived_objects"))?;
    let mut objects = Vec::with_capacity(count);
    for index in 0..count {
        objects.push(read_object(r).map_err(within_element("perceived_objects", index))?);
    }
    Ok(Cpm {
        station_id,
        generation_time,
        station_type,
        current_position,
        sensor_information,
        // The count was checked against the same bound.
        perceived_objects: PerceivedObjects::try_from(objects).expect("at most MAX objects"),
    })
}

fn read_object(r: &mut CdrReader<'_>) -> Result<PerceivedObject, DecodeError> {
    Ok(PerceivedObject {
        track_id: r.u16("track_id")?.into(),
        object_class: ObjectClass::from_code(r.u8("object_class")?),
        distance: r.si("distance", Distance::from_metres)?,
        acceleration: r.si("acceleration", Acceleration::from_metres_per_second_squared)?,
        yaw_angle: r.si("yaw_angle", Heading::from_radians)?,
        relative_position: Offset {
            dx: r.si("relative_position[0]", RelativeCoordinate::from_metres)?,
            dy: r.si("relative_position[1]", RelativeCoordinate::from_metres)?,
        },
    })
}

// ------------------------------------------------------------------ MCM

pub(super) fn write_mcm(w: &mut CdrWriter<'_>, mcm: &Mcm) {
    let Mcm {
        station_id: _,
        generation_time,
        station_type,
        current_position,
        maneuver,
        request_id,
        phase,
        eta,
        task_priority,
        urgency,
    } = mcm;
    write_basic(w, *generation_time, *station_type, current_position);
    write_maneuver(w, maneuver);
    w.u16(request_id.0);
    w.u8(phase.code());
    w.f64(eta.seconds());
    w.u8(task_priority.0);
    w.u8(urgency.0);
}

pub(super) fn read_mcm(r: &mut CdrReader<'_>, station_id: StationId) -> Result<Mcm, DecodeError> {
    let (generation_time, station_type, current_position) = read_basic(r)?;
    Ok(Mcm {
        station_id,
        generation_time,
        station_type,
        current_position,
        maneuver: read_maneuver(r).map_err(within("maneuver"))?,
        request_id: r.u16("request_id")?.into(),
        phase: ManeuverPhase::from_code(r.u8("phase")?),
        eta: r.si("eta", Eta::from_seconds)?,
        task_priority: r.u8("task_priority")?.into(),
        urgency: r.u8("urgency")?.into(),
    })
}

// ------------------------------------------------------------------ ACK_MCM

pub(super) fn write_ack_mcm(w: &mut CdrWriter<'_>, ack: &AckMcm) {
    let AckMcm {
        station_id: _,
        generation_time,
        station_type,
        current_position,
        destinater,
        maneuver,
        ack_mcm_response,
        request_id,
        reason,
    } = ack;
    write_basic(w, *generation_time, *station_type, current_position);
    let Destinater {
        station_type: destinater_type,
        station_id: destinater_id,
    } = destinater;
    w.u8(destinater_type.code());
    w.u32(destinater_id.0);
    write_maneuver(w, maneuver);
    w.bool(*ack_mcm_response);
    w.u16(request_id.0);
    w.count(usize::from(reason.is_some()));
    if let Some(reason) = reason {
        w.u8(reason.code());
    }
}

pub(super) fn read_ack_mcm(
    r: &mut CdrReader<'_>,
    station_id: StationId,
) -> Result<AckMcm, DecodeError> {
    let (generation_time, station_type, current_position) = read_basic(r)?;
    let destinater = Destinater {
        station_type: read_station_type(r).map_err(within("station_type_destinater"))?,
        station_id: r.u32("station_id_destinater")?.into(),
    };
    let maneuver = read_maneuver(r).map_err(within("maneuver"))?;
    let ack_mcm_response = r.bool("ack_mcm_response")?;
    let request_id = r.u16("request_id")?.into();
    let reason = if read_presence(r).map_err(within("reason"))? {
        Some(AckReason::from_code(r.u8("reason[0]")?))
    } else {
        None
    };
    Ok(AckMcm {
        station_id,
        generation_time,
        station_type,
        current_position,
        destinater,
        maneuver,
        ack_mcm_response,
        request_id,
        reason,
    })
}
