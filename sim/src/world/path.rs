//! A route laid out as a robot drives it: a polyline measured by distance along it, and
//! the intersections on it with their stop lines and conflict zones.

use coop::ManeuverContainer;
use nalgebra::{Point2, Vector2};

use crate::world::map::{Lane, LaneId, Map, NodeId, Route};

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
    /// Each lane driven, with where on the path it starts and ends.
    legs: Vec<Leg>,
}

/// One lane of a path.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Leg {
    /// The lane.
    pub lane: LaneId,
    /// Where the path enters it.
    pub start: f64,
    /// Where the path leaves it.
    pub end: f64,
}

/// Where a robot drives `lane` ([`Map::lane_ends`]), cut back by the conflict zone at its
/// start (`enters`: it comes from an intersection) and at its end (`leaves`: it goes on
/// through one): a zone of radius r is the square where the aisles cross, r either side
/// of the centre along each.
fn driven(map: &Map, lane: LaneId, enters: bool, leaves: bool) -> (Point2<f64>, Point2<f64>) {
    let (from, to) = map.lane_ends(lane);
    let direction = (to - from).normalize();
    let zone = |node, cut: bool| {
        map.intersection_at(node)
            .filter(|_| cut)
            .map_or(0.0, |intersection| intersection.radius)
    };
    let Lane { from: a, to: b, .. } = *map.lane(lane);
    (
        from + direction * zone(a, enters),
        to - direction * zone(b, leaves),
    )
}

/// Where the line through `a` and `b` meets the line through `c` and `d`; `None` if they
/// are parallel (straight on, or turning back).
fn meeting(a: Point2<f64>, b: Point2<f64>, c: Point2<f64>, d: Point2<f64>) -> Option<Point2<f64>> {
    let (r, s) = (b - a, d - c);
    let denominator = r.perp(&s);
    if denominator.abs() < 1e-9 * r.norm() * s.norm() {
        return None;
    }
    Some(a + r * ((c - a).perp(&s) / denominator))
}

/// Why a detour cannot be driven.
#[derive(Debug, Clone, Copy, PartialEq, Eq, thiserror::Error)]
pub enum DetourError {
    /// It would bend where the path already bends (a lane's end).
    #[error("the detour does not fit on one straight stretch")]
    NotStraight,
    /// It would swerve near an intersection, where robots must keep their lanes.
    #[error("the detour reaches an intersection")]
    AtIntersection,
}

impl Path {
    /// Lays `route` out from `start`. A route with no lanes is a path of one point. On a
    /// two-way aisle the path keeps to the right half ([`Map::lane_ends`]); it crosses from
    /// one lane's end to the next one's start inside the intersection.
    pub fn new(map: &Map, start: NodeId, route: &Route) -> Self {
        Self::lay(map, map.waypoint(start), None, route)
    }

    /// Lays `route` out from `point`, a robot somewhere beside the route's first lane (a
    /// U-turn into the reverse lane, a new plan in mid-lane): it joins that lane where the
    /// lane passes nearest, then follows the route.
    pub fn joining(map: &Map, point: Point2<f64>, route: &Route) -> Self {
        Self::lay(map, point, Some(point), route)
    }

    /// Lays `route` out from `point`, joining its first lane where that lane passes
    /// nearest to `towards` (turning back: a little behind, away from what blocks the way).
    pub fn joining_towards(
        map: &Map,
        point: Point2<f64>,
        towards: Point2<f64>,
        route: &Route,
    ) -> Self {
        Self::lay(map, point, Some(towards), route)
    }

