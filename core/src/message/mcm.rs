//! MCM, the Maneuver Coordination Message (paper Figs. 1.16, 1.17; Bahnes' Coop_msg).

use crate::codes::{Direction, ManeuverPhase, StationType};
use crate::ids::{EntryArm, IntersectionId, RequestId, StationId, TaskPriority, Urgency};
use crate::position::Position;
use crate::units::{Eta, GenerationTime};

/// A vehicle's request to cross an intersection, and then its progress through it (paper
/// Fig. 1.16: ItsPduHeader, GenerationTime, BasicContainer, ManeuverContainer), with what
/// a negotiation needs (added: request id, phase, ETA, task priority, urgency).
#[derive(Debug, Clone, PartialEq, Eq, Hash)]
#[cfg_attr(
    feature = "serde",
    derive(serde::Serialize, serde::Deserialize),
    serde(deny_unknown_fields)
)]
pub struct Mcm {
    /// The sender.
    pub station_id: StationId,
    /// When the MCM was generated.
    pub generation_time: GenerationTime,
    /// The sender's kind.
    pub station_type: StationType,
    /// The sender's position.
    pub current_position: Position,
    /// Which maneuver, at which intersection.
    pub maneuver: ManeuverContainer,
    /// This request among the sender's requests; added.
    pub request_id: RequestId,
    /// Where the sender is in the negotiation; added.
    pub phase: ManeuverPhase,
    /// Time to the stop line; added.
    pub eta: Eta,
    /// The priority of the sender's task; added.
    pub task_priority: TaskPriority,
    /// The urgency of the sender's task; added.
    pub urgency: Urgency,
}

/// A maneuver at an intersection (paper Fig. 1.17: maneuver, with id_intersection and
/// direction; the entry arm is added so that non-conflicting maneuvers can cross together).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
#[cfg_attr(
    feature = "serde",
    derive(serde::Serialize, serde::Deserialize),
    serde(deny_unknown_fields)
)]
pub struct ManeuverContainer {
    /// The intersection.
    pub id_intersection: IntersectionId,
    /// Where the vehicle leaves it.
    pub direction: Direction,
    /// Where the vehicle enters it; added.
    pub entry_arm: EntryArm,
}
