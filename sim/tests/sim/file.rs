//! Scenario files: the example in `scenarios/` runs safely, and broken files are refused
//! with what is wrong and where.

use std::time::Duration;

use coop_sim::scenario::file::ScenarioFileError;

use coop_sim::scenario::file::load;

use coop::services::negotiation::ConflictTable;
use coop_sim::scenario::file::parse;
use coop_sim::{SimOptions, SimPolicy, run};

const EXAMPLE: &str = concat!(env!("CARGO_MANIFEST_DIR"), "/../scenarios/cross-dock.json");

#[tokio::test]
async fn the_example_file_runs_safely_under_every_policy() {
    let scenario = load(std::path::Path::new(EXAMPLE)).expect("the example loads");
    assert_eq!(scenario.name, "cross-dock");
    assert_eq!(scenario.robots.len(), 5);
    assert_eq!((scenario.goods.len(), scenario.random_goods), (1, 1));
    assert_eq!(scenario.walkers.len(), 1);
    assert_eq!(scenario.robots[3].priority, 3);
    assert_eq!(scenario.robots[4].limits.max_speed, 1.0);
    // The cross aisle meets both wide aisles; the one-way aisle at x = 0 joins their ends
    // at corners, where only two ways meet.
    assert_eq!(scenario.map.intersections().len(), 2);
    for policy in [
        SimPolicy::Priority,
        SimPolicy::Strong,
        SimPolicy::Supervisor,
    ] {
        let options = SimOptions {
            duration: Duration::from_secs(60),
            ..SimOptions::default()
        };
        let report = run(&scenario, policy, &options).await.expect("a run");
        assert_eq!(report.collisions, 0, "{policy:?}");
        assert_eq!(report.conflict_zone_violations, 0, "{policy:?}");
        assert_eq!(report.entered_without_grant, 0, "{policy:?}");
        assert_eq!(report.deadlocks, 0, "{policy:?}");
        assert!(
            report.missions_completed >= 5,
            "{policy:?}: {}",
            report.missions_completed
        );
    }
}

/// A small valid file, with `change` applied to its JSON.
fn variant(change: impl FnOnce(&mut serde_json::Value)) -> String {
    let mut file = serde_json::json!({
        "name": "t",
        "aisles": [
            { "points": [[0, 0], [20, 0]], "lane_width": 2.0 },
            { "points": [[10, -10], [10, 10]], "lane_width": 2.0 }
        ],
        "stations": { "a": [2, 0], "b": [18, 0] },
        "robots": [ { "start": "a", "goals": ["b"] } ]
    });
    change(&mut file);
    file.to_string()
}

#[test]
fn broken_files_are_refused_with_the_reason() {
    assert!(parse(&variant(|_| {})).is_ok(), "the base is valid");
    let refused =
        |change: fn(&mut serde_json::Value)| parse(&variant(change)).expect_err("refused");
    let unknown = refused(|f| f["robots"][0]["goals"][0] = "nowhere".into());
    assert!(
        matches!(&unknown, ScenarioFileError::UnknownStation { robot: 0, station } if station == "nowhere"),
        "{unknown}"
    );
    let centre = refused(|f| f["stations"]["b"] = serde_json::json!([10, 0]));
    assert!(
        matches!(centre, ScenarioFileError::AtIntersection { .. }),
        "{centre}"
    );
    assert!(centre.to_string().contains("centre of an intersection"));
    let typo = refused(|f| f["robots"][0]["goal"] = serde_json::json!(["b"]));
    let message = typo.to_string();
    assert!(
        message.contains("robots[0]") && message.contains("goal"),
        "{message}"
    );
    let off = refused(|f| f["stations"]["a"] = serde_json::json!([2, 5]));
    assert!(off.to_string().contains("on no aisle"), "{off}");
    let still = refused(|f| {
        f["pedestrians"] = serde_json::json!([{ "from": [5, -3], "to": [5, 3], "speed": 0 }]);
    });
    assert!(matches!(still, ScenarioFileError::Bad(_)), "{still}");
    let flat = refused(|f| f["shelves"] = serde_json::json!([{ "min": [3, 2], "max": [1, 4] }]));
    assert!(flat.to_string().contains("shelf 0"), "{flat}");
    let blind = refused(|f| f["cameras"] = serde_json::json!([{ "at": [10, 0], "range": -1 }]));
    assert!(blind.to_string().contains("camera 0"), "{blind}");
    let seeing = parse(&variant(|f| {
        f["shelves"] = serde_json::json!([{ "min": [1, 1.5], "max": [9, 8] }]);
        f["cameras"] = serde_json::json!([{ "at": [10, 0], "range": 12 }]);
    }))
    .expect("shelves and a camera");
    assert_eq!(seeing.shelves.len(), 1);
    assert_eq!(seeing.shelves[0].max, nalgebra::Point2::new(9.0, 8.0));
    assert_eq!(seeing.cameras[0].range, 12.0);
    // One vehicle inside at a time unless the file says its crossroads let more in.
    let base = parse(&variant(|_| {})).expect("the base");
    assert_eq!(base.conflicts, ConflictTable::All);
    let crossroads = parse(&variant(|f| f["conflicts"] = "four_way".into())).expect("four_way");
    assert_eq!(crossroads.conflicts, ConflictTable::four_way());
    let unknown_table = refused(|f| f["conflicts"] = "some".into());
    assert!(
        unknown_table.to_string().contains("conflicts"),
        "{unknown_table}"
    );
    let idle = refused(|f| f["robots"][0]["goals"] = serde_json::json!([]));
    assert!(matches!(idle, ScenarioFileError::NoGoals(0)), "{idle}");
    let missing = load(std::path::Path::new("no/such/file.json")).expect_err("no file");
    assert!(matches!(missing, ScenarioFileError::Io { .. }), "{missing}");
}
