//! The decentralized environmental notification (DEN) service: the life of DENM events.
//!
//! After ETSI EN 302 637-3, reduced to what a site needs:
//! - **Originating.** [`DenService::trigger`] starts an event under a fresh [`ActionId`];
//!   [`update`](DenService::update) sends new information about it; [`cancel`](DenService::cancel)
//!   ends it. Another station that sees an event is over [`negate`](DenService::negate)s it.
//!   Every state is *repeated* every `repetition_interval` while the event is valid, so a
//!   station that joins late or lost a message learns it; a TERMINATE is repeated
//!   `termination_repetitions` times.
//! - **Receiving.** Each event is a last-writer-wins register keyed by its action id and
//!   ordered by the DENM's `detection_time` (an UPDATE or TERMINATE is detected later than
//!   what it follows), a TERMINATE winning a tie. So repetitions are recognised, a stale
//!   repetition of a TRIGGER arriving after the TERMINATE does not revive the event (the
//!   terminated event stays as a tombstone), and messages may arrive in any order: the
//!   table ends in the same state. An event nobody updates expires at
//!   `detection_time + validity_duration`.
//!
//! Input that cannot be right is refused with a [`DenmRefused`] and counted: an UPDATE from a
//! station that is not the originator, a DENM from too far in the future, one already
//! expired, a new event when the table is full.

use core::time::Duration;
use std::collections::{BTreeMap, VecDeque};

use crate::codes::{CauseCode, StationType, SubCauseCode};
use crate::ids::{ActionId, SequenceNumber, StationId};
use crate::message::{Denm, DenmMessageType, ManagementContainer, SituationContainer, Termination};
use crate::position::Position;
use crate::units::{Distance, InformationQuality, Timestamp, ValidityDuration};

/// How the DEN service repeats and remembers events.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct DenConfig {
    /// Time between two repetitions of an event's current state.
    pub repetition_interval: Duration,
    /// How long after a TRIGGER or UPDATE it is repeated; `None`: until the event expires.
    pub repetition_duration: Option<Duration>,
    /// How many times a TERMINATE is repeated after it is first sent.
    pub termination_repetitions: u32,
    /// How long an ended event is remembered, to refuse late copies of what it was.
    pub tombstone_lifetime: Duration,
    /// How far ahead of the receiver's clock a detection time may be (clock skew).
    pub max_clock_skew: Duration,
    /// The most events (active and ended) the table holds, against a peer that floods it.
    pub max_events: usize,
}

impl DenConfig {
    /// Repeat twice a second, each TERMINATE three times; remember ended events a minute.
    pub const DEFAULT: Self = Self {
        repetition_interval: Duration::from_millis(500),
        repetition_duration: None,
        termination_repetitions: 3,
        tombstone_lifetime: Duration::from_secs(60),
        max_clock_skew: Duration::from_secs(2),
        max_events: 1024,
    };

    /// Checks the configuration.
    pub fn validate(&self) -> Result<(), DenConfigError> {
        if self.repetition_interval.is_zero() {
            return Err(DenConfigError::RepetitionInterval);
        }
        if self.max_events == 0 {
            return Err(DenConfigError::MaxEvents);
        }
        Ok(())
    }
}

impl Default for DenConfig {
    fn default() -> Self {
        Self::DEFAULT
    }
}

/// Why a [`DenConfig`] is refused.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum DenConfigError {
    /// A zero repetition interval would repeat without end.
    #[error("DENM repetition interval: must be more than zero")]
    RepetitionInterval,
    /// The table must hold at least one event.
    #[error("DENM table: max_events must be at least 1")]
    MaxEvents,
}

/// What a station reports about an event it detected.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct EventReport {
    /// The cause.
    pub cause: CauseCode,
    /// The sub-cause.
    pub sub_cause: SubCauseCode,
    /// Where the event is.
    pub position: Position,
    /// Distance from the reporting station to the event.
    pub distance: Distance,
    /// How far the information can be trusted.
    pub quality: InformationQuality,
    /// How long after this report the event stays valid unless updated.
    pub validity: ValidityDuration,
}

