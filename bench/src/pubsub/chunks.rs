//! CAM throughput of raw Zenoh and of coop measured in short chunks by turns: one pair of
//! runs is `turns` chunks of each way, raw and coop taking turns (R C, C R, R C, …), and
//! each way's rate is its messages over the time of its chunks together.
//!
//! This machine's speed moves by more than coop's cost within a second. Chunks of tens of
//! milliseconds by turns put a slow stretch on both ways alike, where a pair of long runs
//! (one run of each way, one after the other) puts it on one; the pairs' ratios spread
//! much less in chunks (BENCHMARKS.md, "How these were measured").

use std::sync::Arc;
use std::time::{Duration, Instant};

use coop::{Cam, Scope, Station};
use zenoh::Wait;

use crate::cpu::{Snapshot, Usage};
use crate::fixtures::{Error, InTurn};
use crate::peers::{Arrivals, blocking_publisher, cams_subscribed, counting_subscriber};

/// One way's chunks together: their messages, their wall time and their CPU time.
#[derive(Debug, Default)]
pub(super) struct Chunked {
    messages: u64,
    elapsed: Duration,
    /// Each chunk's, from its first message published to its last received.
    cpu: Vec<Usage>,
}

impl Chunked {
    /// The CPU time of the chunks together.
    pub(super) fn cpu(&self) -> Usage {
        let mut total = Usage::default();
        for chunk in &self.cpu {
            total.add(chunk);
        }
        total
    }

    /// Messages a second over the chunks together.
    pub(super) fn rate(&self) -> f64 {
        self.messages as f64 / self.elapsed.as_secs_f64()
    }

    fn add(&mut self, messages: u64, elapsed: Duration, cpu: Usage) {
        self.messages += messages;
        self.elapsed += elapsed;
        self.cpu.push(cpu);
    }
}

/// Raw Zenoh's put → callback (a `Vec` copied per put, the exact key) and coop's
/// `publish` → `on::<Cam>` from `sender` to `receiver`, `turns` chunks of `chunk` messages
/// each, by turns; `pair` picks the raw key and which way opens.
pub(super) async fn pair(
    (a, b): (&zenoh::Session, &zenoh::Session),
    (sender, receiver): (&Station, &Station),
    cam_size: usize,
    chunk: u64,
    turns: usize,
    pair: usize,
) -> Result<(Chunked, Chunked), Error> {
    let key = format!("bench/chunks/{pair}/cam");
    let (_subscriber, raw_count) = counting_subscriber(b, key.clone(), chunk).await?;
    let publisher = blocking_publisher(a, key, None).await?;
    let payload = vec![0x5a_u8; cam_size];

    let coop_count = Arrivals::new(chunk);
    let counter = Arc::clone(&coop_count);
    let _listener = receiver.on::<Cam, _>(Scope::Station(sender.id()), move |cam| {
        std::hint::black_box(cam.message.generation_time);
        counter.arrived();
    })?;
    cams_subscribed(sender).await?;
    let cams = InTurn::cams(sender.id());

    let (mut raw, mut coop) = (Chunked::default(), Chunked::default());
    for turn in 0..turns {
        for is_raw in raw_then_coop(turn, pair) {
            let cpu = Snapshot::now()?;
            let started = Instant::now();
            if is_raw {
                for _ in 0..chunk {
                    publisher.put(payload.clone()).wait()?;
                }
                raw_count.wait("raw chunk").await?;
            } else {
                for i in 0..chunk {
                    sender.publish(cams.nth(i))?;
                }
                coop_count.wait("coop chunk").await?;
            }
            let elapsed = started.elapsed();
            let usage = Snapshot::now()?.since(&cpu);
            let (way, count) = if is_raw {
                (&mut raw, &raw_count)
            } else {
                (&mut coop, &coop_count)
            };
            way.add(chunk, elapsed, usage);
            count.expect(chunk);
        }
    }
    Ok((raw, coop))
}

/// Whether each of the two chunks of `turn` is raw Zenoh's: raw first in even turns (odd
/// ones for an odd `pair`), so that each way opens half the turns and a pair's chunks go
/// R C, C R, R C…: a way's two chunks in a row meet the machine as the other's do.
fn raw_then_coop(turn: usize, pair: usize) -> [bool; 2] {
    let raw_first = (turn + pair).is_multiple_of(2);
    [raw_first, !raw_first]
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::fixtures::session_pair;
    use crate::peers::station;

    #[test]
    fn each_way_opens_half_the_turns_and_pairs_start_with_either() {
        let opened_by_raw = |pair| (0..10).filter(|&turn| raw_then_coop(turn, pair)[0]).count();
        assert_eq!((opened_by_raw(0), opened_by_raw(1)), (5, 5));
        assert_eq!(raw_then_coop(0, 0), [true, false]);
        assert_eq!(raw_then_coop(1, 0), [false, true]);
        assert_eq!(raw_then_coop(0, 1), [false, true]);
    }

    #[test]
    fn both_ways_send_all_their_chunks_through_real_sessions() {
        let runtime = tokio::runtime::Builder::new_multi_thread()
            .worker_threads(2)
            .enable_all()
            .build()
            .expect("runtime");
        let (raw, coop) = runtime
            .block_on(async {
                let (a, b) = session_pair().await?;
                let sender = station(&a, 100, 1, true).await?;
                let receiver = station(&b, 2, 1000, true).await?;
                pair((&a, &b), (&sender, &receiver), 22, 300, 4, 0).await
            })
            .expect("the pair ran");
        for (name, way) in [("raw", &raw), ("coop", &coop)] {
            assert_eq!(way.messages, 1200, "{name}");
            assert_eq!(way.cpu.len(), 4, "{name}: a CPU reading a chunk");
            assert!(way.rate().is_finite() && way.rate() > 0.0, "{name}");
            let cpu = way.cpu();
            // Zenoh's reception threads delivered every chunk.
            assert!(
                cpu.by_kind.get("rx-").is_some_and(|&ns| ns > 0),
                "{name}: {cpu:?}"
            );
            assert_eq!(cpu.wall_ns, way.cpu.iter().map(|c| c.wall_ns).sum::<u64>());
        }
    }
}
