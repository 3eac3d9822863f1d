//! The lookout: what others tell a vehicle about its path before its own sensors can see
//! it. A vehicle heard by CAM (moved on by its motion) or a person or object another
//! station reports by CPM that is on the path ahead, or will be there when the vehicle
//! arrives, makes the vehicle slow down, or stop while it still can.
//!
//! The path ahead is the route the application gives ([`Lookout::set_route`]), or a
//! straight line along the vehicle's heading. The lookout follows each other's motion up
//! to `horizon` ahead and finds the first moment its footprint comes within `half_width`
//! of the path, within the distance the vehicle could cover in that time. Then:
//!
//! - the vehicle yields unless it clearly passes that point first: it gets there more
//!   than `time_gap` before the other. Of two vehicles that would get there about
//!   together, the one with the higher station id yields, so they do not both stop; a
//!   person or an object is always yielded to;
//! - yielding is [`Advice::Stop`] when the point is within the vehicle's stopping reach
//!   (reaction, braking, and `margin` of room), else [`Advice::Slow`]; goods only slow it
//!   (its own radar stops it before them, or steers it round).
//!
//! A vehicle going the path's way, ahead or catching up, is not a hazard: keeping the gap
//! is the vehicles' own sensors' job. A standing vehicle is never predicted to move, and a
//! vehicle standing itself never passes first: it does not set off into what is coming.
//! The objects a CPM places where the vehicle itself is are the vehicle itself.

use core::time::Duration;

use nalgebra::{Point2, Vector2};

use crate::codes::{ObjectClass, StationType};
use crate::ids::StationId;
use crate::services::Advice;
use crate::services::guard::Zone;
use crate::services::ldm::{Ldm, Occupant, distance_to_segment};
use crate::units::Timestamp;

/// How the lookout reads the map.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LookoutConfig {
    /// How far ahead in time others' motion is followed; zero turns the lookout off.
    pub horizon: Duration,
    /// The braking the vehicle counts on to stop, m/s².
    pub braking: f64,
    /// The time before the brakes act (the message's age, the controller), s.
    pub reaction: Duration,
    /// The room the vehicle keeps before what is in its way, m.
    pub margin: f64,
    /// How close to the path's centre line another's centre is on the path: half the
    /// vehicle's width, the other's half width, and some room for where its motion takes
    /// it, m.
    pub half_width: f64,
    /// The same for another that stands: only a little room, so that a vehicle standing
    /// beside the path, which the vehicle can pass, does not hold it for good, m.
    pub standing_half_width: f64,
    /// Arrivals at one point this close in time are a conflict.
    pub time_gap: Duration,
    /// Below this speed (m/s) a vehicle stands.
    pub moving_speed: f64,
    /// A CPM object this close (metres) to the vehicle's own position is the vehicle.
    pub own_match: f64,
    /// A vehicle a CPM reports this close (metres) to where a CAM puts a vehicle is that
    /// vehicle: its CAM tells more.
    pub cam_match: f64,
    /// How often it looks again: at the first pose this long after the last look (a
    /// fraction of the reaction time; looking at every pose of a fast control loop costs
    /// more than it tells).
    pub interval: Duration,
}

impl LookoutConfig {
    /// An AMR: 3 s ahead, braking at 1 m/s² after 0.3 s, 1 m of room, a 0.9 m corridor
    /// half width (a 0.3 m robot and a 0.3 m other, 0.3 m of room), 0.7 m for one that
    /// stands.
    pub const VEHICLE: Self = Self {
        horizon: Duration::from_secs(3),
        braking: 1.0,
        reaction: Duration::from_millis(300),
        margin: 1.0,
        half_width: 0.9,
        standing_half_width: 0.7,
        time_gap: Duration::from_millis(1500),
        moving_speed: 0.05,
        own_match: 0.5,
        cam_match: 1.0,
        interval: Duration::from_millis(100),
    };

    /// No lookout (a station that does not drive).
    pub const OFF: Self = Self {
        horizon: Duration::ZERO,
        ..Self::VEHICLE
    };

