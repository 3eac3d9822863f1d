//! A live fleet: every station a real Zenoh peer on 127.0.0.1 (multicast off, explicit
//! endpoints, each peer connected to every one before it), driven by its own
//! [`Runtime`] on the wall clock.

use std::collections::{BTreeMap, BTreeSet};
use std::sync::Arc;
use std::time::Duration;

use coop_codecs::CodecId;
use coop_core::codes::StationType;
use coop_core::keys::Selection;
use coop_core::message::MessageKind;
use coop_core::station::{Station as Core, StationEvent};
use coop_core::units::Timestamp;
use coop_transport::zenoh::ZenohConfig;
use coop_transport::{Declaration, PresenceEvent};
use tokio::sync::mpsc;
use tokio::time::Instant;

use super::SimError;
use super::fleet::Fleet;
use crate::runtime::{Runtime, Traffic};
use crate::station::{Security, Station};

/// How long the peers may take to find each other.
const PATIENCE: Duration = Duration::from_secs(10);

/// The stations of a live run.
pub(super) struct Live {
    site: String,
    codec: CodecId,
    /// The loopback port each peer listens on.
    ports: Vec<u16>,
    runtimes: Vec<Runtime>,
    /// The tokens that told the others a station was ready, kept for the run.
    ready: Vec<Declaration>,
    /// When the next step is due.
    next_step: Option<Instant>,
}

impl Live {
    pub(super) fn new(site: &str, codec: CodecId) -> Self {
        Self {
            site: site.to_owned(),
            codec,
            ports: Vec::new(),
            runtimes: Vec::new(),
            ready: Vec::new(),
            next_step: None,
        }
    }
}

fn live_error(what: &str, error: impl std::fmt::Display) -> SimError {
    SimError::Live(format!("{what}: {error}"))
}

/// A loopback port nobody listens on now.
fn free_port() -> Result<u16, SimError> {
    std::net::TcpListener::bind("127.0.0.1:0")
        .and_then(|listener| listener.local_addr())
        .map(|address| address.port())
        .map_err(|error| live_error("no free loopback port", error))
}

fn endpoint(port: u16) -> String {
    format!("tcp/127.0.0.1:{port}")
}

/// The presence key by which station `index` says it has subscribed.
fn ready_key(index: usize) -> String {
    format!("coop-sim/ready/{index}")
}

impl Fleet for Live {
    async fn add(
        &mut self,
        core: Core,
        station_type: StationType,
        security: Option<Security>,
    ) -> Result<usize, SimError> {
        let port = free_port()?;
        let connect: Vec<String> = self.ports.iter().map(|&p| endpoint(p)).collect();
        let config = ZenohConfig::local_peer(&[endpoint(port)], &connect);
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

    fn input<R>(&mut self, station: usize, handle: impl FnOnce(&mut Core, Timestamp) -> R) -> R {
        self.runtimes[station].input(handle)
    }

    fn look<R>(&self, station: usize, look: impl FnOnce(&Core) -> R) -> R {
        self.runtimes[station].inspect(look)
    }

    /// Live stations hear the whole site (their runtimes subscribe so).
    fn listen_to(&mut self, _: usize, _: &[Selection]) -> Result<(), SimError> {
        Ok(())
    }

    fn take_events(&mut self, station: usize) -> Vec<StationEvent> {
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
