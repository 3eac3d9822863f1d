use std::collections::BTreeSet;

use super::*;
use crate::codes::{Direction, StationType};
use crate::ids::{EntryArm, TaskPriority, Urgency};
use crate::message::{Cam, ManeuverContainer, Motion};
use crate::services::fixtures::{at, cam, ms};
use crate::services::negotiation::{CrossingRequest, Status};
use crate::services::{ServiceEvent, Services, ServicesConfig};
use crate::units::{Acceleration, Eta, Heading, Speed, YawRate};

const CROSSROADS: IntersectionId = IntersectionId(1);

/// Intersection 1: a 2 m square round the origin.
fn config() -> GuardConfig {
    GuardConfig {
        zones: BTreeMap::from([(
            CROSSROADS,
            Zone {
                centre: Point2::origin(),
                half_size: 1.0,
            },
        )]),
        ..GuardConfig::DEFAULT
    }
}

/// A vehicle seen from the origin at (x, y), heading `yaw`, at `speed`.
fn vehicle_at(track: u16, x: f64, y: f64, yaw: f64, speed: f64) -> Detection {
    Detection {
        track_id: TrackId(track),
        class: ObjectClass::Iav,
        offset: Vector2::new(x, y),
        yaw,
        speed,
        acceleration: 0.0,
    }
}

const NORTH: f64 = core::f64::consts::FRAC_PI_2;

/// The guard of a station at the origin driving south at 1 m/s, seeing `detections`.
fn guard_seeing(detections: &[Detection]) -> ZoneGuard {
    guard_seeing_at(ms(0), detections)
}

/// The same, scanning at `now`.
fn guard_seeing_at(now: Timestamp, detections: &[Detection]) -> ZoneGuard {
    let mut guard = ZoneGuard::new(config()).unwrap();
    guard.handle_scan(now, at(0.0, 0.0), Some((-NORTH, 1.0)), detections);
    guard
}

fn empty_map() -> Ldm {
    Ldm::new(Default::default(), StationId(2))
}

fn moving(cam: Cam, heading: f64, speed: f64) -> Cam {
    Cam {
        motion: Some(Motion {
            heading: Heading::from_radians(heading).unwrap(),
            speed: Speed::from_metres_per_second(speed).unwrap(),
            yaw_rate: YawRate::new(0).unwrap(),
            longitudinal_acceleration: Acceleration::new(0).unwrap(),
        }),
        ..cam
    }
}

#[test]
fn a_vehicle_in_the_zone_takes_it_moving_or_not() {
    let map = empty_map();
    for (x, y, speed) in [(0.0, 0.0, 0.0), (0.9, -0.9, 0.0), (0.5, 0.0, 1.0)] {
        let guard = guard_seeing(&[vehicle_at(5, x, y, 0.0, speed)]);
        assert_eq!(
            guard.taken(CROSSROADS, StationId(2), &map, |_| false),
            Some(TrackId(5)),
            "at ({x}, {y})"
        );
    }
}

#[test]
fn a_vehicle_outside_the_zone_that_does_not_drive_in_leaves_it_clear() {
    let map = empty_map();
    let outside = [
        // Standing just outside: waiting at its line.
        vehicle_at(5, 0.0, -1.1, NORTH, 0.0),
        // Driving away from the zone, just outside.
        vehicle_at(6, 0.0, -1.1, -NORTH, 1.0),
        // Driving in, but 2.5 m out at 1 m/s: beyond the 2 s horizon.
        vehicle_at(7, 0.0, -3.5, NORTH, 1.0),
        // Driving in slowly: 0.5 m out at 0.2 m/s.
        vehicle_at(8, 0.0, -1.5, NORTH, 0.2),
    ];
    let guard = guard_seeing(&outside);
    assert_eq!(guard.taken(CROSSROADS, StationId(2), &map, |_| false), None);
}

#[test]
fn of_two_racing_in_the_higher_station_id_gives_way_and_an_unknown_one_is_given_way_to() {
    // 0.6 m out at 0.5 m/s: in within the horizon, and it could still stop (in 0.125 m).
    let racer = vehicle_at(5, 0.0, -1.6, NORTH, 0.5);
    let guard = guard_seeing(&[racer]);
    // Nobody's CAM puts a station there: give way.
    assert_eq!(
        guard.taken(CROSSROADS, StationId(2), &empty_map(), |_| false),
        Some(TrackId(5))
    );
    for (other, gives_way) in [(1, true), (3, false)] {
        let mut map = empty_map();
        map.handle_cam(ms(0), &cam(other, 0, 0.0, -1.6));
        let taken = guard.taken(CROSSROADS, StationId(2), &map, |_| false);
        assert_eq!(
            taken.is_some(),
            gives_way,
            "station 2 racing station {other}"
        );
    }
}