    /// Checks the configuration.
    ///
    /// # Errors
    /// [`LookoutConfigError`] naming the first value that cannot be right.
    pub fn validate(&self) -> Result<(), LookoutConfigError> {
        let horizon = self.horizon.as_secs_f64();
        let checks = [
            ("horizon", horizon, horizon <= MAX_HORIZON),
            ("braking", self.braking, self.braking > 0.0),
            ("margin", self.margin, self.margin >= 0.0),
            ("half width", self.half_width, self.half_width > 0.0),
            (
                "standing half width",
                self.standing_half_width,
                self.standing_half_width > 0.0,
            ),
            ("moving speed", self.moving_speed, self.moving_speed >= 0.0),
            ("own match", self.own_match, self.own_match >= 0.0),
            ("CAM match", self.cam_match, self.cam_match >= 0.0),
        ];
        match checks
            .into_iter()
            .find(|(_, value, ok)| !(*ok && value.is_finite()))
        {
            Some((name, value, _)) => Err(LookoutConfigError { name, value }),
            None => Ok(()),
        }
    }
}

impl Default for LookoutConfig {
    fn default() -> Self {
        Self::VEHICLE
    }
}

/// A [`LookoutConfig`] value that cannot be right.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("lookout {name}: {value} is out of range")]
pub struct LookoutConfigError {
    /// Which value.
    pub name: &'static str,
    /// What it was.
    pub value: f64,
}

/// What the lookout found on the path.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Hazard {
    /// Who or what: a station by its CAM, an object by a CPM.
    pub what: Occupant,
    /// How far along the path it is, or will be, m.
    pub along: f64,
    /// In how long, s (0: there now).
    pub in_seconds: f64,
    /// What the vehicle should do: slow down or stop.
    pub advice: Advice,
}

/// The vehicle's own state, as the lookout needs it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Own {
    /// Its station id (the tie-break).
    pub id: StationId,
    /// Where it is.
    pub point: Point2<f64>,
    /// Its heading, radians in the site frame.
    pub heading: f64,
    /// Its speed, m/s.
    pub speed: f64,
}

/// The step of time the lookout follows motion by, s.
const STEP: f64 = 0.1;
/// The longest horizon accepted, s: each look follows each other for horizon / step steps.
const MAX_HORIZON: f64 = 30.0;
/// How finely the moment another comes within the corridor is found, s: the first step
/// inside, then the step before it halved 8 times.
const PRECISION: f64 = STEP / 256.0;

/// One vehicle's lookout: its configuration and the route ahead.
#[derive(Debug, Clone, PartialEq)]
pub struct Lookout {
    config: LookoutConfig,
    route: Vec<Point2<f64>>,
}

impl Lookout {
    /// The lookout, with a checked configuration.
    ///
    /// # Errors
    /// [`LookoutConfigError`] for a value that cannot be right.
    pub fn new(config: LookoutConfig) -> Result<Self, LookoutConfigError> {
        config.validate()?;
        Ok(Self {
            config,
            route: Vec::new(),
        })
    }

    /// The way the vehicle will drive, from where it is: the path the lookout watches.
    /// Empty (or with a point that is not finite): straight ahead along the heading.
    pub fn set_route(&mut self, route: &[Point2<f64>]) {
        self.route.clear();
        if route.iter().all(|p| p.x.is_finite() && p.y.is_finite()) {
            self.route.extend_from_slice(route);
        }
    }

    /// How far along its way a vehicle at `speed` looks: its stopping reach, or as far as
    /// it gets within the horizon, and the room, m.
    fn reach(&self, speed: f64) -> f64 {
        let c = &self.config;
        self.stopping_reach(speed)
            .max(speed * c.horizon.as_secs_f64() + c.margin)
    }

    /// How far the vehicle needs to stop from `speed`: reaction, braking, room, m.
    pub fn stopping_reach(&self, speed: f64) -> f64 {
        let c = &self.config;
        speed * c.reaction.as_secs_f64() + speed * speed / (2.0 * c.braking) + c.margin
    }

