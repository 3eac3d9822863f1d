//! `coop demo`: the paper's Gazebo crossing (Fig. 1.15) as messages, in every codec.

use std::io::Write;

use coop::codec::{Codec, CodecId, Json};
use coop::codes::{
    AckReason, CauseCode, Direction, ManeuverPhase, ObjectClass, SensorConfidence, SensorType,
    StationType, SubCauseCode,
};
use coop::ids::{
    ActionId, EntryArm, IntersectionId, RequestId, SequenceNumber, StationId, TaskPriority,
    TrackId, Urgency,
};
use coop::nalgebra::{Point2, Vector2};
use coop::position::{Offset, Position};
use coop::units::{
    Acceleration, Distance, Eta, GenerationTime, Heading, InformationQuality, Speed, Timestamp,
    ValidityDuration, YawRate,
};
use coop::{AckMcm, Cam, Cpm, Denm, Mcm, Message, RangeError};
use coop::{
    DenmMessageType, Destinater, ManagementContainer, ManeuverContainer, Motion, PerceivedObject,
    PerceivedObjects, SensorInformation, SituationContainer,
};

use super::CliError;

pub(super) fn run(mut out: impl Write) -> Result<(), CliError> {
    let messages = scene()?;
    writeln!(
        out,
        "coop demo: robot 2 meets an obstacle while robots 2 and 3 negotiate intersection 1"
    )?;
    writeln!(
        out,
        "(the Gazebo crossing of Grosset et al., Fig. 1.15), in every codec of this build\n"
    )?;
    writeln!(
        out,
        "{:<8} {:<8} {:>5}  {:<10} bytes",
        "message", "codec", "size", "round trip"
    )?;
    for message in &messages {
        for id in CodecId::ALL {
            let Some(codec) = id.codec() else { continue };
            let bytes = codec.encode(message);
            let back = codec.decode(&bytes);
            let verdict = match &back {
                Ok(decoded) if decoded == message => "ok".to_owned(),
                Ok(_) => "DIFFERS".to_owned(),
                Err(error) => format!("ERROR {error}"),
            };
            let shown = match id {
                CodecId::Json => String::from_utf8_lossy(&bytes).into_owned(),
                _ => super::hex::encode(&bytes),
            };
            writeln!(
                out,
                "{:<8} {:<8} {:>5}  {:<10} {shown}",
                message.kind(),
                id,
                bytes.len(),
                verdict
            )?;
        }
    }
    writeln!(
        out,
        "\nTry: echo '{}' | coop encode --codec uper",
        String::from_utf8_lossy(&Json.encode(&messages[0]))
    )?;
    Ok(())
}

/// One message of each kind from the scene: robot 2 drives north towards intersection 1,
/// its lidar sees a pallet 0.4 m ahead (inside the safety distance), robot 3 answers its
/// request.
fn scene() -> Result<[Message; 5], RangeError> {
    let robot2 = StationId(2);
    let robot3 = StationId(3);
    let here = Position::from_metres(Point2::new(4.2, -1.35))?;
    let now = Timestamp::from_millis(1_765_000_000_123);
    let generation_time = GenerationTime::from_timestamp(now);
    let maneuver = ManeuverContainer {
        id_intersection: IntersectionId(1),
        direction: Direction::Straight,
        entry_arm: EntryArm(2),
    };
    let cam = Cam {
        station_id: robot2,
        generation_time,
        station_type: StationType::Iav,
        current_position: here,
        motion: Some(Motion {
            heading: Heading::from_radians(core::f64::consts::FRAC_PI_2)?,
            speed: Speed::from_metres_per_second(0.22)?,
            yaw_rate: YawRate::from_radians_per_second(0.0)?,
            longitudinal_acceleration: Acceleration::from_metres_per_second_squared(-0.5)?,
        }),
    };
    let pallet = PerceivedObject {
        track_id: TrackId(1),
        object_class: ObjectClass::Object,
        distance: Distance::from_metres(0.4)?,
        acceleration: Acceleration::from_metres_per_second_squared(0.0)?,
        yaw_angle: Heading::from_radians(0.0)?,
        relative_position: Offset::from_metres(Vector2::new(0.0, 0.4))?,
    };
    let cpm = Cpm {
        station_id: robot2,
        generation_time,
        station_type: StationType::Iav,
        current_position: here,
        sensor_information: SensorInformation {
            sensor_type: SensorType::Lidar,
            confidence: SensorConfidence::High,
        },
        perceived_objects: PerceivedObjects::try_from(vec![pallet])?,
    };
    let denm = Denm {
        station_id: robot2,
        message_type: DenmMessageType::Trigger,
        management_container: ManagementContainer {
            station_type: StationType::Iav,
            detection_time: now,
            distance: Distance::from_metres(0.4)?,
            validity_duration: ValidityDuration::from_seconds(10.0)?,
            action_id: ActionId {
                originating_station_id: robot2,
                sequence_number: SequenceNumber(1),
            },
            event_position: Position::from_metres(Point2::new(4.2, -0.95))?,
        },
        situation_container: SituationContainer {
            cause_code: CauseCode::CollisionRisk,
            sub_cause_code: SubCauseCode::LongitudinalCollisionRisk,
            information_quality: InformationQuality::new(5)?,
        },
    };
    let mcm = Mcm {
        station_id: robot2,
        generation_time,
        station_type: StationType::Iav,
        current_position: here,
        maneuver,
        request_id: RequestId(1),
        phase: ManeuverPhase::Request,
        eta: Eta::from_seconds(4.5)?,
        task_priority: TaskPriority(3),
        urgency: Urgency(0),
    };
    let ack = AckMcm {
        station_id: robot3,
        generation_time,
        station_type: StationType::Iav,
        current_position: Position::from_metres(Point2::new(6.0, 0.1))?,
        destinater: Destinater {
            station_type: StationType::Iav,
            station_id: robot2,
        },
        maneuver,
        ack_mcm_response: false,
        request_id: RequestId(1),
        reason: Some(AckReason::HigherPriority),
    };
    Ok([cam.into(), cpm.into(), denm.into(), mcm.into(), ack.into()])
}

#[cfg(test)]
mod tests {
    #[test]
    fn every_message_round_trips_in_every_codec() {
        let mut out = Vec::new();
        super::run(&mut out).unwrap();
        let text = String::from_utf8(out).unwrap();
        let rows: Vec<&str> = text.lines().filter(|line| line.contains(" ok ")).collect();
        // Five messages in each codec of the build.
        let codecs = coop::codec::CodecId::ALL
            .iter()
            .filter(|id| id.codec().is_some())
            .count();
        assert!(codecs >= 1);
        assert_eq!(rows.len(), 5 * codecs, "{text}");
        assert!(
            !text.contains("DIFFERS") && !text.contains("ERROR"),
            "{text}"
        );
    }
}
