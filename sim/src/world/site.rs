//! A site drawn as a person draws a warehouse: aisles as polylines with a width, one-way
//! or two-way, and stations (pick points, docks) on them. [`Site::build`] turns that into
//! the lane graph: a waypoint wherever aisles meet or a station is, lanes between
//! neighbouring waypoints, and an intersection (a conflict zone) wherever three or more
//! ways meet.

use std::collections::BTreeMap;

use coop::ids::IntersectionId;
use nalgebra::Point2;
use thiserror::Error;

use crate::world::map::{Intersection, Lane, Map, MapError, NodeId};

/// Points closer than this are one waypoint, m.
const SAME_POINT: f64 = 1e-3;

/// One aisle: a polyline driven along its points, or both ways.
#[derive(Debug, Clone, PartialEq)]
pub struct Aisle {
    /// Its centre line, at least two points.
    pub points: Vec<Point2<f64>>,
    /// The width of one lane, m (a two-way aisle is twice as wide).
    pub lane_width: f64,
    /// Driven both ways, on the right.
    pub two_way: bool,
}

/// A site: its aisles, its stations, and the size of its conflict zones.
#[derive(Debug, Clone, PartialEq)]
pub struct Site {
    /// The aisles.
    pub aisles: Vec<Aisle>,
    /// Points on aisles that robots drive to.
    pub stations: Vec<Point2<f64>>,
    /// The radius of every intersection's conflict zone, m.
    pub zone_radius: f64,
}

