//! The station runtime: one robot, beacon or monitor on a transport.
//!
//! A [`Station`] publishes messages on the keys their own fields give (DESIGN §4), with the
//! quality of service of their kind, encoded by the station's codec; and hands out typed
//! subscriptions that yield each message with its sender, topic and receive time. What a
//! subscription receives has passed the checks of [`crate::receive`]: a sample that fails
//! is counted in [`StationStats`], logged (the 1st, 2nd, 4th, 8th... of each reason, so a
//! hostile peer cannot flood the log), and never passed on.
//!
//! ```no_run
//! # async fn run() -> Result<(), Box<dyn std::error::Error>> {
//! use coop::ids::StationId;
//! use coop::keys::Scope;
//! use coop::station::Station;
//! use coop::transport::zenoh::ZenohConfig;
//! use coop::Cam;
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

use std::cell::Cell;
use std::collections::HashMap;
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::{Arc, Mutex, OnceLock};
use std::time::Duration;

use coop_codecs::{Codec, CodecId};
use coop_core::codes::StationType;
use coop_core::ids::StationId;
use coop_core::keys::{KeyError, Scope, Selection, Site, Tiling, Topic};
use coop_core::message::{Message, MessageType};
use coop_core::units::Timestamp;
#[cfg(feature = "zenoh")]
use coop_security::certificates::Subject;
use coop_security::{Freshness, MessageSigner, Roster, SIGNED_CONTENT_TYPE, SigningKey, Verifier};
use coop_transport::{
    Declaration, Delivery, Handler, PresenceEvent, Publisher, QosClass, Transport, TransportError,
};
use tokio::sync::mpsc;

use crate::receive::{ReceiveError, SampleKeys, decode_for, decode_signed};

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

/// End-to-end security of a station (docs/security.md): it signs everything it publishes
/// with its key, and hears only messages signed by stations of the roster.
#[derive(Debug, Clone)]
pub struct Security {
    /// The station's Ed25519 key; `None` for a station that only listens (a monitor),
    /// which then cannot publish.
    pub signing_key: Option<SigningKey>,
    /// The site's stations and their keys (shared: every station of a simulated site
    /// holds the same).
    pub roster: Arc<Roster>,
    /// How fresh each kind of message must be.
    pub freshness: Freshness,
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

/// Counts of a station's traffic since it was built.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct StationStats {
    /// Messages published.
    pub published: u64,
    /// Messages handed to subscriptions (once per subscription; so are the counts below).
    pub received: u64,
    /// The station's own messages, which it does not hear (unless `hear_own`).
    pub own: u64,
    /// Samples on keys that are no coop message key.
    pub bad_key: u64,
    /// Samples in an encoding that is no codec of this build.
    pub unknown_encoding: u64,
    /// Samples whose bytes are not one valid message of the key's kind.
    pub undecodable: u64,
    /// Messages on another station's key, or on a key their fields do not give.
    pub wrong_topic: u64,
    /// Messages dropped because a subscription's reader was too far behind.
    pub overflowed: u64,
    /// Unsigned samples, refused by a station that verifies signatures.
    pub unsigned: u64,
    /// Signed samples that failed verification (the log says why).
    pub unverified: u64,
}

impl StationStats {
    /// Every sample refused as bad input.
    pub fn rejected(&self) -> u64 {
        self.bad_key
            + self.unknown_encoding
            + self.undecodable
            + self.wrong_topic
            + self.unsigned
            + self.unverified
    }
}

#[derive(Default)]
struct Counters {
    /// Bumped by the threads that publish, the rest by those that receive: on lines of its
    /// own, or two cores would pass one line back and forth on every message.
    published: OwnCacheLines<AtomicU64>,
    received: AtomicU64,
    own: AtomicU64,
    bad_key: AtomicU64,
    unknown_encoding: AtomicU64,
    undecodable: AtomicU64,
    wrong_topic: AtomicU64,
    overflowed: AtomicU64,
    unsigned: AtomicU64,
    unverified: AtomicU64,
}

/// A value alone on its cache lines. 128 bytes, not 64: Intel's cores fetch lines in
/// adjacent pairs, and Apple's lines are 128 bytes long.
#[derive(Default)]
#[repr(align(128))]
struct OwnCacheLines<T>(T);

