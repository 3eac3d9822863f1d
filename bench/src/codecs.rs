//! The codecs: coop's UPER against rasn's on the same ASN.1 types, per message type, then
//! bincode and JSON, and the encoded sizes next to an ETSI CAM's.

use std::fmt::Write as _;
use std::hint::black_box;
use std::time::Duration;

use coop::codec::Bincode;

use coop::codec::Codec;

use coop::codec::Json;

use coop::Message;
use coop::codec::Uper;

use crate::reference::from_coop;
use crate::timing::interleaved;
use crate::typical::typical_messages;

/// The aim: coop's UPER at most this fraction of rasn's time.
const TARGET: f64 = 0.2;

/// Why the codec section cannot report.
#[derive(Debug, thiserror::Error)]
pub(crate) enum CodecsError {
    #[error("{kind}: rasn gives {rasn} bytes where coop gives {coop}: not the same encoding")]
    Disagree {
        kind: &'static str,
        rasn: String,
        coop: String,
    },
    #[error("codecs/tests/vectors/etsi/cam.json: {0}")]
    EtsiVector(String),
}

fn hex(bytes: &[u8]) -> String {
    bytes.iter().fold(String::new(), |mut out, byte| {
        let _ = write!(out, "{byte:02x}");
        out
    })
}

/// Runs the section and returns its report, or why the comparison does not hold.
pub(crate) fn run(rounds: usize, round: Duration) -> Result<String, CodecsError> {
    let messages = typical_messages();
    let mut out = String::new();
    let _ = writeln!(
        out,
        "UPER against rasn {} on the same ASN.1 types (codecs/asn1/coop.asn), the typical golden \
         vector of each type;\nns per message, median of {rounds} interleaved rounds; rasn's \
         bytes are checked equal to coop's first.",
        env!("COOP_BENCH_RASN")
    );
    let _ = writeln!(
        out,
        "{:<8} {:>5} | {:>9} {:>9} {:>7} | {:>9} {:>9} {:>7} | {:>9} {:>9} {:>7}",
        "message",
        "bytes",
        "coop enc",
        "rasn enc",
        "ratio",
        "coop dec",
        "rasn dec",
        "ratio",
        "coop rt",
        "rasn rt",
        "ratio"
    );
    let mut met = [0usize; 3];
    for (kind, message) in &messages {
        let reference = from_coop(message);
        let bytes = Uper.encode(message);
        let rasn_bytes = reference.encode();
        if rasn_bytes != bytes {
            return Err(CodecsError::Disagree {
                kind,
                rasn: hex(&rasn_bytes),
                coop: hex(&bytes),
            });
        }
        let mut coop_encode = encoding(Uper, message);
        let mut rasn_encode = || {
            black_box(black_box(&reference).encode());
        };
        let mut coop_decode = decoding(Uper, &bytes);
        let mut rasn_decode = || {
            let _ = black_box(reference.decode_like(black_box(&bytes)));
        };
        let mut coop_round_trip = || {
            let _ = black_box(Uper.decode(&Uper.encode(black_box(message))));
        };
        let mut rasn_round_trip = || {
            let _ = black_box(reference.decode_like(&black_box(&reference).encode()));
        };
        let times = interleaved(
            &mut [
                &mut coop_encode,
                &mut rasn_encode,
                &mut coop_decode,
                &mut rasn_decode,
                &mut coop_round_trip,
                &mut rasn_round_trip,
            ],
            rounds,
            round,
        );
        let mut line = format!("{kind:<8} {:>5}", bytes.len());
        for (pair, met) in times.chunks(2).zip(&mut met) {
            let ratio = pair[0] / pair[1];
            if ratio <= TARGET {
                *met += 1;
            }
            let _ = write!(line, " | {:>9.1} {:>9.1} {:>6.2}×", pair[0], pair[1], ratio);
        }
        let _ = writeln!(out, "{line}");
    }
    let _ = writeln!(
        out,
        "aim ≤ {TARGET:.1}× rasn's time: encode met for {} of {n}, decode for {} of {n}, round trip for {} of {n}",
        met[0],
        met[1],
        met[2],
        n = messages.len()
    );
    out.push('\n');
    other_codecs(&messages, rounds, round, &mut out);
    let etsi = etsi_cam_bytes()?;
    let _ = writeln!(
        out,
        "an ETSI CAM with the information of the cam above (header, basic and basic vehicle \
         high-frequency containers; TS 103 900 over the CDD of TS 102 894-2, encoded by asn1tools, \
         codecs/tests/vectors/etsi/cam.json): {etsi} bytes"
    );
    Ok(out)
}

