//! CAM throughput to one subscriber: coop's `publish` → `on::<Cam>` against raw Zenoh's
//! put → callback in chunks by turns (the pair that the aim compares, with the CPU time of
//! each kind of thread), raw Zenoh's put in other ways, each half of coop's path with raw
//! Zenoh on the other side, and a queued subscription; all in rounds, each figure next to
//! the raw figure of its own round.

use std::fmt::Write as _;
use std::sync::Arc;
use std::time::Instant;

use coop::codec::{Codec, CodecId, Uper};
use coop::ids::StationId;
use coop::{Cam, Scope, Station};
use zenoh::Wait;

use super::aims::{THROUGHPUT_AIM, verdict};
use super::chunks;
use crate::cpu::{Machine, Shares, Snapshot, Usage};
use crate::fixtures::{Error, InTurn, cam, cam_size};
use crate::peers::{Arrivals, blocking_publisher, counting_subscriber, publish_cams, station};
use crate::runs::{RawPut, Subscribed, raw_throughput, typed_throughput};
use crate::timing::median;

/// How many times a round the throughput that the aim compares is measured, with raw Zenoh.
const AIM_PAIRS: usize = 3;

/// The chunks of each way in one of those pairs ([`chunks`]): short enough that the
/// machine's speed holds through a chunk, many enough that each way opens half the turns.
const AIM_TURNS: usize = 10;

/// What the rounds measured of CAM throughput to one subscriber, in messages a second.
#[derive(Default)]
pub(super) struct OneSubscriber {
    /// Raw Zenoh's put → callback and coop's publish → `on::<Cam>`, [`AIM_PAIRS`] pairs a
    /// round, with the CPU time of each.
    raw: Vec<f64>,
    typed: Vec<f64>,
    raw_cpu: Vec<Usage>,
    typed_cpu: Vec<Usage>,
    /// How the machine's CPUs were shared while the pairs ran.
    during_pairs: Shares,
    /// The median raw figure of each round, for the measurements made once a round.
    raw_by_round: Vec<f64>,
    /// Raw Zenoh naming UPER's encoding in full, and putting an array.
    raw_encoded: Vec<f64>,
    raw_array: Vec<f64>,
    /// The two halves of the typed path, each against raw Zenoh on the other side.
    sending_half: Vec<f64>,
    receiving_half: Vec<f64>,
    /// coop's publish → `subscribe`, read by a tokio task.
    queued: Vec<f64>,
}

impl OneSubscriber {
    /// One round of each measurement, `n` CAMs each, from `a` to `receiver` on `b`; the
    /// senders are stations of their own, numbered from `100 + 10 * round`.
    pub(super) async fn round(
        &mut self,
        (a, b): (&zenoh::Session, &zenoh::Session),
        receiver: &Station,
        n: u64,
        round: usize,
    ) -> Result<(), Error> {
        let cam_size = cam_size();
        // A sender of its own per measurement, for the reason each raw run has a key of its
        // own (runs::raw_throughput).
        let sender = |id| station(a, id, 1, true);
        let id = 100 + 10 * round as u32;
        self.aim_pairs((a, b), receiver, id + 5, n, round).await?;
        // UPER travels as Zenoh's default encoding; this names it in full, as the other
        // codecs are named, to show what naming costs.
        let named = RawPut::Named(CodecId::Uper.content_type());
        let raw = |put| raw_throughput(a, b, cam_size, n, round, put, Subscribed::Exact);
        self.raw_encoded.push(raw(named).await?.rate);
        self.raw_array.push(raw(RawPut::Array).await?.rate);
        self.sending_half
            .push(publish_to_raw(&sender(id + 3).await?, b, n).await?);
        self.receiving_half
            .push(raw_to_callback(a, receiver, id + 4, n).await?);
        let queued_sender = sender(id + 1).await?;
        let queued = typed_throughput(
            &queued_sender,
            receiver,
            n,
            true,
            Scope::Station(StationId(id + 1)),
        );
        self.queued.push(queued.await?.rate);
        Ok(())
    }

