//! Typed coop traffic against raw Zenoh on the same two sessions (peers over TCP loopback,
//! multicast off), printing each figure next to its reference and the ratio:
//! - CAM throughput: `Station::publish` → `Station::on::<Cam>` callback (decoded, checked)
//!   against `Publisher::put` → callback subscriber of bytes of the same size, both with
//!   `CongestionControl::Block` so that nothing is dropped and every message counts, the
//!   two in short chunks by turns (crate::chunks);
//! - each half of that path alone, raw Zenoh on the other side: `publish` → a raw callback,
//!   and a raw `put` of coop's bytes → `on::<Cam>`, which shows where coop's cost lies;
//! - the CPU time per message of each kind of thread, coop against raw Zenoh (both
//!   sessions run in this process), and what coop adds on the receiving and on the sending
//!   thread, each part timed alone;
//! - the CAM throughput through a queued subscription (`Station::subscribe` read by a
//!   tokio task);
//! - `on::<Cam>` as a site-wide subscriber, whose key expression has a wildcard, against a
//!   raw subscriber with a wildcard (Zenoh matches such samples anew each time, unless the
//!   receiving session declared their key, which coop's transport does) and against the
//!   raw exact key;
//! - MCM → ACK_MCM round trip, back to back and at 10 Hz, against a raw ping/pong with the
//!   same sizes and the same priority and express flag (on exact keys, on coop's wildcards,
//!   and on those wildcards with the keys declared as coop's transport declares them), one
//!   exchange of each in turn, and the CPU time of all threads per exchange;
//! - what mutual TLS costs a link: raw throughput and round trips over QUIC with mutual TLS
//!   (one stream, as coop configures it) against the same over plain TCP.
//!
//! Three sections of `coop-bench`: `pubsub` (the first five), `signed` and `links` (the
//! last).

use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::{Arc, mpsc};
use std::time::{Duration, Instant};

use coop::codec::{Codec, Uper};
use coop::codes::{Direction, ManeuverPhase, StationType};
use coop::ids::{EntryArm, IntersectionId, RequestId, StationId, TaskPriority, Urgency};
use coop::keys::Scope;
use coop::message::{Destinater, ManeuverContainer};
use coop::nalgebra::Point2;
use coop::position::Position;
use coop::security::{Freshness, Member, Roster, SigningKey};
use coop::station::{Security, Station};
use coop::transport::QosClass;
use coop::transport::zenoh::{ZenohTransport, priority};
use coop::units::{Eta, GenerationTime};
use coop::{AckMcm, Cam, Mcm, Message};

use std::fmt::Write as _;

use zenoh::Wait;

use crate::cpu::{Machine, Shares, Snapshot, Usage};
use crate::fixtures::{Error, cam, session_pair};
use crate::timing::median;
use zenoh::qos::CongestionControl;

/// Things a loop sends in turn, made before its clock starts: a station's CAMs, each with
/// its own generation time, as a robot's loop publishes different messages.
pub(crate) struct InTurn<T>(Vec<T>);

impl InTurn<Message> {
    /// 1024 CAMs of `station`.
    pub(crate) fn cams(station: StationId) -> Self {
        Self((0..1024).map(|n| cam(station.0, n)).collect())
    }
}

impl<T> InTurn<T> {
    /// The `i`-th thing sent, from the start again after the last.
    pub(crate) fn nth(&self, i: impl Into<u64>) -> &T {
        &self.0[(i.into() % self.0.len() as u64) as usize]
    }

    /// The same in turn, each made into something else (its bytes, say).
    pub(crate) fn map<U>(&self, f: impl FnMut(&T) -> U) -> InTurn<U> {
        InTurn(self.0.iter().map(f).collect())
    }
}

fn maneuver(intersection: u16) -> ManeuverContainer {
    ManeuverContainer {
        id_intersection: IntersectionId(intersection),
        direction: Direction::Left,
        entry_arm: EntryArm(2),
    }
}

fn mcm(request: u16, intersection: u16) -> Message {
    Message::Mcm(Mcm {
        station_id: StationId(1),
        generation_time: GenerationTime(request),
        station_type: StationType::Iav,
        current_position: Position::from_metres(Point2::new(4.0, 2.0)).expect("position"),
        maneuver: maneuver(intersection),
        request_id: RequestId(request),
        phase: ManeuverPhase::Request,
        eta: Eta::from_seconds(1.5).expect("eta"),
        task_priority: TaskPriority(5),
        urgency: Urgency(1),
    })
}

fn ack(request: RequestId, intersection: u16) -> Message {
    Message::AckMcm(AckMcm {
        station_id: StationId(2),
        generation_time: GenerationTime(request.0),
        station_type: StationType::Beacon,
        current_position: Position::from_metres(Point2::new(5.0, 5.0)).expect("position"),
        destinater: Destinater {
            station_type: StationType::Iav,
            station_id: StationId(1),
        },
        maneuver: maneuver(intersection),
        ack_mcm_response: true,
        request_id: request,
        reason: None,
    })
}

/// Two peers joined over QUIC on loopback with mutual TLS, each with a certificate of a CA
/// made up for the run (written to `dir`), configured as coop configures a secure station.
async fn mutual_tls_session_pair(
    dir: &std::path::Path,
) -> Result<(zenoh::Session, zenoh::Session), Error> {
    use coop::security::certificates::{self, Subject, Validity};
    use coop::transport::zenoh::{Tls, ZenohConfig};
    std::fs::create_dir_all(dir)?;
    let validity = Validity::days_from(std::time::SystemTime::now(), 1);
    let ca = certificates::new_site_ca("bench", validity)?;
    std::fs::write(dir.join("ca.crt"), &ca.certificate_pem)?;
    let port = std::net::UdpSocket::bind("127.0.0.1:0")?
        .local_addr()?
        .port();
    let endpoint = [format!("quic/127.0.0.1:{port}")];
    let mut sessions = Vec::new();
    for (id, listen, connect) in [(1, &endpoint[..], &[][..]), (2, &[][..], &endpoint[..])] {
        let issued = certificates::issue(
            &ca.certificate_pem,
            &ca.key_pem,
            &Subject::Station(StationId(id)),
            validity,
        )?;
        let tls = Tls {
            certificate: dir.join(format!("{id}.crt")),
            private_key: dir.join(format!("{id}.key")),
            ca: dir.join("ca.crt"),
        };
        std::fs::write(&tls.certificate, issued.certificate_pem)?;
        std::fs::write(&tls.private_key, issued.key_pem)?;
        let config = ZenohConfig {
            tls: Some(tls),
            ..ZenohConfig::local_peer(listen, connect)
        };
        sessions.push(zenoh::open(config.to_zenoh()?).await?);
    }
    let b = sessions.pop().ok_or("two sessions")?;
    let a = sessions.pop().ok_or("two sessions")?;
    Ok((a, b))
}

/// A raw publisher of `key` on `session`, naming `encoding` if one is given, that blocks
/// when Zenoh's queue is full (so that every message counts), once a subscriber matched.
pub(crate) async fn blocking_publisher(
    session: &zenoh::Session,
    key: String,
    encoding: Option<&str>,
) -> Result<zenoh::pubsub::Publisher<'static>, Error> {
    let publisher = session
        .declare_publisher(key)
        .congestion_control(CongestionControl::Block);
    let publisher = match encoding {
        Some(encoding) => publisher.encoding(zenoh::bytes::Encoding::from(encoding)),
        None => publisher,
    }
    .await?;
    wait_matching(&publisher).await?;
    Ok(publisher)
}

