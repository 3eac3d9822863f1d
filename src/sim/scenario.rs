//! The scenarios `coop sim` knows by name.

use coop_core::ids::IntersectionId;
use coop_sim::map::{Map, MapError, NodeId};
use coop_sim::mission::Mission;
use coop_sim::motion::Limits;

/// A site and the robots that work in it.
#[derive(Debug, Clone, PartialEq)]
pub struct Scenario {
    /// Its name.
    pub name: String,
    /// The lane graph.
    pub map: Map,
    /// The robots.
    pub robots: Vec<RobotSpec>,
}

/// One robot of a scenario.
#[derive(Debug, Clone, PartialEq)]
pub struct RobotSpec {
    /// Where it starts.
    pub start: NodeId,
    /// What it has to do.
    pub mission: Mission,
    /// Its drive.
    pub limits: Limits,
    /// Its footprint radius, m.
    pub radius: f64,
    /// The priority of its tasks.
    pub priority: u8,
    /// Its group in the traffic plan (the colour of its trajectory).
    pub group: usize,
}

/// The scenarios known by name.
pub const BUILT_IN: [&str; 2] = ["crossroads", "deadlock"];

/// A built-in scenario by name; `None` for a name not in [`BUILT_IN`].
///
/// # Errors
/// None in practice: the maps are fixed; the error is the map's own check.
pub fn by_name(name: &str) -> Option<Result<Scenario, MapError>> {
    match name {
        "crossroads" => Some(crossroads()),
        "deadlock" => Some(deadlock()),
        _ => None,
    }
}

/// The Gazebo test of the paper (Figs. 1.11, 1.15): four robots, one on each arm of a
/// crossroads, each driving straight across to the opposite arm at the same time.
///
/// # Errors
/// None in practice: the map is fixed; the error is the map's own check.
pub fn crossroads() -> Result<Scenario, MapError> {
    // Arm k's opposite is arm (k + 1) mod 4 + 1: 1 ↔ 3, 2 ↔ 4.
    on_crossroads("crossroads", &[(1, 3), (2, 4), (3, 1), (4, 2)])
}

/// The deadlock the paper leaves open (§1.7): two robots facing each other from the east
/// and the west arms, both turning left, so that their paths cross, at exactly the same
/// time and with the same priority. Nothing but the negotiation tells them apart.
///
/// # Errors
/// None in practice: the map is fixed; the error is the map's own check.
pub fn deadlock() -> Result<Scenario, MapError> {
    // From the east (1), left is south (4); from the west (3), left is north (2).
    on_crossroads("deadlock", &[(1, 4), (3, 2)])
}

/// Robots on the paper-sized crossroads, one per (start arm, goal arm), all at once.
fn on_crossroads(name: &str, trips: &[(usize, usize)]) -> Result<Scenario, MapError> {
    let map = Map::crossroads(IntersectionId(1), 12.0, 1.5, 2.0)?;
    let robots = trips
        .iter()
        .enumerate()
        .map(|(group, &(start, goal))| RobotSpec {
            start: NodeId(start),
            mission: Mission {
                goals: vec![NodeId(goal)],
                repeat: false,
            },
            limits: Limits::AMR,
            radius: 0.3,
            priority: 0,
            group,
        })
        .collect();
    Ok(Scenario {
        name: name.to_owned(),
        map,
        robots,
    })
}
