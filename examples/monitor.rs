//! A monitor: every message of a site, decoded, and the stations coming and going, through
//! the SDK (what `coop spy` does with raw samples).
//!
//! `cargo run --example monitor -- [SITE] [SECONDS] [ENDPOINT...]`
//! e.g. `cargo run --example monitor -- bahnes 30 tcp/192.168.1.10:7447`; without endpoints
//! it finds peers by multicast on the LAN.

use std::collections::BTreeMap;
use std::time::Duration;

use coop::prelude::*;

type Error = Box<dyn std::error::Error + Send + Sync>;

#[tokio::main]
async fn main() -> Result<(), Error> {
    // Before any session: without a subscriber Zenoh's spans cost (coop::logging).
    coop::logging::try_init()?;
    let mut args = std::env::args().skip(1);
    let site = args.next().unwrap_or_else(|| "default".to_owned());
    let seconds: f64 = args.next().map_or(Ok(10.0), |s| s.parse())?;
    let connect: Vec<String> = args.collect();
    let config = if connect.is_empty() {
        ZenohConfig::default()
    } else {
        ZenohConfig::local_peer(&[], &connect)
    };
    // Station 0 listens only: it announces nothing and publishes nothing.
    let monitor = Station::builder(&site, StationId(0))
        .announce(false)
        .zenoh(config)
        .build()
        .await?;
    let mut messages = monitor.subscribe_all(Selection::ALL)?;
    let mut presence = monitor.watch_presence()?;
    let mut counts: BTreeMap<(StationId, MessageKind), u64> = BTreeMap::new();
    let deadline = tokio::time::sleep(Duration::from_secs_f64(seconds));
    tokio::pin!(deadline);
    loop {
        tokio::select! {
            Some(received) = messages.recv() => {
                *counts.entry((received.sender, received.message.kind())).or_default() += 1;
                println!("{:?} {} from station {}", received.topic, received.message.kind(), received.sender);
            }
            Some(change) = presence.recv() => {
                let state = if change.alive { "here" } else { "gone" };
                println!("{} station {} is {state}", change.station_type, change.station);
            }
            () = &mut deadline => break,
        }
    }
    println!("\nstation  kind     messages");
    for ((station, kind), count) in &counts {
        println!("{station:>7}  {kind:<8} {count:>8}");
    }
    let stats = monitor.stats();
    println!("refused: {} (see RUST_LOG=warn for why)", stats.rejected());
    Ok(())
}
