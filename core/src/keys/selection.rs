//! What a subscriber wants, as the key expressions to subscribe with.

use crate::ids::{IntersectionId, StationId};
use crate::message::MessageKind;

use super::*;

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
