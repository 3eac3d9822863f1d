//! coop: cooperation messages for industrial autonomous vehicles (AGVs, AMRs), simulators and
//! infrastructure beacons, after Grosset et al., "Collision and Obstacle Avoidance for
//! Industrial Autonomous Vehicles".
//!
//! The five messages of the paper — CAM (awareness), DENM (alerts), CPM (perception), MCM
//! (maneuver requests) and ACK_MCM (answers) — as Rust types ([`Cam`], [`Denm`], [`Cpm`],
//! [`Mcm`], [`AckMcm`]), and the codecs that put them on the wire ([`codec`]): UPER of a
//! normative ASN.1 module, bincode, JSON, and CDR of the messages as ROS 2 types.
//!
//! ```
//! use coop::codec::{Codec, Uper};
//! use coop::codes::{Direction, ManeuverPhase, StationType};
//! use coop::ids::{EntryArm, IntersectionId, RequestId, StationId, TaskPriority, Urgency};
//! use coop::message::ManeuverContainer;
//! use coop::nalgebra::Point2;
//! use coop::position::Position;
//! use coop::units::{Eta, GenerationTime};
//! use coop::{Mcm, Message};
//!
//! // Robot 7 asks to cross intersection 3 straight on, arriving in 1.5 s.
//! let request = Mcm {
//!     station_id: StationId(7),
//!     generation_time: GenerationTime(1234),
//!     station_type: StationType::Iav,
//!     current_position: Position::from_metres(Point2::new(10.0, 4.5))?,
//!     maneuver: ManeuverContainer {
//!         id_intersection: IntersectionId(3),
//!         direction: Direction::Straight,
//!         entry_arm: EntryArm(2),
//!     },
//!     request_id: RequestId(1),
//!     phase: ManeuverPhase::Request,
//!     eta: Eta::from_seconds(1.5)?,
//!     task_priority: TaskPriority(5),
//!     urgency: Urgency(0),
//! };
//! let bytes = Uper.encode(&Message::Mcm(request.clone()));
//! assert_eq!(Uper.decode(&bytes)?, Message::Mcm(request));
//! # Ok::<(), Box<dyn std::error::Error>>(())
//! ```

#![forbid(unsafe_code)]

pub use coop_core::message::{AckMcm, Cam, Cpm, Denm, Mcm, Message, MessageKind};
pub use coop_core::{Bounded, RangeError, codes, ids, keys, nalgebra, position, units};

pub mod logging;
pub mod receive;
#[cfg(feature = "zenoh")]
pub mod ros2;
pub mod runtime;
#[cfg(feature = "zenoh")]
pub mod secure_options;

/// End-to-end security: signed envelopes, the verifier, the roster (docs/security.md).
pub mod security {
    pub use coop_security::*;
}
pub mod sim;
pub mod station;

/// The cooperative services (sans IO: CA, DEN, CP, the local dynamic map) and the core
/// station that composes them; [`runtime`] drives one on the network.
pub mod services {
    pub use coop_core::services::{ca, cp, den, ldm, negotiation};
    pub use coop_core::station;
}

/// The parts of the messages (containers, lists) and the protocol version.
pub mod message {
    pub use coop_core::message::{
        DenmMessageType, Destinater, ManagementContainer, ManeuverContainer, MessageType, Motion,
        PROTOCOL_VERSION, PerceivedObject, PerceivedObjects, SensorInformation, SituationContainer,
        Termination,
    };
}

/// Codecs: UPER, bincode, JSON and ROS 2 CDR behind one trait.
pub mod codec {
    pub use coop_codecs::*;
}

/// Transports: the trait, the in-memory bus with its network emulator, Zenoh.
pub mod transport {
    pub use coop_transport::*;
}
