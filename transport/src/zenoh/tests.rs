use super::config::*;
use super::encoding::*;
use super::keys::*;
use super::publisher::*;
use super::*;
use coop_core::keys::DEFAULT_CONTENT_TYPE;
use std::path::PathBuf;
use std::sync::{Arc, mpsc};
use zenoh::bytes::Encoding;

#[test]
fn a_payload_of_any_length_travels_whole() {
    // Through one slot in turn: each put writes over the last one's buffer, longer or
    // shorter, and one longer than those kept goes in a buffer of its own.
    let slot = PayloadSlot::default();
    for len in (0..=70).chain([KEPT_PAYLOAD_MAX, KEPT_PAYLOAD_MAX + 1, 3]) {
        let bytes: Vec<u8> = (0..len).map(|i| (i * 7 + 3) as u8).collect();
        assert_eq!(
            slot.zbytes(&bytes).to_bytes(),
            bytes.as_slice(),
            "{len} bytes"
        );
    }
}

/// Where the slot's buffer is now.
fn kept(slot: &PayloadSlot) -> *const KeptPayload {
    Arc::as_ptr(&slot.0.lock().expect("slot"))
}

#[test]
fn a_kept_buffer_is_written_over_only_once_zenoh_has_let_it_go() {
    let slot = PayloadSlot::default();
    drop(slot.zbytes(b"first"));
    let buffer = kept(&slot);
    drop(slot.zbytes(b"second"));
    assert_eq!(kept(&slot), buffer, "let go: taken back");
    let held = slot.zbytes(b"third");
    let next = slot.zbytes(b"fourth");
    assert_ne!(kept(&slot), buffer, "held: a new buffer");
    assert_eq!(held.to_bytes(), b"third".as_slice());
    assert_eq!(next.to_bytes(), b"fourth".as_slice());
    let large = slot.zbytes(&[9; KEPT_PAYLOAD_MAX + 1]);
    assert_eq!(large.len(), KEPT_PAYLOAD_MAX + 1);
    drop(next);
    assert!(
        Arc::get_mut(&mut slot.0.lock().expect("slot")).is_some(),
        "a payload too long to keep leaves the kept buffer alone"
    );
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_put_to_a_peer_gives_its_buffer_back_for_the_next() {
    // What the slot is for: Zenoh has copied a put's bytes into its batch by the time
    // `put` returns, so every put to another peer goes in the same buffer.
    let port = std::net::TcpListener::bind("127.0.0.1:0")
        .and_then(|listener| listener.local_addr())
        .expect("port")
        .port();
    let endpoint = vec![format!("tcp/127.0.0.1:{port}")];
    // Blocking when congested, or a put on a loaded machine may be dropped (a dropped
    // put gives its buffer back too, but the count below would miss it).
    let sender = ZenohTransport::open(&ZenohConfig {
        block_when_congested: true,
        ..ZenohConfig::local_peer(&endpoint, &[])
    })
    .await
    .expect("sender");
    let receiver = ZenohTransport::open(&ZenohConfig::local_peer(&[], &endpoint))
        .await
        .expect("receiver");
    let key = "coop/v1/test/payloads";
    let (heard, hear) = mpsc::channel();
    let _subscription = receiver
        .subscribe(
            key,
            Arc::new(move |delivery: Delivery<'_>| {
                let _ = heard.send(delivery.payload.to_vec());
            }),
        )
        .expect("subscribe");
    let until = std::time::Instant::now() + Duration::from_secs(5);
    while !sender.has_subscribers(key).expect("matching") {
        assert!(std::time::Instant::now() < until, "the peers never met");
        tokio::time::sleep(Duration::from_millis(10)).await;
    }
    let publisher = ZenohPublisher {
        publisher: sender
            .declare(key, DEFAULT_CONTENT_TYPE, QosClass::Alert)
            .expect("publisher"),
        key: key.to_owned(),
        payload: PayloadSlot::default(),
    };
    let payloads: Vec<Vec<u8>> = (0..100u8).map(|n| vec![n; 22]).collect();
    crate::Publisher::put(&publisher, &payloads[0]).expect("put");
    let buffer = kept(&publisher.payload);
    for payload in &payloads[1..] {
        crate::Publisher::put(&publisher, payload).expect("put");
        assert_eq!(kept(&publisher.payload), buffer, "a put kept its buffer");
    }
    for payload in &payloads {
        let got = hear.recv_timeout(Duration::from_secs(5)).expect("in time");
        assert_eq!(&got, payload);
    }
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn samples_a_subscriber_of_the_session_keeps_keep_their_own_bytes() {
    // Zenoh hands a session's own subscribers the put's buffer itself: while they keep
    // the samples, each next put must go in a buffer of its own.
    let transport = ZenohTransport::open(&ZenohConfig::local_peer(&[], &[]))
        .await
        .expect("session");
    let key = "coop/v1/test/payloads";
    let kept = transport
        .session
        .declare_subscriber(key)
        .await
        .expect("subscriber");
    let publisher = transport
        .declare_publisher(key, DEFAULT_CONTENT_TYPE, QosClass::Alert)
        .expect("publisher");
    let payloads: Vec<Vec<u8>> = (0..5u8).map(|n| vec![n; 22]).collect();
    for payload in &payloads {
        publisher.put(payload).expect("put");
    }
    for payload in &payloads {
        let sample = tokio::time::timeout(Duration::from_secs(5), kept.recv_async())
            .await
            .expect("in time")
            .expect("sample");
        assert_eq!(sample.payload().to_bytes(), payload.as_slice());
    }
}

fn get(config: &zenoh::Config, key: &str) -> String {
    config.get_json(key).expect(key)
}

#[test]
fn options_override_the_file_and_the_rest_of_the_file_stays() {
    let dir = std::env::temp_dir().join(format!("coop-zcfg-{}", std::process::id()));
    std::fs::create_dir_all(&dir).expect("dir");
    let file = dir.join("site.json5");
    std::fs::write(
        &file,
        r#"{ mode: "client", connect: { endpoints: ["tcp/127.0.0.1:7447"] },
             scouting: { multicast: { enabled: true } } }"#,
    )
    .expect("write");
    let from_file = ZenohConfig {
        file: Some(file.clone()),
        ..ZenohConfig::default()
    }
    .to_zenoh()
    .expect("the file");
    assert_eq!(get(&from_file, "mode"), "\"client\"");
    assert_eq!(
        get(&from_file, "connect/endpoints"),
        "[\"tcp/127.0.0.1:7447\"]"
    );

    let overridden = ZenohConfig {
        file: Some(file),
        mode: Some(Mode::Peer),
        listen: vec!["tcp/127.0.0.1:7448".to_owned()],
        multicast: Some(false),
        ..ZenohConfig::default()
    }
    .to_zenoh()
    .expect("the file and options");
    assert_eq!(get(&overridden, "mode"), "\"peer\"");
    assert_eq!(
        get(&overridden, "listen/endpoints"),
        "[\"tcp/127.0.0.1:7448\"]"
    );
    assert_eq!(get(&overridden, "scouting/multicast/enabled"), "false");
    assert_eq!(
        get(&overridden, "connect/endpoints"),
        "[\"tcp/127.0.0.1:7447\"]"
    );
    std::fs::remove_dir_all(&dir).expect("clean up");
}

