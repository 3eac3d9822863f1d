//! The `pubsub` section: typed coop traffic against raw Zenoh on the same two sessions
//! (peers over TCP loopback, multicast off), printing each figure next to its reference
//! and the ratio:
//! - CAM throughput to one subscriber, `Station::publish` → `Station::on::<Cam>` callback
//!   (decoded, checked) against `Publisher::put` → callback subscriber of bytes of the
//!   same size, both with `CongestionControl::Block` so that nothing is dropped and every
//!   message counts, the two in short chunks by turns; each half of that path alone, raw
//!   Zenoh on the other side, which shows where coop's cost lies; a queued subscription
//!   (`Station::subscribe` read by a tokio task); and the CPU time per message of each
//!   kind of thread, coop against raw Zenoh (both sessions run in this process)
//!   ([`throughput`]);
//! - what coop adds on the receiving and on the sending thread, each part timed alone
//!   ([`breakdown`]), and a station publishing and receiving at once ([`both_ways`]);
//! - CAM throughput to a site-wide subscriber ([`site_wide`]);
//! - MCM → ACK_MCM round trips, back to back and at 10 Hz ([`round_trip`]).

mod aims;
mod both_ways;
mod breakdown;
mod chunks;
mod round_trip;
mod site_wide;
mod throughput;

use std::fmt::Write as _;

use crate::fixtures::{Error, session_pair};
use crate::peers::{on_runtime, station};
use crate::sizes::Sizes;

/// CAM throughput and MCM → ACK_MCM round trips, coop against raw Zenoh on the same two
/// sessions.
pub(crate) fn run(sizes: Sizes) -> Result<String, Error> {
    on_runtime(pubsub(sizes))
}

async fn pubsub(sizes: Sizes) -> Result<String, Error> {
    let Sizes {
        messages: n,
        rounds,
        ..
    } = sizes;
    let mut out = String::new();
    let _ = writeln!(
        out,
        "Typed coop traffic against raw Zenoh on the same two sessions: peers over TCP loopback,\n\
         multicast off, both sides CongestionControl::Block for throughput (every message counts)."
    );
    let (a, b) = session_pair().await?;
    let receiver = station(&b, 2, n as usize, true).await?;
    // The throughput measurements go in rounds, each of them once a round, so that a slow
    // stretch of the machine falls on all of them alike.
    let mut one = throughput::OneSubscriber::default();
    let mut site = site_wide::SiteWide::default();
    for round in 0..rounds {
        one.round((&a, &b), &receiver, n, round).await?;
        site.round((&a, &b), &receiver, n, round).await?;
    }
    let _ = write!(out, "{}", one.table(n, rounds));
    let _ = write!(
        out,
        "{}",
        breakdown::run(receiver.site(), one.raw_rate()).await?
    );
    let _ = write!(out, "{}", both_ways::measure().await?);
    let _ = write!(out, "{}", site.table(n, one.raw_rate()));
    let round_trips = round_trip::RoundTrips::new(&a, &b).await?;
    let _ = write!(
        out,
        "{}",
        round_trips.back_to_back(sizes.round_trips).await?
    );
    let _ = write!(out, "{}", round_trips.at_10_hz(sizes.paced).await?);
    Ok(out)
}
