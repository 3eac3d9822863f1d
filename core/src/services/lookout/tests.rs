use super::*;
use crate::codes::ObjectClass;
use crate::ids::TrackId;
use crate::message::{Cam, Cpm, Motion};
use crate::services::fixtures::{at, cam, cpm, ms};
use crate::services::ldm::LdmConfig;
use crate::services::{ServiceEvent, Services, ServicesConfig};
use crate::units::{Acceleration, Heading, Speed, YawRate};

const NORTH: f64 = core::f64::consts::FRAC_PI_2;
const ME: StationId = StationId(5);

fn moving(cam: Cam, heading: f64, speed: f64) -> Cam {
    Cam {
        motion: Some(Motion {
            heading: Heading::from_radians(heading.rem_euclid(core::f64::consts::TAU)).unwrap(),
            speed: Speed::from_metres_per_second(speed).unwrap(),
            yaw_rate: YawRate::new(0).unwrap(),
            longitudinal_acceleration: Acceleration::new(0).unwrap(),
        }),
        ..cam
    }
}

/// A map of station `ME` that heard `cams` at 0 ms.
fn map_with(cams: &[Cam]) -> Ldm {
    let mut map = Ldm::new(LdmConfig::DEFAULT, ME);
    for cam in cams {
        map.handle_cam(ms(0), cam);
    }
    map
}

/// Station `id` at (x, 0) driving east at `speed`.
fn east(id: u32, x: f64, speed: f64) -> Own {
    Own {
        id: StationId(id),
        point: Point2::new(x, 0.0),
        heading: 0.0,
        speed,
    }
}

fn lookout() -> Lookout {
    Lookout::new(LookoutConfig::VEHICLE).unwrap()
}

#[test]
fn a_vehicle_coming_round_a_corner_slows_then_stops_the_one_it_will_meet() {
    // Coming north up a side aisle at 1.5 m/s, 3 m south of the path: on it at x = 4
    // after 1.4 s, about when this vehicle, 4 m away at 1.5 m/s, gets there; its id is
    // the lower.
    let other = moving(cam(3, 0, 4.0, -3.0), NORTH, 1.5);
    let map = map_with(&[other]);
    let hazard = lookout()
        .assess(east(5, 0.0, 1.5), &map, ms(0), None)
        .unwrap();
    assert_eq!(hazard.what, Occupant::Station(StationId(3)));
    assert!((hazard.along - 4.0).abs() < 0.05, "{hazard:?}");
    assert!((hazard.in_seconds - 1.4).abs() < 1e-3, "{hazard:?}");
    assert_eq!(
        hazard.advice,
        Advice::Slow,
        "4 m is beyond the 2.6 m stopping reach"
    );
    let closer = lookout()
        .assess(east(5, 2.0, 1.5), &map, ms(0), None)
        .unwrap();
    assert_eq!(closer.advice, Advice::Stop, "{closer:?}");
    // One clearly ahead has the way whatever its id: in the corridor 0.4 s in, this one
    // 2.1 s in.
    let lead = map_with(&[moving(cam(9, 0, 4.0, -1.5), NORTH, 1.5)]);
    let hazard = lookout()
        .assess(east(5, 0.0, 1.5), &lead, ms(0), None)
        .unwrap();
    assert!((hazard.in_seconds - 0.4).abs() < 1e-3, "{hazard:?}");
    // The same vehicle heading away from the path is no hazard.
    let away = map_with(&[moving(cam(3, 0, 4.0, -3.0), -NORTH, 1.5)]);
    assert_eq!(
        lookout().assess(east(5, 0.0, 1.5), &away, ms(0), None),
        None
    );
}

