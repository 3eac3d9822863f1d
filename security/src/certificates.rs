//! The site's X.509 certificates for mutual TLS between stations and routers
//! (docs/security.md, "Links").
//!
//! A site has one certificate authority. Every station's certificate carries the station
//! in its common name, `station-{id}.{site}`; a router's is `router-{name}.{site}`. Zenoh
//! hands that name to its access control (`cert_common_names`), so the rules that
//! `coop acl` writes for station N apply to the holder of N's certificate and nobody else.
//!
//! Keys are ECDSA P-256: what every TLS stack takes. They are separate from the Ed25519
//! keys that sign messages, so that a link key can be replaced without touching the
//! roster, and the other way round.
//!
//! Sans IO like the rest of the crate: PEM text in and out, the validity given by the
//! caller. New keys come from the operating system's random source (through `ring`).

use std::time::{Duration, SystemTime};

use coop_core::ids::StationId;
use rcgen::{
    BasicConstraints, CertificateParams, DistinguishedName, DnType, ExtendedKeyUsagePurpose, IsCa,
    Issuer, KeyPair, KeyUsagePurpose, PKCS_ECDSA_P256_SHA256, PublicKeyData,
};
use x509_parser::prelude::{FromDer, X509Certificate};

/// Why a certificate could not be made or is not acceptable.
#[derive(Debug, thiserror::Error, PartialEq, Eq)]
pub enum CertificateError {
    /// A name that cannot go in a common name (a router's name or a site).
    #[error("{0:?} is not a name of 1 to 64 letters, digits, '_', '-' or '.'")]
    BadName(String),
    /// The validity does not end after it starts.
    #[error("the validity ends before it starts")]
    BadValidity,
    /// The text is not one PEM certificate.
    #[error("not a PEM certificate: {0}")]
    NotACertificate(String),
    /// The text is not a PEM private key that can sign certificates.
    #[error("not a usable PEM private key: {0}")]
    NotAKey(String),
    /// The key given with a CA certificate is not that certificate's key.
    #[error("the CA key is not the key of the CA certificate")]
    KeyMismatch,
    /// The private key given with a certificate is not that certificate's key.
    #[error("the private key is not the certificate's key")]
    NotTheCertificatesKey,
    /// The certificate is not a CA certificate.
    #[error("not a CA certificate (no basic constraints with cA)")]
    NotACa,
    /// The certificate was not signed by the site's CA.
    #[error("not signed by this CA: {0}")]
    NotSignedByCa(String),
    /// The certificate names another station or router.
    #[error("the certificate is {found:?}, not {expected:?}")]
    WrongSubject {
        /// The common name it should have.
        expected: String,
        /// The one it has.
        found: String,
    },
    /// The certificate is not valid at the time given.
    #[error(
        "the certificate is valid from {not_before} to {not_after} (Unix seconds), not now ({now})"
    )]
    Expired {
        /// Start of validity, Unix seconds.
        not_before: i64,
        /// End of validity, Unix seconds.
        not_after: i64,
        /// The time checked, Unix seconds.
        now: i64,
    },
    /// The certificate library failed.
    #[error("certificate: {0}")]
    Library(String),
}

/// Who a certificate is for.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Subject {
    /// A station of the roster.
    Station(StationId),
    /// A router (not a station: it relays, it does not publish).
    Router(String),
}

impl Subject {
    /// The common name of this subject's certificate on `site`.
    pub fn common_name(&self, site: &str) -> String {
        match self {
            Self::Station(station) => format!("station-{station}.{site}"),
            Self::Router(name) => format!("router-{name}.{site}"),
        }
    }
}

/// When a certificate is valid.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Validity {
    /// From.
    pub not_before: SystemTime,
    /// Until.
    pub not_after: SystemTime,
}

impl Validity {
    /// From `now` (less an hour, for clocks a little behind) for `days`.
    pub fn days_from(now: SystemTime, days: u32) -> Self {
        let hour = Duration::from_secs(3600);
        Self {
            not_before: now.checked_sub(hour).unwrap_or(now),
            not_after: now + Duration::from_secs(86_400 * u64::from(days)),
        }
    }
}

/// A certificate and its private key, both PEM (the key PKCS#8).
#[derive(Clone)]
pub struct Issued {
    /// The certificate.
    pub certificate_pem: String,
    /// Its private key: a secret.
    pub key_pem: String,
}

impl std::fmt::Debug for Issued {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Issued")
            .field("certificate_pem", &self.certificate_pem)
            .finish_non_exhaustive()
    }
}

