//! Scenario tests: stations' services on the memory bus and its network emulator, on a
//! virtual clock (coop_sim::Lockstep), with every message really encoded (UPER).

use std::collections::BTreeSet;
use std::time::Duration;

use crate::support::{goods, still};
use coop::MessageKind;
use coop::codec::CodecId;
use coop::codes::{ObjectClass, StationType};
use coop::ids::{ActionId, StationId};
use coop::nalgebra::Point2;
use coop::position::Position;
use coop::services::cp::Detection;
use coop::services::den::EventChange;
use coop::services::ldm::LdmChange;
use coop::services::{Advice, ServiceEvent, Services, ServicesConfig};
use coop::transport::memory::{Loss, MemoryBus, Netem};
use coop::units::Timestamp;
use coop::{Scope, Selection};
use coop_sim::Lockstep;

const SITE: &str = "scenario";

fn ms(millis: u64) -> Timestamp {
    Timestamp(millis)
}

fn at(x: f64, y: f64) -> Position {
    Position::from_metres(Point2::new(x, y)).expect("on the site")
}

/// `n` vehicles 2 m apart on one aisle, on a bus where every link is `netem`.
async fn fleet(n: u32, netem: Netem, seed: u64) -> Lockstep {
    let bus = MemoryBus::new(netem, seed).expect("a valid netem");
    let mut run = Lockstep::new(bus, SITE, CodecId::Uper);
    for id in 1..=n {
        let core = Services::new(ServicesConfig::VEHICLE, StationId(id), StationType::Iav)
            .expect("a valid config");
        let index = run
            .add(core, StationType::Iav)
            .await
            .expect("joins the bus");
        run.input(index, |core, now| {
            core.handle_pose(now, at(f64::from(id) * 2.0, 0.0), still());
        });
    }
    run
}

/// Station `index` scans `detections` every 100 ms from `from` to `to`.
fn scan_for(run: &mut Lockstep, index: usize, from: u64, to: u64, detections: &[Detection]) {
    for t in (from..to).step_by(100) {
        run.run_until(ms(t));
        run.input(index, |core, now| core.handle_scan(now, detections))
            .expect("a good scan");
    }
}

/// What a station was told about the events of others, in order.
fn alerts(events: &[(Timestamp, ServiceEvent)]) -> Vec<(ActionId, EventChange)> {
    events
        .iter()
        .filter_map(|(_, event)| match event {
            ServiceEvent::Alert(alert) => Some((alert.action_id, alert.change)),
            _ => None,
        })
        .collect()
}

#[tokio::test]
async fn an_obstacle_reaches_the_others_as_cpm_then_trigger_update_terminate() {
    let netem = Netem {
        latency: Duration::from_millis(3),
        jitter: Duration::from_millis(4),
        ..Netem::default()
    };
    let mut run = fleet(3, netem, 7).await;
    // Station 1 sees goods 3 m ahead (CPM only), then, creeping up, 0.8 m ahead for 2.5 s.
    scan_for(&mut run, 0, 0, 500, &[goods(5, 3.0)]);
    scan_for(&mut run, 0, 500, 3_000, &[goods(5, 0.8)]);
    scan_for(&mut run, 0, 3_000, 3_500, &[]);
    run.run_until(ms(6_000));

    let action_id = run
        .station(0)
        .den()
        .own_events()
        .next()
        .map(|d| d.management_container.action_id);
    assert_eq!(action_id, None, "the event is over at the originator");
    for receiver in [1, 2] {
        let events = run.take_events(receiver);
        let heard = alerts(&events);
        let action_id = heard.first().expect("an alert").0;
        assert_eq!(action_id.originating_station_id, StationId(1));
        let changes: Vec<EventChange> = heard.iter().map(|(_, c)| *c).collect();
        let updates = crate::support::lifecycle_updates(&changes);
        assert_eq!(updates, 2, "updates at 1.5 s and 2.5 s: {changes:?}");
        assert_eq!(changes.len(), 4, "each step once, repetitions not reported");
        // The CPM came first: the map held the goods before the alert.
        let first_object = events.iter().position(|(_, e)| {
            matches!(e, ServiceEvent::Ldm(LdmChange::ObjectAppeared { reporter, .. }) if *reporter == StationId(1))
        });
        assert!(first_object.is_some(), "{events:?}");
        let first_alert = events
            .iter()
            .position(|(_, e)| matches!(e, ServiceEvent::Alert(_)));
        assert!(first_object < first_alert, "{events:?}");
        let slow = events
            .iter()
            .find(|(_, e)| *e == ServiceEvent::Advice(Advice::Slow))
            .map(|(t, _)| *t);
        assert!(slow.is_some_and(|t| t >= ms(500)), "{events:?}");
        assert_eq!(run.station(receiver).advice(), Advice::Proceed);
        assert_eq!(run.station(receiver).den().active_events().count(), 0);
    }
    assert_eq!(run.publish_failures(), 0);
}

