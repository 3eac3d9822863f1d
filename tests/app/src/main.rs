//! A small application of the SDK: a station on an in-memory bus hears another's CAM, and a
//! robot's services run on it. Exits with an error unless the CAM arrives.

use std::time::Duration;

use coop::prelude::*;
use coop::transport::memory::{MemoryBus, Netem};

type Error = Box<dyn std::error::Error + Send + Sync>;

#[tokio::main]
async fn main() -> Result<(), Error> {
    tracing::info!("the application's own tracing, 0.1.45 or newer");
    let bus = MemoryBus::realtime(Netem::default(), 1)?;
    let on_bus = |id| {
        coop::Station::builder("app", StationId(id)).transport(std::sync::Arc::new(bus.endpoint()))
    };
    let listener = on_bus(2).build().await?;
    let mut cams = listener.subscribe::<Cam>(coop::Scope::Site)?;
    let robot = on_bus(1).build().await?;
    let services = Services::new(ServicesConfig::VEHICLE, StationId(1), StationType::Iav)?;
    let runtime = coop::Runtime::start(robot, services)?;
    // The robot's pose: its CA service sends a CAM at once.
    runtime.pose(Position::from_metres(Point2::new(3.0, 4.0))?, None);
    let cam = tokio::time::timeout(Duration::from_secs(5), cams.recv())
        .await?
        .ok_or("the bus went away")?;
    let heard: Cam = cam.message;
    assert_eq!(heard.station_id, StationId(1));
    // The messages are the application's serde types too (coop's `json` feature, on by
    // default), whichever serde 1.x it resolved.
    fn serializable<T: serde::Serialize>(_: &T) {}
    serializable(&heard);
    println!("app: heard station {} at {}", cam.sender, heard.current_position.point());
    Ok(())
}
