"""Interop of coop stations with a Zenoh peer written by others (the Python eclipse-zenoh
package, the same version as the Rust crate), and of coop's UPER on the wire with asn1tools.

    python zenoh_interop.py --coop target/debug/coop

Fails (exit 1) unless, over a loopback link with multicast off:
  1. for every message kind, what `coop pub --codec json` publishes arrives in the Python
     peer on the key of the key table (computed here from the message's own fields), with
     coop's JSON encoding and the priority and express flag of the QoS table, and its JSON
     is the golden vector's message;
  2. what `coop pub --codec uper` publishes arrives with Zenoh's default encoding (UPER is
     the wire default and is not named, docs/keys.md), asn1tools decodes it (constraints
     checked) to the golden vector's message, and its bytes are the vector's;
  3. the Python peer sees the Rust station's presence token on the presence key;
  4. an MCM the Python peer publishes, in JSON and in UPER encoded by asn1tools (named in
     full, and with Zenoh's default encoding), reaches `coop spy` typed (the same message as
     the vector), and a malformed one is refused.
"""

import argparse
import json
import pathlib
import queue
import subprocess
import sys
import time

import asn1tools
import zenoh

import coop_asn1
from coop_cli import check, failures, free_port

ROOT = pathlib.Path(__file__).resolve().parents[2]
MODULE = ROOT / "codecs" / "asn1" / "coop.asn"
VECTORS = ROOT / "codecs" / "tests" / "vectors"
SITE = "interop"
JSON_ENCODING = "application/coop+json;v=1"
UPER_ENCODING = "application/coop+uper;v=1"
# What coop sends UPER with: Zenoh's default encoding, no bytes on the wire.
DEFAULT_ENCODING = str(zenoh.Encoding.ZENOH_BYTES)
PATIENCE = 20.0
# The QoS table of docs/keys.md, as the receiving peer sees it on each sample.
QOS = {
    "mcm": (zenoh.Priority.REAL_TIME, True),
    "ack_mcm": (zenoh.Priority.REAL_TIME, True),
    "denm": (zenoh.Priority.INTERACTIVE_HIGH, True),
    "cam": (zenoh.Priority.DATA, False),
    "cpm": (zenoh.Priority.DATA, False),
}

def key_of(message):
    """The key table of docs/keys.md, written out independently of coop's own code."""
    kind, station = message["type"], message["station_id"]
    base = f"coop/v1/{SITE}"
    if kind in ("cam", "cpm"):
        return f"{base}/station/{station}/{kind}"
    if kind == "denm":
        sequence = message["management_container"]["action_id"]["sequence_number"]
        return f"{base}/station/{station}/denm/{sequence}"
    intersection = message["maneuver"]["id_intersection"]
    if kind == "mcm":
        return f"{base}/intersection/{intersection}/mcm/{station}"
    to = message["destinater"]["station_id"]
    return f"{base}/intersection/{intersection}/ack/{to}/{station}"


def station_type_of(message):
    if message["type"] == "denm":
        return message["management_container"]["station_type"]
    return message["station_type"]


def one_vector_per_kind():
    """The golden vector of each kind with the most fields filled in."""
    chosen = {}
    for path in sorted(VECTORS.glob("*.json")):
        vectors = json.loads(path.read_text())
        chosen[path.stem] = max(vectors, key=lambda v: len(json.dumps(v["message"])))
    return chosen


def open_peer(port):
    config = zenoh.Config()
    config.insert_json5("mode", '"peer"')
    config.insert_json5("listen/endpoints", json.dumps([f"tcp/127.0.0.1:{port}"]))
    config.insert_json5("scouting/multicast/enabled", "false")
    return zenoh.open(config)


def collect(q, count, timeout=PATIENCE):
    got, deadline = [], time.monotonic() + timeout
    while len(got) < count:
        left = deadline - time.monotonic()
        if left <= 0:
            break
        try:
            got.append(q.get(timeout=left))
        except queue.Empty:
            break
    return got


