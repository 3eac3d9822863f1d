//! The `coop` command as a person runs it: each test starts `coop` processes (Zenoh peers
//! on 127.0.0.1 where they join a network) and reads what they print.

#[path = "../../../tests/support/mod.rs"]
mod support;

mod convert;
mod faults;
mod links;
mod network;
mod sim;
mod startup;
mod supervisor;
mod vehicles;