/// Why a call about an event cannot be done.
#[derive(Debug, Clone, Copy, PartialEq, Eq, thiserror::Error)]
pub enum DenError {
    /// The event is not one of this station's active events.
    #[error("event {0:?} is not an active event of this station")]
    NotOwnActive(ActionId),
    /// The event is not an active event heard from another station.
    #[error("event {0:?} is not an active event of another station")]
    NotReceivedActive(ActionId),
}

/// Why a received DENM was not taken into the table.
#[derive(Debug, Clone, Copy, PartialEq, Eq, thiserror::Error)]
pub enum DenmRefused {
    /// A TRIGGER, UPDATE or cancellation from a station that did not originate the event,
    /// or a negation by the originator itself.
    #[error(
        "DENM from station {sender} about event of station {originator}: only the originator triggers, updates or cancels, only another station negates"
    )]
    NotOriginator {
        /// Who sent it.
        sender: StationId,
        /// Whose event it names.
        originator: StationId,
    },
    /// Detected further in the future than the allowed clock skew.
    #[error("DENM detection time {} ms is ahead of the clock ({} ms)", detection.0, now.0)]
    FromTheFuture {
        /// Its detection time.
        detection: Timestamp,
        /// The receiver's time.
        now: Timestamp,
    },
    /// Its validity had already ended when it arrived.
    #[error("DENM expired at {} ms, before it arrived ({} ms)", expired.0, now.0)]
    Expired {
        /// When it expired.
        expired: Timestamp,
        /// The receiver's time.
        now: Timestamp,
    },
    /// Older than what the table already knows of the event.
    #[error("DENM for {action_id:?} is older than the event's known state")]
    Stale {
        /// The event.
        action_id: ActionId,
    },
    /// A new event that the full table cannot take.
    #[error("DENM table full ({max} events)")]
    TableFull {
        /// The table's size.
        max: usize,
    },
}

/// How an event changed, as the application is told.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum EventChange {
    /// A new active event (also an UPDATE of an event whose TRIGGER was not heard).
    Triggered,
    /// New information about an active event.
    Updated,
    /// The event is over, cancelled by its originator or negated by another station.
    Terminated(Termination),
    /// The event's validity ran out without an UPDATE.
    Expired,
}

/// A change of an event in the table.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct DenEvent {
    /// The event.
    pub action_id: ActionId,
    /// What changed.
    pub change: EventChange,
    /// The DENM that made the change (for `Expired`, the last one known).
    pub denm: Denm,
}

/// Counts of the DENMs the service saw.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct DenStats {
    /// DENMs that changed the table.
    pub accepted: u64,
    /// Repetitions of a state already known.
    pub repetitions: u64,
    /// Refused: stale, from the future, expired, not from the originator, table full.
    pub refused: u64,
    /// DENMs this station queued to send, repetitions included.
    pub sent: u64,
}

/// An event in a table, as last known.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct ActiveEvent {
    /// The last DENM that changed it (a TRIGGER or an UPDATE).
    pub denm: Denm,
    /// When this station first learnt of the event.
    pub first_heard: Timestamp,
    /// When its validity ends unless updated.
    pub expires_at: Timestamp,
}

impl ActiveEvent {
    /// The event's id.
    pub fn action_id(&self) -> ActionId {
        self.denm.management_container.action_id
    }

    /// Where the event is.
    pub fn position(&self) -> Position {
        self.denm.management_container.event_position
    }
}

/// An entry of the table of events heard from others.
#[derive(Debug, Clone)]
enum Entry {
    Active(ActiveEvent),
    /// Ended: kept until `forget_at` to refuse late copies of earlier states.
    Ended {
        denm: Denm,
        forget_at: Timestamp,
    },
}

