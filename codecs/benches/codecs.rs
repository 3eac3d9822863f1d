//! Encode and decode time per message type and codec, on the "typical" golden vector of
//! each type. `cargo bench -p coop-codecs --bench codecs`; figures in BENCHMARKS.md.

use std::hint::black_box;

use coop_codecs::{Bincode, Codec, Json, Uper};
use coop_core::message::Message;
use criterion::{Criterion, criterion_group, criterion_main};

const VECTORS: [(&str, &str); 5] = [
    ("cam", include_str!("../tests/vectors/cam.json")),
    ("denm", include_str!("../tests/vectors/denm.json")),
    ("cpm", include_str!("../tests/vectors/cpm.json")),
    ("mcm", include_str!("../tests/vectors/mcm.json")),
    ("ack_mcm", include_str!("../tests/vectors/ack_mcm.json")),
];

/// The first vector whose name starts with "typical" in each file.
fn typical_messages() -> Vec<(&'static str, Message)> {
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

fn codecs(c: &mut Criterion) {
    let codecs: [&dyn Codec; 3] = [&Uper, &Bincode, &Json];
    for (kind, message) in typical_messages() {
        for codec in codecs {
            let mut group = c.benchmark_group(format!("{kind}/{}", codec.id()));
            let mut buffer = Vec::with_capacity(4096);
            group.bench_function("encode", |b| {
                b.iter(|| {
                    buffer.clear();
                    codec.encode_into(black_box(&message), &mut buffer);
                    black_box(buffer.len())
                })
            });
            let bytes = codec.encode(&message);
            group.bench_function("decode", |b| b.iter(|| codec.decode(black_box(&bytes))));
            group.finish();
        }
    }
}

criterion_group!(benches, codecs);
criterion_main!(benches);
