"""Interop of `coop ros2 bridge` with ROS 2 as rmw_zenoh lays it out on Zenoh, checked by a
Python Zenoh peer (eclipse-zenoh, the Rust crate's version) that reads the layout from
rmw_zenoh's documentation, the types from rosbags and the hashes from PyPI's xxhash.

    python ros2_zenoh.py --coop target/debug/coop

Fails (exit 1) unless, over loopback with multicast off:
  1. the bridge announces, by liveliness tokens, a node `coop_bridge` with a publisher and a
     subscription on each of its five topics, with the DDS type names, the RIHS01 hashes that
     rosbags computes from ros2/coop_msgs/msg and rmw_zenoh's QoS text;
  2. for each kind, the golden vector that `coop pub` publishes on the site reaches the Python
     peer on the key `{domain}/coop/{site}/{kind}/coop_msgs::msg::dds_::{Type}_/{hash}`, built
     here from rosbags' hash; its payload is the vector's CDR, which rosbags reads; its
     attachment is rmw_zenoh's (zenoh.ext reads it as (int64, int64, bytes)): sequence
     numbers from 1, a timestamp of now, and the GID XXH3-128 of the publisher's token;
  3. an MCM that the Python peer publishes as a ROS 2 node would (rosbags' CDR, rmw_zenoh's
     attachment) reaches `coop spy` on the site as the same message; one without an
     attachment does not.
"""

import argparse
import json
import queue
import subprocess
import sys
import time

import xxhash
import zenoh
import zenoh.ext

from coop_cli import check, failures, free_port, load_vectors
from ros2_cdr import TYPE, Ros, typestore

SITE = "interop"
DOMAIN = 7
PATIENCE = 20.0
# rmw_zenoh's QoS text with only the depth (10) off its defaults (docs/design.md's listener).
QOS = "::,10:,:,:,,"

def topic(kind):
    return f"/coop/{SITE}/{kind}"


def data_key(store, kind):
    """docs/design.md of rmw_zenoh: <domain_id>/<fully_qualified_name>/<type_name>/<type_hash>."""
    name = TYPE[kind]
    hash_ = store.hash_rihs01(f"coop_msgs/msg/{name}")
    return f"{DOMAIN}{topic(kind)}/coop_msgs::msg::dds_::{name}_/{hash_}"


def gid(token):
    digest = xxhash.xxh3_128_digest(token.encode())  # big-endian: high 64 bits first
    return digest[8:][::-1] + digest[:8][::-1]


def open_peer(port):
    config = zenoh.Config()
    config.insert_json5("mode", '"peer"')
    config.insert_json5("connect/endpoints", json.dumps([f"tcp/127.0.0.1:{port}"]))
    config.insert_json5("scouting/multicast/enabled", "false")
    return zenoh.open(config)


