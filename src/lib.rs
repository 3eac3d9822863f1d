//! coop: industrial autonomous vehicles (AGVs, AMRs), simulators and infrastructure beacons
//! that cooperate over Zenoh, after Grosset et al., "Collision and Obstacle Avoidance for
//! Industrial Autonomous Vehicles". They exchange five messages — CAM (awareness), DENM
//! (alerts), CPM (perception), MCM (maneuver requests) and ACK_MCM (answers) — and use them
//! to avoid collisions and obstacles and to cross intersections without deadlock.
//!
//! # Where to start
//! A [`Station`] is one robot, beacon or monitor on the site's network: built with
//! [`Station::builder`], it publishes messages on the keys their fields give and hands
//! out [`Subscription`]s that yield each message [`Received`] from another station, with
//! its sender and arrival time. That is the messaging SDK.
//!
//! A robot that wants the cooperation itself hands its station to a [`Runtime`], with the
//! station's [`Services`](services::Services): when to send a CAM, DENM alerts, what its
//! sensors see (CPM), the local dynamic map, and the intersection negotiation. The robot
//! then gives the runtime its poses and scans and obeys the advice it gets back.
//!
//! `use coop::prelude::*;` brings in what an application usually names.
//!
//! # A first program
//! Robot 7 says where it is, and prints where the others are:
//!
//! ```no_run
//! use coop::prelude::*;
//!
//! # #[tokio::main]
//! # async fn main() -> Result<(), Box<dyn std::error::Error>> {
//! // A Zenoh peer that finds the others by multicast on the LAN.
//! let station = Station::builder("plant", StationId(7))
//!     .zenoh(ZenohConfig::default())
//!     .build()
//!     .await?;
//! let mut cams = station.subscribe::<Cam>(Scope::Site)?;
//! station.publish(&Message::Cam(Cam {
//!     station_id: StationId(7),
//!     generation_time: GenerationTime(0),
//!     station_type: StationType::Iav,
//!     current_position: Position::from_metres(Point2::new(12.5, -3.0))?,
//!     motion: None,
//! }))?;
//! while let Some(cam) = cams.recv().await {
//!     println!("station {} is at {}", cam.sender, cam.message.current_position.point());
//! }
//! # Ok(())
//! # }
//! ```
//!
//! The messages are plain Rust types ([`Cam`], [`Denm`], [`Cpm`], [`Mcm`], [`AckMcm`]) of
//! wire integers with constructors in metres, radians and seconds ([`units`]); the
//! [`codec`]s put them on the wire (UPER of a normative ASN.1 module by default; bincode,
//! JSON, and CDR of the ROS 2 types):
//!
//! ```
//! use coop::codec::{Codec, Uper};
//! use coop::prelude::*;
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
//!
//! # Features
//! - `zenoh` (default): stations as Zenoh peers, clients or routers; `tls` (default): mutual
//!   TLS links.
//! - `uper`, `bincode`, `json`, `cdr` (default): the codecs.
//! - `logging`: [`logging::try_init`], the `coop` command's `tracing` subscriber.
//! - `clap`: [`security::SecureOptions`] as flags of an application's own command line.
//!
//! Without Zenoh, stations run on a transport of the application's
//! ([`StationBuilder::transport`]), such as the in-memory bus of [`transport::memory`].

#![forbid(unsafe_code)]

pub use coop_core::keys::{Scope, Selection};
pub use coop_core::message::{
    AckMcm, Cam, Cpm, Denm, DenmMessageType, Destinater, ManagementContainer, ManeuverContainer,
    Mcm, Message, MessageKind, MessageType, Motion, PROTOCOL_VERSION, PerceivedObject,
    PerceivedObjects, SensorInformation, SituationContainer, Termination,
};
pub use coop_core::{Bounded, RangeError, codes, ids, nalgebra, position, random, units};
#[cfg(feature = "zenoh")]
pub use coop_transport::zenoh::ZenohConfig;
pub use runtime::{EVENT_QUEUE, Runtime, RuntimeError, RuntimeStats, Traffic};
pub use station::receive;
pub use station::{
    DEFAULT_QUEUE_CAPACITY, Listener, PresenceChange, PresenceWatch, PublishError, Received,
    Station, StationBuilder, StationError, StationStats, Subscription,
};

#[cfg(feature = "logging")]
pub mod logging;
pub mod prelude;
#[cfg(feature = "zenoh")]
pub mod ros2;
mod runtime;
pub mod security;
mod station;

/// The key expressions messages travel on, built and parsed as types (docs/keys.md); a
/// subscription names what it wants with a [`Scope`] or a [`Selection`].
pub mod keys {
    pub use coop_core::keys::{
        DEFAULT_CONTENT_TYPE, KeyError, MAX_SITE_LEN, PREFIX, Site, Tile, Tiling, Topic,
        published_by,
    };
}

/// The cooperative services of a station, sans IO, and [`Services`](services::Services),
/// which composes them; a [`Runtime`] drives them on the network.
pub mod services {
    pub use coop_core::services::*;
}

/// Codecs: UPER, bincode, JSON and ROS 2 CDR behind one trait.
pub mod codec {
    pub use coop_codecs::*;
}

/// Transports: the trait, the in-memory bus with its network emulator, Zenoh.
pub mod transport {
    #[cfg(feature = "bench-internals")]
    pub use coop_transport::clock;
    pub use coop_transport::{
        Declaration, Delivery, Handler, PresenceEvent, PresenceHandler, Publisher, QosClass,
        Transport, TransportError, keyexpr, memory, ports, testing,
    };

    /// The Zenoh backend ([`ZenohConfig`](crate::ZenohConfig) is at the crate root).
    #[cfg(feature = "zenoh")]
    pub mod zenoh {
        pub use coop_transport::zenoh::{
            Mode, Tls, WildcardKeys, ZenohTransport, content_type_of, encoding_of, priority,
        };
    }
}
