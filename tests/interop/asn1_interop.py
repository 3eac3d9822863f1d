"""Interop of coop's UPER codec with asn1tools, an independent ASN.1 implementation.

    python asn1_interop.py check --coop target/debug/coop
    python asn1_interop.py fill-vectors --coop target/debug/coop   (maintainers: new vectors)

`check` fails (exit 1) unless, with constraints checked by asn1tools:
  1. every golden vector's hex is what asn1tools encodes from its JSON, and decodes back to it;
  2. what `coop encode --codec uper` writes for every vector, asn1tools decodes to the same
     value and re-encodes to the same bytes;
  3. random values encoded by asn1tools decode in coop to the same values, and coop encodes
     their JSON to the same bytes;
  4. values of a newer module version (extension additions in every extensible container)
     decode in coop to their version-1 part;
  5. coop refuses bytes asn1tools refuses as out of range.
"""

import argparse
import json
import random
import re
import sys

import asn1tools

import coop_asn1
from coop_cli import ROOT, VECTORS, load_vectors, run_coop

MODULE = ROOT / "codecs" / "asn1" / "coop.asn"
KINDS = ["cam", "denm", "cpm", "mcm", "ack_mcm"]
RANDOM_PER_TYPE = 400

failures = []


def fail(what):
    failures.append(what)
    print("FAIL", what, file=sys.stderr)




def check_vectors(spec, coop):
    vectors = list(load_vectors())
    if len(vectors) < 15:
        fail(f"only {len(vectors)} golden vectors in {VECTORS}")
    for path, vector in vectors:
        pdu, value = coop_asn1.to_asn1(vector["message"])
        label = f"{path.name}:{vector['name']}"
        encoded = spec.encode(pdu, value, check_constraints=True)
        if encoded.hex() != vector["uper"]:
            fail(f"{label}: asn1tools encodes {encoded.hex()}, vector says {vector['uper']}")
        decoded = spec.decode(pdu, bytes.fromhex(vector["uper"]), check_constraints=True)
        if decoded != value:
            fail(f"{label}: asn1tools decodes the vector to {decoded}, expected {value}")
    # 2. bytes written by coop itself, now.
    messages = [json.dumps(v["message"]) for _, v in vectors]
    code, hex_lines, err = run_coop(coop, ["encode", "--codec", "uper"], messages)
    if code != 0 or len(hex_lines) != len(vectors):
        fail(f"coop encode failed on the vectors: {err}")
        return len(vectors)
    for (path, vector), line in zip(vectors, hex_lines):
        pdu, value = coop_asn1.to_asn1(vector["message"])
        decoded = spec.decode(pdu, bytes.fromhex(line), check_constraints=True)
        if decoded != value:
            fail(f"{path.name}:{vector['name']}: coop's bytes decode in asn1tools to {decoded}")
        if spec.encode(pdu, decoded, check_constraints=True).hex() != line:
            fail(f"{path.name}:{vector['name']}: asn1tools re-encodes coop's bytes differently")
    return len(vectors)


def check_random(spec, coop, seed):
    rng = random.Random(seed)
    values, hex_lines, json_lines = [], [], []
    for kind in KINDS:
        pdu = coop_asn1.PDU[kind]
        for _ in range(RANDOM_PER_TYPE):
            value = coop_asn1.random_value(pdu, rng)
            values.append((pdu, value))
            hex_lines.append(spec.encode(pdu, value, check_constraints=True).hex())
            json_lines.append(json.dumps(coop_asn1.from_asn1(pdu, value)))
    code, decoded_lines, err = run_coop(coop, ["decode", "--codec", "uper"], hex_lines)
    if code != 0 or len(decoded_lines) != len(values):
        fail(f"coop decode refused asn1tools bytes: {err.strip()}")
    for (pdu, value), line, hex_line in zip(values, decoded_lines, hex_lines):
        got = coop_asn1.to_asn1(json.loads(line))
        if got != (pdu, value):
            fail(f"coop decodes {hex_line} to {line}, asn1tools value {value}")
    code, encoded_lines, err = run_coop(coop, ["encode", "--codec", "uper"], json_lines)
    if code != 0 or len(encoded_lines) != len(values):
        fail(f"coop encode refused JSON of asn1tools values: {err.strip()}")
    for json_line, ours, theirs in zip(json_lines, encoded_lines, hex_lines):
        if ours != theirs:
            fail(f"coop encodes {json_line} as {ours}, asn1tools as {theirs}")
    return len(values)


