//! A run: robots of the world, each a real station with its own services, on the
//! virtual-clock memory bus ([`Lockstep`]) or as live Zenoh peers, every message encoded
//! with the chosen codec. Each robot's driver (`driver.rs`) acts on what its sensors see
//! and its station tells it; the world counts what must never happen.

mod driver;
mod fleet;
#[cfg(feature = "zenoh")]
mod live;
mod lockstep;
mod options;
mod setup;
mod variation;

pub use lockstep::Lockstep;
pub use options::{Links, Partition, SimError, SimOptions, SimPolicy};

use std::time::Duration;

use crate::world::map::NodeId;
use crate::world::mission::Progress;
use crate::world::sensors::{Body, Nearby, in_sight, lidar};
use crate::world::{Command, NEARBY_CELL, RADAR_RANGE, Robot, World};
use coop::codes::{ObjectClass, StationType};
use coop::ids::{IntersectionId, StationId};
use coop::services::{Services, ServicesConfig};
use coop::transport::memory::MemoryBus;
use coop::units::Timestamp;
use nalgebra::Point2;

use coop::RuntimeError;

use coop::Traffic;
use driver::{Driver, STILL, Start};
use fleet::Fleet;
use setup::*;

use crate::report::RunReport;
use crate::scenario::Scenario;

/// A robot that has not moved for this long at the end of a run is deadlocked: with
/// requests growing more urgent every 5 s, no fair wait at a stop line lasts that long
/// (`longest_stand_s` shows the long waits that did end).
const STUCK: f64 = 30.0;
/// The first supervisor beacon's id: far above any robot's (robots count from 1), so the
/// two never share an id however large the fleet.
pub(super) const SUPERVISOR_ID: StationId = StationId(1 << 30);

/// Runs `scenario` under `policy`.
///
/// # Errors
/// [`SimError`] if the network, a station or a robot's mission cannot be set up.
pub async fn run(
    scenario: &Scenario,
    policy: SimPolicy,
    options: &SimOptions,
) -> Result<RunReport, SimError> {
    run_watched(scenario, policy, options, |_| {}).await
}

/// [`run`], telling `watch` how far it is (0 to 1 of `options.duration`) every simulated
/// second: for a progress bar.
///
/// # Errors
/// As [`run`].
pub async fn run_watched(
    scenario: &Scenario,
    policy: SimPolicy,
    options: &SimOptions,
    watch: impl FnMut(f64),
) -> Result<RunReport, SimError> {
    let bus = MemoryBus::new(options.netem, options.seed)?;
    let fleet = Lockstep::new(bus, &scenario.name, options.codec).tiled(scenario.tiling);
    drive(scenario, policy, options, fleet, watch).await
}

/// Runs `scenario` under `policy` on the wall clock, every robot (and supervisor beacon) a
/// real Zenoh peer on 127.0.0.1 with its own services and tokio runtime driver; the
/// network is the machine's loopback, so `options.netem` and `options.seed`'s network
/// draws do not apply (the seed still places the goods), and every station hears the
/// whole site, tiled or not. Not deterministic: messages arrive when they do. Call it
/// inside a multi-threaded tokio runtime.
///
/// # Errors
/// As [`run`], and [`SimError::Live`] when the peers cannot be opened or do not find each
/// other within 10 s (peers that do not close at the end are logged, and the report
/// kept).
#[cfg(feature = "zenoh")]
pub async fn run_live(
    scenario: &Scenario,
    policy: SimPolicy,
    options: &SimOptions,
    watch: impl FnMut(f64),
) -> Result<RunReport, SimError> {
    let fleet = live::Live::new(&scenario.name, options.codec, options.secure)?;
    drive(scenario, policy, options, fleet, watch).await
}

