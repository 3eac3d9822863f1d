//! Stations that sign what they send and hear only signed messages of the roster's
//! stations, on the memory bus: what passes, what each attack costs the attacker, and the
//! set-ups a station refuses to start with.

use std::collections::BTreeMap;
use std::sync::{Arc, Mutex};
use std::time::Duration;

use crate::support::{SITE, barrier, cam, mcm, mesh_with, take_exactly, within};
use coop::Scope;
use coop::codes::StationType;
use coop::ids::StationId;
use coop::keys::Topic;
use coop::security::Security;
use coop::security::{Freshness, Member, Roster, SigningKey};
use coop::transport::memory::{MemoryBus, Netem};
use coop::transport::{Delivery, QosClass, Transport};
use coop::{Cam, Mcm, Message};
use coop::{Station, StationError};

fn key(id: u32) -> SigningKey {
    let mut seed = [0u8; 32];
    seed[..4].copy_from_slice(&id.to_be_bytes());
    seed[31] = 0x5e;
    SigningKey::from_bytes(&seed)
}

/// Stations 1, 2 and 3 of the site, each with its own key.
fn roster() -> Roster {
    let members: BTreeMap<StationId, Member> = (1..=3)
        .map(|id| {
            let member = Member {
                station_type: StationType::Iav,
                key: key(id).verifying_key(),
            };
            (StationId(id), member)
        })
        .collect();
    Roster::new(SITE, members)
}

fn security(id: u32) -> Option<Security> {
    Some(Security {
        signing_key: Some(key(id)),
        roster: roster().into(),
        freshness: Freshness::DEFAULT,
    })
}

async fn station(
    bus: &MemoryBus,
    id: u32,
    security: Option<Security>,
) -> Result<Station, StationError> {
    Station::builder(SITE, StationId(id))
        .transport(Arc::new(bus.endpoint()))
        .security(security)
        .build()
        .await
}

/// A bus whose clock stands at 1 s: verifiers refuse what was signed before they started.
fn bus() -> MemoryBus {
    let bus = MemoryBus::new(Netem::default(), 1).expect("netem");
    bus.advance_to(Duration::from_secs(1));
    bus
}

fn settle(bus: &MemoryBus) {
    let now = bus.now();
    bus.advance_to(now + Duration::from_millis(150));
}

/// What a wiretap saw: each raw sample's key, encoding and bytes.
type Seen = Arc<Mutex<Vec<(String, String, Vec<u8>)>>>;

/// An endpoint on the bus that sees every raw sample of the site and can put its own, as
/// an attacker on the network can.
struct Wiretap {
    endpoint: Arc<dyn Transport>,
    seen: Seen,
    _subscription: coop::transport::Declaration,
}

fn wiretap(bus: &MemoryBus) -> Wiretap {
    let endpoint: Arc<dyn Transport> = Arc::new(bus.endpoint());
    let seen = Seen::default();
    let sink = Arc::clone(&seen);
    let subscription = endpoint
        .subscribe(
            &format!("coop/v1/{SITE}/**"),
            Arc::new(move |d: Delivery<'_>| {
                let sample = (d.key.to_owned(), d.encoding.to_owned(), d.payload.to_vec());
                sink.lock().expect("tap").push(sample);
            }),
        )
        .expect("tap");
    Wiretap {
        endpoint,
        seen,
        _subscription: subscription,
    }
}

impl Wiretap {
    /// The `index`th sample seen.
    fn sample(&self, index: usize) -> (String, String, Vec<u8>) {
        self.seen.lock().expect("tap")[index].clone()
    }

    fn put(&self, key: &str, bytes: Vec<u8>, encoding: &str) {
        self.endpoint
            .publish(key, &bytes, encoding, QosClass::Awareness)
            .expect("put");
    }
}

