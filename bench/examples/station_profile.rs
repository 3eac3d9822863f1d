//! One station publishes CAMs to another's `on::<Cam>` callback through a loopback
//! transport, which hands each sample straight to the subscription on the publishing
//! thread: what coop itself does per message (encode, publish, key, decode, checks, the
//! receive time), with no network and no runtime. A steady load for an instruction-counting
//! profiler, whose counts repeat from run to run where times on this machine do not:
//!
//! ```sh
//! cargo build --release -p coop-bench --example station_profile
//! valgrind --tool=callgrind target/release/examples/station_profile 0
//! valgrind --tool=callgrind target/release/examples/station_profile 100000
//! ```
//!
//! The difference of the two totals, over 100 000, is coop's instructions per CAM.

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
    fn put(&self, payload: Vec<u8>) -> Result<(), TransportError> {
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
                payload: &payload,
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

#[tokio::main(flavor = "current_thread")]
async fn main() -> Result<(), Error> {
    let n: u64 = match std::env::args().nth(1) {
        Some(count) => count.parse()?,
        None => 100_000,
    };
    let transport: Arc<dyn Transport> = Arc::new(Loopback::default());
    let station = |id| {
        Station::builder("bench", StationId(id))
            .transport(Arc::clone(&transport))
            .announce(false)
            .build()
    };
    let (sender, receiver) = (station(100).await?, station(2).await?);
    let received = Arc::new(AtomicU64::new(0));
    let counter = Arc::clone(&received);
    let _listener = receiver.on::<Cam, _>(Scope::Station(sender.id()), move |cam| {
        std::hint::black_box(cam.message.generation_time);
        counter.fetch_add(1, Ordering::Relaxed);
    })?;
    let messages = (0..1024)
        .map(|n| cam(sender.id().0, n))
        .collect::<Result<Vec<_>, _>>()?;
    for i in 0..n {
        sender.publish(&messages[(i % 1024) as usize])?;
    }
    let got = received.load(Ordering::Relaxed);
    if got != n {
        return Err(format!("{got} of {n} CAMs arrived").into());
    }
    println!("{n} CAMs published and received");
    Ok(())
}
