//! The Zenoh backend: each transport is one Zenoh session — a peer on a LAN (multicast
//! scouting, the default), a peer with explicit endpoints, a client of routers, or a router.
//!
//! Quality of service (DESIGN §4, `docs/keys.md`):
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

use std::borrow::Cow;
use std::path::PathBuf;
use std::sync::{Arc, Mutex, OnceLock, Weak, mpsc};
use std::time::Duration;

use zenoh::Wait;
use zenoh::bytes::{Encoding, ZBytes};
use zenoh::pubsub::Publisher;
use zenoh::qos::{CongestionControl, Priority};
use zenoh::sample::SampleKind;
use zenoh_buffers::{ZBuf, ZSlice, ZSliceBuffer};

use coop_core::keys::DEFAULT_CONTENT_TYPE;

use crate::clock::{self, arrival_time, wall_now};
use crate::keyexpr::validate_key;
use crate::{
    Declaration, Delivery, Handler, PresenceEvent, PresenceHandler, QosClass, Transport,
    TransportError,
};

/// How a Zenoh session finds others.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Mode {
    /// A peer: talks to other peers directly (the LAN default).
    Peer,
    /// A client: talks only through the routers it connects to.
    Client,
    /// A router: relays for clients and other routers.
    Router,
}

impl Mode {
    fn name(self) -> &'static str {
        match self {
            Self::Peer => "peer",
            Self::Client => "client",
            Self::Router => "router",
        }
    }
}

/// How to open a session. Fields left empty keep the Zenoh configuration file's value (or
/// Zenoh's default when there is no file).
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub struct ZenohConfig {
    /// A Zenoh configuration file (JSON5) to start from.
    pub file: Option<PathBuf>,
    /// Peer, client or router; Zenoh's default is peer.
    pub mode: Option<Mode>,
    /// Endpoints to connect to, e.g. `tcp/192.168.1.10:7447`.
    pub connect: Vec<String>,
    /// Endpoints to listen on, e.g. `tcp/0.0.0.0:7447`.
    pub listen: Vec<String>,
    /// Multicast scouting (discovery of peers on the LAN); Zenoh's default is on.
    pub multicast: Option<bool>,
    /// Make every class block rather than drop when a queue is full (see the module docs).
    pub block_when_congested: bool,
    /// Mutual TLS on every link (feature `tls`): see [`Tls`].
    pub tls: Option<Tls>,
    /// How long a link may stay silent before Zenoh closes it (`transport/link/tx/lease`,
    /// Zenoh's default 10 s), with four keep-alives per lease. A shorter lease makes a
    /// frozen or cut-off peer's presence token go sooner (docs/keys.md, "Presence"); the
    /// negotiation's own watchdog acts sooner still, whatever this is.
    pub link_lease: Option<Duration>,
}

/// Mutual TLS: the station's certificate and key, and the site's CA that every peer's
/// certificate must chain to (docs/security.md, "Links").
///
/// With it, every endpoint must be `quic/…` (QUIC, TLS 1.3 inside) or `tls/…` (TLS over
/// TCP), listening included (a peer with no `--listen` listens on `quic/[::]:0`, a router on
/// `quic/[::]:7447`): a plain `tcp/` or `udp/` endpoint, from the options or the
/// configuration file, is a configuration error, never a link in the clear. QUIC is the
/// default because Zenoh 1.10's `tls/` link reads and writes one TLS session from two tasks
/// at once (eclipse-zenoh/zenoh#2557) and, under traffic both ways, closes links with
/// "handshake not complete"; docs/security.md shows it.
/// Host names are not checked against certificates: robots change addresses, and the
/// identity that counts, the station in the common name, is checked by the CA's signature.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Tls {
    /// The station's certificate (PEM), signed by the site's CA.
    pub certificate: PathBuf,
    /// Its private key (PEM).
    pub private_key: PathBuf,
    /// The site's CA certificate (PEM).
    pub ca: PathBuf,
}

impl ZenohConfig {
    /// A peer with only these endpoints, multicast off: what tests on one machine use.
    pub fn local_peer(listen: &[String], connect: &[String]) -> Self {
        Self {
            mode: Some(Mode::Peer),
            listen: listen.to_vec(),
            connect: connect.to_vec(),
            multicast: Some(false),
            ..Self::default()
        }
    }

