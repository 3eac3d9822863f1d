//! Bad input, every codec: each is a typed `DecodeError` that says what and where, never a
//! panic and never part of a message.

mod common;

use coop_codecs::{Bincode, Cdr, Codec, CodecId, DecodeErrorKind, Json, Uper};
use coop_core::message::{Message, MessageKind};
use proptest::prelude::*;

fn codecs() -> [&'static dyn Codec; 4] {
    [&Uper, &Bincode, &Json, &Cdr]
}

/// The bytes of a vector in the given codec.
fn bytes_of(v: &common::Vector, codec: CodecId) -> Vec<u8> {
    match codec {
        CodecId::Uper => v.uper.clone(),
        CodecId::Bincode => v.bincode.clone(),
        CodecId::Json => v.json.clone(),
        CodecId::Cdr => v.cdr.clone(),
    }
}

fn vector(file: &str, name: &str) -> common::Vector {
    common::vectors()
        .iter()
        .find(|v| v.file == file && v.name == name)
        .cloned()
        .unwrap_or_else(|| panic!("no vector {file} {name}"))
}

/// Bits of a byte string, most significant first, and back (UPER is a bit string).
fn bits(bytes: &[u8]) -> Vec<bool> {
    bytes
        .iter()
        .flat_map(|b| (0..8).rev().map(move |i| b >> i & 1 == 1))
        .collect()
}

fn to_bytes(bits: &[bool]) -> Vec<u8> {
    bits.chunks(8)
        .map(|chunk| {
            chunk
                .iter()
                .enumerate()
                .fold(0u8, |acc, (i, &b)| acc | (u8::from(b) << (7 - i)))
        })
        .collect()
}

fn set(bits: &mut [bool], at: usize, width: usize, value: u64) {
    for i in 0..width {
        bits[at + i] = value >> (width - 1 - i) & 1 == 1;
    }
}

fn push(bits: &mut Vec<bool>, width: usize, value: u64) {
    for i in (0..width).rev() {
        bits.push(value >> i & 1 == 1);
    }
}

/// The bits of a vector's UPER encoding without its padding.
fn unpadded(v: &common::Vector, used_bits: usize) -> Vec<bool> {
    let mut all = bits(&v.uper);
    assert!(
        all[used_bits..].iter().all(|b| !b),
        "padding of {} is not zero",
        v.name
    );
    all.truncate(used_bits);
    all
}

// Bit offsets in the encodings, from codecs/asn1/coop.asn.
const HEADER: usize = 48;
/// CAM without motion: header, ext + optional bits, generation time, basic container
/// (ext, station type, z-present, x, y).
const CAM_X_AT: usize = HEADER + 2 + 16 + 1 + 8 + 1;
const CAM_MINIMAL_BITS: usize = CAM_X_AT + 25 + 25;
/// DENM: header, then the ext bit of DenmParameters.
const DENM_MESSAGE_TYPE_AT: usize = HEADER + 1;
/// CPM without z: header, ext, generation time, basic container, sensor information.
const CPM_COUNT_AT: usize = HEADER + 1 + 16 + (1 + 8 + 1 + 25 + 25) + (1 + 8 + 8);

#[test]
fn every_strict_prefix_of_every_vector_is_refused() {
    for v in common::vectors() {
        for codec in codecs() {
            let bytes = bytes_of(v, codec.id());
            for len in 0..bytes.len() {
                let result = codec.decode(&bytes[..len]);
                assert!(
                    result.is_err(),
                    "{} {} {}: prefix {len} decoded",
                    codec.id(),
                    v.file,
                    v.name
                );
            }
        }
    }
}

#[test]
fn bytes_after_the_message_are_refused() {
    for v in common::vectors() {
        for codec in [&Uper as &dyn Codec, &Bincode] {
            let mut bytes = bytes_of(v, codec.id());
            bytes.push(0);
            let error = codec.decode(&bytes).unwrap_err();
            assert_eq!(
                *error.kind(),
                DecodeErrorKind::TrailingBytes { extra: 1 },
                "{} {}",
                codec.id(),
                v.name
            );
        }
        let mut json = v.json.clone();
        json.extend_from_slice(b" {}");
        let error = Json.decode(&json).unwrap_err();
        assert!(
            matches!(error.kind(), DecodeErrorKind::Syntax { .. }),
            "{error}"
        );
        // Whitespace after a JSON message is not a byte of another message.
        json.truncate(v.json.len());
        json.extend_from_slice(b"\n\t ");
        assert_eq!(Json.decode(&json), Ok(v.message.clone()));
    }
}