#[test]
fn one_that_can_no_longer_stop_before_the_zone_is_given_way_to_whatever_its_id() {
    // 0.6 m out at 1.2 m/s: it needs 0.72 m to stop at 1 m/s², so it has committed.
    let committed = vehicle_at(5, 0.0, -1.6, NORTH, 1.2);
    let guard = guard_seeing(&[committed]);
    let mut map = empty_map();
    map.handle_cam(ms(0), &cam(3, 0, 0.0, -1.6));
    assert_eq!(
        guard.taken(CROSSROADS, StationId(2), &map, |_| false),
        Some(TrackId(5))
    );
    // Braking harder, it could still stop: then the higher id gives way, as above.
    let mut hard = ZoneGuard::new(GuardConfig {
        braking: 2.0,
        ..config()
    })
    .unwrap();
    hard.handle_scan(ms(0), at(0.0, 0.0), Some((-NORTH, 1.0)), &[committed]);
    assert_eq!(hard.taken(CROSSROADS, StationId(2), &map, |_| false), None);
}

#[test]
fn a_vehicle_that_would_reach_the_zone_within_the_horizon_is_driving_in() {
    let map = empty_map();
    // 1.5 m out at 1 m/s: in the zone in 1.5 s.
    let guard = guard_seeing(&[vehicle_at(5, 0.0, -2.5, NORTH, 1.0)]);
    assert_eq!(
        guard.taken(CROSSROADS, StationId(2), &map, |_| false),
        Some(TrackId(5))
    );
    let mut map = empty_map();
    map.handle_cam(ms(0), &cam(3, 0, 0.0, -2.5));
    // Named with a higher id, it gives way to this moving station...
    assert_eq!(guard.taken(CROSSROADS, StationId(2), &map, |_| false), None);
    // ...but a station standing at its line gives way to it, whatever its id.
    let mut standing = ZoneGuard::new(config()).unwrap();
    standing.handle_scan(
        ms(0),
        at(0.0, 0.0),
        Some((-NORTH, 0.0)),
        &[vehicle_at(5, 0.0, -2.5, NORTH, 1.0)],
    );
    assert_eq!(
        standing.taken(CROSSROADS, StationId(2), &map, |_| false),
        Some(TrackId(5))
    );
    // One behind a station driving north follows it: not in its way, even unnamed.
    let mut followed = ZoneGuard::new(config()).unwrap();
    followed.handle_scan(
        ms(0),
        at(0.0, 0.0),
        Some((NORTH, 1.0)),
        &[vehicle_at(5, 0.0, -2.5, NORTH, 1.0)],
    );
    assert_eq!(
        followed.taken(CROSSROADS, StationId(2), &empty_map(), |_| false),
        None
    );
    // The same vehicle ahead of a station driving south is in its way.
    let ahead = guard_seeing(&[vehicle_at(5, 0.0, -2.5, NORTH, 1.0)]);
    assert_eq!(
        ahead.taken(CROSSROADS, StationId(2), &empty_map(), |_| false),
        Some(TrackId(5))
    );
}

#[test]
fn beacons_lend_no_id_and_an_old_scan_tells_nothing() {
    // A beacon's CAM puts it where the racer is: the racer stays unnamed, given way to.
    let guard = guard_seeing(&[vehicle_at(5, 0.0, -1.1, NORTH, 1.0)]);
    let mut map = empty_map();
    map.handle_cam(
        ms(0),
        &Cam {
            station_type: StationType::Beacon,
            ..cam(900, 0, 0.0, -1.1)
        },
    );
    assert_eq!(
        guard.taken(CROSSROADS, StationId(2), &map, |_| false),
        Some(TrackId(5))
    );
    // A clear scan is good for its time to live; after it, or with none, the grant waits.
    let clear = guard_seeing(&[]);
    assert_eq!(
        clear.clearance(CROSSROADS, StationId(2), &map, ms(499), |_| false),
        Clearance::Go
    );
    assert_eq!(
        clear.clearance(CROSSROADS, StationId(2), &map, ms(500), |_| false),
        Clearance::Blind
    );
    let never = ZoneGuard::new(config()).unwrap();
    assert_eq!(
        never.clearance(CROSSROADS, StationId(2), &map, ms(0), |_| false),
        Clearance::Blind
    );
    // Where the zone is not known, nothing is guarded.
    assert_eq!(
        never.clearance(IntersectionId(2), StationId(2), &map, ms(0), |_| false),
        Clearance::Go
    );
}