/// The common name of a site's CA.
pub fn ca_common_name(site: &str) -> String {
    format!("coop site {site} CA")
}

/// The site of a CA certificate made by [`new_site_ca`], read from its common name.
pub fn site_of_ca(ca_certificate_pem: &str) -> Result<String, CertificateError> {
    let name = certificate_common_name(ca_certificate_pem)?;
    name.strip_prefix("coop site ")
        .and_then(|rest| rest.strip_suffix(" CA"))
        .filter(|site| check_name(site).is_ok())
        .map(str::to_owned)
        .ok_or(CertificateError::NotACa)
}

/// A new CA for `site`: it signs the site's station and router certificates, nothing else
/// (path length 0).
pub fn new_site_ca(site: &str, validity: Validity) -> Result<Issued, CertificateError> {
    check_name(site)?;
    let mut params = params(&ca_common_name(site), validity)?;
    params.is_ca = IsCa::Ca(BasicConstraints::Constrained(0));
    params.key_usages = vec![KeyUsagePurpose::KeyCertSign, KeyUsagePurpose::CrlSign];
    let key = new_key()?;
    let certificate = params.self_signed(&key).map_err(library)?;
    Ok(Issued {
        certificate_pem: certificate.pem(),
        key_pem: key.serialize_pem(),
    })
}

/// A new certificate for `subject` on the CA's site, with a new key, signed by the site's
/// CA (its certificate and key as PEM). Good for both ends of a link: stations are peers.
pub fn issue(
    ca_certificate_pem: &str,
    ca_key_pem: &str,
    subject: &Subject,
    validity: Validity,
) -> Result<Issued, CertificateError> {
    let site = site_of_ca(ca_certificate_pem)?;
    if let Subject::Router(name) = subject {
        check_name(name)?;
    }
    let ca_key =
        KeyPair::from_pem(ca_key_pem).map_err(|e| CertificateError::NotAKey(e.to_string()))?;
    let ca_der = certificate_der(ca_certificate_pem)?;
    let ca = parse(&ca_der)?;
    if !ca.is_ca() {
        return Err(CertificateError::NotACa);
    }
    if ca.public_key().raw != ca_key.subject_public_key_info() {
        return Err(CertificateError::KeyMismatch);
    }
    let issuer = Issuer::from_ca_cert_der(&ca_der.as_slice().into(), ca_key).map_err(library)?;
    let mut params = params(&subject.common_name(&site), validity)?;
    params.key_usages = vec![KeyUsagePurpose::DigitalSignature];
    params.extended_key_usages = vec![
        ExtendedKeyUsagePurpose::ServerAuth,
        ExtendedKeyUsagePurpose::ClientAuth,
    ];
    let key = new_key()?;
    let certificate = params.signed_by(&key, &issuer).map_err(library)?;
    Ok(Issued {
        certificate_pem: certificate.pem(),
        key_pem: key.serialize_pem(),
    })
}

/// Checks, before a station opens its links, that its certificate is `subject`'s on
/// `site`, signed by the site's CA, valid at `now`, and that `key_pem` is its key: so a
/// wrong file stops the station with a message, instead of links that fail one by one.
pub fn check_own_certificate(
    certificate_pem: &str,
    key_pem: &str,
    ca_certificate_pem: &str,
    site: &str,
    subject: Option<&Subject>,
    now: SystemTime,
) -> Result<(), CertificateError> {
    let der = certificate_der(certificate_pem)?;
    let certificate = parse(&der)?;
    let ca_der = certificate_der(ca_certificate_pem)?;
    let ca = parse(&ca_der)?;
    if !ca.is_ca() {
        return Err(CertificateError::NotACa);
    }
    certificate
        .verify_signature(Some(ca.public_key()))
        .map_err(|e| CertificateError::NotSignedByCa(e.to_string()))?;
    let key = KeyPair::from_pem(key_pem).map_err(|e| CertificateError::NotAKey(e.to_string()))?;
    if certificate.public_key().raw != key.subject_public_key_info() {
        return Err(CertificateError::NotTheCertificatesKey);
    }
    let found = common_name(&certificate);
    let expected_suffix = format!(".{site}");
    let expected = match subject {
        Some(subject) => subject.common_name(site),
        None if found.ends_with(&expected_suffix) => found.clone(),
        None => format!("*{expected_suffix}"),
    };
    if found != expected {
        return Err(CertificateError::WrongSubject { expected, found });
    }
    let now = unix_seconds(now);
    let validity = certificate.validity();
    let (not_before, not_after) = (
        validity.not_before.timestamp(),
        validity.not_after.timestamp(),
    );
    if now < not_before || now > not_after {
        return Err(CertificateError::Expired {
            not_before,
            not_after,
            now,
        });
    }
    Ok(())
}

