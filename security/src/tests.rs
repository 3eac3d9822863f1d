//! The verifier against what an attacker on the network can do: change bytes, replay,
//! speak for another station, sign with a key the site does not know.

use std::collections::BTreeMap;
use std::time::Duration;

use coop_codecs::CodecId;
use coop_core::codes::StationType;
use coop_core::ids::StationId;
use coop_core::message::MessageKind;
use coop_core::units::Timestamp;
use proptest::prelude::*;

use crate::envelope::{EnvelopeError, HEADER_LENGTH};
use crate::{Freshness, Member, MessageSigner, Roster, SigningKey, Verifier, VerifyError};

const T0: Timestamp = Timestamp(1_800_000_000_000);
const SEVEN: StationId = StationId(7);
const NINE: StationId = StationId(9);

fn key(station: StationId) -> SigningKey {
    let mut seed = [0u8; 32];
    seed[..4].copy_from_slice(&station.0.to_be_bytes());
    SigningKey::from_bytes(&seed)
}

/// Stations 7 and 9 of site "test".
fn roster() -> Roster {
    let members = [SEVEN, NINE]
        .into_iter()
        .map(|id| {
            let member = Member {
                station_type: StationType::Iav,
                key: key(id).verifying_key(),
            };
            (id, member)
        })
        .collect::<BTreeMap<_, _>>();
    Roster::new("test", members)
}

fn signer(station: StationId, started: Timestamp) -> MessageSigner {
    MessageSigner::new(station, key(station), started)
}

fn verifier(started: Timestamp) -> Verifier {
    Verifier::new(roster(), Freshness::DEFAULT, started)
}

fn at(ms: u64) -> Timestamp {
    T0.plus(Duration::from_millis(ms))
}

#[test]
fn a_signed_message_passes_with_its_payload_codec_and_signer() {
    let mut seven = signer(SEVEN, at(0));
    let mut receiver = verifier(at(0));
    let sealed = seven.sign(at(200), CodecId::Uper, b"an mcm");
    let verified = receiver
        .verify(at(210), MessageKind::Mcm, SEVEN, &sealed)
        .expect("passes");
    assert_eq!(verified.payload, b"an mcm");
    assert_eq!(verified.codec, CodecId::Uper);
    assert_eq!(verified.signer, SEVEN);
    assert_eq!(verified.generated_at, at(200));
}

#[test]
fn a_changed_payload_timestamp_or_signature_byte_is_a_bad_signature() {
    let mut seven = signer(SEVEN, at(0));
    let sealed = seven.sign(at(200), CodecId::Uper, b"an mcm");
    // A payload byte, the generation time's last byte (1 ms later), a signature byte.
    for at_byte in [HEADER_LENGTH + 1, HEADER_LENGTH - 5, sealed.len() - 1] {
        let mut tampered = sealed.clone();
        tampered[at_byte] ^= 0x01;
        let result = verifier(at(0)).verify(at(210), MessageKind::Mcm, SEVEN, &tampered);
        assert_eq!(
            result,
            Err(VerifyError::BadSignature(SEVEN)),
            "byte {at_byte}"
        );
    }
}

#[test]
fn a_replay_is_refused_at_once_after_5_s_and_after_a_restart() {
    let mut seven = signer(SEVEN, at(0));
    let mut receiver = verifier(at(0));
    let cam = seven.sign(at(200), CodecId::Uper, b"a cam");
    assert!(
        receiver
            .verify(at(201), MessageKind::Cam, SEVEN, &cam)
            .is_ok()
    );
    assert_eq!(
        receiver.verify(at(202), MessageKind::Cam, SEVEN, &cam),
        Err(VerifyError::Duplicate {
            signer: SEVEN,
            sequence: 0
        })
    );
    // 5 s later the window has long closed, for a CAM (1 s) as for an MCM (250 ms).
    assert_eq!(
        receiver.verify(at(5200), MessageKind::Cam, SEVEN, &cam),
        Err(VerifyError::Stale {
            signer: SEVEN,
            age_ms: 5000
        })
    );
    // The receiver restarts 100 ms later, knowing nothing: still refused, though fresh.
    let mut restarted = verifier(at(300));
    assert_eq!(
        restarted.verify(at(301), MessageKind::Cam, SEVEN, &cam),
        Err(VerifyError::BeforeStart(SEVEN))
    );
    // What the signer sends after the restart passes.
    let next = seven.sign(at(450), CodecId::Uper, b"a cam");
    assert!(
        restarted
            .verify(at(451), MessageKind::Cam, SEVEN, &next)
            .is_ok()
    );
}

