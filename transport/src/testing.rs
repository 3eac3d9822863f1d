//! A transport for tests and benchmarks: what is published on it is
//! handed at once, on the publisher's thread, to its subscriptions whose key expression
//! includes the key, and what it was asked to do is counted. No network, no emulator, no
//! clock of its own: the time is the wall clock's, as Zenoh gives it.
//!
//! A [`Loopback::discarding`] one hands nothing on: a station publishing on it times its
//! own work without a transport's, and [`Loopback::deliver`] hands a sample to the
//! subscriptions as a transport's reception thread would.

use std::sync::atomic::{AtomicU64, AtomicUsize, Ordering};
use std::sync::{Arc, Mutex, MutexGuard};
use std::time::Duration;

use crate::keyexpr::{includes, validate_expr, validate_key};
use crate::{
    Declaration, Delivery, Handler, PresenceHandler, Publisher, QosClass, Transport, TransportError,
};

/// The subscriptions of a [`Loopback`], shared with its publishers.
#[derive(Default)]
struct Subscriptions {
    next: u64,
    /// (id, key expression, handler), in the order they were made.
    active: Vec<(u64, String, Handler)>,
}

/// A transport whose publications reach its own subscriptions at once.
#[derive(Clone, Default)]
pub struct Loopback {
    subscriptions: Arc<Mutex<Subscriptions>>,
    /// Moved on by every subscription made or dropped: a publisher matches its key against
    /// the subscriptions again only then, so that a put costs about what a transport's own
    /// delivery does, not a key match per subscription (the benchmarks time coop on it).
    generation: Arc<AtomicU64>,
    discard: bool,
    publishers_declared: Arc<AtomicUsize>,
    keys_expected: Arc<AtomicUsize>,
}

impl std::fmt::Debug for Loopback {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Loopback")
            .field("discard", &self.discard)
            .field("publishers_declared", &self.publishers_declared())
            .finish()
    }
}

impl Loopback {
    /// A transport that hands each publication to its subscriptions.
    pub fn new() -> Self {
        Self::default()
    }

    /// A transport whose publishers drop what they are given.
    pub fn discarding() -> Self {
        Self {
            discard: true,
            ..Self::default()
        }
    }

    /// Hands a sample on `key` to every subscription whose key expression includes it, on
    /// this thread, as a transport's reception thread would.
    pub fn deliver(&self, key: &str, encoding: &str, payload: &[u8]) {
        self.hand(&self.matching(key), key, encoding, payload);
    }

    /// The handlers of the subscriptions whose key expression includes `key`.
    fn matching(&self, key: &str) -> Arc<[Handler]> {
        lock(&self.subscriptions)
            .active
            .iter()
            .filter(|(_, expr, _)| includes(expr, key))
            .map(|(_, _, handler)| Arc::clone(handler))
            .collect()
    }

    /// Calls `handlers` with a sample, under no lock: a handler may publish or subscribe in
    /// turn.
    fn hand(&self, handlers: &[Handler], key: &str, encoding: &str, payload: &[u8]) {
        let received_at = self.now();
        for handler in handlers {
            handler(Delivery {
                key,
                payload,
                encoding,
                received_at,
            });
        }
    }

    /// The handler of the latest subscription to exactly `key_expr`.
    pub fn handler(&self, key_expr: &str) -> Option<Handler> {
        lock(&self.subscriptions)
            .active
            .iter()
            .rev()
            .find(|(_, expr, _)| expr == key_expr)
            .map(|(_, _, handler)| Arc::clone(handler))
    }

    /// How many subscriptions are declared now.
    pub fn subscriptions(&self) -> usize {
        lock(&self.subscriptions).active.len()
    }

    /// How many publishers were declared on it.
    pub fn publishers_declared(&self) -> usize {
        self.publishers_declared.load(Ordering::Relaxed)
    }

    /// How many times a receiver said it expects a key ([`Transport::expect_key`]).
    pub fn keys_expected(&self) -> usize {
        self.keys_expected.load(Ordering::Relaxed)
    }
}

fn lock(subscriptions: &Mutex<Subscriptions>) -> MutexGuard<'_, Subscriptions> {
    subscriptions
        .lock()
        .unwrap_or_else(|poisoned| poisoned.into_inner())
}

struct LoopbackPublisher {
    key: String,
    encoding: String,
    transport: Loopback,
    /// The handlers its key reaches, as of a generation of the subscriptions.
    reaches: Mutex<Option<(u64, Arc<[Handler]>)>>,
}

impl LoopbackPublisher {
    /// The handlers its key reaches now, matched again only if the subscriptions changed.
    fn reaches(&self) -> Arc<[Handler]> {
        let generation = self.transport.generation.load(Ordering::Acquire);
        let mut reaches = self
            .reaches
            .lock()
            .unwrap_or_else(|poisoned| poisoned.into_inner());
        match &*reaches {
            Some((of, handlers)) if *of == generation => Arc::clone(handlers),
            _ => {
                let handlers = self.transport.matching(&self.key);
                *reaches = Some((generation, Arc::clone(&handlers)));
                handlers
            }
        }
    }
}

impl Publisher for LoopbackPublisher {
    fn put(&self, payload: &[u8]) -> Result<(), TransportError> {
        let handlers = self.reaches();
        self.transport
            .hand(&handlers, &self.key, &self.encoding, payload);
        Ok(())
    }

    fn key(&self) -> &str {
        &self.key
    }
}

/// A publisher of a [`Loopback::discarding`] transport: a put does nothing else, so that
/// a publish on it times the station's own work.
struct DiscardingPublisher(String);

