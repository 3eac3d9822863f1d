//! The key expressions coop messages travel on (the table of `docs/keys.md`).
//!
//! | what | key |
//! |---|---|
//! | a station's awareness | `coop/v1/{site}/station/{station}/cam` |
//! | a station's perception | `coop/v1/{site}/station/{station}/cpm` |
//! | awareness, tiled | `coop/v1/{site}/tile/{size}/{x}/{y}/cam/{station}` |
//! | perception, tiled | `coop/v1/{site}/tile/{size}/{x}/{y}/cpm/{station}` |
//! | a station's events | `coop/v1/{site}/station/{station}/denm/{sequence}` |
//! | a maneuver request | `coop/v1/{site}/intersection/{intersection}/mcm/{station}` |
//! | a reply to one station | `coop/v1/{site}/intersection/{intersection}/ack/{to}/{from}` |
//! | presence | `coop/v1/{site}/alive/{station_type}/{station}` |
//!
//! Every key is built and parsed here, so no other code formats key strings: a [`Topic`]
//! is where one message goes, a [`Selection`] what a subscriber wants, turned into the key
//! expressions to subscribe with. Keys are scoped by [`Site`].

mod parse;
mod selection;
#[cfg(test)]
mod tests;
mod tiles;

use std::fmt::{self, Write as _};
use std::sync::Arc;

use crate::codes::StationType;
use crate::ids::{IntersectionId, SequenceNumber, StationId};
use crate::message::{Message, MessageKind};

use parse::{ChunkParser, Chunks, parse_station_type};
pub use selection::{Scope, Selection, published_by};
pub use tiles::{Tile, Tiling};

/// The first chunks of every coop key: the product and the version of this key scheme.
pub const PREFIX: &str = "coop/v1";

/// What a sample under [`PREFIX`] holds when it names no content type: UPER, the wire
/// default. A transport sends it as its own default encoding, which on Zenoh takes no
/// bytes; naming it would add 29 bytes to every 22-byte CAM (docs/keys.md, "Encodings").
pub const DEFAULT_CONTENT_TYPE: &str = "application/coop+uper;v=1";

/// The longest site name accepted, in bytes.
pub const MAX_SITE_LEN: usize = 64;

/// Why a site name or a key is refused.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum KeyError {
    /// Site names are 1 to 64 bytes of `A-Z a-z 0-9 _ - .`: one key chunk, no wildcard.
    #[error("site name {0:?}: use 1 to 64 of the characters A-Z a-z 0-9 _ - .")]
    BadSite(String),
    /// The key does not start with `coop/v1/`.
    #[error("not a coop v1 key: {0:?}")]
    NotCoop(String),
    /// The chunks after the site name no known topic.
    #[error("unknown coop topic in {0:?}")]
    UnknownTopic(String),
    /// Tiles are 1 to 1000 m a side, in whole metres.
    #[error("a tile is 1 to 1000 whole metres a side, not {0}")]
    BadTileSize(u32),
    /// A chunk that must be a number is not one, or is out of range.
    #[error("in {key:?}: {chunk:?} is not a valid {what}")]
    BadNumber {
        /// The whole key.
        key: String,
        /// The offending chunk.
        chunk: String,
        /// What the chunk should hold.
        what: &'static str,
    },
}

/// A site: one warehouse or plant, the scope of every key. Cheap to clone.
#[derive(Debug, Clone, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub struct Site(Arc<str>);

impl Site {
    /// A site of this name; refused unless it is one plain key chunk (see [`KeyError::BadSite`]).
    pub fn new(name: &str) -> Result<Self, KeyError> {
        if !Self::is_valid(name) {
            return Err(KeyError::BadSite(name.to_owned()));
        }
        Ok(Self(name.into()))
    }

    /// Whether `name` is a valid site name (without building a site).
    pub fn is_valid(name: &str) -> bool {
        let plain = |b: u8| b.is_ascii_alphanumeric() || matches!(b, b'_' | b'-' | b'.');
        !name.is_empty() && name.len() <= MAX_SITE_LEN && name.bytes().all(plain)
    }

    /// The site's name.
    pub fn as_str(&self) -> &str {
        &self.0
    }

    /// `coop/v1/{site}`, the root of the site's keys.
    fn root(&self) -> String {
        format!("{PREFIX}/{}", self.0)
    }
}

impl fmt::Display for Site {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(&self.0)
    }
}

impl std::str::FromStr for Site {
    type Err = KeyError;

    fn from_str(name: &str) -> Result<Self, KeyError> {
        Self::new(name)
    }
}