def start_bridge(coop, port):
    bridge = subprocess.Popen(
        [coop, "ros2", "bridge", "--site", SITE, "--domain", str(DOMAIN), "--from-ros",
         "--codec", "json", "--listen", f"tcp/127.0.0.1:{port}", "--no-multicast"],
        stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    first = bridge.stdout.readline()
    if not check(first.startswith("coop ros2 bridge:"), f"the bridge did not start: {first!r}"):
        bridge.kill()
        raise SystemExit(1)
    return bridge


def check_tokens(session, store):
    tokens = [str(reply.ok.key_expr) for reply in session.liveliness().get(f"@ros2_lv/{DOMAIN}/**")
              if reply.ok is not None]
    nodes = [t for t in tokens if t.split("/")[5] == "NN"]
    check(len(nodes) == 1 and nodes[0].endswith("/0/0/NN/%/%/coop_bridge"), f"node tokens {nodes}")
    publishers = {}
    for kind, name in TYPE.items():
        hash_ = store.hash_rihs01(f"coop_msgs/msg/{name}")
        tail = f"/%/%/coop_bridge/%coop%{SITE}%{kind}/coop_msgs::msg::dds_::{name}_/{hash_}/{QOS}"
        for entity in ("MP", "MS"):
            found = [t for t in tokens if t.endswith(tail) and t.split("/")[5] == entity]
            check(len(found) == 1, f"{entity} token for {kind}: {found} among {tokens}")
            if entity == "MP" and found:
                publishers[kind] = found[0]
    return publishers


def check_mirror(coop, port, session, store, ros, publishers):
    vectors = {}
    for path, vector in load_vectors():
        kind = vector["message"]["type"]
        vectors.setdefault(kind, []).append(vector)
    samples = queue.Queue()
    subscribers = [
        session.declare_subscriber(
            data_key(store, kind),
            lambda s, kind=kind: samples.put((kind, s.payload.to_bytes(),
                                              s.attachment.to_bytes() if s.attachment else None)))
        for kind in TYPE
    ]
    time.sleep(1.0)
    sent = 0
    for kind, chosen in vectors.items():
        for vector in chosen[:2]:
            result = subprocess.run(
                [coop, "pub", kind, "--json", json.dumps(vector["message"]), "--site", SITE,
                 "--connect", f"tcp/127.0.0.1:{port}", "--no-multicast"],
                capture_output=True, text=True, check=False)
            check(result.returncode == 0, f"coop pub {kind}: {result.stderr.strip()}")
            sent += 1
    got = []
    deadline = time.monotonic() + PATIENCE
    while len(got) < sent and time.monotonic() < deadline:
        try:
            got.append(samples.get(timeout=max(0.0, deadline - time.monotonic())))
        except queue.Empty:
            break
    check(len(got) == sent, f"{len(got)} of {sent} mirrored samples arrived")
    expected = {(k, bytes.fromhex(v["cdr"])) for k, vs in vectors.items() for v in vs[:2]}
    sequences = {}
    now_ns = time.time_ns()
    for kind, payload, attachment in got:
        check((kind, payload) in expected, f"{kind}: payload {payload.hex()} is no vector's CDR")
        message = ros.to_json(ros.deserialize(kind, payload))
        check(message["type"] == kind, f"rosbags reads a {kind} sample as {message}")
        if not check(attachment is not None and len(attachment) == 33,
                     f"{kind}: attachment {attachment!r}"):
            continue
        seq, stamp, source_gid = zenoh.ext.z_deserialize(
            tuple[zenoh.ext.Int64, zenoh.ext.Int64, bytes], zenoh.ZBytes(attachment))
        sequences.setdefault(kind, []).append(seq)
        check(abs(now_ns - stamp) < 60 * 10**9, f"{kind}: source timestamp {stamp} is not now")
        check(kind in publishers and source_gid == gid(publishers[kind]),
              f"{kind}: GID {source_gid.hex()} is not XXH3-128 of {publishers.get(kind)}")
    for kind, seqs in sequences.items():
        check(sorted(seqs) == list(range(1, len(seqs) + 1)), f"{kind}: sequence numbers {seqs}")
    for subscriber in subscribers:
        subscriber.undeclare()
    return sent


def check_from_ros(coop, port, session, store, ros):
    vector = next(v for _, v in load_vectors() if v["name"] == "typical_request")
    spy = subprocess.Popen(
        [coop, "spy", "--site", SITE, "--json", "--count", "1", "--timeout", str(PATIENCE),
         "--connect", f"tcp/127.0.0.1:{port}", "--no-multicast"],
        stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    time.sleep(3.0)
    key = data_key(store, "mcm")
    payload = ros.serialize(vector["message"])
    # First without an attachment, which rmw_zenoh would drop and so must the bridge.
    session.put(key, payload)
    node_gid = gid("@ros2_lv/7/python/0/1/MP/%/%/talker")
    attachment = zenoh.ext.z_serialize((zenoh.ext.Int64(1), zenoh.ext.Int64(time.time_ns()), node_gid))
    session.put(key, payload, attachment=attachment)
    out, err = spy.communicate(timeout=PATIENCE + 10)
    lines = [json.loads(line) for line in out.splitlines() if line.strip()]
    check(spy.returncode == 0 and len(lines) == 1, f"coop spy saw {lines}: {err.strip()}")
    if lines:
        check(lines[0].get("message") == vector["message"],
              f"the MCM from ROS 2 arrived as {lines[0]}")
        check(lines[0].get("codec") == "json", f"forwarded in {lines[0].get('codec')}")
    return 1


def main():
    parser = argparse.ArgumentParser()
    parser.add_argument("--coop", required=True, help="the coop binary")
    args = parser.parse_args()
    store = typestore()
    ros = Ros(store)
    port = free_port()
    bridge = start_bridge(args.coop, port)
    session = open_peer(port)
    try:
        time.sleep(1.0)
        publishers = check_tokens(session, store)
        mirrored = check_mirror(args.coop, port, session, store, ros, publishers)
        forwarded = check_from_ros(args.coop, port, session, store, ros)
    finally:
        session.close()
        bridge.send_signal(2)
        try:
            _, err = bridge.communicate(timeout=10)
        except subprocess.TimeoutExpired:
            bridge.kill()
            _, err = bridge.communicate()
    counts = err.strip().splitlines()[-1] if err.strip() else "(no counts)"
    check(", 1 from ROS 2" in counts and "0 from the site, 1 from ROS 2" in counts,
          f"the bridge should refuse exactly the sample without attachment: {counts}")
    if failures:
        print(f"ros2 zenoh interop FAILED: {len(failures)} failures")
        return 1
    print(f"ros2 zenoh interop ok: tokens of 5 topics, {mirrored} messages mirrored with "
          f"rmw_zenoh attachments, {forwarded} forwarded from a ROS 2 publisher ({counts})")
    return 0


if __name__ == "__main__":
    sys.exit(main())
