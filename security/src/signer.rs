//! Signs what one station sends: each message gets the station's id, its session, the
//! time and the next sequence number, under the station's key.

use coop_codecs::CodecId;
use coop_core::ids::StationId;
use coop_core::units::Timestamp;
use ed25519_dalek::SigningKey;

use crate::envelope::{Header, seal};

/// The signing side of one station.
#[derive(Debug, Clone)]
pub struct MessageSigner {
    station: StationId,
    key: SigningKey,
    session: Timestamp,
    next_sequence: u32,
}

impl MessageSigner {
    /// Signs as `station` with `key`, in a session that starts at `now`. A station that
    /// restarts starts a new session, later than the last: receivers take it for a new
    /// run of sequence numbers, not a replay.
    pub fn new(station: StationId, key: SigningKey, now: Timestamp) -> Self {
        Self {
            station,
            key,
            session: now,
            next_sequence: 0,
        }
    }

    /// The station it signs as.
    pub fn station(&self) -> StationId {
        self.station
    }

    /// Seals `payload`, written by `codec`, signed at `now`.
    pub fn sign(&mut self, now: Timestamp, codec: CodecId, payload: &[u8]) -> Vec<u8> {
        let header = Header {
            codec,
            signer: self.station,
            session: self.session,
            generated_at: now,
            sequence: self.next_sequence,
        };
        self.next_sequence = self.next_sequence.wrapping_add(1);
        seal(&header, payload, &self.key)
    }
}
