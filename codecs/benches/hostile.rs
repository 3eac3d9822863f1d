//! Time per decode of hostile input, against the decode of a valid message in the same
//! run: every file of the fuzz seed corpus (`fuzz/corpus/`: the golden vectors, each cut in
//! half and with a byte too many, a u64::MAX length prefix, bad tags, deep JSON, random
//! bytes; `fuzz/make_corpus.py`), plus a 64 KiB block of random bytes per codec.
//! `cargo bench -p coop-codecs --bench hostile`; figures in BENCHMARKS.md,
//! "Hostile input: time to refuse".
//!
//! What it shows: the time to refuse bad input is bounded by a small multiple of the time
//! to decode the largest valid message (the 128-object CPM), so that a flood of bad input
//! costs about what good traffic does. bincode refusals cost the most: a refused message
//! is decoded a second time to name the field at fault (`codecs/src/bincode.rs`).

use std::hint::black_box;
use std::path::Path;
use std::time::{Duration, Instant};

use coop_codecs::{Bincode, Codec, Json, Uper};

/// The mean time of one `decode` of `bytes`, over enough calls to last about 20 ms.
fn time_decode(codec: &dyn Codec, bytes: &[u8]) -> Duration {
    let mut calls = 1u32;
    loop {
        let start = Instant::now();
        for _ in 0..calls {
            let _ = black_box(codec.decode(black_box(bytes)));
        }
        let spent = start.elapsed();
        if spent >= Duration::from_millis(20) || calls >= 1 << 24 {
            return spent / calls;
        }
        calls *= 4;
    }
}

/// A reproducible block of random bytes (SplitMix64).
fn random_bytes(len: usize, mut seed: u64) -> Vec<u8> {
    (0..len)
        .map(|_| {
            seed = seed.wrapping_add(0x9E37_79B9_7F4A_7C15);
            let mut z = seed;
            z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
            z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
            (z ^ (z >> 31)) as u8
        })
        .collect()
}

fn main() {
    let corpus = Path::new(env!("CARGO_MANIFEST_DIR")).join("../fuzz/corpus");
    let codecs: [(&str, &dyn Codec); 3] = [("uper", &Uper), ("bincode", &Bincode), ("json", &Json)];
    println!(
        "{:<8} {:>6} {:>12} {:>14} {:>12} {:>10}  slowest input",
        "codec", "inputs", "refused", "largest valid", "slowest bad", "ratio"
    );
    for (name, codec) in codecs {
        let mut inputs: Vec<(String, Vec<u8>)> = std::fs::read_dir(corpus.join(name))
            .expect("the seed corpus")
            .map(|entry| {
                let path = entry.expect("a corpus entry").path();
                let file = path
                    .file_name()
                    .expect("a name")
                    .to_string_lossy()
                    .into_owned();
                (file, std::fs::read(&path).expect("a corpus file"))
            })
            .collect();
        inputs.push(("random-64KiB".to_owned(), random_bytes(64 << 10, 7)));
        inputs.sort();
        // The reference: the slowest valid input of the corpus (the golden vectors).
        let mut largest_valid = Duration::ZERO;
        let mut slowest_bad = (Duration::ZERO, String::new());
        let mut refused = 0;
        for (file, bytes) in &inputs {
            let spent = time_decode(codec, bytes);
            if codec.decode(bytes).is_ok() {
                largest_valid = largest_valid.max(spent);
            } else {
                refused += 1;
                if spent > slowest_bad.0 {
                    slowest_bad = (spent, file.clone());
                }
            }
        }
        println!(
            "{name:<8} {:>6} {refused:>12} {:>11.0} ns {:>9.0} ns {:>9.2}×  {}",
            inputs.len(),
            largest_valid.as_nanos(),
            slowest_bad.0.as_nanos(),
            slowest_bad.0.as_secs_f64() / largest_valid.as_secs_f64(),
            slowest_bad.1
        );
    }
}
