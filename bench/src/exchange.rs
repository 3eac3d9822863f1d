//! MCM → ACK_MCM exchanges, raw Zenoh's ping/pong and coop's, timed one of each way in
//! turn: the round trips of the pubsub and links sections.

use std::sync::mpsc;
use std::time::{Duration, Instant};

use coop::ids::{IntersectionId, RequestId};
use coop::transport::QosClass;
use coop::transport::zenoh::priority;
use coop::{AckMcm, Mcm, Message, Scope, Station};
use zenoh::Wait;

use crate::cpu::{Snapshot, Usage};
use crate::fixtures::{Error, ack, mcm};
use crate::peers::wait_matching;
use crate::quantiles::Quantiles;
use crate::runs::Subscribed;

/// One way of making an MCM → ACK_MCM exchange, declared and warmed up.
pub(crate) enum Exchange {
    /// Raw Zenoh ping/pong with the bytes and QoS of an MCM and its ACK.
    Raw {
        pinger: zenoh::pubsub::Publisher<'static>,
        ping: Vec<u8>,
        pongs: mpsc::Receiver<()>,
        _subscribers: [zenoh::pubsub::Subscriber<()>; 2],
        _declared: Vec<zenoh::key_expr::KeyExpr<'static>>,
    },
    /// coop: the robot publishes an MCM, the beacon's callback answers with an ACK_MCM,
    /// the robot's callback gets it, both decoded and checked.
    Typed {
        robot: Station,
        requests: Vec<Message>,
        next: usize,
        answers: mpsc::Receiver<RequestId>,
        _listeners: [coop::Listener; 2],
    },
}

/// Exchanges made before any is measured: the first puts resolve routes.
const WARM_UP: usize = 50;

impl Exchange {
    /// A raw ping/pong from `a` to `b` and back, of `sizes` (the ping's, the pong's);
    /// subscribed with a wildcard, each side puts a `*` where the key has a station, as
    /// coop's beacon and robot do (`intersection/{i}/mcm/*`, `intersection/*/ack/{to}/*`),
    /// and with [`Subscribed::WildcardKeyDeclared`] each receiving session declares the
    /// key it receives, as coop's transport does. `round` keeps its keys apart from those
    /// of earlier ones.
    pub(crate) async fn raw(
        a: &zenoh::Session,
        b: &zenoh::Session,
        sizes: (usize, usize),
        round: usize,
        subscribed: Subscribed,
    ) -> Result<Self, Error> {
        let qos = QosClass::Negotiation;
        let (ping, pong) = (
            format!("bench/raw/{subscribed:?}/ping/{round}/1"),
            format!("bench/raw/{subscribed:?}/pong/{round}/2"),
        );
        let subscribed_to = |key: &str| match subscribed {
            Subscribed::Wildcard | Subscribed::WildcardKeyDeclared => {
                format!("{}/*", &key[..key.len() - 2])
            }
            Subscribed::Exact => key.to_owned(),
        };
        let declared = match subscribed {
            Subscribed::WildcardKeyDeclared => vec![
                b.declare_keyexpr(ping.clone()).await?,
                a.declare_keyexpr(pong.clone()).await?,
            ],
            Subscribed::Exact | Subscribed::Wildcard => Vec::new(),
        };
        let ponger = b
            .declare_publisher(pong.clone())
            .priority(priority(qos))
            .express(true)
            .await?;
        let pong_payload = vec![0xa5_u8; sizes.1];
        let echo = b
            .declare_subscriber(subscribed_to(&ping))
            .callback(move |sample| {
                std::hint::black_box(sample.payload().to_bytes().len());
                let _ = ponger.put(pong_payload.clone()).wait();
            })
            .await?;
        let (sender, pongs) = mpsc::sync_channel(1);
        let pong_subscriber = a
            .declare_subscriber(subscribed_to(&pong))
            .callback(move |sample| {
                std::hint::black_box(sample.payload().to_bytes().len());
                let _ = sender.try_send(());
            })
            .await?;
        let pinger = a
            .declare_publisher(ping)
            .priority(priority(qos))
            .express(true)
            .await?;
        wait_matching(&pinger).await?;
        let mut exchange = Self::Raw {
            pinger,
            ping: vec![0x3c_u8; sizes.0],
            pongs,
            _subscribers: [echo, pong_subscriber],
            _declared: declared,
        };
        exchange.warm_up().await?;
        Ok(exchange)
    }

