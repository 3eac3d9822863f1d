//! What the multi-peer tests share: free loopback ports, peers with explicit endpoints,
//! message builders, a readiness barrier and bounded waits.

#![allow(dead_code)] // each test binary uses its own part

use std::collections::BTreeSet;
use std::future::Future;
use std::sync::Arc;
use std::sync::atomic::{AtomicU32, Ordering};
use std::time::Duration;

use coop::codec::CodecId;
use coop::codes::{Direction, ManeuverPhase, StationType};
use coop::ids::{EntryArm, IntersectionId, RequestId, StationId, TaskPriority, Urgency};
use coop::nalgebra::Point2;
use coop::position::Position;
use coop::transport::{Declaration, PresenceEvent};
use coop::units::{Acceleration, Eta, GenerationTime, Heading, Speed, YawRate};
use coop::{AckMcm, Cam, Mcm};
use coop::{
    Destinater, ManeuverContainer, Motion, Station, StationBuilder, Subscription, ZenohConfig,
};
use tokio::sync::mpsc;

pub(crate) const SITE: &str = "test-site";

/// Every wait in these tests is bounded by this.
pub(crate) const PATIENCE: Duration = Duration::from_secs(10);

/// A loopback port nobody uses now, for TCP and for UDP (QUIC), below the kernel's own
/// range ([`coop::transport::ports`] says why).
pub(crate) fn free_port() -> u16 {
    coop::transport::ports::free_loopback_port().expect("a free loopback port")
}

pub(crate) fn endpoint(port: u16) -> String {
    format!("tcp/127.0.0.1:{port}")
}

/// Kills the child process when dropped, so that a failed test leaves none behind
/// (SIGKILL ends a stopped process too).
pub(crate) struct Guard(pub(crate) std::process::Child);

impl Drop for Guard {
    fn drop(&mut self) {
        let _ = self.0.kill();
        let _ = self.0.wait();
    }
}

/// Awaits `future`, failing the test after [`PATIENCE`].
pub(crate) async fn within<T>(what: &str, future: impl Future<Output = T>) -> T {
    tokio::time::timeout(PATIENCE, future)
        .await
        .unwrap_or_else(|_| panic!("timed out waiting for {what}"))
}

/// `n` Zenoh peers on loopback, multicast off, each listening on its own port and
/// connected to every one before it; every class blocks rather than drop, so that counts
/// are exact.
pub(crate) async fn mesh(ids: &[u32], codec: CodecId) -> Vec<Station> {
    mesh_with(ids, |builder, _| builder.codec(codec)).await
}

/// [`mesh`], each station's builder finished by `finish` (given the station's id).
pub(crate) async fn mesh_with(
    ids: &[u32],
    finish: impl Fn(StationBuilder, u32) -> StationBuilder,
) -> Vec<Station> {
    let ports: Vec<u16> = ids.iter().map(|_| free_port()).collect();
    let mut stations = Vec::new();
    for (i, &id) in ids.iter().enumerate() {
        let connect: Vec<String> = ports[..i].iter().map(|&p| endpoint(p)).collect();
        let config = ZenohConfig {
            block_when_congested: true,
            ..ZenohConfig::local_peer(&[endpoint(ports[i])], &connect)
        };
        let builder = Station::builder(SITE, StationId(id)).zenoh(config);
        let station = finish(builder, id).build().await.expect("a peer opens");
        stations.push(station);
    }
    stations
}

/// Waits until every station has seen a `ready/{id}` token of every other. Each declares
/// its token after its subscriptions, and Zenoh keeps a peer's declarations in order on a
/// link, so when A sees B's token it knows B's subscriptions too.
pub(crate) async fn barrier(stations: &[Station]) -> Vec<Declaration> {
    // A fresh name per barrier, so that tokens of an earlier one do not count.
    static ROUNDS: AtomicU32 = AtomicU32::new(0);
    let round = ROUNDS.fetch_add(1, Ordering::Relaxed);
    let everyone: BTreeSet<u32> = stations.iter().map(|s| s.id().0).collect();
    let mut watches = Vec::new();
    let mut receivers = Vec::new();
    for station in stations {
        let (sender, receiver) = mpsc::unbounded_channel();
        let watch = station
            .transport()
            .watch_presence(
                &format!("test/ready/{round}/*"),
                Arc::new(move |e: PresenceEvent<'_>| {
                    if e.alive {
                        let _ = sender.send(e.key.to_owned());
                    }
                }),
            )
            .expect("watch");
        watches.push(watch);
        receivers.push(receiver);
    }
    let mut tokens = Vec::new();
    for station in stations {
        tokens.push(
            station
                .transport()
                .declare_presence(&format!("test/ready/{round}/{}", station.id()))
                .expect("token"),
        );
    }
    for (station, receiver) in stations.iter().zip(&mut receivers) {
        let mut seen = BTreeSet::new();
        within("the readiness barrier", async {
            while seen != everyone {
                let key = receiver.recv().await.expect("watch open");
                let id = key
                    .rsplit('/')
                    .next()
                    .and_then(|s| s.parse().ok())
                    .expect("an id");
                seen.insert(id);
            }
        })
        .await;
        assert_eq!(seen, everyone, "station {}", station.id());
    }
    tokens.extend(watches);
    tokens
}

