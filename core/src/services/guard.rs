//! The last defence: a granted vehicle does not drive into a conflict zone its own sensors
//! see another vehicle in, nor race one they see driving into it.
//!
//! The negotiation keeps conflicting vehicles apart as long as its messages get through
//! (docs/protocol.md, "Guarantee"). When loss hides a contender, two can be granted at
//! once; within the sensors' reach, this is what keeps them apart then. It holds only a
//! grant not yet committed: once the vehicle can no longer stop before the zone, stopping
//! is not the safe choice. It changes nothing on the wire: the grant is kept, and the
//! vehicle enters as soon as the zone is clear.
//!
//! A standing vehicle gives way to one driving in. Of two moving, the one with the higher
//! station id gives way, so that they do not both stop; a vehicle the sensors see but the
//! map cannot name (no vehicle's CAM puts it there, or more than one's) is always given
//! way to, so two that cannot name each other may both stop and set off again until one
//! is ahead: a delay, never a shared zone.
//!
//! A scan older than `scan_ttl` tells nothing: a grant with no fresh scan is held
//! ([`Clearance::Blind`]).
//!
//! It needs the zone of each intersection ([`GuardConfig::zones`], empty by default: the
//! site gives them); at an intersection whose zone it does not know, it says
//! [`Clearance::Go`] whenever the grant does.

use core::time::Duration;
use std::collections::BTreeMap;

use nalgebra::{Point2, Vector2};

use crate::codes::{ObjectClass, StationType};
use crate::ids::{IntersectionId, StationId, TrackId};
use crate::position::Position;
use crate::services::cp::Detection;
use crate::services::ldm::Ldm;
use crate::units::Timestamp;

/// How finely a station's own position is known ([`Position`] rounds to millimetres).
const POSE_RESOLUTION: f64 = 1e-3;

/// An intersection's conflict zone: a square along the site axes.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Zone {
    /// Its centre on the site (metres).
    pub centre: Point2<f64>,
    /// Half its side (metres).
    pub half_size: f64,
}

impl Zone {
    /// How far `point` is from the zone (0 inside).
    fn gap(&self, point: Point2<f64>) -> f64 {
        let at = point - self.centre;
        let outside = |v: f64| (v.abs() - self.half_size).max(0.0);
        Vector2::new(outside(at.x), outside(at.y)).norm()
    }

    /// Whether `point` lies in the zone. A pose is known to the millimetre: a point that
    /// close to the edge counts as inside.
    pub fn holds(&self, point: Point2<f64>) -> bool {
        let at = point - self.centre;
        let reach = self.half_size + POSE_RESOLUTION;
        at.x.abs() <= reach && at.y.abs() <= reach
    }
}

/// Where the zones are and what counts as driving into one.
#[derive(Debug, Clone, PartialEq)]
pub struct GuardConfig {
    /// The conflict zone of each intersection the vehicle may cross.
    pub zones: BTreeMap<IntersectionId, Zone>,
    /// How far outside a zone (metres) a vehicle driving towards it counts as driving
    /// into it however slowly: less than from a stop line to its zone, so that one that
    /// has come to its line and creeps does not count.
    pub race_margin: f64,
    /// Below this speed (m/s) a vehicle stands: it is not driving in.
    pub moving_speed: f64,
    /// A vehicle driving towards a zone that would reach it within this long (at the speed
    /// the sensors read) is driving into it, wherever it is.
    pub horizon: Duration,
    /// How far (metres) a detection may be from where a station's last CAM, moved on by
    /// its motion since, puts it, and still be that station.
    pub match_distance: f64,
    /// How long a scan tells where the vehicles are: a grant whose last scan is older is
    /// held (a sensor that stopped, or a station that never scans).
    pub scan_ttl: Duration,
    /// The braking (m/s²) assumed of others: one driving in that could not stop before
    /// the zone at this rate is given way to, whatever its id.
    pub braking: f64,
}

impl GuardConfig {
    /// No zones yet (the site gives them); a 0.2 m race margin, 0.05 m/s standing, a 2 s
    /// horizon, detections matched to CAMs within 1 m, scans good for 500 ms, and others
    /// braking at 1 m/s².
    pub const DEFAULT: Self = Self {
        zones: BTreeMap::new(),
        race_margin: 0.2,
        moving_speed: 0.05,
        horizon: Duration::from_secs(2),
        match_distance: 1.0,
        scan_ttl: Duration::from_millis(500),
        braking: 1.0,
    };

