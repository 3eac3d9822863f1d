//! An in-process bus: many endpoints (stations) in one program, joined by emulated links.
//!
//! Each message a subscriber's key expression includes is handed to the [`Netem`] of the
//! link from the publisher's endpoint to the subscriber's, which decides whether it
//! arrives, how many times and when. An endpoint receives its own messages at once, as a
//! Zenoh session does. Presence tokens are seen by every endpoint on the same side of a
//! partition, without delay.
//!
//! Two clocks:
//! - **virtual** ([`MemoryBus::new`]): time moves only by [`MemoryBus::advance_to`], which
//!   delivers every message due by then, in order of arrival time (ties in order of
//!   sending). Same seed, same calls: same deliveries, bit for bit. Handlers may publish; a
//!   message published by a handler leaves at the time of the delivery that caused it.
//! - **wall** ([`MemoryBus::realtime`]): a thread of the bus delivers each message when its
//!   time comes, so the bus works under any runtime (tokio included) like a network.
//!
//! Handlers run on the thread that delivers (the caller of `advance_to`, or the bus's
//! thread), never with the bus locked.

mod endpoint;
mod index;
mod netem;
mod queue;

use std::collections::{BTreeMap, HashMap};
use std::sync::{Arc, Condvar, Mutex, MutexGuard};
use std::time::{Duration, Instant, SystemTime};

use coop_core::random::SplitMix64;
pub use endpoint::MemoryTransport;
use index::Index;
use netem::LinkState;
pub use netem::{Loss, Netem, NetemError};
use queue::{Arrival, Queue};

use crate::keyexpr::includes;
use crate::{Delivery, Handler, PresenceEvent, PresenceHandler, TransportError};

/// An endpoint of the bus (one station, one session).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub struct EndpointId(pub u32);

/// Counts of what the bus did, since it was made.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct BusStats {
    /// Messages published.
    pub published: u64,
    /// Message copies that reached an endpoint with a matching subscription.
    pub delivered: u64,
    /// Messages a link lost (counted once per receiving endpoint).
    pub lost: u64,
    /// Extra copies a link made.
    pub duplicated: u64,
    /// Messages not delivered because a partition lay between the two endpoints.
    pub partitioned: u64,
}

/// The bus. Cheap to clone; every clone is the same bus.
#[derive(Clone)]
pub struct MemoryBus {
    handle: Arc<Handle>,
}

/// Stops the delivery thread of a wall-clock bus when the last clone of the bus (and of
/// every endpoint) is gone.
struct Handle {
    shared: Arc<Shared>,
}

impl Drop for Handle {
    fn drop(&mut self) {
        lock(&self.shared).closed = true;
        self.shared.wake.notify_all();
    }
}

struct Shared {
    state: Mutex<State>,
    /// Wakes the delivery thread of a wall-clock bus when a message is queued.
    wake: Condvar,
    clock: Clock,
}

enum Clock {
    Virtual,
    /// Wall time since the Unix epoch, read off a monotonic clock started at `epoch`.
    Wall {
        start: Instant,
        epoch: Duration,
    },
}

struct State {
    now: Duration,
    netem: Netem,
    links: HashMap<(EndpointId, EndpointId), Netem>,
    link_states: HashMap<(EndpointId, EndpointId), LinkState>,
    rng: SplitMix64,
    endpoints: Vec<Endpoint>,
    tokens: BTreeMap<u64, Token>,
    /// Every open subscription: (endpoint, subscription id) by its key expression.
    subscriptions: Index<(EndpointId, u64)>,
    queue: Queue<Pending>,
    next_id: u64,
    stats: BusStats,
    closed: bool,
}

#[derive(Default)]
struct Endpoint {
    open: bool,
    /// Endpoints in different groups cannot reach each other.
    group: u32,
    /// By id, rising (ids only grow, and each is pushed as it is made).
    subscriptions: Vec<(u64, String, Handler)>,
    watches: Vec<(u64, String, PresenceHandler)>,
}