#[test]
fn a_cam_is_moved_on_by_its_motion_to_name_what_the_sensors_see() {
    // Station 3's CAM put it 1.5 m behind the racer 1.5 s ago, driving north at 1 m/s
    // (the racer has slowed to 0.5 m/s, and could still stop): it is the racer, and gives
    // way to station 2.
    let guard = guard_seeing_at(ms(1500), &[vehicle_at(5, 0.0, -1.6, NORTH, 0.5)]);
    let mut map = empty_map();
    map.handle_cam(ms(0), &moving(cam(3, 0, 0.0, -3.1), NORTH, 1.0));
    assert_eq!(guard.taken(CROSSROADS, StationId(2), &map, |_| false), None);
    // With station 4 just behind it, the map cannot tell which is the racer: give way.
    map.handle_cam(ms(0), &moving(cam(4, 0, 0.0, -3.6), NORTH, 1.0));
    assert_eq!(
        guard.taken(CROSSROADS, StationId(2), &map, |_| false),
        Some(TrackId(5))
    );
    // Standing there, it is 1.5 m from the racer: not the racer.
    let mut map = empty_map();
    map.handle_cam(ms(0), &moving(cam(3, 0, 0.0, -3.1), NORTH, 0.0));
    assert_eq!(
        guard.taken(CROSSROADS, StationId(2), &map, |_| false),
        Some(TrackId(5))
    );
}

#[test]
fn people_goods_bad_readings_and_unknown_zones_are_not_the_guards() {
    let map = empty_map();
    let person = Detection {
        class: ObjectClass::Pedestrian,
        ..vehicle_at(5, 0.0, 0.0, 0.0, 0.0)
    };
    let goods = Detection {
        class: ObjectClass::Object,
        ..vehicle_at(6, 0.2, 0.0, 0.0, 0.0)
    };
    let broken = vehicle_at(7, f64::NAN, 0.0, 0.0, 0.0);
    let guard = guard_seeing(&[person, goods, broken]);
    assert_eq!(guard.taken(CROSSROADS, StationId(2), &map, |_| false), None);
    let guard = guard_seeing(&[vehicle_at(8, 0.0, 0.0, 0.0, 0.0)]);
    assert_eq!(
        guard.taken(IntersectionId(2), StationId(2), &map, |_| false),
        None
    );
    // A new scan replaces the last: the vehicle has gone.
    let mut guard = guard;
    guard.handle_scan(ms(0), at(0.0, 0.0), None, &[]);
    assert_eq!(guard.taken(CROSSROADS, StationId(2), &map, |_| false), None);
}

#[test]
fn sightings_are_placed_from_where_the_station_was() {
    // From (5, 0), a vehicle 5 m to the west stands at the origin, in the zone.
    let mut guard = ZoneGuard::new(config()).unwrap();
    guard.handle_scan(
        ms(0),
        at(5.0, 0.0),
        None,
        &[vehicle_at(5, -5.0, 0.0, 0.0, 0.0)],
    );
    assert_eq!(
        guard.taken(CROSSROADS, StationId(2), &empty_map(), |_| false),
        Some(TrackId(5))
    );
    guard.handle_scan(
        ms(0),
        at(5.0, 3.0),
        None,
        &[vehicle_at(5, -5.0, 0.0, 0.0, 0.0)],
    );
    assert_eq!(
        guard.taken(CROSSROADS, StationId(2), &empty_map(), |_| false),
        None
    );
    // At x = -0.4 mm, the station's position says 0: a vehicle seen 1.0004 m east of it
    // stands on the zone's edge, and counts as in.
    guard.handle_scan(
        ms(0),
        at(-0.0004, 0.0),
        None,
        &[vehicle_at(5, 1.0004, 0.0, 0.0, 0.0)],
    );
    assert_eq!(
        guard.taken(CROSSROADS, StationId(2), &empty_map(), |_| false),
        Some(TrackId(5))
    );
}

#[test]
fn a_config_that_cannot_be_right_is_refused() {
    let mut bad = config();
    bad.race_margin = -0.1;
    assert_eq!(
        ZoneGuard::new(bad).unwrap_err().name,
        "race margin",
        "negative margin"
    );
    let mut bad = config();
    bad.zones.insert(
        IntersectionId(2),
        Zone {
            centre: Point2::new(f64::INFINITY, 0.0),
            half_size: 1.0,
        },
    );
    assert_eq!(ZoneGuard::new(bad).unwrap_err().name, "zone centre");
    let mut bad = config();
    bad.match_distance = f64::NAN;
    assert!(ZoneGuard::new(bad).is_err());
    assert!(
        Services::new(
            ServicesConfig {
                guard: GuardConfig {
                    moving_speed: -1.0,
                    ..GuardConfig::DEFAULT
                },
                ..ServicesConfig::VEHICLE
            },
            StationId(1),
            StationType::Iav,
        )
        .is_err()
    );
}

