//! `cargo run --release -p coop-bench -- [codecs] [pubsub] [wire] [signed] [links] [sim] [--quick]`: coop's figures, each next to its
//! reference and the ratio, from one run, with the machine and the versions they were
//! measured with (BENCHMARKS.md holds the tables it printed).

mod codecs;
mod cpu;
mod machine;
mod pubsub;
#[path = "../../codecs/tests/reference/rasn_messages.rs"]
mod reference;
mod sim;
mod timing;
#[path = "../../codecs/benches/support/typical.rs"]
mod typical;
mod wire;

use std::process::ExitCode;
use std::time::Duration;

/// The sections, in the order they print.
const SECTIONS: [&str; 6] = ["codecs", "pubsub", "wire", "signed", "links", "sim"];

fn main() -> ExitCode {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let quick = args.iter().any(|arg| arg == "--quick");
    let chosen: Vec<&str> = args
        .iter()
        .map(String::as_str)
        .filter(|arg| !arg.starts_with("--"))
        .collect();
    if let Some(unknown) = chosen.iter().find(|name| !SECTIONS.contains(name)) {
        eprintln!("coop-bench: no section {unknown:?}; the sections are {SECTIONS:?}");
        return ExitCode::from(2);
    }
    let (rounds, round) = if quick {
        (3, Duration::from_millis(20))
    } else {
        (9, Duration::from_millis(100))
    };
    let sizes = if quick {
        pubsub::Sizes::QUICK
    } else {
        pubsub::Sizes::FULL
    };
    println!("coop-bench {}", env!("CARGO_PKG_VERSION"));
    println!("machine: {}", machine::machine());
    println!(
        "{}; rasn {}; bincode {}; serde_json {}; zenoh {}; {} build",
        env!("COOP_BENCH_RUSTC"),
        env!("COOP_BENCH_RASN"),
        env!("COOP_BENCH_BINCODE"),
        env!("COOP_BENCH_SERDE_JSON"),
        env!("COOP_BENCH_ZENOH"),
        if cfg!(debug_assertions) {
            "debug (figures meaningless: use --release)"
        } else {
            "release"
        }
    );
    println!();
    let mut failed = false;
    for section in SECTIONS {
        if !chosen.is_empty() && !chosen.contains(&section) {
            continue;
        }
        let report = match section {
            "codecs" => codecs::run(rounds, round).map_err(|e| e.to_string()),
            "pubsub" => pubsub::run(sizes).map_err(|e| e.to_string()),
            "wire" => wire::run().map_err(|e| e.to_string()),
            "signed" => pubsub::run_signed(sizes).map_err(|e| e.to_string()),
            "links" => pubsub::run_links(sizes).map_err(|e| e.to_string()),
            "sim" if quick => sim::run(&[(100, 10), (1000, 3)], 2).map_err(|e| e.to_string()),
            "sim" => sim::run(&sim::FLEETS, 2).map_err(|e| e.to_string()),
            _ => unreachable!("listed in SECTIONS"),
        };
        match report {
            Ok(text) => println!("{text}"),
            Err(reason) => {
                eprintln!("coop-bench: {section}: {reason}");
                failed = true;
            }
        }
    }
    if failed {
        ExitCode::FAILURE
    } else {
        ExitCode::SUCCESS
    }
}