/// Steps the world and `fleet` until every robot is done or the time is up.
async fn drive(
    scenario: &Scenario,
    policy: SimPolicy,
    options: &SimOptions,
    fleet: impl Fleet,
    mut watch: impl FnMut(f64),
) -> Result<RunReport, SimError> {
    let mut run = Run::new(scenario, policy, options, fleet).await?;
    run.fleet.ready().await?;
    run.start = run.fleet.now();
    let total = options.duration.as_secs_f64().max(f64::MIN_POSITIVE);
    let mut second = 0;
    // The station of the robot to cut off, and whether it is cut off now.
    let cut = match options.partition {
        Some(partition) => match run.drivers.get(partition.robot) {
            Some(driver) => Some((partition, driver.station)),
            None => {
                return Err(SimError::PartitionRobot {
                    robot: partition.robot,
                    robots: run.drivers.len(),
                });
            }
        },
        None => None,
    };
    let mut isolated = false;
    while run.elapsed() < options.duration && !run.drivers.iter().all(|driver| driver.done) {
        if let Some((partition, station)) = cut {
            let elapsed = run.elapsed();
            let due = elapsed >= partition.from && elapsed < partition.until;
            if due != isolated {
                run.fleet.isolate(due.then_some(station))?;
                isolated = due;
            }
        }
        run.step(options.step).await?;
        let elapsed = run.elapsed();
        if elapsed.as_secs() > second {
            second = elapsed.as_secs();
            watch((elapsed.as_secs_f64() / total).min(1.0));
        }
    }
    watch(1.0);
    run.finish().await
}

/// How far ahead of a robot its station is told its way, m, and in what steps.
const ROUTE_AHEAD: f64 = 8.0;
const ROUTE_STEP: f64 = 1.0;

/// The robot's way from where it is, for its station's lookout.
fn route_ahead(robot: &Robot) -> Vec<Point2<f64>> {
    let (along, end) = (robot.motion.along, robot.path.length());
    let steps = (ROUTE_AHEAD / ROUTE_STEP) as usize;
    (1..=steps)
        .map(|k| along + k as f64 * ROUTE_STEP)
        .take_while(|&at| at - ROUTE_STEP < end)
        .map(|at| robot.path.pose(at.min(end)).0)
        .collect()
}

/// A run under way.
struct Run<'a, F> {
    scenario: &'a Scenario,
    policy: SimPolicy,
    config: ServicesConfig,
    fleet: F,
    /// When the run started, on the fleet's clock.
    start: Timestamp,
    /// When the last step started.
    last_step: Option<Timestamp>,
    /// When trajectories last got a point, s into the run.
    last_point: Option<f64>,
    /// Where each robot was, and the intersections ahead of it, when it last chose what to
    /// hear, on a tiled site.
    heard_from: Vec<Option<(Point2<f64>, Vec<IntersectionId>)>>,
    world: World,
    drivers: Vec<Driver>,
    /// Pairs of robots now inside one zone with conflicting maneuvers.
    in_conflict: Vec<(usize, usize)>,
    /// The ceiling cameras, each with its station.
    cameras: Vec<(usize, crate::scenario::Camera)>,
    /// The robots' lidars' noise, drawn as they scan.
    lidar_noise: variation::LidarNoise,
    report: RunReport,
}

