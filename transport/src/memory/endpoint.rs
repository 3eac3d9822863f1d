//! An endpoint of the bus: the `Transport` one station runs on.

use std::sync::{Arc, Weak};
use std::time::Duration;

use crate::keyexpr::{includes, validate_expr, validate_key};
use crate::{
    Declaration, Handler, PresenceHandler, Publisher, QosClass, Transport, TransportError,
};

use super::netem::LinkState;
use super::*;

/// One endpoint of a [`MemoryBus`]: the transport of one station. Dropping it closes it:
/// its subscriptions end and others see its presence tokens go.
pub struct MemoryTransport {
    pub(super) bus: MemoryBus,
    pub(super) id: EndpointId,
}

impl MemoryTransport {
    /// This endpoint's id on the bus (for [`MemoryBus::set_link`] and partitions).
    pub fn id(&self) -> EndpointId {
        self.id
    }

    /// The bus this endpoint is on.
    pub fn bus(&self) -> &MemoryBus {
        &self.bus
    }

    fn shared(&self) -> &Arc<Shared> {
        self.bus.shared()
    }
}

impl std::fmt::Debug for MemoryTransport {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("MemoryTransport")
            .field("id", &self.id)
            .finish()
    }
}

/// A publisher of an endpoint on one key.
struct MemoryPublisher {
    pub(super) bus: MemoryBus,
    from: EndpointId,
    key: Arc<str>,
    encoding: Arc<str>,
}

impl Publisher for MemoryPublisher {
    fn put(&self, payload: &[u8]) -> Result<(), TransportError> {
        send(
            self.bus.shared(),
            self.from,
            &self.key,
            payload,
            &self.encoding,
        )
    }

    fn key(&self) -> &str {
        &self.key
    }
}

/// Hands one message from endpoint `from` to the link of every endpoint that subscribes to
/// its key.
fn send(
    shared: &Arc<Shared>,
    from: EndpointId,
    key: &Arc<str>,
    payload: &[u8],
    encoding: &Arc<str>,
) -> Result<(), TransportError> {
    let mut state = lock(shared);
    state.open_endpoint(from)?;
    let sent_at = now(shared, &state);
    let payload: Arc<[u8]> = payload.into();
    state.stats.published += 1;
    let mut matched = Vec::new();
    state.subscriptions.matches(key, &mut matched);
    matched.sort_unstable();
    matched.dedup();
    matched.retain(|(to, _)| state.endpoint(*to).is_some_and(|e| e.open));
    let ids: Vec<u64> = matched.iter().map(|&(_, id)| id).collect();
    // Each receiving endpoint with its subscriptions that include the key.
    let receivers = matched.chunk_by(|a, b| a.0 == b.0).scan(0, |start, group| {
        let range = *start..*start + group.len();
        *start = range.end;
        Some((group[0].0, range))
    });
    let State {
        netem,
        links,
        link_states,
        rng,
        ..
    } = &mut *state;
    let mut arrivals = Vec::with_capacity(ids.len());
    let mut lost = 0;
    let mut duplicated = 0;
    for (to, subscriptions) in receivers {
        let subscriptions = &ids[subscriptions];
        if to == from {
            arrivals.push((to, Duration::ZERO, subscriptions)); // local delivery: no link
            continue;
        }
        // Most runs set no link of its own and no bursty loss: no map to look in then.
        let link = match links.is_empty() {
            true => &*netem,
            false => links.get(&(from, to)).unwrap_or(netem),
        };
        let fate = if link.has_state() {
            link.fate(link_states.entry((from, to)).or_default(), rng)
        } else {
            link.fate(&mut LinkState::default(), rng)
        };
        let delays = fate.delays();
        lost += u64::from(delays.is_empty());
        duplicated += delays.len().saturating_sub(1) as u64;
        arrivals.extend(delays.iter().map(|&delay| (to, delay, subscriptions)));
    }
    state.stats.lost += lost;
    state.stats.duplicated += duplicated;
    for (to, delay, subscriptions) in arrivals {
        for (index, &subscription) in subscriptions.iter().enumerate() {
            let order = state.next_id();
            state.queue.push(Pending {
                at: sent_at + delay,
                order,
                from,
                to,
                subscription,
                first_of_copy: index == 0,
                key: Arc::clone(key),
                payload: Arc::clone(&payload),
                encoding: Arc::clone(encoding),
            });
        }
    }
    drop(state);
    shared.wake.notify_all();
    Ok(())
}

/// Undeclares a subscription, watch or token of an endpoint when dropped.
struct Undeclare {
    shared: Weak<Shared>,
    endpoint: EndpointId,
    what: Declared,
}

#[derive(Clone, Copy)]
enum Declared {
    Subscription(u64),
    Watch(u64),
    Token(u64),
}

