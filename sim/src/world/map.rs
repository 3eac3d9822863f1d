//! The site as a lane graph: waypoints joined by directed lanes of given widths, and
//! intersections, each a conflict zone around a waypoint (the square where the aisles
//! cross, `radius` either side of it) with a stop line on every lane that enters it.

use core::f64::consts::{FRAC_PI_2, FRAC_PI_4, PI, TAU};
use std::cmp::Ordering;
use std::collections::BinaryHeap;

use coop::ManeuverContainer;
use coop::codes::Direction;
use coop::ids::{EntryArm, IntersectionId};
use nalgebra::Point2;
use thiserror::Error;

/// A waypoint, by its index in the map.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub struct NodeId(pub usize);

/// A lane, by its index in the map.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub struct LaneId(pub usize);

/// A one-way lane between two waypoints. A two-way aisle is two lanes.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Lane {
    /// Where it starts.
    pub from: NodeId,
    /// Where it ends.
    pub to: NodeId,
    /// Its width, m: whether a robot can pass an obstacle in it.
    pub width: f64,
}

/// An intersection: the waypoint it is built around and the half-size of its conflict zone.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Intersection {
    /// Its id in MCMs.
    pub id: IntersectionId,
    /// Its centre.
    pub node: NodeId,
    /// The conflict zone reaches this far from the centre along each lane, m.
    pub radius: f64,
}

/// A map that does not hold together.
#[derive(Debug, Clone, PartialEq, Error)]
pub enum MapError {
    /// A waypoint with a coordinate that is not a finite number.
    #[error("waypoint {0} is not at a finite position")]
    Waypoint(usize),
    /// A lane from or to a waypoint that does not exist.
    #[error("lane {lane} joins waypoint {node}, which does not exist")]
    UnknownNode {
        /// The lane.
        lane: usize,
        /// The missing waypoint.
        node: usize,
    },
    /// A lane of zero length or a width that is not positive.
    #[error("lane {0} has no length or no width")]
    Degenerate(usize),
    /// An intersection around a missing waypoint, or with a bad radius.
    #[error("intersection {0}: no such waypoint, or a radius that is not positive")]
    BadIntersection(u16),
    /// Two intersections with one id, or around one waypoint.
    #[error("intersection {0} is defined twice")]
    DuplicateIntersection(u16),
    /// Conflict zones that leave nothing of a lane between them.
    #[error(
        "intersection {intersection}: lane {lane} is no longer than the conflict zones at its ends"
    )]
    ZoneTooLarge {
        /// The intersection.
        intersection: u16,
        /// The lane.
        lane: usize,
    },
}

/// The lane graph of a site.
#[derive(Debug, Clone, PartialEq)]
pub struct Map {
    waypoints: Vec<Point2<f64>>,
    lanes: Vec<Lane>,
    /// The lanes leaving each waypoint.
    leaving: Vec<Vec<LaneId>>,
    intersections: Vec<Intersection>,
    /// The intersection at each waypoint, if any (its index in `intersections`): routing
    /// asks at every lane it weighs.
    intersection_of: Vec<Option<usize>>,
}

/// A way from one waypoint to another: its lanes in order.
#[derive(Debug, Clone, PartialEq)]
pub struct Route {
    /// The lanes, first to last.
    pub lanes: Vec<LaneId>,
    /// Its length, m.
    pub length: f64,
}

impl Map {
    /// A checked map.
    pub fn new(
        waypoints: Vec<Point2<f64>>,
        lanes: Vec<Lane>,
        intersections: Vec<Intersection>,
    ) -> Result<Self, MapError> {
        if let Some(bad) = waypoints
            .iter()
            .position(|point| !(point.x.is_finite() && point.y.is_finite()))
        {
            return Err(MapError::Waypoint(bad));
        }
        let mut leaving = vec![Vec::new(); waypoints.len()];
        for (index, lane) in lanes.iter().enumerate() {
            for node in [lane.from, lane.to] {
                if node.0 >= waypoints.len() {
                    return Err(MapError::UnknownNode {
                        lane: index,
                        node: node.0,
                    });
                }
            }
            let length = (waypoints[lane.to.0] - waypoints[lane.from.0]).norm();
            if length <= 0.0 || !(lane.width.is_finite() && lane.width > 0.0) {
                return Err(MapError::Degenerate(index));
            }
            leaving[lane.from.0].push(LaneId(index));
        }
        let mut map = Self {
            intersection_of: vec![None; waypoints.len()],
            waypoints,
            lanes,
            leaving,
            intersections,
        };
        // The first at a waypoint, should there be two (which the check refuses).
        for (index, intersection) in map.intersections.iter().enumerate().rev() {
            if let Some(slot) = map.intersection_of.get_mut(intersection.node.0) {
                *slot = Some(index);
            }
        }
        map.check_intersections()?;
        Ok(map)
    }

