//! Which sequence numbers of one signer's session were already accepted: the newest, and
//! a window of the 64 before it (the anti-replay window of IPsec, RFC 4303 §3.4.3).
//!
//! A window, not "newer than the last": messages of one sender travel on different
//! priorities (an MCM overtakes a CAM sent just before it), so a little reordering is
//! normal and must not cost the overtaken message. Sequence numbers wrap: `a` is after `b`
//! when `a - b`, modulo 2³², is below 2³¹ (serial number arithmetic, RFC 1982).

/// How far behind the newest a sequence number may be and still be accepted once.
pub const WINDOW: u32 = 64;

/// Why a sequence number is refused.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) enum Replay {
    /// It was accepted before.
    Duplicate,
    /// It is further behind the newest than the window reaches.
    TooOld {
        /// The newest accepted.
        newest: u32,
    },
}

/// The accepted sequence numbers of one session.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) struct ReplayWindow {
    newest: u32,
    /// Bit `i`: `newest - i` was accepted (bit 0, `newest` itself, always is).
    seen: u64,
}

impl ReplayWindow {
    /// A window that has accepted `first`.
    pub(crate) const fn starting_at(first: u32) -> Self {
        Self {
            newest: first,
            seen: 1,
        }
    }

    /// Whether `sequence` would be accepted, without accepting it.
    pub(crate) fn check(&self, sequence: u32) -> Result<(), Replay> {
        let ahead = sequence.wrapping_sub(self.newest);
        if ahead != 0 && ahead < 1 << 31 {
            return Ok(());
        }
        let behind = self.newest.wrapping_sub(sequence);
        if behind >= WINDOW {
            return Err(Replay::TooOld {
                newest: self.newest,
            });
        }
        if self.seen & (1 << behind) != 0 {
            return Err(Replay::Duplicate);
        }
        Ok(())
    }

    /// Accepts `sequence`, or says why not.
    pub(crate) fn accept(&mut self, sequence: u32) -> Result<(), Replay> {
        self.check(sequence)?;
        let ahead = sequence.wrapping_sub(self.newest);
        if ahead != 0 && ahead < 1 << 31 {
            self.seen = if ahead >= WINDOW {
                1
            } else {
                (self.seen << ahead) | 1
            };
            self.newest = sequence;
        } else {
            self.seen |= 1 << self.newest.wrapping_sub(sequence);
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;
    use std::collections::BTreeSet;

    #[test]
    fn newer_numbers_pass_once_and_across_the_wrap() {
        let mut window = ReplayWindow::starting_at(u32::MAX - 1);
        assert_eq!(window.accept(u32::MAX - 1), Err(Replay::Duplicate));
        assert_eq!(window.accept(u32::MAX), Ok(()));
        assert_eq!(window.accept(0), Ok(()), "0 comes after u32::MAX");
        assert_eq!(window.accept(1), Ok(()));
        assert_eq!(window.accept(u32::MAX), Err(Replay::Duplicate));
        assert_eq!(window.accept(0), Err(Replay::Duplicate));
    }

    #[test]
    fn a_late_number_passes_once_inside_the_window_never_outside() {
        let mut window = ReplayWindow::starting_at(100);
        assert_eq!(window.accept(200), Ok(()));
        assert_eq!(window.accept(137), Ok(()), "63 behind: inside");
        assert_eq!(window.accept(137), Err(Replay::Duplicate));
        assert_eq!(window.accept(136), Err(Replay::TooOld { newest: 200 }));
        assert_eq!(window.accept(100), Err(Replay::TooOld { newest: 200 }));
        // Half the number space behind is behind, not ahead.
        assert_eq!(
            window.accept(200u32.wrapping_add(1 << 31)),
            Err(Replay::TooOld { newest: 200 })
        );
    }

    /// The window against a plain model: a set of everything accepted and the newest.
    fn model_accepts(accepted: &BTreeSet<u64>, newest: u64, sequence: u64) -> bool {
        !accepted.contains(&sequence) && sequence + u64::from(WINDOW) > newest
    }

    proptest! {
        /// Numbers near a rising front (as a sender's are, a little reordered and
        /// sometimes repeated), across the wrap: the window accepts exactly what the model
        /// does.
        #[test]
        fn agrees_with_a_set_of_everything_accepted(
            start in any::<u32>(),
            steps in proptest::collection::vec((0u64..4, 0u64..80), 1..300),
        ) {
            let mut window = ReplayWindow::starting_at(start);
            let mut accepted = BTreeSet::from([0u64]);
            let (mut front, mut newest) = (0u64, 0u64);
            for (advance, back) in steps {
                front += advance;
                let sequence = front.saturating_sub(back);
                // The numbers as they travel: offset and wrapped.
                let wire = start.wrapping_add(sequence as u32);
                let expected = model_accepts(&accepted, newest, sequence);
                prop_assert_eq!(window.accept(wire).is_ok(), expected, "{} behind {}", sequence, newest);
                if expected {
                    accepted.insert(sequence);
                    newest = newest.max(sequence);
                }
            }
        }
    }
}
