//! The CPU time of this process's threads, read from Linux's scheduler statistics
//! (`/proc/self/task/*/schedstat`, nanoseconds on the CPU): what each thread of the two
//! sessions spent on a run, so that a throughput can be set against the CPU it took.

use std::collections::BTreeMap;
use std::time::Instant;

use crate::timing::median;

/// Each live thread's CPU time so far, by thread id, with its name.
#[derive(Debug, Clone)]
pub(crate) struct Snapshot {
    taken: Instant,
    threads: BTreeMap<u32, (String, u64)>,
}

impl Snapshot {
    /// Reads every thread of the process; a thread that ends while it reads is left out.
    pub(crate) fn now() -> std::io::Result<Self> {
        let mut threads = BTreeMap::new();
        for entry in std::fs::read_dir("/proc/self/task")? {
            let entry = entry?;
            let Some(id) = entry.file_name().to_str().and_then(|id| id.parse().ok()) else {
                continue;
            };
            let (Ok(stat), Ok(name)) = (
                std::fs::read_to_string(entry.path().join("schedstat")),
                std::fs::read_to_string(entry.path().join("comm")),
            ) else {
                continue;
            };
            let Some(ns) = stat
                .split_whitespace()
                .next()
                .and_then(|ns| ns.parse().ok())
            else {
                continue;
            };
            // The main thread is named after the executable; it is called `main` here.
            let name = if id == std::process::id() {
                "main".to_owned()
            } else {
                name.trim().to_owned()
            };
            threads.insert(id, (name, ns));
        }
        Ok(Self {
            taken: Instant::now(),
            threads,
        })
    }

    /// The CPU time each kind of thread spent since `earlier`, in nanoseconds, by name
    /// with its digits taken out (Zenoh's `rx-0` and `rx-1` are both `rx-`), and the wall
    /// time between the two.
    pub(crate) fn since(&self, earlier: &Self) -> Usage {
        let mut by_kind = BTreeMap::new();
        for (id, (name, ns)) in &self.threads {
            let before = earlier.threads.get(id).map_or(0, |(_, ns)| *ns);
            let kind: String = name.chars().filter(|c| !c.is_ascii_digit()).collect();
            *by_kind.entry(kind).or_insert(0) += ns.saturating_sub(before);
        }
        Usage {
            wall_ns: self.taken.duration_since(earlier.taken).as_nanos() as u64,
            by_kind,
        }
    }
}

/// CPU time spent over a stretch of wall time.
#[derive(Debug, Clone, Default)]
pub(crate) struct Usage {
    pub(crate) wall_ns: u64,
    pub(crate) by_kind: BTreeMap<String, u64>,
}

impl Usage {
    /// All threads' CPU time.
    pub(crate) fn total_ns(&self) -> u64 {
        self.by_kind.values().sum()
    }
}

/// What a thread of each kind does here, for the table's rows.
fn role(kind: &str) -> &str {
    match kind {
        "main" => "main: the publishing loop",
        "rx-" => "zenoh rx-*: reception, callbacks",
        "tx-" => "zenoh tx-*: transmission",
        other => other,
    }
}

