//! What a robot's sensors see: a 360° lidar that reports everything within its range as
//! the CP service's detections, and a radar ahead that measures the free distance along
//! the robot's own path (car-following, obstacles in the lane).

use coop_core::codes::ObjectClass;
use coop_core::ids::TrackId;
use coop_core::services::cp::Detection;
use nalgebra::Point2;

use crate::path::Path;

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

/// The lidar's view from `own`: every other body whose edge is within `range`, nearest
/// first.
pub fn lidar(own: &Body, others: &[Body], range: f64) -> Vec<Detection> {
    let mut seen: Vec<(f64, Detection)> = others
        .iter()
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
    use crate::fixtures::aisle;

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
