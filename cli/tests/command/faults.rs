//! Faults of real peers: vehicles are `coop cross` processes, Zenoh peers on
//! 127.0.0.1, frozen with SIGSTOP, thawed with SIGCONT and killed with SIGKILL while they
//! hold or wait for a grant. Each process prints its negotiation as JSON lines with the
//! wall-clock time, so the tests compare what happened across processes.
//!
//! A silent claim lapses only once its holder's peers have heard some station after its
//! lease ran out (docs/protocol.md, "Cut off"): most tests have a bystander, a beacon
//! that only sends CAMs, as a site has.

use std::time::{Duration, Instant};

use crate::support::{Guard, SITE, endpoint, free_port};
use crate::vehicles::{
    PATIENCE, Vehicle, bystander, clients_of, now_ms, one_after_the_other, router, time_of,
};

/// The queue of the contender tests. C holds the intersection while A (priority 5, then
/// holding its grant 3 s) and B (priority 1) arrive: both wait, and B accepts A, which
/// ranks first. Returns once C is through and A granted: A's grant rests on B.
/// `start(id, extra)` starts vehicle `id` (C is 3, A 1, B 2) in that order;
/// `before_c_clears` runs while A and B wait.
fn queue_behind_c(
    start: impl Fn(u32, &[&str]) -> Vehicle,
    before_c_clears: impl FnOnce(),
) -> (Vehicle, Vehicle, Vehicle) {
    let mut c = start(3, &["--hold", "2500", "--inside", "200"]);
    c.wait_for("granted", PATIENCE);
    let mut a = start(1, &["--priority", "5", "--hold", "3000", "--inside", "300"]);
    let mut b = start(2, &["--priority", "1", "--inside", "300"]);
    a.wait_for("waiting", PATIENCE);
    b.wait_for("waiting", PATIENCE);
    before_c_clears();
    c.wait_for("cleared", PATIENCE);
    a.wait_for("granted", PATIENCE);
    (c, a, b)
}

#[test]
fn a_holder_frozen_with_its_grant_lets_the_other_cross_after_the_lease_and_rejoins() {
    let (beacon_port, a_port, b_port) = (free_port(), free_port(), free_port());
    let _beacon = bystander(&["--listen", &endpoint(beacon_port)]);
    // A is granted alone and holds its grant 3 s before it enters.
    let mut a = Vehicle::start(
        1,
        a_port,
        &[beacon_port],
        &["--hold", "3000", "--inside", "300"],
    );
    a.wait_for("granted", PATIENCE);
    let mut b = Vehicle::start(2, b_port, &[beacon_port, a_port], &["--inside", "500"]);
    b.wait_for("waiting", PATIENCE);
    // B hears A's claim and waits (A refuses: it holds the grant).
    b.expect_no("granted", Duration::from_millis(600));
    a.signal("-STOP");
    let frozen = now_ms();
    let entered = b.wait_for("entered", PATIENCE).t_ms;
    // A's last REQUEST went out at most 100 ms before the freeze; the lease is 1 s, and
    // the claim lapses on the next message heard (the beacon's, every 100 ms).
    let after = entered.saturating_sub(frozen);
    println!("B entered {after} ms after A froze");
    assert!(
        (850..=3_000).contains(&after),
        "B entered {after} ms after A froze"
    );
    let b_steps = b.finish();
    a.signal("-CONT");
    let a_steps = a.finish();
    // Thawed, A knew its picture was stale: it gave its grant back and listened again.
    let stalled = a_steps
        .iter()
        .position(|step| step.event == "revoked" && step.cause.as_deref() == Some("stalled"))
        .unwrap_or_else(|| panic!("A never revoked its stale grant: {a_steps:?}"));
    let entered = a_steps
        .iter()
        .position(|step| step.event == "entered")
        .expect("A entered");
    assert!(stalled < entered, "{a_steps:?}");
    one_after_the_other(("B", &b_steps), ("A", &a_steps));
}

