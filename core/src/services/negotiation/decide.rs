//! How a negotiator decides: ranks, answers, supervision, the watchdog, and what it sends.

use core::cmp::Reverse;
use std::collections::BTreeSet;

use crate::codes::{AckReason, ManeuverPhase};
use crate::ids::{IntersectionId, RequestId, StationId, TaskPriority, Urgency};
use crate::message::{AckMcm, Destinater, ManeuverContainer, Mcm};
use crate::units::{GenerationTime, Timestamp};

use super::*;

impl Negotiator {
    pub(super) fn rank_of(
        &self,
        priority: TaskPriority,
        urgency: Urgency,
        station: StationId,
    ) -> Rank {
        match self.config.policy {
            // Task priorities do not count; urgency, how long a vehicle has had to wait,
            // does, so that a stream of better-ranked vehicles cannot starve it.
            Policy::StrongCooperation => (Reverse(0), Reverse(urgency.0), station),
            _ => (Reverse(priority.0), Reverse(urgency.0), station),
        }
    }

    pub(super) fn own_rank(&self, own: &Own) -> Rank {
        self.rank_of(own.request.priority, own.request.urgency, self.station_id)
    }

    /// Answers station `from`'s REQUEST at `intersection`, if this station has a say.
    pub(super) fn answer(&mut self, now: Timestamp, from: StationId, intersection: IntersectionId) {
        let Some(claim) = self.claims.get(&(intersection, from)).copied() else {
            return;
        };
        let decision = match self.config.supervisor(intersection) {
            Some(supervisor) if supervisor == self.station_id => {
                Some(self.supervise(now, from, intersection, &claim))
            }
            Some(_) => None, // vehicles answer only the supervisor's way: not at all
            None => self.as_peer(from, intersection, &claim),
        };
        if let Some((accept, reason)) = decision {
            self.send_ack(now, from, &claim, accept, reason);
        }
    }

    /// A vehicle's answer to a conflicting request, or none if it has no stake.
    pub(super) fn as_peer(
        &mut self,
        from: StationId,
        intersection: IntersectionId,
        claim: &Claim,
    ) -> Option<(bool, Option<AckReason>)> {
        let own = self.own.as_ref()?;
        if own.request.maneuver.id_intersection != intersection
            || !self
                .config
                .table(intersection)
                .conflicts(&own.request.maneuver, &claim.maneuver)
        {
            return None;
        }
        let rank = self.own_rank(own);
        let own = self.own.as_mut()?;
        Some(match own.status {
            Status::Crossing => (false, Some(AckReason::Crossing)),
            Status::Granted => (false, Some(AckReason::Holding)),
            Status::Idle | Status::Waiting => {
                if own.promises.contains(&(from, claim.request_id)) || claim.rank < rank {
                    own.promises.insert((from, claim.request_id));
                    (true, None)
                } else {
                    (false, Some(AckReason::HigherPriority))
                }
            }
        })
    }

    /// A supervisor's answer: accept a request it has known for the listen window (so that
    /// simultaneous arrivals are ordered by rank, not by who was heard first) while no
    /// conflicting grant is live and no waiting conflicting request ranks before it.
    pub(super) fn supervise(
        &mut self,
        now: Timestamp,
        from: StationId,
        intersection: IntersectionId,
        claim: &Claim,
    ) -> (bool, Option<AckReason>) {
        self.prune_grants(now);
        if self.grants.get(&(intersection, from)) == Some(&claim.request_id) {
            return (true, None);
        }
        let table = self.config.table(intersection);
        let lapse = self.lapse;
        let conflicting = |(i, station): &(IntersectionId, StationId), other: &Claim| {
            *i == intersection
                && *station != from
                && other.is_live(now, &lapse)
                && table.conflicts(&other.maneuver, &claim.maneuver)
        };
        // A conflicting vehicle inside holds the zone whoever granted it: a supervisor
        // that restarted does not know the grants it gave before.
        let held = self.grants.keys().any(|key| {
            self.claims
                .get(key)
                .is_some_and(|other| conflicting(key, other))
        }) || self.claims_at(intersection).any(|(station, other)| {
            conflicting(&(intersection, station), other) && other.phase == ManeuverPhase::Crossing
        });
        if held {
            return (false, Some(AckReason::Holding));
        }
        // A supervisor that just started, or was cut off, may not know a grant it gave
        // before: it grants only once it hears the site.
        if now.since(claim.since) < self.config.listen_window || !self.hears_the_site(now) {
            return (false, Some(AckReason::Unspecified));
        }
        let first = self
            .claims
            .iter()
            .filter(|(key, other)| conflicting(key, other) && other.phase == ManeuverPhase::Request)
            .all(|(_, other)| claim.rank < other.rank);
        if !first {
            return (false, Some(AckReason::HigherPriority));
        }
        self.grants.insert((intersection, from), claim.request_id);
        (true, None)
    }

