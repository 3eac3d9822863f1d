//! Services stations on a virtual clock: a memory bus and its network emulator carry their
//! messages, really encoded, and one loop advances time from one thing to do to the next.
//! The same seed gives the same run, so scenario tests and the simulator can replay it.

use std::collections::VecDeque;
use std::sync::{Arc, Mutex};
use std::time::Duration;

use coop::Selection;
use coop::codec::CodecId;
use coop::keys::Tiling;
use std::collections::BTreeMap;

use coop::Message;

use coop::MessageKind;
use coop::services::{ServiceEvent, Services};
use coop::transport::memory::{EndpointId, MemoryBus};
use coop::units::Timestamp;

use super::{RuntimeError, Traffic};
use coop::security::Security;
use coop::{Listener, Station};

/// What a station was handed and has not taken in yet: filled as the bus delivers (on
/// this thread, during `advance_to`), emptied at the step that follows. Plain and
/// unbounded: no channel between two calls on one thread.
type Inbox = Arc<Mutex<VecDeque<Message>>>;

/// One station of a [`Lockstep`] run.
#[derive(Debug)]
struct Member {
    core: Services,
    network: Station,
    /// Its endpoint on the bus, for partitions.
    endpoint: EndpointId,
    inbox: Inbox,
    /// The subscriptions that fill `inbox`, one per selection.
    listening: Vec<(Selection, Listener)>,
    events: Vec<(Timestamp, ServiceEvent)>,
    /// The core's next wake-up, as of its last step (asking every core at every event
    /// weighs on a run of thousands).
    wakeup: Option<Timestamp>,
    publish_failures: u64,
    traffic: BTreeMap<MessageKind, Traffic>,
}

impl Member {
    /// Publishes what the core has to send and keeps its events.
    fn flush(&mut self, now: Timestamp) {
        while let Some(outgoing) = self.core.poll_transmit() {
            match self.network.publish(&outgoing.message) {
                Ok(size) => Traffic::count(&mut self.traffic, &outgoing.message, size),
                Err(_) => self.publish_failures += 1,
            }
        }
        while let Some(event) = self.core.poll_event() {
            self.events.push((now, event));
        }
    }

    /// [`flush`](Self::flush), then notes the services' next wake-up: after every step of them.
    fn settle(&mut self, now: Timestamp) {
        self.flush(now);
        self.wakeup = self.core.next_wakeup();
    }

    /// Hands the core what arrived.
    fn receive(&mut self, now: Timestamp) {
        let mut any = false;
        loop {
            // Not locked while the core works.
            let next = lock(&self.inbox).pop_front();
            let Some(message) = next else {
                break;
            };
            // A refused DENM is counted by the core.
            let _ = self.core.handle_message(now, &message);
            self.flush(now);
            any = true;
        }
        if any {
            self.settle(now);
        }
    }
}

/// Services stations on a memory bus with a virtual clock, advanced step by step.
#[derive(Debug)]
pub struct Lockstep {
    bus: MemoryBus,
    site: String,
    codec: CodecId,
    tiling: Option<Tiling>,
    members: Vec<Member>,
}

impl Lockstep {
    /// An empty run on `bus` (which must be on a virtual clock: [`MemoryBus::new`]), for
    /// stations of `site` speaking `codec`.
    pub fn new(bus: MemoryBus, site: &str, codec: CodecId) -> Self {
        Self {
            bus,
            site: site.to_owned(),
            codec,
            tiling: None,
            members: Vec::new(),
        }
    }

    /// Stations added from now on publish CAM and CPM under `tiling`'s tiles
    /// ([`StationBuilder::tiling`](crate::station::StationBuilder::tiling)).
    pub fn tiled(mut self, tiling: Option<Tiling>) -> Self {
        self.tiling = tiling;
        self
    }

    /// Adds a station on a new endpoint of the bus; returns its index.
    ///
    /// # Errors
    /// [`RuntimeError`] when its network side cannot be built or subscribe.
    pub async fn add(
        &mut self,
        core: Services,
        station_type: coop::codes::StationType,
    ) -> Result<usize, RuntimeError> {
        self.add_secure(core, station_type, None).await
    }

    /// [`add`](Self::add), the station signing what it sends and hearing only signed
    /// messages of the roster's stations, under `security`.
    ///
    /// # Errors
    /// As [`add`](Self::add), and when the station refuses the security set-up.
    pub async fn add_secure(
        &mut self,
        core: Services,
        station_type: coop::codes::StationType,
        security: Option<Security>,
    ) -> Result<usize, RuntimeError> {
        let wakeup = core.next_wakeup();
        let transport = self.bus.endpoint();
        let endpoint = transport.id();
        let network = Station::builder(&self.site, core.id())
            .station_type(station_type)
            .codec(self.codec)
            .tiling(self.tiling)
            .security(security)
            .transport(std::sync::Arc::new(transport))
            .build()
            .await
            .map_err(RuntimeError::Station)?;
        let inbox = Inbox::default();
        let listening = vec![(Selection::ALL, listen(&network, &inbox, Selection::ALL)?)];
        self.members.push(Member {
            core,
            network,
            endpoint,
            inbox,
            listening,
            wakeup,
            events: Vec::new(),
            publish_failures: 0,
            traffic: BTreeMap::new(),
        });
        Ok(self.members.len() - 1)
    }