#[test]
fn a_restarted_signer_is_a_new_session_and_its_old_one_stays_closed() {
    let mut receiver = verifier(at(0));
    let mut first = signer(SEVEN, at(0));
    let early = first.sign(at(100), CodecId::Uper, b"1");
    let late = first.sign(at(150), CodecId::Uper, b"2");
    assert!(
        receiver
            .verify(at(101), MessageKind::Cam, SEVEN, &early)
            .is_ok()
    );
    // Restarted: sequence numbers from 0 again, in a later session.
    let mut second = signer(SEVEN, at(200));
    let again = second.sign(at(210), CodecId::Uper, b"1 again");
    assert!(
        receiver
            .verify(at(211), MessageKind::Cam, SEVEN, &again)
            .is_ok()
    );
    // A message of the first session, held back and fresh, is refused.
    assert_eq!(
        receiver.verify(at(212), MessageKind::Cam, SEVEN, &late),
        Err(VerifyError::OldSession(SEVEN))
    );
}

#[test]
fn a_message_overtaken_on_the_way_still_passes_once() {
    let mut seven = signer(SEVEN, at(0));
    let mut receiver = verifier(at(0));
    let cam = seven.sign(at(200), CodecId::Uper, b"cam");
    let mcm = seven.sign(at(201), CodecId::Uper, b"mcm");
    assert!(
        receiver
            .verify(at(202), MessageKind::Mcm, SEVEN, &mcm)
            .is_ok()
    );
    assert!(
        receiver
            .verify(at(203), MessageKind::Cam, SEVEN, &cam)
            .is_ok()
    );
    assert!(
        receiver
            .verify(at(204), MessageKind::Cam, SEVEN, &cam)
            .is_err()
    );
}

#[test]
fn masquerade_and_unknown_signers_are_refused_before_the_signature_is_checked() {
    let mut nine = signer(NINE, at(0));
    let mut receiver = verifier(at(0));
    // Nine's own envelope, put on a key of seven.
    let sealed = nine.sign(at(200), CodecId::Uper, b"go");
    assert_eq!(
        receiver.verify(at(201), MessageKind::Mcm, SEVEN, &sealed),
        Err(VerifyError::Masquerade {
            signer: NINE,
            in_key: SEVEN
        })
    );
    // Nine signing with its own key but claiming to be seven: the signature is wrong.
    let mut forger = MessageSigner::new(SEVEN, key(NINE), at(0));
    let forged = forger.sign(at(200), CodecId::Uper, b"go");
    assert_eq!(
        receiver.verify(at(201), MessageKind::Mcm, SEVEN, &forged),
        Err(VerifyError::BadSignature(SEVEN))
    );
    // A station the site does not know.
    let stranger = StationId(11);
    let mut outsider = signer(stranger, at(0));
    let sealed = outsider.sign(at(200), CodecId::Uper, b"hello");
    assert_eq!(
        receiver.verify(at(201), MessageKind::Cam, stranger, &sealed),
        Err(VerifyError::UnknownSigner(stranger))
    );
}

#[test]
fn each_kind_has_its_own_window_and_a_clock_ahead_has_a_limit() {
    let mut seven = signer(SEVEN, at(0));
    let mut receiver = verifier(at(0));
    let mut sign = |t| seven.sign(at(t), CodecId::Uper, b"m");
    // 400 ms old: fine for a CAM (1 s), stale for an MCM (250 ms).
    assert!(
        receiver
            .verify(at(1400), MessageKind::Cam, SEVEN, &sign(1000))
            .is_ok()
    );
    assert_eq!(
        receiver.verify(at(1400), MessageKind::Mcm, SEVEN, &sign(1000)),
        Err(VerifyError::Stale {
            signer: SEVEN,
            age_ms: 400
        })
    );
    assert!(
        receiver
            .verify(at(1400), MessageKind::AckMcm, SEVEN, &sign(1300))
            .is_ok()
    );
    // Ahead of the receiver's clock: 100 ms is allowed, 101 ms not.
    assert!(
        receiver
            .verify(at(1400), MessageKind::Mcm, SEVEN, &sign(1500))
            .is_ok()
    );
    assert_eq!(
        receiver.verify(at(1400), MessageKind::Mcm, SEVEN, &sign(1501)),
        Err(VerifyError::Ahead {
            signer: SEVEN,
            ahead_ms: 101
        })
    );
}

