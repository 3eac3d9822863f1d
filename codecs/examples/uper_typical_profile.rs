//! Encodes, or decodes, the typical golden vector of each of the five message types 20 000
//! times: a steady load for an instruction-counting profiler, whose counts repeat from run
//! to run where times on a shared machine do not. `none` does only the set-up, which the
//! other two totals include:
//!
//! ```sh
//! cargo build --release -p coop-codecs --example uper_typical_profile
//! valgrind --tool=callgrind target/release/examples/uper_typical_profile none
//! valgrind --tool=callgrind target/release/examples/uper_typical_profile encode
//! valgrind --tool=callgrind target/release/examples/uper_typical_profile decode
//! ```
//!
//! (total − `none`'s total) / 100 000 is the instructions per message, over the five types.

#[path = "../benches/support/typical.rs"]
mod typical;

use coop_codecs::{Codec, Uper};

const ROUNDS: usize = 20_000;

fn main() -> std::process::ExitCode {
    let mode = std::env::args().nth(1).unwrap_or_default();
    if !["none", "encode", "decode"].contains(&mode.as_str()) {
        eprintln!("usage: uper_typical_profile none|encode|decode");
        return std::process::ExitCode::from(2);
    }
    let mut out = Vec::with_capacity(64);
    let mut done = 0_usize;
    for (_, message) in typical::typical_messages() {
        let bytes = Uper.encode(&message);
        for _ in 0..ROUNDS {
            match mode.as_str() {
                "encode" => {
                    out.clear();
                    Uper.encode_into(std::hint::black_box(&message), &mut out);
                    std::hint::black_box(&out);
                }
                "decode" => {
                    if Uper.decode(std::hint::black_box(&bytes)).is_err() {
                        eprintln!("a typical vector did not decode");
                        return std::process::ExitCode::FAILURE;
                    }
                }
                _ => break,
            }
            done += 1;
        }
    }
    println!("{mode}: {done} messages");
    std::process::ExitCode::SUCCESS
}
