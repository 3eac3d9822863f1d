//! A robot's motion along its path: speed and acceleration limits, and braking so as to
//! stop exactly at a point (a stop line, the car ahead) whenever physics allows it.

use thiserror::Error;

/// What a robot's drive can do.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Limits {
    /// Top speed, m/s.
    pub max_speed: f64,
    /// Speeding up, m/s².
    pub max_accel: f64,
    /// Braking, m/s².
    pub max_decel: f64,
}

impl Limits {
    /// A warehouse AMR of the paper's size: 1.5 m/s, 0.5 m/s² up, 1 m/s² down.
    pub const AMR: Self = Self {
        max_speed: 1.5,
        max_accel: 0.5,
        max_decel: 1.0,
    };

    /// Checks that every limit is a positive finite number.
    pub fn validate(&self) -> Result<(), LimitsError> {
        let positive = |value: f64| value.is_finite() && value > 0.0;
        if positive(self.max_speed) && positive(self.max_accel) && positive(self.max_decel) {
            Ok(())
        } else {
            Err(LimitsError(*self))
        }
    }

    /// The distance needed to stop from `speed`.
    pub fn stopping_distance(&self, speed: f64) -> f64 {
        speed * speed / (2.0 * self.max_decel)
    }

    /// How hard the safety stop brakes when the service brake would stop too late, m/s²:
    /// [`EMERGENCY_DECEL`], or the service braking if that is harder.
    pub fn emergency_decel(&self) -> f64 {
        EMERGENCY_DECEL.max(self.max_decel)
    }
}

/// The deceleration of an AMR's safety-rated stop (its safety field tripped), m/s².
pub const EMERGENCY_DECEL: f64 = 2.5;

/// Limits that are not positive finite numbers.
#[derive(Debug, Clone, Copy, PartialEq, Error)]
#[error("motion limits must be positive and finite: {0:?}")]
pub struct LimitsError(pub Limits);

/// Where a robot is along its path and how fast it goes.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Motion {
    /// Distance travelled along the path, m.
    pub along: f64,
    /// Speed, m/s (never negative: robots do not reverse).
    pub speed: f64,
}

impl Motion {
    /// Advances by `dt` seconds toward `wanted` speed (capped by the limits), so that the
    /// robot can still stop at `stop_at` (a distance along the path) after this step. If
    /// the service brake would stop too late, the safety stop brakes harder
    /// ([`Limits::emergency_decel`]), and the step says so (`true`); if even that is too
    /// late, it passes the point: physics, which the simulator reports rather than hides.
    pub fn step(&mut self, dt: f64, limits: &Limits, wanted: f64, stop_at: Option<f64>) -> bool {
        if dt <= 0.0 {
            return false;
        }
        let mut target = wanted.clamp(0.0, limits.max_speed);
        let mut decel = limits.max_decel;
        let mut emergency = false;
        if let Some(stop_at) = stop_at {
            let room = stop_at - self.along;
            let stoppable = self.stoppable_speed(dt, decel, room);
            // A little slack: the service brake's own profile meets this exactly.
            if stoppable < self.speed - decel * dt - 1e-6 {
                // The safety stop brakes as hard as it can, step by step while it must.
                decel = limits.emergency_decel();
                emergency = decel > limits.max_decel;
                target = 0.0;
            } else {
                target = target.min(stoppable);
            }
        }
        let slowest = (self.speed - decel * dt).max(0.0);
        let fastest = self.speed + limits.max_accel * dt;
        let next = target.clamp(slowest, fastest);
        if next == 0.0 && self.speed > 0.0 {
            // Stops within the step: travel only the braking distance.
            let stop_time = (self.speed / decel).min(dt);
            self.along += self.speed * stop_time / 2.0;
        } else {
            self.along += (self.speed + next) / 2.0 * dt;
        }
        self.speed = next;
        emergency
    }

