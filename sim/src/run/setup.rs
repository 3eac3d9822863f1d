//! Setting up a run: the stations' ids, keys and configuration, what each robot hears,
//! and the checks the world makes at every step.

use std::collections::BTreeMap;
use std::sync::Arc;

use crate::picture::Picture;
use crate::world::map::{LaneId, NodeId};
use crate::world::obstacles::scatter_goods;
use crate::world::path::{Crossing, Path};
use crate::world::{Robot, World};
use coop::codes::StationType;
use coop::ids::{IntersectionId, StationId};
use coop::keys::Tiling;
use coop::position::Position;
use coop::random::SplitMix64;
use coop::security::{Freshness, Member, Roster, SigningKey};
use coop::services::ServicesConfig;
use coop::services::guard::{GuardConfig, Zone};
use coop::services::negotiation::{NegotiationConfig, Policy};
use coop::units::{Acceleration, Heading, Speed, YawRate};
use coop::{MessageKind, Motion, Scope, Selection};
use nalgebra::Point2;

use super::driver::Driver;
use super::fleet::Fleet;
use coop::security::Security;

use crate::report::RunReport;
use crate::scenario::{RobotSpec, Scenario};

use super::{Links, SUPERVISOR_ID, SimError, SimPolicy};

/// A report with nothing counted yet.
pub(super) fn empty_report(scenario: &Scenario, policy: SimPolicy, seed: u64) -> RunReport {
    RunReport {
        policy,
        seed,
        collisions: 0,
        emergency_stops: 0,
        near_misses: 0,
        closest_m: None,
        conflict_zone_violations: 0,
        entered_without_grant: 0,
        deadlocks: 0,
        longest_stand_s: 0.0,
        missions_completed: 0,
        mean_intersection_wait_s: 0.0,
        stops: 0,
        distance_m: 0.0,
        goods_passed: 0,
        obstacle_alerts: 0,
        turned_back: 0,
        tasks_skipped: 0,
        grants_returned: 0,
        urgent_requests: 0,
        grants_revoked: 0,
        held_at_occupied_zone: 0,
        messages: 0,
        deliveries: 0,
        secure: false,
        links: Links::MemoryBus,
        traffic: BTreeMap::new(),
        elapsed_s: 0.0,
        picture: Picture {
            title: format!("{}: {policy:?}, seed {seed}", scenario.name),
            trajectories: scenario
                .robots
                .iter()
                .map(|spec| (spec.group, Vec::new()))
                .collect(),
            ..Picture::default()
        },
    }
}

/// The scenario's random goods for `seed`: in the lanes its robots' missions drive, not
/// those they start in. The same seed places them the same way under every policy.
pub(super) fn scattered_goods(scenario: &Scenario, seed: u64) -> Vec<crate::world::sensors::Body> {
    if scenario.random_goods == 0 {
        return Vec::new();
    }
    let map = &scenario.map;
    let mut lanes: Vec<LaneId> = Vec::new();
    for spec in &scenario.robots {
        let mut at = spec.start;
        let rounds = if spec.mission.repeat { 2 } else { 1 };
        for &goal in spec
            .mission
            .goals
            .iter()
            .cycle()
            .take(spec.mission.goals.len() * rounds)
        {
            if let Some(route) = map.route(at, goal) {
                lanes.extend(route.lanes);
            }
            at = goal;
        }
    }
    let starts: Vec<NodeId> = scenario.robots.iter().map(|spec| spec.start).collect();
    lanes.retain(|&lane| {
        let l = map.lane(lane);
        !starts.contains(&l.from) && !starts.contains(&l.to)
    });
    lanes.sort();
    lanes.dedup();
    // Not the emulator's sequence: goods do not move when the network's draws change.
    let mut rng = SplitMix64::new(seed ^ 0x6F62_7374_6163_6C65);
    scatter_goods(
        map,
        &lanes,
        scenario.random_goods,
        crate::scenario::GOODS_TRACKS,
        &mut rng,
    )
}

