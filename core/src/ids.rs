//! Identifiers and small integers of the messages. Any value of the Rust integer type is
//! valid on the wire.

use crate::macros::whole_range_integer;

whole_range_integer! {
    /// A station: a vehicle, a beacon, a pedestrian's tag (paper: uint32 station_id).
    StationId(u32) = "StationId"
}

whole_range_integer! {
    /// An intersection of the site map (paper: uint8 id_intersection, widened to 16 bits
    /// so that a large site can number all its intersections).
    IntersectionId(u16) = "IntersectionId"
}

whole_range_integer! {
    /// The arm of an intersection a vehicle enters from, as the site map numbers them.
    EntryArm(u8) = "EntryArm"
}

whole_range_integer! {
    /// A maneuver request of one station; it wraps around, and an ACK_MCM names the request
    /// it answers so that an answer to an old request is never taken for a new one.
    RequestId(u16) = "RequestId"
}

whole_range_integer! {
    /// The identity of a perceived object across CPMs of one sender.
    TrackId(u16) = "TrackId"
}

whole_range_integer! {
    /// The sequence number of a DENM event of one originating station.
    SequenceNumber(u16) = "SequenceNumber"
}

whole_range_integer! {
    /// Priority of the task behind a maneuver request; higher goes first.
    TaskPriority(u8) = "TaskPriority"
}

whole_range_integer! {
    /// Urgency of a maneuver request; higher goes first.
    Urgency(u8) = "Urgency"
}

/// Names one DENM event: the station that detected it and its sequence number there (as
/// ETSI ActionID). UPDATE and TERMINATE carry the action id of the TRIGGER they follow.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
#[cfg_attr(
    feature = "serde",
    derive(serde::Serialize, serde::Deserialize),
    serde(deny_unknown_fields)
)]
pub struct ActionId {
    /// The station that detected the event.
    pub originating_station_id: StationId,
    /// The event's number at that station.
    pub sequence_number: SequenceNumber,
}
