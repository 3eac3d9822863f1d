//! The wall-clock time at which a sample arrived, read cheaply.
//!
//! Reading `SystemTime::now` is one of the dearest things coop would do to a sample on
//! Zenoh's reception thread (`coop-bench pubsub` times each part, and both clocks). So a
//! sample's arrival is read from the CPU's counter instead (through `quanta`: the TSC
//! where it is invariant, the monotonic clock where it is not) and added to the last
//! exact reading of the wall clock. Each thread takes an exact reading again after
//! [`REANCHOR`] of counter, so what the two clocks drift apart meanwhile (the counter's
//! calibration, NTP slewing the wall clock, a step of it, the counters of two cores that
//! disagree) lasts 100 ms at most and is microseconds, where the messages' own times are
//! milliseconds.

use std::cell::Cell;
use std::sync::OnceLock;
use std::time::{Duration, SystemTime};

/// How long a thread goes on counting from one exact reading of the wall clock.
pub const REANCHOR: Duration = Duration::from_millis(100);

/// A pair of readings (counter, wall clock) further apart than this was interrupted
/// between the two: it is taken again.
const TIGHT: Duration = Duration::from_micros(20);

/// The wall-clock time now since the Unix epoch, read exactly.
pub fn wall_now() -> Duration {
    SystemTime::now()
        .duration_since(SystemTime::UNIX_EPOCH)
        .unwrap_or_default()
}

/// The wall-clock time now since the Unix epoch, from the counter (see the module docs).
#[inline]
pub fn arrival_time() -> Duration {
    ANCHOR.with(|anchor| time_at(counter(), anchor, wall_now))
}

/// Calibrates the counter now, where the first [`arrival_time`] would otherwise do it, on
/// a reception thread: a busy loop (of up to 200 ms), which has no place there.
pub fn calibrate() {
    counter();
}

fn counter() -> &'static quanta::Clock {
    static COUNTER: OnceLock<quanta::Clock> = OnceLock::new();
    COUNTER.get_or_init(quanta::Clock::new)
}

/// A reading of the counter and of the wall clock at the same moment. The wall clock's
/// is kept in nanoseconds (since the epoch, which u64 holds until 2554), so that a
/// sample's time is one addition and one conversion, not two conversions and a carry.
#[derive(Debug, Clone, Copy)]
struct Anchor {
    raw: u64,
    wall_nanos: u64,
}

/// [`REANCHOR`] in nanoseconds.
const REANCHOR_NANOS: u64 = REANCHOR.as_nanos() as u64;

thread_local! {
    static ANCHOR: Cell<Option<Anchor>> = const { Cell::new(None) };
}

/// The time now on `clock`, counted from the thread's `anchor`, which is taken again from
/// `wall` when it is [`REANCHOR`] old, or ahead of the counter (which moved to a core whose
/// counter lags, or a mock that went back). Inlined into a subscription's callback, with
/// the rare exact reading kept out of line.
#[inline]
fn time_at(
    clock: &quanta::Clock,
    anchor: &Cell<Option<Anchor>>,
    wall: impl Fn() -> Duration,
) -> Duration {
    let raw = clock.raw();
    if let Some(last) = anchor.get()
        && raw >= last.raw
    {
        let since = clock.delta_as_nanos(last.raw, raw);
        if since < REANCHOR_NANOS {
            return Duration::from_nanos(last.wall_nanos.saturating_add(since));
        }
    }
    let fresh = exact(clock, wall);
    anchor.set(Some(fresh));
    Duration::from_nanos(fresh.wall_nanos)
}