impl<T> std::ops::Deref for OwnCacheLines<T> {
    type Target = T;

    fn deref(&self) -> &T {
        &self.0
    }
}

/// Adds one; returns whether this count deserves a log line (1, 2, 4, 8, ...).
fn bump(counter: &AtomicU64) -> bool {
    (counter.fetch_add(1, Ordering::Relaxed) + 1).is_power_of_two()
}

impl Counters {
    fn snapshot(&self) -> StationStats {
        let get = |c: &AtomicU64| c.load(Ordering::Relaxed);
        StationStats {
            published: get(&self.published),
            received: get(&self.received),
            own: get(&self.own),
            bad_key: get(&self.bad_key),
            unknown_encoding: get(&self.unknown_encoding),
            undecodable: get(&self.undecodable),
            wrong_topic: get(&self.wrong_topic),
            overflowed: get(&self.overflowed),
            unsigned: get(&self.unsigned),
            unverified: get(&self.unverified),
        }
    }

    /// Counts a refused sample and logs it now and then.
    fn refuse(&self, station: StationId, key: &str, error: &ReceiveError) {
        let counter = match error {
            ReceiveError::Key(_) | ReceiveError::PresenceKey(_) => &self.bad_key,
            ReceiveError::UnknownEncoding(_) | ReceiveError::CodecNotBuilt(_) => {
                &self.unknown_encoding
            }
            ReceiveError::Decode(_) => &self.undecodable,
            ReceiveError::WrongSender { .. } | ReceiveError::TopicMismatch { .. } => {
                &self.wrong_topic
            }
            ReceiveError::Unsigned(_) => &self.unsigned,
            ReceiveError::Verify(_) => &self.unverified,
        };
        if bump(counter) {
            let total = counter.load(Ordering::Relaxed);
            tracing::warn!(%station, key, %error, total, "refused a received sample");
        }
    }
}

/// Builds a [`Station`].
pub struct StationBuilder {
    site: String,
    station_id: StationId,
    station_type: StationType,
    codec: CodecId,
    transport: Option<Arc<dyn Transport>>,
    #[cfg(feature = "zenoh")]
    zenoh: Option<coop_transport::zenoh::ZenohConfig>,
    queue_capacity: usize,
    hear_own: bool,
    announce: bool,
    tiling: Option<Tiling>,
    security: Option<Security>,
}

impl StationBuilder {
    /// The station's kind (default: an IAV).
    pub fn station_type(mut self, station_type: StationType) -> Self {
        self.station_type = station_type;
        self
    }

    /// The codec it publishes with (default: UPER when built in, else the first built in).
    /// It receives every codec of the build whatever this is.
    pub fn codec(mut self, codec: CodecId) -> Self {
        self.codec = codec;
        self
    }

    /// Runs on this transport (a memory bus endpoint, a Zenoh session of yours, ...).
    pub fn transport(mut self, transport: Arc<dyn Transport>) -> Self {
        self.transport = Some(transport);
        self
    }

    /// Opens a Zenoh session of this configuration when built (the default is a peer with
    /// Zenoh's default configuration: multicast discovery on the LAN). A transport given
    /// with [`transport`](Self::transport) takes precedence.
    #[cfg(feature = "zenoh")]
    pub fn zenoh(mut self, config: coop_transport::zenoh::ZenohConfig) -> Self {
        self.zenoh = Some(config);
        self
    }

    /// How many messages each subscription holds for its reader (default
    /// [`DEFAULT_QUEUE_CAPACITY`]).
    pub fn queue_capacity(mut self, capacity: usize) -> Self {
        self.queue_capacity = capacity.max(1);
        self
    }

    /// Whether subscriptions also yield the station's own messages (default: no).
    pub fn hear_own(mut self, hear_own: bool) -> Self {
        self.hear_own = hear_own;
        self
    }

    /// Publishes CAM and CPM under the tile of the sender's position (default: `None`,
    /// under the station's key), so that robots can listen to their neighbourhood only
    /// ([`Scope::Tile`], docs/keys.md). Every station of a site should use the same tiling;
    /// site-wide subscribers hear both.
    pub fn tiling(mut self, tiling: Option<Tiling>) -> Self {
        self.tiling = tiling;
        self
    }

