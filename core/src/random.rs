//! A seeded pseudo-random generator for whatever must vary yet replay exactly: the network
//! emulator's losses and delays, the simulator's obstacles. The core has no entropy source;
//! the caller gives the seed.

use core::time::Duration;

/// SplitMix64 (Steele, Lea, Flood 2014): small, fast and good enough to emulate a network
/// or scatter obstacles; seeded, so the same seed replays the same run.
#[derive(Debug, Clone)]
pub struct SplitMix64(u64);

impl SplitMix64 {
    /// A generator whose sequence is fixed by `seed`.
    pub fn new(seed: u64) -> Self {
        Self(seed)
    }

    /// The next 64 random bits.
    pub fn next_u64(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^ (z >> 31)
    }

    /// A uniform value in [0, 1).
    pub fn unit(&mut self) -> f64 {
        (self.next_u64() >> 11) as f64 * (1.0 / (1u64 << 53) as f64)
    }

    /// A uniform value in [low, high).
    pub fn between(&mut self, low: f64, high: f64) -> f64 {
        low + (high - low) * self.unit()
    }

    /// A uniform index in `0..len`; 0 when `len` is 0.
    pub fn index(&mut self, len: usize) -> usize {
        let len = u64::try_from(len).unwrap_or(u64::MAX).max(1);
        usize::try_from(self.next_u64() % len).unwrap_or(0)
    }

    /// True with probability `p`; always draws, so the sequence does not depend on `p`.
    pub fn chance(&mut self, p: f64) -> bool {
        self.unit() < p
    }

    /// A uniform duration in `0..=max`, to the nanosecond.
    pub fn up_to(&mut self, max: Duration) -> Duration {
        let nanos = u64::try_from(max.as_nanos()).unwrap_or(u64::MAX);
        let draw = self.next_u64();
        match nanos.checked_add(1) {
            Some(span) => Duration::from_nanos(draw % span),
            None => Duration::from_nanos(draw),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn draws_stay_in_their_ranges_and_replay_from_the_seed() {
        let mut rng = SplitMix64::new(7);
        let max = Duration::from_micros(250);
        let draws: Vec<Duration> = (0..10_000).map(|_| rng.up_to(max)).collect();
        assert!(draws.iter().all(|d| *d <= max));
        assert!(draws.iter().any(|d| *d > max / 2) && draws.iter().any(|d| *d < max / 2));
        let values: Vec<f64> = (0..1000).map(|_| rng.between(-2.0, 3.0)).collect();
        assert!(values.iter().all(|v| (-2.0..3.0).contains(v)));
        assert!((0..1000).all(|_| rng.index(5) < 5));
        assert_eq!(rng.index(0), 0);
        let (mut a, mut b) = (SplitMix64::new(3), SplitMix64::new(3));
        assert!((0..100).all(|_| a.next_u64() == b.next_u64()));
    }
}