#[test]
fn uper_refuses_nonzero_padding() {
    let v = vector("cam.json", "minimal");
    let mut bytes = v.uper.clone();
    // The minimal CAM uses 126 bits: the last two bits of 16 bytes are padding.
    assert_eq!(CAM_MINIMAL_BITS, 126);
    *bytes.last_mut().unwrap() |= 1;
    assert_eq!(
        *Uper.decode(&bytes).unwrap_err().kind(),
        DecodeErrorKind::NonZeroPadding
    );
}

#[test]
fn uper_refuses_out_of_range_values_naming_the_field_and_bit() {
    let v = vector("cam.json", "minimal");
    let mut all = unpadded(&v, CAM_MINIMAL_BITS);
    // x is the offset from -10 000 000 in 25 bits; 20 000 001 is one past 10 000 000 mm.
    set(&mut all, CAM_X_AT, 25, 20_000_001);
    let error = Uper.decode(&to_bytes(&all)).unwrap_err();
    assert_eq!(
        *error.kind(),
        DecodeErrorKind::OutOfRange {
            field: "cam.current_position.x".into(),
            value: 10_000_001,
            min: -10_000_000,
            max: 10_000_000,
            at_bit: CAM_X_AT,
        }
    );
    assert_eq!(
        error.to_string(),
        format!(
            "uper: cam.current_position.x is 10000001, outside -10000000..=10000000 (bit {CAM_X_AT})"
        )
    );

    // A heading of 4095 tenths of a degree in the motion container.
    let v = vector("cam.json", "typical");
    let heading_at = CAM_X_AT + 25 + 25 + 1;
    let mut all = bits(&v.uper);
    assert!(!all[heading_at - 1], "motion extension bit");
    set(&mut all, heading_at, 12, 4095);
    let error = Uper.decode(&to_bytes(&all)).unwrap_err();
    assert!(
        matches!(&error.kind(), DecodeErrorKind::OutOfRange { field, value: 4095, .. } if field == "cam.motion.heading"),
        "{error}"
    );
}

#[test]
fn uper_refuses_unknown_values_of_closed_enumerations() {
    let v = vector("denm.json", "typical_trigger");
    let mut all = bits(&v.uper);
    set(&mut all, DENM_MESSAGE_TYPE_AT, 2, 3);
    let error = Uper.decode(&to_bytes(&all)).unwrap_err();
    assert_eq!(
        *error.kind(),
        DecodeErrorKind::UnknownEnumValue {
            field: "denm.message_type".into(),
            value: 3,
            at_bit: DENM_MESSAGE_TYPE_AT,
        }
    );
}

#[test]
fn uper_refuses_a_termination_that_contradicts_the_message_type() {
    let trigger = vector("denm.json", "typical_trigger");
    let mut all = bits(&trigger.uper);
    set(&mut all, DENM_MESSAGE_TYPE_AT, 2, 2); // terminate, but no termination
    let error = Uper.decode(&to_bytes(&all)).unwrap_err();
    assert_eq!(
        *error.kind(),
        DecodeErrorKind::Inconsistent {
            field: "denm.management_container.termination".into(),
            reason: "a terminate DENM must say its termination",
        }
    );
    let terminate = vector("denm.json", "terminate_cancellation");
    let mut all = bits(&terminate.uper);
    set(&mut all, DENM_MESSAGE_TYPE_AT, 2, 1); // update, with a termination
    let error = Uper.decode(&to_bytes(&all)).unwrap_err();
    assert!(
        matches!(error.kind(), DecodeErrorKind::Inconsistent { .. }),
        "{error}"
    );
}

#[test]
fn uper_refuses_more_objects_than_the_size_constraint() {
    let v = vector("cpm.json", "minimal_no_objects");
    let mut all = unpadded(&v, CPM_COUNT_AT + 8);
    set(&mut all, CPM_COUNT_AT, 8, 200);
    let error = Uper.decode(&to_bytes(&all)).unwrap_err();
    assert_eq!(
        *error.kind(),
        DecodeErrorKind::LengthTooLarge {
            field: "cpm.perceived_objects.count".into(),
            length: 200,
            max: 128,
            at_bit: CPM_COUNT_AT,
        }
    );
    // A count within the constraint but objects missing: the input ends inside them.
    set(&mut all, CPM_COUNT_AT, 8, 128);
    let error = Uper.decode(&to_bytes(&all)).unwrap_err();
    assert!(
        matches!(error.kind(), DecodeErrorKind::Truncated { .. }),
        "{error}"
    );
}

