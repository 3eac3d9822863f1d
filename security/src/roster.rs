//! The stations of a site and their public keys, and the files that hold them.
//!
//! A roster is JSON:
//!
//! ```json
//! { "site": "bahnes",
//!   "stations": [ { "id": 7, "type": "iav", "public_key": "<64 hex digits>" } ] }
//! ```
//!
//! While a station's key is rotated, its entry also holds `"next_public_key"`: messages
//! signed with either key pass, so the station can move to its new key whenever it
//! restarts, with no gap (docs/security.md, "Key rotation").
//!
//! A station's signing key is a PKCS#8 PEM file (`-----BEGIN PRIVATE KEY-----`), as
//! `openssl genpkey -algorithm ed25519` writes it.

use std::collections::BTreeMap;

use coop_core::codes::StationType;
use coop_core::ids::StationId;
use ed25519_dalek::pkcs8::{DecodePrivateKey, EncodePrivateKey};
use ed25519_dalek::{PUBLIC_KEY_LENGTH, SigningKey, VerifyingKey};
use serde::Deserialize;

/// One station of the roster.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Member {
    /// What kind of station.
    pub station_type: StationType,
    /// The key its messages are signed with.
    pub key: VerifyingKey,
}

/// The stations allowed on a site.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Roster {
    site: String,
    members: BTreeMap<StationId, Member>,
    /// The keys stations are rotating to, accepted beside their current ones.
    next_keys: BTreeMap<StationId, VerifyingKey>,
}

