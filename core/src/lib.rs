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
//! - [`services`]: the cooperative services as state machines driven by the caller's clock.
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

#![forbid(unsafe_code)]

mod bounded;
pub mod codes;
pub mod ids;
pub mod keys;
mod macros;
pub mod message;
pub mod position;
#[cfg(feature = "serde")]
mod serde_support;
pub mod services;
pub mod units;

pub use bounded::{Bounded, RangeError};
/// The nalgebra this crate's API uses (points and vectors in metres), so users need not match its version.
pub use nalgebra;