impl Entry {
    fn latest(&self) -> &Denm {
        match self {
            Self::Active(event) => &event.denm,
            Self::Ended { denm, .. } => denm,
        }
    }
}

/// One of this station's own events (or a negation it sends), and its repetition.
#[derive(Debug, Clone)]
struct Originated {
    denm: Denm,
    /// The next repetition; `None` once repetition is over.
    next_send: Option<Timestamp>,
    /// When repetition of an active state stops.
    repeat_until: Timestamp,
    /// When an own active event expires; `None` for a TERMINATE.
    expires_at: Option<Timestamp>,
    /// For a TERMINATE: how many repetitions are left.
    terminations_left: u32,
}

/// The DEN service of one station.
#[derive(Debug, Clone)]
pub struct DenService {
    config: DenConfig,
    station_id: StationId,
    station_type: StationType,
    next_sequence: u16,
    /// This station's events and negations, until their repetition ends.
    originated: BTreeMap<ActionId, Originated>,
    /// Events heard from others.
    table: BTreeMap<ActionId, Entry>,
    outbox: VecDeque<Denm>,
    events: VecDeque<DenEvent>,
    stats: DenStats,
}

impl DenService {
    /// The service of a station, with a checked configuration.
    pub fn new(
        config: DenConfig,
        station_id: StationId,
        station_type: StationType,
    ) -> Result<Self, DenConfigError> {
        config.validate()?;
        Ok(Self {
            config,
            station_id,
            station_type,
            next_sequence: 0,
            originated: BTreeMap::new(),
            table: BTreeMap::new(),
            outbox: VecDeque::new(),
            events: VecDeque::new(),
            stats: DenStats::default(),
        })
    }

    /// Starts a new event detected at `now`: its TRIGGER is sent now and repeated.
    pub fn trigger(&mut self, now: Timestamp, report: EventReport) -> ActionId {
        let action_id = self.fresh_action_id();
        let denm = self.own_denm(now, DenmMessageType::Trigger, action_id, &report);
        self.originate(now, denm);
        action_id
    }

    /// New information about an own active event, detected at `now`; it restarts the
    /// event's validity and repetition.
    pub fn update(
        &mut self,
        now: Timestamp,
        action_id: ActionId,
        report: EventReport,
    ) -> Result<(), DenError> {
        self.own_active(action_id)?;
        let denm = self.own_denm(now, DenmMessageType::Update, action_id, &report);
        self.originate(now, denm);
        Ok(())
    }

    /// Ends an own active event: its TERMINATE (cancellation) is sent now and repeated.
    pub fn cancel(&mut self, now: Timestamp, action_id: ActionId) -> Result<(), DenError> {
        let last = self.own_active(action_id)?.clone();
        let denm = self.terminate(now, &last, Termination::Cancellation);
        self.originate(now, denm);
        Ok(())
    }

    /// Reports that another station's active event is no longer there: its TERMINATE
    /// (negation) is sent now and repeated, and the event leaves this station's table.
    pub fn negate(&mut self, now: Timestamp, action_id: ActionId) -> Result<(), DenError> {
        let Some(Entry::Active(event)) = self.table.get(&action_id) else {
            return Err(DenError::NotReceivedActive(action_id));
        };
        let denm = self.terminate(now, &event.denm.clone(), Termination::Negation);
        self.end(now, action_id, &denm, Termination::Negation);
        self.originate(now, denm);
        Ok(())
    }

    /// A DENM received at `now`. `Ok(true)` when it changed the table, `Ok(false)` for a
    /// repetition of a known state or an echo of this station's own DENM.
    pub fn handle_denm(&mut self, now: Timestamp, denm: &Denm) -> Result<bool, DenmRefused> {
        let result = self.receive(now, denm);
        match result {
            Ok(true) => self.stats.accepted += 1,
            Ok(false) => self.stats.repetitions += 1,
            Err(_) => self.stats.refused += 1,
        }
        result
    }