    /// coop between `robot` and `beacon`, on an intersection of its own.
    pub(crate) async fn typed(
        robot: &Station,
        beacon: &Station,
        intersection: u16,
    ) -> Result<Self, Error> {
        let answering = beacon.clone();
        let scope = Scope::Intersection(IntersectionId(intersection));
        let beacon_listener = beacon.on::<Mcm, _>(scope, move |mcm| {
            let _ = answering.publish(&ack(mcm.message.request_id, intersection));
        })?;
        let (sender, answers) = mpsc::sync_channel(1);
        let robot_listener = robot.on::<AckMcm, _>(Scope::AddressedTo(robot.id()), move |ack| {
            let _ = sender.try_send(ack.message.request_id);
        })?;
        let deadline = Instant::now() + Duration::from_secs(10);
        while !robot.has_subscribers(&coop::keys::Topic::of(&mcm(0, intersection)))?
            || !beacon.has_subscribers(&coop::keys::Topic::of(&ack(RequestId(0), intersection)))?
        {
            if Instant::now() > deadline {
                return Err("the stations never matched".into());
            }
            tokio::time::sleep(Duration::from_millis(5)).await;
        }
        let mut exchange = Self::Typed {
            robot: robot.clone(),
            requests: (0..=u16::MAX).map(|r| mcm(r, intersection)).collect(),
            next: 0,
            answers,
            _listeners: [beacon_listener, robot_listener],
        };
        exchange.warm_up().await?;
        Ok(exchange)
    }

    async fn warm_up(&mut self) -> Result<(), Error> {
        for _ in 0..WARM_UP {
            self.once().await?;
        }
        Ok(())
    }

    /// One request and its answer.
    async fn once(&mut self) -> Result<(), Error> {
        let answer_within = Duration::from_secs(5);
        match self {
            Self::Raw {
                pinger,
                ping,
                pongs,
                ..
            } => {
                pinger.put(ping.clone()).await?;
                tokio::task::block_in_place(|| pongs.recv_timeout(answer_within))?;
            }
            Self::Typed {
                robot,
                requests,
                next,
                answers,
                ..
            } => {
                let request = &requests[*next % requests.len()];
                *next += 1;
                robot.publish(request)?;
                let answer = tokio::task::block_in_place(|| answers.recv_timeout(answer_within))?;
                if let Message::Mcm(m) = request
                    && answer != m.request_id
                {
                    return Err(format!("{answer:?} answered {request:?}").into());
                }
            }
        }
        Ok(())
    }
}

/// What [`by_turns`] measured of each way.
pub(crate) struct Turns {
    /// The round-trip times.
    pub(crate) rtts: Vec<Quantiles>,
    /// With an interval, per exchange: the CPU time of all the process's threads and their
    /// time waiting for a CPU, from a fifth of an interval after the exchange before to a
    /// fifth of an interval after this one (the idle time between included).
    pub(crate) cpu: Vec<Vec<Usage>>,
}

/// `n` exchanges of each way, the ways by turns, each turn starting with the next way so
/// that none always goes first. With an `interval`, one exchange starts every `interval`,
/// whichever way, so that each finds the machine as long idle as the others do, and the
/// process's CPU time is read in the idle time after each, away from the time measured.
pub(crate) async fn by_turns(
    ways: &mut [Exchange],
    n: usize,
    interval: Option<Duration>,
) -> Result<Turns, Error> {
    let mut rtts = vec![Quantiles::new(); ways.len()];
    let mut cpu = vec![Vec::new(); ways.len()];
    let mut read = interval.map(|_| Snapshot::now()).transpose()?;
    for turn in 0..n {
        for way in turn_order(turn, ways.len()) {
            let started = Instant::now();
            ways[way].once().await?;
            rtts[way].record(started.elapsed());
            if let (Some(interval), Some(before)) = (interval, &mut read) {
                // Read once what the exchange set going has ended, and long before the next.
                tokio::time::sleep(interval / 5).await;
                let now = Snapshot::now()?;
                cpu[way].push(now.since(before));
                *before = now;
            }
            pace(interval, started).await;
        }
    }
    Ok(Turns { rtts, cpu })
}

/// With an `interval`, waits until it has gone since `started`.
async fn pace(interval: Option<Duration>, started: Instant) {
    if let Some(interval) = interval {
        let next = started + interval;
        tokio::time::sleep_until(next.into()).await;
    }
}

/// The ways in the order of turn `turn`: each turn starts with the next way, so that none
/// always goes first.
fn turn_order(turn: usize, ways: usize) -> impl Iterator<Item = usize> {
    (0..ways).map(move |step| (turn + step) % ways)
}

/// The CPU time of all the process's threads, and their time waiting for a CPU, over
/// `blocks` blocks of `n` exchanges back to back of each way, its blocks by turns with the
/// others' (each turn starting with the next way).
pub(crate) async fn blocks_by_turns(
    ways: &mut [Exchange],
    blocks: usize,
    n: usize,
) -> Result<Vec<Vec<Usage>>, Error> {
    let mut usages = vec![Vec::with_capacity(blocks); ways.len()];
    for block in 0..blocks {
        for way in turn_order(block, ways.len()) {
            let before = Snapshot::now()?;
            for _ in 0..n {
                ways[way].once().await?;
            }
            usages[way].push(Snapshot::now()?.since(&before));
        }
    }
    Ok(usages)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn each_turn_starts_with_the_next_way() {
        let order = |turn| turn_order(turn, 3).collect::<Vec<_>>();
        assert_eq!(
            (order(0), order(1), order(5)),
            (vec![0, 1, 2], vec![1, 2, 0], vec![2, 0, 1])
        );
    }
}
