//! The collective perception (CP) service: the paper's rule (§1.6.3) for what a station's
//! sensors see.
//!
//! - An object within the **observation distance** goes into a CPM. CPMs are rate-bounded
//!   like CAMs: never sooner than `min_interval` after the previous one; early when an
//!   object appears or leaves or moved more than `position_change`; at the latest every
//!   `max_interval` while anything is observed; one empty CPM when the last object leaves,
//!   so that receivers forget what it saw.
//! - An object within the **safety distance** is a collision risk: the vehicle is told to
//!   stop, and a DENM COLLISION_RISK goes out with the sub-cause its geometry gives:
//!   a pedestrian → INVOLVING_VULNERABLE_USER; ahead or behind within ±45° of the vehicle's
//!   heading → LONGITUDINAL; at the side and moving across the vehicle's path →
//!   CROSSING; at the side otherwise → LATERAL. While it lasts the risk is updated every
//!   `risk_update_interval` (or as soon as its sub-cause changes, never sooner than
//!   `min_interval`); it ends once the object is beyond the safety distance plus
//!   `clear_margin` (hysteresis, so a vehicle creeping at the limit does not flap) or is
//!   no longer seen.
//!
//! The service decides; it does not send DENMs itself: it reports [`RiskChange`]s, which
//! the station turns into DEN service calls (one DENM event per object at risk).

use core::f64::consts::{FRAC_PI_2, FRAC_PI_4, PI, TAU};
use core::time::Duration;
use std::collections::BTreeMap;
use std::collections::VecDeque;

use nalgebra::Vector2;

use crate::RangeError;
use crate::codes::{
    CauseCode, ObjectClass, SensorConfidence, SensorType, StationType, SubCauseCode,
};
use crate::ids::{StationId, TrackId};
use crate::message::{Cpm, PerceivedObject, PerceivedObjects, SensorInformation};
use crate::position::{Offset, Position};
use crate::services::den::EventReport;
use crate::units::{
    Acceleration, Distance, GenerationTime, Heading, InformationQuality, Speed, Timestamp,
    ValidityDuration,
};

/// The CP service's distances and rates.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CpConfig {
    /// Objects this close (metres) go into CPMs.
    pub observation_distance: f64,
    /// Objects this close (metres) are a collision risk; `None` for a station that never
    /// stops (a beacon).
    pub safety_distance: Option<f64>,
    /// How much farther than the safety distance (metres) an object must be for its risk to end.
    pub clear_margin: f64,
    /// The shortest time between two CPMs, and between two updates of one risk.
    pub min_interval: Duration,
    /// The longest time between two CPMs while something is observed.
    pub max_interval: Duration,
    /// How far (metres) an object must move for the next CPM to go early.
    pub position_change: f64,
    /// How often a lasting risk is updated.
    pub risk_update_interval: Duration,
    /// The validity of a risk's DENM, in whole seconds: longer than
    /// `risk_update_interval`, so that it lapses soon after the station stops updating it
    /// (a crash).
    pub risk_validity: Duration,
    /// A speed (m/s) above which an object at the side counts as crossing.
    pub moving_speed: f64,
    /// The sensor named in CPMs.
    pub sensor: SensorInformation,
}

impl CpConfig {
    /// A vehicle with a 360° lidar: CPM within 5 m, stop within 1 m (docs/services.md).
    pub const VEHICLE: Self = Self {
        observation_distance: 5.0,
        safety_distance: Some(1.0),
        clear_margin: 0.2,
        min_interval: Duration::from_millis(100),
        max_interval: Duration::from_millis(1000),
        position_change: 0.5,
        risk_update_interval: Duration::from_millis(1000),
        risk_validity: Duration::from_secs(3),
        moving_speed: 0.1,
        sensor: SensorInformation {
            sensor_type: SensorType::Lidar,
            confidence: SensorConfidence::High,
        },
    };

    /// An infrastructure beacon: CPM within 15 m, no collision risk of its own.
    pub const BEACON: Self = Self {
        observation_distance: 15.0,
        safety_distance: None,
        ..Self::VEHICLE
    };

