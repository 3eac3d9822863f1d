//! Security of a station (docs/security.md): messages signed end to end and checked
//! against the site's roster ([`Security`], the [`coop_security`] crate's signer and
//! verifier), and mutual TLS on every link with the site's CA ([`check_certificate`]).
//! [`SecureOptions`] reads both from the files every coop program takes as flags.

#[cfg(feature = "zenoh")]
mod options;

use std::sync::Arc;

use coop_core::ids::StationId;
#[cfg(feature = "zenoh")]
use coop_security::certificates::Subject;
pub use coop_security::*;

#[cfg(feature = "zenoh")]
pub use options::{Role, SecureOptions, SecureOptionsError};

use crate::StationError;

/// End-to-end security of a station (docs/security.md): it signs everything it publishes
/// with its key, and hears only messages signed by stations of the roster.
#[derive(Debug, Clone)]
pub struct Security {
    /// The station's Ed25519 key; `None` for a station that only listens (a monitor),
    /// which then cannot publish.
    pub signing_key: Option<SigningKey>,
    /// The site's stations and their keys (shared: every station of a simulated site
    /// holds the same).
    pub roster: Arc<Roster>,
    /// How fresh each kind of message must be.
    pub freshness: Freshness,
}

/// Refuses a security set-up under which every other station would refuse this one.
pub(crate) fn check_roster(
    security: &Security,
    site: &str,
    station: StationId,
) -> Result<(), StationError> {
    let roster = &security.roster;
    if roster.site() != site {
        return Err(StationError::RosterSite {
            roster: roster.site().to_owned(),
            station: site.to_owned(),
        });
    }
    let Some(key) = &security.signing_key else {
        return Ok(()); // a listener signs nothing: it need not be on the roster
    };
    if roster.key_of(station).is_none() {
        return Err(StationError::NotOnRoster(station));
    }
    // Its current key, or the one it rotates to.
    let own = key.verifying_key();
    if !roster.keys_of(station).any(|listed| *listed == own) {
        return Err(StationError::KeyMismatch(station));
    }
    Ok(())
}

/// Checks the station's TLS files before it opens a link: its certificate is `subject`'s
/// (or any station's or router's of the site, for `None`), signed by the site's CA, valid
/// at `now`, and its key is the certificate's. Peers would refuse a wrong file one link at
/// a time; this refuses it at start-up, with the file and the reason.
#[cfg(feature = "zenoh")]
pub fn check_certificate(
    tls: &coop_transport::zenoh::Tls,
    site: &str,
    subject: Option<&Subject>,
    now: std::time::SystemTime,
) -> Result<(), StationError> {
    let read = |file: &std::path::Path| {
        std::fs::read_to_string(file).map_err(|e| StationError::TlsFile {
            file: file.to_owned(),
            reason: e.to_string(),
        })
    };
    let (certificate, key, ca) = (
        read(&tls.certificate)?,
        read(&tls.private_key)?,
        read(&tls.ca)?,
    );
    coop_security::certificates::check_own_certificate(&certificate, &key, &ca, site, subject, now)
        .map_err(|reason| StationError::Certificate {
            file: tls.certificate.clone(),
            reason,
        })
}
