//! The key expressions coop messages travel on (DESIGN §4, the table in `docs/keys.md`).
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

use std::fmt::{self, Write as _};
use std::sync::Arc;

use crate::codes::StationType;
use crate::ids::{IntersectionId, SequenceNumber, StationId};
use crate::message::{Message, MessageKind};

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

/// A square of the site's floor, `size` metres a side; tile (0, 0) has its south-west
/// corner at the site's origin. Sites with many robots publish CAM and CPM under the tile
/// the sender is in, so that a robot can subscribe to the tiles around it and hear its
/// neighbourhood, not the whole fleet (docs/keys.md).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub struct Tile {
    /// The side, m.
    pub size: u16,
    /// East, in tiles from the origin.
    pub x: i32,
    /// North, in tiles from the origin.
    pub y: i32,
}

/// How a site is cut into [`Tile`]s.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub struct Tiling {
    size: u16,
}

impl Tiling {
    /// The largest tile side, m.
    pub const MAX_SIZE: u16 = 1000;

    /// Tiles of `size` metres a side.
    ///
    /// # Errors
    /// [`KeyError::BadTileSize`] unless 1 to [`Tiling::MAX_SIZE`].
    pub fn new(size: u32) -> Result<Self, KeyError> {
        match u16::try_from(size) {
            Ok(size) if (1..=Self::MAX_SIZE).contains(&size) => Ok(Self { size }),
            _ => Err(KeyError::BadTileSize(size)),
        }
    }

    /// The side, m.
    pub const fn size(&self) -> u16 {
        self.size
    }

    /// The tile holding `position` (exact: on the position's millimetres).
    pub fn tile_of(&self, position: &crate::position::Position) -> Tile {
        let side = i32::from(self.size) * 1000;
        Tile {
            size: self.size,
            x: position.x.raw().div_euclid(side),
            y: position.y.raw().div_euclid(side),
        }
    }

    /// Every tile that reaches within `radius` metres of `position` (the tiles a square of
    /// side 2 × `radius` round it overlaps), west to east, south to north. Lazy: a huge
    /// radius over small tiles costs only what is taken. A radius that is negative or not
    /// a number counts as 0, one beyond 20 km (twice any site) as 20 km.
    pub fn around(
        &self,
        position: &crate::position::Position,
        radius: f64,
    ) -> impl Iterator<Item = Tile> + use<> {
        let (size, side) = (self.size, f64::from(self.size));
        let point = position.point();
        let radius = if radius.is_nan() {
            0.0
        } else {
            radius.clamp(0.0, 20_000.0)
        };
        // Within ±30 km over tiles of 1 m or more: always an i32.
        let span = move |centre: f64| {
            let low = ((centre - radius) / side).floor() as i32;
            let high = ((centre + radius) / side).floor() as i32;
            low..=high
        };
        let columns = span(point.x);
        span(point.y).flat_map(move |y| columns.clone().map(move |x| Tile { size, x, y }))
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

/// A station type in a key: its name when it has one, else its code (as its `Display`).
fn parse_station_type(chunk: &str) -> Option<StationType> {
    StationType::from_name(chunk).or_else(|| chunk.parse().ok().map(StationType::from_code))
}

/// The chunks of a key after its site.
struct ChunkParser<'a> {
    key: &'a str,
    chunks: Chunks<'a>,
}

/// The `/`-separated chunks of a key, as `split('/')` gives them: a byte search, which
/// costs a fraction of the general pattern search on keys this short (every message a
/// station is handed has its key parsed).
struct Chunks<'a>(Option<&'a str>);

impl<'a> Iterator for Chunks<'a> {
    type Item = &'a str;

    fn next(&mut self) -> Option<&'a str> {
        let rest = self.0?;
        match rest.bytes().position(|b| b == b'/') {
            Some(at) => {
                self.0 = Some(&rest[at + 1..]);
                Some(&rest[..at])
            }
            None => {
                self.0 = None;
                Some(rest)
            }
        }
    }
}