/// The minimal CAM with its CamParameters extension bit set and `additions` appended.
fn cam_with_additions(additions: impl FnOnce(&mut Vec<bool>)) -> Vec<u8> {
    let v = vector("cam.json", "minimal");
    let mut all = unpadded(&v, CAM_MINIMAL_BITS);
    all[HEADER] = true;
    additions(&mut all);
    to_bytes(&all)
}

#[test]
fn uper_skips_extension_additions_of_a_newer_sender() {
    let minimal = vector("cam.json", "minimal").message;
    // One addition, present, an open type of 3 octets.
    let bytes = cam_with_additions(|bits| {
        push(bits, 7, 0); // normally small length: count - 1 = 0
        push(bits, 1, 1);
        push(bits, 8, 3);
        push(bits, 24, 0xabcdef);
    });
    assert_eq!(Uper.decode(&bytes), Ok(minimal.clone()));
    // 200 octets: the two-octet length form.
    let bytes = cam_with_additions(|bits| {
        push(bits, 7, 1); // two additions
        push(bits, 2, 0b01); // only the second present
        push(bits, 16, 0x8000 | 200);
        for _ in 0..200 {
            push(bits, 8, 0x5a);
        }
    });
    assert_eq!(Uper.decode(&bytes), Ok(minimal));
}

#[test]
fn uper_refuses_lengths_beyond_the_input_and_fragmented_lengths() {
    let bytes = cam_with_additions(|bits| {
        push(bits, 7, 0);
        push(bits, 1, 1);
        push(bits, 8, 100);
    });
    let error = Uper.decode(&bytes).unwrap_err();
    assert!(
        matches!(
            error.kind(),
            DecodeErrorKind::LengthBeyondInput {
                length: 100,
                available: 0,
                ..
            }
        ),
        "{error}"
    );
    let bytes = cam_with_additions(|bits| {
        push(bits, 7, 0);
        push(bits, 1, 1);
        push(bits, 8, 0b1100_0100); // four blocks of 16 K
    });
    let error = Uper.decode(&bytes).unwrap_err();
    assert!(
        matches!(
            error.kind(),
            DecodeErrorKind::LengthTooLarge { length: 65_536, .. }
        ),
        "{error}"
    );
    let bytes = cam_with_additions(|bits| push(bits, 7, 0b100_0000)); // more than 64 additions
    let error = Uper.decode(&bytes).unwrap_err();
    assert!(
        matches!(error.kind(), DecodeErrorKind::LengthTooLarge { .. }),
        "{error}"
    );
}

#[test]
fn every_codec_refuses_other_versions_unknown_ids_and_the_wrong_kind() {
    let v = vector("mcm.json", "typical_request");
    for codec in [&Uper as &dyn Codec, &Bincode] {
        let mut bytes = bytes_of(&v, codec.id());
        bytes[0] = 2;
        assert_eq!(
            *codec.decode(&bytes).unwrap_err().kind(),
            DecodeErrorKind::UnsupportedVersion { found: 2 }
        );
        bytes[0] = 1;
        bytes[1] = 9;
        assert_eq!(
            *codec.decode(&bytes).unwrap_err().kind(),
            DecodeErrorKind::UnknownMessageId { found: 9 }
        );
        bytes[1] = 0;
        assert_eq!(
            *codec.decode(&bytes).unwrap_err().kind(),
            DecodeErrorKind::UnknownMessageId { found: 0 }
        );
    }
    for codec in codecs() {
        let bytes = bytes_of(&v, codec.id());
        let error = codec
            .decode_expecting(&bytes, MessageKind::AckMcm)
            .unwrap_err();
        assert_eq!(
            *error.kind(),
            DecodeErrorKind::MessageIdMismatch {
                expected: MessageKind::AckMcm,
                found: MessageKind::Mcm
            },
            "{}",
            codec.id()
        );
    }
    // An MCM body under a CAM id is not taken for a CAM.
    let mut bytes = v.uper.clone();
    bytes[1] = 1;
    assert!(!matches!(Uper.decode(&bytes), Ok(Message::Mcm(_))));
}

