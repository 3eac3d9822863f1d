//! The options every command that joins the network shares, the runtime they run on, and
//! the station a command that negotiates starts with them.

use std::collections::BTreeSet;
use std::path::PathBuf;

use clap::{Args, ValueEnum};
use coop::codes::StationType;
use coop::ids::StationId;
use coop::nalgebra::Point2;
use coop::position::Position;
pub(super) use coop::security::Role;
use coop::security::{SecureOptions, SecureOptionsError, Security};
use coop::services::{Services, ServicesConfig};
use coop::transport::zenoh::Mode;
use coop::{Runtime, Station, ZenohConfig};

use super::CliError;

/// How to join the site's network.
#[derive(Debug, Clone, Args)]
pub(super) struct NetworkArgs {
    /// The site (one warehouse or plant): the scope of every key [default: default].
    #[arg(long)]
    pub(super) site: Option<String>,
    /// An endpoint to connect to, e.g. tcp/192.168.1.10:7447 (repeatable).
    #[arg(long = "connect", value_name = "ENDPOINT")]
    connect: Vec<String>,
    /// An endpoint to listen on, e.g. tcp/0.0.0.0:7447 (repeatable).
    #[arg(long = "listen", value_name = "ENDPOINT")]
    listen: Vec<String>,
    /// Do not discover peers by multicast (use only --connect / --listen).
    #[arg(long)]
    no_multicast: bool,
    /// The Zenoh mode; peer unless the configuration file says otherwise.
    #[arg(long, value_enum)]
    mode: Option<ModeArg>,
    /// A Zenoh configuration file (JSON5); the options above override it.
    #[arg(long, value_name = "FILE")]
    zenoh_config: Option<PathBuf>,
    /// Close a link silent this long, ms (Zenoh's lease; its default is 10000). Robots:
    /// 1000 to 2000 (docs/keys.md, "Presence").
    #[arg(long, value_name = "MS")]
    link_lease: Option<u64>,
    #[command(flatten)]
    secure: SecureOptions,
}

#[derive(Debug, Clone, Copy, ValueEnum)]
enum ModeArg {
    Peer,
    Client,
    Router,
}

impl NetworkArgs {
    pub(super) fn site(&self) -> &str {
        self.site.as_deref().unwrap_or("default")
    }

    pub(super) fn zenoh_config(&self) -> ZenohConfig {
        ZenohConfig {
            file: self.zenoh_config.clone(),
            mode: self.mode.map(|mode| match mode {
                ModeArg::Peer => Mode::Peer,
                ModeArg::Client => Mode::Client,
                ModeArg::Router => Mode::Router,
            }),
            connect: self.connect.clone(),
            listen: self.listen.clone(),
            multicast: self.no_multicast.then_some(false),
            block_when_congested: false,
            tls: self.secure.tls(),
            link_lease: self.link_lease.map(std::time::Duration::from_millis),
        }
    }

    /// The security the options ask for, fail-closed ([`SecureOptions::security`]).
    pub(super) fn security(&self, role: Role) -> Result<Option<Security>, CliError> {
        self.secure.security(role).map_err(|error| match error {
            SecureOptionsError::Usage(usage) => CliError::Usage(usage.to_owned()),
            other => CliError::Security(other.to_string()),
        })
    }
}

/// A `--timeout` in seconds: positive and finite, or absent.
pub(super) fn timeout(secs: Option<f64>) -> Result<Option<std::time::Duration>, CliError> {
    match secs {
        Some(secs) if secs > 0.0 && secs.is_finite() => {
            Ok(Some(std::time::Duration::from_secs_f64(secs)))
        }
        Some(secs) => Err(CliError::Usage(format!(
            "--timeout {secs}: a positive number"
        ))),
        None => Ok(None),
    }
}

/// The runtime of the network commands: Zenoh needs a multi-threaded one.
pub(super) fn runtime() -> std::io::Result<tokio::runtime::Runtime> {
    tokio::runtime::Builder::new_multi_thread()
        .enable_all()
        .build()
}

/// Unix time as `HH:MM:SS.mmm` (UTC), for log-like lines.
pub(super) fn clock_time(since_epoch: std::time::Duration) -> String {
    let millis = since_epoch.as_millis();
    let seconds = millis / 1000;
    format!(
        "{:02}:{:02}:{:02}.{:03}",
        (seconds / 3600) % 24,
        (seconds / 60) % 60,
        seconds % 60,
        millis % 1000
    )
}

/// The time now since the Unix epoch (the Zenoh transport's clock).
pub(super) fn unix_now() -> std::time::Duration {
    std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .unwrap_or_default()
}

/// A station with `config`'s services on the network `network` gives, at the site's
/// origin (where a vehicle that only negotiates, or a supervisor, says it is).
pub(super) async fn start_at_origin(
    network: &NetworkArgs,
    id: StationId,
    station_type: StationType,
    security: Option<Security>,
    config: ServicesConfig,
) -> Result<Runtime, CliError> {
    let station = Station::builder(network.site(), id)
        .station_type(station_type)
        .security(security)
        .zenoh(network.zenoh_config())
        .build()
        .await?;
    let core =
        Services::new(config, id, station_type).map_err(|e| CliError::Usage(e.to_string()))?;
    let runtime = Runtime::start(station, core)
        .map_err(|e| CliError::Usage(format!("the station's runtime: {e}")))?;
    runtime.pose(
        Position::from_metres(Point2::new(0.0, 0.0))
            .map_err(|e| CliError::Usage(format!("the origin: {e}")))?,
        None,
    );
    Ok(runtime)
}

/// The site's stations as `--stations` lists them, or else as the security roster does;
/// `None` where neither does.
pub(super) fn roster(
    stations: Option<&[u32]>,
    security: Option<&Security>,
) -> Option<BTreeSet<StationId>> {
    match (stations, security) {
        (Some(ids), _) => Some(ids.iter().map(|&id| StationId(id)).collect()),
        (None, Some(security)) => Some(security.roster.members().keys().copied().collect()),
        (None, None) => None,
    }
}
