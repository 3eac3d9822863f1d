//! The station runtime on the memory bus: the simulator's path (virtual clock, seeded
//! network emulation, replayable) and the wall-clock bus under tokio.

use std::sync::Arc;
use std::time::Duration;

use crate::support::{ack, cam, mcm, within};
use coop::codec::CodecId;
use coop::ids::{IntersectionId, StationId};
use coop::transport::memory::{Loss, MemoryBus, Netem};
use coop::{AckMcm, Cam, Mcm, Message};
use coop::{Scope, Station};

const MS: Duration = Duration::from_millis(1);

async fn station_on(bus: &MemoryBus, id: u32, codec: CodecId) -> Station {
    Station::builder("sim", StationId(id))
        .codec(codec)
        .transport(Arc::new(bus.endpoint()))
        .build()
        .await
        .expect("a station on the bus")
}

/// Station 1 sends 2 000 CAMs, one per millisecond, over a lossy link; returns the
/// generation times station 2 received, in order.
async fn lossy_run(seed: u64) -> Vec<u16> {
    let netem = Netem {
        latency: 2 * MS,
        jitter: MS,
        loss: Loss::Random(0.2),
        ..Netem::default()
    };
    let bus = MemoryBus::new(netem, seed).expect("netem");
    let sender = station_on(&bus, 1, CodecId::Uper).await;
    let receiver = station_on(&bus, 2, CodecId::Uper).await;
    let mut cams = receiver.subscribe::<Cam>(Scope::Site).expect("sub");
    let mut got = Vec::new();
    for n in 0..2_000u16 {
        bus.advance_to(MS * u32::from(n));
        sender.publish(&Message::Cam(cam(1, n))).expect("publish");
        while let Some(received) = cams.try_recv() {
            assert!(
                received.received_at >= MS * u32::from(received.message.generation_time.0) + 2 * MS
            );
            got.push(received.message.generation_time.0);
        }
    }
    bus.advance_to(Duration::from_secs(5));
    while let Some(received) = cams.try_recv() {
        got.push(received.message.generation_time.0);
    }
    assert_eq!(receiver.stats().received, got.len() as u64);
    got
}

#[tokio::test]
async fn stations_on_a_virtual_clock_replay_exactly_from_a_seed() {
    let first = lossy_run(2024).await;
    let lost = 1.0 - first.len() as f64 / 2_000.0;
    assert!((lost - 0.2).abs() < 0.03, "lost {lost}");
    assert_eq!(first, lossy_run(2024).await);
    assert_ne!(first, lossy_run(2025).await);
}

