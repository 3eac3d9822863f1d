//! An infrastructure beacon at an intersection: it announces itself by CAM as a BEACON and
//! publishes CPMs of what its sensor sees — here a pallet parked at a corner and people
//! walking across the intersection — as a Zenoh peer that robots and `coop spy` hear.
//!
//! `cargo run --example beacon [-- --seconds 10 --id 900 --site demo --connect ENDPOINT]`, and
//! with `--secure --signing-key … --roster … --cert … --key … --ca …` signed, over mutual TLS.
//!
//! A beacon never stops anything itself (no safety distance); the robots that receive its
//! CPMs see the people before their own sensors can.

use std::time::Duration;

use clap::Parser;
use coop::prelude::*;

type Error = Box<dyn std::error::Error + Send + Sync>;

#[derive(Parser)]
struct Args {
    /// This beacon's station id.
    #[arg(long, default_value_t = 900)]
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
    /// How long to run; until Ctrl-C if not given.
    #[arg(long)]
    seconds: Option<u64>,
}

/// The beacon stands at the centre of the intersection.
const CENTRE: (f64, f64) = (20.0, 10.0);
const TICK: Duration = Duration::from_millis(100);
const WALKING_SPEED: f64 = 1.2;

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
        .station_type(StationType::Beacon)
        .zenoh(zenoh)
        .security(args.secure.security(coop::security::Role::Sender)?)
        .build()
        .await?;
    let core = Services::new(ServicesConfig::BEACON, id, StationType::Beacon)?;
    let beacon = Runtime::start(network, core)?;
    beacon.pose(
        Position::from_metres(Point2::new(CENTRE.0, CENTRE.1))?,
        None,
    );
    println!("beacon {id} at {CENTRE:?} on site {}", args.site);

    let deadline = args.seconds.map(Duration::from_secs);
    let started = tokio::time::Instant::now();
    let mut ticker = tokio::time::interval(TICK);
    let mut last_report = 0;
    loop {
        tokio::select! {
            _ = ticker.tick() => {}
            _ = tokio::signal::ctrl_c() => break,
        }
        let elapsed = started.elapsed();
        if deadline.is_some_and(|d| elapsed >= d) {
            break;
        }
        beacon.scan(&seen(elapsed.as_secs_f64()))?;
        if elapsed.as_secs() > last_report {
            last_report = elapsed.as_secs();
            let stats = beacon.network().stats();
            println!("t = {last_report:3} s: {} messages sent", stats.published);
        }
    }
    let stats = beacon.network().stats();
    println!(
        "beacon {id}: {} messages sent, {} received",
        stats.published, stats.received
    );
    beacon.close().await?;
    Ok(())
}

/// What the beacon's sensor sees `t` seconds in: a pallet 4 m north-east of it, and one
/// person after another walking south to north across the intersection, 2 m west of it.
fn seen(t: f64) -> Vec<Detection> {
    let pallet = Detection {
        track_id: TrackId(1),
        class: ObjectClass::Object,
        offset: Vector2::new(3.0, 3.0),
        yaw: 0.0,
        speed: 0.0,
        acceleration: 0.0,
    };
    // Each person crosses 24 m in 20 s; a new one (a new track) starts every 20 s.
    let crossing = t % 20.0;
    let person = Detection {
        track_id: TrackId(100 + (t / 20.0) as u16),
        class: ObjectClass::Pedestrian,
        offset: Vector2::new(-2.0, -12.0 + WALKING_SPEED * crossing),
        yaw: core::f64::consts::FRAC_PI_2,
        speed: WALKING_SPEED,
        acceleration: 0.0,
    };
    vec![pallet, person]
}
