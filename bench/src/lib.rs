//! `cargo bench -p coop-bench -- [codecs] [pubsub] [wire] [signed] [links] [sim] [--quick]`:
//! coop's figures, each next to its reference and the ratio, from one run, with the machine
//! and the versions they were measured with (BENCHMARKS.md keeps the current table of each aim).

// The sections, each of which imports only what they share below, never another section.
mod codecs;
mod links;
mod logging;
mod pubsub;
mod signed;
mod sim;
mod wire;

// What the sections share.
mod cpu;
mod exchange;
pub mod fixtures;
mod machine;
mod peers;
mod quantiles;
#[path = "../../codecs/tests/reference/rasn_messages.rs"]
mod reference;
mod runs;
mod sizes;
mod timing;
#[path = "../../codecs/benches/support/typical.rs"]
mod typical;

use std::process::ExitCode;
use std::time::Duration;

/// The sections, in the order they print.
const SECTIONS: [&str; 6] = ["codecs", "pubsub", "wire", "signed", "links", "sim"];

const USAGE: &str = "usage: coop-bench [codecs] [pubsub] [wire] [signed] [links] [sim] [--quick]";

/// What the command line asks for.
#[derive(Debug, PartialEq, Eq)]
enum Asked<'a> {
    Help,
    /// The sections named (none: all of them), short or full.
    Run {
        sections: Vec<&'a str>,
        quick: bool,
    },
}

/// Reads the arguments; an unknown flag or section is refused rather than ignored, since
/// a run takes minutes.
fn parse(args: &[String]) -> Result<Asked<'_>, String> {
    let mut asked = (Vec::new(), false);
    for arg in args {
        match arg.as_str() {
            "--help" | "-h" => return Ok(Asked::Help),
            "--quick" => asked.1 = true,
            // What `cargo bench` adds to a bench target's arguments.
            "--bench" => {}
            flag if flag.starts_with('-') => return Err(format!("no flag {flag:?}\n{USAGE}")),
            section if SECTIONS.contains(&section) => asked.0.push(section),
            section => {
                return Err(format!(
                    "no section {section:?}; the sections are {SECTIONS:?}"
                ));
            }
        }
    }
    Ok(Asked::Run {
        sections: asked.0,
        quick: asked.1,
    })
}

/// The command: runs the sections asked for and prints their figures.
pub fn main() -> ExitCode {
    let args: Vec<String> = std::env::args().skip(1).collect();
    if let [flag, kind, messages] = args.as_slice()
        && flag == logging::CHILD_FLAG
    {
        return match logging::child(kind, messages) {
            Ok(()) => ExitCode::SUCCESS,
            Err(reason) => {
                eprintln!("coop-bench {flag}: {reason}");
                ExitCode::FAILURE
            }
        };
    }
    let (chosen, quick) = match parse(&args) {
        Ok(Asked::Run { sections, quick }) => (sections, quick),
        Ok(Asked::Help) => {
            println!("{USAGE}\n(no section: all of them; --quick: fewer messages and rounds)");
            return ExitCode::SUCCESS;
        }
        Err(reason) => {
            eprintln!("coop-bench: {reason}");
            return ExitCode::from(2);
        }
    };
    let (rounds, round) = if quick {
        (3, Duration::from_millis(20))
    } else {
        (9, Duration::from_millis(100))
    };
    let sizes = if quick {
        sizes::Sizes::QUICK
    } else {
        sizes::Sizes::FULL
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
        // The sections on Zenoh run logging as the `coop` command does (coop::logging);
        // pubsub first measures, in child processes, what running without it costs.
        if section != "codecs" {
            let _ = coop::logging::try_init();
        }
        let report = match section {
            "codecs" => codecs::run(rounds, round).map_err(|e| e.to_string()),
            "pubsub" => logging::run(sizes.messages, quick)
                .and_then(|cost| Ok(cost + &pubsub::run(sizes)?))
                .map_err(|e| e.to_string()),
            "wire" => wire::run().map_err(|e| e.to_string()),
            "signed" => signed::run(sizes).map_err(|e| e.to_string()),
            "links" => links::run(sizes).map_err(|e| e.to_string()),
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

#[cfg(test)]
mod tests {
    use super::*;

    fn args(line: &str) -> Vec<String> {
        line.split_whitespace().map(str::to_owned).collect()
    }

    #[test]
    fn sections_and_quick_are_read_and_anything_else_refused() {
        let run = |sections: Vec<&'static str>, quick| Ok(Asked::Run { sections, quick });
        assert_eq!(parse(&args("")), run(vec![], false));
        assert_eq!(
            parse(&args("pubsub --quick codecs")),
            run(vec!["pubsub", "codecs"], true)
        );
        assert_eq!(parse(&args("sim --help")), Ok(Asked::Help));
        assert_eq!(parse(&args("-h")), Ok(Asked::Help));
        let refused = parse(&args("pubsub --fast")).unwrap_err();
        assert!(refused.contains("no flag \"--fast\""), "{refused}");
        let refused = parse(&args("pubsb")).unwrap_err();
        assert!(refused.contains("no section \"pubsb\""), "{refused}");
    }
}