impl Publisher for DiscardingPublisher {
    fn put(&self, payload: &[u8]) -> Result<(), TransportError> {
        std::hint::black_box(payload);
        Ok(())
    }

    fn key(&self) -> &str {
        &self.0
    }
}

/// Undeclares a subscription when dropped.
struct Unsubscribe {
    id: u64,
    subscriptions: Arc<Mutex<Subscriptions>>,
    generation: Arc<AtomicU64>,
}

impl Drop for Unsubscribe {
    fn drop(&mut self) {
        lock(&self.subscriptions)
            .active
            .retain(|(id, _, _)| *id != self.id);
        self.generation.fetch_add(1, Ordering::Release);
    }
}

impl Transport for Loopback {
    fn declare_publisher(
        &self,
        key: &str,
        encoding: &str,
        _qos: QosClass,
    ) -> Result<Box<dyn Publisher>, TransportError> {
        validate_key(key)?;
        self.publishers_declared.fetch_add(1, Ordering::Relaxed);
        if self.discard {
            return Ok(Box::new(DiscardingPublisher(key.to_owned())));
        }
        Ok(Box::new(LoopbackPublisher {
            key: key.to_owned(),
            encoding: encoding.to_owned(),
            transport: self.clone(),
            reaches: Mutex::new(None),
        }))
    }

    fn subscribe(&self, key_expr: &str, handler: Handler) -> Result<Declaration, TransportError> {
        validate_expr(key_expr)?;
        let mut subscriptions = lock(&self.subscriptions);
        let id = subscriptions.next;
        subscriptions.next += 1;
        subscriptions
            .active
            .push((id, key_expr.to_owned(), handler));
        drop(subscriptions);
        self.generation.fetch_add(1, Ordering::Release);
        Ok(Declaration::new(Unsubscribe {
            id,
            subscriptions: Arc::clone(&self.subscriptions),
            generation: Arc::clone(&self.generation),
        }))
    }

    fn declare_presence(&self, key: &str) -> Result<Declaration, TransportError> {
        validate_key(key)?;
        Ok(Declaration::new(()))
    }

    fn watch_presence(
        &self,
        key_expr: &str,
        _handler: PresenceHandler,
    ) -> Result<Declaration, TransportError> {
        validate_expr(key_expr)?;
        Ok(Declaration::new(()))
    }

    fn expect_key(&self, _key: &str) {
        self.keys_expected.fetch_add(1, Ordering::Relaxed);
    }

    fn has_subscribers(&self, key: &str) -> Result<bool, TransportError> {
        validate_key(key)?;
        Ok(lock(&self.subscriptions)
            .active
            .iter()
            .any(|(_, expr, _)| includes(expr, key)))
    }

    fn now(&self) -> Duration {
        std::time::SystemTime::now()
            .duration_since(std::time::UNIX_EPOCH)
            .unwrap_or_default()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::sync::atomic::AtomicU64;

    fn counting(count: &Arc<AtomicU64>) -> Handler {
        let count = Arc::clone(count);
        Arc::new(move |delivery: Delivery<'_>| {
            assert_eq!(delivery.encoding, "text/plain");
            count.fetch_add(delivery.payload.len() as u64, Ordering::Relaxed);
        })
    }

    #[test]
    fn a_publication_reaches_the_subscriptions_that_include_its_key_until_dropped() {
        let transport = Loopback::new();
        let (all, one) = (Arc::default(), Arc::default());
        let every = transport.subscribe("site/*", counting(&all)).unwrap();
        let _one = transport.subscribe("site/a", counting(&one)).unwrap();
        let a = transport
            .declare_publisher("site/a", "text/plain", QosClass::Awareness)
            .unwrap();
        let b = transport
            .declare_publisher("site/b", "text/plain", QosClass::Awareness)
            .unwrap();
        a.put(b"abc").unwrap();
        b.put(b"de").unwrap();
        assert_eq!(
            (all.load(Ordering::Relaxed), one.load(Ordering::Relaxed)),
            (5, 3)
        );
        assert!(transport.handler("site/a").is_some());
        assert!(transport.has_subscribers("site/b").unwrap());
        // A subscription made after a publisher's puts is reached by the next one.
        let late = Arc::default();
        let _late = transport.subscribe("site/b", counting(&late)).unwrap();
        b.put(b"fgh").unwrap();
        assert_eq!(late.load(Ordering::Relaxed), 3);
        assert_eq!(all.load(Ordering::Relaxed), 8);
        drop(every);
        b.put(b"de").unwrap();
        assert_eq!(all.load(Ordering::Relaxed), 8, "unsubscribed");
        assert!(transport.has_subscribers("site/b").unwrap(), "the late one");
        assert_eq!(transport.publishers_declared(), 2);
        assert_eq!(transport.subscriptions(), 2);
    }

    #[test]
    fn a_discarding_transport_hands_nothing_on_but_delivers_when_told() {
        let transport = Loopback::discarding();
        let seen = Arc::default();
        let _sub = transport.subscribe("site/a", counting(&seen)).unwrap();
        let a = transport
            .declare_publisher("site/a", "text/plain", QosClass::Awareness)
            .unwrap();
        a.put(b"abc").unwrap();
        assert_eq!(seen.load(Ordering::Relaxed), 0);
        transport.deliver("site/a", "text/plain", b"abcd");
        assert_eq!(seen.load(Ordering::Relaxed), 4);
        assert!(
            transport
                .declare_publisher("site/*", "", QosClass::Awareness)
                .is_err()
        );
    }
}
