//! One short line per message, for `coop spy`.

use coop::position::Position;
use coop::{DenmMessageType, Message};

/// What a reader wants to see first of a message.
pub(super) fn summary(message: &Message) -> String {
    match message {
        Message::Cam(cam) => {
            let mut line = format!("at {}", at(&cam.current_position));
            if let Some(motion) = &cam.motion {
                line += &format!(
                    " heading {:.1}° speed {:.2} m/s",
                    motion.heading.radians().to_degrees(),
                    motion.speed.metres_per_second()
                );
            }
            line
        }
        Message::Denm(denm) => {
            let situation = &denm.situation_container;
            let phase = match denm.message_type {
                DenmMessageType::Trigger => "trigger".to_owned(),
                DenmMessageType::Update => "update".to_owned(),
                DenmMessageType::Terminate(termination) => format!("terminate ({termination:?})"),
            };
            let management = &denm.management_container;
            format!(
                "{phase} {}/{} event {}#{} at {}",
                situation.cause_code,
                situation.sub_cause_code,
                management.action_id.originating_station_id,
                management.action_id.sequence_number,
                at(&management.event_position)
            )
        }
        Message::Cpm(cpm) => format!(
            "at {} sees {} objects",
            at(&cpm.current_position),
            cpm.number_of_perceived_objects()
        ),
        Message::Mcm(mcm) => format!(
            "{} request {} at intersection {} from arm {} going {} eta {:.1} s priority {} urgency {}",
            mcm.phase,
            mcm.request_id,
            mcm.maneuver.id_intersection,
            mcm.maneuver.entry_arm,
            mcm.maneuver.direction,
            mcm.eta.seconds(),
            mcm.task_priority,
            mcm.urgency
        ),
        Message::AckMcm(ack) => {
            let answer = if ack.ack_mcm_response {
                "accepts"
            } else {
                "refuses"
            };
            let reason = ack.reason.map(|r| format!(" ({r})")).unwrap_or_default();
            format!(
                "{answer} request {} of station {} at intersection {}{reason}",
                ack.request_id, ack.destinater.station_id, ack.maneuver.id_intersection
            )
        }
    }
}

fn at(position: &Position) -> String {
    let point = position.point();
    format!("({:.2}, {:.2}) m", point.x, point.y)
}
