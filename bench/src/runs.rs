//! One run of CAMs back to back and its rate, raw Zenoh's or coop's: the measurement that
//! the pubsub, logging, signed and links sections repeat.

use std::sync::Arc;
use std::time::Instant;

use coop::codec::Uper;
use coop::{Cam, Scope, Station};
use zenoh::Wait;

use crate::fixtures::Error;
use crate::peers::{Arrivals, blocking_publisher, cams_matched, counting_subscriber, publish_cams};

/// How a raw subscriber subscribes.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) enum Subscribed {
    /// To the exact key.
    Exact,
    /// With a wildcard.
    Wildcard,
    /// With a wildcard, on a session that declared the key (what coop's transport does).
    WildcardKeyDeclared,
}

/// A throughput.
pub(crate) struct Measured {
    /// Messages per second.
    pub(crate) rate: f64,
}

impl Measured {
    pub(crate) fn of(n: u64, started: Instant) -> Self {
        Self {
            rate: n as f64 / started.elapsed().as_secs_f64(),
        }
    }
}

/// How raw Zenoh's loop hands each payload to `put`.
#[derive(Debug, Clone, Copy)]
pub(crate) enum RawPut<'a> {
    /// A copy of a `Vec`, as an application's serializer hands over its bytes: the buffer
    /// and Zenoh's reference count, two allocations a put.
    Vec,
    /// The same, on a publisher that names this encoding.
    Named(&'a str),
    /// An array of the typical CAM's length, which Zenoh keeps in its count's allocation:
    /// one allocation a put, the fewest for a new buffer each put (coop's transport puts
    /// into a buffer Zenoh hands back: none).
    Array,
}

impl RawPut<'_> {
    fn label(self) -> &'static str {
        match self {
            Self::Vec => "vec",
            Self::Named(_) => "named",
            Self::Array => "array",
        }
    }
}

/// Raw Zenoh: messages per second from put to a counting callback.
pub(crate) async fn raw_throughput(
    a: &zenoh::Session,
    b: &zenoh::Session,
    size: usize,
    n: u64,
    round: usize,
    put: RawPut<'_>,
    subscribed: Subscribed,
) -> Result<Measured, Error> {
    // A key of its own per round: a publisher could otherwise match the subscriber of the
    // round before, whose undeclaration is still on its way, and start too early.
    let prefix = format!("bench/raw/{round}/{}/{subscribed:?}", put.label());
    let key = format!("{prefix}/cam");
    let key_expr = match subscribed {
        Subscribed::Exact => key.clone(),
        Subscribed::Wildcard | Subscribed::WildcardKeyDeclared => format!("{prefix}/*"),
    };
    let _declared = match subscribed {
        Subscribed::WildcardKeyDeclared => Some(b.declare_keyexpr(key.clone()).await?),
        Subscribed::Exact | Subscribed::Wildcard => None,
    };
    let (_subscriber, count) = counting_subscriber(b, key_expr, n).await?;
    let encoding = match put {
        RawPut::Named(encoding) => Some(encoding),
        RawPut::Vec | RawPut::Array => None,
    };
    let publisher = blocking_publisher(a, key, encoding).await?;
    let payload = vec![0x5a_u8; size];
    let array = match put {
        RawPut::Array => Some(
            <[u8; Uper::TYPICAL_CAM_LEN]>::try_from(payload.as_slice()).map_err(|_| {
                format!(
                    "an array put holds the typical CAM's {} bytes, not {size}",
                    Uper::TYPICAL_CAM_LEN
                )
            })?,
        ),
        RawPut::Vec | RawPut::Named(_) => None,
    };
    let started = Instant::now();
    match array {
        Some(array) => {
            for _ in 0..n {
                publisher.put(array).wait()?;
            }
        }
        None => {
            for _ in 0..n {
                publisher.put(payload.clone()).wait()?;
            }
        }
    }
    count.wait("raw").await?;
    Ok(Measured::of(n, started))
}

/// Typed coop: CAMs per second from `publish` to a callback that gets them decoded, or
/// with `queued` to a subscription that a tokio task reads.
pub(crate) async fn typed_throughput(
    sender: &Station,
    receiver: &Station,
    n: u64,
    queued: bool,
    scope: Scope,
) -> Result<Measured, Error> {
    let count = Arrivals::new(n);
    let counter = Arc::clone(&count);
    let (listener, reader) = if queued {
        let mut subscription = receiver.subscribe::<Cam>(scope)?;
        let reader = tokio::spawn(async move {
            while let Some(cam) = subscription.recv().await {
                std::hint::black_box(cam.message.generation_time);
                counter.arrived();
            }
        });
        (None, Some(reader))
    } else {
        let listener = receiver.on::<Cam, _>(scope, move |cam| {
            std::hint::black_box(cam.message.generation_time);
            counter.arrived();
        })?;
        (Some(listener), None)
    };
    let started = publish_cams(sender, n).await?;
    count
        .wait(if queued { "queued" } else { "callback" })
        .await
        .map_err(|error| format!("{error}; the receiver: {:?}", receiver.stats()))?;
    let measured = Measured::of(n, started);
    drop(listener);
    if let Some(reader) = reader {
        reader.abort();
        let _ = reader.await; // cancelled: its subscription is dropped
    }
    if receiver.stats().overflowed > 0 {
        return Err("the queued reader fell behind and lost messages".into());
    }
    // A sender of the next run would otherwise find this subscription (a site-wide one
    // covers it too) still matched while its undeclaration is on its way, and start before
    // its own subscriber is known: its first CAM would be lost.
    cams_matched(sender, false).await?;
    Ok(measured)
}
