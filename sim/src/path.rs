//! A route laid out as a robot drives it: a polyline measured by distance along it, and
//! the intersections on it with their stop lines and conflict zones.

use coop_core::message::ManeuverContainer;
use nalgebra::{Point2, Vector2};

use crate::map::{Map, NodeId, Route};

/// How far before the conflict zone a robot waits for its grant, m.
pub const STOP_LINE_MARGIN: f64 = 0.3;

/// One intersection on a path.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Crossing {
    /// What the robot asks for there.
    pub maneuver: ManeuverContainer,
    /// Where it must stop without a grant (distance along the path).
    pub stop_line: f64,
    /// Where it enters the conflict zone.
    pub zone_start: f64,
    /// Where it leaves it.
    pub zone_end: f64,
}

/// A route as a polyline, with its crossings in order.
#[derive(Debug, Clone, PartialEq)]
pub struct Path {
    points: Vec<Point2<f64>>,
    /// Distance along the path at each point.
    at: Vec<f64>,
    crossings: Vec<Crossing>,
}

impl Path {
    /// Lays `route` out from `start`. A route with no lanes is a path of one point. On a
    /// two-way aisle the path keeps to the right half ([`Map::lane_ends`]); it crosses from
    /// one lane's end to the next one's start inside the intersection.
    pub fn new(map: &Map, start: NodeId, route: &Route) -> Self {
        let mut path = Self {
            points: Vec::new(),
            at: Vec::new(),
            crossings: Vec::new(),
        };
        if route.lanes.is_empty() {
            path.extend(map.waypoint(start));
        }
        for (index, &lane) in route.lanes.iter().enumerate() {
            let (from, to) = map.lane_ends(lane);
            path.extend(from);
            let lane_start = path.length();
            path.extend(to);
            // The end of every lane but the last may be an intersection the path crosses.
            let Some(&next) = route.lanes.get(index + 1) else {
                continue;
            };
            if let Some(maneuver) = map.maneuver(lane, next) {
                let radius = map
                    .intersection_at(map.lane(lane).to)
                    .map_or(0.0, |intersection| intersection.radius);
                let arrive = path.length();
                let leave = arrive + (map.lane_ends(next).0 - to).norm();
                let zone_start = arrive - radius;
                path.crossings.push(Crossing {
                    maneuver,
                    stop_line: (zone_start - STOP_LINE_MARGIN).max(lane_start),
                    zone_start,
                    zone_end: leave + radius,
                });
            }
        }
        path
    }

    /// Continues the polyline to `point` (nothing if it is already there).
    fn extend(&mut self, point: Point2<f64>) {
        match self.points.last() {
            None => {
                self.points.push(point);
                self.at.push(0.0);
            }
            Some(&last) if last != point => {
                self.at.push(self.length() + (point - last).norm());
                self.points.push(point);
            }
            Some(_) => {}
        }
    }

    /// Its length, m.
    pub fn length(&self) -> f64 {
        self.at[self.at.len() - 1]
    }

    /// The intersections it crosses, in order.
    pub fn crossings(&self) -> &[Crossing] {
        &self.crossings
    }

    /// Where the robot is at `along` (clamped to the path), and which way it faces.
    pub fn pose(&self, along: f64) -> (Point2<f64>, f64) {
        let along = along.clamp(0.0, self.length());
        let segment = self
            .at
            .windows(2)
            .position(|pair| along <= pair[1])
            .unwrap_or(0)
            .min(self.points.len().saturating_sub(2));
        if self.points.len() < 2 {
            return (self.points[0], 0.0);
        }
        let (a, b) = (self.points[segment], self.points[segment + 1]);
        let direction: Vector2<f64> = b - a;
        let length = direction.norm();
        let fraction = (along - self.at[segment]) / length;
        (a + direction * fraction, direction.y.atan2(direction.x))
    }

