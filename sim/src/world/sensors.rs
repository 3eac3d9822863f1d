//! What a robot's sensors see: a 360° lidar that reports everything within its range as
//! the CP service's detections, and a radar ahead that measures the free distance along
//! the robot's own path (car-following, obstacles in the lane).

use coop::codes::ObjectClass;
use coop::ids::TrackId;
use coop::services::cp::Detection;
use nalgebra::Point2;

use crate::world::path::Path;

/// Something with a footprint in the world: a robot, goods, a pedestrian.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Body {
    /// Stable across scans: how a sensor tracks it.
    pub track_id: TrackId,
    /// What it is.
    pub class: ObjectClass,
    /// Its centre.
    pub position: Point2<f64>,
    /// Its heading, radians.
    pub yaw: f64,
    /// Its speed, m/s.
    pub speed: f64,
    /// The radius of the disc it occupies, m.
    pub radius: f64,
}

/// A shelf: a box on the floor, along the site axes, that no sensor sees through (a
/// ceiling camera looks down over it).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Shelf {
    /// Its corner with the least x and y, m.
    pub min: Point2<f64>,
    /// Its corner with the greatest x and y, m.
    pub max: Point2<f64>,
}

impl Shelf {
    /// Whether the straight line from `a` to `b` passes through the shelf (the slab test).
    pub fn blocks(&self, a: Point2<f64>, b: Point2<f64>) -> bool {
        let (mut enter, mut leave) = (0.0f64, 1.0f64);
        for axis in 0..2 {
            let (from, to) = (a[axis], b[axis]);
            let (low, high) = (self.min[axis], self.max[axis]);
            let span = to - from;
            if span.abs() < 1e-12 {
                if from < low || from > high {
                    return false;
                }
                continue;
            }
            let (t0, t1) = ((low - from) / span, (high - from) / span);
            enter = enter.max(t0.min(t1));
            leave = leave.min(t0.max(t1));
            if enter > leave {
                return false;
            }
        }
        true
    }
}

/// Whether a sensor at `from` sees `body` past `shelves`: the line to its centre, or to
/// either side of it, is clear.
pub fn in_sight(from: Point2<f64>, body: &Body, shelves: &[Shelf]) -> bool {
    if shelves.is_empty() {
        return true;
    }
    let towards = body.position - from;
    let distance = towards.norm();
    if distance <= body.radius {
        return true;
    }
    let side = nalgebra::Vector2::new(-towards.y, towards.x) * (body.radius / distance);
    [body.position, body.position + side, body.position - side]
        .iter()
        .any(|&point| shelves.iter().all(|shelf| !shelf.blocks(from, point)))
}

/// Bodies filed by square cells of the floor, so that "what is near here" costs what is
/// near, not the size of the world. Queries give bodies in the order of the slice they
/// were filed from, so that results (and ties) are those of a scan of the whole slice.
/// Memory grows with the bodies, not with the area they spread over.
#[derive(Debug, Clone)]
pub struct Nearby<'a> {
    bodies: &'a [Body],
    cell: f64,
    /// Each body's cell (row, column) and index, in that order: a cell's bodies are one
    /// run of it, found by binary search.
    filed: Vec<((i64, i64), usize)>,
    largest_radius: f64,
}

impl<'a> Nearby<'a> {
    /// Files `bodies` in cells `cell` metres a side.
    pub fn new(bodies: &'a [Body], cell: f64) -> Self {
        let cell = if cell.is_finite() && cell > 0.0 {
            cell
        } else {
            1.0
        };
        let mut filed: Vec<((i64, i64), usize)> = bodies
            .iter()
            .enumerate()
            .map(|(index, body)| {
                (
                    (
                        cell_of(body.position.y, cell),
                        cell_of(body.position.x, cell),
                    ),
                    index,
                )
            })
            .collect();
        filed.sort_unstable();
        Self {
            bodies,
            cell,
            filed,
            largest_radius: bodies.iter().map(|b| b.radius).fold(0.0, f64::max),
        }
    }

