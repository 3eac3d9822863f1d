use super::*;
use crate::codes::Direction;
use crate::ids::EntryArm;
use core::time::Duration;
use nalgebra::Point2;

const INTERSECTION: IntersectionId = IntersectionId(1);
const BEACON: StationId = StationId(100);
const BYSTANDER: StationId = StationId(200);

fn ms(millis: u64) -> Timestamp {
    Timestamp(millis)
}

fn maneuver(arm: u8, direction: Direction) -> ManeuverContainer {
    ManeuverContainer {
        id_intersection: INTERSECTION,
        direction,
        entry_arm: EntryArm(arm),
    }
}

fn ask(arm: u8, direction: Direction, priority: u8) -> CrossingRequest {
    CrossingRequest {
        maneuver: maneuver(arm, direction),
        priority: TaskPriority(priority),
        urgency: Urgency(0),
        eta: Eta::new(0).unwrap(),
    }
}

/// Wakes `node` every 100 ms over `span`, as a runtime does (a longer gap is a stall).
fn tick(node: &mut Negotiator, span: core::ops::RangeInclusive<u64>) {
    for t in span.step_by(100) {
        node.handle_timeout(ms(t));
    }
}

/// A station of these tests, which are about stations that hear each other: one whose
/// configuration names no roster knows itself alone (and is granted without waiting to
/// hear the site); the stations of a [`Site`] know each other (hearing.rs has the tests of
/// stations that must first hear the site).
fn negotiator(id: u32, config: &NegotiationConfig) -> Negotiator {
    let mut config = config.clone();
    config
        .roster
        .get_or_insert_with(|| BTreeSet::from([StationId(id)]));
    unlisted(id, &config)
}

/// A station with `config` as it is.
fn unlisted(id: u32, config: &NegotiationConfig) -> Negotiator {
    let here = Position::from_metres(Point2::new(f64::from(id), 0.0)).unwrap();
    let station_type = if StationId(id) == BEACON {
        StationType::Beacon
    } else {
        StationType::Iav
    };
    Negotiator::new(config.clone(), StationId(id), station_type, here).unwrap()
}

/// Vehicles (and maybe a supervisor) on a broadcast medium with 5 ms of delay, in 10 ms
/// steps; a vehicle enters as soon as it is granted and stays inside 500 ms.
struct Site {
    nodes: Vec<Negotiator>,
    /// Messages in flight: when they arrive, and at which node.
    in_flight: Vec<(u64, usize, Message)>,
    /// Random loss and delay per copy, from a seeded generator.
    link: Link,
    now: u64,
    /// When each node entered, and when it left, per crossing.
    inside: Vec<Vec<(u64, Option<u64>)>>,
    /// Frozen: neither hears nor sends nor runs its timers (a SIGSTOP); may thaw.
    crashed: Vec<bool>,
    /// Held before the zone: granted, it does not enter.
    held: Vec<bool>,
    /// A station heard every 100 ms (its CAMs) by every node not crashed: evidence that
    /// their reception works.
    bystander: Option<StationId>,
    /// The network between the nodes is down: what they send is lost.
    cut: bool,
    /// When each node's links come up: before, it hears no one (the bystander neither) and
    /// no one hears it.
    links_up: Vec<u64>,
    /// Pairs of nodes whose link between them comes up later, and when.
    pair_up: Vec<((usize, usize), u64)>,
    /// How long a vehicle stays inside.
    inside_ms: u64,
    lose: fn(&Message) -> bool,
    events: Vec<Vec<NegotiationEvent>>,
}

impl Site {
    fn new(ids: &[u32], config: &NegotiationConfig) -> Self {
        let mut config = config.clone();
        config
            .roster
            .get_or_insert_with(|| ids.iter().map(|&id| StationId(id)).collect());
        Self {
            nodes: ids.iter().map(|&id| negotiator(id, &config)).collect(),
            in_flight: Vec::new(),
            link: Link::perfect(),
            now: 0,
            inside: vec![Vec::new(); ids.len()],
            crashed: vec![false; ids.len()],
            held: vec![false; ids.len()],
            bystander: None,
            cut: false,
            links_up: vec![0; ids.len()],
            pair_up: Vec::new(),
            inside_ms: 500,
            lose: |_| false,
            events: vec![Vec::new(); ids.len()],
        }
    }

