//! How fast the simulator runs the `grid` scenario as the fleet grows: simulated seconds
//! per wall second (the reference is real time: 1.0 keeps up with it), and the messages
//! the stations published and were handed per wall second. Then, for the same fleet, the
//! copies each robot is handed per simulated second on a tiled site against one where
//! everyone hears everything, in the same run.
//!
//! `cargo bench --bench sim_scale` (all sizes); `cargo bench --bench sim_scale -- 100 1000`
//! for some. Every robot is a real core station on the virtual-clock memory bus, UPER
//! encoded, under the priority rules.

use std::time::{Duration, Instant};

use coop::sim::{RunReport, SimOptions, SimPolicy, run_watched, scenario};

#[path = "support/machine.rs"]
mod machine;

use machine::machine;

/// Simulated seconds per fleet size: enough for the steady state, and for the largest
/// fleet a run that ends in minutes.
fn duration_for(robots: usize) -> u64 {
    match robots {
        0..=200 => 60,
        201..=2000 => 30,
        _ => 10,
    }
}

/// A run of `robots` robots for `seconds`, tiled or not; with the wall time of the whole
/// run and of the simulated seconds after the first (start-up, route planning included
/// in the first).
fn measure(robots: usize, seconds: u64, tiled: bool) -> (RunReport, Duration, Duration) {
    let mut grid = scenario::by_name("grid", Some(robots)).expect("a grid");
    if !tiled {
        grid.tiling = None;
    }
    let options = SimOptions {
        duration: Duration::from_secs(seconds),
        ..SimOptions::default()
    };
    let runtime = tokio::runtime::Builder::new_current_thread()
        .build()
        .expect("a runtime");
    let started = Instant::now();
    let mut after_first = None;
    let report = runtime
        .block_on(run_watched(&grid, SimPolicy::Priority, &options, |done| {
            if done > 0.0 && after_first.is_none() {
                after_first = Some(Instant::now());
            }
        }))
        .expect("a run");
    let wall = started.elapsed();
    let steady = after_first.map_or(wall, |at| at.elapsed());
    (report, wall, steady)
}

fn main() {
    let sizes: Vec<usize> = std::env::args()
        .skip(1)
        .filter_map(|arg| arg.parse().ok())
        .collect();
    let sizes = if sizes.is_empty() {
        vec![100, 1000, 5000]
    } else {
        sizes
    };
    println!("machine: {}", machine());
    println!(
        "coop {}, grid scenario, priority rules, UPER, 10 m tiles, 15 m awareness radius",
        env!("CARGO_PKG_VERSION")
    );
    println!();
    println!(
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
    println!(
        "{:>6} {:>9} {:>9} {:>11} {:>13} {:>13} {:>14} {:>10}",
        "", "s", "s", "whole run", "after 1st s", "msg/wall s", "msg/wall s", ""
    );
    for &robots in &sizes {
        let seconds = duration_for(robots);
        let (report, wall, steady) = measure(robots, seconds, true);
        let wall_s = wall.as_secs_f64();
        println!(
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
    // Tiled against site-wide for one fleet: what each robot has to handle.
    let robots = sizes
        .iter()
        .copied()
        .filter(|&n| n <= 1000)
        .max()
        .unwrap_or(100);
    let seconds = 2;
    println!();
    println!(
        "{robots} robots, {seconds} simulated s: copies handed to each robot per simulated second"
    );
    let per_robot =
        |report: &RunReport| report.deliveries as f64 / robots as f64 / report.elapsed_s;
    let (site_wide, site_wall, _) = measure(robots, seconds, false);
    let (tiled, tiled_wall, _) = measure(robots, seconds, true);
    println!(
        "{:>10} {:>12.1} per robot-s  (wall {:.1} s)",
        "site-wide",
        per_robot(&site_wide),
        site_wall.as_secs_f64()
    );
    println!(
        "{:>10} {:>12.1} per robot-s  (wall {:.1} s)",
        "tiled",
        per_robot(&tiled),
        tiled_wall.as_secs_f64()
    );
    println!(
        "{:>10} {:>12.3}×",
        "ratio",
        per_robot(&tiled) / per_robot(&site_wide)
    );
}
