//! The memory bus and its network emulator: measured rates against configured ones,
//! replay from a seed, partitions, presence, and the wall-clock mode.

use std::sync::mpsc;
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

use coop_transport::memory::{BusStats, EndpointId, Loss, MemoryBus, MemoryTransport, Netem};
use coop_transport::{Declaration, Delivery, PresenceEvent, QosClass, Transport};

const MS: Duration = Duration::from_millis(1);

/// What a subscriber saw: (arrival time, key, payload), in order of delivery.
type Trace = Arc<Mutex<Vec<(Duration, String, Vec<u8>)>>>;

fn record(transport: &MemoryTransport, key_expr: &str) -> (Trace, Declaration) {
    let trace: Trace = Arc::default();
    let sink = Arc::clone(&trace);
    let subscription = transport
        .subscribe(
            key_expr,
            Arc::new(move |d: Delivery<'_>| {
                sink.lock().expect("trace").push((
                    d.received_at,
                    d.key.to_owned(),
                    d.payload.to_vec(),
                ));
            }),
        )
        .expect("subscribe");
    (trace, subscription)
}

fn publish_numbered(transport: &MemoryTransport, key: &str, n: u32) {
    transport
        .publish(key, &n.to_be_bytes(), "test", QosClass::Awareness)
        .expect("publish");
}

fn number(payload: &[u8]) -> u32 {
    u32::from_be_bytes(payload.try_into().expect("4 bytes"))
}

/// Sends `count` numbered messages from a to b, one per millisecond, and returns what b saw.
fn send_stream(
    netem: Netem,
    seed: u64,
    count: u32,
) -> (Vec<(Duration, String, Vec<u8>)>, BusStats) {
    let bus = MemoryBus::new(netem, seed).expect("valid netem");
    let a = bus.endpoint();
    let b = bus.endpoint();
    let (trace, _subscription) = record(&b, "s/**");
    for n in 0..count {
        bus.advance_to(MS * n);
        publish_numbered(&a, "s/a", n);
    }
    bus.advance_to(MS * count + Duration::from_secs(10));
    let seen = trace.lock().expect("trace").clone();
    (seen, bus.stats())
}

#[test]
fn random_loss_matches_the_configured_rate() {
    let count = 20_000;
    for (seed, p) in [(1, 0.1), (2, 0.3), (3, 0.02)] {
        let netem = Netem {
            loss: Loss::Random(p),
            ..Netem::default()
        };
        let (seen, stats) = send_stream(netem, seed, count);
        let lost = f64::from(count - seen.len() as u32) / f64::from(count);
        // Three standard deviations of a binomial proportion.
        let tolerance = 3.0 * (p * (1.0 - p) / f64::from(count)).sqrt();
        assert!((lost - p).abs() < tolerance, "p = {p}: lost {lost}");
        assert_eq!(stats.lost, u64::from(count) - seen.len() as u64);
        assert_eq!(stats.published, u64::from(count));
    }
}

/// The lengths of the runs of consecutive lost message numbers.
fn loss_bursts(seen: &[(Duration, String, Vec<u8>)], count: u32) -> Vec<u32> {
    let mut arrived = vec![false; count as usize];
    for (_, _, payload) in seen {
        arrived[number(payload) as usize] = true;
    }
    let mut bursts = Vec::new();
    let mut run = 0;
    for got in arrived {
        if got {
            if run > 0 {
                bursts.push(run);
            }
            run = 0;
        } else {
            run += 1;
        }
    }
    bursts
}

#[test]
fn gilbert_elliott_loss_is_bursty_with_the_configured_mean() {
    let count = 50_000;
    let loss = Loss::GilbertElliott {
        good_to_bad: 0.02,
        bad_to_good: 0.2,
        loss_good: 0.0,
        loss_bad: 1.0,
    };
    let mean = loss.mean_rate(); // 0.02 / 0.22 ≈ 0.091
    let netem = Netem {
        loss,
        ..Netem::default()
    };
    let (seen, _) = send_stream(netem, 7, count);
    let lost = f64::from(count - seen.len() as u32) / f64::from(count);
    assert!(
        (lost - mean).abs() < 0.015,
        "lost {lost}, configured mean {mean}"
    );
    let bursts = loss_bursts(&seen, count);
    let mean_burst = bursts.iter().map(|&b| f64::from(b)).sum::<f64>() / bursts.len() as f64;
    // Time in the bad state is geometric with mean 1 / r = 5 messages.
    assert!((mean_burst - 5.0).abs() < 0.5, "mean burst {mean_burst}");

    // Independent loss at the same mean rate has bursts of about 1 / (1 - p) ≈ 1.1.
    let random = Netem {
        loss: Loss::Random(mean),
        ..Netem::default()
    };
    let (seen, _) = send_stream(random, 7, count);
    let bursts = loss_bursts(&seen, count);
    let random_burst = bursts.iter().map(|&b| f64::from(b)).sum::<f64>() / bursts.len() as f64;
    assert!(random_burst < 1.3, "random loss burst {random_burst}");
}

