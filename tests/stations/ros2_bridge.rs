//! The ROS 2 bridge between real Zenoh peers on 127.0.0.1: a station's messages arrive on
//! the ROS 2 topic keys in CDR with rmw_zenoh's attachment, and with `from_ros` a ROS 2
//! publisher's messages reach the station; samples without the attachment are refused, and
//! so is what another bridge mirrored.
//! (tests/interop/ros2_zenoh.py checks the same against rmw_zenoh's layout read
//! independently, from Python.)

use std::time::{Duration, SystemTime, UNIX_EPOCH};

use crate::support::*;
use coop::Scope;
use coop::codec::{Cdr, Codec, CodecId};
use coop::keys::Site;
use coop::ros2::layout::{Attachment, EntityKind, NODE_NAME, Node, gid};
use coop::ros2::{Bridge, BridgeConfig, RosTopics};
use coop::transport::zenoh::ZenohTransport;
use coop::{Mcm, Message, MessageKind};
use coop::{Received, Station, Subscription, ZenohConfig};
use tokio::sync::mpsc;
use zenoh::Wait;

const DOMAIN: u32 = 3;

async fn open(listen: &[String], connect: &[String]) -> ZenohTransport {
    ZenohTransport::open(&ZenohConfig::local_peer(listen, connect))
        .await
        .expect("a peer opens")
}

fn topics() -> RosTopics {
    RosTopics::new(DOMAIN, "/coop/test_site").expect("a ROS 2 namespace")
}

fn config(from_ros: bool) -> BridgeConfig {
    BridgeConfig {
        site: Site::new(SITE).expect("site"),
        topics: topics(),
        from_ros,
        codec: CodecId::Uper,
        tiling: None,
    }
}

async fn station(id: u32, port: u16) -> Station {
    Station::builder(SITE, coop::ids::StationId(id))
        .zenoh(ZenohConfig::local_peer(&[], &[endpoint(port)]))
        .build()
        .await
        .expect("a station")
}

/// `request` published by a ROS 2 node, as rmw_zenoh would, and received by the station.
async fn from_ros(
    ros: &ZenohTransport,
    station: &mut Subscription<Mcm>,
    request: &Mcm,
) -> Received<Mcm> {
    let attachment = Attachment {
        sequence_number: 1,
        source_timestamp: 0,
        source_gid: [7; 16],
    };
    ros.session()
        .put(
            topics().data_key(MessageKind::Mcm),
            Cdr.encode(&Message::Mcm(request.clone())),
        )
        .attachment(attachment.encode().to_vec())
        .wait()
        .expect("put");
    let received = within("the MCM from ROS 2", station.recv())
        .await
        .expect("a message");
    assert_eq!(&received.message, request);
    received
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_station_is_seen_on_ros_2_topics_and_a_ros_2_publisher_reaches_it() {
    let port = free_port();
    let bridge_peer = open(&[endpoint(port)], &[]).await;
    let topics = topics();
    let bridge = Bridge::start(bridge_peer.session(), config(true)).expect("the bridge starts");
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
    let station = station(21, port).await;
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
    let received = from_ros(&ros, &mut mcms, &request).await;
    assert_eq!(received.codec, CodecId::Uper);
    tokio::time::sleep(Duration::from_millis(300)).await;
    let counts = bridge.counts();
    assert_eq!(counts.to_ros, 2, "{counts:?}");
    assert_eq!(counts.from_ros, 1, "{counts:?}");
    assert_eq!(counts.refused_from_ros, 1, "{counts:?}");
    // The bridge hears its own forward on the site only from its own session, which it
    // ignores: the MCM is not mirrored back to ROS 2.
    assert_eq!(counts.refused_from_site, 0, "{counts:?}");
    assert_eq!(counts.from_bridges, 0, "{counts:?}");
    assert!(mcms.try_recv().is_none(), "exactly one MCM");
}

/// Two bridges of one site in one domain, one forwarding from ROS 2: the other mirrors the
/// forwarded message back to ROS 2, and that copy, a coop bridge's, is not forwarded again.
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_bridge_does_not_forward_what_another_bridge_mirrored() {
    let port = free_port();
    let forwarding_peer = open(&[endpoint(port)], &[]).await;
    let forwarding = Bridge::start(forwarding_peer.session(), config(true)).expect("starts");
    let mirroring_peer = open(&[], &[endpoint(port)]).await;
    let mirroring = Bridge::start(mirroring_peer.session(), config(false)).expect("starts");
    let ros = open(&[], &[endpoint(port)]).await;
    let station = station(22, port).await;
    let mut mcms = station.subscribe::<Mcm>(Scope::Site).expect("subscribe");
    tokio::time::sleep(Duration::from_secs(1)).await;

    from_ros(&ros, &mut mcms, &mcm(41, 2, 10)).await;
    // Long enough for a loop to go round many times.
    tokio::time::sleep(Duration::from_millis(500)).await;
    assert!(mcms.try_recv().is_none(), "the MCM came back");
    let (forwarded, mirrored) = (forwarding.counts(), mirroring.counts());
    assert_eq!(mirrored.to_ros, 1, "{mirrored:?}");
    assert_eq!(forwarded.from_ros, 1, "{forwarded:?}");
    assert_eq!(forwarded.from_bridges, 1, "{forwarded:?}");
    assert_eq!(forwarded.refused_from_ros, 0, "{forwarded:?}");
}