def rust_publishes(coop, session, port, spec, vectors):
    samples = queue.Queue()
    tokens = queue.Queue()

    def on_sample(sample):
        samples.put((str(sample.key_expr), str(sample.encoding), sample.payload.to_bytes(),
                     sample.priority, sample.express))

    def on_token(sample):
        tokens.put((str(sample.key_expr), sample.kind == zenoh.SampleKind.PUT))

    subscriber = session.declare_subscriber(f"coop/v1/{SITE}/**", on_sample)
    watcher = session.liveliness().declare_subscriber(f"coop/v1/{SITE}/alive/**", on_token,
                                                      history=True)
    for kind, vector in vectors.items():
        message = vector["message"]
        for codec, encoding in (("json", JSON_ENCODING), ("uper", DEFAULT_ENCODING)):
            what = f"{kind} in {codec} from coop pub"
            result = subprocess.run(
                [coop, "pub", kind, "--json", json.dumps(message), "--codec", codec,
                 "--count", "2", "--rate", "50", "--site", SITE,
                 "--connect", f"tcp/127.0.0.1:{port}", "--no-multicast"],
                capture_output=True, text=True, timeout=60, check=False)
            if not check(result.returncode == 0, f"{what}: exit {result.returncode}: {result.stderr}"):
                continue
            got = collect(samples, 2)
            check(len(got) == 2, f"{what}: {len(got)} of 2 samples arrived")
            for key, got_encoding, payload, priority, express in got:
                check(key == key_of(message), f"{what}: key {key}, expected {key_of(message)}")
                check(got_encoding == encoding, f"{what}: encoding {got_encoding!r}")
                check((priority, express) == QOS[kind],
                      f"{what}: priority {priority}, express {express}; expected {QOS[kind]}")
                if codec == "json":
                    check(json.loads(payload) == message, f"{what}: JSON {payload!r}")
                else:
                    check(payload.hex() == vector["uper"], f"{what}: bytes {payload.hex()}")
                    pdu = coop_asn1.PDU[kind]
                    decoded = spec.decode(pdu, payload, check_constraints=True)
                    check(coop_asn1.from_asn1(pdu, decoded) == message,
                          f"{what}: asn1tools decodes {decoded}")
            token_key = f"coop/v1/{SITE}/alive/{station_type_of(message)}/{message['station_id']}"
            seen = [t for t in collect(tokens, 1) if t == (token_key, True)]
            check(seen, f"{what}: no presence token {token_key}")
            while not tokens.empty():
                tokens.get()
    extra = collect(samples, 1, timeout=0.3)
    check(not extra, f"unexpected samples: {extra}")
    subscriber.undeclare()
    watcher.undeclare()


def python_publishes(coop, session, port, spec, vectors):
    message = vectors["mcm"]["message"]
    key = key_of(message)
    spy = subprocess.Popen(
        [coop, "spy", f"coop/v1/{SITE}/intersection/**", "--json", "--count", "3",
         "--timeout", str(PATIENCE), "--connect", f"tcp/127.0.0.1:{port}", "--no-multicast"],
        stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    json_pub = session.declare_publisher(key, encoding=zenoh.Encoding(JSON_ENCODING))
    uper_pub = session.declare_publisher(key, encoding=zenoh.Encoding(UPER_ENCODING))
    default_pub = session.declare_publisher(key)
    deadline = time.monotonic() + PATIENCE
    while not json_pub.matching_status.matching and time.monotonic() < deadline:
        time.sleep(0.01)
    check(json_pub.matching_status.matching, "coop spy's subscription never reached Python")
    uper_pub.put(b"\xff\x00")  # not an MCM: refused, not printed
    json_pub.put(json.dumps(message).encode())
    pdu = coop_asn1.PDU["mcm"]
    uper = spec.encode(pdu, coop_asn1.to_asn1(message)[1], check_constraints=True)
    uper_pub.put(uper)
    default_pub.put(uper)
    try:
        out, err = spy.communicate(timeout=PATIENCE + 10)
    except subprocess.TimeoutExpired:
        spy.kill()
        out, err = spy.communicate()
    check(spy.returncode == 0, f"coop spy: exit {spy.returncode}: {err}")
    lines = [json.loads(line) for line in out.splitlines()]
    messages = [line for line in lines if "message" in line]
    check([m["codec"] for m in messages] == ["json", "uper", "uper"],
          f"coop spy printed {messages}")
    for line in messages:
        check(line["key"] == key, f"coop spy: key {line['key']}")
        check(line["message"] == message, f"coop spy: {line['message']} != {message}")
    check("1 refused" in err, f"coop spy did not refuse the malformed sample: {err}")
    json_pub.undeclare()
    uper_pub.undeclare()
    default_pub.undeclare()


def main():
    parser = argparse.ArgumentParser()
    parser.add_argument("--coop", required=True)
    args = parser.parse_args()
    spec = asn1tools.compile_files(str(MODULE), "uper")
    vectors = one_vector_per_kind()
    check(sorted(vectors) == sorted(coop_asn1.PDU), f"vectors of kinds {sorted(vectors)}")
    port = free_port()
    session = open_peer(port)
    try:
        rust_publishes(args.coop, session, port, spec, vectors)
        python_publishes(args.coop, session, port, spec, vectors)
    finally:
        session.close()
    if failures:
        print(f"zenoh interop: {len(failures)} failures", file=sys.stderr)
        sys.exit(1)
    print(f"zenoh interop: {len(vectors)} kinds × 2 codecs Rust → Python, "
          "MCM in 2 codecs (UPER named and not) Python → Rust, presence: all good")


if __name__ == "__main__":
    main()
