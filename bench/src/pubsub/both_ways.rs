//! A station that publishes and receives at once, as a robot's does: its own CAMs published
//! on one thread, another station's handed to its subscription on another, each thread
//! timed alone, then with the other running on the second core, then with the other
//! running on another station. The two share the station: what both write on every
//! message (its counts) would slow each down when the other runs if it sat on a cache line
//! they both write, which moves between the cores at each write. Two cores at work slow
//! each other on this machine by themselves (caches, the hypervisor); the run on two
//! stations, which share nothing, shows how much, and the ratio of the two what sharing
//! the station costs.

use std::fmt::Write as _;
use std::hint::black_box;
use std::sync::{Arc, Barrier};
use std::time::{Duration, Instant};

use coop::Cam;
use coop::codec::{Codec, CodecId, Uper};
use coop::ids::StationId;
use coop::keys::Topic;
use coop::transport::{Delivery, Handler};
use coop::{Listener, Scope, Station};

use coop::transport::testing::Loopback;

use crate::fixtures::{Error, InTurn, cam};
use crate::timing::median;

/// Messages each thread handles in one measurement.
const MESSAGES: u32 = 1_000_000;
/// Rounds of the three measurements (each thread alone, both together).
const ROUNDS: usize = 7;

/// The station measured, and the other station whose CAMs it hears.
const OWN: StationId = StationId(7);
const HEARD: StationId = StationId(100);
/// The station that hears [`HEARD`] instead, in the comparison with nothing shared.
const OTHER: StationId = StationId(8);

/// Each thread's time per message alone, with the other running on the same station, and
/// with the other running on another station (the machine's own slowing when both cores
/// work, which no sharing in coop causes), as printed lines.
pub(super) async fn measure() -> Result<String, Error> {
    let (station, _listener, handler) = listening_station(OWN).await?;
    let (other, _other_listener, other_handler) = listening_station(OTHER).await?;
    let heard = cam(HEARD.0, 0);
    let key = Topic::of(&heard).key(station.site());
    let payload = Uper.encode(&heard);
    let own = InTurn::cams(OWN);
    let publish = || {
        for i in 0..MESSAGES {
            let _ = black_box(station.publish(black_box(own.nth(i))));
        }
    };
    let receive = || deliver(&handler, &key, &payload, MESSAGES);
    let receive_elsewhere = || deliver(&other_handler, &key, &payload, MESSAGES);
    // Each must succeed, or its time would be an error path's.
    station.publish(own.nth(0_u32))?;
    deliver(&handler, &key, &payload, 1);
    deliver(&other_handler, &key, &payload, 1);
    let (stats, other_stats) = (station.stats(), other.stats());
    if (stats.published, stats.received, other_stats.received) != (1, 1, 1) {
        return Err(format!(
            "one publish and one receipt each counted as {stats:?} and {other_stats:?}"
        )
        .into());
    }

    let mut alone = [Vec::new(), Vec::new()];
    let (mut together, mut apart) = (alone.clone(), alone.clone());
    for _ in 0..ROUNDS {
        alone[0].push(on_a_thread(&publish)?);
        alone[1].push(on_a_thread(&receive)?);
        let (published, received) = at_once(&publish, &receive)?;
        together[0].push(published);
        together[1].push(received);
        let (published, received) = at_once(&publish, &receive_elsewhere)?;
        apart[0].push(published);
        apart[1].push(received);
    }
    let mut out = String::new();
    let _ = writeln!(
        out,
        "  A station publishing and receiving at once: its CAMs published on one thread (to a transport that drops \
         them),\n  another station's handed to its subscription on another; and the same with the CAMs handed to \
         another station instead\n  (nothing shared: the machine's own slowing with both cores at work); ns per \
         message, median of {ROUNDS} rounds of {MESSAGES}:"
    );
    for (way, name) in ["publishing thread", "reception thread"]
        .into_iter()
        .enumerate()
    {
        let [alone, together, apart] =
            [&alone[way], &together[way], &apart[way]].map(|samples| median(samples.clone()));
        let _ = writeln!(
            out,
            "    {name:<18} alone {alone:>6.1}   with the other running {together:>6.1} ({:.2}×)   \
             on two stations {apart:>6.1} ({:.2}×)   one station over two {:.2}×",
            together / alone,
            apart / alone,
            together / apart
        );
    }
    Ok(out)
}

/// A station on a transport that drops what it is given, listening to [`HEARD`]'s CAMs,
/// and the handler of its subscription to their key.
async fn listening_station(id: StationId) -> Result<(Station, Listener, Handler), Error> {
    let transport = Loopback::discarding();
    let station = Station::builder("bench", id)
        .transport(Arc::new(transport.clone()))
        .announce(false)
        .build()
        .await?;
    let listener = station.on::<Cam, _>(Scope::Station(HEARD), |cam| {
        black_box(cam.message.generation_time);
    })?;
    let key = coop::keys::Topic::Cam { station: HEARD }.key(station.site());
    let handler = transport
        .handler(&key)
        .ok_or("the station did not subscribe")?;
    Ok((station, listener, handler))
}

/// Hands the CAM of `payload` on `key` to `handler` `n` times, as a reception thread would.
fn deliver(handler: &Handler, key: &str, payload: &[u8], n: u32) {
    for _ in 0..n {
        handler(Delivery {
            key,
            payload: black_box(payload),
            encoding: CodecId::Uper.content_type(),
            received_at: Duration::ZERO,
        });
    }
}

fn on_a_thread(work: &(dyn Fn() + Sync)) -> Result<f64, Error> {
    std::thread::scope(|scope| scope.spawn(|| per_message(work)).join())
        .map_err(|_| PANICKED.into())
}

const PANICKED: &str = "a measuring thread panicked";

/// The time per message of `a` and of `b`, started together on two threads.
fn at_once(a: &(dyn Fn() + Sync), b: &(dyn Fn() + Sync)) -> Result<(f64, f64), Error> {
    let start = Barrier::new(2);
    std::thread::scope(|scope| {
        let a = scope.spawn(|| {
            start.wait();
            per_message(a)
        });
        let b = scope.spawn(|| {
            start.wait();
            per_message(b)
        });
        match (a.join(), b.join()) {
            (Ok(a), Ok(b)) => Ok((a, b)),
            _ => Err(PANICKED.into()),
        }
    })
}

fn per_message(work: &(dyn Fn() + Sync)) -> f64 {
    let started = Instant::now();
    work();
    started.elapsed().as_secs_f64() * 1e9 / f64::from(MESSAGES)
}