#[test]
fn bytes_that_are_no_envelope_are_named_as_such() {
    let mut receiver = verifier(at(0));
    assert_eq!(
        receiver.verify(at(1), MessageKind::Cam, SEVEN, &[0; 10]),
        Err(VerifyError::Envelope(EnvelopeError::Truncated(10)))
    );
    assert_eq!(
        receiver.verify(at(1), MessageKind::Cam, SEVEN, &[0; 200]),
        Err(VerifyError::Envelope(EnvelopeError::NoMagic))
    );
}

#[test]
fn a_forged_copy_that_arrives_first_does_not_block_the_real_one() {
    let mut seven = signer(SEVEN, at(0));
    let mut receiver = verifier(at(0));
    let sealed = seven.sign(at(200), CodecId::Uper, b"stop");
    // An attacker races the real message with a changed copy of the same sequence number.
    let mut forged = sealed.clone();
    forged[HEADER_LENGTH] = b'g';
    assert_eq!(
        receiver.verify(at(201), MessageKind::Denm, SEVEN, &forged),
        Err(VerifyError::BadSignature(SEVEN))
    );
    assert!(
        receiver
            .verify(at(202), MessageKind::Denm, SEVEN, &sealed)
            .is_ok()
    );
}

proptest! {
    /// Whatever byte is changed, and however, the message does not pass.
    #[test]
    fn no_changed_byte_passes(at_byte in 0usize..(HEADER_LENGTH + 16 + 64), flip in 1u8..=255) {
        let mut seven = signer(SEVEN, at(0));
        let sealed = seven.sign(at(200), CodecId::Uper, &[0x5a; 16]);
        let mut tampered = sealed.clone();
        tampered[at_byte] ^= flip;
        let result = verifier(at(0)).verify(at(210), MessageKind::Cam, SEVEN, &tampered);
        prop_assert!(result.is_err(), "byte {} ^ {:#x} passed", at_byte, flip);
    }

    /// Random bytes are refused, never a panic.
    #[test]
    fn random_bytes_are_refused(bytes in proptest::collection::vec(any::<u8>(), 0..200)) {
        let result = verifier(at(0)).verify(at(210), MessageKind::Cam, SEVEN, &bytes);
        prop_assert!(result.is_err());
    }
}

