//! The simulator's crossroads (the paper's Gazebo test): four robots, one per arm, cross
//! at once. Every robot is a real station with its own services on the virtual-clock memory bus, every
//! message UPER-encoded.

use std::time::Duration;

use coop_sim::report::RunReport;

use coop_sim::SimOptions;

use coop_sim::SimPolicy;

use coop_sim::run;

use coop::transport::memory::{Loss, Netem};
use coop_sim::scenario;

const COOPERATIVE: [SimPolicy; 3] = [
    SimPolicy::Priority,
    SimPolicy::Strong,
    SimPolicy::Supervisor,
];

async fn crossroads(policy: SimPolicy, options: &SimOptions) -> RunReport {
    simulate("crossroads", policy, options).await
}

async fn simulate(name: &str, policy: SimPolicy, options: &SimOptions) -> RunReport {
    let scenario = scenario::by_name(name, None).expect("a valid built-in scenario");
    let report = run(&scenario, policy, options).await.expect("a run");
    println!("{name}: {report:?}");
    assert_eq!(
        report.missions_completed,
        scenario.robots.len() as u64,
        "{name}: every robot crosses: {report:?}"
    );
    report
}

fn assert_safe(report: &RunReport) {
    assert_eq!(report.collisions, 0, "{report:?}");
    assert_eq!(report.conflict_zone_violations, 0, "{report:?}");
    assert_eq!(report.entered_without_grant, 0, "{report:?}");
    assert_eq!(report.deadlocks, 0, "{report:?}");
}

/// The crossroads (four robots straight across) and the deadlock (two facing robots
/// turning left across each other), under each policy, over `seeds`.
async fn every_policy_is_safe(netem: Netem, seeds: std::ops::RangeInclusive<u64>) {
    for name in ["crossroads", "deadlock"] {
        for policy in COOPERATIVE {
            for seed in seeds.clone() {
                let options = SimOptions {
                    seed,
                    netem,
                    ..SimOptions::default()
                };
                assert_safe(&simulate(name, policy, &options).await);
            }
        }
    }
}

#[tokio::test]
async fn every_cooperative_policy_crosses_safely() {
    every_policy_is_safe(Netem::delay(Duration::from_millis(2)), 1..=3).await;
}

#[tokio::test]
async fn with_thirty_percent_loss_they_still_cross_safely() {
    let netem = Netem {
        loss: Loss::Random(0.3),
        ..Netem::delay(Duration::from_millis(2))
    };
    every_policy_is_safe(netem, 1..=5).await;
}

#[tokio::test]
async fn without_cooperation_robots_meet_in_the_conflict_zone() {
    for name in ["crossroads", "deadlock"] {
        for baseline in [SimPolicy::None, SimPolicy::Aware] {
            let report = simulate(name, baseline, &SimOptions::default()).await;
            // Two robots that see each other coming by their CAMs may give way without
            // negotiating; four at once do not.
            if (name, baseline) == ("deadlock", SimPolicy::Aware) {
                assert_eq!(report.collisions, 0, "{report:?}");
                continue;
            }
            assert!(
                report.conflict_zone_violations > 0,
                "{name}, {baseline:?}: the baseline should show what negotiation prevents: {report:?}"
            );
        }
    }
}

#[tokio::test]
async fn robots_on_sensors_only_send_and_hear_nothing_while_aware_ones_share_alerts() {
    // obstacles: goods block an aisle, and the robot that finds them raises an alert.
    let options = SimOptions::default();
    let scenario = scenario::by_name("obstacles", None).expect("a built-in scenario");
    let sensors_only = run(&scenario, SimPolicy::None, &options)
        .await
        .expect("a run");
    let aware = run(&scenario, SimPolicy::Aware, &options)
        .await
        .expect("a run");
    assert_eq!(
        (sensors_only.messages, sensors_only.deliveries),
        (0, 0),
        "{sensors_only:?}"
    );
    assert!(
        sensors_only.obstacle_alerts > 0,
        "it still finds the goods: {sensors_only:?}"
    );
    use coop::MessageKind;
    let denms = aware
        .traffic
        .get(&MessageKind::Denm)
        .map_or(0, |t| t.messages);
    assert!(aware.obstacle_alerts > 0 && denms > 0, "{aware:?}");
    assert!(
        aware.deliveries > aware.messages,
        "others hear them: {aware:?}"
    );
    assert!(!aware.traffic.contains_key(&MessageKind::Mcm), "{aware:?}");
}

