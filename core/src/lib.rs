//! The sans-IO core of coop: the cooperation messages of Grosset et al. (CAM, DENM, CPM,
//! MCM, ACK_MCM) as Rust types, with the units and ids they are made of.
//!
//! # Layout
//! - [`message`]: the five messages, one module each, documented with the paper figure
//!   they come from, and [`message::Message`] / [`message::MessageKind`] over them.
//! - [`units`]: quantities (positions, headings, speeds, ...) stored as the scaled integers
//!   that travel on the wire, with constructors and accessors in metres, radians and seconds.
//! - [`position`]: positions in the site frame, offsets from them.
//! - [`ids`]: station, intersection, request and track ids.
//! - [`codes`]: the paper's code lists (station type, cause code, ...), each open to values
//!   a newer sender may add.
//! - [`keys`]: the key expressions messages travel on, built and parsed as types.
//! - [`services`]: the cooperative services as state machines driven by the caller's clock:
//!   CA (CAM generation), DEN (DENM events), CP (perception and collision risk), the local
//!   dynamic map and the intersection negotiation, and [`Services`](services::Services),
//!   which composes them into one station's.
//! - [`random`]: a seeded generator, for the network emulator and the simulator.
//! - [`Bounded`]: the wire range of every integer field, which the codecs encode generically.
//!
//! # Why the model stores wire integers
//! A message that exists can always be encoded: every field type refuses values outside
//! its ASN.1 range when it is built (from metres or from the wire), so encoders cannot
//! fail and decoding then re-encoding is exact. Quantisation happens once, where a value
//! enters the model (see `docs/messages.md` for each range and resolution).
//!
//! Nothing in this crate reads a clock, opens a socket or starts a runtime: time and
//! randomness come in as arguments.
//!
//! # The drive loop
//! A runtime (the tokio driver of the `coop` crate, the simulator, a test) drives a
//! station's [`Services`](services::Services) with four kinds of input, each with the time it happens:
//! - `handle_pose(now, position, motion)` when the vehicle's odometry has a new pose;
//! - `handle_scan(now, detections)` for each complete sensor scan;
//! - `handle_message(now, message)` for each message received from another station;
//! - `handle_timeout(now)` when the time `next_wakeup()` gave has come.
//!
//! After any of them it drains `poll_transmit()` (messages to publish, each with its
//! topic) and `poll_event()` (advice to stop, slow or proceed, alerts, map changes), then
//! sleeps until the next input or `next_wakeup()`, whichever is first. Because the station
//! only ever sees the times it is given, the same loop runs on the wall clock and on a
//! virtual one, and a run on a virtual clock is the same every time.
//!
//! ```
//! use coop_core::codes::StationType;
//! use coop_core::ids::StationId;
//! use coop_core::position::Position;
//! use coop_core::services::{Services, ServicesConfig};
//! use coop_core::units::Timestamp;
//! use nalgebra::Point2;
//!
//! let mut beacon = Services::new(ServicesConfig::BEACON, StationId(900), StationType::Beacon)?;
//! let mut sent = Vec::new();
//! let mut drain = |station: &mut Services, now: Timestamp| {
//!     while let Some(outgoing) = station.poll_transmit() {
//!         sent.push((now, outgoing.topic)); // a runtime publishes it here
//!     }
//! };
//! let here = Position::from_metres(Point2::new(5.0, 5.0))?;
//! beacon.handle_pose(Timestamp(0), here, None);
//! drain(&mut beacon, Timestamp(0));
//! // A virtual clock: jump from one wake-up to the next.
//! while let Some(now) = beacon.next_wakeup().filter(|&t| t <= Timestamp(3_000)) {
//!     beacon.handle_timeout(now);
//!     drain(&mut beacon, now);
//! }
//! // A fixed beacon's CAM goes out once a second (T_max).
//! let times: Vec<u64> = sent.iter().map(|(t, _)| t.millis()).collect();
//! assert_eq!(times, [0, 1_000, 2_000, 3_000]);
//! # Ok::<(), Box<dyn std::error::Error>>(())
//! ```

#![forbid(unsafe_code)]

mod bounded;
pub mod codes;
pub mod ids;
pub mod keys;
mod macros;
pub mod message;
pub mod position;
pub mod random;
#[cfg(feature = "serde")]
mod serde_support;
pub mod services;
pub mod units;

pub use bounded::{Bounded, RangeError};
/// The nalgebra this crate's API uses (points and vectors in metres), so users need not match its version.
pub use nalgebra;
