//! The local dynamic map (LDM): what a station knows of the others, and how old it is.
//!
//! It holds the stations heard by CAM, the objects they perceive (CPM), the active DENM
//! events (fed from the DEN service's table changes) and the claims on intersections (MCM).
//! Every entry carries the local time it was heard and is dropped when it has not been
//! refreshed within its time to live, so a silent or crashed station fades out of the map.
//!
//! A CPM is its sender's whole perception at one moment: it replaces what that sender
//! reported before. Messages that arrive out of order are recognised by their
//! `generation_time` (modulo 65 536 ms) and do not overwrite newer ones.

use core::time::Duration;
use std::collections::{BTreeMap, VecDeque};

use nalgebra::{Point2, Vector2};

use crate::codes::ManeuverPhase;
use crate::ids::{ActionId, IntersectionId, StationId, TrackId};
use crate::message::{Cam, Cpm, Denm, Mcm, PerceivedObject};
use crate::services::den::{DenEvent, EventChange};
use crate::units::{GenerationTime, Timestamp};

/// How long each kind of entry lives without being refreshed.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct LdmConfig {
    /// A station not heard by CAM for this long is lost (3 × the longest CAM interval).
    pub station_ttl: Duration,
    /// An object not reported again for this long is dropped (2 × the longest CPM interval).
    pub object_ttl: Duration,
    /// A claim on an intersection not repeated for this long has lapsed.
    pub claim_ttl: Duration,
}

impl LdmConfig {
    /// Times to live that outlast two lost messages at the default rates.
    pub const DEFAULT: Self = Self {
        station_ttl: Duration::from_secs(3),
        object_ttl: Duration::from_secs(2),
        claim_ttl: Duration::from_secs(3),
    };
}

impl Default for LdmConfig {
    fn default() -> Self {
        Self::DEFAULT
    }
}

/// A station the map knows, from its last CAM.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct KnownStation {
    /// Its last CAM.
    pub cam: Cam,
    /// When that CAM was heard.
    pub heard_at: Timestamp,
}

impl KnownStation {
    /// Where it was.
    pub fn point(&self) -> Point2<f64> {
        self.cam.current_position.point()
    }

    /// Its heading (a unit vector in the site frame) and speed (m/s), if its CAM gives them.
    pub fn motion(&self) -> Option<(Vector2<f64>, f64)> {
        self.cam.motion.map(|m| {
            let heading = m.heading.radians();
            (
                Vector2::new(heading.cos(), heading.sin()),
                m.speed.metres_per_second(),
            )
        })
    }

    /// Where it is at `now`: where its CAM put it, moved on by its motion since.
    pub fn point_at(&self, now: Timestamp) -> Point2<f64> {
        let age = now.since(self.heard_at).as_secs_f64();
        match self.motion() {
            Some((heading, speed)) => self.point() + heading * (speed * age),
            None => self.point(),
        }
    }
}

/// An object another station perceives.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct KnownObject {
    /// Who perceives it.
    pub reporter: StationId,
    /// What was reported.
    pub object: PerceivedObject,
    /// Where it is on the site.
    pub point: Point2<f64>,
    /// How it moves (m/s in the site frame), from where its reporter's CPMs put it at
    /// least [`MOTION_WINDOW_MS`] apart (a CPM carries no speed; closer reports would
    /// measure the sensor's noise); `None` until then.
    pub velocity: Option<Vector2<f64>>,
    /// When the report was heard.
    pub heard_at: Timestamp,
    /// Where and when (generation time) its motion is measured from.
    anchor: (GenerationTime, Point2<f64>),
}

/// How far apart two reports of an object must be for its velocity to be measured, ms.
pub const MOTION_WINDOW_MS: u16 = 500;
/// Below this speed (m/s) a measured object stands: what a sensor's noise can fake.
pub const STANDING_SPEED: f64 = 0.2;

/// An active event, from the DEN service.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct KnownEvent {
    /// Its last TRIGGER or UPDATE.
    pub denm: Denm,
    /// When that was heard.
    pub heard_at: Timestamp,
}

