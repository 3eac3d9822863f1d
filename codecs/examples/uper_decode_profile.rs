//! Decodes the typical CAM 100 000 times: a steady load for an instruction-counting
//! profiler, whose counts (unlike times on a shared machine) repeat from run to run:
//!
//! ```sh
//! cargo build --release -p coop-codecs --example uper_decode_profile
//! valgrind --tool=callgrind target/release/examples/uper_decode_profile
//! ```

use coop_codecs::{Codec, Uper};

/// The typical CAM of `tests/vectors/cam.json` without motion: station 7 at (12.345, -6.789).
const CAM: [u8; 16] = [
    0x01, 0x01, 0x00, 0x00, 0x00, 0x07, 0x01, 0x34, 0x80, 0x44, 0xc6, 0x35, 0xca, 0x61, 0xef, 0xec,
];

fn main() {
    let mut decoded = 0u32;
    for _ in 0..100_000 {
        if Uper.decode(std::hint::black_box(&CAM)).is_ok() {
            decoded += 1;
        }
    }
    println!("decoded {decoded} CAMs");
}
