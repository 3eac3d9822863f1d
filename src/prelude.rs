//! What an application usually names: `use coop::prelude::*;`.
//!
//! The station and its runtime, the five messages and their parts, the ids, units and code
//! lists they are made of, positions in the site frame, and the services' inputs and
//! outputs. A name of the application's own wins over one the globs bring in.

#[cfg(feature = "zenoh")]
pub use crate::ZenohConfig;
pub use crate::codec::{Codec, CodecId};
pub use crate::codes::*;
pub use crate::ids::*;
pub use crate::nalgebra::{Point2, Vector2};
pub use crate::position::{Offset, Position};
pub use crate::services::cp::Detection;
pub use crate::services::den::EventReport;
pub use crate::services::guard::{GuardConfig, Zone};
pub use crate::services::negotiation::{CrossingRequest, NegotiationEvent, Policy};
pub use crate::services::{Advice, Clearance, Hazard, ServiceEvent, Services, ServicesConfig};
pub use crate::units::*;
pub use crate::{
    AckMcm, Cam, Cpm, Denm, DenmMessageType, Destinater, ManagementContainer, ManeuverContainer,
    Mcm, Message, MessageKind, MessageType, Motion, PerceivedObject, PerceivedObjects, Received,
    Runtime, Scope, Selection, SensorInformation, SituationContainer, Station, StationBuilder,
    Subscription, Termination,
};
