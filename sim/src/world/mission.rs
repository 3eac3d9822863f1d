//! A robot's task list, as the paper's planner gives it (`PositionAction` goals): the
//! waypoints to reach in order, once or round and round; a finished task starts the next.

use crate::world::map::{Map, NodeId};
use crate::world::path::Path;

/// The goals of one robot.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Mission {
    /// The waypoints to reach, in order.
    pub goals: Vec<NodeId>,
    /// Start again from the first goal after the last (a loop of the traffic plan).
    pub repeat: bool,
}

/// Where a robot is in its mission.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Progress {
    mission: Mission,
    /// The goal being driven to.
    next: usize,
    /// Tasks finished so far.
    pub completed: u32,
}

/// A goal the map cannot reach from where the robot is.
#[derive(Debug, Clone, Copy, PartialEq, Eq, thiserror::Error)]
#[error("no route from waypoint {from} to goal {goal}")]
pub struct Unreachable {
    /// Where the robot is.
    pub from: usize,
    /// The goal.
    pub goal: usize,
}

impl Progress {
    /// A mission not yet started.
    pub fn new(mission: Mission) -> Self {
        Self {
            mission,
            next: 0,
            completed: 0,
        }
    }

    /// The goal being driven to, if any is left.
    pub fn goal(&self) -> Option<NodeId> {
        self.mission.goals.get(self.next).copied()
    }

    /// The path from `at` to the current goal. `Ok(None)` when the mission is done.
    ///
    /// # Errors
    /// [`Unreachable`] if the lanes do not lead there.
    pub fn path_from(&self, map: &Map, at: NodeId) -> Result<Option<Path>, Unreachable> {
        let Some(goal) = self.goal() else {
            return Ok(None);
        };
        let route = map.route(at, goal).ok_or(Unreachable {
            from: at.0,
            goal: goal.0,
        })?;
        Ok(Some(Path::new(map, at, &route)))
    }

    /// How many goals the mission has.
    pub fn goals(&self) -> usize {
        self.mission.goals.len()
    }

    /// The current goal cannot be reached: move to the next one without counting it.
    pub fn skip(&mut self) {
        if self.goal().is_none() {
            return;
        }
        self.next += 1;
        if self.mission.repeat && self.next == self.mission.goals.len() {
            self.next = 0;
        }
    }

    /// The current goal is reached: count it and move to the next one.
    pub fn reached(&mut self) {
        if self.goal().is_some() {
            self.completed += 1;
            self.skip();
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::world::map::Lane;
    use nalgebra::Point2;

    /// A one-way square loop 0 → 1 → 2 → 3 → 0, 10 m a side.
    fn square() -> Map {
        let points = [(0.0, 0.0), (10.0, 0.0), (10.0, 10.0), (0.0, 10.0)];
        let waypoints = points.iter().map(|&(x, y)| Point2::new(x, y)).collect();
        let lanes = (0..4)
            .map(|i| Lane {
                from: NodeId(i),
                to: NodeId((i + 1) % 4),
                width: 2.0,
            })
            .collect();
        Map::new(waypoints, lanes, vec![]).unwrap()
    }

    #[test]
    fn a_repeating_mission_goes_round_and_counts_its_tasks() {
        let map = square();
        let mut progress = Progress::new(Mission {
            goals: vec![NodeId(2), NodeId(0)],
            repeat: true,
        });
        let mut at = NodeId(0);
        for _ in 0..5 {
            let path = progress.path_from(&map, at).unwrap().unwrap();
            assert_eq!(path.length(), 20.0, "half the loop each time");
            at = progress.goal().unwrap();
            progress.reached();
        }
        assert_eq!(progress.completed, 5);
        assert_eq!(progress.goal(), Some(NodeId(0)));
        progress.skip();
        assert_eq!((progress.completed, progress.goal()), (5, Some(NodeId(2))));
    }

    #[test]
    fn a_one_off_mission_ends_and_unreachable_goals_are_errors() {
        let map = square();
        let mut progress = Progress::new(Mission {
            goals: vec![NodeId(1)],
            repeat: false,
        });
        assert!(progress.path_from(&map, NodeId(0)).unwrap().is_some());
        progress.reached();
        progress.reached();
        assert_eq!(progress.completed, 1, "nothing more to reach");
        assert_eq!(progress.path_from(&map, NodeId(1)), Ok(None));
        let lost = Progress::new(Mission {
            goals: vec![NodeId(7)],
            repeat: false,
        });
        assert_eq!(
            lost.path_from(&map, NodeId(0)),
            Err(Unreachable { from: 0, goal: 7 })
        );
    }
}
