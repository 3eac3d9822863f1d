//! The cooperative awareness (CA) service: when a station sends its CAM.
//!
//! ETSI EN 302 637-2's rules, with thresholds for indoor vehicles: a CAM goes out
//! - never sooner than `min_interval` after the previous one (T_GenCamMin, 100 ms);
//! - at the latest `max_interval` after it (T_GenCamMax, 1 s), even if nothing changed;
//! - in between, as soon as the station's heading, position or speed differs from what the
//!   previous CAM said by more than a threshold.
//!
//! The road values of ETSI ([`CaConfig::ETSI_ROAD`]: 4°, 4 m, 0.5 m/s) suit cars at tens of
//! metres per second. [`CaConfig::INDOOR`], the default, keeps 4° and the intervals but
//! triggers at 0.5 m and 0.2 m/s: a warehouse vehicle drives at 1–2 m/s in aisles 2–3 m
//! wide, so 4 m would be two seconds of driving and more than an aisle's width, while
//! 0.5 m is about half a vehicle's length; and 0.5 m/s would be a third of its top speed,
//! while 0.2 m/s is the change a follower must know of to keep its gap (docs/services.md).

use core::time::Duration;

use crate::codes::StationType;
use crate::ids::StationId;
use crate::message::{Cam, Motion};
use crate::position::Position;
use crate::units::{GenerationTime, Timestamp};

/// When CAMs are sent.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CaConfig {
    /// The shortest time between two CAMs.
    pub min_interval: Duration,
    /// The longest time between two CAMs.
    pub max_interval: Duration,
    /// A heading change, in radians, that makes the next CAM go early.
    pub heading_change: f64,
    /// A distance, in metres, that makes the next CAM go early.
    pub position_change: f64,
    /// A speed change, in m/s, that makes the next CAM go early.
    pub speed_change: f64,
}

/// Why a [`CaConfig`] is refused.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum CaConfigError {
    /// The intervals must satisfy 0 < min ≤ max.
    #[error("CAM intervals: need 0 < min ({min:?}) <= max ({max:?})")]
    Intervals {
        /// The minimum given.
        min: Duration,
        /// The maximum given.
        max: Duration,
    },
    /// A threshold is not a positive number.
    #[error("CAM {name} threshold {value}: a positive number")]
    Threshold {
        /// Which threshold.
        name: &'static str,
        /// Its value.
        value: f64,
    },
}

impl CaConfig {
    /// ETSI EN 302 637-2's values for road vehicles.
    pub const ETSI_ROAD: Self = Self {
        min_interval: Duration::from_millis(100),
        max_interval: Duration::from_millis(1000),
        heading_change: 4.0 * core::f64::consts::PI / 180.0,
        position_change: 4.0,
        speed_change: 0.5,
    };

    /// Indoor values (see the module docs): the default.
    pub const INDOOR: Self = Self {
        position_change: 0.5,
        speed_change: 0.2,
        ..Self::ETSI_ROAD
    };

    /// Checks the configuration.
    pub fn validate(&self) -> Result<(), CaConfigError> {
        if self.min_interval.is_zero() || self.min_interval > self.max_interval {
            return Err(CaConfigError::Intervals {
                min: self.min_interval,
                max: self.max_interval,
            });
        }
        for (name, value) in [
            ("heading", self.heading_change),
            ("position", self.position_change),
            ("speed", self.speed_change),
        ] {
            if !(value > 0.0 && value.is_finite()) {
                return Err(CaConfigError::Threshold { name, value });
            }
        }
        Ok(())
    }
}

impl Default for CaConfig {
    fn default() -> Self {
        Self::INDOOR
    }
}

/// What the station last said of itself, or is now.
#[derive(Debug, Clone, Copy, PartialEq)]
struct State {
    position: Position,
    motion: Option<Motion>,
}

/// The CA service of one station.
#[derive(Debug, Clone)]
pub struct CaService {
    config: CaConfig,
    station_id: StationId,
    station_type: StationType,
    /// The station's state now, from its last `handle_pose`.
    current: Option<State>,
    /// The last CAM sent: when, and what it said.
    last: Option<(Timestamp, State)>,
}

impl CaService {
    /// The service of a station, with a checked configuration.
    pub fn new(
        config: CaConfig,
        station_id: StationId,
        station_type: StationType,
    ) -> Result<Self, CaConfigError> {
        config.validate()?;
        Ok(Self {
            config,
            station_id,
            station_type,
            current: None,
            last: None,
        })
    }

    /// The station's own position and motion (none for a fixed beacon) at `now`.
    pub fn handle_pose(&mut self, _now: Timestamp, position: Position, motion: Option<Motion>) {
        self.current = Some(State { position, motion });
    }

