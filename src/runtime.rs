//! The tokio driver of a station's services: the robot's side is all an SDK user writes.
//!
//! A [`Runtime`] joins a station's [`Services`] (sans IO) to a network [`Station`]. A task
//! feeds the services everything the site publishes and wakes them when their next timer
//! is due, passing the transport's clock each time; the application gives them poses,
//! scans and events of its own through the runtime's methods. After every step their
//! messages are published and their events queued for [`Runtime::next_event`].
//!
//! The runtime sleeps on tokio's clock, so its transport must keep wall-clock time: Zenoh,
//! or a [`MemoryBus::realtime`](crate::transport::memory::MemoryBus::realtime) bus. (A bus on
//! a virtual clock is driven step by step instead, as the simulator does.)
//!
//! ```no_run
//! # async fn run() -> Result<(), Box<dyn std::error::Error>> {
//! use coop::prelude::*;
//!
//! let id = StationId(7);
//! let network = Station::builder("bahnes", id).build().await?; // a Zenoh peer
//! let services = Services::new(ServicesConfig::VEHICLE, id, StationType::Iav)?;
//! let mut robot = Runtime::start(network, services)?;
//! // The robot's own loop calls robot.pose(..) and robot.scan(..) as odometry and lidar report.
//! while let Some(event) = robot.next_event().await {
//!     if event == ServiceEvent::Advice(Advice::Stop) {
//!         // brake
//!     }
//! }
//! # Ok(())
//! # }
//! ```

use std::collections::BTreeMap;
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::{Arc, Mutex, MutexGuard};
use std::time::Duration;

use coop_core::ids::RequestId;
use coop_core::ids::{ActionId, StationId};
use coop_core::keys::Selection;
use coop_core::message::{Message, MessageKind, Motion};
use coop_core::nalgebra::Point2;
use coop_core::position::Position;
use coop_core::services::cp::Detection;
use coop_core::services::den::{DenError, EventReport};
use coop_core::services::negotiation::{CrossingRequest, NegotiationError};
use coop_core::services::{Advice, Clearance, Hazard, ScanError, ServiceEvent, Services};
use coop_core::units::Timestamp;
use tokio::sync::{Notify, mpsc, oneshot};

use crate::{Station, StationError};

/// What a station (or a run's stations) sent of one kind of message.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct Traffic {
    /// Messages published.
    pub messages: u64,
    /// Their encoded size, in bytes.
    pub bytes: u64,
}

impl Traffic {
    /// Counts `message`, published in `size` bytes, in `tally`.
    pub fn count(tally: &mut BTreeMap<MessageKind, Traffic>, message: &Message, size: usize) {
        let traffic = tally.entry(message.kind()).or_default();
        traffic.messages += 1;
        traffic.bytes += u64::try_from(size).unwrap_or(u64::MAX);
    }

    /// The tallies of many stations added up.
    pub fn sum<'a>(
        tallies: impl IntoIterator<Item = &'a BTreeMap<MessageKind, Traffic>>,
    ) -> BTreeMap<MessageKind, Traffic> {
        let mut total: BTreeMap<MessageKind, Traffic> = BTreeMap::new();
        for (kind, traffic) in tallies.into_iter().flatten() {
            let sum = total.entry(*kind).or_default();
            sum.messages += traffic.messages;
            sum.bytes += traffic.bytes;
        }
        total
    }
}

/// How many events wait for [`Runtime::next_event`]; more are dropped and counted (the
/// current advice is always [`Runtime::advice`]).
pub const EVENT_QUEUE: usize = 1024;

/// Why a runtime cannot start.
#[derive(Debug, thiserror::Error)]
pub enum RuntimeError {
    /// The core and the network station are not the same station.
    #[error("the services are of station {core}, the network station is {network}")]
    IdMismatch {
        /// The core's id.
        core: StationId,
        /// The network station's id.
        network: StationId,
    },
    /// The network station cannot subscribe.
    #[error(transparent)]
    Station(#[from] StationError),
}

/// Counts of the runtime's own failures.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct RuntimeStats {
    /// Steps the core took (inputs, messages, timers).
    pub steps: u64,
    /// Messages the transport would not take.
    pub publish_failures: u64,
    /// Events dropped because the application did not read them.
    pub events_dropped: u64,
}

/// A station's services driven on a network station by a tokio task.
#[derive(Debug)]
pub struct Runtime {
    shared: Arc<Shared>,
    events: mpsc::Receiver<ServiceEvent>,
    stop: Option<oneshot::Sender<()>>,
    task: Option<tokio::task::JoinHandle<()>>,
}

#[derive(Debug)]
struct Shared {
    core: Mutex<Services>,
    /// What the services published, per kind; taken under their lock.
    traffic: Mutex<BTreeMap<MessageKind, Traffic>>,
    network: Station,
    /// Told when an input may have moved the services' next wake-up.
    rescheduled: Notify,
    events: mpsc::Sender<ServiceEvent>,
    steps: AtomicU64,
    publish_failures: AtomicU64,
    events_dropped: AtomicU64,
}