impl<'a, F: Fleet> Run<'a, F> {
    async fn new(
        scenario: &'a Scenario,
        policy: SimPolicy,
        options: &SimOptions,
        mut fleet: F,
    ) -> Result<Self, SimError> {
        let map = &scenario.map;
        let config = station_config(scenario, policy);
        let mut report = empty_report(scenario, policy, options.seed);
        report.secure = options.secure;
        report.links = fleet.links();
        let security = options
            .secure
            .then(|| SiteKeys::new(scenario, policy == SimPolicy::Supervisor));
        let mut world = World::default();
        world.obstacles.clone_from(&scenario.goods);
        world.walkers.clone_from(&scenario.walkers);
        world.shelves.clone_from(&scenario.shelves);
        world
            .obstacles
            .extend(scattered_goods(scenario, options.seed));
        let mut drivers = Vec::new();
        let robots = variation::robots(&scenario.robots, options.seed);
        for (index, (spec, start_after)) in robots.iter().enumerate() {
            check_robot(map, index, spec)?;
            let core = Services::new(config.clone(), robot_id(index), StationType::Iav)?;
            let keys = security.as_ref().map(|keys| keys.of(robot_id(index)));
            let station = fleet.add(core, StationType::Iav, keys).await?;
            let progress = Progress::new(spec.mission.clone());
            let mut driver = Driver::new(station, progress, *start_after);
            let path = driver.plan(map, Start::At(spec.start, None, None), &mut report);
            driver.done = path.is_none();
            world.robots.push(Robot {
                track_id: coop::ids::TrackId(u16::try_from(index + 1).unwrap_or(u16::MAX)),
                radius: spec.radius,
                limits: spec.limits,
                motion: crate::world::motion::Motion::default(),
                path: path.unwrap_or_else(|| standing(map, spec.start)),
            });
            drivers.push(driver);
        }
        if policy == SimPolicy::Supervisor {
            for intersection in map.intersections() {
                let id = supervisor_of(intersection.id);
                let core = Services::new(config.clone(), id, StationType::Beacon)?;
                let keys = security.as_ref().map(|keys| keys.of(id));
                let station = fleet.add(core, StationType::Beacon, keys).await?;
                let centre = map.waypoint(intersection.node);
                if let Some(tiling) = scenario.tiling {
                    let near = neighbourhood(tiling, centre, &[intersection.id], id);
                    fleet.listen_to(station, &near)?;
                }
                let centre = position(centre);
                fleet.input(station, |core, now| core.handle_pose(now, centre, None));
            }
        }
        let mut cameras = Vec::new();
        for (index, camera) in scenario.cameras.iter().enumerate() {
            let id = camera_id(index);
            let core = Services::new(
                camera_config(&config, camera.range),
                id,
                StationType::Beacon,
            )?;
            let keys = security.as_ref().map(|keys| keys.of(id));
            let station = fleet.add(core, StationType::Beacon, keys).await?;
            if let Some(tiling) = scenario.tiling {
                let near = neighbourhood(tiling, camera.at, &[], id);
                fleet.listen_to(station, &near)?;
            }
            let at = position(camera.at);
            fleet.input(station, |core, now| core.handle_pose(now, at, None));
            cameras.push((station, *camera));
        }
        report.picture.goods = world
            .obstacles
            .iter()
            .map(|b| (b.position, b.radius))
            .collect();
        report.picture.walks = world.walkers.iter().map(|w| (w.from, w.to)).collect();
        report.picture.shelves = world.shelves.iter().map(|s| (s.min, s.max)).collect();
        report.picture.cameras = cameras.iter().map(|(_, c)| (c.at, c.range)).collect();
        // Before the first step: a station still hearing the whole site would be handed
        // every robot's first messages.
        let mut heard_from = vec![None; scenario.robots.len()];
        if let Some(tiling) = scenario.tiling {
            for (index, ((driver, robot), heard)) in drivers
                .iter()
                .zip(&world.robots)
                .zip(&mut heard_from)
                .enumerate()
            {
                let point = robot.path.pose(robot.motion.along).0;
                let ahead = driver.intersections_ahead(robot);
                let hearer = Hearer {
                    station: driver.station,
                    id: robot_id(index),
                };
                keep_hearing(&mut fleet, tiling, hearer, heard, point, ahead)?;
            }
        }
        let start = fleet.now();
        Ok(Self {
            scenario,
            policy,
            config,
            fleet,
            start,
            last_step: None,
            last_point: None,
            heard_from,
            world,
            drivers,
            in_conflict: Vec::new(),
            cameras,
            lidar_noise: variation::LidarNoise::new(options.seed),
            report,
        })
    }

    /// How long the run has lasted, on the fleet's clock.
    fn elapsed(&self) -> Duration {
        self.fleet.now().since(self.start)
    }