    /// Time-driven work at `now`: repetitions that are due, expiry of events, forgetting
    /// ended events.
    pub fn handle_timeout(&mut self, now: Timestamp) {
        self.repeat_due(now);
        self.expire(now);
    }

    /// The next DENM to send.
    pub fn poll_denm(&mut self) -> Option<Denm> {
        self.outbox.pop_front()
    }

    /// The next change of the table for the application.
    pub fn poll_event(&mut self) -> Option<DenEvent> {
        self.events.pop_front()
    }

    /// When [`handle_timeout`](Self::handle_timeout) next has work to do.
    pub fn next_wakeup(&self) -> Option<Timestamp> {
        let own = self
            .originated
            .values()
            .flat_map(|own| [own.next_send, own.expires_at])
            .flatten();
        let table = self.table.values().map(|entry| match entry {
            Entry::Active(event) => event.expires_at,
            Entry::Ended { forget_at, .. } => *forget_at,
        });
        own.chain(table).min()
    }

    /// The active events heard from other stations.
    pub fn active_events(&self) -> impl Iterator<Item = &ActiveEvent> {
        self.table.values().filter_map(|entry| match entry {
            Entry::Active(event) => Some(event),
            Entry::Ended { .. } => None,
        })
    }

    /// The active event `action_id` heard from another station.
    pub fn active_event(&self, action_id: ActionId) -> Option<&ActiveEvent> {
        match self.table.get(&action_id)? {
            Entry::Active(event) => Some(event),
            Entry::Ended { .. } => None,
        }
    }

    /// This station's own active events: their last TRIGGER or UPDATE.
    pub fn own_events(&self) -> impl Iterator<Item = &Denm> {
        self.originated
            .values()
            .map(|own| &own.denm)
            .filter(|denm| self.is_own(denm) && !is_terminate(denm))
    }

    /// Counts so far.
    pub fn stats(&self) -> DenStats {
        self.stats
    }

    fn receive(&mut self, now: Timestamp, denm: &Denm) -> Result<bool, DenmRefused> {
        let management = &denm.management_container;
        let action_id = management.action_id;
        let originator = action_id.originating_station_id;
        let negation = denm.message_type == DenmMessageType::Terminate(Termination::Negation);
        if negation == (denm.station_id == originator) {
            return Err(DenmRefused::NotOriginator {
                sender: denm.station_id,
                originator,
            });
        }
        if management.detection_time > now.plus(self.config.max_clock_skew) {
            return Err(DenmRefused::FromTheFuture {
                detection: management.detection_time,
                now,
            });
        }
        if denm.station_id == self.station_id {
            return Ok(false); // an echo of this station's own DENM
        }
        if originator == self.station_id {
            return Ok(self.negated_own(denm));
        }
        if let Some(entry) = self.table.get(&action_id) {
            let known = entry.latest();
            if known == denm {
                return Ok(false);
            }
            if !supersedes(denm, known) {
                return Err(DenmRefused::Stale { action_id });
            }
        } else if self.table.len() >= self.config.max_events && !self.forget_oldest_ended() {
            return Err(DenmRefused::TableFull {
                max: self.config.max_events,
            });
        }
        match denm.message_type {
            DenmMessageType::Terminate(termination) => {
                self.end(now, action_id, denm, termination);
            }
            DenmMessageType::Trigger | DenmMessageType::Update => {
                let expires_at = expiry(denm);
                if expires_at <= now {
                    return Err(DenmRefused::Expired {
                        expired: expires_at,
                        now,
                    });
                }
                let (change, first_heard) = match self.table.get(&action_id) {
                    Some(Entry::Active(event)) => (EventChange::Updated, event.first_heard),
                    _ => (EventChange::Triggered, now),
                };
                self.table.insert(
                    action_id,
                    Entry::Active(ActiveEvent {
                        denm: denm.clone(),
                        first_heard,
                        expires_at,
                    }),
                );
                self.events.push_back(DenEvent {
                    action_id,
                    change,
                    denm: denm.clone(),
                });
            }
        }
        Ok(true)
    }