    /// The nearest hazard on the path of `own` at `now`, from what `ldm` knows. Inside
    /// `granted`, the zone of an intersection the vehicle holds a grant for, other vehicles
    /// are the negotiation's business: they wait for a grant of their own.
    pub fn assess(
        &self,
        own: Own,
        ldm: &Ldm,
        now: Timestamp,
        granted: Option<&Zone>,
    ) -> Option<Hazard> {
        let c = &self.config;
        if c.horizon.is_zero()
            || ![own.point.x, own.point.y, own.heading, own.speed]
                .iter()
                .all(|v| v.is_finite())
        {
            return None;
        }
        let horizon = c.horizon.as_secs_f64();
        let stop_reach = self.stopping_reach(own.speed);
        let reach = self.reach(own.speed);
        let path = Path::ahead(own, &self.route, reach);
        let moving = own.speed > c.moving_speed;
        let mut nearest: Option<Hazard> = None;
        // Nothing further than this can meet the path within the horizon.
        let far = reach + c.half_width;
        for other in others(own, far, ldm, now, c) {
            let Some((in_seconds, along, direction, at)) =
                path.first_meeting(other.point, other.velocity, c)
            else {
                continue;
            };
            if other.station.is_some() && granted.is_some_and(|zone| zone.holds(at)) {
                continue;
            }
            if other.seen_vehicle && heard_by_cam(ldm, other.point, now, c.cam_match) {
                continue; // its CAM tells more, and was looked at
            }
            let speed = other.velocity.norm();
            let same_way = other
                .vehicle_heading
                .is_some_and(|h| h.dot(&direction) > FOLLOWING);
            if same_way {
                continue; // going the path's way, ahead or behind: the sensors keep the gap
            }
            // When the vehicle's own footprint gets there: like the other's time, the
            // moment the two come within the corridor's half width.
            let own_arrival = if moving {
                (along - c.half_width).max(0.0) / own.speed
            } else {
                f64::INFINITY
            };
            let gap = c.time_gap.as_secs_f64();
            let lead = in_seconds - own_arrival;
            // The lower id goes first unless clearly behind; the higher one only when
            // clearly ahead. Each side finds the other's time to within `PRECISION`, so
            // the lower id's margin is that much narrower twice over: two vehicles never
            // both go first (and both yield only within that sliver).
            // Going first by id is safe only where the other, looking as this one does,
            // sees this one coming: within its horizon and its reach.
            let seen =
                own_arrival <= horizon && speed * in_seconds + c.half_width <= self.reach(speed);
            let lower =
                other.station.is_some_and(|id| own.id < id) && speed > c.moving_speed && seen;
            let first = lead > gap || (lower && lead >= -(gap - 2.0 * PRECISION));
            if first {
                continue;
            }
            let advice = if along <= stop_reach && !other.goods {
                Advice::Stop
            } else {
                Advice::Slow
            };
            let hazard = Hazard {
                what: other.what,
                along,
                in_seconds,
                advice,
            };
            // A stop anywhere outweighs a slow-down nearer.
            let rank = |h: &Hazard| (h.advice != Advice::Stop, h.along);
            if nearest.is_none_or(|n| rank(&hazard) < rank(&n)) {
                nearest = Some(hazard);
            }
        }
        nearest
    }
}

/// Another the lookout watches, where it is now and how it moves.
struct Other {
    what: Occupant,
    point: Point2<f64>,
    velocity: Vector2<f64>,
    /// A vehicle's heading (a unit vector): one ahead facing the path's way is followed.
    vehicle_heading: Option<Vector2<f64>>,
    /// A vehicle heard by CAM, for the tie-break.
    station: Option<StationId>,
    /// Goods: they slow the vehicle, never stop it (its own radar does, and steers it
    /// round them).
    goods: bool,
    /// A vehicle a CPM reports: if a CAM tells of it too, the CAM is taken.
    seen_vehicle: bool,
}

/// The cosine of the widest angle between a vehicle's heading and the path's direction at
/// which it goes the path's way (45°).
const FOLLOWING: f64 = core::f64::consts::FRAC_1_SQRT_2;

