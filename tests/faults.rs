//! Faults of real peers (issue 8): vehicles are `coop cross` processes, Zenoh peers on
//! 127.0.0.1, frozen with SIGSTOP, thawed with SIGCONT and killed with SIGKILL while they
//! hold or wait for a grant. Each process prints its negotiation as JSON lines with the
//! wall-clock time, so the tests compare what happened across processes.

mod support;

use std::io::{BufRead, BufReader};
use std::process::{Child, Command, Stdio};
use std::sync::mpsc;
use std::time::{Duration, Instant};

use support::{SITE, endpoint, free_port};

/// One line of a vehicle's output.
#[derive(Debug, Clone)]
struct Step {
    t_ms: u64,
    event: String,
    cause: Option<String>,
}

/// A `coop cross` process and what it has printed so far.
struct Vehicle {
    id: u32,
    child: Child,
    lines: mpsc::Receiver<Step>,
    seen: Vec<Step>,
}

impl Vehicle {
    /// Starts vehicle `id` as a peer listening on `port` and connected to `peers`.
    fn start(id: u32, port: u16, peers: &[u16], extra: &[&str]) -> Self {
        let mut command = Command::new(env!("CARGO_BIN_EXE_coop"));
        command.args(["cross", "--id", &id.to_string(), "--site", SITE]);
        command.args(["--no-multicast", "--listen", &endpoint(port)]);
        for peer in peers {
            command.args(["--connect", &endpoint(*peer)]);
        }
        command.args(extra);
        Self::spawn(id, command)
    }

    /// Starts vehicle `id` as `command` (a `coop cross`) gives it.
    fn spawn(id: u32, mut command: Command) -> Self {
        let mut child = command
            .stdout(Stdio::piped())
            .stderr(Stdio::inherit())
            .spawn()
            .expect("coop cross starts");
        let stdout = child.stdout.take().expect("its stdout");
        let (sender, lines) = mpsc::channel();
        std::thread::spawn(move || {
            for line in BufReader::new(stdout).lines().map_while(Result::ok) {
                let json: serde_json::Value = serde_json::from_str(&line).expect("a JSON line");
                let step = Step {
                    t_ms: json["t_ms"].as_u64().expect("t_ms"),
                    event: json["event"].as_str().expect("event").to_owned(),
                    cause: json["cause"].as_str().map(str::to_owned),
                };
                if sender.send(step).is_err() {
                    break;
                }
            }
        });
        Self {
            id,
            child,
            lines,
            seen: Vec::new(),
        }
    }

    /// Waits for the next `event` (within `patience`) and returns it.
    fn wait_for(&mut self, event: &str, patience: Duration) -> Step {
        let deadline = Instant::now() + patience;
        loop {
            let left = deadline.saturating_duration_since(Instant::now());
            match self.lines.recv_timeout(left) {
                Ok(step) => {
                    self.seen.push(step.clone());
                    if step.event == event {
                        return step;
                    }
                }
                Err(_) => panic!(
                    "vehicle {}: no {event:?} within {patience:?}; saw {:?}",
                    self.id, self.seen
                ),
            }
        }
    }

    fn signal(&self, signal: &str) {
        let status = Command::new("kill")
            .args([signal, &self.child.id().to_string()])
            .status()
            .expect("kill runs");
        assert!(status.success(), "kill {signal}");
    }

    /// Waits for it to end and checks it ended well.
    fn finish(mut self) -> Vec<Step> {
        let status = self.child.wait().expect("it ends");
        self.seen.extend(self.lines.try_iter());
        assert!(
            status.success(),
            "vehicle {}: {status}; {:?}",
            self.id,
            self.seen
        );
        std::mem::take(&mut self.seen)
    }
}

impl Drop for Vehicle {
    fn drop(&mut self) {
        let _ = self.child.kill();
        let _ = self.child.wait();
    }
}

fn now_ms() -> u64 {
    let since = std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .expect("after 1970");
    u64::try_from(since.as_millis()).expect("a u64")
}

fn time_of(steps: &[Step], event: &str) -> u64 {
    steps
        .iter()
        .find(|step| step.event == event)
        .unwrap_or_else(|| panic!("no {event:?} in {steps:?}"))
        .t_ms
}

const PATIENCE: Duration = Duration::from_secs(15);

#[test]
fn a_holder_frozen_with_its_grant_lets_the_other_cross_after_the_lease_and_rejoins() {
    let (a_port, b_port) = (free_port(), free_port());
    // A is granted alone and holds its grant 3 s before it enters.
    let mut a = Vehicle::start(1, a_port, &[], &["--hold", "3000", "--inside", "300"]);
    a.wait_for("granted", PATIENCE);
    let mut b = Vehicle::start(2, b_port, &[a_port], &["--inside", "500"]);
    b.wait_for("waiting", PATIENCE);
    // B hears A's claim and waits (A refuses: it holds the grant).
    std::thread::sleep(Duration::from_millis(600));
    assert!(
        b.lines.try_iter().all(|step| step.event != "granted"),
        "B waited"
    );
    a.signal("-STOP");
    let frozen = now_ms();
    let entered = b.wait_for("entered", PATIENCE).t_ms;
    // A's last REQUEST went out at most 100 ms before the freeze; the lease is 1 s.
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
    assert!(
        time_of(&a_steps, "entered") > time_of(&b_steps, "exited"),
        "never inside together: A {a_steps:?}, B {b_steps:?}"
    );
}

