//! `coop sim`: runs a scenario under each policy asked for, on the virtual clock, and
//! prints one line per (policy, seed).

use std::io::Write;
use std::path::PathBuf;
use std::time::Duration;

use clap::{Args, ValueEnum};
use coop::codec::CodecId;
use coop::transport::memory::{Loss, Netem};
use coop_sim::report::{EmulatedNetwork, Report, RunReport};
#[cfg(feature = "zenoh")]
use coop_sim::run_live;
use coop_sim::{Partition, SimOptions, SimPolicy, run_watched, scenario};

use super::{CliError, codec_of};

/// Without Zenoh there are no live peers.
#[cfg(not(feature = "zenoh"))]
async fn run_live(
    _: &coop_sim::scenario::Scenario,
    _: SimPolicy,
    _: &SimOptions,
    _: impl FnMut(f64),
) -> Result<RunReport, coop_sim::SimError> {
    Err(coop_sim::SimError::Live(
        "this build has no Zenoh (feature `zenoh`)".to_owned(),
    ))
}

#[derive(Debug, Args)]
pub(super) struct SimArgs {
    /// The scenario: built in (bahnes, crossroads, deadlock, obstacles, blind-corners,
    /// grid) or a JSON file (docs/sim.md).
    #[arg(default_value = "bahnes")]
    scenario: String,
    /// How many robots, for the scenarios that let it vary (bahnes, grid; the first N
    /// of crossroads and deadlock).
    #[arg(long)]
    robots: Option<usize>,
    /// The first seed: it drives the network emulator and where goods are scattered.
    #[arg(long, default_value_t = 1)]
    seed: u64,
    /// How many seeds, from --seed on.
    #[arg(long, default_value_t = 1)]
    seeds: u64,
    /// Who decides at intersections; `all` compares the two baselines (sensors only, and V2X awareness without negotiation) and every policy.
    #[arg(long, value_enum, default_value = "all")]
    policy: PolicyArg,
    /// The probability that a message is lost on a link, 0 to 1 (with --burst, the mean).
    #[arg(long, default_value_t = 0.0)]
    loss: f64,
    /// Losses come in bursts of this many messages on average (the Gilbert–Elliott chain,
    /// per link), at the mean rate --loss.
    #[arg(long)]
    burst: Option<f64>,
    /// Cut one robot off from every other station: ROBOT:FROM-UNTIL, the robot counted
    /// from 0 and the times in simulated seconds (e.g. 0:20-40).
    #[arg(long, value_parser = parse_partition)]
    partition: Option<Partition>,
    /// One-way latency of every link, ms.
    #[arg(long, default_value_t = DEFAULT_LATENCY)]
    latency: u64,
    /// The longest a run may last, simulated seconds.
    #[arg(long, default_value_t = 120)]
    duration: u64,
    /// The wire codec: uper, bincode, json or cdr.
    #[arg(long, default_value = "uper")]
    codec: CodecId,
    /// Where `report.json` goes.
    #[arg(long, default_value = "target/coop-sim")]
    out: PathBuf,
    /// Tiles of this many metres for CAM and CPM, robots hearing those round them; 0:
    /// everyone hears the whole site. Default: the scenario's (grid: 10; others: 0).
    #[arg(long)]
    tiles: Option<u32>,
    /// Every robot a real Zenoh peer on 127.0.0.1, on the wall clock (the network is the
    /// machine's: --loss and --latency do not apply).
    #[arg(long)]
    live: bool,
    /// Every station signs what it sends and hears only signed messages of the run's
    /// stations (Ed25519, keys made up for the run; docs/security.md): byte counts are
    /// then those of signed messages.
    #[arg(long)]
    secure: bool,
}

const DEFAULT_LATENCY: u64 = 2;

#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
enum PolicyArg {
    /// Sensors only: robots send and hear nothing.
    None,
    /// V2X awareness (CAM, CPM, DENM) without negotiating intersections.
    Aware,
    /// Strong cooperation: every vehicle accepts unless granted or inside.
    Strong,
    /// A supervisor beacon grants each intersection.
    Supervisor,
    /// The priority rules: task priority, urgency, then station id.
    Priority,
    /// Every one of these, the baselines first.
    All,
}

