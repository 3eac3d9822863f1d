//! The golden vectors of `tests/vectors/`: UPER hex produced by asn1tools from the JSON
//! (see tests/interop), CDR hex by rosbags from the ROS 2 types of ros2/coop_msgs, bincode
//! hex pinned when the vector was made.

mod common;

use coop_codecs::{Bincode, Cdr, Codec, Json, Uper};

#[test]
fn there_are_at_least_three_vectors_per_message_type() {
    let vectors = common::vectors();
    for kind in coop_core::message::MessageKind::ALL {
        let count = vectors.iter().filter(|v| v.message.kind() == kind).count();
        assert!(count >= 3, "{kind}: {count} vectors");
    }
}

#[test]
fn uper_encodes_every_vector_to_the_asn1tools_bytes_and_decodes_them_back() {
    for v in common::vectors() {
        assert_eq!(Uper.encode(&v.message), v.uper, "{} {}", v.file, v.name);
        assert_eq!(
            Uper.decode(&v.uper),
            Ok(v.message.clone()),
            "{} {}",
            v.file,
            v.name
        );
        assert_eq!(Uper::peek_kind(&v.uper), Ok(v.message.kind()));
    }
}

#[test]
fn bincode_encodes_every_vector_to_its_pinned_bytes_and_decodes_them_back() {
    for v in common::vectors() {
        assert_eq!(
            Bincode.encode(&v.message),
            v.bincode,
            "{} {}",
            v.file,
            v.name
        );
        assert_eq!(
            Bincode.decode(&v.bincode),
            Ok(v.message.clone()),
            "{} {}",
            v.file,
            v.name
        );
    }
}

#[test]
fn cdr_encodes_every_vector_to_the_rosbags_bytes_and_decodes_them_back() {
    for v in common::vectors() {
        assert_eq!(Cdr.encode(&v.message), v.cdr, "{} {}", v.file, v.name);
        assert_eq!(
            Cdr.decode(&v.cdr),
            Ok(v.message.clone()),
            "{} {}",
            v.file,
            v.name
        );
    }
}

#[test]
fn json_of_every_vector_decodes_to_the_same_message_as_its_encodings() {
    for v in common::vectors() {
        let encoded = Json.encode(&v.message);
        assert_eq!(
            Json.decode(&encoded),
            Ok(v.message.clone()),
            "{} {}",
            v.file,
            v.name
        );
        // The vector's JSON and ours carry the same values, field by field.
        let ours: serde_json::Value = serde_json::from_slice(&encoded).unwrap();
        let theirs: serde_json::Value = serde_json::from_slice(&v.json).unwrap();
        assert_eq!(ours, theirs, "{} {}", v.file, v.name);
    }
}

#[test]
fn every_encoding_starts_with_protocol_version_and_message_id() {
    for v in common::vectors() {
        for bytes in [&v.uper, &v.bincode] {
            assert_eq!(
                bytes[..2],
                [1, v.message.kind().id()],
                "{} {}",
                v.file,
                v.name
            );
        }
    }
}