#[test]
fn a_grant_resting_on_a_frozen_contender_is_taken_back_within_the_watchdog() {
    let (c_port, a_port, b_port) = (free_port(), free_port(), free_port());
    // C holds the intersection while A (priority 5) and B (priority 1) arrive: both wait,
    // and B accepts A, which ranks first. When C is through, A's grant rests on B.
    let mut c = Vehicle::start(3, c_port, &[], &["--hold", "2500", "--inside", "200"]);
    c.wait_for("granted", PATIENCE);
    let mut a = Vehicle::start(
        1,
        a_port,
        &[c_port],
        &["--priority", "5", "--hold", "3000", "--inside", "300"],
    );
    let mut b = Vehicle::start(2, b_port, &[c_port, a_port], &["--priority", "1"]);
    a.wait_for("waiting", PATIENCE);
    b.wait_for("waiting", PATIENCE);
    c.wait_for("cleared", PATIENCE);
    a.wait_for("granted", PATIENCE);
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
    assert!(
        time_of(&b_steps, "entered") > time_of(&a_steps, "exited"),
        "never inside together: A {a_steps:?}, B {b_steps:?}"
    );
}

#[test]
fn a_holder_killed_releases_the_intersection_after_the_lease() {
    let (a_port, b_port) = (free_port(), free_port());
    let mut a = Vehicle::start(1, a_port, &[], &["--hold", "5000"]);
    a.wait_for("granted", PATIENCE);
    let mut b = Vehicle::start(2, b_port, &[a_port], &["--inside", "300"]);
    b.wait_for("waiting", PATIENCE);
    std::thread::sleep(Duration::from_millis(600));
    a.child.kill().expect("SIGKILL");
    let killed = now_ms();
    let after = b.wait_for("entered", PATIENCE).t_ms.saturating_sub(killed);
    println!("B entered {after} ms after A was killed");
    // The claim lapses a lease after A's last REQUEST, whatever the link does.
    assert!(
        (850..=3_000).contains(&after),
        "B entered {after} ms after the kill"
    );
    let steps = b.finish();
    assert!(
        steps.iter().all(|step| step.event != "revoked"),
        "{steps:?}"
    );
}

/// How long after a freeze a watcher still sees the frozen vehicle present: it is gone
/// once Zenoh's lease on the link runs out, a lease the frozen side chose.
fn presence_after_freeze(lease: Option<&str>, look_for: Duration) -> Option<Duration> {
    let port = free_port();
    let mut extra = vec!["--hold", "60000"];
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
        let watcher = coop::station::Station::builder(SITE, coop::ids::StationId(50))
            .announce(false)
            .zenoh(coop::transport::zenoh::ZenohConfig::local_peer(
                &[endpoint(free_port())],
                &[endpoint(port)],
            ))
            .build()
            .await
            .expect("the watcher");
        let mut watch = watcher.watch_presence().expect("watch");
        support::within("the vehicle present", async {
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

/// A Zenoh router process: `coop spy` in router mode, listening on `port`.
fn router(port: u16, peers: &[u16]) -> Child {
    let mut command = Command::new(env!("CARGO_BIN_EXE_coop"));
    command.args(["spy", "--site", SITE, "--mode", "router", "--no-multicast"]);
    command.args(["--listen", &endpoint(port)]);
    for peer in peers {
        command.args(["--connect", &endpoint(*peer)]);
    }
    command
        .stdout(Stdio::null())
        .stderr(Stdio::inherit())
        .spawn()
        .expect("a router starts")
}

#[test]
fn when_the_router_dies_mid_negotiation_clients_move_to_the_other_and_go_on() {
    let (r1_port, r2_port) = (free_port(), free_port());
    // The clients find only R1 up when they start, so they all use it; R2, linked to R1,
    // comes up after them.
    let mut r1 = Guard(router(r1_port, &[]));
    std::thread::sleep(Duration::from_millis(500));
    let both = [
        "--mode",
        "client",
        "--connect",
        &endpoint(r1_port),
        "--connect",
        &endpoint(r2_port),
    ];
    let client = |id: u32, extra: &[&str]| {
        let mut command = Command::new(env!("CARGO_BIN_EXE_coop"));
        command.args([
            "cross",
            "--id",
            &id.to_string(),
            "--site",
            SITE,
            "--no-multicast",
        ]);
        command.args(both).args(extra);
        command
    };
    // As in the freeze test: C holds the intersection while A and B arrive; A's grant
    // then rests on B. R1 dies while A holds that grant.
    let mut c = Vehicle::spawn(3, client(3, &["--hold", "2500", "--inside", "200"]));
    c.wait_for("granted", PATIENCE);
    let mut a = Vehicle::spawn(
        1,
        client(1, &["--priority", "5", "--hold", "2000", "--inside", "300"]),
    );
    let mut b = Vehicle::spawn(2, client(2, &["--priority", "1", "--inside", "300"]));
    a.wait_for("waiting", PATIENCE);
    b.wait_for("waiting", PATIENCE);
    let r2 = Guard(router(r2_port, &[r1_port]));
    c.wait_for("cleared", PATIENCE);
    a.wait_for("granted", PATIENCE);
    r1.0.kill().expect("the router killed");
    let _ = r1.0.wait();
    let a_steps = a.finish();
    let b_steps = b.finish();
    c.finish();
    // Through R2 only: had the clients stayed cut off, each would have seen the other's
    // claim lapse after the lease and entered (case 1 of the guarantee).
    assert!(
        time_of(&b_steps, "entered") > time_of(&a_steps, "exited"),
        "never inside together: A {a_steps:?}, B {b_steps:?}"
    );
    // The move took less than the watchdog's 300 ms: A heard B throughout and kept its
    // grant.
    assert!(
        a_steps.iter().all(|step| step.event != "revoked"),
        "{a_steps:?}"
    );
    drop(r2);
}

/// Kills the process when dropped, so that a failed test leaves no router behind.
struct Guard(Child);

impl Drop for Guard {
    fn drop(&mut self) {
        let _ = self.0.kill();
        let _ = self.0.wait();
    }
}
