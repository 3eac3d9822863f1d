//! Whether a station hears the site: the evidence a grant needs. A station decides on the
//! claims it knows, and one that hears no one (its links not up yet, its router down)
//! knows none: without this rule it would take that silence for consent and go
//! (docs/protocol.md, "Hearing the site").

use core::time::Duration;
use std::collections::BTreeMap;

use super::{Negotiator, Policy};

use crate::ids::StationId;
use crate::units::Timestamp;

/// What a station has heard of the site.
#[derive(Debug, Clone, PartialEq, Eq, Hash, Default)]
pub(super) struct Hearing {
    /// Its first input: when it started.
    pub(super) started: Option<Timestamp>,
    /// Since when it has heard other stations with no silence longer than
    /// `deaf_after`; `None` before it heard anyone (and so while `Lapse::last_heard` is).
    pub(super) since: Option<Timestamp>,
    /// When each station of the roster was last heard (kept only with a roster).
    pub(super) present: BTreeMap<StationId, Timestamp>,
}

impl Negotiator {
    /// Another station heard at `now`, by any message.
    pub(super) fn note_hearing(
        &mut self,
        now: Timestamp,
        station: StationId,
        silence: Option<Duration>,
    ) {
        if silence.is_none_or(|silence| silence > self.config.deaf_after()) {
            self.hearing.since = Some(now);
        }
        if self
            .config
            .roster
            .as_ref()
            .is_some_and(|roster| roster.contains(&station))
        {
            let at = self.hearing.present.entry(station).or_insert(now);
            *at = (*at).max(now);
        }
    }

    /// Whether this station may take the silence of stations it does not know of for
    /// their absence at `now`:
    /// - it has heard the site (someone, with no silence of `deaf_after`) for `hearing`,
    ///   so that links that come up one by one have all come up;
    /// - or every station of its roster is heard (a roster of itself alone: at once);
    /// - or it has heard no one at all for `alone_after` since it started: it is alone.
    pub(super) fn hears_the_site(&self, now: Timestamp) -> bool {
        let Some(hearing) = self.config.hearing else {
            return true;
        };
        let deaf_after = self.config.deaf_after();
        let recent = |at: Timestamp| now.since(at) <= deaf_after;
        if let Some(roster) = &self.config.roster
            && roster
                .iter()
                .filter(|&&station| station != self.station_id)
                .all(|station| {
                    self.hearing
                        .present
                        .get(station)
                        .is_some_and(|&at| recent(at))
                })
        {
            return true;
        }
        // Heard before: the stretch of hearing must still be going on.
        let hearing_now = self.lapse.last_heard.is_none_or(recent);
        hearing_now && self.heard_by(hearing).is_some_and(|at| now >= at)
    }

    /// When time alone makes the site heard: `hearing` into the current stretch of
    /// hearing, or `alone_after` after the start if no one was ever heard.
    fn heard_by(&self, hearing: Duration) -> Option<Timestamp> {
        match self.hearing.since {
            Some(since) => Some(since.plus(hearing)),
            None => self
                .config
                .alone_after
                .zip(self.hearing.started)
                .map(|(after, started)| started.plus(after)),
        }
    }

    /// Whether a grant of this station's own request needs it to hear the site: under the
    /// supervisor policy a vehicle is granted by the supervisor alone, which hears for it.
    pub(super) fn own_grant_needs_hearing(&self) -> bool {
        !matches!(self.config.policy, Policy::Supervisor(_))
    }

    /// When, hearing on as it does, this station would next come to hear the site: its
    /// hearing or its time alone complete.
    pub(super) fn hearing_wakeup(&self, now: Timestamp) -> Option<Timestamp> {
        let hearing = self.config.hearing?;
        if self.hears_the_site(now) {
            return None;
        }
        self.heard_by(hearing).filter(|&at| at > now)
    }
}
