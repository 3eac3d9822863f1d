//! coop's warehouse simulator, `coop sim` (docs/sim.md): robots drive a site's lane graph,
//! every one a real coop station that encodes and decodes real messages, on the in-memory
//! bus and its network emulator under a virtual clock (the same seed, the same run), or as
//! Zenoh peers on 127.0.0.1 under the wall clock.
//!
//! - [`world`]: the site as a lane graph and what moves on it: robots' motion and paths,
//!   their sensors, missions, goods and pedestrians. Deterministic, with no clock or I/O.
//! - [`scenario`]: the built-in sites (the paper's plan, a crossroads, a deadlock case, a
//!   grid of any size) and scenario files.
//! - [`run`], [`run_watched`], [`run_live`]: one run of a scenario under a policy, every
//!   robot's driver acting on what its sensors see and its station tells it, the world
//!   counting what must never happen; [`Lockstep`] steps stations on the virtual clock.
//! - [`report`]: what a run did, and `report.json` of a set of runs; [`picture`]: an SVG
//!   of each run's trajectories, stops and incidents.

#![forbid(unsafe_code)]

pub mod picture;
pub mod report;
mod run;
pub mod scenario;
pub mod world;

#[cfg(feature = "zenoh")]
pub use run::run_live;
pub use run::{Links, Lockstep, Partition, SimError, SimOptions, SimPolicy, run, run_watched};
