//! Checks signed envelopes before anything is decoded: the signer is on the roster and is
//! the station the key names, the signature is right, the message is fresh, and it was
//! not accepted before: also not after this receiver restarted.

use std::collections::BTreeMap;
use std::sync::Arc;
use std::time::Duration;

use coop_codecs::CodecId;
use coop_core::ids::StationId;
use coop_core::message::MessageKind;
use coop_core::units::Timestamp;

use crate::envelope::{Envelope, EnvelopeError};
use crate::replay::{Replay, ReplayWindow};
use crate::roster::Roster;
use ed25519_dalek::VerifyingKey;

/// How old, and how far ahead of the receiver's clock, a message of one kind may be.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Window {
    /// The oldest it may be when it is checked.
    pub max_age: Duration,
    /// How far it may be ahead of the receiver's clock (the clocks of a site differ a
    /// little).
    pub max_ahead: Duration,
}

/// The windows per kind of message.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Freshness {
    /// CAM.
    pub cam: Window,
    /// DENM.
    pub denm: Window,
    /// CPM.
    pub cpm: Window,
    /// MCM.
    pub mcm: Window,
    /// ACK_MCM.
    pub ack_mcm: Window,
}

impl Freshness {
    /// Awareness and alerts may be a second old; a request or an answer, which moves a
    /// vehicle, a quarter of a second (well inside the negotiation's 1 s lease, and
    /// longer than a LAN delivers in). Every clock within 100 ms of the receiver's.
    pub const DEFAULT: Self = {
        let ahead = Duration::from_millis(100);
        let loose = Window {
            max_age: Duration::from_secs(1),
            max_ahead: ahead,
        };
        let tight = Window {
            max_age: Duration::from_millis(250),
            max_ahead: ahead,
        };
        Self {
            cam: loose,
            denm: loose,
            cpm: loose,
            mcm: tight,
            ack_mcm: tight,
        }
    };

    /// The window of `kind`.
    pub const fn of(&self, kind: MessageKind) -> Window {
        match kind {
            MessageKind::Cam => self.cam,
            MessageKind::Denm => self.denm,
            MessageKind::Cpm => self.cpm,
            MessageKind::Mcm => self.mcm,
            MessageKind::AckMcm => self.ack_mcm,
        }
    }
}

impl Default for Freshness {
    fn default() -> Self {
        Self::DEFAULT
    }
}

/// Why a signed sample is refused.
#[derive(Debug, Clone, Copy, PartialEq, Eq, thiserror::Error)]
pub enum VerifyError {
    /// The bytes are no envelope.
    #[error("{0}")]
    Envelope(#[from] EnvelopeError),
    /// The signer is not on the roster.
    #[error("station {0} is not on the roster")]
    UnknownSigner(StationId),
    /// The envelope is signed by another station than the one whose key it came on.
    #[error("signed by station {signer} on a key of station {in_key}")]
    Masquerade {
        /// Who signed.
        signer: StationId,
        /// Whom the key names.
        in_key: StationId,
    },
    /// The signature does not match the bytes and the signer's key.
    #[error("bad signature (station {0})")]
    BadSignature(StationId),
    /// Older than its kind's window.
    #[error("stale: signed {age_ms} ms ago (station {signer})")]
    Stale {
        /// Who signed.
        signer: StationId,
        /// How old it is.
        age_ms: u64,
    },
    /// Further ahead of the receiver's clock than its kind's window.
    #[error("from the future: signed {ahead_ms} ms ahead of this clock (station {signer})")]
    Ahead {
        /// Who signed.
        signer: StationId,
        /// How far ahead.
        ahead_ms: u64,
    },
    /// Signed before this receiver started: it cannot know whether it was accepted then.
    #[error("signed before this receiver started (station {0})")]
    BeforeStart(StationId),
    /// Of a session of the signer older than one already heard from it.
    #[error("of an old session of station {0}")]
    OldSession(StationId),
    /// Accepted before.
    #[error("replayed: sequence {sequence} of station {signer} was accepted before")]
    Duplicate {
        /// Who signed.
        signer: StationId,
        /// The sequence number.
        sequence: u32,
    },
    /// Further behind the signer's newest than the replay window reaches.
    #[error("sequence {sequence} of station {signer} is too far behind its newest, {newest}")]
    TooOld {
        /// Who signed.
        signer: StationId,
        /// The sequence number.
        sequence: u32,
        /// The newest accepted.
        newest: u32,
    },
}

impl VerifyError {
    /// A short name of the reason, for counters and logs.
    pub const fn reason(&self) -> &'static str {
        match self {
            Self::Envelope(_) => "malformed",
            Self::UnknownSigner(_) => "unknown_signer",
            Self::Masquerade { .. } => "masquerade",
            Self::BadSignature(_) => "bad_signature",
            Self::Stale { .. } => "stale",
            Self::Ahead { .. } => "ahead",
            Self::BeforeStart(_) => "before_start",
            Self::OldSession(_) => "old_session",
            Self::Duplicate { .. } => "duplicate",
            Self::TooOld { .. } => "too_old",
        }
    }
}