pub(crate) async fn wait_matching(publisher: &zenoh::pubsub::Publisher<'_>) -> Result<(), Error> {
    let deadline = Instant::now() + Duration::from_secs(10);
    while !publisher.matching_status().await?.matching() {
        if Instant::now() > deadline {
            return Err("no subscriber matched within 10 s".into());
        }
        tokio::time::sleep(Duration::from_millis(5)).await;
    }
    Ok(())
}

/// Messages counted as they arrive, with a wake-up for whoever waits for the last: a
/// waiter that polled would take the receiving threads' processor time (two cores here)
/// while they drain what the sender queued. On cache lines of its own, since the receiving
/// thread bumps the count on every message: an allocation next to it that the sending
/// thread writes as often would share them.
#[repr(align(128))]
pub(crate) struct Arrivals {
    count: AtomicU64,
    /// The count to wake the waiter at; moved on by [`Arrivals::expect`] between chunks.
    target: AtomicU64,
    all_in: tokio::sync::Notify,
}

impl Arrivals {
    pub(crate) fn new(target: u64) -> Arc<Self> {
        Arc::new(Self {
            count: AtomicU64::new(0),
            target: AtomicU64::new(target),
            all_in: tokio::sync::Notify::new(),
        })
    }

    pub(crate) fn arrived(&self) {
        if self.count.fetch_add(1, Ordering::AcqRel) + 1 == self.target.load(Ordering::Relaxed) {
            self.all_in.notify_one();
        }
    }

    /// Wakes the waiter at `more` arrivals after those so far, once all that was expected
    /// before has arrived.
    pub(crate) fn expect(&self, more: u64) {
        let so_far = self.count.load(Ordering::Acquire);
        self.target.store(so_far + more, Ordering::Relaxed);
    }

    pub(crate) async fn wait(&self, what: &str) -> Result<(), Error> {
        let all_in = self.all_in.notified();
        if tokio::time::timeout(Duration::from_secs(60), all_in)
            .await
            .is_err()
        {
            let got = self.count.load(Ordering::Acquire);
            let target = self.target.load(Ordering::Relaxed);
            return Err(format!("{what}: {got} of {target} arrived").into());
        }
        Ok(())
    }
}

/// A raw subscriber on `session` that counts `n` samples, touching their bytes as a
/// decoder would have to.
pub(crate) async fn counting_subscriber(
    session: &zenoh::Session,
    key_expr: String,
    n: u64,
) -> Result<(zenoh::pubsub::Subscriber<()>, Arc<Arrivals>), Error> {
    let count = Arrivals::new(n);
    let counter = Arc::clone(&count);
    let subscriber = session
        .declare_subscriber(key_expr)
        .callback(move |sample| {
            std::hint::black_box(sample.payload().to_bytes().len());
            counter.arrived();
        })
        .await?;
    Ok((subscriber, count))
}

/// How a raw subscriber subscribes.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) enum Subscribed {
    /// To the exact key.
    Exact,
    /// With a wildcard.
    Wildcard,
    /// With a wildcard, on a session that declared the key (what coop's transport does).
    WildcardKeyDeclared,
}

/// A throughput.
pub(crate) struct Measured {
    /// Messages per second.
    pub(crate) rate: f64,
}

impl Measured {
    fn of(n: u64, started: Instant) -> Self {
        Self {
            rate: n as f64 / started.elapsed().as_secs_f64(),
        }
    }
}

/// How raw Zenoh's loop hands each payload to `put`.
#[derive(Debug, Clone, Copy)]
pub(crate) enum RawPut<'a> {
    /// A copy of a `Vec`, as an application's serializer hands over its bytes: the buffer
    /// and Zenoh's reference count, two allocations a put.
    Vec,
    /// The same, on a publisher that names this encoding.
    Named(&'a str),
    /// An array of the typical CAM's length, which Zenoh keeps in its count's allocation:
    /// one allocation a put, the fewest for a new buffer each put (coop's transport puts
    /// into a buffer Zenoh hands back: none).
    Array,
}

impl RawPut<'_> {
    fn label(self) -> &'static str {
        match self {
            Self::Vec => "vec",
            Self::Named(_) => "named",
            Self::Array => "array",
        }
    }
}

/// Raw Zenoh: messages per second from put to a counting callback.
pub(crate) async fn raw_throughput(
    a: &zenoh::Session,
    b: &zenoh::Session,
    size: usize,
    n: u64,
    round: usize,
    put: RawPut<'_>,
    subscribed: Subscribed,
) -> Result<Measured, Error> {
    // A key of its own per round: a publisher could otherwise match the subscriber of the
    // round before, whose undeclaration is still on its way, and start too early.
    let prefix = format!("bench/raw/{round}/{}/{subscribed:?}", put.label());
    let key = format!("{prefix}/cam");
    let key_expr = match subscribed {
        Subscribed::Exact => key.clone(),
        Subscribed::Wildcard | Subscribed::WildcardKeyDeclared => format!("{prefix}/*"),
    };
    let _declared = match subscribed {
        Subscribed::WildcardKeyDeclared => Some(b.declare_keyexpr(key.clone()).await?),
        Subscribed::Exact | Subscribed::Wildcard => None,
    };
    let (_subscriber, count) = counting_subscriber(b, key_expr, n).await?;
    let encoding = match put {
        RawPut::Named(encoding) => Some(encoding),
        RawPut::Vec | RawPut::Array => None,
    };
    let publisher = blocking_publisher(a, key, encoding).await?;
    let payload = vec![0x5a_u8; size];
    let array = match put {
        RawPut::Array => Some(
            <[u8; Uper::TYPICAL_CAM_LEN]>::try_from(payload.as_slice()).map_err(|_| {
                format!(
                    "an array put holds the typical CAM's {} bytes, not {size}",
                    Uper::TYPICAL_CAM_LEN
                )
            })?,
        ),
        RawPut::Vec | RawPut::Named(_) => None,
    };
    let started = Instant::now();
    match array {
        Some(array) => {
            for _ in 0..n {
                publisher.put(array).wait()?;
            }
        }
        None => {
            for _ in 0..n {
                publisher.put(payload.clone()).wait()?;
            }
        }
    }
    count.wait("raw").await?;
    Ok(Measured::of(n, started))
}

/// A station on an existing session; its queues hold a whole run, so that the queued
/// reader measures speed, not the queue's size.
pub(crate) async fn station(
    session: &zenoh::Session,
    id: u32,
    queue: usize,
    block: bool,
) -> Result<Station, Error> {
    secure_station(session, id, queue, block, None).await
}

/// [`station`], signing and verifying with `security`.
async fn secure_station(
    session: &zenoh::Session,
    id: u32,
    queue: usize,
    block: bool,
    security: Option<Security>,
) -> Result<Station, Error> {
    let transport = ZenohTransport::from_session(session.clone(), block);
    Ok(Station::builder("bench", StationId(id))
        .transport(Arc::new(transport))
        .announce(false)
        .queue_capacity(queue)
        .security(security)
        .build()
        .await?)
}

/// The signing key of station `id` in the signed runs.
fn signing_key(id: u32) -> SigningKey {
    let mut seed = [0x42; 32];
    seed[..4].copy_from_slice(&id.to_be_bytes());
    SigningKey::from_bytes(&seed)
}

/// Security for station `id` (a listener without a key when `signs` is false), on a
/// roster of the signed runs' senders, `ids`.
fn bench_security(id: u32, signs: bool, ids: std::ops::Range<u32>) -> Security {
    let members = ids
        .map(|id| {
            let member = Member {
                station_type: StationType::Iav,
                key: signing_key(id).verifying_key(),
            };
            (StationId(id), member)
        })
        .collect();
    Security {
        signing_key: signs.then(|| signing_key(id)),
        roster: Roster::new("bench", members).into(),
        freshness: Freshness::DEFAULT,
    }
}

