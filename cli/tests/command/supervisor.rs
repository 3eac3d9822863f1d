//! `coop supervise` deployed as its own process, with `coop cross --policy supervisor`
//! vehicles (docs/protocol.md, "Supervisor"): one vehicle inside at a time, and when the
//! supervisor is killed, nobody enters until it is back.

use std::collections::BTreeSet;
use std::process::Command;
use std::time::Duration;

use crate::startup::{DIAL_RETRY, cross, dial, listen, through_apart};
use crate::support::{SITE, free_port};
use crate::vehicles::{PATIENCE, Vehicle, now_ms, time_of};

const SUPERVISOR: u32 = 900;
const UNDER_SUPERVISOR: [&str; 4] = ["--policy", "supervisor", "--supervisor", "900"];

/// The supervisor of intersection 1, on the network `network` gives; started once it
/// says so.
fn supervise(network: &[String]) -> Vehicle {
    let mut command = Command::new(env!("CARGO_BIN_EXE_coop"));
    command.args([
        "supervise",
        "--id",
        &SUPERVISOR.to_string(),
        "--intersection",
        "1",
    ]);
    command
        .args(["--site", SITE, "--no-multicast"])
        .args(network);
    let mut supervisor = Vehicle::spawn(SUPERVISOR, command);
    supervisor.wait_for("started", PATIENCE);
    supervisor
}

#[test]
fn vehicles_cross_one_at_a_time_as_a_deployed_supervisor_grants_them() {
    let port = free_port();
    let mut supervisor = supervise(&listen(port));
    let vehicles = (1..=3)
        .map(|id| cross(id, &dial(port), &UNDER_SUPERVISOR))
        .collect();
    let runs = through_apart(vehicles);
    let granted: BTreeSet<u64> = (0..3)
        .map(|_| {
            let step = supervisor.wait_for("granted", PATIENCE);
            step.vehicle.expect("the vehicle granted")
        })
        .collect();
    assert_eq!(granted, BTreeSet::from([1, 2, 3]), "{runs:?}");
    // Without its supervisor, a vehicle under that policy never enters, even one whose
    // roster says it is alone on the site (which the priority rules would let go at once):
    // it gives up.
    let extra = [
        &UNDER_SUPERVISOR[..],
        &["--timeout", "2500", "--stations", "4"],
    ]
    .concat();
    let mut alone = cross(4, &listen(free_port()), &extra);
    alone.wait_for("timeout", PATIENCE);
    let status = alone.child.wait().expect("it ends");
    assert!(!status.success(), "vehicle 4: {status}");
}

#[test]
fn vehicles_wait_while_their_supervisor_is_down_and_go_on_once_it_is_back() {
    let port = free_port();
    let first = supervise(&listen(port));
    // Vehicle 1 drives 3 s to its line once granted: until it commits, the watchdog may
    // take its grant back.
    let one_port = free_port();
    let one_net = [listen(one_port), dial(port)].concat();
    let mut one = cross(
        1,
        &one_net,
        &[&UNDER_SUPERVISOR[..], &["--hold", "3000"]].concat(),
    );
    let mut two = cross(2, &[dial(one_port), dial(port)].concat(), &UNDER_SUPERVISOR);
    one.wait_for("granted", PATIENCE);
    let killed = now_ms();
    first.signal("-KILL");
    let revoked = one.wait_for("revoked", PATIENCE);
    assert_eq!(revoked.cause.as_deref(), Some("silent 900"), "{revoked:?}");
    // The watchdog: three retransmit intervals of silence, and room for a loaded machine.
    let after = revoked.t_ms.saturating_sub(killed);
    println!("vehicle 1: grant taken back {after} ms after the supervisor was killed");
    assert!(after <= 300 + 1_500, "{after} ms");
    // Nobody enters while it is down.
    one.expect_no("entered", Duration::from_secs(3));
    two.expect_no("entered", Duration::ZERO);
    let back = now_ms();
    let _second = supervise(&listen(port));
    let runs = through_apart(vec![one, two]);
    for (id, steps) in &runs {
        let entered = time_of(steps, "entered");
        assert!(
            entered >= back,
            "vehicle {id} entered before its supervisor was back: {steps:?}"
        );
        // Its links come back, the supervisor hears the site for a lease, listens, and
        // vehicle 1 drives to its line: with room for a loaded machine.
        let bound = DIAL_RETRY + 1_000 + 300 + 3_000 + 500 + 3_000;
        println!(
            "vehicle {id}: entered {} ms after the supervisor was back (bound {bound} ms)",
            entered - back
        );
        assert!(entered - back <= bound, "vehicle {id}: {steps:?}");
    }
}

#[test]
fn a_supervisor_flag_that_cannot_be_right_is_refused_before_joining() {
    for (args, says) in [
        (
            &["--policy", "supervisor", "--supervisor", "1"][..],
            "own id",
        ),
        (
            &["--policy", "priority", "--supervisor", "900"][..],
            "for --policy supervisor",
        ),
        (&["--policy", "supervisor"][..], "--supervisor"),
    ] {
        let output = Command::new(env!("CARGO_BIN_EXE_coop"))
            .args(["cross", "--id", "1", "--site", SITE, "--no-multicast"])
            .args(args)
            .output()
            .expect("coop runs");
        let stderr = String::from_utf8_lossy(&output.stderr);
        assert!(!output.status.success(), "{args:?}: {output:?}");
        assert!(stderr.contains(says), "{args:?}: {stderr}");
    }
}
