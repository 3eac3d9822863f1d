//! `coop sim --live`: the same scenarios with every robot (and supervisor beacon) a real
//! Zenoh peer on 127.0.0.1, each station's services driven by their own runtime on the wall clock.
//! Not deterministic, so these check what must hold in every run.

use std::time::Duration;

use coop::MessageKind;
use coop_sim::report::RunReport;
use coop_sim::{SimOptions, SimPolicy, run_live, scenario};

async fn live(name: &str, policy: SimPolicy) -> RunReport {
    let scenario = scenario::by_name(name, None).expect("a valid built-in scenario");
    let options = SimOptions {
        duration: Duration::from_secs(60),
        ..SimOptions::default()
    };
    let report = run_live(&scenario, policy, &options, |_| {})
        .await
        .expect("a live run");
    println!("{name} live: {report:?}");
    assert_eq!(report.collisions, 0, "{report:?}");
    assert_eq!(report.conflict_zone_violations, 0, "{report:?}");
    assert_eq!(report.entered_without_grant, 0, "{report:?}");
    assert_eq!(report.deadlocks, 0, "{report:?}");
    assert_eq!(
        report.missions_completed,
        scenario.robots.len() as u64,
        "every robot crosses before the time is up: {report:?}"
    );
    assert!(report.elapsed_s < 60.0, "{report:?}");
    report
}

/// The messages of `kind` the run's stations published.
fn sent(report: &RunReport, kind: MessageKind) -> u64 {
    report.traffic.get(&kind).map_or(0, |t| t.messages)
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn four_zenoh_peers_cross_the_crossroads_under_strong_cooperation() {
    let report = live("crossroads", SimPolicy::Strong).await;
    // Every robot asked, and was answered, over Zenoh.
    assert!(sent(&report, MessageKind::Mcm) >= 4, "{report:?}");
    assert!(sent(&report, MessageKind::AckMcm) >= 4, "{report:?}");
    assert!(sent(&report, MessageKind::Cam) >= 4, "{report:?}");
    assert_eq!(
        report.messages,
        report.traffic.values().map(|t| t.messages).sum::<u64>()
    );
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn the_supervisor_beacon_is_a_zenoh_peer_too() {
    let report = live("deadlock", SimPolicy::Supervisor).await;
    assert!(sent(&report, MessageKind::AckMcm) >= 2, "{report:?}");
}
