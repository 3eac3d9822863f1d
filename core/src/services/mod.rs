//! The cooperative services of a station (DESIGN §5), each a deterministic state machine:
//! inputs come with the time they happen (`handle_*(now, …)`), outputs are drained
//! (`poll_*(now)`), and each says when it next needs to be polled (`next_wakeup`). None
//! reads a clock.
//!
//! - [`ca`]: the cooperative awareness service, which decides when to send a CAM.
//! - [`cp`]: the collective perception service: CPMs of what the sensors see, and the
//!   collision risks of what is too close.
//! - [`den`]: the DENM event service: triggering, repeating and ending own events, and the
//!   table of events heard from others.
//! - [`ldm`]: the local dynamic map of what a station knows of the others.
//! - [`negotiation`]: who crosses an intersection first, over MCM and ACK_MCM.

pub mod ca;
pub mod cp;
pub mod den;
#[cfg(test)]
mod fixtures;
pub mod ldm;
pub mod negotiation;
