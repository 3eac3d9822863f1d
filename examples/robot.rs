//! A robot driving an aisle meets goods dropped in it: it sees them (CPM), stops at its
//! safety distance and raises a DENM COLLISION_RISK, waits while an operator clears the
//! aisle, then drives on and ends the alert — a Zenoh peer that `coop spy` can watch.
//!
//! `cargo run --example robot [-- --id 7 --site demo --connect tcp/127.0.0.1:7447]`, and
//! with `--secure --signing-key … --roster … --cert … --key … --ca …` signed, over mutual TLS.
//!
//! The robot's side is all this file holds: odometry and a lidar (simulated here) feed
//! `coop::Runtime`, which runs the cooperative services and the network; the
//! robot obeys the advice it gets back. It exits with an error unless it stopped short of
//! the goods and reached the end of the aisle.

use std::time::Duration;

use clap::Parser;
use coop::prelude::*;

type Error = Box<dyn std::error::Error + Send + Sync>;

#[derive(Parser)]
struct Args {
    /// This robot's station id.
    #[arg(long, default_value_t = 7)]
    id: u32,
    /// The site.
    #[arg(long, default_value = "demo")]
    site: String,
    /// An endpoint to connect to (otherwise peers are found by multicast).
    #[arg(long)]
    connect: Vec<String>,
    /// Do not look for peers by multicast (only --connect).
    #[arg(long)]
    no_multicast: bool,
    /// --secure and its files, as every `coop` command takes them (docs/security.md).
    #[command(flatten)]
    secure: coop::security::SecureOptions,
}

/// The aisle runs along x from 0 to 16 m; the goods lie at 8 m until the operator comes.
const AISLE_END: f64 = 16.0;
const GOODS_AT: f64 = 8.0;
const CRUISE: f64 = 1.5;
const SLOW: f64 = 0.5;
/// How long the operator takes to clear the aisle once the robot has stopped.
const CLEARING: Duration = Duration::from_secs(3);
/// The simulated lidar's range.
const LIDAR_RANGE: f64 = 8.0;
const TICK: Duration = Duration::from_millis(100);

#[tokio::main]
async fn main() -> Result<(), Error> {
    // Before any session: without a subscriber Zenoh's spans cost (coop::logging).
    coop::logging::try_init()?;
    let args = Args::parse();
    let id = StationId(args.id);
    let zenoh = ZenohConfig {
        connect: args.connect,
        multicast: args.no_multicast.then_some(false),
        tls: args.secure.tls(),
        ..ZenohConfig::default()
    };
    let network = Station::builder(&args.site, id)
        .zenoh(zenoh)
        .security(args.secure.security(coop::security::Role::Sender)?)
        .build()
        .await?;
    let core = Services::new(ServicesConfig::VEHICLE, id, StationType::Iav)?;
    let mut robot = Runtime::start(network, core)?;

    let mut x = 0.0;
    let mut goods_present = true;
    let mut stopped_since = None;
    let mut closest: f64 = f64::INFINITY;
    let mut ticker = tokio::time::interval(TICK);
    while x < AISLE_END {
        ticker.tick().await;
        let speed = match robot.advice() {
            Advice::Stop => 0.0,
            Advice::Slow => SLOW,
            Advice::Proceed => CRUISE,
        };
        x = (x + speed * TICK.as_secs_f64()).min(AISLE_END);
        robot.pose(
            Position::from_metres(Point2::new(x, 0.0))?,
            Some(heading_east(speed)?),
        );
        let mut scan = Vec::new();
        if goods_present && GOODS_AT - x <= LIDAR_RANGE {
            closest = closest.min(GOODS_AT - x);
            scan.push(Detection {
                track_id: TrackId(1),
                class: ObjectClass::Object,
                offset: Vector2::new(GOODS_AT - x, 0.0),
                yaw: 0.0,
                speed: 0.0,
                acceleration: 0.0,
            });
        }
        robot.scan(&scan)?;

        // The world: once the robot has waited, an operator takes the goods away.
        if speed == 0.0 {
            let since = *stopped_since.get_or_insert_with(tokio::time::Instant::now);
            if goods_present && since.elapsed() >= CLEARING {
                println!("operator: goods removed from the aisle");
                goods_present = false;
            }
        }
        while let Some(event) = robot.try_event() {
            report(&robot, x, &event);
        }
    }
    // Let the TERMINATE and its repetitions go out.
    tokio::time::sleep(Duration::from_secs(2)).await;
    while let Some(event) = robot.try_event() {
        report(&robot, x, &event);
    }
    let (sent, refused) = (robot.network().stats().published, robot.stats());
    println!("robot {id}: reached the aisle end; {sent} messages sent; {refused:?}");
    robot.close().await?;

    let safety = ServicesConfig::VEHICLE
        .cp
        .safety_distance
        .unwrap_or_default();
    if stopped_since.is_none() || closest < safety - 0.2 {
        return Err(
            format!("the robot did not stop short of the goods (closest {closest:.2} m)").into(),
        );
    }
    println!("stopped {closest:.2} m short of the goods (safety distance {safety} m)");
    Ok(())
}

fn heading_east(speed: f64) -> Result<Motion, coop::RangeError> {
    Ok(Motion {
        heading: Heading::from_radians(0.0)?,
        speed: Speed::from_metres_per_second(speed)?,
        yaw_rate: YawRate::from_radians_per_second(0.0)?,
        longitudinal_acceleration: Acceleration::from_metres_per_second_squared(0.0)?,
    })
}

fn report(robot: &Runtime, x: f64, event: &ServiceEvent) {
    match event {
        ServiceEvent::Advice(advice) => {
            println!("x = {x:5.2} m: advice {advice:?}");
            robot.inspect(|core| {
                for denm in core.den().own_events() {
                    let situation = denm.situation_container;
                    println!(
                        "             raising DENM {:?} / {:?}, event {:?}",
                        situation.cause_code,
                        situation.sub_cause_code,
                        denm.management_container.action_id.sequence_number
                    );
                }
            });
        }
        ServiceEvent::Alert(alert) => println!(
            "x = {x:5.2} m: alert {:?} {:?} from station {}",
            alert.change, alert.denm.situation_container.cause_code, alert.denm.station_id
        ),
        ServiceEvent::Ldm(change) => println!("x = {x:5.2} m: map {change:?}"),
        ServiceEvent::Negotiation(step) => println!("x = {x:5.2} m: intersection {step:?}"),
    }
}