    /// Forgets grants whose claims ended, lapsed or moved to another request.
    pub(super) fn prune_grants(&mut self, now: Timestamp) {
        let (claims, lapse) = (&self.claims, self.lapse);
        self.grants.retain(|key, request_id| {
            claims
                .get(key)
                .is_some_and(|claim| claim.request_id == *request_id && claim.is_live(now, &lapse))
        });
    }

    pub(super) fn hear(&mut self, now: Timestamp, station: StationId) {
        let heard = self.heard.entry(station).or_insert(now);
        *heard = (*heard).max(now);
        self.heard_anyone(now, station);
    }

    /// A message of another station other than an MCM or ACK_MCM (a CAM, say) heard at
    /// `now`: evidence that this station's reception works, which lets silent claims
    /// lapse. [`handle_mcm`](Self::handle_mcm) and [`handle_ack`](Self::handle_ack) note
    /// theirs themselves.
    pub fn heard_from(&mut self, now: Timestamp, station: StationId) {
        self.advance(now);
        if station != self.station_id {
            self.heard_anyone(now, station);
            self.evaluate(now);
        }
    }

    /// After hearing no one for longer than a listen window (its link was down, say), a
    /// waiting request listens a whole window again. The first message back may come
    /// from a bystander, before the refresh of a holder that is still there: the claim
    /// would lapse on it, and the request be granted, while the holder goes on.
    pub(super) fn heard_anyone(&mut self, now: Timestamp, station: StationId) {
        let silence = self.lapse.note(now);
        self.note_hearing(now, station, silence);
        let deaf = silence.is_none_or(|silence| silence > self.config.listen_window);
        if deaf
            && self.lapse.needs_evidence
            && let Some(own) = self.own.as_mut()
            && own.status == Status::Waiting
        {
            own.listening_since = own.listening_since.max(now);
        }
    }

    /// The grantors the watchdog still watches: those whose claim is live (a contender
    /// whose claim ended or lapsed no longer holds anything up), and the supervisor.
    pub(super) fn watched(&self, own: &Own) -> impl Iterator<Item = StationId> {
        let intersection = own.request.maneuver.id_intersection;
        let supervisor = self.config.supervisor(intersection);
        let now = self.now;
        own.grantors.iter().copied().filter(move |&station| {
            Some(station) == supervisor
                || self
                    .claims
                    .get(&(intersection, station))
                    .is_some_and(|claim| claim.is_live(now, &self.lapse))
        })
    }