    /// The highest speed at the end of a `dt` step from which the robot can still stop
    /// within `distance` of where it is now, braking at `a`: v'·dt/2 + v·dt/2 + v'²/(2a) ≤
    /// distance.
    fn stoppable_speed(&self, dt: f64, a: f64, distance: f64) -> f64 {
        let room = distance - self.speed * dt / 2.0;
        if room <= 0.0 {
            return 0.0;
        }
        a * (-dt / 2.0 + (dt * dt / 4.0 + 2.0 * room / a).sqrt())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    fn run_to_rest(motion: &mut Motion, dt: f64, stop_at: f64) -> u32 {
        let mut steps = 0;
        while steps < 100_000 {
            let before = *motion;
            motion.step(dt, &Limits::AMR, Limits::AMR.max_speed, Some(stop_at));
            steps += 1;
            if motion.speed == 0.0 && before.speed == 0.0 && motion.along == before.along {
                break;
            }
        }
        steps
    }

    #[test]
    fn accelerates_at_the_limit_to_top_speed() {
        let mut motion = Motion::default();
        motion.step(1.0, &Limits::AMR, 10.0, None);
        assert!((motion.speed - 0.5).abs() < 1e-12);
        assert!((motion.along - 0.25).abs() < 1e-12);
        for _ in 0..10 {
            motion.step(1.0, &Limits::AMR, 10.0, None);
        }
        assert_eq!(motion.speed, Limits::AMR.max_speed);
    }

    #[test]
    fn stops_at_a_stop_line_from_top_speed() {
        let mut motion = Motion {
            along: 0.0,
            speed: 1.5,
        };
        run_to_rest(&mut motion, 0.05, 10.0);
        assert_eq!(motion.speed, 0.0);
        assert!(motion.along <= 10.0, "passed the line: {}", motion.along);
        assert!(motion.along > 9.95, "stopped short: {}", motion.along);
    }

    #[test]
    fn too_late_for_the_service_brake_the_safety_stop_brakes_harder() {
        // 1.5 m/s needs 1.125 m at 1 m/s², 0.45 m at 2.5 m/s²; the line is 0.6 m ahead.
        let mut motion = Motion {
            along: 0.0,
            speed: 1.5,
        };
        assert!(
            motion.step(0.1, &Limits::AMR, 1.5, Some(0.6)),
            "an emergency stop"
        );
        assert!((motion.speed - 1.25).abs() < 1e-12, "{}", motion.speed);
        run_to_rest(&mut motion, 0.1, 0.6);
        assert!(motion.along <= 0.6 + 1e-9, "stopped at {}", motion.along);
        // Even that too late: full safety braking, and it passes.
        let mut late = Motion {
            along: 0.0,
            speed: 1.5,
        };
        assert!(late.step(0.1, &Limits::AMR, 1.5, Some(0.2)));
        assert!((late.speed - 1.25).abs() < 1e-12, "{}", late.speed);
        run_to_rest(&mut late, 0.1, 0.2);
        assert!(
            (late.along - 0.45).abs() < 1e-9,
            "stopped at {}",
            late.along
        );
        // A robot whose service brake is the harder has nothing more.
        let strong = Limits {
            max_decel: 3.0,
            ..Limits::AMR
        };
        let mut hard = Motion {
            along: 0.0,
            speed: 1.5,
        };
        assert!(!hard.step(0.1, &strong, 1.5, Some(0.2)));
    }

    #[test]
    fn bad_limits_are_refused() {
        let bad = Limits {
            max_decel: 0.0,
            ..Limits::AMR
        };
        assert_eq!(bad.validate(), Err(LimitsError(bad)));
        let nan = Limits {
            max_speed: f64::NAN,
            ..Limits::AMR
        };
        assert!(nan.validate().is_err());
        assert!(Limits::AMR.validate().is_ok());
    }

    proptest! {
        /// From anywhere it could still stop, the robot never passes the stop point, keeps
        /// within its limits, and comes to rest close to it.
        #[test]
        fn never_passes_a_reachable_stop_point(
            speed in 0.0..1.5f64,
            dt in 0.01..0.5f64,
            room in 0.0..20.0f64,
        ) {
            let limits = Limits::AMR;
            let stop_at = limits.stopping_distance(speed) + room;
            let mut motion = Motion { along: 0.0, speed };
            for _ in 0..10_000 {
                let before = motion;
                let emergency = motion.step(dt, &limits, limits.max_speed, Some(stop_at));
                prop_assert!(!emergency, "{before:?}");
                prop_assert!(motion.along <= stop_at + 1e-9, "passed: {motion:?}");
                prop_assert!(motion.speed <= limits.max_speed + 1e-12);
                prop_assert!(motion.speed - before.speed <= limits.max_accel * dt + 1e-9);
                prop_assert!(before.speed - motion.speed <= limits.max_decel * dt + 1e-9);
                prop_assert!(motion.along >= before.along);
            }
            // Close to the point: within what one step at the final creeping speed covers.
            prop_assert!(stop_at - motion.along < 0.01 + limits.max_decel * dt * dt, "{motion:?} vs {stop_at}");
        }
    }
}