/// Peers on loopback, each connected to those started before it: the beacon, C, A, B.
fn peers_c_a_b() -> (impl Fn(u32, &[&str]) -> Vehicle, Guard) {
    let ports = [free_port(), free_port(), free_port(), free_port()];
    let beacon = bystander(&["--listen", &endpoint(ports[0])]);
    let start = move |id: u32, extra: &[&str]| {
        let order = match id {
            3 => 1,
            1 => 2,
            _ => 3,
        };
        Vehicle::start(id, ports[order], &ports[..order], extra)
    };
    (start, beacon)
}

#[test]
fn a_grant_resting_on_a_frozen_contender_is_taken_back_within_the_watchdog() {
    let (start, _beacon) = peers_c_a_b();
    let (c, mut a, b) = queue_behind_c(start, || {});
    b.signal("-STOP");
    let frozen = now_ms();
    let revoked = a.wait_for("revoked", PATIENCE);
    assert_eq!(revoked.cause.as_deref(), Some("silent 2"));
    let after = revoked.t_ms.saturating_sub(frozen);
    println!("A's grant taken back {after} ms after B froze");
    // B's last message came at most 100 ms before the freeze; the limit is 300 ms.
    assert!(
        (150..=700).contains(&after),
        "revoked {after} ms after B froze"
    );
    // Granted again once B's claim lapses (1 s after it was last heard), not before.
    let again = a.wait_for("granted", PATIENCE).t_ms.saturating_sub(frozen);
    println!("A granted again {again} ms after B froze");
    assert!(
        (850..=3_000).contains(&again),
        "granted again {again} ms after"
    );
    let a_steps = a.finish();
    b.signal("-CONT");
    let b_steps = b.finish();
    c.finish();
    one_after_the_other(("A", &a_steps), ("B", &b_steps));
}

#[test]
fn a_holder_killed_releases_the_intersection_once_someone_else_is_heard() {
    let (a_port, b_port) = (free_port(), free_port());
    // A, alone on the site, goes after hearing no one for a second.
    let mut a = Vehicle::start(1, a_port, &[], &["--hold", "5000", "--alone-after", "1000"]);
    a.wait_for("granted", PATIENCE);
    let mut b = Vehicle::start(2, b_port, &[a_port], &["--inside", "300"]);
    b.wait_for("waiting", PATIENCE);
    b.expect_no("granted", Duration::from_millis(600));
    a.child.kill().expect("SIGKILL");
    // Alone, B cannot tell A's death from its own deafness: it keeps waiting, well past
    // the 1 s lease.
    b.expect_no("granted", Duration::from_secs(3));
    // A beacon comes: B hears it, so A's silence means A is gone.
    let beacon = bystander(&["--connect", &endpoint(b_port)]);
    let heard = now_ms();
    let after = b.wait_for("entered", PATIENCE).t_ms.saturating_sub(heard);
    println!("B entered {after} ms after a beacon was started");
    assert!(after <= 3_000, "B entered {after} ms after the beacon came");
    let steps = b.finish();
    assert!(
        steps.iter().all(|step| step.event != "revoked"),
        "{steps:?}"
    );
    drop(beacon);
}

/// How long after a freeze a watcher still sees the frozen vehicle present: it is gone
/// once Zenoh's lease on the link runs out, a lease the frozen side chose.
fn presence_after_freeze(lease: Option<&str>, look_for: Duration) -> Option<Duration> {
    let port = free_port();
    let mut extra = vec!["--hold", "60000", "--alone-after", "500"];
    if let Some(lease) = lease {
        extra.extend(["--link-lease", lease]);
    }
    let mut frozen = Vehicle::start(1, port, &[], &extra);
    frozen.wait_for("granted", PATIENCE);
    let runtime = tokio::runtime::Builder::new_multi_thread()
        .enable_all()
        .build()
        .expect("a runtime");
    runtime.block_on(async {
        let watcher = coop::Station::builder(SITE, coop::ids::StationId(50))
            .announce(false)
            .zenoh(coop::ZenohConfig::local_peer(
                &[endpoint(free_port())],
                &[endpoint(port)],
            ))
            .build()
            .await
            .expect("the watcher");
        let mut watch = watcher.watch_presence().expect("watch");
        crate::support::within("the vehicle present", async {
            while !watch.recv().await.is_some_and(|c| c.alive) {}
        })
        .await;
        frozen.signal("-STOP");
        let start = Instant::now();
        let gone = tokio::time::timeout(look_for, async {
            loop {
                match watch.recv().await {
                    Some(change) if !change.alive => break start.elapsed(),
                    Some(_) => {} // a duplicate of its arrival: idempotent
                    None => panic!("the watch closed"),
                }
            }
        })
        .await
        .ok();
        frozen.signal("-CONT");
        watcher.close().await.expect("close");
        gone
    })
}