    /// One step of the world, then of the network up to its end.
    async fn step(&mut self, step: Duration) -> Result<(), SimError> {
        let now = self.fleet.now();
        let t = now.since(self.start).as_secs_f64();
        // On the wall clock a step may start late: the world moves as far as time did, but
        // never so far at once that robots would jump through each other.
        let dt = self
            .last_step
            .map_or(step, |last| now.since(last).min(4 * step));
        let dt = dt.as_secs_f64();
        self.last_step = Some(now);
        let record = self.last_point.is_none_or(|last| t - last >= 0.5 - 1e-6);
        if record {
            self.last_point = Some(t);
        }
        let bodies = self.world.bodies();
        let goods = driver::of_class(&bodies, ObjectClass::Object);
        let robots = driver::of_class(&bodies, ObjectClass::Iav);
        let robots = Nearby::new(&robots, NEARBY_CELL);
        let nearby = Nearby::new(&bodies, NEARBY_CELL);
        let mut context = driver::Step {
            map: &self.scenario.map,
            goods: &goods,
            robots: &robots,
            policy: self.policy,
            dt,
            fleet: &mut self.fleet,
            report: &mut self.report,
        };
        // The lidar sees as far as the radar; the CP service reports only what is within
        // its observation distance, and the guard sees across a zone to the far approaches.
        let observation = self.config.cp.observation_distance.max(RADAR_RANGE);
        let mut commands = Vec::with_capacity(self.drivers.len());
        for (index, driver) in self.drivers.iter_mut().enumerate() {
            let robot = &mut self.world.robots[index];
            let (point, heading) = robot.path.pose(robot.motion.along);
            let pose = (position(point), motion(heading, robot.motion.speed));
            let body = robot.body();
            let shelves = &self.world.shelves;
            let in_view = nearby
                .in_range_of(&body, observation)
                .into_iter()
                .filter(|other| in_sight(body.position, other, shelves));
            let mut seen = lidar(&body, in_view, observation);
            self.lidar_noise.blur(&mut seen);
            let route = route_ahead(robot);
            if let Some(tiling) = self.scenario.tiling {
                let ahead = driver.intersections_ahead(robot);
                let heard = &mut self.heard_from[index];
                let hearer = Hearer {
                    station: driver.station,
                    id: robot_id(index),
                };
                keep_hearing(context.fleet, tiling, hearer, heard, point, ahead)?;
            }
            context.fleet.input(driver.station, |core, now| {
                core.handle_route(&route);
                core.handle_pose(now, pose.0, pose.1);
                // A detection the core refuses is counted there; the rest is used.
                let _ = core.handle_scan(now, &seen);
            });
            let events = context.fleet.take_events(driver.station);
            context.report.grants_revoked += driver.listen(context.map, events);
            // A robot with nothing left to do, or whose shift has not begun, stands.
            if driver.done || driver.waits_to_start(t) {
                commands.push(Command {
                    hold_at: Some(robot.motion.along),
                    speed_cap: Some(0.0),
                });
                continue;
            }
            let before = context.report.obstacle_alerts;
            driver.mind_goods(robot, &mut context);
            if context.report.obstacle_alerts > before {
                context.report.picture.alerts.push(point);
            }
            driver.replan_if_needed(robot, &mut context);
            let priority = self.scenario.robots[index].priority;
            commands.push(driver.drive(robot, &seen, priority, &mut context));
        }
        for (station, camera) in &self.cameras {
            let eye = Body {
                track_id: coop::ids::TrackId(0),
                class: ObjectClass::Unknown,
                position: camera.at,
                yaw: 0.0,
                speed: 0.0,
                radius: 0.0,
            };
            let seen = lidar(&eye, nearby.in_range_of(&eye, camera.range), camera.range);
            self.fleet.input(*station, |core, now| {
                let _ = core.handle_scan(now, &seen);
            });
        }
        let collisions = self.world.collisions;
        self.world.step(dt, &commands);
        if self.world.collisions > collisions {
            let contacts = self.world.contacts();
            self.report.picture.incidents.extend(
                contacts
                    .iter()
                    .map(|(a, b)| nalgebra::center(&a.position, &b.position)),
            );
            if tracing::enabled!(tracing::Level::DEBUG) {
                let pairs: Vec<_> = contacts
                    .iter()
                    .map(|(a, b)| {
                        (
                            a.track_id, a.position, a.speed, b.track_id, b.position, b.speed,
                        )
                    })
                    .collect();
                tracing::debug!(t, ?pairs, "bodies touched");
            }
        }
        for index in 0..self.drivers.len() {
            self.after_step(index, record, t);
        }
        let violations = self.report.conflict_zone_violations;
        count_conflicts(
            &self.world,
            &self.drivers,
            &self.config,
            &mut self.in_conflict,
            &mut self.report,
        );
        if self.report.conflict_zone_violations > violations {
            tracing::debug!(t, pairs = ?self.in_conflict, "robots in conflict inside a zone");
        }
        self.fleet.advance(step).await;
        Ok(())
    }