    /// The Zenoh configuration this describes.
    pub fn to_zenoh(&self) -> Result<zenoh::Config, TransportError> {
        let mut config = match &self.file {
            Some(path) => zenoh::Config::from_file(path)
                .map_err(|e| TransportError::Config(format!("{}: {e}", path.display())))?,
            None => zenoh::Config::default(),
        };
        let mut set = |key: &str, value: String| insert(&mut config, key, value);
        if let Some(mode) = self.mode {
            set("mode", json_string(mode.name()))?;
        }
        if !self.connect.is_empty() {
            set("connect/endpoints", json_strings(&self.connect))?;
        }
        if !self.listen.is_empty() {
            set("listen/endpoints", json_strings(&self.listen))?;
        }
        if let Some(multicast) = self.multicast {
            set("scouting/multicast/enabled", multicast.to_string())?;
        }
        if let Some(lease) = self.link_lease {
            let millis = u64::try_from(lease.as_millis()).unwrap_or(u64::MAX);
            if millis < 100 {
                return Err(TransportError::Config(format!(
                    "a link lease of {millis} ms: at least 100 ms, or links drop under load"
                )));
            }
            set("transport/link/tx/lease", millis.to_string())?;
            set("transport/link/tx/keep_alive", "4".into())?;
        }
        if let Some(tls) = &self.tls {
            configure_tls(&mut config, tls)?;
        }
        Ok(config)
    }
}

