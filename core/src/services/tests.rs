use super::*;
use crate::codes::{CauseCode, ObjectClass, SubCauseCode};
use crate::message::{Denm, DenmMessageType, MessageKind, Termination};
use crate::services::den::EventChange;
use crate::units::{Acceleration, Heading, Speed, YawRate};
use nalgebra::{Point2, Vector2};

fn ms(millis: u64) -> Timestamp {
    Timestamp(millis)
}

fn vehicle(id: u32) -> Services {
    Services::new(ServicesConfig::VEHICLE, StationId(id), StationType::Iav).unwrap()
}

fn east(speed: f64) -> Option<Motion> {
    Some(Motion {
        heading: Heading::from_radians(0.0).unwrap(),
        speed: Speed::from_metres_per_second(speed).unwrap(),
        yaw_rate: YawRate::new(0).unwrap(),
        longitudinal_acceleration: Acceleration::new(0).unwrap(),
    })
}

fn at(x: f64) -> Position {
    Position::from_metres(Point2::new(x, 0.0)).unwrap()
}

fn pallet_ahead(distance: f64) -> Detection {
    Detection {
        track_id: TrackId(1),
        class: ObjectClass::Object,
        offset: Vector2::new(distance, 0.0),
        yaw: 0.0,
        speed: 0.0,
        acceleration: 0.0,
    }
}

fn sent(station: &mut Services) -> Vec<Outgoing> {
    core::iter::from_fn(|| station.poll_transmit()).collect()
}

fn events(station: &mut Services) -> Vec<ServiceEvent> {
    core::iter::from_fn(|| station.poll_event()).collect()
}

fn denm_steps(out: &[Outgoing]) -> Vec<DenmMessageType> {
    out.iter()
        .filter_map(|o| match &o.message {
            Message::Denm(denm) => Some(denm.message_type),
            _ => None,
        })
        .collect()
}

#[test]
fn a_vehicle_that_meets_an_obstacle_reports_it_stops_and_resumes() {
    let mut robot = vehicle(1);
    // Driving east at 1 m/s towards goods lying at x = 10 m: seen from 5 m, too close at 1 m.
    let mut out = Vec::new();
    let mut advice = Vec::new();
    let mut x = 0.0;
    for step in 0..=150u64 {
        let now = ms(step * 100);
        let stopped = robot.advice() == Advice::Stop;
        if !stopped && step < 130 {
            x += 0.1;
        }
        // The goods are taken away at 13 s.
        let goods = step < 130;
        robot.handle_pose(now, at(x), east(if stopped { 0.0 } else { 1.0 }));
        let scan: Vec<Detection> = if goods {
            vec![pallet_ahead(10.0 - x)]
        } else {
            vec![]
        };
        robot.handle_scan(now, &scan).unwrap();
        robot.handle_timeout(now);
        out.extend(sent(&mut robot).into_iter().map(|o| (now, o)));
        advice.extend(events(&mut robot).into_iter().filter_map(|e| match e {
            ServiceEvent::Advice(a) => Some((now, a)),
            _ => None,
        }));
    }
    // The first CPM goes out once the goods are within 5 m, before any DENM.
    let first_cpm = out
        .iter()
        .find(|(_, o)| o.message.kind() == MessageKind::Cpm)
        .unwrap();
    let first_denm = out
        .iter()
        .find(|(_, o)| o.message.kind() == MessageKind::Denm)
        .unwrap();
    assert!(first_cpm.0 < first_denm.0);
    let Message::Cpm(cpm) = &first_cpm.1.message else {
        unreachable!()
    };
    assert!(cpm.perceived_objects[0].distance.metres() <= 5.0);
    // The vehicle stops at the safety distance, and the DENM names the risk ahead.
    let Message::Denm(trigger) = &first_denm.1.message else {
        unreachable!()
    };
    assert_eq!(trigger.message_type, DenmMessageType::Trigger);
    assert_eq!(
        trigger.situation_container.cause_code,
        CauseCode::CollisionRisk
    );
    assert_eq!(
        trigger.situation_container.sub_cause_code,
        SubCauseCode::LongitudinalCollisionRisk
    );
    assert!((x - 9.0).abs() < 0.11, "stopped at {x}");
    assert_eq!(
        first_denm.1.topic,
        Topic::Denm {
            station: StationId(1),
            sequence: trigger.management_container.action_id.sequence_number,
        }
    );
    assert_eq!(
        advice.iter().map(|(_, a)| *a).collect::<Vec<_>>(),
        [Advice::Stop, Advice::Proceed]
    );
    assert_eq!(advice[0].0, ms(9_000));
    assert_eq!(advice[1].0, ms(13_000));
    // While stopped, the event is updated every second; at 13 s it is terminated.
    let denms: Vec<(Timestamp, DenmMessageType)> = out
        .iter()
        .filter_map(|(t, o)| match &o.message {
            Message::Denm(d) => Some((*t, d.message_type)),
            _ => None,
        })
        .collect();
    // Each state is repeated every 500 ms; the updates themselves are a second apart.
    let mut updates: Vec<Timestamp> = out
        .iter()
        .filter_map(|(_, o)| match &o.message {
            Message::Denm(d) if d.message_type == DenmMessageType::Update => {
                Some(d.management_container.detection_time)
            }
            _ => None,
        })
        .collect();
    updates.dedup();
    assert_eq!(updates, [ms(10_000), ms(11_000), ms(12_000)], "{denms:?}");
    let terminate = DenmMessageType::Terminate(Termination::Cancellation);
    let first_terminate = denms.iter().position(|(_, s)| *s == terminate).unwrap();
    assert_eq!(denms[first_terminate].0, ms(13_000));
    assert!(
        denms[first_terminate..]
            .iter()
            .all(|(_, s)| *s == terminate)
    );
    // CAMs kept going: the stopped vehicle still sends one at least every second.
    let cams: Vec<Timestamp> = out
        .iter()
        .filter(|(_, o)| o.message.kind() == MessageKind::Cam)
        .map(|(t, _)| *t)
        .collect();
    assert!(
        cams.windows(2)
            .all(|w| w[1].since(w[0]).as_millis() <= 1_000)
    );
}