    /// Checks every distance and speed.
    ///
    /// # Errors
    /// [`GuardConfigError`] naming the first value that is negative or not finite.
    pub fn validate(&self) -> Result<(), GuardConfigError> {
        let values = [
            ("race margin", self.race_margin),
            ("moving speed", self.moving_speed),
            ("horizon", self.horizon.as_secs_f64()),
            ("match distance", self.match_distance),
            ("braking", self.braking),
        ];
        let zones = self
            .zones
            .values()
            .map(|zone| ("zone half size", zone.half_size));
        let centres = self.zones.values().flat_map(|zone| {
            [
                ("zone centre", zone.centre.x),
                ("zone centre", zone.centre.y),
            ]
        });
        for (name, value) in values.into_iter().chain(zones) {
            if !(value >= 0.0 && value.is_finite()) {
                return Err(GuardConfigError { name, value });
            }
        }
        for (name, value) in centres {
            if !value.is_finite() {
                return Err(GuardConfigError { name, value });
            }
        }
        Ok(())
    }
}

impl Default for GuardConfig {
    fn default() -> Self {
        Self::DEFAULT
    }
}

/// A [`GuardConfig`] value that cannot be right.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("guard {name} {value}: a finite number, not negative")]
pub struct GuardConfigError {
    /// Which value.
    pub name: &'static str,
    /// What it was.
    pub value: f64,
}

/// Whether the vehicle may enter the intersection ahead now.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Clearance {
    /// No grant to use: stay before the stop line.
    #[default]
    Wait,
    /// Granted (or committed, or inside), and nothing the sensors see is in the way.
    Go,
    /// Granted, but the sensors see this track in the zone or driving into it: stay before
    /// the stop line. The grant is kept.
    Taken(TrackId),
    /// Granted, but no scan within `scan_ttl` says whether the zone is clear: stay before
    /// the stop line. The grant is kept.
    Blind,
}

/// A vehicle the last scan saw, where it was on the site.
#[derive(Debug, Clone, Copy, PartialEq)]
struct Sighting {
    track_id: TrackId,
    point: Point2<f64>,
    /// Where it is from the station.
    offset: Vector2<f64>,
    heading: Vector2<f64>,
    speed: f64,
}

/// The guard of one vehicle: the vehicles of its last scan.
#[derive(Debug, Clone, PartialEq)]
pub struct ZoneGuard {
    config: GuardConfig,
    sightings: Vec<Sighting>,
    /// The station's own heading (a unit vector) and speed at the last scan, if it moves.
    own_motion: Option<(Vector2<f64>, f64)>,
    /// When the last scan was taken.
    scanned_at: Option<Timestamp>,
}

impl ZoneGuard {
    /// The guard, with a checked configuration.
    ///
    /// # Errors
    /// [`GuardConfigError`] for a value that cannot be right.
    pub fn new(config: GuardConfig) -> Result<Self, GuardConfigError> {
        config.validate()?;
        Ok(Self {
            config,
            sightings: Vec::new(),
            own_motion: None,
            scanned_at: None,
        })
    }

    /// A complete scan at `now` from the station at `position`, with its heading (radians
    /// in the site frame) and speed (m/s) where it knows them: the vehicles in it replace
    /// those of the scan before.
    pub fn handle_scan(
        &mut self,
        now: Timestamp,
        position: Position,
        motion: Option<(f64, f64)>,
        detections: &[Detection],
    ) {
        self.scanned_at = Some(now);
        self.own_motion = motion
            .filter(|(heading, speed)| heading.is_finite() && speed.is_finite())
            .map(|(heading, speed)| (Vector2::new(heading.cos(), heading.sin()), speed));
        let here = position.point();
        self.sightings.clear();
        self.sightings.extend(
            detections
                .iter()
                .filter(|d| d.class == ObjectClass::Iav)
                .filter(|d| {
                    d.offset
                        .iter()
                        .chain([&d.yaw, &d.speed])
                        .all(|v| v.is_finite())
                })
                .map(|d| Sighting {
                    track_id: d.track_id,
                    point: here + d.offset,
                    offset: d.offset,
                    heading: Vector2::new(d.yaw.cos(), d.yaw.sin()),
                    speed: d.speed,
                }),
        );
    }

