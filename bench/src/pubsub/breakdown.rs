//! What coop adds per message on each side, each part timed alone (crate::timing), next to
//! the time a message has where one thread limits the rate.

use std::fmt::Write as _;
use std::hint::black_box;
use std::sync::Arc;
use std::time::Duration;

use coop::Station;
use coop::codec::{Codec, CodecId, Uper};
use coop::ids::StationId;

use super::aims::THROUGHPUT_AIM;
use crate::fixtures::{Error, InTurn, cam};
use crate::timing::interleaved;

/// How many stations' keys the receive breakdown's "keys in turn" cycles through.
const KEYS_IN_TURN: u32 = 200;

/// Rounds of each part, and the length of each round.
const ROUNDS: usize = 9;
const ROUND: Duration = Duration::from_millis(20);

/// Raw Zenoh's time per message at `raw_rate` (messages a second) and what the aim leaves
/// coop of it, then what coop adds on the receiving thread (for a station on `site`) and
/// on the sending thread.
pub(super) async fn run(site: &coop::keys::Site, raw_rate: f64) -> Result<String, Error> {
    // Where one thread limits the rate, the aim leaves coop this much of its time per message.
    let per_message = 1e9 / raw_rate;
    let mut out = String::new();
    let _ = writeln!(
        out,
        "  per message: raw zenoh {per_message:.0} ns (1 / throughput); at {THROUGHPUT_AIM}×, a thread that \
         limits the rate has {:.0} ns for coop.\n  What coop adds on the receiving thread, timed alone:",
        per_message * (1.0 / THROUGHPUT_AIM - 1.0)
    );
    let _ = write!(out, "{}", receive(site)?);
    let _ = writeln!(out, "  What coop adds on the sending thread, timed alone:");
    let _ = write!(out, "{}", send().await?);
    Ok(out)
}

/// What coop does with a CAM sample before its callback, each part timed alone (ns): the
/// key parsed (and through a subscription's cache: the same key again, and many keys in
/// turn, which it does not hold), the encoding looked up, the bytes decoded, the whole of
/// it with the checks that the message belongs on its key, and the receive time read from
/// the clock (with the exact wall clock's time beside it).
fn receive(site: &coop::keys::Site) -> Result<String, Error> {
    use coop::receive::{decode_sample, parse_key};
    let message = cam(100, 0);
    let key = coop::keys::Topic::of(&message).key(site);
    let payload = Uper.encode(&message);
    let content_type = CodecId::Uper.content_type();
    // Each must succeed on this sample, or its time would be an error path's.
    decode_sample(&key, content_type, &payload)?;
    let mut key_parse = || {
        let _ = black_box(parse_key(black_box(&key)));
    };
    let cache = coop::receive::KeyCache::default();
    let mut key_cached = || {
        let _ = black_box(cache.topic(black_box(&key), |_| {}));
    };
    // A subscriber to the tiles round a robot hears the keys of many stations in turn.
    let many: Vec<String> = (0..KEYS_IN_TURN)
        .map(|n| coop::keys::Topic::of(&cam(100 + n, 0)).key(site))
        .collect();
    let mut next = 0;
    let mut keys_in_turn = || {
        next = (next + 1) % many.len();
        let _ = black_box(cache.topic(black_box(&many[next]), |_| {}));
    };
    let mut encoding = || {
        black_box(CodecId::from_content_type(black_box(content_type)));
    };
    let mut decode = || {
        let _ = black_box(Uper.decode_expecting(black_box(&payload), coop::MessageKind::Cam));
    };
    let mut whole = || {
        let _ = black_box(decode_sample(
            black_box(&key),
            black_box(content_type),
            black_box(&payload),
        ));
    };
    let mut clock = || {
        black_box(coop::transport::clock::arrival_time());
    };
    let mut system_clock = || {
        black_box(std::time::SystemTime::now());
    };
    let times = interleaved(
        &mut [
            &mut key_parse,
            &mut key_cached,
            &mut keys_in_turn,
            &mut encoding,
            &mut decode,
            &mut whole,
            &mut clock,
            &mut system_clock,
        ],
        ROUNDS,
        ROUND,
    );
    let in_turn = format!(
        "{KEYS_IN_TURN} stations' keys in turn through the same cache (a tile's subscriber)"
    );
    let names = [
        "key parsed",
        "the same key through the cache of a subscription with wildcards (one to a key parses it once)",
        &in_turn,
        "encoding looked up",
        "UPER decode",
        "all of coop::receive (key parsed, encoding, decode, the key checked against the message)",
        "receive time (coop::transport::clock::arrival_time)",
        "  the exact wall clock instead (SystemTime::now)",
    ];
    Ok(lines(&names, &times))
}

/// What coop adds on the sending thread, each part timed alone on the CAMs that a station
/// publishes in turn, next to the copy into a new `Vec` that raw Zenoh's loop makes.
async fn send() -> Result<String, Error> {
    let station = Station::builder("bench", StationId(100))
        .transport(Arc::new(coop::transport::testing::Loopback::discarding()))
        .announce(false)
        .build()
        .await?;
    let messages = InTurn::cams(StationId(100));
    let raw_payload = vec![0x5a_u8; Uper.encode(messages.nth(0_u64)).len()];
    let next = std::cell::Cell::new(0_u64);
    let in_turn = || {
        next.set(next.get() + 1);
        messages.nth(next.get())
    };
    let mut copy = || {
        black_box(black_box(&raw_payload).clone());
    };
    let mut topic = || {
        black_box(coop::keys::Topic::of(black_box(in_turn())));
    };
    // Station::publish encodes into a buffer its thread keeps, which the transport copies.
    let mut kept = Vec::with_capacity(64);
    let mut encode = || {
        kept.clear();
        Uper.encode_into(black_box(in_turn()), &mut kept);
        black_box(&kept);
    };
    let mut publish = || {
        let _ = black_box(station.publish(black_box(in_turn())));
    };
    // Each must succeed, or its time would be an error path's.
    station.publish(messages.nth(0_u64))?;
    let times = interleaved(
        &mut [&mut copy, &mut topic, &mut encode, &mut publish],
        ROUNDS,
        ROUND,
    );
    let names = [
        "the payload copied into a new Vec (raw zenoh's loop does; coop's does not)",
        "topic of the message",
        "UPER encode into a kept buffer",
        "all of Station::publish on a transport that drops the bytes",
    ];
    Ok(lines(&names, &times))
}

/// A line of each part: its time per call (ns) and its name.
fn lines(names: &[&str], times: &[f64]) -> String {
    let mut out = String::new();
    for (name, ns) in names.iter().zip(times) {
        let _ = writeln!(out, "    {ns:>6.1} ns  {name}");
    }
    out
}