struct Token {
    owner: EndpointId,
    key: Arc<str>,
}

/// A message copy on its way to one endpoint.
struct Pending {
    at: Duration,
    order: u64,
    from: EndpointId,
    to: EndpointId,
    /// The subscription of `to` it is for (a message goes once to each that includes its
    /// key, as in Zenoh).
    subscription: u64,
    /// The first of the subscriptions of `to` that this copy goes to.
    first_of_copy: bool,
    key: Arc<str>,
    payload: Arc<[u8]>,
    encoding: Arc<str>,
}

impl Arrival for Pending {
    fn arrival(&self) -> (Duration, u64) {
        (self.at, self.order)
    }
}

/// Presence events to report once the bus is unlocked.
type PresenceCalls = Vec<(PresenceHandler, Arc<str>, bool)>;

fn lock(shared: &Shared) -> MutexGuard<'_, State> {
    // A handler never runs with the lock held, so a poisoned lock only means a panic inside
    // the bus's own bookkeeping, which left no half-done change behind: go on.
    shared
        .state
        .lock()
        .unwrap_or_else(|poisoned| poisoned.into_inner())
}

impl MemoryBus {
    /// A bus on a virtual clock starting at zero, every link emulated by `netem`.
    pub fn new(netem: Netem, seed: u64) -> Result<Self, NetemError> {
        Self::with_clock(netem, seed, Clock::Virtual)
    }

    /// A bus on the wall clock (times since the Unix epoch), delivering on its own thread.
    pub fn realtime(netem: Netem, seed: u64) -> Result<Self, NetemError> {
        let epoch = SystemTime::now()
            .duration_since(SystemTime::UNIX_EPOCH)
            .unwrap_or_default();
        let bus = Self::with_clock(
            netem,
            seed,
            Clock::Wall {
                start: Instant::now(),
                epoch,
            },
        )?;
        let shared = Arc::clone(&bus.handle.shared);
        std::thread::Builder::new()
            .name("coop-memory-bus".into())
            .spawn(move || deliver_on_time(&shared))
            .map_err(|_| NetemError {
                field: "thread",
                value: f64::NAN,
            })?;
        Ok(bus)
    }

    fn with_clock(netem: Netem, seed: u64, clock: Clock) -> Result<Self, NetemError> {
        netem.validate()?;
        let state = State {
            now: Duration::ZERO,
            netem,
            links: HashMap::new(),
            link_states: HashMap::new(),
            rng: SplitMix64::new(seed),
            endpoints: Vec::new(),
            tokens: BTreeMap::new(),
            subscriptions: Index::default(),
            queue: Queue::new(),
            next_id: 0,
            stats: BusStats::default(),
            closed: false,
        };
        let shared = Arc::new(Shared {
            state: Mutex::new(state),
            wake: Condvar::new(),
            clock,
        });
        Ok(Self {
            handle: Arc::new(Handle { shared }),
        })
    }

    fn shared(&self) -> &Arc<Shared> {
        &self.handle.shared
    }

    /// A new endpoint on the bus: the transport of one station.
    pub fn endpoint(&self) -> MemoryTransport {
        let mut state = lock(self.shared());
        let id = EndpointId(u32::try_from(state.endpoints.len()).unwrap_or(u32::MAX));
        state.endpoints.push(Endpoint {
            open: true,
            ..Endpoint::default()
        });
        MemoryTransport {
            bus: self.clone(),
            id,
        }
    }

    /// The emulation of the link from one endpoint to another, in place of the bus's own.
    pub fn set_link(
        &self,
        from: EndpointId,
        to: EndpointId,
        netem: Netem,
    ) -> Result<(), NetemError> {
        netem.validate()?;
        lock(self.shared()).links.insert((from, to), netem);
        Ok(())
    }

