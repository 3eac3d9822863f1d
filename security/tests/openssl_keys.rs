//! Keys and a signature made by an independent Ed25519 implementation (OpenSSL; how, in
//! tests/keys/README.md) against this crate's reading of them.

use coop_codecs::CodecId;
use coop_core::ids::StationId;
use coop_core::message::MessageKind;
use coop_core::units::Timestamp;
use coop_security::{
    Freshness, MessageSigner, Roster, RosterError, Verifier, hex, signing_key_from_pem,
};

const KEY: &str = include_str!("keys/station-7.pem");
const PUBLIC_HEX: &str = include_str!("keys/station-7.pub.hex");
const ED448: &str = include_str!("keys/not-ed25519.pem");
const ENVELOPE: &[u8] = include_bytes!("keys/envelope-by-openssl.bin");

fn roster() -> Roster {
    let text = format!(
        r#"{{"site": "test", "stations": [{{"id": 7, "type": "iav", "public_key": "{}"}}]}}"#,
        PUBLIC_HEX.trim()
    );
    Roster::from_json(&text).expect("a roster")
}

#[test]
fn an_openssl_key_file_gives_the_public_key_openssl_gives() {
    let key = signing_key_from_pem(KEY).expect("a PKCS#8 Ed25519 key");
    assert_eq!(hex(&key.verifying_key().to_bytes()), PUBLIC_HEX.trim());
}

#[test]
fn an_envelope_signed_by_openssl_passes_and_reads_as_written() {
    let mut verifier = Verifier::new(roster(), Freshness::DEFAULT, Timestamp(1_799_999_999_000));
    let now = Timestamp(1_800_000_000_600);
    let verified = verifier
        .verify(now, MessageKind::Cam, StationId(7), ENVELOPE)
        .expect("openssl's signature verifies");
    assert_eq!(verified.payload, b"hello from openssl");
    assert_eq!(verified.codec, CodecId::Uper);
    assert_eq!(verified.generated_at, Timestamp(1_800_000_000_500));
}

#[test]
fn what_this_crate_signs_with_the_openssl_key_passes() {
    let key = signing_key_from_pem(KEY).expect("a key");
    let mut signer = MessageSigner::new(StationId(7), key, Timestamp(1_800_000_000_000));
    let sealed = signer.sign(Timestamp(1_800_000_000_100), CodecId::Json, b"{}");
    let mut verifier = Verifier::new(roster(), Freshness::DEFAULT, Timestamp(1_799_999_999_000));
    let verified = verifier.verify(
        Timestamp(1_800_000_000_101),
        MessageKind::Mcm,
        StationId(7),
        &sealed,
    );
    assert_eq!(verified.map(|v| v.payload), Ok(&b"{}"[..]));
}

#[test]
fn a_key_file_that_is_no_ed25519_key_is_refused() {
    for text in [
        ED448,
        "",
        "-----BEGIN PRIVATE KEY-----\nAAAA\n-----END PRIVATE KEY-----\n",
    ] {
        assert!(
            matches!(signing_key_from_pem(text), Err(RosterError::SigningKey(_))),
            "{text:?}"
        );
    }
}

#[test]
fn sealing_the_same_header_and_payload_gives_openssl_s_bytes_exactly() {
    // Ed25519 signatures are deterministic (RFC 8032): same key, same bytes, same signature.
    let key = signing_key_from_pem(KEY).expect("a key");
    let header = coop_security::envelope::Header {
        codec: CodecId::Uper,
        signer: StationId(7),
        session: Timestamp(1_800_000_000_000),
        generated_at: Timestamp(1_800_000_000_500),
        sequence: 41,
    };
    let sealed = coop_security::envelope::seal(&header, b"hello from openssl", &key);
    assert_eq!(sealed, ENVELOPE);
}
