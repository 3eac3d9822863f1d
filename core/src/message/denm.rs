//! DENM, the Decentralized Environmental Notification Message (paper Figs. 1.5, 1.6; the
//! Alert_msg of the authors' earlier work).

use crate::codes::{CauseCode, StationType, SubCauseCode};
use crate::ids::{ActionId, StationId};
use crate::position::Position;
use crate::units::{Distance, InformationQuality, Timestamp, ValidityDuration};

/// An alert about an event, such as a collision risk (paper Fig. 1.5: ItsPduHeader with
/// message_type, Termination, ManagementContainer, SituationContainer).
#[derive(Debug, Clone, PartialEq, Eq, Hash)]
#[cfg_attr(
    feature = "serde",
    derive(serde::Serialize, serde::Deserialize),
    serde(deny_unknown_fields)
)]
pub struct Denm {
    /// The sender.
    pub station_id: StationId,
    /// Where the event is in its life: TRIGGER, UPDATE, or TERMINATE with its kind.
    pub message_type: DenmMessageType,
    /// About the event and its detection.
    pub management_container: ManagementContainer,
    /// What happens.
    pub situation_container: SituationContainer,
}

/// The step of an event's life a DENM reports (paper: message_type TRIGGER = 1, UPDATE = 2,
/// TERMINATE = 3). A TERMINATE says who ends the event, so the two cannot disagree.
///
/// This list is closed: a receiver that does not know a step cannot act on it.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
#[cfg_attr(
    feature = "serde",
    derive(serde::Serialize, serde::Deserialize),
    serde(rename_all = "snake_case")
)]
pub enum DenmMessageType {
    /// TRIGGER = 1: a new event.
    Trigger,
    /// UPDATE = 2: new information about an event already triggered.
    Update,
    /// TERMINATE = 3: the event is over.
    Terminate(Termination),
}

impl DenmMessageType {
    /// The paper's code.
    pub const fn code(self) -> u8 {
        match self {
            Self::Trigger => 1,
            Self::Update => 2,
            Self::Terminate(_) => 3,
        }
    }
}

/// Who ends an event (ETSI Termination).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
#[cfg_attr(
    feature = "serde",
    derive(serde::Serialize, serde::Deserialize),
    serde(rename_all = "snake_case")
)]
pub enum Termination {
    /// The station that triggered the event ends it.
    Cancellation,
    /// Another station reports that the event is no longer there.
    Negation,
}

/// About the event and its detection (paper Fig. 1.6: management_container), with the
/// fields needed to name and place the event (added, as in ETSI).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
#[cfg_attr(
    feature = "serde",
    derive(serde::Serialize, serde::Deserialize),
    serde(deny_unknown_fields)
)]
pub struct ManagementContainer {
    /// The sender's kind.
    pub station_type: StationType,
    /// When the event was detected.
    pub detection_time: Timestamp,
    /// Distance from the sender to the event.
    pub distance: Distance,
    /// How long after `detection_time` the event stays valid unless updated.
    pub validity_duration: ValidityDuration,
    /// Which event this is; UPDATE and TERMINATE repeat the TRIGGER's; added.
    pub action_id: ActionId,
    /// Where the event is; added.
    pub event_position: Position,
}

/// What happens (paper Fig. 1.6: situation_container).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
#[cfg_attr(
    feature = "serde",
    derive(serde::Serialize, serde::Deserialize),
    serde(deny_unknown_fields)
)]
pub struct SituationContainer {
    /// The cause.
    pub cause_code: CauseCode,
    /// The sub-cause.
    pub sub_cause_code: SubCauseCode,
    /// How far the information can be trusted.
    pub information_quality: InformationQuality,
}
