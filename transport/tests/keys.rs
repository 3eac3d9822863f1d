//! The key expressions coop-core builds for a selection include exactly the keys of the
//! topics the selection matches, by Zenoh's rules as the memory bus implements them.

use coop_core::codes::StationType;
use coop_core::ids::{IntersectionId, SequenceNumber, StationId};
use coop_core::keys::{Scope, Selection, Site, Tile, Topic};
use coop_core::message::MessageKind;
use coop_transport::keyexpr::{includes, validate_expr, validate_key};
use proptest::prelude::*;

fn station() -> impl Strategy<Value = StationId> {
    (0u32..4).prop_map(StationId)
}

fn intersection() -> impl Strategy<Value = IntersectionId> {
    (0u16..3).prop_map(IntersectionId)
}

fn tile() -> impl Strategy<Value = Tile> {
    (prop_oneof![Just(10u16), Just(25)], -2i32..2, -2i32..2).prop_map(|(size, x, y)| Tile {
        size,
        x,
        y,
    })
}

fn topic() -> impl Strategy<Value = Topic> {
    prop_oneof![
        (tile(), station()).prop_map(|(tile, station)| Topic::TileCam { tile, station }),
        (tile(), station()).prop_map(|(tile, station)| Topic::TileCpm { tile, station }),
        station().prop_map(|station| Topic::Cam { station }),
        station().prop_map(|station| Topic::Cpm { station }),
        (station(), 0u16..3).prop_map(|(station, s)| Topic::Denm {
            station,
            sequence: SequenceNumber(s)
        }),
        (intersection(), station()).prop_map(|(intersection, station)| Topic::Mcm {
            intersection,
            station
        }),
        (intersection(), station(), station()).prop_map(|(intersection, to, from)| Topic::Ack {
            intersection,
            to,
            from
        }),
        station().prop_map(|station| Topic::alive(StationType::Iav, station)),
    ]
}

fn selection() -> impl Strategy<Value = Selection> {
    let kind = prop_oneof![
        Just(None),
        proptest::sample::select(MessageKind::ALL.to_vec()).prop_map(Some)
    ];
    let scope = prop_oneof![
        Just(Scope::Site),
        station().prop_map(Scope::Station),
        intersection().prop_map(Scope::Intersection),
        station().prop_map(Scope::AddressedTo),
        tile().prop_map(Scope::Tile),
    ];
    (kind, scope).prop_map(|(kind, scope)| Selection { kind, scope })
}

proptest! {
    #[test]
    fn key_exprs_include_exactly_the_matching_topics(selection in selection(), topic in topic()) {
        let site = Site::new("plant-1").expect("site");
        let key = topic.key(&site);
        validate_key(&key).expect("a valid key");
        let exprs = selection.key_exprs(&site);
        for expr in &exprs {
            validate_expr(expr).expect("a valid key expression");
        }
        let included = exprs.iter().filter(|e| includes(e, &key)).count();
        prop_assert_eq!(included > 0, selection.matches(&topic), "{:?} {}", exprs, key);
        // The expressions do not overlap: a message arrives once per selection.
        prop_assert!(included <= 1, "{:?} all include {}", exprs, key);
        let other_site = Site::new("plant-2").expect("site");
        prop_assert!(!exprs.iter().any(|e| includes(e, &topic.key(&other_site))));
    }
}