#[tokio::test]
async fn the_same_seed_gives_the_same_run() {
    let netem = Netem {
        loss: Loss::Random(0.2),
        ..Netem::delay(Duration::from_millis(2))
    };
    let options = SimOptions {
        seed: 7,
        netem,
        ..SimOptions::default()
    };
    let first = crossroads(SimPolicy::Priority, &options).await;
    let second = crossroads(SimPolicy::Priority, &options).await;
    assert_eq!(first, second);
}

#[tokio::test]
async fn traffic_is_counted_per_kind_in_true_encoded_bytes() {
    use coop::MessageKind;
    use coop::codec::CodecId;
    let uper = crossroads(SimPolicy::Priority, &SimOptions::default()).await;
    let json_options = SimOptions {
        codec: CodecId::Json,
        ..SimOptions::default()
    };
    let json = crossroads(SimPolicy::Priority, &json_options).await;
    let total: u64 = uper.traffic.values().map(|t| t.messages).sum();
    assert_eq!(
        total, uper.messages,
        "every published message is counted once"
    );
    for kind in [MessageKind::Cam, MessageKind::Mcm, MessageKind::AckMcm] {
        let (u, j) = (uper.traffic[&kind], json.traffic[&kind]);
        assert!(u.messages > 0, "{kind:?}: {uper:?}");
        // The codec changes the bytes, not what the stations do.
        assert_eq!(u.messages, j.messages, "{kind:?}");
        assert!(
            j.bytes > 5 * u.bytes,
            "{kind:?}: JSON {} B, UPER {} B",
            j.bytes,
            u.bytes
        );
    }
    // On sensors only nothing goes out; with awareness alone, everything but negotiation.
    let sensors_only = crossroads(SimPolicy::None, &SimOptions::default()).await;
    assert_eq!(
        (sensors_only.messages, sensors_only.traffic.len()),
        (0, 0),
        "{sensors_only:?}"
    );
    let aware = crossroads(SimPolicy::Aware, &SimOptions::default()).await;
    assert!(aware.traffic[&MessageKind::Cam].messages > 0, "{aware:?}");
    assert!(!aware.traffic.contains_key(&MessageKind::Mcm), "{aware:?}");
}

#[tokio::test]
async fn a_robot_that_cannot_drive_is_refused_before_the_run() {
    let mut bad_limits = scenario::crossroads().expect("a valid scenario");
    bad_limits.robots[2].limits.max_decel = 0.0;
    let mut no_body = scenario::crossroads().expect("a valid scenario");
    no_body.robots[0].radius = f64::NAN;
    let mut off_map = scenario::crossroads().expect("a valid scenario");
    off_map.robots[1].start = coop_sim::world::map::NodeId(99);
    for (scenario, robot, words) in [
        (bad_limits, 2, "positive and finite"),
        (no_body, 0, "radius must be positive"),
        (off_map, 1, "waypoint 99, which is not on the map"),
    ] {
        let error = run(&scenario, SimPolicy::Priority, &SimOptions::default())
            .await
            .expect_err("refused");
        let text = error.to_string();
        assert!(
            text.starts_with(&format!("robot {robot}: ")) && text.contains(words),
            "{text}"
        );
    }
}

/// The paper's traffic plan and the obstacles site, each robot on a looping mission:
/// safety over seeds, with and without loss, under every cooperative policy.
async fn looping(name: &str, policy: SimPolicy, seed: u64, loss: f64, secs: u64) -> RunReport {
    let scenario = scenario::by_name(name, None).expect("a valid built-in scenario");
    let options = SimOptions {
        seed,
        netem: Netem {
            loss: if loss > 0.0 {
                Loss::Random(loss)
            } else {
                Loss::None
            },
            ..Netem::delay(Duration::from_millis(2))
        },
        duration: Duration::from_secs(secs),
        ..SimOptions::default()
    };
    let report = run(&scenario, policy, &options).await.expect("a run");
    assert_eq!(
        report.collisions,
        0,
        "{name} {policy:?} seed {seed}: {}",
        brief(&report)
    );
    assert_eq!(
        report.conflict_zone_violations, 0,
        "{name} {policy:?} seed {seed}"
    );
    assert_eq!(
        report.entered_without_grant, 0,
        "{name} {policy:?} seed {seed}"
    );
    report
}