#[tokio::test]
async fn signed_messages_pass_and_replays_forgeries_and_strangers_do_not() {
    let bus = bus();
    let one = station(&bus, 1, security(1)).await.expect("station 1");
    let two = station(&bus, 2, security(2)).await.expect("station 2");
    let open = station(&bus, 9, None).await.expect("an unsecured station");
    let tap = wiretap(&bus);
    let mut cams = two.subscribe::<Cam>(Scope::Site).expect("sub");
    let mut mcms = two.subscribe::<Mcm>(Scope::Site).expect("sub");

    // Station 1's messages pass, as they were sent.
    let sent = Message::Cam(cam(1, 7));
    let size = one.publish(&sent).expect("publish");
    one.publish(&Message::Mcm(mcm(1, 3, 1))).expect("publish");
    settle(&bus);
    assert_eq!(cams.try_recv().map(|r| Message::Cam(r.message)), Some(sent));
    assert!(mcms.try_recv().is_some());
    let (key, encoding, signed) = tap.sample(0);
    assert_eq!(encoding, coop::security::SIGNED_CONTENT_TYPE);
    assert_eq!(signed.len(), size, "publish returns the size on the wire");
    assert_eq!(two.stats().received, 2);

    // The wiretap replays station 1's CAM, unchanged: refused.
    tap.put(&key, signed.clone(), &encoding);
    // ... and changed in its last payload byte: refused.
    let mut tampered = signed.clone();
    let last_payload_byte = tampered.len() - 65;
    tampered[last_payload_byte] ^= 1;
    tap.put(&key, tampered, &encoding);
    // ... and put on station 3's key (a masquerade): refused.
    let key_of_3 = Topic::Cam {
        station: StationId(3),
    }
    .key(two.site());
    tap.put(&key_of_3, signed, &encoding);
    settle(&bus);
    assert!(cams.try_recv().is_none(), "nothing of it passed");
    assert_eq!(two.stats().unverified, 3);

    // A station off the roster: unsigned, refused; its messages go nowhere.
    open.publish(&Message::Cam(cam(9, 1))).expect("publish");
    settle(&bus);
    assert!(cams.try_recv().is_none());
    assert_eq!(two.stats().unsigned, 1);

    // Station 1 goes on: each new message passes.
    for n in 8..18 {
        one.publish(&Message::Cam(cam(1, n))).expect("publish");
    }
    settle(&bus);
    let mut passed = 0;
    while cams.try_recv().is_some() {
        passed += 1;
    }
    assert_eq!(passed, 10);
    assert_eq!(two.stats().rejected(), 4);
}

#[tokio::test]
async fn a_replay_after_the_receiver_restarts_is_refused() {
    let bus = bus();
    let one = station(&bus, 1, security(1)).await.expect("station 1");
    let two = station(&bus, 2, security(2)).await.expect("station 2");
    let mut cams = two.subscribe::<Cam>(Scope::Site).expect("sub");
    let tap = wiretap(&bus);
    settle(&bus);
    one.publish(&Message::Cam(cam(1, 1))).expect("publish");
    settle(&bus);
    assert!(cams.try_recv().is_some(), "heard before the restart");
    let (key, encoding, signed) = tap.sample(0);
    // Station 2 restarts, knowing nothing; 150 ms on, the CAM is still fresh (1 s window).
    drop((cams, two));
    let two = station(&bus, 2, security(2))
        .await
        .expect("station 2 again");
    let mut cams = two.subscribe::<Cam>(Scope::Site).expect("sub");
    tap.put(&key, signed, &encoding);
    settle(&bus);
    assert!(cams.try_recv().is_none(), "the replay did not pass");
    assert_eq!(two.stats().unverified, 1);
    // What station 1 sends now passes.
    one.publish(&Message::Cam(cam(1, 2))).expect("publish");
    settle(&bus);
    assert!(cams.try_recv().is_some());
}