/// A table of the CPU time per message on each kind of thread, the median over rounds of
/// `n` messages each, `of` against `reference` (rounds in the same order).
pub(crate) fn table(of: &[Usage], reference: &[Usage], n: u64, names: (&str, &str)) -> String {
    use std::fmt::Write as _;
    let per_message = |runs: &[Usage], ns: &dyn Fn(&Usage) -> u64| {
        median(runs.iter().map(|run| ns(run) as f64 / n as f64).collect())
    };
    let mut kinds: Vec<&String> = of
        .iter()
        .chain(reference)
        .flat_map(|run| run.by_kind.keys())
        .collect();
    kinds.sort();
    kinds.dedup();
    let mut rows: Vec<(String, f64, f64)> = Vec::new();
    for kind in kinds {
        let ns = |run: &Usage| run.by_kind.get(kind).copied().unwrap_or(0);
        let (theirs, ours) = (per_message(reference, &ns), per_message(of, &ns));
        // Threads that do nothing per message (the runtime's, Zenoh's acceptor) are left out.
        if theirs >= 1.0 || ours >= 1.0 {
            rows.push((role(kind).to_owned(), theirs, ours));
        }
    }
    rows.push((
        "all threads".to_owned(),
        per_message(reference, &Usage::total_ns),
        per_message(of, &Usage::total_ns),
    ));
    rows.push((
        "wall time".to_owned(),
        per_message(reference, &|run| run.wall_ns),
        per_message(of, &|run| run.wall_ns),
    ));
    let mut out = String::new();
    let _ = writeln!(
        out,
        "    {:<34} {:>9} {:>9} {:>9}",
        "thread", names.1, names.0, "the gap"
    );
    for (name, theirs, ours) in rows {
        let _ = writeln!(
            out,
            "    {name:<34} {theirs:>9.0} {ours:>9.0} {:>+9.0}",
            ours - theirs
        );
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::time::Duration;

    #[test]
    fn a_busy_thread_shows_its_time_under_its_name_without_digits() {
        let before = Snapshot::now().unwrap();
        let spinner = std::thread::Builder::new()
            .name("spin-7".to_owned())
            .spawn(|| {
                // Spins until the kernel has counted 50 ms of CPU for this thread, however
                // busy the machine is.
                let own = || -> u64 {
                    let stat = std::fs::read_to_string("/proc/thread-self/schedstat").unwrap();
                    stat.split_whitespace().next().unwrap().parse().unwrap()
                };
                let (start, deadline) = (own(), Instant::now() + Duration::from_secs(20));
                while own() < start + 50_000_000 && Instant::now() < deadline {
                    for _ in 0..10_000 {
                        std::hint::black_box(0u64);
                    }
                }
                // Read before the thread ends: an ended thread is no longer listed.
                Snapshot::now().unwrap()
            })
            .unwrap();
        let after = spinner.join().unwrap();
        let usage = after.since(&before);
        let spun = usage.by_kind.get("spin-").copied().unwrap_or(0);
        assert!(spun >= 50_000_000, "{usage:?}");
        assert!(spun <= usage.wall_ns, "{usage:?}");
        assert!(usage.total_ns() >= spun);
    }

    #[test]
    fn the_table_gives_each_thread_per_message_and_the_gap() {
        let run = |main, rx, wall| Usage {
            wall_ns: wall,
            by_kind: [
                ("main".to_owned(), main),
                ("rx-".to_owned(), rx),
                ("acc-".to_owned(), 0),
            ]
            .into_iter()
            .collect(),
        };
        // Two rounds of 1 000 messages each. The medians, raw and coop: main 300 and 350 ns,
        // rx 300 and 390 ns, walls 410 and 460 ns.
        let raw = [
            run(300_000, 290_000, 400_000),
            run(300_000, 310_000, 420_000),
        ];
        let coop = [
            run(350_000, 380_000, 450_000),
            run(350_000, 400_000, 470_000),
        ];
        let table = table(&coop, &raw, 1_000, ("coop", "raw"));
        let rows: Vec<Vec<&str>> = table
            .lines()
            .map(|line| line.split_whitespace().collect())
            .collect();
        assert_eq!(rows[0], ["thread", "raw", "coop", "the", "gap"]);
        assert_eq!(
            rows[1],
            ["main:", "the", "publishing", "loop", "300", "350", "+50"]
        );
        assert_eq!(
            rows[2],
            [
                "zenoh",
                "rx-*:",
                "reception,",
                "callbacks",
                "300",
                "390",
                "+90"
            ]
        );
        assert_eq!(rows[3], ["all", "threads", "600", "740", "+140"]);
        assert_eq!(rows[4], ["wall", "time", "410", "460", "+50"]);
        assert_eq!(rows.len(), 5, "the idle acceptor is left out: {table}");
    }
}