#[test]
fn bincode_refuses_a_huge_length_prefix_before_allocating() {
    let v = vector("cpm.json", "minimal_no_objects");
    let mut bytes = v.bincode.clone();
    assert_eq!(bytes.pop(), Some(0), "the object count is the last byte");
    bytes.push(0xfd); // varint: a u64 follows
    bytes.extend_from_slice(&u64::MAX.to_le_bytes());
    let error = Bincode.decode(&bytes).unwrap_err();
    let refused_by_count = match &error.kind() {
        DecodeErrorKind::Invalid { reason, .. } => reason.contains("at most 128"),
        _ => false,
    };
    assert!(refused_by_count, "{error}");
    // 129 objects claimed, none there.
    let mut bytes = v.bincode.clone();
    *bytes.last_mut().unwrap() = 129;
    assert!(Bincode.decode(&bytes).is_err());
}

#[test]
fn bincode_refuses_unknown_variants_out_of_range_values_and_bad_booleans() {
    // DENM: version, id, station id 0, then the message type's variant index.
    let v = vector("denm.json", "minimal");
    let mut bytes = v.bincode.clone();
    assert_eq!(bytes[3], 0);
    bytes[3] = 7;
    let error = Bincode.decode(&bytes).unwrap_err();
    assert_eq!(
        *error.kind(),
        DecodeErrorKind::Invalid {
            field: "denm[1]".into(),
            reason: "invalid value: integer `7`, expected variant index 0 <= i < 3".into(),
        }
    );

    // CAM: version, id, station id, generation time, station type, then x (zigzag varint).
    let v = vector("cam.json", "minimal");
    let mut bytes = v.bincode[..5].to_vec();
    bytes.push(0xfc); // varint: a u32 follows
    bytes.extend_from_slice(&20_000_002u32.to_le_bytes()); // zigzag of 10 000 001
    bytes.extend_from_slice(&v.bincode[6..]);
    let error = Bincode.decode(&bytes).unwrap_err();
    match &error.kind() {
        DecodeErrorKind::Invalid { field, reason } => {
            assert!(field.starts_with("cam[3]"), "{error}");
            assert!(reason.contains("Coordinate 10000001 is outside"), "{error}");
        }
        other => panic!("{other}"),
    }

    // ACK_MCM: the response is a bool; 2 is not one.
    let v = vector("ack_mcm.json", "minimal");
    let response_at = v.bincode.len() - 3; // then request id 0 and reason None, a byte each
    let mut bytes = v.bincode.clone();
    bytes[response_at] = 2;
    let error = Bincode.decode(&bytes).unwrap_err();
    assert!(
        matches!(error.kind(), DecodeErrorKind::Invalid { .. }),
        "{error}"
    );
}

/// The typical CPM's JSON with one change made to it.
fn cpm_json_with(change: impl FnOnce(&mut serde_json::Value)) -> Vec<u8> {
    let v = vector("cpm.json", "typical_pallet_and_pedestrian");
    let mut json: serde_json::Value = serde_json::from_slice(&v.json).expect("vector JSON");
    change(&mut json);
    serde_json::to_vec(&json).expect("JSON")
}