#[test]
fn the_cam_is_moved_on_by_its_motion_since_it_was_heard() {
    // Heard 2 s ago 5 m south at 1.5 m/s: now 2 m south, on the path within 0.8 s.
    let map = map_with(&[moving(cam(3, 0, 3.0, -5.0), NORTH, 1.5)]);
    let hazard = lookout()
        .assess(east(5, 0.0, 1.0), &map, ms(2000), None)
        .unwrap();
    assert!((hazard.in_seconds - 1.1 / 1.5).abs() < 1e-3, "{hazard:?}");
    let then = lookout()
        .assess(east(5, 0.0, 1.0), &map, ms(0), None)
        .unwrap();
    assert!(
        (then.in_seconds - 4.1 / 1.5).abs() < 1e-3,
        "where it was heard: {then:?}"
    );
}

#[test]
fn of_two_arriving_together_the_higher_station_id_yields_and_a_clear_lead_goes_first() {
    // Both 3 m from the meeting point at 1.5 m/s.
    let other = moving(cam(7, 0, 3.0, -3.0), NORTH, 1.5);
    let map = map_with(&[other]);
    let yields = lookout().assess(east(9, 0.0, 1.5), &map, ms(0), None);
    assert!(yields.is_some(), "9 yields to 7");
    let map = Ldm::new(LdmConfig::DEFAULT, StationId(2));
    let mut map = map;
    map.handle_cam(ms(0), &moving(cam(7, 0, 3.0, -3.0), NORTH, 1.5));
    assert_eq!(
        lookout().assess(east(2, 0.0, 1.5), &map, ms(0), None),
        None,
        "2 goes"
    );
    // Well ahead: this vehicle is at the point 0.5 s in, the other 2.4 s in.
    let late = map_with(&[moving(cam(3, 0, 1.0, -4.5), NORTH, 1.5)]);
    assert_eq!(
        lookout().assess(east(9, 0.25, 1.5), &late, ms(0), None),
        None
    );
}

#[test]
fn a_vehicle_ahead_going_the_same_way_is_followed_and_one_across_the_path_is_a_hazard() {
    let ahead = map_with(&[moving(cam(9, 0, 2.0, 0.0), 0.0, 0.0)]);
    assert_eq!(
        lookout().assess(east(5, 0.0, 1.5), &ahead, ms(0), None),
        None
    );
    // Nor one behind catching up: the gap is its to keep.
    let behind = map_with(&[moving(cam(9, 0, -2.0, 0.0), 0.0, 1.5)]);
    assert_eq!(
        lookout().assess(east(5, 0.0, 0.5), &behind, ms(0), None),
        None
    );
    let across = map_with(&[moving(cam(9, 0, 2.0, 0.0), NORTH, 0.0)]);
    let hazard = lookout()
        .assess(east(5, 0.0, 1.5), &across, ms(0), None)
        .unwrap();
    assert_eq!((hazard.advice, hazard.in_seconds), (Advice::Stop, 0.0));
    // Behind, or beside the path where the vehicle can pass it (0.8 m off its centre
    // line: 0.2 m between two 0.3 m bodies): nothing. Moving there, it is on the path.
    let behind = map_with(&[moving(cam(9, 0, -2.0, 0.0), NORTH, 0.0)]);
    let beside = map_with(&[moving(cam(9, 0, 2.0, 0.8), NORTH, 0.0)]);
    let passing = map_with(&[moving(cam(3, 0, 2.0, 0.8), 3.0 * NORTH, 0.1)]);
    assert!(
        lookout()
            .assess(east(5, 0.0, 1.5), &passing, ms(0), None)
            .is_some()
    );
    for map in [behind, beside] {
        assert_eq!(lookout().assess(east(5, 0.0, 1.5), &map, ms(0), None), None);
    }
}

/// A CPM from a beacon at the origin reporting one object of `class` at (x, y).
fn report(generated: u64, class: ObjectClass, x: f64, y: f64) -> Cpm {
    let mut cpm = cpm(100, generated, 0.0, 0.0, &[(1, x, y)]);
    cpm.station_type = crate::codes::StationType::Beacon;
    let mut objects: Vec<_> = cpm.perceived_objects.as_slice().to_vec();
    objects[0].object_class = class;
    cpm.perceived_objects = objects.try_into().unwrap();
    cpm
}