    /// The CAM to send at `now`, if one is due; the service then counts it as sent.
    pub fn poll_cam(&mut self, now: Timestamp) -> Option<Cam> {
        let current = self.current?;
        if !self.due(now, &current) {
            return None;
        }
        self.last = Some((now, current));
        Some(Cam {
            station_id: self.station_id,
            generation_time: GenerationTime::from_timestamp(now),
            station_type: self.station_type,
            current_position: current.position,
            motion: current.motion,
        })
    }

    /// When [`poll_cam`](Self::poll_cam) next has a CAM without new input: `None` before
    /// the first pose.
    pub fn next_wakeup(&self) -> Option<Timestamp> {
        let current = self.current?;
        Some(match self.last {
            None => Timestamp(0), // the first CAM is due at once
            Some((sent, said)) if self.changed(&said, &current) => {
                sent.plus(self.config.min_interval)
            }
            Some((sent, _)) => sent.plus(self.config.max_interval),
        })
    }

    fn due(&self, now: Timestamp, current: &State) -> bool {
        match self.last {
            None => true,
            Some((sent, said)) => {
                let elapsed = now.since(sent);
                elapsed >= self.config.max_interval
                    || (elapsed >= self.config.min_interval && self.changed(&said, current))
            }
        }
    }

    /// Whether `now` differs from what was `said` by more than a threshold.
    fn changed(&self, said: &State, now: &State) -> bool {
        let moved = (now.position.point() - said.position.point()).norm();
        if moved > self.config.position_change {
            return true;
        }
        match (said.motion, now.motion) {
            (Some(before), Some(after)) => {
                let turn = angle_between(before.heading.radians(), after.heading.radians());
                let speed =
                    (after.speed.metres_per_second() - before.speed.metres_per_second()).abs();
                turn > self.config.heading_change || speed > self.config.speed_change
            }
            // Motion appearing or going is news.
            (None, Some(_)) | (Some(_), None) => true,
            (None, None) => false,
        }
    }
}

