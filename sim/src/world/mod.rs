//! The world: the site as a lane graph and what moves on it, deterministic and free of
//! clocks and I/O like the services.
//!
//! [`World`] holds robots driving their paths, step by step: each keeps a gap to whatever
//! its radar sees ahead, stops where it is told to (a stop line without a grant, an
//! alert), and the world counts what must never happen: bodies that touch.

pub mod map;
pub mod mission;
pub mod motion;
pub mod obstacles;
pub mod path;
pub mod sensors;
pub mod site;

use coop::codes::ObjectClass;
use coop::ids::TrackId;

use crate::world::motion::{Limits, Motion};
use crate::world::obstacles::Walker;
use crate::world::path::Path;
use crate::world::sensors::{Body, Nearby, Shelf, free_distance, in_sight};

/// The side of the cells bodies are filed in to find their neighbours, m.
pub const NEARBY_CELL: f64 = 4.0;

/// How far the radar looks ahead, m.
pub const RADAR_RANGE: f64 = 8.0;
/// The gap a robot keeps to what is ahead of it, m.
pub const FOLLOWING_GAP: f64 = 0.5;
/// How close to the end of its path a robot has arrived, m.
pub const ARRIVAL_TOLERANCE: f64 = 0.01;
/// A moving robot closer than this (edge to edge) to another robot or a person, without
/// touching, is a near miss: half the gap robots keep to what is ahead, m.
pub const NEAR_MISS: f64 = FOLLOWING_GAP / 2.0;
/// Below this speed a robot stands, m/s.
const MOVING: f64 = 0.05;
/// A safety stop from this slow is not counted as an emergency stop: either brake stops
/// the robot within 2 cm (the last creep to a stop point trips it on rounding), m/s.
const CREEP: f64 = 0.2;

/// One robot driving one path.
#[derive(Debug, Clone, PartialEq)]
pub struct Robot {
    /// Its track id, as others' sensors see it.
    pub track_id: TrackId,
    /// Its footprint radius, m.
    pub radius: f64,
    /// What its drive can do.
    pub limits: Limits,
    /// The path it drives.
    pub path: Path,
    /// Where it is on the path.
    pub motion: Motion,
}

impl Robot {
    /// Its body, as sensors see it.
    pub fn body(&self) -> Body {
        let (position, yaw) = self.path.pose(self.motion.along);
        Body {
            track_id: self.track_id,
            class: ObjectClass::Iav,
            position,
            yaw,
            speed: self.motion.speed,
            radius: self.radius,
        }
    }

    /// Whether it has reached the end of its path (within 1 cm: the last creep to a stop
    /// point covers less than that below 5 cm/s).
    pub fn arrived(&self) -> bool {
        self.motion.along >= self.path.length() - ARRIVAL_TOLERANCE
    }
}

/// What a robot's controller asks of it for one step.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Command {
    /// Stop at this distance along the path (a stop line without a grant).
    pub hold_at: Option<f64>,
    /// At most this speed (an alert to slow down); `None`: its top speed.
    pub speed_cap: Option<f64>,
}

/// Robots and obstacles, and what went wrong between them.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct World {
    /// The robots.
    pub robots: Vec<Robot>,
    /// Everything else that stands still: goods.
    pub obstacles: Vec<Body>,
    /// Pedestrians.
    pub walkers: Vec<Walker>,
    /// What sensors do not see through.
    pub shelves: Vec<Shelf>,
    /// Pairs of bodies that touched (counted once per pair per contact).
    pub collisions: u64,
    touching: Vec<(TrackId, TrackId)>,
    /// Times a robot's safety stop braked harder than its service brake (once per stop).
    pub emergency_stops: u64,
    /// Robots braking by their safety stop in the last step.
    braking_hard: Vec<TrackId>,
    /// Pairs of a moving robot and a robot or person that came within [`NEAR_MISS`]
    /// without touching (once per pair per approach).
    pub near_misses: u64,
    close: Vec<(TrackId, TrackId)>,
    /// The least gap (edge to edge) between a moving robot and another robot or a person
    /// so far, m; `None` before any came within 1 m.
    pub closest: Option<f64>,
}

/// Gaps wider than this are not worth keeping as the closest (and looking further costs
/// a search of more cells round every moving robot), m.
const CLOSEST_WATCHED: f64 = 1.0;

