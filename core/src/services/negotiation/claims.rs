//! What a negotiator remembers: others' claims and their lapses, its own request, its ending.

use core::cmp::Reverse;
use core::time::Duration;
use std::collections::{BTreeMap, BTreeSet};

use super::{CrossingRequest, Status};

use crate::codes::{ManeuverPhase, StationType};
use crate::ids::{RequestId, StationId};
use crate::message::{ManeuverContainer, Mcm};
use crate::units::{GenerationTime, Timestamp};

/// Another station's claim on an intersection, from its last MCM there.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub(super) struct Claim {
    pub(super) maneuver: ManeuverContainer,
    pub(super) request_id: RequestId,
    /// When this request was first heard.
    pub(super) since: Timestamp,
    pub(super) phase: ManeuverPhase,
    pub(super) rank: Rank,
    pub(super) generation_time: GenerationTime,
    pub(super) station_type: StationType,
    pub(super) heard_at: Timestamp,
}

impl Claim {
    /// Whether the claim still holds at `now` under `lapse`: it is a REQUEST or CROSSING
    /// that has not lapsed.
    pub(super) fn is_live(&self, now: Timestamp, lapse: &Lapse) -> bool {
        matches!(self.phase, ManeuverPhase::Request | ManeuverPhase::Crossing)
            && !lapse.has_lapsed(self.heard_at, now)
    }
}

/// When a claim that is no longer refreshed lapses: a lease after it was last heard, and
/// only once this station has heard someone since the lease ran out. A holder refreshes
/// its claim every retransmit interval, so silence means it is gone only if this station
/// can hear; one cut off from everyone (its link down, its router gone) keeps every claim
/// it knew, and waits.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub(super) struct Lapse {
    pub(super) lease: Duration,
    /// Off: a claim lapses a lease after it was heard, whatever else is heard.
    pub(super) needs_evidence: bool,
    /// When this station last heard any other station, by any message.
    pub(super) last_heard: Option<Timestamp>,
}

impl Lapse {
    pub(super) fn has_lapsed(&self, heard_at: Timestamp, now: Timestamp) -> bool {
        let runs_out = heard_at.plus(self.lease);
        now >= runs_out
            && (!self.needs_evidence || self.last_heard.is_some_and(|at| at >= runs_out))
    }

    /// Some station heard at `now`; returns how long nothing had been heard before, if
    /// anything ever was.
    pub(super) fn note(&mut self, now: Timestamp) -> Option<Duration> {
        let before = self.last_heard;
        self.last_heard = Some(before.map_or(now, |at| at.max(now)));
        before.map(|at| now.since(at))
    }
}

/// Whether `mcm` says something newer than the claim `known` of the same station: generated
/// later, or in the same millisecond but a later step of the same request.
pub(super) fn supersedes(mcm: &Mcm, known: &Claim) -> bool {
    let step = |phase: ManeuverPhase| match phase {
        ManeuverPhase::Request => 0,
        ManeuverPhase::Crossing => 1,
        _ => 2,
    };
    mcm.generation_time.is_after(known.generation_time)
        || (mcm.generation_time == known.generation_time
            && mcm.request_id == known.request_id
            && step(mcm.phase) > step(known.phase))
}

/// A place in the shared order: smaller goes first.
pub(super) type Rank = (Reverse<u8>, Reverse<u8>, StationId);

/// This station's request.
#[derive(Debug, Clone, PartialEq, Eq, Hash)]
pub(super) struct Own {
    pub(super) request: CrossingRequest,
    pub(super) request_id: RequestId,
    pub(super) status: Status,
    pub(super) started: Timestamp,
    /// Since when it has listened for contenders: the start, or when this station ran
    /// again after a stall.
    pub(super) listening_since: Timestamp,
    pub(super) next_send: Timestamp,
    /// The latest answer of each station to this request.
    pub(super) answers: BTreeMap<StationId, bool>,
    /// Requests this station accepted while waiting: it waits until they end.
    pub(super) promises: BTreeSet<(StationId, RequestId)>,
    /// The stations the grant rests on, from when it was given: the watchdog's charge.
    pub(super) grantors: BTreeSet<StationId>,
    /// The vehicle can no longer stop before the zone: the grant stays.
    pub(super) committed: bool,
}

/// CLEARED or CANCELLED, still being repeated.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub(super) struct Ending {
    pub(super) mcm_phase: ManeuverPhase,
    pub(super) request: CrossingRequest,
    pub(super) request_id: RequestId,
    pub(super) left: u32,
    pub(super) next_send: Timestamp,
}
