//! How the bytes of coop messages travel between stations.
//!
//! This crate knows key expressions and bytes, never codecs: a [`Transport`] publishes a
//! payload on a key with a content type (the codec's) and a [`QosClass`], delivers what
//! matches a subscriber's key expression to a callback, and carries presence as liveliness
//! tokens. Two backends:
//! - [`memory`]: an in-process bus with a seeded network emulator (latency, jitter, random
//!   and bursty loss, duplication, reordering, partitions), deterministic under a virtual
//!   clock, for simulators and tests;
//! - `zenoh` (feature `zenoh`, on by default): Zenoh peers on a LAN, clients of routers.
//!
//! [`testing::Loopback`] is a transport for tests and benchmarks, an application's too: it
//! hands every publication to its subscriptions at once, on the publisher's thread.
//!
//! Handlers are plain callbacks, called on the backend's own threads with borrowed data,
//! so a backend adds no copy and no queue: whoever wants a queue (the station runtime)
//! puts one behind the callback.

#![forbid(unsafe_code)]

// The sample's arrival time, public only for the benchmark that times it alone.
#[cfg(all(feature = "zenoh", feature = "bench-internals"))]
pub mod clock;
#[cfg(all(feature = "zenoh", not(feature = "bench-internals")))]
#[allow(unreachable_pub)]
mod clock;
pub mod keyexpr;
pub mod memory;
pub mod ports;
mod qos;
pub mod testing;
#[cfg(feature = "zenoh")]
pub mod zenoh;

use std::any::Any;
use std::sync::Arc;
use std::time::Duration;

pub use qos::QosClass;

/// One message as a subscriber receives it; borrowed for the handler's call.
#[derive(Debug, Clone, Copy)]
pub struct Delivery<'a> {
    /// The key it was published on.
    pub key: &'a str,
    /// Its bytes.
    pub payload: &'a [u8],
    /// The content type it was published with (for coop, the codec's).
    pub encoding: &'a str,
    /// When it arrived, on the transport's clock: since the Unix epoch for Zenoh (counted
    /// from the CPU's counter, within microseconds of the wall clock; see `clock`), the
    /// bus clock for the memory backend.
    pub received_at: Duration,
}

/// A presence token seen appearing or disappearing.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct PresenceEvent<'a> {
    /// The token's key.
    pub key: &'a str,
    /// Whether the token is now alive (declared) or gone (undeclared, or its owner lost).
    pub alive: bool,
}

/// What a subscription calls for each message it receives.
pub type Handler = Arc<dyn Fn(Delivery<'_>) + Send + Sync>;

/// What a presence watch calls for each token that comes or goes.
pub type PresenceHandler = Arc<dyn Fn(PresenceEvent<'_>) + Send + Sync>;

/// Errors of a transport.
#[derive(Debug, thiserror::Error)]
pub enum TransportError {
    /// The key or key expression is not valid for the backend.
    #[error("invalid key expression {key:?}: {reason}")]
    KeyExpr {
        /// The key or key expression.
        key: String,
        /// Why it is refused.
        reason: String,
    },
    /// The transport was closed.
    #[error("the transport is closed")]
    Closed,
    /// The backend's configuration is refused.
    #[error("configuration: {0}")]
    Config(String),
    /// The backend failed (Zenoh's own error, as text).
    #[error("{backend}: {reason}")]
    Backend {
        /// Which backend.
        backend: &'static str,
        /// What it said.
        reason: String,
    },
}

/// Something declared on a transport that lasts until dropped: a subscription, a presence
/// watch or a presence token. Dropping it undeclares it.
#[must_use = "dropping a declaration undeclares it at once"]
pub struct Declaration(#[allow(dead_code)] Box<dyn Any + Send + Sync>);

impl Declaration {
    /// Wraps a backend's guard, whose `Drop` undeclares.
    pub fn new(guard: impl Any + Send + Sync) -> Self {
        Self(Box::new(guard))
    }

    /// Undeclares now (the same as dropping it).
    pub fn undeclare(self) {}
}

impl std::fmt::Debug for Declaration {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str("Declaration")
    }
}

/// A publisher declared once for one key, encoding and class: what a station keeps for a
/// key it publishes on again and again (its CAM key), so that each message costs only the
/// put. Dropping it undeclares it.
pub trait Publisher: Send + Sync {
    /// Publishes `payload`. The bytes are borrowed: a backend copies what it sends, so a
    /// caller may encode each message into the same buffer.
    fn put(&self, payload: &[u8]) -> Result<(), TransportError>;

    /// The key it publishes on.
    fn key(&self) -> &str;
}

/// Moves bytes between stations. Object safe: stations hold an `Arc<dyn Transport>`.
pub trait Transport: Send + Sync {
    /// Declares a publisher on `key` (a key, not a pattern), whose messages are tagged with
    /// `encoding` and carried as `qos` says.
    fn declare_publisher(
        &self,
        key: &str,
        encoding: &str,
        qos: QosClass,
    ) -> Result<Box<dyn Publisher>, TransportError>;

    /// Publishes one `payload` on `key`, tagged with `encoding`.
    fn publish(
        &self,
        key: &str,
        payload: &[u8],
        encoding: &str,
        qos: QosClass,
    ) -> Result<(), TransportError> {
        self.declare_publisher(key, encoding, qos)?.put(payload)
    }

    /// Calls `handler` for every message published on a key that `key_expr` includes, this
    /// transport's own messages included, until the declaration is dropped.
    fn subscribe(&self, key_expr: &str, handler: Handler) -> Result<Declaration, TransportError>;

    /// Announces this transport's presence on `key` until the token is dropped or the
    /// transport is lost.
    fn declare_presence(&self, key: &str) -> Result<Declaration, TransportError>;

    /// Calls `handler` for every presence token under `key_expr` that is alive now, then for
    /// each that comes or goes. A token may be reported more than once (Zenoh does so after
    /// reconnections); handlers must treat events as idempotent.
    fn watch_presence(
        &self,
        key_expr: &str,
        handler: PresenceHandler,
    ) -> Result<Declaration, TransportError>;

    /// Says that this transport's subscriptions with wildcards will go on delivering
    /// samples on `key`, a key one of them delivered: a backend that routes a declared key
    /// faster may declare it (Zenoh does: `zenoh::WildcardKeys`). A receiver calls it the
    /// first time it sees a key, not for every sample. The default does nothing.
    fn expect_key(&self, key: &str) {
        let _ = key;
    }

    /// Whether some subscriber, here or elsewhere, would now receive a message on `key`
    /// (for a publisher that wants to wait until someone listens).
    fn has_subscribers(&self, key: &str) -> Result<bool, TransportError>;

    /// The current time on this transport's clock (see [`Delivery::received_at`]).
    fn now(&self) -> Duration;
}