/// Every other the map knows: vehicles by CAM, moved on by their motion since; people,
/// vehicles and goods by CPM.
/// Those that could not reach within `far` of the vehicle within the horizon are left out
/// before any trigonometry.
fn others<'a>(
    own: Own,
    far: f64,
    ldm: &'a Ldm,
    now: Timestamp,
    config: &'a LookoutConfig,
) -> impl Iterator<Item = Other> + 'a {
    let unit = |radians: f64| Vector2::new(radians.cos(), radians.sin());
    let horizon = config.horizon.as_secs_f64();
    // Squared: no square root for the many that are far.
    let within = move |point: Point2<f64>, speed: f64, age: f64| {
        let bound = far + speed * (age + horizon);
        (point - own.point).norm_squared() <= bound * bound
    };
    let vehicles = ldm
        .stations()
        .filter(|s| is_vehicle(s.cam.station_type))
        .filter(move |s| {
            let age = now.since(s.heard_at).as_secs_f64();
            within(s.point(), s.motion().map_or(0.0, |(_, speed)| speed), age)
        })
        .map(move |s| {
            let motion = s.motion();
            Other {
                what: Occupant::Station(s.cam.station_id),
                point: s.point_at(now),
                velocity: motion.map_or(Vector2::zeros(), |(heading, speed)| heading * speed),
                vehicle_heading: motion.map(|(heading, _)| heading),
                station: Some(s.cam.station_id),
                goods: false,
                seen_vehicle: false,
            }
        });
    let objects = ldm
        .objects()
        .filter(move |o| {
            let age = now.since(o.heard_at).as_secs_f64();
            within(o.point, o.velocity.map_or(0.0, |v| v.norm()), age)
        })
        .filter(move |o| {
            // The vehicle itself, reported where it was when the CPM was made.
            let age = now.since(o.heard_at).as_secs_f64();
            matches!(
                o.object.object_class,
                ObjectClass::Pedestrian | ObjectClass::Object
            ) || (o.point - own.point).norm() > config.own_match + own.speed * age
        })
        .map(move |o| {
            let age = now.since(o.heard_at).as_secs_f64();
            let velocity = o.velocity.unwrap_or_else(Vector2::zeros);
            let vehicle = o.object.object_class == ObjectClass::Iav;
            Other {
                what: Occupant::Object {
                    reporter: o.reporter,
                    track_id: o.object.track_id,
                },
                point: o.point + velocity * age,
                velocity,
                vehicle_heading: vehicle.then(|| unit(o.object.yaw_angle.radians())),
                station: None,
                goods: o.object.object_class == ObjectClass::Object,
                seen_vehicle: vehicle,
            }
        });
    vehicles.chain(objects).filter(|o| {
        [o.point.x, o.point.y, o.velocity.x, o.velocity.y]
            .iter()
            .all(|x| x.is_finite())
    })
}

/// Whether a station of `station_type` drives (a beacon's CAM, or a pedestrian tag's, is
/// not a vehicle's).
fn is_vehicle(station_type: StationType) -> bool {
    matches!(station_type, StationType::Iav | StationType::ManualVehicle)
}

/// Whether a CAM puts a vehicle within `distance` of `point` at `now` (moved on by its
/// motion since it was heard).
fn heard_by_cam(ldm: &Ldm, point: Point2<f64>, now: Timestamp, distance: f64) -> bool {
    ldm.stations()
        .filter(|s| is_vehicle(s.cam.station_type))
        .any(|s| (s.point_at(now) - point).norm() <= distance)
}

/// The path ahead as a polyline from the vehicle, cut at `reach` metres.
struct Path {
    points: Vec<Point2<f64>>,
}

impl Path {
    fn ahead(own: Own, route: &[Point2<f64>], reach: f64) -> Self {
        let mut points = vec![own.point];
        let mut left = reach;
        let straight = own.point + Vector2::new(own.heading.cos(), own.heading.sin()) * reach;
        let way = if route.is_empty() {
            &[straight][..]
        } else {
            route
        };
        for &next in way {
            let last = points[points.len() - 1];
            let length = (next - last).norm();
            if length <= 1e-9 {
                continue;
            }
            if length >= left {
                points.push(last + (next - last) * (left / length));
                left = 0.0;
                break;
            }
            points.push(next);
            left -= length;
        }
        if left > 0.0 && points.len() >= 2 {
            // A route shorter than the reach goes on straight.
            let (a, b) = (points[points.len() - 2], points[points.len() - 1]);
            points.push(b + (b - a).normalize() * left);
        }
        // A point straight on from the one before adds nothing but work.
        let mut merged: Vec<Point2<f64>> = Vec::with_capacity(points.len());
        for point in points {
            if let [.., before, last] = merged[..] {
                let (a, b) = (last - before, point - last);
                if a.perp(&b).abs() <= 1e-6 * a.norm() * b.norm() && a.dot(&b) > 0.0 {
                    merged.pop();
                }
            }
            merged.push(point);
        }
        Self { points: merged }
    }