#[tokio::test]
async fn a_reader_that_falls_behind_loses_the_excess_counted() {
    let bus = MemoryBus::new(Netem::default(), 0).expect("netem");
    let sender = station_on(&bus, 1, CodecId::Bincode).await;
    let receiver = Station::builder("sim", StationId(2))
        .transport(Arc::new(bus.endpoint()))
        .queue_capacity(10)
        .build()
        .await
        .expect("station");
    let mut cams = receiver.subscribe::<Cam>(Scope::Site).expect("sub");
    for n in 0..50 {
        sender.publish(&Message::Cam(cam(1, n))).expect("publish");
    }
    bus.advance_to(MS);
    let stats = receiver.stats();
    assert_eq!((stats.received, stats.overflowed), (10, 40));
    let kept: Vec<u16> = std::iter::from_fn(|| cams.try_recv())
        .map(|r| r.message.generation_time.0)
        .collect();
    assert_eq!(kept, (0..10).collect::<Vec<_>>(), "the first ten, in order");
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn an_mcm_answered_over_the_wall_clock_bus_takes_two_link_delays() {
    let bus = MemoryBus::realtime(Netem::delay(15 * MS), 0).expect("netem");
    let robot = station_on(&bus, 7, CodecId::Uper).await;
    let beacon = station_on(&bus, 100, CodecId::Json).await;
    let mut requests = beacon
        .subscribe::<Mcm>(Scope::Intersection(IntersectionId(3)))
        .expect("sub");
    let mut answers = robot
        .subscribe::<AckMcm>(Scope::AddressedTo(StationId(7)))
        .expect("sub");
    let started = tokio::time::Instant::now();
    robot.publish(&Message::Mcm(mcm(7, 3, 1))).expect("publish");
    let request = within("the request", requests.recv()).await.expect("open");
    beacon
        .publish(&Message::AckMcm(ack(
            100,
            7,
            3,
            request.message.request_id.0,
        )))
        .expect("publish");
    let answer = within("the answer", answers.recv()).await.expect("open");
    assert_eq!(answer.sender, StationId(100));
    assert_eq!(answer.codec, CodecId::Json);
    assert!(started.elapsed() >= 30 * MS, "{:?}", started.elapsed());
}

#[tokio::test]
async fn presence_own_messages_and_empty_selections() {
    let bus = MemoryBus::new(Netem::default(), 0).expect("netem");
    let watcher = station_on(&bus, 1, CodecId::Uper).await;
    let mut presence = watcher.watch_presence().expect("watch");
    let first = presence.try_recv().expect("the watcher itself, present");
    assert_eq!((first.station, first.alive), (StationId(1), true));

    let talker = Station::builder("sim", StationId(2))
        .station_type(coop::codes::StationType::Beacon)
        .transport(Arc::new(bus.endpoint()))
        .hear_own(true)
        .build()
        .await
        .expect("station");
    let arrived = presence.try_recv().expect("the beacon arrives");
    assert_eq!(
        (arrived.station, arrived.station_type, arrived.alive),
        (StationId(2), coop::codes::StationType::Beacon, true)
    );
    let mut own = talker.subscribe::<Cam>(Scope::Site).expect("sub");
    talker.publish(&Message::Cam(cam(2, 1))).expect("publish");
    bus.advance_to(MS);
    assert_eq!(
        own.try_recv().map(|r| r.sender),
        Some(StationId(2)),
        "hear_own"
    );

    // A monitor that does not announce itself is not seen.
    let _silent = Station::builder("sim", StationId(3))
        .transport(Arc::new(bus.endpoint()))
        .announce(false)
        .build()
        .await
        .expect("station");
    assert!(presence.try_recv().is_none());

    talker.close().await.expect("close");
    let left = presence.try_recv().expect("the beacon leaves");
    assert_eq!((left.station, left.alive), (StationId(2), false));

    let error = watcher
        .subscribe::<Cam>(Scope::Intersection(IntersectionId(1)))
        .expect_err("no CAM at an intersection");
    assert!(matches!(error, coop::StationError::EmptySelection(_)));
}

/// A station of a tiled site (10 m tiles) on the bus.
async fn tiled_station_on(bus: &MemoryBus, id: u32) -> Station {
    Station::builder("sim", StationId(id))
        .tiling(coop::keys::Tiling::new(10).ok())
        .transport(Arc::new(bus.endpoint()))
        .build()
        .await
        .expect("a station on the bus")
}

#[tokio::test]
async fn on_a_tiled_site_a_cam_reaches_its_tile_and_the_site_not_the_next_tile() {
    use coop::Selection;
    use coop::keys::Tile;
    let tile = |x| Selection::any(Scope::Tile(Tile { size: 10, x, y: 0 }));
    let bus = MemoryBus::new(Netem::default(), 0).expect("netem");
    let sender = tiled_station_on(&bus, 5).await;
    let near = tiled_station_on(&bus, 6).await;
    let next_door = tiled_station_on(&bus, 7).await;
    let monitor = station_on(&bus, 8, CodecId::Uper).await;
    let mut near_hears = near.subscribe_many(&[tile(-1), tile(0)]).expect("sub");
    let mut next_door_hears = next_door.subscribe_many(&[tile(1)]).expect("sub");
    let mut monitor_hears = monitor.subscribe::<Cam>(Scope::Site).expect("sub");
    // Station 5's CAM 50 is at (5 m, 5 m): tile (0, 0).
    sender.publish(&Message::Cam(cam(5, 50))).expect("publish");
    bus.advance_to(MS);
    let heard = near_hears
        .try_recv()
        .expect("the tile's subscriber hears it");
    assert_eq!(
        heard.topic.key(sender.site()),
        "coop/v1/sim/tile/10/0/0/cam/5"
    );
    assert!(near_hears.try_recv().is_none(), "once");
    assert!(next_door_hears.try_recv().is_none());
    assert!(
        monitor_hears.try_recv().is_some(),
        "site-wide hears tiles too"
    );

    // A CAM under a tile its position is not in is refused, not handed on.
    let forger = bus.endpoint();
    let publisher = coop::transport::Transport::declare_publisher(
        &forger,
        "coop/v1/sim/tile/10/1/0/cam/5",
        CodecId::Uper.content_type(),
        coop::transport::QosClass::Awareness,
    )
    .expect("publisher");
    let codec = CodecId::Uper.codec().expect("built in");
    let mut bytes = Vec::new();
    codec.encode_into(&Message::Cam(cam(5, 51)), &mut bytes);
    publisher.put(&bytes).expect("put");
    bus.advance_to(2 * MS);
    assert!(next_door_hears.try_recv().is_none());
    assert_eq!(next_door.stats().wrong_topic, 1);
}

#[tokio::test]
async fn a_station_declares_each_key_it_publishes_on_once_and_a_listener_names_each_new_key_once() {
    use coop::transport::testing::Loopback;
    for tiling in [None, coop::keys::Tiling::new(10).ok()] {
        let transport = Loopback::new();
        let on_it = |id| {
            Station::builder("sim", StationId(id))
                .tiling(tiling)
                .announce(false)
                .transport(Arc::new(transport.clone()))
                .build()
        };
        let sender = on_it(5).await.expect("station");
        let listener = on_it(6).await.expect("station");
        let mut cams = listener.subscribe::<Cam>(Scope::Site).expect("sub");
        let mut mcms = listener.subscribe::<Mcm>(Scope::Site).expect("sub");
        // Station 5's CAMs 0..200 lie in two 10 m tiles: y below 10 m, then above.
        for n in 0..200 {
            sender.publish(&Message::Cam(cam(5, n))).expect("cam");
        }
        for request in 0..3 {
            sender
                .publish(&Message::Mcm(mcm(5, 4, request)))
                .expect("mcm");
        }
        let keys = if tiling.is_some() { 2 } else { 1 };
        assert_eq!(transport.publishers_declared(), keys + 1, "{tiling:?}");
        // The listener's subscriptions have wildcards: each tells the transport of a key
        // the first time it comes, not for every sample.
        assert_eq!(transport.keys_expected(), keys + 1, "{tiling:?}");
        let mut heard = 0;
        while let Some(received) = cams.try_recv() {
            assert_eq!(received.message.generation_time.0, heard);
            heard += 1;
        }
        assert_eq!(heard, 200, "{tiling:?}");
        for request in 0..3 {
            let received = mcms.try_recv().expect("every MCM");
            assert_eq!(received.message.request_id.0, request);
        }
    }
}

#[test]
fn a_message_on_another_stations_key_or_another_intersections_is_refused_for_what_differs() {
    use coop::codec::{Codec, Uper};
    use coop::keys::{Site, Topic};
    use coop::receive::{ReceiveError, decode_sample};

    let site = Site::new("hall").expect("site");
    let uper = CodecId::Uper.content_type();
    let key_of = |topic: Topic| topic.key(&site);
    let cam_key_of_8 = key_of(Topic::Cam {
        station: StationId(8),
    });
    let mcm_key = |station, intersection| {
        key_of(Topic::Mcm {
            intersection: IntersectionId(intersection),
            station: StationId(station),
        })
    };

    // Station 9 speaking as 8.
    let of_9 = Uper.encode(&Message::Cam(cam(9, 1)));
    assert!(matches!(
        decode_sample(&cam_key_of_8, uper, &of_9),
        Err(ReceiveError::WrongSender { in_key, in_message })
            if in_key == StationId(8) && in_message == StationId(9)
    ));
    // Station 7's request at intersection 4, on its key for intersection 3.
    let at_4 = Uper.encode(&Message::Mcm(mcm(7, 4, 1)));
    assert!(matches!(
        decode_sample(&mcm_key(7, 3), uper, &at_4),
        Err(ReceiveError::TopicMismatch { in_key, of_message })
            if in_key.intersection() == Some(IntersectionId(3))
                && of_message.intersection() == Some(IntersectionId(4))
    ));
    // Both wrong: the sender is what is reported.
    assert!(matches!(
        decode_sample(&mcm_key(8, 3), uper, &at_4),
        Err(ReceiveError::WrongSender { in_key, in_message })
            if in_key == StationId(8) && in_message == StationId(7)
    ));
    // Where they belong, both pass.
    let cam_key_of_9 = key_of(Topic::Cam {
        station: StationId(9),
    });
    assert!(decode_sample(&cam_key_of_9, uper, &of_9).is_ok());
    assert!(decode_sample(&mcm_key(7, 4), uper, &at_4).is_ok());
}
