//! `coop cross`: one vehicle asks to cross an intersection over the network and reports
//! its negotiation, one JSON line per step, on stdout: to try an intersection's set-up
//! from a laptop, and for the fault tests (cli/tests/command/faults.rs), which freeze and kill it.

use std::collections::BTreeMap;
use std::time::Duration;

use clap::{Args, ValueEnum};
use coop::codes::{Direction, StationType};
use coop::ids::{EntryArm, IntersectionId, StationId, TaskPriority, Urgency};
use coop::services::negotiation::{
    CrossingRequest, NegotiationConfig, NegotiationError, NegotiationEvent, Policy, Revocation,
};
use coop::services::{ServiceEvent, ServicesConfig};
use coop::units::Eta;
use coop::{ManeuverContainer, Runtime};

use super::CliError;
use super::net::{NetworkArgs, Role, roster, runtime, start_at_origin, unix_now};

#[derive(Debug, Args)]
pub(super) struct CrossArgs {
    /// This vehicle's station id.
    #[arg(long)]
    id: u32,
    /// The intersection.
    #[arg(long, default_value_t = 1)]
    intersection: u16,
    /// The arm it comes from.
    #[arg(long, default_value_t = 0)]
    arm: u8,
    /// Where it goes: straight, left, right or u_turn.
    #[arg(long, default_value = "straight", value_parser = parse_direction)]
    direction: Direction,
    /// The task priority (higher goes first under the priority rules).
    #[arg(long, default_value_t = 0)]
    priority: u8,
    /// Who decides.
    #[arg(long, value_enum, default_value = "priority")]
    policy: PolicyArg,
    /// The station id of the intersection's supervisor (`coop supervise`), with
    /// `--policy supervisor`.
    #[arg(long, required_if_eq("policy", "supervisor"))]
    supervisor: Option<u32>,
    /// How long it stays granted before it enters, ms: the drive to the line. The watchdog
    /// may take the grant back meanwhile.
    #[arg(long, default_value_t = 0)]
    hold: u64,
    /// How long it stays inside, ms.
    #[arg(long, default_value_t = 1000)]
    inside: u64,
    /// Give up, and exit with an error, if not through after this long, ms.
    #[arg(long, default_value_t = 30_000)]
    timeout: u64,
    /// The site's stations, where known (comma-separated ids; with --secure, those of
    /// the roster by default): once every one is heard, the vehicle need not hear the
    /// site for a lease before it may go. Its own id alone says it has the site to
    /// itself: it goes without waiting to hear anyone.
    #[arg(long, value_delimiter = ',')]
    stations: Option<Vec<u32>>,
    /// Having heard no one at all this long after it started, ms, the vehicle takes
    /// itself to be alone on the site and goes; 0: never, it waits until it hears
    /// someone.
    #[arg(long, default_value_t = 10_000)]
    alone_after: u64,
    #[command(flatten)]
    network: NetworkArgs,
}

#[derive(Debug, Clone, Copy, ValueEnum)]
enum PolicyArg {
    Priority,
    Strong,
    /// The intersection's supervisor grants (`coop supervise`; name it with --supervisor).
    Supervisor,
}

fn parse_direction(text: &str) -> Result<Direction, String> {
    Direction::from_name(text).ok_or_else(|| format!("{text:?}: straight, left, right or u_turn"))
}

/// How often the vehicle looks at its clock between events.
const TICK: Duration = Duration::from_millis(10);