    /// Cuts the bus into groups that cannot reach each other; endpoints not named form one
    /// more group. Messages in flight across a cut are dropped when they arrive, and each
    /// side sees the other's presence tokens go.
    pub fn partition(&self, groups: &[&[EndpointId]]) {
        let calls = {
            let mut state = lock(self.shared());
            let before: Vec<u32> = state.endpoints.iter().map(|e| e.group).collect();
            for endpoint in &mut state.endpoints {
                endpoint.group = 0;
            }
            for (group, members) in (1..).zip(groups) {
                for member in *members {
                    if let Some(endpoint) = state.endpoints.get_mut(member.0 as usize) {
                        endpoint.group = group;
                    }
                }
            }
            state.regrouped(&before)
        };
        report_presence(calls);
    }

    /// Joins every group again.
    pub fn heal(&self) {
        self.partition(&[]);
    }

    /// The bus's time now.
    pub fn now(&self) -> Duration {
        now(self.shared(), &lock(self.shared()))
    }

    /// When the next queued message arrives, if any.
    pub fn next_arrival(&self) -> Option<Duration> {
        lock(self.shared()).queue.next_arrival()
    }

    /// Moves a virtual clock to `time` (never back), delivering every message due by then,
    /// those that handlers publish meanwhile included. Returns how many copies were
    /// delivered. On a wall-clock bus it only delivers what is already due.
    pub fn advance_to(&self, time: Duration) -> u64 {
        let shared = self.shared();
        let limit = match shared.clock {
            Clock::Virtual => time,
            Clock::Wall { .. } => now(shared, &lock(shared)),
        };
        let delivered = deliver_due(shared, limit);
        let mut state = lock(shared);
        state.now = state.now.max(limit);
        delivered
    }

    /// Counts of what the bus did so far.
    pub fn stats(&self) -> BusStats {
        lock(self.shared()).stats
    }
}

impl std::fmt::Debug for MemoryBus {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        let state = lock(self.shared());
        f.debug_struct("MemoryBus")
            .field("now", &state.now)
            .field("endpoints", &state.endpoints.len())
            .field("queued", &state.queue.len())
            .field("stats", &state.stats)
            .finish()
    }
}

fn now(shared: &Shared, state: &State) -> Duration {
    match shared.clock {
        Clock::Virtual => state.now,
        Clock::Wall { start, epoch } => epoch + start.elapsed(),
    }
}

/// Delivers queued copies due by `limit`, one at a time, so that what handlers publish
/// joins the queue in time order. Returns how many copies reached a subscription.
fn deliver_due(shared: &Shared, limit: Duration) -> u64 {
    let mut delivered = 0;
    loop {
        let (pending, handler) = {
            let mut state = lock(shared);
            let Some(pending) = state.queue.pop_due(limit) else {
                return delivered;
            };
            if matches!(shared.clock, Clock::Virtual) {
                state.now = state.now.max(pending.at);
            }
            let (from, to) = (pending.from, pending.to);
            if !state.endpoint(to).is_some_and(|e| e.open) {
                continue; // closed since: nobody to hand it to
            }
            if from != to && state.group(from) != state.group(to) {
                state.stats.partitioned += 1; // cut while in flight
                continue;
            }
            // If it is still open: one undeclared since is handed nothing more.
            // Subscriptions are kept in the order of their (rising) ids.
            let handler = state.endpoint(to).and_then(|e| {
                let found = e
                    .subscriptions
                    .binary_search_by_key(&pending.subscription, |(id, _, _)| *id);
                found.ok().map(|at| Arc::clone(&e.subscriptions[at].2))
            });
            let Some(handler) = handler else {
                continue;
            };
            // Counted once per receiving endpoint, however many of its subscriptions.
            if pending.first_of_copy {
                state.stats.delivered += 1;
                delivered += 1;
            }
            (pending, handler)
        };
        let delivery = Delivery {
            key: &pending.key,
            payload: &pending.payload,
            encoding: &pending.encoding,
            received_at: pending.at,
        };
        handler(delivery);
    }
}