/// A reading of both clocks, the counter's taken on either side of the wall clock's; a
/// pair that something came between is taken again, twice at most, and the closest pair
/// kept.
#[cold]
#[inline(never)]
fn exact(clock: &quanta::Clock, wall: impl Fn() -> Duration) -> Anchor {
    let take = || {
        let before = clock.raw();
        let wall = wall();
        let after = clock.raw();
        let anchor = Anchor {
            raw: before + after.saturating_sub(before) / 2,
            wall_nanos: u64::try_from(wall.as_nanos()).unwrap_or(u64::MAX),
        };
        (anchor, clock.delta(before, after))
    };
    let mut best = take();
    for _ in 0..2 {
        if best.1 <= TIGHT {
            break;
        }
        let next = take();
        if next.1 < best.1 {
            best = next;
        }
    }
    best.0
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::sync::Arc;
    use std::sync::atomic::{AtomicU64, Ordering};

    /// A wall clock that reads what the test sets, and counts its readings.
    #[derive(Default)]
    struct Wall {
        nanos: AtomicU64,
        read: AtomicU64,
    }

    impl Wall {
        fn read(&self) -> Duration {
            self.read.fetch_add(1, Ordering::Relaxed);
            Duration::from_nanos(self.nanos.load(Ordering::Relaxed))
        }
    }

    #[test]
    fn counts_from_the_last_exact_reading_and_takes_another_after_a_while() {
        let (clock, counter) = quanta::Clock::mock();
        let wall = Arc::new(Wall::default());
        let anchor = Cell::new(None);
        let at = || time_at(&clock, &anchor, || wall.read());

        counter.increment(1_000);
        wall.nanos.store(5_000_000_000, Ordering::Relaxed);
        assert_eq!(at(), Duration::from_secs(5));
        assert_eq!(wall.read.load(Ordering::Relaxed), 1);

        // The wall clock is not read again within REANCHOR: the counter's 3 ms are added.
        wall.nanos.store(9_000_000_000, Ordering::Relaxed);
        counter.increment(3_000_000);
        assert_eq!(at(), Duration::from_secs(5) + Duration::from_millis(3));
        assert_eq!(wall.read.load(Ordering::Relaxed), 1);

        // After it, the wall clock is read again, and what it did meanwhile (here a step)
        // is taken up.
        counter.increment(REANCHOR.as_nanos() as u64);
        assert_eq!(at(), Duration::from_secs(9));
        assert_eq!(wall.read.load(Ordering::Relaxed), 2);
        counter.increment(1);
        assert_eq!(at(), Duration::from_secs(9) + Duration::from_nanos(1));
        assert_eq!(wall.read.load(Ordering::Relaxed), 2);
    }

    #[test]
    fn a_counter_behind_its_anchor_takes_a_fresh_one_rather_than_stand_still() {
        let (clock, counter) = quanta::Clock::mock();
        let wall = Arc::new(Wall::default());
        let anchor = Cell::new(None);
        let at = || time_at(&clock, &anchor, || wall.read());

        counter.increment(1_000_000);
        wall.nanos.store(1_000, Ordering::Relaxed);
        assert_eq!(at(), Duration::from_nanos(1_000));
        counter.decrement(500_000);
        wall.nanos.store(2_000, Ordering::Relaxed);
        assert_eq!(at(), Duration::from_nanos(2_000));
        assert_eq!(wall.read.load(Ordering::Relaxed), 2);
    }

    #[test]
    fn a_pair_of_readings_that_something_came_between_is_taken_again() {
        let (clock, counter) = quanta::Clock::mock();
        let anchor = Cell::new(None);
        // Each wall-clock reading takes this long on the counter: three pairs all looser
        // than TIGHT, of which the second is the closest and is kept.
        let lengths = [5_000_000_u64, 1_000_000, 3_000_000];
        let reads = AtomicU64::new(0);
        let wall = || {
            let n = reads.fetch_add(1, Ordering::Relaxed);
            counter.increment(lengths[n as usize]);
            Duration::from_secs(n + 1)
        };
        assert_eq!(time_at(&clock, &anchor, wall), Duration::from_secs(2));
        assert_eq!(reads.load(Ordering::Relaxed), 3);
        // Counted from the middle of the kept pair, whose reading was 2 s.
        let kept = anchor.get().unwrap();
        assert_eq!(kept.raw, 5_000_000 + 500_000);

        // A tight pair is not taken again.
        let (clock, counter) = quanta::Clock::mock();
        let anchor = Cell::new(None);
        let reads = AtomicU64::new(0);
        let wall = || {
            reads.fetch_add(1, Ordering::Relaxed);
            counter.increment(1_000);
            Duration::from_secs(7)
        };
        assert_eq!(time_at(&clock, &anchor, wall), Duration::from_secs(7));
        assert_eq!(reads.load(Ordering::Relaxed), 1);
    }

    #[test]
    fn keeps_to_the_wall_clock_on_every_thread() {
        calibrate();
        let threads: Vec<_> = (0..2)
            .map(|_| {
                std::thread::spawn(|| {
                    // Over three times REANCHOR, so that each thread anchors again.
                    let until = std::time::Instant::now() + 3 * REANCHOR + REANCHOR / 2;
                    let mut worst = Duration::ZERO;
                    while std::time::Instant::now() < until {
                        let before = wall_now();
                        let arrived = arrival_time();
                        let after = wall_now();
                        let off = if arrived < before {
                            before - arrived
                        } else {
                            arrived.saturating_sub(after)
                        };
                        worst = worst.max(off);
                    }
                    worst
                })
            })
            .collect();
        for thread in threads {
            let worst = thread.join().unwrap();
            assert!(
                worst < Duration::from_millis(1),
                "off the wall clock by {worst:?}"
            );
        }
    }
}
