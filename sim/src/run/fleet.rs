//! The stations of a run and the clock they keep, behind one trait so that the same run
//! drives them on the virtual clock ([`Lockstep`], deterministic) or as real Zenoh peers on
//! the wall clock (`live.rs`).

use std::collections::BTreeMap;
use std::time::Duration;

use coop::codes::StationType;
use coop::services::negotiation::Status;
use coop::services::{ServiceEvent, Services};
use coop::units::Timestamp;
use coop::{MessageKind, Selection};

use super::{Links, SimError};
use crate::run::Lockstep;
use coop::Traffic;
use coop::security::Security;

/// The stations of a run.
pub(super) trait Fleet {
    /// Adds a station, signing and verifying under `security` if given; returns its index.
    async fn add(
        &mut self,
        core: Services,
        station_type: StationType,
        security: Option<Security>,
    ) -> Result<usize, SimError>;

    /// Waits until every station hears every other, before the run starts.
    async fn ready(&mut self) -> Result<(), SimError>;

    /// The fleet's time now.
    fn now(&self) -> Timestamp;

    /// Gives station `station` an input now; what it sends is published.
    fn input<R>(&mut self, station: usize, handle: impl FnOnce(&mut Services, Timestamp) -> R)
    -> R;

    /// A look at station `station`.
    fn look<R>(&self, station: usize, look: impl FnOnce(&Services) -> R) -> R;

    /// Where station `station` is with its crossing.
    fn crossing_status(&self, station: usize) -> Status {
        self.look(station, Services::crossing_status)
    }

    /// Station `station` hears what `selections` cover from now on, where the fleet can
    /// narrow what a station hears; elsewhere it hears the whole site.
    fn listen_to(&mut self, station: usize, selections: &[Selection]) -> Result<(), SimError>;

    /// Cuts station `station` off from every other, or with `None` joins all again.
    ///
    /// # Errors
    /// [`SimError::LivePartition`] where the fleet's network cannot be cut.
    fn isolate(&mut self, station: Option<usize>) -> Result<(), SimError>;

    /// The events station `station` has had since the last call.
    fn take_events(&mut self, station: usize) -> Vec<ServiceEvent>;

    /// Lets the network run for `step`: every message and timer due in it.
    async fn advance(&mut self, step: Duration);

    /// Messages published, over all stations.
    fn published(&self) -> u64;

    /// Message copies handed to stations, over all stations.
    fn delivered(&self) -> u64;

    /// Messages and bytes published, per kind.
    fn traffic(&self) -> BTreeMap<MessageKind, Traffic>;

    /// What the messages travel on.
    fn links(&self) -> Links;

    /// Closes the stations.
    async fn close(self) -> Result<(), SimError>;
}

impl Fleet for Lockstep {
    async fn add(
        &mut self,
        core: Services,
        station_type: StationType,
        security: Option<Security>,
    ) -> Result<usize, SimError> {
        Ok(Lockstep::add_secure(self, core, station_type, security).await?)
    }

    async fn ready(&mut self) -> Result<(), SimError> {
        Ok(()) // the bus delivers to every endpoint from the start
    }

    fn now(&self) -> Timestamp {
        Lockstep::now(self)
    }

    fn input<R>(
        &mut self,
        station: usize,
        handle: impl FnOnce(&mut Services, Timestamp) -> R,
    ) -> R {
        Lockstep::input(self, station, handle)
    }

    fn look<R>(&self, station: usize, look: impl FnOnce(&Services) -> R) -> R {
        look(self.station(station))
    }

    fn listen_to(&mut self, station: usize, selections: &[Selection]) -> Result<(), SimError> {
        Ok(Lockstep::listen_to(self, station, selections)?)
    }

    fn isolate(&mut self, station: Option<usize>) -> Result<(), SimError> {
        Lockstep::isolate(self, station);
        Ok(())
    }

    fn take_events(&mut self, station: usize) -> Vec<ServiceEvent> {
        Lockstep::take_events(self, station)
            .into_iter()
            .map(|(_, event)| event)
            .collect()
    }

    async fn advance(&mut self, step: Duration) {
        let until = self.now().plus(step);
        self.run_until(until);
    }

    fn published(&self) -> u64 {
        self.bus().stats().published
    }

    fn delivered(&self) -> u64 {
        self.bus().stats().delivered
    }

    fn traffic(&self) -> BTreeMap<MessageKind, Traffic> {
        Lockstep::traffic(self)
    }

    fn links(&self) -> Links {
        Links::MemoryBus
    }

    async fn close(self) -> Result<(), SimError> {
        Ok(())
    }
}