#[tokio::test]
async fn two_subscriptions_of_one_station_each_hear_a_message_once() {
    let bus = bus();
    let one = station(&bus, 1, security(1)).await.expect("station 1");
    let two = station(&bus, 2, security(2)).await.expect("station 2");
    let mut all = two.subscribe::<Cam>(Scope::Site).expect("sub");
    let mut of_one = two
        .subscribe::<Cam>(Scope::Station(StationId(1)))
        .expect("sub");
    settle(&bus);
    one.publish(&Message::Cam(cam(1, 1))).expect("publish");
    settle(&bus);
    assert!(all.try_recv().is_some() && of_one.try_recv().is_some());
    assert_eq!(
        two.stats().rejected(),
        0,
        "a copy for another subscription is no replay"
    );
}

#[tokio::test]
async fn a_station_will_not_start_with_a_roster_that_would_shut_it_out() {
    let bus = bus();
    let mut other_site = security(1).expect("security");
    other_site.roster = Roster::new("elsewhere", roster().members().clone()).into();
    let mut wrong_key = security(1).expect("security");
    wrong_key.signing_key = Some(key(2));
    let cases = [
        (1, Some(other_site), "the roster is of site \"elsewhere\""),
        (4, security(4), "station 4 is not on the roster"),
        (
            1,
            Some(wrong_key),
            "is neither its key on the roster nor its next key",
        ),
    ];
    for (id, security, message) in cases {
        let error = station(&bus, id, security).await.expect_err("refused");
        assert!(error.to_string().contains(message), "{error}");
    }
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn over_zenoh_a_secure_station_hears_every_signed_message_and_no_unsigned_one() {
    // Stations 1 and 2 secure, station 3 not; on the test site of the support module.
    let stations = mesh_with(&[1, 2, 3], |builder, id| {
        builder.security(security(id).filter(|_| id != 3))
    })
    .await;
    let (one, two, open) = (&stations[0], &stations[1], &stations[2]);
    let mut cams = two.subscribe::<Cam>(Scope::Site).expect("sub");
    let mut mcms = two.subscribe::<Mcm>(Scope::Site).expect("sub");
    let _ready = barrier(&stations).await;
    for n in 0..15 {
        one.publish(&Message::Cam(cam(1, n))).expect("publish");
        one.publish(&Message::Mcm(mcm(1, 3, n))).expect("publish");
        open.publish(&Message::Cam(cam(3, n))).expect("publish");
    }
    within("station 2 handed all 45 samples", async {
        loop {
            let stats = two.stats();
            if stats.received + stats.unsigned + stats.unverified >= 45 {
                break;
            }
            tokio::time::sleep(Duration::from_millis(10)).await;
        }
    })
    .await;
    let stats = two.stats();
    assert_eq!(
        (stats.received, stats.unsigned, stats.unverified),
        (30, 15, 0),
        "{stats:?}"
    );
    let quiet = Duration::from_millis(300);
    let heard = take_exactly(&mut cams, 15, quiet).await;
    assert!(heard.iter().all(|r| r.sender == StationId(1)));
    assert_eq!(take_exactly(&mut mcms, 15, quiet).await.len(), 15);
}

#[tokio::test]
async fn a_listener_without_a_key_hears_the_signed_site_and_cannot_publish() {
    let bus = bus();
    let one = station(&bus, 1, security(1)).await.expect("station 1");
    let listener = Security {
        signing_key: None,
        ..security(1).expect("security")
    };
    // Not on the roster, and needs not be: it signs nothing.
    let monitor = station(&bus, 50, Some(listener)).await.expect("a monitor");
    let mut cams = monitor.subscribe::<Cam>(Scope::Site).expect("sub");
    settle(&bus);
    one.publish(&Message::Cam(cam(1, 1))).expect("publish");
    settle(&bus);
    assert!(cams.try_recv().is_some());
    let refused = monitor.publish(&Message::Cam(cam(50, 1)));
    assert!(
        matches!(refused, Err(coop::PublishError::NoSigningKey)),
        "{refused:?}"
    );
}