/// Vehicle 2 alone on its site (its roster says so), 3 m south of intersection 1.
fn lone_vehicle() -> Services {
    let mut config = ServicesConfig {
        guard: config(),
        ..ServicesConfig::VEHICLE
    };
    config.negotiation.roster = Some(BTreeSet::from([StationId(2)]));
    let mut station = Services::new(config, StationId(2), StationType::Iav).unwrap();
    station.handle_pose(ms(0), at(0.0, -3.0), None);
    station
}

fn request() -> CrossingRequest {
    CrossingRequest {
        maneuver: ManeuverContainer {
            id_intersection: CROSSROADS,
            direction: Direction::Straight,
            entry_arm: EntryArm(0),
        },
        priority: TaskPriority(0),
        urgency: Urgency(0),
        eta: Eta::new(0).unwrap(),
    }
}

fn clearances(station: &mut Services) -> Vec<Clearance> {
    core::iter::from_fn(|| station.poll_event())
        .filter_map(|event| match event {
            ServiceEvent::Clearance(clearance) => Some(clearance),
            _ => None,
        })
        .collect()
}

/// Runs the station's timers up to `until`.
fn run_until(station: &mut Services, until: u64) {
    while let Some(now) = station.next_wakeup().filter(|&t| t <= ms(until)) {
        station.handle_timeout(now);
    }
    station.handle_timeout(ms(until));
}

#[test]
fn the_services_hold_a_grant_while_the_zone_is_taken_and_go_once_it_clears() {
    let mut station = lone_vehicle();
    // A vehicle that sends nothing stands in the zone, 3 m ahead.
    let stranger = vehicle_at(9, 0.0, 3.0, 0.0, 0.0);
    station.handle_scan(ms(0), &[stranger]).unwrap();
    assert_eq!(station.clearance(), Clearance::Wait, "nothing asked yet");
    station.request_crossing(ms(0), request()).unwrap();
    run_until(&mut station, 2000);
    assert_eq!(station.crossing_status(), Status::Granted);
    // The scan of 0 ms went stale at 500 ms: no news of the zone is no clearance.
    assert_eq!(station.clearance(), Clearance::Blind);
    let _ = clearances(&mut station);
    station.handle_scan(ms(2000), &[stranger]).unwrap();
    assert_eq!(station.clearance(), Clearance::Taken(TrackId(9)));
    assert_eq!(clearances(&mut station), [Clearance::Taken(TrackId(9))]);
    // The stranger has left.
    station.handle_scan(ms(2100), &[]).unwrap();
    assert_eq!(station.clearance(), Clearance::Go);
    assert_eq!(clearances(&mut station), [Clearance::Go]);
    station.entered_intersection(ms(2200)).unwrap();
    // Inside, what it sees does not hold it.
    station.handle_scan(ms(2300), &[stranger]).unwrap();
    assert_eq!(station.clearance(), Clearance::Go);
    station.exited_intersection(ms(3000)).unwrap();
    assert_eq!(station.clearance(), Clearance::Wait);
    assert_eq!(clearances(&mut station), [Clearance::Wait]);
}

#[test]
fn a_committed_grant_is_not_held() {
    let mut station = lone_vehicle();
    station.request_crossing(ms(0), request()).unwrap();
    run_until(&mut station, 2000);
    assert_eq!(station.crossing_status(), Status::Granted);
    // A vehicle nobody can name drives into the zone from the west.
    let racer = vehicle_at(9, -1.1, 3.0, 0.0, 1.0);
    station.handle_scan(ms(2000), &[racer]).unwrap();
    assert_eq!(station.clearance(), Clearance::Taken(TrackId(9)));
    // Too late to stop: it goes on.
    station.commit_crossing(ms(2100));
    assert_eq!(station.clearance(), Clearance::Go);
    station.handle_scan(ms(2200), &[racer]).unwrap();
    assert_eq!(station.clearance(), Clearance::Go);
}

#[test]
fn a_named_vehicle_that_may_be_inside_alongside_leaves_the_zone_clear() {
    // Inside the zone, and its CAM names it station 5.
    let guard = guard_seeing(&[vehicle_at(5, 0.5, 0.0, 0.0, 1.0)]);
    let mut map = empty_map();
    map.handle_cam(ms(0), &cam(5, 0, 0.5, 0.0));
    let alongside = |station: StationId| station == StationId(5);
    assert_eq!(guard.taken(CROSSROADS, StationId(2), &map, alongside), None);
    // Another station's claim lets nothing in: this one still takes the zone.
    assert_eq!(
        guard.taken(CROSSROADS, StationId(2), &map, |s| s == StationId(6)),
        Some(TrackId(5))
    );
    // Nobody's CAM names it: it takes the zone, whatever may be alongside.
    assert_eq!(
        guard.taken(CROSSROADS, StationId(2), &empty_map(), |_| true),
        Some(TrackId(5))
    );
}
