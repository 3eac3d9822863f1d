//! Stations that must first hear the site (docs/protocol.md, "Hearing the site"): deaf at
//! the start, with links that come up late or one by one, alone, with a roster, and a
//! supervisor that restarts.

use super::*;

/// A site of stations that know no roster, as on a site that does not list its vehicles.
fn unlisted_site(ids: &[u32], config: &NegotiationConfig) -> Site {
    let mut site = Site::new(ids, config);
    site.nodes = ids.iter().map(|&id| unlisted(id, config)).collect();
    site
}

/// Whether two of the site's crossings overlapped in time.
fn overlapped(site: &Site) -> bool {
    let crossings = site.crossings();
    crossings
        .iter()
        .enumerate()
        .any(|(i, a)| crossings[i + 1..].iter().any(|b| a.1 < b.2 && b.1 < a.2))
}

fn pair() -> [CrossingRequest; 2] {
    [
        ask(0, Direction::Straight, 1),
        ask(1, Direction::Straight, 1),
    ]
}

/// Two vehicles whose links come up at 3 s (a dialer started before the listener).
fn deaf_until_3_s(config: &NegotiationConfig) -> Site {
    let mut site = unlisted_site(&[1, 2], config);
    site.links_up = vec![3_000, 3_000];
    let requests = pair();
    site.request(0, requests[0]);
    site.request(1, requests[1]);
    site
}

#[test]
fn vehicles_deaf_at_the_start_wait_until_they_have_heard_each_other_for_a_lease() {
    let mut site = deaf_until_3_s(&NegotiationConfig::default());
    site.run_until(3_000);
    assert!(site.crossings().is_empty(), "deaf, no one goes");
    site.run_until(3_950);
    assert!(site.crossings().is_empty(), "hearing for less than a lease");
    site.run_until(8_000);
    let crossings = site.crossings();
    assert_eq!(crossings.len(), 2, "{crossings:?}");
    assert!(crossings[0].1 >= 4_000, "{crossings:?}");
    site.assert_exclusive(&pair(), &ConflictTable::All);

    // The control, the rule off: each takes the silence for consent, and both go in.
    let off = NegotiationConfig {
        hearing: None,
        ..NegotiationConfig::default()
    };
    let mut site = deaf_until_3_s(&off);
    site.run_until(1_000);
    assert!(overlapped(&site), "{:?}", site.crossings());
}

#[test]
fn a_vehicle_whose_links_come_up_late_hears_the_one_inside_before_it_goes() {
    // Vehicle 1 hears the site (a beacon) from the start, is granted after a lease and
    // stays inside 1.5 s; vehicle 2 asks at once, but its links come up only at 1.2 s.
    let mut site = unlisted_site(&[1, 2], &NegotiationConfig::default());
    site.bystander = Some(BYSTANDER);
    site.inside_ms = 1_500;
    site.links_up = vec![0, 1_200];
    let requests = pair();
    site.request(0, requests[0]);
    site.request(1, requests[1]);
    site.run_until(8_000);
    let crossings = site.crossings();
    assert_eq!(crossings.len(), 2, "{crossings:?}");
    assert_eq!(crossings[0].0, 0, "{crossings:?}");
    assert!(crossings[1].1 >= crossings[0].2, "{crossings:?}");
}

#[test]
fn links_that_come_up_one_by_one_within_a_lease_hide_no_contender() {
    // A peer mesh: vehicles 2 and 3 hear the beacon at once, but the link between them
    // comes up only at 900 ms. Both ask at once.
    let config = NegotiationConfig::default();
    let run = |config: &NegotiationConfig| {
        let mut site = unlisted_site(&[2, 3], config);
        site.bystander = Some(BYSTANDER);
        site.pair_up = vec![((0, 1), 900)];
        let requests = pair();
        site.request(0, requests[0]);
        site.request(1, requests[1]);
        site.run_until(8_000);
        site
    };
    let site = run(&config);
    assert_eq!(site.crossings().len(), 2, "{:?}", site.crossings());
    assert!(!overlapped(&site), "{:?}", site.crossings());

    // The control: a station that goes as soon as it hears anyone lets 2 and 3, hidden
    // from each other, in together.
    let hasty = NegotiationConfig {
        hearing: Some(Duration::ZERO),
        ..config
    };
    assert!(overlapped(&run(&hasty)), "{:?}", run(&hasty).crossings());
}

#[test]
fn a_vehicle_alone_goes_after_alone_after_and_never_without_it() {
    let mut site = unlisted_site(&[1], &NegotiationConfig::default());
    site.request(0, ask(0, Direction::Straight, 1));
    site.run_until(9_900);
    assert_eq!(site.nodes[0].status(), Status::Waiting, "not before 10 s");
    site.run_until(10_100);
    assert_eq!(site.nodes[0].status(), Status::Crossing, "alone after 10 s");

    let waits = NegotiationConfig {
        alone_after: None,
        ..NegotiationConfig::default()
    };
    let mut site = unlisted_site(&[1], &waits);
    site.request(0, ask(0, Direction::Straight, 1));
    site.run_until(30_000);
    assert_eq!(site.nodes[0].status(), Status::Waiting);
}

#[test]
fn a_roster_lets_a_vehicle_go_once_everyone_on_it_is_heard() {
    let roster = |ids: &[u32]| NegotiationConfig {
        roster: Some(ids.iter().map(|&id| StationId(id)).collect()),
        ..NegotiationConfig::default()
    };
    // Alone by the roster: at the end of the listen window.
    let mut site = unlisted_site(&[1], &roster(&[1]));
    site.request(0, ask(0, Direction::Straight, 1));
    site.run_until(310);
    assert_eq!(site.nodes[0].status(), Status::Crossing);
    // Both on the roster heard: no lease of hearing to wait for.
    let first_entry = |config: &NegotiationConfig| {
        let mut site = unlisted_site(&[1, 2], config);
        let requests = pair();
        site.request(0, requests[0]);
        site.request(1, requests[1]);
        site.run_until(5_000);
        site.assert_exclusive(&requests, &ConflictTable::All);
        site.crossings()[0].1
    };
    assert!(first_entry(&roster(&[1, 2])) <= 400);
    // Station 3 on the roster is never heard: absent only after a lease of hearing the
    // others.
    let entry = first_entry(&roster(&[1, 2, 3]));
    assert!((1_000..=1_400).contains(&entry), "{entry}");
}

#[test]
fn a_supervisor_that_restarts_grants_no_one_while_a_vehicle_is_inside() {
    let policy = Policy::Supervisor([(INTERSECTION, BEACON)].into());
    for hearing in [NegotiationConfig::new(policy.clone()).hearing, None] {
        let config = NegotiationConfig {
            hearing,
            ..NegotiationConfig::new(policy.clone())
        };
        let mut site = Site::new(&[1, 2, BEACON.0], &config);
        site.inside_ms = 3_000;
        let requests = pair();
        site.request(0, requests[0]);
        site.run_until(1_600);
        assert_eq!(site.nodes[0].status(), Status::Crossing, "{hearing:?}");
        // The supervisor restarts: it has no memory of the grant it gave.
        site.nodes[2] = unlisted(BEACON.0, &config);
        site.run_until(1_700);
        site.request(1, requests[1]);
        site.run_until(10_000);
        let crossings = site.crossings();
        assert_eq!(crossings.len(), 2, "{hearing:?}: {crossings:?}");
        assert!(
            crossings[1].1 >= crossings[0].2,
            "{hearing:?}: {crossings:?}"
        );
    }
}
