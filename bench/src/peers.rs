//! The pieces a measurement on Zenoh is built of: raw publishers and subscribers that
//! count, coop stations on existing sessions, and the waits for them to match.

use std::sync::Arc;
use std::sync::atomic::{AtomicU64, Ordering};
use std::time::{Duration, Instant};

use coop::Station;
use coop::ids::StationId;
use coop::security::Security;
use coop::transport::zenoh::ZenohTransport;
use zenoh::qos::CongestionControl;

use crate::fixtures::{Error, InTurn, cam};

/// Runs `section` on a runtime of two worker threads, as a station on this machine would.
pub(crate) fn on_runtime(
    section: impl std::future::Future<Output = Result<String, Error>>,
) -> Result<String, Error> {
    tokio::runtime::Builder::new_multi_thread()
        .worker_threads(2)
        .enable_all()
        .build()?
        .block_on(section)
}

/// A raw publisher of `key` on `session`, naming `encoding` if one is given, that blocks
/// when Zenoh's queue is full (so that every message counts), once a subscriber matched.
pub(crate) async fn blocking_publisher(
    session: &zenoh::Session,
    key: String,
    encoding: Option<&str>,
) -> Result<zenoh::pubsub::Publisher<'static>, Error> {
    let publisher = session
        .declare_publisher(key)
        .congestion_control(CongestionControl::Block);
    let publisher = match encoding {
        Some(encoding) => publisher.encoding(zenoh::bytes::Encoding::from(encoding)),
        None => publisher,
    }
    .await?;
    wait_matching(&publisher).await?;
    Ok(publisher)
}

/// Waits until a subscriber matches `publisher` (10 s at most).
pub(crate) async fn wait_matching(publisher: &zenoh::pubsub::Publisher<'_>) -> Result<(), Error> {
    let deadline = Instant::now() + Duration::from_secs(10);
    while !publisher.matching_status().await?.matching() {
        if Instant::now() > deadline {
            return Err("no subscriber matched within 10 s".into());
        }
        tokio::time::sleep(Duration::from_millis(5)).await;
    }
    Ok(())
}

/// Messages counted as they arrive, with a wake-up for whoever waits for the last: a
/// waiter that polled would take the receiving threads' processor time (two cores here)
/// while they drain what the sender queued. On cache lines of its own, since the receiving
/// thread bumps the count on every message: an allocation next to it that the sending
/// thread writes as often would share them.
#[repr(align(128))]
pub(crate) struct Arrivals {
    count: AtomicU64,
    /// The count to wake the waiter at; moved on by [`Arrivals::expect`] between chunks.
    target: AtomicU64,
    all_in: tokio::sync::Notify,
}

impl Arrivals {
    /// A count that wakes its waiter at `target` arrivals.
    pub(crate) fn new(target: u64) -> Arc<Self> {
        Arc::new(Self {
            count: AtomicU64::new(0),
            target: AtomicU64::new(target),
            all_in: tokio::sync::Notify::new(),
        })
    }

    /// Counts one message.
    pub(crate) fn arrived(&self) {
        if self.count.fetch_add(1, Ordering::AcqRel) + 1 == self.target.load(Ordering::Relaxed) {
            self.all_in.notify_one();
        }
    }

    /// Wakes the waiter at `more` arrivals after those so far, once all that was expected
    /// before has arrived.
    pub(crate) fn expect(&self, more: u64) {
        let so_far = self.count.load(Ordering::Acquire);
        self.target.store(so_far + more, Ordering::Relaxed);
    }

    /// Waits for the target (60 s at most); `what` names the run in the error.
    pub(crate) async fn wait(&self, what: &str) -> Result<(), Error> {
        let all_in = self.all_in.notified();
        if tokio::time::timeout(Duration::from_secs(60), all_in)
            .await
            .is_err()
        {
            let got = self.count.load(Ordering::Acquire);
            let target = self.target.load(Ordering::Relaxed);
            return Err(format!("{what}: {got} of {target} arrived").into());
        }
        Ok(())
    }
}

/// A raw subscriber on `session` that counts `n` samples, touching their bytes as a
/// decoder would have to.
pub(crate) async fn counting_subscriber(
    session: &zenoh::Session,
    key_expr: String,
    n: u64,
) -> Result<(zenoh::pubsub::Subscriber<()>, Arc<Arrivals>), Error> {
    let count = Arrivals::new(n);
    let counter = Arc::clone(&count);
    let subscriber = session
        .declare_subscriber(key_expr)
        .callback(move |sample| {
            std::hint::black_box(sample.payload().to_bytes().len());
            counter.arrived();
        })
        .await?;
    Ok((subscriber, count))
}

/// A station on an existing session; its queues hold a whole run, so that the queued
/// reader measures speed, not the queue's size.
pub(crate) async fn station(
    session: &zenoh::Session,
    id: u32,
    queue: usize,
    block: bool,
) -> Result<Station, Error> {
    secure_station(session, id, queue, block, None).await
}

/// [`station`], signing and verifying with `security`.
pub(crate) async fn secure_station(
    session: &zenoh::Session,
    id: u32,
    queue: usize,
    block: bool,
    security: Option<Security>,
) -> Result<Station, Error> {
    let transport = ZenohTransport::from_session(session.clone(), block);
    Ok(Station::builder("bench", StationId(id))
        .transport(Arc::new(transport))
        .announce(false)
        .queue_capacity(queue)
        .security(security)
        .build()
        .await?)
}

/// Waits until someone subscribes to `sender`'s CAMs (10 s at most).
pub(crate) async fn cams_subscribed(sender: &Station) -> Result<(), Error> {
    cams_matched(sender, true).await
}

/// Waits until `sender` sees a subscriber to its CAMs, or sees none (10 s at most).
pub(crate) async fn cams_matched(sender: &Station, matched: bool) -> Result<(), Error> {
    let topic = coop::keys::Topic::of(&cam(sender.id().0, 0));
    let deadline = Instant::now() + Duration::from_secs(10);
    while sender.has_subscribers(&topic)? != matched {
        if Instant::now() > deadline {
            let what = if matched {
                "no subscriber"
            } else {
                "a subscriber still"
            };
            return Err(format!("{what} to the CAMs of {} matched", sender.id()).into());
        }
        tokio::time::sleep(Duration::from_millis(5)).await;
    }
    Ok(())
}

/// Publishes `n` CAMs of `sender` back to back, once they have a subscriber; returns when
/// the first went.
pub(crate) async fn publish_cams(sender: &Station, n: u64) -> Result<Instant, Error> {
    cams_subscribed(sender).await?;
    let cams = InTurn::cams(sender.id());
    let started = Instant::now();
    for i in 0..n {
        sender.publish(cams.nth(i))?;
    }
    Ok(started)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_chunk_is_waited_for_until_its_last_message() {
        tokio::runtime::Runtime::new()
            .expect("runtime")
            .block_on(async {
                let arrivals = Arrivals::new(2);
                arrivals.arrived();
                arrivals.arrived();
                arrivals.wait("first").await.expect("the first chunk is in");
                arrivals.expect(2);
                arrivals.arrived();
                let early =
                    tokio::time::timeout(Duration::from_millis(50), arrivals.wait("second"));
                assert!(
                    early.await.is_err(),
                    "woken with a message of the chunk missing"
                );
                arrivals.arrived();
                arrivals
                    .wait("second")
                    .await
                    .expect("the second chunk is in");
            });
    }
}
