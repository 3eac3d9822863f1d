//! Proptest strategies for every message: any valid value of each field, of each type.
//! Apart from the golden vectors so that the codecs' own unit tests (`src/uper`) can take
//! them too: this file needs only coop-core and proptest.

#![allow(dead_code, unreachable_pub)] // each test binary uses its own part

use coop_core::Bounded;
use coop_core::ids::ActionId;
use coop_core::message::{
    AckMcm, Cam, Cpm, Denm, DenmMessageType, Destinater, ManagementContainer, ManeuverContainer,
    Mcm, Message, Motion, PerceivedObject, PerceivedObjects, SensorInformation, SituationContainer,
    Termination,
};
use coop_core::position::{Offset, Position};
use coop_core::units::Timestamp;
use proptest::prelude::*;

/// Any value of a field, from its wire range.
pub fn field<T: Bounded + std::fmt::Debug>() -> impl Strategy<Value = T> {
    (T::MIN..=T::MAX).prop_map(|raw| T::from_wire(raw).expect("in range"))
}

pub fn position() -> impl Strategy<Value = Position> {
    (field(), field(), proptest::option::of(field())).prop_map(|(x, y, z)| Position { x, y, z })
}

fn offset() -> impl Strategy<Value = Offset> {
    (field(), field()).prop_map(|(dx, dy)| Offset { dx, dy })
}

fn maneuver() -> impl Strategy<Value = ManeuverContainer> {
    (field(), field(), field()).prop_map(|(id_intersection, direction, entry_arm)| {
        ManeuverContainer {
            id_intersection,
            direction,
            entry_arm,
        }
    })
}

pub fn cam() -> impl Strategy<Value = Cam> {
    let motion = (field(), field(), field(), field()).prop_map(
        |(heading, speed, yaw_rate, longitudinal_acceleration)| Motion {
            heading,
            speed,
            yaw_rate,
            longitudinal_acceleration,
        },
    );
    (
        field(),
        field(),
        field(),
        position(),
        proptest::option::of(motion),
    )
        .prop_map(
            |(station_id, generation_time, station_type, current_position, motion)| Cam {
                station_id,
                generation_time,
                station_type,
                current_position,
                motion,
            },
        )
}

fn denm() -> impl Strategy<Value = Denm> {
    let message_type = prop_oneof![
        Just(DenmMessageType::Trigger),
        Just(DenmMessageType::Update),
        Just(DenmMessageType::Terminate(Termination::Cancellation)),
        Just(DenmMessageType::Terminate(Termination::Negation)),
    ];
    let management = (
        field(),
        any::<u64>(),
        field(),
        field(),
        (field(), field()),
        position(),
    )
        .prop_map(
            |(
                station_type,
                detection,
                distance,
                validity_duration,
                (station, sequence),
                event_position,
            )| {
                ManagementContainer {
                    station_type,
                    detection_time: Timestamp(detection),
                    distance,
                    validity_duration,
                    action_id: ActionId {
                        originating_station_id: station,
                        sequence_number: sequence,
                    },
                    event_position,
                }
            },
        );
    let situation = (field(), field(), field()).prop_map(
        |(cause_code, sub_cause_code, information_quality)| SituationContainer {
            cause_code,
            sub_cause_code,
            information_quality,
        },
    );
    (field(), message_type, management, situation).prop_map(
        |(station_id, message_type, management_container, situation_container)| Denm {
            station_id,
            message_type,
            management_container,
            situation_container,
        },
    )
}

fn perceived_object() -> impl Strategy<Value = PerceivedObject> {
    (field(), field(), field(), field(), field(), offset()).prop_map(
        |(track_id, object_class, distance, acceleration, yaw_angle, relative_position)| {
            PerceivedObject {
                track_id,
                object_class,
                distance,
                acceleration,
                yaw_angle,
                relative_position,
            }
        },
    )
}

fn cpm() -> impl Strategy<Value = Cpm> {
    let objects = prop_oneof![
        9 => proptest::collection::vec(perceived_object(), 0..8),
        1 => proptest::collection::vec(perceived_object(), 120..=PerceivedObjects::MAX),
    ]
    .prop_map(|objects| PerceivedObjects::try_from(objects).expect("at most MAX"));
    let sensor = (field(), field()).prop_map(|(sensor_type, confidence)| SensorInformation {
        sensor_type,
        confidence,
    });
    (field(), field(), field(), position(), sensor, objects).prop_map(
        |(
            station_id,
            generation_time,
            station_type,
            current_position,
            sensor_information,
            perceived_objects,
        )| {
            Cpm {
                station_id,
                generation_time,
                station_type,
                current_position,
                sensor_information,
                perceived_objects,
            }
        },
    )
}

fn mcm() -> impl Strategy<Value = Mcm> {
    (
        (field(), field(), field(), position()),
        maneuver(),
        (field(), field(), field(), field(), field()),
    )
        .prop_map(
            |(
                (station_id, generation_time, station_type, current_position),
                maneuver,
                (request_id, phase, eta, task_priority, urgency),
            )| Mcm {
                station_id,
                generation_time,
                station_type,
                current_position,
                maneuver,
                request_id,
                phase,
                eta,
                task_priority,
                urgency,
            },
        )
}

fn ack_mcm() -> impl Strategy<Value = AckMcm> {
    (
        (field(), field(), field(), position()),
        (field(), field()),
        maneuver(),
        (any::<bool>(), field(), proptest::option::of(field())),
    )
        .prop_map(
            |(
                (station_id, generation_time, station_type, current_position),
                (destinater_type, destinater_id),
                maneuver,
                (ack_mcm_response, request_id, reason),
            )| AckMcm {
                station_id,
                generation_time,
                station_type,
                current_position,
                destinater: Destinater {
                    station_type: destinater_type,
                    station_id: destinater_id,
                },
                maneuver,
                ack_mcm_response,
                request_id,
                reason,
            },
        )
}

/// Any valid message of any of the five types.
pub fn message() -> impl Strategy<Value = Message> {
    prop_oneof![
        cam().prop_map(Message::Cam),
        denm().prop_map(Message::Denm),
        cpm().prop_map(Message::Cpm),
        mcm().prop_map(Message::Mcm),
        ack_mcm().prop_map(Message::AckMcm),
    ]
}
