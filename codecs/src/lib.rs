//! Wire codecs for the coop messages, behind one small trait.
//!
//! | codec | feature | content type | for |
//! |---|---|---|---|
//! | [`Uper`] | `uper` | `application/coop+uper;v=1` | the wire default; normative module in `asn1/coop.asn` |
//! | [`Bincode`] | `bincode` | `application/coop+bincode;v=1` | fast, Rust to Rust |
//! | [`Json`] | `json` | `application/coop+json;v=1` | tools, logs, scripts, other languages |
//! | [`Cdr`] | `cdr` | `application/coop+cdr;v=1` | ROS 2: the types of `ros2/coop_msgs` |
//!
//! The content type travels with each sample (Zenoh's `Encoding`), so a receiver decodes
//! whatever codec a sender chose: see [`CodecId::from_content_type`]. UPER's is the wire
//! default, [`coop_core::keys::DEFAULT_CONTENT_TYPE`], which a transport sends as its own
//! default encoding: no bytes on Zenoh.
//!
//! Encoding cannot fail: the model only holds values its wire ranges allow. Decoding
//! refuses anything but one whole, valid message with a [`DecodeError`] that names the
//! codec, the field and, for UPER, the bit offset; it never panics and never returns part
//! of a message.
//!
//! ```
//! use coop_codecs::{Codec, Uper};
//! use coop_core::codes::StationType;
//! use coop_core::ids::StationId;
//! use coop_core::position::Position;
//! use coop_core::units::GenerationTime;
//! use coop_core::message::{Cam, Message};
//! use coop_core::nalgebra::Point2;
//!
//! let cam = Cam {
//!     station_id: StationId(7),
//!     generation_time: GenerationTime(1234),
//!     station_type: StationType::Iav,
//!     current_position: Position::from_metres(Point2::new(12.345, -6.789))?,
//!     motion: None,
//! };
//! let bytes = Uper.encode(&Message::Cam(cam.clone()));
//! assert_eq!(bytes.len(), 16);
//! assert_eq!(Uper.decode(&bytes)?, Message::Cam(cam));
//! # Ok::<(), Box<dyn std::error::Error>>(())
//! ```

#![forbid(unsafe_code)]

#[cfg(feature = "bincode")]
mod bincode;
#[cfg(feature = "cdr")]
mod cdr;
mod codec;
mod error;
#[cfg(feature = "json")]
mod json;
#[cfg(feature = "uper")]
mod uper;

#[cfg(feature = "bincode")]
pub use crate::bincode::Bincode;
#[cfg(feature = "cdr")]
pub use cdr::Cdr;
pub use codec::{Codec, CodecId, UnknownCodec, decode_as};
pub use error::{DecodeError, DecodeErrorKind};
#[cfg(feature = "json")]
pub use json::Json;
#[cfg(feature = "uper")]
pub use uper::Uper;