# Extension additions a later version might make, one per extensible container kind.
ADDITIONS = {
    "CamParameters": "extraCam INTEGER (0..1000) OPTIONAL",
    "BasicContainer": "floor INTEGER (0..255)",
    "MotionContainer": "lateralAcceleration INTEGER (-2000..2000)",
    "DenmParameters": "extraDenm BOOLEAN",
    "ManagementContainer": "note OCTET STRING (SIZE (0..300)) OPTIONAL",
    "SituationContainer": "linkedCause INTEGER (0..255) OPTIONAL",
    "CpmParameters": "extraCpm INTEGER (0..7)",
    "SensorInformation": "range INTEGER (0..100000)",
    "PerceivedObject": "speed INTEGER (-2000..2000) OPTIONAL",
    "McmParameters": "lane INTEGER (0..15)",
    "ManeuverContainer": "exitArm INTEGER (0..255)",
    "AckMcmParameters": "validUntil INTEGER (0..65535)",
    "DestinaterContainer": "extraDest BOOLEAN",
}
ADDITION_VALUES = {
    "extraCam": 999, "floor": 3, "lateralAcceleration": -5, "extraDenm": True,
    "note": b"x" * 200, "linkedCause": 97, "extraCpm": 5, "range": 30000, "speed": 150,
    "lane": 9, "exitArm": 1, "validUntil": 4242, "extraDest": False,
}


def newer_module():
    text = MODULE.read_text()
    for container, addition in ADDITIONS.items():
        pattern = re.compile(r"(\n%s ::= SEQUENCE \{.*?\n    \.\.\.)" % container, re.S)
        text, count = pattern.subn(lambda m: m.group(1) + ",\n    " + addition, text, count=1)
        if count != 1:
            raise SystemExit(f"no extensible {container} in the module")
    return asn1tools.compile_string(text, "uper")


def extend(value):
    """The same value with every addition present, in every container of the newer module."""
    if isinstance(value, list):
        return [extend(v) for v in value]
    if not isinstance(value, dict):
        return value
    out = {k: extend(v) for k, v in value.items()}
    keys = set(out)
    markers = {
        "CamParameters": {"generationTime", "basicContainer"} <= keys and "sensorInformation" not in keys
                         and "maneuver" not in keys,
        "BasicContainer": {"stationType", "currentPosition"} == keys,
        "MotionContainer": "yawRate" in keys,
        "DenmParameters": "messageType" in keys,
        "ManagementContainer": "detectionTime" in keys,
        "SituationContainer": "causeCode" in keys,
        "CpmParameters": "sensorInformation" in keys,
        "SensorInformation": "sensorType" in keys,
        "PerceivedObject": "trackId" in keys,
        "McmParameters": "phase" in keys,
        "ManeuverContainer": "idIntersection" in keys,
        "AckMcmParameters": "ackMcmResponse" in keys,
        "DestinaterContainer": {"stationType", "stationId"} == keys,
    }
    for container, applies in markers.items():
        if applies:
            name = ADDITIONS[container].split()[0]
            out[name] = ADDITION_VALUES[name]
    return out