#[tokio::test]
async fn the_paper_plan_runs_without_collision_or_violation_over_seeds_and_loss() {
    for policy in COOPERATIVE {
        for (seed, loss) in [(1, 0.0), (2, 0.0), (3, 0.3), (4, 0.3)] {
            let report = looping("bahnes", policy, seed, loss, 150).await;
            assert_eq!(report.deadlocks, 0, "{policy:?} {seed}: {}", brief(&report));
            // Ten robots on loops of 40 to 120 m for 90 s: dozens of tasks.
            assert!(
                report.missions_completed >= 30,
                "{policy:?} {seed}: {}",
                brief(&report)
            );
            assert!(
                report.goods_passed + report.obstacle_alerts > 0,
                "goods met: {}",
                brief(&report)
            );
        }
    }
}

#[tokio::test]
async fn goods_are_passed_or_turned_back_from_and_pedestrians_let_by() {
    for policy in COOPERATIVE {
        for (seed, loss) in [(1, 0.0), (2, 0.0), (3, 0.3)] {
            let report = looping("obstacles", policy, seed, loss, 150).await;
            assert_eq!(report.deadlocks, 0, "{policy:?} {seed}: {}", brief(&report));
            assert!(report.goods_passed >= 2, "{}", brief(&report));
            // The first robot down the aisle at x = 10 finds the pallet, raises the alert
            // and turns back; the other, told, never goes there.
            assert_eq!(report.obstacle_alerts, 1, "{}", brief(&report));
            assert_eq!(report.turned_back, 1, "{}", brief(&report));
            assert!(report.missions_completed >= 10, "{}", brief(&report));
        }
    }
}

#[tokio::test]
async fn robots_on_a_grid_share_its_intersections_safely() {
    let scenario = scenario::by_name("grid", Some(24)).expect("a valid built-in scenario");
    assert_eq!(scenario.robots.len(), 24);
    assert!(
        scenario.map.intersections().len() >= 9,
        "a 4 × 4 grid at least"
    );
    for policy in COOPERATIVE {
        let options = SimOptions {
            duration: Duration::from_secs(60),
            ..SimOptions::default()
        };
        let report = run(&scenario, policy, &options).await.expect("a run");
        let summary = brief(&report);
        assert_eq!(report.collisions, 0, "{policy:?}: {summary}");
        assert_eq!(report.conflict_zone_violations, 0, "{policy:?}: {summary}");
        assert_eq!(report.entered_without_grant, 0, "{policy:?}: {summary}");
        assert_eq!(report.deadlocks, 0, "{policy:?}: {summary}");
        assert!(report.missions_completed >= 24, "{policy:?}: {summary}");
    }
}

#[tokio::test]
async fn on_a_tiled_grid_robots_handle_their_neighbourhood_not_the_fleet() {
    let tiled = scenario::by_name("grid", Some(84)).expect("a valid built-in scenario");
    assert!(tiled.tiling.is_some(), "the grid is tiled by default");
    let mut site_wide = tiled.clone();
    site_wide.tiling = None;
    let options = SimOptions {
        duration: Duration::from_secs(20),
        ..SimOptions::default()
    };
    let near = run(&tiled, SimPolicy::Priority, &options)
        .await
        .expect("a run");
    let all = run(&site_wide, SimPolicy::Priority, &options)
        .await
        .expect("a run");
    for report in [&near, &all] {
        let summary = brief(report);
        assert_eq!(report.collisions, 0, "{summary}");
        assert_eq!(report.conflict_zone_violations, 0, "{summary}");
        assert_eq!(report.entered_without_grant, 0, "{summary}");
        assert_eq!(report.deadlocks, 0, "{summary}");
    }
    // Hearing less costs no work: a robot still hears every answer addressed to it.
    assert!(
        near.missions_completed >= 4 && near.missions_completed * 10 >= all.missions_completed * 8,
        "missions: tiled {} against site-wide {}",
        near.missions_completed,
        all.missions_completed
    );
    // A 60 m square of 7 × 7 intersections: each robot hears some 40 × 40 m of it.
    assert!(
        near.deliveries * 2 < all.deliveries,
        "tiled {} against site-wide {}",
        near.deliveries,
        all.deliveries
    );
    assert_eq!(
        near,
        run(&tiled, SimPolicy::Priority, &options)
            .await
            .expect("a run"),
        "the same run again"
    );
}