impl<'a> ChunkParser<'a> {
    fn next(&mut self) -> Option<&'a str> {
        self.chunks.next()
    }

    /// The next chunk as a decimal number, without sign or leading zeros, so that every
    /// number has exactly one key.
    fn number<N: TryFrom<u64>, T>(
        &mut self,
        what: &'static str,
        make: impl FnOnce(N) -> T,
    ) -> Result<T, KeyError> {
        let chunk = self.chunks.next().unwrap_or_default();
        match canonical_decimal(chunk).and_then(|n| N::try_from(n).ok()) {
            Some(n) => Ok(make(n)),
            None => Err(KeyError::BadNumber {
                key: self.key.to_owned(),
                chunk: chunk.to_owned(),
                what,
            }),
        }
    }
}

impl ChunkParser<'_> {
    /// The next three chunks as a tile: its size, then x and y (signed, written the one
    /// way: no `+`, no `-0`, no leading zero).
    fn tile(&mut self) -> Result<Tile, KeyError> {
        let size = self.number("tile size", |size: u16| size)?;
        if !(1..=Tiling::MAX_SIZE).contains(&size) {
            return Err(KeyError::BadTileSize(u32::from(size)));
        }
        let mut coordinate = || {
            let chunk = self.chunks.next().unwrap_or_default();
            let value = match chunk.strip_prefix('-') {
                Some(digits) => canonical_decimal(digits)
                    .filter(|&n| n != 0)
                    .and_then(|n| i64::try_from(n).ok())
                    .map(|n| -n),
                None => canonical_decimal(chunk).and_then(|n| i64::try_from(n).ok()),
            };
            value
                .and_then(|n| i32::try_from(n).ok())
                .ok_or_else(|| KeyError::BadNumber {
                    key: self.key.to_owned(),
                    chunk: chunk.to_owned(),
                    what: "tile coordinate",
                })
        };
        let x = coordinate()?;
        let y = coordinate()?;
        Ok(Tile { size, x, y })
    }
}

/// `chunk` as a number if it is written the one way: digits only, no leading zero.
fn canonical_decimal(chunk: &str) -> Option<u64> {
    let bytes = chunk.as_bytes();
    if bytes.is_empty() || (bytes[0] == b'0' && bytes.len() > 1) {
        return None;
    }
    bytes.iter().try_fold(0u64, |n, &b| {
        let digit = b.checked_sub(b'0').filter(|d| *d <= 9)?;
        n.checked_mul(10)?.checked_add(u64::from(digit))
    })
}

/// Which stations' messages a selection covers.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Scope {
    /// Every station on the site.
    Site,
    /// What one station publishes.
    Station(StationId),
    /// The negotiation at one intersection (MCM and ACK_MCM; nothing else is scoped so).
    Intersection(IntersectionId),
    /// The answers (ACK_MCM) addressed to one station, at any intersection.
    AddressedTo(StationId),
    /// The CAM and CPM published under one tile (nothing else is scoped so).
    Tile(Tile),
}

/// What a subscriber wants: one kind of message or all of them, within a scope.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub struct Selection {
    /// The kind of message; `None` for every kind.
    pub kind: Option<MessageKind>,
    /// Whose messages.
    pub scope: Scope,
}

impl Selection {
    /// Every message on the site.
    pub const ALL: Self = Self {
        kind: None,
        scope: Scope::Site,
    };

    /// One kind of message in a scope.
    pub const fn of(kind: MessageKind, scope: Scope) -> Self {
        Self {
            kind: Some(kind),
            scope,
        }
    }

    /// Every kind of message in a scope.
    pub const fn any(scope: Scope) -> Self {
        Self { kind: None, scope }
    }

    /// Whether a message on this topic is selected.
    pub fn matches(&self, topic: &Topic) -> bool {
        let Some(kind) = topic.kind() else {
            return false;
        };
        if self.kind.is_some_and(|wanted| wanted != kind) {
            return false;
        }
        match self.scope {
            Scope::Site => true,
            Scope::Station(station) => topic.publisher() == station,
            Scope::Intersection(intersection) => topic.intersection() == Some(intersection),
            Scope::AddressedTo(station) => matches!(topic, Topic::Ack { to, .. } if *to == station),
            Scope::Tile(tile) => topic.tile() == Some(tile),
        }
    }

