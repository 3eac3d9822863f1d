//! The simulator under faults (docs/sim.md, "Under faults"): bursty loss, 200 ms of latency and one robot cut
//! off, alone and together. Whatever the network does, robots never touch and never enter
//! without a grant; what the faults cost (violations, stops, grants taken back) is counted.

use std::time::Duration;

use coop_sim::Partition;

use coop_sim::report::RunReport;

use coop_sim::SimError;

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

/// Bursts of 5 messages on average at a mean loss of 30 % (as `--loss 0.3 --burst 5`).
const BURSTY: Loss = Loss::GilbertElliott {
    good_to_bad: 0.3 * 0.2 / 0.7,
    bad_to_good: 0.2,
    loss_good: 0.0,
    loss_bad: 1.0,
};

fn options(seed: u64, netem: Netem, partition: Option<Partition>) -> SimOptions {
    SimOptions {
        seed,
        netem,
        duration: Duration::from_secs(150),
        partition,
        ..SimOptions::default()
    }
}

async fn bahnes(policy: SimPolicy, options: &SimOptions) -> RunReport {
    let scenario = scenario::by_name("bahnes", None).expect("a built-in scenario");
    let report = run(&scenario, policy, options).await.expect("a run");
    println!(
        "{policy:?} seed {}: collisions {} violations {} deadlocks {} missions {} stops {} revoked {} held {}",
        options.seed,
        report.collisions,
        report.conflict_zone_violations,
        report.deadlocks,
        report.missions_completed,
        report.stops,
        report.grants_revoked,
        report.held_at_occupied_zone
    );
    assert_eq!(report.collisions, 0, "{policy:?}: {report:?}");
    assert_eq!(report.entered_without_grant, 0, "{policy:?}: {report:?}");
    assert!(report.missions_completed >= 30, "{policy:?}: {report:?}");
    report
}

#[tokio::test]
async fn every_fault_at_once_costs_time_but_no_collision() {
    let netem = Netem {
        loss: BURSTY,
        ..Netem::delay(Duration::from_millis(200))
    };
    let cut = Partition {
        robot: 0,
        from: Duration::from_secs(20),
        until: Duration::from_secs(40),
    };
    for policy in COOPERATIVE {
        let mut revoked = 0;
        for seed in [1, 2] {
            revoked += bahnes(policy, &options(seed, netem, Some(cut)))
                .await
                .grants_revoked;
        }
        // Bursts silence grantors for longer than the watchdog allows: it does act.
        assert!(revoked > 0, "{policy:?}: no grant taken back");
    }
}

#[tokio::test]
async fn bursty_loss_alone_and_long_latency_alone_are_safe() {
    for policy in COOPERATIVE {
        let bursty = Netem {
            loss: BURSTY,
            ..Netem::delay(Duration::from_millis(2))
        };
        bahnes(policy, &options(3, bursty, None)).await;
        let slow = bahnes(
            policy,
            &options(3, Netem::delay(Duration::from_millis(200)), None),
        )
        .await;
        assert_eq!(slow.conflict_zone_violations, 0, "{policy:?}: {slow:?}");
    }
}

#[tokio::test]
async fn a_robot_cut_off_is_cut_off_and_no_one_collides() {
    let netem = Netem::delay(Duration::from_millis(2));
    let whole = options(1, netem, None);
    let cut = options(
        1,
        netem,
        Some(Partition {
            robot: 0,
            from: Duration::from_secs(20),
            until: Duration::from_secs(40),
        }),
    );
    for policy in COOPERATIVE {
        let (whole, cut) = (bahnes(policy, &whole).await, bahnes(policy, &cut).await);
        // Per message sent: how many messages there are depends on how the robots went.
        let reach = |report: &RunReport| report.deliveries as f64 / report.messages as f64;
        println!(
            "{policy:?}: {:.3} deliveries per message with the cut, {:.3} without",
            reach(&cut),
            reach(&whole)
        );
        assert!(reach(&cut) < reach(&whole), "{policy:?}: {cut:?} {whole:?}");
        assert_eq!(cut.deadlocks, 0, "{policy:?}: {cut:?}");
    }
}

#[tokio::test]
async fn a_partition_of_a_robot_the_scenario_lacks_is_refused() {
    let scenario = scenario::by_name("crossroads", None).expect("a built-in scenario");
    let partition = Partition {
        robot: 4,
        from: Duration::ZERO,
        until: Duration::from_secs(1),
    };
    let options = options(1, Netem::default(), Some(partition));
    match run(&scenario, SimPolicy::Priority, &options).await {
        Err(SimError::PartitionRobot {
            robot: 4,
            robots: 4,
        }) => {}
        other => panic!("expected the partition refused, got {other:?}"),
    }
}
