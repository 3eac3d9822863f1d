//! A robot driving an aisle meets goods dropped in it: it sees them (CPM), stops at its
//! safety distance and raises a DENM COLLISION_RISK, waits while an operator clears the
//! aisle, then drives on and ends the alert. Further on it crosses intersection 1: it is
//! granted, but a vehicle whose radio is down stands in the intersection, so the last
//! defence holds it at the stop line until that vehicle has left — a Zenoh peer that
//! `coop spy` can watch.
//!
//! `cargo run --example robot [-- --id 7 --site demo --connect tcp/127.0.0.1:7447]`, and
//! with `--secure --signing-key … --roster … --cert … --key … --ca …` signed, over mutual TLS.
//!
//! The robot's side is all this file holds: odometry and a lidar (simulated here) feed
//! `coop::Runtime`, which runs the cooperative services and the network; the
//! robot obeys the advice and the clearance it gets back. It exits with an error unless it
//! stopped short of the goods, was held at the stop line while the intersection was taken,
//! never shared it, and reached the end of the aisle.

use std::collections::BTreeSet;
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

/// The aisle runs along x from 0 to 20 m; the goods lie at 8 m until the operator comes.
const AISLE_END: f64 = 20.0;
const GOODS_AT: f64 = 8.0;
/// Intersection 1: a 2 m square round x = 14 m, where a cross aisle meets this one.
const INTERSECTION: IntersectionId = IntersectionId(1);
const ZONE: (f64, f64) = (13.0, 15.0);
const STOP_LINE: f64 = 12.5;
/// Where the robot asks to cross.
const ASK_AT: f64 = 9.0;
/// How hard the robot brakes, m/s²: past the point where it could still stop before the
/// zone, it commits to its grant.
const BRAKING: f64 = 1.0;
/// How long the vehicle without radio stays in the intersection once the robot waits.
const STRANGER_STAYS: Duration = Duration::from_secs(2);
const STRANGER_SPEED: f64 = 0.5;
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
    let mut config = ServicesConfig::VEHICLE;
    let zone = Zone {
        centre: Point2::new((ZONE.0 + ZONE.1) / 2.0, 0.0),
        half_size: (ZONE.1 - ZONE.0) / 2.0,
    };
    config.guard.zones.insert(INTERSECTION, zone);
    // No other vehicle of this demo site speaks coop: its roster is this robot alone.
    config.negotiation.roster = Some(BTreeSet::from([id]));
    let core = Services::new(config, id, StationType::Iav)?;
    let mut robot = Runtime::start(network, core)?;

    let mut x = 0.0;
    let mut goods_present = true;
    let mut stopped_since = None;
    let mut closest: f64 = f64::INFINITY;
    // The vehicle without radio, north of this aisle's centre line (it drives north).
    let mut stranger = Some(0.0);
    let mut crossing = Crossing::default();
    let mut waited_at_intersection = 0.0;
    let dt = TICK.as_secs_f64();
    let mut ticker = tokio::time::interval(TICK);
    // Its way: along the aisle to its end. The lookout watches it for what others report
    // (a CAM, a camera's CPM) before the lidar can see it.
    robot.route(&[Point2::new(AISLE_END, 0.0)]);
    while x < AISLE_END {
        ticker.tick().await;
        let mut speed = match robot.advice() {
            Advice::Stop => 0.0,
            Advice::Slow => SLOW,
            Advice::Proceed => CRUISE,
        };
        let stop_at = crossing.drive(&robot, x, &mut speed)?;
        x = (x + speed * dt).min(stop_at.unwrap_or(AISLE_END));
        let inside = (ZONE.0..=ZONE.1).contains(&x);
        if inside && stranger.is_some_and(|y: f64| y.abs() <= zone.half_size) {
            crossing.shared = true;
        }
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
        if speed == 0.0 && x >= STOP_LINE - 1.0 {
            waited_at_intersection += dt;
        }
        let leaving = waited_at_intersection >= STRANGER_STAYS.as_secs_f64();
        if let Some(y) = stranger {
            scan.push(Detection {
                track_id: TrackId(2),
                class: ObjectClass::Iav,
                offset: Vector2::new(zone.centre.x - x, y),
                yaw: core::f64::consts::FRAC_PI_2,
                speed: if leaving { STRANGER_SPEED } else { 0.0 },
                acceleration: 0.0,
            });
        }
        robot.scan(&scan)?;
        // The world: once the robot has waited near the intersection, the vehicle leaves
        // northwards, out of the lidar's range.
        if leaving {
            stranger = stranger
                .map(|y| y + STRANGER_SPEED * dt)
                .filter(|&y| y < LIDAR_RANGE);
        }

        // The world: once the robot has waited, an operator takes the goods away.
        if speed == 0.0 && x < GOODS_AT {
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
    if crossing.held < STRANGER_STAYS.as_secs_f64() || crossing.shared || !crossing.done {
        return Err(format!("the last defence did not hold: {crossing:?}").into());
    }
    println!(
        "held {:.1} s at the stop line while the intersection was taken; crossed it alone",
        crossing.held
    );
    Ok(())
}

/// The robot's way through intersection 1.
#[derive(Debug, Default)]
struct Crossing {
    asked: bool,
    committed: bool,
    inside: bool,
    done: bool,
    /// How long it stood at the stop line, granted, while its lidar saw the zone taken, s.
    held: f64,
    /// It was in the zone while the vehicle without radio was.
    shared: bool,
}

impl Crossing {
    /// Asks in time, stays before the stop line until the clearance says go, and tells
    /// the station when it commits, enters and leaves; gives where it must stop, if
    /// anywhere.
    fn drive(&mut self, robot: &Runtime, x: f64, speed: &mut f64) -> Result<Option<f64>, Error> {
        let dt = TICK.as_secs_f64();
        if self.done {
            return Ok(None);
        }
        if !self.asked && x >= ASK_AT {
            let eta = Eta::from_seconds((STOP_LINE - x) / CRUISE)?;
            robot.request_crossing(CrossingRequest {
                maneuver: ManeuverContainer {
                    id_intersection: INTERSECTION,
                    direction: Direction::Straight,
                    entry_arm: EntryArm(0),
                },
                priority: TaskPriority(0),
                urgency: Urgency(0),
                eta,
            })?;
            self.asked = true;
        }
        let clearance = robot.clearance();
        if x >= STOP_LINE && matches!(clearance, Clearance::Taken(_)) {
            self.held += dt;
        }
        let hold = !self.committed && clearance != Clearance::Go;
        if hold {
            *speed = speed.min((STOP_LINE - x).max(0.0) / dt);
        }
        let reach = *speed * *speed / (2.0 * BRAKING) + *speed * dt;
        if self.asked && !self.committed && clearance == Clearance::Go && x + reach >= ZONE.0 {
            robot.commit_crossing();
            self.committed = true;
        }
        let next = x + *speed * dt;
        if !self.inside && next >= ZONE.0 {
            robot.entered_intersection()?;
            self.inside = true;
        }
        if self.inside && next > ZONE.1 {
            robot.exited_intersection()?;
            self.done = true;
        }
        Ok((hold && x <= STOP_LINE).then_some(STOP_LINE))
    }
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
        ServiceEvent::Clearance(clearance) => println!("x = {x:5.2} m: clearance {clearance:?}"),
    }
}