    fn check_intersections(&self) -> Result<(), MapError> {
        for (index, intersection) in self.intersections.iter().enumerate() {
            let id = intersection.id.0;
            if intersection.node.0 >= self.waypoints.len()
                || !(intersection.radius.is_finite() && intersection.radius > 0.0)
            {
                return Err(MapError::BadIntersection(id));
            }
            if self.intersections[..index]
                .iter()
                .any(|other| other.id == intersection.id || other.node == intersection.node)
            {
                return Err(MapError::DuplicateIntersection(id));
            }
        }
        // A lane must reach out of the zones at both its ends.
        for (index, lane) in self.lanes.iter().enumerate() {
            let zone = |node| self.intersection_at(node).map_or(0.0, |i| i.radius);
            if self.length(LaneId(index)) <= zone(lane.from) + zone(lane.to) {
                let at = self
                    .intersection_at(lane.to)
                    .or(self.intersection_at(lane.from));
                return Err(MapError::ZoneTooLarge {
                    intersection: at.map_or(0, |i| i.id.0),
                    lane: index,
                });
            }
        }
        Ok(())
    }

    /// A plus-shaped crossroads: centre waypoint 0, arm ends east 1, north 2, west 3 and
    /// south 4, each `arm` metres away along a two-way aisle of two lanes `lane_width`
    /// wide (into the centre: lane `2·(k − 1)`, out to arm k: lane `2·(k − 1) + 1`), and a
    /// conflict zone of `radius` around the centre.
    ///
    /// # Errors
    /// [`MapError`] for sizes the map cannot hold (a zone as long as an arm).
    pub fn crossroads(
        id: IntersectionId,
        arm: f64,
        radius: f64,
        lane_width: f64,
    ) -> Result<Self, MapError> {
        let points = [(0.0, 0.0), (arm, 0.0), (0.0, arm), (-arm, 0.0), (0.0, -arm)];
        let waypoints = points.iter().map(|&(x, y)| Point2::new(x, y)).collect();
        let lanes = (1..=4)
            .flat_map(|end| {
                let lane = |from, to| Lane {
                    from: NodeId(from),
                    to: NodeId(to),
                    width: lane_width,
                };
                [lane(end, 0), lane(0, end)]
            })
            .collect();
        let zone = Intersection {
            id,
            node: NodeId(0),
            radius,
        };
        Self::new(waypoints, lanes, vec![zone])
    }

    /// Where a waypoint is.
    pub fn waypoint(&self, node: NodeId) -> Point2<f64> {
        self.waypoints[node.0]
    }

    /// Every waypoint.
    pub fn waypoints(&self) -> &[Point2<f64>] {
        &self.waypoints
    }

    /// A lane.
    pub fn lane(&self, lane: LaneId) -> &Lane {
        &self.lanes[lane.0]
    }

    /// Every lane.
    pub fn lanes(&self) -> &[Lane] {
        &self.lanes
    }

    /// Every intersection.
    pub fn intersections(&self) -> &[Intersection] {
        &self.intersections
    }

    /// The intersection built around `node`, if any.
    pub fn intersection_at(&self, node: NodeId) -> Option<&Intersection> {
        let index = (*self.intersection_of.get(node.0)?)?;
        self.intersections.get(index)
    }

    /// A lane's length, m.
    pub fn length(&self, lane: LaneId) -> f64 {
        let lane = &self.lanes[lane.0];
        (self.waypoints[lane.to.0] - self.waypoints[lane.from.0]).norm()
    }

