//! CAM, the Cooperative Awareness Message (paper Figs. 1.3, 1.4; Bahnes' Hello_msg).

use crate::codes::StationType;
use crate::ids::StationId;
use crate::position::Position;
use crate::units::{Acceleration, GenerationTime, Heading, Speed, YawRate};

/// Where a station is, sent periodically so that others know it is there (paper Fig. 1.3:
/// ItsPduHeader, GenerationTime, BasicContainer with CurrentPosition and StationType).
#[derive(Debug, Clone, PartialEq, Eq, Hash)]
#[cfg_attr(
    feature = "serde",
    derive(serde::Deserialize),
    serde(deny_unknown_fields)
)]
pub struct Cam {
    /// The sender.
    pub station_id: StationId,
    /// When the CAM was generated.
    pub generation_time: GenerationTime,
    /// The sender's kind.
    pub station_type: StationType,
    /// The sender's position.
    pub current_position: Position,
    /// How the sender moves; added (the CA generation rules and trajectory prediction need it).
    #[cfg_attr(feature = "serde", serde(default))]
    pub motion: Option<Motion>,
}

// Optional fields are left out of JSON when absent, kept in binary formats.
#[cfg(feature = "serde")]
crate::serde_support::serialize_with_optionals!(Cam { station_id, generation_time, station_type, current_position ; motion });

/// How a station moves (added to the paper's CAM, after ETSI's high-frequency container).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
#[cfg_attr(
    feature = "serde",
    derive(serde::Serialize, serde::Deserialize),
    serde(deny_unknown_fields)
)]
pub struct Motion {
    /// Direction of travel.
    pub heading: Heading,
    /// Signed speed along the heading.
    pub speed: Speed,
    /// Turn rate.
    pub yaw_rate: YawRate,
    /// Acceleration along the heading.
    pub longitudinal_acceleration: Acceleration,
}
