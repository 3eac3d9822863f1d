use super::*;
use crate::codes::{CauseCode, StationType, SubCauseCode};
use crate::services::den::{DenConfig, DenService, EventReport};
use crate::services::fixtures::{at, cam, cpm, mcm, ms};
use crate::units::{Distance, InformationQuality, ValidityDuration};

const ME: StationId = StationId(1);

fn ldm() -> Ldm {
    Ldm::new(LdmConfig::DEFAULT, ME)
}

fn changes(ldm: &mut Ldm) -> Vec<LdmChange> {
    core::iter::from_fn(|| ldm.poll_change()).collect()
}

#[test]
fn stations_appear_age_and_are_lost_when_silent() {
    let mut map = ldm();
    map.handle_cam(ms(0), &cam(ME.0, 0, 0.0, 0.0));
    map.handle_cam(ms(100), &cam(2, 100, 5.0, 0.0));
    assert_eq!(
        changes(&mut map),
        [LdmChange::StationAppeared(StationId(2))]
    );
    assert_eq!(map.stations().count(), 1, "its own CAM is left out");
    map.handle_cam(ms(1_100), &cam(2, 1_100, 6.0, 0.0));
    assert!(changes(&mut map).is_empty());
    assert_eq!(map.station(StationId(2)).unwrap().heard_at, ms(1_100));
    assert_eq!(map.next_wakeup(), Some(ms(4_100)));
    map.handle_timeout(ms(4_099));
    assert!(map.station(StationId(2)).is_some());
    map.handle_timeout(ms(4_100));
    assert_eq!(changes(&mut map), [LdmChange::StationLost(StationId(2))]);
    assert_eq!(map.stations().count(), 0);
}

#[test]
fn an_older_cam_arriving_late_does_not_overwrite_a_newer_one_even_across_the_wrap() {
    let mut map = ldm();
    map.handle_cam(ms(65_500), &cam(2, 65_500, 5.0, 0.0));
    map.handle_cam(ms(65_600), &cam(2, 65_600, 6.0, 0.0)); // generation time 64
    map.handle_cam(ms(65_610), &cam(2, 65_500, 5.0, 0.0));
    assert_eq!(
        map.station(StationId(2)).unwrap().point(),
        Point2::new(6.0, 0.0)
    );
}

#[test]
fn a_cpm_replaces_what_its_sender_reported_and_objects_lapse() {
    let mut map = ldm();
    map.handle_cpm(
        ms(0),
        &cpm(2, 0, 10.0, 0.0, &[(1, 2.0, 0.0), (2, 3.0, 1.0)]),
    );
    map.handle_cpm(ms(0), &cpm(3, 0, 0.0, 0.0, &[(1, 1.0, 0.0)]));
    assert_eq!(map.objects().count(), 3);
    map.handle_cpm(
        ms(500),
        &cpm(2, 500, 10.0, 0.0, &[(2, 3.0, 1.0), (4, 0.0, 1.0)]),
    );
    let (two, three) = (StationId(2), StationId(3));
    assert_eq!(
        changes(&mut map),
        [
            LdmChange::ObjectAppeared {
                reporter: two,
                track_id: TrackId(1)
            },
            LdmChange::ObjectAppeared {
                reporter: two,
                track_id: TrackId(2)
            },
            LdmChange::ObjectAppeared {
                reporter: three,
                track_id: TrackId(1)
            },
            LdmChange::ObjectAppeared {
                reporter: two,
                track_id: TrackId(4)
            },
            LdmChange::ObjectGone {
                reporter: two,
                track_id: TrackId(1)
            },
        ]
    );
    map.handle_cpm(ms(500), &cpm(2, 500, 10.0, 0.0, &[(2, 3.0, 1.0)]));
    assert!(
        changes(&mut map).is_empty(),
        "a CPM no newer than the last is ignored"
    );
    let mut points: Vec<Point2<f64>> = map.objects().map(|o| o.point).collect();
    points.sort_by(|a, b| a.x.total_cmp(&b.x));
    let expected = [(1.0, 0.0), (10.0, 1.0), (13.0, 1.0)].map(|(x, y)| Point2::new(x, y));
    assert_eq!(points, expected);
    // Station 3 says nothing more: its object lapses after 2 s; station 2's stays.
    map.handle_cpm(ms(1_500), &cpm(2, 1_500, 10.0, 0.0, &[(2, 3.0, 1.0)]));
    map.handle_timeout(ms(2_000));
    let reporters: Vec<StationId> = map.objects().map(|o| o.reporter).collect();
    assert_eq!(reporters, [StationId(2)]);
    assert_eq!(
        changes(&mut map),
        [
            LdmChange::ObjectGone {
                reporter: two,
                track_id: TrackId(4)
            },
            LdmChange::ObjectGone {
                reporter: three,
                track_id: TrackId(1)
            },
        ]
    );
}