/// Typed coop: CAMs per second from `publish` to a callback that gets them decoded.
pub(crate) async fn typed_throughput(
    sender: &Station,
    receiver: &Station,
    n: u64,
    queued: bool,
    scope: Scope,
) -> Result<Measured, Error> {
    let count = Arrivals::new(n);
    let counter = Arc::clone(&count);
    let (listener, reader) = if queued {
        let mut subscription = receiver.subscribe::<Cam>(scope)?;
        let reader = tokio::spawn(async move {
            while let Some(cam) = subscription.recv().await {
                std::hint::black_box(cam.message.generation_time);
                counter.arrived();
            }
        });
        (None, Some(reader))
    } else {
        let listener = receiver.on::<Cam, _>(scope, move |cam| {
            std::hint::black_box(cam.message.generation_time);
            counter.arrived();
        })?;
        (Some(listener), None)
    };
    let started = publish_cams(sender, n).await?;
    count
        .wait(if queued { "queued" } else { "callback" })
        .await
        .map_err(|error| format!("{error}; the receiver: {:?}", receiver.stats()))?;
    let measured = Measured::of(n, started);
    drop(listener);
    if let Some(reader) = reader {
        reader.abort();
        let _ = reader.await; // cancelled: its subscription is dropped
    }
    if receiver.stats().overflowed > 0 {
        return Err("the queued reader fell behind and lost messages".into());
    }
    // A sender of the next run would otherwise find this subscription (a site-wide one
    // covers it too) still matched while its undeclaration is on its way, and start before
    // its own subscriber is known: its first CAM would be lost.
    cams_matched(sender, false).await?;
    Ok(measured)
}

/// Waits until someone subscribes to `sender`'s CAMs (10 s at most).
pub(crate) async fn cams_subscribed(sender: &Station) -> Result<(), Error> {
    cams_matched(sender, true).await
}

/// Waits until `sender` sees a subscriber to its CAMs, or sees none (10 s at most).
async fn cams_matched(sender: &Station, matched: bool) -> Result<(), Error> {
    let topic = coop::keys::Topic::of(&cam(sender.id().0, 0));
    let deadline = Instant::now() + Duration::from_secs(10);
    while sender.has_subscribers(&topic)? != matched {
        if Instant::now() > deadline {
            let what = if matched {
                "no subscriber"
            } else {
                "a subscriber still"
            };
            return Err(format!("{what} to the CAMs of {} matched", sender.id()).into());
        }
        tokio::time::sleep(Duration::from_millis(5)).await;
    }
    Ok(())
}

/// Publishes `n` CAMs of `sender` back to back, once they have a subscriber; returns when
/// the first went.
async fn publish_cams(sender: &Station, n: u64) -> Result<Instant, Error> {
    cams_subscribed(sender).await?;
    let cams = InTurn::cams(sender.id());
    let started = Instant::now();
    for i in 0..n {
        sender.publish(cams.nth(i))?;
    }
    Ok(started)
}

/// The sending half alone: CAMs per second from `Station::publish` to a raw callback
/// subscriber of the station's key, which only counts the bytes.
async fn publish_to_raw(sender: &Station, b: &zenoh::Session, n: u64) -> Result<f64, Error> {
    let key = coop::keys::Topic::of(&cam(sender.id().0, 0)).key(sender.site());
    let (_subscriber, count) = counting_subscriber(b, key, n).await?;
    let started = publish_cams(sender, n).await?;
    count.wait("coop publish → raw").await?;
    Ok(n as f64 / started.elapsed().as_secs_f64())
}

/// The receiving half alone: CAMs of station `id` per second from a raw `put` of coop's
/// UPER bytes on the station's key to `on::<Cam>`, decoded and checked.
async fn raw_to_callback(
    a: &zenoh::Session,
    receiver: &Station,
    id: u32,
    n: u64,
) -> Result<f64, Error> {
    let count = Arrivals::new(n);
    let counter = Arc::clone(&count);
    let _listener = receiver.on::<Cam, _>(Scope::Station(StationId(id)), move |cam| {
        std::hint::black_box(cam.message.generation_time);
        counter.arrived();
    })?;
    let key = coop::keys::Topic::of(&cam(id, 0)).key(receiver.site());
    let publisher = blocking_publisher(a, key, None).await?;
    let payloads = InTurn::cams(StationId(id)).map(|cam| Uper.encode(cam));
    let started = Instant::now();
    for i in 0..n {
        publisher.put(payloads.nth(i).clone()).wait()?;
    }
    count
        .wait("raw → on::<Cam>")
        .await
        .map_err(|error| format!("{error}; the receiver: {:?}", receiver.stats()))?;
    Ok(n as f64 / started.elapsed().as_secs_f64())
}

/// Round-trip times in microseconds, sorted.
struct Rtts(Vec<f64>);

impl Rtts {
    fn quantile(&self, q: f64) -> f64 {
        let index = ((self.0.len() - 1) as f64 * q).round() as usize;
        self.0[index]
    }
}

async fn pace(interval: Option<Duration>, started: Instant) {
    if let Some(interval) = interval {
        let next = started + interval;
        tokio::time::sleep_until(next.into()).await;
    }
}

/// One way of making an MCM → ACK_MCM exchange, declared and warmed up.
enum Exchange {
    /// Raw Zenoh ping/pong with the bytes and QoS of an MCM and its ACK.
    Raw {
        pinger: zenoh::pubsub::Publisher<'static>,
        ping: Vec<u8>,
        pongs: mpsc::Receiver<()>,
        _subscribers: [zenoh::pubsub::Subscriber<()>; 2],
        _declared: Vec<zenoh::key_expr::KeyExpr<'static>>,
    },
    /// coop: the robot publishes an MCM, the beacon's callback answers with an ACK_MCM,
    /// the robot's callback gets it, both decoded and checked.
    Typed {
        robot: Station,
        requests: Vec<Message>,
        next: usize,
        answers: mpsc::Receiver<RequestId>,
        _listeners: [coop::station::Listener; 2],
    },
}

/// Exchanges made before any is measured: the first puts resolve routes.
const WARM_UP: usize = 50;

impl Exchange {
    /// A raw ping/pong from `a` to `b` and back; subscribed with a wildcard, each side
    /// puts a `*` where the key has a station, as coop's beacon and robot do
    /// (`intersection/{i}/mcm/*`, `intersection/*/ack/{to}/*`), and with
    /// [`Subscribed::WildcardKeyDeclared`] each receiving session declares the key it
    /// receives, as coop's transport does. `round` keeps its keys apart from those of
    /// earlier ones.
    async fn raw(
        a: &zenoh::Session,
        b: &zenoh::Session,
        sizes: (usize, usize),
        round: usize,
        subscribed: Subscribed,
    ) -> Result<Self, Error> {
        let qos = QosClass::Negotiation;
        let (ping, pong) = (
            format!("bench/raw/{subscribed:?}/ping/{round}/1"),
            format!("bench/raw/{subscribed:?}/pong/{round}/2"),
        );
        let subscribed_to = |key: &str| match subscribed {
            Subscribed::Wildcard | Subscribed::WildcardKeyDeclared => {
                format!("{}/*", &key[..key.len() - 2])
            }
            Subscribed::Exact => key.to_owned(),
        };
        let declared = match subscribed {
            Subscribed::WildcardKeyDeclared => vec![
                b.declare_keyexpr(ping.clone()).await?,
                a.declare_keyexpr(pong.clone()).await?,
            ],
            Subscribed::Exact | Subscribed::Wildcard => Vec::new(),
        };
        let ponger = b
            .declare_publisher(pong.clone())
            .priority(priority(qos))
            .express(true)
            .await?;
        let pong_payload = vec![0xa5_u8; sizes.1];
        let echo = b
            .declare_subscriber(subscribed_to(&ping))
            .callback(move |sample| {
                std::hint::black_box(sample.payload().to_bytes().len());
                let _ = ponger.put(pong_payload.clone()).wait();
            })
            .await?;
        let (sender, pongs) = mpsc::sync_channel(1);
        let pong_subscriber = a
            .declare_subscriber(subscribed_to(&pong))
            .callback(move |sample| {
                std::hint::black_box(sample.payload().to_bytes().len());
                let _ = sender.try_send(());
            })
            .await?;
        let pinger = a
            .declare_publisher(ping)
            .priority(priority(qos))
            .express(true)
            .await?;
        wait_matching(&pinger).await?;
        let mut exchange = Self::Raw {
            pinger,
            ping: vec![0x3c_u8; sizes.0],
            pongs,
            _subscribers: [echo, pong_subscriber],
            _declared: declared,
        };
        exchange.warm_up().await?;
        Ok(exchange)
    }

