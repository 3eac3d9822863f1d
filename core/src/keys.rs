//! The key expressions coop messages travel on (DESIGN §4, the table in `docs/keys.md`).
//!
//! | what | key |
//! |---|---|
//! | a station's awareness | `coop/v1/{site}/station/{station}/cam` |
//! | a station's perception | `coop/v1/{site}/station/{station}/cpm` |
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
            Self::Cam { .. } => Some(MessageKind::Cam),
            Self::Cpm { .. } => Some(MessageKind::Cpm),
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
        let mut chunks = rest.split('/');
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
    chunks: std::str::Split<'a, char>,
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
        let by_kind = |kind: MessageKind| -> Option<String> {
            use MessageKind::{AckMcm, Cam, Cpm, Denm, Mcm};
            let any = "*".to_owned();
            Some(match (self.scope, kind) {
                (Scope::Site | Scope::Station(_), Cam | Cpm | Denm) => {
                    let station = match self.scope {
                        Scope::Station(id) => id.0.to_string(),
                        _ => any,
                    };
                    match kind {
                        Cam => format!("{root}/station/{station}/cam"),
                        Cpm => format!("{root}/station/{station}/cpm"),
                        _ => format!("{root}/station/{station}/denm/*"),
                    }
                }
                (Scope::Site, Mcm) => format!("{root}/intersection/*/mcm/*"),
                (Scope::Site, AckMcm) => format!("{root}/intersection/*/ack/*/*"),
                (Scope::Station(id), Mcm) => format!("{root}/intersection/*/mcm/{}", id.0),
                (Scope::Station(id), AckMcm) => format!("{root}/intersection/*/ack/*/{}", id.0),
                (Scope::Intersection(i), Mcm) => format!("{root}/intersection/{}/mcm/*", i.0),
                (Scope::Intersection(i), AckMcm) => {
                    format!("{root}/intersection/{}/ack/*/*", i.0)
                }
                (Scope::AddressedTo(to), AckMcm) => format!("{root}/intersection/*/ack/{}/*", to.0),
                (Scope::Intersection(_) | Scope::AddressedTo(_), _) => return None,
            })
        };
        // Whole subtrees where they cover exactly the selection: fewer subscriptions.
        match (self.kind, self.scope) {
            (None, Scope::Site) => vec![
                format!("{root}/station/**"),
                format!("{root}/intersection/**"),
            ],
            (None, Scope::Intersection(i)) => vec![format!("{root}/intersection/{}/**", i.0)],
            _ => kinds.iter().filter_map(|&kind| by_kind(kind)).collect(),
        }
    }

    /// The key expression of presence tokens on a site.
    pub fn presence_key_expr(site: &Site) -> String {
        format!("{}/alive/**", site.root())
    }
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
            ]
        );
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
                "coop/v1/bahnes/intersection/**"
            ]
        );
        assert_eq!(
            exprs(Some(Cam), Scope::Site),
            ["coop/v1/bahnes/station/*/cam"]
        );
        assert_eq!(
            exprs(Some(Denm), Scope::Station(S(4))),
            ["coop/v1/bahnes/station/4/denm/*"]
        );
        assert_eq!(
            exprs(None, Scope::Station(S(4))),
            [
                "coop/v1/bahnes/station/4/cam",
                "coop/v1/bahnes/station/4/denm/*",
                "coop/v1/bahnes/station/4/cpm",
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