#[test]
fn json_errors_name_the_field() {
    use serde_json::json;
    let cases: Vec<(Vec<u8>, &str, &str)> = vec![
        (
            cpm_json_with(|m| m["current_position"]["x"] = json!(20000)),
            "cpm.current_position.x",
            "outside",
        ),
        (
            cpm_json_with(|m| m["current_position"]["y"] = json!("north")),
            "cpm.current_position.y",
            "expected f64",
        ),
        (
            cpm_json_with(|m| m["sensor_information"]["sensor_type"] = json!("sonar")),
            "cpm.sensor_information.sensor_type",
            "unknown SensorType name",
        ),
        (
            cpm_json_with(|m| m["perceived_objects"][1]["track_id"] = json!(70000)),
            "cpm.perceived_objects[1].track_id",
            "70000",
        ),
        (
            cpm_json_with(|m| {
                m["perceived_objects"][1]
                    .as_object_mut()
                    .unwrap()
                    .remove("track_id");
            }),
            "cpm.perceived_objects[1]",
            "missing field `track_id`",
        ),
        (
            cpm_json_with(|m| m["colour"] = json!("red")),
            "cpm.colour",
            "unknown field `colour`",
        ),
        (
            cpm_json_with(|m| m["station_type"] = json!(256)),
            "cpm.station_type",
            "outside 0..=255",
        ),
        (
            cpm_json_with(|m| m["type"] = json!("hello")),
            "type",
            "unknown message type",
        ),
        (
            cpm_json_with(|m| {
                m.as_object_mut().unwrap().remove("type");
            }),
            "type",
            "missing",
        ),
        (b"[1,2]".to_vec(), "message", "object"),
    ];
    for (input, field, reason) in cases {
        let error = Json.decode(&input).unwrap_err();
        match &error.kind() {
            DecodeErrorKind::Invalid {
                field: f,
                reason: r,
            } => {
                assert_eq!(f, field, "{error}");
                assert!(r.contains(reason), "{error}");
            }
            other => panic!("{}: {other}", String::from_utf8_lossy(&input)),
        }
    }
    let denm = String::from_utf8(vector("denm.json", "typical_trigger").json).unwrap();
    let error = Json
        .decode(denm.replace("\"trigger\"", "\"explode\"").as_bytes())
        .unwrap_err();
    assert!(
        matches!(&error.kind(), DecodeErrorKind::Invalid { field, reason } if field == "denm.message_type" && reason.contains("explode")),
        "{error}"
    );
    let error = Json.decode(br#"{"type":"cam","#).unwrap_err();
    assert!(
        matches!(error.kind(), DecodeErrorKind::Syntax { line: 1, .. }),
        "{error}"
    );
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(3000))]

    #[test]
    fn random_bytes_never_panic_and_what_decodes_is_whole(bytes in proptest::collection::vec(any::<u8>(), 0..300)) {
        for codec in codecs() {
            if let Ok(message) = codec.decode(&bytes) {
                prop_assert_eq!(codec.decode(&codec.encode(&message)), Ok(message));
            }
        }
    }

    #[test]
    fn corrupted_vectors_never_panic_and_what_decodes_is_whole(
        index in any::<prop::sample::Index>(),
        flips in proptest::collection::vec((any::<prop::sample::Index>(), 0u8..8), 1..4),
    ) {
        let v = index.get(common::vectors());
        for codec in codecs() {
            let mut bytes = bytes_of(v, codec.id());
            for (at, bit) in &flips {
                let i = at.index(bytes.len());
                bytes[i] ^= 1 << bit;
            }
            if let Ok(message) = codec.decode(&bytes) {
                prop_assert_eq!(codec.decode(&codec.encode(&message)), Ok(message));
            }
        }
    }
}

/// Where the body of a CDR message starts, after its encapsulation header.
const CDR_BODY: usize = 4;

#[test]
fn cdr_takes_up_to_three_zero_bytes_of_padding_and_refuses_more() {
    for v in common::vectors() {
        let mut bytes = v.cdr.clone();
        for _ in 0..3 {
            bytes.push(0);
            assert_eq!(Cdr.decode(&bytes), Ok(v.message.clone()), "{}", v.name);
        }
        bytes.push(0);
        assert_eq!(
            *Cdr.decode(&bytes).unwrap_err().kind(),
            DecodeErrorKind::TrailingBytes { extra: 4 },
            "{}",
            v.name
        );
        bytes.truncate(v.cdr.len());
        bytes.push(1);
        assert_eq!(
            *Cdr.decode(&bytes).unwrap_err().kind(),
            DecodeErrorKind::TrailingBytes { extra: 1 }
        );
    }
}

#[test]
fn cdr_refuses_other_encapsulations_versions_and_message_ids() {
    let v = vector("mcm.json", "typical_request");
    let refused = |edit: fn(&mut Vec<u8>)| {
        let mut bytes = v.cdr.clone();
        edit(&mut bytes);
        Cdr.decode(&bytes).unwrap_err().kind().clone()
    };
    // Big-endian CDR, and XCDR2's little-endian plain encapsulation.
    for header in [[0, 0], [0, 7]] {
        let mut bytes = v.cdr.clone();
        bytes[..2].copy_from_slice(&header);
        assert!(matches!(
            Cdr.decode(&bytes).unwrap_err().kind(),
            DecodeErrorKind::Invalid { field, .. } if field == "encapsulation"
        ));
    }
    assert_eq!(
        refused(|b| b[CDR_BODY] = 2),
        DecodeErrorKind::UnsupportedVersion { found: 2 }
    );
    assert_eq!(
        refused(|b| b[CDR_BODY + 1] = 9),
        DecodeErrorKind::UnknownMessageId { found: 9 }
    );
}

