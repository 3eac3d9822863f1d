//! The watchdog, and stations that fall silent, freeze, crash or are cut off.

use super::*;

fn revocations(events: &[NegotiationEvent]) -> Vec<Revocation> {
    events
        .iter()
        .filter_map(|event| match event {
            NegotiationEvent::Revoked { cause, .. } => Some(*cause),
            _ => None,
        })
        .collect()
}

/// A vehicle held at the line with the supervisor's grant; the supervisor freezes at 600 ms.
fn supervisor_freezes(config: &NegotiationConfig, commit: bool) -> Site {
    let mut site = Site::new(&[1, BEACON.0], config);
    site.held[0] = true;
    site.request(0, ask(0, Direction::Straight, 1));
    site.run_until(600);
    assert_eq!(site.nodes[0].status(), Status::Granted);
    if commit {
        site.nodes[0].commit(ms(600));
    }
    site.crashed[1] = true;
    site
}

#[test]
fn the_watchdog_takes_a_grant_back_within_three_intervals_of_supervisor_silence() {
    let config = NegotiationConfig::new(Policy::Supervisor([(INTERSECTION, BEACON)].into()));
    let mut site = supervisor_freezes(&config, false);
    // Its last answer came at most 100 ms before the freeze; the limit is 300 ms.
    site.run_until(790);
    assert_eq!(site.nodes[0].status(), Status::Granted, "not before 200 ms");
    site.run_until(910);
    assert_eq!(site.nodes[0].status(), Status::Waiting, "by 310 ms");
    assert_eq!(revocations(&site.events[0]), [Revocation::Silent(BEACON)]);
    assert!(
        site.nodes[0].entered(ms(910)).is_err(),
        "the fail-safe rule holds"
    );
    // The supervisor thaws, still holding the grant: the vehicle, having heard no one for
    // longer than a listen window, listens one again, and is granted again.
    site.crashed[1] = false;
    site.run_until(1_500);
    assert_eq!(site.nodes[0].status(), Status::Granted);
    assert_eq!(revocations(&site.events[0]).len(), 1);

    // The control: without the watchdog the grant stays through the silence.
    let off = NegotiationConfig {
        watchdog_periods: None,
        ..config
    };
    let mut site = supervisor_freezes(&off, false);
    site.run_until(2_000);
    assert_eq!(site.nodes[0].status(), Status::Granted);
    assert!(revocations(&site.events[0]).is_empty());
}

#[test]
fn a_committed_grant_is_not_taken_back() {
    let config = NegotiationConfig::new(Policy::Supervisor([(INTERSECTION, BEACON)].into()));
    let mut site = supervisor_freezes(&config, true);
    site.run_until(2_000);
    assert_eq!(site.nodes[0].status(), Status::Granted);
    assert!(revocations(&site.events[0]).is_empty());
    site.nodes[0].entered(ms(2_000)).unwrap();
}

/// Stations 1 (priority 5) and 2 (priority 1) ask together at a free intersection, with
/// or without a bystander heard; at 600 ms, 1 is granted and holds its grant before the
/// zone, and 2 waits behind it.
fn one_held_one_waiting(
    config: &NegotiationConfig,
    bystander: bool,
) -> (Site, [CrossingRequest; 2]) {
    let mut site = Site::new(&[1, 2], config);
    site.bystander = bystander.then_some(BYSTANDER);
    site.held[0] = true;
    let requests = [
        ask(0, Direction::Straight, 5),
        ask(1, Direction::Straight, 1),
    ];
    site.request(0, requests[0]);
    site.request(1, requests[1]);
    site.run_until(600);
    assert_eq!(site.nodes[0].status(), Status::Granted, "it ranks first");
    assert_eq!(site.nodes[1].status(), Status::Waiting);
    (site, requests)
}