    /// Where a robot drives a lane: from its start to its end, kept to the right half of
    /// a two-way aisle (a lane whose reverse is also in the map) by half the lane's width.
    pub fn lane_ends(&self, lane: LaneId) -> (Point2<f64>, Point2<f64>) {
        let Lane { from, to, width } = self.lanes[lane.0];
        let (a, b) = (self.waypoints[from.0], self.waypoints[to.0]);
        let two_way = self.leaving[to.0]
            .iter()
            .any(|&other| self.lanes[other.0].to == from);
        if !two_way {
            return (a, b);
        }
        let along = (b - a).normalize();
        let right = nalgebra::Vector2::new(along.y, -along.x) * (width / 2.0);
        (a + right, b + right)
    }

    /// The shortest route from `from` to `to` along the lanes' directions, if there is one
    /// (ties broken by waypoint index, so every run plans the same route).
    pub fn route(&self, from: NodeId, to: NodeId) -> Option<Route> {
        self.route_avoiding(from, to, &[], None)
    }

    /// The lane that runs the other way between the same two waypoints: the other half of
    /// a two-way aisle.
    pub fn reverse(&self, lane: LaneId) -> Option<LaneId> {
        let Lane { from, to, .. } = self.lanes[lane.0];
        self.leaving[to.0]
            .iter()
            .copied()
            .find(|&other| self.lanes[other.0].to == from)
    }

    /// The lane whose driven half holds `point` (within half its width of the line a robot
    /// drives, [`Map::lane_ends`]), and how far along that lane the point is; the nearest
    /// line if several hold it.
    pub fn lane_holding(&self, point: Point2<f64>) -> Option<(LaneId, f64)> {
        let mut best: Option<(LaneId, f64, f64)> = None;
        for (index, lane) in self.lanes.iter().enumerate() {
            let (a, b) = self.lane_ends(LaneId(index));
            let length = (b - a).norm();
            let along = (point - a).dot(&((b - a) / length));
            if !(0.0..=length).contains(&along) {
                continue;
            }
            let off = (point - (a + (b - a) * (along / length))).norm();
            if off <= lane.width / 2.0 && best.is_none_or(|(_, _, nearest)| off < nearest) {
                best = Some((LaneId(index), along, off));
            }
        }
        best.map(|(lane, along, _)| (lane, along))
    }

    /// [`Map::route`] without the lanes in `blocked` (goods that cannot be passed), for a
    /// robot that comes into `from` by lane `arriving` if it is on its way already. A route
    /// turns back (a lane, then its reverse) only at an intersection, where the turn is
    /// negotiated like any other; elsewhere a robot would swing across the other lane
    /// unannounced.
    pub fn route_avoiding(
        &self,
        from: NodeId,
        to: NodeId,
        blocked: &[LaneId],
        arriving: Option<LaneId>,
    ) -> Option<Route> {
        #[derive(PartialEq)]
        struct Entry(f64, LaneId);
        impl Eq for Entry {}
        impl Ord for Entry {
            // A min-heap on distance, then on the lane.
            fn cmp(&self, other: &Self) -> Ordering {
                other
                    .0
                    .total_cmp(&self.0)
                    .then_with(|| other.1.cmp(&self.1))
            }
        }
        impl PartialOrd for Entry {
            fn partial_cmp(&self, other: &Self) -> Option<Ordering> {
                Some(self.cmp(other))
            }
        }
        if from.0 >= self.waypoints.len() || to.0 >= self.waypoints.len() {
            return None;
        }
        if from == to {
            return Some(Route {
                lanes: Vec::new(),
                length: 0.0,
            });
        }
        // Edge-based: the state is the lane a robot arrived by, so that turning back can
        // depend on where it happens.
        let may_follow = |before: Option<LaneId>, next: LaneId| {
            !blocked.contains(&next)
                && before.is_none_or(|before| {
                    self.intersection_at(self.lanes[before.0].to).is_some()
                        || self.lanes[next.0].to != self.lanes[before.0].from
                })
        };
        let mut distance = vec![f64::INFINITY; self.lanes.len()];
        let mut via: Vec<Option<LaneId>> = vec![None; self.lanes.len()];
        let mut queue = BinaryHeap::new();
        for &lane in self.leaving[from.0]
            .iter()
            .filter(|&&l| may_follow(arriving, l))
        {
            distance[lane.0] = self.length(lane);
            queue.push(Entry(distance[lane.0], lane));
        }
        let mut last = None;
        while let Some(Entry(so_far, lane)) = queue.pop() {
            if so_far > distance[lane.0] {
                continue;
            }
            let end = self.lanes[lane.0].to;
            if end == to {
                last = Some(lane);
                break;
            }
            for &next in self.leaving[end.0]
                .iter()
                .filter(|&&n| may_follow(Some(lane), n))
            {
                let through = so_far + self.length(next);
                if through < distance[next.0] {
                    distance[next.0] = through;
                    via[next.0] = Some(lane);
                    queue.push(Entry(through, next));
                }
            }
        }
        let last = last?;
        let mut lanes = vec![last];
        while let Some(before) = via[lanes[lanes.len() - 1].0] {
            lanes.push(before);
        }
        lanes.reverse();
        Some(Route {
            length: distance[last.0],
            lanes,
        })
    }

