//! How many messages and samples a run of the sections on Zenoh takes.

/// How many messages and samples a run takes.
#[derive(Debug, Clone, Copy)]
pub(crate) struct Sizes {
    /// CAMs per throughput measurement.
    pub(crate) messages: u64,
    /// Rounds of the throughput measurements.
    pub(crate) rounds: usize,
    /// Round trips of each way, back to back, and at 10 Hz.
    pub(crate) round_trips: usize,
    pub(crate) paced: usize,
}

impl Sizes {
    pub(crate) const FULL: Self = Self {
        messages: 500_000,
        // The same round's rate moves widely from one round to the next on this machine:
        // the medians need many rounds.
        rounds: 9,
        round_trips: 5_000,
        paced: 200,
    };
    pub(crate) const QUICK: Self = Self {
        messages: 100_000,
        rounds: 3,
        round_trips: 600,
        paced: 30,
    };
}