impl World {
    /// Moves every robot by `dt` seconds under its command (index = robot); a missing
    /// command is "drive on". Robots see each other as they were at the start of the step.
    pub fn step(&mut self, dt: f64, commands: &[Command]) {
        let bodies = self.bodies();
        let nearby = Nearby::new(&bodies, NEARBY_CELL);
        for (index, robot) in self.robots.iter_mut().enumerate() {
            let command = commands.get(index).copied().unwrap_or_default();
            let along = robot.motion.along;
            let near = nearby.ahead(&robot.path, along, robot.radius, RADAR_RANGE);
            let here = robot.path.pose(along).0;
            let shelves = &self.shelves;
            let others = near
                .into_iter()
                .filter(|body| body.track_id != robot.track_id)
                .filter(|body| in_sight(here, body, shelves));
            let ahead = free_distance(&robot.path, along, robot.radius, others, RADAR_RANGE)
                .map(|free| along + (free - FOLLOWING_GAP).max(0.0));
            let stop_at = [ahead, command.hold_at, Some(robot.path.length())]
                .into_iter()
                .flatten()
                .reduce(f64::min);
            let wanted = command.speed_cap.unwrap_or(robot.limits.max_speed);
            let from = robot.motion.speed;
            let hard = robot.motion.step(dt, &robot.limits, wanted, stop_at) && from > CREEP;
            let was = self.braking_hard.contains(&robot.track_id);
            if hard && !was {
                tracing::debug!(robot = robot.track_id.0, at = ?here, speed = robot.motion.speed, "emergency stop");
                self.emergency_stops += 1;
                self.braking_hard.push(robot.track_id);
            } else if !hard && was {
                self.braking_hard.retain(|&t| t != robot.track_id);
            }
        }
        // Pedestrians see the robots where they are now.
        let bodies = self.bodies();
        for walker in &mut self.walkers {
            walker.step(dt, &bodies);
        }
        self.count_collisions();
    }

    /// Every body in the world: robots first, then obstacles, then pedestrians.
    pub fn bodies(&self) -> Vec<Body> {
        self.robots
            .iter()
            .map(Robot::body)
            .chain(self.obstacles.iter().copied())
            .chain(self.walkers.iter().map(|walker| walker.body))
            .collect()
    }

    /// The pairs of bodies that touch now.
    pub fn contacts(&self) -> Vec<(Body, Body)> {
        let bodies = self.bodies();
        contacts_among(&bodies, &Nearby::new(&bodies, NEARBY_CELL))
    }

    fn count_collisions(&mut self) {
        let bodies = self.bodies();
        let nearby = Nearby::new(&bodies, NEARBY_CELL);
        let touching: Vec<(TrackId, TrackId)> = contacts_among(&bodies, &nearby)
            .iter()
            .map(|(a, b)| pair(a, b))
            .collect();
        self.collisions += newly(&touching, &self.touching);
        self.touching = touching;
        self.count_near_misses(&bodies, &nearby);
    }

    /// The gaps between moving robots and the robots and people near them: the closest
    /// so far, and new near misses. `bodies` are [`World::bodies`], filed in `nearby`.
    fn count_near_misses(&mut self, bodies: &[Body], nearby: &Nearby<'_>) {
        let robots = self.robots.len();
        let goods = robots..robots + self.obstacles.len();
        let mut close = Vec::new();
        for (i, a) in bodies.iter().enumerate().take(robots) {
            if a.speed < MOVING {
                continue;
            }
            let reach = a.radius + nearby.largest_radius() + CLOSEST_WATCHED;
            for j in nearby.indices_around(a.position, reach) {
                let b = &bodies[j];
                if j == i || goods.contains(&j) || (j < i && b.speed >= MOVING) {
                    continue; // itself, goods, or a pair already looked at from the other side
                }
                let gap = (a.position - b.position).norm() - a.radius - b.radius;
                if gap <= CLOSEST_WATCHED {
                    self.closest = Some(self.closest.map_or(gap, |c| c.min(gap)));
                }
                // Touching pairs are kept too: the contact is a collision, and moving apart
                // after it is not a new near miss.
                if gap < NEAR_MISS {
                    close.push(pair(a, b));
                }
            }
        }
        // New, and not touching at once (that is a collision only).
        let fresh: Vec<_> = close
            .iter()
            .filter(|p| !self.close.contains(p) && !self.touching.contains(p))
            .collect();
        if !fresh.is_empty() {
            tracing::debug!(pairs = ?fresh, "near miss");
        }
        self.near_misses += u64::try_from(fresh.len()).unwrap_or(u64::MAX);
        self.close = close;
    }
}

