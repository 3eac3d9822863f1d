//! `coop supervise`: a beacon that grants one or more intersections under the supervisor
//! policy (docs/protocol.md), for vehicles started with `coop cross --policy supervisor
//! --supervisor ID`. It prints each grant it gives and each it forgets (the claim ended or
//! lapsed), one JSON line per step, on stdout; it runs until Ctrl-C or `--duration`.

use std::collections::{BTreeMap, BTreeSet};
use std::time::Duration;

use clap::Args;
use coop::Runtime;
use coop::codes::StationType;
use coop::ids::{IntersectionId, RequestId, StationId};
use coop::services::ServicesConfig;
use coop::services::negotiation::{NegotiationConfig, Policy};

use super::CliError;
use super::net::{NetworkArgs, Role, roster, runtime, start_at_origin, unix_now};

#[derive(Debug, Args)]
pub(super) struct SuperviseArgs {
    /// This supervisor's station id: the one its vehicles name with `--supervisor`.
    #[arg(long)]
    id: u32,
    /// An intersection it grants (repeatable).
    #[arg(long = "intersection", required = true)]
    intersections: Vec<u16>,
    /// Stop after this long, ms; 0: run until Ctrl-C.
    #[arg(long, default_value_t = 0)]
    duration: u64,
    /// The site's stations, where known (comma-separated ids; with --secure, those of
    /// the roster by default): once every one is heard, it need not hear the site for a
    /// lease before it grants.
    #[arg(long, value_delimiter = ',')]
    stations: Option<Vec<u32>>,
    #[command(flatten)]
    network: NetworkArgs,
}

/// How often it looks at the grants it holds.
const TICK: Duration = Duration::from_millis(10);

pub(super) fn run(args: &SuperviseArgs) -> Result<(), CliError> {
    let id = StationId(args.id);
    let security = args.network.security(Role::Sender)?;
    let supervised: BTreeMap<IntersectionId, StationId> = args
        .intersections
        .iter()
        .map(|&intersection| (IntersectionId(intersection), id))
        .collect();
    let negotiation = NegotiationConfig {
        roster: roster(args.stations.as_deref(), security.as_ref()),
        ..NegotiationConfig::new(Policy::Supervisor(supervised))
    };
    let config = ServicesConfig {
        negotiation,
        ..ServicesConfig::BEACON
    };
    runtime()?.block_on(async {
        let mut beacon =
            start_at_origin(&args.network, id, StationType::Beacon, security, config).await?;
        line(args.id, "started", None);
        let until = (args.duration > 0).then(|| Duration::from_millis(args.duration));
        let watching = watch(&mut beacon, args.id, until);
        tokio::select! {
            () = watching => {}
            _ = tokio::signal::ctrl_c() => {}
        }
        beacon.close().await?;
        Ok(())
    })
}

/// Prints the grants as they come and go, for `until` (or for ever).
async fn watch(beacon: &mut Runtime, id: u32, until: Option<Duration>) {
    let deadline = until.map(|until| tokio::time::Instant::now() + until);
    let mut known: BTreeSet<(IntersectionId, StationId, RequestId)> = BTreeSet::new();
    while deadline.is_none_or(|deadline| tokio::time::Instant::now() < deadline) {
        // Its events (its CAM's, its map's) say nothing of its grants: drop them.
        while beacon.try_event().is_some() {}
        let now: BTreeSet<_> = beacon.inspect(|core| core.negotiator().grants_given().collect());
        for grant in now.difference(&known) {
            line(id, "granted", Some(*grant));
        }
        for grant in known.difference(&now) {
            line(id, "released", Some(*grant));
        }
        known = now;
        tokio::time::sleep(TICK).await;
    }
}

fn line(id: u32, event: &str, grant: Option<(IntersectionId, StationId, RequestId)>) {
    let mut json = serde_json::json!({
        "t_ms": u64::try_from(unix_now().as_millis()).unwrap_or(u64::MAX),
        "station": id,
        "event": event,
    });
    if let Some((intersection, vehicle, request)) = grant {
        json["intersection"] = intersection.0.into();
        json["vehicle"] = vehicle.0.into();
        json["request"] = request.0.into();
    }
    println!("{json}");
}
