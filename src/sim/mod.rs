//! The simulator (issue 6, under way): robots of the coop-sim world, each a real coop-core
//! station on the virtual-clock memory bus ([`Lockstep`]), every message encoded with the
//! chosen codec. A robot's driver asks for each intersection on its path, holds at the
//! stop line until granted, and tells its station when it enters and leaves; its radar
//! keeps it off whatever is ahead. The world counts what must never happen.

pub mod scenario;

use std::collections::BTreeMap;
use std::time::Duration;

use coop_codecs::CodecId;
use coop_core::codes::StationType;
use coop_core::ids::{IntersectionId, StationId, TaskPriority, Urgency};
use coop_core::message::{MessageKind, Motion};
use coop_core::position::Position;
use coop_core::services::negotiation::{CrossingRequest, NegotiationConfig, Policy, Status};
use coop_core::station::{Station as Core, StationConfig};
use coop_core::units::{Acceleration, Eta, Heading, Speed, YawRate};
use coop_sim::map::NodeId;
use coop_sim::mission::Progress;
use coop_sim::path::{Crossing, Path};
use coop_sim::sensors::lidar;
use coop_sim::svg::Picture;
use coop_sim::world::{Command, Robot, World};
use coop_transport::memory::{MemoryBus, Netem};
use nalgebra::Point2;

use crate::runtime::{Lockstep, RuntimeError, Traffic};
pub use coop_sim::{map, mission, motion, path, sensors, svg, world};
pub use scenario::{RobotSpec, Scenario};

/// Who decides at intersections in a run.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub enum SimPolicy {
    /// The baseline: no negotiation, sensors only.
    None,
    /// Strong cooperation.
    Strong,
    /// A supervisor beacon at every intersection.
    Supervisor,
    /// The priority rules.
    Priority,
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
}

impl Default for SimOptions {
    fn default() -> Self {
        Self {
            seed: 1,
            netem: Netem::delay(Duration::from_millis(2)),
            duration: Duration::from_secs(120),
            codec: CodecId::Uper,
            step: Duration::from_millis(50),
        }
    }
}

/// What one run did.
#[derive(Debug, Clone, PartialEq)]
pub struct RunReport {
    /// Who decided.
    pub policy: SimPolicy,
    /// The seed.
    pub seed: u64,
    /// Bodies that touched.
    pub collisions: u64,
    /// Two robots with conflicting maneuvers in one conflict zone at once.
    pub conflict_zone_violations: u64,
    /// Robots that entered a conflict zone without a grant (the fail-safe rule broken).
    pub entered_without_grant: u64,
    /// Robots that had not finished and had not moved for the last 10 s of the run.
    pub deadlocks: u64,
    /// Tasks finished, over all robots.
    pub missions_completed: u64,
    /// Mean time a robot stood still holding at a stop line, per crossing, s.
    pub mean_intersection_wait_s: f64,
    /// Times a robot came to a halt.
    pub stops: u64,
    /// Distance driven, over all robots, m.
    pub distance_m: f64,
    /// Messages published, over all kinds.
    pub messages: u64,
    /// Messages and encoded bytes, per kind.
    pub traffic: BTreeMap<MessageKind, Traffic>,
    /// The simulated time the run took, s.
    pub elapsed_s: f64,
    /// Trajectories, stops and incidents, to draw (`coop_sim::svg`).
    pub picture: Picture,
}