    /// Another station negates one of this station's events: it ends here too (if the
    /// hazard is still there, the detector triggers a new event).
    fn negated_own(&mut self, denm: &Denm) -> bool {
        let action_id = denm.management_container.action_id;
        let Some(own) = self.originated.get(&action_id) else {
            return false;
        };
        if is_terminate(&own.denm) || !supersedes(denm, &own.denm) {
            return false;
        }
        self.originated.remove(&action_id);
        self.events.push_back(DenEvent {
            action_id,
            change: EventChange::Terminated(Termination::Negation),
            denm: denm.clone(),
        });
        true
    }

    /// Marks a received event ended by `denm`, and reports it if it was active (a
    /// TERMINATE of an event never heard active is remembered, not reported).
    fn end(&mut self, now: Timestamp, action_id: ActionId, denm: &Denm, termination: Termination) {
        let (was_active, last_expiry) = match self.table.get(&action_id) {
            Some(Entry::Active(event)) => (true, event.expires_at),
            _ => (false, now),
        };
        // Late copies of the event's earlier states may still be valid until last_expiry.
        let forget_at = now.plus(self.config.tombstone_lifetime).max(last_expiry);
        self.table.insert(
            action_id,
            Entry::Ended {
                denm: denm.clone(),
                forget_at,
            },
        );
        if was_active {
            self.events.push_back(DenEvent {
                action_id,
                change: EventChange::Terminated(termination),
                denm: denm.clone(),
            });
        }
    }

    /// Makes room by forgetting the ended event due to be forgotten first; false if none.
    fn forget_oldest_ended(&mut self) -> bool {
        let oldest = self
            .table
            .iter()
            .filter_map(|(action_id, entry)| match entry {
                Entry::Ended { forget_at, .. } => Some((*forget_at, *action_id)),
                Entry::Active(_) => None,
            })
            .min();
        oldest.is_some_and(|(_, action_id)| self.table.remove(&action_id).is_some())
    }

    fn own_active(&self, action_id: ActionId) -> Result<&Denm, DenError> {
        match self.originated.get(&action_id) {
            Some(own) if self.is_own(&own.denm) && !is_terminate(&own.denm) => Ok(&own.denm),
            _ => Err(DenError::NotOwnActive(action_id)),
        }
    }

    fn is_own(&self, denm: &Denm) -> bool {
        denm.management_container.action_id.originating_station_id == self.station_id
    }

    /// Sends `denm` now and schedules its repetitions.
    fn originate(&mut self, now: Timestamp, denm: Denm) {
        let terminate = is_terminate(&denm);
        let expires_at = (!terminate).then(|| expiry(&denm));
        let repeat_until = match (expires_at, self.config.repetition_duration) {
            (Some(expires), Some(duration)) => now.plus(duration).min(expires),
            (Some(expires), None) => expires,
            (None, _) => Timestamp(u64::MAX),
        };
        let terminations_left = if terminate {
            self.config.termination_repetitions
        } else {
            0
        };
        let next = now.plus(self.config.repetition_interval);
        let next_send = (if terminate {
            terminations_left > 0
        } else {
            next < repeat_until
        })
        .then_some(next);
        let action_id = denm.management_container.action_id;
        self.send(denm.clone());
        self.originated.insert(
            action_id,
            Originated {
                denm,
                next_send,
                repeat_until,
                expires_at,
                terminations_left,
            },
        );
    }

