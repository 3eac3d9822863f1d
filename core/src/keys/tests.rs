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
    let at = |x: f64, y: f64| Position::from_metres(nalgebra::Point2::new(x, y)).expect("in range");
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