    /// coop between `robot` and `beacon`, on an intersection of its own.
    async fn typed(robot: &Station, beacon: &Station, intersection: u16) -> Result<Self, Error> {
        let answering = beacon.clone();
        let scope = Scope::Intersection(IntersectionId(intersection));
        let beacon_listener = beacon.on::<Mcm, _>(scope, move |mcm| {
            let _ = answering.publish(&ack(mcm.message.request_id, intersection));
        })?;
        let (sender, answers) = mpsc::sync_channel(1);
        let robot_listener = robot.on::<AckMcm, _>(Scope::AddressedTo(robot.id()), move |ack| {
            let _ = sender.try_send(ack.message.request_id);
        })?;
        let deadline = Instant::now() + Duration::from_secs(10);
        while !robot.has_subscribers(&coop::keys::Topic::of(&mcm(0, intersection)))?
            || !beacon.has_subscribers(&coop::keys::Topic::of(&ack(RequestId(0), intersection)))?
        {
            if Instant::now() > deadline {
                return Err("the stations never matched".into());
            }
            tokio::time::sleep(Duration::from_millis(5)).await;
        }
        let mut exchange = Self::Typed {
            robot: robot.clone(),
            requests: (0..=u16::MAX).map(|r| mcm(r, intersection)).collect(),
            next: 0,
            answers,
            _listeners: [beacon_listener, robot_listener],
        };
        exchange.warm_up().await?;
        Ok(exchange)
    }

    async fn warm_up(&mut self) -> Result<(), Error> {
        for _ in 0..WARM_UP {
            self.once().await?;
        }
        Ok(())
    }

    /// One request and its answer.
    async fn once(&mut self) -> Result<(), Error> {
        let answer_within = Duration::from_secs(5);
        match self {
            Self::Raw {
                pinger,
                ping,
                pongs,
                ..
            } => {
                pinger.put(ping.clone()).await?;
                tokio::task::block_in_place(|| pongs.recv_timeout(answer_within))?;
            }
            Self::Typed {
                robot,
                requests,
                next,
                answers,
                ..
            } => {
                let request = &requests[*next % requests.len()];
                *next += 1;
                robot.publish(request)?;
                let answer = tokio::task::block_in_place(|| answers.recv_timeout(answer_within))?;
                if let Message::Mcm(m) = request
                    && answer != m.request_id
                {
                    return Err(format!("{answer:?} answered {request:?}").into());
                }
            }
        }
        Ok(())
    }
}

/// What [`by_turns`] measured of each way.
struct Turns {
    rtts: Vec<Rtts>,
    /// With an interval, per exchange: the CPU time of all the process's threads and their
    /// time waiting for a CPU, from a fifth of an interval after the exchange before to a
    /// fifth of an interval after this one (the idle time between included).
    cpu: Vec<Vec<Usage>>,
}

/// `n` exchanges of each way, the ways by turns, each turn starting with the next way so
/// that none always goes first. With an `interval`, one exchange starts every `interval`,
/// whichever way, so that each finds the machine as long idle as the others do, and the
/// process's CPU time is read in the idle time after each, away from the time measured.
async fn by_turns(
    ways: &mut [Exchange],
    n: usize,
    interval: Option<Duration>,
) -> Result<Turns, Error> {
    let mut rtts = vec![Vec::with_capacity(n); ways.len()];
    let mut cpu = vec![Vec::new(); ways.len()];
    let mut read = interval.map(|_| Snapshot::now()).transpose()?;
    for turn in 0..n {
        for way in turn_order(turn, ways.len()) {
            let started = Instant::now();
            ways[way].once().await?;
            rtts[way].push(started.elapsed().as_secs_f64() * 1e6);
            if let (Some(interval), Some(before)) = (interval, &mut read) {
                // Read once what the exchange set going has ended, and long before the next.
                tokio::time::sleep(interval / 5).await;
                let now = Snapshot::now()?;
                cpu[way].push(now.since(before));
                *before = now;
            }
            pace(interval, started).await;
        }
    }
    let rtts = rtts
        .into_iter()
        .map(|mut samples| {
            samples.sort_by(f64::total_cmp);
            Rtts(samples)
        })
        .collect();
    Ok(Turns { rtts, cpu })
}

/// The ways in the order of turn `turn`: each turn starts with the next way, so that none
/// always goes first.
fn turn_order(turn: usize, ways: usize) -> impl Iterator<Item = usize> {
    (0..ways).map(move |step| (turn + step) % ways)
}

/// The CPU time of all the process's threads, and their time waiting for a CPU, over
/// `blocks` blocks of `n` exchanges back to back of each way, its blocks by turns with the
/// others' (each turn starting with the next way).
async fn blocks_by_turns(
    ways: &mut [Exchange],
    blocks: usize,
    n: usize,
) -> Result<Vec<Vec<Usage>>, Error> {
    let mut usages = vec![Vec::with_capacity(blocks); ways.len()];
    for block in 0..blocks {
        for way in turn_order(block, ways.len()) {
            let before = Snapshot::now()?;
            for _ in 0..n {
                ways[way].once().await?;
            }
            usages[way].push(Snapshot::now()?.since(&before));
        }
    }
    Ok(usages)
}

/// How many messages and samples a run takes.
#[derive(Debug, Clone, Copy)]
pub(crate) struct Sizes {
    /// CAMs per throughput measurement.
    pub(crate) messages: u64,
    rounds: usize,
    /// Round trips of each way, back to back, and at 10 Hz.
    round_trips: usize,
    paced: usize,
}

impl Sizes {
    pub(crate) const FULL: Self = Self {
        messages: 500_000,
        // The same round measures from 1.0 to 2.3 million CAMs a second here, one after
        // the other: the figures need many.
        rounds: 9,
        round_trips: 5_000,
        paced: 200,
    };
    pub(crate) const QUICK: Self = Self {
        messages: 100_000,
        rounds: 3,
        round_trips: 600,
        paced: 30,
    };
}

/// Runs `section` on a runtime of two worker threads, as a station on this machine would.
pub(crate) fn on_runtime(
    section: impl std::future::Future<Output = Result<String, Error>>,
) -> Result<String, Error> {
    tokio::runtime::Builder::new_multi_thread()
        .worker_threads(2)
        .enable_all()
        .build()?
        .block_on(section)
}