pub(super) fn run(args: &CrossArgs) -> Result<(), CliError> {
    let id = StationId(args.id);
    let security = args.network.security(Role::Sender)?;
    let intersection = IntersectionId(args.intersection);
    let policy = match (args.policy, args.supervisor) {
        (PolicyArg::Priority, None) => Policy::PriorityRules,
        (PolicyArg::Strong, None) => Policy::StrongCooperation,
        (PolicyArg::Supervisor, Some(supervisor)) if supervisor == args.id => {
            return Err(CliError::Usage(format!(
                "--supervisor {supervisor} is this vehicle's own id: a vehicle cannot grant itself"
            )));
        }
        (PolicyArg::Supervisor, Some(supervisor)) => {
            Policy::Supervisor(BTreeMap::from([(intersection, StationId(supervisor))]))
        }
        (PolicyArg::Supervisor, None) => {
            return Err(CliError::Usage(
                "--policy supervisor needs --supervisor ID".into(),
            ));
        }
        (PolicyArg::Priority | PolicyArg::Strong, Some(_)) => {
            return Err(CliError::Usage(
                "--supervisor is for --policy supervisor".into(),
            ));
        }
    };
    let negotiation = NegotiationConfig {
        roster: roster(args.stations.as_deref(), security.as_ref()),
        alone_after: (args.alone_after > 0).then(|| Duration::from_millis(args.alone_after)),
        ..NegotiationConfig::new(policy)
    };
    let config = ServicesConfig {
        negotiation,
        ..ServicesConfig::VEHICLE
    };
    let request = CrossingRequest {
        maneuver: ManeuverContainer {
            id_intersection: intersection,
            direction: args.direction,
            entry_arm: EntryArm(args.arm),
        },
        priority: TaskPriority(args.priority),
        urgency: Urgency(0),
        eta: Eta::new(0).map_err(|e| CliError::Usage(format!("an ETA of 0: {e}")))?,
    };
    runtime()?.block_on(async {
        let mut vehicle =
            start_at_origin(&args.network, id, StationType::Iav, security, config).await?;
        let outcome = negotiate(&mut vehicle, request, args).await;
        // Let the CLEARED (or CANCELLED) copies go out before the session closes.
        tokio::time::sleep(Duration::from_millis(400)).await;
        vehicle.close().await?;
        outcome
    })
}

/// Where the vehicle is, as the application sees it.
enum Phase {
    Waiting,
    Granted { since: tokio::time::Instant },
    Inside { until: tokio::time::Instant },
    Out,
}

async fn negotiate(
    vehicle: &mut Runtime,
    request: CrossingRequest,
    args: &CrossArgs,
) -> Result<(), CliError> {
    let line = |event: &str, detail: Option<String>| {
        let mut json = serde_json::json!({
            "t_ms": u64::try_from(unix_now().as_millis()).unwrap_or(u64::MAX),
            "station": args.id,
            "event": event,
        });
        if let Some(detail) = detail {
            json["cause"] = detail.into();
        }
        println!("{json}");
    };
    vehicle
        .request_crossing(request)
        .map_err(|e| CliError::Usage(e.to_string()))?;
    let deadline = tokio::time::Instant::now() + Duration::from_millis(args.timeout);
    let mut phase = Phase::Waiting;
    loop {
        let now = tokio::time::Instant::now();
        if now >= deadline {
            line("timeout", None);
            return Err(CliError::Timeout(format!(
                "station {} not through intersection {} after {} ms",
                args.id, args.intersection, args.timeout
            )));
        }
        match phase {
            Phase::Granted { since } if now >= since + Duration::from_millis(args.hold) => {
                vehicle.commit_crossing();
                match vehicle.entered_intersection() {
                    Ok(()) => {
                        line("entered", None);
                        phase = Phase::Inside {
                            until: now + Duration::from_millis(args.inside),
                        };
                    }
                    // Taken back just now (after a freeze, say; its event is on the
                    // way): stay before the line and wait for a grant again.
                    Err(NegotiationError::NotGranted) => phase = Phase::Waiting,
                    Err(other) => return Err(CliError::Usage(other.to_string())),
                }
            }
            Phase::Inside { until } if now >= until => {
                vehicle
                    .exited_intersection()
                    .map_err(|e| CliError::Usage(e.to_string()))?;
                line("exited", None);
                phase = Phase::Out;
            }
            _ => {}
        }
        let event = tokio::select! {
            event = vehicle.next_event() => event,
            () = tokio::time::sleep(TICK) => continue,
        };
        let Some(ServiceEvent::Negotiation(event)) = event else {
            continue;
        };
        match event {
            NegotiationEvent::Waiting { .. } => line("waiting", None),
            NegotiationEvent::Granted { .. } => {
                line("granted", None);
                phase = Phase::Granted {
                    since: tokio::time::Instant::now(),
                };
            }
            NegotiationEvent::Revoked { cause, .. } => {
                line("revoked", Some(cause_name(cause)));
                phase = Phase::Waiting;
            }
            NegotiationEvent::Cleared { .. } => {
                line("cleared", None);
                return Ok(());
            }
            NegotiationEvent::Cancelled { .. } => {
                line("cancelled", None);
                return Err(CliError::Timeout("the request was cancelled".into()));
            }
        }
    }
}

fn cause_name(cause: Revocation) -> String {
    match cause {
        Revocation::Silent(station) => format!("silent {}", station.0),
        Revocation::Stalled => "stalled".to_owned(),
        Revocation::Inside(station) => format!("inside {}", station.0),
    }
}
