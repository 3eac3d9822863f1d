//! ACK_MCM, the answer to an MCM (paper Figs. 1.18, 1.19; Bahnes' Ack_msg).

use crate::codes::{AckReason, StationType};
use crate::ids::{RequestId, StationId};
use crate::message::ManeuverContainer;
use crate::position::Position;
use crate::units::GenerationTime;

/// One station's answer to another's maneuver request (paper Fig. 1.18: ItsPduHeader,
/// GenerationTime, BasicContainer, DestinaterContainer, ManeuverContainer, AckResponse),
/// naming the request it answers (added) so that an old answer is never taken for a new one.
#[derive(Debug, Clone, PartialEq, Eq, Hash)]
#[cfg_attr(
    feature = "serde",
    derive(serde::Deserialize),
    serde(deny_unknown_fields)
)]
pub struct AckMcm {
    /// The sender (the station answering).
    pub station_id: StationId,
    /// When the answer was generated.
    pub generation_time: GenerationTime,
    /// The sender's kind.
    pub station_type: StationType,
    /// The sender's position.
    pub current_position: Position,
    /// The station whose request this answers.
    pub destinater: Destinater,
    /// The maneuver answered, as requested.
    pub maneuver: ManeuverContainer,
    /// true: accept; false: refuse (paper: bool ack_mcm_response).
    pub ack_mcm_response: bool,
    /// The request answered; added.
    pub request_id: RequestId,
    /// Why; added.
    #[cfg_attr(feature = "serde", serde(default))]
    pub reason: Option<AckReason>,
}

// Optional fields are left out of JSON when absent, kept in binary formats.
#[cfg(feature = "serde")]
crate::serde_support::serialize_with_optionals!(AckMcm { station_id, generation_time, station_type, current_position, destinater, maneuver, ack_mcm_response, request_id ; reason });

/// The station an ACK_MCM is for (paper Fig. 1.19: station_type_destinater,
/// station_id_destinater).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
#[cfg_attr(
    feature = "serde",
    derive(serde::Serialize, serde::Deserialize),
    serde(deny_unknown_fields)
)]
pub struct Destinater {
    /// Its kind.
    pub station_type: StationType,
    /// Its id.
    pub station_id: StationId,
}