    fn request(&mut self, node: usize, request: CrossingRequest) -> RequestId {
        let id = self.nodes[node].request(ms(self.now), request).unwrap();
        self.collect(node);
        id
    }

    fn collect(&mut self, node: usize) {
        while let Some(message) = self.nodes[node].poll_transmit() {
            if (self.lose)(&message) {
                continue;
            }
            for to in (0..self.nodes.len()).filter(|&to| to != node) {
                if !self.linked(node, to) {
                    continue;
                }
                if let Some(delay) = self.link.delay() {
                    self.in_flight.push((self.now + delay, to, message.clone()));
                }
            }
        }
        while let Some(event) = self.nodes[node].poll_event() {
            self.events[node].push(event);
        }
    }

    /// Whether `from` and `to` hear each other now.
    fn linked(&self, from: usize, to: usize) -> bool {
        let up = self.links_up[from].max(self.links_up[to]);
        let pair = self
            .pair_up
            .iter()
            .filter(|((a, b), _)| (*a, *b) == (from, to) || (*b, *a) == (from, to))
            .map(|(_, at)| *at);
        self.now >= pair.fold(up, u64::max)
    }

    fn run_until(&mut self, until: u64) {
        while self.now < until {
            self.now += 10;
            let now = ms(self.now);
            let (mut due, later): (Vec<_>, Vec<_>) = self
                .in_flight
                .drain(..)
                .partition(|(at, _, _)| *at <= self.now);
            self.in_flight = later;
            due.sort_by_key(|(at, _, _)| *at); // random delays reorder
            for (_, to, message) in due {
                if self.crashed[to] || self.cut {
                    continue;
                }
                match &message {
                    Message::Mcm(mcm) => self.nodes[to].handle_mcm(now, mcm),
                    Message::AckMcm(ack) => self.nodes[to].handle_ack(now, ack),
                    _ => {}
                }
                self.collect(to);
            }
            for node in 0..self.nodes.len() {
                if self.crashed[node] {
                    continue;
                }
                if let Some(bystander) = self.bystander
                    && self.now.is_multiple_of(100)
                    && self.now >= self.links_up[node]
                {
                    self.nodes[node].heard_from(now, bystander);
                }
                self.nodes[node].handle_timeout(now);
                self.drive(node);
                self.collect(node);
            }
        }
    }

    /// The vehicle's side: enter when granted, leave `inside_ms` later.
    fn drive(&mut self, node: usize) {
        let now = ms(self.now);
        match self.nodes[node].status() {
            Status::Granted if !self.held[node] => {
                self.nodes[node].entered(now).unwrap();
                self.inside[node].push((self.now, None));
            }
            Status::Crossing => {
                let (entered, _) = *self.inside[node].last().unwrap();
                if self.now >= entered + self.inside_ms {
                    self.nodes[node].exited(now).unwrap();
                    self.inside[node].last_mut().unwrap().1 = Some(self.now);
                }
            }
            Status::Idle | Status::Waiting | Status::Granted => {}
        }
    }

    /// Every crossing as (node, entered, left), in order of entry.
    fn crossings(&self) -> Vec<(usize, u64, u64)> {
        let mut all: Vec<(usize, u64, u64)> = self
            .inside
            .iter()
            .enumerate()
            .flat_map(|(node, spans)| {
                spans
                    .iter()
                    .map(move |&(entered, left)| (node, entered, left.unwrap_or(u64::MAX)))
            })
            .collect();
        all.sort_by_key(|&(_, entered, _)| entered);
        all
    }

