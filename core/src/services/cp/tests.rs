use super::*;
use nalgebra::Point2;

const ME: StationId = StationId(7);

fn service(config: CpConfig) -> CpService {
    CpService::new(config, ME, StationType::Iav).unwrap()
}

fn ms(millis: u64) -> Timestamp {
    Timestamp(millis)
}

fn origin() -> Position {
    Position::from_metres(Point2::new(20.0, 5.0)).unwrap()
}

/// An object at `distance` metres, `bearing` radians in the site frame.
fn object(track: u16, class: ObjectClass, distance: f64, bearing: f64) -> Detection {
    Detection {
        track_id: TrackId(track),
        class,
        offset: Vector2::new(distance * bearing.cos(), distance * bearing.sin()),
        yaw: 0.0,
        speed: 0.0,
        acceleration: 0.0,
    }
}

fn pallet(track: u16, distance: f64) -> Detection {
    object(track, ObjectClass::Object, distance, 0.0)
}

fn changes(cp: &mut CpService) -> Vec<RiskChange> {
    core::iter::from_fn(|| cp.poll_risk()).collect()
}

/// Heading east (0 rad).
fn scan(cp: &mut CpService, t: u64, detections: &[Detection]) {
    cp.handle_scan(ms(t), origin(), Some(0.0), detections)
        .unwrap();
}

#[test]
fn only_objects_within_the_observation_distance_go_into_the_cpm() {
    let mut cp = service(CpConfig::VEHICLE);
    scan(&mut cp, 0, &[pallet(1, 5.01)]);
    assert_eq!(cp.poll_cpm(ms(0)), None);
    assert_eq!(cp.next_wakeup(), None);
    scan(
        &mut cp,
        100,
        &[pallet(1, 6.0), pallet(2, 4.0), pallet(3, 2.5)],
    );
    let cpm = cp.poll_cpm(ms(100)).unwrap();
    let tracks: Vec<u16> = cpm.perceived_objects.iter().map(|o| o.track_id.0).collect();
    assert_eq!(tracks, [3, 2], "nearest first, the one at 6 m left out");
    assert_eq!(cpm.station_id, ME);
    assert_eq!(cpm.current_position, origin());
    let nearest = cpm.perceived_objects[0];
    assert_eq!(nearest.distance.metres(), 2.5);
    assert_eq!(nearest.relative_position.vector(), Vector2::new(2.5, 0.0));
    assert_eq!(nearest.object_class, ObjectClass::Object);
    assert_eq!(cpm.sensor_information.sensor_type, SensorType::Lidar);
}

#[test]
fn cpms_are_bounded_by_the_min_and_max_intervals_and_go_early_on_change() {
    let mut cp = service(CpConfig::VEHICLE);
    scan(&mut cp, 0, &[pallet(1, 3.0)]);
    assert!(cp.poll_cpm(ms(0)).is_some());
    // Unchanged: nothing until max_interval.
    scan(&mut cp, 500, &[pallet(1, 3.0)]);
    assert_eq!(cp.poll_cpm(ms(500)), None);
    assert_eq!(cp.next_wakeup(), Some(ms(1_000)));
    assert!(cp.poll_cpm(ms(1_000)).is_some());
    // A new object 50 ms later waits for min_interval (100 ms).
    scan(&mut cp, 1_050, &[pallet(1, 3.0), pallet(2, 4.0)]);
    assert_eq!(cp.poll_cpm(ms(1_050)), None);
    assert_eq!(cp.next_wakeup(), Some(ms(1_100)));
    assert_eq!(cp.poll_cpm(ms(1_100)).unwrap().perceived_objects.len(), 2);
    // Moving 0.4 m is not news, 0.6 m is.
    scan(&mut cp, 1_300, &[pallet(1, 3.4), pallet(2, 4.0)]);
    assert_eq!(cp.poll_cpm(ms(1_300)), None);
    scan(&mut cp, 1_400, &[pallet(1, 3.6), pallet(2, 4.0)]);
    assert!(cp.poll_cpm(ms(1_400)).is_some());
    // The last object leaving gives one empty CPM, then silence.
    scan(&mut cp, 1_600, &[]);
    assert_eq!(cp.poll_cpm(ms(1_600)).unwrap().perceived_objects.len(), 0);
    scan(&mut cp, 5_000, &[]);
    assert_eq!(cp.poll_cpm(ms(5_000)), None);
    assert_eq!(cp.next_wakeup(), None);
}

