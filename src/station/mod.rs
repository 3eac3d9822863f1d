//! A station on a transport: one robot, beacon or monitor.
//!
//! A [`Station`] publishes messages on the keys their own fields give (docs/keys.md), with
//! the quality of service of their kind, encoded by the station's codec; and hands out
//! typed subscriptions that yield each message with its sender, topic and receive time.
//! What a subscription receives has passed the checks of [`crate::receive`]: a sample that
//! fails is counted in [`StationStats`], logged (the 1st, 2nd, 4th, 8th... of each reason,
//! so a hostile peer cannot flood the log), and never passed on.
//!
//! ```no_run
//! # async fn run() -> Result<(), Box<dyn std::error::Error>> {
//! use coop::prelude::*;
//!
//! let station = Station::builder("bahnes", StationId(7))
//!     .zenoh(ZenohConfig::default()) // a peer on the LAN
//!     .build()
//!     .await?;
//! let mut cams = station.subscribe::<Cam>(Scope::Site)?;
//! while let Some(cam) = cams.recv().await {
//!     println!("station {} is at {:?}", cam.sender, cam.message.current_position.point());
//! }
//! # Ok(())
//! # }
//! ```

mod builder;
pub mod receive;
mod stats;
mod subscription;

use std::cell::Cell;
use std::collections::HashMap;
use std::sync::{Arc, Mutex, OnceLock};

use coop_codecs::{Codec, CodecId};
use coop_core::codes::StationType;
use coop_core::ids::StationId;
use coop_core::keys::{KeyError, Scope, Selection, Site, Tiling, Topic};
use coop_core::message::{Message, MessageType};
use coop_core::units::Timestamp;
use coop_security::{MessageSigner, SIGNED_CONTENT_TYPE, Verifier};
use coop_transport::{Declaration, PresenceEvent, Publisher, QosClass, Transport, TransportError};
use tokio::sync::mpsc;

pub use builder::StationBuilder;
use stats::Counters;
pub use stats::StationStats;
use subscription::Handed;
pub use subscription::{Listener, PresenceChange, PresenceWatch, Received, Subscription};

use receive::{ReceiveError, Reception, refuse};

/// How many received messages a subscription holds for a reader that is behind; more are
/// dropped and counted ([`StationStats::overflowed`]).
pub const DEFAULT_QUEUE_CAPACITY: usize = 4096;

/// Why a station cannot be built or subscribe.
#[derive(Debug, thiserror::Error)]
pub enum StationError {
    /// The site name is not valid.
    #[error("site: {0}")]
    Site(#[from] KeyError),
    /// This build leaves the codec out.
    #[error("this build has no {0} codec")]
    NoCodec(CodecId),
    /// No transport was given and this build has no Zenoh.
    #[error("no transport: give one, or build coop with the `zenoh` feature")]
    NoTransport,
    /// The selection can hold no message (e.g. CAMs at an intersection).
    #[error("{0:?} selects no message")]
    EmptySelection(Selection),
    /// The transport failed.
    #[error("transport: {0}")]
    Transport(#[from] TransportError),
    /// The roster is of another site than the station.
    #[error("the roster is of site {roster:?}, the station of site {station:?}")]
    RosterSite {
        /// The roster's site.
        roster: String,
        /// The station's site.
        station: String,
    },
    /// The station is not on the roster: every other station would refuse it.
    #[error("station {0} is not on the roster")]
    NotOnRoster(StationId),
    /// The roster holds another key for the station than the one it signs with.
    #[error(
        "the public key of station {0}'s signing key is neither its key on the roster nor its next key"
    )]
    KeyMismatch(StationId),
    /// A TLS file cannot be read.
    #[error("{}: {reason}", file.display())]
    TlsFile {
        /// The file.
        file: std::path::PathBuf,
        /// Why it cannot be read.
        reason: String,
    },
    /// The station's certificate is not one its peers would take from it.
    #[error("certificate {}: {reason}", file.display())]
    Certificate {
        /// The station's certificate file.
        file: std::path::PathBuf,
        /// What is wrong with it.
        reason: coop_security::certificates::CertificateError,
    },
}