/// The common name of a PEM certificate (empty if it has none).
pub fn certificate_common_name(certificate_pem: &str) -> Result<String, CertificateError> {
    Ok(common_name(&parse(&certificate_der(certificate_pem)?)?))
}

fn common_name(certificate: &X509Certificate<'_>) -> String {
    certificate
        .subject()
        .iter_common_name()
        .next()
        .and_then(|name| name.as_str().ok())
        .unwrap_or_default()
        .to_owned()
}

fn params(common_name: &str, validity: Validity) -> Result<CertificateParams, CertificateError> {
    if validity.not_after <= validity.not_before {
        return Err(CertificateError::BadValidity);
    }
    let mut params = CertificateParams::default();
    let mut name = DistinguishedName::new();
    name.push(DnType::CommonName, common_name);
    params.distinguished_name = name;
    params.not_before = validity.not_before.into();
    params.not_after = validity.not_after.into();
    // A random serial: two certificates of one CA never share one (RFC 5280 §4.1.2.2).
    let mut serial = [0u8; 16];
    ring_fill(&mut serial)?;
    serial[0] &= 0x7f;
    params.serial_number = Some(serial.to_vec().into());
    Ok(params)
}

fn ring_fill(bytes: &mut [u8]) -> Result<(), CertificateError> {
    use ring::rand::{SecureRandom, SystemRandom};
    SystemRandom::new()
        .fill(bytes)
        .map_err(|_| CertificateError::Library("no random source".into()))
}

fn new_key() -> Result<KeyPair, CertificateError> {
    KeyPair::generate_for(&PKCS_ECDSA_P256_SHA256).map_err(library)
}

fn certificate_der(pem_text: &str) -> Result<Vec<u8>, CertificateError> {
    let (rest, pem) = x509_parser::pem::parse_x509_pem(pem_text.as_bytes())
        .map_err(|e| CertificateError::NotACertificate(e.to_string()))?;
    if pem.label != "CERTIFICATE" {
        return Err(CertificateError::NotACertificate(format!(
            "a PEM {:?} block",
            pem.label
        )));
    }
    if !rest.iter().all(u8::is_ascii_whitespace) {
        return Err(CertificateError::NotACertificate(
            "more than one PEM block".into(),
        ));
    }
    Ok(pem.contents)
}

fn parse(der: &[u8]) -> Result<X509Certificate<'_>, CertificateError> {
    match X509Certificate::from_der(der) {
        Ok(([], certificate)) => Ok(certificate),
        Ok(_) => Err(CertificateError::NotACertificate(
            "bytes after the certificate".into(),
        )),
        Err(e) => Err(CertificateError::NotACertificate(e.to_string())),
    }
}

fn check_name(name: &str) -> Result<(), CertificateError> {
    let good = (1..=64).contains(&name.len())
        && name
            .bytes()
            .all(|b| b.is_ascii_alphanumeric() || matches!(b, b'_' | b'-' | b'.'));
    if good {
        Ok(())
    } else {
        Err(CertificateError::BadName(name.to_owned()))
    }
}

fn unix_seconds(time: SystemTime) -> i64 {
    match time.duration_since(SystemTime::UNIX_EPOCH) {
        Ok(since) => i64::try_from(since.as_secs()).unwrap_or(i64::MAX),
        Err(before) => -i64::try_from(before.duration().as_secs()).unwrap_or(i64::MAX),
    }
}

fn library(error: rcgen::Error) -> CertificateError {
    CertificateError::Library(error.to_string())
}

#[cfg(test)]
mod tests {
    use super::*;

    fn now() -> SystemTime {
        SystemTime::UNIX_EPOCH + Duration::from_secs(1_800_000_000)
    }

    fn year() -> Validity {
        Validity::days_from(now(), 365)
    }

