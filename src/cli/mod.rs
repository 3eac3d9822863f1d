//! `coop` subcommands. Each reads its input, writes its output as it goes, and on bad
//! input stops with a message naming the line and the field, after writing every good
//! line before it.

mod convert;
mod demo;
mod hex;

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
    /// Reading stdin or writing stdout failed.
    #[error("{0}")]
    Io(#[from] io::Error),
}

pub(crate) fn main() -> ExitCode {
    let cli = Cli::parse();
    let stdin = io::stdin().lock();
    let stdout = io::stdout().lock();
    let result = match &cli.command {
        Command::Demo => demo::run(stdout),
        Command::Encode(args) => convert::encode(args, stdin, stdout),
        Command::Decode(args) => convert::decode(args, stdin, stdout),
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
