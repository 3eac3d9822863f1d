//! The CPU time of this process's threads, read from Linux's scheduler statistics
//! (`/proc/self/task/*/schedstat`, nanoseconds on the CPU and nanoseconds ready to run but
//! waiting for a CPU): what each thread of the two sessions spent on a run, so that a
//! throughput can be set against the CPU it took.

use std::collections::BTreeMap;
use std::time::Instant;

use crate::timing::median;

/// Each live thread's CPU time so far, by thread id, with its name.
#[derive(Debug, Clone)]
pub(crate) struct Snapshot {
    taken: Instant,
    /// By thread id: its name, its time on the CPU and its time waiting for one.
    threads: BTreeMap<u32, (String, u64, u64)>,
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
            let mut fields = stat.split_whitespace().map(str::parse);
            let (Some(Ok(ns)), Some(Ok(waited))) = (fields.next(), fields.next()) else {
                continue;
            };
            // The main thread is named after the executable; it is called `main` here.
            let name = if id == std::process::id() {
                "main".to_owned()
            } else {
                name.trim().to_owned()
            };
            threads.insert(id, (name, ns, waited));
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
        let (mut by_kind, mut waited_ns) = (BTreeMap::new(), 0);
        for (id, (name, ns, waited)) in &self.threads {
            let (ns_before, waited_before) = earlier
                .threads
                .get(id)
                .map_or((0, 0), |(_, ns, waited)| (*ns, *waited));
            let kind: String = name.chars().filter(|c| !c.is_ascii_digit()).collect();
            *by_kind.entry(kind).or_insert(0) += ns.saturating_sub(ns_before);
            waited_ns += waited.saturating_sub(waited_before);
        }
        Usage {
            wall_ns: self.taken.duration_since(earlier.taken).as_nanos() as u64,
            by_kind,
            waited_ns,
        }
    }
}

/// CPU time spent over a stretch of wall time.
#[derive(Debug, Clone, Default)]
pub(crate) struct Usage {
    pub(crate) wall_ns: u64,
    pub(crate) by_kind: BTreeMap<String, u64>,
    /// All threads' time ready to run but waiting for a CPU (woken, not yet running).
    pub(crate) waited_ns: u64,
}

impl Usage {
    /// All threads' CPU time.
    pub(crate) fn total_ns(&self) -> u64 {
        self.by_kind.values().sum()
    }

    /// Adds `other`'s times to these (another stretch of the same run).
    pub(crate) fn add(&mut self, other: &Self) {
        self.wall_ns += other.wall_ns;
        for (kind, ns) in &other.by_kind {
            *self.by_kind.entry(kind.clone()).or_insert(0) += ns;
        }
        self.waited_ns += other.waited_ns;
    }
}

/// The whole machine's CPU time so far, from the first line of `/proc/stat`, so that a run
/// can tell how much of the machine others took while it ran (a ratio measured while
/// another process competed for the two CPUs says little of coop).
#[derive(Debug, Clone, Copy)]
pub(crate) struct Machine {
    /// Ticks of every CPU running anything, in user or kernel mode, but stolen ones.
    busy: u64,
    /// Ticks in which the hypervisor ran something else on this machine's CPUs.
    stolen: u64,
}

/// Linux counts `/proc/stat` in USER_HZ ticks, 100 a second on every architecture it
/// exports to user space.
const NS_PER_TICK: u64 = 10_000_000;

impl Machine {
    pub(crate) fn now() -> std::io::Result<Self> {
        let stat = std::fs::read_to_string("/proc/stat")?;
        let bad = || std::io::Error::new(std::io::ErrorKind::InvalidData, "/proc/stat");
        let line = stat
            .lines()
            .next()
            .filter(|line| line.starts_with("cpu "))
            .ok_or_else(bad)?;
        let ticks: Vec<u64> = line
            .split_whitespace()
            .skip(1)
            .map(str::parse)
            .collect::<Result<_, _>>()
            .map_err(|_| bad())?;
        // user nice system idle iowait irq softirq steal (guest time is within user's).
        let [user, nice, system, _idle, _iowait, irq, softirq, steal, ..] = ticks[..] else {
            return Err(bad());
        };
        Ok(Self {
            busy: user + nice + system + irq + softirq,
            stolen: steal,
        })
    }

    /// The busy and the stolen CPU time since `earlier`, in nanoseconds.
    pub(crate) fn since(&self, earlier: &Self) -> (u64, u64) {
        (
            self.busy.saturating_sub(earlier.busy) * NS_PER_TICK,
            self.stolen.saturating_sub(earlier.stolen) * NS_PER_TICK,
        )
    }
}

