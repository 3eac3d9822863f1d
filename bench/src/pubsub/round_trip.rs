//! MCM → ACK_MCM round trips, back to back and at 10 Hz, against a raw ping/pong with the
//! same sizes and the same priority and express flag (on exact keys, on coop's wildcards,
//! and on those wildcards with the keys declared as coop's transport declares them), one
//! exchange of each in turn (crate::exchange), and the CPU time of all threads per
//! exchange. Zenoh's default congestion control (drop), as the raw ping/pong's.

use std::fmt::Write as _;
use std::time::Duration;

use coop::Station;

use super::aims::{ROUND_TRIP_AIM, verdict};
use crate::cpu::Usage;
use crate::exchange::{Exchange, Turns, blocks_by_turns, by_turns};
use crate::fixtures::{Error, mcm_and_ack_sizes};
use crate::peers::station;
use crate::quantiles::Quantiles;
use crate::runs::Subscribed;
use crate::timing::median;

/// How many blocks of exchanges back to back the round trips' CPU time is read over.
const CPU_BLOCKS: usize = 5;
/// The blocks together make one exchange of each way for this many timed back to back: the
/// CPU figures need fewer than the round trips' percentiles.
const CPU_SHARE: usize = 5;

/// The interval of the paced exchanges.
const TEN_HZ: Duration = Duration::from_millis(100);

/// A robot on session `a` and a beacon on `b` that answers its MCMs, and the sessions for
/// raw Zenoh's ping/pong.
pub(super) struct RoundTrips<'a> {
    a: &'a zenoh::Session,
    b: &'a zenoh::Session,
    robot: Station,
    beacon: Station,
}

impl<'a> RoundTrips<'a> {
    /// The two stations, queues short and dropping when congested, as a station's default.
    pub(super) async fn new(a: &'a zenoh::Session, b: &'a zenoh::Session) -> Result<Self, Error> {
        Ok(Self {
            a,
            b,
            robot: station(a, 1, 16, false).await?,
            beacon: station(b, 2, 16, false).await?,
        })
    }

    /// `n` exchanges of each way back to back, by turns; then their CPU time over blocks
    /// of exchanges.
    pub(super) async fn back_to_back(&self, n: usize) -> Result<String, Error> {
        // A key and an intersection of its own.
        let mut ways = self.four_ways(0, 10).await?;
        let Turns { rtts, .. } = by_turns(&mut ways, n, None).await?;
        let mut out = quantile_lines("back to back", &four(rtts)?);
        let exchanges = n / CPU_BLOCKS / CPU_SHARE;
        let usages = blocks_by_turns(&mut ways, CPU_BLOCKS, exchanges).await?;
        let how = format!("median of {CPU_BLOCKS} blocks of {exchanges} back to back");
        // A handful of blocks: their median, as of rounds.
        let per_exchange = |blocks: &[Usage], ns: fn(&Usage) -> u64| {
            let each = |usage| ns(usage) as f64 / 1e3 / exchanges as f64;
            median(blocks.iter().map(each).collect())
        };
        let _ = write!(out, "{}", cpu_lines(&how, &usages, &per_exchange));
        Ok(out)
    }

    /// `n` exchanges of each way, one starting every 100 ms whichever way's, by turns,
    /// with the CPU time of each.
    pub(super) async fn at_10_hz(&self, n: usize) -> Result<String, Error> {
        let mut ways = self.four_ways(1, 110).await?;
        let Turns { rtts, cpu } = by_turns(&mut ways, n, Some(TEN_HZ)).await?;
        let mut out = quantile_lines("at 10 Hz", &four(rtts)?);
        // A reading per exchange: samples, whose median the histogram gives.
        let per_exchange = |exchanges: &[Usage], ns: fn(&Usage) -> u64| {
            Quantiles::of_ns(exchanges.iter().map(ns)).micros(0.5)
        };
        let how = "median, with the idle 100 ms before it";
        let _ = write!(out, "{}", cpu_lines(how, &cpu, &per_exchange));
        Ok(out)
    }