/// CAM throughput and MCM → ACK_MCM round trips, coop against raw Zenoh on the same two
/// sessions.
pub(crate) fn run(sizes: Sizes) -> Result<String, Error> {
    on_runtime(pubsub(sizes))
}

/// Signed against unsigned CAM throughput.
pub(crate) fn run_signed(sizes: Sizes) -> Result<String, Error> {
    on_runtime(signed(sizes))
}

/// QUIC with mutual TLS against plain TCP, raw Zenoh.
pub(crate) fn run_links(sizes: Sizes) -> Result<String, Error> {
    on_runtime(links(sizes))
}

fn mcm_and_ack_sizes() -> (usize, usize) {
    (
        Uper.encode(&mcm(0, 10)).len(),
        Uper.encode(&ack(RequestId(0), 10)).len(),
    )
}

async fn pubsub(sizes: Sizes) -> Result<String, Error> {
    let Sizes {
        messages: n,
        rounds,
        ..
    } = sizes;
    let mut out = String::new();
    let _ = writeln!(
        out,
        "Typed coop traffic against raw Zenoh on the same two sessions: peers over TCP loopback,\n\
         multicast off, both sides CongestionControl::Block for throughput (every message counts)."
    );
    let (a, b) = session_pair().await?;
    let receiver = station(&b, 2, n as usize, true).await?;
    let cam_size = Uper.encode(&cam(100, 0)).len();

    let (mut raw, mut typed, mut queued) = (Vec::new(), Vec::new(), Vec::new());
    // The median raw figure of each round, for the measurements made once a round.
    let mut raw_by_round = Vec::new();
    let (mut raw_cpu, mut typed_cpu) = (Vec::new(), Vec::new());
    let mut during_pairs = Shares::default();
    let (mut raw_encoded, mut raw_array) = (Vec::new(), Vec::new());
    // The two halves of the typed path, each against raw Zenoh on the other side.
    let (mut sending_half, mut receiving_half) = (Vec::new(), Vec::new());
    let (mut raw_wildcard, mut raw_declared, mut typed_site) = (Vec::new(), Vec::new(), Vec::new());
    // UPER travels as Zenoh's default encoding; this names it in full, as the other codecs
    // are named, to show what naming costs.
    let content_type = coop::codec::CodecId::Uper.content_type();
    for round in 0..rounds {
        // A sender of its own per measurement, for the same reason as the raw keys.
        let sender = |id| station(&a, id, 1, true);
        let id = 100 + 10 * round as u32;
        let exact = |id| Scope::Station(StationId(id));
        // The pair that the aim compares, several times a round, each in chunks by turns
        // (crate::chunks): the machine's speed moves within a round, and more pairs make
        // their median steadier.
        let (machine_before, process_before) = (Machine::now()?, Snapshot::now()?);
        for pair in 0..AIM_PAIRS {
            let typed_sender = sender(id + 5 + pair as u32).await?;
            let (raw_chunks, typed_chunks) = crate::chunks::pair(
                (&a, &b),
                (&typed_sender, &receiver),
                cam_size,
                n / AIM_TURNS as u64,
                AIM_TURNS,
                round * AIM_PAIRS + pair,
            )
            .await?;
            raw.push(raw_chunks.rate());
            raw_cpu.push(raw_chunks.cpu());
            typed.push(typed_chunks.rate());
            typed_cpu.push(typed_chunks.cpu());
        }
        let (busy, stolen) = Machine::now()?.since(&machine_before);
        let process = Snapshot::now()?.since(&process_before);
        during_pairs.add(busy, stolen, &process);
        raw_by_round.push(median(raw[raw.len() - AIM_PAIRS..].to_vec()));
        raw_encoded.push(
            raw_throughput(
                &a,
                &b,
                cam_size,
                n,
                round,
                RawPut::Named(content_type),
                Subscribed::Exact,
            )
            .await?
            .rate,
        );
        raw_array.push(
            raw_throughput(&a, &b, cam_size, n, round, RawPut::Array, Subscribed::Exact)
                .await?
                .rate,
        );
        sending_half.push(publish_to_raw(&sender(id + 3).await?, &b, n).await?);
        receiving_half.push(raw_to_callback(&a, &receiver, id + 4, n).await?);
        let queued_sender = sender(id + 1).await?;
        queued.push(
            typed_throughput(&queued_sender, &receiver, n, true, exact(id + 1))
                .await?
                .rate,
        );
        drop(queued_sender);
        let wildcard =
            |subscribed| raw_throughput(&a, &b, cam_size, n / 4, round, RawPut::Vec, subscribed);
        raw_wildcard.push(wildcard(Subscribed::Wildcard).await?.rate);
        raw_declared.push(wildcard(Subscribed::WildcardKeyDeclared).await?.rate);
        let site_sender = sender(id + 2).await?;
        typed_site.push(
            typed_throughput(&site_sender, &receiver, n / 4, false, Scope::Site)
                .await?
                .rate,
        );
    }
    // Ratios of each round's pair, measured one after the other: this machine's speed
    // drifts by more than coop's cost between rounds, so a ratio of medians would mix
    // slow rounds with fast ones.
    let paired = |of: &[f64], to: &[f64]| -> (f64, f64, f64) {
        let ratios: Vec<f64> = of.iter().zip(to).map(|(of, to)| of / to).collect();
        let low = ratios.iter().copied().fold(f64::INFINITY, f64::min);
        let high = ratios.iter().copied().fold(0.0, f64::max);
        (median(ratios), low, high)
    };
    let typed_ratio = paired(&typed, &raw);
    let typed_pooled = pooled(&typed, &raw);
    // Raw Zenoh putting an array (one allocation, where the raw loop's `Vec` makes two):
    // coop's ratio to it, round by round.
    let typed_by_round: Vec<f64> = typed
        .chunks(AIM_PAIRS)
        .map(|pairs| median(pairs.to_vec()))
        .collect();
    let (to_array, to_array_low, to_array_high) = paired(&typed_by_round, &raw_array);
    let rows = [
        (
            "the same, naming its encoding",
            median(raw_encoded.clone()),
            paired(&raw_encoded, &raw_by_round),
        ),
        (
            "the same, an array of its length",
            median(raw_array.clone()),
            paired(&raw_array, &raw_by_round),
        ),
        (
            "coop publish → on::<Cam>",
            median(typed.clone()),
            typed_ratio,
        ),
        (
            "  its sending half: publish → raw callback",
            median(sending_half.clone()),
            paired(&sending_half, &raw_by_round),
        ),
        (
            "  its receiving half: raw put → on::<Cam>",
            median(receiving_half.clone()),
            paired(&receiving_half, &raw_by_round),
        ),
        (
            "coop publish → subscribe",
            median(queued.clone()),
            paired(&queued, &raw_by_round),
        ),
    ];
    let raw_median = median(raw.clone());
    let _ = writeln!(
        out,
        "\nCAM throughput, {cam_size} B UPER, {n} messages, {rounds} rounds (msg/s, the median; \
         the ratio to the raw figure of the same round, median and range;\n  \
         coop publish → on::<Cam> {AIM_PAIRS} times a round, each next to a raw run of its own,\n  \
         the two in {AIM_TURNS} chunks of {} messages each by turns):",
        n / AIM_TURNS as u64
    );
    let _ = writeln!(
        out,
        "  {:<42} {raw_median:>10.0}",
        "raw zenoh put → callback"
    );
    for (name, rate, (ratio, low, high)) in rows {
        let _ = write!(
            out,
            "  {name:<42} {rate:>10.0}   ratio {ratio:.2}× ({low:.2}–{high:.2})"
        );
        if name == "coop publish → on::<Cam>" {
            let _ = write!(
                out,
                "   aim ≥ {THROUGHPUT_AIM}×: {}",
                verdict(ratio >= THROUGHPUT_AIM)
            );
            let _ = write!(
                out,
                "\n  {:<42} {:>10}   ratio {typed_pooled:.2}×",
                "  the pairs' time together", ""
            );
            let _ = write!(
                out,
                "\n  {:<42} {:>10}   ratio {to_array:.2}× ({to_array_low:.2}–{to_array_high:.2})",
                "  to raw zenoh's put of an array", ""
            );
        }
        let _ = writeln!(out);
    }
    let _ = writeln!(
        out,
        "  CPU time per message on each kind of thread, from the first message published to the last received \
         (ns,\n  the median of the runs; Linux's /proc/self/task/*/schedstat):"
    );
    let _ = write!(
        out,
        "{}",
        crate::cpu::table(&typed_cpu, &raw_cpu, n, ("coop", "raw"))
    );
    let _ = writeln!(out, "  {during_pairs}");
    let raw = raw_median;
    let (raw_wildcard, raw_declared) = (median(raw_wildcard), median(raw_declared));
    let typed_site = median(typed_site);
    // What coop adds on the receiving thread, apart from the hand-over: the checks and
    // the decode of `coop::receive`, timed alone on one CAM sample.
    // Where one thread limits the rate, the aim leaves coop this much of its time per message.
    let per_message = 1e9 / raw;
    let _ = writeln!(
        out,
        "  per message: raw zenoh {per_message:.0} ns (1 / throughput); at {THROUGHPUT_AIM}×, a thread that \
         limits the rate has {:.0} ns for coop.\n  What coop adds on the receiving thread, timed alone:",
        per_message * (1.0 / THROUGHPUT_AIM - 1.0)
    );
    let _ = write!(out, "{}", receive_breakdown(receiver.site(), &b)?);
    let _ = writeln!(out, "  What coop adds on the sending thread, timed alone:");
    let _ = write!(out, "{}", send_breakdown().await?);
    let _ = write!(out, "{}", crate::both_ways::measure().await?);
    let _ = writeln!(
        out,
        "\nCAM throughput to a site-wide subscriber (a wildcard), {} messages (msg/s):",
        n / 4
    );
    let _ = writeln!(
        out,
        "  raw zenoh put → callback on …/*  {raw_wildcard:>8.0}"
    );
    let _ = writeln!(
        out,
        "  the same, the key declared by b  {raw_declared:>8.0}   ratio {:.2}×",
        raw_declared / raw_wildcard
    );
    let _ = writeln!(
        out,
        "  coop publish → on::<Cam>(Site)   {typed_site:>8.0}   ratio {:.2}× ({:.2}× raw on the exact key)",
        typed_site / raw_wildcard,
        typed_site / raw
    );

    // Round trips with Zenoh's default congestion control (drop), as the raw ping/pong.
    let sizes_mcm = mcm_and_ack_sizes();
    let robot = station(&a, 1, 16, false).await?;
    let beacon = station(&b, 2, 16, false).await?;
    for (label, count, interval) in [
        ("back to back", sizes.round_trips, None),
        ("at 10 Hz", sizes.paced, Some(Duration::from_millis(100))),
    ] {
        // A key and an intersection of their own for each of the two.
        let (round, intersection) = match interval {
            None => (0, 10),
            Some(_) => (1, 110),
        };
        let mut ways = [
            Exchange::raw(&a, &b, sizes_mcm, round, Subscribed::Exact).await?,
            Exchange::raw(&a, &b, sizes_mcm, round, Subscribed::Wildcard).await?,
            Exchange::raw(&a, &b, sizes_mcm, round, Subscribed::WildcardKeyDeclared).await?,
            Exchange::typed(&robot, &beacon, intersection).await?,
        ];
        let Turns { rtts, cpu } = by_turns(&mut ways, count, interval).await?;
        let [raw, raw_wild, raw_declared, typed] =
            <[Rtts; 4]>::try_from(rtts).map_err(|_| "four ways")?;
        let _ = writeln!(
            out,
            "\nMCM ({} B) → ACK_MCM ({} B) round trip {label}, {} samples each (µs), the four by \
             turns; the raw ping/pong on exact keys, on keys subscribed with coop's wildcards,\n\
             and on those wildcards with each session declaring the key it receives (as coop's transport does):",
            sizes_mcm.0,
            sizes_mcm.1,
            raw.0.len()
        );
        for (name, q) in [("p50", 0.5), ("p90", 0.9), ("p99", 0.99)] {
            let ratio = typed.quantile(q) / raw.quantile(q);
            let _ = write!(
                out,
                "  {name}: raw {:>7.1}   wildcards {:>7.1}   declared {:>7.1}   coop {:>7.1}   ratio {ratio:.2}× \
                 ({:.2}× the wildcards declared)",
                raw.quantile(q),
                raw_wild.quantile(q),
                raw_declared.quantile(q),
                typed.quantile(q),
                typed.quantile(q) / raw_declared.quantile(q),
            );
            if name == "p50" {
                let _ = write!(
                    out,
                    "   aim ≤ {ROUND_TRIP_AIM}×: {}",
                    verdict(ratio <= ROUND_TRIP_AIM)
                );
            }
            let _ = writeln!(out);
        }
        match interval {
            Some(_) => {
                let how = "median, with the idle 100 ms before it";
                let _ = write!(out, "{}", cpu_lines(how, &cpu, 1));
            }
            None => {
                let n = count / CPU_BLOCKS / CPU_SHARE;
                let usages = blocks_by_turns(&mut ways, CPU_BLOCKS, n).await?;
                let how = format!("median of {CPU_BLOCKS} blocks of {n} back to back");
                let _ = write!(out, "{}", cpu_lines(&how, &usages, n));
            }
        }
    }
    Ok(out)
}

