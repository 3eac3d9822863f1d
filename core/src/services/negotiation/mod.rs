//! Intersection negotiation over MCM / ACK_MCM (paper Fig. 1.1, §1.7; docs/protocol.md).
//!
//! A vehicle that wants to cross an intersection asks with an MCM REQUEST, repeated every
//! `retransmit_interval`, and waits before the stop line. It may enter only once it holds,
//! for its current request id, an accept from every station it must hear from:
//! - under the **priority rules** (the default) and **strong cooperation**, every station
//!   whose live claim on the intersection (an MCM REQUEST or CROSSING heard within the
//!   `lease`) conflicts with its maneuver;
//! - under the **supervisor** policy, the intersection's supervisor (a BEACON) alone.
//!
//! It also waits a `listen_window` after its first REQUEST, so that contenders are heard,
//! and it must hear the site: a station that hears no one (its links not up yet) knows no
//! claim, and would take that silence for consent (`hearing`, `roster`, `alone_after`).
//! A grant rests on the stations that gave it. Until the vehicle is committed (it can no
//! longer stop before the zone, [`Negotiator::commit`]), a **watchdog** takes the grant back
//! when one of them has not been heard for `watchdog_periods` retransmit intervals: the
//! vehicle stops at the line and waits again, and proceeds once that station's claim lapses
//! (or it is heard again). Silence means a frozen, crashed or cut-off station, and one that
//! is cut off will see this vehicle's claim lapse and may enter.
//! While inside it sends CROSSING; on leaving, CLEARED (repeated). A claim that is not
//! refreshed within the lease lapses, so a crashed holder stops blocking the others, but
//! only once this station has heard some station since the lease ran out: one cut off
//! from everyone cannot tell a silent holder from its own deafness, and keeps waiting.
//!
//! Answers between vehicles follow one deterministic order known to all: a waiting vehicle
//! accepts a conflicting request that ranks before its own and *promises* to wait until
//! that claim ends; it refuses one ranking after its own; a vehicle granted or inside
//! refuses every conflicting request. The rank is (task priority, urgency, station id)
//! under the priority rules and the station id alone under strong cooperation; being
//! granted or inside ranks before anything ("crossing first").

mod claims;
mod config;
mod conflicts;
mod decide;
mod hearing;
#[cfg(test)]
mod tests;

use std::collections::{BTreeMap, BTreeSet, VecDeque};

pub use conflicts::{ConflictTable, Movement};

use crate::codes::{ManeuverPhase, StationType};
use crate::ids::{IntersectionId, RequestId, StationId, TaskPriority, Urgency};
use crate::message::{AckMcm, ManeuverContainer, Mcm, Message};
use crate::position::Position;
use crate::units::{Eta, Timestamp};

use claims::{Claim, Ending, Lapse, Own, Rank, supersedes};
pub use config::{NegotiationConfig, NegotiationConfigError, Policy};

/// What the application asks for: to cross an intersection.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub struct CrossingRequest {
    /// Where and how.
    pub maneuver: ManeuverContainer,
    /// The priority of the task behind it.
    pub priority: TaskPriority,
    /// Its urgency.
    pub urgency: Urgency,
    /// The expected time to the stop line when asking.
    pub eta: Eta,
}

/// Where this station's own negotiation is.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Status {
    /// No request.
    Idle,
    /// Asking: stop before the stop line.
    Waiting,
    /// Every accept it needs is in: it may enter (until committed, the watchdog may take
    /// the grant back: [`NegotiationEvent::Revoked`]).
    Granted,
    /// Inside the intersection.
    Crossing,
}

/// What the application is told.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum NegotiationEvent {
    /// The request is out: wait before the stop line.
    Waiting {
        /// The intersection.
        intersection: IntersectionId,
        /// The request.
        request_id: RequestId,
    },
    /// The vehicle may enter.
    Granted {
        /// The intersection.
        intersection: IntersectionId,
        /// The request.
        request_id: RequestId,
    },
    /// The watchdog took the grant back. Stop before the stop line; the request goes on,
    /// and a new `Granted` follows.
    Revoked {
        /// The intersection.
        intersection: IntersectionId,
        /// The request.
        request_id: RequestId,
        /// Why.
        cause: Revocation,
    },
    /// The request was given up (by the application, or after `request_timeout`).
    Cancelled {
        /// The intersection.
        intersection: IntersectionId,
        /// The request.
        request_id: RequestId,
    },
    /// The vehicle left the intersection; the claim is released.
    Cleared {
        /// The intersection.
        intersection: IntersectionId,
        /// The request.
        request_id: RequestId,
    },
}