#[test]
fn bad_endpoints_and_files_are_configuration_errors() {
    let bad_endpoint = ZenohConfig {
        connect: vec!["not an endpoint".to_owned()],
        ..ZenohConfig::default()
    };
    assert!(matches!(
        bad_endpoint.to_zenoh(),
        Err(TransportError::Config(_))
    ));
    let missing = ZenohConfig {
        file: Some(PathBuf::from("/nonexistent/coop.json5")),
        ..ZenohConfig::default()
    };
    match missing.to_zenoh() {
        Err(TransportError::Config(reason)) => {
            assert!(reason.contains("/nonexistent/coop.json5"))
        }
        other => panic!("{other:?}"),
    }
}

#[test]
fn the_wire_default_travels_as_zenoh_s_default_encoding_and_others_as_their_text() {
    assert_eq!(encoding_of(DEFAULT_CONTENT_TYPE), Encoding::default());
    assert_eq!(content_type_of(&Encoding::default()), DEFAULT_CONTENT_TYPE);
    let json = "application/coop+json;v=1";
    assert_eq!(content_type_of(&encoding_of(json)), json);
    // Named in full by another binding, the wire default still reads as itself.
    assert_eq!(
        content_type_of(&Encoding::from(DEFAULT_CONTENT_TYPE)),
        DEFAULT_CONTENT_TYPE
    );
    assert_eq!(content_type_of(&Encoding::TEXT_PLAIN), "text/plain");
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_wildcard_subscription_s_keys_are_declared_once_each_up_to_the_budget() {
    let mut config = zenoh::Config::default();
    config
        .insert_json5("scouting/multicast/enabled", "false")
        .expect("config");
    let session = zenoh::open(config).await.expect("open");
    let keys = WildcardKeys::new(session.clone());
    keys.declare("coop/v1/s/station/1/cam");
    keys.declare("coop/v1/s/station/1/cam");
    keys.declare("coop/v1/s/station/2/cam");
    assert_eq!(keys.asked(), 2);
    for station in 0..MAX_DECLARED_KEYS + 10 {
        keys.declare(&format!("coop/v1/s/station/{station}/cpm"));
    }
    assert_eq!(keys.asked(), MAX_DECLARED_KEYS);
    drop(keys); // the thread ends with its queue
    session.close().await.expect("close");
}

#[test]
fn an_encoding_s_text_is_lent_again_and_built_when_it_is_out() {
    let texts = EncodingText::default();
    let uper = Encoding::from("application/coop+uper;v=1");
    let json = Encoding::from("application/coop+json;v=1");
    for encoding in [&uper, &uper, &json, &Encoding::default(), &uper] {
        let expected = content_type_of(encoding).into_owned();
        assert_eq!(texts.with(encoding, str::to_owned), expected);
        // A handler whose publication is delivered to the same subscription.
        let nested = texts.with(encoding, |outer| {
            let inner = texts.with(&json, str::to_owned);
            (outer.to_owned(), inner)
        });
        assert_eq!(nested, (expected, "application/coop+json;v=1".to_owned()));
    }
}

fn tls_files() -> Tls {
    Tls {
        certificate: PathBuf::from("/site/station-7.crt"),
        private_key: PathBuf::from("/site/station-7.key"),
        ca: PathBuf::from("/site/ca.crt"),
    }
}

#[cfg(feature = "tls")]
#[test]
fn tls_is_mutual_on_both_sides_and_replaces_the_plain_default_listener() {
    let config = ZenohConfig {
        tls: Some(tls_files()),
        ..ZenohConfig::default()
    }
    .to_zenoh()
    .expect("tls");
    let tls = "transport/link/tls";
    assert_eq!(get(&config, &format!("{tls}/enable_mtls")), "true");
    assert_eq!(
        get(&config, "transport/link/protocols"),
        r#"["quic","tls"]"#
    );
    assert_eq!(
        get(&config, &format!("{tls}/root_ca_certificate")),
        "\"/site/ca.crt\""
    );
    for side in ["listen", "connect"] {
        assert_eq!(
            get(&config, &format!("{tls}/{side}_certificate")),
            "\"/site/station-7.crt\""
        );
        assert_eq!(
            get(&config, &format!("{tls}/{side}_private_key")),
            "\"/site/station-7.key\""
        );
    }
    assert_eq!(
        get(&config, "listen/endpoints"),
        r#"{"router":["quic/[::]:7447?multistream=0"],"peer":["quic/[::]:0?multistream=0"]}"#
    );
    let given = ZenohConfig {
        tls: Some(tls_files()),
        ..ZenohConfig::local_peer(
            &["tls/127.0.0.1:7449".to_owned()],
            &[
                "quic/127.0.0.1:7450".to_owned(),
                "quic/127.0.0.1:7451?iface=lo#rel=1".to_owned(),
                "quic/127.0.0.1:7452?multistream=1".to_owned(),
            ],
        )
    }
    .to_zenoh()
    .expect("tls endpoints");
    assert_eq!(get(&given, "listen/endpoints"), "[\"tls/127.0.0.1:7449\"]");
    assert_eq!(
        get(&given, "connect/endpoints"),
        "[\"quic/127.0.0.1:7450?multistream=0\",\
         \"quic/127.0.0.1:7451?iface=lo;multistream=0#rel=1\",\
         \"quic/127.0.0.1:7452?multistream=1\"]"
    );
}

#[test]
fn with_tls_a_plain_endpoint_is_refused_wherever_it_comes_from() {
    let refused = |config: ZenohConfig| match config.to_zenoh() {
        Err(TransportError::Config(reason)) => reason,
        other => panic!("{other:?}"),
    };
    let plain_connect = refused(ZenohConfig {
        tls: Some(tls_files()),
        ..ZenohConfig::local_peer(&[], &["tcp/127.0.0.1:7447".to_owned()])
    });
    let plain_listen = refused(ZenohConfig {
        tls: Some(tls_files()),
        ..ZenohConfig::local_peer(&["tcp/127.0.0.1:7447".to_owned()], &[])
    });
    if cfg!(feature = "tls") {
        assert!(
            plain_connect.contains("tcp/127.0.0.1:7447"),
            "{plain_connect}"
        );
        assert!(
            plain_listen.contains("must be quic/… or tls/…"),
            "{plain_listen}"
        );
        let dir = std::env::temp_dir().join(format!("coop-tlscfg-{}", std::process::id()));
        std::fs::create_dir_all(&dir).expect("dir");
        let file = dir.join("site.json5");
        std::fs::write(&file, r#"{ listen: { endpoints: ["tcp/0.0.0.0:7447"] } }"#).expect("write");
        let from_file = refused(ZenohConfig {
            file: Some(file),
            tls: Some(tls_files()),
            ..ZenohConfig::default()
        });
        assert!(from_file.contains("tcp/0.0.0.0:7447"), "{from_file}");
        std::fs::remove_dir_all(&dir).expect("clean up");
    } else {
        assert!(plain_connect.contains("feature `tls`"), "{plain_connect}");
    }
}

#[test]
fn a_link_lease_sets_zenohs_lease_and_one_under_100_ms_is_refused() {
    let config = ZenohConfig {
        link_lease: Some(Duration::from_millis(1500)),
        ..ZenohConfig::default()
    };
    let zenoh = config.to_zenoh().expect("a valid lease");
    assert_eq!(get(&zenoh, "transport/link/tx/lease"), "1500");
    assert_eq!(get(&zenoh, "transport/link/tx/keep_alive"), "4");
    let short = ZenohConfig {
        link_lease: Some(Duration::from_millis(99)),
        ..ZenohConfig::default()
    };
    match short.to_zenoh() {
        Err(TransportError::Config(reason)) => assert!(reason.contains("99 ms"), "{reason}"),
        other => panic!("a 99 ms lease accepted: {other:?}"),
    }
}

#[test]
fn each_class_has_its_own_priority() {
    assert_eq!(priority(QosClass::Negotiation), Priority::RealTime);
    assert_eq!(priority(QosClass::Alert), Priority::InteractiveHigh);
    assert_eq!(priority(QosClass::Awareness), Priority::Data);
}
