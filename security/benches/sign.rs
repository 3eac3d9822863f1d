//! What signing costs per message: UPER encoding alone against encoding and signing, and
//! decoding alone against verifying and decoding, on the "typical" golden vector of each
//! type, in the same run. `cargo bench -p coop-security --bench sign`; figures in
//! BENCHMARKS.md, "Signed traffic".

use std::hint::black_box;
use std::time::{Duration, Instant};

use coop_codecs::{Codec, CodecId, Uper};
use coop_core::codes::StationType;
use coop_core::units::Timestamp;
use coop_security::{Freshness, Member, MessageSigner, Roster, SigningKey, Verifier};

#[path = "../../bench/src/machine.rs"]
mod machine;
#[path = "../../codecs/benches/support/typical.rs"]
mod typical;

use machine::machine;
use typical::typical_messages;

/// The time of one call of `work`: the best of 7 rounds of `calls` calls.
fn time_per_call(calls: u32, mut work: impl FnMut(u32)) -> Duration {
    (0..7)
        .map(|_| {
            let started = Instant::now();
            for call in 0..calls {
                work(call);
            }
            started.elapsed() / calls
        })
        .min()
        .unwrap_or_default()
}

fn main() {
    println!("machine: {}", machine());
    println!(
        "coop-security {}, Ed25519 (ed25519-dalek 3.0.0), UPER",
        env!("CARGO_PKG_VERSION")
    );
    println!();
    println!(
        "{:>8} {:>6} {:>7} {:>10} {:>13} {:>7} {:>10} {:>15} {:>7}",
        "message",
        "bytes",
        "signed",
        "encode µs",
        "enc+sign µs",
        "ratio",
        "decode µs",
        "verify+dec µs",
        "ratio"
    );
    for (kind, message) in typical_messages() {
        let station = message.station_id();
        let key = SigningKey::from_bytes(&[7; 32]);
        let member = Member {
            station_type: StationType::Iav,
            key: key.verifying_key(),
        };
        let roster = Roster::new("bench", [(station, member)].into_iter().collect());
        let now = Timestamp(1_800_000_000_000);
        let mut signer = MessageSigner::new(station, key, now);
        let encoded = Uper.encode(&message);
        let encode = time_per_call(20_000, |_| {
            black_box(Uper.encode(black_box(&message)));
        });
        let encode_and_sign = time_per_call(2_000, |_| {
            let bytes = Uper.encode(black_box(&message));
            black_box(signer.sign(now, CodecId::Uper, &bytes));
        });
        let decode = time_per_call(20_000, |_| {
            black_box(Uper.decode(black_box(&encoded)).ok());
        });
        // A fresh message each call, all signed beforehand: a verifier accepts each once.
        let sealed: Vec<Vec<u8>> = (0..2_000)
            .map(|_| signer.sign(now, CodecId::Uper, &encoded))
            .collect();
        let mut verifier = Verifier::new(roster.clone(), Freshness::DEFAULT, Timestamp(0));
        let mut passed = 0u32;
        let verify_and_decode = time_per_call(2_000, |call| {
            if call == 0 {
                verifier = Verifier::new(roster.clone(), Freshness::DEFAULT, Timestamp(0));
            }
            let bytes = &sealed[call as usize];
            if let Ok(verified) = verifier.verify(now, message.kind(), station, bytes) {
                passed += u32::from(Uper.decode(verified.payload).is_ok());
            }
        });
        assert_eq!(
            passed,
            7 * 2_000,
            "every sealed message passed once per round"
        );
        let micros = |d: Duration| d.as_secs_f64() * 1e6;
        println!(
            "{:>8} {:>6} {:>7} {:>10.2} {:>13.2} {:>6.1}× {:>10.2} {:>15.2} {:>6.1}×",
            kind,
            encoded.len(),
            sealed[0].len(),
            micros(encode),
            micros(encode_and_sign),
            encode_and_sign.as_secs_f64() / encode.as_secs_f64(),
            micros(decode),
            micros(verify_and_decode),
            verify_and_decode.as_secs_f64() / decode.as_secs_f64(),
        );
    }
}
