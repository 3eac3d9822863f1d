//! The Zenoh backend: each transport is one Zenoh session — a peer on a LAN (multicast
//! scouting, the default), a peer with explicit endpoints, a client of routers, or a router.
//!
//! Quality of service (`docs/keys.md`):
//!
//! | class | Zenoh priority | express | congestion |
//! |---|---|---|---|
//! | negotiation (MCM, ACK_MCM) | `RealTime` | yes | drop |
//! | alert (DENM) | `InteractiveHigh` | yes | drop |
//! | awareness (CAM, CPM) | `Data` | no | drop |
//!
//! Nothing blocks by default: Zenoh's `Block` waits up to 5 s on a full queue and then
//! closes the whole transport, which would take safety traffic down with it. Each class
//! has its own priority, so a flood of awareness never queues in front of an MCM, and the
//! protocols recover the rare safety message lost (MCM retransmission, DENM repetition).
//! [`ZenohConfig::block_when_congested`] makes every class block, for tests and benchmarks
//! that count every message.

mod config;
mod encoding;
mod keys;
mod publisher;
#[cfg(test)]
mod tests;

use std::time::Duration;

use zenoh::Wait;
use zenoh::pubsub::Publisher;
use zenoh::qos::{CongestionControl, Priority};
use zenoh::sample::SampleKind;

pub use config::{Mode, Tls, ZenohConfig};
use encoding::EncodingText;
pub use encoding::{content_type_of, encoding_of};
pub use keys::WildcardKeys;
use publisher::{PayloadSlot, ZenohPublisher};

use crate::clock::{self, arrival_time, wall_now};
use crate::keyexpr::validate_key;
use crate::{
    Declaration, Delivery, Handler, PresenceEvent, PresenceHandler, QosClass, Transport,
    TransportError,
};

/// A transport over one Zenoh session.
pub struct ZenohTransport {
    session: zenoh::Session,
    block_when_congested: bool,
    keys: WildcardKeys,
}

impl std::fmt::Debug for ZenohTransport {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("ZenohTransport")
            .field("zid", &self.session.zid())
            .finish()
    }
}

impl ZenohTransport {
    /// Opens a session. Zenoh starts its own runtime; call this from a multi-threaded tokio
    /// runtime or from outside any runtime.
    pub async fn open(config: &ZenohConfig) -> Result<Self, TransportError> {
        let session = zenoh::open(config.to_zenoh()?)
            .await
            .map_err(backend_error)?;
        Ok(Self::from_session(session, config.block_when_congested))
    }

    /// Wraps a session opened elsewhere.
    pub fn from_session(session: zenoh::Session, block_when_congested: bool) -> Self {
        clock::calibrate(); // here, not on a reception thread at the first sample
        Self {
            keys: WildcardKeys::new(session.clone()),
            session,
            block_when_congested,
        }
    }

    /// The session, for what this crate does not wrap.
    pub fn session(&self) -> &zenoh::Session {
        &self.session
    }

    /// Closes the session: its declarations end and peers see its tokens go at once.
    pub async fn close(&self) -> Result<(), TransportError> {
        self.session.close().await.map_err(backend_error)
    }

    /// Every class drops on a full queue unless told to block (see the module docs).
    fn congestion(&self) -> CongestionControl {
        if self.block_when_congested {
            CongestionControl::Block
        } else {
            CongestionControl::Drop
        }
    }
}

/// The Zenoh priority of a class.
pub fn priority(qos: QosClass) -> Priority {
    match qos {
        QosClass::Negotiation => Priority::RealTime,
        QosClass::Alert => Priority::InteractiveHigh,
        QosClass::Awareness => Priority::Data,
    }
}

impl ZenohTransport {
    fn declare(
        &self,
        key: &str,
        encoding: &str,
        qos: QosClass,
    ) -> Result<Publisher<'static>, TransportError> {
        validate_key(key)?;
        self.session
            .declare_publisher(key.to_owned())
            .encoding(encoding_of(encoding))
            .priority(priority(qos))
            .express(qos.express())
            .congestion_control(self.congestion())
            .wait()
            .map_err(backend_error)
    }
}

impl Transport for ZenohTransport {
    fn declare_publisher(
        &self,
        key: &str,
        encoding: &str,
        qos: QosClass,
    ) -> Result<Box<dyn crate::Publisher>, TransportError> {
        Ok(Box::new(ZenohPublisher {
            publisher: self.declare(key, encoding, qos)?,
            key: key.to_owned(),
            payload: PayloadSlot::default(),
        }))
    }

    fn subscribe(&self, key_expr: &str, handler: Handler) -> Result<Declaration, TransportError> {
        let encodings = EncodingText::default();
        let subscriber = self
            .session
            .declare_subscriber(key_expr.to_owned())
            .callback(move |sample| {
                let payload = sample.payload().to_bytes();
                encodings.with(sample.encoding(), |encoding| {
                    handler(Delivery {
                        key: sample.key_expr().as_str(),
                        payload: &payload,
                        encoding,
                        received_at: arrival_time(),
                    });
                });
            })
            .wait()
            .map_err(|e| key_expr_error(key_expr, e))?;
        Ok(Declaration::new(subscriber))
    }

    fn declare_presence(&self, key: &str) -> Result<Declaration, TransportError> {
        validate_key(key)?;
        let token = self
            .session
            .liveliness()
            .declare_token(key.to_owned())
            .wait()
            .map_err(backend_error)?;
        Ok(Declaration::new(token))
    }

    fn watch_presence(
        &self,
        key_expr: &str,
        handler: PresenceHandler,
    ) -> Result<Declaration, TransportError> {
        let subscriber = self
            .session
            .liveliness()
            .declare_subscriber(key_expr.to_owned())
            .history(true)
            .callback(move |sample| {
                handler(PresenceEvent {
                    key: sample.key_expr().as_str(),
                    alive: sample.kind() == SampleKind::Put,
                });
            })
            .wait()
            .map_err(|e| key_expr_error(key_expr, e))?;
        Ok(Declaration::new(subscriber))
    }

    fn has_subscribers(&self, key: &str) -> Result<bool, TransportError> {
        validate_key(key)?;
        let publisher = self
            .session
            .declare_publisher(key.to_owned())
            .wait()
            .map_err(backend_error)?;
        let status = publisher.matching_status().wait().map_err(backend_error)?;
        Ok(status.matching())
    }

    fn expect_key(&self, key: &str) {
        self.keys.declare(key);
    }

    fn now(&self) -> Duration {
        wall_now()
    }
}

fn key_expr_error(key_expr: &str, error: impl std::fmt::Display) -> TransportError {
    TransportError::KeyExpr {
        key: key_expr.to_owned(),
        reason: error.to_string(),
    }
}

pub(crate) fn backend_error(error: impl std::fmt::Display) -> TransportError {
    TransportError::Backend {
        backend: "zenoh",
        reason: error.to_string(),
    }
}
