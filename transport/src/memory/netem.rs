//! The network emulator of the memory bus: what happens to one message on one link, drawn
//! from a seeded generator so that a run can be replayed exactly.

use std::time::Duration;

use coop_core::random::SplitMix64;

/// How a link treats messages, after Linux `netem`: a delay, losses, duplicates and
/// reordering. The default is a perfect link (no delay, nothing lost).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Netem {
    /// Fixed one-way delay.
    pub latency: Duration,
    /// Extra delay drawn uniformly from `0..=jitter` per message; later messages may
    /// overtake earlier ones, as on a real network.
    pub jitter: Duration,
    /// Which messages are lost.
    pub loss: Loss,
    /// Probability that a message arrives twice (the copy with its own delay).
    pub duplicate: f64,
    /// Probability that a message is held back by `reorder_delay`, so that the ones sent
    /// after it arrive first.
    pub reorder: f64,
    /// How long a reordered message is held back.
    pub reorder_delay: Duration,
}

/// The loss model of a link.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub enum Loss {
    /// Nothing lost.
    #[default]
    None,
    /// Each message lost independently with this probability.
    Random(f64),
    /// Bursty loss, the Gilbert–Elliott two-state chain: the link moves between a good and a
    /// bad state before each message and loses it with the state's probability. The mean
    /// loss rate is `(r·loss_good + p·loss_bad) / (p + r)`, the mean burst (time in the bad
    /// state) `1 / r` messages.
    GilbertElliott {
        /// p: probability of going from good to bad.
        good_to_bad: f64,
        /// r: probability of going from bad to good.
        bad_to_good: f64,
        /// Loss probability in the good state (often 0).
        loss_good: f64,
        /// Loss probability in the bad state (often 1).
        loss_bad: f64,
    },
}

impl Loss {
    /// The long-run fraction of messages lost.
    pub fn mean_rate(&self) -> f64 {
        match *self {
            Self::None => 0.0,
            Self::Random(p) => p,
            Self::GilbertElliott {
                good_to_bad: p,
                bad_to_good: r,
                loss_good,
                loss_bad,
            } => {
                if p + r == 0.0 {
                    loss_good // never leaves the good state it starts in
                } else {
                    (r * loss_good + p * loss_bad) / (p + r)
                }
            }
        }
    }
}

/// Why a [`Netem`] is refused.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("netem {field} = {value}: a probability lies in 0..=1")]
pub struct NetemError {
    /// The field.
    pub field: &'static str,
    /// Its value.
    pub value: f64,
}

impl Fate {
    pub(crate) fn delays(&self) -> &[Duration] {
        &self.copies[..self.arriving]
    }
}

impl Netem {
    /// A link with this fixed delay and nothing else.
    pub fn delay(latency: Duration) -> Self {
        Self {
            latency,
            ..Self::default()
        }
    }

    /// Checks that every probability is one.
    pub fn validate(&self) -> Result<(), NetemError> {
        let mut fields = vec![("duplicate", self.duplicate), ("reorder", self.reorder)];
        match self.loss {
            Loss::None => {}
            Loss::Random(p) => fields.push(("loss", p)),
            Loss::GilbertElliott {
                good_to_bad,
                bad_to_good,
                loss_good,
                loss_bad,
            } => fields.extend([
                ("good_to_bad", good_to_bad),
                ("bad_to_good", bad_to_good),
                ("loss_good", loss_good),
                ("loss_bad", loss_bad),
            ]),
        }
        match fields.into_iter().find(|(_, p)| !(0.0..=1.0).contains(p)) {
            Some((field, value)) => Err(NetemError { field, value }),
            None => Ok(()),
        }
    }
}

/// The state of one directed link: the Gilbert–Elliott state.
#[derive(Debug, Clone, Copy, Default)]
pub(crate) struct LinkState {
    bad: bool,
}

/// What the emulator decided for one message on one link: the delays of the copies that
/// arrive (none if lost), as [`Fate::delays`].
#[derive(Debug, Default)]
pub(crate) struct Fate {
    copies: [Duration; 2],
    arriving: usize,
}

impl Netem {
    /// Draws the fate of one message from the bus's generator: the same seed and the same
    /// sequence of messages give the same fates.
    pub(crate) fn fate(&self, link: &mut LinkState, rng: &mut SplitMix64) -> Fate {
        let lost = match self.loss {
            Loss::None => false,
            Loss::Random(p) => rng.chance(p),
            Loss::GilbertElliott {
                good_to_bad,
                bad_to_good,
                loss_good,
                loss_bad,
            } => {
                let flip = if link.bad { bad_to_good } else { good_to_bad };
                if rng.chance(flip) {
                    link.bad = !link.bad;
                }
                rng.chance(if link.bad { loss_bad } else { loss_good })
            }
        };
        let copies = if rng.chance(self.duplicate) { 2 } else { 1 };
        let mut fate = Fate::default();
        for copy in &mut fate.copies[..copies] {
            let mut delay = self.latency + rng.up_to(self.jitter);
            if rng.chance(self.reorder) {
                delay += self.reorder_delay;
            }
            *copy = delay;
        }
        fate.arriving = if lost { 0 } else { copies };
        fate
    }

    /// Whether a link's fate depends on its past (bursts of loss): only then has it a
    /// [`LinkState`] to keep.
    pub(crate) fn has_state(&self) -> bool {
        matches!(self.loss, Loss::GilbertElliott { .. })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn probabilities_outside_zero_one_are_refused() {
        let bad = Netem {
            loss: Loss::Random(1.5),
            ..Netem::default()
        };
        assert_eq!(
            bad.validate(),
            Err(NetemError {
                field: "loss",
                value: 1.5
            })
        );
        let nan = Netem {
            duplicate: f64::NAN,
            ..Netem::default()
        };
        assert_eq!(nan.validate().map_err(|e| e.field), Err("duplicate"));
        assert!(Netem::default().validate().is_ok());
    }

    #[test]
    fn the_gilbert_elliott_mean_is_the_stationary_mix() {
        let loss = Loss::GilbertElliott {
            good_to_bad: 0.01,
            bad_to_good: 0.09,
            loss_good: 0.0,
            loss_bad: 1.0,
        };
        assert!((loss.mean_rate() - 0.1).abs() < 1e-12);
    }
}