#[test]
fn cdr_refuses_a_huge_count_before_allocating() {
    let v = vector("cpm.json", "minimal_no_objects");
    let mut bytes = v.cdr.clone();
    // The last field is the count of perceived_objects, zero here.
    let at = bytes.len() - 4;
    assert_eq!(bytes[at..], [0, 0, 0, 0]);
    bytes[at..].copy_from_slice(&u32::MAX.to_le_bytes());
    assert_eq!(
        *Cdr.decode(&bytes).unwrap_err().kind(),
        DecodeErrorKind::LengthTooLarge {
            field: "cpm.perceived_objects.length".to_owned(),
            length: u64::from(u32::MAX),
            max: 128,
            at_bit: at * 8,
        }
    );
}

fn cdr_error_field(file: &str, name: &str, at: usize, value: &[u8]) -> (String, DecodeErrorKind) {
    let mut bytes = vector(file, name).cdr;
    bytes[at..at + value.len()].copy_from_slice(value);
    let kind = Cdr
        .decode(&bytes)
        .expect_err("the edited vector is refused")
        .kind()
        .clone();
    let field = match &kind {
        DecodeErrorKind::Invalid { field, .. }
        | DecodeErrorKind::UnknownEnumValue { field, .. }
        | DecodeErrorKind::Inconsistent { field, .. } => field.clone(),
        other => panic!("{file} {name}: {other:?}"),
    };
    (field, kind)
}

#[test]
fn cdr_refuses_values_the_model_cannot_hold_naming_the_field() {
    // CAM: header (8 bytes of body), generation_time, station_type, a pad byte, the count of
    // current_position, then x.
    let x_at = CDR_BODY + 16;
    for bad in [f64::NAN, f64::INFINITY, 10_000.001] {
        let (field, _) = cdr_error_field("cam.json", "typical", x_at, &bad.to_le_bytes());
        assert_eq!(field, "cam.current_position.x", "{bad}");
    }
    // ACK_MCM without z: ..., position (16 bytes), the destinater's type and id, the
    // maneuver (4 bytes), then ack_mcm_response.
    let (field, kind) = cdr_error_field("ack_mcm.json", "typical_refusal", CDR_BODY + 44, &[2]);
    assert_eq!(field, "ack_mcm.ack_mcm_response", "{kind:?}");
    // DENM: message_type follows the header; a TERMINATE needs a termination.
    let (field, _) = cdr_error_field("denm.json", "typical_trigger", CDR_BODY + 8, &[4]);
    assert_eq!(field, "denm.message_type");
    let (field, kind) = cdr_error_field("denm.json", "typical_trigger", CDR_BODY + 8, &[3]);
    assert_eq!(field, "denm.management_container.termination");
    assert!(matches!(kind, DecodeErrorKind::Inconsistent { .. }));
}

#[test]
fn cdr_rounds_quantities_off_the_wire_steps_as_the_model_does() {
    let v = vector("cam.json", "typical");
    let mut bytes = v.cdr.clone();
    let x_at = CDR_BODY + 16;
    bytes[x_at..x_at + 8].copy_from_slice(&12.345_4_f64.to_le_bytes());
    let Ok(Message::Cam(cam)) = Cdr.decode(&bytes) else {
        panic!("refused");
    };
    assert_eq!(cam.current_position.x.raw(), 12_345);
}

#[test]
fn uper_and_cdr_name_the_object_an_error_is_in() {
    let v = vector("cpm.json", "typical_pallet_and_pedestrian");
    let Message::Cpm(cpm) = &v.message else {
        panic!("a CPM vector");
    };
    let last = cpm.perceived_objects.len() - 1;
    assert!(last > 0, "a vector with several objects");
    for (codec, bytes) in [(&Uper as &dyn Codec, &v.uper), (&Cdr, &v.cdr)] {
        // The last 4 bytes hold the end of the last object (no padding follows it).
        let error = codec
            .decode(&bytes[..bytes.len() - 4])
            .expect_err("truncated");
        let DecodeErrorKind::Truncated { field, .. } = error.kind() else {
            panic!("{:?}: {error}", codec.id());
        };
        let object = format!("cpm.perceived_objects[{last}].");
        assert!(field.starts_with(&object), "{:?}: {field}", codec.id());
    }
}