impl KnownEvent {
    /// Where it is.
    pub fn point(&self) -> Point2<f64> {
        self.denm.management_container.event_position.point()
    }
}

/// A station's claim on an intersection: its last MCM there, requesting or crossing.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Claim {
    /// The MCM.
    pub mcm: Mcm,
    /// When it was heard.
    pub heard_at: Timestamp,
}

impl Claim {
    /// Whether the MCM claims the intersection: requesting or crossing.
    pub fn is_claiming(&self) -> bool {
        matches!(
            self.mcm.phase,
            ManeuverPhase::Request | ManeuverPhase::Crossing
        )
    }
}

/// What a corridor query found.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CorridorHit {
    /// A station (by its CAM) or an object (by a CPM).
    pub what: Occupant,
    /// How far along the corridor (metres from its start).
    pub along: f64,
    /// How far from its centre line (metres, positive to the left).
    pub lateral: f64,
}

/// What occupies a corridor.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Occupant {
    /// A station, where its CAM put it.
    Station(StationId),
    /// An object a station reported.
    Object {
        /// The reporter.
        reporter: StationId,
        /// Its track there.
        track_id: TrackId,
    },
}

/// A change of the map the application may care about.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum LdmChange {
    /// A station was heard for the first time (or again after it was lost).
    StationAppeared(StationId),
    /// A station was not heard within its time to live.
    StationLost(StationId),
    /// A station reports an object it did not report before.
    ObjectAppeared {
        /// The reporter.
        reporter: StationId,
        /// Its track of the object.
        track_id: TrackId,
    },
    /// An object is no longer reported (left its reporter's CPM, or lapsed).
    ObjectGone {
        /// The reporter.
        reporter: StationId,
        /// Its track of the object.
        track_id: TrackId,
    },
    /// A station claims an intersection (requesting or crossing).
    Claimed {
        /// The station.
        station: StationId,
        /// The intersection.
        intersection: IntersectionId,
    },
    /// A claim was released (cleared, cancelled) or lapsed.
    Released {
        /// The station.
        station: StationId,
        /// The intersection.
        intersection: IntersectionId,
    },
}

/// When the entries of one table were heard, earliest first, so that the next expiry is
/// the front of a queue and not a search of every entry (a station hearing many asks at
/// every step). Each time an entry is heard its time is pushed; times only grow, so the
/// queue stays in order. A pushed time that an entry has since replaced is dropped once it
/// reaches the front ([`HeardTimes::prune`]).
#[derive(Debug, Clone)]
struct HeardTimes<K> {
    queue: VecDeque<(Timestamp, K)>,
}

impl<K: Copy> HeardTimes<K> {
    fn new() -> Self {
        Self {
            queue: VecDeque::new(),
        }
    }

    fn push(&mut self, heard_at: Timestamp, key: K) {
        if self.queue.back().is_none_or(|(last, _)| *last <= heard_at) {
            self.queue.push_back((heard_at, key));
        } else {
            // In order even if a caller's clock stepped back.
            let at = self.queue.partition_point(|(t, _)| *t <= heard_at);
            self.queue.insert(at, (heard_at, key));
        }
    }

    /// Drops front times that are no longer their entry's (`current` gives the time an
    /// entry was heard, if it is still in its table).
    fn prune(&mut self, current: impl Fn(&K) -> Option<Timestamp>) {
        while let Some((heard_at, key)) = self.queue.front() {
            if current(key) == Some(*heard_at) {
                return;
            }
            self.queue.pop_front();
        }
    }

    /// When the entry heard longest ago was heard (once pruned).
    fn earliest(&self) -> Option<Timestamp> {
        self.queue.front().map(|(heard_at, _)| *heard_at)
    }
}