#[test]
fn an_object_within_the_safety_distance_stops_the_vehicle_until_it_is_clear() {
    let mut cp = service(CpConfig::VEHICLE);
    scan(&mut cp, 0, &[pallet(1, 1.01)]);
    assert!(!cp.stop_requested());
    assert!(changes(&mut cp).is_empty());

    scan(&mut cp, 100, &[pallet(1, 0.99)]);
    assert!(cp.stop_requested());
    let began = changes(&mut cp);
    assert_eq!(began.len(), 1);
    let RiskStep::Began(report) = began[0].step else {
        panic!("expected Began, got {began:?}");
    };
    assert_eq!(report.cause, CauseCode::CollisionRisk);
    assert_eq!(report.sub_cause, SubCauseCode::LongitudinalCollisionRisk);
    assert_eq!(report.position.point(), Point2::new(20.99, 5.0));
    assert_eq!(report.validity.seconds(), 3.0);

    // Within the clear margin (1.2 m) the risk lasts; beyond it, it ends.
    scan(&mut cp, 200, &[pallet(1, 1.15)]);
    assert!(cp.stop_requested());
    assert!(changes(&mut cp).is_empty());
    scan(&mut cp, 300, &[pallet(1, 1.25)]);
    assert!(!cp.stop_requested());
    assert_eq!(
        changes(&mut cp),
        [RiskChange {
            track_id: TrackId(1),
            step: RiskStep::Ended
        }]
    );
    // Coming back at 1.15 m is not a risk again (the margin only holds a risk).
    scan(&mut cp, 400, &[pallet(1, 1.15)]);
    assert!(!cp.stop_requested());
}

#[test]
fn a_risk_is_updated_while_it_lasts_and_ends_when_the_object_is_no_longer_seen() {
    let mut cp = service(CpConfig::VEHICLE);
    for t in (0..=2_500).step_by(100) {
        scan(&mut cp, t, &[pallet(1, 0.5)]);
    }
    let steps: Vec<RiskStep> = changes(&mut cp).into_iter().map(|c| c.step).collect();
    assert!(matches!(steps[0], RiskStep::Began(_)));
    assert_eq!(
        steps.len(),
        3,
        "Began at 0, Persists at 1 000 and 2 000: {steps:?}"
    );
    assert!(
        steps[1..]
            .iter()
            .all(|s| matches!(s, RiskStep::Persists(_)))
    );
    scan(&mut cp, 2_600, &[]);
    assert_eq!(
        changes(&mut cp).iter().map(|c| c.step).collect::<Vec<_>>(),
        [RiskStep::Ended]
    );
}

#[test]
fn a_changed_sub_cause_is_reported_early_but_not_sooner_than_the_min_interval() {
    let mut cp = service(CpConfig::VEHICLE);
    scan(&mut cp, 0, &[object(1, ObjectClass::Iav, 0.8, 0.0)]);
    changes(&mut cp);
    // Now at the side, 50 ms later: too soon; at 150 ms: reported.
    scan(&mut cp, 50, &[object(1, ObjectClass::Iav, 0.8, FRAC_PI_2)]);
    assert!(changes(&mut cp).is_empty());
    scan(&mut cp, 150, &[object(1, ObjectClass::Iav, 0.8, FRAC_PI_2)]);
    let step = changes(&mut cp).remove(0).step;
    let RiskStep::Persists(report) = step else {
        panic!("expected Persists, got {step:?}");
    };
    assert_eq!(report.sub_cause, SubCauseCode::LateralCollisionRisk);
}

#[test]
fn the_sub_cause_follows_the_geometry() {
    let speed = CpConfig::VEHICLE.moving_speed;
    let heading = Some(FRAC_PI_2); // the vehicle heads north
    let at = |bearing_deg: f64| object(1, ObjectClass::Iav, 0.8, (90.0 + bearing_deg).to_radians());
    let cases = [
        (at(0.0), SubCauseCode::LongitudinalCollisionRisk),
        (at(44.0), SubCauseCode::LongitudinalCollisionRisk),
        (at(-44.0), SubCauseCode::LongitudinalCollisionRisk),
        (at(180.0), SubCauseCode::LongitudinalCollisionRisk),
        (at(46.0), SubCauseCode::LateralCollisionRisk),
        (at(-90.0), SubCauseCode::LateralCollisionRisk),
    ];
    for (detection, expected) in cases {
        assert_eq!(
            sub_cause(heading, &detection, speed),
            expected,
            "{detection:?}"
        );
    }
    // At the side and driving across the vehicle's path (east or west): crossing.
    let mut crossing = at(-90.0);
    crossing.speed = 1.0;
    for yaw in [0.0, PI, 0.3, PI - 0.3] {
        crossing.yaw = yaw;
        assert_eq!(
            sub_cause(heading, &crossing, speed),
            SubCauseCode::CrossingCollisionRisk,
            "yaw {yaw}"
        );
    }
    // Driving alongside (north), or too slow to count as moving: lateral.
    crossing.yaw = FRAC_PI_2 + 0.2;
    assert_eq!(
        sub_cause(heading, &crossing, speed),
        SubCauseCode::LateralCollisionRisk
    );
    crossing.yaw = 0.0;
    crossing.speed = 0.05;
    assert_eq!(
        sub_cause(heading, &crossing, speed),
        SubCauseCode::LateralCollisionRisk
    );
    // A pedestrian anywhere is a vulnerable user; without a heading nothing else is known.
    let person = object(2, ObjectClass::Pedestrian, 0.5, 0.0);
    assert_eq!(
        sub_cause(heading, &person, speed),
        SubCauseCode::InvolvingVulnerableUser
    );
    assert_eq!(
        sub_cause(None, &person, speed),
        SubCauseCode::InvolvingVulnerableUser
    );
    assert_eq!(sub_cause(None, &at(0.0), speed), SubCauseCode::Unavailable);
}

