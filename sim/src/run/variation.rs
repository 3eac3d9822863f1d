//! What a seed varies in a run besides the network and the scattered goods, as no two
//! shifts on a site are alike: which robot starts where and which of its group's missions
//! it gets, when it sets off, its drive within the tolerances of its make, and the noise
//! of its lidar. Places and missions draw from one stream, drives and start times from a
//! second, the lidars from a third, each apart from the network's: one seed replays the
//! same run, and a change in how the lidar draws does not move where robots start.

use coop::random::SplitMix64;
use coop::services::cp::Detection;

use crate::scenario::RobotSpec;

/// Robots set off within this long of the run's start, s.
pub(super) const START_SPREAD: f64 = 2.0;
/// A robot's top speed, acceleration and braking are its make's within ± this share.
pub(super) const DRIVE_TOLERANCE: f64 = 0.05;
/// A lidar places what it sees within ± this on each axis, m.
pub(super) const LIDAR_NOISE: f64 = 0.02;
/// And reads its speed within ± this, m/s: below the speed at which a robot counts as
/// moving, so that noise does not set standing things in motion.
pub(super) const LIDAR_SPEED_NOISE: f64 = 0.02;

/// Each stream's salt, so that no two draw the same numbers from one seed.
const PLACES: u64 = 0x706C_6163_6573;
const DRIVES: u64 = 0x6472_6976_6573;
const LIDARS: u64 = 0x6C69_6461_7273;

/// The robots of a scenario as one seed has them, and when each sets off, s.
pub(super) fn robots(specs: &[RobotSpec], seed: u64) -> Vec<(RobotSpec, f64)> {
    let mut specs = specs.to_vec();
    let mut places = SplitMix64::new(seed ^ PLACES);
    // Among the robots of a group that work in loops, who starts where and whose loop it
    // drives; robots with a one-off mission keep theirs, which goes with their start.
    let groups: std::collections::BTreeSet<usize> = specs.iter().map(|s| s.group).collect();
    for group in groups {
        let members: Vec<usize> = (0..specs.len())
            .filter(|&i| specs[i].group == group && specs[i].mission.repeat)
            .collect();
        let starts = shuffled(
            members.iter().map(|&i| specs[i].start).collect(),
            &mut places,
        );
        let missions = shuffled(
            members.iter().map(|&i| specs[i].mission.clone()).collect(),
            &mut places,
        );
        for ((&i, start), mission) in members.iter().zip(starts).zip(missions) {
            specs[i].start = start;
            specs[i].mission = mission;
        }
    }
    // Not where in its loop it begins: a loop is the traffic plan's, and the first leg to
    // a goal further round it runs against the plan's flow (it closed bahnes, seed 4,
    // into a gridlock at the depot's intersection: docs/sim.md, "Seeds").
    let mut drives = SplitMix64::new(seed ^ DRIVES);
    specs
        .into_iter()
        .map(|mut spec| {
            let mut within =
                |value: f64| value * drives.between(1.0 - DRIVE_TOLERANCE, 1.0 + DRIVE_TOLERANCE);
            spec.limits.max_speed = within(spec.limits.max_speed);
            spec.limits.max_accel = within(spec.limits.max_accel);
            spec.limits.max_decel = within(spec.limits.max_decel);
            let start = drives.between(0.0, START_SPREAD);
            (spec, start)
        })
        .collect()
}

fn shuffled<T>(mut items: Vec<T>, rng: &mut SplitMix64) -> Vec<T> {
    // Fisher–Yates.
    for i in (1..items.len()).rev() {
        items.swap(i, rng.index(i + 1));
    }
    items
}

/// Every robot's lidar noise, drawn in the order the run scans.
#[derive(Debug, Clone)]
pub(super) struct LidarNoise(SplitMix64);

impl LidarNoise {
    pub(super) fn new(seed: u64) -> Self {
        Self(SplitMix64::new(seed ^ LIDARS))
    }

    /// `detections` as a lidar with noise reads them.
    pub(super) fn blur(&mut self, detections: &mut [Detection]) {
        for detection in detections {
            detection.offset.x += self.0.between(-LIDAR_NOISE, LIDAR_NOISE);
            detection.offset.y += self.0.between(-LIDAR_NOISE, LIDAR_NOISE);
            let speed = detection.speed + self.0.between(-LIDAR_SPEED_NOISE, LIDAR_SPEED_NOISE);
            detection.speed = speed.max(0.0);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::scenario;

    #[test]
    fn robots_vary_within_their_tolerances_and_keep_their_places_set() {
        let bahnes = scenario::by_name("bahnes", None).expect("built in");
        for seed in 1..=20 {
            let varied = robots(&bahnes.robots, seed);
            for ((spec, start), nominal) in varied.iter().zip(&bahnes.robots) {
                assert!((0.0..START_SPREAD).contains(start), "{start}");
                let share = spec.limits.max_speed / nominal.limits.max_speed;
                assert!((share - 1.0).abs() <= DRIVE_TOLERANCE, "{share}");
                let share = spec.limits.max_decel / nominal.limits.max_decel;
                assert!((share - 1.0).abs() <= DRIVE_TOLERANCE, "{share}");
                assert_eq!(
                    (spec.group, spec.priority),
                    (nominal.group, nominal.priority)
                );
            }
            // The same places, robots shuffled among those of their group.
            let places = |specs: &mut Vec<(usize, usize)>| {
                specs.sort();
                specs.clone()
            };
            let mut varied_places: Vec<(usize, usize)> =
                varied.iter().map(|(s, _)| (s.group, s.start.0)).collect();
            let mut nominal_places: Vec<(usize, usize)> =
                bahnes.robots.iter().map(|s| (s.group, s.start.0)).collect();
            assert_eq!(places(&mut varied_places), places(&mut nominal_places));
        }
        let first: Vec<f64> = robots(&bahnes.robots, 1).iter().map(|(_, t)| *t).collect();
        let again: Vec<f64> = robots(&bahnes.robots, 1).iter().map(|(_, t)| *t).collect();
        let other: Vec<f64> = robots(&bahnes.robots, 2).iter().map(|(_, t)| *t).collect();
        assert_eq!(first, again);
        assert_ne!(first, other);
    }

    #[test]
    fn lidar_noise_stays_within_its_bounds_and_never_sets_a_standing_thing_moving() {
        let mut noise = LidarNoise::new(7);
        let still = Detection {
            track_id: coop::ids::TrackId(1),
            class: coop::codes::ObjectClass::Iav,
            offset: nalgebra::Vector2::new(1.0, 2.0),
            yaw: 0.0,
            speed: 0.0,
            acceleration: 0.0,
        };
        let mut moved = 0;
        for _ in 0..1000 {
            let mut seen = [still];
            noise.blur(&mut seen);
            let d = seen[0];
            assert!(
                (d.offset.x - 1.0).abs() <= LIDAR_NOISE && (d.offset.y - 2.0).abs() <= LIDAR_NOISE
            );
            assert!((0.0..=LIDAR_SPEED_NOISE).contains(&d.speed));
            moved += usize::from(d.offset != still.offset);
        }
        assert_eq!(moved, 1000, "every reading is blurred");
    }
}
