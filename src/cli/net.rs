//! The options every command that joins the network shares, and the runtime they run on.

use std::path::PathBuf;

use clap::{Args, ValueEnum};
use coop::security::{Freshness, Roster, signing_key_from_pem};
use coop::station::Security;
use coop::transport::zenoh::{Mode, ZenohConfig};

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
    /// Sign what is sent and accept only what stations of --roster signed
    /// (docs/security.md). Without every file it needs, the command does not start.
    #[arg(long)]
    secure: bool,
    /// The station's Ed25519 signing key, PKCS#8 PEM (with --secure).
    #[arg(long, value_name = "FILE")]
    signing_key: Option<PathBuf>,
    /// The site's roster of stations and their public keys, JSON (with --secure).
    #[arg(long, value_name = "FILE")]
    roster: Option<PathBuf>,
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
        }
    }
}

/// Whether a command that joins the network signs what it sends.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(super) enum Role {
    /// It publishes: it needs a signing key.
    Sender,
    /// It only listens: the roster is enough.
    Listener,
}

impl NetworkArgs {
    /// The security the options ask for, fail-closed: `--secure` with every file its
    /// `role` needs, readable and valid, or an error that names what is missing or wrong;
    /// security files without `--secure` are an error too, not silently unused.
    pub(super) fn security(&self, role: Role) -> Result<Option<Security>, CliError> {
        if !self.secure {
            return match (&self.signing_key, &self.roster) {
                (None, None) => Ok(None),
                _ => Err(CliError::Usage(
                    "--signing-key and --roster take effect only with --secure".into(),
                )),
            };
        }
        let roster_path = self
            .roster
            .as_ref()
            .ok_or_else(|| CliError::Usage("--secure needs --roster FILE".into()))?;
        let roster = Roster::from_json(&read("--roster", roster_path)?)
            .map_err(|e| CliError::Security(format!("--roster {}: {e}", roster_path.display())))?;
        let signing_key = match (&self.signing_key, role) {
            (Some(path), _) => Some(signing_key_from_pem(&read("--signing-key", path)?).map_err(
                |e| CliError::Security(format!("--signing-key {}: {e}", path.display())),
            )?),
            (None, Role::Listener) => None,
            (None, Role::Sender) => {
                return Err(CliError::Usage(
                    "--secure needs --signing-key FILE to send".into(),
                ));
            }
        };
        Ok(Some(Security {
            signing_key,
            roster: roster.into(),
            freshness: Freshness::DEFAULT,
        }))
    }
}

/// A security file's text, or an error naming the option and the file.
fn read(option: &str, path: &std::path::Path) -> Result<String, CliError> {
    std::fs::read_to_string(path)
        .map_err(|e| CliError::Security(format!("{option} {}: {e}", path.display())))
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
