//! The cooperative services of a station, each a deterministic state machine: inputs come
//! with the time they happen (`handle_*(now, …)`), outputs are drained (`poll_*(now)`), and
//! each says when it next needs to be polled (`next_wakeup`). None reads a clock.
//!
//! - [`ca`]: the cooperative awareness service, which decides when to send a CAM.
//! - [`cp`]: the collective perception service: CPMs of what the sensors see, and the
//!   collision risks of what is too close.
//! - [`den`]: the DENM event service: triggering, repeating and ending own events, and the
//!   table of events heard from others.
//! - [`guard`]: the last defence: a granted vehicle keeps out of a zone its own sensors
//!   see taken.
//! - [`ldm`]: the local dynamic map of what a station knows of the others.
//! - [`lookout`]: what others tell a vehicle about its path before its own sensors see it.
//! - [`negotiation`]: who crosses an intersection first, over MCM and ACK_MCM.
//!
//! [`Services`] owns one of each and wires them: a collision risk the CP service finds
//! becomes a DENM event of the DEN service; the DEN table's changes update the map; the map,
//! the risks and what the lookout finds on the path decide what the vehicle is advised to do
//! ([`Advice`]); the grant and the guard decide whether it may enter the intersection ahead
//! ([`Clearance`]). See the crate docs for the drive loop.

pub mod ca;
pub mod cp;
pub mod den;
#[cfg(test)]
mod fixtures;
pub mod guard;
pub mod ldm;
pub mod lookout;
pub mod negotiation;

use std::collections::{BTreeMap, VecDeque};

use self::ca::{CaConfig, CaConfigError, CaService};
use self::cp::{CpConfig, CpConfigError, CpService, Detection, DetectionRefused, RiskStep};
use self::den::{
    DenConfig, DenConfigError, DenError, DenEvent, DenService, DenmRefused, EventReport,
};
pub use self::guard::Clearance;
use self::guard::{GuardConfig, GuardConfigError, ZoneGuard};
use self::ldm::{Ldm, LdmChange, LdmConfig};
pub use self::lookout::Hazard;
use self::lookout::{Lookout, LookoutConfig, LookoutConfigError, Own};
use self::negotiation::{
    CrossingRequest, NegotiationConfig, NegotiationConfigError, NegotiationError, NegotiationEvent,
    Negotiator, Policy, Status,
};
use crate::codes::StationType;
use crate::ids::RequestId;
use crate::ids::{ActionId, StationId, TrackId};
use crate::keys::Topic;
use crate::message::{Message, Motion};
use crate::position::Position;
use crate::units::Timestamp;
use nalgebra::Point2;

/// The configuration of every service of a station.
#[derive(Debug, Clone, PartialEq)]
pub struct ServicesConfig {
    /// When CAMs go out.
    pub ca: CaConfig,
    /// How DENM events are repeated and remembered.
    pub den: DenConfig,
    /// The observation and safety distances, CPM rates.
    pub cp: CpConfig,
    /// How long the map keeps what it heard.
    pub ldm: LdmConfig,
    /// How intersections are negotiated (the site's policy and conflict tables).
    pub negotiation: NegotiationConfig,
    /// The intersections' zones, for the last defence.
    pub guard: GuardConfig,
    /// How the path ahead is watched for what others report.
    pub lookout: LookoutConfig,
    /// An active event this close (metres) to the station advises it to slow down.
    pub slow_radius: f64,
    /// Whether the station sends what its services produce; `false`: it sends nothing
    /// (a vehicle without V2X, driving on its own sensors, or a station that only listens).
    pub transmit: bool,
}

impl ServicesConfig {
    /// A vehicle: indoor CAM rules, a 360° lidar that stops it within 1 m.
    pub const VEHICLE: Self = Self {
        ca: CaConfig::INDOOR,
        den: DenConfig::DEFAULT,
        cp: CpConfig::VEHICLE,
        ldm: LdmConfig::DEFAULT,
        negotiation: NegotiationConfig::new(Policy::PriorityRules),
        guard: GuardConfig::DEFAULT,
        lookout: LookoutConfig::VEHICLE,
        slow_radius: 5.0,
        transmit: true,
    };

    /// An infrastructure beacon: it reports what it sees and never stops.
    pub const BEACON: Self = Self {
        ca: CaConfig::INDOOR,
        den: DenConfig::DEFAULT,
        cp: CpConfig::BEACON,
        ldm: LdmConfig::DEFAULT,
        negotiation: NegotiationConfig::new(Policy::PriorityRules),
        guard: GuardConfig::DEFAULT,
        lookout: LookoutConfig::OFF,
        slow_radius: 5.0,
        transmit: true,
    };
}

