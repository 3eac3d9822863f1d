//! Stations of the SDK together: Zenoh peers on 127.0.0.1 (discovery, links, faults,
//! the runtime, the negotiation, security, the ROS 2 bridge) and the in-memory bus.

#[path = "../support/mod.rs"]
mod support;

mod links;
mod memory;
mod negotiation;
mod peers;
mod ros2_bridge;
mod runtime;
mod security;
