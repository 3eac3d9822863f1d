//! The bridge: a site's messages mirrored to ROS 2 topics as rmw_zenoh lays them out, and,
//! when asked, what ROS 2 nodes publish on those topics forwarded to the site.

use std::collections::HashSet;
use std::sync::atomic::{AtomicI64, AtomicU64, Ordering};
use std::sync::{Arc, RwLock};
use std::time::{SystemTime, UNIX_EPOCH};

use coop_codecs::{Cdr, Codec, CodecId};
use coop_core::keys::{Selection, Site, Tiling, Topic};
use coop_core::message::{Message, MessageKind};
use coop_transport::QosClass;
use coop_transport::zenoh::{WildcardKeys, content_type_of, encoding_of};
use zenoh::Wait;
use zenoh::bytes::ZBytes;
use zenoh::liveliness::LivelinessToken;
use zenoh::pubsub::{Publisher, Subscriber};
use zenoh::qos::CongestionControl;
use zenoh::sample::{Locality, Sample, SampleKind};

use super::layout::{Attachment, EntityKind, NODE_NAME, Node, RosTopics, bridge_publishers, gid};
use crate::receive::{KeyCache, ReceiveError, decode_for};

/// What a bridge does.
#[derive(Debug, Clone)]
pub struct BridgeConfig {
    /// The site whose messages are mirrored.
    pub site: Site,
    /// Where they go in ROS 2.
    pub topics: RosTopics,
    /// Also forward what ROS 2 nodes publish on the topics to the site. What other coop
    /// bridges publish there (the site's traffic, mirrored) is not forwarded.
    pub from_ros: bool,
    /// The codec of what is forwarded from ROS 2.
    pub codec: CodecId,
    /// The site's tiling, so that forwarded CAMs and CPMs go where its stations listen.
    pub tiling: Option<Tiling>,
}

/// Why a bridge could not start.
#[derive(Debug, thiserror::Error)]
pub enum BridgeError {
    /// Zenoh refused a declaration.
    #[error("zenoh: {0}")]
    Zenoh(String),
    /// The codec chosen for what comes from ROS 2 is not in this build.
    #[error("this build has no {0} codec")]
    CodecNotBuilt(CodecId),
}

fn zenoh_error(error: impl std::fmt::Display) -> BridgeError {
    BridgeError::Zenoh(error.to_string())
}

/// What a bridge has done so far.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct BridgeCounts {
    /// Site messages published on a ROS 2 topic.
    pub to_ros: u64,
    /// Samples of the site it could not mirror (signed envelopes, bad bytes, unknown keys).
    pub refused_from_site: u64,
    /// ROS 2 messages forwarded to the site.
    pub from_ros: u64,
    /// ROS 2 samples it refused (no rmw_zenoh attachment, bytes that are not the type).
    pub refused_from_ros: u64,
    /// ROS 2 samples of other coop bridges (site messages they mirrored), not forwarded
    /// back to the site.
    pub from_bridges: u64,
}

#[derive(Debug, Default)]
struct Counters {
    to_ros: AtomicU64,
    refused_from_site: AtomicU64,
    from_ros: AtomicU64,
    refused_from_ros: AtomicU64,
    from_bridges: AtomicU64,
}

/// The GIDs of the coop bridges' publishers in the domain, kept from their liveliness
/// tokens. A bridge declares its tokens before it publishes, and Zenoh keeps a peer's
/// declarations and samples in order, so a bridge's GID is known before its first sample.
#[derive(Debug, Default)]
struct BridgeGids(RwLock<HashSet<[u8; 16]>>);

impl BridgeGids {
    fn note(&self, token: &Sample) {
        let gid = gid(token.key_expr().as_str());
        let mut gids = self
            .0
            .write()
            .unwrap_or_else(|poisoned| poisoned.into_inner());
        match token.kind() {
            SampleKind::Put => gids.insert(gid),
            SampleKind::Delete => gids.remove(&gid),
        };
    }

    fn contains(&self, gid: &[u8; 16]) -> bool {
        let gids = self
            .0
            .read()
            .unwrap_or_else(|poisoned| poisoned.into_inner());
        gids.contains(gid)
    }
}

/// One topic's publisher in the ROS 2 graph.
struct RosPublisher {
    publisher: Publisher<'static>,
    gid: [u8; 16],
    /// The next sample's sequence number; rmw_zenoh counts from 1.
    sequence: AtomicI64,
}