/// A site that cannot be built.
#[derive(Debug, Clone, PartialEq, Error)]
pub enum SiteError {
    /// An aisle of fewer than two points, or with a bad width or point.
    #[error("aisle {0}: it needs two or more finite points and a positive lane width")]
    BadAisle(usize),
    /// A station that is on no aisle.
    #[error("station {index} at ({x}, {y}) is on no aisle")]
    StationOffAisle {
        /// The station.
        index: usize,
        /// Where it is.
        x: f64,
        /// Where it is.
        y: f64,
    },
    /// More intersections than an MCM can name.
    #[error("too many intersections")]
    TooManyIntersections,
    /// The lane graph does not hold together.
    #[error(transparent)]
    Map(#[from] MapError),
}

/// A built site: the map, and which waypoint each station is.
#[derive(Debug, Clone, PartialEq)]
pub struct Built {
    /// The lane graph.
    pub map: Map,
    /// The waypoint of each station, in the order given.
    pub stations: Vec<NodeId>,
}

impl Site {
    /// The lane graph of the site.
    ///
    /// # Errors
    /// [`SiteError`] for aisles that are not lines, stations off the aisles, or a graph
    /// the map refuses (a conflict zone longer than a lane next to it).
    pub fn build(&self) -> Result<Built, SiteError> {
        for (index, aisle) in self.aisles.iter().enumerate() {
            let finite = aisle
                .points
                .iter()
                .all(|p| p.x.is_finite() && p.y.is_finite());
            let width = aisle.lane_width.is_finite() && aisle.lane_width > 0.0;
            if aisle.points.len() < 2 || !finite || !width {
                return Err(SiteError::BadAisle(index));
            }
        }
        let segments: Vec<(usize, Point2<f64>, Point2<f64>)> = self
            .aisles
            .iter()
            .enumerate()
            .flat_map(|(index, aisle)| aisle.points.windows(2).map(move |w| (index, w[0], w[1])))
            .collect();
        let mut points: Vec<Point2<f64>> = Vec::new();
        let node = |point: Point2<f64>, points: &mut Vec<Point2<f64>>| match points
            .iter()
            .position(|p| (p - point).norm() < SAME_POINT)
        {
            Some(found) => NodeId(found),
            None => {
                points.push(point);
                NodeId(points.len() - 1)
            }
        };
        for &(_, a, b) in &segments {
            node(a, &mut points);
            node(b, &mut points);
        }
        for (i, &(_, a, b)) in segments.iter().enumerate() {
            for &(_, c, d) in &segments[i + 1..] {
                if let Some(meet) = crossing(a, b, c, d) {
                    node(meet, &mut points);
                }
            }
        }
        let mut stations = Vec::new();
        for (index, &station) in self.stations.iter().enumerate() {
            if !segments.iter().any(|&(_, a, b)| on_segment(station, a, b)) {
                return Err(SiteError::StationOffAisle {
                    index,
                    x: station.x,
                    y: station.y,
                });
            }
            stations.push(node(station, &mut points));
        }
        let mut lanes = Vec::new();
        for &(aisle, a, b) in &segments {
            let (lane_width, two_way) = (self.aisles[aisle].lane_width, self.aisles[aisle].two_way);
            let mut on: Vec<(f64, NodeId)> = points
                .iter()
                .enumerate()
                .filter(|(_, p)| on_segment(**p, a, b))
                .map(|(i, p)| ((p - a).norm(), NodeId(i)))
                .collect();
            on.sort_by(|x, y| x.0.total_cmp(&y.0));
            for pair in on.windows(2) {
                let (from, to) = (pair[0].1, pair[1].1);
                let lane = |from, to| Lane {
                    from,
                    to,
                    width: lane_width,
                };
                lanes.push(lane(from, to));
                if two_way {
                    lanes.push(lane(to, from));
                }
            }
        }
        let mut neighbours: BTreeMap<usize, Vec<usize>> = BTreeMap::new();
        for lane in &lanes {
            for (x, y) in [(lane.from.0, lane.to.0), (lane.to.0, lane.from.0)] {
                let list = neighbours.entry(x).or_default();
                if !list.contains(&y) {
                    list.push(y);
                }
            }
        }
        let mut intersections = Vec::new();
        for (&node, around) in &neighbours {
            if around.len() >= 3 {
                let id = u16::try_from(intersections.len() + 1)
                    .map_err(|_| SiteError::TooManyIntersections)?;
                intersections.push(Intersection {
                    id: IntersectionId(id),
                    node: NodeId(node),
                    radius: self.zone_radius,
                });
            }
        }
        Ok(Built {
            map: Map::new(points, lanes, intersections)?,
            stations,
        })
    }
}

/// Whether `p` lies on the segment from `a` to `b`.
fn on_segment(p: Point2<f64>, a: Point2<f64>, b: Point2<f64>) -> bool {
    let ab = b - a;
    let t = (p - a).dot(&ab) / ab.norm_squared();
    (-1e-9..=1.0 + 1e-9).contains(&t) && (p - (a + ab * t)).norm() < SAME_POINT
}

/// Where two segments cross, if they do (not where they merely overlap).
fn crossing(a: Point2<f64>, b: Point2<f64>, c: Point2<f64>, d: Point2<f64>) -> Option<Point2<f64>> {
    let (r, s) = (b - a, d - c);
    let denominator = r.perp(&s);
    if denominator.abs() < 1e-12 {
        return None;
    }
    let t = (c - a).perp(&s) / denominator;
    let u = (c - a).perp(&r) / denominator;
    let within = |v: f64| (-1e-9..=1.0 + 1e-9).contains(&v);
    (within(t) && within(u)).then(|| a + r * t)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn line(points: &[(f64, f64)], two_way: bool) -> Aisle {
        Aisle {
            points: points.iter().map(|&(x, y)| Point2::new(x, y)).collect(),
            lane_width: 1.5,
            two_way,
        }
    }

    #[test]
    fn crossing_aisles_make_an_intersection_and_stations_split_lanes() {
        let site = Site {
            aisles: vec![
                line(&[(-10.0, 0.0), (10.0, 0.0)], true),
                line(&[(0.0, -10.0), (0.0, 10.0)], false),
            ],
            stations: vec![Point2::new(5.0, 0.0)],
            zone_radius: 1.5,
        };
        let built = site.build().unwrap();
        let map = &built.map;
        // Four ends, the crossing, the station.
        assert_eq!(map.waypoints().len(), 6);
        // Two-way: (-10 → 0, 0 → 5, 5 → 10) twice; one-way: two lanes.
        assert_eq!(map.lanes().len(), 8);
        let [zone] = map.intersections() else {
            panic!("one intersection: {:?}", map.intersections());
        };
        assert_eq!(map.waypoint(zone.node), Point2::new(0.0, 0.0));
        assert_eq!(map.waypoint(built.stations[0]), Point2::new(5.0, 0.0));
        let route = map.route(NodeId(2), built.stations[0]).unwrap();
        assert_eq!(route.length, 15.0, "down the one-way aisle and east");
    }

    #[test]
    fn bad_sites_are_refused() {
        let aisle = line(&[(0.0, 0.0), (10.0, 0.0)], true);
        let off = Site {
            aisles: vec![aisle.clone()],
            stations: vec![Point2::new(5.0, 1.0)],
            zone_radius: 1.0,
        };
        assert!(matches!(
            off.build(),
            Err(SiteError::StationOffAisle { index: 0, .. })
        ));
        let short = Site {
            aisles: vec![line(&[(0.0, 0.0)], true)],
            stations: vec![],
            zone_radius: 1.0,
        };
        assert_eq!(short.build(), Err(SiteError::BadAisle(0)));
        let cramped = Site {
            aisles: vec![aisle, line(&[(5.0, -1.0), (5.0, 5.0)], true)],
            stations: vec![],
            zone_radius: 2.0,
        };
        assert!(matches!(
            cramped.build(),
            Err(SiteError::Map(MapError::ZoneTooLarge { .. }))
        ));
    }
}