#[test]
fn a_silent_contender_costs_the_grant_until_its_claim_lapses_then_rejoins_cleanly() {
    let (mut site, requests) = one_held_one_waiting(&NegotiationConfig::default(), true);
    site.crashed[1] = true;
    site.run_until(910);
    assert_eq!(site.nodes[0].status(), Status::Waiting);
    assert_eq!(
        revocations(&site.events[0]),
        [Revocation::Silent(StationId(2))]
    );
    // Station 2's last REQUEST went out at most 100 ms before the freeze; the lease is 1 s.
    site.run_until(1_490);
    assert_eq!(
        site.nodes[0].status(),
        Status::Waiting,
        "its claim still lives"
    );
    // It lapses on the first message heard after that (the bystander's, every 100 ms).
    site.run_until(1_720);
    assert_eq!(site.nodes[0].status(), Status::Granted, "its claim lapsed");
    // Station 2 thaws: it kept its promise, and station 1 keeps the grant.
    site.crashed[1] = false;
    site.run_until(2_000);
    assert_eq!(site.nodes[0].status(), Status::Granted);
    assert_eq!(site.nodes[1].status(), Status::Waiting);
    site.held[0] = false;
    site.run_until(4_000);
    let order: Vec<usize> = site.crossings().iter().map(|c| c.0).collect();
    assert_eq!(order, [0, 1]);
    site.assert_exclusive(&requests, &ConflictTable::All);
    assert_eq!(revocations(&site.events[0]).len(), 1);
}

#[test]
fn a_watchdog_of_one_interval_or_past_the_lease_is_refused() {
    for periods in [0, 1, 10, 11] {
        let config = NegotiationConfig {
            watchdog_periods: Some(periods),
            ..NegotiationConfig::default()
        };
        assert_eq!(config.validate(), Err(NegotiationConfigError::Watchdog));
    }
    for periods in [None, Some(2), Some(9)] {
        let config = NegotiationConfig {
            watchdog_periods: periods,
            ..NegotiationConfig::default()
        };
        assert_eq!(config.validate(), Ok(()));
    }
}

#[test]
fn a_vehicle_frozen_with_a_grant_gives_it_back_when_it_thaws_and_listens_again() {
    let config = NegotiationConfig::new(Policy::Supervisor([(INTERSECTION, BEACON)].into()));
    let mut site = Site::new(&[1, BEACON.0], &config);
    site.held[0] = true;
    site.request(0, ask(0, Direction::Straight, 1));
    site.run_until(600);
    assert_eq!(site.nodes[0].status(), Status::Granted);
    site.crashed[0] = true;
    site.run_until(1_100);
    site.crashed[0] = false;
    site.run_until(1_110);
    assert_eq!(
        site.nodes[0].status(),
        Status::Waiting,
        "its picture is stale"
    );
    assert_eq!(revocations(&site.events[0]), [Revocation::Stalled]);
    // It listens a whole window again before it may be granted.
    site.run_until(1_390);
    assert_eq!(site.nodes[0].status(), Status::Waiting);
    site.run_until(1_600);
    assert_eq!(site.nodes[0].status(), Status::Granted);
}

#[test]
fn a_grant_given_across_a_partition_yields_to_a_conflicting_vehicle_inside() {
    let config = NegotiationConfig::default();
    let mut site = Site::new(&[1, 2], &config);
    let requests = [
        ask(0, Direction::Straight, 1),
        ask(1, Direction::Straight, 1),
    ];
    site.held = vec![true, true];
    // A partition between the two, each hearing the rest of the site (a beacon): after
    // hearing it for a lease, each is granted alone (case 2 of the guarantee).
    site.bystander = Some(BYSTANDER);
    site.lose = |_| true;
    site.request(0, requests[0]);
    site.request(1, requests[1]);
    site.run_until(1_500);
    assert!(site.nodes.iter().all(|n| n.status() == Status::Granted));
    site.held[0] = false;
    site.run_until(1_520);
    assert_eq!(site.nodes[0].status(), Status::Crossing);
    site.lose = |_| false; // healed
    site.run_until(1_700);
    assert_eq!(site.nodes[1].status(), Status::Waiting);
    assert_eq!(
        revocations(&site.events[1]),
        [Revocation::Inside(StationId(1))]
    );
    site.held[1] = false;
    site.run_until(4_000);
    let order: Vec<usize> = site.crossings().iter().map(|c| c.0).collect();
    assert_eq!(order, [0, 1]);
    site.assert_exclusive(&requests, &ConflictTable::All);
}

/// Stations 1 and 2 at a free intersection: 1 is granted and holds its grant before the
/// zone, 2 waits behind it; then 1 crashes, at 600 ms.
fn a_holder_that_crashes_with_2_waiting(config: &NegotiationConfig) -> Site {
    let (mut site, _) = one_held_one_waiting(config, false);
    site.crashed[0] = true;
    site
}