    /// The maneuver of a robot that enters the intersection at the end of `incoming` and
    /// leaves it by `outgoing`, as its MCM states it: the arm it comes from (0 east,
    /// 1 north, 2 west, 3 south, as `ConflictTable::four_way` numbers them) and where it
    /// turns. `None` if the two lanes do not meet at an intersection.
    pub fn maneuver(&self, incoming: LaneId, outgoing: LaneId) -> Option<ManeuverContainer> {
        let (into, out) = (&self.lanes[incoming.0], &self.lanes[outgoing.0]);
        if into.to != out.from {
            return None;
        }
        let intersection = self.intersection_at(into.to)?;
        let centre = self.waypoint(intersection.node);
        let from = self.waypoint(into.from) - centre;
        let arm = (from.y.atan2(from.x) / FRAC_PI_2).round().rem_euclid(4.0);
        let heading_in = angle(self.waypoint(into.to) - self.waypoint(into.from));
        let heading_out = angle(self.waypoint(out.to) - self.waypoint(out.from));
        let turn = (heading_out - heading_in + PI).rem_euclid(TAU) - PI;
        let direction = if turn.abs() <= FRAC_PI_4 {
            Direction::Straight
        } else if turn.abs() > 3.0 * FRAC_PI_4 {
            Direction::UTurn
        } else if turn > 0.0 {
            // Counter-clockwise is left.
            Direction::Left
        } else {
            Direction::Right
        };
        Some(ManeuverContainer {
            id_intersection: intersection.id,
            direction,
            // In 0..4 by construction.
            entry_arm: EntryArm(arm as u8),
        })
    }
}