    /// The point of the path between `from` and `to` (distances along it) nearest to
    /// `point`: where it is along the path, and how far `point` is from it. `None` if
    /// that stretch is empty.
    pub fn project(&self, point: Point2<f64>, from: f64, to: f64) -> Option<(f64, f64)> {
        let (from, to) = (from.max(0.0), to.min(self.length()));
        if from > to {
            return None;
        }
        let mut best: Option<(f64, f64)> = None;
        for (segment, pair) in self.at.windows(2).enumerate() {
            let (start, end) = (pair[0].max(from), pair[1].min(to));
            if start > end {
                continue;
            }
            let a = self.points[segment];
            let direction = (self.points[segment + 1] - a) / (pair[1] - pair[0]);
            let along = (pair[0] + (point - a).dot(&direction)).clamp(start, end);
            let nearest = a + direction * (along - pair[0]);
            let distance = (point - nearest).norm();
            if best.is_none_or(|(_, shortest)| distance < shortest) {
                best = Some((along, distance));
            }
        }
        best
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::map::{Intersection, Lane, LaneId};
    use coop_core::codes::Direction;
    use coop_core::ids::{EntryArm, IntersectionId};

    /// West to east through a crossroads at the origin, then north: (-10, 0) → (0, 0) →
    /// (0, 10), a 2 m zone at the origin.
    fn map() -> Map {
        let waypoints = vec![
            Point2::new(-10.0, 0.0),
            Point2::new(0.0, 0.0),
            Point2::new(0.0, 10.0),
        ];
        let lanes = vec![
            Lane {
                from: NodeId(0),
                to: NodeId(1),
                width: 2.0,
            },
            Lane {
                from: NodeId(1),
                to: NodeId(2),
                width: 2.0,
            },
        ];
        let zone = Intersection {
            id: IntersectionId(3),
            node: NodeId(1),
            radius: 2.0,
        };
        Map::new(waypoints, lanes, vec![zone]).unwrap()
    }

    #[test]
    fn a_path_knows_its_crossings_and_poses() {
        let map = map();
        let route = map.route(NodeId(0), NodeId(2)).unwrap();
        assert_eq!(route.lanes, vec![LaneId(0), LaneId(1)]);
        let path = Path::new(&map, NodeId(0), &route);
        assert_eq!(path.length(), 20.0);
        let [crossing] = path.crossings() else {
            panic!("one crossing: {:?}", path.crossings());
        };
        // Coming from the west (arm 2), turning left to the north.
        assert_eq!(crossing.maneuver.entry_arm, EntryArm(2));
        assert_eq!(crossing.maneuver.direction, Direction::Left);
        assert_eq!((crossing.zone_start, crossing.zone_end), (8.0, 12.0));
        assert!((crossing.stop_line - 7.7).abs() < 1e-12);
        let (point, heading) = path.pose(5.0);
        assert_eq!(point, Point2::new(-5.0, 0.0));
        assert_eq!(heading, 0.0);
        let (point, heading) = path.pose(15.0);
        assert_eq!(point, Point2::new(0.0, 5.0));
        assert!((heading - core::f64::consts::FRAC_PI_2).abs() < 1e-12);
        assert_eq!(
            path.pose(99.0).0,
            Point2::new(0.0, 10.0),
            "clamped to the end"
        );
    }

    #[test]
    fn points_project_onto_the_nearest_stretch_of_the_path() {
        let map = map();
        let path = Path::new(&map, NodeId(0), &map.route(NodeId(0), NodeId(2)).unwrap());
        // Beside the second leg, 0.5 m east of (0, 4): 14 m along.
        let (along, lateral) = path.project(Point2::new(0.5, 4.0), 0.0, 20.0).unwrap();
        assert!((along - 14.0).abs() < 1e-12 && (lateral - 0.5).abs() < 1e-12);
        // Only the first 9 m are searched: the nearest point is their end, (-1, 0).
        let (along, lateral) = path.project(Point2::new(0.5, 4.0), 0.0, 9.0).unwrap();
        assert_eq!(along, 9.0);
        assert!(
            (lateral - (2.25f64 + 16.0).sqrt()).abs() < 1e-12,
            "{lateral}"
        );
        assert_eq!(path.project(Point2::new(0.0, 0.0), 15.0, 5.0), None);
    }

    #[test]
    fn a_path_that_ends_at_an_intersection_does_not_cross_it() {
        let map = map();
        let route = map.route(NodeId(0), NodeId(1)).unwrap();
        let path = Path::new(&map, NodeId(0), &route);
        assert!(path.crossings().is_empty());
        let still = Path::new(&map, NodeId(2), &map.route(NodeId(2), NodeId(2)).unwrap());
        assert_eq!(still.length(), 0.0);
        assert_eq!(still.pose(1.0), (Point2::new(0.0, 10.0), 0.0));
    }
}