#[test]
fn an_objects_velocity_comes_from_its_reporters_last_two_cpms() {
    let mut map = ldm();
    map.handle_cpm(
        ms(0),
        &cpm(7, 65_300, 10.0, 0.0, &[(1, 1.0, 0.0), (2, 0.0, 3.0)]),
    );
    assert!(
        map.objects().all(|o| o.velocity.is_none()),
        "one report tells no motion"
    );
    // 500 ms later across the generation-time wrap (65 300 → 264 ms): track 1 moved
    // 1 m north, track 2 is new.
    map.handle_cpm(
        ms(500),
        &cpm(7, 65_800, 10.0, 0.0, &[(1, 1.0, 1.0), (3, 0.0, 3.0)]),
    );
    let velocity = |map: &Ldm, track| {
        map.objects()
            .find(|o| o.object.track_id == TrackId(track))
            .map(|o| o.velocity)
    };
    let one = velocity(&map, 1).flatten().unwrap();
    assert!((one - Vector2::new(0.0, 2.0)).norm() < 1e-9, "{one}");
    assert_eq!(velocity(&map, 3), Some(None));
    // 100 ms on, 1 cm of sensor noise: too close to measure, the last velocity stays.
    map.handle_cpm(
        ms(600),
        &cpm(7, 65_900, 10.0, 0.0, &[(1, 1.01, 1.0), (3, 0.0, 3.0)]),
    );
    let one = velocity(&map, 1).flatten().unwrap();
    assert!((one - Vector2::new(0.0, 2.0)).norm() < 1e-9, "{one}");
    // Half a second after the last measure, 2 cm further: standing, not creeping.
    map.handle_cpm(
        ms(1000),
        &cpm(7, 66_300, 10.0, 0.0, &[(1, 1.02, 1.0), (3, 0.0, 3.0)]),
    );
    assert_eq!(velocity(&map, 1), Some(Some(Vector2::zeros())));
    assert_eq!(velocity(&map, 3), Some(Some(Vector2::zeros())));
}

#[test]
fn the_corridor_ahead_holds_stations_and_objects_nearest_first() {
    let mut map = ldm();
    map.handle_cam(ms(0), &cam(2, 0, 8.0, 0.5)); // ahead, inside
    map.handle_cam(ms(0), &cam(3, 0, 4.0, 2.0)); // ahead, too far to the side
    map.handle_cam(ms(0), &cam(4, 0, -3.0, 0.0)); // behind
    map.handle_cpm(ms(0), &cpm(5, 0, 0.0, 10.0, &[(7, 3.0, -10.3)])); // object at (3, -0.3)
    let hits = map.in_corridor(Point2::new(0.0, 0.0), 0.0, 10.0, 1.0);
    let what: Vec<Occupant> = hits.iter().map(|h| h.what).collect();
    assert_eq!(
        what,
        [
            Occupant::Object {
                reporter: StationId(5),
                track_id: TrackId(7)
            },
            Occupant::Station(StationId(2)),
        ]
    );
    assert!((hits[0].along - 3.0).abs() < 1e-9 && (hits[0].lateral + 0.3).abs() < 1e-9);
    // Heading north, the same stations are not in the way.
    assert!(
        map.in_corridor(
            Point2::new(0.0, 0.0),
            core::f64::consts::FRAC_PI_2,
            10.0,
            1.0
        )
        .iter()
        .all(|hit| hit.what != Occupant::Station(StationId(2)))
    );
    let near = map.stations_near(Point2::new(0.0, 0.0), 5.0);
    let ids: Vec<u32> = near.iter().map(|(s, _)| s.cam.station_id.0).collect();
    assert_eq!(ids, [4, 3]);
}

