//! The scenarios `coop sim` knows by name: the paper's traffic plan (`bahnes`), its Gazebo
//! crossroads, the deadlock it leaves open, goods and pedestrians (`obstacles`), and a
//! grid for scale; and scenario files ([`file`]).

pub mod file;

use crate::world::map::{Map, MapError, NodeId};
use crate::world::mission::Mission;
use crate::world::motion::Limits;
use crate::world::obstacles::Walker;
use crate::world::sensors::{Body, Shelf};
use crate::world::site::{Aisle, Site, SiteError};
use coop::codes::ObjectClass;
use coop::ids::{IntersectionId, TrackId};
use coop::keys::Tiling;
use coop::services::negotiation::ConflictTable;
use nalgebra::Point2;

/// A site and the robots that work in it.
#[derive(Debug, Clone, PartialEq)]
pub struct Scenario {
    /// Its name.
    pub name: String,
    /// The lane graph.
    pub map: Map,
    /// The robots.
    pub robots: Vec<RobotSpec>,
    /// Goods standing in the aisles from the start.
    pub goods: Vec<Body>,
    /// How many more goods each run scatters in the lanes the robots drive, placed by
    /// the run's seed.
    pub random_goods: usize,
    /// Pedestrians.
    pub walkers: Vec<Walker>,
    /// How the site is cut into tiles for awareness: robots publish CAM and CPM under
    /// their tile and hear the tiles within [`AWARENESS_RADIUS`] (and the intersections
    /// there); `None`: everyone hears the whole site.
    pub tiling: Option<Tiling>,
    /// What the robots' sensors do not see through; none: they see everything in range.
    pub shelves: Vec<Shelf>,
    /// Ceiling cameras: beacons that report by CPM what they see.
    pub cameras: Vec<Camera>,
    /// Which maneuvers conflict at every intersection.
    pub conflicts: ConflictTable,
}

/// A ceiling camera: an infrastructure beacon that sees every robot and person within its
/// range, over the shelves, and reports them by CPM.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Camera {
    /// Where it hangs.
    pub at: Point2<f64>,
    /// How far it sees, m.
    pub range: f64,
}

/// How far round a robot it hears CAM, CPM and intersection traffic on a tiled site, m:
/// twice what its lidar sees, 7 s and more at a robot's top speed.
pub const AWARENESS_RADIUS: f64 = 15.0;
/// The tile side of the grid, m.
pub const GRID_TILE: u32 = 10;

/// One robot of a scenario.
#[derive(Debug, Clone, PartialEq)]
pub struct RobotSpec {
    /// Where it starts.
    pub start: NodeId,
    /// What it has to do.
    pub mission: Mission,
    /// Its drive.
    pub limits: Limits,
    /// Its footprint radius, m.
    pub radius: f64,
    /// The priority of its tasks.
    pub priority: u8,
    /// Its group in the traffic plan (the colour of its trajectory).
    pub group: usize,
}