/// The local dynamic map of one station.
#[derive(Debug, Clone)]
pub struct Ldm {
    config: LdmConfig,
    own: StationId,
    stations: BTreeMap<StationId, KnownStation>,
    /// Per reporter: when its last CPM was generated and heard, and its objects.
    objects: BTreeMap<StationId, (GenerationTime, Timestamp, Vec<KnownObject>)>,
    events: BTreeMap<ActionId, KnownEvent>,
    claims: BTreeMap<(IntersectionId, StationId), Claim>,
    changes: VecDeque<LdmChange>,
    stations_heard: HeardTimes<StationId>,
    objects_heard: HeardTimes<StationId>,
    claims_heard: HeardTimes<(IntersectionId, StationId)>,
}

impl Ldm {
    /// The map of station `own` (which it leaves out).
    pub fn new(config: LdmConfig, own: StationId) -> Self {
        Self {
            config,
            own,
            stations: BTreeMap::new(),
            objects: BTreeMap::new(),
            events: BTreeMap::new(),
            claims: BTreeMap::new(),
            changes: VecDeque::new(),
            stations_heard: HeardTimes::new(),
            objects_heard: HeardTimes::new(),
            claims_heard: HeardTimes::new(),
        }
    }

    /// Drops the heard times that entries have since replaced or that left their tables.
    fn prune_heard_times(&mut self) {
        let (stations, objects, claims) = (&self.stations, &self.objects, &self.claims);
        self.stations_heard
            .prune(|id| stations.get(id).map(|known| known.heard_at));
        self.objects_heard
            .prune(|id| objects.get(id).map(|(_, heard_at, _)| *heard_at));
        self.claims_heard
            .prune(|key| claims.get(key).map(|claim| claim.heard_at));
    }

    /// A CAM heard at `now`.
    pub fn handle_cam(&mut self, now: Timestamp, cam: &Cam) {
        if cam.station_id == self.own {
            return;
        }
        match self.stations.get_mut(&cam.station_id) {
            Some(known) if !cam.generation_time.is_after(known.cam.generation_time) => {}
            Some(known) => {
                known.cam = cam.clone();
                known.heard_at = now;
                self.stations_heard.push(now, cam.station_id);
                self.prune_heard_times();
            }
            None => {
                self.stations.insert(
                    cam.station_id,
                    KnownStation {
                        cam: cam.clone(),
                        heard_at: now,
                    },
                );
                self.stations_heard.push(now, cam.station_id);
                self.changes
                    .push_back(LdmChange::StationAppeared(cam.station_id));
            }
        }
    }

    /// A CPM heard at `now`: it replaces what its sender reported before.
    pub fn handle_cpm(&mut self, now: Timestamp, cpm: &Cpm) {
        if cpm.station_id == self.own {
            return;
        }
        if let Some((generated, _, _)) = self.objects.get(&cpm.station_id)
            && !cpm.generation_time.is_after(*generated)
        {
            return;
        }
        let origin = cpm.current_position.point();
        let reporter = cpm.station_id;
        let previous = self.objects.get(&reporter);
        let objects: Vec<KnownObject> = cpm
            .perceived_objects
            .iter()
            .map(|object| {
                let point = origin + object.relative_position.vector();
                let generated = cpm.generation_time;
                let before = previous.and_then(|(_, _, before)| {
                    before.iter().find(|o| o.object.track_id == object.track_id)
                });
                let (anchor, velocity) = match before {
                    None => ((generated, point), None),
                    Some(then) => {
                        let millis = generated.millis_after(then.anchor.0);
                        if millis >= MOTION_WINDOW_MS {
                            let velocity = (point - then.anchor.1) / (f64::from(millis) / 1000.0);
                            let velocity = if velocity.norm() < STANDING_SPEED {
                                Vector2::zeros()
                            } else {
                                velocity
                            };
                            ((generated, point), Some(velocity))
                        } else {
                            (then.anchor, then.velocity)
                        }
                    }
                };
                KnownObject {
                    reporter,
                    object: *object,
                    point,
                    velocity,
                    heard_at: now,
                    anchor,
                }
            })
            .collect();
        let before = self
            .objects
            .insert(reporter, (cpm.generation_time, now, objects))
            .map(|(_, _, objects)| objects)
            .unwrap_or_default();
        self.objects_heard.push(now, reporter);
        self.prune_heard_times();
        let after = &self.objects[&reporter].2;
        let tracks = |objects: &[KnownObject]| -> Vec<TrackId> {
            objects.iter().map(|o| o.object.track_id).collect()
        };
        let (old, new) = (tracks(&before), tracks(after));
        for &track_id in new.iter().filter(|t| !old.contains(t)) {
            self.changes
                .push_back(LdmChange::ObjectAppeared { reporter, track_id });
        }
        for &track_id in old.iter().filter(|t| !new.contains(t)) {
            self.changes
                .push_back(LdmChange::ObjectGone { reporter, track_id });
        }
    }

