//! What a site's negotiation is configured with: its policy, its conflict table, its timers.

use core::time::Duration;
use std::collections::{BTreeMap, BTreeSet};

use super::conflicts::ConflictTable;

use crate::ids::{IntersectionId, StationId};

/// How contenders at an intersection are ordered and who must accept.
#[derive(Debug, Clone, PartialEq, Eq, Hash, Default)]
pub enum Policy {
    /// Every station orders requests by task priority, then urgency, then station id; the
    /// same order everywhere, so every station decides the same way. The default.
    #[default]
    PriorityRules,
    /// Every vehicle agrees to every request unless it is itself granted or inside; among
    /// vehicles waiting at once, the lower station id goes first. Priorities are not used.
    StrongCooperation,
    /// A supervisor station (a BEACON) per intersection grants one conflicting vehicle at a
    /// time, by the priority rules' order; vehicles only need its accept.
    Supervisor(BTreeMap<IntersectionId, StationId>),
}

/// The parameters of the negotiation (docs/protocol.md).
#[derive(Debug, Clone, PartialEq, Eq, Hash)]
pub struct NegotiationConfig {
    /// Who decides.
    pub policy: Policy,
    /// Which maneuvers conflict, per intersection; others use `default_conflicts`.
    pub conflicts: BTreeMap<IntersectionId, ConflictTable>,
    /// The conflicts of an intersection not in `conflicts`.
    pub default_conflicts: ConflictTable,
    /// Time between two MCMs of a request or a crossing (and so between two answers).
    pub retransmit_interval: Duration,
    /// How long a new request listens for contenders before it may be granted.
    pub listen_window: Duration,
    /// How long a claim lives without being refreshed.
    pub lease: Duration,
    /// How many times CLEARED / CANCELLED are sent.
    pub end_repetitions: u32,
    /// How long a request may wait before it is given up; `None`: as long as it takes.
    pub request_timeout: Option<Duration>,
    /// The watchdog: a grant not yet committed is taken back when a station it rests on
    /// (the supervisor, or a contender that accepted) is silent for this many retransmit
    /// intervals; `None`: never (a silent station then counts until its claim lapses).
    pub watchdog_periods: Option<u32>,
    /// A claim no longer refreshed lapses only once some station has been heard after its
    /// lease ran out, so a station cut off from everyone keeps waiting; `false`: it
    /// lapses at the end of its lease, whatever else is heard.
    pub lapse_needs_evidence: bool,
    /// How long a station must have heard the site (other stations, with no silence of
    /// two leases) before a request of its own may be granted, or a supervisor grant one;
    /// `None`: at once, and a station that hears no one takes silence for consent
    /// (docs/protocol.md, "Hearing the site").
    pub hearing: Option<Duration>,
    /// The stations of the site, where it knows them: once every one of them is heard,
    /// the site is heard without waiting for `hearing`. A roster of this station alone
    /// says it has the site to itself: its requests need no one.
    pub roster: Option<BTreeSet<StationId>>,
    /// A station that has heard no one at all this long after it started takes itself to
    /// be alone on the site; `None`: it waits until it hears someone.
    pub alone_after: Option<Duration>,
}

impl NegotiationConfig {
    /// `policy` with everything conflicting, 100 ms retransmission, a 300 ms listen
    /// window, a 1 s lease, a watchdog of 3 intervals, grants only after hearing the site
    /// for a lease, and alone after hearing no one for 10 s.
    pub const fn new(policy: Policy) -> Self {
        Self {
            policy,
            conflicts: BTreeMap::new(),
            default_conflicts: ConflictTable::All,
            retransmit_interval: Duration::from_millis(100),
            listen_window: Duration::from_millis(300),
            lease: Duration::from_millis(1000),
            end_repetitions: 3,
            request_timeout: None,
            watchdog_periods: Some(3),
            lapse_needs_evidence: true,
            hearing: Some(Duration::from_millis(1000)),
            roster: None,
            alone_after: Some(Duration::from_secs(10)),
        }
    }

    /// How long a station may hear no one and still hear the site: two leases, since every
    /// station sends something at least once a lease (a CAM every second when it stands
    /// still), and one copy may be lost.
    pub fn deaf_after(&self) -> Duration {
        self.lease.saturating_mul(2)
    }

    /// How long a station a grant rests on may be silent, if the watchdog is on.
    pub fn silence_limit(&self) -> Option<Duration> {
        self.watchdog_periods
            .map(|periods| self.retransmit_interval.saturating_mul(periods))
    }

    /// The conflicts of `intersection`: its own table, or `default_conflicts`.
    pub fn table(&self, intersection: IntersectionId) -> &ConflictTable {
        self.conflicts
            .get(&intersection)
            .unwrap_or(&self.default_conflicts)
    }

    pub(super) fn supervisor(&self, intersection: IntersectionId) -> Option<StationId> {
        match &self.policy {
            Policy::Supervisor(supervisors) => supervisors.get(&intersection).copied(),
            _ => None,
        }
    }

    /// Checks the configuration.
    pub fn validate(&self) -> Result<(), NegotiationConfigError> {
        if self.retransmit_interval.is_zero() {
            return Err(NegotiationConfigError::RetransmitInterval);
        }
        if self.lease <= self.retransmit_interval * 2 {
            return Err(NegotiationConfigError::Lease);
        }
        if let (Some(periods), Some(limit)) = (self.watchdog_periods, self.silence_limit())
            && (periods < 2 || limit >= self.lease)
        {
            return Err(NegotiationConfigError::Watchdog);
        }
        Ok(())
    }
}

impl Default for NegotiationConfig {
    fn default() -> Self {
        Self::new(Policy::PriorityRules)
    }
}

/// Why a [`NegotiationConfig`] is refused.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum NegotiationConfigError {
    /// A zero retransmission interval.
    #[error("negotiation: the retransmit interval must be more than zero")]
    RetransmitInterval,
    /// A lease must outlast a lost refresh or two.
    #[error("negotiation: the lease must be longer than two retransmit intervals")]
    Lease,
    /// One lost message must not trip the watchdog, and it must act before the lease.
    #[error(
        "negotiation: the watchdog needs at least 2 retransmit intervals, and fewer than the lease"
    )]
    Watchdog,
}