/// The active events each station knows (others' from its table, its own).
fn known_events(run: &Lockstep, index: usize) -> BTreeSet<ActionId> {
    let station = run.station(index);
    let others = station.den().active_events().map(|e| e.action_id());
    let own = station
        .den()
        .own_events()
        .map(|d| d.management_container.action_id);
    others.chain(own).collect()
}

/// 20 % loss, 5 % duplicates, 10 % held back 30 ms, 2–12 ms of delay.
fn lossy() -> Netem {
    Netem {
        latency: Duration::from_millis(2),
        jitter: Duration::from_millis(10),
        loss: Loss::Random(0.2),
        duplicate: 0.05,
        reorder: 0.1,
        reorder_delay: Duration::from_millis(30),
    }
}

#[tokio::test]
async fn with_20_percent_loss_the_event_tables_converge() {
    for seed in 0..20 {
        let mut run = fleet(5, lossy(), seed).await;
        // Station 1's goods come and go; station 2's stay; station 3 sees a pedestrian that
        // walks away; an operator at station 4 raises an obstacle report and cancels it.
        let person = Detection {
            class: ObjectClass::Pedestrian,
            ..goods(9, 0.6)
        };
        scan_for(&mut run, 0, 0, 1_000, &[goods(1, 0.5)]);
        scan_for(&mut run, 0, 1_000, 1_200, &[]);
        scan_for(&mut run, 2, 1_200, 2_000, &[person]);
        scan_for(&mut run, 2, 2_000, 2_200, &[]);
        scan_for(&mut run, 1, 2_200, 8_000, &[goods(2, 0.7)]);
        run.run_until(ms(8_000));

        let truth: BTreeSet<ActionId> = known_events(&run, 1);
        assert_eq!(
            truth.len(),
            1,
            "seed {seed}: only station 2's event is active"
        );
        for index in 0..5 {
            assert_eq!(
                known_events(&run, index),
                truth,
                "seed {seed}, station {}",
                index + 1
            );
            let advice = run.station(index).advice();
            // The goods lie at x = 4.7 m; the stations stand at x = 2, 4, ... 10 m.
            let x = 2.0 * (index as f64 + 1.0);
            let expected = match index {
                1 => Advice::Stop,
                _ if (x - 4.7f64).abs() <= ServicesConfig::VEHICLE.slow_radius => Advice::Slow,
                _ => Advice::Proceed,
            };
            assert_eq!(advice, expected, "seed {seed}, station {}", index + 1);
        }
        let stats = run.bus().stats();
        assert!(
            stats.lost > 0,
            "seed {seed}: the emulator lost nothing: {stats:?}"
        );
    }
}

#[tokio::test]
async fn the_same_seed_gives_the_same_run() {
    let netem = Netem {
        latency: Duration::from_millis(2),
        jitter: Duration::from_millis(10),
        loss: Loss::Random(0.2),
        ..Netem::default()
    };
    let mut histories = Vec::new();
    for _ in 0..2 {
        let mut run = fleet(3, netem, 42).await;
        scan_for(&mut run, 0, 0, 2_000, &[goods(1, 0.5)]);
        scan_for(&mut run, 0, 2_000, 2_500, &[]);
        run.run_until(ms(4_000));
        let events: Vec<Vec<(Timestamp, ServiceEvent)>> =
            (0..3).map(|i| run.take_events(i)).collect();
        histories.push((events, run.bus().stats()));
    }
    assert_eq!(histories[0], histories[1]);
}

