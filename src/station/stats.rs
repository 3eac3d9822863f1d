//! What a station counts of its traffic, and of what it refused.

use std::sync::atomic::{AtomicU64, Ordering};

use coop_core::ids::StationId;

/// Counts of a station's traffic since it was built.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct StationStats {
    /// Messages published.
    pub published: u64,
    /// Messages handed to subscriptions (once per subscription; so are the counts below).
    pub received: u64,
    /// The station's own messages, which it does not hear (unless `hear_own`).
    pub own: u64,
    /// Samples on keys that are no coop message key.
    pub bad_key: u64,
    /// Samples in an encoding that is no codec of this build.
    pub unknown_encoding: u64,
    /// Samples whose bytes are not one valid message of the key's kind.
    pub undecodable: u64,
    /// Messages on another station's key, or on a key their fields do not give.
    pub wrong_topic: u64,
    /// Messages dropped because a subscription's reader was too far behind.
    pub overflowed: u64,
    /// Unsigned samples, refused by a station that verifies signatures.
    pub unsigned: u64,
    /// Signed samples that failed verification (the log says why).
    pub unverified: u64,
}

impl StationStats {
    /// Every sample refused as bad input.
    pub fn rejected(&self) -> u64 {
        self.bad_key
            + self.unknown_encoding
            + self.undecodable
            + self.wrong_topic
            + self.unsigned
            + self.unverified
    }
}

/// Why a sample was refused, as [`StationStats`] counts it.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) enum Refusal {
    /// [`StationStats::bad_key`].
    BadKey,
    /// [`StationStats::unknown_encoding`].
    UnknownEncoding,
    /// [`StationStats::undecodable`].
    Undecodable,
    /// [`StationStats::wrong_topic`].
    WrongTopic,
    /// [`StationStats::unsigned`].
    Unsigned,
    /// [`StationStats::unverified`].
    Unverified,
}

/// The counts behind [`StationStats`], bumped by the threads that publish and receive.
#[derive(Default)]
pub(crate) struct Counters {
    /// Bumped by the threads that publish, the rest by those that receive: on lines of its
    /// own, or two cores would pass one line back and forth on every message.
    published: OwnCacheLines<AtomicU64>,
    received: AtomicU64,
    own: AtomicU64,
    bad_key: AtomicU64,
    unknown_encoding: AtomicU64,
    undecodable: AtomicU64,
    wrong_topic: AtomicU64,
    overflowed: AtomicU64,
    unsigned: AtomicU64,
    unverified: AtomicU64,
}

/// A value alone on its cache lines. 128 bytes, not 64: Intel's cores fetch lines in
/// adjacent pairs, and Apple's lines are 128 bytes long.
#[derive(Default)]
#[repr(align(128))]
struct OwnCacheLines<T>(T);

impl<T> std::ops::Deref for OwnCacheLines<T> {
    type Target = T;

    fn deref(&self) -> &T {
        &self.0
    }
}

/// Adds one; returns whether this count deserves a log line (1, 2, 4, 8, ...).
fn bump(counter: &AtomicU64) -> bool {
    (counter.fetch_add(1, Ordering::Relaxed) + 1).is_power_of_two()
}

impl Counters {
    pub(crate) fn snapshot(&self) -> StationStats {
        let get = |c: &AtomicU64| c.load(Ordering::Relaxed);
        StationStats {
            published: get(&self.published),
            received: get(&self.received),
            own: get(&self.own),
            bad_key: get(&self.bad_key),
            unknown_encoding: get(&self.unknown_encoding),
            undecodable: get(&self.undecodable),
            wrong_topic: get(&self.wrong_topic),
            overflowed: get(&self.overflowed),
            unsigned: get(&self.unsigned),
            unverified: get(&self.unverified),
        }
    }

    /// Counts a message published.
    pub(crate) fn count_published(&self) {
        self.published.fetch_add(1, Ordering::Relaxed);
    }

    /// Counts a message handed to a subscription.
    pub(crate) fn count_received(&self) {
        self.received.fetch_add(1, Ordering::Relaxed);
    }

    /// Counts one of the station's own messages, not handed back.
    pub(crate) fn count_own(&self) {
        self.own.fetch_add(1, Ordering::Relaxed);
    }

    /// Counts a sample dropped because a subscription's reader is behind, and logs it now
    /// and then.
    pub(crate) fn overflow(&self, station: StationId, key: &str) {
        if bump(&self.overflowed) {
            tracing::warn!(%station, key, "a subscription's reader is behind: dropped");
        }
    }

    /// Counts a refused sample; returns the count so far when this one deserves a log
    /// line (the 1st, 2nd, 4th, 8th, ... of its reason).
    pub(crate) fn refuse(&self, refusal: Refusal) -> Option<u64> {
        let counter = match refusal {
            Refusal::BadKey => &self.bad_key,
            Refusal::UnknownEncoding => &self.unknown_encoding,
            Refusal::Undecodable => &self.undecodable,
            Refusal::WrongTopic => &self.wrong_topic,
            Refusal::Unsigned => &self.unsigned,
            Refusal::Unverified => &self.unverified,
        };
        bump(counter).then(|| counter.load(Ordering::Relaxed))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::mem::{align_of, offset_of, size_of};

    /// The 128-byte block of `Counters` that a field starts in.
    fn block(offset: usize) -> usize {
        offset / 128
    }

    #[test]
    fn the_publishing_count_shares_no_cache_line_with_the_receiving_ones() {
        assert_eq!(align_of::<Counters>(), 128);
        let published = offset_of!(Counters, published);
        assert_eq!(published % 128, 0);
        assert_eq!(size_of::<OwnCacheLines<AtomicU64>>(), 128);
        let receiving = [
            offset_of!(Counters, received),
            offset_of!(Counters, own),
            offset_of!(Counters, bad_key),
            offset_of!(Counters, unknown_encoding),
            offset_of!(Counters, undecodable),
            offset_of!(Counters, wrong_topic),
            offset_of!(Counters, overflowed),
            offset_of!(Counters, unsigned),
            offset_of!(Counters, unverified),
        ];
        for offset in receiving {
            assert_ne!(block(offset), block(published), "at {offset}");
            assert_ne!(block(offset + 7), block(published), "at {offset}");
        }
        // Nothing else lies in the blocks of an allocation aligned to them.
        assert_eq!(size_of::<Counters>() % 128, 0);
    }
}
