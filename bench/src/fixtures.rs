//! What the bench's sections and its examples share: the messages they send, made before
//! any clock starts, and the pairs of Zenoh peers they send them through.

use coop::Motion;
use coop::codes::{Direction, ManeuverPhase, StationType};
use coop::ids::{EntryArm, IntersectionId, RequestId, StationId, TaskPriority, Urgency};
use coop::nalgebra::Point2;
use coop::position::Position;
use coop::units::{Acceleration, Eta, GenerationTime, Heading, Speed, YawRate};
use coop::{AckMcm, Cam, Destinater, ManeuverContainer, Mcm, Message};

/// What a bench run or an example fails with.
pub type Error = Box<dyn std::error::Error + Send + Sync>;

/// Station `station`'s CAM of generation time `n`, moving: basic and high-frequency
/// containers, the typical shape.
pub fn cam(station: u32, n: u16) -> Message {
    Message::Cam(Cam {
        station_id: StationId(station),
        generation_time: GenerationTime(n),
        station_type: StationType::Iav,
        current_position: Position::from_metres(Point2::new(12.5, -3.25)).expect("position"),
        motion: Some(Motion {
            heading: Heading::from_radians(1.2).expect("heading"),
            speed: Speed::from_metres_per_second(1.5).expect("speed"),
            yaw_rate: YawRate::from_radians_per_second(0.1).expect("yaw rate"),
            longitudinal_acceleration: Acceleration::from_metres_per_second_squared(0.2)
                .expect("acceleration"),
        }),
    })
}

/// The UPER size of those CAMs (the same for every station and generation time).
pub(crate) fn cam_size() -> usize {
    use coop::codec::{Codec, Uper};
    Uper.encode(&cam(100, 0)).len()
}

/// Things a loop sends in turn, made before its clock starts: a station's CAMs, each with
/// its own generation time, as a robot's loop publishes different messages.
pub(crate) struct InTurn<T>(Vec<T>);

impl InTurn<Message> {
    /// 1024 CAMs of `station`.
    pub(crate) fn cams(station: StationId) -> Self {
        Self((0..1024).map(|n| cam(station.0, n)).collect())
    }
}

impl<T> InTurn<T> {
    /// The `i`-th thing sent, from the start again after the last.
    pub(crate) fn nth(&self, i: impl Into<u64>) -> &T {
        &self.0[(i.into() % self.0.len() as u64) as usize]
    }

    /// The same in turn, each made into something else (its bytes, say).
    pub(crate) fn map<U>(&self, f: impl FnMut(&T) -> U) -> InTurn<U> {
        InTurn(self.0.iter().map(f).collect())
    }
}

fn maneuver(intersection: u16) -> ManeuverContainer {
    ManeuverContainer {
        id_intersection: IntersectionId(intersection),
        direction: Direction::Left,
        entry_arm: EntryArm(2),
    }
}

/// Station 1's request `request` to cross `intersection`.
pub(crate) fn mcm(request: u16, intersection: u16) -> Message {
    Message::Mcm(Mcm {
        station_id: StationId(1),
        generation_time: GenerationTime(request),
        station_type: StationType::Iav,
        current_position: Position::from_metres(Point2::new(4.0, 2.0)).expect("position"),
        maneuver: maneuver(intersection),
        request_id: RequestId(request),
        phase: ManeuverPhase::Request,
        eta: Eta::from_seconds(1.5).expect("eta"),
        task_priority: TaskPriority(5),
        urgency: Urgency(1),
    })
}

/// The beacon's (station 2's) answer to station 1's `request` at `intersection`.
pub(crate) fn ack(request: RequestId, intersection: u16) -> Message {
    Message::AckMcm(AckMcm {
        station_id: StationId(2),
        generation_time: GenerationTime(request.0),
        station_type: StationType::Beacon,
        current_position: Position::from_metres(Point2::new(5.0, 5.0)).expect("position"),
        destinater: Destinater {
            station_type: StationType::Iav,
            station_id: StationId(1),
        },
        maneuver: maneuver(intersection),
        ack_mcm_response: true,
        request_id: request,
        reason: None,
    })
}

/// The UPER sizes of an MCM and of its ACK_MCM, which the raw ping/pong sends.
pub(crate) fn mcm_and_ack_sizes() -> (usize, usize) {
    use coop::codec::{Codec, Uper};
    (
        Uper.encode(&mcm(0, 10)).len(),
        Uper.encode(&ack(RequestId(0), 10)).len(),
    )
}

/// A peer with multicast scouting off, whose `key` (`listen/endpoints` or
/// `connect/endpoints`) is TCP loopback on `port`.
pub(crate) fn loopback_peer(key: &str, port: u16) -> Result<zenoh::Config, Error> {
    let mut config = zenoh::Config::default();
    config.insert_json5("mode", "\"peer\"")?;
    config.insert_json5("scouting/multicast/enabled", "false")?;
    config.insert_json5(key, &format!("[\"tcp/127.0.0.1:{port}\"]"))?;
    Ok(config)
}

/// Two peers joined over TCP loopback.
pub async fn session_pair() -> Result<(zenoh::Session, zenoh::Session), Error> {
    let port = std::net::TcpListener::bind("127.0.0.1:0")?
        .local_addr()?
        .port();
    let a = zenoh::open(loopback_peer("listen/endpoints", port)?).await?;
    let b = zenoh::open(loopback_peer("connect/endpoints", port)?).await?;
    Ok((a, b))
}