    /// Checks the configuration; gives the risk validity as a DENM carries it.
    pub fn validate(&self) -> Result<ValidityDuration, CpConfigError> {
        let positive = [
            ("observation distance", self.observation_distance),
            ("position change", self.position_change),
        ];
        for (name, value) in positive
            .into_iter()
            .chain(self.safety_distance.map(|d| ("safety distance", d)))
        {
            if !(value > 0.0 && value.is_finite()) {
                return Err(CpConfigError::Number { name, value });
            }
        }
        for (name, value) in [
            ("clear margin", self.clear_margin),
            ("moving speed", self.moving_speed),
        ] {
            if !(value >= 0.0 && value.is_finite()) {
                return Err(CpConfigError::Number { name, value });
            }
        }
        if self
            .safety_distance
            .is_some_and(|safety| safety > self.observation_distance)
        {
            return Err(CpConfigError::SafetyBeyondObservation);
        }
        if self.min_interval.is_zero() || self.min_interval > self.max_interval {
            return Err(CpConfigError::Intervals);
        }
        let whole_seconds = self.risk_validity.subsec_nanos() == 0;
        let validity = u32::try_from(self.risk_validity.as_secs())
            .ok()
            .and_then(|seconds| ValidityDuration::new(seconds).ok());
        match validity {
            Some(validity) if whole_seconds && self.risk_validity > self.risk_update_interval => {
                Ok(validity)
            }
            _ => Err(CpConfigError::RiskValidity),
        }
    }
}

impl Default for CpConfig {
    fn default() -> Self {
        Self::VEHICLE
    }
}

/// Why a [`CpConfig`] is refused.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum CpConfigError {
    /// A distance or speed that is negative, not finite, or zero where it must be positive.
    #[error("CP {name}: {value} is out of range")]
    Number {
        /// Which one.
        name: &'static str,
        /// Its value.
        value: f64,
    },
    /// The safety distance lies inside the observation distance.
    #[error("CP safety distance is larger than the observation distance")]
    SafetyBeyondObservation,
    /// The CPM intervals must satisfy 0 < min ≤ max.
    #[error("CPM intervals: need 0 < min <= max")]
    Intervals,
    /// A risk's DENM must stay valid longer than the time between its updates, in whole
    /// seconds up to a day.
    #[error("CP risk validity: whole seconds up to a day, longer than the risk update interval")]
    RiskValidity,
}

/// One object the station's sensors see.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Detection {
    /// The sensor's track of the object (stable across scans).
    pub track_id: TrackId,
    /// What the object is.
    pub class: ObjectClass,
    /// Where it is from the station, along the site axes (metres).
    pub offset: Vector2<f64>,
    /// Its heading in the site frame (radians); meaningless for a static object.
    pub yaw: f64,
    /// Its speed (m/s).
    pub speed: f64,
    /// Its acceleration (m/s²).
    pub acceleration: f64,
}

/// A detection that cannot be put into a message.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("detection of track {track_id:?} refused ({skipped} of the scan): {source}")]
pub struct DetectionRefused {
    /// The first bad detection's track.
    pub track_id: TrackId,
    /// What was wrong with it.
    pub source: RangeError,
    /// How many detections of the scan were skipped; the others were taken.
    pub skipped: usize,
}

/// A collision risk starting, lasting or ending.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct RiskChange {
    /// The object at risk.
    pub track_id: TrackId,
    /// What happens to the risk.
    pub step: RiskStep,
}

/// The life of one risk, as DENM steps.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum RiskStep {
    /// A new risk: trigger a DENM event with this report.
    Began(EventReport),
    /// The risk lasts (or its geometry changed): update its event.
    Persists(EventReport),
    /// The object is clear: terminate its event.
    Ended,
}

/// An object seen in the last scan, ready for a CPM.
#[derive(Debug, Clone, Copy)]
struct Seen {
    object: PerceivedObject,
    distance: f64,
    /// What the sensor said (speed and heading decide the sub-cause).
    detection: Detection,
}

#[derive(Debug, Clone, Copy)]
struct Risk {
    sub_cause: SubCauseCode,
    reported_at: Timestamp,
}

/// The CP service of one station.
#[derive(Debug, Clone)]
pub struct CpService {
    config: CpConfig,
    validity: ValidityDuration,
    station_id: StationId,
    station_type: StationType,
    position: Option<Position>,
    /// Objects within the observation distance in the last scan, nearest first.
    observed: Vec<Seen>,
    /// The last CPM: when, and where each object was in it.
    last_cpm: Option<(Timestamp, BTreeMap<TrackId, Vector2<f64>>)>,
    risks: BTreeMap<TrackId, Risk>,
    changes: VecDeque<RiskChange>,
    refused: u64,
}