#[test]
fn a_person_a_camera_sees_walking_towards_the_path_is_yielded_to() {
    let mut map = Ldm::new(LdmConfig::DEFAULT, ME);
    map.handle_cpm(ms(0), &report(0, ObjectClass::Pedestrian, 3.0, -2.5));
    let own = east(5, 0.0, 1.0);
    assert_eq!(
        lookout().assess(own, &map, ms(0), None),
        None,
        "standing beside the path"
    );
    // Half a second later 0.5 m closer: walking at 1 m/s, on the path within 1.1 s.
    map.handle_cpm(ms(500), &report(500, ObjectClass::Pedestrian, 3.0, -2.0));
    let hazard = lookout().assess(own, &map, ms(500), None).unwrap();
    assert_eq!(
        hazard.what,
        Occupant::Object {
            reporter: StationId(100),
            track_id: TrackId(1)
        }
    );
    assert!((hazard.in_seconds - 1.1).abs() < 1e-3, "{hazard:?}");
    // A person always has the way, even to a vehicle with the lowest id.
    let mut first = Ldm::new(LdmConfig::DEFAULT, StationId(1));
    first.handle_cpm(ms(0), &report(0, ObjectClass::Pedestrian, 3.0, -2.5));
    first.handle_cpm(ms(500), &report(500, ObjectClass::Pedestrian, 3.0, -2.0));
    // Both at the point about together (1.5 s and 1.1 s in).
    let hazard = lookout()
        .assess(east(1, 1.5, 1.0), &first, ms(500), None)
        .unwrap();
    assert_eq!(hazard.advice, Advice::Stop);
}

#[test]
fn goods_only_slow_the_vehicle_and_the_vehicle_itself_in_a_cpm_is_no_hazard() {
    let mut map = Ldm::new(LdmConfig::DEFAULT, ME);
    map.handle_cpm(ms(0), &report(0, ObjectClass::Object, 1.2, 0.0));
    let goods = lookout()
        .assess(east(5, 0.0, 1.0), &map, ms(0), None)
        .unwrap();
    // Within the 1.8 m stopping reach at 1 m/s: a person there would be a stop.
    assert_eq!((goods.advice, goods.along), (Advice::Slow, 1.2));
    // A vehicle reported crossing the path 0.3 m ahead of where this one is: itself.
    let across = |x: f64| {
        let mut cpm = report(0, ObjectClass::Iav, x, 0.0);
        let mut objects: Vec<_> = cpm.perceived_objects.as_slice().to_vec();
        objects[0].yaw_angle = Heading::from_radians(NORTH).unwrap();
        cpm.perceived_objects = objects.try_into().unwrap();
        cpm
    };
    let mut map = Ldm::new(LdmConfig::DEFAULT, ME);
    map.handle_cpm(ms(0), &across(0.3));
    assert_eq!(
        lookout().assess(east(5, 0.0, 1.0), &map, ms(0), None),
        None,
        "itself"
    );
    // Half a second old, reported 0.6 m back from where it is now at 1 m/s: itself too;
    // the same report 1.5 m ahead of it is another vehicle.
    assert_eq!(
        lookout().assess(east(5, -0.3, 1.0), &map, ms(500), None),
        None,
        "then"
    );
    let other = lookout().assess(east(5, -1.2, 1.0), &map, ms(0), None);
    assert!(other.is_some(), "another vehicle across the path");
    let mut map = Ldm::new(LdmConfig::DEFAULT, ME);
    map.handle_cpm(ms(0), &report(0, ObjectClass::Pedestrian, 2.0, 0.0));
    assert!(
        lookout()
            .assess(east(5, 0.0, 1.0), &map, ms(0), None)
            .is_some(),
        "a person"
    );
}

