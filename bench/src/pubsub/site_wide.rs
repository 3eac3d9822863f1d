//! CAM throughput to a site-wide subscriber: `on::<Cam>(Site)`, whose key expression has a
//! wildcard, against a raw subscriber with a wildcard (Zenoh matches such samples anew
//! each time, unless the receiving session declared their key, which coop's transport
//! does) and against the raw exact key.

use std::fmt::Write as _;

use coop::{Scope, Station};

use crate::fixtures::{Error, cam_size};
use crate::peers::station;
use crate::runs::{RawPut, Subscribed, raw_throughput, typed_throughput};
use crate::timing::median;

/// What the rounds measured, in messages a second.
#[derive(Default)]
pub(super) struct SiteWide {
    raw_wildcard: Vec<f64>,
    raw_declared: Vec<f64>,
    typed_site: Vec<f64>,
}

impl SiteWide {
    /// One round of each way, a quarter of `n` CAMs each, from `a` to `receiver` on `b`;
    /// coop's sender is station `102 + 10 * round`.
    pub(super) async fn round(
        &mut self,
        (a, b): (&zenoh::Session, &zenoh::Session),
        receiver: &Station,
        n: u64,
        round: usize,
    ) -> Result<(), Error> {
        let wildcard =
            |subscribed| raw_throughput(a, b, cam_size(), n / 4, round, RawPut::Vec, subscribed);
        self.raw_wildcard
            .push(wildcard(Subscribed::Wildcard).await?.rate);
        self.raw_declared
            .push(wildcard(Subscribed::WildcardKeyDeclared).await?.rate);
        let site_sender = station(a, 102 + 10 * round as u32, 1, true).await?;
        let typed = typed_throughput(&site_sender, receiver, n / 4, false, Scope::Site);
        self.typed_site.push(typed.await?.rate);
        Ok(())
    }

    /// The table, the medians of the rounds; `raw_exact` is raw Zenoh's rate on the exact
    /// key.
    pub(super) fn table(&self, n: u64, raw_exact: f64) -> String {
        let raw_wildcard = median(self.raw_wildcard.clone());
        let raw_declared = median(self.raw_declared.clone());
        let typed_site = median(self.typed_site.clone());
        let mut out = String::new();
        let _ = writeln!(
            out,
            "\nCAM throughput to a site-wide subscriber (a wildcard), {} messages (msg/s):",
            n / 4
        );
        let _ = writeln!(
            out,
            "  raw zenoh put → callback on …/*  {raw_wildcard:>8.0}"
        );
        let _ = writeln!(
            out,
            "  the same, the key declared by b  {raw_declared:>8.0}   ratio {:.2}×",
            raw_declared / raw_wildcard
        );
        let _ = writeln!(
            out,
            "  coop publish → on::<Cam>(Site)   {typed_site:>8.0}   ratio {:.2}× ({:.2}× raw on the exact key)",
            typed_site / raw_wildcard,
            typed_site / raw_exact
        );
        out
    }
}