    fn lay(map: &Map, start: Point2<f64>, entry: Option<Point2<f64>>, route: &Route) -> Self {
        let mut path = Self {
            points: Vec::new(),
            at: Vec::new(),
            crossings: Vec::new(),
            legs: Vec::new(),
        };
        if entry.is_some() || route.lanes.is_empty() {
            path.extend(start);
        }
        // Where the last lane turned into this one, at a corner.
        let mut corner: Option<Point2<f64>> = None;
        for (index, &lane) in route.lanes.iter().enumerate() {
            let next = route.lanes.get(index + 1).copied();
            let (mut from, mut to) = driven(map, lane, index > 0, next.is_some());
            from = corner.take().unwrap_or(from);
            // A bend that is not an intersection: the two lanes' lines meet at the corner.
            if let Some(next) = next.filter(|_| map.intersection_at(map.lane(lane).to).is_none()) {
                let (a, b) = driven(map, next, false, false);
                if let Some(meet) = meeting(from, to, a, b) {
                    to = meet;
                    corner = Some(meet);
                }
            }
            if let (0, Some(point)) = (index, entry) {
                let line = to - from;
                let along = (point - from).dot(&line) / line.norm_squared();
                from += line * along.clamp(0.0, 1.0);
            }
            path.extend(from);
            let lane_start = path.length();
            path.extend(to);
            path.legs.push(Leg {
                lane,
                start: lane_start,
                end: path.length(),
            });
            // The end of every lane but the last may be an intersection the path crosses:
            // the lanes stop at the edge of its zone, and the path crosses it straight.
            let Some(next) = next else {
                continue;
            };
            if let Some(maneuver) = map.maneuver(lane, next) {
                let zone_start = path.length();
                let zone_end = zone_start + (driven(map, next, true, false).0 - to).norm();
                path.crossings.push(Crossing {
                    maneuver,
                    stop_line: (zone_start - STOP_LINE_MARGIN).max(lane_start),
                    zone_start,
                    zone_end,
                });
            }
        }
        path
    }

    /// The same path swerving `shift` metres to the left (negative: to the right) to pass
    /// something: it leaves the line at `start`, is fully aside from `from` to `to`, and
    /// is back on the line at `end` (distances along the path, in that order). Everything
    /// after it moves on by what the swerve adds.
    ///
    /// # Errors
    /// [`DetourError`] when the stretch bends or comes near a crossing.
    pub fn detour(
        &self,
        [start, from, to, end]: [f64; 4],
        shift: f64,
    ) -> Result<Self, DetourError> {
        // The stretch may hold waypoints (a station on the aisle), not bends.
        let (first, last) = (self.segment(start), self.segment(end));
        let direction =
            |segment: usize| (self.points[segment + 1] - self.points[segment]).normalize();
        if end > self.length()
            || (first..=last).any(|k| (direction(k) - direction(first)).norm() > 1e-9)
        {
            return Err(DetourError::NotStraight);
        }
        if self
            .crossings
            .iter()
            .any(|c| start < c.zone_end && end > c.stop_line)
        {
            return Err(DetourError::AtIntersection);
        }
        let heading = self.pose(start).1;
        let left = Vector2::new(-heading.sin(), heading.cos()) * shift;
        let on = |along: f64| self.pose(along).0;
        let mut path = Self {
            points: Vec::new(),
            at: Vec::new(),
            crossings: Vec::new(),
            legs: Vec::new(),
        };
        for &p in &self.points[..=first] {
            path.extend(p);
        }
        for p in [on(start), on(from) + left, on(to) + left, on(end)] {
            path.extend(p);
        }
        for &p in &self.points[last + 1..] {
            path.extend(p);
        }
        let added = path.length() - self.length();
        let moved = |along: f64| if along >= end { along + added } else { along };
        path.crossings = self
            .crossings
            .iter()
            .map(|c| Crossing {
                stop_line: moved(c.stop_line),
                zone_start: moved(c.zone_start),
                zone_end: moved(c.zone_end),
                ..*c
            })
            .collect();
        path.legs = self
            .legs
            .iter()
            .map(|leg| Leg {
                start: moved(leg.start),
                end: if leg.end >= end {
                    leg.end + added
                } else {
                    leg.end
                },
                ..*leg
            })
            .collect();
        Ok(path)
    }