/// What passed: the encoded message, to decode, and who signed it.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Verified<'a> {
    /// The codec of `payload`.
    pub codec: CodecId,
    /// The encoded message.
    pub payload: &'a [u8],
    /// The signer (the station the key named).
    pub signer: StationId,
    /// When it was signed.
    pub generated_at: Timestamp,
}

/// One receiver's verifier: the roster, the windows, and per signer its newest session
/// and the sequence numbers accepted in it.
#[derive(Debug, Clone)]
pub struct Verifier {
    /// Shared: a station has a verifier per subscription, a site thousands of stations.
    roster: Arc<Roster>,
    freshness: Freshness,
    started_at: Timestamp,
    heard: BTreeMap<StationId, (Timestamp, ReplayWindow)>,
}

impl Verifier {
    /// A verifier of the stations on `roster`, started at `now`: it refuses what was signed
    /// before then, so a replay of what it accepted before a restart is refused too, with
    /// no state kept across the restart.
    pub fn new(roster: impl Into<Arc<Roster>>, freshness: Freshness, now: Timestamp) -> Self {
        Self {
            roster: roster.into(),
            freshness,
            started_at: now,
            heard: BTreeMap::new(),
        }
    }

    /// The roster.
    pub fn roster(&self) -> &Roster {
        &self.roster
    }

    /// Checks `bytes`, a signed sample of `kind` on a key of station `in_key`, at `now`.
    /// The cheap checks go first, the signature next, and only a sample that passes every
    /// one is remembered against replay.
    pub fn verify<'a>(
        &mut self,
        now: Timestamp,
        kind: MessageKind,
        in_key: StationId,
        bytes: &'a [u8],
    ) -> Result<Verified<'a>, VerifyError> {
        let envelope = Envelope::parse(bytes)?;
        let header = envelope.header;
        let signer = header.signer;
        if signer != in_key {
            return Err(VerifyError::Masquerade { signer, in_key });
        }
        if self.roster.key_of(signer).is_none() {
            return Err(VerifyError::UnknownSigner(signer));
        }
        // Its current key, or during a rotation its next one (docs/security.md).
        let signature = envelope.signature();
        let signed = |key: &VerifyingKey| key.verify_strict(envelope.signed, &signature).is_ok();
        if !self.roster.keys_of(signer).any(signed) {
            return Err(VerifyError::BadSignature(signer));
        }
        self.check_time(now, kind, signer, header.generated_at)?;
        let sequence = header.sequence;
        match self.heard.get_mut(&signer) {
            Some((session, _)) if header.session < *session => {
                return Err(VerifyError::OldSession(signer));
            }
            Some((session, window)) if header.session == *session => {
                window.accept(sequence).map_err(|replay| match replay {
                    Replay::Duplicate => VerifyError::Duplicate { signer, sequence },
                    Replay::TooOld { newest } => VerifyError::TooOld {
                        signer,
                        sequence,
                        newest,
                    },
                })?;
            }
            // A first message, or a new session (the signer restarted).
            _ => {
                self.heard.insert(
                    signer,
                    (header.session, ReplayWindow::starting_at(sequence)),
                );
            }
        }
        Ok(Verified {
            codec: header.codec,
            payload: envelope.payload,
            signer,
            generated_at: header.generated_at,
        })
    }

    fn check_time(
        &self,
        now: Timestamp,
        kind: MessageKind,
        signer: StationId,
        generated_at: Timestamp,
    ) -> Result<(), VerifyError> {
        let window = self.freshness.of(kind);
        // A sender whose clock runs ahead leaves a gap: what it signed just "after" the
        // start may have been accepted just before it. Such a replay is of a message at
        // most `max_ahead` + `max_age` old, no older than a duplicate the network makes;
        // refusing that gap too would refuse every sender for a while after each start.
        if generated_at < self.started_at {
            return Err(VerifyError::BeforeStart(signer));
        }
        if generated_at > now.plus(window.max_ahead) {
            let ahead_ms = generated_at.millis() - now.millis();
            return Err(VerifyError::Ahead { signer, ahead_ms });
        }
        if now.since(generated_at) > window.max_age {
            let age_ms = now.millis() - generated_at.millis();
            return Err(VerifyError::Stale { signer, age_ms });
        }
        Ok(())
    }
}
