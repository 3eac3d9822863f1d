//! A live fleet: every station a real Zenoh peer on 127.0.0.1 (multicast off, explicit
//! endpoints, each peer connected to every one before it), driven by its own
//! [`Runtime`] on the wall clock. In a secure run the links are QUIC with mutual TLS.

use std::collections::{BTreeMap, BTreeSet};
use std::path::PathBuf;
use std::sync::Arc;
use std::sync::atomic::{AtomicU32, Ordering};
use std::time::{Duration, SystemTime};

use coop::codec::CodecId;
use coop::codes::StationType;
use coop::ids::StationId;
use coop::security::certificates;
use coop::security::certificates::{Issued, Subject, Validity};
use coop::services::{ServiceEvent, Services};
use coop::transport::ports::free_loopback_port;
use coop::transport::zenoh::Tls;
use coop::transport::{Declaration, PresenceEvent};
use coop::units::Timestamp;
use coop::{MessageKind, Selection, ZenohConfig};
use tokio::sync::mpsc;
use tokio::time::Instant;

use super::fleet::Fleet;
use super::{Links, SimError};
use coop::security::Security;
use coop::{Runtime, Station, Traffic};

/// How long the peers may take to find each other.
const PATIENCE: Duration = Duration::from_secs(10);

/// The stations of a live run.
pub(super) struct Live {
    site: String,
    codec: CodecId,
    /// Mutual TLS on every link, in a secure run.
    pki: Option<LinkPki>,
    /// The loopback port each peer listens on.
    ports: Vec<u16>,
    runtimes: Vec<Runtime>,
    /// The tokens that told the others a station was ready, kept for the run.
    ready: Vec<Declaration>,
    /// When the next step is due.
    next_step: Option<Instant>,
}

impl Live {
    /// A fleet of `site`; with `secure_links`, every link is QUIC with mutual TLS.
    pub(super) fn new(site: &str, codec: CodecId, secure_links: bool) -> Result<Self, SimError> {
        Ok(Self {
            site: site.to_owned(),
            codec,
            pki: secure_links.then(|| LinkPki::new(site)).transpose()?,
            ports: Vec::new(),
            runtimes: Vec::new(),
            ready: Vec::new(),
            next_step: None,
        })
    }

    fn endpoint(&self, port: u16) -> String {
        match self.pki {
            Some(_) => format!("quic/127.0.0.1:{port}"),
            None => format!("tcp/127.0.0.1:{port}"),
        }
    }
}

/// The links' PKI of a secure live run: a CA made up for the run and a certificate for
/// each station, as the files Zenoh reads, in a directory removed with it.
struct LinkPki {
    dir: PathBuf,
    ca: Issued,
}

impl LinkPki {
    fn new(site: &str) -> Result<Self, SimError> {
        static RUNS: AtomicU32 = AtomicU32::new(0);
        let run = RUNS.fetch_add(1, Ordering::Relaxed);
        let dir = std::env::temp_dir().join(format!("coop-sim-pki-{}-{run}", std::process::id()));
        std::fs::create_dir_all(&dir).map_err(|e| live_error("the links' PKI", e))?;
        let validity = Validity::days_from(SystemTime::now(), 1);
        let ca = certificates::new_site_ca(site, validity)
            .map_err(|e| live_error("the links' CA", e))?;
        std::fs::write(dir.join("ca.crt"), &ca.certificate_pem)
            .map_err(|e| live_error("the links' CA", e))?;
        Ok(Self { dir, ca })
    }

    fn tls(&self, station: StationId) -> Result<Tls, SimError> {
        let failed = |e: &dyn std::fmt::Display| live_error("a station's certificate", e);
        let issued = certificates::issue(
            &self.ca.certificate_pem,
            &self.ca.key_pem,
            &Subject::Station(station),
            Validity::days_from(SystemTime::now(), 1),
        )
        .map_err(|e| failed(&e))?;
        let tls = Tls {
            certificate: self.dir.join(format!("{station}.crt")),
            private_key: self.dir.join(format!("{station}.key")),
            ca: self.dir.join("ca.crt"),
        };
        std::fs::write(&tls.certificate, issued.certificate_pem).map_err(|e| failed(&e))?;
        std::fs::write(&tls.private_key, issued.key_pem).map_err(|e| failed(&e))?;
        Ok(tls)
    }
}

impl Drop for LinkPki {
    fn drop(&mut self) {
        let _ = std::fs::remove_dir_all(&self.dir);
    }
}

fn live_error(what: &str, error: impl std::fmt::Display) -> SimError {
    SimError::Live(format!("{what}: {error}"))
}

/// The presence key by which station `index` says it has subscribed.
fn ready_key(index: usize) -> String {
    format!("coop-sim/ready/{index}")
}

