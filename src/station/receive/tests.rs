use super::keys::{KeyCache, MAX_CACHED_KEYS};
use super::*;
use coop_core::keys::Site;
use coop_core::message::Cam;

#[cfg(feature = "uper")]
#[test]
fn a_cam_of_the_typical_shape_or_another_is_decoded_and_checked_alike() {
    use coop_codecs::{Codec, Uper};
    use coop_core::codes::StationType;
    use coop_core::message::Motion;
    use coop_core::position::Position;
    use coop_core::units::{Acceleration, GenerationTime, Heading, Speed, YawRate};
    let site = Site::new("hall").unwrap();
    let typical = Cam {
        station_id: StationId(7),
        generation_time: GenerationTime(5),
        station_type: StationType::Iav,
        current_position: Position::from_metres(coop_core::nalgebra::Point2::new(1.5, -2.0))
            .unwrap(),
        motion: Some(Motion {
            heading: Heading::from_radians(0.5).unwrap(),
            speed: Speed::from_metres_per_second(1.0).unwrap(),
            yaw_rate: YawRate::from_radians_per_second(0.0).unwrap(),
            longitudinal_acceleration: Acceleration::from_metres_per_second_squared(0.1).unwrap(),
        }),
    };
    let still = Cam {
        motion: None,
        ..typical.clone()
    };
    let uper = CodecId::Uper.content_type();
    let key = |topic: Topic| topic.key(&site);
    for (cam, typical) in [(typical, true), (still, false)] {
        let bytes = Uper.encode(&Message::Cam(cam.clone()));
        assert_eq!(
            bytes.len() == Uper::TYPICAL_CAM_LEN,
            typical,
            "the typical shape"
        );
        let own = key(Topic::Cam {
            station: StationId(7),
        });
        let decoded = decode_sample(&own, uper, &bytes).unwrap();
        assert_eq!(decoded.message, Message::Cam(cam));
        let of_8 = key(Topic::Cam {
            station: StationId(8),
        });
        assert!(matches!(
            decode_sample(&of_8, uper, &bytes),
            Err(ReceiveError::WrongSender {
                in_key: StationId(8),
                in_message: StationId(7)
            })
        ));
        let cpm_key = key(Topic::Cpm {
            station: StationId(7),
        });
        assert!(matches!(
            decode_sample(&cpm_key, uper, &bytes),
            Err(ReceiveError::Decode(_))
        ));
        assert!(matches!(
            decode_sample(&own, uper, &bytes[..bytes.len() - 1]),
            Err(ReceiveError::Decode(_))
        ));
    }
}

#[test]
fn the_key_cache_gives_what_parsing_gives_and_forgets_nothing_wrong() {
    let site = Site::new("hall").unwrap();
    let cam = Topic::Cam {
        station: StationId(7),
    };
    let cpm = Topic::Cpm {
        station: StationId(8),
    };
    let cache = KeyCache::default();
    for topic in [cam, cam, cpm, cam, cpm, cpm] {
        let key = topic.key(&site);
        assert_eq!(cache.topic(&key, |_| {}).unwrap(), parse_key(&key).unwrap());
        assert_eq!(cache.topic(&key, |_| {}).unwrap(), topic);
    }
    // Each key that parses is told once, when the cache takes it in.
    let told = std::cell::RefCell::new(Vec::new());
    let fresh = KeyCache::default();
    for topic in [cam, cpm, cam, cam, cpm] {
        let key = topic.key(&site);
        fresh
            .topic(&key, |new| told.borrow_mut().push(new.to_owned()))
            .unwrap();
    }
    assert!(
        fresh
            .topic("coop/v1/hall/station/x/cam", |_| panic!("refused"))
            .is_err()
    );
    assert_eq!(*told.borrow(), [cam.key(&site), cpm.key(&site)]);
    // A bad key is refused each time, and the good one before it still parses right.
    let bad = "coop/v1/hall/station/x/cam";
    assert!(cache.topic(bad, |_| {}).is_err());
    assert!(cache.topic(bad, |_| {}).is_err());
    assert_eq!(cache.topic(&cpm.key(&site), |_| {}).unwrap(), cpm);
    // A presence key is no message key, cached or not.
    assert!(matches!(
        cache.topic("coop/v1/hall/alive/iav/7", |_| {}),
        Err(ReceiveError::PresenceKey(_))
    ));
}

#[test]
fn the_key_cache_keeps_many_keys_and_starts_over_when_full() {
    let site = Site::new("hall").unwrap();
    let cache = KeyCache::default();
    let keys = |n: u32| Topic::Cam {
        station: StationId(n),
    };
    // Stations heard in turn, twice over the cache's room: each parses right, and the
    // cache never holds more than its room.
    for round in 0..2 {
        for n in 0..(MAX_CACHED_KEYS as u32 + 10) {
            let topic = keys(n);
            assert_eq!(
                cache.topic(&topic.key(&site), |_| {}).unwrap(),
                topic,
                "round {round}"
            );
            let held = cache.len();
            assert!((1..=MAX_CACHED_KEYS).contains(&held), "{held} keys held");
        }
    }
    // Once seen, a key is found without parsing: a key the cache holds under another
    // topic (as nothing but the cache could make it) is given back as held.
    let key = keys(3).key(&site);
    cache.topic(&key, |_| {}).unwrap();
    cache.hold(&key, keys(4));
    assert_eq!(cache.topic(&key, |_| {}).unwrap(), keys(4));
}

#[test]
fn a_subscription_to_one_key_knows_its_topic_and_one_with_wildcards_parses() {
    let site = Site::new("hall").unwrap();
    let cam = Topic::Cam {
        station: StationId(7),
    };
    let one = SampleKeys::of_subscription(&cam.key(&site));
    assert!(matches!(one, SampleKeys::One { topic, .. } if topic == cam));
    assert_eq!(
        one.topic(&cam.key(&site), |_| panic!("one key")).unwrap(),
        cam
    );

    // The tiles a station's CAMs may come under, and every station's DENMs.
    let tiles = SampleKeys::of_subscription("coop/v1/hall/tile/*/*/*/cam/7");
    assert!(matches!(tiles, SampleKeys::Many(_)));
    let tiled = Topic::TileCam {
        tile: coop_core::keys::Tile {
            size: 10,
            x: 3,
            y: -2,
        },
        station: StationId(7),
    };
    assert_eq!(tiles.topic(&tiled.key(&site), |_| {}).unwrap(), tiled);
    let denms = SampleKeys::of_subscription("coop/v1/hall/station/*/denm/*");
    assert!(
        denms
            .topic("coop/v1/hall/station/x/denm/1", |_| {})
            .is_err()
    );

    // A key expression that is no message key (a presence key) is parsed per sample,
    // which refuses each.
    let presence = SampleKeys::of_subscription("coop/v1/hall/alive/iav/7");
    assert!(matches!(
        presence.topic("coop/v1/hall/alive/iav/7", |_| {}),
        Err(ReceiveError::PresenceKey(_))
    ));
}
