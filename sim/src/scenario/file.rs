//! Scenarios as files: a site drawn as aisles, named stations on them, robots with task
//! lists of stations (the paper's planner reads its `PositionAction` goals from a file
//! too), goods and pedestrians. JSON, read strictly: an unknown field is an error, not a
//! silent default. The format is in docs/sim.md; examples are in `scenarios/`.

use std::collections::BTreeMap;
use std::path::Path;

use crate::world::map::NodeId;
use crate::world::mission::Mission;
use crate::world::motion::Limits;
use crate::world::obstacles::Walker;
use crate::world::sensors::{Body, Shelf};
use crate::world::site::{Aisle, Site, SiteError};
use coop::codes::ObjectClass;
use coop::ids::TrackId;
use coop::services::negotiation::ConflictTable;
use nalgebra::Point2;
use serde::Deserialize;

use super::{Camera, GOODS_TRACKS, PEDESTRIAN_TRACKS, RobotSpec, Scenario};

/// Why a scenario file cannot be used.
#[derive(Debug, thiserror::Error)]
pub enum ScenarioFileError {
    /// The file cannot be read.
    #[error("{path}: {source}")]
    Io {
        /// The file.
        path: String,
        /// Why.
        source: std::io::Error,
    },
    /// Not the format (with where in the document).
    #[error("{path}: {source}")]
    Format {
        /// The file.
        path: String,
        /// What and where.
        source: serde_path_to_error::Error<serde_json::Error>,
    },
    /// A robot names a station the file does not define.
    #[error("robot {robot}: no station {station:?}")]
    UnknownStation {
        /// The robot, from 0.
        robot: usize,
        /// The name.
        station: String,
    },
    /// A goal or start in the middle of an intersection: a robot standing there would
    /// block the conflict zone and its next crossing would not be negotiated.
    #[error("robot {robot}: station {station:?} is at the centre of an intersection")]
    AtIntersection {
        /// The robot, from 0.
        robot: usize,
        /// The name.
        station: String,
    },
    /// A robot without goals.
    #[error("robot {0}: no goals")]
    NoGoals(usize),
    /// Too many goods or pedestrians for their track ids.
    #[error("too many goods or pedestrians")]
    TooMany,
    /// A size, speed or pause that is not a positive number (a pause may be zero).
    #[error("{0}")]
    Bad(String),
    /// The site does not hold together.
    #[error(transparent)]
    Site(#[from] SiteError),
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct File {
    name: String,
    #[serde(default = "zone_radius")]
    zone_radius: f64,
    aisles: Vec<AisleFile>,
    stations: BTreeMap<String, [f64; 2]>,
    robots: Vec<RobotFile>,
    #[serde(default)]
    goods: Vec<GoodsFile>,
    #[serde(default)]
    random_goods: usize,
    #[serde(default)]
    pedestrians: Vec<PedestrianFile>,
    #[serde(default)]
    shelves: Vec<ShelfFile>,
    #[serde(default)]
    cameras: Vec<CameraFile>,
    #[serde(default)]
    conflicts: ConflictsFile,
}

/// Which maneuvers conflict at every intersection of a file's site.
#[derive(Debug, Default, Deserialize)]
#[serde(rename_all = "snake_case")]
enum ConflictsFile {
    /// One vehicle inside at a time.
    #[default]
    All,
    /// Crossroads of right-hand lanes: maneuvers that do not cross may be inside together.
    FourWay,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct ShelfFile {
    min: [f64; 2],
    max: [f64; 2],
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct CameraFile {
    at: [f64; 2],
    range: f64,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct AisleFile {
    points: Vec<[f64; 2]>,
    lane_width: f64,
    #[serde(default = "yes")]
    two_way: bool,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct RobotFile {
    start: String,
    goals: Vec<String>,
    #[serde(default = "yes")]
    repeat: bool,
    #[serde(default)]
    group: usize,
    #[serde(default)]
    priority: u8,
    #[serde(default = "radius")]
    radius: f64,
    #[serde(default = "max_speed")]
    max_speed: f64,
    #[serde(default = "max_accel")]
    max_accel: f64,
    #[serde(default = "max_decel")]
    max_decel: f64,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct GoodsFile {
    at: [f64; 2],
    radius: f64,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct PedestrianFile {
    from: [f64; 2],
    to: [f64; 2],
    #[serde(default = "walking_speed")]
    speed: f64,
    #[serde(default)]
    pause: f64,
}

fn zone_radius() -> f64 {
    2.2
}
fn yes() -> bool {
    true
}
fn radius() -> f64 {
    0.3
}
fn max_speed() -> f64 {
    Limits::AMR.max_speed
}
fn max_accel() -> f64 {
    Limits::AMR.max_accel
}
fn max_decel() -> f64 {
    Limits::AMR.max_decel
}
fn walking_speed() -> f64 {
    1.0
}

fn point([x, y]: [f64; 2]) -> Point2<f64> {
    Point2::new(x, y)
}

/// Reads the scenario in the file at `path`.
///
/// # Errors
/// [`ScenarioFileError`]: unreadable, not the format, a station unknown or at an
/// intersection's centre, or a site that does not hold together.
pub fn load(path: &Path) -> Result<Scenario, ScenarioFileError> {
    let shown = path.display().to_string();
    let text = std::fs::read_to_string(path).map_err(|source| ScenarioFileError::Io {
        path: shown.clone(),
        source,
    })?;
    parse(&text).map_err(|error| match error {
        ScenarioFileError::Format { source, .. } => ScenarioFileError::Format {
            path: shown,
            source,
        },
        other => other,
    })
}

/// Reads a scenario from its JSON text.
///
/// # Errors
/// As [`load`].
pub fn parse(text: &str) -> Result<Scenario, ScenarioFileError> {
    let mut reader = serde_json::Deserializer::from_str(text);
    let file: File = serde_path_to_error::deserialize(&mut reader).map_err(|source| {
        ScenarioFileError::Format {
            path: "scenario".to_owned(),
            source,
        }
    })?;
    let names: Vec<&String> = file.stations.keys().collect();
    let site = Site {
        aisles: file
            .aisles
            .iter()
            .map(|aisle| Aisle {
                points: aisle.points.iter().copied().map(point).collect(),
                lane_width: aisle.lane_width,
                two_way: aisle.two_way,
            })
            .collect(),
        stations: file.stations.values().copied().map(point).collect(),
        zone_radius: file.zone_radius,
    };
    let built = site.build()?;
    let station = |robot: usize, name: &String| -> Result<NodeId, ScenarioFileError> {
        let index = names
            .iter()
            .position(|known| *known == name)
            .ok_or_else(|| ScenarioFileError::UnknownStation {
                robot,
                station: name.clone(),
            })?;
        let node = built.stations[index];
        if built.map.intersection_at(node).is_some() {
            return Err(ScenarioFileError::AtIntersection {
                robot,
                station: name.clone(),
            });
        }
        Ok(node)
    };
    let mut robots = Vec::new();
    for (index, robot) in file.robots.iter().enumerate() {
        if robot.goals.is_empty() {
            return Err(ScenarioFileError::NoGoals(index));
        }
        let goals = robot
            .goals
            .iter()
            .map(|goal| station(index, goal))
            .collect::<Result<_, _>>()?;
        robots.push(RobotSpec {
            start: station(index, &robot.start)?,
            mission: Mission {
                goals,
                repeat: robot.repeat,
            },
            limits: Limits {
                max_speed: robot.max_speed,
                max_accel: robot.max_accel,
                max_decel: robot.max_decel,
            },
            radius: robot.radius,
            priority: robot.priority,
            group: robot.group,
        });
    }
    let track = |first: u16, index: usize| {
        u16::try_from(index)
            .ok()
            .and_then(|index| first.checked_add(index))
            .map(TrackId)
            .ok_or(ScenarioFileError::TooMany)
    };
    let body = |track_id, class, at, radius| Body {
        track_id,
        class,
        position: point(at),
        yaw: 0.0,
        speed: 0.0,
        radius,
    };
    for (index, goods) in file.goods.iter().enumerate() {
        if !(goods.radius.is_finite() && goods.radius > 0.0) {
            return Err(ScenarioFileError::Bad(format!(
                "goods {index}: radius {} is not positive",
                goods.radius
            )));
        }
    }
    for (index, walk) in file.pedestrians.iter().enumerate() {
        let speed = walk.speed.is_finite() && walk.speed > 0.0;
        let pause = walk.pause.is_finite() && walk.pause >= 0.0;
        if !(speed && pause) {
            return Err(ScenarioFileError::Bad(format!(
                "pedestrian {index}: speed {} must be positive and pause {} not negative",
                walk.speed, walk.pause
            )));
        }
    }
    let finite = |p: [f64; 2]| p.iter().all(|v| v.is_finite());
    for (index, shelf) in file.shelves.iter().enumerate() {
        let ordered = shelf.min[0] < shelf.max[0] && shelf.min[1] < shelf.max[1];
        if !(finite(shelf.min) && finite(shelf.max) && ordered) {
            return Err(ScenarioFileError::Bad(format!(
                "shelf {index}: min {:?} must be below and left of max {:?}",
                shelf.min, shelf.max
            )));
        }
    }
    for (index, camera) in file.cameras.iter().enumerate() {
        if !(finite(camera.at) && camera.range.is_finite() && camera.range > 0.0) {
            return Err(ScenarioFileError::Bad(format!(
                "camera {index}: range {} is not positive",
                camera.range
            )));
        }
    }
    let goods = file
        .goods
        .iter()
        .enumerate()
        .map(|(index, goods)| {
            let id = track(GOODS_TRACKS + 1000, index)?;
            Ok(body(id, ObjectClass::Object, goods.at, goods.radius))
        })
        .collect::<Result<_, ScenarioFileError>>()?;
    let walkers = file
        .pedestrians
        .iter()
        .enumerate()
        .map(|(index, walk)| {
            let id = track(PEDESTRIAN_TRACKS, index)?;
            let person = body(id, ObjectClass::Pedestrian, walk.from, 0.25);
            Ok(Walker::new(person, point(walk.to), walk.speed, walk.pause))
        })
        .collect::<Result<_, ScenarioFileError>>()?;
    Ok(Scenario {
        name: file.name,
        map: built.map,
        robots,
        goods,
        random_goods: file.random_goods,
        walkers,
        tiling: None,
        shelves: file
            .shelves
            .iter()
            .map(|shelf| Shelf {
                min: point(shelf.min),
                max: point(shelf.max),
            })
            .collect(),
        cameras: file
            .cameras
            .iter()
            .map(|camera| Camera {
                at: point(camera.at),
                range: camera.range,
            })
            .collect(),
        conflicts: match file.conflicts {
            ConflictsFile::All => ConflictTable::All,
            ConflictsFile::FourWay => ConflictTable::four_way(),
        },
    })
}
