#!/usr/bin/env python3
"""The LAN test (issue 8): three hosts on one Ethernet segment, each a network namespace
this script creates and removes (ip netns, veth, a bridge in a namespace of its own;
root needed). Each host runs coop with the default peer configuration: no endpoint given,
so the peers find each other by multicast scouting.

Each host publishes every message type (CAM, DENM, CPM, MCM, ACK_MCM) twice a second
with `coop pub`, and hears the site with `coop spy --json`. The script checks, from the
spies' time-stamped lines:
  1. with the three up, every host hears every type from both others;
  2. with host 3's link down, hosts 1 and 2 still hear each other, and host 3 hears no one;
  3. with the link up again, host 3 and the others hear each other again.

With a link lease (the second argument, ms, given to every coop command as --link-lease),
the links to host 3 expire during the cut, and closing them must not stop hosts 1 and 2
from hearing each other (the reason for .cargo/config.toml's TCP_LINGER_TIMEOUT; with 2 s
leases this still failed in one CI run of two, so .ci/run does not run it: docs/keys.md).

Usage: tests/lan/lan.py path/to/coop [LEASE_MS]
"""

import json
import os
import subprocess
import sys
import time

COOP = os.path.abspath(sys.argv[1] if len(sys.argv) > 1 else "target/debug/coop")
LEASE = ["--link-lease", sys.argv[2]] if len(sys.argv) > 2 else []
TAG = f"cl{os.getpid() % 100000}"  # short: interface names have at most 15 characters
BRIDGE_NS = f"{TAG}-br"
HOSTS = [1, 2, 3]
SITE = "lan"
KINDS = ["cam", "denm", "cpm", "mcm", "ack_mcm"]
VECTORS = os.path.join(os.path.dirname(__file__), "..", "..", "codecs", "tests", "vectors")
# How long each phase lasts, s; the publishers run through all three. After the cut the
# hosts take a while to hear each other again: with Zenoh's 10 s lease, 3 to 17 s after a
# 10 s cut (docs/keys.md, "Presence"), with a 2 s lease about 2 s. BACK leaves room for
# that; the time is printed.
UP, CUT, BACK = 12.0, 10.0, 30.0
# Links take a moment to notice a cut: lines this soon after it are not counted.
SETTLE = 4.0


def sh(*args, ns=None):
    command = (["ip", "netns", "exec", ns] if ns else []) + list(args)
    subprocess.run(command, check=True, stdout=subprocess.DEVNULL)


def host_ns(host):
    return f"{TAG}-h{host}"


def set_up():
    sh("ip", "netns", "add", BRIDGE_NS)
    sh("ip", "link", "add", "br0", "type", "bridge", ns=BRIDGE_NS)
    sh("ip", "link", "set", "br0", "up", ns=BRIDGE_NS)
    for host in HOSTS:
        ns = host_ns(host)
        sh("ip", "netns", "add", ns)
        sh("ip", "link", "set", "lo", "up", ns=ns)
        # One end in the host, named eth0 there; the other on the bridge.
        sh("ip", "link", "add", "eth0", "netns", ns, "type", "veth",
           "peer", "name", f"port{host}", "netns", BRIDGE_NS)
        sh("ip", "link", "set", f"port{host}", "master", "br0", ns=BRIDGE_NS)
        sh("ip", "link", "set", f"port{host}", "up", ns=BRIDGE_NS)
        sh("ip", "addr", "add", f"10.231.0.{host}/24", "dev", "eth0", ns=ns)
        sh("ip", "link", "set", "eth0", "up", ns=ns)
        # Scouting sends to 224.0.0.224: the host needs a route for multicast.
        sh("ip", "route", "add", "224.0.0.0/4", "dev", "eth0", ns=ns)


def tear_down():
    for ns in [host_ns(h) for h in HOSTS] + [BRIDGE_NS]:
        subprocess.run(["ip", "netns", "del", ns], stderr=subprocess.DEVNULL)


def message(kind, host):
    typical = [v for v in json.load(open(os.path.join(VECTORS, f"{kind}.json")))
               if v["name"].startswith("typical")][0]["message"]
    typical["station_id"] = host
    return json.dumps(typical)


CHILDREN = []


def start(host, args, stdout):
    child = subprocess.Popen(["ip", "netns", "exec", host_ns(host), COOP] + args,
                             stdout=stdout, stderr=subprocess.PIPE, text=True)
    CHILDREN.append(child)
    return child


