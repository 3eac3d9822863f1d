//! What a run did, and the report of a set of runs (`report.json`).

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use coop::{MessageKind, Traffic};

use crate::Links;
use crate::picture::Picture;
use crate::scenario::Scenario;
use crate::{Partition, SimPolicy};

/// What one run did.
#[derive(Debug, Clone, PartialEq)]
pub struct RunReport {
    /// Who decided.
    pub policy: SimPolicy,
    /// The seed.
    pub seed: u64,
    /// Bodies that touched.
    pub collisions: u64,
    /// Times a robot's safety stop braked harder than its service brake could.
    pub emergency_stops: u64,
    /// A moving robot and another robot or a person that came within 0.25 m (edge to
    /// edge) without touching, once per pair per approach.
    pub near_misses: u64,
    /// The least gap, edge to edge, between a moving robot and another robot or a
    /// person, m (`None`: none came within 1 m).
    pub closest_m: Option<f64>,
    /// Two robots with conflicting maneuvers in one conflict zone at once.
    pub conflict_zone_violations: u64,
    /// Robots that entered a conflict zone without a grant (the fail-safe rule broken).
    pub entered_without_grant: u64,
    /// Robots that had not finished and had not moved for the last 30 s of the run.
    pub deadlocks: u64,
    /// The longest any robot stood still on its way (waiting at a line, behind another,
    /// for a pedestrian), s.
    pub longest_stand_s: f64,
    /// Tasks finished, over all robots.
    pub missions_completed: u64,
    /// Mean time a robot stood still holding at a stop line, per crossing, s.
    pub mean_intersection_wait_s: f64,
    /// Times a robot came to a halt.
    pub stops: u64,
    /// Distance driven, over all robots, m.
    pub distance_m: f64,
    /// Goods passed by swerving within the lane.
    pub goods_passed: u64,
    /// Alerts raised for goods that could not be passed.
    pub obstacle_alerts: u64,
    /// Times a robot turned back before goods it could not pass.
    pub turned_back: u64,
    /// Goals skipped because no way led there.
    pub tasks_skipped: u64,
    /// Grants given back because a robot waiting ahead kept them from being used.
    pub grants_returned: u64,
    /// Requests made again, more urgently, after 5 s of waiting at a stop line.
    pub urgent_requests: u64,
    /// Grants the watchdog took back before the robot was committed (a station the grant
    /// rested on fell silent, this one stalled, or a conflicting robot was inside).
    pub grants_revoked: u64,
    /// Steps a granted robot held at its stop line because its lidar saw another robot in
    /// the conflict zone.
    pub held_at_occupied_zone: u64,
    /// Messages published, over all kinds.
    pub messages: u64,
    /// Message copies handed to stations that subscribed to them (what the stations had
    /// to decode and handle): tiled sites keep this growing with local density.
    pub deliveries: u64,
    /// Whether every message was signed; `traffic`'s bytes are then the signed ones.
    pub secure: bool,
    /// What the messages travelled on.
    pub links: Links,
    /// Messages and encoded bytes, per kind.
    pub traffic: BTreeMap<MessageKind, Traffic>,
    /// The simulated time the run took, s.
    pub elapsed_s: f64,
    /// Trajectories, stops and incidents, to draw (`crate::picture`).
    pub picture: Picture,
}

impl RunReport {
    /// The policy's name in the report (`none`, `aware`, `strong`, `supervisor`, `priority`).
    pub fn policy_name(&self) -> String {
        format!("{:?}", self.policy).to_lowercase()
    }

    /// The run as an entry of `report.json`'s `runs`.
    pub fn to_json(&self) -> serde_json::Value {
        let per_kind = |field: fn(&Traffic) -> u64| {
            self.traffic
                .iter()
                .map(|(kind, traffic)| {
                    (
                        kind.name().to_owned(),
                        serde_json::Value::from(field(traffic)),
                    )
                })
                .collect::<serde_json::Map<_, _>>()
        };
        serde_json::json!({
            "policy": self.policy_name(),
            "seed": self.seed,
            "collisions": self.collisions,
            "emergency_stops": self.emergency_stops,
            "near_misses": self.near_misses,
            "closest_m": self.closest_m,
            "conflict_zone_violations": self.conflict_zone_violations,
            "entered_without_grant": self.entered_without_grant,
            "deadlocks": self.deadlocks,
            "longest_stand_s": self.longest_stand_s,
            "missions_completed": self.missions_completed,
            "mean_intersection_wait_s": self.mean_intersection_wait_s,
            "stops": self.stops,
            "distance_m": self.distance_m,
            "goods_passed": self.goods_passed,
            "obstacle_alerts": self.obstacle_alerts,
            "turned_back": self.turned_back,
            "tasks_skipped": self.tasks_skipped,
            "grants_returned": self.grants_returned,
            "grants_revoked": self.grants_revoked,
            "held_at_occupied_zone": self.held_at_occupied_zone,
            "urgent_requests": self.urgent_requests,
            "messages": per_kind(|t| t.messages),
            "deliveries": self.deliveries,
            "bytes": per_kind(|t| t.bytes),
            "simulated_s": self.elapsed_s,
        })
    }
}

