//! The tokio runtime on real Zenoh peers on loopback: a robot that meets goods in its
//! aisle tells two neighbours by CPM, then DENM TRIGGER / UPDATE / TERMINATE.

use std::time::Duration;

use crate::support::{barrier, mesh, still, within};
use coop::codec::CodecId;
use coop::codes::StationType;
use coop::ids::StationId;
use coop::nalgebra::Point2;
use coop::position::Position;
use coop::services::cp::Detection;
use coop::services::den::EventChange;
use coop::services::{Advice, ServiceEvent, Services, ServicesConfig};
use coop::{DenmMessageType, Runtime, Selection};
use coop::{Message, MessageKind};

fn goods(distance: f64) -> Detection {
    crate::support::goods(3, distance)
}

fn at(x: f64) -> Position {
    Position::from_metres(Point2::new(x, 0.0)).expect("on the site")
}

fn vehicle(id: u32) -> Services {
    Services::new(ServicesConfig::VEHICLE, StationId(id), StationType::Iav).expect("a valid config")
}

/// Waits for the alert that ends an event, returning every alert change on the way.
async fn alerts_until_terminated(runtime: &mut Runtime) -> Vec<EventChange> {
    let mut changes = Vec::new();
    within("the TERMINATE", async {
        while let Some(event) = runtime.next_event().await {
            if let ServiceEvent::Alert(alert) = event {
                changes.push(alert.change);
                if matches!(alert.change, EventChange::Terminated(_)) {
                    return;
                }
            }
        }
    })
    .await;
    changes
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn an_obstacle_reaches_two_zenoh_peers_as_cpm_then_the_denm_lifecycle() {
    let stations = mesh(&[1, 2, 3], CodecId::Uper).await;
    let robot = Runtime::start(stations[0].clone(), vehicle(1)).expect("starts");
    let mut neighbours = Vec::new();
    let mut wire_logs = Vec::new();
    for (i, station) in stations.iter().enumerate().skip(1) {
        let runtime = Runtime::start(station.clone(), vehicle(station.id().0)).expect("starts");
        runtime.pose(at(2.0 * i as f64), still());
        neighbours.push(runtime);
        // What the neighbour's transport hands over, in order, next to its runtime's queue.
        wire_logs.push(station.subscribe_all(Selection::ALL).expect("subscribes"));
    }
    let _ready = barrier(&stations).await;

    robot.pose(at(0.0), still());
    let mut ticker = tokio::time::interval(Duration::from_millis(100));
    for tick in 0..32 {
        ticker.tick().await;
        let scan = match tick {
            0..5 => vec![goods(3.0)],  // observed: CPM only
            5..27 => vec![goods(0.8)], // within the safety distance for 2.2 s
            _ => vec![],               // taken away
        };
        robot.pose(at(0.0), still());
        robot.scan(&scan).expect("a good scan");
        if tick == 20 {
            assert_eq!(robot.advice(), Advice::Stop);
            for neighbour in &neighbours {
                assert_eq!(
                    neighbour.advice(),
                    Advice::Slow,
                    "the event is 1.2 m and 3.2 m away"
                );
                let active = neighbour.inspect(|core| core.den().active_events().count());
                assert_eq!(active, 1);
            }
        }
    }
    for (neighbour, log) in neighbours.iter_mut().zip(&mut wire_logs) {
        let changes = alerts_until_terminated(neighbour).await;
        let updates = crate::support::lifecycle_updates(&changes);
        assert!(
            (1..=3).contains(&updates),
            "updates about a second apart: {changes:?}"
        );
        assert_eq!(neighbour.advice(), Advice::Proceed);
        assert_eq!(
            neighbour.inspect(|core| core.den().active_events().count()),
            0
        );
        assert!(neighbour.inspect(|core| core.ldm().objects().count()) == 0);

        // On the wire: the robot's first CPM before its first DENM, and the DENM steps in order.
        // (The log is a second subscriber of the same samples: let its callbacks finish.)
        tokio::time::sleep(Duration::from_millis(200)).await;
        let mut order = Vec::new();
        while let Some(received) = log.try_recv() {
            if received.sender == StationId(1) {
                order.push(received.message);
            }
        }
        let first_cpm = order.iter().position(|m| m.kind() == MessageKind::Cpm);
        let first_denm = order.iter().position(|m| m.kind() == MessageKind::Denm);
        assert!(first_cpm.is_some() && first_cpm < first_denm, "{order:?}");
        let steps: Vec<u8> = order
            .iter()
            .filter_map(|m| match m {
                Message::Denm(d) => Some(d.message_type.code()),
                _ => None,
            })
            .collect();
        assert!(
            steps.windows(2).all(|w| w[0] <= w[1]),
            "TRIGGER, UPDATE, TERMINATE: {steps:?}"
        );
        assert_eq!(steps.first(), Some(&DenmMessageType::Trigger.code()));
        assert_eq!(steps.last(), Some(&3));
    }
    for runtime in [robot].into_iter().chain(neighbours) {
        let stats = runtime.stats();
        assert_eq!(
            (stats.publish_failures, stats.events_dropped),
            (0, 0),
            "{stats:?}"
        );
        runtime.close().await.expect("closes");
    }
}