/// Where one message or presence token goes: a key of the table without its site.
///
/// Every topic names its publisher at a fixed place: the station keys lie under the publisher's
/// own `station/{id}/`, and the intersection and presence keys end with its id. So a few
/// access-control rules per station (`station/{id}/**`, `intersection/*/mcm/{id}`,
/// `intersection/*/ack/*/{id}`, `alive/*/{id}`) let each one write only its own keys.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Topic {
    /// `station/{station}/cam`
    Cam {
        /// The sender.
        station: StationId,
    },
    /// `station/{station}/cpm`
    Cpm {
        /// The sender.
        station: StationId,
    },
    /// `tile/{size}/{x}/{y}/cam/{station}`: a CAM where the site is tiled.
    TileCam {
        /// The tile of the CAM's position.
        tile: Tile,
        /// The sender.
        station: StationId,
    },
    /// `tile/{size}/{x}/{y}/cpm/{station}`: a CPM where the site is tiled.
    TileCpm {
        /// The tile of the CPM's position (the sender's).
        tile: Tile,
        /// The sender.
        station: StationId,
    },
    /// `station/{station}/denm/{sequence}`
    Denm {
        /// The sender.
        station: StationId,
        /// The event's sequence number (of its action id).
        sequence: SequenceNumber,
    },
    /// `intersection/{intersection}/mcm/{station}`
    Mcm {
        /// The intersection asked for.
        intersection: IntersectionId,
        /// The sender.
        station: StationId,
    },
    /// `intersection/{intersection}/ack/{to}/{from}`
    Ack {
        /// The intersection.
        intersection: IntersectionId,
        /// The station the answer is for.
        to: StationId,
        /// The sender.
        from: StationId,
    },
    /// `alive/{station_type}/{station}`: a liveliness token, not a message.
    Alive {
        /// The station's kind, by name (`iav`, `beacon`, ...) or by code when it has none.
        station_type: StationType,
        /// The station.
        station: StationId,
    },
}

impl Topic {
    /// The topic a message is published on, from its own fields.
    #[inline]
    pub fn of(message: &Message) -> Self {
        match message {
            Message::Cam(m) => Self::Cam {
                station: m.station_id,
            },
            Message::Cpm(m) => Self::Cpm {
                station: m.station_id,
            },
            Message::Denm(m) => Self::Denm {
                station: m.station_id,
                sequence: m.management_container.action_id.sequence_number,
            },
            Message::Mcm(m) => Self::Mcm {
                intersection: m.maneuver.id_intersection,
                station: m.station_id,
            },
            Message::AckMcm(m) => Self::Ack {
                intersection: m.maneuver.id_intersection,
                to: m.destinater.station_id,
                from: m.station_id,
            },
        }
    }

    /// The topic a message is published on where the site is cut into `tiling`'s tiles
    /// (CAM and CPM under the tile of their position), or is not (`None`: [`Topic::of`]).
    #[inline]
    pub fn of_tiled(message: &Message, tiling: Option<Tiling>) -> Self {
        match (message, tiling) {
            (Message::Cam(m), Some(tiling)) => Self::TileCam {
                tile: tiling.tile_of(&m.current_position),
                station: m.station_id,
            },
            (Message::Cpm(m), Some(tiling)) => Self::TileCpm {
                tile: tiling.tile_of(&m.current_position),
                station: m.station_id,
            },
            _ => Self::of(message),
        }
    }

    /// The tiling of a tiled topic's key: with [`Topic::of_tiled`], what a receiver checks a
    /// key against the message under it with.
    pub fn tiling(&self) -> Option<Tiling> {
        match self {
            Self::TileCam { tile, .. } | Self::TileCpm { tile, .. } => {
                Some(Tiling { size: tile.size })
            }
            _ => None,
        }
    }

    /// The tile the topic belongs to, if any.
    pub const fn tile(&self) -> Option<Tile> {
        match *self {
            Self::TileCam { tile, .. } | Self::TileCpm { tile, .. } => Some(tile),
            _ => None,
        }
    }

    /// The presence topic of a station.
    pub const fn alive(station_type: StationType, station: StationId) -> Self {
        Self::Alive {
            station_type,
            station,
        }
    }

    /// The kind of message this topic carries; `None` for presence.
    pub const fn kind(&self) -> Option<MessageKind> {
        match self {
            Self::Cam { .. } | Self::TileCam { .. } => Some(MessageKind::Cam),
            Self::Cpm { .. } | Self::TileCpm { .. } => Some(MessageKind::Cpm),
            Self::Denm { .. } => Some(MessageKind::Denm),
            Self::Mcm { .. } => Some(MessageKind::Mcm),
            Self::Ack { .. } => Some(MessageKind::AckMcm),
            Self::Alive { .. } => None,
        }
    }

    /// The station that publishes on this topic.
    pub const fn publisher(&self) -> StationId {
        match *self {
            Self::Cam { station }
            | Self::Cpm { station }
            | Self::TileCam { station, .. }
            | Self::TileCpm { station, .. }
            | Self::Denm { station, .. }
            | Self::Mcm { station, .. }
            | Self::Alive { station, .. } => station,
            Self::Ack { from, .. } => from,
        }
    }

