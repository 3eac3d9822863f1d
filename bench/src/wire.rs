//! Bytes on the wire per CAM: what one peer's TCP link to the other carried for each
//! message, counted by a relay that the link goes through. The encoded size is not the
//! cost on a LAN: Zenoh frames each sample, and a sample names its encoding unless it has
//! Zenoh's default one (docs/keys.md, "Encodings").
//!
//! The messages go one a millisecond, as sparse traffic does (a CAM at 10 Hz), so that
//! each sample travels in a batch of its own and its framing is not shared with others.

use std::io::{Read, Write};
use std::net::{TcpListener, TcpStream};
use std::sync::Arc;
use std::sync::atomic::{AtomicU64, Ordering};
use std::time::Duration;

use coop::Cam;
use coop::codec::{Codec, CodecId, Uper};
use coop::ids::StationId;
use coop::transport::zenoh::ZenohTransport;
use coop::{Scope, Station};
use std::fmt::Write as _;

use crate::fixtures::{Error, InTurn, cam, loopback_peer};
use crate::peers::{Arrivals, cams_subscribed, counting_subscriber, on_runtime, wait_matching};

/// CAMs per figure.
const MESSAGES: u64 = 1000;

/// Bytes per CAM on the wire, coop against raw Zenoh.
pub(crate) fn run() -> Result<String, Error> {
    on_runtime(wire())
}

/// A TCP relay to `127.0.0.1:to` for one connection, counting the bytes it forwards from
/// the connecting side.
struct Relay {
    port: u16,
    forwarded: Arc<AtomicU64>,
}

impl Relay {
    fn start(to: u16) -> Result<Self, Error> {
        let listener = TcpListener::bind("127.0.0.1:0")?;
        let port = listener.local_addr()?.port();
        let forwarded = Arc::new(AtomicU64::new(0));
        let counted = Arc::clone(&forwarded);
        std::thread::Builder::new()
            .name("bench-relay".to_owned())
            .spawn(move || {
                let Ok((from, _)) = listener.accept() else {
                    return;
                };
                let Ok(to) = TcpStream::connect(("127.0.0.1", to)) else {
                    return;
                };
                let _ = (from.set_nodelay(true), to.set_nodelay(true));
                let (Ok(from_back), Ok(to_back)) = (from.try_clone(), to.try_clone()) else {
                    return;
                };
                std::thread::spawn(move || copy(to_back, from_back, None));
                copy(from, to, Some(&counted));
            })?;
        Ok(Self { port, forwarded })
    }

    fn forwarded(&self) -> u64 {
        self.forwarded.load(Ordering::Acquire)
    }
}

/// Copies until either side closes, counting the bytes into `count`.
fn copy(mut from: TcpStream, mut to: TcpStream, count: Option<&AtomicU64>) {
    let mut buffer = [0_u8; 64 * 1024];
    while let Ok(read) = from.read(&mut buffer) {
        if read == 0 || to.write_all(&buffer[..read]).is_err() {
            break;
        }
        if let Some(count) = count {
            count.fetch_add(read as u64, Ordering::AcqRel);
        }
    }
    let _ = to.shutdown(std::net::Shutdown::Both);
}

/// Two peers of their own (no scouting, nobody else to meet), the connecting one through
/// the relay.
async fn relayed_pair() -> Result<(zenoh::Session, zenoh::Session, Relay), Error> {
    let port = TcpListener::bind("127.0.0.1:0")?.local_addr()?.port();
    let receiving = zenoh::open(loopback_peer("listen/endpoints", port)?).await?;
    let relay = Relay::start(port)?;
    let mut sending = loopback_peer("connect/endpoints", relay.port)?;
    sending.insert_json5("listen/endpoints", "[]")?;
    let sending = zenoh::open(sending).await?;
    Ok((sending, receiving, relay))
}

/// Bytes the relay forwarded while `send` put [`MESSAGES`] CAMs that `arrivals` counted,
/// per CAM.
async fn bytes_per_message(
    relay: &Relay,
    arrivals: &Arrivals,
    mut send: impl FnMut(u16) -> Result<(), Error>,
) -> Result<f64, Error> {
    // Whatever declarations were still on their way are through after a pause.
    tokio::time::sleep(Duration::from_millis(200)).await;
    let before = relay.forwarded();
    let mut tick = tokio::time::interval(Duration::from_millis(1));
    // A tick missed while the machine was busy is not made up by a burst, which Zenoh
    // would send in one batch.
    tick.set_missed_tick_behavior(tokio::time::MissedTickBehavior::Delay);
    for n in 0..MESSAGES {
        tick.tick().await;
        send(n as u16)?;
    }
    arrivals.wait("relayed").await?;
    Ok((relay.forwarded() - before) as f64 / MESSAGES as f64)
}

async fn wire() -> Result<String, Error> {
    let (sending, receiving, relay) = relayed_pair().await?;
    let cam_size = Uper.encode(&cam(1, 0)).len();

    // Raw Zenoh: coop's bytes, without and with the name of their encoding.
    let mut raw = Vec::new();
    for (name, encoding) in [(1, None), (2, Some(CodecId::Uper.content_type()))] {
        let key = format!("bench/wire/raw/{name}");
        let (_subscriber, arrivals) =
            counting_subscriber(&receiving, key.clone(), MESSAGES).await?;
        let publisher = sending.declare_publisher(key);
        let publisher = match encoding {
            Some(encoding) => publisher.encoding(zenoh::bytes::Encoding::from(encoding)),
            None => publisher,
        }
        .await?;
        wait_matching(&publisher).await?;
        let payloads = InTurn::cams(StationId(1)).map(|cam| Uper.encode(cam));
        let bytes = bytes_per_message(&relay, &arrivals, |n| {
            use zenoh::Wait;
            publisher.put(payloads.nth(n).clone()).wait()
        });
        raw.push(bytes.await?);
    }

    // coop: a station on each session, dropping when congested as stations do by default
    // (blocking would add a QoS extension to each sample; the raw puts have none).
    let station = |session: &zenoh::Session, id: u32| {
        let transport = ZenohTransport::from_session(session.clone(), false);
        Station::builder("bench", StationId(id))
            .transport(Arc::new(transport))
            .announce(false)
            .build()
    };
    let (sender, receiver) = (station(&sending, 10).await?, station(&receiving, 20).await?);
    let arrivals = Arrivals::new(MESSAGES);
    let counter = Arc::clone(&arrivals);
    let _listener = receiver.on::<Cam, _>(Scope::Station(sender.id()), move |_| {
        counter.arrived();
    })?;
    cams_subscribed(&sender).await?;
    let cams = InTurn::cams(sender.id());
    let typed = bytes_per_message(&relay, &arrivals, |n| {
        sender.publish(cams.nth(n))?;
        Ok(())
    })
    .await?;

    let mut out = String::new();
    let _ = writeln!(
        out,
        "Bytes on the wire per CAM ({cam_size} B UPER): what a peer's TCP link carried to the other, \
         counted by a relay on it; {MESSAGES} messages, one a millisecond:"
    );
    let (reference, named) = (raw[0], raw[1]);
    for (name, bytes) in [
        ("raw zenoh put of the same bytes", reference),
        ("coop publish (Zenoh's default encoding)", typed),
        ("raw put naming the encoding in full", named),
    ] {
        let _ = writeln!(
            out,
            "  {name:<42} {bytes:>6.1}   ratio {:.2}×",
            bytes / reference
        );
    }
    Ok(out)
}