/// Why a roster or a key is refused.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum RosterError {
    /// Not JSON of the roster's shape.
    #[error("roster: {0}")]
    Format(String),
    /// A station type the roster names that coop does not know.
    #[error("roster: station {station}: unknown type {name:?}")]
    StationType {
        /// The station.
        station: u32,
        /// The type as written.
        name: String,
    },
    /// A public key that is not 32 bytes in hex, or not a point of the curve.
    #[error("roster: station {0}: the public key is not an Ed25519 key in 64 hex digits")]
    PublicKey(u32),
    /// A station listed twice.
    #[error("roster: station {0} is listed twice")]
    Twice(u32),
    /// Two stations with one key: one could speak for the other.
    #[error("roster: stations {0} and {1} have the same key")]
    SharedKey(u32, u32),
    /// No station at all.
    #[error("roster: no stations")]
    Empty,
    /// A next key for a station that is not listed.
    #[error("roster: station {0} is not listed")]
    NotListed(u32),
    /// A station's next key is its current key.
    #[error("roster: station {0}: the next key is the current key")]
    NextIsCurrent(u32),
    /// Promoting a station that is not rotating its key.
    #[error("roster: station {0} has no next key")]
    NoNextKey(u32),
    /// A signing key file that is not a PKCS#8 Ed25519 key.
    #[error("signing key: {0}")]
    SigningKey(String),
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct RosterFile {
    site: String,
    stations: Vec<StationEntry>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct StationEntry {
    id: u32,
    #[serde(rename = "type")]
    station_type: String,
    public_key: String,
    #[serde(default)]
    next_public_key: Option<String>,
}

impl Roster {
    /// A roster of `site` from its members.
    pub fn new(site: &str, members: BTreeMap<StationId, Member>) -> Self {
        Self {
            site: site.to_owned(),
            members,
            next_keys: BTreeMap::new(),
        }
    }

    /// Reads a roster file's text.
    pub fn from_json(text: &str) -> Result<Self, RosterError> {
        let file: RosterFile =
            serde_json::from_str(text).map_err(|e| RosterError::Format(e.to_string()))?;
        if file.stations.is_empty() {
            return Err(RosterError::Empty);
        }
        let mut roster = Self::new(&file.site, BTreeMap::new());
        for entry in file.stations {
            let named = &entry.station_type;
            let by_code = || named.parse().ok().map(StationType::from_code);
            let station_type = StationType::from_name(named)
                .or_else(by_code)
                .ok_or_else(|| RosterError::StationType {
                    station: entry.id,
                    name: entry.station_type.clone(),
                })?;
            let key = public_key(&entry.public_key).ok_or(RosterError::PublicKey(entry.id))?;
            roster.insert(StationId(entry.id), Member { station_type, key })?;
            if let Some(next) = &entry.next_public_key {
                let next = public_key(next).ok_or(RosterError::PublicKey(entry.id))?;
                roster.set_next_key(StationId(entry.id), next)?;
            }
        }
        Ok(roster)
    }

    /// Adds `station`, refused if it is listed already or another station has its key.
    pub fn insert(&mut self, station: StationId, member: Member) -> Result<(), RosterError> {
        if self.members.contains_key(&station) {
            return Err(RosterError::Twice(station.0));
        }
        self.replace(station, member)
    }

    /// Adds `station`, or gives it a new key and type if it is listed (a rotation with a
    /// gap: the old key fails at once; it drops a next key too); refused if another station
    /// has the key.
    pub fn replace(&mut self, station: StationId, member: Member) -> Result<(), RosterError> {
        self.check_unshared(station, &member.key)?;
        self.members.insert(station, member);
        self.next_keys.remove(&station);
        Ok(())
    }

    /// Starts a rotation with no gap: `station` may sign with `next` as well as with its
    /// current key, until [`Self::promote_next_key`]. Refused if it is not listed, if
    /// `next` is its current key, or if another station has it.
    pub fn set_next_key(
        &mut self,
        station: StationId,
        next: VerifyingKey,
    ) -> Result<(), RosterError> {
        let member = self
            .members
            .get(&station)
            .ok_or(RosterError::NotListed(station.0))?;
        if member.key == next {
            return Err(RosterError::NextIsCurrent(station.0));
        }
        self.check_unshared(station, &next)?;
        self.next_keys.insert(station, next);
        Ok(())
    }

    /// Ends a rotation: the next key becomes `station`'s only key; the old one fails.
    pub fn promote_next_key(&mut self, station: StationId) -> Result<(), RosterError> {
        let next = self
            .next_keys
            .remove(&station)
            .ok_or(RosterError::NoNextKey(station.0))?;
        if let Some(member) = self.members.get_mut(&station) {
            member.key = next;
        }
        Ok(())
    }

    /// Refuses `key` for `station` if another station holds it, as current or next key.
    fn check_unshared(&self, station: StationId, key: &VerifyingKey) -> Result<(), RosterError> {
        let current = self.members.iter().map(|(id, member)| (id, &member.key));
        let owner = current
            .chain(&self.next_keys)
            .find(|(id, other)| **id != station && *other == key);
        match owner {
            Some((other, _)) => {
                let (a, b) = (other.0.min(station.0), other.0.max(station.0));
                Err(RosterError::SharedKey(a, b))
            }
            None => Ok(()),
        }
    }

    /// The roster as a file's text (public keys in hex).
    pub fn to_json(&self) -> String {
        let stations: Vec<serde_json::Value> = self
            .members
            .iter()
            .map(|(id, member)| {
                let mut entry = serde_json::json!({
                    "id": id.0,
                    "type": member.station_type.name().map_or_else(|| member.station_type.to_string(), str::to_owned),
                    "public_key": hex(&member.key.to_bytes()),
                });
                if let Some(next) = self.next_keys.get(id) {
                    entry["next_public_key"] = hex(&next.to_bytes()).into();
                }
                entry
            })
            .collect();
        let file = serde_json::json!({ "site": self.site, "stations": stations });
        serde_json::to_string_pretty(&file).unwrap_or_default()
    }

    /// The site.
    pub fn site(&self) -> &str {
        &self.site
    }

    /// The stations, by id.
    pub fn members(&self) -> &BTreeMap<StationId, Member> {
        &self.members
    }

    /// The key of `station`, if it is on the roster.
    pub fn key_of(&self, station: StationId) -> Option<&VerifyingKey> {
        self.members.get(&station).map(|member| &member.key)
    }

    /// The key `station` is rotating to, if it is.
    pub fn next_key_of(&self, station: StationId) -> Option<&VerifyingKey> {
        self.next_keys.get(&station)
    }

    /// Every key `station` may sign with: its current key, then its next one.
    pub fn keys_of(&self, station: StationId) -> impl Iterator<Item = &VerifyingKey> {
        self.key_of(station)
            .into_iter()
            .chain(self.next_key_of(station))
    }
}

/// A signing key as the text of a PKCS#8 PEM file (what [`signing_key_from_pem`] reads).
/// Version 1, the secret alone, as `openssl genpkey` writes it: OpenSSL 3.0 does not read
/// the version 2 form that also holds the public key.
pub fn signing_key_to_pem(key: &SigningKey) -> Result<String, RosterError> {
    let secret = ed25519_dalek::ed25519::pkcs8::KeypairBytes {
        secret_key: key.to_bytes(),
        public_key: None,
    };
    secret
        .to_pkcs8_pem(ed25519_dalek::pkcs8::spki::der::pem::LineEnding::LF)
        .map(|pem| pem.to_string())
        .map_err(|e| RosterError::SigningKey(e.to_string()))
}

/// A signing key from the text of a PKCS#8 PEM file.
pub fn signing_key_from_pem(pem: &str) -> Result<SigningKey, RosterError> {
    SigningKey::from_pkcs8_pem(pem).map_err(|e| RosterError::SigningKey(e.to_string()))
}

fn public_key(text: &str) -> Option<VerifyingKey> {
    let text = text.trim();
    if text.len() != 2 * PUBLIC_KEY_LENGTH {
        return None;
    }
    let mut bytes = [0u8; PUBLIC_KEY_LENGTH];
    for (byte, pair) in bytes.iter_mut().zip(text.as_bytes().chunks(2)) {
        let pair = std::str::from_utf8(pair).ok()?;
        *byte = u8::from_str_radix(pair, 16).ok()?;
    }
    VerifyingKey::from_bytes(&bytes).ok()
}

/// Bytes as lowercase hex.
pub fn hex(bytes: &[u8]) -> String {
    bytes.iter().map(|b| format!("{b:02x}")).collect()
}