/// The pairs of `bodies` (filed in `nearby`) that touch, each once, in the order of a scan
/// of every pair.
fn contacts_among(bodies: &[Body], nearby: &Nearby<'_>) -> Vec<(Body, Body)> {
    let mut contacts = Vec::new();
    for (i, a) in bodies.iter().enumerate() {
        let reach = a.radius + nearby.largest_radius();
        for j in nearby.indices_around(a.position, reach) {
            let b = &bodies[j];
            if j > i && (a.position - b.position).norm() < a.radius + b.radius {
                contacts.push((*a, *b));
            }
        }
    }
    contacts
}

/// A pair of bodies, the lower track id first.
fn pair(a: &Body, b: &Body) -> (TrackId, TrackId) {
    (a.track_id.min(b.track_id), a.track_id.max(b.track_id))
}

/// How many of `now` were not in `before`.
fn newly(now: &[(TrackId, TrackId)], before: &[(TrackId, TrackId)]) -> u64 {
    let new = now.iter().filter(|pair| !before.contains(pair)).count();
    u64::try_from(new).unwrap_or(u64::MAX)
}

#[cfg(test)]
pub(crate) mod fixtures {
    use nalgebra::Point2;

    use super::map::{Lane, Map, NodeId};
    use super::path::Path;

    /// A straight one-way aisle along x from the origin, 2 m wide, as a path.
    pub(crate) fn aisle(length: f64) -> Path {
        let waypoints = vec![Point2::new(0.0, 0.0), Point2::new(length, 0.0)];
        let lanes = vec![Lane {
            from: NodeId(0),
            to: NodeId(1),
            width: 2.0,
        }];
        let map = Map::new(waypoints, lanes, vec![]).expect("a valid aisle");
        let route = map.route(NodeId(0), NodeId(1)).expect("a route along it");
        Path::new(&map, NodeId(0), &route)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::world::fixtures::aisle;
    use nalgebra::Point2;

    fn robot(track: u16, path: &Path, along: f64, max_speed: f64) -> Robot {
        Robot {
            track_id: TrackId(track),
            radius: 0.3,
            limits: Limits {
                max_speed,
                ..Limits::AMR
            },
            path: path.clone(),
            motion: Motion { along, speed: 0.0 },
        }
    }

    fn run(world: &mut World, seconds: f64, commands: &[Command]) -> f64 {
        let mut closest = f64::INFINITY;
        for _ in 0..(seconds / 0.05) as usize {
            world.step(0.05, commands);
            if world.robots.len() == 2 {
                let gap = world.robots[0].motion.along - world.robots[1].motion.along;
                closest = closest.min(gap.abs());
            }
        }
        closest
    }

    #[test]
    fn a_fast_robot_follows_a_slow_one_without_touching() {
        let path = aisle(30.0);
        let mut world = World {
            robots: vec![robot(1, &path, 5.0, 0.4), robot(2, &path, 0.0, 1.5)],
            ..World::default()
        };
        let closest = run(&mut world, 80.0, &[]);
        assert_eq!(world.collisions, 0);
        assert!(
            closest >= 0.6 + FOLLOWING_GAP - 0.05,
            "closest centres {closest}"
        );
        assert!(world.robots[0].arrived());
        assert!(world.robots.iter().all(|r| r.motion.along <= path.length()));
    }

    #[test]
    fn a_held_robot_stops_at_its_line_and_goes_on_release() {
        let path = aisle(30.0);
        let mut world = World {
            robots: vec![robot(1, &path, 0.0, 1.5)],
            ..World::default()
        };
        let hold = [Command {
            hold_at: Some(10.0),
            speed_cap: None,
        }];
        run(&mut world, 20.0, &hold);
        let stopped = world.robots[0].motion;
        assert_eq!(stopped.speed, 0.0);
        assert!(stopped.along <= 10.0 && stopped.along > 9.9, "{stopped:?}");
        run(&mut world, 30.0, &[]);
        assert!(world.robots[0].arrived());
    }

    #[test]
    fn goods_in_the_lane_stop_the_robot_before_them() {
        let path = aisle(30.0);
        let goods = Body {
            track_id: TrackId(50),
            class: ObjectClass::Object,
            position: Point2::new(12.0, 0.3),
            yaw: 0.0,
            speed: 0.0,
            radius: 0.4,
        };
        let mut world = World {
            robots: vec![robot(1, &path, 0.0, 1.5)],
            obstacles: vec![goods],
            ..World::default()
        };
        run(&mut world, 30.0, &[]);
        assert_eq!(world.collisions, 0);
        let along = world.robots[0].motion.along;
        assert!(along < 12.0 - 0.7 && along > 10.0, "stopped at {along}");
    }

    #[test]
    fn a_pedestrian_crosses_to_and_fro_and_lets_a_moving_robot_by() {
        let path = aisle(30.0);
        let body = Body {
            track_id: TrackId(60),
            class: ObjectClass::Pedestrian,
            position: Point2::new(10.0, -3.0),
            yaw: 0.0,
            speed: 0.0,
            radius: 0.25,
        };
        let mut world = World {
            robots: vec![robot(1, &path, 0.0, 1.0)],
            walkers: vec![Walker::new(body, Point2::new(10.0, 3.0), 1.0, 2.0)],
            ..World::default()
        };
        let mut crossed_at = None;
        let mut least_gap = f64::INFINITY;
        for step in 0..900 {
            world.step(0.05, &[]);
            let (walker, robot) = (&world.walkers[0].body, world.robots[0].body());
            least_gap = least_gap.min((walker.position - robot.position).norm() - 0.55);
            if crossed_at.is_none() && walker.position.y >= 3.0 - 1e-6 {
                crossed_at = Some(step);
            }
        }
        assert_eq!(world.collisions, 0);
        assert!(least_gap > 0.0, "least gap {least_gap}");
        // It walks back after its pause at the far end.
        assert!(crossed_at.is_some_and(|step| step < 300), "{crossed_at:?}");
        assert!(world.walkers[0].body.position.y < 3.0);
        assert!(world.robots[0].arrived());
    }

    #[test]
    fn a_robot_met_too_late_for_the_service_brake_is_an_emergency_stop_and_a_near_miss() {
        let path = aisle(30.0);
        let mut fast = robot(2, &path, 3.8, 1.5);
        fast.motion.speed = 1.5;
        let mut world = World {
            robots: vec![robot(1, &path, 5.0, 1.5), fast],
            ..World::default()
        };
        let hold = [
            Command {
                hold_at: Some(5.0),
                speed_cap: None,
            },
            Command::default(),
        ];
        for _ in 0..40 {
            world.step(0.05, &hold);
        }
        assert_eq!(world.collisions, 0);
        assert_eq!(
            world.emergency_stops, 1,
            "one stop, however many steps it brakes"
        );
        assert_eq!(world.near_misses, 1);
        // 1.5 m/s stops in 0.45 m at 2.5 m/s²: the free 0.6 m less that, 0.15 m.
        let closest = world.closest.unwrap();
        assert!((closest - 0.15).abs() < 0.03, "{closest}");
        // Driving on at a gentle pace from far enough back is neither.
        let mut calm = World {
            robots: vec![robot(1, &path, 10.0, 1.5), robot(2, &path, 0.0, 1.5)],
            ..World::default()
        };
        let hold = [
            Command {
                hold_at: Some(10.0),
                ..hold[0]
            },
            hold[1],
        ];
        for _ in 0..400 {
            calm.step(0.05, &hold);
        }
        assert_eq!((calm.emergency_stops, calm.near_misses), (0, 0));
        assert!(
            calm.closest.is_some_and(|c| c >= FOLLOWING_GAP - 0.05),
            "{:?}",
            calm.closest
        );
    }

    #[test]
    fn touching_bodies_are_counted_once_per_contact() {
        let path = aisle(30.0);
        let mut world = World {
            robots: vec![robot(1, &path, 5.0, 1.5), robot(2, &path, 5.2, 1.5)],
            ..World::default()
        };
        let hold = [Command {
            hold_at: Some(5.0),
            speed_cap: None,
        }; 2];
        world.step(0.05, &hold);
        world.step(0.05, &hold);
        assert_eq!(world.collisions, 1);
    }
}