def check_extensions(spec, coop, seed):
    newer = newer_module()
    rng = random.Random(seed + 1)
    lines, expected = [], []
    for kind in KINDS:
        pdu = coop_asn1.PDU[kind]
        for _ in range(40):
            value = coop_asn1.random_value(pdu, rng)
            lines.append(newer.encode(pdu, extend(value), check_constraints=True).hex())
            expected.append((pdu, value))
    code, decoded, err = run_coop(coop, ["decode", "--codec", "uper"], lines)
    if code != 0 or len(decoded) != len(lines):
        fail(f"coop refuses a newer sender's extension additions: {err.strip()}")
        return len(lines)
    for line, (pdu, value), json_line in zip(lines, expected, decoded):
        if coop_asn1.to_asn1(json.loads(json_line)) != (pdu, value):
            fail(f"coop decodes the extended {line} to {json_line}, version-1 value {value}")
    return len(lines)


def check_refusals(coop):
    # Coordinate x = 10 000 001 mm is past the constraint: asn1tools with constraint
    # checking refuses to encode it, so build the bits by hand from a valid encoding.
    spec = asn1tools.compile_files(str(MODULE), "uper")
    value = {"header": {"protocolVersion": 1, "messageId": 1, "stationId": 7},
             "cam": {"generationTime": 1, "basicContainer": {"stationType": 2,
                     "currentPosition": {"x": 10_000_000, "y": 0}}}}
    good = spec.encode("Cam", value, check_constraints=True)
    bits = bin(int.from_bytes(good, "big"))[2:].zfill(len(good) * 8)
    x_at = 48 + 1 + 1 + 16 + 1 + 8 + 1  # header, ext, optional, generation time, ext, type, z bit
    x_bits = bits[x_at:x_at + 25]
    bad_bits = bits[:x_at] + format(int(x_bits, 2) + 1, "025b") + bits[x_at + 25:]
    bad = int(bad_bits, 2).to_bytes(len(good), "big").hex()
    try:
        spec.decode("Cam", bytes.fromhex(bad), check_constraints=True)
        fail("asn1tools accepts x = 10 000 001 mm: the refusal check is broken")
    except asn1tools.ConstraintsError:
        pass
    code, _, err = run_coop(coop, ["decode", "--codec", "uper"], [bad])
    if code == 0 or "out" not in err or "current_position.x" not in err:
        fail(f"coop accepts or misreports x = 10 000 001 mm: {err.strip()}")
    return 1


def fill_vectors(spec, coop):
    for path in sorted(VECTORS.glob("*.json")):
        vectors = json.loads(path.read_text())
        for vector in vectors:
            pdu, value = coop_asn1.to_asn1(vector["message"])
            vector.setdefault("uper", spec.encode(pdu, value, check_constraints=True).hex())
            if "bincode" not in vector:
                code, lines, err = run_coop(coop, ["encode", "--codec", "bincode"],
                                            [json.dumps(vector["message"])])
                if code != 0:
                    raise SystemExit(err)
                vector["bincode"] = lines[0]
        path.write_text(json.dumps(vectors, indent=2) + "\n")
        print("filled", path)


def main():
    parser = argparse.ArgumentParser()
    parser.add_argument("command", choices=["check", "fill-vectors"])
    parser.add_argument("--coop", required=True, help="the coop binary")
    parser.add_argument("--seed", type=int, default=20261214)
    args = parser.parse_args()
    spec = asn1tools.compile_files(str(MODULE), "uper")
    if args.command == "fill-vectors":
        fill_vectors(spec, args.coop)
        return 0
    counts = {
        "golden vectors": check_vectors(spec, args.coop),
        "random values": check_random(spec, args.coop, args.seed),
        "extended values": check_extensions(spec, args.coop, args.seed),
        "refusals": check_refusals(args.coop),
    }
    summary = ", ".join(f"{n} {what}" for what, n in counts.items())
    if failures:
        print(f"asn1 interop: {len(failures)} failures ({summary})")
        return 1
    print(f"asn1 interop: ok ({summary}, asn1tools {asn1tools.__version__})")
    return 0


if __name__ == "__main__":
    sys.exit(main())
