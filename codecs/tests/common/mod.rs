//! What the codec tests share: the golden vectors and proptest strategies for every message.

#![allow(dead_code, unreachable_pub)] // each test binary uses its own part

use coop_codecs::{Codec, Json};
use coop_core::message::Message;

/// One golden vector: a message in JSON and its encodings.
#[derive(Clone)]
pub struct Vector {
    pub file: &'static str,
    pub name: String,
    pub message: Message,
    pub json: Vec<u8>,
    pub uper: Vec<u8>,
    pub bincode: Vec<u8>,
    /// CDR of the ROS 2 types, as rosbags serialises them (tests/interop/ros2_cdr.py).
    pub cdr: Vec<u8>,
}

const FILES: [(&str, &str); 5] = [
    ("cam.json", include_str!("../vectors/cam.json")),
    ("denm.json", include_str!("../vectors/denm.json")),
    ("cpm.json", include_str!("../vectors/cpm.json")),
    ("mcm.json", include_str!("../vectors/mcm.json")),
    ("ack_mcm.json", include_str!("../vectors/ack_mcm.json")),
];

pub fn hex(text: &str) -> Vec<u8> {
    assert!(text.len().is_multiple_of(2), "odd hex {text}");
    (0..text.len())
        .step_by(2)
        .map(|i| u8::from_str_radix(&text[i..i + 2], 16).expect("hex"))
        .collect()
}

/// Every golden vector, parsed once per test binary.
pub fn vectors() -> &'static [Vector] {
    static VECTORS: std::sync::OnceLock<Vec<Vector>> = std::sync::OnceLock::new();
    VECTORS.get_or_init(parse_vectors)
}

fn parse_vectors() -> Vec<Vector> {
    let mut all = Vec::new();
    for (file, text) in FILES {
        let entries: Vec<serde_json::Value> = serde_json::from_str(text).expect("vector file");
        for entry in entries {
            let json = serde_json::to_vec(&entry["message"]).expect("json");
            let message = Json
                .decode(&json)
                .unwrap_or_else(|e| panic!("{file} {}: {e}", entry["name"]));
            all.push(Vector {
                file,
                name: entry["name"].as_str().expect("name").to_owned(),
                message,
                json,
                uper: hex(entry["uper"].as_str().expect("uper hex")),
                bincode: hex(entry["bincode"].as_str().expect("bincode hex")),
                cdr: hex(entry["cdr"].as_str().expect("cdr hex")),
            });
        }
    }
    all
}

mod strategies;
#[allow(unused_imports)] // each test binary uses its own part
pub use strategies::*;
