//! Loopback ports for peers on one machine (the live simulator, tests): each peer listens
//! on a port chosen before its session opens, and the others are told to connect to it.
//!
//! The port is chosen below the range from which the kernel picks the port of a listener
//! on port 0 and the local port of an outgoing connection. A port that the kernel had
//! picked, then freed, was taken back by a session running beside before its own could
//! bind it (CI: "Address already in use"); below that range only an explicit bind can
//! take it.

use std::io;
use std::net::{Ipv4Addr, TcpListener, UdpSocket};
use std::ops::Range;
use std::sync::OnceLock;
use std::sync::atomic::{AtomicU32, Ordering};

/// The lowest port handed out.
const FIRST: u32 = 20_000;

/// Where the kernel's range cannot be read: the one IANA gives for ports picked so.
const IANA_EPHEMERAL: u32 = 49_152;

/// A loopback port nobody uses now, for TCP and for UDP (QUIC), and not handed out
/// before by this process: in [`below_the_kernels_ports`], or where that leaves no room,
/// one the kernel picks.
///
/// # Errors
/// Every port of the range is in use, or the kernel has no free port to pick.
pub fn free_loopback_port() -> io::Result<u16> {
    // Each port is tried once a process; the start depends on the process, so that
    // processes running one after another (test binaries) begin apart.
    static HANDED: AtomicU32 = AtomicU32::new(0);
    let Some(range) = below_the_kernels_ports() else {
        return picked_by_the_kernel();
    };
    let span = range.end - range.start;
    let start = std::process::id().wrapping_mul(7919) % span;
    for _ in 0..span {
        let handed = HANDED.fetch_add(1, Ordering::Relaxed);
        let port = (range.start + (start + handed) % span) as u16;
        if is_free(port) {
            return Ok(port);
        }
    }
    Err(io::Error::new(
        io::ErrorKind::AddrInUse,
        format!("no free loopback port in {range:?}"),
    ))
}

/// The ports [`free_loopback_port`] hands out: from 20 000 up to the first of the range
/// the kernel picks ports from (Linux: net.ipv4.ip_local_port_range; where that cannot be
/// read, IANA's), if that leaves room. Read once a process: the live simulator takes a port
/// for each of its stations.
pub fn below_the_kernels_ports() -> Option<Range<u32>> {
    static RANGE: OnceLock<Option<Range<u32>>> = OnceLock::new();
    RANGE
        .get_or_init(|| {
            let kernels_from = std::fs::read_to_string("/proc/sys/net/ipv4/ip_local_port_range")
                .ok()
                .and_then(|range| range.split_whitespace().next()?.parse().ok())
                .unwrap_or(IANA_EPHEMERAL);
            (kernels_from > FIRST + 1_000).then_some(FIRST..kernels_from)
        })
        .clone()
}

fn is_free(port: u16) -> bool {
    TcpListener::bind((Ipv4Addr::LOCALHOST, port)).is_ok()
        && UdpSocket::bind((Ipv4Addr::LOCALHOST, port)).is_ok()
}

fn picked_by_the_kernel() -> io::Result<u16> {
    for _ in 0..100 {
        let port = TcpListener::bind((Ipv4Addr::LOCALHOST, 0))?
            .local_addr()?
            .port();
        if UdpSocket::bind((Ipv4Addr::LOCALHOST, port)).is_ok() {
            return Ok(port);
        }
    }
    Err(io::Error::new(
        io::ErrorKind::AddrInUse,
        "the kernel's free TCP ports are all in use for UDP",
    ))
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::collections::BTreeSet;

    #[test]
    fn ports_are_distinct_bind_for_tcp_and_udp_and_lie_below_the_kernels_own() {
        let ports: Vec<u16> = (0..200)
            .map(|_| free_loopback_port().expect("a free port"))
            .collect();
        let distinct: BTreeSet<u16> = ports.iter().copied().collect();
        assert_eq!(distinct.len(), ports.len(), "a port handed out twice");
        let range = below_the_kernels_ports().expect("this machine leaves room below its range");
        for &port in &ports {
            assert!(
                range.contains(&u32::from(port)),
                "{port} is not in {range:?}"
            );
            TcpListener::bind((Ipv4Addr::LOCALHOST, port)).expect("tcp");
            UdpSocket::bind((Ipv4Addr::LOCALHOST, port)).expect("udp");
        }
    }

    #[test]
    fn a_port_held_for_tcp_or_for_udp_alone_is_not_free() {
        let (tcp, udp) = (
            free_loopback_port().expect("a free port"),
            free_loopback_port().expect("a free port"),
        );
        let _tcp = TcpListener::bind((Ipv4Addr::LOCALHOST, tcp)).expect("tcp");
        let _udp = UdpSocket::bind((Ipv4Addr::LOCALHOST, udp)).expect("udp");
        assert!(!is_free(tcp), "{tcp} is held for TCP");
        assert!(!is_free(udp), "{udp} is held for UDP");
    }
}