    /// Asserts that no two conflicting vehicles were inside at once.
    fn assert_exclusive(&self, requests: &[CrossingRequest], table: &ConflictTable) {
        let crossings = self.crossings();
        for (i, a) in crossings.iter().enumerate() {
            for b in &crossings[i + 1..] {
                let overlap = a.1 < b.2 && b.1 < a.2;
                let conflict = table.conflicts(&requests[a.0].maneuver, &requests[b.0].maneuver);
                assert!(
                    !(overlap && conflict),
                    "{a:?} and {b:?} were inside together"
                );
            }
        }
    }
}

/// Loss and delay per message copy: SplitMix64 from a seed.
struct Link {
    state: u64,
    loss: f64,
    max_jitter: u64,
}

impl Link {
    /// 5 ms, nothing lost.
    fn perfect() -> Self {
        Self {
            state: 0,
            loss: 0.0,
            max_jitter: 0,
        }
    }

    fn next(&mut self) -> u64 {
        self.state = self.state.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.state;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^ (z >> 31)
    }

    /// The delay of one copy, or `None` if it is lost.
    fn delay(&mut self) -> Option<u64> {
        let draw = (self.next() >> 11) as f64 / (1u64 << 53) as f64;
        if draw < self.loss {
            return None;
        }
        Some(5 + self.next() % (self.max_jitter + 1))
    }
}

#[test]
fn two_simultaneous_requests_one_goes_first_the_same_everywhere_the_other_right_after() {
    let config = NegotiationConfig::default();
    let mut site = Site::new(&[1, 2], &config);
    let requests = [
        ask(0, Direction::Straight, 3),
        ask(1, Direction::Straight, 3),
    ];
    site.request(0, requests[0]);
    site.request(1, requests[1]);
    site.run_until(3_000);
    let crossings = site.crossings();
    assert_eq!(crossings.len(), 2);
    // Equal priority: the lower station id goes first, once the listen window is over.
    assert_eq!(crossings[0].0, 0);
    assert!((300..=320).contains(&crossings[0].1), "{crossings:?}");
    // The other follows within a few retransmissions of the CLEARED.
    assert_eq!(crossings[1].0, 1);
    assert!(crossings[1].1 >= crossings[0].2 && crossings[1].1 <= crossings[0].2 + 50);
    site.assert_exclusive(&requests, &ConflictTable::All);
    assert_eq!(site.nodes[0].status(), Status::Idle);
    assert_eq!(site.nodes[1].status(), Status::Idle);
}

#[test]
fn a_higher_task_priority_goes_first_whoever_asked_first() {
    let config = NegotiationConfig::default();
    let mut site = Site::new(&[1, 2], &config);
    let requests = [ask(0, Direction::Left, 1), ask(2, Direction::Straight, 9)];
    site.request(0, requests[0]);
    site.run_until(100);
    site.request(1, requests[1]);
    site.run_until(3_000);
    let order: Vec<usize> = site.crossings().iter().map(|c| c.0).collect();
    assert_eq!(order, [1, 0]);
    site.assert_exclusive(&requests, &ConflictTable::All);
}

#[test]
fn under_strong_cooperation_priorities_do_not_count() {
    let config = NegotiationConfig::new(Policy::StrongCooperation);
    let mut site = Site::new(&[1, 2], &config);
    let requests = [ask(0, Direction::Left, 1), ask(2, Direction::Straight, 9)];
    site.request(0, requests[0]);
    site.request(1, requests[1]);
    site.run_until(3_000);
    let order: Vec<usize> = site.crossings().iter().map(|c| c.0).collect();
    assert_eq!(order, [0, 1]);
    site.assert_exclusive(&requests, &ConflictTable::All);
}

#[test]
fn under_strong_cooperation_urgency_counts_before_the_station_id() {
    // Urgency is how long a vehicle has waited: it must lift a high id over a low one, or
    // a stream of low ids would starve it.
    let config = NegotiationConfig::new(Policy::StrongCooperation);
    let mut site = Site::new(&[1, 2], &config);
    let urgent = CrossingRequest {
        urgency: Urgency(3),
        ..ask(2, Direction::Straight, 0)
    };
    let requests = [ask(0, Direction::Left, 9), urgent];
    site.request(0, requests[0]);
    site.request(1, requests[1]);
    site.run_until(3_000);
    let order: Vec<usize> = site.crossings().iter().map(|c| c.0).collect();
    assert_eq!(order, [1, 0]);
    site.assert_exclusive(&requests, &ConflictTable::All);
}