impl Drop for Undeclare {
    fn drop(&mut self) {
        let Some(shared) = self.shared.upgrade() else {
            return;
        };
        let calls = {
            let mut state = lock(&shared);
            match self.what {
                Declared::Token(id) => match state.tokens.remove(&id) {
                    Some(token) => state.token_events(token.owner, &token.key, false, None),
                    None => Vec::new(),
                },
                Declared::Subscription(id) => {
                    let mut gone = Vec::new();
                    if let Some(endpoint) = state.endpoints.get_mut(self.endpoint.0 as usize) {
                        endpoint.subscriptions.retain(|s| {
                            if s.0 == id {
                                gone.push(s.1.clone());
                            }
                            s.0 != id
                        });
                    }
                    for expr in gone {
                        state.subscriptions.remove(&expr, (self.endpoint, id));
                    }
                    Vec::new()
                }
                // A watch that ends reports nothing more.
                Declared::Watch(id) => {
                    if let Some(endpoint) = state.endpoints.get_mut(self.endpoint.0 as usize) {
                        endpoint.watches.retain(|w| w.0 != id);
                    }
                    Vec::new()
                }
            }
        };
        report_presence(calls);
    }
}

impl Drop for MemoryTransport {
    fn drop(&mut self) {
        let calls = {
            let mut state = lock(self.shared());
            let mine: Vec<u64> = state
                .tokens
                .iter()
                .filter(|(_, t)| t.owner == self.id)
                .map(|(id, _)| *id)
                .collect();
            let mut calls = Vec::new();
            for id in mine {
                if let Some(token) = state.tokens.remove(&id) {
                    // Its own watches close with it and hear nothing.
                    calls.extend(state.token_events(self.id, &token.key, false, Some(self.id)));
                }
            }
            if let Some(endpoint) = state.endpoints.get_mut(self.id.0 as usize) {
                let closed = std::mem::take(endpoint); // closed, nothing declared
                for (id, expr, _) in closed.subscriptions {
                    state.subscriptions.remove(&expr, (self.id, id));
                }
            }
            calls
        };
        report_presence(calls);
    }
}

impl Transport for MemoryTransport {
    fn declare_publisher(
        &self,
        key: &str,
        encoding: &str,
        _qos: QosClass,
    ) -> Result<Box<dyn Publisher>, TransportError> {
        validate_key(key)?;
        Ok(Box::new(MemoryPublisher {
            bus: self.bus.clone(),
            from: self.id,
            key: key.into(),
            encoding: encoding.into(),
        }))
    }

    fn subscribe(&self, key_expr: &str, handler: Handler) -> Result<Declaration, TransportError> {
        validate_expr(key_expr)?;
        let mut state = lock(self.shared());
        let id = state.next_id();
        state
            .open_endpoint(self.id)?
            .subscriptions
            .push((id, key_expr.to_owned(), handler));
        state.subscriptions.insert(key_expr, (self.id, id));
        Ok(self.declaration(Declared::Subscription(id)))
    }

    fn declare_presence(&self, key: &str) -> Result<Declaration, TransportError> {
        validate_key(key)?;
        let calls = {
            let mut state = lock(self.shared());
            state.open_endpoint(self.id)?;
            let id = state.next_id();
            let key: Arc<str> = key.into();
            let events = state.token_events(self.id, &key, true, None);
            state.tokens.insert(
                id,
                Token {
                    owner: self.id,
                    key,
                },
            );
            (events, id)
        };
        report_presence(calls.0);
        Ok(self.declaration(Declared::Token(calls.1)))
    }

    fn watch_presence(
        &self,
        key_expr: &str,
        handler: PresenceHandler,
    ) -> Result<Declaration, TransportError> {
        validate_expr(key_expr)?;
        let (calls, id) = {
            let mut state = lock(self.shared());
            state.open_endpoint(self.id)?;
            let id = state.next_id();
            // The tokens alive now, as the first events of the new watch.
            let history = state.history(self.id, key_expr, &handler);
            state
                .open_endpoint(self.id)?
                .watches
                .push((id, key_expr.to_owned(), handler));
            (history, id)
        };
        report_presence(calls);
        Ok(self.declaration(Declared::Watch(id)))
    }

    fn has_subscribers(&self, key: &str) -> Result<bool, TransportError> {
        validate_key(key)?;
        let state = lock(self.shared());
        Ok((0..state.endpoints.len() as u32).map(EndpointId).any(|to| {
            state.sees(self.id, to)
                && state.endpoint(to).is_some_and(|e| {
                    e.subscriptions
                        .iter()
                        .any(|(_, expr, _)| includes(expr, key))
                })
        }))
    }

    fn now(&self) -> Duration {
        self.bus.now()
    }
}

impl MemoryTransport {
    fn declaration(&self, what: Declared) -> Declaration {
        Declaration::new(Undeclare {
            shared: Arc::downgrade(self.shared()),
            endpoint: self.id,
            what,
        })
    }
}
