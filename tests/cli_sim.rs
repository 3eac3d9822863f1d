//! `coop sim` from the command line: the comparison table, the same output for the same
//! seed, and clear refusals.

use std::process::{Command, Output};

fn coop_sim(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_coop"))
        .arg("sim")
        .args(args)
        .output()
        .expect("coop runs")
}

/// The table's rows as (policy, collisions, violations, deadlocks, missions).
fn rows(stdout: &[u8]) -> Vec<(String, u64, u64, u64, u64)> {
    let text = String::from_utf8(stdout.to_vec()).expect("UTF-8");
    text.lines()
        .skip(1)
        .map(|line| {
            let cells: Vec<&str> = line.split_whitespace().collect();
            let number = |i: usize| cells[i].parse::<u64>().expect("a count");
            (
                cells[0].to_owned(),
                number(2),
                number(3),
                number(4),
                number(5),
            )
        })
        .collect()
}

#[test]
fn the_comparison_shows_what_cooperation_prevents() {
    let output = coop_sim(&[
        "crossroads",
        "--policy",
        "all",
        "--loss",
        "0.3",
        "--seeds",
        "2",
    ]);
    assert!(output.status.success(), "{output:?}");
    let rows = rows(&output.stdout);
    assert_eq!(rows.len(), 8, "4 policies × 2 seeds: {rows:?}");
    for (policy, collisions, violations, deadlocks, missions) in &rows {
        assert_eq!(*missions, 4, "{policy}: {rows:?}");
        assert_eq!((*collisions, *deadlocks), (0, 0), "{policy}: {rows:?}");
        if policy == "none" {
            assert!(*violations > 0, "the baseline meets in the zone: {rows:?}");
        } else {
            assert_eq!(*violations, 0, "{policy}: {rows:?}");
        }
    }
}

#[test]
fn the_same_command_prints_the_same_table() {
    let args = ["--policy", "priority", "--loss", "0.2", "--seed", "5"];
    let first = coop_sim(&args);
    assert!(first.status.success(), "{first:?}");
    assert_eq!(first.stdout, coop_sim(&args).stdout);
}

#[test]
fn bad_arguments_are_refused_clearly() {
    for (args, message) in [
        (&["warehouse"][..], "unknown scenario \"warehouse\""),
        (&["--loss", "1.5"][..], "--loss must be within 0..=1"),
        (&["--seeds", "0"][..], "--seeds and --duration above 0"),
    ] {
        let output = coop_sim(args);
        assert!(!output.status.success(), "{args:?}");
        let stderr = String::from_utf8_lossy(&output.stderr);
        assert!(stderr.contains(message), "{args:?}: {stderr}");
    }
}