    /// The intersection the topic belongs to, if any.
    pub const fn intersection(&self) -> Option<IntersectionId> {
        match *self {
            Self::Mcm { intersection, .. } | Self::Ack { intersection, .. } => Some(intersection),
            _ => None,
        }
    }

    /// The full key on a site.
    pub fn key(&self, site: &Site) -> String {
        let mut key = String::with_capacity(PREFIX.len() + site.0.len() + 40);
        self.write_key(site, &mut key);
        key
    }

    /// Appends the full key on a site to `out` (no allocation once `out` has room).
    pub fn write_key(&self, site: &Site, out: &mut String) {
        // Writing to a String cannot fail.
        let _ = match *self {
            Self::Cam { station } => write!(out, "{PREFIX}/{site}/station/{}/cam", station.0),
            Self::Cpm { station } => write!(out, "{PREFIX}/{site}/station/{}/cpm", station.0),
            Self::TileCam { tile, station } => write!(
                out,
                "{PREFIX}/{site}/tile/{}/{}/{}/cam/{}",
                tile.size, tile.x, tile.y, station.0
            ),
            Self::TileCpm { tile, station } => write!(
                out,
                "{PREFIX}/{site}/tile/{}/{}/{}/cpm/{}",
                tile.size, tile.x, tile.y, station.0
            ),
            Self::Denm { station, sequence } => write!(
                out,
                "{PREFIX}/{site}/station/{}/denm/{}",
                station.0, sequence.0
            ),
            Self::Mcm {
                intersection,
                station,
            } => write!(
                out,
                "{PREFIX}/{site}/intersection/{}/mcm/{}",
                intersection.0, station.0
            ),
            Self::Ack {
                intersection,
                to,
                from,
            } => write!(
                out,
                "{PREFIX}/{site}/intersection/{}/ack/{}/{}",
                intersection.0, to.0, from.0
            ),
            Self::Alive {
                station_type,
                station,
            } => write!(out, "{PREFIX}/{site}/alive/{station_type}/{}", station.0),
        };
    }

    /// Parses a full key into its site name and topic.
    pub fn parse(key: &str) -> Result<(&str, Self), KeyError> {
        let rest = key
            .strip_prefix(PREFIX)
            .and_then(|rest| rest.strip_prefix('/'))
            .ok_or_else(|| KeyError::NotCoop(key.to_owned()))?;
        let mut chunks = Chunks(Some(rest));
        let site = chunks.next().unwrap_or_default();
        if !Site::is_valid(site) {
            return Err(KeyError::BadSite(site.to_owned()));
        }
        let mut chunks = ChunkParser { key, chunks };
        let unknown = || KeyError::UnknownTopic(key.to_owned());
        let topic = match chunks.next().ok_or_else(unknown)? {
            "station" => {
                let station = chunks.number("station id", StationId)?;
                match chunks.next().ok_or_else(unknown)? {
                    "cam" => Self::Cam { station },
                    "cpm" => Self::Cpm { station },
                    "denm" => Self::Denm {
                        station,
                        sequence: chunks.number("sequence number", SequenceNumber)?,
                    },
                    _ => return Err(unknown()),
                }
            }
            "tile" => {
                let tile = chunks.tile()?;
                let station_of =
                    |chunks: &mut ChunkParser<'_>| chunks.number("station id", StationId);
                match chunks.next().ok_or_else(unknown)? {
                    "cam" => Self::TileCam {
                        tile,
                        station: station_of(&mut chunks)?,
                    },
                    "cpm" => Self::TileCpm {
                        tile,
                        station: station_of(&mut chunks)?,
                    },
                    _ => return Err(unknown()),
                }
            }
            "intersection" => {
                let intersection = chunks.number("intersection id", IntersectionId)?;
                match chunks.next().ok_or_else(unknown)? {
                    "mcm" => Self::Mcm {
                        intersection,
                        station: chunks.number("station id", StationId)?,
                    },
                    "ack" => Self::Ack {
                        intersection,
                        to: chunks.number("station id", StationId)?,
                        from: chunks.number("station id", StationId)?,
                    },
                    _ => return Err(unknown()),
                }
            }
            "alive" => {
                let name = chunks.next().ok_or_else(unknown)?;
                let station_type = parse_station_type(name).ok_or_else(|| KeyError::BadNumber {
                    key: key.to_owned(),
                    chunk: name.to_owned(),
                    what: "station type",
                })?;
                Self::Alive {
                    station_type,
                    station: chunks.number("station id", StationId)?,
                }
            }
            _ => return Err(unknown()),
        };
        match chunks.next() {
            None => Ok((site, topic)),
            Some(_) => Err(unknown()),
        }
    }
}
