//! `coop sim` from the command line: the comparison table, the same output for the same
//! seed, and clear refusals.

use std::process::{Command, Output};

fn coop_sim(args: &[&str]) -> Output {
    static RUNS: std::sync::atomic::AtomicUsize = std::sync::atomic::AtomicUsize::new(0);
    let run = RUNS.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
    let out = out_dir(&format!("run{run}"));
    let output = coop_sim_into(&out, args);
    let _ = std::fs::remove_dir_all(&out);
    output
}

/// A fresh directory for one test's report.
fn out_dir(name: &str) -> std::path::PathBuf {
    let dir = std::env::temp_dir().join(format!("coop-cli-sim-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    dir
}

fn coop_sim_into(out: &std::path::Path, args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_coop"))
        .arg("sim")
        .args(args)
        .arg("--out")
        .arg(out)
        .output()
        .expect("coop runs")
}

/// The table's rows as (policy, collisions, violations, deadlocks, missions); the
/// emergency stops, near misses and closest gap between come after collisions.
fn rows(stdout: &[u8]) -> Vec<(String, u64, u64, u64, u64)> {
    let text = String::from_utf8(stdout.to_vec()).expect("UTF-8");
    text.lines()
        .skip(1)
        .filter(|line| !line.starts_with("report: "))
        .map(|line| {
            let cells: Vec<&str> = line.split_whitespace().collect();
            let number = |i: usize| cells[i].parse::<u64>().expect("a count");
            (
                cells[0].to_owned(),
                number(2),
                number(6),
                number(7),
                number(8),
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
    assert_eq!(rows.len(), 10, "5 policies × 2 seeds: {rows:?}");
    for (policy, collisions, violations, deadlocks, missions) in &rows {
        assert_eq!(*missions, 4, "{policy}: {rows:?}");
        assert_eq!((*collisions, *deadlocks), (0, 0), "{policy}: {rows:?}");
        if policy == "none" || policy == "aware" {
            assert!(*violations > 0, "the baseline meets in the zone: {rows:?}");
        } else {
            assert_eq!(*violations, 0, "{policy}: {rows:?}");
        }
    }
}

#[test]
fn report_json_holds_one_entry_per_policy_and_seed() {
    let out = out_dir("report");
    let output = coop_sim_into(&out, &["crossroads", "--policy", "all", "--seeds", "2"]);
    assert!(output.status.success(), "{output:?}");
    let text = std::fs::read_to_string(out.join("report.json")).expect("report.json written");
    let report: serde_json::Value = serde_json::from_str(&text).expect("JSON");
    let runs = report["runs"].as_array().expect("a list of runs");
    assert_eq!(runs.len(), 10);
    let table = rows(&output.stdout);
    let text = String::from_utf8(output.stdout.clone()).expect("UTF-8");
    let near: Vec<(u64, u64)> = text
        .lines()
        .skip(1)
        .filter(|line| !line.starts_with("report: "))
        .map(|line| {
            let cells: Vec<&str> = line.split_whitespace().collect();
            (
                cells[3].parse().expect("e-stops"),
                cells[4].parse().expect("near misses"),
            )
        })
        .collect();
    for (run, (emergency, misses)) in runs.iter().zip(&near) {
        assert_eq!(run["emergency_stops"], *emergency, "{run}");
        assert_eq!(run["near_misses"], *misses, "{run}");
        // Within 1 m, or not at all; a near miss is within 0.25 m.
        let closest = run["closest_m"].as_f64();
        assert!(
            closest.is_some_and(|gap| gap <= 1.0) || run["closest_m"].is_null(),
            "{run}"
        );
        if *misses > 0 {
            assert!(closest.is_some_and(|gap| gap < 0.25), "{run}");
        }
    }
    for (run, (policy, collisions, violations, _, missions)) in runs.iter().zip(&table) {
        assert_eq!(run["policy"], policy.as_str());
        assert_eq!(run["collisions"], *collisions);
        assert_eq!(run["missions_completed"], *missions);
        let entries = run["entered_without_grant"].as_u64().expect("a count");
        assert_eq!(
            run["conflict_zone_violations"]
                .as_u64()
                .map(|v| v + entries),
            Some(*violations)
        );
        for field in [
            "deadlocks",
            "mean_intersection_wait_s",
            "stops",
            "distance_m",
            "seed",
        ] {
            assert!(run[field].is_number(), "{field}: {run}");
        }
        // Every robot sends CAMs, but on sensors only; the bytes are the encoded sizes.
        if policy == "none" {
            assert_eq!(
                run["messages"],
                serde_json::json!({}),
                "sensors only: {run}"
            );
            continue;
        }
        let cams = run["messages"]["cam"].as_u64().expect("CAMs counted");
        let bytes = run["bytes"]["cam"].as_u64().expect("CAM bytes counted");
        assert!(cams > 0 && bytes > cams, "{run}");
        // Only the negotiating policies send MCMs.
        let mcms = run["messages"]["mcm"].as_u64().unwrap_or(0);
        assert_eq!(mcms > 0, policy != "aware", "{policy}: {mcms} MCMs");
    }
    // One picture per policy (of the first seed): four trajectories; incidents drawn in
    // the baselines' only.
    for policy in ["none", "aware", "strong", "supervisor", "priority"] {
        let svg = std::fs::read_to_string(out.join(format!("crossroads-{policy}.svg")))
            .expect("a picture per policy");
        assert_eq!(svg.matches("<polyline ").count(), 4, "{policy}");
        let incidents = svg.matches("<path ").count();
        assert_eq!(
            incidents > 0,
            policy == "none" || policy == "aware",
            "{policy}: {incidents} incidents"
        );
    }
    let _ = std::fs::remove_dir_all(&out);
}

#[test]
fn the_same_command_prints_the_same_table() {
    let args = ["--policy", "priority", "--loss", "0.2", "--seed", "5"];
    let first = coop_sim(&args);
    assert!(first.status.success(), "{first:?}");
    // The table, every column; the last line names the report's directory.
    let table = |output: &Output| {
        let text = String::from_utf8_lossy(&output.stdout).into_owned();
        text.lines()
            .filter(|line| !line.starts_with("report: "))
            .map(str::to_owned)
            .collect::<Vec<_>>()
    };
    let lines = table(&first);
    assert_eq!(lines.len(), 2, "{lines:?}");
    assert_eq!(lines, table(&coop_sim(&args)));
}

#[test]
fn bad_arguments_are_refused_clearly() {
    for (args, message) in [
        (&["warehouse"][..], "unknown scenario \"warehouse\""),
        (&["--loss", "1.5"][..], "--loss must be within 0..=1"),
        (&["--seeds", "0"][..], "--seeds and --duration above 0"),
        (
            &["crossroads", "--robots", "5"][..],
            "crossroads takes 1 to 4 robots, not 5",
        ),
        (&["no-such.json"][..], "no-such.json: No such file"),
        (
            &["scenarios/cross-dock.json", "--robots", "3"][..],
            "--robots is for built-in scenarios",
        ),
        (
            &["crossroads", "--live", "--loss", "0.1"][..],
            "are for the emulated one",
        ),
        (
            &["crossroads", "--live", "--latency", "20"][..],
            "are for the emulated one",
        ),
    ] {
        let output = coop_sim(args);
        assert!(!output.status.success(), "{args:?}");
        let stderr = String::from_utf8_lossy(&output.stderr);
        assert!(stderr.contains(message), "{args:?}: {stderr}");
    }
}

#[test]
fn a_scenario_file_runs_like_a_built_in() {
    let out = out_dir("file");
    let file = concat!(env!("CARGO_MANIFEST_DIR"), "/../scenarios/cross-dock.json");
    let output = coop_sim_into(&out, &[file, "--policy", "priority", "--duration", "30"]);
    assert!(output.status.success(), "{output:?}");
    let rows = rows(&output.stdout);
    assert_eq!(rows.len(), 1, "{rows:?}");
    assert_eq!(
        (rows[0].1, rows[0].2),
        (0, 0),
        "no collision, no violation: {rows:?}"
    );
    assert!(out.join("cross-dock-priority.svg").exists());
    let _ = std::fs::remove_dir_all(&out);
}

#[test]
fn live_runs_on_zenoh_peers_signed_over_mutual_tls_and_says_so_in_the_report() {
    let out = out_dir("live");
    let output = coop_sim_into(
        &out,
        &[
            "crossroads",
            "--robots",
            "2",
            "--policy",
            "priority",
            "--live",
            "--secure",
        ],
    );
    assert!(output.status.success(), "{output:?}");
    let rows = rows(&output.stdout);
    assert_eq!(
        rows,
        vec![("priority".to_owned(), 0, 0, 0, 2)],
        "both robots cross, safely"
    );
    let report: serde_json::Value =
        serde_json::from_slice(&std::fs::read(out.join("report.json")).expect("report.json"))
            .expect("JSON");
    assert_eq!(report["clock"], "wall");
    assert_eq!(report["secure"], true);
    assert_eq!(report["links"], "zenoh quic, mutual tls");
    let mcms = report["runs"][0]["messages"]["mcm"].as_u64().unwrap_or(0);
    assert!(mcms >= 2, "{report}");
    // Every MCM carries its 92 bytes of envelope and signature.
    let bytes = report["runs"][0]["bytes"]["mcm"].as_u64().unwrap_or(0);
    assert!(bytes >= mcms * (92 + 20), "{report}");
    let _ = std::fs::remove_dir_all(&out);
}

#[test]
fn faults_are_asked_for_on_the_command_line_and_recorded_in_the_report() {
    let out = out_dir("faults");
    let output = coop_sim_into(
        &out,
        &[
            "crossroads",
            "--policy",
            "priority",
            "--loss",
            "0.3",
            "--burst",
            "5",
            "--latency",
            "200",
            "--partition",
            "1:2-6.5",
        ],
    );
    assert!(output.status.success(), "{output:?}");
    let text = std::fs::read_to_string(out.join("report.json")).expect("report.json written");
    let report: serde_json::Value = serde_json::from_str(&text).expect("JSON");
    let network = &report["network"];
    assert_eq!(network["loss"], 0.3);
    assert_eq!(network["burst"], 5.0);
    assert_eq!(network["latency_ms"], 200);
    assert_eq!(network["partition"]["robot"], 1);
    assert_eq!(network["partition"]["until_s"], 6.5);
    let run = &report["runs"][0];
    assert_eq!(run["collisions"], 0, "{run}");
    assert!(run["grants_revoked"].is_u64() && run["held_at_occupied_zone"].is_u64());
    let _ = std::fs::remove_dir_all(&out);

    for (args, message) in [
        (&["--partition", "1:5"][..], "expected ROBOT:FROM-UNTIL"),
        (&["--partition", "x:1-2"], "expected ROBOT:FROM-UNTIL"),
        (&["--partition", "1:6-2"], "must end after it starts"),
        (&["--partition", "9:1-2"], "there is no robot 9"),
        (&["--burst", "5"], "needs a --loss"),
        (
            &["--loss", "0.3", "--burst", "0.5"],
            "a burst is 1 message or more",
        ),
        (&["--live", "--partition", "0:1-2"], "for the emulated one"),
    ] {
        let output = coop_sim(&[&["crossroads", "--policy", "priority"][..], args].concat());
        let stderr = String::from_utf8_lossy(&output.stderr);
        assert!(!output.status.success(), "{args:?} was accepted");
        assert!(stderr.contains(message), "{args:?}: {stderr}");
    }
}
