//! How a run is made, and why it cannot be.

use std::time::Duration;

use coop::codec::CodecId;
use coop::transport::memory::Netem;

use coop::RuntimeError;

/// Who decides at intersections in a run.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub enum SimPolicy {
    /// The baseline: sensors only. Robots send nothing (no CAM, CPM, DENM or MCM), so
    /// they hear nothing either: each drives on its own lidar and radar.
    None,
    /// V2X awareness without negotiation: robots exchange CAM, CPM and DENM, and plan
    /// round the alerts they hear, but cross intersections as their sensors let them.
    Aware,
    /// Strong cooperation.
    Strong,
    /// A supervisor beacon at every intersection.
    Supervisor,
    /// The priority rules.
    Priority,
}

impl SimPolicy {
    /// Whether robots negotiate intersections under it.
    pub fn negotiates(self) -> bool {
        !matches!(self, Self::None | Self::Aware)
    }
}

/// How a run is made.
#[derive(Debug, Clone, PartialEq)]
pub struct SimOptions {
    /// The seed of the network emulator.
    pub seed: u64,
    /// The network between every two stations.
    pub netem: Netem,
    /// The longest the run may last, simulated.
    pub duration: Duration,
    /// How messages are encoded.
    pub codec: CodecId,
    /// The world's time step.
    pub step: Duration,
    /// Every station signs what it sends and hears only signed messages of the site's
    /// stations (docs/security.md), with keys made up for the run; live, its links are
    /// also QUIC with mutual TLS, with certificates of a CA made up for the run.
    pub secure: bool,
    /// One robot cut off from every other station for a while.
    pub partition: Option<Partition>,
}

/// A robot cut off from every other station (robots and beacons) from `from` to `until`
/// into the run: what it sends reaches nobody, and it hears nobody.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Partition {
    /// The robot, counted from 0 in the scenario's order.
    pub robot: usize,
    /// When the cut starts.
    pub from: Duration,
    /// When it heals.
    pub until: Duration,
}

impl Default for SimOptions {
    fn default() -> Self {
        Self {
            seed: 1,
            netem: Netem::delay(Duration::from_millis(2)),
            duration: Duration::from_secs(120),
            codec: CodecId::Uper,
            step: Duration::from_millis(50),
            secure: false,
            partition: None,
        }
    }
}

/// What the messages of a run travel on.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Links {
    /// The in-memory bus, on the virtual clock.
    MemoryBus,
    /// Zenoh peers over TCP on loopback.
    ZenohTcp,
    /// Zenoh peers over QUIC on loopback, every link with mutual TLS.
    ZenohQuicMutualTls,
}

impl Links {
    /// How the report names it.
    pub fn name(self) -> &'static str {
        match self {
            Self::MemoryBus => "memory bus",
            Self::ZenohTcp => "zenoh tcp",
            Self::ZenohQuicMutualTls => "zenoh quic, mutual tls",
        }
    }
}

/// Why a run could not be made.
#[derive(Debug, thiserror::Error)]
pub enum SimError {
    /// The network emulator's configuration.
    #[error("network emulator: {0}")]
    Netem(#[from] coop::transport::memory::NetemError),
    /// A station could not join the bus.
    #[error("station: {0}")]
    Runtime(#[from] RuntimeError),
    /// A station's configuration.
    #[error("station configuration: {0}")]
    Station(#[from] coop::services::ServicesConfigError),
    /// A robot that cannot drive: limits that are not positive, no body, or a start
    /// that is not on the map.
    #[error("robot {robot}: {reason}")]
    Robot {
        /// The robot.
        robot: usize,
        /// What is wrong with it.
        reason: String,
    },
    /// The Zenoh peers of a live run.
    #[error("live run: {0}")]
    Live(String),
    /// A partition asked of a live run, whose network is the machine's loopback.
    #[error("a live run cannot cut one robot off: its network is the machine's loopback")]
    LivePartition,
    /// A partition of a robot the scenario does not have.
    #[error("partition: there is no robot {robot} (the scenario has {robots})")]
    PartitionRobot {
        /// The robot asked for.
        robot: usize,
        /// How many the scenario has.
        robots: usize,
    },
    /// A robot's goal cannot be reached.
    #[error("robot {robot}: {source}")]
    Unreachable {
        /// The robot.
        robot: usize,
        /// Why.
        source: crate::world::mission::Unreachable,
    },
}
