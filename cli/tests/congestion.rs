//! Congestion isolation, over real Zenoh peers on 127.0.0.1 with the product's
//! quality of service (nothing blocks): vehicle A floods CPMs, as fast as it can, on the
//! same link as its MCMs to B; B's application never reads its CPM subscription; and a
//! third peer subscribed to the whole site is frozen (SIGSTOP). MCM → ACK_MCM round
//! trips between A and B must stay within the negotiation's budget, one retransmit
//! interval (100 ms), and the link must stay up.
//!
//! A sends each MCM again every 100 ms until it is answered, as the negotiator does: the
//! product's MCMs may be dropped on a full queue, and the protocol, not the transport,
//! recovers them. A round trip is timed from the first send.
//!
//! The budget is a property of the optimised build: `.ci/run` runs this test with
//! `--release` too. Unoptimised, every sample costs the receiver several times more, and
//! how far the answers lag depends on how busy the machine is (past the budget either
//! way); the test then checks only that every answer comes and
//! that no link closes.

#[path = "../../tests/support/mod.rs"]
mod support;

use std::sync::Arc;
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::time::{Duration, Instant};

use coop::codec::{Codec, Json};
use coop::ids::StationId;
use coop::{AckMcm, Cpm, Mcm, Message};
use coop::{Scope, Station, Subscription, ZenohConfig};
use support::*;

/// The negotiation's budget for an answer: a REQUEST is sent again after this long.
const BUDGET: Duration = Duration::from_millis(100);

/// Whether the build must answer within the budget (see the module docs).
const TIMED: bool = !cfg!(debug_assertions);

/// The largest CPM of the golden vectors (128 objects).
fn big_cpm(station: u32) -> Message {
    let vectors: Vec<serde_json::Value> =
        serde_json::from_str(include_str!("../../codecs/tests/vectors/cpm.json")).expect("vectors");
    let vector = vectors
        .iter()
        .find(|v| v["name"] == "128_objects_extremes")
        .expect("the 128-object CPM");
    let mut message = vector["message"].clone();
    message["station_id"] = station.into();
    Json.decode(&serde_json::to_vec(&message).expect("JSON"))
        .expect("a valid CPM")
}

/// One MCM from A answered by B, sent again every [`BUDGET`] until it is: the time from
/// the first send until A has the ACK_MCM.
async fn round_trip(a: &Station, acks: &mut Subscription<AckMcm>, request: u16) -> RoundTrip {
    let start = Instant::now();
    let mcm = Message::Mcm(mcm(1, 1, request));
    a.publish(&mcm).expect("publish");
    let mut resent = 0;
    let mut resend = tokio::time::interval_at((start + BUDGET).into(), BUDGET);
    within("the answer", async {
        loop {
            tokio::select! {
                ack = acks.recv() => {
                    // Answers to copies of earlier requests are skipped.
                    if ack.expect("subscription open").message.request_id.0 == request {
                        break;
                    }
                }
                _ = resend.tick() => {
                    a.publish(&mcm).expect("publish");
                    resent += 1;
                }
            }
        }
    })
    .await;
    RoundTrip {
        time: start.elapsed(),
        resent,
    }
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord)]
struct RoundTrip {
    time: Duration,
    /// How many times the MCM was sent again before the answer came.
    resent: u32,
}

fn percentile(sorted: &[RoundTrip], p: f64) -> Duration {
    let index = ((sorted.len() - 1) as f64 * p).round() as usize;
    sorted[index].time
}

fn resent(trips: &[RoundTrip]) -> u32 {
    trips.iter().map(|trip| trip.resent).sum()
}