    fn repeat_due(&mut self, now: Timestamp) {
        let interval = self.config.repetition_interval;
        let mut due = Vec::new();
        let mut expired = Vec::new();
        self.originated.retain(|action_id, own| {
            if own.expires_at.is_some_and(|expires| now >= expires) {
                expired.push(DenEvent {
                    action_id: *action_id,
                    change: EventChange::Expired,
                    denm: own.denm.clone(),
                });
                return false;
            }
            if own.next_send.is_some_and(|next| now >= next) {
                due.push(own.denm.clone());
                let next = now.plus(interval);
                own.next_send = if own.expires_at.is_none() {
                    own.terminations_left -= 1;
                    (own.terminations_left > 0).then_some(next)
                } else {
                    (next < own.repeat_until).then_some(next)
                };
            }
            // A TERMINATE is done with once repeated; an active event stays until it expires.
            own.expires_at.is_some() || own.next_send.is_some()
        });
        for denm in due {
            self.send(denm);
        }
        // Negations this station sent are not its events: their expiry is not news.
        let station_id = self.station_id;
        self.events.extend(
            expired
                .into_iter()
                .filter(|event| event.action_id.originating_station_id == station_id),
        );
    }

    fn expire(&mut self, now: Timestamp) {
        let mut expired = Vec::new();
        self.table.retain(|action_id, entry| match entry {
            Entry::Active(event) if now >= event.expires_at => {
                expired.push(DenEvent {
                    action_id: *action_id,
                    change: EventChange::Expired,
                    denm: event.denm.clone(),
                });
                false
            }
            Entry::Ended { forget_at, .. } => now < *forget_at,
            Entry::Active(_) => true,
        });
        self.events.extend(expired);
    }

    fn send(&mut self, denm: Denm) {
        self.stats.sent += 1;
        self.outbox.push_back(denm);
    }

    /// The next action id not in use by an own event (sequence numbers wrap around).
    fn fresh_action_id(&mut self) -> ActionId {
        loop {
            let action_id = ActionId {
                originating_station_id: self.station_id,
                sequence_number: SequenceNumber(self.next_sequence),
            };
            self.next_sequence = self.next_sequence.wrapping_add(1);
            if !self.originated.contains_key(&action_id) {
                return action_id;
            }
        }
    }

    fn own_denm(
        &self,
        now: Timestamp,
        message_type: DenmMessageType,
        action_id: ActionId,
        report: &EventReport,
    ) -> Denm {
        Denm {
            station_id: self.station_id,
            message_type,
            management_container: ManagementContainer {
                station_type: self.station_type,
                detection_time: now,
                distance: report.distance,
                validity_duration: report.validity,
                action_id,
                event_position: report.position,
            },
            situation_container: SituationContainer {
                cause_code: report.cause,
                sub_cause_code: report.sub_cause,
                information_quality: report.quality,
            },
        }
    }

    /// The TERMINATE of the event whose last state is `last`, sent by this station.
    fn terminate(&self, now: Timestamp, last: &Denm, termination: Termination) -> Denm {
        let mut denm = last.clone();
        denm.station_id = self.station_id;
        denm.message_type = DenmMessageType::Terminate(termination);
        denm.management_container.station_type = self.station_type;
        // Later than the state it ends even if the clocks disagree a little.
        denm.management_container.detection_time =
            now.max(Timestamp(last.management_container.detection_time.0 + 1));
        denm
    }
}

/// When an event's state `denm` stops being valid.
fn expiry(denm: &Denm) -> Timestamp {
    let management = &denm.management_container;
    let validity = Duration::from_secs(u64::from(management.validity_duration.raw()));
    management.detection_time.plus(validity)
}

fn is_terminate(denm: &Denm) -> bool {
    matches!(denm.message_type, DenmMessageType::Terminate(_))
}

/// Whether `new` is a later state of the event than `known`: detected later, or a
/// TERMINATE of a state detected at the same time.
fn supersedes(new: &Denm, known: &Denm) -> bool {
    let new_time = new.management_container.detection_time;
    let known_time = known.management_container.detection_time;
    new_time > known_time || (new_time == known_time && is_terminate(new) && !is_terminate(known))
}

#[cfg(test)]
mod tests;
