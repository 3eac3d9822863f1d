//! The `coop` command: one module per subcommand. Each reads its input, writes its
//! output as it goes, and on bad input stops with a message naming the line and the
//! field, after writing every good line before it.

#[cfg(feature = "zenoh")]
mod acl;
mod convert;
#[cfg(feature = "zenoh")]
mod cross;
mod demo;
mod hex;
#[cfg(feature = "zenoh")]
mod net;
#[cfg(feature = "zenoh")]
mod pki;
#[cfg(feature = "zenoh")]
mod publish;
#[cfg(feature = "zenoh")]
mod ros2;
mod sim;
#[cfg(feature = "zenoh")]
mod spy;
#[cfg(feature = "zenoh")]
mod summary;
#[cfg(feature = "zenoh")]
mod supervise;

use std::io::{self, Write};
use std::process::ExitCode;

use clap::{Parser, Subcommand};
use coop::codec::CodecId;

/// Cooperation messages for industrial autonomous vehicles.
#[derive(Debug, Parser)]
#[command(name = "coop", version, about)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Debug, Subcommand)]
enum Command {
    /// Show the five messages of the paper in every codec: sizes, bytes, round trips.
    Demo,
    /// Read JSON messages, one per line, on stdin; write each encoded, as a hex line.
    Encode(convert::ConvertArgs),
    /// Read encoded messages, one hex line each, on stdin; write each as a JSON line.
    Decode(convert::ConvertArgs),
    /// Publish a message, given as JSON, on its key (once, or --count times at --rate).
    #[cfg(feature = "zenoh")]
    Pub(publish::PubArgs),
    /// Print the live traffic under a key expression, decoded whatever its codec.
    #[cfg(feature = "zenoh")]
    Spy(spy::SpyArgs),
    /// Ask to cross an intersection as one vehicle and print its negotiation as JSON lines.
    #[cfg(feature = "zenoh")]
    Cross(cross::CrossArgs),
    /// Grant intersections as their supervisor (a beacon) and print each grant as JSON lines.
    #[cfg(feature = "zenoh")]
    Supervise(supervise::SuperviseArgs),
    /// Simulate a scenario under each policy on a virtual clock and compare them.
    Sim(sim::SimArgs),
    /// The site's keys: signing keys and the roster of public keys, the CA and the
    /// stations' TLS certificates.
    #[cfg(feature = "zenoh")]
    Pki(pki::PkiArgs),
    /// Write the Zenoh access control of a site (JSON5) from its roster: each station may
    /// put only on its own keys.
    #[cfg(feature = "zenoh")]
    Acl(acl::AclArgs),
    /// ROS 2: the site's messages on ROS 2 topics as rmw_zenoh lays them out (docs/ros2.md).
    #[cfg(feature = "zenoh")]
    Ros2(ros2::Ros2Args),
}

/// Errors that end a command.
#[derive(Debug, thiserror::Error)]
enum CliError {
    /// A line of input is not a valid message.
    #[error("line {line}: {reason}")]
    Input { line: usize, reason: String },
    /// This build leaves the codec out (a cargo feature).
    #[error("this build of coop has no {0} codec")]
    NoCodec(CodecId),
    /// The demo's scene does not fit the wire ranges.
    #[error("the demo scene: {0}")]
    Scene(#[from] coop::RangeError),
    /// An option's value is refused.
    #[cfg(feature = "zenoh")]
    #[error("{0}")]
    Usage(String),
    /// A security file is missing, unreadable or invalid.
    #[cfg(feature = "zenoh")]
    #[error("security: {0}")]
    Security(String),
    /// Fewer messages came than --count asked for.
    #[cfg(feature = "zenoh")]
    #[error("timed out: {0}")]
    Timeout(String),
    /// The station could not start.
    #[error("{0}")]
    Station(#[from] coop::StationError),
    /// A message could not be published.
    #[error("{0}")]
    Publish(#[from] coop::PublishError),
    /// The transport failed.
    #[error("{0}")]
    Transport(#[from] coop::transport::TransportError),
    /// The ROS 2 bridge could not start.
    #[cfg(feature = "zenoh")]
    #[error("{0}")]
    Bridge(#[from] coop::ros2::BridgeError),
    /// The simulation could not run.
    #[error("sim: {0}")]
    Sim(String),
    /// Reading stdin or writing stdout failed.
    #[error("{0}")]
    Io(#[from] io::Error),
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    // Logs (RUST_LOG=info, debug, ...) go to stderr; stdout is the command's output. The
    // process has no subscriber yet: this cannot find one.
    let _ = coop::logging::try_init();
    let result = match &cli.command {
        Command::Demo => demo::run(io::stdout().lock()),
        Command::Encode(args) => convert::encode(args, io::stdin().lock(), io::stdout().lock()),
        Command::Decode(args) => convert::decode(args, io::stdin().lock(), io::stdout().lock()),
        #[cfg(feature = "zenoh")]
        Command::Pub(args) => publish::run(args),
        #[cfg(feature = "zenoh")]
        Command::Spy(args) => spy::run(args),
        #[cfg(feature = "zenoh")]
        Command::Cross(args) => cross::run(args),
        #[cfg(feature = "zenoh")]
        Command::Supervise(args) => supervise::run(args),
        Command::Sim(args) => sim::run_command(args, io::stdout().lock()),
        #[cfg(feature = "zenoh")]
        Command::Pki(args) => pki::run(args, io::stdout().lock()),
        #[cfg(feature = "zenoh")]
        Command::Acl(args) => acl::run(args, io::stdout().lock()),
        #[cfg(feature = "zenoh")]
        Command::Ros2(args) => ros2::run(args),
    };
    match result {
        Ok(()) => ExitCode::SUCCESS,
        // A reader that went away (`coop decode | head`) is not an error of ours.
        Err(CliError::Io(error)) if error.kind() == io::ErrorKind::BrokenPipe => ExitCode::SUCCESS,
        Err(error) => {
            let _ = io::stdout().flush();
            eprintln!("coop: {error}");
            ExitCode::FAILURE
        }
    }
}

fn codec_of(id: CodecId) -> Result<&'static dyn coop::codec::Codec, CliError> {
    id.codec().ok_or(CliError::NoCodec(id))
}