def main():
    total = UP + CUT + BACK
    spies, publishers = {}, []
    for host in HOSTS:
        spies[host] = start(host, ["spy", "--site", SITE, "--json",
                                   "--timeout", str(int(total + 8))] + LEASE, subprocess.PIPE)
    time.sleep(1.0)
    t0 = time.time()
    for host in HOSTS:
        for kind in KINDS:
            publishers.append(start(host, [
                "pub", kind, "--json", message(kind, host), "--site", SITE,
                "--count", str(int(total * 2)), "--rate", "2", "--wait", "0"] + LEASE,
                subprocess.DEVNULL))
    time.sleep(UP)
    cut_at = time.time()
    sh("ip", "link", "set", "port3", "down", ns=BRIDGE_NS)
    time.sleep(CUT)
    back_at = time.time()
    sh("ip", "link", "set", "port3", "up", ns=BRIDGE_NS)
    time.sleep(BACK)
    end = time.time()
    for publisher in publishers:
        publisher.wait(timeout=60)
        if publisher.returncode != 0:
            sys.exit(f"a publisher failed: {publisher.stderr.read()}")
    heard = {}
    for host, spy in spies.items():
        out, err = spy.communicate(timeout=60)
        lines = [json.loads(line) for line in out.splitlines() if line.startswith("{")]
        if not lines:
            sys.exit(f"host {host} heard nothing: {err}")
        heard[host] = lines
    return check(heard, t0, cut_at, back_at, end)


def senders(lines, since, until):
    """(sender, kind) pairs heard in [since, until)."""
    pairs = set()
    for line in lines:
        if "message" in line and since <= line["time"] < until:
            pairs.add((line["message"]["station_id"], line["message"]["type"]))
    return pairs


def first_heard(lines, since, until):
    """When each (sender, kind) pair was first heard in [since, until)."""
    first = {}
    for line in lines:
        if "message" in line and since <= line["time"] < until:
            pair = (line["message"]["station_id"], line["message"]["type"])
            first.setdefault(pair, line["time"])
    return first


def check(heard, t0, cut_at, back_at, end):
    failures = []
    every = {(h, k) for h in HOSTS for k in KINDS}
    delays = {"found": [], "rejoined": []}

    def expect(host, since, until, want, phase, delay=None):
        first = first_heard(heard[host], since, until)
        missing = sorted(want - set(first))
        if missing:
            failures.append(f"{phase}: host {host} did not hear {missing}")
        if delay is not None and not missing:
            delays[delay].append(max(first[pair] for pair in want) - since)

    # 1. Every host hears every type from both others (and how long it took).
    for host in HOSTS:
        others = {(h, k) for (h, k) in every if h != host}
        expect(host, t0, cut_at, others, "all up", "found")
    # 2. Host 3 cut off: 1 and 2 hear each other; no one hears across the cut.
    for host in [1, 2]:
        other = 3 - host
        expect(host, cut_at + SETTLE, back_at, {(other, k) for k in KINDS}, "host 3 cut off")
        leaked = {p for p in senders(heard[host], cut_at + SETTLE, back_at) if p[0] == 3}
        if leaked:
            failures.append(f"host 3 cut off: host {host} still heard {sorted(leaked)}")
    during = {p for p in senders(heard[3], cut_at + SETTLE, back_at) if p[0] != 3}
    if during:
        failures.append(f"host 3 cut off: it still heard {sorted(during)}")
    # 3. Back: host 3 and the others hear each other again (and how long it took).
    for host in HOSTS:
        want = {(h, k) for (h, k) in every if h != host and (host == 3 or h == 3)}
        expect(host, back_at, end, want, "host 3 back", "rejoined")
    counts = {h: len(lines) for h, lines in heard.items()}
    lease = f"{LEASE[1]} ms" if LEASE else "Zenoh's default"
    print(f"lan: link lease {lease}; lines heard per host {counts}")
    for what, values in delays.items():
        if values:
            print(f"lan: every host {what} every other's five types within {max(values):.1f} s")
    for failure in failures:
        print(f"lan: FAIL {failure}", file=sys.stderr)
    if not failures:
        print("lan: 3 hosts found each other by multicast scouting and exchanged every "
              "message type; with host 3 cut off, hosts 1 and 2 went on and host 3 heard "
              "no one; back, it rejoined")
    return 1 if failures else 0


if __name__ == "__main__":
    if os.geteuid() != 0:
        sys.exit("lan: needs root (ip netns)")
    tear_down()
    try:
        set_up()
        code = main()
    finally:
        for child in CHILDREN:
            if child.poll() is None:
                child.kill()
        tear_down()
    sys.exit(code)