    /// A change of the DEN service's table at `now`.
    pub fn handle_den_event(&mut self, now: Timestamp, event: &DenEvent) {
        match event.change {
            EventChange::Triggered | EventChange::Updated => {
                self.events.insert(
                    event.action_id,
                    KnownEvent {
                        denm: event.denm.clone(),
                        heard_at: now,
                    },
                );
            }
            EventChange::Terminated(_) | EventChange::Expired => {
                self.events.remove(&event.action_id);
            }
        }
    }

    /// An MCM heard at `now`.
    pub fn handle_mcm(&mut self, now: Timestamp, mcm: &Mcm) {
        if mcm.station_id == self.own {
            return;
        }
        let key = (mcm.maneuver.id_intersection, mcm.station_id);
        if let Some(claim) = self.claims.get(&key)
            && !mcm.generation_time.is_after(claim.mcm.generation_time)
        {
            return;
        }
        // A released claim stays (not claiming) until it lapses, so that a late copy of its
        // REQUEST is recognised as old.
        let was_claiming = self.claims.get(&key).is_some_and(Claim::is_claiming);
        let claim = Claim {
            mcm: mcm.clone(),
            heard_at: now,
        };
        let claiming = claim.is_claiming();
        self.claims.insert(key, claim);
        self.claims_heard.push(now, key);
        self.prune_heard_times();
        let (station, intersection) = (mcm.station_id, key.0);
        let change = match (was_claiming, claiming) {
            (false, true) => Some(LdmChange::Claimed {
                station,
                intersection,
            }),
            (true, false) => Some(LdmChange::Released {
                station,
                intersection,
            }),
            _ => None,
        };
        self.changes.extend(change);
    }

    /// Drops what was not refreshed within its time to live.
    pub fn handle_timeout(&mut self, now: Timestamp) {
        let config = self.config;
        let changes = &mut self.changes;
        self.stations.retain(|id, known| {
            let alive = now.since(known.heard_at) < config.station_ttl;
            if !alive {
                changes.push_back(LdmChange::StationLost(*id));
            }
            alive
        });
        self.objects.retain(|reporter, (_, heard_at, objects)| {
            let alive = now.since(*heard_at) < config.object_ttl;
            if !alive {
                changes.extend(objects.iter().map(|o| LdmChange::ObjectGone {
                    reporter: *reporter,
                    track_id: o.object.track_id,
                }));
            }
            alive
        });
        self.claims.retain(|(intersection, station), claim| {
            let alive = now.since(claim.heard_at) < config.claim_ttl;
            if !alive && claim.is_claiming() {
                changes.push_back(LdmChange::Released {
                    station: *station,
                    intersection: *intersection,
                });
            }
            alive
        });
        self.prune_heard_times();
    }

    /// The next change for the application.
    pub fn poll_change(&mut self) -> Option<LdmChange> {
        self.changes.pop_front()
    }

    /// When the next entry lapses.
    pub fn next_wakeup(&self) -> Option<Timestamp> {
        let config = &self.config;
        [
            (self.stations_heard.earliest(), config.station_ttl),
            (self.objects_heard.earliest(), config.object_ttl),
            (self.claims_heard.earliest(), config.claim_ttl),
        ]
        .into_iter()
        .filter_map(|(heard_at, ttl)| Some(heard_at?.plus(ttl)))
        .min()
    }

