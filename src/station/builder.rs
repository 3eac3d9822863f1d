//! Building a station: its site, codec, transport, tiling and security.

use std::sync::{Arc, Mutex};

use coop_codecs::CodecId;
use coop_core::codes::StationType;
use coop_core::ids::StationId;
use coop_core::keys::{Site, Tiling, Topic};
use coop_core::units::Timestamp;
#[cfg(feature = "zenoh")]
use coop_security::certificates::Subject;
use coop_security::{MessageSigner, Verifier};
use coop_transport::Transport;

use super::{DEFAULT_QUEUE_CAPACITY, Inner, Station, StationError};
#[cfg(feature = "zenoh")]
use crate::security::check_certificate;
use crate::security::{Security, check_roster};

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
    /// A builder of station `station_id` on site `site`, with every default.
    pub(super) fn new(site: &str, station_id: StationId) -> Self {
        let codec = CodecId::ALL
            .into_iter()
            .find(|id| id.codec().is_some())
            .unwrap_or(CodecId::Uper);
        Self {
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
