//! ROS 2 without a bridge of ROS's own: a site's messages on ROS 2 topics, laid out on Zenoh
//! the way rmw_zenoh lays out its own (docs/ros2.md), in the `coop_msgs` types of
//! `ros2/coop_msgs`, encoded by [`Cdr`](crate::codec::Cdr).
//!
//! - [`layout`]: rmw_zenoh's keys, liveliness tokens, attachments and GIDs;
//! - [`Bridge`]: mirrors a site to a ROS 2 domain, and with `from_ros` the other way.

mod bridge;
pub mod layout;

pub use bridge::{Bridge, BridgeConfig, BridgeCounts, BridgeError};
pub use layout::RosTopics;