#[test]
fn a_station_that_hears_no_one_keeps_a_silent_claim_and_waits() {
    // Station 2 then hears no one at all, as when its own link is down: it cannot tell
    // station 1's silence from its own deafness, so station 1's claim stands.
    let mut site = a_holder_that_crashes_with_2_waiting(&NegotiationConfig::default());
    site.run_until(5_000);
    assert_eq!(
        site.nodes[1].status(),
        Status::Waiting,
        "no evidence: it waits"
    );
    // Another station is heard: reception works, so station 1's silence means it is gone,
    // once station 2 has heard the site again for a lease (its links may come back one
    // by one), which lets a refresh of station 1 come in, had it been there.
    site.bystander = Some(BYSTANDER);
    site.run_until(5_900);
    assert_eq!(site.nodes[1].status(), Status::Waiting, "it listens again");
    site.run_until(6_300);
    assert_eq!(site.nodes[1].status(), Status::Crossing);
    // The control: without the rule, the claim lapses a lease after the crash.
    let config = NegotiationConfig {
        lapse_needs_evidence: false,
        ..NegotiationConfig::default()
    };
    let mut site = a_holder_that_crashes_with_2_waiting(&config);
    site.run_until(1_800);
    assert_eq!(site.nodes[1].status(), Status::Crossing);
}

#[test]
fn only_a_station_heard_after_the_lease_ran_out_lapses_a_claim() {
    // The bystander is heard until 900 ms, after station 1's last REQUEST but before its
    // lease ran out (by 1 600 ms): that shows reception worked then, not that station 1
    // would have been heard since. Station 2 keeps waiting.
    let mut site = a_holder_that_crashes_with_2_waiting(&NegotiationConfig::default());
    site.bystander = Some(BYSTANDER);
    site.run_until(900);
    site.bystander = None;
    site.run_until(5_000);
    assert_eq!(site.nodes[1].status(), Status::Waiting);
}

#[test]
fn a_holder_heard_by_other_messages_but_no_longer_claiming_lapses() {
    // Station 1's ENDs were lost and it went on elsewhere: its CAMs are still heard. A
    // holder refreshes its claim every interval, so being heard without a refresh ends it,
    // on a site of two stations too.
    let mut site = a_holder_that_crashes_with_2_waiting(&NegotiationConfig::default());
    site.bystander = Some(StationId(1));
    site.run_until(1_800);
    assert_eq!(site.nodes[1].status(), Status::Crossing);
}

#[test]
fn after_an_outage_a_waiting_station_listens_again_before_a_claim_lapses() {
    // Station 1 holds its grant before the zone and station 2 waits; the network is down,
    // the bystander cut off too. When it comes back, the bystander is heard 50 ms before
    // station 1's refreshes get through: station 1's claim, silent past its lease, would
    // lapse on it, yet station 1 is there and granted. After 1.5 s, station 2 still hears
    // the site (no silence of two leases): only the re-listen keeps it waiting; after 3 s
    // it must also hear the site again for a lease.
    for outage_end in [2_100, 3_600] {
        let (mut site, requests) = one_held_one_waiting(&NegotiationConfig::default(), true);
        site.cut = true;
        site.bystander = None;
        site.run_until(outage_end);
        assert_eq!(site.nodes[1].status(), Status::Waiting, "cut off, it waits");
        site.bystander = Some(BYSTANDER);
        site.run_until(outage_end + 50);
        site.cut = false;
        site.run_until(outage_end + 1_400);
        assert_eq!(site.nodes[0].status(), Status::Granted, "it kept its grant");
        assert_eq!(
            site.nodes[1].status(),
            Status::Waiting,
            "{outage_end}: it heard station 1 again"
        );
        site.held[0] = false;
        site.run_until(outage_end + 3_400);
        let order: Vec<usize> = site.crossings().iter().map(|c| c.0).collect();
        assert_eq!(order, [0, 1]);
        site.assert_exclusive(&requests, &ConflictTable::All);
    }
}

#[test]
fn a_grant_gone_stale_while_the_station_did_not_run_is_not_entered_on() {
    // Granted alone, then nothing runs for 2 s (a frozen process); the first thing the
    // thawed application does is to enter. The grant is taken back instead.
    let mut site = Site::new(&[1], &NegotiationConfig::default());
    site.held[0] = true;
    site.request(0, ask(0, Direction::Straight, 1));
    site.run_until(600);
    assert_eq!(site.nodes[0].status(), Status::Granted);
    assert_eq!(
        site.nodes[0].entered(ms(2_600)),
        Err(NegotiationError::NotGranted)
    );
    site.collect(0);
    assert_eq!(revocations(&site.events[0]), [Revocation::Stalled]);
}