#[test]
fn the_bahnes_plan_enters_at_least_four_intersections_from_different_sides() {
    use std::collections::{BTreeMap, BTreeSet};
    let bahnes = scenario::by_name("bahnes", None).expect("a valid built-in scenario");
    let map = &bahnes.map;
    // For each intersection, the lanes the robots' planned routes enter it by.
    let mut entered_by: BTreeMap<usize, BTreeSet<usize>> = BTreeMap::new();
    for robot in &bahnes.robots {
        let mut at = robot.start;
        let rounds = if robot.mission.repeat { 2 } else { 1 };
        let goals = robot.mission.goals.iter().cycle();
        for &goal in goals.take(robot.mission.goals.len() * rounds) {
            let route = map
                .route(at, goal)
                .expect("every goal of the plan is reachable");
            for lane in route.lanes {
                let end = map.lane(lane).to;
                if map.intersection_at(end).is_some() {
                    entered_by.entry(end.0).or_default().insert(lane.0);
                }
            }
            at = goal;
        }
    }
    let from_several_sides = entered_by.values().filter(|lanes| lanes.len() >= 2).count();
    println!("intersections entered by each number of lanes: {entered_by:?}");
    assert!(
        from_several_sides >= 4,
        "only {from_several_sides} intersections are entered from two sides or more"
    );
}

/// A report's counts, without the picture.
fn brief(report: &RunReport) -> String {
    format!(
        "collisions {} emergency stops {} near misses {} closest {:?} violations {} \
         without grant {} deadlocks {} missions {} passed {} alerts {} turned back {} \
         skipped {} stops {}",
        report.collisions,
        report.emergency_stops,
        report.near_misses,
        report.closest_m,
        report.conflict_zone_violations,
        report.entered_without_grant,
        report.deadlocks,
        report.missions_completed,
        report.goods_passed,
        report.obstacle_alerts,
        report.turned_back,
        report.tasks_skipped,
        report.stops
    )
}

#[tokio::test]
async fn signed_runs_go_as_unsigned_ones_every_message_92_bytes_longer() {
    for (name, policy) in [
        ("crossroads", SimPolicy::Priority),
        ("deadlock", SimPolicy::Supervisor),
    ] {
        let scene = scenario::by_name(name, None).expect("a valid built-in scenario");
        let plain = run(&scene, policy, &SimOptions::default())
            .await
            .expect("a run");
        let options = SimOptions {
            secure: true,
            ..SimOptions::default()
        };
        let signed = run(&scene, policy, &options).await.expect("a run");
        // Every station verified every message it was handed: nothing was refused, so
        // the run is the same run.
        assert!(signed.secure && !plain.secure);
        assert_eq!(
            (
                signed.missions_completed,
                signed.collisions,
                signed.conflict_zone_violations
            ),
            (plain.missions_completed, 0, 0),
            "{name}: {}",
            brief(&signed)
        );
        assert_eq!(signed.deliveries, plain.deliveries, "{name}");
        assert_eq!(
            signed.mean_intersection_wait_s,
            plain.mean_intersection_wait_s
        );
        assert_eq!(signed.traffic.len(), plain.traffic.len());
        for (kind, traffic) in &plain.traffic {
            let with_signature = signed.traffic[kind];
            assert_eq!(with_signature.messages, traffic.messages, "{name} {kind:?}");
            assert_eq!(
                with_signature.bytes,
                traffic.bytes + 92 * traffic.messages,
                "{name} {kind:?}"
            );
        }
    }
}

