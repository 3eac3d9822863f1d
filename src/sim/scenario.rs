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
}

/// The Gazebo test of the paper (Figs. 1.11, 1.15): four robots, one on each arm of a
/// crossroads, each driving straight across to the opposite arm at the same time.
///
/// # Errors
/// None in practice: the map is fixed; the error is the map's own check.
pub fn crossroads() -> Result<Scenario, MapError> {
    let map = Map::crossroads(IntersectionId(1), 12.0, 1.5, 2.0)?;
    let robots = (1..=4)
        .map(|arm| RobotSpec {
            start: NodeId(arm),
            mission: Mission {
                goals: vec![NodeId((arm + 1) % 4 + 1)],
                repeat: false,
            },
            limits: Limits::AMR,
            radius: 0.3,
            priority: 0,
        })
        .collect();
    Ok(Scenario {
        name: "crossroads".to_owned(),
        map,
        robots,
    })
}