    /// The stations known, by id.
    pub fn stations(&self) -> impl Iterator<Item = &KnownStation> {
        self.stations.values()
    }

    /// One station, if known.
    pub fn station(&self, id: StationId) -> Option<&KnownStation> {
        self.stations.get(&id)
    }

    /// The objects other stations perceive.
    pub fn objects(&self) -> impl Iterator<Item = &KnownObject> {
        self.objects.values().flat_map(|(_, _, objects)| objects)
    }

    /// The active events.
    pub fn events(&self) -> impl Iterator<Item = &KnownEvent> {
        self.events.values()
    }

    /// The claims on `intersection` (requesting or crossing).
    pub fn claims(&self, intersection: IntersectionId) -> impl Iterator<Item = &Claim> {
        self.claims
            .range((intersection, StationId(0))..=(intersection, StationId(u32::MAX)))
            .map(|(_, claim)| claim)
            .filter(|claim| claim.is_claiming())
    }

    /// The stations within `radius` metres of `point`, nearest first, with their distance.
    pub fn stations_near(&self, point: Point2<f64>, radius: f64) -> Vec<(&KnownStation, f64)> {
        let mut near: Vec<(&KnownStation, f64)> = self
            .stations
            .values()
            .map(|s| (s, (s.point() - point).norm()))
            .filter(|(_, distance)| *distance <= radius)
            .collect();
        near.sort_by(|a, b| a.1.total_cmp(&b.1));
        near
    }

    /// What lies in the corridor of `length` metres ahead of `start` in direction `heading`
    /// (radians in the site frame), `half_width` metres each side of its centre line:
    /// stations and perceived objects, nearest first.
    pub fn in_corridor(
        &self,
        start: Point2<f64>,
        heading: f64,
        length: f64,
        half_width: f64,
    ) -> Vec<CorridorHit> {
        let ahead = Vector2::new(heading.cos(), heading.sin());
        let left = Vector2::new(-ahead.y, ahead.x);
        let place = |point: Point2<f64>, what| {
            let v = point - start;
            let (along, lateral) = (v.dot(&ahead), v.dot(&left));
            ((0.0..=length).contains(&along) && lateral.abs() <= half_width).then_some(
                CorridorHit {
                    what,
                    along,
                    lateral,
                },
            )
        };
        let stations = self
            .stations
            .values()
            .filter_map(|s| place(s.point(), Occupant::Station(s.cam.station_id)));
        let objects = self.objects().filter_map(|o| {
            let what = Occupant::Object {
                reporter: o.reporter,
                track_id: o.object.track_id,
            };
            place(o.point, what)
        });
        let mut hits: Vec<CorridorHit> = stations.chain(objects).collect();
        hits.sort_by(|a, b| a.along.total_cmp(&b.along));
        hits
    }

    /// The active events within `radius` metres of the polyline `route`.
    pub fn events_near_route(&self, route: &[Point2<f64>], radius: f64) -> Vec<&KnownEvent> {
        self.events
            .values()
            .filter(|event| distance_to_polyline(event.point(), route) <= radius)
            .collect()
    }
}

/// The distance from `point` to the nearest point of `route` (infinite for an empty route).
fn distance_to_polyline(point: Point2<f64>, route: &[Point2<f64>]) -> f64 {
    match route {
        [] => f64::INFINITY,
        [only] => (point - only).norm(),
        _ => route
            .windows(2)
            .map(|segment| distance_to_segment(point, segment[0], segment[1]))
            .fold(f64::INFINITY, f64::min),
    }
}

/// The distance from `point` to the segment from `a` to `b`.
pub(crate) fn distance_to_segment(point: Point2<f64>, a: Point2<f64>, b: Point2<f64>) -> f64 {
    let ab = b - a;
    let t = if ab.norm_squared() > 0.0 {
        ((point - a).dot(&ab) / ab.norm_squared()).clamp(0.0, 1.0)
    } else {
        0.0
    };
    (point - (a + ab * t)).norm()
}

#[cfg(test)]
mod tests;