impl Runtime {
    /// Starts driving `core` on `network`; call it inside a tokio runtime.
    ///
    /// # Errors
    /// [`RuntimeError`] when the two are different stations or the subscription fails.
    pub fn start(network: Station, core: Services) -> Result<Self, RuntimeError> {
        if core.id() != network.id() {
            return Err(RuntimeError::IdMismatch {
                core: core.id(),
                network: network.id(),
            });
        }
        let inbound = network.subscribe_all(Selection::ALL)?;
        let (events, receiver) = mpsc::channel(EVENT_QUEUE);
        let shared = Arc::new(Shared {
            core: Mutex::new(core),
            traffic: Mutex::new(BTreeMap::new()),
            network,
            rescheduled: Notify::new(),
            events,
            steps: AtomicU64::new(0),
            publish_failures: AtomicU64::new(0),
            events_dropped: AtomicU64::new(0),
        });
        let (stop, stopped) = oneshot::channel();
        let task = tokio::spawn(drive(Arc::clone(&shared), inbound, stopped));
        Ok(Self {
            shared,
            events: receiver,
            stop: Some(stop),
            task: Some(task),
        })
    }

    /// The vehicle's pose now.
    pub fn pose(&self, position: Position, motion: Option<Motion>) {
        self.shared
            .input(|core, now| core.handle_pose(now, position, motion));
    }

    /// The way the vehicle will drive from where it is, for the lookout from the next
    /// pose on ([`Services::handle_route`]); empty: straight ahead.
    pub fn route(&self, route: &[Point2<f64>]) {
        self.shared.input(|core, _| core.handle_route(route));
    }

    /// A complete sensor scan now.
    ///
    /// # Errors
    /// [`ScanError`] as [`Services::handle_scan`] gives it.
    pub fn scan(&self, detections: &[Detection]) -> Result<(), ScanError> {
        self.shared
            .input(|core, now| core.handle_scan(now, detections))
    }

    /// Raises an event the application detected.
    pub fn trigger_event(&self, report: EventReport) -> ActionId {
        self.shared
            .input(|core, now| core.trigger_event(now, report))
    }

    /// New information about an event the application raised.
    ///
    /// # Errors
    /// [`DenError`] when it is not an active event of this station.
    pub fn update_event(&self, action_id: ActionId, report: EventReport) -> Result<(), DenError> {
        self.shared
            .input(|core, now| core.update_event(now, action_id, report))
    }

    /// Ends an event the application raised.
    ///
    /// # Errors
    /// [`DenError`] when it is not an active event of this station.
    pub fn cancel_event(&self, action_id: ActionId) -> Result<(), DenError> {
        self.shared
            .input(|core, now| core.cancel_event(now, action_id))
    }

    /// Reports another station's event as gone.
    ///
    /// # Errors
    /// [`DenError`] when it is not an active event heard from another station.
    pub fn negate_event(&self, action_id: ActionId) -> Result<(), DenError> {
        self.shared
            .input(|core, now| core.negate_event(now, action_id))
    }

    /// Asks to cross an intersection: wait before its stop line until
    /// [`clearance`](Self::clearance) says `Go`.
    ///
    /// # Errors
    /// [`NegotiationError::Busy`] while another request is under way;
    /// [`NegotiationError::Mute`] for a station that does not transmit.
    pub fn request_crossing(
        &self,
        request: CrossingRequest,
    ) -> Result<RequestId, NegotiationError> {
        self.shared
            .input(|core, now| core.request_crossing(now, request))
    }

    /// The granted vehicle can no longer stop before the zone: the watchdog keeps its
    /// grant from now on (docs/protocol.md, "Watchdog").
    pub fn commit_crossing(&self) {
        self.shared.input(|core, now| core.commit_crossing(now));
    }

    /// The vehicle entered the intersection it was granted.
    ///
    /// # Errors
    /// [`NegotiationError::NotGranted`] without a grant.
    pub fn entered_intersection(&self) -> Result<(), NegotiationError> {
        self.shared
            .input(|core, now| core.entered_intersection(now))
    }

    /// The vehicle left the intersection.
    ///
    /// # Errors
    /// [`NegotiationError::NotCrossing`] unless inside.
    pub fn exited_intersection(&self) -> Result<(), NegotiationError> {
        self.shared.input(|core, now| core.exited_intersection(now))
    }

    /// Gives up the current crossing request.
    ///
    /// # Errors
    /// [`NegotiationError`] without a request, or inside.
    pub fn cancel_crossing(&self) -> Result<(), NegotiationError> {
        self.shared.input(|core, now| core.cancel_crossing(now))
    }

    /// What the vehicle is advised to do now.
    pub fn advice(&self) -> Advice {
        self.shared.lock().advice()
    }

    /// What others told the vehicle is on its way, if anything ([`Services::hazard`]).
    pub fn hazard(&self) -> Option<Hazard> {
        self.shared.lock().hazard()
    }

    /// Whether the vehicle may enter the intersection ahead now: granted, and its own
    /// sensors see the zone clear (the last defence, [`Services::clearance`]).
    pub fn clearance(&self) -> Clearance {
        self.shared.lock().clearance()
    }

