//! The "typical" golden vector of each message type, the messages benchmarks measure.

use coop_codecs::{Codec, Json};
use coop_core::message::Message;

const VECTORS: [(&str, &str); 5] = [
    ("cam", include_str!("../../tests/vectors/cam.json")),
    ("denm", include_str!("../../tests/vectors/denm.json")),
    ("cpm", include_str!("../../tests/vectors/cpm.json")),
    ("mcm", include_str!("../../tests/vectors/mcm.json")),
    ("ack_mcm", include_str!("../../tests/vectors/ack_mcm.json")),
];

/// The first vector whose name starts with "typical" in each file, by type name.
pub(crate) fn typical_messages() -> Vec<(&'static str, Message)> {
    VECTORS
        .iter()
        .map(|(kind, text)| {
            let vectors: Vec<serde_json::Value> = serde_json::from_str(text).expect("vector file");
            let vector = vectors
                .iter()
                .find(|v| v["name"].as_str().is_some_and(|n| n.starts_with("typical")))
                .expect("a typical vector");
            let json = serde_json::to_vec(&vector["message"]).expect("JSON");
            (*kind, Json.decode(&json).expect("a valid vector"))
        })
        .collect()
}