    /// A grant's clearance at `intersection` for station `own` at `now`: `Go` where the
    /// zone is not known; `Blind` without a scan within `scan_ttl`; else `Taken` by what
    /// [`taken`](Self::taken) finds, or `Go`. `alongside` tells which stations may be
    /// inside with this one.
    pub fn clearance(
        &self,
        intersection: IntersectionId,
        own: StationId,
        ldm: &Ldm,
        now: Timestamp,
        alongside: impl Fn(StationId) -> bool,
    ) -> Clearance {
        if !self.config.zones.contains_key(&intersection) {
            return Clearance::Go;
        }
        if self.stale_at(intersection).is_none_or(|stale| now >= stale) {
            return Clearance::Blind;
        }
        self.taken(intersection, own, ldm, alongside)
            .map_or(Clearance::Go, Clearance::Taken)
    }

    /// The zone of `intersection`, if the configuration gives it.
    pub fn zone(&self, intersection: IntersectionId) -> Option<&Zone> {
        self.config.zones.get(&intersection)
    }

    /// When the last scan stops telling anything at `intersection`: `None` without a scan,
    /// or where the zone is not known.
    pub fn stale_at(&self, intersection: IntersectionId) -> Option<Timestamp> {
        self.config.zones.get(&intersection)?;
        self.scanned_at.map(|at| at.plus(self.config.scan_ttl))
    }

    /// The vehicle the last scan saw in the zone of `intersection`, or driving into it
    /// ahead of station `own` (as the map, at the time of the scan, tells the two apart);
    /// `None` when it saw none, or the zone is not known. A vehicle the map names as a
    /// station for which `alongside` is true (one whose claim does not conflict with the
    /// own, say) does not count: the two may be inside together. One it cannot name counts.
    ///
    /// Driving into it: towards it, faster than `moving_speed`, from within `race_margin`
    /// or close enough to reach it within `horizon`, and not behind this station. A
    /// station standing gives way to such a vehicle; one moving gives way to it unless
    /// the map names it with a higher station id and it could still stop before the zone
    /// (braking at `braking`): one that cannot has committed, and its own guard no longer
    /// holds it.
    pub fn taken(
        &self,
        intersection: IntersectionId,
        own: StationId,
        ldm: &Ldm,
        alongside: impl Fn(StationId) -> bool,
    ) -> Option<TrackId> {
        let zone = self.config.zones.get(&intersection)?;
        let now = self.scanned_at?;
        let config = &self.config;
        let standing = self
            .own_motion
            .is_none_or(|(_, speed)| speed <= config.moving_speed);
        self.sightings
            .iter()
            .find(|s| {
                let inside = zone.holds(s.point);
                let gap = zone.gap(s.point) - POSE_RESOLUTION;
                let soon =
                    gap <= config.race_margin || gap <= s.speed * config.horizon.as_secs_f64();
                let behind = self
                    .own_motion
                    .is_some_and(|(heading, _)| s.offset.dot(&heading) < 0.0);
                let driving_in = s.speed > config.moving_speed
                    && s.heading.dot(&(zone.centre - s.point)) > 0.0
                    && soon
                    && !behind;
                if !(inside || driving_in) {
                    return false;
                }
                // Only now the map: naming a sighting looks through every station heard.
                let name = self.named(s, ldm, now);
                if name.is_some_and(&alongside) {
                    return false;
                }
                let unstoppable =
                    gap <= s.speed * s.speed / (2.0 * config.braking) + config.race_margin;
                inside || standing || unstoppable || name.is_none_or(|other| other < own)
            })
            .map(|s| s.track_id)
    }

    /// The vehicle that the map puts where `sighting` is at `now`: the only one within the
    /// match distance of where its last CAM, moved on by its motion since, puts it. Two
    /// there (one following the other, say) name neither: better to give way than to
    /// guess. Beacons are never named: one standing in a small zone would otherwise lend
    /// its id to whatever the sensors see there.
    fn named(&self, sighting: &Sighting, ldm: &Ldm, now: Timestamp) -> Option<StationId> {
        let vehicles = ldm.stations().filter(|station| {
            matches!(
                station.cam.station_type,
                StationType::Iav | StationType::ManualVehicle
            )
        });
        let mut near = vehicles.filter(|station| {
            (station.point_at(now) - sighting.point).norm() <= self.config.match_distance
        });
        match (near.next(), near.next()) {
            (Some(station), None) => Some(station.cam.station_id),
            _ => None,
        }
    }
}

#[cfg(test)]
mod tests;