impl CpService {
    /// The service of a station, with a checked configuration.
    pub fn new(
        config: CpConfig,
        station_id: StationId,
        station_type: StationType,
    ) -> Result<Self, CpConfigError> {
        let validity = config.validate()?;
        Ok(Self {
            config,
            validity,
            station_id,
            station_type,
            position: None,
            observed: Vec::new(),
            last_cpm: None,
            risks: BTreeMap::new(),
            changes: VecDeque::new(),
            refused: 0,
        })
    }

    /// A complete scan at `now`: every object the sensors see, from the station at
    /// `position` heading `heading` (radians in the site frame; `None` if unknown).
    /// Objects not in the scan are no longer seen.
    ///
    /// # Errors
    /// [`DetectionRefused`] for a detection with a non-finite or out-of-range value; the
    /// scan's other detections are still taken.
    pub fn handle_scan(
        &mut self,
        now: Timestamp,
        position: Position,
        heading: Option<f64>,
        detections: &[Detection],
    ) -> Result<(), DetectionRefused> {
        self.position = Some(position);
        let mut first_error = None;
        let mut skipped = 0;
        let mut seen = Vec::with_capacity(detections.len());
        for detection in detections {
            match perceive(detection) {
                Ok(object) => seen.push(Seen {
                    object,
                    distance: detection.offset.norm(),
                    detection: *detection,
                }),
                Err(source) => {
                    skipped += 1;
                    first_error.get_or_insert((detection.track_id, source));
                }
            }
        }
        seen.sort_by(|a, b| a.distance.total_cmp(&b.distance));
        self.assess_risks(now, position, heading, &seen);
        seen.retain(|s| s.distance <= self.config.observation_distance);
        seen.truncate(PerceivedObjects::MAX);
        self.observed = seen;
        self.refused += skipped as u64;
        match first_error {
            None => Ok(()),
            Some((track_id, source)) => Err(DetectionRefused {
                track_id,
                source,
                skipped,
            }),
        }
    }

    /// The CPM to send at `now`, if one is due; the service then counts it as sent.
    pub fn poll_cpm(&mut self, now: Timestamp) -> Option<Cpm> {
        let position = self.position?;
        if !self.cpm_due(now) {
            return None;
        }
        let objects: Vec<PerceivedObject> = self.observed.iter().map(|s| s.object).collect();
        let said = objects
            .iter()
            .map(|o| {
                (
                    o.track_id,
                    o.relative_position.vector() + position.point().coords,
                )
            })
            .collect();
        self.last_cpm = Some((now, said));
        Some(Cpm {
            station_id: self.station_id,
            generation_time: GenerationTime::from_timestamp(now),
            station_type: self.station_type,
            current_position: position,
            sensor_information: self.config.sensor,
            // At most MAX objects were kept by handle_scan.
            perceived_objects: PerceivedObjects::try_from(objects).unwrap_or_default(),
        })
    }

    /// The next change of a collision risk.
    pub fn poll_risk(&mut self) -> Option<RiskChange> {
        self.changes.pop_front()
    }

    /// When [`poll_cpm`](Self::poll_cpm) next has a CPM without a new scan.
    pub fn next_wakeup(&self) -> Option<Timestamp> {
        match &self.last_cpm {
            _ if self.position.is_none() => None,
            None if self.observed.is_empty() => None,
            None => Some(Timestamp(0)),
            Some((sent, said)) if self.cpm_changed(said) => {
                Some(sent.plus(self.config.min_interval))
            }
            Some((sent, _)) if !self.observed.is_empty() => {
                Some(sent.plus(self.config.max_interval))
            }
            Some(_) => None,
        }
    }

    /// Whether an object is within the safety distance: the vehicle must stop.
    pub fn stop_requested(&self) -> bool {
        !self.risks.is_empty()
    }

