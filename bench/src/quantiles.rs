//! Quantiles of many samples of one measurement (round-trip times, the CPU time of each
//! exchange), read from an HDR histogram rather than from the samples sorted.

use std::time::Duration;

use hdrhistogram::{AdditionError, Histogram};

/// Three significant figures: a sample is kept within a thousandth of its value, finer
/// than the figures printed from it (a tenth of a microsecond on round trips of some
/// hundred microseconds).
const SIGNIFICANT_FIGURES: u8 = 3;

/// The longest sample told apart from longer ones, far above any round trip (whose answer
/// is waited for 5 s at most). Bounded, the histogram is allocated whole before the first
/// sample, not grown between two timed exchanges.
const HIGHEST_NS: u64 = 60_000_000_000;

/// Samples in nanoseconds.
#[derive(Debug, Clone)]
pub(crate) struct Quantiles(Histogram<u64>);

impl Quantiles {
    /// None yet.
    pub(crate) fn new() -> Self {
        Self(
            Histogram::new_with_bounds(1, HIGHEST_NS, SIGNIFICANT_FIGURES)
                .expect("the bounds and significant figures are valid"),
        )
    }

    /// The samples of `ns`.
    pub(crate) fn of_ns(ns: impl IntoIterator<Item = u64>) -> Self {
        let mut quantiles = Self::new();
        for ns in ns {
            quantiles.record_ns(ns);
        }
        quantiles
    }

    /// One sample, in nanoseconds (one longer than [`HIGHEST_NS`] counts as that long).
    pub(crate) fn record_ns(&mut self, ns: u64) {
        self.0.saturating_record(ns);
    }

    /// One sample of time.
    pub(crate) fn record(&mut self, elapsed: Duration) {
        self.record_ns(u64::try_from(elapsed.as_nanos()).unwrap_or(u64::MAX));
    }

    /// `other`'s samples too.
    pub(crate) fn add(&mut self, other: &Self) -> Result<(), AdditionError> {
        self.0.add(&other.0)
    }

    /// How many samples.
    pub(crate) fn len(&self) -> u64 {
        self.0.len()
    }

    /// The sample at quantile `q` (0.5: the median), in microseconds: the middle of the
    /// histogram's bucket that holds it (0 with no sample).
    pub(crate) fn micros(&self, q: f64) -> f64 {
        self.0.median_equivalent(self.0.value_at_quantile(q)) as f64 / 1e3
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Within the histogram's precision of `expected`.
    fn close(got: f64, expected: f64) -> bool {
        (got - expected).abs() <= expected / 1000.0
    }

    #[test]
    fn quantiles_of_round_trips_are_kept_to_a_thousandth() {
        // 1 to 1000 µs, one sample each, recorded out of order.
        let mut rtts = Quantiles::new();
        for us in (1..=1000_u64).rev() {
            rtts.record(Duration::from_micros(us));
        }
        assert_eq!(rtts.len(), 1000);
        for (q, expected) in [(0.5, 500.0), (0.9, 900.0), (0.99, 990.0), (1.0, 1000.0)] {
            assert!(close(rtts.micros(q), expected), "{q}: {}", rtts.micros(q));
        }
        assert_eq!(Quantiles::of_ns([0, 250, 1000]).micros(0.5), 0.25);
    }

    #[test]
    fn added_samples_count_with_the_others() {
        let (mut fast, slow) = (Quantiles::of_ns([100_000; 3]), Quantiles::of_ns([300_000]));
        fast.add(&slow).expect("the same bounds");
        assert_eq!(fast.len(), 4);
        assert!(close(fast.micros(0.5), 100.0) && close(fast.micros(1.0), 300.0));
        assert_eq!(Quantiles::new().micros(0.5), 0.0);
    }
}