/// `count` round trips at 10 Hz; sorted by time.
async fn round_trips(
    a: &Station,
    acks: &mut Subscription<AckMcm>,
    first: u16,
    count: u16,
) -> Vec<RoundTrip> {
    let mut times = Vec::new();
    let mut ticks = tokio::time::interval(Duration::from_millis(100));
    for request in first..first + count {
        ticks.tick().await;
        times.push(round_trip(a, acks, request).await);
    }
    times.sort();
    times
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_cpm_flood_and_stalled_subscribers_leave_mcm_round_trips_within_budget() {
    let (a_port, b_port, s_port) = (free_port(), free_port(), free_port());
    let peer = |port: u16, connect: &[u16]| {
        let connect: Vec<String> = connect.iter().map(|&p| endpoint(p)).collect();
        ZenohConfig::local_peer(&[endpoint(port)], &connect)
    };
    let a = Station::builder(SITE, StationId(1))
        .zenoh(peer(a_port, &[]))
        .build()
        .await
        .expect("A");
    let b = Station::builder(SITE, StationId(2))
        .zenoh(peer(b_port, &[a_port]))
        .build()
        .await
        .expect("B");
    let mut acks = a.subscribe::<AckMcm>(Scope::Site).expect("subscribe");
    let mut presence = a.watch_presence().expect("watch");
    let mut requests = b.subscribe::<Mcm>(Scope::Site).expect("subscribe");
    // B's application never reads its awareness.
    let unread = b.subscribe::<Cpm>(Scope::Site).expect("subscribe");
    let responder = {
        let b = b.clone();
        tokio::spawn(async move {
            while let Some(request) = requests.recv().await {
                let n = request.message.request_id.0;
                b.publish(&Message::AckMcm(ack(2, 1, 1, n)))
                    .expect("publish");
            }
        })
    };
    // A third peer subscribed to the whole site, a process that then freezes: its socket
    // buffers fill and the others' queues towards it with them. (A callback that blocks
    // in this process would block Zenoh's reception threads, which the process's sessions
    // share: not a fault of one peer.) Its lease outlasts the test: a peer that vanishes,
    // whose links close at its lease's end, is tests/lan/lan.py's case.
    let spy = Guard(
        std::process::Command::new(env!("CARGO_BIN_EXE_coop"))
            .args([
                "spy",
                "--site",
                SITE,
                "--no-multicast",
                "--link-lease",
                "60000",
                "--listen",
                &endpoint(s_port),
            ])
            .args([
                "--connect",
                &endpoint(a_port),
                "--connect",
                &endpoint(b_port),
            ])
            .stdout(std::process::Stdio::null())
            .spawn()
            .expect("the spy starts"),
    );
    let _ready = barrier(&[a.clone(), b.clone()]).await;
    tokio::time::sleep(Duration::from_millis(1500)).await;
    let status = std::process::Command::new("kill")
        .args(["-STOP", &spy.0.id().to_string()])
        .status()
        .expect("kill runs");
    assert!(status.success(), "the spy freezes");

    let quiet = round_trips(&a, &mut acks, 1, 20).await;

    let flooding = Arc::new(AtomicBool::new(true));
    let flooded = Arc::new(AtomicU64::new(0));
    let flood = {
        let (a, flooding, flooded) = (a.clone(), Arc::clone(&flooding), Arc::clone(&flooded));
        let cpm = big_cpm(1);
        tokio::spawn(async move {
            while flooding.load(Ordering::Relaxed) {
                for _ in 0..64 {
                    // Dropped when the queue is full: that is the point.
                    let _ = a.publish(&cpm);
                    flooded.fetch_add(1, Ordering::Relaxed);
                }
                tokio::task::yield_now().await;
            }
        })
    };
    tokio::time::sleep(Duration::from_millis(500)).await;
    let loaded = round_trips(&a, &mut acks, 100, 50).await;
    flooding.store(false, Ordering::Relaxed);
    flood.await.expect("the flood ends");
    let sent = flooded.load(Ordering::Relaxed);

    println!(
        "quiet: p50 {:?}, p99 {:?}; under a flood of {sent} CPMs ({} bytes each in UPER): \
         p50 {:?}, p99 {:?}, max {:?}, {} MCMs sent again; B's unread CPM subscription \
         overflowed {} times",
        percentile(&quiet, 0.5),
        percentile(&quiet, 0.99),
        coop::codec::Uper.encode(&big_cpm(1)).len(),
        percentile(&loaded, 0.5),
        percentile(&loaded, 0.99),
        loaded[loaded.len() - 1].time,
        resent(&quiet) + resent(&loaded),
        b.stats().overflowed,
    );
    assert!(sent > 10_000, "a flood: {sent} CPMs");
    assert!(
        b.stats().overflowed > 0,
        "B's unread subscription filled up"
    );
    if TIMED {
        assert!(
            percentile(&loaded, 0.99) <= BUDGET,
            "p99 {:?} under the flood (budget {BUDGET:?})",
            percentile(&loaded, 0.99),
        );
    }
    // The link stayed up: A never saw B leave, and a round trip after the flood is answered
    // (within the budget too).
    while let Some(change) = presence.try_recv() {
        assert!(
            change.alive || change.station != StationId(2),
            "A lost sight of B: the link closed"
        );
    }
    let after = round_trip(&a, &mut acks, 1000).await;
    assert!(!TIMED || after.time <= BUDGET, "after the flood: {after:?}");
    drop(spy);
    drop(unread);
    responder.abort();
    a.close().await.expect("close A");
    b.close().await.expect("close B");
}
