//! The `links` section: what mutual TLS costs a link. Raw Zenoh's CAM throughput and
//! round trips over QUIC with mutual TLS (one stream, as coop configures it) against the
//! same over plain TCP, in rounds.

use std::fmt::Write as _;

use coop::codec::{Codec, Uper};
use coop::ids::StationId;

use crate::exchange::{Exchange, by_turns};
use crate::fixtures::{Error, cam, mcm_and_ack_sizes, session_pair};
use crate::peers::on_runtime;
use crate::quantiles::Quantiles;
use crate::runs::{RawPut, Subscribed, raw_throughput};
use crate::sizes::Sizes;
use crate::timing::median;

/// QUIC with mutual TLS against plain TCP, raw Zenoh.
pub(crate) fn run(sizes: Sizes) -> Result<String, Error> {
    on_runtime(links(sizes))
}

async fn links(sizes: Sizes) -> Result<String, Error> {
    let Sizes {
        messages, rounds, ..
    } = sizes;
    let (a, b) = session_pair().await?;
    let pki_dir = std::env::temp_dir().join(format!("coop-bench-pki-{}", std::process::id()));
    let (qa, qb) = mutual_tls_session_pair(&pki_dir).await?;
    let n_links = messages / 4;
    let cam_size = Uper.encode(&cam(100, 0)).len();
    let mcm_sizes = mcm_and_ack_sizes();
    let (mut tcp, mut quic) = (Vec::new(), Vec::new());
    let (mut tcp_rtt, mut quic_rtt) = (Quantiles::new(), Quantiles::new());
    for round in 0..rounds {
        let key_round = 1000 + round;
        let exact = |a, b| {
            raw_throughput(
                a,
                b,
                cam_size,
                n_links,
                key_round,
                RawPut::Vec,
                Subscribed::Exact,
            )
        };
        tcp.push(exact(&a, &b).await?.rate);
        quic.push(exact(&qa, &qb).await?.rate);
        let per_round = sizes.round_trips / rounds;
        let mut ways = [
            Exchange::raw(&a, &b, mcm_sizes, key_round, Subscribed::Exact).await?,
            Exchange::raw(&qa, &qb, mcm_sizes, key_round, Subscribed::Exact).await?,
        ];
        let mut rtts = by_turns(&mut ways, per_round, None).await?.rtts.into_iter();
        tcp_rtt.add(&rtts.next().ok_or("tcp's round trips")?)?;
        quic_rtt.add(&rtts.next().ok_or("quic's round trips")?)?;
    }
    let _ = std::fs::remove_dir_all(&pki_dir);
    let (tcp, quic) = (median(tcp), median(quic));
    let mut out = String::new();
    let _ = writeln!(
        out,
        "Links: raw CAM throughput, {cam_size} B, {n_links} messages, median of {rounds} rounds (msg/s):"
    );
    let _ = writeln!(out, "  tcp (no TLS)                    {tcp:>10.0}");
    let _ = writeln!(
        out,
        "  quic, mutual TLS, one stream    {quic:>10.0}   ratio {:.2}×",
        quic / tcp
    );
    let _ = writeln!(
        out,
        "Links: raw MCM-sized ping/pong back to back, the two by turns, {} samples each (µs):",
        tcp_rtt.len()
    );
    for (name, q) in [("p50", 0.5), ("p90", 0.9), ("p99", 0.99)] {
        let _ = writeln!(
            out,
            "  {name}: tcp {:>8.1}   quic mutual TLS {:>8.1}   ratio {:.2}×",
            tcp_rtt.micros(q),
            quic_rtt.micros(q),
            quic_rtt.micros(q) / tcp_rtt.micros(q)
        );
    }
    Ok(out)
}

/// Two peers joined over QUIC on loopback with mutual TLS, each with a certificate of a CA
/// made up for the run (written to `dir`), configured as coop configures a secure station.
async fn mutual_tls_session_pair(
    dir: &std::path::Path,
) -> Result<(zenoh::Session, zenoh::Session), Error> {
    use coop::ZenohConfig;
    use coop::security::certificates::{self, Subject, Validity};
    use coop::transport::zenoh::Tls;
    std::fs::create_dir_all(dir)?;
    let validity = Validity::days_from(std::time::SystemTime::now(), 1);
    let ca = certificates::new_site_ca("bench", validity)?;
    std::fs::write(dir.join("ca.crt"), &ca.certificate_pem)?;
    let port = std::net::UdpSocket::bind("127.0.0.1:0")?
        .local_addr()?
        .port();
    let endpoint = [format!("quic/127.0.0.1:{port}")];
    let mut sessions = Vec::new();
    for (id, listen, connect) in [(1, &endpoint[..], &[][..]), (2, &[][..], &endpoint[..])] {
        let issued = certificates::issue(
            &ca.certificate_pem,
            &ca.key_pem,
            &Subject::Station(StationId(id)),
            validity,
        )?;
        let tls = Tls {
            certificate: dir.join(format!("{id}.crt")),
            private_key: dir.join(format!("{id}.key")),
            ca: dir.join("ca.crt"),
        };
        std::fs::write(&tls.certificate, issued.certificate_pem)?;
        std::fs::write(&tls.private_key, issued.key_pem)?;
        let config = ZenohConfig {
            tls: Some(tls),
            ..ZenohConfig::local_peer(listen, connect)
        };
        sessions.push(zenoh::open(config.to_zenoh()?).await?);
    }
    let b = sessions.pop().ok_or("two sessions")?;
    let a = sessions.pop().ok_or("two sessions")?;
    Ok((a, b))
}
