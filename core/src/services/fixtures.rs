//! Messages for the services' tests.

use nalgebra::{Point2, Vector2};

use crate::codes::{Direction, ManeuverPhase, ObjectClass, StationType};
use crate::ids::{EntryArm, IntersectionId, RequestId, StationId, TaskPriority, TrackId, Urgency};
use crate::message::{
    Cam, Cpm, ManeuverContainer, Mcm, PerceivedObject, PerceivedObjects, SensorInformation,
};
use crate::position::{Offset, Position};
use crate::units::{Acceleration, Distance, Eta, GenerationTime, Heading, Timestamp};

pub(super) fn ms(millis: u64) -> Timestamp {
    Timestamp(millis)
}

pub(super) fn at(x: f64, y: f64) -> Position {
    Position::from_metres(Point2::new(x, y)).unwrap()
}

pub(super) fn cam(station: u32, generated: u64, x: f64, y: f64) -> Cam {
    Cam {
        station_id: StationId(station),
        generation_time: GenerationTime::from_timestamp(ms(generated)),
        station_type: StationType::Iav,
        current_position: at(x, y),
        motion: None,
    }
}

/// A CPM from `station` at (x, y) with objects at the given offsets.
pub(super) fn cpm(
    station: u32,
    generated: u64,
    x: f64,
    y: f64,
    offsets: &[(u16, f64, f64)],
) -> Cpm {
    let objects: Vec<PerceivedObject> = offsets
        .iter()
        .map(|&(track, dx, dy)| {
            let offset = Vector2::new(dx, dy);
            PerceivedObject {
                track_id: TrackId(track),
                object_class: ObjectClass::Object,
                distance: Distance::from_metres(offset.norm()).unwrap(),
                acceleration: Acceleration::new(0).unwrap(),
                yaw_angle: Heading::new(0).unwrap(),
                relative_position: Offset::from_metres(offset).unwrap(),
            }
        })
        .collect();
    Cpm {
        station_id: StationId(station),
        generation_time: GenerationTime::from_timestamp(ms(generated)),
        station_type: StationType::Iav,
        current_position: at(x, y),
        sensor_information: SensorInformation {
            sensor_type: crate::codes::SensorType::Lidar,
            confidence: crate::codes::SensorConfidence::High,
        },
        perceived_objects: PerceivedObjects::try_from(objects).unwrap(),
    }
}

pub(super) fn mcm(station: u32, generated: u64, intersection: u16, phase: ManeuverPhase) -> Mcm {
    Mcm {
        station_id: StationId(station),
        generation_time: GenerationTime::from_timestamp(ms(generated)),
        station_type: StationType::Iav,
        current_position: at(0.0, 0.0),
        maneuver: ManeuverContainer {
            id_intersection: IntersectionId(intersection),
            direction: Direction::Straight,
            entry_arm: EntryArm(0),
        },
        request_id: RequestId(1),
        phase,
        eta: Eta::new(0).unwrap(),
        task_priority: TaskPriority(0),
        urgency: Urgency(0),
    }
}