/// Why a run could not be made.
#[derive(Debug, thiserror::Error)]
pub enum SimError {
    /// The network emulator's configuration.
    #[error("network emulator: {0}")]
    Netem(#[from] coop_transport::memory::NetemError),
    /// A station could not join the bus.
    #[error("station: {0}")]
    Runtime(#[from] RuntimeError),
    /// A station's configuration.
    #[error("station configuration: {0}")]
    Station(#[from] coop_core::station::StationConfigError),
    /// A robot that cannot drive: limits that are not positive, no body, or a start
    /// that is not on the map.
    #[error("robot {robot}: {reason}")]
    Robot {
        /// The robot.
        robot: usize,
        /// What is wrong with it.
        reason: String,
    },
    /// A robot's goal cannot be reached.
    #[error("robot {robot}: {source}")]
    Unreachable {
        /// The robot.
        robot: usize,
        /// Why.
        source: coop_sim::mission::Unreachable,
    },
}

/// How far before its stop line a robot asks to cross, m.
const REQUEST_DISTANCE: f64 = 4.0;
/// Below this speed a robot stands still, m/s.
const STILL: f64 = 0.05;
/// A robot that has not moved for this long at the end of a run is deadlocked.
const STUCK: f64 = 10.0;
const SUPERVISOR_ID: StationId = StationId(1000);

/// One robot's driver: its mission and its place in the negotiation of the crossing ahead.
#[derive(Debug)]
struct Driver {
    station: usize,
    progress: Progress,
    /// The next crossing of its path.
    crossing: usize,
    /// The crossing whose conflict zone it is in, if any.
    inside: Option<Crossing>,
    done: bool,
    still_since: Option<f64>,
    waits: Vec<f64>,
    wait: f64,
}

/// Runs `scenario` under `policy`.
///
/// # Errors
/// [`SimError`] if the network, a station or a robot's mission cannot be set up.
pub async fn run(
    scenario: &Scenario,
    policy: SimPolicy,
    options: &SimOptions,
) -> Result<RunReport, SimError> {
    let map = &scenario.map;
    let bus = MemoryBus::new(options.netem, options.seed)?;
    let mut lockstep = Lockstep::new(bus, &scenario.name, options.codec);
    let config = station_config(scenario, policy);
    let mut world = World::default();
    let mut drivers = Vec::new();
    for (index, spec) in scenario.robots.iter().enumerate() {
        check_robot(map, index, spec)?;
        let id = StationId(u32::try_from(index + 1).unwrap_or(u32::MAX));
        let core = Core::new(config.clone(), id, StationType::Iav)?;
        let station = lockstep.add(core, StationType::Iav).await?;
        let progress = Progress::new(spec.mission.clone());
        let path = path_for(map, &progress, spec.start, index)?;
        world.robots.push(Robot {
            track_id: coop_core::ids::TrackId(u16::try_from(index + 1).unwrap_or(u16::MAX)),
            radius: spec.radius,
            limits: spec.limits,
            motion: coop_sim::motion::Motion::default(),
            path: path.clone().unwrap_or_else(|| standing(map, spec.start)),
        });
        drivers.push(Driver {
            station,
            progress,
            crossing: 0,
            inside: None,
            done: path.is_none(),
            // Robots start at rest: that is not a halt.
            still_since: Some(0.0),
            waits: Vec::new(),
            wait: 0.0,
        });
    }
    if policy == SimPolicy::Supervisor {
        for intersection in map.intersections() {
            let id = supervisor_of(intersection.id);
            let core = Core::new(config.clone(), id, StationType::Beacon)?;
            let station = lockstep.add(core, StationType::Beacon).await?;
            let centre = position(map.waypoint(intersection.node));
            lockstep.input(station, |core, now| core.handle_pose(now, centre, None));
        }
    }
    let mut report = RunReport {
        policy,
        seed: options.seed,
        collisions: 0,
        conflict_zone_violations: 0,
        entered_without_grant: 0,
        deadlocks: 0,
        missions_completed: 0,
        mean_intersection_wait_s: 0.0,
        stops: 0,
        distance_m: 0.0,
        messages: 0,
        traffic: BTreeMap::new(),
        elapsed_s: 0.0,
        picture: Picture {
            title: format!("{}: {policy:?}, seed {}", scenario.name, options.seed),
            trajectories: scenario
                .robots
                .iter()
                .map(|spec| (spec.group, Vec::new()))
                .collect(),
            ..Picture::default()
        },
    };
    let dt = options.step.as_secs_f64();
    let observation = config.cp.observation_distance;
    let mut in_conflict: Vec<(usize, usize)> = Vec::new();
    let mut now = lockstep.now();
    let end = now.plus(options.duration);
    while now < end && !drivers.iter().all(|driver| driver.done) {
        let t = now.millis() as f64 / 1000.0;
        let bodies = world.bodies();
        let mut commands = Vec::with_capacity(drivers.len());
        for (index, driver) in drivers.iter_mut().enumerate() {
            let robot = &world.robots[index];
            let (point, heading) = robot.path.pose(robot.motion.along);
            let pose = (position(point), motion(heading, robot.motion.speed));
            let seen = lidar(&robot.body(), &bodies, observation);
            lockstep.input(driver.station, |core, now| {
                core.handle_pose(now, pose.0, pose.1);
                // A detection the core refuses is counted there; the rest is used.
                let _ = core.handle_scan(now, &seen);
            });
            let command = if driver.done {
                Command {
                    hold_at: Some(robot.motion.along),
                    speed_cap: Some(0.0),
                }
            } else {
                let priority = scenario.robots[index].priority;
                drive(
                    driver,
                    robot,
                    policy,
                    priority,
                    dt,
                    &mut lockstep,
                    &mut report,
                )
            };
            commands.push(command);
        }
        let collisions = world.collisions;
        world.step(dt, &commands);
        if world.collisions > collisions {
            report.picture.incidents.extend(touching(&world));
        }
        for (index, driver) in drivers.iter_mut().enumerate() {
            let robot = &mut world.robots[index];
            let here = robot.path.pose(robot.motion.along).0;
            // A point every 0.5 s draws a smooth enough line.
            if now.millis().is_multiple_of(500) && !driver.done {
                report.picture.trajectories[index].1.push(here);
            }
            let moved = robot.motion.speed >= STILL;
            match (moved, driver.still_since) {
                // Coming to rest at the goal is the end of the task, not a halt.
                (false, None) if !robot.arrived() => {
                    driver.still_since = Some(t);
                    report.stops += 1;
                    report.picture.stops.push(here);
                }
                (false, None) => driver.still_since = Some(t),
                (true, Some(_)) => driver.still_since = None,
                _ => {}
            }
            if !driver.done && robot.arrived() {
                report.distance_m += robot.path.length();
                report.missions_completed += 1;
                let goal = driver.progress.goal().unwrap_or(NodeId(0));
                driver.progress.reached();
                match path_for(map, &driver.progress, goal, index)? {
                    Some(path) => {
                        robot.path = path;
                        robot.motion.along = 0.0;
                        driver.crossing = 0;
                    }
                    None => driver.done = true,
                }
            }
        }
        count_conflicts(&world, &drivers, &config, &mut in_conflict, &mut report);
        now = now.plus(options.step);
        lockstep.run_until(now);
    }
    let t = now.millis() as f64 / 1000.0;
    for (index, driver) in drivers.iter().enumerate() {
        if !driver.done {
            report.distance_m += world.robots[index].motion.along;
            if driver.still_since.is_some_and(|since| t - since >= STUCK) {
                report.deadlocks += 1;
            }
        }
    }
    let waits: Vec<f64> = drivers
        .iter()
        .flat_map(|d| d.waits.iter().copied())
        .collect();
    if !waits.is_empty() {
        report.mean_intersection_wait_s = waits.iter().sum::<f64>() / waits.len() as f64;
    }
    report.collisions = world.collisions;
    report.messages = lockstep.bus().stats().published;
    report.traffic = lockstep.traffic();
    report.elapsed_s = t;
    Ok(report)
}

/// What `driver`'s robot does this step at the next crossing of its path.
fn drive(
    driver: &mut Driver,
    robot: &Robot,
    policy: SimPolicy,
    priority: u8,
    dt: f64,
    lockstep: &mut Lockstep,
    report: &mut RunReport,
) -> Command {
    let along = robot.motion.along;
    let Some(&crossing) = robot.path.crossings().get(driver.crossing) else {
        return Command::default();
    };
    // Standing still near or in the intersection is waiting for it, whatever the policy.
    if robot.motion.speed < STILL && along >= crossing.stop_line - REQUEST_DISTANCE {
        driver.wait += dt;
    }
    if along >= crossing.zone_end {
        driver.waits.push(std::mem::take(&mut driver.wait));
        if policy != SimPolicy::None {
            let _ = lockstep.input(driver.station, |core, now| core.exited_intersection(now));
        }
        driver.crossing += 1;
        driver.inside = None;
        return Command::default();
    }
    if along >= crossing.zone_start && driver.inside.is_none() {
        driver.inside = Some(crossing);
        if policy != SimPolicy::None {
            let entered =
                lockstep.input(driver.station, |core, now| core.entered_intersection(now));
            if entered.is_err() {
                report.entered_without_grant += 1;
            }
        }
    }
    if policy == SimPolicy::None || driver.inside.is_some() {
        return Command::default();
    }
    // Its station is idle between one crossing's CLEARED and the next request.
    let idle = lockstep.station(driver.station).crossing_status() == Status::Idle;
    if idle && along >= crossing.stop_line - REQUEST_DISTANCE {
        let seconds = (crossing.stop_line - along).max(0.0) / robot.limits.max_speed;
        if let Ok(eta) = Eta::from_seconds(seconds).or_else(|_| Eta::new(0)) {
            let request = CrossingRequest {
                maneuver: crossing.maneuver,
                priority: TaskPriority(priority),
                urgency: Urgency(0),
                eta,
            };
            // Idle, so never `Busy`.
            let _ = lockstep.input(driver.station, |core, now| {
                core.request_crossing(now, request)
            });
        }
    }
    let status = lockstep.station(driver.station).crossing_status();
    if matches!(status, Status::Granted | Status::Crossing) {
        return Command::default();
    }
    Command {
        hold_at: Some(crossing.stop_line),
        speed_cap: None,
    }
}

/// Refuses a robot the world cannot move.
fn check_robot(map: &coop_sim::map::Map, robot: usize, spec: &RobotSpec) -> Result<(), SimError> {
    let refuse = |reason: String| Err(SimError::Robot { robot, reason });
    if let Err(error) = spec.limits.validate() {
        return refuse(error.to_string());
    }
    if !(spec.radius.is_finite() && spec.radius > 0.0) {
        return refuse(format!("its radius must be positive, not {}", spec.radius));
    }
    if spec.start.0 >= map.waypoints().len() {
        return refuse(format!(
            "it starts at waypoint {}, which is not on the map",
            spec.start.0
        ));
    }
    Ok(())
}

/// Every station's configuration under `policy`.
fn station_config(scenario: &Scenario, policy: SimPolicy) -> StationConfig {
    let negotiation = match policy {
        SimPolicy::None | SimPolicy::Priority => Policy::PriorityRules,
        SimPolicy::Strong => Policy::StrongCooperation,
        SimPolicy::Supervisor => Policy::Supervisor(
            scenario
                .map
                .intersections()
                .iter()
                .map(|intersection| (intersection.id, supervisor_of(intersection.id)))
                .collect::<BTreeMap<_, _>>(),
        ),
    };
    StationConfig {
        negotiation: NegotiationConfig::new(negotiation),
        ..StationConfig::VEHICLE
    }
}

fn supervisor_of(intersection: IntersectionId) -> StationId {
    StationId(SUPERVISOR_ID.0 + u32::from(intersection.0))
}

/// The path of robot `robot` from `at` to its current goal; `None` when it has none.
fn path_for(
    map: &coop_sim::map::Map,
    progress: &Progress,
    at: NodeId,
    robot: usize,
) -> Result<Option<Path>, SimError> {
    progress
        .path_from(map, at)
        .map_err(|source| SimError::Unreachable { robot, source })
}

/// A path of one point: a robot with nothing to do.
fn standing(map: &coop_sim::map::Map, at: NodeId) -> Path {
    let route = coop_sim::map::Route {
        lanes: Vec::new(),
        length: 0.0,
    };
    Path::new(map, at, &route)
}

/// A site point as a message position (the site is far smaller than the range).
fn position(point: Point2<f64>) -> Position {
    Position::from_metres(point).unwrap_or(Position::ORIGIN)
}

/// The motion a CAM states; `None` if out of the message's ranges (never for a robot of
/// the simulator).
fn motion(heading: f64, speed: f64) -> Option<Motion> {
    Some(Motion {
        heading: Heading::from_radians(heading).ok()?,
        speed: Speed::from_metres_per_second(speed).ok()?,
        yaw_rate: YawRate::new(0).ok()?,
        longitudinal_acceleration: Acceleration::new(0).ok()?,
    })
}

/// Counts each new pair of robots inside one conflict zone with conflicting maneuvers.
fn count_conflicts(
    world: &World,
    drivers: &[Driver],
    config: &StationConfig,
    in_conflict: &mut Vec<(usize, usize)>,
    report: &mut RunReport,
) {
    let mut now_in_conflict = Vec::new();
    for (a, first) in drivers.iter().enumerate() {
        for (b, second) in drivers.iter().enumerate().skip(a + 1) {
            let (Some(x), Some(y)) = (first.inside, second.inside) else {
                continue;
            };
            let (pa, pb) = (&world.robots[a], &world.robots[b]);
            let within = |robot: &Robot, crossing: &Crossing| {
                robot.motion.along >= crossing.zone_start && robot.motion.along < crossing.zone_end
            };
            if x.maneuver.id_intersection == y.maneuver.id_intersection
                && within(pa, &x)
                && within(pb, &y)
                && config
                    .negotiation
                    .table(x.maneuver.id_intersection)
                    .conflicts(&x.maneuver, &y.maneuver)
            {
                now_in_conflict.push((a, b));
            }
        }
    }
    for &(a, _) in now_in_conflict
        .iter()
        .filter(|pair| !in_conflict.contains(pair))
    {
        report.conflict_zone_violations += 1;
        let robot = &world.robots[a];
        report
            .picture
            .incidents
            .push(robot.path.pose(robot.motion.along).0);
    }
    *in_conflict = now_in_conflict;
}

/// Where bodies touch now: the midpoints of touching pairs.
fn touching(world: &World) -> Vec<Point2<f64>> {
    world
        .contacts()
        .iter()
        .map(|(a, b)| nalgebra::center(&a.position, &b.position))
        .collect()
}