    /// Cuts station `index` off from every other (a partition of the bus), or, with
    /// `None`, joins everyone again.
    ///
    /// # Panics
    /// If there is no station `index`.
    pub fn isolate(&self, index: Option<usize>) {
        match index {
            Some(index) => self.bus.partition(&[&[self.members[index].endpoint]]),
            None => self.bus.heal(),
        }
    }

    /// Station `index` hears, from now on, what `selections` cover (in place of what it
    /// heard: at first, the whole site). What it was handed before stays, to be taken in
    /// at the next step. A selection it already heard keeps its subscription, so a
    /// station that moves on pays only for what changed.
    ///
    /// # Errors
    /// [`RuntimeError`] when a selection is empty or the bus refuses the subscription;
    /// the station keeps what it heard.
    ///
    /// # Panics
    /// If there is no station `index`.
    pub fn listen_to(
        &mut self,
        index: usize,
        selections: &[Selection],
    ) -> Result<(), RuntimeError> {
        let member = &mut self.members[index];
        let mut wanted: Vec<Selection> = Vec::with_capacity(selections.len());
        for &selection in selections {
            if !wanted.contains(&selection) {
                wanted.push(selection); // named twice: heard once
            }
        }
        // The new subscriptions first: if one fails, nothing has changed.
        let mut new = Vec::new();
        for &selection in &wanted {
            if !member.listening.iter().any(|(s, _)| *s == selection) {
                new.push((
                    selection,
                    listen(&member.network, &member.inbox, selection)?,
                ));
            }
        }
        // Dropping a listener no longer wanted unsubscribes it.
        member.listening.retain(|(s, _)| wanted.contains(s));
        member.listening.append(&mut new);
        Ok(())
    }

    /// The virtual time now.
    pub fn now(&self) -> Timestamp {
        Timestamp::from_duration(self.bus.now())
    }

    /// The bus, to change links or partition it.
    pub fn bus(&self) -> &MemoryBus {
        &self.bus
    }

    /// Gives station `index` an input at the current time, then publishes what it sends.
    ///
    /// # Panics
    /// If there is no station `index`.
    pub fn input<R>(
        &mut self,
        index: usize,
        handle: impl FnOnce(&mut Services, Timestamp) -> R,
    ) -> R {
        let now = self.now();
        let member = &mut self.members[index];
        let result = handle(&mut member.core, now);
        member.settle(now);
        result
    }

    /// A look at station `index`.
    ///
    /// # Panics
    /// If there is no station `index`.
    pub fn station(&self, index: usize) -> &Services {
        &self.members[index].core
    }

    /// The events station `index` has had so far, with their times, and forgets them.
    ///
    /// # Panics
    /// If there is no station `index`.
    pub fn take_events(&mut self, index: usize) -> Vec<(Timestamp, ServiceEvent)> {
        std::mem::take(&mut self.members[index].events)
    }

    /// What the stations published so far, per kind of message.
    pub fn traffic(&self) -> BTreeMap<MessageKind, Traffic> {
        Traffic::sum(self.members.iter().map(|m| &m.traffic))
    }

    /// Messages the bus would not take, over all stations.
    pub fn publish_failures(&self) -> u64 {
        self.members.iter().map(|m| m.publish_failures).sum()
    }

    /// Runs every station until `until`: each message is handed over when it arrives,
    /// each timer fired when it is due, in time order.
    pub fn run_until(&mut self, until: Timestamp) {
        let mut last = None;
        loop {
            let wakeups = self.members.iter().filter_map(|m| m.wakeup);
            // Stations count whole milliseconds; the emulator's delays need not be.
            let arrival = self
                .bus
                .next_arrival()
                .map(|at| Timestamp::from_duration(at + Duration::from_nanos(999_999)));
            let Some(mut next) = wakeups.chain(arrival).min() else {
                break;
            };
            next = next.max(self.now());
            // A timer that stays due after firing must not stop time.
            if last == Some(next) && arrival != Some(next) {
                next = next.plus(Duration::from_millis(1));
            }
            if next > until {
                break;
            }
            self.step(next);
            last = Some(next);
        }
        self.step(until);
    }

    fn step(&mut self, now: Timestamp) {
        self.bus.advance_to(Duration::from_millis(now.millis()));
        for member in &mut self.members {
            member.receive(now);
        }
        for member in &mut self.members {
            if member.wakeup.is_some_and(|wake| wake <= now) {
                member.core.handle_timeout(now);
                member.settle(now);
            }
        }
    }
}

/// Subscribes `network` to `selection`, each message handed going to `inbox`.
fn listen(
    network: &Station,
    inbox: &Inbox,
    selection: Selection,
) -> Result<Listener, RuntimeError> {
    let inbox = Arc::clone(inbox);
    Ok(network.on_many(&[selection], move |received| {
        lock(&inbox).push_back(received.message);
    })?)
}

/// A poisoned inbox only means a panic elsewhere on this thread: keep what came.
fn lock(inbox: &Inbox) -> std::sync::MutexGuard<'_, VecDeque<Message>> {
    inbox
        .lock()
        .unwrap_or_else(|poisoned| poisoned.into_inner())
}
