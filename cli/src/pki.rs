//! `coop pki`: the site's keys (docs/security.md). `issue` makes a station's Ed25519
//! signing key and enters its public key in the site's roster; `init` makes the site's CA
//! and `cert` a station's or a router's TLS certificate, signed by it.

use std::io::Write;
use std::path::{Path, PathBuf};
use std::time::SystemTime;

use clap::{Args, Subcommand};
use coop::codes::StationType;
use coop::ids::StationId;
use coop::security::certificates::{self, Subject, Validity};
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
    /// Make the site's certificate authority for mutual TLS.
    Init(InitArgs),
    /// Make a station's or a router's TLS certificate, signed by the site's CA.
    Cert(CertArgs),
    /// End a key rotation: the station's next key becomes its only one.
    Promote(PromoteArgs),
}

#[derive(Debug, Args)]
struct InitArgs {
    /// The site the CA is for (its name is in the CA's common name).
    #[arg(long)]
    site: String,
    /// Where the CA certificate goes (PEM; given to every station as --ca).
    #[arg(long, value_name = "FILE")]
    ca_out: PathBuf,
    /// Where the CA's private key goes (readable by its owner only; keep it off the robots).
    #[arg(long, value_name = "FILE")]
    ca_key_out: PathBuf,
    /// How long the CA is valid.
    #[arg(long, default_value_t = 3650)]
    days: u32,
}

#[derive(Debug, Args)]
#[command(group(clap::ArgGroup::new("subject").required(true).args(["station", "router"])))]
struct CertArgs {
    /// The station the certificate is for.
    #[arg(long)]
    station: Option<u32>,
    /// The router the certificate is for (a name of letters, digits, '_', '-', '.').
    #[arg(long)]
    router: Option<String>,
    /// The site's CA certificate (from `coop pki init`).
    #[arg(long, value_name = "FILE")]
    ca: PathBuf,
    /// The site's CA key.
    #[arg(long, value_name = "FILE")]
    ca_key: PathBuf,
    /// Where the certificate goes (PEM; the station's --cert).
    #[arg(long, value_name = "FILE")]
    cert_out: PathBuf,
    /// Where its private key goes (readable by its owner only; the station's --key).
    #[arg(long, value_name = "FILE")]
    key_out: PathBuf,
    /// How long the certificate is valid.
    #[arg(long, default_value_t = 365)]
    days: u32,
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
    /// Give a station already on the roster a new key at once (a rotation with a gap:
    /// its old key fails as soon as the roster arrives).
    #[arg(long, conflicts_with = "next")]
    replace: bool,
    /// Give a station already on the roster the key it will move to: either key passes
    /// until `coop pki promote` (a rotation with no gap).
    #[arg(long)]
    next: bool,
}

#[derive(Debug, Args)]
struct PromoteArgs {
    /// The station whose next key becomes its only key.
    #[arg(long)]
    station: u32,
    /// The roster.
    #[arg(long, value_name = "FILE")]
    roster: PathBuf,
}

pub(super) fn run(args: &PkiArgs, out: impl Write) -> Result<(), CliError> {
    match &args.command {
        PkiCommand::Issue(issue) => run_issue(issue, out),
        PkiCommand::Init(init) => run_init(init, out),
        PkiCommand::Cert(cert) => run_cert(cert, out),
        PkiCommand::Promote(promote) => run_promote(promote, out),
    }
}

fn run_promote(args: &PromoteArgs, mut out: impl Write) -> Result<(), CliError> {
    let failed = |e: &dyn std::fmt::Display| failed("--roster", &args.roster, e);
    let mut roster = read_roster(&args.roster)?;
    let station = StationId(args.station);
    roster.promote_next_key(station).map_err(|e| failed(&e))?;
    write_replacing(&args.roster, &roster.to_json()).map_err(|e| failed(&e))?;
    writeln!(
        out,
        "station {station}: its next key is its only key now (roster {})",
        args.roster.display()
    )?;
    Ok(())
}