    /// Signs what the station publishes and refuses what is not signed by a station of
    /// the roster (default: `None`, neither). Building fails if the roster is of another
    /// site or does not hold this station with its key: a station set up to be secure
    /// never runs otherwise.
    pub fn security(mut self, security: Option<Security>) -> Self {
        self.security = security;
        self
    }

    /// Whether the station announces itself with a presence token (default: yes). A
    /// monitor that only listens may stay unseen.
    pub fn announce(mut self, announce: bool) -> Self {
        self.announce = announce;
        self
    }

    /// Opens the transport if needed and announces the station.
    pub async fn build(self) -> Result<Station, StationError> {
        let site = Site::new(&self.site)?;
        let codec = self
            .codec
            .codec()
            .ok_or(StationError::NoCodec(self.codec))?;
        // Before the network is joined: a station set up to be secure never runs otherwise.
        if let Some(security) = &self.security {
            check_roster(security, site.as_str(), self.station_id)?;
        }
        #[cfg(feature = "zenoh")]
        if self.transport.is_none()
            && let Some(tls) = self.zenoh.as_ref().and_then(|config| config.tls.as_ref())
        {
            let subject = Subject::Station(self.station_id);
            check_certificate(
                tls,
                site.as_str(),
                Some(&subject),
                std::time::SystemTime::now(),
            )?;
        }
        #[cfg(feature = "zenoh")]
        let mut zenoh = None;
        let transport = match self.transport {
            Some(transport) => transport,
            #[cfg(feature = "zenoh")]
            None => {
                let config = self.zenoh.unwrap_or_default();
                let session = Arc::new(coop_transport::zenoh::ZenohTransport::open(&config).await?);
                zenoh = Some(Arc::clone(&session));
                session
            }
            #[cfg(not(feature = "zenoh"))]
            None => return Err(StationError::NoTransport),
        };
        let (signer, verifier) = match self.security {
            Some(security) => {
                let now = Timestamp::from_duration(transport.now());
                let signer = security
                    .signing_key
                    .map(|key| Mutex::new(MessageSigner::new(self.station_id, key, now)));
                let verifier = Verifier::new(security.roster, security.freshness, now);
                (signer, Some(verifier))
            }
            None => (None, None),
        };
        let presence = if self.announce {
            let key = Topic::alive(self.station_type, self.station_id).key(&site);
            Some(transport.declare_presence(&key)?)
        } else {
            None
        };
        Ok(Station {
            inner: Arc::new(Inner {
                site,
                station_id: self.station_id,
                station_type: self.station_type,
                codec,
                transport,
                #[cfg(feature = "zenoh")]
                zenoh,
                counters: Arc::default(),
                presence: Mutex::new(presence),
                publishers: Mutex::default(),
                steady: Default::default(),
                queue_capacity: self.queue_capacity,
                hear_own: self.hear_own,
                tiling: self.tiling,
                signer,
                verifier,
            }),
        })
    }
}

/// The message of a sample whose key gave `topic`: with a `verifier`, only from a signed
/// envelope that passes it, checked before anything is decoded.
#[inline]
fn open_sample(
    topic: Topic,
    delivery: &Delivery<'_>,
    verifier: Option<&Mutex<Verifier>>,
) -> Result<crate::receive::Decoded, ReceiveError> {
    let Some(verifier) = verifier else {
        return decode_for(topic, delivery.encoding, delivery.payload);
    };
    let mut verifier = verifier
        .lock()
        .unwrap_or_else(|poisoned| poisoned.into_inner());
    let now = Timestamp::from_duration(delivery.received_at);
    decode_signed(
        &mut verifier,
        now,
        topic,
        delivery.encoding,
        delivery.payload,
    )
}

/// Refuses a security set-up under which every other station would refuse this one.
fn check_roster(security: &Security, site: &str, station: StationId) -> Result<(), StationError> {
    let roster = &security.roster;
    if roster.site() != site {
        return Err(StationError::RosterSite {
            roster: roster.site().to_owned(),
            station: site.to_owned(),
        });
    }
    let Some(key) = &security.signing_key else {
        return Ok(()); // a listener signs nothing: it need not be on the roster
    };
    if roster.key_of(station).is_none() {
        return Err(StationError::NotOnRoster(station));
    }
    // Its current key, or the one it rotates to.
    let own = key.verifying_key();
    if !roster.keys_of(station).any(|listed| *listed == own) {
        return Err(StationError::KeyMismatch(station));
    }
    Ok(())
}