/// Why a message was not published.
#[derive(Debug, thiserror::Error)]
pub enum PublishError {
    /// A station publishes only its own messages.
    #[error("station {station} cannot publish a message of station {message}")]
    NotOwnMessage {
        /// This station.
        station: StationId,
        /// The station the message names.
        message: StationId,
    },
    /// The transport failed.
    #[error("transport: {0}")]
    Transport(#[from] TransportError),
    /// The station verifies signatures but has no key to sign with: what it sent would
    /// be refused by every secure station.
    #[error("this station has no signing key: it only listens")]
    NoSigningKey,
}

/// One station on a transport. Cheap to clone; the clones are the same station.
#[derive(Clone)]
pub struct Station {
    inner: Arc<Inner>,
}

struct Inner {
    site: Site,
    station_id: StationId,
    station_type: StationType,
    codec: &'static dyn Codec,
    transport: Arc<dyn Transport>,
    #[cfg(feature = "zenoh")]
    zenoh: Option<Arc<coop_transport::zenoh::ZenohTransport>>,
    counters: Arc<Counters>,
    presence: Mutex<Option<Declaration>>,
    /// Found on every publish of an MCM, ACK_MCM, DENM or tiled message: hashed with
    /// foldhash rather than SipHash, for speed (the topics are the station's own, so
    /// nobody can pick them to collide).
    publishers: Mutex<HashMap<Topic, Arc<dyn Publisher>, foldhash::fast::FixedState>>,
    /// The publishers of the station's own CAM and CPM keys (untiled), which it publishes
    /// on again and again: found without the map's lock and used without counting a
    /// reference, which took four atomic operations a message.
    steady: [OnceLock<Box<dyn Publisher>>; 2],
    queue_capacity: usize,
    hear_own: bool,
    tiling: Option<Tiling>,
    /// With security: signs what it publishes.
    signer: Option<Mutex<MessageSigner>>,
    /// With security: the verifier each subscription starts from (each checks replays of
    /// the copies it is handed on its own).
    verifier: Option<Verifier>,
}

/// Publishers a station keeps declared in its map: its MCM and ACK keys, the tiles' CAM and
/// CPM keys, and recent DENMs (its untiled CAM and CPM keys are kept apart, in `steady`).
const MAX_PUBLISHERS: usize = 64;

thread_local! {
    /// The buffer a thread encodes the messages it publishes into, kept for its next one:
    /// a transport copies what it sends, so a publish allocates only what the transport
    /// keeps (one allocation a CAM on Zenoh, where encoding into a new `Vec` made two).
    static ENCODED: Cell<Vec<u8>> = const { Cell::new(Vec::new()) };
}

/// The largest buffer [`ENCODED`] keeps: a rare large CPM's is given back rather than held
/// by the thread for good.
const KEPT_ENCODING_CAPACITY: usize = 16 * 1024;

impl std::fmt::Debug for Station {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Station")
            .field("site", &self.inner.site)
            .field("station_id", &self.inner.station_id)
            .field("codec", &self.inner.codec.id())
            .finish()
    }
}

impl Station {
    /// A builder for station `station_id` on site `site`. On Zenoh, install a `tracing`
    /// subscriber first (`coop::logging::try_init` with feature `logging`, or the
    /// application's own): without one, Zenoh's spans cost every sample
    /// (docs/architecture.md, "Logging").
    pub fn builder(site: &str, station_id: StationId) -> StationBuilder {
        StationBuilder::new(site, station_id)
    }

    /// The site.
    pub fn site(&self) -> &Site {
        &self.inner.site
    }

    /// This station's id.
    pub fn id(&self) -> StationId {
        self.inner.station_id
    }

    /// This station's kind.
    pub fn station_type(&self) -> StationType {
        self.inner.station_type
    }

    /// The codec it publishes with.
    pub fn codec(&self) -> CodecId {
        self.inner.codec.id()
    }

    /// The transport it runs on.
    pub fn transport(&self) -> &Arc<dyn Transport> {
        &self.inner.transport
    }

    /// Counts of its traffic so far.
    pub fn stats(&self) -> StationStats {
        self.inner.counters.snapshot()
    }

    /// Publishes one of this station's messages on its key; returns the size of its
    /// encoding, in bytes.
    pub fn publish(&self, message: &Message) -> Result<usize, PublishError> {
        let inner = &*self.inner;
        if message.station_id() != inner.station_id {
            return Err(PublishError::NotOwnMessage {
                station: inner.station_id,
                message: message.station_id(),
            });
        }
        if inner.verifier.is_some() && inner.signer.is_none() {
            return Err(PublishError::NoSigningKey);
        }
        let topic = Topic::of_tiled(message, inner.tiling);
        let qos = QosClass::of(message.kind());
        let kept;
        let publisher: &dyn Publisher = match topic {
            Topic::Cam { .. } => self.steady_publisher(&inner.steady[0], topic, qos)?,
            Topic::Cpm { .. } => self.steady_publisher(&inner.steady[1], topic, qos)?,
            _ => {
                kept = self.publisher(topic, qos)?;
                kept.as_ref()
            }
        };
        // A publish from inside this one's put (a local subscriber's callback publishing in
        // turn) finds the buffer taken and starts one of its own, as does one from a
        // destructor run after the thread's own.
        let mut encoded = ENCODED.try_with(Cell::take).unwrap_or_default();
        encoded.clear();
        inner.codec.encode_into(message, &mut encoded);
        let put = match &inner.signer {
            None => publisher.put(&encoded).map(|()| encoded.len()),
            Some(signer) => {
                let now = Timestamp::from_duration(inner.transport.now());
                let mut signer = signer
                    .lock()
                    .unwrap_or_else(|poisoned| poisoned.into_inner());
                let sealed = signer.sign(now, inner.codec.id(), &encoded);
                publisher.put(&sealed).map(|()| sealed.len())
            }
        };
        if encoded.capacity() <= KEPT_ENCODING_CAPACITY {
            // Dropped instead where the thread's buffer is gone.
            let _ = ENCODED.try_with(|kept| kept.set(encoded));
        }
        let size = put?;
        inner.counters.count_published();
        Ok(size)
    }