/// Delivers everything `from` sends to `to`, at `now`.
fn deliver(from: &mut Services, to: &mut Services, now: Timestamp) -> Vec<Outgoing> {
    let out = sent(from);
    for o in &out {
        let _ = to.handle_message(now, &o.message);
    }
    out
}

#[test]
fn a_neighbour_learns_the_event_slows_and_resumes_when_it_ends() {
    let mut robot = vehicle(1);
    let mut neighbour = vehicle(2);
    neighbour.handle_pose(ms(0), at(12.0), east(0.0));
    robot.handle_pose(ms(0), at(8.5), east(0.0));
    robot.handle_scan(ms(0), &[pallet_ahead(0.5)]).unwrap();
    let out = deliver(&mut robot, &mut neighbour, ms(5));
    assert_eq!(denm_steps(&out), [DenmMessageType::Trigger]);
    let heard = events(&mut neighbour);
    assert!(
        heard
            .iter()
            .any(|e| matches!(e, ServiceEvent::Alert(a) if a.change == EventChange::Triggered))
    );
    assert!(heard.contains(&ServiceEvent::Ldm(LdmChange::StationAppeared(StationId(1)))));
    assert!(
        heard.contains(&ServiceEvent::Advice(Advice::Slow)),
        "{heard:?}"
    );
    assert_eq!(neighbour.ldm().objects().count(), 1);

    robot.handle_scan(ms(500), &[]).unwrap();
    deliver(&mut robot, &mut neighbour, ms(505));
    let heard = events(&mut neighbour);
    assert!(
        heard.contains(&ServiceEvent::Advice(Advice::Proceed)),
        "{heard:?}"
    );
    assert_eq!(neighbour.den().active_events().count(), 0);
    assert_eq!(
        neighbour.ldm().objects().count(),
        0,
        "the empty CPM cleared them"
    );
}

#[test]
fn a_negated_risk_that_persists_is_raised_again_as_a_new_event() {
    let mut robot = vehicle(1);
    let mut other = vehicle(2);
    robot.handle_pose(ms(0), at(0.0), east(0.0));
    other.handle_pose(ms(0), at(3.0), east(0.0));
    robot.handle_scan(ms(0), &[pallet_ahead(0.5)]).unwrap();
    deliver(&mut robot, &mut other, ms(1));
    let action_id = other.den().active_events().next().unwrap().action_id();
    other.negate_event(ms(100), action_id).unwrap();
    deliver(&mut other, &mut robot, ms(101));
    assert!(events(&mut robot).iter().any(|e| matches!(e,
        ServiceEvent::Alert(a) if a.change == EventChange::Terminated(Termination::Negation))));
    // The goods are still there: the next update is a new TRIGGER under a new action id.
    robot.handle_scan(ms(1_000), &[pallet_ahead(0.5)]).unwrap();
    let out = sent(&mut robot);
    let triggers: Vec<&Denm> = out
        .iter()
        .filter_map(|o| match &o.message {
            Message::Denm(d) if d.message_type == DenmMessageType::Trigger => Some(d),
            _ => None,
        })
        .collect();
    assert_eq!(triggers.len(), 1);
    assert_ne!(triggers[0].management_container.action_id, action_id);
}