/// Four robots at one intersection, from four arms, everything conflicting: each enters
/// when granted and leaves 500 ms later.
fn crossroads(run: &mut Lockstep, until: u64) -> Vec<(usize, u64, u64)> {
    use coop::ManeuverContainer;
    use coop::codes::Direction;
    use coop::ids::{EntryArm, IntersectionId, TaskPriority, Urgency};
    use coop::services::negotiation::{CrossingRequest, Status};
    use coop::units::Eta;

    for index in 0..4 {
        let request = CrossingRequest {
            maneuver: ManeuverContainer {
                id_intersection: IntersectionId(1),
                direction: Direction::Straight,
                entry_arm: EntryArm(index as u8),
            },
            priority: TaskPriority(3),
            urgency: Urgency(0),
            eta: Eta::new(0).expect("eta"),
        };
        run.input(index, |core, now| core.request_crossing(now, request))
            .expect("idle");
    }
    let mut entered: [Option<u64>; 4] = [None; 4];
    let mut crossings = Vec::new();
    for t in (10..until).step_by(10) {
        run.run_until(ms(t));
        for (index, entered) in entered.iter_mut().enumerate() {
            match (run.station(index).crossing_status(), *entered) {
                (Status::Granted, _) => {
                    run.input(index, |core, now| core.entered_intersection(now))
                        .expect("granted");
                    *entered = Some(t);
                }
                (Status::Crossing, Some(since)) if t >= since + 500 => {
                    run.input(index, |core, now| core.exited_intersection(now))
                        .expect("inside");
                    crossings.push((index, since, t));
                }
                _ => {}
            }
        }
    }
    crossings
}

#[tokio::test]
async fn four_robots_negotiate_one_intersection_over_a_lossy_network() {
    for seed in 0..10 {
        let mut run = fleet(4, lossy(), seed).await;
        let crossings = crossroads(&mut run, 8_000);
        let order: BTreeSet<usize> = crossings.iter().map(|c| c.0).collect();
        assert_eq!(
            order.len(),
            4,
            "seed {seed}: all four crossed: {crossings:?}"
        );
        for (i, a) in crossings.iter().enumerate() {
            for b in &crossings[i + 1..] {
                assert!(
                    a.2 <= b.1 || b.2 <= a.1,
                    "seed {seed}: {a:?} and {b:?} overlap"
                );
            }
        }
    }
}

/// When station 2 (index 1) last heard a CAM of station 1.
fn last_cam_of_1(run: &Lockstep) -> Option<Timestamp> {
    run.station(1)
        .ldm()
        .station(StationId(1))
        .map(|s| s.heard_at)
}

fn cams_sent(run: &Lockstep) -> u64 {
    run.traffic()
        .get(&MessageKind::Cam)
        .map_or(0, |c| c.messages)
}

#[tokio::test]
async fn choosing_what_to_hear_keeps_the_copies_in_flight_to_what_stays() {
    // Long links, so that a CAM is still on its way when the receiver chooses again.
    let netem = Netem {
        latency: Duration::from_millis(50),
        ..Netem::default()
    };
    let mut run = fleet(2, netem, 3).await;
    let cams_of_1 = Selection::of(MessageKind::Cam, Scope::Station(StationId(1)));
    let alerts = Selection::of(MessageKind::Denm, Scope::Site);
    run.listen_to(1, &[cams_of_1]).expect("subscribes");
    // Until a CAM of station 1 has left after that (the two stations' first CAMs went as
    // they were added).
    let sent = cams_sent(&run);
    let mut t = 0;
    while cams_sent(&run) < sent + 2 {
        t += 1;
        run.run_until(ms(t));
    }
    let before = last_cam_of_1(&run);
    // Choosing again, the CAMs of station 1 still wanted: the one in flight arrives.
    run.listen_to(1, &[alerts, cams_of_1, alerts])
        .expect("subscribes");
    run.run_until(ms(t + 60));
    let kept = last_cam_of_1(&run);
    assert!(
        kept.is_some() && kept != before,
        "the CAM in flight at {t} ms was handed: {kept:?}"
    );
    // Dropping them: the next CAMs do not arrive (station 1 is not yet forgotten: 3 s).
    let sent = cams_sent(&run);
    run.listen_to(1, &[alerts]).expect("subscribes");
    run.run_until(ms(t + 2500));
    assert!(cams_sent(&run) >= sent + 2, "station 1 went on sending");
    assert_eq!(
        last_cam_of_1(&run),
        kept,
        "no CAM heard after it stopped listening"
    );
}
