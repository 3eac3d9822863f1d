//! What is in the robots' way besides each other: goods dropped in an aisle, scattered at
//! random positions in the lanes as the paper's simulation does, and pedestrians crossing
//! aisles.

use coop::codes::ObjectClass;
use coop::ids::TrackId;
use coop::random::SplitMix64;
use nalgebra::{Point2, Vector2};

use crate::world::map::{LaneId, Map};
use crate::world::sensors::Body;

/// The smallest and largest goods scattered, radius in m.
pub const GOODS_RADIUS: (f64, f64) = (0.25, 0.5);
/// Goods are scattered at least this far from a waypoint (an intersection, a station), m.
pub const CLEAR_OF_WAYPOINTS: f64 = 4.0;

/// `count` goods at random places in `lanes` (each lane at most once, lanes too short to
/// keep clear of their ends skipped), each somewhere across its lane's width, with track
/// ids from `first_track`. Fewer if there are not enough lanes.
pub fn scatter_goods(
    map: &Map,
    lanes: &[LaneId],
    count: usize,
    first_track: u16,
    rng: &mut SplitMix64,
) -> Vec<Body> {
    let mut free: Vec<LaneId> = lanes
        .iter()
        .copied()
        .filter(|&lane| map.length(lane) > 2.0 * CLEAR_OF_WAYPOINTS)
        .collect();
    let mut goods = Vec::new();
    while goods.len() < count && !free.is_empty() {
        let lane = free.swap_remove(rng.index(free.len()));
        let (a, b) = map.lane_ends(lane);
        let length = (b - a).norm();
        let along = rng.between(CLEAR_OF_WAYPOINTS, length - CLEAR_OF_WAYPOINTS);
        let radius = rng.between(GOODS_RADIUS.0, GOODS_RADIUS.1);
        let half = (map.lane(lane).width / 2.0 - radius).max(0.0);
        let across = rng.between(-half, half);
        let direction = (b - a) / length;
        let left = Vector2::new(-direction.y, direction.x);
        let track = u16::try_from(goods.len()).unwrap_or(u16::MAX);
        goods.push(Body {
            track_id: TrackId(first_track.saturating_add(track)),
            class: ObjectClass::Object,
            position: a + direction * along + left * across,
            yaw: 0.0,
            speed: 0.0,
            radius,
        });
    }
    goods
}

/// A pedestrian walking to and fro between two points (across an aisle), pausing at
/// each end. It never steps into a body, and it waits rather than step towards a robot
/// that is moving close by: people give way to machines that keep coming. When a body
/// stays in its way, it turns back after a while.
#[derive(Debug, Clone, PartialEq)]
pub struct Walker {
    /// Its body, where it is now.
    pub body: Body,
    /// One end of its walk.
    pub from: Point2<f64>,
    /// The other end.
    pub to: Point2<f64>,
    /// Its walking speed, m/s.
    pub speed: f64,
    /// How long it stays at each end, s.
    pub pause: f64,
    /// Time left to stay where it is, s.
    pub resting: f64,
    /// How long it has waited for a body in its way, s.
    waiting: f64,
}

/// How long a pedestrian waits for a body in its way before it turns back, s.
pub const PEDESTRIAN_PATIENCE: f64 = 2.0;

/// How close (between edges) a pedestrian lets a moving robot come before it stops, m.
pub const PEDESTRIAN_GAP: f64 = 1.0;

impl Walker {
    /// A pedestrian at `from`, about to walk to `to`.
    pub fn new(body: Body, to: Point2<f64>, speed: f64, pause: f64) -> Self {
        Self {
            from: body.position,
            body,
            to,
            speed,
            pause,
            resting: 0.0,
            waiting: 0.0,
        }
    }

    pub(crate) fn step(&mut self, dt: f64, others: &[Body]) {
        self.body.speed = 0.0;
        if self.resting > 0.0 {
            self.resting = (self.resting - dt).max(0.0);
            return;
        }
        let way = self.to - self.body.position;
        let left = way.norm();
        if left <= 1e-9 {
            core::mem::swap(&mut self.from, &mut self.to);
            self.resting = self.pause;
            return;
        }
        let stride = (self.speed * dt).min(left);
        let next = self.body.position + way * (stride / left);
        let blocked = others.iter().any(|other| {
            let (now, then) = (
                (other.position - self.body.position).norm(),
                (other.position - next).norm(),
            );
            let touch = other.radius + self.body.radius;
            let keep = if other.class == ObjectClass::Iav && other.speed > 0.05 {
                touch + PEDESTRIAN_GAP
            } else {
                touch
            };
            then < keep && then < now
        });
        if !blocked {
            self.waiting = 0.0;
            self.body.position = next;
            self.body.yaw = way.y.atan2(way.x);
            self.body.speed = stride / dt;
            return;
        }
        // A robot standing in the way may be waiting for it: give way, go back.
        self.waiting += dt;
        if self.waiting >= PEDESTRIAN_PATIENCE {
            self.waiting = 0.0;
            core::mem::swap(&mut self.from, &mut self.to);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::world::map::{Lane, NodeId};

    #[test]
    fn goods_land_inside_their_lanes_clear_of_the_ends() {
        let waypoints = vec![
            Point2::new(0.0, 0.0),
            Point2::new(20.0, 0.0),
            Point2::new(20.0, 5.0),
        ];
        let lane = |from, to| Lane {
            from: NodeId(from),
            to: NodeId(to),
            width: 2.0,
        };
        let map = Map::new(waypoints, vec![lane(0, 1), lane(1, 2)], vec![]).unwrap();
        let mut rng = SplitMix64::new(4);
        for _ in 0..50 {
            // The 5 m lane is too short to hold goods clear of both ends.
            let goods = scatter_goods(&map, &[LaneId(0), LaneId(1)], 3, 100, &mut rng);
            let [one] = goods.as_slice() else {
                panic!("one lane can take goods: {goods:?}");
            };
            assert_eq!(one.track_id, TrackId(100));
            let p = one.position;
            assert!((4.0..=16.0).contains(&p.x), "{p}");
            assert!(p.y.abs() + one.radius <= 1.0 + 1e-9, "{p} r {}", one.radius);
            assert!((GOODS_RADIUS.0..GOODS_RADIUS.1).contains(&one.radius));
        }
    }
}