    /// Every body whose centre may be within `reach` of `point` (a few a little further),
    /// in the order they were filed.
    pub fn around(&self, point: Point2<f64>, reach: f64) -> Vec<&'a Body> {
        self.indices_around(point, reach)
            .into_iter()
            .map(|index| &self.bodies[index])
            .collect()
    }

    /// [`around`](Self::around), as indices into the slice filed.
    pub fn indices_around(&self, point: Point2<f64>, reach: f64) -> Vec<usize> {
        let mut indices: Vec<usize> = Vec::new();
        if reach.is_nan() || reach < 0.0 {
            return indices;
        }
        let (rows, columns) = (
            cell_of(point.y - reach, self.cell)..=cell_of(point.y + reach, self.cell),
            cell_of(point.x - reach, self.cell)..=cell_of(point.x + reach, self.cell),
        );
        let span = rows.end().saturating_sub(*rows.start());
        if span >= i64::try_from(self.filed.len()).unwrap_or(i64::MAX) {
            // More rows than bodies: a pass over all of them is cheaper.
            indices.extend(
                self.filed
                    .iter()
                    .filter(|((row, column), _)| rows.contains(row) && columns.contains(column))
                    .map(|&(_, index)| index),
            );
        } else {
            for row in rows {
                let first = self
                    .filed
                    .partition_point(|&(at, _)| at < (row, *columns.start()));
                let run = self.filed[first..]
                    .iter()
                    .take_while(|&&(at, _)| at <= (row, *columns.end()));
                indices.extend(run.map(|&(_, index)| index));
            }
        }
        indices.sort_unstable();
        indices
    }

    /// Every body that a robot of radius `own_radius` at `along` on `path` could touch
    /// within `range` ahead (see [`nearest_ahead`]), and some more.
    pub fn ahead(&self, path: &Path, along: f64, own_radius: f64, range: f64) -> Vec<&'a Body> {
        let here = path.pose(along).0;
        self.around(here, range + 2.0 * (own_radius + self.largest_radius))
    }

    /// Every body whose edge may be within `range` of `own`'s centre: what its lidar can
    /// see.
    pub fn in_range_of(&self, own: &Body, range: f64) -> Vec<&'a Body> {
        self.around(own.position, range + self.largest_radius)
    }

    /// The largest radius of the bodies filed, m.
    pub fn largest_radius(&self) -> f64 {
        self.largest_radius
    }
}

/// The cell of a coordinate, in cells `cell` metres a side (saturating far out).
fn cell_of(coordinate: f64, cell: f64) -> i64 {
    (coordinate / cell).floor() as i64
}

/// The lidar's view from `own`: every other body whose edge is within `range`, nearest
/// first.
pub fn lidar<'a>(
    own: &Body,
    others: impl IntoIterator<Item = &'a Body>,
    range: f64,
) -> Vec<Detection> {
    let mut seen: Vec<(f64, Detection)> = others
        .into_iter()
        .filter(|other| other.track_id != own.track_id)
        .filter_map(|other| {
            let offset = other.position - own.position;
            let gap = offset.norm() - other.radius;
            (gap <= range).then_some((
                gap,
                Detection {
                    track_id: other.track_id,
                    class: other.class,
                    offset,
                    yaw: other.yaw,
                    speed: other.speed,
                    acceleration: 0.0,
                },
            ))
        })
        .collect();
    seen.sort_by(|a, b| a.0.total_cmp(&b.0));
    seen.into_iter().map(|(_, detection)| detection).collect()
}

/// The radar ahead: how far along `path`, from `along`, the robot (of radius `own_radius`)
/// can go before it touches one of `others`, looking `range` ahead. `None` if the way is
/// free that far.
pub fn free_distance<'a>(
    path: &Path,
    along: f64,
    own_radius: f64,
    others: impl IntoIterator<Item = &'a Body>,
    range: f64,
) -> Option<f64> {
    nearest_ahead(path, along, own_radius, others, range).map(|(distance, _)| distance)
}