#[test]
fn each_object_at_risk_is_its_own_event() {
    let mut cp = service(CpConfig::VEHICLE);
    scan(
        &mut cp,
        0,
        &[pallet(1, 0.9), object(2, ObjectClass::Pedestrian, 0.7, PI)],
    );
    let mut began: Vec<(u16, SubCauseCode)> = changes(&mut cp)
        .into_iter()
        .map(|c| match c.step {
            RiskStep::Began(report) => (c.track_id.0, report.sub_cause),
            other => panic!("expected Began, got {other:?}"),
        })
        .collect();
    began.sort_by_key(|(track, _)| *track);
    assert_eq!(
        began,
        [
            (1, SubCauseCode::LongitudinalCollisionRisk),
            (2, SubCauseCode::InvolvingVulnerableUser)
        ]
    );
    assert_eq!(cp.risks().count(), 2);
    scan(&mut cp, 100, &[object(2, ObjectClass::Pedestrian, 0.7, PI)]);
    assert_eq!(
        changes(&mut cp),
        [RiskChange {
            track_id: TrackId(1),
            step: RiskStep::Ended
        }]
    );
    assert!(cp.stop_requested());
}

#[test]
fn a_beacon_reports_what_it_sees_but_never_stops() {
    let mut cp = CpService::new(CpConfig::BEACON, StationId(900), StationType::Beacon).unwrap();
    cp.handle_scan(ms(0), origin(), None, &[pallet(1, 0.2), pallet(2, 14.0)])
        .unwrap();
    assert!(!cp.stop_requested());
    assert!(changes(&mut cp).is_empty());
    let cpm = cp.poll_cpm(ms(0)).unwrap();
    assert_eq!(cpm.station_type, StationType::Beacon);
    assert_eq!(cpm.perceived_objects.len(), 2);
}

#[test]
fn a_bad_detection_is_refused_and_counted_and_the_others_are_taken() {
    let mut cp = service(CpConfig::VEHICLE);
    let mut bad = pallet(9, 2.0);
    bad.offset.x = f64::NAN;
    let mut fast = pallet(8, 2.0);
    fast.speed = 50.0;
    let error = cp
        .handle_scan(ms(0), origin(), Some(0.0), &[bad, pallet(1, 0.5), fast])
        .unwrap_err();
    assert_eq!(error.track_id, TrackId(9));
    assert_eq!(error.skipped, 2);
    assert_eq!(cp.refused(), 2);
    assert!(cp.stop_requested());
    let cpm = cp.poll_cpm(ms(0)).unwrap();
    assert_eq!(cpm.perceived_objects.len(), 1);
    assert_eq!(cpm.perceived_objects[0].track_id, TrackId(1));
}

#[test]
fn configurations_that_cannot_work_are_refused() {
    let refused = |config: CpConfig| CpService::new(config, ME, StationType::Iav).unwrap_err();
    assert!(matches!(
        refused(CpConfig {
            safety_distance: Some(6.0),
            ..CpConfig::VEHICLE
        }),
        CpConfigError::SafetyBeyondObservation
    ));
    assert!(matches!(
        refused(CpConfig {
            observation_distance: f64::NAN,
            ..CpConfig::VEHICLE
        }),
        CpConfigError::Number { .. }
    ));
    assert!(matches!(
        refused(CpConfig {
            clear_margin: -0.1,
            ..CpConfig::VEHICLE
        }),
        CpConfigError::Number { .. }
    ));
    assert!(matches!(
        refused(CpConfig {
            risk_validity: Duration::from_millis(1_500),
            ..CpConfig::VEHICLE
        }),
        CpConfigError::RiskValidity
    ));
    assert!(matches!(
        refused(CpConfig {
            risk_validity: Duration::from_secs(1),
            ..CpConfig::VEHICLE
        }),
        CpConfigError::RiskValidity
    ));
    assert!(matches!(
        refused(CpConfig {
            min_interval: Duration::ZERO,
            ..CpConfig::VEHICLE
        }),
        CpConfigError::Intervals
    ));
}