/// The smallest angle between two headings, in 0..=π.
fn angle_between(a: f64, b: f64) -> f64 {
    let turn = (b - a).rem_euclid(core::f64::consts::TAU);
    turn.min(core::f64::consts::TAU - turn)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::units::{Acceleration, Heading, Speed, YawRate};
    use nalgebra::Point2;
    use proptest::prelude::*;

    const MS: Duration = Duration::from_millis(1);

    fn at(x: f64, y: f64) -> Position {
        Position::from_metres(Point2::new(x, y)).expect("on the site")
    }

    fn moving(degrees: f64, speed: f64) -> Option<Motion> {
        Some(Motion {
            heading: Heading::from_radians(degrees.to_radians()).expect("heading"),
            speed: Speed::from_metres_per_second(speed).expect("speed"),
            yaw_rate: YawRate::from_radians_per_second(0.0).expect("yaw rate"),
            longitudinal_acceleration: Acceleration::from_metres_per_second_squared(0.0)
                .expect("acceleration"),
        })
    }

    fn service(config: CaConfig) -> CaService {
        CaService::new(config, StationId(7), StationType::Iav).expect("a valid config")
    }

    fn t(millis: u64) -> Timestamp {
        Timestamp(millis)
    }

    #[test]
    fn nothing_before_the_first_pose_then_a_cam_at_once() {
        let mut ca = service(CaConfig::default());
        assert_eq!(ca.next_wakeup(), None);
        assert_eq!(ca.poll_cam(t(1_000)), None);
        ca.handle_pose(t(1_000), at(1.0, 2.0), moving(90.0, 1.0));
        assert!(ca.next_wakeup().is_some_and(|w| w <= t(1_000)));
        let cam = ca.poll_cam(t(1_000)).expect("the first CAM");
        assert_eq!(cam.station_id, StationId(7));
        assert_eq!(
            cam.generation_time,
            GenerationTime::from_timestamp(t(1_000))
        );
        assert_eq!(cam.current_position, at(1.0, 2.0));
        assert_eq!(ca.poll_cam(t(1_000)), None, "sent already");
    }

    #[test]
    fn a_station_that_does_not_change_sends_every_max_interval() {
        let mut ca = service(CaConfig::default());
        ca.handle_pose(t(0), at(5.0, 5.0), None);
        let mut sent = vec![];
        let mut now = t(0);
        while now < t(5_000) {
            if ca.poll_cam(now).is_some() {
                sent.push(now.0);
            }
            now = now.plus(10 * MS);
        }
        assert_eq!(sent, [0, 1_000, 2_000, 3_000, 4_000]);
        assert_eq!(ca.next_wakeup(), Some(t(5_000)));
    }

    #[test]
    fn a_move_beyond_the_threshold_sends_early_but_not_before_min_interval() {
        let mut ca = service(CaConfig::default());
        ca.handle_pose(t(0), at(0.0, 0.0), moving(0.0, 1.0));
        assert!(ca.poll_cam(t(0)).is_some());
        ca.handle_pose(t(40), at(0.4, 0.0), moving(0.0, 1.0));
        assert_eq!(ca.next_wakeup(), Some(t(1_000)), "0.4 m: not yet news");
        ca.handle_pose(t(60), at(0.6, 0.0), moving(0.0, 1.0));
        assert_eq!(
            ca.next_wakeup(),
            Some(t(100)),
            "0.6 m: early, at the minimum interval"
        );
        assert_eq!(ca.poll_cam(t(60)), None);
        assert_eq!(ca.poll_cam(t(99)), None);
        assert!(ca.poll_cam(t(100)).is_some());
    }

    #[test]
    fn heading_changes_count_the_short_way_round() {
        let config = CaConfig::default();
        for (from, to, early) in [
            (359.0, 1.0, false),
            (355.0, 3.0, true),
            (10.0, 13.9, false),
            (10.0, 14.5, true),
        ] {
            let mut ca = service(config);
            ca.handle_pose(t(0), at(0.0, 0.0), moving(from, 1.0));
            assert!(ca.poll_cam(t(0)).is_some());
            ca.handle_pose(t(150), at(0.0, 0.0), moving(to, 1.0));
            assert_eq!(ca.poll_cam(t(150)).is_some(), early, "{from}° → {to}°");
        }
    }

    #[test]
    fn speed_changes_and_motion_appearing_send_early() {
        let mut ca = service(CaConfig::default());
        ca.handle_pose(t(0), at(0.0, 0.0), moving(0.0, 1.0));
        assert!(ca.poll_cam(t(0)).is_some());
        ca.handle_pose(t(200), at(0.0, 0.0), moving(0.0, 1.15));
        assert_eq!(ca.poll_cam(t(200)), None, "0.15 m/s");
        ca.handle_pose(t(300), at(0.0, 0.0), moving(0.0, 1.25));
        assert!(ca.poll_cam(t(300)).is_some(), "0.25 m/s");
        ca.handle_pose(t(500), at(0.0, 0.0), None);
        assert!(ca.poll_cam(t(500)).is_some(), "motion gone");
    }

    #[test]
    fn the_road_values_wait_for_four_metres() {
        let mut ca = service(CaConfig::ETSI_ROAD);
        ca.handle_pose(t(0), at(0.0, 0.0), moving(0.0, 10.0));
        assert!(ca.poll_cam(t(0)).is_some());
        ca.handle_pose(t(300), at(3.9, 0.0), moving(0.0, 10.0));
        assert_eq!(ca.poll_cam(t(300)), None);
        ca.handle_pose(t(410), at(4.1, 0.0), moving(0.0, 10.0));
        assert!(ca.poll_cam(t(410)).is_some());
    }

    #[test]
    fn bad_configurations_are_refused() {
        let bad = [
            CaConfig {
                min_interval: Duration::ZERO,
                ..CaConfig::default()
            },
            CaConfig {
                min_interval: 2 * Duration::from_secs(1),
                ..CaConfig::default()
            },
            CaConfig {
                position_change: 0.0,
                ..CaConfig::default()
            },
            CaConfig {
                speed_change: f64::NAN,
                ..CaConfig::default()
            },
            CaConfig {
                heading_change: -1.0,
                ..CaConfig::default()
            },
        ];
        for config in bad {
            assert!(
                CaService::new(config, StationId(1), StationType::Iav).is_err(),
                "{config:?}"
            );
        }
    }

    proptest! {
        /// Whatever the station does, polled every 10 ms: CAMs are at least min_interval
        /// and at most max_interval (+ one poll period) apart, and polling at
        /// `next_wakeup` gives the CAM it announces.
        #[test]
        fn cams_keep_within_the_intervals(
            steps in proptest::collection::vec((-0.3f64..0.3, -0.3f64..0.3, -20.0f64..20.0, -0.3f64..0.3), 1..400),
        ) {
            let config = CaConfig::default();
            let mut ca = service(config);
            let (mut x, mut y, mut heading, mut speed) = (0.0, 0.0, 0.0f64, 1.0f64);
            let mut last: Option<Timestamp> = None;
            for (i, (dx, dy, turn, accel)) in steps.into_iter().enumerate() {
                let now = t(10 * i as u64);
                x += dx;
                y += dy;
                heading = (heading + turn).rem_euclid(360.0);
                speed = (speed + accel).clamp(-2.0, 2.0);
                ca.handle_pose(now, at(x, y), moving(heading, speed));
                let wakeup = ca.next_wakeup().expect("a pose was given");
                let sent = ca.poll_cam(now).is_some();
                prop_assert_eq!(sent, wakeup <= now, "at {:?}, wake-up {:?}", now, wakeup);
                if sent {
                    if let Some(previous) = last {
                        let gap = now.since(previous);
                        prop_assert!(gap >= config.min_interval, "{:?}", gap);
                        prop_assert!(gap <= config.max_interval + 10 * MS, "{:?}", gap);
                    }
                    last = Some(now);
                }
            }
        }
    }
}