/// The radar's nearest echo: how far the robot can go, as [`free_distance`], and what is
/// there.
pub fn nearest_ahead<'a>(
    path: &Path,
    along: f64,
    own_radius: f64,
    others: impl IntoIterator<Item = &'a Body>,
    range: f64,
) -> Option<(f64, Body)> {
    // A body the robot would touch within `range` along the path lies within `range` and
    // twice the two radii of where it is now, as the crow flies (a path is never shorter
    // than the straight line): skip the rest without projecting them.
    let here = path.pose(along).0;
    others
        .into_iter()
        .filter(|other| (other.position - here).norm() <= range + 2.0 * (own_radius + other.radius))
        .filter_map(|other| {
            let (at, lateral) =
                path.project(other.position, along, along + range + other.radius)?;
            let clearance = own_radius + other.radius;
            if lateral >= clearance {
                return None;
            }
            // Where the two discs touch, along the path.
            let back = (clearance * clearance - lateral * lateral).sqrt();
            Some(((at - back - along).max(0.0), *other))
        })
        .filter(|&(distance, _)| distance <= range)
        .min_by(|a, b| a.0.total_cmp(&b.0))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::world::fixtures::aisle;

    fn body(track: u16, class: ObjectClass, x: f64, y: f64) -> Body {
        Body {
            track_id: TrackId(track),
            class,
            position: Point2::new(x, y),
            yaw: 0.0,
            speed: 0.0,
            radius: 0.3,
        }
    }

    #[test]
    fn nearby_finds_what_a_scan_of_every_body_finds_in_the_same_order() {
        use coop::random::SplitMix64;
        let mut rng = SplitMix64::new(7);
        let mut coordinate = || rng.up_to(std::time::Duration::from_secs(60)).as_secs_f64() - 20.0;
        let bodies: Vec<Body> = (0..300)
            .map(|n| body(n, ObjectClass::Iav, coordinate(), coordinate()))
            .collect();
        let nearby = Nearby::new(&bodies, 4.0);
        for own in bodies.iter().step_by(7) {
            for range in [0.0, 1.0, 5.0, 15.0] {
                let everyone = lidar(own, &bodies, range);
                let near = lidar(own, nearby.in_range_of(own, range), range);
                assert_eq!(near, everyone, "{own:?}, {range}");
            }
            let by_scan: Vec<&Body> = bodies
                .iter()
                .filter(|b| (b.position - own.position).norm() <= 6.0)
                .collect();
            let found = nearby.around(own.position, 6.0);
            assert!(by_scan.iter().all(|b| found.contains(b)), "{own:?}");
            assert!(found.windows(2).all(|w| w[0].track_id < w[1].track_id));
        }
        assert!(
            Nearby::new(&[], 4.0)
                .around(Point2::origin(), 10.0)
                .is_empty()
        );
        assert!(
            nearby.around(Point2::new(1e6, 1e6), 10.0).is_empty(),
            "far off the box"
        );
        // Bodies far apart cost no more than bodies close together.
        let apart = [
            body(1, ObjectClass::Object, -9e6, 0.0),
            body(2, ObjectClass::Object, 9e6, 3e6),
        ];
        let far = Nearby::new(&apart, 4.0);
        assert_eq!(far.around(Point2::new(9e6, 3e6), 1.0), [&apart[1]]);
        assert_eq!(far.around(Point2::origin(), 1e7).len(), 2);
    }

    #[test]
    fn a_shelf_hides_what_is_behind_it_and_not_what_peeks_past_its_corner() {
        let shelf = Shelf {
            min: Point2::new(1.0, 1.0),
            max: Point2::new(3.0, 3.0),
        };
        let origin = Point2::origin();
        assert!(shelf.blocks(origin, Point2::new(4.0, 4.0)), "through it");
        assert!(!shelf.blocks(origin, Point2::new(4.0, 0.5)), "below it");
        assert!(!shelf.blocks(origin, Point2::new(0.5, 0.5)), "short of it");
        assert!(
            shelf.blocks(Point2::new(2.0, 0.0), Point2::new(2.0, 5.0)),
            "straight up"
        );
        assert!(
            !shelf.blocks(Point2::new(0.5, 0.0), Point2::new(0.5, 5.0)),
            "beside it"
        );
        let shelves = [shelf];
        let hidden = body(2, ObjectClass::Pedestrian, 4.0, 4.0);
        assert!(!in_sight(origin, &hidden, &shelves));
        assert!(in_sight(origin, &hidden, &[]));
        // Its centre is behind the corner, its side is not.
        let peeking = Body {
            radius: 0.3,
            ..body(3, ObjectClass::Iav, 3.2, 1.1)
        };
        assert!(shelf.blocks(origin, peeking.position));
        assert!(in_sight(origin, &peeking, &shelves));
    }

    #[test]
    fn the_lidar_reports_what_is_in_range_nearest_first() {
        let own = body(1, ObjectClass::Iav, 0.0, 0.0);
        let others = [
            own,
            body(2, ObjectClass::Object, 4.0, 0.0),
            body(3, ObjectClass::Pedestrian, 0.0, -2.0),
            body(4, ObjectClass::Iav, 6.0, 0.0),
        ];
        let seen = lidar(&own, &others, 5.0);
        let tracks: Vec<u16> = seen.iter().map(|d| d.track_id.0).collect();
        assert_eq!(tracks, vec![3, 2], "itself and the far robot are not seen");
        assert_eq!(seen[0].class, ObjectClass::Pedestrian);
        assert_eq!(seen[0].offset, nalgebra::Vector2::new(0.0, -2.0));
    }

    #[test]
    fn the_radar_measures_the_free_way_along_the_path() {
        let path = aisle(20.0);
        let in_lane = body(2, ObjectClass::Object, 10.0, 0.2);
        let beside = body(3, ObjectClass::Object, 5.0, 1.0);
        let behind = body(4, ObjectClass::Object, 1.0, 0.0);
        let others = [in_lane, beside, behind];
        let free = free_distance(&path, 3.0, 0.3, &others, 15.0).unwrap();
        // Touching at x = 10 - sqrt(0.6² - 0.2²) ≈ 9.434, from x = 3.
        assert!(
            (free - (7.0 - (0.36f64 - 0.04).sqrt())).abs() < 1e-9,
            "{free}"
        );
        assert_eq!(
            free_distance(&path, 3.0, 0.3, &others, 5.0),
            None,
            "beyond range"
        );
        assert_eq!(
            free_distance(&path, 11.0, 0.3, &others, 5.0),
            None,
            "passed"
        );
    }
}