#[test]
fn the_route_carries_the_path_round_a_corner() {
    // Turning north at x = 2: a person standing 2 m up the side aisle is on the path.
    let mut map = Ldm::new(LdmConfig::DEFAULT, ME);
    map.handle_cpm(ms(0), &report(0, ObjectClass::Pedestrian, 2.0, 2.0));
    let own = east(5, 0.0, 1.5);
    let mut watch = lookout();
    assert_eq!(
        watch.assess(own, &map, ms(0), None),
        None,
        "straight on, it is beside"
    );
    watch.set_route(&[Point2::new(2.0, 0.0), Point2::new(2.0, 10.0)]);
    let hazard = watch.assess(own, &map, ms(0), None).unwrap();
    assert!((hazard.along - 4.0).abs() < 1e-9, "{hazard:?}");
    // A bad route is straight on: a person 3 m ahead on the straight is found.
    let mut ahead = Ldm::new(LdmConfig::DEFAULT, ME);
    ahead.handle_cpm(ms(0), &report(0, ObjectClass::Pedestrian, 3.0, 0.0));
    assert_eq!(
        watch.assess(own, &ahead, ms(0), None),
        None,
        "the turn misses it"
    );
    watch.set_route(&[Point2::new(f64::NAN, 0.0)]);
    let straight = watch.assess(own, &ahead, ms(0), None).unwrap();
    assert!((straight.along - 3.0).abs() < 1e-9, "{straight:?}");
}

#[test]
fn a_standing_vehicle_does_not_set_off_into_what_is_coming() {
    // Something crossing 0.8 m ahead in 1 s: within the margin of a vehicle at rest.
    let map = map_with(&[moving(cam(2, 0, 0.8, -1.9), NORTH, 1.0)]);
    let hazard = lookout()
        .assess(east(5, 0.0, 0.0), &map, ms(0), None)
        .unwrap();
    assert_eq!(hazard.advice, Advice::Stop);
    // Though its id is lower, it does not go first from rest.
    let mut low = Ldm::new(LdmConfig::DEFAULT, StationId(1));
    low.handle_cam(ms(0), &moving(cam(2, 0, 0.8, -1.9), NORTH, 1.0));
    assert!(
        lookout()
            .assess(east(1, 0.0, 0.0), &low, ms(0), None)
            .is_some()
    );
}

#[test]
fn inside_a_zone_it_holds_a_grant_for_other_vehicles_are_the_negotiations() {
    let zone = Zone {
        centre: Point2::new(3.0, 0.0),
        half_size: 1.0,
    };
    let map = map_with(&[moving(cam(3, 0, 3.0, -3.0), NORTH, 1.5)]);
    let own = east(5, 0.0, 1.5);
    assert!(lookout().assess(own, &map, ms(0), None).is_some());
    assert_eq!(lookout().assess(own, &map, ms(0), Some(&zone)), None);
    let mut person = Ldm::new(LdmConfig::DEFAULT, ME);
    person.handle_cpm(ms(0), &report(0, ObjectClass::Pedestrian, 3.0, 0.0));
    assert!(
        lookout().assess(own, &person, ms(0), Some(&zone)).is_some(),
        "people are not"
    );
}

#[test]
fn a_config_that_cannot_be_right_is_refused_and_off_finds_nothing() {
    for config in [
        LookoutConfig {
            braking: 0.0,
            ..LookoutConfig::VEHICLE
        },
        LookoutConfig {
            half_width: f64::NAN,
            ..LookoutConfig::VEHICLE
        },
        LookoutConfig {
            margin: -1.0,
            ..LookoutConfig::VEHICLE
        },
    ] {
        assert!(Lookout::new(config).is_err(), "{config:?}");
    }
    let map = map_with(&[moving(cam(9, 0, 2.0, 0.0), NORTH, 0.0)]);
    let off = Lookout::new(LookoutConfig::OFF).unwrap();
    assert_eq!(off.assess(east(5, 0.0, 1.5), &map, ms(0), None), None);
    let nan = Own {
        speed: f64::NAN,
        ..east(5, 0.0, 1.5)
    };
    assert_eq!(lookout().assess(nan, &map, ms(0), None), None);
}

