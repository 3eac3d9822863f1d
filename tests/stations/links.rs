//! Link security over real Zenoh sessions on loopback (docs/security.md, "Links" and
//! "Access control"): mutual TLS admits the site's stations and nobody else, and a router
//! loading the access control written from the roster lets each station put only on its own
//! keys, counted exactly in the steady state.

use std::collections::{BTreeMap, BTreeSet};
use std::path::{Path, PathBuf};
use std::sync::{Arc, Mutex};
use std::time::{Duration, SystemTime};

use crate::support::{free_port, within};
use coop::codes::StationType;
use coop::ids::{IntersectionId, StationId};
use coop::keys::{Site, Topic};
use coop::security::acl::zenoh_access_control;
use coop::security::certificates::{self, Issued, Subject, Validity};
use coop::security::{Member, Roster, SigningKey};
use coop::transport::zenoh::{Mode, Tls, ZenohTransport};
use coop::transport::{Delivery, PresenceEvent, QosClass, Transport};
use coop::{Station, StationError, ZenohConfig};

const SITE: &str = "plant-a";

/// A site's PKI in a directory of its own: the CA and certificates, written as files, as
/// Zenoh reads them.
struct Pki {
    dir: PathBuf,
    ca: Issued,
}

impl Pki {
    fn new(name: &str) -> Self {
        let dir = std::env::temp_dir().join(format!("coop-links-{}-{name}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        std::fs::create_dir_all(&dir).expect("dir");
        let ca = certificates::new_site_ca(SITE, validity()).expect("ca");
        std::fs::write(dir.join("ca.crt"), &ca.certificate_pem).expect("write ca");
        Self { dir, ca }
    }

    fn ca_file(&self) -> PathBuf {
        self.dir.join("ca.crt")
    }

    /// The TLS files of `subject`, its certificate signed by this PKI's CA and checked
    /// against `trusted` (this CA's file, or another's).
    fn tls(&self, subject: &Subject, trusted: &Path) -> Tls {
        let issued = certificates::issue(
            &self.ca.certificate_pem,
            &self.ca.key_pem,
            subject,
            validity(),
        )
        .expect("issued");
        let name = subject.common_name(SITE);
        let certificate = self.dir.join(format!("{name}.crt"));
        let private_key = self.dir.join(format!("{name}.key"));
        std::fs::write(&certificate, issued.certificate_pem).expect("write certificate");
        std::fs::write(&private_key, issued.key_pem).expect("write key");
        Tls {
            certificate,
            private_key,
            ca: trusted.to_owned(),
        }
    }
}

impl Drop for Pki {
    fn drop(&mut self) {
        let _ = std::fs::remove_dir_all(&self.dir);
    }
}

fn validity() -> Validity {
    Validity::days_from(SystemTime::now(), 1)
}

/// The secure link protocols: QUIC, and TLS over TCP.
#[derive(Debug, Clone, Copy)]
enum Link {
    Quic,
    Tls,
}

fn tls_endpoint(link: Link, port: u16) -> String {
    match link {
        Link::Quic => format!("quic/127.0.0.1:{port}"),
        Link::Tls => format!("tls/127.0.0.1:{port}"),
    }
}

fn router(endpoint: &str, tls: Tls, file: Option<PathBuf>) -> ZenohConfig {
    ZenohConfig {
        file,
        mode: Some(Mode::Router),
        tls: Some(tls),
        block_when_congested: true,
        ..ZenohConfig::local_peer(&[endpoint.to_owned()], &[])
    }
}

fn client(endpoint: &str, tls: Tls) -> ZenohConfig {
    ZenohConfig {
        mode: Some(Mode::Client),
        tls: Some(tls),
        block_when_congested: true,
        ..ZenohConfig::local_peer(&[], &[endpoint.to_owned()])
    }
}

/// Every key heard under `key_expr`, with how many times.
type Heard = Arc<Mutex<BTreeMap<String, usize>>>;

fn count(transport: &ZenohTransport, key_expr: &str) -> (Heard, coop::transport::Declaration) {
    let heard: Heard = Arc::default();
    let into = Arc::clone(&heard);
    let subscription = transport
        .subscribe(
            key_expr,
            Arc::new(move |d: Delivery<'_>| {
                *into
                    .lock()
                    .expect("lock")
                    .entry(d.key.to_owned())
                    .or_default() += 1;
            }),
        )
        .expect("subscribe");
    (heard, subscription)
}

fn heard(heard: &Heard) -> BTreeMap<String, usize> {
    heard.lock().expect("lock").clone()
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn over_quic_mutual_tls_admits_the_sites_stations_only() {
    mutual_tls_admits_a_station_of_the_site_and_refuses_one_without_a_certificate_or_from_a_foreign_ca(Link::Quic).await;
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn over_tls_on_tcp_mutual_tls_admits_the_sites_stations_only() {
    mutual_tls_admits_a_station_of_the_site_and_refuses_one_without_a_certificate_or_from_a_foreign_ca(Link::Tls).await;
}

async fn mutual_tls_admits_a_station_of_the_site_and_refuses_one_without_a_certificate_or_from_a_foreign_ca(
    link: Link,
) {
    let site_pki = Pki::new(&format!("mtls-site-{link:?}"));
    let foreign_pki = Pki::new(&format!("mtls-foreign-{link:?}"));
    let endpoint = tls_endpoint(link, free_port());
    let router = ZenohTransport::open(&router(
        &endpoint,
        site_pki.tls(&Subject::Router("main".into()), &site_pki.ca_file()),
        None,
    ))
    .await
    .expect("the router listens on TLS");
    let (heard_at_router, _subscription) = count(&router, "coop/**");

    // A station of the site: its link opens and carries a message.
    let station = Subject::Station(StationId(3));
    let admitted = ZenohTransport::open(&client(
        &endpoint,
        site_pki.tls(&station, &site_pki.ca_file()),
    ))
    .await
    .expect("a station of the site connects");
    let key = "coop/v1/plant-a/station/3/cam";
    within("the router's subscription", async {
        while !admitted.has_subscribers(key).expect("matching") {
            tokio::time::sleep(Duration::from_millis(20)).await;
        }
    })
    .await;
    // Sent again each second until heard: Zenoh 1.10's TLS-over-TCP link can drop a link
    // under traffic both ways (eclipse-zenoh/zenoh#2557, docs/security.md), and a put it
    // drops is gone. In one CI run the only put never arrived (cause not established). This test
    // is about who is admitted.
    let mut sent = 0;
    within("the message over TLS", async {
        loop {
            admitted
                .publish(key, b"over tls", "test", QosClass::Awareness)
                .expect("put");
            sent += 1;
            for _ in 0..50 {
                if heard(&heard_at_router).contains_key(key) {
                    return;
                }
                tokio::time::sleep(Duration::from_millis(20)).await;
            }
        }
    })
    .await;
    if sent > 1 {
        eprintln!("{link:?}: the message was sent {sent} times before the router heard it");
    }
    // Heard once at most per put: a lost put is Zenoh's TLS link, a repeated one a bug.
    let admitted_heard = heard(&heard_at_router);
    assert_eq!(admitted_heard.keys().collect::<Vec<_>>(), [key]);
    assert!(
        admitted_heard[key] <= sent,
        "heard {admitted_heard:?} of {sent} puts"
    );

    // The same client with no certificate: it trusts the site's CA, the router wants a
    // certificate from it and gets none.
    let mut no_certificate = zenoh::Config::default();
    for (key, value) in [
        ("mode", "\"client\"".to_owned()),
        ("connect/endpoints", format!("[\"{endpoint}\"]")),
        ("scouting/multicast/enabled", "false".to_owned()),
        (
            "transport/link/tls/root_ca_certificate",
            format!("{:?}", site_pki.ca_file().display().to_string()),
        ),
        (
            "transport/link/tls/verify_name_on_connect",
            "false".to_owned(),
        ),
    ] {
        no_certificate.insert_json5(key, &value).expect(key);
    }
    let refused = zenoh::open(no_certificate).await;
    assert!(refused.is_err(), "a client without a certificate connected");

    // A certificate of the same station, from a CA of the same name that is not the site's:
    // the client trusts the site's CA (it sees the real router), the router refuses it.
    let forged = foreign_pki.tls(&station, &site_pki.ca_file());
    assert_eq!(
        certificates::certificate_common_name(
            &std::fs::read_to_string(&forged.certificate).expect("read")
        ),
        Ok("station-3.plant-a".to_owned())
    );
    assert_eq!(
        certificates::certificate_common_name(&foreign_pki.ca.certificate_pem),
        certificates::certificate_common_name(&site_pki.ca.certificate_pem),
    );
    let refused = ZenohTransport::open(&client(&endpoint, forged.clone())).await;
    assert!(
        refused.is_err(),
        "a certificate of a foreign CA of the same name connected"
    );
    // A station refuses such a certificate itself, before it tries a link.
    let built = Station::builder(SITE, StationId(3))
        .zenoh(client(&endpoint, forged))
        .build()
        .await;
    assert!(
        matches!(built, Err(StationError::Certificate { .. })),
        "{:?}",
        built.err()
    );
    // Nothing reached the router after the admitted station's message.
    assert_eq!(heard(&heard_at_router), admitted_heard);
    admitted.close().await.expect("close");
    router.close().await.expect("close");
}

fn roster() -> Roster {
    let mut roster = Roster::new(SITE, Default::default());
    for (id, station_type) in [(3, StationType::Iav), (4, StationType::Beacon)] {
        let key = SigningKey::from_bytes(&[id; 32]).verifying_key();
        roster
            .insert(StationId(u32::from(id)), Member { station_type, key })
            .expect("insert");
    }
    roster
}

const SAMPLES: usize = 15;

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_router_with_the_rosters_access_control_lets_each_station_put_only_on_its_own_keys() {
    let _ = tracing_subscriber::fmt()
        .with_env_filter(tracing_subscriber::EnvFilter::from_default_env())
        .with_test_writer()
        .try_init();
    let pki = Pki::new("acl");
    let site = Site::new(SITE).expect("site");
    let acl_file = pki.dir.join("acl.json5");
    let acl = zenoh_access_control(&roster()).expect("acl");
    std::fs::write(&acl_file, acl.to_string()).expect("write acl");
    // QUIC: Zenoh 1.10's TLS-over-TCP link drops links under this traffic (docs/security.md).
    let endpoint = tls_endpoint(Link::Quic, free_port());
    let router = ZenohTransport::open(&router(
        &endpoint,
        pki.tls(&Subject::Router("main".into()), &pki.ca_file()),
        Some(acl_file),
    ))
    .await
    .expect("the router starts with the access control");
    let join = |id: u32| {
        let config = client(
            &endpoint,
            pki.tls(&Subject::Station(StationId(id)), &pki.ca_file()),
        );
        async move {
            ZenohTransport::open(&config)
                .await
                .expect("a station joins")
        }
    };
    // 3 and 4 are on the roster; 9 has a certificate of the site but is not.
    let (three, four, nine) = (join(3).await, join(4).await, join(9).await);
    // A second session of station 4 that asks for more than the site.
    let four_wide = join(4).await;

    let (heard_by_four, _s4) = count(&four, &format!("coop/v1/{SITE}/**"));
    let (heard_by_nine, _s9) = count(&nine, &format!("coop/v1/{SITE}/**"));
    let (heard_wide, _sw) = count(&four_wide, "coop/**");
    let alive: Arc<Mutex<BTreeSet<(String, bool)>>> = Arc::default();
    let into = Arc::clone(&alive);
    let _watch = four
        .watch_presence(
            &format!("coop/v1/{SITE}/alive/**"),
            Arc::new(move |e: PresenceEvent<'_>| {
                into.lock()
                    .expect("lock")
                    .insert((e.key.to_owned(), e.alive));
            }),
        )
        .expect("watch");

    let own_cam = Topic::Cam {
        station: StationId(3),
    }
    .key(&site);
    let own_mcm = Topic::Mcm {
        intersection: IntersectionId(1),
        station: StationId(3),
    }
    .key(&site);
    let masquerade_cam = Topic::Cam {
        station: StationId(4),
    }
    .key(&site);
    let masquerade_mcm = Topic::Mcm {
        intersection: IntersectionId(1),
        station: StationId(4),
    }
    .key(&site);
    let outsider_cam = Topic::Cam {
        station: StationId(9),
    }
    .key(&site);
    let outside_the_site = "coop/v1/plant-b/station/3/cam".to_owned();
    within("station 3 learning of 4's subscription", async {
        while !three.has_subscribers(&own_cam).expect("matching") {
            tokio::time::sleep(Duration::from_millis(20)).await;
        }
    })
    .await;

    // Presence: 3's own token, and two it may not declare (4's, and its own under a type
    // the roster does not give it).
    let own_token = Topic::alive(StationType::Iav, StationId(3)).key(&site);
    let _tokens = [
        own_token.clone(),
        Topic::alive(StationType::Beacon, StationId(4)).key(&site),
        Topic::alive(StationType::Beacon, StationId(3)).key(&site),
    ]
    .map(|key| three.declare_presence(&key).expect("token"));

    // The forbidden puts go first on each link (same class, same order), so that by the
    // time the allowed ones have all arrived, a forbidden one let through would have too.
    for _ in 0..SAMPLES {
        for (key, qos) in [
            (&masquerade_cam, QosClass::Awareness),
            (&masquerade_mcm, QosClass::Negotiation),
            (&outside_the_site, QosClass::Awareness),
        ] {
            three.publish(key, b"forged", "test", qos).expect("put");
        }
        nine.publish(&outsider_cam, b"outsider", "test", QosClass::Awareness)
            .expect("put");
    }
    for _ in 0..SAMPLES {
        three
            .publish(&own_cam, b"cam", "test", QosClass::Awareness)
            .expect("put");
        three
            .publish(&own_mcm, b"mcm", "test", QosClass::Negotiation)
            .expect("put");
    }
    let expected = BTreeMap::from([(own_cam.clone(), SAMPLES), (own_mcm.clone(), SAMPLES)]);
    // Bounded: on a timeout the assertions below say what came.
    let _ = tokio::time::timeout(crate::support::PATIENCE, async {
        while heard(&heard_by_four) != expected {
            tokio::time::sleep(Duration::from_millis(20)).await;
        }
    })
    .await;
    within("station 3's presence", async {
        while !alive
            .lock()
            .expect("lock")
            .contains(&(own_token.clone(), true))
        {
            tokio::time::sleep(Duration::from_millis(20)).await;
        }
    })
    .await;
    // The steady state: nothing more comes.
    tokio::time::sleep(Duration::from_millis(500)).await;
    assert_eq!(heard(&heard_by_four), expected, "what station 4 heard");
    assert_eq!(
        heard(&heard_wide),
        BTreeMap::new(),
        "a subscription wider than the site"
    );
    // Its own puts reach its own subscriber inside its session; nothing else reaches it.
    assert_eq!(
        heard(&heard_by_nine),
        BTreeMap::from([(outsider_cam, SAMPLES)]),
        "what a station off the roster heard"
    );
    assert_eq!(
        *alive.lock().expect("lock"),
        BTreeSet::from([(own_token, true)]),
        "the presence tokens station 4 saw"
    );
    for transport in [three, four, four_wide, nine, router] {
        transport.close().await.expect("close");
    }
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_router_does_not_start_without_its_access_control() {
    let pki = Pki::new("acl-broken");
    let tls = pki.tls(&Subject::Router("main".into()), &pki.ca_file());
    let endpoint = tls_endpoint(Link::Quic, free_port());
    let missing = pki.dir.join("missing.json5");
    // A policy naming a rule that does not exist: Zenoh refuses the whole configuration.
    let mut acl = zenoh_access_control(&roster()).expect("acl");
    acl["access_control"]["policies"][0]["rules"][0] = "no-such-rule".into();
    let broken = pki.dir.join("broken.json5");
    std::fs::write(&broken, acl.to_string()).expect("write");
    for file in [missing, broken] {
        let opened =
            ZenohTransport::open(&router(&endpoint, tls.clone(), Some(file.clone()))).await;
        assert!(opened.is_err(), "{} was taken", file.display());
    }
}

/// Whether `session` has a link to the peer `zid`.
async fn linked(session: &zenoh::Session, zid: zenoh::session::ZenohId) -> bool {
    session.info().peers_zid().await.any(|peer| peer == zid)
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_secure_peer_never_links_in_the_clear_to_a_plain_peer_it_hears_of() {
    let pki = Pki::new("plain-gossip");
    let (secure_port, plain_port, peer_port) = (free_port(), free_port(), free_port());
    // A router that takes secure stations on QUIC and, wrongly, plain peers on TCP.
    let mut router_config = router(
        &tls_endpoint(Link::Quic, secure_port),
        pki.tls(&Subject::Router("main".into()), &pki.ca_file()),
        None,
    )
    .to_zenoh()
    .expect("config");
    let both = format!(
        "[\"{}\", \"tcp/127.0.0.1:{plain_port}\"]",
        tls_endpoint(Link::Quic, secure_port)
    );
    router_config
        .insert_json5("listen/endpoints", &both)
        .expect("listen");
    router_config
        .insert_json5("transport/link/protocols", r#"["quic", "tcp"]"#)
        .expect("protocols");
    let router = zenoh::open(router_config).await.expect("the router");
    // A plain peer, known to the router, listening in the clear.
    let plain = ZenohTransport::open(&ZenohConfig::local_peer(
        &[format!("tcp/127.0.0.1:{peer_port}")],
        &[format!("tcp/127.0.0.1:{plain_port}")],
    ))
    .await
    .expect("the plain peer");
    let plain_zid = plain.session().zid();
    // Two secure peers of the router: one as coop configures it, one allowed TCP too (the
    // control, showing that the router's gossip does lead a peer to the plain one).
    let secure_config = |id: u32| ZenohConfig {
        tls: Some(pki.tls(&Subject::Station(StationId(id)), &pki.ca_file())),
        ..ZenohConfig::local_peer(
            &[tls_endpoint(Link::Quic, free_port())],
            &[tls_endpoint(Link::Quic, secure_port)],
        )
    };
    let secure = zenoh::open(secure_config(3).to_zenoh().expect("config"))
        .await
        .expect("the secure peer");
    let mut lax_config = secure_config(4).to_zenoh().expect("config");
    lax_config
        .insert_json5("transport/link/protocols", r#"["quic", "tcp"]"#)
        .expect("protocols");
    let lax = zenoh::open(lax_config).await.expect("the lax peer");
    within("the lax peer linking to the plain one", async {
        while !linked(&lax, plain_zid).await {
            tokio::time::sleep(Duration::from_millis(50)).await;
        }
    })
    .await;
    // By then the secure peer heard of it as well; give it as long again.
    tokio::time::sleep(Duration::from_millis(1000)).await;
    assert!(
        !linked(&secure, plain_zid).await,
        "the secure peer linked in the clear to a plain peer"
    );
    for session in [secure, lax, router] {
        session.close().await.expect("close");
    }
    plain.close().await.expect("close");
}