    /// The key expressions that together cover exactly the selected messages: subscribe to
    /// each (Zenoh key expressions cannot say "or"). Empty when the scope cannot hold the kind
    /// (a CAM at an intersection).
    pub fn key_exprs(&self, site: &Site) -> Vec<String> {
        let root = site.root();
        let kinds: &[MessageKind] = match &self.kind {
            Some(kind) => std::slice::from_ref(kind),
            None => &MessageKind::ALL,
        };
        let by_kind = |kind: MessageKind| -> Vec<String> {
            use MessageKind::{AckMcm, Cam, Cpm, Denm, Mcm};
            let any = "*".to_owned();
            vec![match (self.scope, kind) {
                (Scope::Site | Scope::Station(_), Cam | Cpm | Denm) => {
                    let station = match self.scope {
                        Scope::Station(id) => id.0.to_string(),
                        _ => any,
                    };
                    // Awareness may be published untiled or tiled (of any size).
                    match kind {
                        Cam => {
                            return vec![
                                format!("{root}/station/{station}/cam"),
                                format!("{root}/tile/*/*/*/cam/{station}"),
                            ];
                        }
                        Cpm => {
                            return vec![
                                format!("{root}/station/{station}/cpm"),
                                format!("{root}/tile/*/*/*/cpm/{station}"),
                            ];
                        }
                        _ => format!("{root}/station/{station}/denm/*"),
                    }
                }
                (Scope::Tile(tile), Cam | Cpm) => format!(
                    "{root}/tile/{}/{}/{}/{}/*",
                    tile.size,
                    tile.x,
                    tile.y,
                    if kind == Cam { "cam" } else { "cpm" }
                ),
                (Scope::Site, Mcm) => format!("{root}/intersection/*/mcm/*"),
                (Scope::Site, AckMcm) => format!("{root}/intersection/*/ack/*/*"),
                (Scope::Station(id), Mcm) => format!("{root}/intersection/*/mcm/{}", id.0),
                (Scope::Station(id), AckMcm) => format!("{root}/intersection/*/ack/*/{}", id.0),
                (Scope::Intersection(i), Mcm) => format!("{root}/intersection/{}/mcm/*", i.0),
                (Scope::Intersection(i), AckMcm) => {
                    format!("{root}/intersection/{}/ack/*/*", i.0)
                }
                (Scope::AddressedTo(to), AckMcm) => format!("{root}/intersection/*/ack/{}/*", to.0),
                (Scope::Intersection(_) | Scope::AddressedTo(_) | Scope::Tile(_), _) => {
                    return Vec::new();
                }
            }]
        };
        // Whole subtrees where they cover exactly the selection: fewer subscriptions.
        match (self.kind, self.scope) {
            (None, Scope::Site) => vec![
                format!("{root}/station/**"),
                format!("{root}/tile/**"),
                format!("{root}/intersection/**"),
            ],
            (None, Scope::Intersection(i)) => vec![format!("{root}/intersection/{}/**", i.0)],
            (None, Scope::Tile(t)) => vec![format!("{root}/tile/{}/{}/{}/**", t.size, t.x, t.y)],
            _ => kinds.iter().flat_map(|&kind| by_kind(kind)).collect(),
        }
    }

    /// The key expression of presence tokens on a site.
    pub fn presence_key_expr(site: &Site) -> String {
        format!("{}/alive/**", site.root())
    }

    /// The key expressions of a site's messages, all kinds, every scope: what a station
    /// that hears the whole site subscribes to, and what access control lets it hear.
    pub fn site_key_expr(site: &Site) -> String {
        format!("{}/**", site.root())
    }
}