    /// Any other input to the services (see their `handle_*` methods), at the
    /// transport's time now, under its lock: be quick. What it sends is published and its
    /// events queued, as after the methods above.
    pub fn input<R>(&self, handle: impl FnOnce(&mut Services, Timestamp) -> R) -> R {
        self.shared.input(handle)
    }

    /// What the station published so far, per kind of message.
    pub fn traffic(&self) -> BTreeMap<MessageKind, Traffic> {
        lock(&self.shared.traffic).clone()
    }

    /// A look at the services (their map, their event table) under their lock: be quick.
    pub fn inspect<R>(&self, look: impl FnOnce(&Services) -> R) -> R {
        look(&self.shared.lock())
    }

    /// The next event; `None` once the runtime has stopped.
    pub async fn next_event(&mut self) -> Option<ServiceEvent> {
        self.events.recv().await
    }

    /// The next event if one is waiting.
    pub fn try_event(&mut self) -> Option<ServiceEvent> {
        self.events.try_recv().ok()
    }

    /// The network station.
    pub fn network(&self) -> &Station {
        &self.shared.network
    }

    /// The transport's time now.
    pub fn now(&self) -> Timestamp {
        self.shared.now()
    }

    /// Counts of the runtime's failures.
    pub fn stats(&self) -> RuntimeStats {
        let get = |c: &AtomicU64| c.load(Ordering::Relaxed);
        RuntimeStats {
            steps: get(&self.shared.steps),
            publish_failures: get(&self.shared.publish_failures),
            events_dropped: get(&self.shared.events_dropped),
        }
    }

    /// Stops the task and closes the network station.
    ///
    /// # Errors
    /// [`StationError`] when the transport does not close cleanly.
    pub async fn close(mut self) -> Result<(), StationError> {
        self.halt().await;
        self.shared.network.clone().close().await
    }

    async fn halt(&mut self) {
        if let Some(stop) = self.stop.take() {
            let _ = stop.send(());
        }
        if let Some(task) = self.task.take() {
            let _ = task.await;
        }
    }
}

impl Drop for Runtime {
    fn drop(&mut self) {
        if let Some(task) = &self.task {
            task.abort();
        }
    }
}

/// A lock of the runtime's: a panic under it (in an application's closure) left nothing
/// half-changed that the next step could not handle, so go on.
fn lock<T>(mutex: &Mutex<T>) -> MutexGuard<'_, T> {
    mutex
        .lock()
        .unwrap_or_else(|poisoned| poisoned.into_inner())
}

impl Shared {
    fn lock(&self) -> MutexGuard<'_, Services> {
        lock(&self.core)
    }

    fn now(&self) -> Timestamp {
        Timestamp::from_duration(self.network.transport().now())
    }

    /// An input from the application: a step, then the driver reconsiders its timer.
    fn input<R>(&self, handle: impl FnOnce(&mut Services, Timestamp) -> R) -> R {
        let result = self.step(handle);
        self.rescheduled.notify_one();
        result
    }

    /// Runs `handle` on the core at the current time, then publishes what it has to send
    /// and queues its events, under the lock so that messages leave in the services' order.
    fn step<R>(&self, handle: impl FnOnce(&mut Services, Timestamp) -> R) -> R {
        let mut core = self.lock();
        let result = handle(&mut core, self.now());
        self.steps.fetch_add(1, Ordering::Relaxed);
        while let Some(outgoing) = core.poll_transmit() {
            match self.network.publish(&outgoing.message) {
                Ok(size) => Traffic::count(&mut lock(&self.traffic), &outgoing.message, size),
                Err(error) => {
                    let failures = self.publish_failures.fetch_add(1, Ordering::Relaxed) + 1;
                    if failures.is_power_of_two() {
                        tracing::warn!(%error, failures, topic = ?outgoing.topic, "publish failed");
                    }
                }
            }
        }
        while let Some(event) = core.poll_event() {
            if self.events.try_send(event).is_err() {
                self.events_dropped.fetch_add(1, Ordering::Relaxed);
            }
        }
        result
    }

    /// How long until `wake`, from now.
    fn until(&self, wake: Option<Timestamp>) -> Duration {
        // With nothing scheduled, look again in a while (an input notifies sooner).
        wake.map_or(Duration::from_secs(3600), |wake| wake.since(self.now()))
    }
}

/// The driver task: messages from the site, timers, and inputs that move the timer.
async fn drive(
    shared: Arc<Shared>,
    mut inbound: crate::Subscription<Message>,
    mut stopped: oneshot::Receiver<()>,
) {
    loop {
        let sleep = shared.until(shared.lock().next_wakeup());
        tokio::select! {
            biased;
            _ = &mut stopped => break,
            received = inbound.recv() => match received {
                Some(received) => {
                    let message = received.message;
                    // A refused DENM is counted by the core; nothing more to do here.
                    let _ = shared.step(|core, now| core.handle_message(now, &message));
                }
                None => break, // the transport is gone
            },
            () = tokio::time::sleep(sleep) => shared.step(|core, now| core.handle_timeout(now)),
            () = shared.rescheduled.notified() => {}
        }
    }
}
