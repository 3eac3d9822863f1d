//! End-to-end security of coop messages (docs/security.md).
//!
//! Zenoh's TLS protects one link and its access control decides who may put on which key;
//! neither tells a receiver, behind a router, that a message really comes from the station
//! its key names, or that it is not a replay. This crate does, sans IO: a
//! [`MessageSigner`] seals each encoded message in an [`envelope`] with the signer's id,
//! its session, the time and a sequence number, under an Ed25519 signature; a [`Verifier`]
//! checks all of it against the site's [`Roster`] before anything is decoded.
//!
//! The clock is the caller's: every call takes `now`.

#![forbid(unsafe_code)]

pub mod acl;
pub mod certificates;
pub mod envelope;
mod replay;
mod roster;
mod signer;
mod verifier;

pub use ed25519_dalek::{SigningKey, VerifyingKey};
pub use envelope::{EnvelopeError, OVERHEAD, SIGNED_CONTENT_TYPE};
pub use replay::WINDOW as REPLAY_WINDOW;
pub use roster::{Member, Roster, RosterError, hex, signing_key_from_pem, signing_key_to_pem};
pub use signer::MessageSigner;
pub use verifier::{Freshness, Verified, Verifier, VerifyError, Window};

#[cfg(test)]
mod tests;
