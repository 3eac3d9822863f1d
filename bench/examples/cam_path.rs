//! One CAM path to profile: `N` CAMs from one station's `publish` to another's
//! `on::<Cam>` through two Zenoh sessions of this process (TCP loopback, as in
//! `coop-bench pubsub`), and nothing else, for callgrind or perf to count:
//!
//! ```sh
//! cargo build --release -p coop-bench --example cam_path
//! valgrind --tool=callgrind target/release/examples/cam_path [--site] [--subscriber] [N]
//! ```
//!
//! `--site` subscribes site-wide (a wildcard) instead of to the sender's key;
//! `--subscriber` installs coop's `tracing` subscriber first (`coop::logging`). N is
//! 50 000 unless given.

use std::sync::Arc;
use std::sync::atomic::{AtomicU64, Ordering};
use std::time::{Duration, Instant};

use coop::ids::StationId;
use coop::keys::Topic;
use coop::transport::zenoh::ZenohTransport;
use coop::{Cam, Scope, Station};

use coop_bench::fixtures::{Error, cam, session_pair};

const SENDER: StationId = StationId(7);

async fn station(session: &zenoh::Session, id: StationId) -> Result<Station, Error> {
    let transport = ZenohTransport::from_session(session.clone(), true);
    Ok(Station::builder("bench", id)
        .transport(Arc::new(transport))
        .announce(false)
        .build()
        .await?)
}

#[tokio::main(worker_threads = 2)]
async fn main() -> Result<(), Error> {
    let mut site_wide = false;
    let mut n = 50_000_u64;
    for arg in std::env::args().skip(1) {
        match arg.as_str() {
            "--site" => site_wide = true,
            "--subscriber" => coop::logging::try_init()?,
            count => {
                n = count
                    .parse()
                    .map_err(|_| format!("not a count: {count:?}"))?
            }
        }
    }
    let (a, b) = session_pair().await?;
    let (sender, receiver) = (station(&a, SENDER).await?, station(&b, StationId(2)).await?);
    let arrived = Arc::new(AtomicU64::new(0));
    let counter = Arc::clone(&arrived);
    let scope = match site_wide {
        true => Scope::Site,
        false => Scope::Station(SENDER),
    };
    let _listener = receiver.on::<Cam, _>(scope, move |cam| {
        std::hint::black_box(cam.message.generation_time);
        counter.fetch_add(1, Ordering::Relaxed);
    })?;
    let cams: Vec<_> = (0..1024).map(|t| cam(SENDER.0, t)).collect();
    let topic = Topic::of(&cams[0]);
    while !sender.has_subscribers(&topic)? {
        tokio::time::sleep(Duration::from_millis(5)).await;
    }
    let started = Instant::now();
    for i in 0..n {
        sender.publish(&cams[(i % 1024) as usize])?;
    }
    let deadline = Instant::now() + Duration::from_secs(60);
    while arrived.load(Ordering::Relaxed) < n {
        if Instant::now() > deadline {
            return Err(format!("{} of {n} CAMs arrived", arrived.load(Ordering::Relaxed)).into());
        }
        tokio::time::sleep(Duration::from_millis(1)).await;
    }
    let seconds = started.elapsed().as_secs_f64();
    println!(
        "{n} CAMs in {seconds:.3} s: {:.0} a second",
        n as f64 / seconds
    );
    Ok(())
}