#[test]
fn duplication_matches_the_configured_rate() {
    let count = 20_000;
    let netem = Netem {
        duplicate: 0.05,
        ..Netem::default()
    };
    let (seen, stats) = send_stream(netem, 11, count);
    let extra = seen.len() as f64 / f64::from(count) - 1.0;
    assert!((extra - 0.05).abs() < 0.005, "duplicated {extra}");
    assert_eq!(stats.duplicated, seen.len() as u64 - u64::from(count));
}

#[test]
fn delays_lie_within_latency_and_jitter_and_jitter_reorders() {
    let netem = Netem {
        latency: 5 * MS,
        jitter: 3 * MS,
        ..Netem::default()
    };
    let count = 2_000;
    let (seen, _) = send_stream(netem, 5, count);
    assert_eq!(seen.len(), count as usize);
    for (at, _, payload) in &seen {
        let sent = MS * number(payload);
        let delay = *at - sent;
        assert!(delay >= 5 * MS && delay <= 8 * MS, "delay {delay:?}");
    }
    let out_of_order = seen
        .windows(2)
        .filter(|w| number(&w[1].2) < number(&w[0].2))
        .count();
    assert!(out_of_order > 100, "{out_of_order} overtakes");

    // A fixed delay keeps the order.
    let (seen, _) = send_stream(Netem::delay(5 * MS), 5, count);
    assert!(seen.windows(2).all(|w| number(&w[0].2) < number(&w[1].2)));
    assert!(seen.iter().all(|(at, _, p)| *at == MS * number(p) + 5 * MS));
}

#[test]
fn reordering_holds_back_the_configured_share() {
    let netem = Netem {
        latency: MS,
        reorder: 0.1,
        reorder_delay: 10 * MS,
        ..Netem::default()
    };
    let count = 10_000;
    let (seen, _) = send_stream(netem, 9, count);
    let held = seen
        .iter()
        .filter(|(at, _, p)| *at - MS * number(p) == 11 * MS)
        .count();
    let share = held as f64 / f64::from(count);
    assert!((share - 0.1).abs() < 0.01, "held back {share}");
    assert!(seen.windows(2).any(|w| number(&w[1].2) < number(&w[0].2)));
}

fn rough_network() -> Netem {
    Netem {
        latency: 2 * MS,
        jitter: 4 * MS,
        loss: Loss::GilbertElliott {
            good_to_bad: 0.05,
            bad_to_good: 0.3,
            loss_good: 0.01,
            loss_bad: 0.8,
        },
        duplicate: 0.03,
        reorder: 0.05,
        reorder_delay: 7 * MS,
    }
}

#[test]
fn the_same_seed_replays_the_same_trace_and_another_does_not() {
    let run = |seed| send_stream(rough_network(), seed, 3_000);
    let (first, first_stats) = run(42);
    let (again, again_stats) = run(42);
    assert_eq!(first, again);
    assert_eq!(first_stats, again_stats);
    let (other, _) = run(43);
    assert_ne!(first, other);
}

#[test]
fn a_partition_delivers_nothing_across_until_healed() {
    let bus = MemoryBus::new(Netem::delay(MS), 1).expect("netem");
    let a = bus.endpoint();
    let b = bus.endpoint();
    let c = bus.endpoint();
    let (at_b, _sb) = record(&b, "k/**");
    let (at_c, _sc) = record(&c, "k/**");

    publish_numbered(&a, "k/a", 0); // in flight when the cut comes
    bus.partition(&[&[a.id(), b.id()], &[c.id()]]);
    for n in 1..=10 {
        publish_numbered(&a, "k/a", n);
    }
    bus.advance_to(10 * MS);
    assert_eq!(at_b.lock().expect("b").len(), 11, "same side: everything");
    assert!(
        at_c.lock().expect("c").is_empty(),
        "across the cut: nothing"
    );
    assert_eq!(bus.stats().partitioned, 11);

    bus.heal();
    publish_numbered(&a, "k/a", 11);
    bus.advance_to(20 * MS);
    let at_c = at_c.lock().expect("c");
    assert_eq!(at_c.len(), 1);
    assert_eq!(number(&at_c[0].2), 11);
}