    /// The pairs that the aim compares, [`AIM_PAIRS`] a round, each in chunks by turns
    /// ([`chunks`]): the machine's speed moves within a round, and more pairs make their
    /// median steadier. coop's senders are stations `first_sender` on.
    async fn aim_pairs(
        &mut self,
        (a, b): (&zenoh::Session, &zenoh::Session),
        receiver: &Station,
        first_sender: u32,
        n: u64,
        round: usize,
    ) -> Result<(), Error> {
        let cam_size = cam_size();
        let (machine_before, process_before) = (Machine::now()?, Snapshot::now()?);
        for pair in 0..AIM_PAIRS {
            let typed_sender = station(a, first_sender + pair as u32, 1, true).await?;
            let (raw_chunks, typed_chunks) = chunks::pair(
                (a, b),
                (&typed_sender, receiver),
                cam_size,
                n / AIM_TURNS as u64,
                AIM_TURNS,
                round * AIM_PAIRS + pair,
            )
            .await?;
            self.raw.push(raw_chunks.rate());
            self.raw_cpu.push(raw_chunks.cpu());
            self.typed.push(typed_chunks.rate());
            self.typed_cpu.push(typed_chunks.cpu());
        }
        let (busy, stolen) = Machine::now()?.since(&machine_before);
        let process = Snapshot::now()?.since(&process_before);
        self.during_pairs.add(busy, stolen, &process);
        self.raw_by_round
            .push(median(self.raw[self.raw.len() - AIM_PAIRS..].to_vec()));
        Ok(())
    }

    /// Raw Zenoh's put → callback: the median of the pairs' raw figures.
    pub(super) fn raw_rate(&self) -> f64 {
        median(self.raw.clone())
    }

    /// The table of the rounds of `n` CAMs each, each figure with its ratio to raw Zenoh's,
    /// then the CPU time per message of each kind of thread in the pairs.
    pub(super) fn table(&self, n: u64, rounds: usize) -> String {
        let cam_size = cam_size();
        let mut out = String::new();
        let _ = writeln!(
            out,
            "\nCAM throughput, {cam_size} B UPER, {n} messages, {rounds} rounds (msg/s, the median; \
             the ratio to the raw figure of the same round, median and range;\n  \
             coop publish → on::<Cam> {AIM_PAIRS} times a round, each next to a raw run of its own,\n  \
             the two in {AIM_TURNS} chunks of {} messages each by turns):",
            n / AIM_TURNS as u64
        );
        let _ = writeln!(
            out,
            "  {:<42} {:>10.0}",
            "raw zenoh put → callback",
            self.raw_rate()
        );
        for (name, rate, (ratio, low, high)) in self.rows() {
            let _ = write!(
                out,
                "  {name:<42} {rate:>10.0}   ratio {ratio:.2}× ({low:.2}–{high:.2})"
            );
            if name == TYPED {
                let _ = write!(out, "{}", self.aim_lines(ratio));
            }
            let _ = writeln!(out);
        }
        let _ = writeln!(
            out,
            "  CPU time per message on each kind of thread, from the first message published to the last received \
             (ns,\n  the median of the runs; Linux's /proc/self/task/*/schedstat):"
        );
        let _ = write!(
            out,
            "{}",
            crate::cpu::table(&self.typed_cpu, &self.raw_cpu, n, ("coop", "raw"))
        );
        let _ = writeln!(out, "  {}", self.during_pairs);
        out
    }