/// The size of the ETSI CAM that `tests/interop/etsi_cam.py` encodes with asn1tools and
/// checks against its vector file.
fn etsi_cam_bytes() -> Result<usize, CodecsError> {
    let vector: serde_json::Value =
        serde_json::from_str(include_str!("../../codecs/tests/vectors/etsi/cam.json"))
            .map_err(|error| CodecsError::EtsiVector(error.to_string()))?;
    let hex = vector["uper"]
        .as_str()
        .filter(|hex| hex.len() % 2 == 0 && hex.bytes().all(|b| b.is_ascii_hexdigit()))
        .ok_or_else(|| CodecsError::EtsiVector("no hex \"uper\" field".to_owned()))?;
    Ok(hex.len() / 2)
}

/// Encoding `message` with `codec` into a buffer kept between calls.
fn encoding<C: Codec + 'static>(codec: C, message: &Message) -> impl FnMut() + '_ {
    let mut buffer = Vec::with_capacity(4096);
    move || {
        buffer.clear();
        codec.encode_into(black_box(message), &mut buffer);
        black_box(buffer.len());
    }
}

/// Decoding `bytes` with `codec`.
fn decoding<C: Codec + 'static>(codec: C, bytes: &[u8]) -> impl FnMut() + '_ {
    move || {
        let _ = black_box(codec.decode(black_box(bytes)));
    }
}

/// bincode and JSON for comparison, and the sizes of all three.
fn other_codecs(
    messages: &[(&'static str, Message)],
    rounds: usize,
    round: Duration,
    out: &mut String,
) {
    let _ = writeln!(
        out,
        "The other codecs, same messages (ns per message, median of {rounds} rounds), and the size of each encoding:"
    );
    let _ = writeln!(
        out,
        "{:<8} | {:>9} {:>9} | {:>9} {:>9} | {:>5} {:>8} {:>5}",
        "message", "bincode e", "bincode d", "json enc", "json dec", "uper", "bincode", "json"
    );
    for (kind, message) in messages {
        let sizes: Vec<usize> = [&Uper as &dyn Codec, &Bincode, &Json]
            .iter()
            .map(|codec| codec.encode(message).len())
            .collect();
        let (bincode_bytes, json_bytes) = (Bincode.encode(message), Json.encode(message));
        let mut bincode_encode = encoding(Bincode, message);
        let mut bincode_decode = decoding(Bincode, &bincode_bytes);
        let mut json_encode = encoding(Json, message);
        let mut json_decode = decoding(Json, &json_bytes);
        let times = interleaved(
            &mut [
                &mut bincode_encode,
                &mut bincode_decode,
                &mut json_encode,
                &mut json_decode,
            ],
            rounds,
            round,
        );
        let _ = writeln!(
            out,
            "{kind:<8} | {:>9.1} {:>9.1} | {:>9.1} {:>9.1} | {:>5} {:>8} {:>5}",
            times[0], times[1], times[2], times[3], sizes[0], sizes[1], sizes[2]
        );
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_report_has_a_line_per_message_type_and_the_aim() {
        let report = run(1, Duration::from_millis(1)).expect("rasn and coop give the same bytes");
        for kind in ["cam", "denm", "cpm", "mcm", "ack_mcm"] {
            let lines = report
                .lines()
                .filter(|line| line.starts_with(&format!("{kind} ")))
                .count();
            // One in the UPER table, one in the other codecs'.
            assert_eq!(lines, 2, "{kind}: {report}");
        }
        assert!(report.contains("encode met for"), "{report}");
        assert!(report.contains("an ETSI CAM"), "{report}");
    }
}