    /// Where `point` lies along the path and how far from it, with the path's direction
    /// there; `None` if it is behind the start, or beside the path's end.
    fn place(&self, point: Point2<f64>) -> Option<(f64, f64, Vector2<f64>)> {
        let mut best: Option<(f64, f64, Vector2<f64>)> = None;
        let mut start = 0.0;
        let segments = self.points.len().saturating_sub(1);
        for (index, pair) in self.points.windows(2).enumerate() {
            let (a, b) = (pair[0], pair[1]);
            let ab = b - a;
            let length = ab.norm();
            let direction = ab / length;
            let t = (point - a).dot(&direction);
            let first = index == 0;
            let last = index + 1 == segments;
            let at = start;
            start += length;
            if (t < 0.0 && first) || (t > length && last) {
                continue;
            }
            let t = t.clamp(0.0, length);
            let lateral = (point - (a + direction * t)).norm();
            if best.is_none_or(|(_, l, _)| lateral < l) {
                best = Some((at + t, lateral, direction));
            }
        }
        best
    }

    /// The first time, within the horizon, that something at `point` moving at
    /// `velocity` is on the path, with how far along it is then and the path's direction
    /// there, and where it is then.
    fn first_meeting(
        &self,
        point: Point2<f64>,
        velocity: Vector2<f64>,
        config: &LookoutConfig,
    ) -> Option<(f64, f64, Vector2<f64>, Point2<f64>)> {
        let horizon = config.horizon.as_secs_f64();
        let steps = (horizon / STEP).ceil() as usize;
        let half_width = if velocity.norm() > config.moving_speed {
            config.half_width
        } else {
            config.standing_half_width
        };
        // Most others never come near: their whole track stays wide of the path.
        let track = (point, point + velocity * horizon);
        let near = self
            .points
            .windows(2)
            .any(|pair| segment_gap((pair[0], pair[1]), track) <= half_width);
        if !near {
            return None;
        }
        let inside = |t: f64| {
            let at = point + velocity * t;
            let (along, lateral, direction) = self.place(at)?;
            (lateral <= half_width).then_some((along, direction, at))
        };
        let first = (0..=steps).find(|&k| inside((k as f64 * STEP).min(horizon)).is_some())?;
        let mut t = (first as f64 * STEP).min(horizon);
        if first > 0 {
            // Halve the step before it down to the moment it comes in.
            let mut outside = (first as f64 - 1.0) * STEP;
            for _ in 0..8 {
                let middle = (outside + t) / 2.0;
                if inside(middle).is_some() {
                    t = middle;
                } else {
                    outside = middle;
                }
            }
        }
        let (along, direction, at) = inside(t)?;
        Some((t, along, direction, at))
    }
}

/// The least distance between two segments.
fn segment_gap(a: (Point2<f64>, Point2<f64>), b: (Point2<f64>, Point2<f64>)) -> f64 {
    let cross = |o: Point2<f64>, p: Point2<f64>, q: Point2<f64>| (p - o).perp(&(q - o));
    let (d1, d2) = (cross(b.0, b.1, a.0), cross(b.0, b.1, a.1));
    let (d3, d4) = (cross(a.0, a.1, b.0), cross(a.0, a.1, b.1));
    if d1 * d2 < 0.0 && d3 * d4 < 0.0 {
        return 0.0; // they cross
    }
    let to_segment = |p, (s, e)| distance_to_segment(p, s, e);
    [
        to_segment(a.0, b),
        to_segment(a.1, b),
        to_segment(b.0, a),
        to_segment(b.1, a),
    ]
    .into_iter()
    .fold(f64::INFINITY, f64::min)
}

#[cfg(test)]
mod tests;