impl PolicyArg {
    fn policies(self) -> Vec<SimPolicy> {
        match self {
            Self::None => vec![SimPolicy::None],
            Self::Aware => vec![SimPolicy::Aware],
            Self::Strong => vec![SimPolicy::Strong],
            Self::Supervisor => vec![SimPolicy::Supervisor],
            Self::Priority => vec![SimPolicy::Priority],
            Self::All => vec![
                SimPolicy::None,
                SimPolicy::Aware,
                SimPolicy::Strong,
                SimPolicy::Supervisor,
                SimPolicy::Priority,
            ],
        }
    }
}

pub(super) fn run_command(args: &SimArgs, mut out: impl Write) -> Result<(), CliError> {
    codec_of(args.codec)?;
    // A file if there is one by that name (or it looks like one), else a built-in.
    let path = std::path::Path::new(&args.scenario);
    let mut scenario = if path.exists() || args.scenario.ends_with(".json") {
        if args.robots.is_some() {
            return Err(CliError::Sim(
                "--robots is for built-in scenarios; a file lists its robots".to_owned(),
            ));
        }
        coop_sim::scenario::file::load(path).map_err(|error| CliError::Sim(error.to_string()))?
    } else {
        scenario::by_name(&args.scenario, args.robots)
            .map_err(|error| CliError::Sim(error.to_string()))?
    };
    if !(0.0..=1.0).contains(&args.loss) || args.seeds == 0 || args.duration == 0 {
        return Err(CliError::Sim(
            "--loss must be within 0..=1, --seeds and --duration above 0".to_owned(),
        ));
    }
    match args.tiles {
        Some(0) => scenario.tiling = None,
        Some(size) => {
            scenario.tiling = Some(
                coop::keys::Tiling::new(size).map_err(|error| CliError::Sim(error.to_string()))?,
            );
        }
        None => {}
    }
    let emulated = args.loss > 0.0
        || args.latency != DEFAULT_LATENCY
        || args.burst.is_some()
        || args.partition.is_some();
    if args.live && emulated {
        return Err(CliError::Sim(
            "--live runs on the real loopback network: --loss, --burst, --latency and --partition are for the emulated one"
                .to_owned(),
        ));
    }
    let netem = Netem {
        loss: loss_model(args.loss, args.burst)?,
        ..Netem::delay(Duration::from_millis(args.latency))
    };
    let network = (!args.live).then_some(EmulatedNetwork {
        loss: args.loss,
        burst: args.burst,
        latency_ms: args.latency,
        partition: args.partition,
    });
    let mut report = Report::new(&scenario, args.live, args.secure, network);
    // Zenoh sessions want worker threads; the virtual clock runs on this one.
    let runtime = if args.live {
        tokio::runtime::Builder::new_multi_thread()
            .enable_all()
            .build()
    } else {
        tokio::runtime::Builder::new_current_thread().build()
    }
    .map_err(CliError::Io)?;
    writeln!(
        out,
        "{:<10} {:>5} {:>10} {:>7} {:>5} {:>7} {:>10} {:>9} {:>8} {:>10} {:>6} {:>7} {:>9} {:>9} {:>9}",
        "policy",
        "seed",
        "collisions",
        "e-stops",
        "near",
        "closest",
        "violations",
        "deadlocks",
        "missions",
        "mean wait",
        "stops",
        "passed",
        "messages",
        "bytes",
        "time"
    )?;
    for policy in args.policy.policies() {
        for seed in args.seed..args.seed.saturating_add(args.seeds) {
            let options = SimOptions {
                seed,
                netem,
                duration: Duration::from_secs(args.duration),
                codec: args.codec,
                secure: args.secure,
                partition: args.partition,
                ..SimOptions::default()
            };
            let label = format!(
                "{} {} seed {seed}",
                scenario.name,
                format!("{policy:?}").to_lowercase()
            );
            let mut bar = Progress::new(label);
            let watch = |done| bar.show(done);
            let run = if args.live {
                runtime.block_on(run_live(&scenario, policy, &options, watch))
            } else {
                runtime.block_on(run_watched(&scenario, policy, &options, watch))
            }
            .map_err(|error| CliError::Sim(error.to_string()))?;
            bar.clear();
            write_line(&mut out, &run)?;
            report.add(&scenario, &run, seed == args.seed);
        }
    }
    let path = report.write(&args.out)?;
    writeln!(
        out,
        "report: {} and {} picture(s) there",
        path.display(),
        report.pictures()
    )?;
    Ok(())
}

