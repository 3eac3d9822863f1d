//! The warehouse world of `coop sim` (DESIGN §7, issue 6): the site as a lane graph and the
//! robots' motion along it. Deterministic and free of clocks and I/O like coop-core; the
//! `coop` crate runs real coop-core stations in it.

#![forbid(unsafe_code)]

pub mod map;
pub mod mission;
pub mod motion;
pub mod obstacles;
pub mod path;
pub mod sensors;
pub mod site;
pub mod world;

#[cfg(test)]
mod fixtures {
    use nalgebra::Point2;

    use crate::map::{Lane, Map, NodeId};
    use crate::path::Path;

    /// A straight one-way aisle along x from the origin, 2 m wide, as a path.
    pub(crate) fn aisle(length: f64) -> Path {
        let waypoints = vec![Point2::new(0.0, 0.0), Point2::new(length, 0.0)];
        let lanes = vec![Lane {
            from: NodeId(0),
            to: NodeId(1),
            width: 2.0,
        }];
        let map = Map::new(waypoints, lanes, vec![]).expect("a valid aisle");
        let route = map.route(NodeId(0), NodeId(1)).expect("a route along it");
        Path::new(&map, NodeId(0), &route)
    }
}
pub mod svg;