/// How many blocks of exchanges back to back the round trips' CPU time is read over.
const CPU_BLOCKS: usize = 5;
/// The blocks together make one exchange of each way for this many timed back to back: the
/// CPU figures need fewer than the round trips' percentiles.
const CPU_SHARE: usize = 5;

/// Two lines: the CPU time of all threads per exchange and their time waiting for a CPU,
/// in µs, of the four ways of [`pubsub`]'s round trips (raw, raw with wildcards, the same
/// with the keys declared, coop):
/// the median over `usages` of each way, each of `exchanges` exchanges.
fn cpu_lines(how: &str, usages: &[Vec<Usage>], exchanges: usize) -> String {
    let mut out = String::new();
    for (what, ns) in [
        ("CPU time", Usage::total_ns as fn(&Usage) -> u64),
        ("time waiting for a CPU", |usage: &Usage| usage.waited_ns),
    ] {
        let [raw, raw_wild, raw_declared, typed] = [0, 1, 2, 3].map(|way| {
            let per_exchange = |usage| ns(usage) as f64 / 1e3 / exchanges as f64;
            median(usages[way].iter().map(per_exchange).collect())
        });
        let _ = writeln!(
            out,
            "  {what} of all threads per exchange, {how} (µs): raw {raw:.1}   \
             wildcards {raw_wild:.1}   declared {raw_declared:.1}   coop {typed:.1}   coop − raw {:+.1}",
            typed - raw
        );
    }
    out
}