impl Fleet for Live {
    async fn add(
        &mut self,
        core: Services,
        station_type: StationType,
        security: Option<Security>,
    ) -> Result<usize, SimError> {
        let port =
            free_loopback_port().map_err(|error| live_error("no free loopback port", error))?;
        let connect: Vec<String> = self.ports.iter().map(|&p| self.endpoint(p)).collect();
        let config = ZenohConfig {
            tls: self
                .pki
                .as_ref()
                .map(|pki| pki.tls(core.id()))
                .transpose()?,
            ..ZenohConfig::local_peer(&[self.endpoint(port)], &connect)
        };
        let network = Station::builder(&self.site, core.id())
            .station_type(station_type)
            .codec(self.codec)
            .security(security)
            .zenoh(config)
            .build()
            .await
            .map_err(|error| live_error("a peer does not open", error))?;
        let runtime = Runtime::start(network, core)?;
        self.ports.push(port);
        self.runtimes.push(runtime);
        Ok(self.runtimes.len() - 1)
    }

    /// Every station declares a token once it has subscribed; a peer keeps its
    /// declarations in order on a link, so a station that sees another's token also knows
    /// its subscriptions. Ready when every station has seen every other's token.
    async fn ready(&mut self) -> Result<(), SimError> {
        let mut watches = Vec::new();
        for runtime in &self.runtimes {
            let (sender, receiver) = mpsc::unbounded_channel();
            let watch = runtime
                .network()
                .transport()
                .watch_presence(
                    "coop-sim/ready/*",
                    Arc::new(move |event: PresenceEvent<'_>| {
                        if event.alive {
                            let _ = sender.send(event.key.to_owned());
                        }
                    }),
                )
                .map_err(|error| live_error("cannot watch the others", error))?;
            watches.push((watch, receiver));
        }
        for (index, runtime) in self.runtimes.iter().enumerate() {
            let token = runtime
                .network()
                .transport()
                .declare_presence(&ready_key(index))
                .map_err(|error| live_error("cannot say it is ready", error))?;
            self.ready.push(token);
        }
        let everyone: BTreeSet<String> = (0..self.runtimes.len()).map(ready_key).collect();
        let wait = async {
            for (_, receiver) in &mut watches {
                let mut seen = BTreeSet::new();
                while seen != everyone {
                    match receiver.recv().await {
                        Some(key) => seen.insert(key),
                        None => return false,
                    };
                }
            }
            true
        };
        match tokio::time::timeout(PATIENCE, wait).await {
            Ok(true) => Ok(()),
            _ => Err(SimError::Live(format!(
                "{} peers did not all find each other within {PATIENCE:?}",
                self.runtimes.len()
            ))),
        }
    }

    fn now(&self) -> Timestamp {
        self.runtimes.first().map_or(Timestamp(0), Runtime::now)
    }

    fn input<R>(
        &mut self,
        station: usize,
        handle: impl FnOnce(&mut Services, Timestamp) -> R,
    ) -> R {
        self.runtimes[station].input(handle)
    }

    fn look<R>(&self, station: usize, look: impl FnOnce(&Services) -> R) -> R {
        self.runtimes[station].inspect(look)
    }

    /// Live stations hear the whole site (their runtimes subscribe so).
    fn listen_to(&mut self, _: usize, _: &[Selection]) -> Result<(), SimError> {
        Ok(())
    }

    fn isolate(&mut self, _: Option<usize>) -> Result<(), SimError> {
        Err(SimError::LivePartition)
    }

    fn take_events(&mut self, station: usize) -> Vec<ServiceEvent> {
        let runtime = &mut self.runtimes[station];
        std::iter::from_fn(|| runtime.try_event()).collect()
    }

    /// Sleeps until `step` after the last step was due; a step that is already late starts
    /// at once, and the schedule starts again from now.
    async fn advance(&mut self, step: Duration) {
        let now = Instant::now();
        let due = self.next_step.map_or(now + step, |last| last + step);
        if due > now {
            tokio::time::sleep_until(due).await;
            self.next_step = Some(due);
        } else {
            self.next_step = Some(now);
        }
    }

    fn published(&self) -> u64 {
        self.runtimes
            .iter()
            .map(|runtime| runtime.network().stats().published)
            .sum()
    }

    fn delivered(&self) -> u64 {
        self.runtimes
            .iter()
            .map(|runtime| runtime.network().stats().received)
            .sum()
    }

    fn traffic(&self) -> BTreeMap<MessageKind, Traffic> {
        let tallies: Vec<_> = self.runtimes.iter().map(Runtime::traffic).collect();
        Traffic::sum(&tallies)
    }

    fn links(&self) -> Links {
        match self.pki {
            Some(_) => Links::ZenohQuicMutualTls,
            None => Links::ZenohTcp,
        }
    }

    async fn close(self) -> Result<(), SimError> {
        drop(self.ready);
        for runtime in self.runtimes {
            runtime
                .close()
                .await
                .map_err(|error| live_error("a peer does not close", error))?;
        }
        Ok(())
    }
}
