//! Vehicles started in every order (docs/protocol.md, "Hearing the site"): a vehicle that
//! cannot hear the site yet must not take the silence for consent. Each test starts
//! `coop cross` processes at one intersection, all conflicting, and checks that no two
//! were ever inside together and that each got through within the bound the docs state.

use std::process::Command;
use std::time::Duration;

use crate::support::{Guard, SITE, endpoint, free_port};
use crate::vehicles::{Step, Vehicle, bystander, router, time_of};

/// Vehicle `id` on arm `id`, on the network `network` gives.
pub(crate) fn cross(id: u32, network: &[String], extra: &[&str]) -> Vehicle {
    let mut command = Command::new(env!("CARGO_BIN_EXE_coop"));
    let (id_text, arm) = (id.to_string(), (id % 4).to_string());
    command.args(["cross", "--id", &id_text, "--arm", &arm, "--site", SITE]);
    command.args(["--no-multicast", "--inside", "500"]);
    command.args(network).args(extra);
    Vehicle::spawn(id, command)
}

pub(crate) fn listen(port: u16) -> Vec<String> {
    vec!["--listen".into(), endpoint(port)]
}

pub(crate) fn dial(port: u16) -> Vec<String> {
    vec!["--connect".into(), endpoint(port)]
}

fn client_of(port: u16) -> Vec<String> {
    vec![
        "--mode".into(),
        "client".into(),
        "--connect".into(),
        endpoint(port),
    ]
}

/// Each vehicle's wait, from its request to its entry: its links coming up, hearing the
/// site for a lease (1 s), the listen window, and the crossings before it (500 ms each),
/// with room for a loaded machine.
fn within_bound(name: &str, steps: &[Step], ahead: u64, links: u64) {
    let waited = time_of(steps, "entered") - time_of(steps, "waiting");
    let bound = links + 1_000 + 300 + ahead * 500 + 1_500;
    println!("{name}: entered {waited} ms after asking (bound {bound} ms)");
    assert!(
        waited <= bound,
        "{name}: {waited} ms, bound {bound}: {steps:?}"
    );
}

/// Waits for every vehicle to get through; checks that no two were inside together and
/// that each waited no longer than its bound.
fn all_through_apart(vehicles: Vec<Vehicle>, links: u64) {
    let runs = through_apart(vehicles);
    let mut order: Vec<&(u32, Vec<Step>)> = runs.iter().collect();
    order.sort_by_key(|(_, steps)| time_of(steps, "entered"));
    for (ahead, (id, steps)) in order.into_iter().enumerate() {
        within_bound(&format!("vehicle {id}"), steps, ahead as u64, links);
    }
}

/// Waits for every vehicle to get through and checks that no two were inside together;
/// gives each one's steps.
pub(crate) fn through_apart(vehicles: Vec<Vehicle>) -> Vec<(u32, Vec<Step>)> {
    let runs: Vec<(u32, Vec<Step>)> = vehicles
        .into_iter()
        .map(|vehicle| (vehicle.id, vehicle.finish()))
        .collect();
    for (i, (a, a_steps)) in runs.iter().enumerate() {
        for (b, b_steps) in &runs[i + 1..] {
            let apart = time_of(a_steps, "entered") >= time_of(b_steps, "exited")
                || time_of(b_steps, "entered") >= time_of(a_steps, "exited");
            assert!(
                apart,
                "{a} and {b} inside together: {a_steps:?} {b_steps:?}"
            );
        }
    }
    runs
}

/// Zenoh retries a refused connection after 1 s, then 2 s, then every 4 s.
pub(crate) const DIAL_RETRY: u64 = 4_000;

#[test]
fn the_dialer_started_before_the_listener_waits_to_hear_it() {
    let port = free_port();
    let first = cross(1, &dial(port), &[]);
    std::thread::sleep(Duration::from_millis(50));
    let second = cross(2, &listen(port), &[]);
    all_through_apart(vec![first, second], DIAL_RETRY);
}

#[test]
fn the_listener_started_before_the_dialer_waits_to_hear_it() {
    let port = free_port();
    let first = cross(1, &listen(port), &[]);
    std::thread::sleep(Duration::from_millis(50));
    let second = cross(2, &dial(port), &[]);
    all_through_apart(vec![first, second], 0);
}

#[test]
fn a_third_vehicle_started_late_hears_the_others_before_it_goes() {
    // 1 listens; 2 dials 1; 3 dials 1 0.4 s later and finds 2 through 1 (gossip).
    let port = free_port();
    let one = cross(1, &listen(port), &[]);
    let two = cross(2, &dial(port), &[]);
    std::thread::sleep(Duration::from_millis(400));
    let three = cross(3, &dial(port), &[]);
    all_through_apart(vec![one, two, three], 0);
}

#[test]
fn vehicles_started_before_their_router_wait_for_it() {
    // Peers that reach each other only through the router. (A client refuses to start
    // with its router down: Zenoh's client mode gives up at once, with an error.)
    let port = free_port();
    let one = cross(1, &dial(port), &[]);
    let two = cross(2, &dial(port), &[]);
    std::thread::sleep(Duration::from_millis(500));
    let _router = Guard(router(port, &[]));
    all_through_apart(vec![one, two], DIAL_RETRY);
}

#[test]
fn clients_whose_router_restarts_as_they_ask_go_one_at_a_time() {
    let port = free_port();
    let mut first = Guard(router(port, &[]));
    std::thread::sleep(Duration::from_millis(500));
    // A beacon on the site, as a site has: with it, a claim whose CLEARED was lost in
    // the outage lapses (docs/protocol.md, "Cut off").
    let _beacon = bystander(
        &client_of(port)
            .iter()
            .map(String::as_str)
            .collect::<Vec<_>>(),
    );
    let one = cross(1, &client_of(port), &[]);
    let two = cross(2, &client_of(port), &[]);
    std::thread::sleep(Duration::from_millis(300));
    first.0.kill().expect("the router killed");
    let _ = first.0.wait();
    std::thread::sleep(Duration::from_millis(1_000));
    let _second = Guard(router(port, &[]));
    all_through_apart(vec![one, two], 1_000 + DIAL_RETRY);
}

#[test]
fn a_vehicle_alone_goes_after_alone_after_or_at_once_by_its_roster() {
    let alone = cross(1, &listen(free_port()), &["--alone-after", "2000"]);
    let steps = alone.finish();
    let waited = time_of(&steps, "entered") - time_of(&steps, "waiting");
    println!("alone: entered {waited} ms after asking");
    assert!((2_000..=3_500).contains(&waited), "{waited} ms: {steps:?}");
    let listed = cross(1, &listen(free_port()), &["--stations", "1"]);
    let steps = listed.finish();
    let waited = time_of(&steps, "entered") - time_of(&steps, "waiting");
    println!("alone by its roster: entered {waited} ms after asking");
    assert!(waited <= 1_000, "{waited} ms: {steps:?}");
}