/// What coop does with a CAM sample before its callback, each part timed alone (ns): the
/// key parsed (and through a subscription's cache: the same key again, and many keys in
/// turn, which it does not hold), the encoding looked up, the bytes decoded, the whole of
/// it with the checks that the message belongs on its key, and the receive time read from
/// the clock (with the exact wall clock's time beside it).
/// `session` is the receiving session, on which the keys timed are declared as a
/// subscription with wildcards would declare them.
fn receive_breakdown(site: &coop::keys::Site, session: &zenoh::Session) -> Result<String, Error> {
    use coop::codec::CodecId;
    use coop::receive::{decode_sample, parse_key};
    use std::hint::black_box;
    let message = cam(100, 0);
    let key = coop::keys::Topic::of(&message).key(site);
    let payload = Uper.encode(&message);
    let content_type = CodecId::Uper.content_type();
    // Each must succeed on this sample, or its time would be an error path's.
    decode_sample(&key, content_type, &payload)?;
    let mut key_parse = || {
        let _ = black_box(parse_key(black_box(&key)));
    };
    let cache = coop::receive::KeyCache::default();
    let mut key_cached = || {
        let _ = black_box(cache.parse(black_box(&key)));
    };
    // A subscriber to the tiles round a robot hears the keys of many stations in turn.
    let many: Vec<String> = (0..KEYS_IN_TURN)
        .map(|n| coop::keys::Topic::of(&cam(100 + n, 0)).key(site))
        .collect();
    let mut next = 0;
    let mut keys_in_turn = || {
        next = (next + 1) % many.len();
        let _ = black_box(cache.parse(black_box(&many[next])));
    };
    // A subscription with wildcards tells its session each sample's key, to be declared
    // once; every later sample finds it among those asked for.
    let declared = Arc::new(coop::transport::zenoh::WildcardKeys::new(session.clone()));
    let watcher = declared.watcher();
    for key in std::iter::once(&key).chain(&many) {
        watcher.saw(key);
    }
    let mut key_asked = || watcher.saw(black_box(&key));
    let mut asked_next = 0;
    let mut keys_asked_in_turn = || {
        asked_next = (asked_next + 1) % many.len();
        watcher.saw(black_box(&many[asked_next]));
    };
    let mut encoding = || {
        black_box(CodecId::from_content_type(black_box(content_type)));
    };
    let mut decode = || {
        let _ = black_box(Uper.decode_expecting(black_box(&payload), coop::MessageKind::Cam));
    };
    let mut whole = || {
        let _ = black_box(decode_sample(
            black_box(&key),
            black_box(content_type),
            black_box(&payload),
        ));
    };
    let mut clock = || {
        black_box(coop::transport::clock::arrival_time());
    };
    let mut system_clock = || {
        black_box(std::time::SystemTime::now());
    };
    let times = crate::timing::interleaved(
        &mut [
            &mut key_parse,
            &mut key_cached,
            &mut keys_in_turn,
            &mut key_asked,
            &mut keys_asked_in_turn,
            &mut encoding,
            &mut decode,
            &mut whole,
            &mut clock,
            &mut system_clock,
        ],
        9,
        Duration::from_millis(20),
    );
    let in_turn = format!(
        "{KEYS_IN_TURN} stations' keys in turn through the same cache (a tile's subscriber)"
    );
    let asked_in_turn = format!("{KEYS_IN_TURN} stations' keys in turn, found the same way");
    let mut out = String::new();
    for (name, ns) in [
        "key parsed",
        "the same key through the cache of a subscription with wildcards (one to a key parses it once)",
        &in_turn,
        "the key found among those its session was asked to declare (WildcardKeys::saw)",
        &asked_in_turn,
        "encoding looked up",
        "UPER decode",
        "all of coop::receive (key parsed, encoding, decode, the key checked against the message)",
        "receive time (coop_transport::clock::arrival_time)",
        "  the exact wall clock instead (SystemTime::now)",
    ]
    .iter()
    .zip(times)
    {
        let _ = writeln!(out, "    {ns:>6.1} ns  {name}");
    }
    Ok(out)
}

/// A transport that drops what it is given: `Station::publish` on it times coop's own work
/// on the sending thread, without Zenoh's. It keeps the handler of its last subscription
/// to one key (no wildcard), for a caller to hand that key's samples to as a transport's
/// reception thread would. (`on::<Cam>` of one station subscribes to its key and, with
/// wildcards, to its CAMs under any tile; a sample on its key reaches only the first.)
#[derive(Default)]
pub(crate) struct Discard {
    subscribed: std::sync::Mutex<Option<coop::transport::Handler>>,
}

impl Discard {
    /// The handler of the last subscription to one key made on it.
    pub(crate) fn handler(&self) -> Option<coop::transport::Handler> {
        self.subscribed
            .lock()
            .unwrap_or_else(|poisoned| poisoned.into_inner())
            .clone()
    }
}

struct DiscardPublisher(String);

impl coop::transport::Publisher for DiscardPublisher {
    fn put(&self, payload: &[u8]) -> Result<(), coop::transport::TransportError> {
        std::hint::black_box(payload);
        Ok(())
    }

    fn key(&self) -> &str {
        &self.0
    }
}

impl coop::transport::Transport for Discard {
    fn declare_publisher(
        &self,
        key: &str,
        _encoding: &str,
        _qos: QosClass,
    ) -> Result<Box<dyn coop::transport::Publisher>, coop::transport::TransportError> {
        Ok(Box::new(DiscardPublisher(key.to_owned())))
    }

    fn subscribe(
        &self,
        key_expr: &str,
        handler: coop::transport::Handler,
    ) -> Result<coop::transport::Declaration, coop::transport::TransportError> {
        if !key_expr.contains('*') {
            *self
                .subscribed
                .lock()
                .unwrap_or_else(|poisoned| poisoned.into_inner()) = Some(handler);
        }
        Ok(coop::transport::Declaration::new(()))
    }

    fn declare_presence(
        &self,
        _key: &str,
    ) -> Result<coop::transport::Declaration, coop::transport::TransportError> {
        Ok(coop::transport::Declaration::new(()))
    }

    fn watch_presence(
        &self,
        _key_expr: &str,
        _handler: coop::transport::PresenceHandler,
    ) -> Result<coop::transport::Declaration, coop::transport::TransportError> {
        Ok(coop::transport::Declaration::new(()))
    }

    fn has_subscribers(&self, _key: &str) -> Result<bool, coop::transport::TransportError> {
        Ok(true)
    }

    fn now(&self) -> Duration {
        Duration::ZERO
    }
}

/// What coop adds on the sending thread, each part timed alone on the CAMs that
/// `publish_cams` sends, next to the copy into a new `Vec` that raw Zenoh's loop makes.
async fn send_breakdown() -> Result<String, Error> {
    use std::hint::black_box;
    let station = Station::builder("bench", StationId(100))
        .transport(Arc::new(Discard::default()))
        .announce(false)
        .build()
        .await?;
    let messages = InTurn::cams(StationId(100));
    let raw_payload = vec![0x5a_u8; Uper.encode(messages.nth(0_u64)).len()];
    let next = std::cell::Cell::new(0_u64);
    let in_turn = || {
        next.set(next.get() + 1);
        messages.nth(next.get())
    };
    let mut copy = || {
        black_box(black_box(&raw_payload).clone());
    };
    let mut topic = || {
        black_box(coop::keys::Topic::of(black_box(in_turn())));
    };
    // Station::publish encodes into a buffer its thread keeps, which the transport copies.
    let mut kept = Vec::with_capacity(64);
    let mut encode = || {
        kept.clear();
        Uper.encode_into(black_box(in_turn()), &mut kept);
        black_box(&kept);
    };
    let mut publish = || {
        let _ = black_box(station.publish(black_box(in_turn())));
    };
    // Each must succeed, or its time would be an error path's.
    station.publish(messages.nth(0_u64))?;
    let times = crate::timing::interleaved(
        &mut [&mut copy, &mut topic, &mut encode, &mut publish],
        9,
        Duration::from_millis(20),
    );
    let mut out = String::new();
    for (name, ns) in [
        "the payload copied into a new Vec (raw zenoh's loop does; coop's does not)",
        "topic of the message",
        "UPER encode into a kept buffer",
        "all of Station::publish on a transport that drops the bytes",
    ]
    .iter()
    .zip(times)
    {
        let _ = writeln!(out, "    {ns:>6.1} ns  {name}");
    }
    Ok(out)
}

