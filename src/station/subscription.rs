//! What a subscription yields, and the handles that keep subscriptions alive.

use std::time::Duration;

use coop_codecs::CodecId;
use coop_core::codes::StationType;
use coop_core::ids::StationId;
use coop_core::keys::Topic;
use coop_transport::Declaration;
use tokio::sync::mpsc;

/// A message as a subscription yields it.
#[derive(Debug, Clone, PartialEq)]
pub struct Received<T> {
    /// The message.
    pub message: T,
    /// The station that sent it (the key and the message agree on it).
    pub sender: StationId,
    /// The key it came on, as a topic of the station's site.
    pub topic: Topic,
    /// The codec it came in.
    pub codec: CodecId,
    /// When it arrived, on the transport's clock (Unix time for Zenoh).
    pub received_at: Duration,
}

/// A station seen coming or going.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct PresenceChange {
    /// The station.
    pub station: StationId,
    /// Its kind.
    pub station_type: StationType,
    /// Whether it is there now.
    pub alive: bool,
}

/// What became of a message handed to a subscription.
pub(crate) enum Handed {
    /// Taken.
    Taken,
    /// The queue was full: dropped.
    Full,
    /// The queue's reader is gone.
    ReaderGone,
}

/// A queue of received messages of one selection. Dropping it unsubscribes.
#[derive(Debug)]
pub struct Subscription<T> {
    pub(super) receiver: mpsc::Receiver<Received<T>>,
    pub(super) _declarations: Vec<Declaration>,
}

impl<T> Subscription<T> {
    /// The next message; `None` only if the transport went away.
    pub async fn recv(&mut self) -> Option<Received<T>> {
        self.receiver.recv().await
    }

    /// The next message if one is waiting.
    pub fn try_recv(&mut self) -> Option<Received<T>> {
        self.receiver.try_recv().ok()
    }

    /// How many messages are waiting.
    pub fn len(&self) -> usize {
        self.receiver.len()
    }

    /// Whether no message is waiting.
    pub fn is_empty(&self) -> bool {
        self.receiver.is_empty()
    }
}

/// A callback subscription ([`Station::on`]). Dropping it unsubscribes.
#[derive(Debug)]
#[must_use = "dropping a listener unsubscribes it"]
pub struct Listener {
    pub(super) _declarations: Vec<Declaration>,
}

/// Stations coming and going ([`Station::watch_presence`]). Dropping it stops watching.
#[derive(Debug)]
pub struct PresenceWatch {
    pub(super) receiver: mpsc::UnboundedReceiver<PresenceChange>,
    pub(super) _declaration: Declaration,
}

impl PresenceWatch {
    /// The next change; `None` only if the transport went away.
    pub async fn recv(&mut self) -> Option<PresenceChange> {
        self.receiver.recv().await
    }

    /// The next change if one is waiting.
    pub fn try_recv(&mut self) -> Option<PresenceChange> {
        self.receiver.try_recv().ok()
    }
}
