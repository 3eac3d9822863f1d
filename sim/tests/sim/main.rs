//! The simulator: scenarios run under each policy, on the virtual clock and live, under
//! faults, from files.

#[path = "../../../tests/support/mod.rs"]
mod support;

mod faults;
mod file;
mod live;
mod runs;
mod scenarios;