impl Default for ServicesConfig {
    fn default() -> Self {
        Self::VEHICLE
    }
}

/// Why a [`ServicesConfig`] is refused.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum ServicesConfigError {
    /// The CA service's part.
    #[error(transparent)]
    Ca(#[from] CaConfigError),
    /// The DEN service's part.
    #[error(transparent)]
    Den(#[from] DenConfigError),
    /// The CP service's part.
    #[error(transparent)]
    Cp(#[from] CpConfigError),
    /// The negotiation's part.
    #[error(transparent)]
    Negotiation(#[from] NegotiationConfigError),
    /// The guard's part.
    #[error(transparent)]
    Guard(#[from] GuardConfigError),
    /// The lookout's part.
    #[error(transparent)]
    Lookout(#[from] LookoutConfigError),
    /// The slow radius is not a distance.
    #[error("slow radius {0}: a positive number of metres, or zero")]
    SlowRadius(f64),
}

/// A message to send, with the topic it goes on.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Outgoing {
    /// Where it goes (the site's key prefix is the transport's).
    pub topic: Topic,
    /// The message.
    pub message: Message,
}

/// What the vehicle is advised to do, from what the station knows.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Advice {
    /// Nothing in the way.
    #[default]
    Proceed,
    /// An active event is near, or something is or will be on the path ahead: slow down.
    Slow,
    /// Something is within the safety distance, or on the path within stopping reach: stop.
    Stop,
}

/// What the application is told.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum ServiceEvent {
    /// The advice changed.
    Advice(Advice),
    /// An event heard from another station changed, or an own event ended by negation
    /// or expiry.
    Alert(DenEvent),
    /// The map changed.
    Ldm(LdmChange),
    /// The intersection negotiation moved on: wait before the stop line, go, or done.
    Negotiation(NegotiationEvent),
    /// Whether the vehicle may enter the intersection ahead changed.
    Clearance(Clearance),
}

/// Why a scan cannot be used.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum ScanError {
    /// A scan is relative to the station's pose, which it was not given yet.
    #[error("a scan before the station's first pose")]
    NoPose,
    /// Detections that were refused; the others were taken.
    #[error(transparent)]
    Detection(#[from] DetectionRefused),
}

/// Counts of what the station refused.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct Refusals {
    /// DENMs the DEN service refused.
    pub denms: u64,
    /// Detections the CP service refused.
    pub detections: u64,
}

/// The cooperative services of one station, composed.
#[derive(Debug, Clone)]
pub struct Services {
    config: ServicesConfig,
    station_id: StationId,
    ca: CaService,
    den: DenService,
    cp: CpService,
    ldm: Ldm,
    negotiator: Negotiator,
    guard: ZoneGuard,
    lookout: Lookout,
    /// What the lookout last found on the path, and when it looked.
    hazard: Option<Hazard>,
    looked_at: Option<Timestamp>,
    pose: Option<(Position, Option<Motion>)>,
    /// The DENM event raised for each object at risk.
    risk_events: BTreeMap<TrackId, ActionId>,
    advice: Advice,
    clearance: Clearance,
    outbox: VecDeque<Outgoing>,
    events: VecDeque<ServiceEvent>,
    refusals: Refusals,
}

impl Services {
    /// A station with a checked configuration.
    pub fn new(
        config: ServicesConfig,
        station_id: StationId,
        station_type: StationType,
    ) -> Result<Self, ServicesConfigError> {
        if !(config.slow_radius >= 0.0 && config.slow_radius.is_finite()) {
            return Err(ServicesConfigError::SlowRadius(config.slow_radius));
        }
        // Until the first pose, the negotiation's messages say the site's origin.
        let origin = Position::ORIGIN;
        Ok(Self {
            ca: CaService::new(config.ca, station_id, station_type)?,
            den: DenService::new(config.den, station_id, station_type)?,
            cp: CpService::new(config.cp, station_id, station_type)?,
            ldm: Ldm::new(config.ldm, station_id),
            negotiator: Negotiator::new(
                config.negotiation.clone(),
                station_id,
                station_type,
                origin,
            )?,
            guard: ZoneGuard::new(config.guard.clone())?,
            lookout: Lookout::new(config.lookout)?,
            hazard: None,
            looked_at: None,
            config,
            station_id,
            pose: None,
            risk_events: BTreeMap::new(),
            advice: Advice::Proceed,
            clearance: Clearance::Wait,
            outbox: VecDeque::new(),
            events: VecDeque::new(),
            refusals: Refusals::default(),
        })
    }

    /// The station's id.
    pub fn id(&self) -> StationId {
        self.station_id
    }

    /// The station's own position and motion at `now` (no motion for a fixed beacon).
    pub fn handle_pose(&mut self, now: Timestamp, position: Position, motion: Option<Motion>) {
        self.pose = Some((position, motion));
        self.ca.handle_pose(now, position, motion);
        self.negotiator.set_position(position);
        let due = self
            .looked_at
            .is_none_or(|at| now.since(at) >= self.config.lookout.interval);
        if due {
            self.hazard = self.look_out(now);
            self.looked_at = Some(now);
        }
        self.process(now);
    }

    /// The way the vehicle will drive from where it is (points on the site, nearest
    /// first), for the lookout from the next pose on; empty: straight ahead. Give it
    /// again as the vehicle goes, or when it plans a new way.
    pub fn handle_route(&mut self, route: &[Point2<f64>]) {
        self.lookout.set_route(route);
    }

    /// A complete sensor scan at `now`, from the last pose.
    ///
    /// # Errors
    /// [`ScanError::NoPose`] before the first pose (nothing is taken);
    /// [`ScanError::Detection`] for refused detections (the others are taken).
    pub fn handle_scan(
        &mut self,
        now: Timestamp,
        detections: &[Detection],
    ) -> Result<(), ScanError> {
        let (position, motion) = self.pose.ok_or(ScanError::NoPose)?;
        let heading = motion.map(|m| m.heading.radians());
        let result = self.cp.handle_scan(now, position, heading, detections);
        let own_motion = motion.map(|m| (m.heading.radians(), m.speed.metres_per_second()));
        self.guard
            .handle_scan(now, position, own_motion, detections);
        if let Err(refused) = &result {
            self.refusals.detections += refused.skipped as u64;
        }
        self.process(now);
        result.map_err(ScanError::from)
    }

    /// A message received at `now` (this station's own echoes are ignored).
    ///
    /// # Errors
    /// [`DenmRefused`] for a DENM that cannot be right; it is counted and changes nothing.
    pub fn handle_message(&mut self, now: Timestamp, message: &Message) -> Result<(), DenmRefused> {
        // Any message shows that reception works: silent claims may lapse. The
        // negotiator's own handlers note MCMs and ACK_MCMs.
        if !matches!(message, Message::Mcm(_) | Message::AckMcm(_)) {
            self.negotiator.heard_from(now, message.station_id());
        }
        let mut result = Ok(());
        match message {
            Message::Cam(cam) => self.ldm.handle_cam(now, cam),
            Message::Cpm(cpm) => self.ldm.handle_cpm(now, cpm),
            Message::Mcm(mcm) => {
                self.ldm.handle_mcm(now, mcm);
                self.negotiator.handle_mcm(now, mcm);
            }
            Message::Denm(denm) => {
                result = self.den.handle_denm(now, denm).map(|_| ());
                if result.is_err() {
                    self.refusals.denms += 1;
                }
            }
            Message::AckMcm(ack) => self.negotiator.handle_ack(now, ack),
        }
        self.process(now);
        result
    }

    /// Time-driven work at `now`: call it at [`next_wakeup`](Self::next_wakeup).
    pub fn handle_timeout(&mut self, now: Timestamp) {
        self.den.handle_timeout(now);
        self.ldm.handle_timeout(now);
        self.negotiator.handle_timeout(now);
        self.process(now);
    }

    /// Raises an event the application detected (goods dropped in an aisle, say).
    pub fn trigger_event(&mut self, now: Timestamp, report: EventReport) -> ActionId {
        let action_id = self.den.trigger(now, report);
        self.process(now);
        action_id
    }

    /// New information about an event the application raised.
    pub fn update_event(
        &mut self,
        now: Timestamp,
        action_id: ActionId,
        report: EventReport,
    ) -> Result<(), DenError> {
        self.den.update(now, action_id, report)?;
        self.process(now);
        Ok(())
    }

    /// Ends an event the application raised.
    pub fn cancel_event(&mut self, now: Timestamp, action_id: ActionId) -> Result<(), DenError> {
        self.den.cancel(now, action_id)?;
        self.process(now);
        Ok(())
    }

    /// Reports another station's event as gone (negation).
    pub fn negate_event(&mut self, now: Timestamp, action_id: ActionId) -> Result<(), DenError> {
        self.den.negate(now, action_id)?;
        self.process(now);
        Ok(())
    }

    /// Asks to cross an intersection; wait before its stop line until the clearance says
    /// [`Clearance::Go`] (granted, and the guard sees the zone clear).
    ///
    /// # Errors
    /// [`NegotiationError::Busy`] while another request is under way;
    /// [`NegotiationError::Mute`] for a station that does not transmit.
    pub fn request_crossing(
        &mut self,
        now: Timestamp,
        request: CrossingRequest,
    ) -> Result<RequestId, NegotiationError> {
        if !self.config.transmit {
            return Err(NegotiationError::Mute);
        }
        let result = self.negotiator.request(now, request);
        self.process(now);
        result
    }

    /// The granted vehicle is within its braking distance of the stop line: the grant can
    /// no longer be taken back by the watchdog ([`Negotiator::commit`]).
    pub fn commit_crossing(&mut self, now: Timestamp) {
        self.negotiator.commit(now);
        self.process(now);
    }

    /// The vehicle entered the intersection it was granted.
    ///
    /// # Errors
    /// [`NegotiationError::NotGranted`] without a grant (the fail-safe rule).
    pub fn entered_intersection(&mut self, now: Timestamp) -> Result<(), NegotiationError> {
        let result = self.negotiator.entered(now);
        self.process(now);
        result
    }

    /// The vehicle left the intersection.
    ///
    /// # Errors
    /// [`NegotiationError::NotCrossing`] unless inside.
    pub fn exited_intersection(&mut self, now: Timestamp) -> Result<(), NegotiationError> {
        let result = self.negotiator.exited(now);
        self.process(now);
        result
    }

    /// Gives up the current crossing request.
    ///
    /// # Errors
    /// [`NegotiationError`] without a request, or inside.
    pub fn cancel_crossing(&mut self, now: Timestamp) -> Result<(), NegotiationError> {
        let result = self.negotiator.cancel(now);
        self.process(now);
        result
    }

    /// Where the station's own crossing request is.
    pub fn crossing_status(&self) -> Status {
        self.negotiator.status()
    }

    /// The next message to send.
    pub fn poll_transmit(&mut self) -> Option<Outgoing> {
        self.outbox.pop_front()
    }

    /// The next event for the application.
    pub fn poll_event(&mut self) -> Option<ServiceEvent> {
        self.events.pop_front()
    }

    /// When to call [`handle_timeout`](Self::handle_timeout) next, if no input comes first.
    pub fn next_wakeup(&self) -> Option<Timestamp> {
        [
            self.ca.next_wakeup(),
            self.cp.next_wakeup(),
            self.den.next_wakeup(),
            self.ldm.next_wakeup(),
            self.negotiator.next_wakeup(),
            self.guard_wakeup(),
        ]
        .into_iter()
        .flatten()
        .min()
    }

    /// When an uncommitted grant's scan goes stale, for the clearance to say so (once: a
    /// clearance already `Blind` needs no wake-up).
    fn guard_wakeup(&self) -> Option<Timestamp> {
        let held = self.negotiator.status() == Status::Granted
            && !self.negotiator.is_committed()
            && self.clearance != Clearance::Blind;
        let (intersection, _) = self.negotiator.current_request()?;
        held.then(|| self.guard.stale_at(intersection)).flatten()
    }

    /// What the vehicle is advised to do now.
    pub fn advice(&self) -> Advice {
        self.advice
    }

    /// What the lookout found on the path ahead, if anything: who or what, and where. It
    /// looks again at the first pose [`LookoutConfig::interval`] (100 ms) after its last
    /// look, so a vehicle that moves gives its pose at its control rate.
    pub fn hazard(&self) -> Option<Hazard> {
        self.hazard
    }

    /// Whether the vehicle may enter the intersection ahead now: granted, and (until it is
    /// committed) its last scan sees no vehicle in the zone or driving into it.
    pub fn clearance(&self) -> Clearance {
        self.clearance
    }

    /// What the station knows of the others.
    pub fn ldm(&self) -> &Ldm {
        &self.ldm
    }

    /// The DEN service: own events and the table of others'.
    pub fn den(&self) -> &DenService {
        &self.den
    }

    /// The intersection negotiation: claims heard, and a supervisor's grants.
    pub fn negotiator(&self) -> &Negotiator {
        &self.negotiator
    }

    /// The CP service: the objects at risk.
    pub fn cp(&self) -> &CpService {
        &self.cp
    }

    /// Counts of refused input.
    pub fn refusals(&self) -> Refusals {
        self.refusals
    }

    /// Moves every service's output where it goes, in the order a receiver needs: risks
    /// become DENM events, then CAM, CPM and DENMs are queued, then the table's and the
    /// map's changes become the application's events, then the advice is decided.
    fn process(&mut self, now: Timestamp) {
        while let Some(change) = self.cp.poll_risk() {
            self.raise_risk(now, change.track_id, change.step);
        }
        if let Some(cam) = self.ca.poll_cam(now) {
            self.queue(cam.into());
        }
        if let Some(cpm) = self.cp.poll_cpm(now) {
            self.queue(cpm.into());
        }
        while let Some(denm) = self.den.poll_denm() {
            self.queue(denm.into());
        }
        while let Some(message) = self.negotiator.poll_transmit() {
            self.queue(message);
        }
        while let Some(event) = self.negotiator.poll_event() {
            self.events.push_back(ServiceEvent::Negotiation(event));
        }
        while let Some(event) = self.den.poll_event() {
            self.ldm.handle_den_event(now, &event);
            self.events.push_back(ServiceEvent::Alert(event));
        }
        while let Some(change) = self.ldm.poll_change() {
            self.events.push_back(ServiceEvent::Ldm(change));
        }
        let advice = self.decide();
        if advice != self.advice {
            self.advice = advice;
            self.events.push_back(ServiceEvent::Advice(advice));
        }
        let clearance = self.decide_clearance(now);
        if clearance != self.clearance {
            self.clearance = clearance;
            self.events.push_back(ServiceEvent::Clearance(clearance));
        }
    }

    /// The grant, unless the guard holds it: only an uncommitted grant is held.
    fn decide_clearance(&self, now: Timestamp) -> Clearance {
        let Some((intersection, _)) = self.negotiator.current_request() else {
            return Clearance::Wait;
        };
        match self.negotiator.status() {
            Status::Crossing => Clearance::Go,
            Status::Granted if self.negotiator.is_committed() => Clearance::Go,
            Status::Granted => {
                self.guard
                    .clearance(intersection, self.station_id, &self.ldm, now, |station| {
                        self.negotiator.crosses_alongside(station, now)
                    })
            }
            Status::Idle | Status::Waiting => Clearance::Wait,
        }
    }

    /// One CP risk step as a DEN service call. A risk whose event is gone (negated by
    /// another station, or expired) gets a new event.
    fn raise_risk(&mut self, now: Timestamp, track_id: TrackId, step: RiskStep) {
        match step {
            RiskStep::Began(report) | RiskStep::Persists(report) => {
                let updated = self
                    .risk_events
                    .get(&track_id)
                    .is_some_and(|&action_id| self.den.update(now, action_id, report).is_ok());
                if !updated {
                    let action_id = self.den.trigger(now, report);
                    self.risk_events.insert(track_id, action_id);
                }
            }
            RiskStep::Ended => {
                if let Some(action_id) = self.risk_events.remove(&track_id) {
                    // Already over if negated or expired: nothing to cancel.
                    let _ = self.den.cancel(now, action_id);
                }
            }
        }
    }

    /// The lookout's hazard for a vehicle that moves (a fixed station has no path).
    fn look_out(&self, now: Timestamp) -> Option<Hazard> {
        let (position, Some(motion)) = self.pose? else {
            return None;
        };
        let own = Own {
            id: self.station_id,
            point: position.point(),
            heading: motion.heading.radians(),
            speed: motion.speed.metres_per_second(),
        };
        let granted = match self.negotiator.status() {
            Status::Granted | Status::Crossing => self
                .negotiator
                .current_request()
                .and_then(|(intersection, _)| self.guard.zone(intersection)),
            Status::Idle | Status::Waiting => None,
        };
        self.lookout.assess(own, &self.ldm, now, granted)
    }

    fn decide(&self) -> Advice {
        let lookout = self.hazard.map_or(Advice::Proceed, |hazard| hazard.advice);
        if self.cp.stop_requested() || lookout == Advice::Stop {
            return Advice::Stop;
        }
        let Some((position, _)) = self.pose else {
            return Advice::Proceed;
        };
        let here = position.point();
        let near = self
            .ldm
            .events()
            .any(|event| (event.point() - here).norm() <= self.config.slow_radius);
        if near || lookout == Advice::Slow {
            Advice::Slow
        } else {
            Advice::Proceed
        }
    }

    fn queue(&mut self, message: Message) {
        if !self.config.transmit {
            return;
        }
        self.outbox.push_back(Outgoing {
            topic: Topic::of(&message),
            message,
        });
    }
}

#[cfg(test)]
mod tests;