/// The emulated network a set of runs had, as `report.json` gives it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct EmulatedNetwork {
    /// The mean probability that a message is lost on a link.
    pub loss: f64,
    /// The mean length of a burst of losses, in messages, where losses come in bursts.
    pub burst: Option<f64>,
    /// One-way latency of every link, ms.
    pub latency_ms: u64,
    /// One robot cut off for a while.
    pub partition: Option<Partition>,
}

/// The report of a set of runs of one scenario: `report.json`, and a picture of each run
/// asked for, written together into one folder.
#[derive(Debug)]
pub struct Report {
    json: serde_json::Map<String, serde_json::Value>,
    runs: Vec<serde_json::Value>,
    links: Option<Links>,
    /// (file name, SVG).
    pictures: Vec<(String, String)>,
}

impl Report {
    /// An empty report of runs of `scenario`, on the wall clock (`live`) or the virtual
    /// one, signed or not, on `network` where it is emulated.
    pub fn new(
        scenario: &Scenario,
        live: bool,
        secure: bool,
        network: Option<EmulatedNetwork>,
    ) -> Self {
        let network = network.map(|n| {
            serde_json::json!({
                "loss": n.loss,
                "burst": n.burst,
                "latency_ms": n.latency_ms,
                "partition": n.partition.map(|p| serde_json::json!({
                    "robot": p.robot,
                    "from_s": p.from.as_secs_f64(),
                    "until_s": p.until.as_secs_f64(),
                })),
            })
        });
        let mut json = serde_json::Map::new();
        json.insert("scenario".into(), scenario.name.clone().into());
        json.insert("clock".into(), if live { "wall" } else { "virtual" }.into());
        json.insert(
            "tile_size_m".into(),
            scenario.tiling.map(|t| t.size()).into(),
        );
        json.insert("secure".into(), secure.into());
        json.insert("network".into(), network.into());
        Self {
            json,
            runs: Vec::new(),
            links: None,
            pictures: Vec::new(),
        }
    }

    /// Adds a run of the scenario, with its picture (drawn on `scenario`'s map) if asked.
    pub fn add(&mut self, scenario: &Scenario, run: &RunReport, with_picture: bool) {
        self.runs.push(run.to_json());
        self.links = Some(run.links);
        if with_picture {
            self.pictures.push((
                format!("{}-{}.svg", scenario.name, run.policy_name()),
                crate::picture::render(&scenario.map, &run.picture),
            ));
        }
    }

    /// How many pictures it holds.
    pub fn pictures(&self) -> usize {
        self.pictures.len()
    }

    /// The whole `report.json`.
    pub fn to_json(&self) -> serde_json::Value {
        let mut json = self.json.clone();
        // What the messages travelled on, as the runs report it (all alike).
        json.insert("links".into(), self.links.map(Links::name).into());
        json.insert("runs".into(), self.runs.clone().into());
        serde_json::Value::Object(json)
    }

    /// Writes `report.json` and the pictures into `dir`, made if needed; returns the path
    /// of `report.json`.
    ///
    /// # Errors
    /// When the folder or a file cannot be written.
    pub fn write(&self, dir: &Path) -> std::io::Result<PathBuf> {
        std::fs::create_dir_all(dir)?;
        let path = dir.join("report.json");
        let text = serde_json::to_string_pretty(&self.to_json()).map_err(std::io::Error::other)?;
        std::fs::write(&path, text + "\n")?;
        for (name, svg) in &self.pictures {
            std::fs::write(dir.join(name), svg)?;
        }
        Ok(path)
    }
}