/// Reads `count` messages, then checks that no more come within `quiet`.
pub(crate) async fn take_exactly<T: std::fmt::Debug>(
    subscription: &mut Subscription<T>,
    count: usize,
    quiet: Duration,
) -> Vec<coop::Received<T>> {
    let mut got = Vec::with_capacity(count);
    within("the expected messages", async {
        while got.len() < count {
            got.push(subscription.recv().await.expect("subscription open"));
        }
    })
    .await;
    tokio::time::sleep(quiet).await;
    if let Some(extra) = subscription.try_recv() {
        panic!("more than {count} messages: {extra:?}");
    }
    got
}

fn position(x: f64, y: f64) -> Position {
    Position::from_metres(Point2::new(x, y)).expect("on the site")
}

/// The `n`th CAM of a station: its number is the generation time.
pub(crate) fn cam(station: u32, n: u16) -> Cam {
    Cam {
        station_id: StationId(station),
        generation_time: GenerationTime(n),
        station_type: StationType::Iav,
        current_position: position(f64::from(station), f64::from(n) / 10.0),
        motion: Some(Motion {
            heading: Heading::from_radians(1.0).expect("heading"),
            speed: Speed::from_metres_per_second(1.2).expect("speed"),
            yaw_rate: YawRate::from_radians_per_second(0.0).expect("yaw rate"),
            longitudinal_acceleration: Acceleration::from_metres_per_second_squared(0.0)
                .expect("acceleration"),
        }),
    }
}

pub(crate) fn mcm(station: u32, intersection: u16, request: u16) -> Mcm {
    Mcm {
        station_id: StationId(station),
        generation_time: GenerationTime(request),
        station_type: StationType::Iav,
        current_position: position(1.0, 2.0),
        maneuver: ManeuverContainer {
            id_intersection: IntersectionId(intersection),
            direction: Direction::Left,
            entry_arm: EntryArm(1),
        },
        request_id: RequestId(request),
        phase: ManeuverPhase::Request,
        eta: Eta::from_seconds(2.5).expect("eta"),
        task_priority: TaskPriority(3),
        urgency: Urgency(0),
    }
}

pub(crate) fn ack(from: u32, to: u32, intersection: u16, request: u16) -> AckMcm {
    AckMcm {
        station_id: StationId(from),
        generation_time: GenerationTime(request),
        station_type: StationType::Iav,
        current_position: position(3.0, 4.0),
        destinater: Destinater {
            station_type: StationType::Iav,
            station_id: StationId(to),
        },
        maneuver: ManeuverContainer {
            id_intersection: IntersectionId(intersection),
            direction: Direction::Left,
            entry_arm: EntryArm(1),
        },
        ack_mcm_response: true,
        request_id: RequestId(request),
        reason: None,
    }
}

/// Checks that the changes of one DENM event run from Triggered to a cancellation;
/// returns how many updates lie between.
pub(crate) fn lifecycle_updates(changes: &[coop::services::den::EventChange]) -> usize {
    use coop::Termination;
    use coop::services::den::EventChange;
    assert_eq!(
        changes.first(),
        Some(&EventChange::Triggered),
        "{changes:?}"
    );
    assert_eq!(
        changes.last(),
        Some(&EventChange::Terminated(Termination::Cancellation)),
        "{changes:?}"
    );
    changes
        .iter()
        .filter(|c| **c == EventChange::Updated)
        .count()
}

/// A vehicle heading east, standing still.
pub(crate) fn still() -> Option<Motion> {
    Some(Motion {
        heading: Heading::from_radians(0.0).expect("heading"),
        speed: Speed::from_metres_per_second(0.0).expect("speed"),
        yaw_rate: YawRate::new(0).expect("yaw rate"),
        longitudinal_acceleration: Acceleration::new(0).expect("acceleration"),
    })
}

/// Goods lying `distance` metres ahead of a vehicle heading east, as its lidar tracks them.
pub(crate) fn goods(track: u16, distance: f64) -> coop::services::cp::Detection {
    coop::services::cp::Detection {
        track_id: coop::ids::TrackId(track),
        class: coop::codes::ObjectClass::Object,
        offset: coop::nalgebra::Vector2::new(distance, 0.0),
        yaw: 0.0,
        speed: 0.0,
        acceleration: 0.0,
    }
}
