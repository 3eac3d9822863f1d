//! Encode and decode time per message type and codec, on the "typical" golden vector of
//! each type. `cargo bench -p coop-codecs --bench codecs`; figures in BENCHMARKS.md.

use std::hint::black_box;

#[path = "../tests/reference/rasn_cam.rs"]
mod rasn_cam;
#[path = "support/typical.rs"]
mod typical;

use coop_codecs::{Bincode, Codec, Json, Uper};
use coop_core::message::Message;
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

/// The reference in the same run: rasn's UPER on the same ASN.1 types, for the CAM, and
/// the round trip (encode then decode) that the target is about.
fn uper_against_rasn(c: &mut Criterion) {
    let messages = typical_messages();
    let Some((_, message @ Message::Cam(cam))) = messages.iter().find(|(kind, _)| *kind == "cam")
    else {
        panic!("no typical CAM vector");
    };
    let reference = rasn_cam::from_coop(cam);
    let bytes = Uper.encode(message);
    assert_eq!(
        rasn::uper::encode(&reference).expect("rasn encodes"),
        bytes,
        "rasn and coop disagree"
    );

    let mut group = c.benchmark_group("cam/rasn-uper");
    group.bench_function("encode", |b| {
        b.iter(|| rasn::uper::encode(black_box(&reference)))
    });
    group.bench_function("decode", |b| {
        b.iter(|| rasn::uper::decode::<rasn_cam::Cam>(black_box(&bytes)))
    });
    group.bench_function("round trip", |b| {
        b.iter(|| {
            let encoded = rasn::uper::encode(black_box(&reference)).expect("rasn encodes");
            rasn::uper::decode::<rasn_cam::Cam>(&encoded)
        })
    });
    group.finish();

    let mut group = c.benchmark_group("cam/uper");
    group.bench_function("round trip", |b| {
        b.iter(|| Uper.decode(&Uper.encode(black_box(message))))
    });
    group.finish();
}

criterion_group!(benches, codecs, uper_against_rasn);
criterion_main!(benches);