    /// Records robot `index`'s step (a trajectory point if `record`) and starts its next
    /// task when it has arrived; `t`: seconds into the run.
    fn after_step(&mut self, index: usize, record: bool, t: f64) {
        let driver = &mut self.drivers[index];
        let robot = &mut self.world.robots[index];
        let report = &mut self.report;
        let here = robot.path.pose(robot.motion.along).0;
        // A point every 0.5 s draws a smooth enough line.
        if record && !driver.done {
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
            (true, Some(since)) => {
                report.longest_stand_s = report.longest_stand_s.max(t - since);
                driver.still_since = None;
            }
            _ => {}
        }
        if !driver.done && robot.arrived() {
            report.distance_m += robot.path.length();
            report.missions_completed += 1;
            let goal = driver.progress.goal().unwrap_or(NodeId(0));
            driver.progress.reached();
            let arrived = robot.path.legs().last().map(|leg| leg.lane);
            match driver.plan(
                &self.scenario.map,
                Start::At(goal, Some(here), arrived),
                report,
            ) {
                Some(path) => driver.follow(robot, path),
                None => driver.done = true,
            }
        }
    }

    async fn finish(mut self) -> Result<RunReport, SimError> {
        let t = self.elapsed().as_secs_f64();
        let mut report = self.report;
        for (index, driver) in self.drivers.iter().enumerate() {
            if !driver.done {
                let robot = &self.world.robots[index];
                report.distance_m += robot.motion.along;
                if let Some(since) = driver.still_since {
                    report.longest_stand_s = report.longest_stand_s.max(t - since);
                }
                if driver.still_since.is_some_and(|since| t - since >= STUCK) {
                    report.deadlocks += 1;
                    tracing::info!(
                        robot = index,
                        at = ?robot.path.pose(robot.motion.along),
                        since = ?driver.still_since,
                        crossing = driver.crossing,
                        status = ?self.fleet.crossing_status(driver.station),
                        "stuck at the end of the run"
                    );
                }
            }
        }
        let waits: Vec<f64> = self
            .drivers
            .iter_mut()
            .flat_map(|d| std::mem::take(&mut d.waits))
            .collect();
        if !waits.is_empty() {
            report.mean_intersection_wait_s = waits.iter().sum::<f64>() / waits.len() as f64;
        }
        report.collisions = self.world.collisions;
        report.emergency_stops = self.world.emergency_stops;
        report.near_misses = self.world.near_misses;
        report.closest_m = self.world.closest;
        report.messages = self.fleet.published();
        report.deliveries = self.fleet.delivered();
        report.traffic = self.fleet.traffic();
        report.elapsed_s = t;
        // The run is over and counted: a peer that does not close cleanly is worth a
        // warning, not the report.
        if let Err(error) = self.fleet.close().await {
            tracing::warn!(%error, "the run's stations did not all close");
        }
        Ok(report)
    }
}