impl RosPublisher {
    fn put(&self, payload: Vec<u8>) -> zenoh::Result<()> {
        let attachment = Attachment {
            sequence_number: self.sequence.fetch_add(1, Ordering::Relaxed),
            source_timestamp: unix_nanos(),
            source_gid: self.gid,
        };
        self.publisher
            .put(payload)
            .attachment(ZBytes::from(attachment.encode().to_vec()))
            .wait()
    }
}

fn unix_nanos() -> i64 {
    let since = SystemTime::now()
        .duration_since(UNIX_EPOCH)
        .unwrap_or_default();
    i64::try_from(since.as_nanos()).unwrap_or(i64::MAX)
}

/// A running bridge: its declarations live as long as it does.
pub struct Bridge {
    counters: Arc<Counters>,
    _tokens: Vec<LivelinessToken>,
    _subscribers: Vec<Subscriber<()>>,
    /// After the subscribers, so that it goes once nothing tells it keys.
    _keys: Arc<WildcardKeys>,
}

impl std::fmt::Debug for Bridge {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Bridge")
            .field("counts", &self.counts())
            .finish()
    }
}

impl Bridge {
    /// Starts a bridge on `session`, which should be its own: it ignores what its session
    /// publishes, so that it never mirrors its own forwards back.
    ///
    /// # Errors
    /// [`BridgeError`] when Zenoh refuses a declaration or the codec is not built.
    pub fn start(session: &zenoh::Session, config: BridgeConfig) -> Result<Self, BridgeError> {
        let codec = config
            .codec
            .codec()
            .ok_or(BridgeError::CodecNotBuilt(config.codec))?;
        let counters = Arc::new(Counters::default());
        let node = Node {
            domain: config.topics.domain(),
            zid: session.zid().to_string(),
            id: 0,
            name: NODE_NAME.to_owned(),
        };
        let mut tokens = vec![declare_token(session, &node.token())?];
        let mut subscribers = Vec::new();
        // Entity numbers within the node: publishers from 1, subscriptions after them.
        let mut publishers = Vec::new();
        for (entity, kind) in (1..).zip(MessageKind::ALL) {
            let token = node.entity_token(entity, EntityKind::Publisher, &config.topics, kind);
            let publisher = session
                .declare_publisher(config.topics.data_key(kind))
                // As rmw_zenoh's keep-last publishers: a slow ROS 2 side costs samples, never
                // a stalled bridge.
                .congestion_control(CongestionControl::Drop)
                .wait()
                .map_err(zenoh_error)?;
            publishers.push(RosPublisher {
                publisher,
                gid: gid(&token),
                sequence: AtomicI64::new(1),
            });
            tokens.push(declare_token(session, &token)?);
        }
        if config.from_ros {
            let bridges = Arc::new(BridgeGids::default());
            let noted = Arc::clone(&bridges);
            subscribers.push(
                session
                    .liveliness()
                    .declare_subscriber(bridge_publishers(config.topics.domain()))
                    .history(true)
                    .callback(move |token| noted.note(&token))
                    .wait()
                    .map_err(zenoh_error)?,
            );
            for (entity, kind) in (6..).zip(MessageKind::ALL) {
                let token =
                    node.entity_token(entity, EntityKind::Subscription, &config.topics, kind);
                tokens.push(declare_token(session, &token)?);
                subscribers.push(from_ros(
                    session,
                    &config,
                    kind,
                    codec,
                    Arc::clone(&bridges),
                    Arc::clone(&counters),
                )?);
            }
        }
        let to_ros = Arc::clone(&counters);
        // The site's keys, each parsed once and declared as it first comes, so that Zenoh's
        // fast path takes it.
        let keys = Arc::new(WildcardKeys::new(session.clone()));
        let declare = Arc::downgrade(&keys);
        let cache = KeyCache::default();
        let site_messages = session
            .declare_subscriber(Selection::site_key_expr(&config.site))
            .allowed_origin(Locality::Remote)
            .callback(move |sample| {
                let topic = cache.topic(sample.key_expr().as_str(), |key| {
                    if let Some(keys) = declare.upgrade() {
                        keys.declare(key);
                    }
                });
                mirror(&sample, topic, &publishers, &to_ros);
            })
            .wait()
            .map_err(zenoh_error)?;
        subscribers.push(site_messages);
        Ok(Self {
            counters,
            _tokens: tokens,
            _subscribers: subscribers,
            _keys: keys,
        })
    }

    /// What it has done so far.
    pub fn counts(&self) -> BridgeCounts {
        let c = &self.counters;
        BridgeCounts {
            to_ros: c.to_ros.load(Ordering::Relaxed),
            refused_from_site: c.refused_from_site.load(Ordering::Relaxed),
            from_ros: c.from_ros.load(Ordering::Relaxed),
            refused_from_ros: c.refused_from_ros.load(Ordering::Relaxed),
            from_bridges: c.from_bridges.load(Ordering::Relaxed),
        }
    }
}

