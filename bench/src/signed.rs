//! The `signed` section: CAM throughput signed against unsigned, the same typed path on
//! the same two sessions, alternating in rounds: every CAM signed by its sender and
//! verified by the receiver before it is decoded.

use std::fmt::Write as _;

use coop::Scope;
use coop::codes::StationType;
use coop::ids::StationId;
use coop::security::{Freshness, Member, Roster, Security, SigningKey};

use crate::fixtures::{Error, session_pair};
use crate::peers::{on_runtime, secure_station, station};
use crate::runs::typed_throughput;
use crate::sizes::Sizes;
use crate::timing::median;

/// Signed against unsigned CAM throughput.
pub(crate) fn run(sizes: Sizes) -> Result<String, Error> {
    on_runtime(signed(sizes))
}

async fn signed(sizes: Sizes) -> Result<String, Error> {
    let rounds = sizes.rounds;
    // A burst the receiver verifies within a CAM's freshness window (1 s): a verification
    // costs far more than a decode, and the last CAMs of a longer burst would be too old
    // by the time they are verified, and refused.
    let n_signed = sizes.messages / 100;
    let (a, b) = session_pair().await?;
    let receiver = station(&b, 2, n_signed as usize, true).await?;
    let signers = 300..300 + rounds as u32 * 2;
    let secure_receiver = secure_station(
        &b,
        3,
        n_signed as usize,
        true,
        Some(bench_security(3, false, signers.clone())),
    )
    .await?;
    let (mut unsigned, mut signed) = (Vec::new(), Vec::new());
    for round in 0..rounds as u32 {
        let id = signers.start + 2 * round;
        let exact = |id| Scope::Station(StationId(id));
        let plain = station(&a, id, 1, true).await?;
        unsigned.push(
            typed_throughput(&plain, &receiver, n_signed, false, exact(id))
                .await?
                .rate,
        );
        let security = bench_security(id + 1, true, signers.clone());
        let signer = secure_station(&a, id + 1, 1, true, Some(security)).await?;
        let rate = typed_throughput(&signer, &secure_receiver, n_signed, false, exact(id + 1));
        signed.push(rate.await?.rate);
    }
    if secure_receiver.stats().rejected() > 0 {
        return Err(format!("refused: {:?}", secure_receiver.stats()).into());
    }
    let (unsigned, signed) = (median(unsigned), median(signed));
    let mut out = String::new();
    let _ = writeln!(
        out,
        "Signed against unsigned CAM throughput, {n_signed} messages, median of {rounds} rounds (msg/s):"
    );
    let _ = writeln!(
        out,
        "  coop publish → on::<Cam>                 {unsigned:>10.0}"
    );
    let _ = writeln!(
        out,
        "  the same, signed and verified (Ed25519)  {signed:>10.0}   ratio {:.3}×",
        signed / unsigned
    );
    Ok(out)
}

/// The signing key of station `id` in the signed runs.
fn signing_key(id: u32) -> SigningKey {
    let mut seed = [0x42; 32];
    seed[..4].copy_from_slice(&id.to_be_bytes());
    SigningKey::from_bytes(&seed)
}

/// Security for station `id` (a listener without a key when `signs` is false), on a
/// roster of the signed runs' senders, `ids`.
fn bench_security(id: u32, signs: bool, ids: std::ops::Range<u32>) -> Security {
    let members = ids
        .map(|id| {
            let member = Member {
                station_type: StationType::Iav,
                key: signing_key(id).verifying_key(),
            };
            (StationId(id), member)
        })
        .collect();
    Security {
        signing_key: signs.then(|| signing_key(id)),
        roster: Roster::new("bench", members).into(),
        freshness: Freshness::DEFAULT,
    }
}