/// Why the watchdog took a grant back (only ever one not yet committed).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Revocation {
    /// A station the grant rests on (the supervisor, or a contender that accepted) was not
    /// heard for `watchdog_periods` intervals.
    Silent(StationId),
    /// This station itself ran nothing for that long (a frozen process, a starved runtime):
    /// what it knows of the others is stale. A waiting request listens again for a
    /// `listen_window` before it may be granted.
    Stalled,
    /// A conflicting station says it is inside (after a partition heals, say).
    Inside(StationId),
}

/// Why an application call is refused.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, thiserror::Error)]
pub enum NegotiationError {
    /// A request is already under way; cancel or clear it first.
    #[error("a request is already under way")]
    Busy,
    /// Entering needs a grant (the fail-safe rule).
    #[error("not granted: stay before the stop line")]
    NotGranted,
    /// Only a vehicle inside can leave.
    #[error("not inside the intersection")]
    NotCrossing,
    /// There is no request to cancel.
    #[error("no request under way")]
    Idle,
    /// The station sends nothing (`ServicesConfig::transmit` is off), so it cannot ask:
    /// the others would never hear its request.
    #[error("the station does not transmit: it cannot negotiate")]
    Mute,
}

/// The intersection negotiation of one station: a vehicle's own requests, its answers to
/// others, and — for a supervisor — the grants it gives.
#[derive(Debug, Clone, PartialEq, Eq, Hash)]
pub struct Negotiator {
    config: NegotiationConfig,
    station_id: StationId,
    station_type: StationType,
    position: Position,
    next_request: u16,
    own: Option<Own>,
    ending: Option<Ending>,
    claims: BTreeMap<(IntersectionId, StationId), Claim>,
    /// When each other station was last heard (any MCM or ACK_MCM), for the watchdog.
    heard: BTreeMap<StationId, Timestamp>,
    /// When silent claims lapse.
    lapse: Lapse,
    /// Whether this station hears the site, for grants that rest on silence.
    hearing: hearing::Hearing,
    /// As a supervisor: the requests granted, per intersection, until their claims end.
    grants: BTreeMap<(IntersectionId, StationId), RequestId>,
    outbox: VecDeque<Message>,
    events: VecDeque<NegotiationEvent>,
    /// The latest time any input came with.
    now: Timestamp,
}

impl Negotiator {
    /// The negotiator of a station at `position`, with a checked configuration.
    pub fn new(
        config: NegotiationConfig,
        station_id: StationId,
        station_type: StationType,
        position: Position,
    ) -> Result<Self, NegotiationConfigError> {
        config.validate()?;
        let lapse = Lapse {
            lease: config.lease,
            needs_evidence: config.lapse_needs_evidence,
            last_heard: None,
        };
        Ok(Self {
            config,
            station_id,
            station_type,
            position,
            next_request: 1,
            own: None,
            ending: None,
            claims: BTreeMap::new(),
            heard: BTreeMap::new(),
            lapse,
            hearing: hearing::Hearing::default(),
            grants: BTreeMap::new(),
            outbox: VecDeque::new(),
            events: VecDeque::new(),
            now: Timestamp(0),
        })
    }

    /// The station's position, for the MCMs and answers it sends.
    pub fn set_position(&mut self, position: Position) {
        self.position = position;
    }

    /// Asks to cross. The vehicle must wait before the stop line until granted.
    ///
    /// # Errors
    /// [`NegotiationError::Busy`] while another request is under way.
    pub fn request(
        &mut self,
        now: Timestamp,
        request: CrossingRequest,
    ) -> Result<RequestId, NegotiationError> {
        self.advance(now);
        if self.own.is_some() {
            return Err(NegotiationError::Busy);
        }
        let request_id = RequestId(self.next_request);
        self.next_request = self.next_request.wrapping_add(1);
        // CLEARED copies of an earlier request at another intersection still go out; at the
        // same one they would be newer than this REQUEST and hide it: stop them.
        if self.ending.is_some_and(|ending| {
            ending.request.maneuver.id_intersection == request.maneuver.id_intersection
        }) {
            self.ending = None;
        }
        self.own = Some(Own {
            request,
            request_id,
            status: Status::Waiting,
            started: now,
            listening_since: now,
            next_send: now,
            answers: BTreeMap::new(),
            promises: BTreeSet::new(),
            grantors: BTreeSet::new(),
            committed: false,
        });
        self.events.push_back(NegotiationEvent::Waiting {
            intersection: request.maneuver.id_intersection,
            request_id,
        });
        self.handle_timeout(now);
        Ok(request_id)
    }

