//! Two stations crossing an intersection: robot 7 asks beacon 100 for intersection 1, the
//! beacon grants it, the robot crosses and reports it cleared — as two Zenoh peers on
//! loopback, with CAMs going on meanwhile.
//!
//! `cargo run --example two_stations`

use std::time::Duration;

use coop::prelude::*;

type Error = Box<dyn std::error::Error + Send + Sync>;

const INTERSECTION: IntersectionId = IntersectionId(1);
const ROBOT: StationId = StationId(7);
const BEACON: StationId = StationId(100);

#[tokio::main]
async fn main() -> Result<(), Error> {
    // Before any session: without a subscriber Zenoh's spans cost (coop::logging).
    coop::logging::try_init()?;
    let port = coop::transport::ports::free_loopback_port()?;
    let endpoint = vec![format!("tcp/127.0.0.1:{port}")];
    let beacon = Station::builder("example", BEACON)
        .station_type(StationType::Beacon)
        .zenoh(ZenohConfig::local_peer(&endpoint, &[]))
        .build()
        .await?;
    let robot = Station::builder("example", ROBOT)
        .zenoh(ZenohConfig::local_peer(&[], &endpoint))
        .build()
        .await?;

    // The beacon answers every request at its intersection.
    let mut requests = beacon.subscribe::<Mcm>(Scope::Intersection(INTERSECTION))?;
    let answering = beacon.clone();
    let beacon_task = tokio::spawn(async move {
        while let Some(request) = requests.recv().await {
            let mcm = request.message;
            println!(
                "beacon: {} from station {} (request {})",
                mcm.phase, request.sender, mcm.request_id
            );
            if mcm.phase == ManeuverPhase::Request {
                let grant = AckMcm {
                    station_id: BEACON,
                    generation_time: mcm.generation_time,
                    station_type: StationType::Beacon,
                    current_position: position(0.0, 0.0),
                    destinater: Destinater {
                        station_type: mcm.station_type,
                        station_id: mcm.station_id,
                    },
                    maneuver: mcm.maneuver,
                    ack_mcm_response: true,
                    request_id: mcm.request_id,
                    reason: None,
                };
                answering
                    .publish(&Message::AckMcm(grant))
                    .expect("the grant is sent");
            }
            if mcm.phase == ManeuverPhase::Cleared {
                break;
            }
        }
    });
    let mut cams = beacon.subscribe::<Cam>(Scope::Station(ROBOT))?;
    let mut answers = robot.subscribe::<AckMcm>(Scope::AddressedTo(ROBOT))?;

    // Wait until the beacon's subscription has reached the robot.
    let request = mcm(ManeuverPhase::Request);
    while !robot.has_subscribers(&coop::keys::Topic::of(&request))? {
        tokio::time::sleep(Duration::from_millis(5)).await;
    }
    robot.publish(&Message::Cam(cam(0.0)))?;
    robot.publish(&request)?;
    let answer = tokio::time::timeout(Duration::from_secs(5), answers.recv())
        .await?
        .ok_or("the answers ended")?;
    println!(
        "robot: station {} {} request {}",
        answer.sender,
        if answer.message.ack_mcm_response {
            "granted"
        } else {
            "refused"
        },
        answer.message.request_id
    );
    robot.publish(&mcm(ManeuverPhase::Crossing))?;
    for step in 1..=5 {
        robot.publish(&Message::Cam(cam(f64::from(step) * 0.5)))?;
        tokio::time::sleep(Duration::from_millis(100)).await;
    }
    robot.publish(&mcm(ManeuverPhase::Cleared))?;
    tokio::time::timeout(Duration::from_secs(5), beacon_task).await??;
    let mut seen = 0;
    while cams.try_recv().is_some() {
        seen += 1;
    }
    println!(
        "beacon: {seen} CAMs of the robot; robot stats {:?}",
        robot.stats()
    );
    robot.close().await?;
    beacon.close().await?;
    Ok(())
}

fn position(x: f64, y: f64) -> Position {
    Position::from_metres(Point2::new(x, y)).expect("inside the site")
}

fn cam(x: f64) -> Cam {
    Cam {
        station_id: ROBOT,
        generation_time: GenerationTime((x * 1000.0) as u16),
        station_type: StationType::Iav,
        current_position: position(x, -2.0),
        motion: Some(Motion {
            heading: Heading::from_radians(0.0).expect("heading"),
            speed: Speed::from_metres_per_second(0.5).expect("speed"),
            yaw_rate: YawRate::from_radians_per_second(0.0).expect("yaw rate"),
            longitudinal_acceleration: Acceleration::from_metres_per_second_squared(0.0)
                .expect("acceleration"),
        }),
    }
}

fn mcm(phase: ManeuverPhase) -> Message {
    Message::Mcm(Mcm {
        station_id: ROBOT,
        generation_time: GenerationTime(0),
        station_type: StationType::Iav,
        current_position: position(-1.5, -2.0),
        maneuver: ManeuverContainer {
            id_intersection: INTERSECTION,
            direction: Direction::Straight,
            entry_arm: EntryArm(3),
        },
        request_id: RequestId(1),
        phase,
        eta: Eta::from_seconds(1.0).expect("eta"),
        task_priority: TaskPriority(2),
        urgency: Urgency(0),
    })
}