/// The key expressions that cover exactly the messages `station` publishes (not its
/// presence token: [`Topic::alive`]): its access-control rule, so that it may write its own
/// keys and no other station's. They follow from the publisher's fixed place in every key.
pub fn published_by(site: &Site, station: StationId) -> Vec<String> {
    let (root, id) = (site.root(), station.0);
    vec![
        format!("{root}/station/{id}/**"),
        format!("{root}/tile/*/*/*/cam/{id}"),
        format!("{root}/tile/*/*/*/cpm/{id}"),
        format!("{root}/intersection/*/mcm/{id}"),
        format!("{root}/intersection/*/ack/*/{id}"),
    ]
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::ids::{IntersectionId as I, SequenceNumber as Seq, StationId as S};

    fn site() -> Site {
        Site::new("bahnes").expect("a valid site")
    }

    fn topics() -> Vec<Topic> {
        vec![
            Topic::Cam { station: S(7) },
            Topic::Cpm { station: S(0) },
            Topic::Denm {
                station: S(u32::MAX),
                sequence: Seq(65535),
            },
            Topic::Mcm {
                intersection: I(3),
                station: S(7),
            },
            Topic::Ack {
                intersection: I(3),
                to: S(7),
                from: S(9),
            },
            Topic::alive(StationType::Beacon, S(100)),
            Topic::alive(StationType::from_code(200), S(1)),
            Topic::TileCam {
                tile: Tile {
                    size: 10,
                    x: 0,
                    y: -3,
                },
                station: S(7),
            },
            Topic::TileCpm {
                tile: Tile {
                    size: 1000,
                    x: i32::MIN,
                    y: i32::MAX,
                },
                station: S(8),
            },
        ]
    }

    #[test]
    fn keys_are_the_table_of_docs_keys_md() {
        let site = site();
        let keys: Vec<String> = topics().iter().map(|t| t.key(&site)).collect();
        assert_eq!(
            keys,
            [
                "coop/v1/bahnes/station/7/cam",
                "coop/v1/bahnes/station/0/cpm",
                "coop/v1/bahnes/station/4294967295/denm/65535",
                "coop/v1/bahnes/intersection/3/mcm/7",
                "coop/v1/bahnes/intersection/3/ack/7/9",
                "coop/v1/bahnes/alive/beacon/100",
                "coop/v1/bahnes/alive/200/1",
                "coop/v1/bahnes/tile/10/0/-3/cam/7",
                "coop/v1/bahnes/tile/1000/-2147483648/2147483647/cpm/8",
            ]
        );
    }

    #[test]
    fn chunks_are_those_of_split() {
        for text in [
            "",
            "/",
            "a",
            "a/b",
            "/a/",
            "a//b",
            "é/ü/",
            "coop/v1/s/tile/10/-3/4/cam/7",
        ] {
            let chunks: Vec<&str> = Chunks(Some(text)).collect();
            assert_eq!(chunks, text.split('/').collect::<Vec<_>>(), "{text:?}");
        }
    }

    #[test]
    fn every_key_parses_back_to_its_topic() {
        let site = site();
        for topic in topics() {
            let key = topic.key(&site);
            assert_eq!(Topic::parse(&key), Ok(("bahnes", topic)), "{key}");
        }
    }

    #[test]
    fn malformed_keys_are_refused_with_the_reason() {
        let bad = [
            ("coop/v2/bahnes/station/7/cam", "not a coop v1 key"),
            ("zenoh/v1/bahnes/station/7/cam", "not a coop v1 key"),
            ("coop/v1/ba*nes/station/7/cam", "site name"),
            ("coop/v1//station/7/cam", "site name"),
            ("coop/v1/bahnes/station/7/cam/extra", "unknown coop topic"),
            ("coop/v1/bahnes/station/7", "unknown coop topic"),
            ("coop/v1/bahnes/station/7/map", "unknown coop topic"),
            ("coop/v1/bahnes/station/-7/cam", "not a valid station id"),
            ("coop/v1/bahnes/station/07/cam", "not a valid station id"),
            ("coop/v1/bahnes/station/+7/cam", "not a valid station id"),
            (
                "coop/v1/bahnes/station/4294967296/cam",
                "not a valid station id",
            ),
            (
                "coop/v1/bahnes/station/7/denm/65536",
                "not a valid sequence number",
            ),
            (
                "coop/v1/bahnes/intersection/70000/mcm/7",
                "not a valid intersection id",
            ),
            (
                "coop/v1/bahnes/intersection/3/ack/7",
                "not a valid station id",
            ),
            (
                "coop/v1/bahnes/alive/spaceship/7",
                "not a valid station type",
            ),
            ("coop/v1/bahnes/tile/0/1/1/cam/7", "not 0"),
            ("coop/v1/bahnes/tile/1001/1/1/cam/7", "not 1001"),
            (
                "coop/v1/bahnes/tile/10/-0/1/cam/7",
                "not a valid tile coordinate",
            ),
            (
                "coop/v1/bahnes/tile/10/+1/1/cam/7",
                "not a valid tile coordinate",
            ),
            (
                "coop/v1/bahnes/tile/10/1/01/cam/7",
                "not a valid tile coordinate",
            ),
            (
                "coop/v1/bahnes/tile/10/1/2147483648/cam/7",
                "not a valid tile coordinate",
            ),
            ("coop/v1/bahnes/tile/10/1/1/denm/7", "unknown coop topic"),
            ("coop/v1/bahnes/tile/10/1/1/cam", "not a valid station id"),
            ("coop/v1/bahnes/tile/10/1/1/cam/7/8", "unknown coop topic"),
        ];
        for (key, reason) in bad {
            let error = Topic::parse(key).expect_err(key);
            assert!(error.to_string().contains(reason), "{key}: {error}");
        }
    }

    #[test]
    fn site_names_are_one_plain_chunk() {
        for good in ["bahnes", "site-2.hall_B", &"x".repeat(MAX_SITE_LEN)] {
            assert!(Site::new(good).is_ok(), "{good}");
        }
        for bad in [
            "",
            "a/b",
            "*",
            "**",
            "$*",
            "a b",
            "é",
            "a?b",
            "a#b",
            &"x".repeat(65),
        ] {
            assert_eq!(Site::new(bad), Err(KeyError::BadSite(bad.to_owned())));
        }
    }

    #[test]
    fn the_publisher_has_a_fixed_place_in_every_key() {
        let site = site();
        for topic in topics() {
            let key = topic.key(&site);
            let publisher = topic.publisher().0.to_string();
            let chunks: Vec<&str> = key.split('/').collect();
            match topic {
                Topic::Cam { .. } | Topic::Cpm { .. } | Topic::Denm { .. } => {
                    assert_eq!(chunks[3..5], ["station", publisher.as_str()], "{key}");
                }
                _ => assert_eq!(chunks.last(), Some(&publisher.as_str()), "{key}"),
            }
        }
    }

    #[test]
    fn selections_name_exactly_their_key_expressions() {
        let site = site();
        let exprs = |kind, scope| Selection { kind, scope }.key_exprs(&site);
        use MessageKind::*;
        assert_eq!(
            exprs(None, Scope::Site),
            [
                "coop/v1/bahnes/station/**",
                "coop/v1/bahnes/tile/**",
                "coop/v1/bahnes/intersection/**"
            ]
        );
        assert_eq!(
            exprs(Some(Cam), Scope::Site),
            [
                "coop/v1/bahnes/station/*/cam",
                "coop/v1/bahnes/tile/*/*/*/cam/*"
            ]
        );
        let tile = Tile {
            size: 10,
            x: -1,
            y: 2,
        };
        assert_eq!(
            exprs(None, Scope::Tile(tile)),
            ["coop/v1/bahnes/tile/10/-1/2/**"]
        );
        assert_eq!(
            exprs(Some(Cpm), Scope::Tile(tile)),
            ["coop/v1/bahnes/tile/10/-1/2/cpm/*"]
        );
        assert!(exprs(Some(Mcm), Scope::Tile(tile)).is_empty());
        assert_eq!(
            exprs(Some(Denm), Scope::Station(S(4))),
            ["coop/v1/bahnes/station/4/denm/*"]
        );
        assert_eq!(
            exprs(None, Scope::Station(S(4))),
            [
                "coop/v1/bahnes/station/4/cam",
                "coop/v1/bahnes/tile/*/*/*/cam/4",
                "coop/v1/bahnes/station/4/denm/*",
                "coop/v1/bahnes/station/4/cpm",
                "coop/v1/bahnes/tile/*/*/*/cpm/4",
                "coop/v1/bahnes/intersection/*/mcm/4",
                "coop/v1/bahnes/intersection/*/ack/*/4",
            ]
        );
        assert_eq!(
            exprs(None, Scope::Intersection(I(2))),
            ["coop/v1/bahnes/intersection/2/**"]
        );
        assert_eq!(
            exprs(Some(AckMcm), Scope::AddressedTo(S(4))),
            ["coop/v1/bahnes/intersection/*/ack/4/*"]
        );
        assert!(exprs(Some(Cam), Scope::Intersection(I(2))).is_empty());
        assert!(exprs(Some(Mcm), Scope::AddressedTo(S(2))).is_empty());
        assert_eq!(
            Selection::presence_key_expr(&site),
            "coop/v1/bahnes/alive/**"
        );
    }

    #[test]
    fn a_position_falls_in_one_tile_and_a_neighbourhood_covers_its_reach() {
        use crate::position::Position;
        let tiling = Tiling::new(10).expect("a valid size");
        let at =
            |x: f64, y: f64| Position::from_metres(nalgebra::Point2::new(x, y)).expect("in range");
        let tile = |x, y| Tile { size: 10, x, y };
        assert_eq!(tiling.tile_of(&at(0.0, 0.0)), tile(0, 0));
        assert_eq!(tiling.tile_of(&at(9.999, 10.0)), tile(0, 1));
        assert_eq!(tiling.tile_of(&at(-0.001, -10.0)), tile(-1, -1));
        assert_eq!(tiling.tile_of(&at(-10.001, 25.0)), tile(-2, 2));
        let around = |x, y, radius| tiling.around(&at(x, y), radius).collect::<Vec<_>>();
        assert_eq!(around(5.0, 5.0, 4.0), [tile(0, 0)], "within the tile");
        assert_eq!(
            around(1.0, 5.0, 4.0),
            [tile(-1, 0), tile(0, 0)],
            "across the western edge"
        );
        assert_eq!(around(5.0, 5.0, f64::NAN), [tile(0, 0)], "no reach");
        assert_eq!(around(5.0, 5.0, -3.0), [tile(0, 0)], "no reach");
        let one_metre = Tiling::new(1).expect("a valid size");
        let far = one_metre.around(&at(0.0, 0.0), f64::INFINITY);
        assert_eq!(far.take(3).count(), 3, "taken lazily from 40 001² tiles");
        // Every point within the radius lies in one of the tiles.
        let round = around(3.0, -2.0, 15.0);
        assert_eq!(round.len(), 16);
        for (dx, dy) in [
            (15.0, 0.0),
            (-15.0, 0.0),
            (0.0, 15.0),
            (10.6, -10.6),
            (-10.6, 10.6),
        ] {
            let there = tiling.tile_of(&at(3.0 + dx, -2.0 + dy));
            assert!(round.contains(&there), "{dx}, {dy}: {there:?}");
        }
        for size in [0, 1001] {
            assert_eq!(Tiling::new(size), Err(KeyError::BadTileSize(size)));
        }
    }

    #[test]
    fn a_tiled_message_goes_under_the_tile_of_its_position() {
        use crate::position::Position;
        use crate::units::GenerationTime;
        let tiling = Tiling::new(10).ok();
        let cam = Message::Cam(crate::message::Cam {
            station_id: S(7),
            generation_time: GenerationTime(0),
            station_type: StationType::Iav,
            current_position: Position::from_metres(nalgebra::Point2::new(-3.0, 12.0))
                .expect("in range"),
            motion: None,
        });
        let topic = Topic::of_tiled(&cam, tiling);
        assert_eq!(topic.key(&site()), "coop/v1/bahnes/tile/10/-1/1/cam/7");
        assert_eq!(topic.tiling(), tiling);
        assert_eq!(Topic::of_tiled(&cam, None), Topic::Cam { station: S(7) });
        let here = Selection::any(Scope::Tile(Tile {
            size: 10,
            x: -1,
            y: 1,
        }));
        let next_door = Selection::any(Scope::Tile(Tile {
            size: 10,
            x: 0,
            y: 1,
        }));
        assert!(here.matches(&topic) && Selection::ALL.matches(&topic));
        assert!(!next_door.matches(&topic));
        assert!(Selection::any(Scope::Station(S(7))).matches(&topic));
    }

    #[test]
    fn matches_agrees_with_the_scope() {
        let mcm = Topic::Mcm {
            intersection: I(3),
            station: S(7),
        };
        let ack = Topic::Ack {
            intersection: I(3),
            to: S(7),
            from: S(9),
        };
        let cam = Topic::Cam { station: S(7) };
        assert!(Selection::any(Scope::Station(S(7))).matches(&mcm));
        assert!(!Selection::any(Scope::Station(S(7))).matches(&ack));
        assert!(Selection::any(Scope::AddressedTo(S(7))).matches(&ack));
        assert!(!Selection::any(Scope::AddressedTo(S(7))).matches(&mcm));
        assert!(Selection::any(Scope::Intersection(I(3))).matches(&ack));
        assert!(!Selection::any(Scope::Intersection(I(3))).matches(&cam));
        assert!(!Selection::of(MessageKind::Cpm, Scope::Site).matches(&cam));
        assert!(!Selection::ALL.matches(&Topic::alive(StationType::Iav, S(7))));
    }
}