#[test]
fn refused_input_is_counted_and_changes_nothing() {
    let mut robot = vehicle(1);
    assert_eq!(
        robot.handle_scan(ms(0), &[pallet_ahead(0.5)]),
        Err(ScanError::NoPose)
    );
    robot.handle_pose(ms(0), at(0.0), east(0.0));
    let mut bad = pallet_ahead(0.5);
    bad.offset.y = f64::INFINITY;
    assert!(matches!(
        robot.handle_scan(ms(0), &[bad]),
        Err(ScanError::Detection(_))
    ));
    assert_eq!(robot.advice(), Advice::Proceed);

    let mut other = vehicle(2);
    other.handle_pose(ms(0), at(0.0), east(0.0));
    other.handle_scan(ms(0), &[pallet_ahead(0.5)]).unwrap();
    let Some(Message::Denm(mut forged)) = sent(&mut other)
        .into_iter()
        .map(|o| o.message)
        .find(|m| m.kind() == MessageKind::Denm)
    else {
        panic!("no DENM");
    };
    forged.station_id = StationId(3); // claims to update station 2's event
    forged.message_type = DenmMessageType::Update;
    assert!(robot.handle_message(ms(1), &Message::Denm(forged)).is_err());
    assert_eq!(
        robot.refusals(),
        Refusals {
            denms: 1,
            detections: 1
        }
    );
    assert_eq!(robot.den().active_events().count(), 0);
}

#[test]
fn next_wakeup_drives_the_cam_and_expiry_without_input() {
    let mut beacon =
        Services::new(ServicesConfig::BEACON, StationId(900), StationType::Beacon).unwrap();
    assert_eq!(beacon.next_wakeup(), None);
    beacon.handle_pose(ms(0), at(0.0), None);
    let mut cams = 0;
    cams += sent(&mut beacon).len();
    while let Some(now) = beacon.next_wakeup().filter(|&t| t < ms(10_000)) {
        beacon.handle_timeout(now);
        cams += sent(&mut beacon).len();
    }
    assert_eq!(cams, 10, "a fixed beacon sends a CAM a second");
    assert!(matches!(
        Services::new(
            ServicesConfig {
                slow_radius: f64::NAN,
                ..ServicesConfig::VEHICLE
            },
            StationId(1),
            StationType::Iav
        ),
        Err(ServicesConfigError::SlowRadius(_))
    ));
}

#[test]
fn a_station_that_does_not_transmit_sends_nothing_and_still_advises() {
    let config = ServicesConfig {
        transmit: false,
        ..ServicesConfig::VEHICLE
    };
    let mut robot = Services::new(config, StationId(1), StationType::Iav).unwrap();
    robot.handle_pose(ms(0), at(0.0), east(1.0));
    robot.handle_scan(ms(0), &[pallet_ahead(0.8)]).unwrap();
    // Its own sensors still stop it, and its own events still run.
    assert_eq!(robot.advice(), Advice::Stop);
    assert_eq!(robot.den().own_events().count(), 1);
    let mut out = sent(&mut robot);
    while let Some(now) = robot.next_wakeup().filter(|&t| t <= ms(5_000)) {
        robot.handle_timeout(now);
        out.extend(sent(&mut robot));
    }
    assert!(out.is_empty(), "{out:?}");
    // The same station transmitting sends its CAM, CPM and DENM.
    let mut talking = vehicle(1);
    talking.handle_pose(ms(0), at(0.0), east(1.0));
    talking.handle_scan(ms(0), &[pallet_ahead(0.8)]).unwrap();
    let kinds: Vec<MessageKind> = sent(&mut talking)
        .iter()
        .map(|o| o.message.kind())
        .collect();
    for kind in [MessageKind::Cam, MessageKind::Cpm, MessageKind::Denm] {
        assert!(kinds.contains(&kind), "{kind:?} in {kinds:?}");
    }
}