#[test]
fn a_roster_file_reads_back_and_bad_ones_say_why() {
    let text = roster().to_json();
    assert_eq!(Roster::from_json(&text), Ok(roster()));
    let seven_key = crate::hex(&key(SEVEN).verifying_key().to_bytes());
    let file = |stations: &str| format!(r#"{{"site": "test", "stations": [{stations}]}}"#);
    let entry = |id: u32, kind: &str, key: &str| {
        format!(r#"{{"id": {id}, "type": "{kind}", "public_key": "{key}"}}"#)
    };
    let cases = [
        (file(""), crate::RosterError::Empty),
        (
            file(&entry(7, "tram", &seven_key)),
            crate::RosterError::StationType {
                station: 7,
                name: "tram".into(),
            },
        ),
        (
            file(&entry(7, "iav", "abcd")),
            crate::RosterError::PublicKey(7),
        ),
        (
            file(&format!(
                "{},{}",
                entry(7, "iav", &seven_key),
                entry(8, "iav", &seven_key)
            )),
            crate::RosterError::SharedKey(7, 8),
        ),
    ];
    for (text, expected) in cases {
        assert_eq!(Roster::from_json(&text), Err(expected), "{text}");
    }
    assert!(matches!(
        Roster::from_json("{"),
        Err(crate::RosterError::Format(_))
    ));
}

#[test]
fn a_key_written_as_pem_reads_back_and_a_roster_takes_stations_one_key_each() {
    let pem = crate::signing_key_to_pem(&key(SEVEN)).expect("PEM");
    assert!(pem.starts_with("-----BEGIN PRIVATE KEY-----"), "{pem}");
    let read = crate::signing_key_from_pem(&pem).expect("reads back");
    assert_eq!(read.to_bytes(), key(SEVEN).to_bytes());

    let mut roster = roster();
    let member = |id| Member {
        station_type: StationType::Beacon,
        key: key(id).verifying_key(),
    };
    assert_eq!(
        roster.insert(SEVEN, member(SEVEN)),
        Err(crate::RosterError::Twice(7))
    );
    assert_eq!(
        roster.insert(StationId(11), member(NINE)),
        Err(crate::RosterError::SharedKey(9, 11))
    );
    assert_eq!(roster.insert(StationId(11), member(StationId(11))), Ok(()));
    // A rotation: station 7 gets a new key; the old one verifies nothing of it any more.
    assert_eq!(roster.replace(SEVEN, member(StationId(12))), Ok(()));
    assert_eq!(
        roster.key_of(SEVEN),
        Some(&key(StationId(12)).verifying_key())
    );
    assert_eq!(roster.members().len(), 3);
}

#[test]
fn during_a_rotation_both_keys_pass_and_after_it_only_the_new_one() {
    let new_key = key(StationId(70));
    let mut roster = roster();
    roster
        .set_next_key(SEVEN, new_key.verifying_key())
        .expect("a next key");
    // The roster file keeps it.
    assert_eq!(Roster::from_json(&roster.to_json()).as_ref(), Ok(&roster));
    assert!(roster.to_json().contains("next_public_key"));
    let mut receiver = Verifier::new(roster.clone(), Freshness::DEFAULT, at(0));
    // Before its restart the station signs with its old key, after it with its new one:
    // a new session, which the receiver takes without a gap.
    let mut before = signer(SEVEN, at(0));
    let mut after = MessageSigner::new(SEVEN, new_key.clone(), at(500));
    for (signer, t) in [(&mut before, 100), (&mut after, 600)] {
        let sealed = signer.sign(at(t), CodecId::Uper, b"cam");
        receiver
            .verify(at(t + 5), MessageKind::Cam, SEVEN, &sealed)
            .expect("either key passes during the rotation");
    }
    // A key of neither stays refused.
    let mut stranger = MessageSigner::new(SEVEN, key(StationId(71)), at(700));
    let sealed = stranger.sign(at(800), CodecId::Uper, b"cam");
    assert_eq!(
        receiver.verify(at(805), MessageKind::Cam, SEVEN, &sealed),
        Err(VerifyError::BadSignature(SEVEN))
    );
    // Promoted: the old key fails, the new one passes.
    roster.promote_next_key(SEVEN).expect("promoted");
    assert_eq!(roster.key_of(SEVEN), Some(&new_key.verifying_key()));
    assert_eq!(roster.next_key_of(SEVEN), None);
    let mut receiver = Verifier::new(roster, Freshness::DEFAULT, at(900));
    let mut old = signer(SEVEN, at(900));
    let sealed = old.sign(at(1000), CodecId::Uper, b"cam");
    assert_eq!(
        receiver.verify(at(1005), MessageKind::Cam, SEVEN, &sealed),
        Err(VerifyError::BadSignature(SEVEN))
    );
    let mut new = MessageSigner::new(SEVEN, new_key, at(900));
    let sealed = new.sign(at(1000), CodecId::Uper, b"cam");
    assert!(
        receiver
            .verify(at(1005), MessageKind::Cam, SEVEN, &sealed)
            .is_ok()
    );
}

#[test]
fn a_next_key_must_be_new_and_nobody_elses() {
    let mut roster = roster();
    let refusals = [
        (
            StationId(5),
            key(StationId(50)),
            crate::RosterError::NotListed(5),
        ),
        (SEVEN, key(SEVEN), crate::RosterError::NextIsCurrent(7)),
        (SEVEN, key(NINE), crate::RosterError::SharedKey(7, 9)),
    ];
    for (station, next, expected) in refusals {
        assert_eq!(
            roster.set_next_key(station, next.verifying_key()),
            Err(expected)
        );
    }
    assert_eq!(
        roster.promote_next_key(SEVEN),
        Err(crate::RosterError::NoNextKey(7))
    );
    // Nobody else may take a key another station is rotating to.
    roster
        .set_next_key(SEVEN, key(StationId(70)).verifying_key())
        .expect("a next key");
    let taken = Member {
        station_type: StationType::Iav,
        key: key(StationId(70)).verifying_key(),
    };
    assert_eq!(
        roster.insert(StationId(11), taken),
        Err(crate::RosterError::SharedKey(7, 11))
    );
    // A rotation with a gap (replace) ends a rotation with none.
    let replaced = Member {
        station_type: StationType::Iav,
        key: key(StationId(72)).verifying_key(),
    };
    roster.replace(SEVEN, replaced).expect("replaced");
    assert_eq!(roster.next_key_of(SEVEN), None);
}
