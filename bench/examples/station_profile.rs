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

use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::{Arc, Mutex};
use std::time::{Duration, SystemTime};

use coop::codes::StationType;
use coop::ids::StationId;
use coop::keys::Scope;
use coop::message::Motion;
use coop::nalgebra::Point2;
use coop::position::Position;
use coop::station::Station;
use coop::transport::{
    Declaration, Delivery, Handler, PresenceHandler, Publisher, QosClass, Transport, TransportError,
};
use coop::units::{Acceleration, GenerationTime, Heading, Speed, YawRate};
use coop::{Cam, Message};

type Error = Box<dyn std::error::Error + Send + Sync>;

/// The one subscription of a [`Loopback`], shared with its publishers.
type Slot = Arc<Mutex<Option<Handler>>>;

/// A transport whose publishers call its (one) subscription at once, with the wall
/// clock's time as the Zenoh transport gives it.
#[derive(Default)]
struct Loopback {
    subscription: Slot,
}

struct LoopbackPublisher {
    key: String,
    encoding: String,
    subscription: Slot,
}

impl Publisher for LoopbackPublisher {
    fn put(&self, payload: &[u8]) -> Result<(), TransportError> {
        let handler = self
            .subscription
            .lock()
            .map_err(|_| TransportError::Closed)?
            .clone();
        if let Some(handler) = handler {
            let received_at = SystemTime::now()
                .duration_since(SystemTime::UNIX_EPOCH)
                .unwrap_or_default();
            handler(Delivery {
                key: &self.key,
                payload,
                encoding: &self.encoding,
                received_at,
            });
        }
        Ok(())
    }

    fn key(&self) -> &str {
        &self.key
    }
}

impl Transport for Loopback {
    fn declare_publisher(
        &self,
        key: &str,
        encoding: &str,
        _qos: QosClass,
    ) -> Result<Box<dyn Publisher>, TransportError> {
        Ok(Box::new(LoopbackPublisher {
            key: key.to_owned(),
            encoding: encoding.to_owned(),
            subscription: Arc::clone(&self.subscription),
        }))
    }

    fn subscribe(&self, _key_expr: &str, handler: Handler) -> Result<Declaration, TransportError> {
        *self
            .subscription
            .lock()
            .map_err(|_| TransportError::Closed)? = Some(handler);
        Ok(Declaration::new(()))
    }

    fn declare_presence(&self, _key: &str) -> Result<Declaration, TransportError> {
        Ok(Declaration::new(()))
    }

    fn watch_presence(
        &self,
        _key_expr: &str,
        _handler: PresenceHandler,
    ) -> Result<Declaration, TransportError> {
        Ok(Declaration::new(()))
    }

    fn has_subscribers(&self, _key: &str) -> Result<bool, TransportError> {
        Ok(true)
    }

    fn now(&self) -> Duration {
        Duration::ZERO
    }
}

/// The CAM of the throughput bench (22 bytes in UPER).
fn cam(station: u32, n: u16) -> Result<Message, Error> {
    Ok(Message::Cam(Cam {
        station_id: StationId(station),
        generation_time: GenerationTime(n),
        station_type: StationType::Iav,
        current_position: Position::from_metres(Point2::new(12.5, -3.25))?,
        motion: Some(Motion {
            heading: Heading::from_radians(1.2)?,
            speed: Speed::from_metres_per_second(1.5)?,
            yaw_rate: YawRate::from_radians_per_second(0.1)?,
            longitudinal_acceleration: Acceleration::from_metres_per_second_squared(0.2)?,
        }),
    }))
}

/// Two Zenoh peers over TCP loopback, multicast scouting off.
async fn zenoh_pair() -> Result<(zenoh::Session, zenoh::Session), Error> {
    let port = std::net::TcpListener::bind("127.0.0.1:0")?
        .local_addr()?
        .port();
    let peer = |key: &str| -> Result<zenoh::Config, Error> {
        let mut config = zenoh::Config::default();
        config.insert_json5("mode", "\"peer\"")?;
        config.insert_json5("scouting/multicast/enabled", "false")?;
        config.insert_json5(key, &format!("[\"tcp/127.0.0.1:{port}\"]"))?;
        Ok(config)
    };
    let a = zenoh::open(peer("listen/endpoints")?).await?;
    let b = zenoh::open(peer("connect/endpoints")?).await?;
    Ok((a, b))
}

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
    let (a, b) = zenoh_pair().await?;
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
    let payload = Uper.encode(&cam(100, 0)?);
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
            let loopback: Arc<dyn Transport> = Arc::new(Loopback::default());
            [Arc::clone(&loopback), loopback]
        }
        Some("zenoh") => {
            use coop::transport::zenoh::ZenohTransport;
            let (a, b) = zenoh_pair().await?;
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
    let messages = (0..1024)
        .map(|n| cam(sender.id().0, n))
        .collect::<Result<Vec<_>, _>>()?;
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
