//! Stations as real Zenoh peers on 127.0.0.1 (explicit endpoints, multicast off, every wait
//! bounded): exact deliveries, selective subscriptions, presence, a router between clients,
//! and refusal of bad samples.

use std::collections::BTreeMap;
use std::time::Duration;

use crate::support::*;
use coop::codec::{Codec, CodecId, Json, Uper};
use coop::ids::{IntersectionId, StationId};
use coop::keys::{Site, Topic};
use coop::transport::zenoh::{Mode, ZenohTransport};
use coop::transport::{QosClass, Transport};
use coop::{AckMcm, Cam, Mcm, Message, MessageKind};
use coop::{Scope, Selection, Station, StationStats, ZenohConfig};

const QUIET: Duration = Duration::from_millis(300);

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn five_peers_each_receive_exactly_the_others_cams() {
    const PER_STATION: u16 = 25;
    let ids = [11, 12, 13, 14, 15];
    let stations = mesh(&ids, CodecId::Uper).await;
    let mut subscriptions: Vec<_> = stations
        .iter()
        .map(|s| s.subscribe::<Cam>(Scope::Site).expect("subscribe"))
        .collect();
    let _ready = barrier(&stations).await;

    for n in 0..PER_STATION {
        for station in &stations {
            station
                .publish(&Message::Cam(cam(station.id().0, n)))
                .expect("publish");
        }
    }

    let expected = usize::from(PER_STATION) * (ids.len() - 1);
    for (station, subscription) in stations.iter().zip(&mut subscriptions) {
        let got = take_exactly(subscription, expected, QUIET).await;
        let mut per_sender: BTreeMap<u32, Vec<u16>> = BTreeMap::new();
        for received in &got {
            assert_eq!(received.sender, received.message.station_id);
            assert_eq!(
                received.topic,
                Topic::Cam {
                    station: received.sender
                }
            );
            assert_eq!(received.codec, CodecId::Uper);
            assert_eq!(
                received.message,
                cam(received.sender.0, received.message.generation_time.0)
            );
            per_sender
                .entry(received.sender.0)
                .or_default()
                .push(received.message.generation_time.0);
        }
        let others: Vec<u32> = ids
            .iter()
            .copied()
            .filter(|&id| id != station.id().0)
            .collect();
        assert_eq!(per_sender.keys().copied().collect::<Vec<_>>(), others);
        for numbers in per_sender.values() {
            // One publisher's messages arrive in order, each once.
            assert_eq!(*numbers, (0..PER_STATION).collect::<Vec<_>>());
        }
        let stats = station.stats();
        assert_eq!(stats.published, u64::from(PER_STATION));
        assert_eq!(stats.received, expected as u64);
        assert_eq!(
            stats.own,
            u64::from(PER_STATION),
            "its own CAMs are not handed over"
        );
        assert_eq!(stats.rejected(), 0);
    }
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn station_and_intersection_subscriptions_receive_exactly_their_subset() {
    let stations = mesh(&[1, 2, 3], CodecId::Bincode).await;
    let (a, b, c) = (&stations[0], &stations[1], &stations[2]);
    let mut cams_of_2 = a
        .subscribe::<Cam>(Scope::Station(StationId(2)))
        .expect("sub");
    let mut mcms_at_5 = a
        .subscribe::<Mcm>(Scope::Intersection(IntersectionId(5)))
        .expect("sub");
    let mut acks_to_1 = a
        .subscribe::<AckMcm>(Scope::AddressedTo(StationId(1)))
        .expect("sub");
    let mut all_at_5 = a
        .subscribe_all(Selection::any(Scope::Intersection(IntersectionId(5))))
        .expect("sub");
    let mut all_of_3 = a
        .subscribe_all(Selection::any(Scope::Station(StationId(3))))
        .expect("sub");
    let _ready = barrier(&stations).await;

    let traffic = [
        (
            b,
            (0..5).map(|n| Message::Cam(cam(2, n))).collect::<Vec<_>>(),
        ),
        (b, (0..3).map(|n| Message::Mcm(mcm(2, 5, n))).collect()),
        (b, (0..2).map(|n| Message::Mcm(mcm(2, 6, n))).collect()),
        (
            b,
            (0..2).map(|n| Message::AckMcm(ack(2, 1, 6, n))).collect(),
        ),
        (b, vec![Message::AckMcm(ack(2, 3, 5, 9))]),
        (c, (0..4).map(|n| Message::Cam(cam(3, n))).collect()),
        (c, vec![Message::Mcm(mcm(3, 5, 0))]),
        (c, vec![Message::AckMcm(ack(3, 1, 7, 4))]),
    ];
    for (station, messages) in &traffic {
        for message in messages {
            station.publish(message).expect("publish");
        }
    }

    let cams = take_exactly(&mut cams_of_2, 5, QUIET).await;
    assert!(cams.iter().all(|r| r.sender == StationId(2)));
    let mcms = take_exactly(&mut mcms_at_5, 4, QUIET).await;
    assert!(
        mcms.iter()
            .all(|r| r.message.maneuver.id_intersection == IntersectionId(5))
    );
    let acks = take_exactly(&mut acks_to_1, 3, QUIET).await;
    assert!(
        acks.iter()
            .all(|r| r.message.destinater.station_id == StationId(1))
    );
    let at_5 = take_exactly(&mut all_at_5, 5, QUIET).await;
    let kinds: Vec<MessageKind> = at_5.iter().map(|r| r.message.kind()).collect();
    assert_eq!(kinds.iter().filter(|k| **k == MessageKind::Mcm).count(), 4);
    assert_eq!(
        kinds.iter().filter(|k| **k == MessageKind::AckMcm).count(),
        1
    );
    let of_3 = take_exactly(&mut all_of_3, 6, QUIET).await;
    assert!(of_3.iter().all(|r| r.sender == StationId(3)));
    assert!(a.stats().rejected() == 0);
}

/// The Zenoh transport declares the keys its wildcard subscriptions deliver, so that later
/// samples take Zenoh's fast path: every sample must still reach every subscription once,
/// those declared after the keys and those dropped included.
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn wildcard_subscriptions_get_every_sample_once_after_their_keys_are_declared() {
    const BURST: u16 = 20;
    let stations = mesh(&[41, 42], CodecId::Uper).await;
    let (a, b) = (&stations[0], &stations[1]);
    let mut first = b.subscribe::<Cam>(Scope::Site).expect("subscribe");
    let _ready = barrier(&stations).await;
    let burst = |from: u16| {
        for n in from..from + BURST {
            a.publish(&Message::Cam(cam(41, n))).expect("publish");
        }
    };
    let numbers = |got: Vec<coop::Received<Cam>>| -> Vec<u16> {
        got.iter().map(|r| r.message.generation_time.0).collect()
    };

    burst(0);
    assert_eq!(
        numbers(take_exactly(&mut first, BURST.into(), QUIET).await),
        (0..BURST).collect::<Vec<_>>()
    );
    // The first sample asked for its key to be declared, on the transport's own thread:
    // give it a moment, then a subscription made after the declaration gets samples too.
    tokio::time::sleep(Duration::from_millis(100)).await;
    let mut late = b.subscribe::<Cam>(Scope::Site).expect("subscribe");
    burst(BURST);
    for subscription in [&mut first, &mut late] {
        assert_eq!(
            numbers(take_exactly(subscription, BURST.into(), QUIET).await),
            (BURST..2 * BURST).collect::<Vec<_>>()
        );
    }
    drop(late);
    burst(2 * BURST);
    assert_eq!(
        numbers(take_exactly(&mut first, BURST.into(), QUIET).await),
        (2 * BURST..3 * BURST).collect::<Vec<_>>()
    );
    assert_eq!(b.stats().received, 4 * u64::from(BURST));
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_peer_that_closes_is_seen_leaving() {
    let mut stations = mesh(&[21, 22, 23], CodecId::Uper).await;
    let mut watch = stations[0].watch_presence().expect("watch");
    let mut alive = BTreeMap::new();
    within("the three stations present", async {
        while alive.values().filter(|a| **a).count() < 3 {
            let change = watch.recv().await.expect("watch open");
            alive.insert(change.station.0, change.alive);
        }
    })
    .await;

    let leaving = stations.remove(1);
    assert_eq!(leaving.id(), StationId(22));
    leaving.close().await.expect("close");
    let change = within("station 22 leaving", async {
        loop {
            let change = watch.recv().await.expect("watch open");
            if !change.alive {
                break change;
            }
        }
    })
    .await;
    assert_eq!(change.station, StationId(22));
    tokio::time::sleep(QUIET).await;
    while let Some(change) = watch.try_recv() {
        // Duplicates of a present station may come; no other departure.
        assert!(
            change.alive || change.station == StationId(22),
            "{change:?}"
        );
    }
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn clients_talk_through_a_router_the_test_starts() {
    let router_port = free_port();
    let mut router = zenoh::Config::default();
    for (key, value) in [
        ("mode", "\"router\"".to_owned()),
        (
            "listen/endpoints",
            format!("[\"{}\"]", endpoint(router_port)),
        ),
        ("scouting/multicast/enabled", "false".to_owned()),
    ] {
        router.insert_json5(key, &value).expect("router config");
    }
    let router = zenoh::open(router).await.expect("the router opens");

    let client = |id: u32| {
        Station::builder(SITE, StationId(id)).zenoh(ZenohConfig {
            mode: Some(Mode::Client),
            connect: vec![endpoint(router_port)],
            multicast: Some(false),
            block_when_congested: true,
            ..ZenohConfig::default()
        })
    };
    let robot = client(31).build().await.expect("client 31");
    let beacon = client(32)
        .station_type(coop::codes::StationType::Beacon)
        .build()
        .await
        .expect("client 32");
    let mut requests = beacon
        .subscribe::<Mcm>(Scope::Intersection(IntersectionId(4)))
        .expect("sub");
    let mut answers = robot
        .subscribe::<AckMcm>(Scope::AddressedTo(StationId(31)))
        .expect("sub");
    let stations = [robot.clone(), beacon.clone()];
    let _ready = barrier(&stations).await;

    robot
        .publish(&Message::Mcm(mcm(31, 4, 1)))
        .expect("publish");
    let request = take_exactly(&mut requests, 1, Duration::ZERO)
        .await
        .remove(0);
    assert_eq!(request.sender, StationId(31));
    let mut answer = ack(32, 31, 4, request.message.request_id.0);
    answer.station_type = coop::codes::StationType::Beacon;
    beacon
        .publish(&Message::AckMcm(answer.clone()))
        .expect("publish");
    let got = take_exactly(&mut answers, 1, QUIET).await;
    assert_eq!(got[0].message, answer);

    let mut presence = robot.watch_presence().expect("watch");
    let seen = within("the beacon's presence through the router", async {
        loop {
            let change = presence.recv().await.expect("watch open");
            if change.station == StationId(32) {
                break change;
            }
        }
    })
    .await;
    assert_eq!(seen.station_type, coop::codes::StationType::Beacon);
    assert!(seen.alive);
    router.close().await.expect("router close");
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn bad_samples_are_counted_and_never_passed_on() {
    let port = free_port();
    let listener = Station::builder(SITE, StationId(41))
        .zenoh(ZenohConfig::local_peer(&[endpoint(port)], &[]))
        .build()
        .await
        .expect("listener");
    let mut cams = listener.subscribe::<Cam>(Scope::Site).expect("sub");
    let raw = ZenohTransport::open(&ZenohConfig {
        block_when_congested: true,
        ..ZenohConfig::local_peer(&[], &[endpoint(port)])
    })
    .await
    .expect("raw peer");
    let site = Site::new(SITE).expect("site");
    let key_of_8 = Topic::Cam {
        station: StationId(8),
    }
    .key(&site);
    within("the listener's subscription", async {
        while !raw.has_subscribers(&key_of_8).expect("matching") {
            tokio::time::sleep(Duration::from_millis(5)).await;
        }
    })
    .await;

    let uper = CodecId::Uper.content_type();
    let json = CodecId::Json.content_type();
    let good = Uper.encode(&Message::Cam(cam(8, 1)));
    let mut truncated_json = Json.encode(&Message::Cam(cam(8, 2)));
    truncated_json.truncate(truncated_json.len() / 2);
    let bad: [(&str, Vec<u8>, &str); 7] = [
        (&key_of_8, vec![0xff; 3], uper), // not UPER
        (&key_of_8, Uper.encode(&Message::Mcm(mcm(8, 1, 1))), uper), // an MCM on a CAM key
        (&key_of_8, truncated_json, json), // cut short
        (&key_of_8, good.clone(), "text/plain"), // no codec
        (&key_of_8, Uper.encode(&Message::Cam(cam(9, 1))), uper), // 9 speaking as 8
        ("coop/v1/test-site/station/08/cam", good.clone(), uper), // not a canonical key
        (&key_of_8, [good.as_slice(), &[0]].concat(), uper), // trailing byte
    ];
    for (key, payload, encoding) in bad {
        raw.publish(key, &payload, encoding, QosClass::Awareness)
            .expect("publish");
    }
    raw.publish(&key_of_8, &good, uper, QosClass::Awareness)
        .expect("publish");

    let got = take_exactly(&mut cams, 1, QUIET).await;
    assert_eq!(got[0].message, cam(8, 1));
    let stats = listener.stats();
    assert_eq!(
        stats,
        StationStats {
            received: 1,
            bad_key: 1,
            unknown_encoding: 1,
            undecodable: 4,
            wrong_topic: 1,
            ..StationStats::default()
        }
    );
    raw.close().await.expect("close");
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_station_receives_every_codec_whatever_it_publishes_with() {
    let ids = [51, 52, 53, 54];
    let codecs = [
        CodecId::Uper,
        CodecId::Bincode,
        CodecId::Json,
        CodecId::Uper,
    ];
    let ports: Vec<u16> = ids.iter().map(|_| free_port()).collect();
    let mut stations = Vec::new();
    for (i, (&id, codec)) in ids.iter().zip(codecs).enumerate() {
        let connect: Vec<String> = ports[..i].iter().map(|&p| endpoint(p)).collect();
        stations.push(
            Station::builder(SITE, StationId(id))
                .codec(codec)
                .zenoh(ZenohConfig::local_peer(&[endpoint(ports[i])], &connect))
                .build()
                .await
                .expect("peer"),
        );
    }
    let mut cams = stations[3].subscribe::<Cam>(Scope::Site).expect("sub");
    let _ready = barrier(&stations).await;
    for station in &stations[..3] {
        station
            .publish(&Message::Cam(cam(station.id().0, 7)))
            .expect("publish");
    }
    let got = take_exactly(&mut cams, 3, QUIET).await;
    let mut by_codec: Vec<(u32, CodecId)> = got.iter().map(|r| (r.sender.0, r.codec)).collect();
    by_codec.sort_by_key(|(id, _)| *id);
    assert_eq!(
        by_codec,
        [
            (51, CodecId::Uper),
            (52, CodecId::Bincode),
            (53, CodecId::Json)
        ]
    );
    assert!(got.iter().all(|r| r.message == cam(r.sender.0, 7)));
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_station_publishes_only_its_own_messages() {
    let station = mesh(&[61], CodecId::Uper).await.remove(0);
    let error = station
        .publish(&Message::Cam(cam(62, 0)))
        .expect_err("another station's CAM");
    assert!(
        error
            .to_string()
            .contains("cannot publish a message of station 62")
    );
    assert_eq!(station.stats().published, 0);
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_callback_that_publishes_from_inside_a_publish_on_its_session_gets_it_out() {
    // Two stations on one Zenoh session: Zenoh calls the session's own subscribers from
    // inside `put`, on the publishing thread, so the responder's callback publishes while
    // the requester's publish is still under way on the same thread: nothing a publish
    // holds (a lock, a buffer kept per thread) may be needed by the next.
    let transport: std::sync::Arc<dyn Transport> = std::sync::Arc::new(
        ZenohTransport::open(&ZenohConfig::local_peer(&[], &[]))
            .await
            .expect("session"),
    );
    let on_session = |id| {
        Station::builder(SITE, StationId(id))
            .transport(std::sync::Arc::clone(&transport))
            .announce(false)
            .build()
    };
    let requester = on_session(1).await.expect("requester");
    let responder = on_session(2).await.expect("responder");
    let replier = responder.clone();
    let _listener = responder
        .on::<Mcm, _>(Scope::Intersection(IntersectionId(5)), move |request| {
            let reply = ack(2, 1, 5, request.message.request_id.0);
            replier.publish(&Message::AckMcm(reply)).expect("reply");
        })
        .expect("listener");
    let mut acks = requester
        .subscribe::<AckMcm>(Scope::AddressedTo(StationId(1)))
        .expect("acks");
    for request in 1..=3 {
        requester
            .publish(&Message::Mcm(mcm(1, 5, request)))
            .expect("request");
    }
    let got = take_exactly(&mut acks, 3, QUIET).await;
    let replies: Vec<AckMcm> = got.into_iter().map(|ack| ack.message).collect();
    assert_eq!(replies, [ack(2, 1, 5, 1), ack(2, 1, 5, 2), ack(2, 1, 5, 3)]);
    assert_eq!(responder.stats().published, 3);
}
