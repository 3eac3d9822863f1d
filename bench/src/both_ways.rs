//! A station that publishes and receives at once, as a robot's does: its own CAMs published
//! on one thread, another station's handed to its subscription on another, each thread
//! timed alone and then with the other running on the second core. The two share the
//! station: what both write on every message (its counts) would slow each down when the
//! other runs if it sat on a cache line they both write, which moves between the cores at
//! each write.

use std::fmt::Write as _;
use std::hint::black_box;
use std::sync::{Arc, Barrier};
use std::time::{Duration, Instant};

use coop::codec::{Codec, CodecId, Uper};
use coop::ids::StationId;
use coop::keys::{Scope, Topic};
use coop::station::Station;
use coop::transport::Delivery;
use coop::{Cam, Message};

use crate::pubsub::{Discard, Error, cam};
use crate::timing::median;

/// Messages each thread handles in one measurement.
const MESSAGES: u32 = 1_000_000;
/// Rounds of the three measurements (each thread alone, both together).
const ROUNDS: usize = 7;

/// The station measured, and the other station whose CAMs it hears.
const OWN: StationId = StationId(7);
const HEARD: StationId = StationId(100);

/// Each thread's time per message alone and with the other, as printed lines.
pub(crate) async fn measure() -> Result<String, Error> {
    let transport = Arc::new(Discard::default());
    let station = Station::builder("bench", OWN)
        .transport(Arc::clone(&transport) as Arc<dyn coop::transport::Transport>)
        .announce(false)
        .build()
        .await?;
    let _listener = station.on::<Cam, _>(Scope::Station(HEARD), |cam| {
        black_box(cam.message.generation_time);
    })?;
    let handler = transport.handler().ok_or("the station did not subscribe")?;
    let heard = cam(HEARD.0, 0);
    let key = Topic::of(&heard).key(station.site());
    let payload = Uper.encode(&heard);
    let encoding = CodecId::Uper.content_type();
    let own: Vec<Message> = (0..1024).map(|n| cam(OWN.0, n)).collect();
    let publish = || {
        for i in 0..MESSAGES {
            let _ = black_box(station.publish(black_box(&own[(i % 1024) as usize])));
        }
    };
    let receive = || {
        for _ in 0..MESSAGES {
            handler(Delivery {
                key: &key,
                payload: black_box(&payload),
                encoding,
                received_at: Duration::ZERO,
            });
        }
    };
    // Each must succeed, or its time would be an error path's.
    station.publish(&own[0])?;
    handler(Delivery {
        key: &key,
        payload: &payload,
        encoding,
        received_at: Duration::ZERO,
    });
    let stats = station.stats();
    if (stats.published, stats.received) != (1, 1) {
        return Err(format!("one publish and one receipt counted as {stats:?}").into());
    }

    let (mut alone, mut together) = ([Vec::new(), Vec::new()], [Vec::new(), Vec::new()]);
    for _ in 0..ROUNDS {
        alone[0].push(on_a_thread(&publish)?);
        alone[1].push(on_a_thread(&receive)?);
        let (published, received) = at_once(&publish, &receive)?;
        together[0].push(published);
        together[1].push(received);
    }
    let mut out = String::new();
    let _ = writeln!(
        out,
        "  A station publishing and receiving at once: its CAMs published on one thread (to a transport that drops \
         them),\n  another station's handed to its subscription on another; ns per message, median of {ROUNDS} rounds \
         of {MESSAGES}:"
    );
    for (name, alone, together) in [
        ("publishing thread", &alone[0], &together[0]),
        ("reception thread", &alone[1], &together[1]),
    ] {
        let (alone, together) = (median(alone.clone()), median(together.clone()));
        let _ = writeln!(
            out,
            "    {name:<18} alone {alone:>6.1}   with the other running {together:>6.1}   ratio {:.2}×",
            together / alone
        );
    }
    Ok(out)
}

/// `work`'s time per message on a thread of its own.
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
