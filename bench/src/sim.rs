//! The simulator against real time: simulated seconds per wall second on the `grid`
//! scenario as the fleet grows (1.0 keeps up with the clock), and what tiling saves each
//! robot. Every robot is a real station with its own services on the virtual-clock memory bus, UPER
//! encoded, under the priority rules.

use std::fmt::Write as _;
use std::time::{Duration, Instant};

use coop_sim::scenario;

use coop_sim::report::RunReport;
use coop_sim::scenario::ScenarioError;
use coop_sim::{SimError, SimOptions, SimPolicy, run_watched};

/// Why a simulator run could not be measured.
#[derive(Debug, thiserror::Error)]
pub(crate) enum SimBenchError {
    #[error(transparent)]
    Scenario(#[from] ScenarioError),
    #[error(transparent)]
    Sim(#[from] SimError),
    #[error("a tokio runtime: {0}")]
    Runtime(#[from] std::io::Error),
}

/// The fleets measured, with the simulated seconds each runs: enough for the steady
/// state, and for the largest a run that ends in minutes.
pub(crate) const FLEETS: [(usize, u64); 3] = [(100, 60), (1000, 30), (5000, 10)];

/// A run of `robots` robots for `seconds`, tiled or not, with the wall time of the whole
/// run and of the simulated seconds after the first (start-up and route planning are in
/// the first).
fn measure(
    robots: usize,
    seconds: u64,
    tiled: bool,
) -> Result<(RunReport, Duration, Duration), SimBenchError> {
    let mut grid = scenario::by_name("grid", Some(robots))?;
    if !tiled {
        grid.tiling = None;
    }
    let options = SimOptions {
        duration: Duration::from_secs(seconds),
        ..SimOptions::default()
    };
    let runtime = tokio::runtime::Builder::new_current_thread().build()?;
    let started = Instant::now();
    let mut after_first = None;
    let report = runtime.block_on(run_watched(&grid, SimPolicy::Priority, &options, |done| {
        if done > 0.0 && after_first.is_none() {
            after_first = Some(Instant::now());
        }
    }))?;
    let wall = started.elapsed();
    let steady = after_first.map_or(wall, |at| at.elapsed());
    Ok((report, wall, steady))
}

/// Runs `fleets` (robots, simulated seconds), then tiled against site-wide for the
/// largest fleet of at most 1 000 robots over `compare_s` simulated seconds.
pub(crate) fn run(fleets: &[(usize, u64)], compare_s: u64) -> Result<String, SimBenchError> {
    let mut out = String::new();
    let _ = writeln!(
        out,
        "Simulator against real time: grid scenario, priority rules, UPER, 10 m tiles, 15 m \
         awareness radius;\nthe reference is the wall clock (1.0× keeps up with it)."
    );
    let _ = writeln!(
        out,
        "{:>6} {:>9} {:>9} {:>11} {:>13} {:>13} {:>14} {:>10}",
        "robots",
        "simulated",
        "wall",
        "sim/wall",
        "sim/wall",
        "published",
        "handed to",
        "collisions"
    );
    let _ = writeln!(
        out,
        "{:>6} {:>9} {:>9} {:>11} {:>13} {:>13} {:>14} {:>10}",
        "", "s", "s", "whole run", "after 1st s", "msg/wall s", "msg/wall s", ""
    );
    for &(robots, seconds) in fleets {
        let (report, wall, steady) = measure(robots, seconds, true)?;
        let wall_s = wall.as_secs_f64();
        let _ = writeln!(
            out,
            "{:>6} {:>9.1} {:>9.2} {:>10.2}× {:>12.2}× {:>13.0} {:>14.0} {:>10}",
            robots,
            report.elapsed_s,
            wall_s,
            report.elapsed_s / wall_s,
            (report.elapsed_s - 1.0).max(0.0) / steady.as_secs_f64(),
            report.messages as f64 / wall_s,
            report.deliveries as f64 / wall_s,
            report.collisions,
        );
    }
    let robots = fleets
        .iter()
        .map(|&(robots, _)| robots)
        .filter(|&n| n <= 1000)
        .max()
        .unwrap_or(100);
    let per_robot =
        |report: &RunReport| report.deliveries as f64 / robots as f64 / report.elapsed_s;
    let (site_wide, site_wall, _) = measure(robots, compare_s, false)?;
    let (tiled, tiled_wall, _) = measure(robots, compare_s, true)?;
    let _ = writeln!(
        out,
        "\n{robots} robots, {compare_s} simulated s: copies handed to each robot per simulated second"
    );
    for (name, report, wall) in [
        ("site-wide", &site_wide, site_wall),
        ("tiled", &tiled, tiled_wall),
    ] {
        let _ = writeln!(
            out,
            "{name:>10} {:>12.1} per robot-s  (wall {:.1} s)",
            per_robot(report),
            wall.as_secs_f64()
        );
    }
    let _ = writeln!(
        out,
        "{:>10} {:>12.3}×",
        "ratio",
        per_robot(&tiled) / per_robot(&site_wide)
    );
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_small_fleet_reports_a_line_and_tiling_hands_each_robot_less() {
        let report = run(&[(20, 2)], 2).expect("a run");
        assert!(
            report
                .lines()
                .any(|line| line.trim_start().starts_with("20 ")),
            "{report}"
        );
        let ratio: f64 = report
            .lines()
            .find_map(|line| line.trim_start().strip_prefix("ratio"))
            .and_then(|rest| rest.trim().trim_end_matches('×').parse().ok())
            .expect("a ratio line");
        assert!(ratio < 1.0, "tiled hands no fewer copies: {report}");
    }
}
