//! The security options of every program that joins a site's network: the `coop` commands
//! and the examples take the same flags (with feature `clap`, `#[command(flatten)]`), and
//! read them the same way, fail-closed (docs/security.md).
//!
//! `--secure` means both layers: messages signed with `--signing-key` and verified against
//! `--roster`, and mutual TLS on every link with `--cert --key --ca`. A site whose links are
//! protected otherwise says `--no-tls` to keep only the signatures. Anything missing,
//! unreadable or wrong stops the program before it joins, with the option and the file; a
//! security file given without `--secure` is an error too, never silently unused.

use std::path::{Path, PathBuf};

use coop_security::{Freshness, Roster, signing_key_from_pem};
use coop_transport::zenoh::Tls;

use super::Security;

/// The flags.
#[derive(Debug, Clone, Default)]
#[cfg_attr(feature = "clap", derive(clap::Args))]
pub struct SecureOptions {
    /// Sign what is sent and accept only what stations of --roster signed, over mutual
    /// TLS links (docs/security.md). Without every file it needs, the program does not
    /// start.
    #[cfg_attr(feature = "clap", arg(long))]
    pub secure: bool,
    /// The station's Ed25519 signing key, PKCS#8 PEM (with --secure).
    #[cfg_attr(feature = "clap", arg(long, value_name = "FILE"))]
    pub signing_key: Option<PathBuf>,
    /// The site's roster of stations and their public keys, JSON (with --secure).
    #[cfg_attr(feature = "clap", arg(long, value_name = "FILE"))]
    pub roster: Option<PathBuf>,
    /// The station's TLS certificate, PEM, from `coop pki cert` (with --secure).
    #[cfg_attr(feature = "clap", arg(long, value_name = "FILE"))]
    pub cert: Option<PathBuf>,
    /// The private key of --cert, PEM.
    #[cfg_attr(feature = "clap", arg(long, value_name = "FILE"))]
    pub key: Option<PathBuf>,
    /// The site's CA certificate, PEM, from `coop pki init`.
    #[cfg_attr(feature = "clap", arg(long, value_name = "FILE"))]
    pub ca: Option<PathBuf>,
    /// With --secure: links without TLS, messages still signed and verified (a site whose
    /// links are protected otherwise). Without this, --secure needs --cert, --key and --ca.
    #[cfg_attr(feature = "clap", arg(long))]
    pub no_tls: bool,
}

/// Whether the program signs what it sends.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Role {
    /// It publishes: it needs a signing key.
    Sender,
    /// It only listens (a monitor): the roster is enough.
    Listener,
}

/// Why the options cannot be used.
#[derive(Debug, thiserror::Error)]
pub enum SecureOptionsError {
    /// The flags do not go together.
    #[error("{0}")]
    Usage(&'static str),
    /// A file is missing, unreadable or invalid.
    #[error("{option} {}: {reason}", path.display())]
    File {
        /// The flag that named it.
        option: &'static str,
        /// The file.
        path: PathBuf,
        /// What is wrong.
        reason: String,
    },
}

impl SecureOptions {
    /// The signatures' set-up, `None` without `--secure`; every file read and checked.
    /// The TLS files are checked where the link opens: by
    /// [`crate::StationBuilder::build`] (the station's own certificate), or by a
    /// program that opens a transport itself with [`check_certificate`](super::check_certificate).
    pub fn security(&self, role: Role) -> Result<Option<Security>, SecureOptionsError> {
        let tls_files = [&self.cert, &self.key, &self.ca];
        if !self.secure {
            let given = self.signing_key.is_some()
                || self.roster.is_some()
                || self.no_tls
                || tls_files.iter().any(|file| file.is_some());
            return match given {
                false => Ok(None),
                true => Err(SecureOptionsError::Usage(
                    "--signing-key, --roster, --cert, --key, --ca and --no-tls take effect \
                     only with --secure",
                )),
            };
        }
        match (
            self.no_tls,
            tls_files.iter().filter(|file| file.is_some()).count(),
        ) {
            (true, 0) | (false, 3) => {}
            (true, _) => {
                return Err(SecureOptionsError::Usage(
                    "--no-tls with --cert, --key or --ca: choose",
                ));
            }
            (false, _) => {
                return Err(SecureOptionsError::Usage(
                    "--secure needs --cert, --key and --ca (mutual TLS), or --no-tls to rely \
                     on signatures alone",
                ));
            }
        }
        let roster_path = self
            .roster
            .as_ref()
            .ok_or(SecureOptionsError::Usage("--secure needs --roster FILE"))?;
        let roster = Roster::from_json(&read("--roster", roster_path)?)
            .map_err(|e| invalid("--roster", roster_path, &e))?;
        let signing_key = match (&self.signing_key, role) {
            (Some(path), _) => Some(
                signing_key_from_pem(&read("--signing-key", path)?)
                    .map_err(|e| invalid("--signing-key", path, &e))?,
            ),
            (None, Role::Listener) => None,
            (None, Role::Sender) => {
                return Err(SecureOptionsError::Usage(
                    "--secure needs --signing-key FILE to send",
                ));
            }
        };
        Ok(Some(Security {
            signing_key,
            roster: roster.into(),
            freshness: Freshness::DEFAULT,
        }))
    }

    /// The TLS files, with `--secure` and all three given ([`Self::security`] refuses the
    /// rest): for [`crate::ZenohConfig::tls`].
    pub fn tls(&self) -> Option<Tls> {
        match (self.secure, &self.cert, &self.key, &self.ca) {
            (true, Some(certificate), Some(private_key), Some(ca)) => Some(Tls {
                certificate: certificate.clone(),
                private_key: private_key.clone(),
                ca: ca.clone(),
            }),
            _ => None,
        }
    }
}

fn read(option: &'static str, path: &Path) -> Result<String, SecureOptionsError> {
    std::fs::read_to_string(path).map_err(|e| invalid(option, path, &e))
}

fn invalid(option: &'static str, path: &Path, error: &dyn std::fmt::Display) -> SecureOptionsError {
    SecureOptionsError::File {
        option,
        path: path.to_owned(),
        reason: error.to_string(),
    }
}