/// Independent losses at `rate`, or bursts of `burst` messages on average at that mean
/// rate: a Gilbert–Elliott chain that loses everything in its bad state, leaves it with
/// probability r = 1 / burst, and enters it with p = rate·r / (1 − rate).
fn loss_model(rate: f64, burst: Option<f64>) -> Result<Loss, CliError> {
    match burst {
        None if rate > 0.0 => Ok(Loss::Random(rate)),
        None => Ok(Loss::None),
        Some(burst) if burst >= 1.0 && rate > 0.0 && rate < 1.0 => {
            let bad_to_good = 1.0 / burst;
            Ok(Loss::GilbertElliott {
                good_to_bad: rate * bad_to_good / (1.0 - rate),
                bad_to_good,
                loss_good: 0.0,
                loss_bad: 1.0,
            })
        }
        Some(burst) => Err(CliError::Sim(format!(
            "--burst {burst}: a burst is 1 message or more, and needs a --loss between 0 and 1 (exclusive)"
        ))),
    }
}

fn parse_partition(text: &str) -> Result<Partition, String> {
    let bad = || format!("{text:?}: expected ROBOT:FROM-UNTIL, e.g. 0:20-40 (seconds)");
    let (robot, span) = text.split_once(':').ok_or_else(bad)?;
    let (from, until) = span.split_once('-').ok_or_else(bad)?;
    let seconds = |t: &str| {
        t.trim()
            .parse::<f64>()
            .ok()
            .filter(|s| s.is_finite() && *s >= 0.0)
            .map(Duration::from_secs_f64)
            .ok_or_else(bad)
    };
    let (from, until) = (seconds(from)?, seconds(until)?);
    if from >= until {
        return Err(format!("{text:?}: the cut must end after it starts"));
    }
    Ok(Partition {
        robot: robot.trim().parse().map_err(|_| bad())?,
        from,
        until,
    })
}

fn write_line(out: &mut impl Write, report: &RunReport) -> std::io::Result<()> {
    let policy = report.policy_name();
    writeln!(
        out,
        "{:<10} {:>5} {:>10} {:>7} {:>5} {:>7} {:>10} {:>9} {:>8} {:>8.2} s {:>6} {:>7} {:>9} {:>9} {:>7.1} s",
        policy,
        report.seed,
        report.collisions,
        report.emergency_stops,
        report.near_misses,
        report
            .closest_m
            .map_or("-".to_owned(), |m| format!("{:.2}", m.max(0.0))),
        report.conflict_zone_violations + report.entered_without_grant,
        report.deadlocks,
        report.missions_completed,
        report.mean_intersection_wait_s,
        report.stops,
        report.goods_passed,
        report.messages,
        report.traffic.values().map(|t| t.bytes).sum::<u64>(),
        report.elapsed_s
    )
}

/// A progress bar on stderr, drawn only when stderr is a terminal (never into a pipe or
/// a log), and only for runs long enough to need it.
struct Progress {
    label: String,
    terminal: bool,
    started: std::time::Instant,
    drawn: Option<usize>,
}

impl Progress {
    /// Runs shorter than this are not worth a bar.
    const AFTER: Duration = Duration::from_millis(500);
    const WIDTH: usize = 30;

    fn new(label: String) -> Self {
        use std::io::IsTerminal;
        Self {
            label,
            terminal: std::io::stderr().is_terminal(),
            started: std::time::Instant::now(),
            drawn: None,
        }
    }

    fn show(&mut self, done: f64) {
        if !self.terminal || self.started.elapsed() < Self::AFTER {
            return;
        }
        let filled = ((done * Self::WIDTH as f64).round() as usize).min(Self::WIDTH);
        if self.drawn == Some(filled) {
            return;
        }
        self.drawn = Some(filled);
        eprint!(
            "\r[{}{}] {:>3.0}% {}",
            "#".repeat(filled),
            "-".repeat(Self::WIDTH - filled),
            done * 100.0,
            self.label
        );
    }

    fn clear(&self) {
        if self.drawn.is_some() {
            eprint!("\r{}\r", " ".repeat(Self::WIDTH + 8 + self.label.len()));
        }
    }
}
