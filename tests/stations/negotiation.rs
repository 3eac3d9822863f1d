//! Four Zenoh peers on loopback negotiate one intersection (everything conflicting) under
//! the default priority rules, each driven by coop::Runtime; prints the decision
//! latency (request sent → granted) and the hand-off latency (holder out → next granted).
//!
//! `cargo test --release --test negotiation_live -- --nocapture` for the figures.

use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

use crate::support::{barrier, mesh, within};
use coop::codec::CodecId;
use coop::codes::{Direction, StationType};
use coop::ids::{EntryArm, IntersectionId, StationId, TaskPriority, Urgency};
use coop::services::negotiation::{CrossingRequest, NegotiationEvent};
use coop::services::{ServiceEvent, Services, ServicesConfig};
use coop::units::Eta;
use coop::{ManeuverContainer, Runtime};

const INSIDE: Duration = Duration::from_millis(300);

/// One vehicle: asks, waits for the grant, crosses, leaves. Returns when it asked, was
/// granted, entered and left.
async fn vehicle(mut runtime: Runtime, arm: u8) -> (Runtime, [Instant; 3]) {
    let request = CrossingRequest {
        maneuver: ManeuverContainer {
            id_intersection: IntersectionId(1),
            direction: Direction::Straight,
            entry_arm: EntryArm(arm),
        },
        priority: TaskPriority(3),
        urgency: Urgency(0),
        eta: Eta::new(0).expect("eta"),
    };
    let asked = Instant::now();
    runtime.request_crossing(request).expect("idle");
    within("the grant", async {
        while let Some(event) = runtime.next_event().await {
            if matches!(
                event,
                ServiceEvent::Negotiation(NegotiationEvent::Granted { .. })
            ) {
                return;
            }
        }
    })
    .await;
    let granted = Instant::now();
    runtime.entered_intersection().expect("granted");
    tokio::time::sleep(INSIDE).await;
    runtime.exited_intersection().expect("inside");
    (runtime, [asked, granted, Instant::now()])
}

fn millis(d: Duration) -> f64 {
    d.as_secs_f64() * 1000.0
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn four_zenoh_peers_negotiate_one_intersection() {
    let ids = [1, 2, 3, 4];
    let stations = mesh(&ids, CodecId::Uper).await;
    let mut runtimes = Vec::new();
    // A site that lists its vehicles: once all four are heard, none waits to hear the
    // site for a lease, and the first grant waits only for the listen window.
    let mut config = ServicesConfig::VEHICLE;
    config.negotiation.roster = Some(ids.map(StationId).into());
    for station in &stations {
        let core =
            Services::new(config.clone(), station.id(), StationType::Iav).expect("a valid config");
        runtimes.push(Runtime::start(station.clone(), core).expect("starts"));
    }
    let _ready = barrier(&stations).await;

    let spans = Arc::new(Mutex::new(Vec::new()));
    let mut tasks = Vec::new();
    for (arm, runtime) in runtimes.into_iter().enumerate() {
        let spans = Arc::clone(&spans);
        tasks.push(tokio::spawn(async move {
            let (runtime, times) = vehicle(runtime, arm as u8).await;
            spans
                .lock()
                .expect("not poisoned")
                .push((runtime.network().id(), times));
            runtime
        }));
    }
    let mut finished = Vec::new();
    for task in tasks {
        finished.push(task.await.expect("the vehicle task"));
    }
    let mut spans = spans.lock().expect("not poisoned").clone();
    spans.sort_by_key(|(_, [_, granted, _])| *granted);

    // Never two inside at once; equal priorities: station ids in order.
    let order: Vec<StationId> = spans.iter().map(|(id, _)| *id).collect();
    assert_eq!(order, ids.map(StationId));
    for pair in spans.windows(2) {
        let (_, [_, _, left]) = pair[0];
        let (_, [_, next_granted, _]) = pair[1];
        assert!(
            next_granted >= left,
            "{:?} granted before {:?} left",
            pair[1].0,
            pair[0].0
        );
    }
    let (_, [asked, first_grant, _]) = spans[0];
    let decision = millis(first_grant - asked);
    let handoffs: Vec<f64> = spans
        .windows(2)
        .map(|pair| millis(pair[1].1[1] - pair[0].1[2]))
        .collect();
    println!(
        "negotiation over 4 Zenoh peers: first grant {decision:.1} ms after the request \
         (listen window 300 ms); hand-offs (holder out → next granted) {handoffs:.1?} ms"
    );
    // The first grant waits out the listen window, plus at most a few retransmissions.
    assert!((300.0..700.0).contains(&decision), "{decision} ms");
    assert!(handoffs.iter().all(|h| *h < 300.0), "{handoffs:?}");
    for runtime in finished {
        runtime.close().await.expect("closes");
    }
}
