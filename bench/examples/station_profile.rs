//! One station publishes CAMs to another's `on::<Cam>` callback: a steady load for an
//! instruction-counting profiler, whose counts repeat from run to run where times on this
//! machine do not. Three ways:
//!
//! - `loopback` (the default): through a transport that hands each sample straight to the
//!   subscription on the publishing thread: what coop itself does per message (encode,
//!   publish, key, decode, checks, the receive time), with no network and no runtime;
//! - `zenoh`: between two Zenoh peers over TCP loopback, as `coop-bench pubsub` runs it;
//! - `raw`: the same bytes put and counted by raw Zenoh, the reference of `zenoh`.
//!
//! ```sh
//! cargo build --release -p coop-bench --example station_profile
//! valgrind --tool=callgrind target/release/examples/station_profile 0
//! valgrind --tool=callgrind target/release/examples/station_profile 100000
//! valgrind --tool=callgrind --separate-threads=yes target/release/examples/station_profile 50000 zenoh
//! valgrind --tool=callgrind --separate-threads=yes target/release/examples/station_profile 50000 raw
//! ```
//!
//! For `loopback`, the difference of the two totals, over 100 000, is coop's instructions
//! per CAM. For `zenoh` against `raw`, compare the threads: the main thread publishes,
//! Zenoh's `rx-*` thread receives and runs the callbacks (`callgrind_annotate` on each
//! thread's file; the inclusive count of the subscriber's callback, over 50 000, is what
//! it does per CAM).

use std::sync::Arc;
use std::sync::atomic::{AtomicU64, Ordering};
use std::time::Duration;

use coop::Cam;
use coop::ids::StationId;
use coop::transport::Transport;
use coop::{Scope, Station};
use coop_bench::fixtures::{Error, cam, session_pair};

/// Waits until `arrived` reaches `n`, or 60 s have gone.
async fn all_arrived(arrived: &AtomicU64, n: u64) -> Result<(), Error> {
    let deadline = std::time::Instant::now() + Duration::from_secs(60);
    while arrived.load(Ordering::Relaxed) < n {
        if std::time::Instant::now() > deadline {
            let got = arrived.load(Ordering::Relaxed);
            return Err(format!("{got} of {n} CAMs arrived").into());
        }
        tokio::time::sleep(Duration::from_millis(1)).await;
    }
    Ok(())
}

/// `n` CAMs of raw Zenoh: a put of coop's bytes to a callback that counts them.
async fn raw(n: u64) -> Result<(), Error> {
    use coop::codec::{Codec, Uper};
    use zenoh::Wait;
    let (a, b) = session_pair().await?;
    let received = Arc::new(AtomicU64::new(0));
    let counter = Arc::clone(&received);
    let key = "bench/raw/cam";
    let _subscriber = b
        .declare_subscriber(key)
        .callback(move |sample| {
            std::hint::black_box(sample.payload().to_bytes().len());
            counter.fetch_add(1, Ordering::Relaxed);
        })
        .await?;
    let publisher = a
        .declare_publisher(key)
        .congestion_control(zenoh::qos::CongestionControl::Block)
        .await?;
    while !publisher.matching_status().await?.matching() {
        tokio::time::sleep(Duration::from_millis(5)).await;
    }
    let payload = Uper.encode(&cam(100, 0));
    for _ in 0..n {
        publisher.put(payload.clone()).wait()?;
    }
    all_arrived(&received, n).await
}

#[tokio::main(flavor = "multi_thread", worker_threads = 2)]
async fn main() -> Result<(), Error> {
    let n: u64 = match std::env::args().nth(1) {
        Some(count) => count.parse()?,
        None => 100_000,
    };
    let transports: [Arc<dyn Transport>; 2] = match std::env::args().nth(2).as_deref() {
        None | Some("loopback") => {
            let loopback: Arc<dyn Transport> = Arc::new(coop::transport::testing::Loopback::new());
            [Arc::clone(&loopback), loopback]
        }
        Some("zenoh") => {
            use coop::transport::zenoh::ZenohTransport;
            let (a, b) = session_pair().await?;
            [
                Arc::new(ZenohTransport::from_session(a, true)),
                Arc::new(ZenohTransport::from_session(b, true)),
            ]
        }
        Some("raw") => {
            raw(n).await?;
            println!("{n} CAMs put and counted by raw Zenoh");
            return Ok(());
        }
        Some(other) => return Err(format!("{other}: loopback, zenoh or raw").into()),
    };
    let [to_sender, to_receiver] = transports;
    let station = |id, transport| {
        Station::builder("bench", StationId(id))
            .transport(transport)
            .announce(false)
            .build()
    };
    let sender = station(100, to_sender).await?;
    let receiver = station(2, to_receiver).await?;
    let received = Arc::new(AtomicU64::new(0));
    let counter = Arc::clone(&received);
    let _listener = receiver.on::<Cam, _>(Scope::Station(sender.id()), move |cam| {
        std::hint::black_box(cam.message.generation_time);
        counter.fetch_add(1, Ordering::Relaxed);
    })?;
    let messages: Vec<_> = (0..1024).map(|n| cam(sender.id().0, n)).collect();
    let topic = coop::keys::Topic::of(&messages[0]);
    while !sender.has_subscribers(&topic)? {
        tokio::time::sleep(Duration::from_millis(5)).await;
    }
    for i in 0..n {
        sender.publish(&messages[(i % 1024) as usize])?;
    }
    all_arrived(&received, n).await?;
    println!("{n} CAMs published and received");
    Ok(())
}