#[test]
fn events_follow_the_den_table_and_are_found_near_a_route() {
    let mut origin = DenService::new(DenConfig::DEFAULT, StationId(2), StationType::Iav).unwrap();
    let mut den = DenService::new(DenConfig::DEFAULT, ME, StationType::Iav).unwrap();
    let mut map = ldm();
    let report = |x, y| EventReport {
        cause: CauseCode::Obstacle,
        sub_cause: SubCauseCode::Unavailable,
        position: at(x, y),
        distance: Distance::from_metres(1.0).unwrap(),
        quality: InformationQuality::HIGHEST,
        validity: ValidityDuration::new(10).unwrap(),
    };
    let near = origin.trigger(ms(0), report(5.0, 0.4));
    let far = origin.trigger(ms(0), report(5.0, 3.0));
    while let Some(denm) = origin.poll_denm() {
        den.handle_denm(ms(1), &denm).unwrap();
    }
    while let Some(event) = den.poll_event() {
        map.handle_den_event(ms(1), &event);
    }
    let route = [
        Point2::new(0.0, 0.0),
        Point2::new(10.0, 0.0),
        Point2::new(10.0, 10.0),
    ];
    let found: Vec<ActionId> = map
        .events_near_route(&route, 1.0)
        .iter()
        .map(|e| e.denm.management_container.action_id)
        .collect();
    assert_eq!(found, [near]);
    assert_eq!(map.events().count(), 2);
    origin.cancel(ms(100), far).unwrap();
    den.handle_denm(ms(101), &origin.poll_denm().unwrap())
        .unwrap();
    map.handle_den_event(ms(101), &den.poll_event().unwrap());
    assert_eq!(map.events().count(), 1);
}

#[test]
fn claims_are_made_released_and_lapse() {
    let mut map = ldm();
    let i = IntersectionId(4);
    map.handle_mcm(ms(0), &mcm(2, 0, 4, ManeuverPhase::Request));
    map.handle_mcm(ms(100), &mcm(2, 100, 4, ManeuverPhase::Crossing));
    map.handle_mcm(ms(100), &mcm(3, 100, 4, ManeuverPhase::Request));
    map.handle_mcm(ms(100), &mcm(3, 100, 5, ManeuverPhase::Request));
    assert_eq!(map.claims(i).count(), 2);
    assert_eq!(
        map.claims(i).next().unwrap().mcm.phase,
        ManeuverPhase::Crossing
    );
    map.handle_mcm(ms(200), &mcm(2, 200, 4, ManeuverPhase::Cleared));
    // A late REQUEST repetition does not bring the claim back.
    map.handle_mcm(ms(210), &mcm(2, 100, 4, ManeuverPhase::Request));
    assert_eq!(map.claims(i).count(), 1);
    map.handle_timeout(ms(3_100));
    let station = |n| StationId(n);
    assert_eq!(
        changes(&mut map),
        [
            LdmChange::Claimed {
                station: station(2),
                intersection: i
            },
            LdmChange::Claimed {
                station: station(3),
                intersection: i
            },
            LdmChange::Claimed {
                station: station(3),
                intersection: IntersectionId(5)
            },
            LdmChange::Released {
                station: station(2),
                intersection: i
            },
            LdmChange::Released {
                station: station(3),
                intersection: i
            },
            LdmChange::Released {
                station: station(3),
                intersection: IntersectionId(5)
            },
        ]
    );
    assert_eq!(map.claims(i).count(), 0);
}

/// The next wake-up by a search of every entry: what the queues of heard times must give.
fn searched_wakeup(map: &Ldm) -> Option<Timestamp> {
    let config = map.config;
    let stations = map
        .stations
        .values()
        .map(|s| s.heard_at.plus(config.station_ttl));
    let objects = map
        .objects
        .values()
        .map(|(_, heard_at, _)| heard_at.plus(config.object_ttl));
    let claims = map
        .claims
        .values()
        .map(|c| c.heard_at.plus(config.claim_ttl));
    stations.chain(objects).chain(claims).min()
}

#[test]
fn the_next_wake_up_is_the_earliest_expiry_of_any_entry_through_refreshes_and_lapses() {
    use crate::random::SplitMix64;
    for seed in 0..20 {
        let mut rng = SplitMix64::new(seed);
        let mut map = ldm();
        let mut now = 0;
        for _ in 0..400 {
            now += rng.up_to(Duration::from_millis(120)).as_millis() as u64;
            let station = 2 + (rng.up_to(Duration::from_millis(6)).as_millis() as u32);
            match rng.up_to(Duration::from_millis(4)).as_millis() {
                0 => map.handle_cam(ms(now), &cam(station, now, 1.0, 0.0)),
                1 => map.handle_cpm(ms(now), &cpm(station, now, 0.0, 0.0, &[(1, 1.0, 0.0)])),
                2 => map.handle_mcm(
                    ms(now),
                    &mcm(station, now, 3, crate::codes::ManeuverPhase::Request),
                ),
                _ => {
                    // On time, as a driver calls it, or late.
                    if let Some(wake) = map.next_wakeup() {
                        now = now.max(wake.millis());
                    }
                    map.handle_timeout(ms(now));
                }
            }
            assert_eq!(
                map.next_wakeup(),
                searched_wakeup(&map),
                "seed {seed} at {now}"
            );
        }
    }
}