#[test]
fn a_station_is_advised_by_what_it_hears_before_it_sees_it() {
    let mut station =
        Services::new(ServicesConfig::VEHICLE, ME, crate::codes::StationType::Iav).unwrap();
    let motion = |speed| moving(cam(5, 0, 0.0, 0.0), 0.0, speed).motion;
    station.handle_pose(ms(0), at(0.0, 0.0), motion(1.5));
    let message = crate::message::Message::Cam(moving(cam(3, 0, 4.0, -3.0), NORTH, 1.5));
    station.handle_message(ms(0), &message).unwrap();
    assert_eq!(
        station.hazard(),
        None,
        "looked at the next pose, not at each message"
    );
    station.handle_pose(ms(50), at(0.075, 0.0), motion(1.5));
    assert_eq!(station.hazard(), None, "looked 50 ms ago");
    station.handle_pose(ms(100), at(0.15, 0.0), motion(1.5));
    let hazard = station.hazard().unwrap();
    assert_eq!(hazard.what, Occupant::Station(StationId(3)));
    assert_eq!(station.advice(), Advice::Slow);
    let events: Vec<ServiceEvent> = std::iter::from_fn(|| station.poll_event()).collect();
    assert!(
        events.contains(&ServiceEvent::Advice(Advice::Slow)),
        "{events:?}"
    );
    // Turning away north, it no longer meets the vehicle's way.
    station.handle_route(&[Point2::new(0.2, 0.0), Point2::new(0.2, 10.0)]);
    assert!(
        station.hazard().is_some(),
        "looked at from the next look on"
    );
    station.handle_pose(ms(200), at(0.18, 0.0), motion(1.5));
    assert_eq!(station.hazard(), None);
    assert_eq!(station.advice(), Advice::Proceed);
    // A fixed station has no path to watch.
    let mut beacon = Services::new(
        ServicesConfig::VEHICLE,
        ME,
        crate::codes::StationType::Beacon,
    )
    .unwrap();
    beacon.handle_message(ms(0), &message).unwrap();
    beacon.handle_pose(ms(100), at(0.0, 0.0), None);
    assert_eq!(beacon.hazard(), None);
}

#[test]
fn the_gap_between_two_segments_is_zero_where_they_cross_and_the_nearest_ends_else() {
    let p = |x, y| Point2::new(x, y);
    assert_eq!(
        segment_gap((p(0.0, 0.0), p(2.0, 0.0)), (p(1.0, -1.0), p(1.0, 1.0))),
        0.0
    );
    assert_eq!(
        segment_gap((p(0.0, 0.0), p(2.0, 0.0)), (p(1.0, 0.5), p(1.0, 3.0))),
        0.5
    );
    assert_eq!(
        segment_gap((p(0.0, 0.0), p(2.0, 0.0)), (p(3.0, 0.0), p(5.0, 0.0))),
        1.0
    );
    let parallel = segment_gap((p(0.0, 0.0), p(2.0, 0.0)), (p(0.5, 0.7), p(1.5, 0.7)));
    assert!((parallel - 0.7).abs() < 1e-12, "{parallel}");
    assert_eq!(
        segment_gap((p(1.0, 1.0), p(1.0, 1.0)), (p(0.0, 0.0), p(2.0, 0.0))),
        1.0
    );
}

