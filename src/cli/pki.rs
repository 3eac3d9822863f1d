//! `coop pki`: the site's keys. `issue` makes a station's Ed25519 signing key and enters
//! its public key in the site's roster (docs/security.md).

use std::io::Write;
use std::path::{Path, PathBuf};

use clap::{Args, Subcommand};
use coop::codes::StationType;
use coop::ids::StationId;
use coop::security::{Member, Roster, SigningKey, signing_key_to_pem};

use super::CliError;

#[derive(Debug, Args)]
pub(super) struct PkiArgs {
    #[command(subcommand)]
    command: PkiCommand,
}

#[derive(Debug, Subcommand)]
enum PkiCommand {
    /// Make a station's signing key and enter it in the roster (made if it does not exist).
    Issue(IssueArgs),
}

#[derive(Debug, Args)]
struct IssueArgs {
    /// The station's id.
    #[arg(long)]
    station: u32,
    /// The station's type (iav, beacon, ...).
    #[arg(long = "type", default_value = "iav")]
    station_type: String,
    /// The roster to enter it in.
    #[arg(long, value_name = "FILE")]
    roster: PathBuf,
    /// The site, for a roster that does not exist yet (else it must be the roster's).
    #[arg(long)]
    site: Option<String>,
    /// Where the new signing key goes (PKCS#8 PEM, readable by its owner only); never
    /// over an existing file.
    #[arg(long, value_name = "FILE")]
    key_out: PathBuf,
    /// Give a station already on the roster a new key (a rotation).
    #[arg(long)]
    replace: bool,
}

pub(super) fn run(args: &PkiArgs, out: impl Write) -> Result<(), CliError> {
    match &args.command {
        PkiCommand::Issue(issue) => run_issue(issue, out),
    }
}

fn run_issue(args: &IssueArgs, mut out: impl Write) -> Result<(), CliError> {
    let failed = |what: &str, path: &Path, error: &dyn std::fmt::Display| {
        CliError::Security(format!("{what} {}: {error}", path.display()))
    };
    let station_type = StationType::from_name(&args.station_type).ok_or_else(|| {
        CliError::Usage(format!(
            "--type {}: no such station type",
            args.station_type
        ))
    })?;
    let mut roster = match std::fs::read_to_string(&args.roster) {
        Ok(text) => Roster::from_json(&text).map_err(|e| failed("--roster", &args.roster, &e))?,
        Err(error) if error.kind() == std::io::ErrorKind::NotFound => {
            let site = args.site.as_deref().ok_or_else(|| {
                CliError::Usage(format!(
                    "--roster {} does not exist: give --site to start it",
                    args.roster.display()
                ))
            })?;
            coop::keys::Site::new(site).map_err(|e| CliError::Usage(format!("--site: {e}")))?;
            Roster::new(site, Default::default())
        }
        Err(error) => return Err(failed("--roster", &args.roster, &error)),
    };
    if let Some(site) = &args.site
        && site != roster.site()
    {
        return Err(CliError::Usage(format!(
            "--site {site}: the roster is of site {}",
            roster.site()
        )));
    }
    let key = new_key()?;
    let station = StationId(args.station);
    let member = Member {
        station_type,
        key: key.verifying_key(),
    };
    let entered = if args.replace {
        roster.replace(station, member)
    } else {
        roster.insert(station, member)
    };
    entered.map_err(|e| failed("--roster", &args.roster, &e))?;
    let pem = signing_key_to_pem(&key).map_err(|e| failed("--key-out", &args.key_out, &e))?;
    // The key first: a roster that names a key nobody holds would shut the station out.
    write_secret(&args.key_out, &pem).map_err(|e| failed("--key-out", &args.key_out, &e))?;
    write_replacing(&args.roster, &roster.to_json())
        .map_err(|e| failed("--roster", &args.roster, &e))?;
    writeln!(
        out,
        "station {station} ({station_type}): key {}, roster {} (site {}, stations: {})",
        args.key_out.display(),
        args.roster.display(),
        roster.site(),
        roster.members().len()
    )?;
    Ok(())
}

/// A new key from the operating system's random source.
fn new_key() -> Result<SigningKey, CliError> {
    let mut seed = [0u8; 32];
    getrandom::fill(&mut seed).map_err(|e| CliError::Security(format!("no random source: {e}")))?;
    Ok(SigningKey::from_bytes(&seed))
}

/// Writes a new file only its owner can read; never over an existing one.
fn write_secret(path: &Path, text: &str) -> std::io::Result<()> {
    let mut options = std::fs::OpenOptions::new();
    options.write(true).create_new(true);
    #[cfg(unix)]
    std::os::unix::fs::OpenOptionsExt::mode(&mut options, 0o600);
    options.open(path)?.write_all(text.as_bytes())
}

/// Replaces a file whole: written beside it, then renamed over it, so that a reader never
/// sees half a roster.
fn write_replacing(path: &Path, text: &str) -> std::io::Result<()> {
    let mut beside = path.as_os_str().to_owned();
    beside.push(".new");
    let beside = PathBuf::from(beside);
    std::fs::write(&beside, text.to_owned() + "\n")?;
    std::fs::rename(&beside, path)
}