    /// The objects at risk and their sub-causes.
    pub fn risks(&self) -> impl Iterator<Item = (TrackId, SubCauseCode)> + '_ {
        self.risks
            .iter()
            .map(|(track, risk)| (*track, risk.sub_cause))
    }

    /// How many detections were refused so far.
    pub fn refused(&self) -> u64 {
        self.refused
    }

    fn cpm_due(&self, now: Timestamp) -> bool {
        match &self.last_cpm {
            None => !self.observed.is_empty(),
            Some((sent, said)) => {
                let elapsed = now.since(*sent);
                elapsed >= self.config.min_interval
                    && (self.cpm_changed(said)
                        || (!self.observed.is_empty() && elapsed >= self.config.max_interval))
            }
        }
    }

    /// Whether the objects differ from what the last CPM said: one appeared, left, or moved.
    fn cpm_changed(&self, said: &BTreeMap<TrackId, Vector2<f64>>) -> bool {
        let Some(position) = self.position else {
            return false;
        };
        self.observed.len() != said.len()
            || self.observed.iter().any(|seen| {
                let now = seen.object.relative_position.vector() + position.point().coords;
                said.get(&seen.object.track_id)
                    .is_none_or(|before| (now - before).norm() > self.config.position_change)
            })
    }

    fn assess_risks(
        &mut self,
        now: Timestamp,
        position: Position,
        heading: Option<f64>,
        seen: &[Seen],
    ) {
        let Some(safety) = self.config.safety_distance else {
            return;
        };
        let mut still = BTreeMap::new();
        for s in seen {
            let track_id = s.object.track_id;
            let limit = if self.risks.contains_key(&track_id) {
                safety + self.config.clear_margin
            } else {
                safety
            };
            if s.distance > limit {
                continue;
            }
            let sub_cause = sub_cause(heading, &s.detection, self.config.moving_speed);
            let report = self.report(position, s, sub_cause);
            let risk = match self.risks.get(&track_id) {
                None => {
                    self.changes.push_back(RiskChange {
                        track_id,
                        step: RiskStep::Began(report),
                    });
                    Risk {
                        sub_cause,
                        reported_at: now,
                    }
                }
                Some(risk) => {
                    let since = now.since(risk.reported_at);
                    let due = since >= self.config.risk_update_interval
                        || (risk.sub_cause != sub_cause && since >= self.config.min_interval);
                    if due {
                        self.changes.push_back(RiskChange {
                            track_id,
                            step: RiskStep::Persists(report),
                        });
                        Risk {
                            sub_cause,
                            reported_at: now,
                        }
                    } else {
                        *risk
                    }
                }
            };
            still.insert(track_id, risk);
        }
        for track_id in self.risks.keys().filter(|t| !still.contains_key(t)) {
            self.changes.push_back(RiskChange {
                track_id: *track_id,
                step: RiskStep::Ended,
            });
        }
        self.risks = still;
    }

    fn report(&self, position: Position, seen: &Seen, sub_cause: SubCauseCode) -> EventReport {
        let at = position.point() + seen.object.relative_position.vector();
        EventReport {
            cause: CauseCode::CollisionRisk,
            sub_cause,
            // The object is within the safety distance of a position on the site, so on it too
            // unless the station stands at its very edge; then the station's position is used.
            position: Position::from_metres(at).unwrap_or(position),
            distance: seen.object.distance,
            quality: InformationQuality::HIGHEST,
            validity: self.validity,
        }
    }
}

/// The CPM entry of a detection.
fn perceive(detection: &Detection) -> Result<PerceivedObject, RangeError> {
    Ok(PerceivedObject {
        track_id: detection.track_id,
        object_class: detection.class,
        distance: Distance::from_metres(detection.offset.norm())?,
        acceleration: Acceleration::from_metres_per_second_squared(detection.acceleration)?,
        yaw_angle: Heading::from_radians(detection.yaw)?,
        relative_position: Offset::from_metres(detection.offset)?,
    })
    .and_then(|object| {
        // Speed is not in the CPM, but the sub-cause depends on it: check it the same way.
        Speed::from_metres_per_second(detection.speed).map(|_| object)
    })
}

/// The sub-cause of a risk from `detection`, for a vehicle heading `heading`.
pub fn sub_cause(heading: Option<f64>, detection: &Detection, moving_speed: f64) -> SubCauseCode {
    if detection.class == ObjectClass::Pedestrian {
        return SubCauseCode::InvolvingVulnerableUser;
    }
    let Some(heading) = heading else {
        return SubCauseCode::Unavailable;
    };
    let bearing = signed_angle(detection.offset.y.atan2(detection.offset.x) - heading);
    if bearing.abs() <= FRAC_PI_4 || bearing.abs() >= PI - FRAC_PI_4 {
        return SubCauseCode::LongitudinalCollisionRisk;
    }
    // Across: its heading differs from ours by 45°..135°, either way.
    let across = (FRAC_PI_2 - signed_angle(detection.yaw - heading).abs()).abs() < FRAC_PI_4;
    if detection.speed > moving_speed && across {
        SubCauseCode::CrossingCollisionRisk
    } else {
        SubCauseCode::LateralCollisionRisk
    }
}

/// `angle` wrapped into (-π, π].
fn signed_angle(angle: f64) -> f64 {
    let wrapped = angle.rem_euclid(TAU);
    if wrapped > PI { wrapped - TAU } else { wrapped }
}

#[cfg(test)]
mod tests;