/// Refuses a robot the world cannot move.
pub(super) fn check_robot(
    map: &crate::world::map::Map,
    robot: usize,
    spec: &RobotSpec,
) -> Result<(), SimError> {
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
pub(super) fn station_config(scenario: &Scenario, policy: SimPolicy) -> ServicesConfig {
    let negotiation = match policy {
        SimPolicy::None | SimPolicy::Aware | SimPolicy::Priority => Policy::PriorityRules,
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
    let zones = scenario
        .map
        .intersections()
        .iter()
        .map(|intersection| {
            let zone = Zone {
                centre: scenario.map.waypoint(intersection.node),
                half_size: intersection.radius,
            };
            (intersection.id, zone)
        })
        .collect();
    ServicesConfig {
        negotiation: NegotiationConfig {
            default_conflicts: scenario.conflicts.clone(),
            ..NegotiationConfig::new(negotiation)
        },
        guard: GuardConfig {
            zones,
            ..GuardConfig::DEFAULT
        },
        // Sensors only: nothing goes out, so nothing comes in.
        transmit: policy != SimPolicy::None,
        ..ServicesConfig::VEHICLE
    }
}

/// Every station's key and the roster of them all, for a run with `secure`. Made up from
/// each station's id: a simulation's keys protect nothing, they only cost what real
/// ones do.
pub(super) struct SiteKeys {
    roster: Arc<Roster>,
}

impl SiteKeys {
    pub(super) fn new(scenario: &Scenario, supervisors: bool) -> Self {
        let robots = (0..scenario.robots.len()).map(robot_id);
        let beacons = scenario
            .map
            .intersections()
            .iter()
            .map(|i| supervisor_of(i.id));
        let members = robots
            .map(|id| (id, StationType::Iav))
            .chain(
                beacons
                    .filter(|_| supervisors)
                    .map(|id| (id, StationType::Beacon)),
            )
            .chain((0..scenario.cameras.len()).map(|k| (camera_id(k), StationType::Beacon)))
            .map(|(id, station_type)| {
                let key = Self::key(id).verifying_key();
                (id, Member { station_type, key })
            })
            .collect();
        Self {
            roster: Arc::new(Roster::new(&scenario.name, members)),
        }
    }

    fn key(station: StationId) -> SigningKey {
        let mut seed = *b"coop-sim: not a secret key .....";
        seed[28..].copy_from_slice(&station.0.to_be_bytes());
        SigningKey::from_bytes(&seed)
    }

    /// The security of station `station`.
    pub(super) fn of(&self, station: StationId) -> Security {
        Security {
            signing_key: Some(Self::key(station)),
            roster: Arc::clone(&self.roster),
            freshness: Freshness::DEFAULT,
        }
    }
}

/// The station id of robot `index` of the scenario.
pub(super) fn robot_id(index: usize) -> StationId {
    StationId(u32::try_from(index + 1).unwrap_or(u32::MAX))
}

pub(super) fn supervisor_of(intersection: IntersectionId) -> StationId {
    StationId(SUPERVISOR_ID.0 + u32::from(intersection.0))
}

/// The station id of camera `index` of the scenario: above every supervisor's.
pub(super) fn camera_id(index: usize) -> StationId {
    let index = u32::try_from(index).unwrap_or(u32::MAX >> 2);
    StationId((SUPERVISOR_ID.0 + (1 << 16)).saturating_add(index))
}

/// The configuration of a ceiling camera that sees `range` metres, in a run whose robots
/// have `robots`: a beacon that reports what it sees as far as it sees, sends (or not) as
/// the robots do, and never supervises.
pub(super) fn camera_config(robots: &ServicesConfig, range: f64) -> ServicesConfig {
    let mut config = ServicesConfig {
        negotiation: robots.negotiation.clone(),
        transmit: robots.transmit,
        ..ServicesConfig::BEACON
    };
    config.cp.observation_distance = range;
    config
}

/// A station of the fleet that chooses what it hears.
#[derive(Debug, Clone, Copy)]
pub(super) struct Hearer {
    /// Its index in the fleet.
    pub(super) station: usize,
    /// Its station id.
    pub(super) id: StationId,
}

/// Has robot `hearer`, at `point` with the intersections `ahead` to cross, hear its
/// [`neighbourhood`] on a tiled site: again whenever it has moved a quarter tile from
/// where it chose (`heard`) or has other intersections ahead.
pub(super) fn keep_hearing(
    fleet: &mut impl Fleet,
    tiling: Tiling,
    hearer: Hearer,
    heard: &mut Option<(Point2<f64>, Vec<IntersectionId>)>,
    point: Point2<f64>,
    ahead: Vec<IntersectionId>,
) -> Result<(), SimError> {
    let quarter = f64::from(tiling.size()) / 4.0;
    let stale = heard.as_ref().is_none_or(|(from, heard_ahead)| {
        (point - from).norm() >= quarter || *heard_ahead != ahead
    });
    if stale {
        let near = neighbourhood(tiling, point, &ahead, hearer.id);
        fleet.listen_to(hearer.station, &near)?;
        *heard = Some((point, ahead));
    }
    Ok(())
}

/// What station `me` at `point` of a tiled site hears: CAM and CPM of the tiles within
/// [`AWARENESS_RADIUS`] of it, the requests at the `intersections` it is about to cross
/// (subscribed on the approach, dropped after: docs/keys.md), the answers addressed to it
/// (those to others it would drop unread), and every alert of the site. A station chooses
/// again once it has moved a quarter tile, so the reach has that much to spare.
pub(super) fn neighbourhood(
    tiling: Tiling,
    point: Point2<f64>,
    intersections: &[IntersectionId],
    me: StationId,
) -> Vec<Selection> {
    let reach = crate::scenario::AWARENESS_RADIUS + f64::from(tiling.size()) / 4.0;
    let tiles = tiling.around(&position(point), reach);
    let intersections = intersections
        .iter()
        .map(|&i| Selection::of(MessageKind::Mcm, Scope::Intersection(i)));
    tiles
        .map(|tile| Selection::any(Scope::Tile(tile)))
        .chain(intersections)
        .chain([
            Selection::of(MessageKind::AckMcm, Scope::AddressedTo(me)),
            Selection::of(MessageKind::Denm, Scope::Site),
        ])
        .collect()
}

/// A path of one point: a robot with nothing to do.
pub(super) fn standing(map: &crate::world::map::Map, at: NodeId) -> Path {
    let route = crate::world::map::Route {
        lanes: Vec::new(),
        length: 0.0,
    };
    Path::new(map, at, &route)
}

/// A site point as a message position (the site is far smaller than the range).
pub(super) fn position(point: Point2<f64>) -> Position {
    Position::from_metres(point).unwrap_or(Position::ORIGIN)
}

/// The motion a CAM states; `None` if out of the message's ranges (never for a robot of
/// the simulator).
pub(super) fn motion(heading: f64, speed: f64) -> Option<Motion> {
    Some(Motion {
        heading: Heading::from_radians(heading).ok()?,
        speed: Speed::from_metres_per_second(speed).ok()?,
        yaw_rate: YawRate::new(0).ok()?,
        longitudinal_acceleration: Acceleration::new(0).ok()?,
    })
}

/// Counts each new pair of robots inside one conflict zone with conflicting maneuvers.
pub(super) fn count_conflicts(
    world: &World,
    drivers: &[Driver],
    config: &ServicesConfig,
    in_conflict: &mut Vec<(usize, usize)>,
    report: &mut RunReport,
) {
    let mut now_in_conflict = Vec::new();
    let inside: Vec<(usize, Crossing)> = drivers
        .iter()
        .enumerate()
        .filter_map(|(index, driver)| Some((index, driver.inside?)))
        .collect();
    for (n, &(a, x)) in inside.iter().enumerate() {
        for &(b, y) in &inside[n + 1..] {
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

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn robots_and_supervisors_never_share_an_id() {
        let supervisors: Vec<StationId> = (0..=u16::MAX)
            .map(|i| supervisor_of(IntersectionId(i)))
            .collect();
        // Up to a fleet far beyond what a run can hold.
        let last_robot = robot_id(10_000_000);
        assert!(
            supervisors.iter().all(|&s| s > last_robot),
            "{last_robot:?}"
        );
        assert!(
            supervisors.windows(2).all(|w| w[0] < w[1]),
            "one id per intersection"
        );
    }
}