    /// The granted vehicle can no longer stop before the zone (it is within its braking
    /// distance of the stop line): the watchdog no longer takes the grant back, since
    /// stopping is no longer the safe choice. Does nothing unless granted.
    pub fn commit(&mut self, now: Timestamp) {
        self.advance(now);
        if let Some(own) = &mut self.own
            && own.status == Status::Granted
        {
            own.committed = true;
        }
    }

    /// The vehicle entered the intersection.
    ///
    /// # Errors
    /// [`NegotiationError::NotGranted`] unless granted: the fail-safe rule.
    pub fn entered(&mut self, now: Timestamp) -> Result<(), NegotiationError> {
        // A station that did not run for a while may hold a stale grant: the watchdog
        // looks first (`Stalled`), so that it is not used.
        self.advance(now);
        let own = self.own.as_mut().ok_or(NegotiationError::NotGranted)?;
        if own.status != Status::Granted {
            return Err(NegotiationError::NotGranted);
        }
        own.status = Status::Crossing;
        own.next_send = now;
        self.handle_timeout(now);
        Ok(())
    }

    /// The vehicle left the intersection: its claim is released.
    ///
    /// # Errors
    /// [`NegotiationError::NotCrossing`] unless inside.
    pub fn exited(&mut self, now: Timestamp) -> Result<(), NegotiationError> {
        match &self.own {
            Some(own) if own.status == Status::Crossing => {}
            _ => return Err(NegotiationError::NotCrossing),
        }
        self.end(now, ManeuverPhase::Cleared);
        Ok(())
    }

    /// Gives the request up (the vehicle is not inside).
    ///
    /// # Errors
    /// [`NegotiationError::Idle`] without a request; [`NegotiationError::Busy`] inside
    /// (leave with [`exited`](Self::exited)).
    pub fn cancel(&mut self, now: Timestamp) -> Result<(), NegotiationError> {
        match &self.own {
            None => return Err(NegotiationError::Idle),
            Some(own) if own.status == Status::Crossing => return Err(NegotiationError::Busy),
            Some(_) => {}
        }
        self.end(now, ManeuverPhase::Cancelled);
        Ok(())
    }

    /// An MCM heard at `now`: another station's claim, and an answer if it asks.
    pub fn handle_mcm(&mut self, now: Timestamp, mcm: &Mcm) {
        self.advance(now);
        if mcm.station_id == self.station_id {
            return;
        }
        self.hear(now, mcm.station_id);
        let key = (mcm.maneuver.id_intersection, mcm.station_id);
        // One late or repeated says nothing new, but is still evidence that this station
        // hears: a silent claim may have lapsed on it.
        if self
            .claims
            .get(&key)
            .is_none_or(|known| supersedes(mcm, known))
        {
            self.note_claim(now, mcm);
        }
        self.evaluate(now);
    }

    /// The claim `mcm` makes, newer than any known of its station.
    fn note_claim(&mut self, now: Timestamp, mcm: &Mcm) {
        let intersection = mcm.maneuver.id_intersection;
        let key = (intersection, mcm.station_id);
        let since = match self.claims.get(&key) {
            Some(known) if known.request_id == mcm.request_id => known.since,
            _ => now,
        };
        self.claims.insert(
            key,
            Claim {
                maneuver: mcm.maneuver,
                request_id: mcm.request_id,
                since,
                phase: mcm.phase,
                rank: self.rank_of(mcm.task_priority, mcm.urgency, mcm.station_id),
                generation_time: mcm.generation_time,
                station_type: mcm.station_type,
                heard_at: now,
            },
        );
        if mcm.phase == ManeuverPhase::Crossing
            && self.own.as_ref().is_some_and(|own| {
                own.request.maneuver.id_intersection == intersection
                    && self
                        .config
                        .table(intersection)
                        .conflicts(&own.request.maneuver, &mcm.maneuver)
            })
        {
            self.revoke(Revocation::Inside(mcm.station_id));
        }
        if mcm.phase == ManeuverPhase::Request {
            self.answer(now, mcm.station_id, intersection);
        }
    }

    /// An ACK_MCM heard at `now`.
    pub fn handle_ack(&mut self, now: Timestamp, ack: &AckMcm) {
        self.advance(now);
        if ack.station_id != self.station_id {
            self.hear(now, ack.station_id);
        }
        // One for another station, or an answer to an earlier request, is still evidence
        // that this station hears.
        if let Some(own) = &mut self.own
            && ack.destinater.station_id == self.station_id
            && ack.request_id == own.request_id
            && ack.maneuver.id_intersection == own.request.maneuver.id_intersection
        {
            own.answers.insert(ack.station_id, ack.ack_mcm_response);
        }
        self.evaluate(now);
    }

