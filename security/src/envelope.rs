//! The signed envelope: an encoded message with who signed it, when, in which of its
//! sessions and with which sequence number, and an Ed25519 signature over all of that.
//!
//! Version 1, every number big-endian:
//!
//! | bytes | field |
//! |---|---|
//! | 2 | magic `C5` (0x43 0x35) |
//! | 1 | version, 1 |
//! | 1 | codec of the payload ([`CodecId::code`]) |
//! | 4 | signer's station id |
//! | 8 | signer's session: when it started, ms since the Unix epoch |
//! | 8 | generation time: when it signed, ms since the Unix epoch |
//! | 4 | sequence number within the session, from 0, wrapping |
//! | n | payload: the message as the codec wrote it |
//! | 64 | Ed25519 signature of every byte before it |
//!
//! The signature covers the bytes exactly as they travel, so a receiver checks it before
//! it decodes anything, and the codec comes from the signed header, not from unsigned
//! metadata of the transport.

use coop_codecs::CodecId;
use coop_core::ids::StationId;
use coop_core::units::Timestamp;
use ed25519_dalek::{SIGNATURE_LENGTH, Signature, Signer as _, SigningKey};

/// The content type of a signed sample (Zenoh's `Encoding`): the codec is in the header.
pub const SIGNED_CONTENT_TYPE: &str = "application/coop-signed;v=1";

const MAGIC: [u8; 2] = *b"C5";
const VERSION: u8 = 1;
/// The bytes before the payload.
pub const HEADER_LENGTH: usize = 28;
/// What signing adds to a message.
pub const OVERHEAD: usize = HEADER_LENGTH + SIGNATURE_LENGTH;

/// What the header says.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Header {
    /// The codec of the payload.
    pub codec: CodecId,
    /// The station that signed.
    pub signer: StationId,
    /// The signer's session: when it started (a restarted signer starts a new one).
    pub session: Timestamp,
    /// When it signed.
    pub generated_at: Timestamp,
    /// Its sequence number within the session.
    pub sequence: u32,
}

/// An envelope read off the wire, its signature not yet checked.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Envelope<'a> {
    /// The header.
    pub header: Header,
    /// The encoded message.
    pub payload: &'a [u8],
    /// Every byte the signature covers.
    pub signed: &'a [u8],
    /// The signature.
    pub signature: [u8; SIGNATURE_LENGTH],
}

/// Why bytes are not an envelope.
#[derive(Debug, Clone, Copy, PartialEq, Eq, thiserror::Error)]
pub enum EnvelopeError {
    /// Too short for a header and a signature.
    #[error("{0} bytes: too short for a signed envelope ({OVERHEAD} bytes at least)")]
    Truncated(usize),
    /// The first bytes are not the magic.
    #[error("not a signed envelope (no magic)")]
    NoMagic,
    /// A version this build does not read.
    #[error("envelope version {0}, this build reads version {VERSION}")]
    Version(u8),
    /// A codec byte that names no codec.
    #[error("unknown codec {0} in the envelope")]
    UnknownCodec(u8),
}

/// Seals `payload` under `header`, signed by `key`.
pub fn seal(header: &Header, payload: &[u8], key: &SigningKey) -> Vec<u8> {
    let mut bytes = Vec::with_capacity(OVERHEAD + payload.len());
    bytes.extend_from_slice(&MAGIC);
    bytes.push(VERSION);
    bytes.push(header.codec.code());
    bytes.extend_from_slice(&header.signer.0.to_be_bytes());
    bytes.extend_from_slice(&header.session.0.to_be_bytes());
    bytes.extend_from_slice(&header.generated_at.0.to_be_bytes());
    bytes.extend_from_slice(&header.sequence.to_be_bytes());
    bytes.extend_from_slice(payload);
    let signature = key.sign(&bytes);
    bytes.extend_from_slice(&signature.to_bytes());
    bytes
}

impl<'a> Envelope<'a> {
    /// Reads an envelope; the signature is only split off, not checked.
    pub fn parse(bytes: &'a [u8]) -> Result<Self, EnvelopeError> {
        if bytes.len() < OVERHEAD {
            return Err(EnvelopeError::Truncated(bytes.len()));
        }
        let (signed, signature) = bytes.split_at(bytes.len() - SIGNATURE_LENGTH);
        let (header, payload) = signed.split_at(HEADER_LENGTH);
        if header[..2] != MAGIC {
            return Err(EnvelopeError::NoMagic);
        }
        if header[2] != VERSION {
            return Err(EnvelopeError::Version(header[2]));
        }
        let codec = CodecId::from_code(header[3]).ok_or(EnvelopeError::UnknownCodec(header[3]))?;
        let header = Header {
            codec,
            signer: StationId(u32::from_be_bytes(array(&header[4..8]))),
            session: Timestamp(u64::from_be_bytes(array(&header[8..16]))),
            generated_at: Timestamp(u64::from_be_bytes(array(&header[16..24]))),
            sequence: u32::from_be_bytes(array(&header[24..28])),
        };
        Ok(Self {
            header,
            payload,
            signed,
            signature: array(signature),
        })
    }

    /// The signature as the verifier takes it.
    pub(crate) fn signature(&self) -> Signature {
        Signature::from_bytes(&self.signature)
    }
}

/// A slice of known length as an array (every caller slices exactly `N` bytes).
fn array<const N: usize>(bytes: &[u8]) -> [u8; N] {
    let mut out = [0; N];
    out.copy_from_slice(&bytes[..N]);
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    pub(crate) fn key(seed: u8) -> SigningKey {
        SigningKey::from_bytes(&[seed; 32])
    }

    fn header() -> Header {
        Header {
            codec: CodecId::Uper,
            signer: StationId(7),
            session: Timestamp(1_700_000_000_000),
            generated_at: Timestamp(1_700_000_000_250),
            sequence: u32::MAX,
        }
    }

    #[test]
    fn an_envelope_reads_back_what_was_sealed() {
        let sealed = seal(&header(), b"a message", &key(1));
        assert_eq!(sealed.len(), OVERHEAD + 9);
        let envelope = Envelope::parse(&sealed).expect("an envelope");
        assert_eq!(envelope.header, header());
        assert_eq!(envelope.payload, b"a message");
        assert_eq!(envelope.signed, &sealed[..sealed.len() - SIGNATURE_LENGTH]);
        // The layout of the table above, byte for byte.
        assert_eq!(&sealed[..4], &[b'C', b'5', 1, 1]);
        assert_eq!(&sealed[4..8], &[0, 0, 0, 7]);
        assert_eq!(&sealed[24..28], &[0xff; 4]);
    }

    #[test]
    fn an_empty_payload_is_an_envelope_and_fewer_bytes_are_not() {
        let sealed = seal(&header(), b"", &key(1));
        assert_eq!(Envelope::parse(&sealed).map(|e| e.payload), Ok(&b""[..]));
        for len in 0..OVERHEAD {
            assert_eq!(
                Envelope::parse(&sealed[..len]),
                Err(EnvelopeError::Truncated(len))
            );
        }
    }

    #[test]
    fn a_wrong_magic_version_or_codec_is_named() {
        let sealed = seal(&header(), b"x", &key(1));
        let with = |at: usize, value: u8| {
            let mut bytes = sealed.clone();
            bytes[at] = value;
            Envelope::parse(&bytes).map(|_| ())
        };
        assert_eq!(with(0, b'X'), Err(EnvelopeError::NoMagic));
        assert_eq!(with(2, 2), Err(EnvelopeError::Version(2)));
        assert_eq!(with(3, 9), Err(EnvelopeError::UnknownCodec(9)));
    }
}
