//! Issue 9's aims for coop's figures against raw Zenoh's, and how a figure is judged.

/// Typed throughput at least this fraction of raw Zenoh's.
pub(super) const THROUGHPUT_AIM: f64 = 0.9;
/// A round trip (its median) at most this multiple of raw Zenoh's.
pub(super) const ROUND_TRIP_AIM: f64 = 1.1;

/// How a figure printed next to its aim is judged.
pub(super) fn verdict(met: bool) -> &'static str {
    if met { "met" } else { "not met" }
}