#[tokio::test]
async fn a_seed_varies_every_scenario_and_the_same_seed_replays_it() {
    // Without loss, the network draws nothing: what differs is the robots' shift.
    let options = |seed| SimOptions {
        seed,
        duration: Duration::from_secs(40),
        ..SimOptions::default()
    };
    for name in scenario::BUILT_IN {
        let robots = (name == "grid").then_some(12);
        let scenario = scenario::by_name(name, robots).expect("a built-in scenario");
        let one = run(&scenario, SimPolicy::Priority, &options(1))
            .await
            .expect("a run");
        let again = run(&scenario, SimPolicy::Priority, &options(1))
            .await
            .expect("a run");
        let two = run(&scenario, SimPolicy::Priority, &options(2))
            .await
            .expect("a run");
        assert_eq!(one, again, "{name}: one seed, one run");
        assert_ne!(
            one.picture.trajectories, two.picture.trajectories,
            "{name}: seeds 1 and 2 drove the same"
        );
    }
}

/// `blind-corners` run `seeds` times under `policy`, with or without its ceiling camera,
/// and with the robots of the north-south aisle or without (then robots meet only
/// people): the sums of collisions, emergency stops and near misses, and the closest
/// approach.
async fn blind_corners(
    policy: SimPolicy,
    camera: bool,
    crossing_robots: bool,
    seeds: u64,
) -> (u64, u64, u64, f64) {
    let mut scenario = scenario::by_name("blind-corners", None).expect("built in");
    if !camera {
        scenario.cameras.clear();
    }
    if !crossing_robots {
        scenario.robots.retain(|robot| robot.group == 0);
    }
    let mut sums = (0, 0, 0, f64::INFINITY);
    for seed in 1..=seeds {
        let options = SimOptions {
            seed,
            ..SimOptions::default()
        };
        let report = run(&scenario, policy, &options).await.expect("a run");
        println!("{policy:?} camera {camera} seed {seed}: {}", brief(&report));
        sums.0 += report.collisions;
        sums.1 += report.emergency_stops;
        sums.2 += report.near_misses;
        sums.3 = sums.3.min(report.closest_m.unwrap_or(f64::INFINITY));
        if policy.negotiates() {
            assert_eq!(report.conflict_zone_violations, 0, "seed {seed}");
            assert_eq!(report.entered_without_grant, 0, "seed {seed}");
            assert_eq!(report.deadlocks, 0, "seed {seed}");
        }
    }
    sums
}

#[tokio::test]
async fn at_blind_corners_robots_told_what_others_see_brake_hard_less_and_never_touch() {
    let seeds = 3;
    let alone = blind_corners(SimPolicy::None, false, true, seeds).await;
    let aware = blind_corners(SimPolicy::Aware, true, true, seeds).await;
    let negotiated = blind_corners(SimPolicy::Priority, true, true, seeds).await;
    println!("sensors alone {alone:?}, aware {aware:?}, negotiated {negotiated:?}");
    assert!(
        alone.1 > 0 && alone.0 + alone.2 > 0,
        "shelves hide what comes: {alone:?}"
    );
    for (what, sums) in [("aware", aware), ("negotiated", negotiated)] {
        assert_eq!(sums.0, 0, "{what}: no collision: {sums:?}");
        assert!(
            sums.1 * 3 < alone.1,
            "{what}: a third of the emergency stops: {sums:?} vs {alone:?}"
        );
    }
    // Aware robots that give way to each other still pass close in the crossing;
    // negotiated, they cross one at a time: none comes within a near miss.
    assert_eq!(negotiated.2, 0, "{negotiated:?}");
    assert!(negotiated.3 >= coop_sim::world::NEAR_MISS, "{negotiated:?}");
}

#[tokio::test]
async fn the_camera_shows_robots_the_people_behind_the_shelves() {
    // One aisle's robots: the people crossing it are all they meet at the corners.
    let seeds = 3;
    let seen = blind_corners(SimPolicy::Aware, true, false, seeds).await;
    let unseen = blind_corners(SimPolicy::Aware, false, false, seeds).await;
    println!("with the camera {seen:?}, without {unseen:?}");
    assert_eq!(seen.0, 0, "{seen:?}");
    // Told of the people before they step out, robots keep further from them.
    assert!(
        seen.2 < unseen.2 && seen.3 > unseen.3,
        "with the camera {seen:?}, without {unseen:?}"
    );
}