/// The delivery thread of a wall-clock bus.
fn deliver_on_time(shared: &Arc<Shared>) {
    loop {
        let now_is = now(shared, &lock(shared));
        deliver_due(shared, now_is);
        let state = lock(shared);
        if state.closed {
            return;
        }
        let wait = state
            .queue
            .next_arrival()
            .map(|at| at.saturating_sub(now(shared, &state)));
        match wait {
            Some(Duration::ZERO) => continue,
            Some(wait) => drop(shared.wake.wait_timeout(state, wait)),
            None => drop(shared.wake.wait(state)),
        }
    }
}

fn report_presence(calls: PresenceCalls) {
    for (handler, key, alive) in calls {
        handler(PresenceEvent { key: &key, alive });
    }
}

impl State {
    fn endpoint(&self, id: EndpointId) -> Option<&Endpoint> {
        self.endpoints.get(id.0 as usize)
    }

    /// The endpoint, if it is still open.
    fn open_endpoint(&mut self, id: EndpointId) -> Result<&mut Endpoint, TransportError> {
        self.endpoints
            .get_mut(id.0 as usize)
            .filter(|e| e.open)
            .ok_or(TransportError::Closed)
    }

    fn group(&self, id: EndpointId) -> Option<u32> {
        self.endpoint(id).map(|e| e.group)
    }

    fn next_id(&mut self) -> u64 {
        self.next_id += 1;
        self.next_id
    }

    /// Whether `watcher` sees the tokens of `owner`.
    fn sees(&self, watcher: EndpointId, owner: EndpointId) -> bool {
        let open = |id| self.endpoint(id).is_some_and(|e| e.open);
        open(watcher)
            && open(owner)
            && (watcher == owner || self.group(watcher) == self.group(owner))
    }

    /// The events that tell every watch that sees `owner` and includes `key` that the
    /// token is alive or gone; `except` (an endpoint closing) is told nothing.
    fn token_events(
        &self,
        owner: EndpointId,
        key: &Arc<str>,
        alive: bool,
        except: Option<EndpointId>,
    ) -> PresenceCalls {
        let mut calls = Vec::new();
        for (index, endpoint) in self.endpoints.iter().enumerate() {
            let watcher = EndpointId(index as u32);
            if endpoint.watches.is_empty() || Some(watcher) == except || !self.sees(watcher, owner)
            {
                continue;
            }
            for (_, expr, handler) in &endpoint.watches {
                if includes(expr, key) {
                    calls.push((Arc::clone(handler), Arc::clone(key), alive));
                }
            }
        }
        calls
    }

    /// The tokens a new watch of `watcher` on `expr` sees now.
    fn history(&self, watcher: EndpointId, expr: &str, handler: &PresenceHandler) -> PresenceCalls {
        self.tokens
            .values()
            .filter(|t| self.sees(watcher, t.owner) && includes(expr, &t.key))
            .map(|t| (Arc::clone(handler), Arc::clone(&t.key), true))
            .collect()
    }

    /// The events of a change of groups (`before`: each endpoint's group until now): for
    /// every pair of endpoints that stopped or started seeing each other, the tokens of one
    /// as the watches of the other see them.
    fn regrouped(&self, before: &[u32]) -> PresenceCalls {
        let mut tokens_of: BTreeMap<EndpointId, Vec<&Token>> = BTreeMap::new();
        for token in self.tokens.values() {
            tokens_of.entry(token.owner).or_default().push(token);
        }
        let mut calls = Vec::new();
        for (index, endpoint) in self.endpoints.iter().enumerate() {
            let watcher = EndpointId(index as u32);
            if endpoint.watches.is_empty() || !endpoint.open {
                continue;
            }
            for (&owner, tokens) in &tokens_of {
                let was = before.get(watcher.0 as usize) == before.get(owner.0 as usize);
                let is = self.group(watcher) == self.group(owner);
                if owner == watcher || was == is {
                    continue;
                }
                for token in tokens {
                    for (_, expr, handler) in &endpoint.watches {
                        if includes(expr, &token.key) {
                            calls.push((Arc::clone(handler), Arc::clone(&token.key), is));
                        }
                    }
                }
            }
        }
        calls
    }
}