    /// For an uncommitted grant, with the watchdog on: each watched grantor and when it
    /// counts as silent (`None`: never heard, so already).
    pub(super) fn silence_deadlines(
        &self,
    ) -> impl Iterator<Item = (StationId, Option<Timestamp>)> + '_ {
        let limit = self.config.silence_limit();
        let own = self
            .own
            .as_ref()
            .filter(|own| own.status == Status::Granted && !own.committed && limit.is_some());
        own.into_iter().flat_map(move |own| {
            self.watched(own).map(move |station| {
                let heard = self.heard.get(&station);
                (station, heard.zip(limit).map(|(at, limit)| at.plus(limit)))
            })
        })
    }

    /// When the watchdog must next look: the earliest time a watched grantor falls silent.
    pub(super) fn watchdog_deadline(&self) -> Option<Timestamp> {
        self.silence_deadlines()
            .map(|(_, silent_at)| silent_at.unwrap_or(self.now))
            .min()
    }

    /// Takes an uncommitted grant back when a grantor has been silent too long.
    pub(super) fn watch(&mut self, now: Timestamp) {
        let silent = self
            .silence_deadlines()
            .find(|(_, silent_at)| silent_at.is_none_or(|at| now >= at));
        if let Some((station, _)) = silent {
            self.revoke(Revocation::Silent(station));
        }
    }

    /// Takes the grant back, if there is one not committed: the vehicle waits again, and
    /// needs a fresh accept from the station named in `cause`.
    pub(super) fn revoke(&mut self, cause: Revocation) {
        let Some(own) = self.own.as_mut() else {
            return;
        };
        if own.status != Status::Granted || own.committed {
            return;
        }
        own.status = Status::Waiting;
        if let Revocation::Silent(station) | Revocation::Inside(station) = cause {
            own.answers.remove(&station);
        }
        own.grantors.clear();
        self.events.push_back(NegotiationEvent::Revoked {
            intersection: own.request.maneuver.id_intersection,
            request_id: own.request_id,
            cause,
        });
    }

    /// Moves the clock to an input's `now`. A station with a request under way is woken at
    /// least every retransmit interval; a longer gap than the watchdog's limit means it was
    /// not running, and what it heard before is stale.
    pub(super) fn advance(&mut self, now: Timestamp) {
        let stalled = self.config.silence_limit().is_some_and(|limit| {
            self.own.is_some() && now > self.now && now.since(self.now) >= limit
        });
        self.now = self.now.max(now);
        self.hearing.started.get_or_insert(now);
        if !stalled {
            return;
        }
        self.revoke(Revocation::Stalled);
        if let Some(own) = self.own.as_mut()
            && own.status == Status::Waiting
        {
            own.listening_since = now;
        }
    }

    /// The claims on `intersection`, by station.
    pub(super) fn claims_at(
        &self,
        intersection: IntersectionId,
    ) -> impl Iterator<Item = (StationId, &Claim)> {
        self.claims
            .range((intersection, StationId(0))..=(intersection, StationId(u32::MAX)))
            .map(|((_, station), claim)| (*station, claim))
    }

    /// The stations a grant of `maneuver` at `now` rests on: the supervisor, or every
    /// station with a live conflicting claim.
    pub(super) fn grantors(
        &self,
        maneuver: &ManeuverContainer,
        now: Timestamp,
    ) -> impl Iterator<Item = StationId> + '_ {
        let intersection = maneuver.id_intersection;
        let supervisor = self.config.supervisor(intersection);
        let table = self.config.table(intersection);
        let maneuver = *maneuver;
        let contenders = self
            .claims_at(intersection)
            .filter(move |(_, claim)| {
                supervisor.is_none()
                    && claim.is_live(now, &self.lapse)
                    && table.conflicts(&maneuver, &claim.maneuver)
            })
            .map(|(station, _)| station);
        supervisor.into_iter().chain(contenders)
    }

    /// Grants the own request when every condition holds (see the module docs).
    pub(super) fn evaluate(&mut self, now: Timestamp) {
        let Some(own) = &self.own else {
            return;
        };
        if own.status != Status::Waiting
            || now.since(own.listening_since) < self.config.listen_window
            || (self.own_grant_needs_hearing() && !self.hears_the_site(now))
        {
            return;
        }
        let intersection = own.request.maneuver.id_intersection;
        let live = |station: StationId| {
            self.claims
                .get(&(intersection, station))
                .filter(|claim| claim.is_live(now, &self.lapse))
        };
        // An accept counts while its station is heard: the watchdog would take a grant
        // resting on a silent one straight back (a router gone after it was given, say).
        let heard = |station: StationId| {
            self.config.silence_limit().is_none_or(|limit| {
                self.heard
                    .get(&station)
                    .is_some_and(|&at| now.since(at) < limit)
            })
        };
        // Who must have accepted: the grant rests on them. Looked at on every message
        // heard while waiting, so the set is collected only for a grant.
        let accepted_by_all = self
            .grantors(&own.request.maneuver, now)
            .all(|station| own.answers.get(&station) == Some(&true) && heard(station));
        // A promise holds while the request it was given to is still claimed.
        let promised = own.promises.iter().any(|(station, request_id)| {
            live(*station).is_some_and(|claim| claim.request_id == *request_id)
        });
        if accepted_by_all && !promised {
            let grantors: BTreeSet<StationId> = self.grantors(&own.request.maneuver, now).collect();
            let Some(own) = &mut self.own else {
                return;
            };
            own.status = Status::Granted;
            own.grantors = grantors;
            let request_id = own.request_id;
            self.events.push_back(NegotiationEvent::Granted {
                intersection,
                request_id,
            });
        }
    }

    /// Sends what is due: the own MCM, the CLEARED / CANCELLED repetitions.
    pub(super) fn send_due(&mut self, now: Timestamp) {
        let interval = self.config.retransmit_interval;
        if let Some(own) = &self.own
            && now >= own.next_send
        {
            let phase = if own.status == Status::Crossing {
                ManeuverPhase::Crossing
            } else {
                ManeuverPhase::Request
            };
            let mcm = self.mcm(now, &own.request, own.request_id, phase);
            self.outbox.push_back(mcm.into());
            if let Some(own) = &mut self.own {
                own.next_send = now.plus(interval);
            }
        }
        if let Some(ending) = self.ending
            && now >= ending.next_send
        {
            let mcm = self.mcm(now, &ending.request, ending.request_id, ending.mcm_phase);
            self.outbox.push_back(mcm.into());
            self.ending = (ending.left > 1).then_some(Ending {
                left: ending.left - 1,
                next_send: now.plus(interval),
                ..ending
            });
        }
    }

    /// Ends the own request with CLEARED or CANCELLED, sent now and repeated.
    pub(super) fn end(&mut self, now: Timestamp, mcm_phase: ManeuverPhase) {
        let Some(own) = self.own.take() else {
            return;
        };
        let intersection = own.request.maneuver.id_intersection;
        let request_id = own.request_id;
        self.ending = Some(Ending {
            mcm_phase,
            request: own.request,
            request_id,
            left: self.config.end_repetitions.max(1),
            next_send: now,
        });
        self.events
            .push_back(if mcm_phase == ManeuverPhase::Cleared {
                NegotiationEvent::Cleared {
                    intersection,
                    request_id,
                }
            } else {
                NegotiationEvent::Cancelled {
                    intersection,
                    request_id,
                }
            });
        self.send_due(now);
    }

    pub(super) fn mcm(
        &self,
        now: Timestamp,
        request: &CrossingRequest,
        request_id: RequestId,
        phase: ManeuverPhase,
    ) -> Mcm {
        Mcm {
            station_id: self.station_id,
            generation_time: GenerationTime::from_timestamp(now),
            station_type: self.station_type,
            current_position: self.position,
            maneuver: request.maneuver,
            request_id,
            phase,
            eta: request.eta,
            task_priority: request.priority,
            urgency: request.urgency,
        }
    }

    pub(super) fn send_ack(
        &mut self,
        now: Timestamp,
        to: StationId,
        claim: &Claim,
        accept: bool,
        reason: Option<AckReason>,
    ) {
        self.outbox.push_back(
            AckMcm {
                station_id: self.station_id,
                generation_time: GenerationTime::from_timestamp(now),
                station_type: self.station_type,
                current_position: self.position,
                destinater: Destinater {
                    station_type: claim.station_type,
                    station_id: to,
                },
                maneuver: claim.maneuver,
                ack_mcm_response: accept,
                request_id: claim.request_id,
                reason,
            }
            .into(),
        );
    }
}