fn angle(vector: nalgebra::Vector2<f64>) -> f64 {
    vector.y.atan2(vector.x)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A plus-shaped crossroads with 10 m arms and a 2 m conflict zone.
    fn crossroads() -> Map {
        Map::crossroads(IntersectionId(7), 10.0, 2.0, 2.0).unwrap()
    }

    /// The lane from arm waypoint `arm` into the centre, and from the centre out to it.
    fn into(arm: usize) -> LaneId {
        LaneId((arm - 1) * 2)
    }
    fn out(arm: usize) -> LaneId {
        LaneId((arm - 1) * 2 + 1)
    }

    #[test]
    fn routes_follow_the_lanes() {
        let map = crossroads();
        let route = map.route(NodeId(1), NodeId(3)).unwrap();
        assert_eq!(route.lanes, vec![into(1), out(3)]);
        assert!((route.length - 20.0).abs() < 1e-12);
        assert_eq!(map.route(NodeId(1), NodeId(1)).unwrap().lanes, vec![]);
        // One-way: without the lanes out of the centre, nothing is reachable from it.
        let one_way = Map::new(
            map.waypoints().to_vec(),
            (1..=4).map(|arm| *map.lane(into(arm))).collect(),
            vec![],
        )
        .unwrap();
        assert_eq!(one_way.route(NodeId(0), NodeId(1)), None);
        assert_eq!(one_way.route(NodeId(1), NodeId(9)), None);
    }

    #[test]
    fn blocked_lanes_are_routed_around_and_points_find_their_lane() {
        let map = crossroads();
        assert_eq!(map.reverse(into(2)), Some(out(2)));
        assert_eq!(
            map.route_avoiding(NodeId(1), NodeId(3), &[into(1)], None),
            None
        );
        // A U-turn is for intersections: at the end of arm 1 there is none...
        assert_eq!(
            map.route_avoiding(NodeId(1), NodeId(3), &[], Some(out(1))),
            None
        );
        // ...in the centre, one may turn back to where it came from.
        let back = map
            .route_avoiding(NodeId(0), NodeId(1), &[], Some(into(1)))
            .unwrap();
        assert_eq!(back.lanes, vec![out(1)]);
        let one_way = Map::new(map.waypoints().to_vec(), vec![*map.lane(into(2))], vec![]).unwrap();
        assert_eq!(one_way.reverse(LaneId(0)), None);
        // Into the centre from the north, 4 m down: its driven line is x = -1 (west).
        let (lane, along) = map.lane_holding(Point2::new(-1.5, 6.0)).unwrap();
        assert_eq!(lane, into(2));
        assert!((along - 4.0).abs() < 1e-12);
        assert_eq!(map.lane_holding(Point2::new(1.2, 6.0)).unwrap().0, out(2));
        assert_eq!(
            map.lane_holding(Point2::new(5.0, 5.0)),
            None,
            "off every aisle"
        );
    }

    #[test]
    fn maneuvers_name_the_arm_and_the_turn_as_the_conflict_table_does() {
        let map = crossroads();
        let m = |from, to| map.maneuver(into(from), out(to)).unwrap();
        // From the east (arm waypoint 1), heading west.
        assert_eq!(m(1, 3).entry_arm, EntryArm(0));
        assert_eq!(m(1, 3).direction, Direction::Straight);
        assert_eq!(m(1, 4).direction, Direction::Left); // west, then south
        assert_eq!(m(1, 2).direction, Direction::Right); // west, then north
        assert_eq!(m(1, 1).direction, Direction::UTurn);
        assert_eq!(m(2, 4).entry_arm, EntryArm(1));
        assert_eq!(m(3, 1).entry_arm, EntryArm(2));
        assert_eq!(m(4, 2).entry_arm, EntryArm(3));
        assert_eq!(m(4, 2).id_intersection, IntersectionId(7));
        assert_eq!(
            map.maneuver(out(1), into(1)),
            None,
            "they meet at no intersection"
        );
    }

    #[test]
    fn two_way_aisles_are_driven_on_the_right() {
        let map = crossroads();
        // Into the centre from the east: heading west, the right is north.
        let (from, to) = map.lane_ends(into(1));
        assert_eq!((from, to), (Point2::new(10.0, 1.0), Point2::new(0.0, 1.0)));
        // Out to the east: heading east, the right is south.
        assert_eq!(map.lane_ends(out(1)).1, Point2::new(10.0, -1.0));
        let one_way = Map::new(map.waypoints().to_vec(), vec![*map.lane(into(2))], vec![]).unwrap();
        assert_eq!(
            one_way.lane_ends(LaneId(0)),
            (Point2::new(0.0, 10.0), Point2::new(0.0, 0.0))
        );
    }

    #[test]
    fn broken_maps_are_refused() {
        let map = crossroads();
        let waypoints = map.waypoints().to_vec();
        let lanes = map.lanes().to_vec();
        let zone = map.intersections()[0];
        let mut bad_lane = lanes.clone();
        bad_lane[0].to = NodeId(40);
        assert_eq!(
            Map::new(waypoints.clone(), bad_lane, vec![]),
            Err(MapError::UnknownNode { lane: 0, node: 40 })
        );
        let mut thin = lanes.clone();
        thin[3].width = 0.0;
        assert_eq!(
            Map::new(waypoints.clone(), thin, vec![]),
            Err(MapError::Degenerate(3))
        );
        let huge = Intersection {
            radius: 10.0,
            ..zone
        };
        assert!(matches!(
            Map::new(waypoints.clone(), lanes.clone(), vec![huge]),
            Err(MapError::ZoneTooLarge {
                intersection: 7,
                ..
            })
        ));
        assert_eq!(
            Map::new(waypoints.clone(), lanes.clone(), vec![zone, zone]),
            Err(MapError::DuplicateIntersection(7))
        );
        let mut nowhere = waypoints;
        nowhere[2].y = f64::NAN;
        assert_eq!(Map::new(nowhere, lanes, vec![]), Err(MapError::Waypoint(2)));
    }
}
