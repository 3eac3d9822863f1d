//! `coop acl`: the Zenoh access control of a site, from its roster (docs/security.md).

use std::io::Write;
use std::path::PathBuf;

use clap::Args;
use coop::security::Roster;
use coop::security::acl::zenoh_access_control;

use super::CliError;

#[derive(Debug, Args)]
pub(super) struct AclArgs {
    /// The site's roster: every station on it gets its rules.
    #[arg(long, value_name = "FILE")]
    roster: PathBuf,
}

/// Writes the configuration (JSON, which Zenoh reads as JSON5) to `out`.
pub(super) fn run(args: &AclArgs, mut out: impl Write) -> Result<(), CliError> {
    let failed = |error: &dyn std::fmt::Display| {
        CliError::Security(format!("--roster {}: {error}", args.roster.display()))
    };
    let text = std::fs::read_to_string(&args.roster).map_err(|e| failed(&e))?;
    let roster = Roster::from_json(&text).map_err(|e| failed(&e))?;
    let config = zenoh_access_control(&roster).map_err(|e| failed(&e))?;
    let text = serde_json::to_string_pretty(&config).map_err(|e| failed(&e))?;
    writeln!(out, "{text}")?;
    Ok(())
}