fn declare_token(session: &zenoh::Session, key: &str) -> Result<LivelinessToken, BridgeError> {
    session
        .liveliness()
        .declare_token(key.to_owned())
        .wait()
        .map_err(zenoh_error)
}

/// A site sample whose key gave `topic`, checked as any receiver checks it, on its kind's
/// ROS 2 topic.
fn mirror(
    sample: &Sample,
    topic: Result<Topic, ReceiveError>,
    publishers: &[RosPublisher],
    counters: &Counters,
) {
    let key = sample.key_expr().as_str();
    let encoding = content_type_of(sample.encoding());
    let payload = sample.payload().to_bytes();
    let decoded = match topic.and_then(|topic| decode_for(topic, &encoding, &payload)) {
        Ok(decoded) => decoded,
        Err(error) => {
            counters.refused_from_site.fetch_add(1, Ordering::Relaxed);
            tracing::debug!(key, %error, "not mirrored to ROS 2");
            return;
        }
    };
    let kind = decoded.message.kind();
    // MessageKind::ALL is the order the publishers were declared in.
    let Some(publisher) = MessageKind::ALL
        .iter()
        .position(|&k| k == kind)
        .and_then(|at| publishers.get(at))
    else {
        return;
    };
    match publisher.put(Cdr.encode(&decoded.message)) {
        Ok(()) => counters.to_ros.fetch_add(1, Ordering::Relaxed),
        Err(error) => {
            tracing::warn!(key, %error, "ROS 2 publication failed");
            counters.refused_from_site.fetch_add(1, Ordering::Relaxed)
        }
    };
}

/// Subscribes to the ROS 2 topic of `kind`, forwarding each message to the site.
fn from_ros(
    session: &zenoh::Session,
    config: &BridgeConfig,
    kind: MessageKind,
    codec: &'static dyn Codec,
    bridges: Arc<BridgeGids>,
    counters: Arc<Counters>,
) -> Result<Subscriber<()>, BridgeError> {
    let forward_session = session.clone();
    let site = config.site.clone();
    let tiling = config.tiling;
    let encoding = encoding_of(codec.id().content_type());
    session
        .declare_subscriber(config.topics.data_key(kind))
        .allowed_origin(Locality::Remote)
        .callback(move |sample| match read_ros(&sample, kind, &bridges) {
            Ok(FromRos::Mirrored) => {
                counters.from_bridges.fetch_add(1, Ordering::Relaxed);
            }
            Ok(FromRos::Forward(message)) => {
                let key = Topic::of_tiled(&message, tiling).key(&site);
                let class = QosClass::of(kind);
                let put = forward_session
                    .put(key, codec.encode(&message))
                    .encoding(encoding.clone())
                    .priority(coop_transport::zenoh::priority(class))
                    .express(class.express())
                    .wait();
                match put {
                    Ok(()) => counters.from_ros.fetch_add(1, Ordering::Relaxed),
                    Err(error) => {
                        tracing::warn!(%error, "forward to the site failed");
                        counters.refused_from_ros.fetch_add(1, Ordering::Relaxed)
                    }
                };
            }
            Err(reason) => {
                counters.refused_from_ros.fetch_add(1, Ordering::Relaxed);
                tracing::debug!(
                    key = sample.key_expr().as_str(),
                    reason,
                    "ROS 2 sample refused"
                );
            }
        })
        .wait()
        .map_err(zenoh_error)
}

/// What a ROS 2 sample is to the bridge.
enum FromRos {
    /// A ROS 2 node's message, for the site.
    Forward(Message),
    /// A message of the site that a coop bridge mirrored: forwarding it would loop.
    Mirrored,
}

/// A ROS 2 sample as rmw_zenoh sends it: the attachment, then one whole message of the
/// topic's type.
fn read_ros(sample: &Sample, kind: MessageKind, bridges: &BridgeGids) -> Result<FromRos, String> {
    let attachment = sample.attachment().map(|a| a.to_bytes());
    let attachment = Attachment::parse(attachment.as_deref()).map_err(|e| e.to_string())?;
    if bridges.contains(&attachment.source_gid) {
        return Ok(FromRos::Mirrored);
    }
    Cdr.decode_expecting(&sample.payload().to_bytes(), kind)
        .map(FromRos::Forward)
        .map_err(|e| e.to_string())
}