    /// The publisher of a topic, declared the first time. The lock is not held while
    /// publishing: a local subscriber's callback may publish in turn.
    fn publisher(&self, topic: Topic, qos: QosClass) -> Result<Arc<dyn Publisher>, TransportError> {
        let mut publishers = self
            .inner
            .publishers
            .lock()
            .unwrap_or_else(|poisoned| poisoned.into_inner());
        if let Some(publisher) = publishers.get(&topic) {
            return Ok(Arc::clone(publisher));
        }
        if publishers.len() >= MAX_PUBLISHERS {
            publishers.clear(); // DENM adds a topic per event: start over rather than grow
        }
        let publisher: Arc<dyn Publisher> = Arc::from(self.declare_publisher(topic, qos)?);
        publishers.insert(topic, Arc::clone(&publisher));
        Ok(publisher)
    }

    /// The publisher kept in `slot`, declared the first time. Two threads that find it
    /// empty both declare one; the first to finish is kept, the other dropped.
    #[inline]
    fn steady_publisher<'a>(
        &self,
        slot: &'a OnceLock<Box<dyn Publisher>>,
        topic: Topic,
        qos: QosClass,
    ) -> Result<&'a dyn Publisher, TransportError> {
        if let Some(publisher) = slot.get() {
            return Ok(publisher.as_ref());
        }
        let declared = self.declare_publisher(topic, qos)?;
        Ok(slot.get_or_init(|| declared).as_ref())
    }

    /// A topic's first publish: out of the way of the rest.
    #[cold]
    fn declare_publisher(
        &self,
        topic: Topic,
        qos: QosClass,
    ) -> Result<Box<dyn Publisher>, TransportError> {
        let inner = &*self.inner;
        let encoding = match inner.signer {
            Some(_) => SIGNED_CONTENT_TYPE,
            None => inner.codec.id().content_type(),
        };
        inner
            .transport
            .declare_publisher(&topic.key(&inner.site), encoding, qos)
    }

    /// Whether anyone would now receive a message on `topic` (Zenoh peers learn of each
    /// other's subscriptions a few milliseconds after connecting).
    pub fn has_subscribers(&self, topic: &Topic) -> Result<bool, StationError> {
        Ok(self
            .inner
            .transport
            .has_subscribers(&topic.key(&self.inner.site))?)
    }

    /// Messages of type `T` in `scope`, as a queue to read.
    pub fn subscribe<T: MessageType + Send + 'static>(
        &self,
        scope: Scope,
    ) -> Result<Subscription<T>, StationError> {
        self.queue(&[Selection::of(T::KIND, scope)], |m| {
            T::try_from_message(m).ok()
        })
    }

    /// Messages of any kind a selection covers, as a queue to read.
    pub fn subscribe_all(
        &self,
        selection: Selection,
    ) -> Result<Subscription<Message>, StationError> {
        self.queue(&[selection], Some)
    }

    /// Messages of any kind any of `selections` covers, as one queue to read: a robot's
    /// neighbourhood (the tiles round it, the intersections ahead, the site's alerts). A
    /// message two selections cover arrives twice.
    pub fn subscribe_many(
        &self,
        selections: &[Selection],
    ) -> Result<Subscription<Message>, StationError> {
        self.queue(selections, Some)
    }

    /// Calls `callback` for each message of type `T` in `scope`, on the transport's thread:
    /// no queue, no task switch; the callback must return quickly.
    pub fn on<T, F>(&self, scope: Scope, callback: F) -> Result<Listener, StationError>
    where
        T: MessageType + Send + 'static,
        F: Fn(Received<T>) + Send + Sync + 'static,
    {
        let declarations = self.listen(
            &[Selection::of(T::KIND, scope)],
            |m| T::try_from_message(m).ok(),
            || true,
            move |received| {
                callback(received);
                Handed::Taken
            },
        )?;
        Ok(Listener {
            _declarations: declarations,
        })
    }

    /// Calls `callback` for each message any of `selections` covers, on the transport's
    /// thread, as [`on`](Self::on) does for one kind.
    pub fn on_many<F>(
        &self,
        selections: &[Selection],
        callback: F,
    ) -> Result<Listener, StationError>
    where
        F: Fn(Received<Message>) + Send + Sync + 'static,
    {
        let declarations = self.listen(
            selections,
            Some,
            || true,
            move |received| {
                callback(received);
                Handed::Taken
            },
        )?;
        Ok(Listener {
            _declarations: declarations,
        })
    }

    fn queue<T: Send + 'static>(
        &self,
        selections: &[Selection],
        convert: impl Fn(Message) -> Option<T> + Send + Sync + 'static,
    ) -> Result<Subscription<T>, StationError> {
        let (sender, receiver) = mpsc::channel(self.inner.queue_capacity);
        let room = sender.clone();
        let declarations = self.listen(
            selections,
            convert,
            move || room.capacity() > 0,
            move |received| match sender.try_send(received) {
                Ok(()) => Handed::Taken,
                Err(mpsc::error::TrySendError::Full(_)) => Handed::Full,
                Err(mpsc::error::TrySendError::Closed(_)) => Handed::ReaderGone,
            },
        )?;
        Ok(Subscription {
            receiver,
            _declarations: declarations,
        })
    }

    /// Subscribes to every key expression of the selections with one handler that checks
    /// and decodes each sample and gives it to `sink` ([`crate::receive`]). While `room`
    /// says the sink is full, samples are dropped (and counted) before they are decoded: a
    /// reader that is behind must not cost the transport's thread, which other traffic
    /// shares, a decode per sample it will not take.
    fn listen<T: Send + 'static>(
        &self,
        selections: &[Selection],
        convert: impl Fn(Message) -> Option<T> + Send + Sync + 'static,
        room: impl Fn() -> bool + Send + Sync + 'static,
        sink: impl Fn(Received<T>) -> Handed + Send + Sync + 'static,
    ) -> Result<Vec<Declaration>, StationError> {
        let mut exprs = Vec::new();
        for selection in selections {
            let of_one = selection.key_exprs(&self.inner.site);
            if of_one.is_empty() {
                return Err(StationError::EmptySelection(*selection));
            }
            exprs.extend(of_one);
        }
        let inner = &*self.inner;
        let reception = Arc::new(Reception {
            station: inner.station_id,
            hear_own: inner.hear_own,
            counters: Arc::clone(&inner.counters),
            transport: Arc::downgrade(&inner.transport),
            convert,
            room,
            sink,
        });
        exprs
            .iter()
            .map(|expr| {
                let handler = reception.handler(expr, inner.verifier.clone());
                Ok(inner.transport.subscribe(expr, handler)?)
            })
            .collect()
    }

    /// The stations of the site coming and going: first those present now, then each
    /// change. A station may be reported present twice (after reconnections).
    pub fn watch_presence(&self) -> Result<PresenceWatch, StationError> {
        let (sender, receiver) = mpsc::unbounded_channel();
        let counters = Arc::clone(&self.inner.counters);
        let station = self.inner.station_id;
        let declaration = self.inner.transport.watch_presence(
            &Selection::presence_key_expr(&self.inner.site),
            Arc::new(
                move |event: PresenceEvent<'_>| match Topic::parse(event.key) {
                    Ok((
                        _,
                        Topic::Alive {
                            station_type,
                            station: seen,
                        },
                    )) => {
                        let _ = sender.send(PresenceChange {
                            station: seen,
                            station_type,
                            alive: event.alive,
                        });
                    }
                    Ok(_) => {}
                    Err(error) => refuse(&counters, station, event.key, &ReceiveError::Key(error)),
                },
            ),
        )?;
        Ok(PresenceWatch {
            receiver,
            _declaration: declaration,
        })
    }

    /// Withdraws the presence token and, on a Zenoh session the station opened, closes it
    /// so that peers see the station leave at once.
    pub async fn close(self) -> Result<(), StationError> {
        let presence = self
            .inner
            .presence
            .lock()
            .unwrap_or_else(|poisoned| poisoned.into_inner())
            .take();
        drop(presence);
        #[cfg(feature = "zenoh")]
        if let Some(session) = &self.inner.zenoh {
            session.close().await?;
        }
        Ok(())
    }
}
