//! How a session is opened: mode, endpoints, discovery, leases, mutual TLS.

use std::path::PathBuf;
use std::time::Duration;

use crate::TransportError;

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
/// (`tests/stations/links.rs` lost some of its first MCMs in about half its runs that way,
/// none on one stream). One stream shares head-of-line blocking between classes, as TCP does.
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
