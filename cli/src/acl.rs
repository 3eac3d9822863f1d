//! `coop acl`: the Zenoh access control of a site, from its roster (docs/security.md).

use std::io::Write;
use std::path::PathBuf;

use clap::Args;
use coop::security::acl::zenoh_access_control;

use super::CliError;
use super::pki::{failed, read_roster};

#[derive(Debug, Args)]
pub(super) struct AclArgs {
    /// The site's roster: every station on it gets its rules.
    #[arg(long, value_name = "FILE")]
    roster: PathBuf,
}

/// Writes the configuration (JSON, which Zenoh reads as JSON5) to `out`.
pub(super) fn run(args: &AclArgs, mut out: impl Write) -> Result<(), CliError> {
    let failed = |error: &dyn std::fmt::Display| failed("--roster", &args.roster, error);
    let roster = read_roster(&args.roster)?;
    let config = zenoh_access_control(&roster).map_err(|e| failed(&e))?;
    let text = serde_json::to_string_pretty(&config).map_err(|e| failed(&e))?;
    writeln!(out, "{text}")?;
    Ok(())
}