    /// Time-driven work at `now`: retransmissions, the listen window, leases, timeouts.
    pub fn handle_timeout(&mut self, now: Timestamp) {
        self.advance(now);
        if let Some(own) = &self.own
            && own.status == Status::Waiting
            && self
                .config
                .request_timeout
                .is_some_and(|timeout| now.since(own.started) >= timeout)
        {
            self.end(now, ManeuverPhase::Cancelled);
        }
        self.watch(now);
        self.evaluate(now);
        self.send_due(now);
        let (lease, lapse) = (self.config.lease, self.lapse);
        // Forgotten a while after they end or lapse; one kept for want of evidence stays.
        self.claims.retain(|_, claim| {
            now.since(claim.heard_at) < lease.saturating_mul(3) || claim.is_live(now, &lapse)
        });
        self.heard
            .retain(|_, heard| now.since(*heard) < lease.saturating_mul(3));
    }

    /// The next message to send (MCM or ACK_MCM).
    pub fn poll_transmit(&mut self) -> Option<Message> {
        self.outbox.pop_front()
    }

    /// The next event for the application.
    pub fn poll_event(&mut self) -> Option<NegotiationEvent> {
        self.events.pop_front()
    }

    /// When [`handle_timeout`](Self::handle_timeout) next has work to do.
    pub fn next_wakeup(&self) -> Option<Timestamp> {
        let own = self.own.as_ref().map(|own| {
            let listen = own.listening_since.plus(self.config.listen_window);
            match own.status {
                Status::Waiting if listen > own.next_send => own.next_send.min(listen),
                _ => own.next_send,
            }
        });
        let ending = self.ending.map(|ending| ending.next_send);
        let watchdog = self.watchdog_deadline();
        // A claim on its intersection whose lease runs out may unblock this station's
        // waiting request.
        let lapse = self
            .own
            .as_ref()
            .filter(|own| own.status == Status::Waiting)
            .and_then(|own| {
                self.claims_at(own.request.maneuver.id_intersection)
                    .filter(|(_, claim)| claim.is_live(self.now, &self.lapse))
                    .map(|(_, claim)| claim.heard_at.plus(self.config.lease))
                    // One kept for want of evidence lapses on a message, not on a timer.
                    .filter(|&runs_out| runs_out > self.now)
                    .min()
            });
        // The moment it comes to hear the site may grant its waiting request.
        let hearing = self
            .own
            .as_ref()
            .filter(|own| own.status == Status::Waiting && self.own_grant_needs_hearing())
            .and_then(|_| self.hearing_wakeup(self.now));
        [own, ending, watchdog, lapse, hearing]
            .into_iter()
            .flatten()
            .min()
    }

    /// Where this station's own request is.
    pub fn status(&self) -> Status {
        self.own.as_ref().map_or(Status::Idle, |own| own.status)
    }

    /// As a supervisor: the requests it has granted whose claims have not ended, by
    /// intersection and vehicle.
    pub fn grants_given(
        &self,
    ) -> impl Iterator<Item = (IntersectionId, StationId, RequestId)> + '_ {
        self.grants
            .iter()
            .map(|(&(intersection, vehicle), &request_id)| (intersection, vehicle, request_id))
    }

    /// Whether the grant is committed: the vehicle can no longer stop before the zone.
    pub fn is_committed(&self) -> bool {
        self.own.as_ref().is_some_and(|own| own.committed)
    }

    /// Whether `station` holds a live claim at the own request's intersection whose
    /// maneuver does not conflict with the own: the two may be inside together.
    pub fn crosses_alongside(&self, station: StationId, now: Timestamp) -> bool {
        let Some(own) = self.own.as_ref() else {
            return false;
        };
        let maneuver = own.request.maneuver;
        let table = self.config.table(maneuver.id_intersection);
        self.claims
            .get(&(maneuver.id_intersection, station))
            .is_some_and(|claim| {
                claim.is_live(now, &self.lapse) && !table.conflicts(&maneuver, &claim.maneuver)
            })
    }

    /// The current request's intersection and id, if any.
    pub fn current_request(&self) -> Option<(IntersectionId, RequestId)> {
        self.own
            .as_ref()
            .map(|own| (own.request.maneuver.id_intersection, own.request_id))
    }
}
