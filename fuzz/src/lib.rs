//! What every decoder's fuzz target checks: whatever the bytes, decoding returns a message
//! or a typed error, never a panic; and a message it returns survives a round trip:
//! encoded again and decoded, it is the same message.

use coop_codecs::Codec;

/// Decodes `bytes` with `codec`; if that succeeds, encodes the message and decodes it again,
/// and panics (a finding) unless it is the same message.
pub fn decode_round_trip(codec: &dyn Codec, bytes: &[u8]) {
    let Ok(message) = codec.decode(bytes) else {
        return;
    };
    let encoded = codec.encode(&message);
    match codec.decode(&encoded) {
        Ok(again) => assert_eq!(again, message, "re-decoded message differs"),
        Err(error) => panic!("coop's own encoding of a decoded message fails: {error}"),
    }
}