    #[test]
    fn a_station_certificate_names_the_station_and_checks_against_its_ca() {
        let ca = new_site_ca("plant-a", year()).expect("ca");
        assert_eq!(site_of_ca(&ca.certificate_pem), Ok("plant-a".to_owned()));
        let station = Subject::Station(StationId(7));
        let issued = issue(&ca.certificate_pem, &ca.key_pem, &station, year()).expect("issued");
        assert_eq!(
            certificate_common_name(&issued.certificate_pem),
            Ok("station-7.plant-a".to_owned())
        );
        let check = |subject: Option<&Subject>, at| {
            check_own_certificate(
                &issued.certificate_pem,
                &issued.key_pem,
                &ca.certificate_pem,
                "plant-a",
                subject,
                at,
            )
        };
        assert_eq!(check(Some(&station), now()), Ok(()));
        assert_eq!(check(None, now()), Ok(()));
        assert_eq!(
            check(Some(&Subject::Station(StationId(8))), now()),
            Err(CertificateError::WrongSubject {
                expected: "station-8.plant-a".into(),
                found: "station-7.plant-a".into()
            })
        );
        let late = now() + Duration::from_secs(86_400 * 366);
        assert!(matches!(
            check(Some(&station), late),
            Err(CertificateError::Expired { .. })
        ));
        let other = issue(&ca.certificate_pem, &ca.key_pem, &station, year()).expect("another");
        assert_eq!(
            check_own_certificate(
                &issued.certificate_pem,
                &other.key_pem,
                &ca.certificate_pem,
                "plant-a",
                Some(&station),
                now()
            ),
            Err(CertificateError::NotTheCertificatesKey)
        );
    }

    #[test]
    fn a_foreign_ca_of_the_same_name_is_not_the_site_ca() {
        let ca = new_site_ca("plant-a", year()).expect("ca");
        let foreign = new_site_ca("plant-a", year()).expect("foreign ca");
        let station = Subject::Station(StationId(7));
        let forged =
            issue(&foreign.certificate_pem, &foreign.key_pem, &station, year()).expect("issued");
        assert_eq!(
            certificate_common_name(&forged.certificate_pem),
            certificate_common_name(
                &issue(&ca.certificate_pem, &ca.key_pem, &station, year())
                    .expect("issued")
                    .certificate_pem
            )
        );
        let checked = check_own_certificate(
            &forged.certificate_pem,
            &forged.key_pem,
            &ca.certificate_pem,
            "plant-a",
            Some(&station),
            now(),
        );
        assert!(
            matches!(checked, Err(CertificateError::NotSignedByCa(_))),
            "{checked:?}"
        );
    }

    #[test]
    fn a_ca_is_not_used_with_another_key_nor_a_station_certificate_as_a_ca() {
        let ca = new_site_ca("plant-a", year()).expect("ca");
        let other = new_site_ca("plant-a", year()).expect("other");
        let station = Subject::Station(StationId(1));
        assert_eq!(
            issue(&ca.certificate_pem, &other.key_pem, &station, year()).map(|_| ()),
            Err(CertificateError::KeyMismatch)
        );
        let leaf = issue(&ca.certificate_pem, &ca.key_pem, &station, year()).expect("leaf");
        assert_eq!(
            issue(&leaf.certificate_pem, &leaf.key_pem, &station, year()).map(|_| ()),
            Err(CertificateError::NotACa)
        );
        assert!(matches!(
            issue(&ca.key_pem, &ca.key_pem, &station, year()),
            Err(CertificateError::NotACertificate(_))
        ));
        assert!(matches!(
            issue(&ca.certificate_pem, "junk", &station, year()),
            Err(CertificateError::NotAKey(_))
        ));
    }

    #[test]
    fn names_and_validity_are_checked() {
        assert_eq!(
            new_site_ca("a/b", year()).map(|_| ()),
            Err(CertificateError::BadName("a/b".into()))
        );
        let backwards = Validity {
            not_before: now(),
            not_after: now() - Duration::from_secs(1),
        };
        assert_eq!(
            new_site_ca("plant-a", backwards).map(|_| ()),
            Err(CertificateError::BadValidity)
        );
        let ca = new_site_ca("plant-a", year()).expect("ca");
        let router = Subject::Router("main".into());
        let issued = issue(&ca.certificate_pem, &ca.key_pem, &router, year()).expect("router");
        assert_eq!(
            certificate_common_name(&issued.certificate_pem),
            Ok("router-main.plant-a".to_owned())
        );
        assert_eq!(
            issue(
                &ca.certificate_pem,
                &ca.key_pem,
                &Subject::Router(String::new()),
                year()
            )
            .map(|_| ()),
            Err(CertificateError::BadName(String::new()))
        );
    }
}
