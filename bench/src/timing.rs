//! Timing without a harness: operations measured in interleaved rounds, so that a slow
//! moment of the machine falls on all of them alike.

use std::time::{Duration, Instant};

/// How long one call of `op` takes, roughly: calls it for about 10 ms.
fn estimate(op: &mut dyn FnMut()) -> Duration {
    op(); // warm up: caches, lazy allocations
    let start = Instant::now();
    let mut calls = 0u32;
    while start.elapsed() < Duration::from_millis(10) {
        op();
        calls += 1;
    }
    start.elapsed() / calls.max(1)
}

/// Nanoseconds per call of each of `ops`: in each of `rounds` rounds every op runs for
/// about `round` (its number of calls fixed beforehand), one after the other; the figure
/// is each op's median over the rounds.
pub(crate) fn interleaved(
    ops: &mut [&mut dyn FnMut()],
    rounds: usize,
    round: Duration,
) -> Vec<f64> {
    let calls: Vec<u32> = ops
        .iter_mut()
        .map(|op| {
            let each = estimate(*op).max(Duration::from_nanos(1));
            u32::try_from(round.as_nanos() / each.as_nanos())
                .unwrap_or(u32::MAX)
                .max(1)
        })
        .collect();
    let mut samples = vec![Vec::with_capacity(rounds); ops.len()];
    for _ in 0..rounds {
        for ((op, &calls), samples) in ops.iter_mut().zip(&calls).zip(&mut samples) {
            let start = Instant::now();
            for _ in 0..calls {
                op();
            }
            samples.push(start.elapsed().as_nanos() as f64 / f64::from(calls));
        }
    }
    samples.into_iter().map(median).collect()
}

/// The median of `values` (the mean of the middle two for an even count).
pub(crate) fn median(mut values: Vec<f64>) -> f64 {
    values.sort_by(f64::total_cmp);
    let n = values.len();
    match n {
        0 => f64::NAN,
        _ if n % 2 == 1 => values[n / 2],
        _ => (values[n / 2 - 1] + values[n / 2]) / 2.0,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_median_is_the_middle_value() {
        assert_eq!(median(vec![3.0, 1.0, 2.0]), 2.0);
        assert_eq!(median(vec![4.0, 1.0, 3.0, 2.0]), 2.5);
        assert!(median(Vec::new()).is_nan());
    }

    #[test]
    fn a_slower_operation_measures_slower() {
        let mut fast = || {
            std::hint::black_box((0..10u64).sum::<u64>());
        };
        let mut slow = || {
            std::hint::black_box((0..10_000u64).map(std::hint::black_box).sum::<u64>());
        };
        let times = interleaved(&mut [&mut fast, &mut slow], 3, Duration::from_millis(5));
        assert!(times[1] > 10.0 * times[0], "{times:?}");
    }
}