#[test]
fn four_robots_from_four_arms_all_cross_and_never_two_conflicting_inside() {
    let config = NegotiationConfig {
        default_conflicts: ConflictTable::four_way(),
        ..NegotiationConfig::default()
    };
    let mut site = Site::new(&[1, 2, 3, 4], &config);
    // Stations 1 and 2 come from east and west, 3 and 4 from north and south.
    let requests = [0, 2, 1, 3].map(|arm| ask(arm, Direction::Straight, 5));
    for (node, request) in requests.iter().enumerate() {
        site.request(node, *request);
    }
    site.run_until(5_000);
    let crossings = site.crossings();
    assert_eq!(crossings.len(), 4, "{crossings:?}");
    site.assert_exclusive(&requests, &ConflictTable::four_way());
    // Opposite straights do not conflict: east–west cross together, then north–south.
    assert_eq!(crossings[0].1, crossings[1].1, "{crossings:?}");
    assert_eq!(crossings[2].1, crossings[3].1, "{crossings:?}");
    let pair: BTreeSet<usize> = [crossings[0].0, crossings[1].0].into();
    assert_eq!(pair, [0, 1].into());
    assert!(crossings[2].1 >= crossings[0].2);
    // With everything conflicting (the default), they cross one at a time, in id order.
    let mut site = Site::new(&[1, 2, 3, 4], &NegotiationConfig::default());
    for (node, request) in requests.iter().enumerate() {
        site.request(node, *request);
    }
    site.run_until(5_000);
    let order: Vec<usize> = site.crossings().iter().map(|c| c.0).collect();
    assert_eq!(order, [0, 1, 2, 3]);
    site.assert_exclusive(&requests, &ConflictTable::All);
}

#[test]
fn a_claim_that_does_not_conflict_may_be_inside_alongside_and_no_other() {
    let four_way = NegotiationConfig {
        default_conflicts: ConflictTable::four_way(),
        ..NegotiationConfig::default()
    };
    // Station 1 straight from the south; 2 straight from the north (alongside), 3 from
    // the east (across its way), 4 asks nothing.
    let mut site = Site::new(&[1, 2, 3, 4], &four_way);
    site.request(0, ask(3, Direction::Straight, 0));
    site.request(1, ask(1, Direction::Straight, 0));
    site.request(2, ask(0, Direction::Straight, 0));
    site.run_until(100);
    let now = ms(site.now);
    let own = &site.nodes[0];
    assert!(own.crosses_alongside(StationId(2), now));
    assert!(!own.crosses_alongside(StationId(3), now));
    assert!(!own.crosses_alongside(StationId(4), now));
    // A station asking nothing has no one alongside.
    assert!(!site.nodes[3].crosses_alongside(StationId(2), now));
    // Where everything conflicts, no one is.
    let mut site = Site::new(&[1, 2], &NegotiationConfig::default());
    site.request(0, ask(3, Direction::Straight, 0));
    site.request(1, ask(1, Direction::Straight, 0));
    site.run_until(100);
    assert!(!site.nodes[0].crosses_alongside(StationId(2), ms(site.now)));
}

#[test]
fn with_every_ack_lost_nobody_enters() {
    let config = NegotiationConfig::default();
    let mut site = Site::new(&[1, 2, 3], &config);
    site.lose = |message| matches!(message, Message::AckMcm(_));
    for node in 0..3 {
        site.request(node, ask(node as u8, Direction::Straight, 1));
    }
    site.run_until(5_000);
    assert!(site.crossings().is_empty());
    assert!(site.nodes.iter().all(|n| n.status() == Status::Waiting));
}

