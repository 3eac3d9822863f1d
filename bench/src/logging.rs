//! What a process with no `tracing` subscriber pays (see `coop::logging`): CAM
//! throughput of raw Zenoh and of coop in child processes of this command, one with no
//! subscriber and one with coop's, by turns. A subscriber, once set, cannot be taken out
//! of a process, and this machine's speed moves by more than the difference within
//! seconds: one process after the other, each in turn, is the comparison that holds.

use std::fmt::Write as _;
use std::process::Command;

use coop::Scope;

use crate::fixtures::{Error, cam, session_pair};
use crate::peers::{on_runtime, station};
use crate::runs::{RawPut, Subscribed, raw_throughput, typed_throughput};
use crate::timing::median;

/// The flag that makes this command one of the child processes: `--logging-child
/// none|coop MESSAGES`.
pub(crate) const CHILD_FLAG: &str = "--logging-child";

/// Pairs of child processes, the two kinds by turns.
const TURNS: usize = 5;

/// The two kinds of child, as named on their command line.
const KINDS: [&str; 2] = ["none", "coop"];

/// Runs the children by turns, each turn starting with the other kind than the last; the
/// figures of each kind, and the ratio of coop's subscriber to none in each turn.
pub(crate) fn run(messages: u64, quick: bool) -> Result<String, Error> {
    let turns = if quick { 2 } else { TURNS };
    let exe = std::env::current_exe()?;
    // rates[kind][way]: way 0 raw Zenoh, way 1 coop.
    let mut rates = [[Vec::new(), Vec::new()], [Vec::new(), Vec::new()]];
    for turn in 0..turns {
        for kind in [turn % 2, (turn + 1) % 2] {
            let output = Command::new(&exe)
                .args([CHILD_FLAG, KINDS[kind], &messages.to_string()])
                .output()?;
            if !output.status.success() {
                return Err(format!(
                    "the child with {} subscriber failed: {}",
                    KINDS[kind],
                    String::from_utf8_lossy(&output.stderr)
                )
                .into());
            }
            let [raw, typed] = parse_child(&String::from_utf8_lossy(&output.stdout))?;
            rates[kind][0].push(raw);
            rates[kind][1].push(typed);
        }
    }
    let mut out = String::new();
    let _ = writeln!(
        out,
        "CAM throughput in a process with no tracing subscriber, and in one with coop's (coop::logging: RUST_LOG, \
         default warn,\n  to stderr; the rest of this command runs with it): {turns} pairs of child processes by turns, \
         each timing two runs of\n  {messages} messages of each way (msg/s, the median; the ratio of each pair, median and range):\n  \
         {:<28} {:>10} {:>10}",
        "", "none", "coop's"
    );
    for (name, way) in [
        ("raw zenoh put → callback", 0),
        ("coop publish → on::<Cam>", 1),
    ] {
        let ratios: Vec<f64> = rates[1][way]
            .iter()
            .zip(&rates[0][way])
            .map(|(installed, none)| installed / none)
            .collect();
        let low = ratios.iter().copied().fold(f64::INFINITY, f64::min);
        let high = ratios.iter().copied().fold(0.0, f64::max);
        let _ = writeln!(
            out,
            "  {name:<28} {:>10.0} {:>10.0}   ratio {:.2}× ({low:.2}–{high:.2})",
            median(rates[0][way].clone()),
            median(rates[1][way].clone()),
            median(ratios)
        );
    }
    out.push('\n');
    Ok(out)
}

/// A child's two figures, from its one line `raw RATE coop RATE`.
fn parse_child(stdout: &str) -> Result<[f64; 2], Error> {
    let words: Vec<&str> = stdout.split_whitespace().collect();
    match words.as_slice() {
        ["raw", raw, "coop", typed] => Ok([raw.parse()?, typed.parse()?]),
        _ => Err(format!("a child printed {stdout:?}, not `raw RATE coop RATE`").into()),
    }
}

/// One child: with `kind` "coop", coop's subscriber installed first; then two sessions,
/// a run of each way unmeasured (the process's caches are cold), and two measured runs of
/// each, by turns. Prints the mean rate of each way.
pub(crate) fn child(kind: &str, messages: &str) -> Result<(), Error> {
    let n: u64 = messages.parse()?;
    match kind {
        "none" => {}
        "coop" => coop::logging::try_init()?,
        other => return Err(format!("no kind of child {other:?}: {KINDS:?}").into()),
    }
    let line = on_runtime(async move {
        let (a, b) = session_pair().await?;
        let receiver = station(&b, 2, 1, true).await?;
        let sender = station(&a, 7, 1, true).await?;
        let cam_size = coop::codec::Codec::encode(&coop::codec::Uper, &cam(7, 0)).len();
        let mut rates = [0.0; 2];
        for run in 0..3 {
            let raw = raw_throughput(&a, &b, cam_size, n, run, RawPut::Vec, Subscribed::Exact);
            let raw = raw.await?.rate;
            let typed = typed_throughput(&sender, &receiver, n, false, Scope::Station(sender.id()));
            let typed = typed.await?.rate;
            if run > 0 {
                rates[0] += raw / 2.0;
                rates[1] += typed / 2.0;
            }
        }
        Ok(format!("raw {:.0} coop {:.0}", rates[0], rates[1]))
    })?;
    println!("{line}");
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_child_s_line_is_read_and_anything_else_refused() {
        assert_eq!(
            parse_child("raw 2000000 coop 1900000\n").unwrap(),
            [2e6, 1.9e6]
        );
        assert!(parse_child("raw 2000000\n").is_err());
        assert!(parse_child("raw fast coop 1\n").is_err());
    }
}