/// Sets mutual TLS on both ends of every link, then refuses any endpoint that is not TLS.
fn configure_tls(config: &mut zenoh::Config, tls: &Tls) -> Result<(), TransportError> {
    if !cfg!(feature = "tls") {
        return Err(TransportError::Config(
            "this build has no TLS links (feature `tls`)".into(),
        ));
    }
    let mut set = |key: &str, value: String| insert(config, key, value);
    let path = |path: &PathBuf| json_string(&path.to_string_lossy());
    let prefix = "transport/link/tls";
    set(&format!("{prefix}/root_ca_certificate"), path(&tls.ca))?;
    for side in ["listen", "connect"] {
        set(
            &format!("{prefix}/{side}_certificate"),
            path(&tls.certificate),
        )?;
        set(
            &format!("{prefix}/{side}_private_key"),
            path(&tls.private_key),
        )?;
    }
    set(&format!("{prefix}/enable_mtls"), "true".into())?;
    set(&format!("{prefix}/verify_name_on_connect"), "false".into())?;
    // Links of these protocols only, opened or accepted: without this a peer would also
    // connect in the clear to a plain `tcp/` locator it learns by scouting or gossip.
    set("transport/link/protocols", r#"["quic", "tls"]"#.into())?;
    // Zenoh's own default listeners are plain TCP: replace them, never keep them.
    let default_listen = zenoh::Config::default().get_json("listen/endpoints").ok();
    if config.get_json("listen/endpoints").ok() == default_listen {
        insert(
            config,
            "listen/endpoints",
            r#"{ router: ["quic/[::]:7447"], peer: ["quic/[::]:0"] }"#.into(),
        )?;
    }
    let mut all = Vec::new();
    for key in ["listen/endpoints", "connect/endpoints"] {
        let mut value = endpoints_json(config, key)?;
        map_strings(&mut value, &mut |endpoint| {
            all.push(endpoint.clone());
            *endpoint = single_quic_stream(endpoint);
        });
        insert(config, key, value.to_string())?;
    }
    let secured = |endpoint: &&String| ["quic/", "tls/"].iter().any(|p| endpoint.starts_with(p));
    match all.iter().find(|e| !secured(e)) {
        Some(plain) => Err(TransportError::Config(format!(
            "{plain}: with TLS, every endpoint must be quic/… or tls/…"
        ))),
        None => Ok(()),
    }
}

/// A QUIC endpoint on one stream (`multistream=0`) unless it says otherwise: Zenoh 1.10's
/// default, a stream per priority, loses some of the first real-time messages on a link
/// (measured: 11 of 20 runs of `tests/links.rs` lost 1 to 8 of 15 MCMs; on one stream,
/// none of 20). One stream shares head-of-line blocking between classes, as TCP does.
fn single_quic_stream(endpoint: &str) -> String {
    if !endpoint.starts_with("quic/") || endpoint.contains("multistream=") {
        return endpoint.to_owned();
    }
    let (address, config) = match endpoint.split_once('#') {
        Some((address, config)) => (address, Some(config)),
        None => (endpoint, None),
    };
    let separator = if address.contains('?') { ';' } else { '?' };
    let mut out = format!("{address}{separator}multistream=0");
    if let Some(config) = config {
        out.push('#');
        out.push_str(config);
    }
    out
}

/// The endpoints configured under `key` (`listen/endpoints` or `connect/endpoints`): a list,
/// or lists per mode when the file gives them so.
fn endpoints_json(config: &zenoh::Config, key: &str) -> Result<serde_json::Value, TransportError> {
    let json = config
        .get_json(key)
        .map_err(|e| TransportError::Config(format!("{key}: {e}")))?;
    serde_json::from_str(&json).map_err(|e| TransportError::Config(format!("{key}: {e}")))
}

fn map_strings(value: &mut serde_json::Value, f: &mut impl FnMut(&mut String)) {
    match value {
        serde_json::Value::String(text) => f(text),
        serde_json::Value::Array(items) => items.iter_mut().for_each(|v| map_strings(v, f)),
        serde_json::Value::Object(map) => map.values_mut().for_each(|v| map_strings(v, f)),
        _ => {}
    }
}

fn insert(config: &mut zenoh::Config, key: &str, value: String) -> Result<(), TransportError> {
    config
        .insert_json5(key, &value)
        .map_err(|e| TransportError::Config(format!("{key} = {value}: {e}")))
}

fn json_string(text: &str) -> String {
    serde_json::Value::from(text).to_string()
}

fn json_strings(texts: &[String]) -> String {
    serde_json::Value::from(texts.to_vec()).to_string()
}

fn backend_error(error: impl std::fmt::Display) -> TransportError {
    TransportError::Backend {
        backend: "zenoh",
        reason: error.to_string(),
    }
}

/// A transport over one Zenoh session.
pub struct ZenohTransport {
    session: zenoh::Session,
    block_when_congested: bool,
    keys: Arc<WildcardKeys>,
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
            keys: Arc::new(WildcardKeys::new(session.clone())),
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

/// The Zenoh encoding that a sample of `content_type` travels with. coop's wire default
/// ([`DEFAULT_CONTENT_TYPE`], UPER) travels as Zenoh's default encoding, which takes no
/// bytes on the wire; any other content type as its text, which Zenoh keeps whole (a custom
/// encoding id, the text as its schema), so that other bindings read the same text back.
pub fn encoding_of(content_type: &str) -> Encoding {
    if content_type == DEFAULT_CONTENT_TYPE {
        Encoding::default()
    } else {
        Encoding::from(content_type)
    }
}

/// The content type of a sample that arrived with `encoding`: the inverse of
/// [`encoding_of`], so Zenoh's default encoding reads as [`DEFAULT_CONTENT_TYPE`].
pub fn content_type_of(encoding: &Encoding) -> Cow<'static, str> {
    if *encoding == Encoding::default() {
        Cow::Borrowed(DEFAULT_CONTENT_TYPE)
    } else {
        Cow::from(encoding)
    }
}

/// The text of a sample's named encoding, remembered for the next sample: a subscriber sees
/// the same few encodings over and over, and Zenoh builds the text anew each time. Lent to
/// the handler under the lock, so that nothing is counted or copied per sample; a sample
/// that finds it lent (another thread delivering, or a handler whose publication comes back
/// to it) builds its own text. The wire default needs no text built.
#[derive(Default)]
struct EncodingText(Mutex<Option<(Encoding, String)>>);

impl EncodingText {
    fn with<R>(&self, encoding: &Encoding, use_text: impl FnOnce(&str) -> R) -> R {
        if *encoding == Encoding::default() {
            return use_text(DEFAULT_CONTENT_TYPE);
        }
        let Ok(mut last) = self.0.try_lock() else {
            return use_text(&content_type_of(encoding));
        };
        match &*last {
            Some((seen, text)) if seen == encoding => use_text(text),
            _ => {
                let text = content_type_of(encoding).into_owned();
                use_text(&last.insert((encoding.clone(), text)).1)
            }
        }
    }
}

/// The most keys a session declares for its wildcard subscriptions (see [`WildcardKeys`]):
/// a site-wide subscriber's CAM and CPM keys of a thousand robots, with room for events.
/// Each costs Zenoh a few hundred bytes, and each later subscription is matched against
/// all of them once.
const MAX_DECLARED_KEYS: usize = 4096;

/// Declares on a session each key that its wildcard subscriptions deliver: a subscription's
/// callback tells it each sample's key with [`WildcardKeys::saw`], which looks the key up
/// among those asked for already: on Zenoh's reception thread, for every sample, so with
/// foldhash rather than SipHash (seeded per table like SipHash, so that no list of keys
/// collides in every process; no defence against a peer that times its own look-ups).
///
/// Zenoh 1.10 hands a sample whose key the receiving session has not declared to its
/// subscriptions by matching the key against every one of them, each time; once the key is
/// declared, the sample arrives under the key's id with its subscriptions found in advance.
/// On a raw subscriber to `…/*` that took 0.28 M samples a second to 1.51 M here
/// (docs/keys.md). The declarations are made on a thread of their own, not on Zenoh's
/// reception thread, and stop at [`MAX_DECLARED_KEYS`]; later keys take the slow path.
/// None is undeclared before the session ends: a sample already routed under a key's id
/// when it goes would find the id unknown and be dropped. Subscriptions declared later
/// are matched against the declared keys by Zenoh itself.
pub struct WildcardKeys {
    session: zenoh::Session,
    asked: Mutex<foldhash::HashSet<Box<str>>>,
    queue: OnceLock<mpsc::Sender<Box<str>>>,
}

impl WildcardKeys {
    /// Declares keys on `session` (a handle of it: keep this no longer than the session, and
    /// hand callbacks a [`watcher`](Self::watcher), since the thread holds the session until
    /// this is dropped).
    pub fn new(session: zenoh::Session) -> Self {
        Self {
            session,
            asked: Mutex::default(),
            queue: OnceLock::new(),
        }
    }

    /// Asks for `key` to be declared, unless it was asked before or the budget is spent.
    /// A sample that finds the set in use by another thread leaves the key to the next one.
    pub fn saw(&self, key: &str) {
        let Ok(mut asked) = self.asked.try_lock() else {
            return;
        };
        if asked.len() >= MAX_DECLARED_KEYS || asked.contains(key) {
            return;
        }
        asked.insert(Box::from(key));
        drop(asked);
        let _ = self.queue().send(Box::from(key));
    }

    /// What a subscription's callback holds to tell this of the keys it sees: a `Weak`,
    /// so that callbacks, which live as long as the session, do not keep the thread.
    pub fn watcher(self: &Arc<Self>) -> KeyWatcher {
        KeyWatcher(Arc::downgrade(self))
    }

    /// The declaring thread's queue, started on first use. The thread ends, and its
    /// declarations with it, when the transport is dropped and the queue closes.
    fn queue(&self) -> &mpsc::Sender<Box<str>> {
        self.queue.get_or_init(|| {
            let (queue, keys) = mpsc::channel::<Box<str>>();
            let session = self.session.clone();
            let spawned = std::thread::Builder::new()
                .name("coop-declare-keys".to_owned())
                .spawn(move || {
                    let mut declared = Vec::new();
                    for key in keys {
                        match session.declare_keyexpr(String::from(key)).wait() {
                            Ok(key_expr) => declared.push(key_expr),
                            Err(error) => tracing::debug!(%error, "key not declared"),
                        }
                    }
                });
            if let Err(error) = spawned {
                tracing::warn!(%error, "no thread to declare keys: wildcard delivery stays slow");
            }
            queue
        })
    }
}

/// A subscription callback's handle on [`WildcardKeys`] (see [`WildcardKeys::watcher`]).
pub struct KeyWatcher(Weak<WildcardKeys>);

impl KeyWatcher {
    /// [`WildcardKeys::saw`], while the keys' owner lives.
    pub fn saw(&self, key: &str) {
        if let Some(keys) = self.0.upgrade() {
            keys.saw(key);
        }
    }
}

/// A declared Zenoh publisher.
struct ZenohPublisher {
    publisher: Publisher<'static>,
    key: String,
    payload: PayloadSlot,
}

impl crate::Publisher for ZenohPublisher {
    fn put(&self, payload: &[u8]) -> Result<(), TransportError> {
        self.publisher
            .put(self.payload.zbytes(payload))
            .wait()
            .map_err(backend_error)
    }

    fn key(&self) -> &str {
        &self.key
    }
}

/// The longest payload whose buffer a publisher keeps between puts (see [`PayloadSlot`]):
/// far above every message and signed envelope of the typical shapes (22 to 46 bytes
/// unsigned, BENCHMARKS.md), so that a rare large one is not held for the publisher's life.
const KEPT_PAYLOAD_MAX: usize = 4096;

/// A publisher's payload buffer, lent to Zenoh for a put and written over for the next put
/// once Zenoh has let it go. Zenoh 1.10 copies a put's payload into its batch before `put`
/// returns, so on a LAN the buffer is back every time and a put allocates nothing; a `Vec`,
/// or an array inside Zenoh's reference count, is a `malloc` and a `free` a put. Taking the
/// buffer back brought coop's publishing loop from 17 to 34 ns a CAM above raw Zenoh's to
/// 7 below (`coop-bench pubsub`, BENCHMARKS.md). A buffer Zenoh still holds (a subscriber
/// of this session keeping the sample, a message waiting in fragments), or a slot another
/// thread is using, leaves the payload to a new buffer: one that someone may read is never
/// written.
#[derive(Default)]
struct PayloadSlot(Mutex<Arc<KeptPayload>>);

/// The bytes of a put, in the form Zenoh takes for a payload's buffer.
#[derive(Debug, Default)]
struct KeptPayload(Vec<u8>);

impl ZSliceBuffer for KeptPayload {
    fn as_slice(&self) -> &[u8] {
        &self.0
    }

    fn as_any(&self) -> &dyn std::any::Any {
        self
    }

    fn as_any_mut(&mut self) -> &mut dyn std::any::Any {
        self
    }
}

impl PayloadSlot {
    /// `bytes` as a Zenoh payload, in the kept buffer where it is free.
    fn zbytes(&self, bytes: &[u8]) -> ZBytes {
        if bytes.len() <= KEPT_PAYLOAD_MAX
            && let Ok(mut kept) = self.0.try_lock()
        {
            match Arc::get_mut(&mut kept) {
                Some(free) => {
                    free.0.clear();
                    free.0.extend_from_slice(bytes);
                }
                None => *kept = Arc::new(KeptPayload(bytes.to_vec())),
            }
            return ZBytes::from(ZBuf::from(ZSlice::from(Arc::clone(&kept))));
        }
        ZBytes::from(bytes.to_vec())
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
        let keys = key_expr.contains('*').then(|| self.keys.watcher());
        let subscriber = self
            .session
            .declare_subscriber(key_expr.to_owned())
            .callback(move |sample| {
                if let Some(keys) = &keys {
                    keys.saw(sample.key_expr().as_str());
                }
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

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_payload_of_any_length_travels_whole() {
        // Through one slot in turn: each put writes over the last one's buffer, longer or
        // shorter, and one longer than those kept goes in a buffer of its own.
        let slot = PayloadSlot::default();
        for len in (0..=70).chain([KEPT_PAYLOAD_MAX, KEPT_PAYLOAD_MAX + 1, 3]) {
            let bytes: Vec<u8> = (0..len).map(|i| (i * 7 + 3) as u8).collect();
            assert_eq!(
                slot.zbytes(&bytes).to_bytes(),
                bytes.as_slice(),
                "{len} bytes"
            );
        }
    }

    /// Where the slot's buffer is now.
    fn kept(slot: &PayloadSlot) -> *const KeptPayload {
        Arc::as_ptr(&slot.0.lock().expect("slot"))
    }

    #[test]
    fn a_kept_buffer_is_written_over_only_once_zenoh_has_let_it_go() {
        let slot = PayloadSlot::default();
        drop(slot.zbytes(b"first"));
        let buffer = kept(&slot);
        drop(slot.zbytes(b"second"));
        assert_eq!(kept(&slot), buffer, "let go: taken back");
        let held = slot.zbytes(b"third");
        let next = slot.zbytes(b"fourth");
        assert_ne!(kept(&slot), buffer, "held: a new buffer");
        assert_eq!(held.to_bytes(), b"third".as_slice());
        assert_eq!(next.to_bytes(), b"fourth".as_slice());
        let large = slot.zbytes(&[9; KEPT_PAYLOAD_MAX + 1]);
        assert_eq!(large.len(), KEPT_PAYLOAD_MAX + 1);
        drop(next);
        assert!(
            Arc::get_mut(&mut slot.0.lock().expect("slot")).is_some(),
            "a payload too long to keep leaves the kept buffer alone"
        );
    }

    #[tokio::test(flavor = "multi_thread", worker_threads = 2)]
    async fn a_put_to_a_peer_gives_its_buffer_back_for_the_next() {
        // What the slot is for: Zenoh has copied a put's bytes into its batch by the time
        // `put` returns, so every put to another peer goes in the same buffer.
        let port = std::net::TcpListener::bind("127.0.0.1:0")
            .and_then(|listener| listener.local_addr())
            .expect("port")
            .port();
        let endpoint = vec![format!("tcp/127.0.0.1:{port}")];
        // Blocking when congested, or a put on a loaded machine may be dropped (a dropped
        // put gives its buffer back too, but the count below would miss it).
        let sender = ZenohTransport::open(&ZenohConfig {
            block_when_congested: true,
            ..ZenohConfig::local_peer(&endpoint, &[])
        })
        .await
        .expect("sender");
        let receiver = ZenohTransport::open(&ZenohConfig::local_peer(&[], &endpoint))
            .await
            .expect("receiver");
        let key = "coop/v1/test/payloads";
        let (heard, hear) = mpsc::channel();
        let _subscription = receiver
            .subscribe(
                key,
                Arc::new(move |delivery: Delivery<'_>| {
                    let _ = heard.send(delivery.payload.to_vec());
                }),
            )
            .expect("subscribe");
        let until = std::time::Instant::now() + Duration::from_secs(5);
        while !sender.has_subscribers(key).expect("matching") {
            assert!(std::time::Instant::now() < until, "the peers never met");
            tokio::time::sleep(Duration::from_millis(10)).await;
        }
        let publisher = ZenohPublisher {
            publisher: sender
                .declare(key, DEFAULT_CONTENT_TYPE, QosClass::Alert)
                .expect("publisher"),
            key: key.to_owned(),
            payload: PayloadSlot::default(),
        };
        let payloads: Vec<Vec<u8>> = (0..100u8).map(|n| vec![n; 22]).collect();
        crate::Publisher::put(&publisher, &payloads[0]).expect("put");
        let buffer = kept(&publisher.payload);
        for payload in &payloads[1..] {
            crate::Publisher::put(&publisher, payload).expect("put");
            assert_eq!(kept(&publisher.payload), buffer, "a put kept its buffer");
        }
        for payload in &payloads {
            let got = hear.recv_timeout(Duration::from_secs(5)).expect("in time");
            assert_eq!(&got, payload);
        }
    }

    #[tokio::test(flavor = "multi_thread", worker_threads = 2)]
    async fn samples_a_subscriber_of_the_session_keeps_keep_their_own_bytes() {
        // Zenoh hands a session's own subscribers the put's buffer itself: while they keep
        // the samples, each next put must go in a buffer of its own.
        let transport = ZenohTransport::open(&ZenohConfig::local_peer(&[], &[]))
            .await
            .expect("session");
        let key = "coop/v1/test/payloads";
        let kept = transport
            .session
            .declare_subscriber(key)
            .await
            .expect("subscriber");
        let publisher = transport
            .declare_publisher(key, DEFAULT_CONTENT_TYPE, QosClass::Alert)
            .expect("publisher");
        let payloads: Vec<Vec<u8>> = (0..5u8).map(|n| vec![n; 22]).collect();
        for payload in &payloads {
            publisher.put(payload).expect("put");
        }
        for payload in &payloads {
            let sample = tokio::time::timeout(Duration::from_secs(5), kept.recv_async())
                .await
                .expect("in time")
                .expect("sample");
            assert_eq!(sample.payload().to_bytes(), payload.as_slice());
        }
    }

    fn get(config: &zenoh::Config, key: &str) -> String {
        config.get_json(key).expect(key)
    }

    #[test]
    fn options_override_the_file_and_the_rest_of_the_file_stays() {
        let dir = std::env::temp_dir().join(format!("coop-zcfg-{}", std::process::id()));
        std::fs::create_dir_all(&dir).expect("dir");
        let file = dir.join("site.json5");
        std::fs::write(
            &file,
            r#"{ mode: "client", connect: { endpoints: ["tcp/127.0.0.1:7447"] },
                 scouting: { multicast: { enabled: true } } }"#,
        )
        .expect("write");
        let from_file = ZenohConfig {
            file: Some(file.clone()),
            ..ZenohConfig::default()
        }
        .to_zenoh()
        .expect("the file");
        assert_eq!(get(&from_file, "mode"), "\"client\"");
        assert_eq!(
            get(&from_file, "connect/endpoints"),
            "[\"tcp/127.0.0.1:7447\"]"
        );

        let overridden = ZenohConfig {
            file: Some(file),
            mode: Some(Mode::Peer),
            listen: vec!["tcp/127.0.0.1:7448".to_owned()],
            multicast: Some(false),
            ..ZenohConfig::default()
        }
        .to_zenoh()
        .expect("the file and options");
        assert_eq!(get(&overridden, "mode"), "\"peer\"");
        assert_eq!(
            get(&overridden, "listen/endpoints"),
            "[\"tcp/127.0.0.1:7448\"]"
        );
        assert_eq!(get(&overridden, "scouting/multicast/enabled"), "false");
        assert_eq!(
            get(&overridden, "connect/endpoints"),
            "[\"tcp/127.0.0.1:7447\"]"
        );
        std::fs::remove_dir_all(&dir).expect("clean up");
    }

    #[test]
    fn bad_endpoints_and_files_are_configuration_errors() {
        let bad_endpoint = ZenohConfig {
            connect: vec!["not an endpoint".to_owned()],
            ..ZenohConfig::default()
        };
        assert!(matches!(
            bad_endpoint.to_zenoh(),
            Err(TransportError::Config(_))
        ));
        let missing = ZenohConfig {
            file: Some(PathBuf::from("/nonexistent/coop.json5")),
            ..ZenohConfig::default()
        };
        match missing.to_zenoh() {
            Err(TransportError::Config(reason)) => {
                assert!(reason.contains("/nonexistent/coop.json5"))
            }
            other => panic!("{other:?}"),
        }
    }

    #[test]
    fn the_wire_default_travels_as_zenoh_s_default_encoding_and_others_as_their_text() {
        assert_eq!(encoding_of(DEFAULT_CONTENT_TYPE), Encoding::default());
        assert_eq!(content_type_of(&Encoding::default()), DEFAULT_CONTENT_TYPE);
        let json = "application/coop+json;v=1";
        assert_eq!(content_type_of(&encoding_of(json)), json);
        // Named in full by another binding, the wire default still reads as itself.
        assert_eq!(
            content_type_of(&Encoding::from(DEFAULT_CONTENT_TYPE)),
            DEFAULT_CONTENT_TYPE
        );
        assert_eq!(content_type_of(&Encoding::TEXT_PLAIN), "text/plain");
    }

    #[tokio::test(flavor = "multi_thread", worker_threads = 2)]
    async fn a_wildcard_subscription_s_keys_are_declared_once_each_up_to_the_budget() {
        let mut config = zenoh::Config::default();
        config
            .insert_json5("scouting/multicast/enabled", "false")
            .expect("config");
        let session = zenoh::open(config).await.expect("open");
        let keys = WildcardKeys::new(session.clone());
        keys.saw("coop/v1/s/station/1/cam");
        keys.saw("coop/v1/s/station/1/cam");
        keys.saw("coop/v1/s/station/2/cam");
        assert_eq!(keys.asked.lock().expect("lock").len(), 2);
        for station in 0..MAX_DECLARED_KEYS + 10 {
            keys.saw(&format!("coop/v1/s/station/{station}/cpm"));
        }
        assert_eq!(keys.asked.lock().expect("lock").len(), MAX_DECLARED_KEYS);
        drop(keys); // the thread ends with its queue
        session.close().await.expect("close");
    }

    #[test]
    fn an_encoding_s_text_is_lent_again_and_built_when_it_is_out() {
        let texts = EncodingText::default();
        let uper = Encoding::from("application/coop+uper;v=1");
        let json = Encoding::from("application/coop+json;v=1");
        for encoding in [&uper, &uper, &json, &Encoding::default(), &uper] {
            let expected = content_type_of(encoding).into_owned();
            assert_eq!(texts.with(encoding, str::to_owned), expected);
            // A handler whose publication is delivered to the same subscription.
            let nested = texts.with(encoding, |outer| {
                let inner = texts.with(&json, str::to_owned);
                (outer.to_owned(), inner)
            });
            assert_eq!(nested, (expected, "application/coop+json;v=1".to_owned()));
        }
    }

    fn tls_files() -> Tls {
        Tls {
            certificate: PathBuf::from("/site/station-7.crt"),
            private_key: PathBuf::from("/site/station-7.key"),
            ca: PathBuf::from("/site/ca.crt"),
        }
    }

    #[cfg(feature = "tls")]
    #[test]
    fn tls_is_mutual_on_both_sides_and_replaces_the_plain_default_listener() {
        let config = ZenohConfig {
            tls: Some(tls_files()),
            ..ZenohConfig::default()
        }
        .to_zenoh()
        .expect("tls");
        let tls = "transport/link/tls";
        assert_eq!(get(&config, &format!("{tls}/enable_mtls")), "true");
        assert_eq!(
            get(&config, "transport/link/protocols"),
            r#"["quic","tls"]"#
        );
        assert_eq!(
            get(&config, &format!("{tls}/root_ca_certificate")),
            "\"/site/ca.crt\""
        );
        for side in ["listen", "connect"] {
            assert_eq!(
                get(&config, &format!("{tls}/{side}_certificate")),
                "\"/site/station-7.crt\""
            );
            assert_eq!(
                get(&config, &format!("{tls}/{side}_private_key")),
                "\"/site/station-7.key\""
            );
        }
        assert_eq!(
            get(&config, "listen/endpoints"),
            r#"{"router":["quic/[::]:7447?multistream=0"],"peer":["quic/[::]:0?multistream=0"]}"#
        );
        let given = ZenohConfig {
            tls: Some(tls_files()),
            ..ZenohConfig::local_peer(
                &["tls/127.0.0.1:7449".to_owned()],
                &[
                    "quic/127.0.0.1:7450".to_owned(),
                    "quic/127.0.0.1:7451?iface=lo#rel=1".to_owned(),
                    "quic/127.0.0.1:7452?multistream=1".to_owned(),
                ],
            )
        }
        .to_zenoh()
        .expect("tls endpoints");
        assert_eq!(get(&given, "listen/endpoints"), "[\"tls/127.0.0.1:7449\"]");
        assert_eq!(
            get(&given, "connect/endpoints"),
            "[\"quic/127.0.0.1:7450?multistream=0\",\
             \"quic/127.0.0.1:7451?iface=lo;multistream=0#rel=1\",\
             \"quic/127.0.0.1:7452?multistream=1\"]"
        );
    }

    #[test]
    fn with_tls_a_plain_endpoint_is_refused_wherever_it_comes_from() {
        let refused = |config: ZenohConfig| match config.to_zenoh() {
            Err(TransportError::Config(reason)) => reason,
            other => panic!("{other:?}"),
        };
        let plain_connect = refused(ZenohConfig {
            tls: Some(tls_files()),
            ..ZenohConfig::local_peer(&[], &["tcp/127.0.0.1:7447".to_owned()])
        });
        let plain_listen = refused(ZenohConfig {
            tls: Some(tls_files()),
            ..ZenohConfig::local_peer(&["tcp/127.0.0.1:7447".to_owned()], &[])
        });
        if cfg!(feature = "tls") {
            assert!(
                plain_connect.contains("tcp/127.0.0.1:7447"),
                "{plain_connect}"
            );
            assert!(
                plain_listen.contains("must be quic/… or tls/…"),
                "{plain_listen}"
            );
            let dir = std::env::temp_dir().join(format!("coop-tlscfg-{}", std::process::id()));
            std::fs::create_dir_all(&dir).expect("dir");
            let file = dir.join("site.json5");
            std::fs::write(&file, r#"{ listen: { endpoints: ["tcp/0.0.0.0:7447"] } }"#)
                .expect("write");
            let from_file = refused(ZenohConfig {
                file: Some(file),
                tls: Some(tls_files()),
                ..ZenohConfig::default()
            });
            assert!(from_file.contains("tcp/0.0.0.0:7447"), "{from_file}");
            std::fs::remove_dir_all(&dir).expect("clean up");
        } else {
            assert!(plain_connect.contains("feature `tls`"), "{plain_connect}");
        }
    }

    #[test]
    fn a_link_lease_sets_zenohs_lease_and_one_under_100_ms_is_refused() {
        let config = ZenohConfig {
            link_lease: Some(Duration::from_millis(1500)),
            ..ZenohConfig::default()
        };
        let zenoh = config.to_zenoh().expect("a valid lease");
        assert_eq!(get(&zenoh, "transport/link/tx/lease"), "1500");
        assert_eq!(get(&zenoh, "transport/link/tx/keep_alive"), "4");
        let short = ZenohConfig {
            link_lease: Some(Duration::from_millis(99)),
            ..ZenohConfig::default()
        };
        match short.to_zenoh() {
            Err(TransportError::Config(reason)) => assert!(reason.contains("99 ms"), "{reason}"),
            other => panic!("a 99 ms lease accepted: {other:?}"),
        }
    }

    #[test]
    fn each_class_has_its_own_priority() {
        assert_eq!(priority(QosClass::Negotiation), Priority::RealTime);
        assert_eq!(priority(QosClass::Alert), Priority::InteractiveHigh);
        assert_eq!(priority(QosClass::Awareness), Priority::Data);
    }
}