#[test]
fn when_the_holder_crashes_the_others_cross_once_its_lease_runs_out() {
    let config = NegotiationConfig::default();
    let mut site = Site::new(&[1, 2], &config);
    site.bystander = Some(BYSTANDER);
    site.request(0, ask(0, Direction::Straight, 1));
    site.request(1, ask(1, Direction::Straight, 1));
    site.run_until(400);
    assert_eq!(site.nodes[0].status(), Status::Crossing);
    site.crashed[0] = true; // silent from now on, inside
    let crash = site.now;
    site.run_until(3_000);
    let crossings = site.crossings();
    let second = crossings
        .iter()
        .find(|c| c.0 == 1)
        .expect("station 2 crossed");
    // Its last CROSSING went out at most 100 ms before the crash; the lease is 1 s.
    assert!(
        second.1 >= crash + 900 && second.1 <= crash + 1_100,
        "{crossings:?}, crash at {crash}"
    );
}

#[test]
fn a_supervisor_grants_one_conflicting_vehicle_at_a_time_by_rank() {
    let config = NegotiationConfig::new(Policy::Supervisor([(INTERSECTION, BEACON)].into()));
    let mut site = Site::new(&[1, 2, 3, BEACON.0], &config);
    let requests = [
        ask(0, Direction::Straight, 1),
        ask(1, Direction::Left, 5),
        ask(2, Direction::Right, 3),
    ];
    // The vehicles answer nobody: only the supervisor's accept counts.
    for (node, request) in requests.iter().enumerate() {
        site.request(node, *request);
    }
    site.run_until(5_000);
    let order: Vec<usize> = site.crossings().iter().map(|c| c.0).collect();
    assert_eq!(order, [1, 2, 0], "by task priority");
    site.assert_exclusive(&requests, &ConflictTable::All);
    // Without the supervisor nobody is granted.
    let mut site = Site::new(&[1, 2], &config);
    site.request(0, requests[0]);
    site.run_until(2_000);
    assert_eq!(site.nodes[0].status(), Status::Waiting);
}

#[test]
fn the_fail_safe_rule_and_the_application_calls() {
    let config = NegotiationConfig {
        request_timeout: Some(Duration::from_secs(2)),
        ..NegotiationConfig::default()
    };
    let mut site = Site::new(&[1, 2], &config);
    let now = ms(0);
    assert_eq!(
        site.nodes[0].entered(now),
        Err(NegotiationError::NotGranted)
    );
    assert_eq!(
        site.nodes[0].exited(now),
        Err(NegotiationError::NotCrossing)
    );
    assert_eq!(site.nodes[0].cancel(now), Err(NegotiationError::Idle));
    let request_id = site.request(0, ask(0, Direction::Straight, 1));
    assert_eq!(
        site.nodes[0].entered(now),
        Err(NegotiationError::NotGranted)
    );
    assert_eq!(
        site.nodes[0].request(now, ask(0, Direction::Straight, 1)),
        Err(NegotiationError::Busy)
    );
    assert_eq!(
        site.events[0],
        [NegotiationEvent::Waiting {
            intersection: INTERSECTION,
            request_id
        }]
    );
    // A contender whose answers never arrive: after 2 s the request is given up.
    site.lose = |message| matches!(message, Message::AckMcm(_));
    site.request(1, ask(1, Direction::Straight, 1));
    site.run_until(2_500);
    assert_eq!(
        site.events[0].last(),
        Some(&NegotiationEvent::Cancelled {
            intersection: INTERSECTION,
            request_id
        })
    );
    assert_eq!(site.nodes[0].status(), Status::Idle);
    assert!(site.crossings().is_empty());
}