/// Why a built-in scenario cannot be made as asked.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum ScenarioError {
    /// A name that is not built in.
    #[error("unknown scenario {0:?} (built in: {list})", list = BUILT_IN.join(", "))]
    Unknown(String),
    /// More robots than the scenario has places for, or none.
    #[error("{scenario} takes 1 to {most} robots, not {asked}")]
    Robots {
        /// The scenario.
        scenario: &'static str,
        /// The most it takes.
        most: usize,
        /// What was asked.
        asked: usize,
    },
    /// The site does not hold together.
    #[error(transparent)]
    Site(#[from] SiteError),
    /// The lane graph does not hold together.
    #[error(transparent)]
    Map(#[from] MapError),
}

/// The scenarios known by name.
pub const BUILT_IN: [&str; 6] = [
    "bahnes",
    "crossroads",
    "deadlock",
    "obstacles",
    "blind-corners",
    "grid",
];

/// Track ids of goods start here, pedestrians' at `PEDESTRIAN_TRACKS` (robots count from 1).
pub const GOODS_TRACKS: u16 = 50_000;
/// The first track id of a pedestrian.
pub const PEDESTRIAN_TRACKS: u16 = 60_000;

/// A built-in scenario by name, with `robots` robots where it lets the number vary (its
/// own number when `None`).
///
/// # Errors
/// [`ScenarioError`] for an unknown name or a number of robots it cannot take.
pub fn by_name(name: &str, robots: Option<usize>) -> Result<Scenario, ScenarioError> {
    match name {
        "bahnes" => bahnes(robots.unwrap_or(10)),
        "crossroads" => on_crossroads("crossroads", &first(CROSSROADS, robots, "crossroads")?),
        "deadlock" => on_crossroads("deadlock", &first(DEADLOCK, robots, "deadlock")?),
        "obstacles" => obstacles(),
        "blind-corners" => blind_corners(),
        "grid" => grid(robots.unwrap_or(100)),
        _ => Err(ScenarioError::Unknown(name.to_owned())),
    }
}

/// Four robots, one on each arm, each driving straight across (arm k's opposite is arm
/// (k + 1) mod 4 + 1: 1 ↔ 3, 2 ↔ 4).
const CROSSROADS: &[(usize, usize)] = &[(1, 3), (2, 4), (3, 1), (4, 2)];
/// From the east (1), left is south (4); from the west (3), left is north (2).
const DEADLOCK: &[(usize, usize)] = &[(1, 4), (3, 2)];

fn first(
    trips: &'static [(usize, usize)],
    robots: Option<usize>,
    scenario: &'static str,
) -> Result<Vec<(usize, usize)>, ScenarioError> {
    let asked = robots.unwrap_or(trips.len());
    if asked == 0 || asked > trips.len() {
        return Err(ScenarioError::Robots {
            scenario,
            most: trips.len(),
            asked,
        });
    }
    Ok(trips[..asked].to_vec())
}

/// The Gazebo test of the paper (Figs. 1.11, 1.15): four robots, one on each arm of a
/// crossroads, each driving straight across to the opposite arm at the same time.
///
/// # Errors
/// None in practice: the map is fixed; the error is the map's own check.
pub fn crossroads() -> Result<Scenario, ScenarioError> {
    on_crossroads("crossroads", CROSSROADS)
}

/// The deadlock the paper leaves open (§1.7): two robots facing each other from the east
/// and the west arms, both turning left, so that their paths cross, at exactly the same
/// time and with the same priority. Nothing but the negotiation tells them apart.
///
/// # Errors
/// None in practice: the map is fixed; the error is the map's own check.
pub fn deadlock() -> Result<Scenario, ScenarioError> {
    on_crossroads("deadlock", DEADLOCK)
}

/// Robots on the paper-sized crossroads, one per (start arm, goal arm), all at once.
fn on_crossroads(name: &str, trips: &[(usize, usize)]) -> Result<Scenario, ScenarioError> {
    let map = Map::crossroads(IntersectionId(1), 12.0, 1.5, 2.0)?;
    let robots = trips
        .iter()
        .enumerate()
        .map(|(group, &(start, goal))| robot(NodeId(start), vec![NodeId(goal)], false, group))
        .collect();
    Ok(Scenario {
        name: name.to_owned(),
        map,
        robots,
        goods: Vec::new(),
        random_goods: 0,
        walkers: Vec::new(),
        tiling: None,
        shelves: Vec::new(),
        cameras: Vec::new(),
        conflicts: ConflictTable::All,
    })
}

/// An AMR of the paper's size with the given mission.
fn robot(start: NodeId, goals: Vec<NodeId>, repeat: bool, group: usize) -> RobotSpec {
    RobotSpec {
        start,
        mission: Mission { goals, repeat },
        limits: Limits::AMR,
        radius: 0.3,
        priority: 0,
        group,
    }
}

fn points(list: &[(f64, f64)]) -> Vec<Point2<f64>> {
    list.iter().map(|&(x, y)| Point2::new(x, y)).collect()
}

/// Horizontal aisles (y = 0, 10, 20) are two lanes of 2.5 m; vertical ones two of 1.5 m,
/// too narrow to pass most goods.
const MAIN_LANE: f64 = 2.5;
const SIDE_LANE: f64 = 1.5;
/// Conflict zones reach 2.2 m from an intersection's centre along each aisle.
const ZONE: f64 = 2.2;

/// The red loop: up the first aisle, along the top, down the second, back along the
/// central aisle (the first top-left loop, clockwise).
const RED: &[(f64, f64)] = &[(0.0, 15.0), (7.0, 20.0), (10.0, 15.0), (3.0, 10.0)];
/// The blue loop: as red, but down the fourth aisle.
const BLUE: &[(f64, f64)] = &[
    (0.0, 15.0),
    (27.0, 20.0),
    (30.0, 15.0),
    (25.0, 10.0),
    (3.0, 10.0),
];
/// The yellow loop: along the central aisle to the last one, then the big loop clockwise:
/// down the last aisle, along the bottom, up the first, along the top.
const YELLOW: &[(f64, f64)] = &[
    (40.0, 5.0),
    (37.0, 0.0),
    (3.0, 0.0),
    (0.0, 5.0),
    (0.0, 15.0),
    (37.0, 20.0),
    (40.0, 15.0),
];

/// The paper's traffic plan (after Bahnes et al., §1.5, Figs. 1.9–1.10): a 40 × 20 m
/// warehouse of three horizontal and five vertical two-way aisles. `robots` IAVs (ten in
/// the paper) wait in line on a one-way staging lane that enters the central aisle from
/// the left: three in ten red, three blue, four yellow, in that order. Every run
/// scatters six goods at random places in the lanes they drive.
///
/// Eleven intersections; (0, 10) is entered from the west, east and south, (10, 10) from
/// the north, east and west, (20, 10), (30, 10) and (40, 10) from two sides each.
///
/// # Errors
/// [`ScenarioError::Robots`] for no robots.
pub fn bahnes(robots: usize) -> Result<Scenario, ScenarioError> {
    if robots == 0 {
        return Err(ScenarioError::Robots {
            scenario: "bahnes",
            most: usize::MAX,
            asked: 0,
        });
    }
    let line: Vec<Point2<f64>> = (0..robots)
        .map(|k| Point2::new(-4.0 - 2.0 * k as f64, 10.0))
        .collect();
    let mut aisles = Vec::new();
    for y in [0.0, 10.0, 20.0] {
        aisles.push(Aisle {
            points: points(&[(0.0, y), (40.0, y)]),
            lane_width: MAIN_LANE,
            two_way: true,
        });
    }
    for x in [0.0, 10.0, 20.0, 30.0, 40.0] {
        aisles.push(Aisle {
            points: points(&[(x, 0.0), (x, 20.0)]),
            lane_width: SIDE_LANE,
            two_way: true,
        });
    }
    let back = line.last().copied().unwrap_or(Point2::new(-4.0, 10.0));
    aisles.push(Aisle {
        points: vec![Point2::new(back.x - 2.0, 10.0), Point2::new(0.0, 10.0)],
        lane_width: MAIN_LANE,
        two_way: false,
    });
    let loops = [RED, BLUE, YELLOW];
    let mut stations = line.clone();
    stations.extend(loops.iter().flat_map(|goals| points(goals)));
    let built = Site {
        aisles,
        stations,
        zone_radius: ZONE,
    }
    .build()?;
    let station = |point: Point2<f64>| {
        let index = built
            .map
            .waypoints()
            .iter()
            .position(|p| (p - point).norm() < 1e-6);
        NodeId(index.unwrap_or(0))
    };
    let specs = (0..robots)
        .map(|k| {
            // Three in ten red, three blue, four yellow, in that order.
            let group = match (k * 10 / robots.max(1)).min(9) {
                0..=2 => 0,
                3..=5 => 1,
                _ => 2,
            };
            let goals = points(loops[group]).into_iter().map(station).collect();
            robot(built.stations[k], goals, true, group)
        })
        .collect();
    Ok(Scenario {
        name: "bahnes".to_owned(),
        map: built.map,
        robots: specs,
        goods: Vec::new(),
        random_goods: 6,
        walkers: Vec::new(),
        tiling: None,
        shelves: Vec::new(),
        cameras: Vec::new(),
        conflicts: ConflictTable::All,
    })
}

/// Goods and pedestrians on a small site: a wide main aisle (y = 0) and a wide back aisle
/// (y = 12), lanes of 2.5 m, joined by two narrow aisles (x = 10 and x = 30, lanes of
/// 1.5 m). Four robots shuttle the length of the main aisle, where two goods stand in the
/// eastbound lane with room to pass them and two pedestrians cross to and fro. Two robots
/// run between the back aisle and the main one, whose shortest way is down the aisle at
/// x = 10, where a pallet fills the southbound lane: the first to meet it raises an
/// alert and turns back; the other, told, takes the aisle at x = 30.
///
/// # Errors
/// None in practice: the site is fixed; the error is the site's own check.
pub fn obstacles() -> Result<Scenario, ScenarioError> {
    let wide = |points_: &[(f64, f64)], lane_width| Aisle {
        points: points(points_),
        lane_width,
        two_way: true,
    };
    let built = Site {
        aisles: vec![
            wide(&[(0.0, 0.0), (40.0, 0.0)], MAIN_LANE),
            wide(&[(0.0, 12.0), (40.0, 12.0)], MAIN_LANE),
            wide(&[(10.0, 0.0), (10.0, 12.0)], SIDE_LANE),
            wide(&[(30.0, 0.0), (30.0, 12.0)], SIDE_LANE),
        ],
        stations: points(&[
            (2.0, 0.0),
            (5.0, 0.0),
            (38.0, 0.0),
            (35.0, 0.0),
            (17.0, 12.0),
            (27.0, 12.0),
            (21.0, 0.0),
        ]),
        zone_radius: ZONE,
    }
    .build()?;
    let s = &built.stations;
    let robots = vec![
        robot(s[0], vec![s[2], s[0]], true, 0),
        robot(s[1], vec![s[3], s[1]], true, 0),
        robot(s[2], vec![s[0], s[2]], true, 1),
        robot(s[3], vec![s[1], s[3]], true, 1),
        robot(s[4], vec![s[6], s[4]], true, 2),
        robot(s[5], vec![s[1], s[5]], true, 2),
    ];
    let thing = |track: u16, class, (x, y), radius| Body {
        track_id: TrackId(track),
        class,
        position: Point2::new(x, y),
        yaw: 0.0,
        speed: 0.0,
        radius,
    };
    let goods = vec![
        // In the main aisle's eastbound lane (centre y = -1.25): one towards its left
        // edge, passed on the right, one towards its right edge, passed on the left.
        thing(GOODS_TRACKS, ObjectClass::Object, (16.0, -0.9), 0.35),
        thing(GOODS_TRACKS + 1, ObjectClass::Object, (23.0, -1.8), 0.3),
        // Across the southbound lane of the aisle at x = 10 (centre x = 9.25).
        thing(GOODS_TRACKS + 2, ObjectClass::Object, (9.25, 6.0), 0.6),
    ];
    let walkers = vec![
        Walker::new(
            thing(
                PEDESTRIAN_TRACKS,
                ObjectClass::Pedestrian,
                (19.5, -4.0),
                0.25,
            ),
            Point2::new(19.5, 4.0),
            1.0,
            3.0,
        ),
        Walker::new(
            thing(
                PEDESTRIAN_TRACKS + 1,
                ObjectClass::Pedestrian,
                (36.0, 4.0),
                0.25,
            ),
            Point2::new(36.0, -4.0),
            1.2,
            5.0,
        ),
    ];
    Ok(Scenario {
        name: "obstacles".to_owned(),
        map: built.map,
        robots,
        goods,
        random_goods: 0,
        walkers,
        tiling: None,
        shelves: Vec::new(),
        cameras: Vec::new(),
        conflicts: ConflictTable::All,
    })
}

/// How far the shelves of `blind-corners` stand from an aisle's centre line, m: 0.2 m
/// from its edge.
const SHELF_SETBACK: f64 = 1.7;
/// Where people cross the east-west aisle of `blind-corners`, between shelves, m from the
/// crossing.
const WALKWAY: f64 = 5.5;

/// Blind corners: two narrow two-way aisles cross at one busy intersection, shelves up to
/// their edges on every side, so a robot sees into the other aisle only at the corner.
/// Four robots shuttle along each aisle through the crossing; two people cross the
/// east-west aisle from walkways between the shelves, 5.5 m each side of the crossing. A
/// ceiling camera over the crossing sees all of it.
pub fn blind_corners() -> Result<Scenario, ScenarioError> {
    let aisle = |a, b| Aisle {
        points: points(&[a, b]),
        lane_width: SIDE_LANE,
        two_way: true,
    };
    let (end, goal) = (20.0, 16.0);
    let built = Site {
        aisles: vec![
            aisle((-end, 0.0), (end, 0.0)),
            aisle((0.0, -end), (0.0, end)),
        ],
        stations: points(&[
            (-goal, 0.0),
            (-goal + 4.0, 0.0),
            (goal, 0.0),
            (goal - 4.0, 0.0),
            (0.0, -goal),
            (0.0, -goal + 4.0),
            (0.0, goal),
            (0.0, goal - 4.0),
        ]),
        zone_radius: ZONE,
    }
    .build()?;
    let s = &built.stations;
    // Each shuttles to the far end and back, through the crossing both ways.
    let robots = (0..8)
        .map(|k| {
            let far = k ^ 2;
            robot(s[k], vec![s[far], s[k]], true, k / 4)
        })
        .collect();
    // Each quadrant's shelves, cut by the walkways.
    let (near, far, gap) = (SHELF_SETBACK, end - 2.0, 0.5);
    let mut shelves = Vec::new();
    for (sx, sy) in [(1.0, 1.0), (-1.0, 1.0), (-1.0, -1.0), (1.0, -1.0)] {
        for (from, to) in [(near, WALKWAY - gap), (WALKWAY + gap, far)] {
            let (x0, x1) = (sx * from, sx * to);
            let (y0, y1) = (sy * near, sy * far);
            shelves.push(Shelf {
                min: Point2::new(f64::min(x0, x1), f64::min(y0, y1)),
                max: Point2::new(f64::max(x0, x1), f64::max(y0, y1)),
            });
        }
    }
    let person = |track: u16, x: f64, from: f64| {
        Walker::new(
            Body {
                track_id: TrackId(track),
                class: ObjectClass::Pedestrian,
                position: Point2::new(x, from),
                yaw: 0.0,
                speed: 0.0,
                radius: 0.25,
            },
            Point2::new(x, -from),
            1.0,
            4.0,
        )
    };
    Ok(Scenario {
        name: "blind-corners".to_owned(),
        map: built.map,
        robots,
        goods: Vec::new(),
        random_goods: 0,
        walkers: vec![
            person(PEDESTRIAN_TRACKS, -WALKWAY, -5.0),
            person(PEDESTRIAN_TRACKS + 1, WALKWAY, 5.0),
        ],
        tiling: None,
        shelves,
        cameras: vec![Camera {
            at: Point2::origin(),
            range: 12.0,
        }],
        conflicts: ConflictTable::All,
    })
}

/// The spacing of the grid's aisles, m.
const GRID_SPACING: f64 = 10.0;
/// The grid's conflict zones: where its 3 m aisles cross, and a robot's half length.
const GRID_ZONE: f64 = SIDE_LANE + 0.3;

/// `robots` robots on a square grid of two-way aisles 10 m apart, for scale: M × M
/// intersections with M the smallest that gives every robot its own aisle stretch. Robot
/// k starts in the middle of stretch k and shuttles to the middle of a stretch chosen
/// from k (a fixed scramble, so the same number gives the same site) and back. Every
/// intersection is a crossroads of right-hand lanes, so maneuvers that do not cross
/// (opposite straights, say) may be inside together.
///
/// # Errors
/// [`ScenarioError::Robots`] for no robots.
pub fn grid(robots: usize) -> Result<Scenario, ScenarioError> {
    if robots == 0 {
        return Err(ScenarioError::Robots {
            scenario: "grid",
            most: usize::MAX,
            asked: 0,
        });
    }
    // An M × M grid has 2·M·(M − 1) stretches between intersections.
    let mut m = 2usize;
    while 2 * m * (m - 1) < robots {
        m += 1;
    }
    let side = (m - 1) as f64 * GRID_SPACING;
    let mut aisles = Vec::new();
    for i in 0..m {
        let at = i as f64 * GRID_SPACING;
        for (a, b) in [((0.0, at), (side, at)), ((at, 0.0), (at, side))] {
            aisles.push(Aisle {
                points: points(&[a, b]),
                lane_width: SIDE_LANE,
                two_way: true,
            });
        }
    }
    let mut middles = Vec::new();
    for i in 0..m {
        for j in 0..m - 1 {
            let (along, across) = ((j as f64 + 0.5) * GRID_SPACING, i as f64 * GRID_SPACING);
            middles.push(Point2::new(along, across));
            middles.push(Point2::new(across, along));
        }
    }
    let built = Site {
        aisles,
        stations: middles.clone(),
        zone_radius: GRID_ZONE,
    }
    .build()?;
    let stretches = middles.len();
    let specs = (0..robots)
        .map(|k| {
            // A multiplicative scramble: far away, different for neighbours.
            let goal = (k * 7919 + stretches / 2) % stretches;
            let goal = if goal == k {
                (goal + 1) % stretches
            } else {
                goal
            };
            robot(
                built.stations[k],
                vec![built.stations[goal], built.stations[k]],
                true,
                k % 3,
            )
        })
        .collect();
    Ok(Scenario {
        name: "grid".to_owned(),
        map: built.map,
        robots: specs,
        goods: Vec::new(),
        random_goods: 0,
        walkers: Vec::new(),
        tiling: Tiling::new(GRID_TILE).ok(),
        shelves: Vec::new(),
        cameras: Vec::new(),
        conflicts: ConflictTable::four_way(),
    })
}