/// How many stations' keys the breakdown's "keys in turn" cycles through.
const KEYS_IN_TURN: u32 = 200;

/// Issue 9's aims: typed throughput at least this fraction of raw Zenoh's, and a round
/// trip (its median) at most this multiple of raw Zenoh's.
const THROUGHPUT_AIM: f64 = 0.9;
const ROUND_TRIP_AIM: f64 = 1.1;
/// How many times a round the throughput that the aim compares is measured, with raw Zenoh.
const AIM_PAIRS: usize = 3;

/// The chunks of each way in one of those pairs (crate::chunks): 50 000 CAMs each, some
/// 30 ms, in a full run.
const AIM_TURNS: usize = 10;

/// The ratio of two sets of rates of runs of the same size, taken as one long run each:
/// the time of all `to`'s runs over the time of all `of`'s. Where the median of the pairs'
/// ratios follows a few pairs near the middle, this weighs every pair by its time.
fn pooled(of: &[f64], to: &[f64]) -> f64 {
    let time = |rates: &[f64]| rates.iter().map(|rate| rate.recip()).sum::<f64>();
    time(to) / time(of)
}

fn verdict(met: bool) -> &'static str {
    if met { "met" } else { "not met" }
}

async fn signed(sizes: Sizes) -> Result<String, Error> {
    let rounds = sizes.rounds;
    // Signed against unsigned, the same typed path, alternating in rounds: every CAM
    // signed by its sender and verified by the receiver before it is decoded.
    // A burst the receiver verifies within a CAM's freshness window (1 s): at some 75 µs a
    // verification here, a longer one leaves its last CAMs too old, and they are refused.
    let n_signed = sizes.messages / 100;
    let (a, b) = session_pair().await?;
    let receiver = station(&b, 2, n_signed as usize, true).await?;
    let signers = 300..300 + rounds as u32 * 2;
    let secure_receiver = secure_station(
        &b,
        3,
        n_signed as usize,
        true,
        Some(bench_security(3, false, signers.clone())),
    )
    .await?;
    let (mut unsigned, mut signed) = (Vec::new(), Vec::new());
    for round in 0..rounds as u32 {
        let id = signers.start + 2 * round;
        let exact = |id| Scope::Station(StationId(id));
        let plain = station(&a, id, 1, true).await?;
        unsigned.push(
            typed_throughput(&plain, &receiver, n_signed, false, exact(id))
                .await?
                .rate,
        );
        let security = bench_security(id + 1, true, signers.clone());
        let signer = secure_station(&a, id + 1, 1, true, Some(security)).await?;
        let rate = typed_throughput(&signer, &secure_receiver, n_signed, false, exact(id + 1));
        signed.push(rate.await?.rate);
    }
    if secure_receiver.stats().rejected() > 0 {
        return Err(format!("refused: {:?}", secure_receiver.stats()).into());
    }
    let (unsigned, signed) = (median(unsigned), median(signed));
    let mut out = String::new();
    let _ = writeln!(
        out,
        "Signed against unsigned CAM throughput, {n_signed} messages, median of {rounds} rounds (msg/s):"
    );
    let _ = writeln!(
        out,
        "  coop publish → on::<Cam>                 {unsigned:>10.0}"
    );
    let _ = writeln!(
        out,
        "  the same, signed and verified (Ed25519)  {signed:>10.0}   ratio {:.3}×",
        signed / unsigned
    );
    Ok(out)
}

async fn links(sizes: Sizes) -> Result<String, Error> {
    let Sizes {
        messages, rounds, ..
    } = sizes;
    // The links: raw Zenoh over QUIC with mutual TLS against plain TCP, in rounds.
    let (a, b) = session_pair().await?;
    let pki_dir = std::env::temp_dir().join(format!("coop-bench-pki-{}", std::process::id()));
    let (qa, qb) = mutual_tls_session_pair(&pki_dir).await?;
    let n_links = messages / 4;
    let cam_size = Uper.encode(&cam(100, 0)).len();
    let mcm_sizes = mcm_and_ack_sizes();
    let (mut tcp, mut quic, mut tcp_rtt, mut quic_rtt) =
        (Vec::new(), Vec::new(), Vec::new(), Vec::new());
    for round in 0..rounds {
        let key_round = 1000 + round;
        let exact = |a, b| {
            raw_throughput(
                a,
                b,
                cam_size,
                n_links,
                key_round,
                RawPut::Vec,
                Subscribed::Exact,
            )
        };
        tcp.push(exact(&a, &b).await?.rate);
        quic.push(exact(&qa, &qb).await?.rate);
        let per_round = sizes.round_trips / rounds;
        let mut ways = [
            Exchange::raw(&a, &b, mcm_sizes, key_round, Subscribed::Exact).await?,
            Exchange::raw(&qa, &qb, mcm_sizes, key_round, Subscribed::Exact).await?,
        ];
        let mut rtts = by_turns(&mut ways, per_round, None).await?.rtts.into_iter();
        tcp_rtt.extend(rtts.next().ok_or("tcp's round trips")?.0);
        quic_rtt.extend(rtts.next().ok_or("quic's round trips")?.0);
    }
    let _ = std::fs::remove_dir_all(&pki_dir);
    let (tcp, quic) = (median(tcp), median(quic));
    let mut out = String::new();
    let _ = writeln!(
        out,
        "Links: raw CAM throughput, {cam_size} B, {n_links} messages, median of {rounds} rounds (msg/s):"
    );
    let _ = writeln!(out, "  tcp (no TLS)                    {tcp:>10.0}");
    let _ = writeln!(
        out,
        "  quic, mutual TLS, one stream    {quic:>10.0}   ratio {:.2}×",
        quic / tcp
    );
    tcp_rtt.sort_by(f64::total_cmp);
    quic_rtt.sort_by(f64::total_cmp);
    let (tcp_rtt, quic_rtt) = (Rtts(tcp_rtt), Rtts(quic_rtt));
    let _ = writeln!(
        out,
        "Links: raw MCM-sized ping/pong back to back, the two by turns, {} samples each (µs):",
        tcp_rtt.0.len()
    );
    for (name, q) in [("p50", 0.5), ("p90", 0.9), ("p99", 0.99)] {
        let _ = writeln!(
            out,
            "  {name}: tcp {:>8.1}   quic mutual TLS {:>8.1}   ratio {:.2}×",
            tcp_rtt.quantile(q),
            quic_rtt.quantile(q),
            quic_rtt.quantile(q) / tcp_rtt.quantile(q)
        );
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn pooled_ratio_weighs_each_pair_by_its_time() {
        // Two pairs: one where coop ran at half raw's rate, one at 1.5 times. Their
        // ratios' median is 1.0; together coop took 4/3 of raw's time.
        let (typed, raw) = ([1.0e6, 3.0e6], [2.0e6, 2.0e6]);
        assert!((pooled(&typed, &raw) - 0.75).abs() < 1e-12);
        assert!((pooled(&raw, &raw) - 1.0).abs() < 1e-12);
    }
}