/// The roster `--roster` names, or an error naming the file.
pub(super) fn read_roster(path: &Path) -> Result<Roster, CliError> {
    let text = std::fs::read_to_string(path).map_err(|e| failed("--roster", path, &e))?;
    Roster::from_json(&text).map_err(|e| failed("--roster", path, &e))
}

pub(super) fn failed(what: &str, path: &Path, error: &dyn std::fmt::Display) -> CliError {
    CliError::Security(format!("{what} {}: {error}", path.display()))
}

fn run_init(args: &InitArgs, mut out: impl Write) -> Result<(), CliError> {
    let validity = Validity::days_from(SystemTime::now(), args.days);
    let ca = certificates::new_site_ca(&args.site, validity)
        .map_err(|e| CliError::Usage(format!("--site: {e}")))?;
    write_pair(
        (&args.ca_out, "--ca-out", &ca.certificate_pem),
        (&args.ca_key_out, "--ca-key-out", &ca.key_pem),
    )?;
    writeln!(
        out,
        "site {} CA: certificate {}, key {} ({} days)",
        args.site,
        args.ca_out.display(),
        args.ca_key_out.display(),
        args.days
    )?;
    Ok(())
}

fn run_cert(args: &CertArgs, mut out: impl Write) -> Result<(), CliError> {
    let subject = match (&args.station, &args.router) {
        (Some(station), None) => Subject::Station(StationId(*station)),
        (None, Some(router)) => Subject::Router(router.clone()),
        _ => return Err(CliError::Usage("--station or --router: one of them".into())),
    };
    let read =
        |what: &str, path: &Path| std::fs::read_to_string(path).map_err(|e| failed(what, path, &e));
    let ca = read("--ca", &args.ca)?;
    let ca_key = read("--ca-key", &args.ca_key)?;
    let validity = Validity::days_from(SystemTime::now(), args.days);
    let issued = certificates::issue(&ca, &ca_key, &subject, validity)
        .map_err(|e| failed("--ca", &args.ca, &e))?;
    write_pair(
        (&args.cert_out, "--cert-out", &issued.certificate_pem),
        (&args.key_out, "--key-out", &issued.key_pem),
    )?;
    let site = certificates::site_of_ca(&ca).map_err(|e| failed("--ca", &args.ca, &e))?;
    writeln!(
        out,
        "{}: certificate {}, key {} ({} days)",
        subject.common_name(&site),
        args.cert_out.display(),
        args.key_out.display(),
        args.days
    )?;
    Ok(())
}

/// Writes a certificate and its key, neither over an existing file; the key only its owner
/// can read. Neither is left behind alone if the other cannot be written.
fn write_pair(
    (certificate_path, certificate_option, certificate): (&Path, &str, &str),
    (key_path, key_option, key): (&Path, &str, &str),
) -> Result<(), CliError> {
    if certificate_path.exists() {
        return Err(failed(
            certificate_option,
            certificate_path,
            &"exists: never written over",
        ));
    }
    write_secret(key_path, key).map_err(|e| failed(key_option, key_path, &e))?;
    let mut options = std::fs::OpenOptions::new();
    options.write(true).create_new(true);
    let written = options
        .open(certificate_path)
        .and_then(|mut file| file.write_all(certificate.as_bytes()));
    if let Err(error) = written {
        let _ = std::fs::remove_file(key_path);
        return Err(failed(certificate_option, certificate_path, &error));
    }
    Ok(())
}

fn run_issue(args: &IssueArgs, mut out: impl Write) -> Result<(), CliError> {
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
    let entered = if args.next {
        roster.set_next_key(station, member.key)
    } else if args.replace {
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
    if args.next {
        writeln!(
            out,
            "station {station}: next key {}, roster {} (either key passes until `coop pki promote`)",
            args.key_out.display(),
            args.roster.display(),
        )?;
        return Ok(());
    }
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
