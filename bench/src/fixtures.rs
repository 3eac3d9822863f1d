//! What the bench's sections and its `cam_path` example share: the CAM they send and the
//! pair of Zenoh peers they send it through.

use coop::codes::StationType;
use coop::ids::StationId;
use coop::message::Motion;
use coop::nalgebra::Point2;
use coop::position::Position;
use coop::units::{Acceleration, GenerationTime, Heading, Speed, YawRate};
use coop::{Cam, Message};

pub(crate) type Error = Box<dyn std::error::Error + Send + Sync>;

/// Station `station`'s CAM of generation time `n`, moving: basic and high-frequency
/// containers, the typical shape.
pub(crate) fn cam(station: u32, n: u16) -> Message {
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
pub(crate) async fn session_pair() -> Result<(zenoh::Session, zenoh::Session), Error> {
    let port = std::net::TcpListener::bind("127.0.0.1:0")?
        .local_addr()?
        .port();
    let a = zenoh::open(loopback_peer("listen/endpoints", port)?).await?;
    let b = zenoh::open(loopback_peer("connect/endpoints", port)?).await?;
    Ok((a, b))
}