    /// Raw Zenoh's three ways and coop's, declared and warmed up, on keys of `round` and
    /// on intersection `intersection`.
    async fn four_ways(&self, round: usize, intersection: u16) -> Result<[Exchange; 4], Error> {
        let sizes = mcm_and_ack_sizes();
        let (a, b) = (self.a, self.b);
        Ok([
            Exchange::raw(a, b, sizes, round, Subscribed::Exact).await?,
            Exchange::raw(a, b, sizes, round, Subscribed::Wildcard).await?,
            Exchange::raw(a, b, sizes, round, Subscribed::WildcardKeyDeclared).await?,
            Exchange::typed(&self.robot, &self.beacon, intersection).await?,
        ])
    }
}

/// The heading and the p50, p90 and p99 lines of the four ways' round trips (raw, raw
/// with wildcards, the same with the keys declared, coop), `label` saying how they went.
fn quantile_lines(label: &str, rtts: &[Quantiles; 4]) -> String {
    let [raw, raw_wild, raw_declared, typed] = rtts;
    let sizes = mcm_and_ack_sizes();
    let mut out = String::new();
    let _ = writeln!(
        out,
        "\nMCM ({} B) → ACK_MCM ({} B) round trip {label}, {} samples each (µs), the four by \
         turns; the raw ping/pong on exact keys, on keys subscribed with coop's wildcards,\n\
         and on those wildcards with each session declaring the key it receives (as coop's transport does):",
        sizes.0,
        sizes.1,
        raw.len()
    );
    for (name, q) in [("p50", 0.5), ("p90", 0.9), ("p99", 0.99)] {
        let ratio = typed.micros(q) / raw.micros(q);
        let _ = write!(
            out,
            "  {name}: raw {:>7.1}   wildcards {:>7.1}   declared {:>7.1}   coop {:>7.1}   ratio {ratio:.2}× \
             ({:.2}× the wildcards declared)",
            raw.micros(q),
            raw_wild.micros(q),
            raw_declared.micros(q),
            typed.micros(q),
            typed.micros(q) / raw_declared.micros(q),
        );
        if name == "p50" {
            let _ = write!(
                out,
                "   aim ≤ {ROUND_TRIP_AIM}×: {}",
                verdict(ratio <= ROUND_TRIP_AIM)
            );
        }
        let _ = writeln!(out);
    }
    out
}

/// The round trips of [`RoundTrips::four_ways`], one each.
fn four(rtts: Vec<Quantiles>) -> Result<[Quantiles; 4], Error> {
    Ok(<[Quantiles; 4]>::try_from(rtts).map_err(|_| "four ways")?)
}

/// What `per_exchange` makes of one way's CPU readings: µs per exchange of the time `ns`
/// reads of each.
type PerExchange<'a> = &'a dyn Fn(&[Usage], fn(&Usage) -> u64) -> f64;

/// Two lines: the CPU time of all threads per exchange and their time waiting for a CPU,
/// in µs, of the four ways (raw, raw with wildcards, the same with the keys declared,
/// coop), each way's `usages` made into one figure by `per_exchange`, as `how` says.
fn cpu_lines(how: &str, usages: &[Vec<Usage>], per_exchange: PerExchange<'_>) -> String {
    let mut out = String::new();
    for (what, ns) in [
        ("CPU time", Usage::total_ns as fn(&Usage) -> u64),
        ("time waiting for a CPU", |usage: &Usage| usage.waited_ns),
    ] {
        let [raw, raw_wild, raw_declared, typed] =
            [0, 1, 2, 3].map(|way| per_exchange(&usages[way], ns));
        let _ = writeln!(
            out,
            "  {what} of all threads per exchange, {how} (µs): raw {raw:.1}   \
             wildcards {raw_wild:.1}   declared {raw_declared:.1}   coop {typed:.1}   coop − raw {:+.1}",
            typed - raw
        );
    }
    out
}
