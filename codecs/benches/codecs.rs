//! Encode and decode time per message type and codec, on the "typical" golden vector of
//! each type, under criterion: `cargo bench -p coop-codecs --bench codecs`. The figures
//! BENCHMARKS.md keeps come from `coop-bench codecs`, which sets them next to rasn's in the
//! same run ("Codecs against rasn").

use std::hint::black_box;

#[path = "../tests/reference/rasn_messages.rs"]
mod rasn_messages;
#[path = "support/typical.rs"]
mod typical;

use coop_codecs::{Bincode, Codec, Json, Uper};
use criterion::{Criterion, criterion_group, criterion_main};
use typical::typical_messages;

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

/// The reference in the same run: rasn's UPER on the same ASN.1 types, for every message
/// type, and the round trip (encode then decode).
fn uper_against_rasn(c: &mut Criterion) {
    for (kind, message) in typical_messages() {
        let reference = rasn_messages::from_coop(&message);
        let bytes = Uper.encode(&message);
        assert_eq!(
            reference.encode(),
            bytes,
            "rasn and coop disagree on {kind}"
        );

        let mut group = c.benchmark_group(format!("{kind}/rasn-uper"));
        group.bench_function("encode", |b| b.iter(|| black_box(&reference).encode()));
        group.bench_function("decode", |b| {
            b.iter(|| reference.decode_like(black_box(&bytes)))
        });
        group.bench_function("round trip", |b| {
            b.iter(|| reference.decode_like(&black_box(&reference).encode()))
        });
        group.finish();

        let mut group = c.benchmark_group(format!("{kind}/uper"));
        group.bench_function("round trip", |b| {
            b.iter(|| Uper.decode(&Uper.encode(black_box(&message))))
        });
        group.finish();
    }
}

criterion_group!(benches, codecs, uper_against_rasn);
criterion_main!(benches);