#[test]
fn a_late_request_after_cleared_does_not_revive_the_claim() {
    let config = NegotiationConfig::default();
    let mut first = negotiator(1, &config);
    let mut second = negotiator(2, &config);
    first
        .request(ms(0), ask(0, Direction::Straight, 1))
        .unwrap();
    let request = match first.poll_transmit() {
        Some(Message::Mcm(mcm)) => mcm,
        other => panic!("expected the REQUEST, got {other:?}"),
    };
    second.handle_mcm(ms(5), &request);
    tick(&mut first, 100..=300);
    while first.poll_transmit().is_some() {}
    first.entered(ms(300)).unwrap();
    first.exited(ms(600)).unwrap();
    let cleared: Vec<Mcm> = core::iter::from_fn(|| first.poll_transmit())
        .filter_map(|m| match m {
            Message::Mcm(mcm) if mcm.phase == ManeuverPhase::Cleared => Some(mcm),
            _ => None,
        })
        .collect();
    second.handle_mcm(ms(605), &cleared[0]);
    second
        .request(ms(610), ask(1, Direction::Straight, 1))
        .unwrap();
    second.handle_mcm(ms(620), &request); // the old REQUEST, delivered late
    second.handle_timeout(ms(910));
    assert_eq!(
        second.status(),
        Status::Granted,
        "station 1's claim stays released"
    );
}

proptest::proptest! {
    #![proptest_config(proptest::prelude::ProptestConfig::with_cases(64))]

    /// Up to 8 vehicles, random priorities, random arrival times within 300 ms, random loss
    /// (up to 10 %) and delays (5–45 ms, so messages overtake each other): never two inside
    /// at once, and every vehicle crosses.
    #[test]
    fn random_schedules_stay_exclusive_and_everyone_crosses(
        priorities in proptest::collection::vec(0u8..4, 2..=8),
        arrivals in proptest::collection::vec(0u64..30, 8),
        seed in proptest::prelude::any::<u64>(),
        loss in 0.0..0.1f64,
        jitter in 0u64..40,
        strong in proptest::prelude::any::<bool>(),
    ) {
        let policy = if strong { Policy::StrongCooperation } else { Policy::PriorityRules };
        let config = NegotiationConfig::new(policy);
        let ids: Vec<u32> = (1..=priorities.len() as u32).collect();
        let mut site = Site::new(&ids, &config);
        site.link = Link { state: seed, loss, max_jitter: jitter };
        let requests: Vec<CrossingRequest> = priorities
            .iter()
            .enumerate()
            .map(|(i, &p)| ask(i as u8, Direction::Straight, p))
            .collect();
        let mut order: Vec<usize> = (0..requests.len()).collect();
        order.sort_by_key(|&i| arrivals[i]);
        for i in order {
            site.run_until(arrivals[i] * 10);
            site.request(i, requests[i]);
        }
        site.run_until(30_000);
        site.assert_exclusive(&requests, &ConflictTable::All);
        let crossed: BTreeSet<usize> = site.crossings().iter().map(|c| c.0).collect();
        proptest::prop_assert_eq!(crossed.len(), requests.len(), "{:?}", site.crossings());
    }
}

#[test]
fn the_cleared_copies_of_one_intersection_outlive_a_request_at_the_next() {
    let config = NegotiationConfig::default();
    let mut vehicle = negotiator(1, &config);
    vehicle
        .request(ms(0), ask(0, Direction::Straight, 1))
        .unwrap();
    tick(&mut vehicle, 100..=300);
    vehicle.entered(ms(300)).unwrap();
    vehicle.exited(ms(800)).unwrap();
    let mut next = ask(0, Direction::Left, 1);
    next.maneuver.id_intersection = IntersectionId(2);
    vehicle.request(ms(800), next).unwrap();
    let mut cleared = 0;
    for t in (800..=1_200).step_by(10) {
        vehicle.handle_timeout(ms(t));
        while let Some(message) = vehicle.poll_transmit() {
            if let Message::Mcm(mcm) = message
                && mcm.phase == ManeuverPhase::Cleared
            {
                assert_eq!(mcm.maneuver.id_intersection, INTERSECTION);
                cleared += 1;
            }
        }
    }
    assert_eq!(cleared, 3, "all of intersection 1's CLEARED copies");
}

/// Stations that must first hear the site: deaf at the start, alone, with a roster.
mod hearing;
/// The watchdog, and stations that fall silent, freeze, crash or are cut off.
mod watchdog;
