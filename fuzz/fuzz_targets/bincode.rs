//! The Bincode decoder on any bytes (see `coop_fuzz::decode_round_trip`).

#![no_main]

use libfuzzer_sys::fuzz_target;

fuzz_target!(|bytes: &[u8]| coop_fuzz::decode_round_trip(&coop_codecs::Bincode, bytes));