    /// Each figure but raw Zenoh's: its name, its median, and its ratio to raw Zenoh
    /// (median and range).
    fn rows(&self) -> [(&'static str, f64, (f64, f64, f64)); 6] {
        let by_round = |of: &[f64]| paired(of, &self.raw_by_round);
        [
            (
                "the same, naming its encoding",
                median(self.raw_encoded.clone()),
                by_round(&self.raw_encoded),
            ),
            (
                "the same, an array of its length",
                median(self.raw_array.clone()),
                by_round(&self.raw_array),
            ),
            (
                TYPED,
                median(self.typed.clone()),
                paired(&self.typed, &self.raw),
            ),
            (
                "  its sending half: publish → raw callback",
                median(self.sending_half.clone()),
                by_round(&self.sending_half),
            ),
            (
                "  its receiving half: raw put → on::<Cam>",
                median(self.receiving_half.clone()),
                by_round(&self.receiving_half),
            ),
            (
                "coop publish → subscribe",
                median(self.queued.clone()),
                by_round(&self.queued),
            ),
        ]
    }

    /// After the typed row's ratio to raw, `ratio`: the aim, and the lines under it (the
    /// pairs' time together, and coop's ratio to raw Zenoh putting an array).
    fn aim_lines(&self, ratio: f64) -> String {
        // Raw Zenoh putting an array (one allocation, where the raw loop's `Vec` makes
        // two): coop's ratio to it, round by round.
        let typed_by_round: Vec<f64> = self
            .typed
            .chunks(AIM_PAIRS)
            .map(|pairs| median(pairs.to_vec()))
            .collect();
        let (to_array, to_array_low, to_array_high) = paired(&typed_by_round, &self.raw_array);
        let typed_pooled = pooled(&self.typed, &self.raw);
        format!(
            "   aim ≥ {THROUGHPUT_AIM}×: {}\n  {:<42} {:>10}   ratio {typed_pooled:.2}×\n  {:<42} {:>10}   \
             ratio {to_array:.2}× ({to_array_low:.2}–{to_array_high:.2})",
            verdict(ratio >= THROUGHPUT_AIM),
            "  the pairs' time together",
            "",
            "  to raw zenoh's put of an array",
            ""
        )
    }
}

/// The row that the aim compares.
const TYPED: &str = "coop publish → on::<Cam>";

/// The median, lowest and highest of the ratios of `of` to `to`, pair by pair: rates
/// measured one after the other. This machine's speed drifts by more than coop's cost
/// between rounds, so a ratio of medians would mix slow rounds with fast ones.
fn paired(of: &[f64], to: &[f64]) -> (f64, f64, f64) {
    let ratios: Vec<f64> = of.iter().zip(to).map(|(of, to)| of / to).collect();
    let low = ratios.iter().copied().fold(f64::INFINITY, f64::min);
    let high = ratios.iter().copied().fold(0.0, f64::max);
    (median(ratios), low, high)
}

/// The ratio of two sets of rates of runs of the same size, taken as one long run each:
/// the time of all `to`'s runs over the time of all `of`'s. Where the median of the pairs'
/// ratios follows a few pairs near the middle, this weighs every pair by its time.
fn pooled(of: &[f64], to: &[f64]) -> f64 {
    let time = |rates: &[f64]| rates.iter().map(|rate| rate.recip()).sum::<f64>();
    time(to) / time(of)
}

/// The sending half alone: CAMs per second from `Station::publish` to a raw callback
/// subscriber of the station's key, which only counts the bytes.
async fn publish_to_raw(sender: &Station, b: &zenoh::Session, n: u64) -> Result<f64, Error> {
    let key = coop::keys::Topic::of(&cam(sender.id().0, 0)).key(sender.site());
    let (_subscriber, count) = counting_subscriber(b, key, n).await?;
    let started = publish_cams(sender, n).await?;
    count.wait("coop publish → raw").await?;
    Ok(n as f64 / started.elapsed().as_secs_f64())
}

/// The receiving half alone: CAMs of station `id` per second from a raw `put` of coop's
/// UPER bytes on the station's key to `on::<Cam>`, decoded and checked.
async fn raw_to_callback(
    a: &zenoh::Session,
    receiver: &Station,
    id: u32,
    n: u64,
) -> Result<f64, Error> {
    let count = Arrivals::new(n);
    let counter = Arc::clone(&count);
    let _listener = receiver.on::<Cam, _>(Scope::Station(StationId(id)), move |cam| {
        std::hint::black_box(cam.message.generation_time);
        counter.arrived();
    })?;
    let key = coop::keys::Topic::of(&cam(id, 0)).key(receiver.site());
    let publisher = blocking_publisher(a, key, None).await?;
    let payloads = InTurn::cams(StationId(id)).map(|cam| Uper.encode(cam));
    let started = Instant::now();
    for i in 0..n {
        publisher.put(payloads.nth(i).clone()).wait()?;
    }
    count
        .wait("raw → on::<Cam>")
        .await
        .map_err(|error| format!("{error}; the receiver: {:?}", receiver.stats()))?;
    Ok(n as f64 / started.elapsed().as_secs_f64())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn pooled_ratio_weighs_each_pair_by_its_time() {
        // Two pairs: one where coop ran at half raw's rate, one at 1.5 times. Their
        // ratios' median is 1.0; together coop took 4/3 of raw's time.
        let (typed, raw) = ([1.0e6, 3.0e6], [2.0e6, 2.0e6]);
        assert!((pooled(&typed, &raw) - 0.75).abs() < 1e-12);
        assert!((pooled(&raw, &raw) - 1.0).abs() < 1e-12);
    }

    #[test]
    fn paired_ratios_are_taken_pair_by_pair() {
        let (ratio, low, high) = paired(&[1.0, 4.0, 9.0], &[1.0, 2.0, 3.0]);
        assert_eq!((ratio, low, high), (2.0, 1.0, 3.0));
    }
}
