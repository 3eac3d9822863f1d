//! The ROS 2 bridge between real Zenoh peers on 127.0.0.1: a station's messages arrive on
//! the ROS 2 topic keys in CDR with rmw_zenoh's attachment, and with `from_ros` a ROS 2
//! publisher's messages reach the station; samples without the attachment are refused.
//! (tests/interop/ros2_zenoh.py checks the same against rmw_zenoh's layout read
//! independently, from Python.)

mod support;

use std::time::{Duration, SystemTime, UNIX_EPOCH};

use coop::codec::{Cdr, Codec, CodecId};
use coop::keys::{Scope, Site};
use coop::ros2::layout::{Attachment, EntityKind, NODE_NAME, Node, gid};
use coop::ros2::{Bridge, BridgeConfig, RosTopics};
use coop::station::Station;
use coop::transport::zenoh::{ZenohConfig, ZenohTransport};
use coop::{Mcm, Message, MessageKind};
use support::*;
use tokio::sync::mpsc;
use zenoh::Wait;

const DOMAIN: u32 = 3;

async fn open(listen: &[String], connect: &[String]) -> ZenohTransport {
    ZenohTransport::open(&ZenohConfig::local_peer(listen, connect))
        .await
        .expect("a peer opens")
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_station_is_seen_on_ros_2_topics_and_a_ros_2_publisher_reaches_it() {
    let port = free_port();
    let bridge_peer = open(&[endpoint(port)], &[]).await;
    let topics = RosTopics::new(DOMAIN, "/coop/test_site").expect("a ROS 2 namespace");
    let bridge = Bridge::start(
        bridge_peer.session(),
        BridgeConfig {
            site: Site::new(SITE).expect("site"),
            topics: topics.clone(),
            from_ros: true,
            codec: CodecId::Uper,
            tiling: None,
        },
    )
    .expect("the bridge starts");
    // The ROS 2 side: a plain Zenoh peer that reads and writes the ROS 2 keys.
    let ros = open(&[], &[endpoint(port)]).await;
    let (seen, mut ros_samples) = mpsc::unbounded_channel();
    let _ros_subscriber = ros
        .session()
        .declare_subscriber(topics.data_key(MessageKind::Cam))
        .callback(move |sample| {
            let attachment = sample.attachment().map(|a| a.to_bytes().into_owned());
            let _ = seen.send((sample.payload().to_bytes().into_owned(), attachment));
        })
        .wait()
        .expect("subscribe");
    let station = Station::builder(SITE, coop::ids::StationId(21))
        .zenoh(ZenohConfig::local_peer(&[], &[endpoint(port)]))
        .build()
        .await
        .expect("a station");
    let mut mcms = station.subscribe::<Mcm>(Scope::Site).expect("subscribe");
    tokio::time::sleep(Duration::from_secs(1)).await;

    // Site to ROS 2: two CAMs, in CDR, with sequence numbers 1 and 2 and the GID of the
    // bridge's CAM publisher.
    let publisher_token = Node {
        domain: DOMAIN,
        zid: bridge_peer.session().zid().to_string(),
        id: 0,
        name: NODE_NAME.to_owned(),
    }
    .entity_token(1, EntityKind::Publisher, &topics, MessageKind::Cam);
    for n in 0..2 {
        station.publish(&Message::Cam(cam(21, n))).expect("publish");
    }
    let before = SystemTime::now().duration_since(UNIX_EPOCH).unwrap();
    for n in 0..2 {
        let (payload, attachment) = within("a CAM on the ROS 2 topic", ros_samples.recv())
            .await
            .expect("a sample");
        assert_eq!(
            Cdr.decode(&payload),
            Ok(Message::Cam(cam(21, n))),
            "sample {n}"
        );
        let attachment = Attachment::parse(attachment.as_deref()).expect("rmw_zenoh's");
        assert_eq!(attachment.sequence_number, i64::from(n) + 1);
        assert_eq!(attachment.source_gid, gid(&publisher_token));
        let stamp = Duration::from_nanos(attachment.source_timestamp as u64);
        assert!(
            stamp.abs_diff(before) < Duration::from_secs(10),
            "{stamp:?}"
        );
    }

    // ROS 2 to the site: an MCM without the attachment is refused, one with it arrives.
    let request = mcm(40, 2, 9);
    let payload = Cdr.encode(&Message::Mcm(request.clone()));
    let key = topics.data_key(MessageKind::Mcm);
    ros.session()
        .put(key.clone(), payload.clone())
        .wait()
        .expect("put");
    let attachment = Attachment {
        sequence_number: 1,
        source_timestamp: 0,
        source_gid: [7; 16],
    };
    ros.session()
        .put(key, payload)
        .attachment(attachment.encode().to_vec())
        .wait()
        .expect("put");
    let received = within("the MCM from ROS 2", mcms.recv())
        .await
        .expect("a message");
    assert_eq!(received.message, request);
    assert_eq!(received.codec, CodecId::Uper);
    tokio::time::sleep(Duration::from_millis(300)).await;
    let counts = bridge.counts();
    assert_eq!(counts.to_ros, 2, "{counts:?}");
    assert_eq!(counts.from_ros, 1, "{counts:?}");
    assert_eq!(counts.refused_from_ros, 1, "{counts:?}");
    // The bridge hears its own forward on the site only from its own session, which it
    // ignores: the MCM is not mirrored back to ROS 2.
    assert_eq!(counts.refused_from_site, 0, "{counts:?}");
    assert!(mcms.try_recv().is_none(), "exactly one MCM");
}