/// Checks the station's TLS files before it opens a link: its certificate is `subject`'s
/// (or any station's or router's of the site, for `None`), signed by the site's CA, valid
/// at `now`, and its key is the certificate's. Peers would refuse a wrong file one link at
/// a time; this refuses it at start-up, with the file and the reason.
#[cfg(feature = "zenoh")]
pub fn check_certificate(
    tls: &coop_transport::zenoh::Tls,
    site: &str,
    subject: Option<&Subject>,
    now: std::time::SystemTime,
) -> Result<(), StationError> {
    let read = |file: &std::path::Path| {
        std::fs::read_to_string(file).map_err(|e| StationError::TlsFile {
            file: file.to_owned(),
            reason: e.to_string(),
        })
    };
    let (certificate, key, ca) = (
        read(&tls.certificate)?,
        read(&tls.private_key)?,
        read(&tls.ca)?,
    );
    coop_security::certificates::check_own_certificate(&certificate, &key, &ca, site, subject, now)
        .map_err(|reason| StationError::Certificate {
            file: tls.certificate.clone(),
            reason,
        })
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
    publishers: Mutex<HashMap<Topic, Arc<dyn Publisher>, TopicHash>>,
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
    /// subscriber first ([`crate::logging::try_init`] or the application's own): without
    /// one, Zenoh's spans cost every sample (see [`crate::logging`]).
    pub fn builder(site: &str, station_id: StationId) -> StationBuilder {
        let codec = CodecId::ALL
            .into_iter()
            .find(|id| id.codec().is_some())
            .unwrap_or(CodecId::Uper);
        StationBuilder {
            site: site.to_owned(),
            station_id,
            station_type: StationType::Iav,
            codec,
            transport: None,
            #[cfg(feature = "zenoh")]
            zenoh: None,
            queue_capacity: DEFAULT_QUEUE_CAPACITY,
            hear_own: false,
            announce: true,
            tiling: None,
            security: None,
        }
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
        inner.counters.published.fetch_add(1, Ordering::Relaxed);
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
    /// and decodes each sample and gives it to `sink`. While `room` says the sink is full,
    /// samples are dropped (and counted) before they are decoded: a reader that is behind
    /// must not cost the transport's thread, which other traffic shares, a decode per
    /// sample it will not take.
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
        let counters = Arc::clone(&self.inner.counters);
        let station = self.inner.station_id;
        let hear_own = self.inner.hear_own;
        // The delivery is lent, not moved: moved, it was copied whole from the transport's
        // stack right after the transport wrote it field by field, and the CPU cannot
        // forward those writes to the copy's wider reads: a stall on every sample
        // (BENCHMARKS.md).
        let process = Arc::new(
            move |delivery: &Delivery<'_>,
                  keys: &SampleKeys,
                  verifier: Option<&Mutex<Verifier>>| {
                let topic = match keys.topic(delivery.key) {
                    Ok(topic) => topic,
                    Err(error) => return counters.refuse(station, delivery.key, &error),
                };
                let sender = topic.publisher();
                if sender == station && !hear_own {
                    // Zenoh hands a session its own messages; they need no decoding.
                    counters.own.fetch_add(1, Ordering::Relaxed);
                    return;
                }
                if !room() {
                    if bump(&counters.overflowed) {
                        tracing::warn!(%station, key = delivery.key, "a subscription's reader is behind: dropped");
                    }
                    return;
                }
                let decoded = match open_sample(topic, delivery, verifier) {
                    Ok(decoded) => decoded,
                    Err(error) => return counters.refuse(station, delivery.key, &error),
                };
                // The key expression already chose the kind; the conversion cannot fail.
                let Some(message) = convert(decoded.message) else {
                    return;
                };
                let received = Received {
                    message,
                    sender,
                    topic: decoded.topic,
                    codec: decoded.codec,
                    received_at: delivery.received_at,
                };
                match sink(received) {
                    Handed::Taken => {
                        counters.received.fetch_add(1, Ordering::Relaxed);
                    }
                    Handed::Full => {
                        if bump(&counters.overflowed) {
                            tracing::warn!(%station, key = delivery.key, "a subscription's reader is behind: dropped");
                        }
                    }
                    // Nothing to do until the subscription's declarations are dropped.
                    Handed::ReaderGone => {}
                }
            },
        );
        exprs
            .iter()
            .map(|expr| {
                // Each subscription is handed its own copy of a sample, so each checks
                // replays on its own: a copy for another is no replay.
                let verifier = self.inner.verifier.clone().map(Mutex::new);
                let keys = SampleKeys::of_subscription(expr);
                let process = Arc::clone(&process);
                let handler: Handler = Arc::new(move |delivery: Delivery<'_>| {
                    process(&delivery, &keys, verifier.as_ref());
                });
                Ok(self.inner.transport.subscribe(expr, handler)?)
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
                    Err(error) => counters.refuse(station, event.key, &ReceiveError::Key(error)),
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

/// What became of a message handed to a subscription.
enum Handed {
    Taken,
    /// The queue was full: dropped.
    Full,
    /// The queue's reader is gone.
    ReaderGone,
}

/// A queue of received messages of one selection. Dropping it unsubscribes.
#[derive(Debug)]
pub struct Subscription<T> {
    receiver: mpsc::Receiver<Received<T>>,
    _declarations: Vec<Declaration>,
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
    _declarations: Vec<Declaration>,
}

/// Stations coming and going ([`Station::watch_presence`]). Dropping it stops watching.
#[derive(Debug)]
pub struct PresenceWatch {
    receiver: mpsc::UnboundedReceiver<PresenceChange>,
    _declaration: Declaration,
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

/// A hasher for the publisher of each topic, looked up on every publish: a multiply and a
/// rotate per word (the Fx hash of rustc), where the standard SipHash took 4 % of the
/// publishing thread's time (a profile of `coop-bench pubsub`). The topics are this
/// station's own, so nobody can pick them to collide.
#[derive(Debug, Clone, Copy, Default)]
struct TopicHash;

impl std::hash::BuildHasher for TopicHash {
    type Hasher = TopicHasher;

    fn build_hasher(&self) -> TopicHasher {
        TopicHasher(0)
    }
}

struct TopicHasher(u64);

impl std::hash::Hasher for TopicHasher {
    fn finish(&self) -> u64 {
        self.0
    }

    fn write(&mut self, bytes: &[u8]) {
        for &byte in bytes {
            self.write_u64(u64::from(byte));
        }
    }

    fn write_u64(&mut self, word: u64) {
        self.0 = (self.0.rotate_left(5) ^ word).wrapping_mul(0x51_7c_c1_b7_27_22_0a_95);
    }

    fn write_u8(&mut self, i: u8) {
        self.write_u64(u64::from(i));
    }

    fn write_u16(&mut self, i: u16) {
        self.write_u64(u64::from(i));
    }

    fn write_u32(&mut self, i: u32) {
        self.write_u64(u64::from(i));
    }

    fn write_usize(&mut self, i: usize) {
        self.write_u64(i as u64);
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::mem::{align_of, offset_of, size_of};

    /// The 128-byte block of `Counters` that a field starts in.
    fn block(offset: usize) -> usize {
        offset / 128
    }

    #[test]
    fn the_publishing_count_shares_no_cache_line_with_the_receiving_ones() {
        assert_eq!(align_of::<Counters>(), 128);
        let published = offset_of!(Counters, published);
        assert_eq!(published % 128, 0);
        assert_eq!(size_of::<OwnCacheLines<AtomicU64>>(), 128);
        let receiving = [
            offset_of!(Counters, received),
            offset_of!(Counters, own),
            offset_of!(Counters, bad_key),
            offset_of!(Counters, unknown_encoding),
            offset_of!(Counters, undecodable),
            offset_of!(Counters, wrong_topic),
            offset_of!(Counters, overflowed),
            offset_of!(Counters, unsigned),
            offset_of!(Counters, unverified),
        ];
        for offset in receiving {
            assert_ne!(block(offset), block(published), "at {offset}");
            assert_ne!(block(offset + 7), block(published), "at {offset}");
        }
        // Nothing else lies in the blocks of an allocation aligned to them.
        assert_eq!(size_of::<Counters>() % 128, 0);
    }
}