/// How the machine's CPUs were shared over stretches of a run: this process, everything
/// else, and the hypervisor's stolen time, added up over the stretches.
#[derive(Debug, Clone, Copy, Default)]
pub(crate) struct Shares {
    wall_ns: u64,
    process_ns: u64,
    others_ns: u64,
    stolen_ns: u64,
}

impl Shares {
    /// One stretch: the machine's `busy` and `stolen` time over it, and the process's use.
    pub(crate) fn add(&mut self, busy: u64, stolen: u64, process: &Usage) {
        self.wall_ns += process.wall_ns;
        self.process_ns += process.total_ns();
        self.others_ns += busy.saturating_sub(process.total_ns());
        self.stolen_ns += stolen;
    }
}

impl std::fmt::Display for Shares {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        let cpus = |ns: u64| ns as f64 / self.wall_ns.max(1) as f64;
        write!(
            f,
            "the CPUs while the pairs ran (/proc/stat, 10 ms ticks): this process {:.2}, everything else {:.2}, \
             stolen by the hypervisor {:.2}",
            cpus(self.process_ns),
            cpus(self.others_ns),
            cpus(self.stolen_ns)
        )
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
    use std::sync::Arc;
    use std::time::Duration;

    /// Spins until the kernel has counted `ns` of CPU for this thread, however busy the
    /// machine is (for 20 s at most).
    fn spin_for(ns: u64) {
        let own = || -> u64 {
            let stat = std::fs::read_to_string("/proc/thread-self/schedstat").unwrap();
            stat.split_whitespace().next().unwrap().parse().unwrap()
        };
        let (start, deadline) = (own(), Instant::now() + Duration::from_secs(20));
        while own() < start + ns && Instant::now() < deadline {
            for _ in 0..10_000 {
                std::hint::black_box(0u64);
            }
        }
    }

    #[test]
    fn a_busy_thread_shows_its_time_under_its_name_without_digits() {
        let before = Snapshot::now().unwrap();
        let spinner = std::thread::Builder::new()
            .name("spin-7".to_owned())
            .spawn(|| {
                spin_for(50_000_000);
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
    fn the_machine_counts_at_least_the_cpu_time_this_process_spent() {
        let cpus = std::thread::available_parallelism().map_or(1, |n| n.get()) as u64;
        let (machine, process) = (Machine::now().unwrap(), Snapshot::now().unwrap());
        spin_for(200_000_000);
        let (busy, stolen) = Machine::now().unwrap().since(&machine);
        let usage = Snapshot::now().unwrap().since(&process);
        let spent = usage.total_ns();
        // The machine's ticks are 10 ms each, the process's nanoseconds exact: within two
        // ticks a CPU, the machine ran at least what this process ran, and no more than its
        // CPUs could in the time.
        let slack = 2 * cpus * NS_PER_TICK;
        assert!(spent >= 200_000_000, "{spent}");
        assert!(
            busy + slack >= spent,
            "busy {busy} < this process's {spent}"
        );
        assert!(
            busy + stolen <= cpus * usage.wall_ns + slack,
            "busy {busy} and stolen {stolen} in {} ns on {cpus} CPUs",
            usage.wall_ns
        );
    }

    #[test]
    fn threads_that_outnumber_the_cpus_show_time_waiting_for_one() {
        let cpus = std::thread::available_parallelism().map_or(1, |n| n.get());
        let before = Snapshot::now().unwrap();
        // One spinner more than there are CPUs, each until the kernel has counted 30 ms of
        // CPU for it: for a while at least one of them is ready to run with no CPU free.
        // Each then waits, alive but not runnable, until the process has been read.
        let (done, spun) = std::sync::mpsc::channel();
        let release = Arc::new(std::sync::Barrier::new(cpus + 2));
        let spinners: Vec<_> = (0..=cpus)
            .map(|_| {
                let (done, release) = (done.clone(), Arc::clone(&release));
                std::thread::spawn(move || {
                    spin_for(30_000_000);
                    done.send(()).unwrap();
                    release.wait();
                })
            })
            .collect();
        for _ in 0..=cpus {
            spun.recv().unwrap();
        }
        let usage = Snapshot::now().unwrap().since(&before);
        release.wait();
        spinners.into_iter().for_each(|s| s.join().unwrap());
        assert!(usage.waited_ns > 0, "{usage:?}");
        assert!(
            usage.waited_ns <= (cpus as u64 + 2) * usage.wall_ns,
            "{usage:?}"
        );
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
            waited_ns: 0,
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