#[test]
fn a_short_link_lease_makes_a_frozen_peer_go_in_about_a_second_not_ten() {
    let short = presence_after_freeze(Some("1000"), Duration::from_secs(4))
        .expect("with a 1 s lease, gone within 4 s");
    println!("with a 1 s link lease, the frozen vehicle was seen gone after {short:?}");
    assert!(short >= Duration::from_millis(500), "{short:?}");
    // Zenoh's default lease (10 s): still present 4 s after the freeze.
    let default = presence_after_freeze(None, Duration::from_secs(4));
    assert_eq!(
        default, None,
        "gone after {default:?} with the default lease"
    );
}

#[test]
fn when_the_router_dies_mid_negotiation_clients_move_to_the_other_and_go_on() {
    let (r1_port, r2_port) = (free_port(), free_port());
    // The clients find only R1 up when they start, so they all use it; R2, linked to R1,
    // comes up after them.
    let mut r1 = Guard(router(r1_port, &[]));
    std::thread::sleep(Duration::from_millis(500));
    let (start, _beacon) = clients_of(&[r1_port, r2_port]);
    let mut r2 = None;
    let (c, a, b) = queue_behind_c(start, || r2 = Some(Guard(router(r2_port, &[r1_port]))));
    // R1 dies while A's grant rests on B.
    r1.0.kill().expect("the router killed");
    let _ = r1.0.wait();
    let a_steps = a.finish();
    let b_steps = b.finish();
    c.finish();
    one_after_the_other(("A", &a_steps), ("B", &b_steps));
    // The move took less than the watchdog's 300 ms: A heard B throughout and kept its
    // grant.
    assert!(
        a_steps.iter().all(|step| step.event != "revoked"),
        "{a_steps:?}"
    );
    drop(r2);
}

#[test]
fn when_the_only_router_is_down_for_three_leases_nobody_enters_and_negotiation_resumes() {
    let port = free_port();
    let mut router_1 = Guard(router(port, &[]));
    std::thread::sleep(Duration::from_millis(500));
    let (start, _beacon) = clients_of(&[port]);
    let (c, mut a, mut b) = queue_behind_c(start, || {});
    // The router dies while A's grant rests on B: every station is cut off from all the
    // others, the beacon too.
    router_1.0.kill().expect("the router killed");
    let _ = router_1.0.wait();
    let cut = now_ms();
    let revoked = a.wait_for("revoked", PATIENCE);
    assert_eq!(
        revoked.cause.as_deref(),
        Some("silent 2"),
        "the grant was not used"
    );
    // Each sees the other's claim go silent past its lease, but hears no one else: both
    // wait. Without the rule both would enter after about a second.
    a.expect_no("entered", Duration::from_secs(3));
    b.expect_no("entered", Duration::ZERO);
    let router_2 = Guard(router(port, &[]));
    let back = now_ms();
    let a_steps = a.finish();
    let b_steps = b.finish();
    c.finish();
    let regranted = a_steps
        .iter()
        .rfind(|step| step.event == "granted")
        .expect("A granted again")
        .t_ms;
    println!(
        "revoked {} ms after the cut; A granted again {} ms, entered {} ms and B entered {} ms \
         after the router came back",
        revoked.t_ms.saturating_sub(cut),
        regranted.saturating_sub(back),
        time_of(&a_steps, "entered").saturating_sub(back),
        time_of(&b_steps, "entered").saturating_sub(back)
    );
    assert!(time_of(&a_steps, "entered") > back, "{a_steps:?}");
    one_after_the_other(("A", &a_steps), ("B", &b_steps));
    drop(router_2);
}