#[test]
fn of_two_vehicles_heading_for_one_crossing_exactly_one_yields() {
    // A (id 2) drives east along y = 0, B (id 9) north along x = 0, from many distances
    // and speeds: each looks at the other's CAM, and never do both go first, nor both
    // yield.
    let (a_id, b_id) = (StationId(2), StationId(9));
    let mut checked = 0;
    for a_far in [1.2, 1.8, 2.5, 3.2, 4.0] {
        for b_far in [1.2, 1.8, 2.5, 3.2, 4.0] {
            for a_speed in [0.5, 1.0, 1.5] {
                for b_speed in [0.5, 1.0, 1.5] {
                    let mut a_map = Ldm::new(LdmConfig::DEFAULT, a_id);
                    let b_cam = moving(cam(b_id.0, 0, 0.0, -b_far), NORTH, b_speed);
                    a_map.handle_cam(ms(0), &b_cam);
                    let mut b_map = Ldm::new(LdmConfig::DEFAULT, b_id);
                    let a_cam = moving(cam(a_id.0, 0, -a_far, 0.0), 0.0, a_speed);
                    b_map.handle_cam(ms(0), &a_cam);
                    let a = Own {
                        id: a_id,
                        point: Point2::new(-a_far, 0.0),
                        heading: 0.0,
                        speed: a_speed,
                    };
                    let b = Own {
                        id: b_id,
                        point: Point2::new(0.0, -b_far),
                        heading: NORTH,
                        speed: b_speed,
                    };
                    let a_yields = lookout().assess(a, &a_map, ms(0), None).is_some();
                    let b_yields = lookout().assess(b, &b_map, ms(0), None).is_some();
                    let case = (a_far, b_far, a_speed, b_speed);
                    // Each in the other's reach within the horizon: one must give way.
                    let reach = |v: f64| (0.3 * v + v * v / 2.0 + 1.0).max(3.0 * v + 1.0);
                    let soon = |far: f64, v: f64| (far - 0.9) / v < 2.9 && far < reach(v) - 0.1;
                    if soon(a_far, a_speed) && soon(b_far, b_speed) {
                        assert!(a_yields || b_yields, "neither yields: {case:?}");
                        checked += 1;
                    }
                    assert!(!(a_yields && b_yields), "both yield: {case:?}");
                }
            }
        }
    }
    assert!(checked >= 60, "{checked} cases in reach");
}

#[test]
fn a_stop_further_on_outweighs_a_slow_down_nearer() {
    // Goods 1.2 m ahead (they only slow), a person standing 1.6 m ahead (within the 1.8 m
    // stopping reach at 1 m/s): the advice is to stop, for the person.
    let mut cpm = cpm(100, 0, 0.0, 0.0, &[(1, 1.2, 0.0), (2, 1.6, 0.0)]);
    let mut objects: Vec<_> = cpm.perceived_objects.as_slice().to_vec();
    objects[1].object_class = ObjectClass::Pedestrian;
    cpm.perceived_objects = objects.try_into().unwrap();
    cpm.station_type = crate::codes::StationType::Beacon;
    let mut map = Ldm::new(LdmConfig::DEFAULT, ME);
    map.handle_cpm(ms(0), &cpm);
    let hazard = lookout()
        .assess(east(5, 0.0, 1.0), &map, ms(0), None)
        .unwrap();
    assert_eq!(
        (hazard.advice, hazard.along),
        (Advice::Stop, 1.6),
        "{hazard:?}"
    );
}

#[test]
fn along_a_route_that_turns_back_distances_add_up() {
    // East 2 m, then back west along y = 1 (a U-turn): a person standing at (1, 1) is
    // 2 + 1 + 1 = 4 m along, not 2.
    let mut map = Ldm::new(LdmConfig::DEFAULT, ME);
    map.handle_cpm(ms(0), &report(0, ObjectClass::Pedestrian, 1.0, 1.0));
    let mut watch = lookout();
    watch.set_route(&[
        Point2::new(2.0, 0.0),
        Point2::new(2.0, 1.0),
        Point2::new(-5.0, 1.0),
    ]);
    let hazard = watch.assess(east(5, 0.0, 1.5), &map, ms(0), None).unwrap();
    assert!((hazard.along - 4.0).abs() < 1e-9, "{hazard:?}");
}
