//! The copies in flight on a bus, earliest arrival first (ties: earliest sent).
//!
//! Most links delay every copy alike, so copies mostly arrive in the order they were
//! sent: those wait in a plain FIFO, at no cost of ordering. Only a copy that would arrive
//! before the last one queued (jitter, a faster link, a local delivery) goes to a heap.
//! Popping takes the earlier of the two fronts, so the order is exactly a heap's.

use std::cmp::Reverse;
use std::collections::{BinaryHeap, VecDeque};
use std::time::Duration;

/// What the queue needs of an item: when it arrives, and a number that orders items
/// arriving at the same time (rising as items are pushed).
pub(super) trait Arrival {
    fn arrival(&self) -> (Duration, u64);
}

/// A heap entry: the item ordered by its arrival, earliest on top.
struct Early<T>(T);

impl<T: Arrival> Ord for Early<T> {
    fn cmp(&self, other: &Self) -> std::cmp::Ordering {
        Reverse(self.0.arrival()).cmp(&Reverse(other.0.arrival()))
    }
}
impl<T: Arrival> PartialOrd for Early<T> {
    fn partial_cmp(&self, other: &Self) -> Option<std::cmp::Ordering> {
        Some(self.cmp(other))
    }
}
impl<T: Arrival> PartialEq for Early<T> {
    fn eq(&self, other: &Self) -> bool {
        self.0.arrival() == other.0.arrival()
    }
}
impl<T: Arrival> Eq for Early<T> {}

/// Items by arrival.
pub(super) struct Queue<T> {
    in_order: VecDeque<T>,
    out_of_order: BinaryHeap<Early<T>>,
}

impl<T: Arrival> Queue<T> {
    pub(super) fn new() -> Self {
        Self {
            in_order: VecDeque::new(),
            out_of_order: BinaryHeap::new(),
        }
    }

    pub(super) fn push(&mut self, item: T) {
        let after_last = self
            .in_order
            .back()
            .is_none_or(|last| last.arrival() <= item.arrival());
        if after_last {
            self.in_order.push_back(item);
        } else {
            self.out_of_order.push(Early(item));
        }
    }

    /// When the next item arrives.
    pub(super) fn next_arrival(&self) -> Option<Duration> {
        self.front().map(|item| item.arrival().0)
    }

    /// The next item, if it arrives by `limit`.
    pub(super) fn pop_due(&mut self, limit: Duration) -> Option<T> {
        if self.next_arrival()? > limit {
            return None;
        }
        if self.heap_first() {
            self.out_of_order.pop().map(|early| early.0)
        } else {
            self.in_order.pop_front()
        }
    }

    pub(super) fn len(&self) -> usize {
        self.in_order.len() + self.out_of_order.len()
    }

    fn front(&self) -> Option<&T> {
        if self.heap_first() {
            self.out_of_order.peek().map(|early| &early.0)
        } else {
            self.in_order.front()
        }
    }

    /// Whether the heap's earliest comes before the FIFO's.
    fn heap_first(&self) -> bool {
        match (self.out_of_order.peek(), self.in_order.front()) {
            (Some(heap), Some(fifo)) => heap.0.arrival() < fifo.arrival(),
            (Some(_), None) => true,
            (None, _) => false,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use coop_core::random::SplitMix64;

    #[derive(Debug, Clone, Copy, PartialEq, Eq)]
    struct Item(Duration, u64);

    impl Arrival for Item {
        fn arrival(&self) -> (Duration, u64) {
            (self.0, self.1)
        }
    }

    #[test]
    fn pops_in_the_order_a_sort_gives() {
        let mut random = SplitMix64::new(7);
        let mut below = |n: usize| random.index(n) as u64;
        for round in 0..50 {
            let mut queue = Queue::new();
            let mut pushed = Vec::new();
            let mut popped = Vec::new();
            let mut now = 0;
            for order in 0..400u64 {
                // Mostly a fixed delay after a rising send time; now and then a jitter
                // that overtakes, and sometimes a pop in between.
                now += below(3);
                let jitter = if below(5) == 0 { below(9) } else { 4 };
                let item = Item(Duration::from_millis(now + jitter), order);
                pushed.push(item);
                queue.push(item);
                if below(4) == 0 {
                    popped.extend(queue.pop_due(Duration::from_millis(now)));
                }
            }
            while let Some(item) = queue.pop_due(Duration::MAX) {
                popped.push(item);
            }
            assert_eq!(queue.len(), 0);
            // What was popped early was due then, and nothing due earlier stayed behind.
            let mut expected = pushed.clone();
            expected.sort_by_key(Arrival::arrival);
            let mut sorted_pops = popped.clone();
            sorted_pops.sort_by_key(Arrival::arrival);
            assert_eq!(sorted_pops, expected, "round {round}: every item once");
            // Popped items never go back in time.
            assert!(
                popped.windows(2).all(|w| w[0].arrival() <= w[1].arrival()),
                "round {round}: {popped:?}"
            );
        }
    }

    #[test]
    fn an_item_not_yet_due_stays() {
        let mut queue = Queue::new();
        queue.push(Item(Duration::from_millis(5), 1));
        queue.push(Item(Duration::from_millis(3), 2));
        assert_eq!(queue.next_arrival(), Some(Duration::from_millis(3)));
        assert_eq!(
            queue.pop_due(Duration::from_millis(4)),
            Some(Item(Duration::from_millis(3), 2))
        );
        assert_eq!(queue.pop_due(Duration::from_millis(4)), None);
        assert_eq!(queue.len(), 1);
    }
}
