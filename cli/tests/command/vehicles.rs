//! `coop cross` vehicles as processes, and the stations around them (a beacon, routers),
//! for the tests that start, freeze, kill and cut them. Each vehicle prints its
//! negotiation as JSON lines with the wall-clock time, so a test compares what happened
//! across processes.

use std::io::{BufRead, BufReader};
use std::process::{Child, Command, Stdio};
use std::sync::mpsc;
use std::time::{Duration, Instant};

use crate::support::{Guard, SITE, endpoint};

/// One line of a vehicle's output.
#[derive(Debug, Clone)]
pub(crate) struct Step {
    pub(crate) t_ms: u64,
    pub(crate) event: String,
    pub(crate) cause: Option<String>,
    /// The vehicle a supervisor's step is about.
    pub(crate) vehicle: Option<u64>,
}

/// A `coop cross` or `coop supervise` process and what it has printed so far.
pub(crate) struct Vehicle {
    pub(crate) id: u32,
    pub(crate) child: Child,
    lines: mpsc::Receiver<Step>,
    seen: Vec<Step>,
}

impl Vehicle {
    /// Starts vehicle `id` as a peer listening on `port` and connected to `peers`.
    pub(crate) fn start(id: u32, port: u16, peers: &[u16], extra: &[&str]) -> Self {
        let mut command = Command::new(env!("CARGO_BIN_EXE_coop"));
        command.args(["cross", "--id", &id.to_string(), "--site", SITE]);
        command.args(["--no-multicast", "--listen", &endpoint(port)]);
        for peer in peers {
            command.args(["--connect", &endpoint(*peer)]);
        }
        command.args(extra);
        Self::spawn(id, command)
    }

    /// Starts station `id` as `command` (a `coop cross` or `coop supervise`) gives it.
    pub(crate) fn spawn(id: u32, mut command: Command) -> Self {
        let mut child = command
            .stdout(Stdio::piped())
            .stderr(Stdio::inherit())
            .spawn()
            .expect("coop starts");
        let stdout = child.stdout.take().expect("its stdout");
        let (sender, lines) = mpsc::channel();
        std::thread::spawn(move || {
            for line in BufReader::new(stdout).lines().map_while(Result::ok) {
                let json: serde_json::Value = serde_json::from_str(&line).expect("a JSON line");
                let step = Step {
                    t_ms: json["t_ms"].as_u64().expect("t_ms"),
                    event: json["event"].as_str().expect("event").to_owned(),
                    cause: json["cause"].as_str().map(str::to_owned),
                    vehicle: json["vehicle"].as_u64(),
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
    pub(crate) fn wait_for(&mut self, event: &str, patience: Duration) -> Step {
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

    pub(crate) fn signal(&self, signal: &str) {
        let status = Command::new("kill")
            .args([signal, &self.child.id().to_string()])
            .status()
            .expect("kill runs");
        assert!(status.success(), "kill {signal}");
    }

    /// Waits for it to end and checks it ended well.
    pub(crate) fn finish(mut self) -> Vec<Step> {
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

    /// Checks that it prints no `event` for `span`.
    pub(crate) fn expect_no(&mut self, event: &str, span: Duration) {
        let deadline = Instant::now() + span;
        while let Ok(step) = self
            .lines
            .recv_timeout(deadline.saturating_duration_since(Instant::now()))
        {
            assert_ne!(step.event, event, "vehicle {}: {:?}", self.id, self.seen);
            self.seen.push(step);
        }
    }
}

impl Drop for Vehicle {
    fn drop(&mut self) {
        let _ = self.child.kill();
        let _ = self.child.wait();
    }
}

/// A beacon that takes no part in the negotiation: `coop pub` sending its CAM ten times a
/// second for a minute, on the network that `network` gives.
pub(crate) fn bystander(network: &[&str]) -> Guard {
    const CAM: &str = r#"{"station_id":90,"generation_time":0,"station_type":"beacon","current_position":{"x":1.0,"y":1.0}}"#;
    let mut command = Command::new(env!("CARGO_BIN_EXE_coop"));
    command.args([
        "pub",
        "cam",
        "--json",
        CAM,
        "--site",
        SITE,
        "--no-multicast",
    ]);
    command.args(["--count", "600", "--rate", "10", "--wait", "0"]);
    command.args(network);
    Guard(
        command
            .stdout(Stdio::null())
            .stderr(Stdio::inherit())
            .spawn()
            .expect("coop pub starts"),
    )
}

pub(crate) fn now_ms() -> u64 {
    let since = std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .expect("after 1970");
    u64::try_from(since.as_millis()).expect("a u64")
}

pub(crate) fn time_of(steps: &[Step], event: &str) -> u64 {
    steps
        .iter()
        .find(|step| step.event == event)
        .unwrap_or_else(|| panic!("no {event:?} in {steps:?}"))
        .t_ms
}

/// That `then` entered only once `first` had left: never inside together. Each process
/// stamps its steps in milliseconds of the same clock, and a grant that follows a clearing
/// over loopback can be stamped in the millisecond of the clearing (a CI run saw A exit
/// and B enter in the same millisecond), so an equal time is an order, not an overlap.
pub(crate) fn one_after_the_other(first: (&str, &[Step]), then: (&str, &[Step])) {
    let ((first, first_steps), (then, then_steps)) = (first, then);
    assert!(
        time_of(then_steps, "entered") >= time_of(first_steps, "exited"),
        "never inside together: {first} {first_steps:?}, {then} {then_steps:?}"
    );
}

pub(crate) const PATIENCE: Duration = Duration::from_secs(15);

/// A Zenoh router process: `coop spy` in router mode, listening on `port`.
pub(crate) fn router(port: u16, peers: &[u16]) -> Child {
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

/// Clients of routers on `ports`, each started by `coop cross`; the beacon is a client too.
pub(crate) fn clients_of(ports: &[u16]) -> (impl Fn(u32, &[&str]) -> Vehicle + use<>, Guard) {
    let mut network = vec!["--mode".to_owned(), "client".to_owned()];
    for port in ports {
        network.extend(["--connect".to_owned(), endpoint(*port)]);
    }
    let args: Vec<&str> = network.iter().map(String::as_str).collect();
    let beacon = bystander(&args);
    let start = move |id: u32, extra: &[&str]| {
        let mut command = Command::new(env!("CARGO_BIN_EXE_coop"));
        let id_text = id.to_string();
        command.args(["cross", "--id", &id_text, "--site", SITE, "--no-multicast"]);
        command.args(&network).args(extra);
        Vehicle::spawn(id, command)
    };
    (start, beacon)
}