#[test]
fn per_link_settings_override_the_bus() {
    let bus = MemoryBus::new(Netem::default(), 3).expect("netem");
    let a = bus.endpoint();
    let b = bus.endpoint();
    let c = bus.endpoint();
    bus.set_link(
        a.id(),
        c.id(),
        Netem {
            loss: Loss::Random(1.0),
            ..Netem::default()
        },
    )
    .expect("netem");
    let (at_b, _sb) = record(&b, "**");
    let (at_c, _sc) = record(&c, "**");
    for n in 0..100 {
        publish_numbered(&a, "x", n);
        publish_numbered(&b, "y", n);
    }
    bus.advance_to(MS);
    assert_eq!(at_b.lock().expect("b").len(), 200, "a's and its own");
    assert_eq!(at_c.lock().expect("c").len(), 100, "only b's reach c");
    assert!(at_c.lock().expect("c").iter().all(|(_, key, _)| key == "y"));
    let refused = Netem {
        duplicate: 2.0,
        ..Netem::default()
    };
    assert!(bus.set_link(a.id(), b.id(), refused).is_err());
    assert!(MemoryBus::new(refused, 0).is_err());
}

#[test]
fn subscriptions_get_only_what_their_expression_includes_and_end_when_dropped() {
    let bus = MemoryBus::new(Netem::default(), 0).expect("netem");
    let a = bus.endpoint();
    let b = bus.endpoint();
    let (cams, cam_subscription) = record(&b, "coop/v1/s/station/*/cam");
    let (own, _own) = record(&a, "coop/v1/s/**");
    publish_numbered(&a, "coop/v1/s/station/1/cam", 1);
    publish_numbered(&a, "coop/v1/s/station/1/cpm", 2);
    bus.advance_to(MS);
    assert_eq!(cams.lock().expect("cams").len(), 1);
    assert_eq!(
        own.lock().expect("own").len(),
        2,
        "a session hears itself, as in Zenoh"
    );

    cam_subscription.undeclare();
    publish_numbered(&a, "coop/v1/s/station/1/cam", 3);
    bus.advance_to(2 * MS);
    assert_eq!(cams.lock().expect("cams").len(), 1);

    assert!(a.publish("coop/*", &[], "t", QosClass::Awareness).is_err());
    assert!(a.subscribe("a//b", Arc::new(|_: Delivery<'_>| {})).is_err());
}

#[test]
fn handlers_may_publish_and_replies_leave_at_the_delivery_time() {
    let bus = MemoryBus::new(Netem::delay(3 * MS), 0).expect("netem");
    let pinger = bus.endpoint();
    let ponger = Arc::new(bus.endpoint());
    let echo = Arc::clone(&ponger);
    let _pong = ponger
        .subscribe(
            "ping",
            Arc::new(move |d: Delivery<'_>| {
                echo.publish("pong", d.payload, "t", QosClass::Negotiation)
                    .expect("reply");
            }),
        )
        .expect("subscribe");
    let (pongs, _s) = record(&pinger, "pong");
    bus.advance_to(MS);
    publish_numbered(&pinger, "ping", 7);
    bus.advance_to(Duration::from_secs(1));
    let pongs = pongs.lock().expect("pongs");
    assert_eq!(pongs.len(), 1);
    assert_eq!(pongs[0].0, 7 * MS, "sent at 1 ms, 3 ms each way");
}

type Events = Arc<Mutex<Vec<(String, bool)>>>;

fn watch(transport: &MemoryTransport, key_expr: &str) -> (Events, Declaration) {
    let events: Events = Arc::default();
    let sink = Arc::clone(&events);
    let declaration = transport
        .watch_presence(
            key_expr,
            Arc::new(move |e: PresenceEvent<'_>| {
                sink.lock()
                    .expect("events")
                    .push((e.key.to_owned(), e.alive));
            }),
        )
        .expect("watch");
    (events, declaration)
}

fn take(events: &Events) -> Vec<(String, bool)> {
    std::mem::take(&mut *events.lock().expect("events"))
}

#[test]
fn presence_follows_tokens_endpoints_and_partitions() {
    let bus = MemoryBus::new(Netem::default(), 0).expect("netem");
    let watcher = bus.endpoint();
    let early = bus.endpoint();
    let early_token = early.declare_presence("alive/iav/1").expect("token");
    let (events, _watch) = watch(&watcher, "alive/**");
    assert_eq!(
        take(&events),
        [("alive/iav/1".to_owned(), true)],
        "history first"
    );

    let late = bus.endpoint();
    let _late_token = late.declare_presence("alive/beacon/2").expect("token");
    assert_eq!(take(&events), [("alive/beacon/2".to_owned(), true)]);

    early_token.undeclare();
    assert_eq!(take(&events), [("alive/iav/1".to_owned(), false)]);

    bus.partition(&[&[late.id()]]);
    assert_eq!(take(&events), [("alive/beacon/2".to_owned(), false)]);
    bus.heal();
    assert_eq!(take(&events), [("alive/beacon/2".to_owned(), true)]);

    drop(late);
    assert_eq!(take(&events), [("alive/beacon/2".to_owned(), false)]);
    let _other = early.declare_presence("elsewhere/1").expect("token");
    assert!(take(&events).is_empty(), "outside the watched expression");
}

#[test]
fn a_closed_endpoint_receives_nothing_and_others_go_on() {
    let bus = MemoryBus::new(Netem::delay(MS), 0).expect("netem");
    let a = bus.endpoint();
    let b = bus.endpoint();
    let c = bus.endpoint();
    let (at_c, _s) = record(&c, "k");
    let (at_b, _subscription_outlives_its_endpoint) = record(&b, "k");
    publish_numbered(&a, "k", 1);
    drop(b);
    bus.advance_to(5 * MS);
    assert!(at_b.lock().expect("b").is_empty());
    assert_eq!(at_c.lock().expect("c").len(), 1);
    assert_eq!(EndpointId(2), c.id());
}

#[test]
fn the_wall_clock_bus_delivers_on_its_own_thread_when_due() {
    let bus = MemoryBus::realtime(Netem::delay(30 * MS), 0).expect("netem");
    let a = bus.endpoint();
    let b = bus.endpoint();
    let (sender, receiver) = mpsc::channel();
    let _s = b
        .subscribe(
            "k",
            Arc::new(move |d: Delivery<'_>| {
                let _ = sender.send((Instant::now(), d.received_at, number(d.payload)));
            }),
        )
        .expect("subscribe");
    let sent = Instant::now();
    let sent_on_bus = a.now();
    publish_numbered(&a, "k", 5);
    let (arrived, received_at, n) = receiver
        .recv_timeout(Duration::from_secs(5))
        .expect("delivered within 5 s");
    assert_eq!(n, 5);
    assert!(arrived - sent >= 30 * MS, "after the link delay");
    assert!(received_at >= sent_on_bus + 30 * MS);
    // The bus clock is the Unix time, comparable with Zenoh's.
    assert!(received_at > Duration::from_secs(1_700_000_000));
}