    /// Continues the polyline to `point` (nothing if it is already there).
    fn extend(&mut self, point: Point2<f64>) {
        match self.points.last() {
            None => {
                self.points.push(point);
                self.at.push(0.0);
            }
            // Nearer than a micrometre is the same point (a projection's rounding).
            Some(&last) if (point - last).norm() > 1e-6 => {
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

    /// The lanes it drives, in order.
    pub fn legs(&self) -> &[Leg] {
        &self.legs
    }

    /// The lane it is on at `along`: the last one entered.
    pub fn leg_at(&self, along: f64) -> Option<&Leg> {
        self.legs.iter().rev().find(|leg| leg.start <= along)
    }

    /// How far `point` is to the left of the path at `along` (negative: to the right).
    pub fn lateral(&self, point: Point2<f64>, along: f64) -> f64 {
        let (on, heading) = self.pose(along);
        (point - on).dot(&Vector2::new(-heading.sin(), heading.cos()))
    }

    /// Where the robot is at `along` (clamped to the path), and which way it faces.
    pub fn pose(&self, along: f64) -> (Point2<f64>, f64) {
        let along = along.clamp(0.0, self.length());
        if self.points.len() < 2 {
            return (self.points[0], 0.0);
        }
        let segment = self.segment(along);
        let (a, b) = (self.points[segment], self.points[segment + 1]);
        let direction: Vector2<f64> = b - a;
        let length = direction.norm();
        let fraction = (along - self.at[segment]) / length;
        (a + direction * fraction, direction.y.atan2(direction.x))
    }

    /// The segment of the polyline that holds `along` (the first, at a vertex).
    fn segment(&self, along: f64) -> usize {
        self.at
            .windows(2)
            .position(|pair| along <= pair[1])
            .unwrap_or(0)
            .min(self.points.len().saturating_sub(2))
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
    use crate::world::map::{Intersection, Lane, LaneId};
    use coop::codes::Direction;
    use coop::ids::{EntryArm, IntersectionId};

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
        // The lanes stop 2 m from the centre; the corner is cut straight across the zone.
        let chord = 8f64.sqrt();
        assert!((path.length() - (16.0 + chord)).abs() < 1e-12);
        let [crossing] = path.crossings() else {
            panic!("one crossing: {:?}", path.crossings());
        };
        // Coming from the west (arm 2), turning left to the north.
        assert_eq!(crossing.maneuver.entry_arm, EntryArm(2));
        assert_eq!(crossing.maneuver.direction, Direction::Left);
        assert_eq!(crossing.zone_start, 8.0);
        assert!((crossing.zone_end - (8.0 + chord)).abs() < 1e-12);
        assert!((crossing.stop_line - 7.7).abs() < 1e-12);
        let (point, heading) = path.pose(5.0);
        assert_eq!(point, Point2::new(-5.0, 0.0));
        assert_eq!(heading, 0.0);
        let (point, heading) = path.pose(11.0 + chord);
        assert!((point - Point2::new(0.0, 5.0)).norm() < 1e-12);
        assert!((heading - core::f64::consts::FRAC_PI_2).abs() < 1e-12);
        let end = path.pose(99.0).0;
        assert!(
            (end - Point2::new(0.0, 10.0)).norm() < 1e-12,
            "clamped to the end"
        );
    }

    #[test]
    fn a_detour_swerves_aside_and_moves_what_follows() {
        let map = map();
        let path = Path::new(&map, NodeId(0), &map.route(NodeId(0), NodeId(2)).unwrap());
        let swerved = path.detour([1.0, 2.0, 4.0, 5.0], -0.5).unwrap();
        let added = 2.0 * ((1.0f64 + 0.25).sqrt() - 1.0);
        assert!((swerved.length() - (path.length() + added)).abs() < 1e-12);
        // Fully aside, to the right of eastward travel: south.
        let (point, _) = swerved.pose(3.0 + added / 2.0);
        assert!((point - Point2::new(-7.0, -0.5)).norm() < 1e-9, "{point}");
        assert!((path.lateral(point, 3.0) + 0.5).abs() < 1e-9);
        let (before, after) = (path.crossings()[0], swerved.crossings()[0]);
        assert!((after.zone_start - before.zone_start - added).abs() < 1e-12);
        assert!((swerved.legs()[1].start - path.legs()[1].start - added).abs() < 1e-12);
        assert_eq!(swerved.pose(0.5), path.pose(0.5), "unchanged before it");
        assert_eq!(
            path.detour([6.0, 6.5, 7.5, 8.0], 0.5),
            Err(DetourError::AtIntersection)
        );
        assert_eq!(
            path.detour([9.0, 9.5, 10.5, 11.0], 0.5),
            Err(DetourError::NotStraight)
        );
    }

    #[test]
    fn a_detour_may_span_a_waypoint_on_a_straight_aisle() {
        let waypoints = vec![
            Point2::new(0.0, 0.0),
            Point2::new(5.0, 0.0),
            Point2::new(10.0, 0.0),
        ];
        let lane = |from, to| Lane {
            from: NodeId(from),
            to: NodeId(to),
            width: 2.0,
        };
        let map = Map::new(waypoints, vec![lane(0, 1), lane(1, 2)], vec![]).unwrap();
        let path = Path::new(&map, NodeId(0), &map.route(NodeId(0), NodeId(2)).unwrap());
        let swerved = path.detour([3.0, 4.0, 6.0, 7.0], 0.5).unwrap();
        assert!((swerved.pose(5.0 + (swerved.length() - 10.0) / 2.0).0.y - 0.5).abs() < 1e-9);
        assert_eq!(
            path.detour([8.0, 9.0, 9.5, 10.5], 0.5),
            Err(DetourError::NotStraight)
        );
    }

    #[test]
    fn a_two_way_aisle_turns_its_corner_where_the_lanes_meet() {
        let waypoints = vec![
            Point2::new(0.0, 0.0),
            Point2::new(10.0, 0.0),
            Point2::new(10.0, 10.0),
        ];
        let lane = |from, to| Lane {
            from: NodeId(from),
            to: NodeId(to),
            width: 2.0,
        };
        let lanes = vec![lane(0, 1), lane(1, 0), lane(1, 2), lane(2, 1)];
        let map = Map::new(waypoints, lanes, vec![]).unwrap();
        let path = Path::new(&map, NodeId(0), &map.route(NodeId(0), NodeId(2)).unwrap());
        // East on y = -1, north on x = 11: the corner is (11, -1), never a step back.
        assert!((path.length() - 22.0).abs() < 1e-12, "{}", path.length());
        assert!((path.pose(11.0).0 - Point2::new(11.0, -1.0)).norm() < 1e-12);
    }

    #[test]
    fn a_path_can_join_its_first_lane_from_beside_it() {
        let map = map();
        let route = map.route(NodeId(0), NodeId(2)).unwrap();
        let path = Path::joining(&map, Point2::new(-5.0, 0.5), &route);
        assert!((path.length() - (11.5 + 8f64.sqrt())).abs() < 1e-12);
        assert_eq!(path.pose(0.0).0, Point2::new(-5.0, 0.5));
        assert_eq!(path.legs()[0].start, 0.5);
        assert_eq!(path.leg_at(0.2).map(|leg| leg.lane), None);
        assert_eq!(path.leg_at(7.0).map(|leg| leg.lane), Some(LaneId(1)));
        let crossing = path.crossings()[0];
        assert!((crossing.zone_start - 3.5).abs() < 1e-12);
    }

    #[test]
    fn points_project_onto_the_nearest_stretch_of_the_path() {
        let map = map();
        let path = Path::new(&map, NodeId(0), &map.route(NodeId(0), NodeId(2)).unwrap());
        let chord = 8f64.sqrt();
        // Beside the second leg, 0.5 m east of (0, 4): 2 m into it.
        let (along, lateral) = path.project(Point2::new(0.5, 4.0), 0.0, 20.0).unwrap();
        assert!((along - (10.0 + chord)).abs() < 1e-12 && (lateral - 0.5).abs() < 1e-12);
        // Only the first 7 m are searched: the nearest point is their end, (-3, 0).
        let (along, lateral) = path.project(Point2::new(0.5, 4.0), 0.0, 7.0).unwrap();
        assert_eq!(along, 7.0);
        assert!(
            (lateral - (12.25f64 + 16.0).sqrt()).abs() < 1e-12,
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