#[test]
fn presence_at_scale_counts_exactly_across_partitions() {
    const N: usize = 200;
    let bus = MemoryBus::new(Netem::default(), 0).expect("netem");
    let endpoints: Vec<MemoryTransport> = (0..N).map(|_| bus.endpoint()).collect();
    let watches: Vec<(Events, Declaration)> =
        endpoints.iter().map(|e| watch(e, "alive/**")).collect();
    let _tokens: Vec<Declaration> = endpoints
        .iter()
        .map(|e| {
            e.declare_presence(&format!("alive/iav/{}", e.id().0))
                .expect("token")
        })
        .collect();
    for (events, _) in &watches {
        let events = take(events);
        assert_eq!(events.len(), N);
        assert!(events.iter().all(|(_, alive)| *alive));
    }
    let half: Vec<EndpointId> = endpoints[..N / 2].iter().map(MemoryTransport::id).collect();
    bus.partition(&[&half]);
    for (events, _) in &watches {
        let events = take(events);
        assert_eq!(events.len(), N / 2, "the other half goes");
        assert!(events.iter().all(|(_, alive)| !*alive));
    }
    bus.heal();
    for (events, _) in &watches {
        let events = take(events);
        assert_eq!(events.len(), N / 2, "and comes back");
        assert!(events.iter().all(|(_, alive)| *alive));
    }
}
