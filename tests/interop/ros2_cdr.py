"""Interop of coop's CDR codec with rosbags, a pure-Python ROS 2 serialiser written by others.

    python ros2_cdr.py check --coop target/debug/coop
    python ros2_cdr.py fill-vectors   (maintainers: the "cdr" hex of new golden vectors)

rosbags reads the message definitions of ros2/coop_msgs/msg itself, so nothing of coop's
Rust code is involved on this side. `check` fails (exit 1) unless:
  1. every golden vector's "cdr" hex is what rosbags serialises from the vector's values;
  2. what `coop encode --codec cdr` writes for every vector is those bytes, and rosbags
     deserialises them to the vector's values;
  3. random messages serialised by rosbags decode in coop to the same values (quantities off
     coop's wire steps rounded to the nearest step), and coop encodes them back to rosbags'
     bytes (once on the steps);
  4. coop refuses what its model cannot hold: a position of four coordinates, a NaN, a
     DENM whose termination contradicts its message type.
It also prints each top-level type's RIHS01 type hash, as ROS 2 (Iron and later) computes it.
"""

import argparse
import json
import math
import random
import sys

import numpy as np
from rosbags.typesys import Stores, get_types_from_msg, get_typestore

from coop_cli import ROOT, VECTORS, load_vectors, run_coop

MSG_DIR = ROOT / "ros2" / "coop_msgs" / "msg"
TYPE = {
    "cam": "Cam",
    "denm": "Denm",
    "cpm": "Cpm",
    "mcm": "Mcm",
    "ack_mcm": "AckMcm",
}
MESSAGE_ID = {"cam": 1, "denm": 2, "cpm": 3, "mcm": 4, "ack_mcm": 5}
RANDOM_PER_TYPE = 300

failures = []


def fail(what):
    failures.append(what)
    print("FAIL", what, file=sys.stderr)


def typestore():
    store = get_typestore(Stores.EMPTY)
    types = {}
    for path in sorted(MSG_DIR.glob("*.msg")):
        types.update(get_types_from_msg(path.read_text(), f"coop_msgs/msg/{path.stem}"))
    store.register(types)
    return store


class Ros:
    """coop's JSON form of a message (SI units, code names) to and from the ROS 2 types."""

    def __init__(self, store):
        self.store = store
        self.t = {name.split("/")[-1]: cls for name, cls in store.types.items()
                  if name.startswith("coop_msgs/")}

    # -- code lists: a name in coop's JSON is the .msg constant of the same name, upper case

    def code(self, type_name, value, prefix=""):
        if isinstance(value, int):
            return value
        return getattr(self.t[type_name], prefix + value.upper())

    def name(self, type_name, code, prefix=""):
        for attr in dir(self.t[type_name]):
            if attr.startswith(prefix) and attr.isupper() and getattr(self.t[type_name], attr) == code:
                return attr[len(prefix):].lower()
        return code

    def station_type(self, value):
        return self.t["StationType"](value=self.code("StationType", value))

    @staticmethod
    def position(p):
        return np.array([p["x"], p["y"]] + ([p["z"]] if "z" in p else []), dtype=np.float64)

    @staticmethod
    def position_json(array):
        p = {"x": float(array[0]), "y": float(array[1])}
        if len(array) == 3:
            p["z"] = float(array[2])
        return p

    def header(self, m):
        return self.t["ItsPduHeader"](protocol_version=1, message_id=MESSAGE_ID[m["type"]],
                                      station_id=m["station_id"])

    def maneuver(self, m):
        return self.t["ManeuverContainer"](
            id_intersection=m["id_intersection"],
            direction=self.code("ManeuverContainer", m["direction"]),
            entry_arm=m["entry_arm"])

    def maneuver_json(self, c):
        return {"id_intersection": c.id_intersection,
                "direction": self.name("ManeuverContainer", c.direction),
                "entry_arm": c.entry_arm}

    # -- coop JSON -> ROS message

    def to_ros(self, m):
        kind = m["type"]
        t = self.t
        if kind == "denm":
            mc, sc = m["management_container"], m["situation_container"]
            message_type = m["message_type"]
            if isinstance(message_type, dict):
                termination = [getattr(t["ManagementContainer"], "IS_" + message_type["terminate"].upper())]
                message_type = "terminate"
            else:
                termination = []
            return t["Denm"](
                its_header=self.header(m),
                message_type=getattr(t["Denm"], message_type.upper()),
                management_container=t["ManagementContainer"](
                    station_type=self.station_type(mc["station_type"]),
                    detection_time=mc["detection_time"],
                    distance=mc["distance"],
                    validity_duration=int(mc["validity_duration"]),
                    action_id=t["ActionId"](**mc["action_id"]),
                    event_position=self.position(mc["event_position"]),
                    termination=np.array(termination, dtype=np.uint8)),
                situation_container=t["SituationContainer"](
                    cause_code=t["CauseCode"](value=self.code("CauseCode", sc["cause_code"])),
                    sub_cause_code=t["SubCauseCode"](value=self.code("SubCauseCode", sc["sub_cause_code"])),
                    information_quality=sc["information_quality"]))
        basic = {
            "its_header": self.header(m),
            "generation_time": m["generation_time"],
            "station_type": self.station_type(m["station_type"]),
            "current_position": self.position(m["current_position"]),
        }
        if kind == "cam":
            motion = [t["Motion"](**m["motion"])] if "motion" in m else []
            return t["Cam"](**basic, motion=motion)
        if kind == "cpm":
            si = m["sensor_information"]
            objects = [t["PerceivedObject"](
                track_id=o["track_id"],
                object_class=self.code("PerceivedObject", o["object_class"]),
                distance=o["distance"], acceleration=o["acceleration"], yaw_angle=o["yaw_angle"],
                relative_position=np.array([o["relative_position"]["dx"], o["relative_position"]["dy"]],
                                           dtype=np.float64))
                for o in m["perceived_objects"]]
            return t["Cpm"](**basic, sensor_information=t["SensorInformation"](
                type=self.code("SensorInformation", si["sensor_type"], "TYPE_"),
                confidence=self.code("SensorInformation", si["confidence"], "CONFIDENCE_")),
                perceived_objects=objects)
        if kind == "mcm":
            return t["Mcm"](**basic, maneuver=self.maneuver(m["maneuver"]), request_id=m["request_id"],
                            phase=self.code("Mcm", m["phase"]), eta=m["eta"],
                            task_priority=m["task_priority"], urgency=m["urgency"])
        reason = [self.code("AckMcm", m["reason"])] if "reason" in m else []
        return t["AckMcm"](
            **basic,
            station_type_destinater=self.station_type(m["destinater"]["station_type"]),
            station_id_destinater=m["destinater"]["station_id"],
            maneuver=self.maneuver(m["maneuver"]),
            ack_mcm_response=m["ack_mcm_response"],
            request_id=m["request_id"],
            reason=np.array(reason, dtype=np.uint8))

    # -- ROS message -> coop JSON

    def to_json(self, r):
        kind = {v: k for k, v in MESSAGE_ID.items()}[r.its_header.message_id]
        m = {"type": kind, "station_id": r.its_header.station_id}
        if kind == "denm":
            mc, sc = r.management_container, r.situation_container
            message_type = self.name("Denm", r.message_type)
            if message_type == "terminate":
                termination = self.name("ManagementContainer", int(mc.termination[0]), "IS_")
                message_type = {"terminate": termination}
            m["message_type"] = message_type
            m["management_container"] = {
                "station_type": self.name("StationType", mc.station_type.value),
                "detection_time": mc.detection_time,
                "distance": mc.distance,
                "validity_duration": float(mc.validity_duration),
                "action_id": {"originating_station_id": mc.action_id.originating_station_id,
                              "sequence_number": mc.action_id.sequence_number},
                "event_position": self.position_json(mc.event_position),
            }
            m["situation_container"] = {
                "cause_code": self.name("CauseCode", sc.cause_code.value),
                "sub_cause_code": self.name("SubCauseCode", sc.sub_cause_code.value),
                "information_quality": sc.information_quality,
            }
            return m
        m["generation_time"] = r.generation_time
        m["station_type"] = self.name("StationType", r.station_type.value)
        m["current_position"] = self.position_json(r.current_position)
        if kind == "cam":
            if len(r.motion):
                mo = r.motion[0]
                m["motion"] = {"heading": mo.heading, "speed": mo.speed, "yaw_rate": mo.yaw_rate,
                               "longitudinal_acceleration": mo.longitudinal_acceleration}
        elif kind == "cpm":
            si = r.sensor_information
            m["sensor_information"] = {
                "sensor_type": self.name("SensorInformation", si.type, "TYPE_"),
                "confidence": self.name("SensorInformation", si.confidence, "CONFIDENCE_")}
            m["perceived_objects"] = [{
                "track_id": o.track_id,
                "object_class": self.name("PerceivedObject", o.object_class),
                "distance": o.distance, "acceleration": o.acceleration, "yaw_angle": o.yaw_angle,
                "relative_position": {"dx": float(o.relative_position[0]),
                                      "dy": float(o.relative_position[1])}}
                for o in r.perceived_objects]
        elif kind == "mcm":
            m.update(maneuver=self.maneuver_json(r.maneuver), request_id=r.request_id,
                     phase=self.name("Mcm", r.phase), eta=r.eta,
                     task_priority=r.task_priority, urgency=r.urgency)
        else:
            m["destinater"] = {"station_type": self.name("StationType", r.station_type_destinater.value),
                               "station_id": r.station_id_destinater}
            m.update(maneuver=self.maneuver_json(r.maneuver), ack_mcm_response=bool(r.ack_mcm_response),
                     request_id=r.request_id)
            if len(r.reason):
                m["reason"] = self.name("AckMcm", int(r.reason[0]))
        return m

    def serialize(self, m):
        return bytes(self.store.serialize_cdr(self.to_ros(m), f"coop_msgs/msg/{TYPE[m['type']]}",
                                              little_endian=True))

    def deserialize(self, kind, data):
        return self.store.deserialize_cdr(data, f"coop_msgs/msg/{TYPE[kind]}")




def check_vectors(ros, coop):
    vectors = list(load_vectors())
    for path, vector in vectors:
        if "cdr" not in vector:
            fail(f"{path.name}:{vector['name']} has no cdr hex (run fill-vectors)")
            continue
        ours = ros.serialize(vector["message"]).hex()
        if ours != vector["cdr"]:
            fail(f"{path.name}:{vector['name']}: rosbags serialises {ours}, the vector holds {vector['cdr']}")
    code, hex_lines, err = run_coop(coop, ["encode", "--codec", "cdr"],
                                    [json.dumps(v["message"]) for _, v in vectors])
    if code != 0:
        fail(f"coop encode --codec cdr failed on the vectors: {err.strip()}")
        return len(vectors)
    for (path, vector), line in zip(vectors, hex_lines):
        if line != vector.get("cdr"):
            fail(f"{path.name}:{vector['name']}: coop encodes {line}")
        decoded = ros.to_json(ros.deserialize(vector["message"]["type"], bytes.fromhex(line)))
        if decoded != vector["message"]:
            fail(f"{path.name}:{vector['name']}: rosbags reads coop's bytes as {decoded}")
    return len(vectors)


class Random:
    """Random messages in coop's JSON form; `exact` keeps quantities on coop's wire steps."""

    NAMES = {
        "StationType": ["unknown", "pedestrian", "iav", "beacon", "manual_vehicle"],
        "CauseCode": ["traffic_condition", "accident", "obstacle", "slow_via", "collision_risk"],
        "SubCauseCode": ["unavailable", "longitudinal_collision_risk", "crossing_collision_risk",
                         "lateral_collision_risk", "involving_vulnerable_user"],
        "ObjectClass": ["unknown", "pedestrian", "iav", "object"],
        "SensorType": ["unknown", "lidar", "radar", "camera", "ultrasonic"],
        "SensorConfidence": ["unknown", "low", "medium", "high"],
        "Direction": ["straight", "left", "right", "u_turn"],
        "ManeuverPhase": ["request", "crossing", "cleared", "cancelled"],
        "AckReason": ["unspecified", "holding", "higher_priority", "crossing", "outdated_request"],
    }

    def __init__(self, rng, exact):
        self.rng = rng
        self.exact = exact

    def code(self, names):
        names = self.NAMES[names]
        if self.rng.random() < 0.2:
            return self.rng.choice([n for n in range(256) if n >= len(names) and n != 10 and n != 26 and n != 97])
        return self.rng.choice(names)

    def scaled(self, steps, low, high):
        """A quantity of `low..=high` wire steps, `steps` to the SI unit, as coop prints it."""
        if self.exact:
            return self.rng.randint(low, high) / steps
        # Off the steps, but never within 1e-6 step of a tie, so rounding is unambiguous.
        while True:
            value = self.rng.uniform(low, high) / steps
            frac = (value * steps) % 1
            if abs(frac - 0.5) > 1e-6 and low <= round(value * steps) <= high:
                return value

    def angle(self, steps_per_radian, low, high):
        return self.rng.randint(low, high) / steps_per_radian if self.exact \
            else self.scaled(steps_per_radian, low, high)

    def position(self):
        p = {"x": self.scaled(1000, -10_000_000, 10_000_000), "y": self.scaled(1000, -10_000_000, 10_000_000)}
        if self.rng.random() < 0.5:
            p["z"] = self.scaled(1000, -100_000, 100_000)
        return p

    def uint(self, bits):
        return self.rng.randint(0, (1 << bits) - 1)

    def message(self, kind):
        rng = self.rng
        m = {"type": kind, "station_id": self.uint(32)}
        per_radian = 1800 / math.pi
        if kind == "denm":
            message_type = rng.choice(["trigger", "update", {"terminate": rng.choice(["cancellation", "negation"])}])
            m["message_type"] = message_type
            m["management_container"] = {
                "station_type": self.code("StationType"),
                "detection_time": self.uint(64),
                "distance": self.scaled(1000, 0, 1_000_000),
                "validity_duration": float(rng.randint(0, 86400)),
                "action_id": {"originating_station_id": self.uint(32), "sequence_number": self.uint(16)},
                "event_position": self.position(),
            }
            m["situation_container"] = {"cause_code": self.code("CauseCode"),
                                        "sub_cause_code": self.code("SubCauseCode"),
                                        "information_quality": rng.randint(0, 7)}
            return m
        m.update(generation_time=self.uint(16), station_type=self.code("StationType"),
                 current_position=self.position())
        if kind == "cam":
            if rng.random() < 0.7:
                m["motion"] = {"heading": self.angle(per_radian, 0, 3599),
                               "speed": self.scaled(100, -2000, 2000),
                               "yaw_rate": self.angle(per_radian, -3600, 3600),
                               "longitudinal_acceleration": self.scaled(100, -2000, 2000)}
        elif kind == "cpm":
            m["sensor_information"] = {"sensor_type": self.code("SensorType"),
                                       "confidence": self.code("SensorConfidence")}
            m["perceived_objects"] = [{
                "track_id": self.uint(16), "object_class": self.code("ObjectClass"),
                "distance": self.scaled(1000, 0, 1_000_000),
                "acceleration": self.scaled(100, -2000, 2000),
                "yaw_angle": self.angle(per_radian, 0, 3599),
                "relative_position": {"dx": self.scaled(1000, -200_000, 200_000),
                                      "dy": self.scaled(1000, -200_000, 200_000)}}
                for _ in range(rng.choice([0, 1, 2, 5, 17, 128]))]
        else:
            m["maneuver"] = {"id_intersection": self.uint(16), "direction": self.code("Direction"),
                             "entry_arm": self.uint(8)}
            if kind == "mcm":
                m.update(request_id=self.uint(16), phase=self.code("ManeuverPhase"),
                         eta=self.scaled(1000, 0, 65535), task_priority=self.uint(8), urgency=self.uint(8))
            else:
                m["destinater"] = {"station_type": self.code("StationType"), "station_id": self.uint(32)}
                m.update(ack_mcm_response=rng.random() < 0.5, request_id=self.uint(16))
                if rng.random() < 0.6:
                    m["reason"] = self.code("AckReason")
        return m


# What coop makes of an SI value off its wire steps: the nearest step (f64::round, which
# rounds ties away from zero; the random values avoid ties), as `steps` per unit.
def on_step(value, steps):
    return round(value * steps) / steps


def rounded(m):
    """The message coop should decode from `m`: every quantity on its wire step."""
    mm = lambda v: on_step(v, 1000)
    cm = lambda v: on_step(v, 100)
    per_radian = 1800 / math.pi
    deci = lambda v: round(v * per_radian) / per_radian

    def position(p):
        return {k: mm(v) for k, v in p.items()}

    m = json.loads(json.dumps(m))
    if "current_position" in m:
        m["current_position"] = position(m["current_position"])
    if m["type"] == "denm":
        mc = m["management_container"]
        mc["distance"] = mm(mc["distance"])
        mc["event_position"] = position(mc["event_position"])
    if "motion" in m:
        mo = m["motion"]
        mo.update(heading=deci(mo["heading"]) % (2 * math.pi), speed=cm(mo["speed"]),
                  yaw_rate=deci(mo["yaw_rate"]),
                  longitudinal_acceleration=cm(mo["longitudinal_acceleration"]))
    for o in m.get("perceived_objects", []):
        o.update(distance=mm(o["distance"]), acceleration=cm(o["acceleration"]),
                 yaw_angle=deci(o["yaw_angle"]) % (2 * math.pi),
                 relative_position={k: mm(v) for k, v in o["relative_position"].items()})
    if m["type"] == "mcm":
        m["eta"] = mm(m["eta"])
    return m


def check_random(ros, coop, seed):
    rng = random.Random(seed)
    checked = 0
    for exact in (True, False):
        make = Random(rng, exact)
        for kind in TYPE:
            messages = [make.message(kind) for _ in range(RANDOM_PER_TYPE)]
            data = [ros.serialize(m) for m in messages]
            code, lines, err = run_coop(coop, ["decode", "--codec", "cdr"], [d.hex() for d in data])
            if code != 0:
                fail(f"coop decode --codec cdr refused rosbags' {kind}: {err.strip()}")
                continue
            for m, line in zip(messages, lines):
                expected = m if exact else rounded(m)
                if json.loads(line) != expected:
                    fail(f"coop decodes rosbags' {kind} {json.dumps(m)} as {line}")
                    break
            if exact:
                code, hex_lines, err = run_coop(coop, ["encode", "--codec", "cdr"], lines)
                if code != 0 or [bytes.fromhex(h) for h in hex_lines] != data:
                    fail(f"coop's CDR of random {kind}s differs from rosbags': {err.strip()}")
            checked += len(messages)
    return checked


def check_refusals(ros, coop):
    cases = []
    m = {"type": "cam", "station_id": 1, "generation_time": 2, "station_type": "iav",
         "current_position": {"x": 1.0, "y": 2.0}}
    r = ros.to_ros(m)
    r.current_position = np.array([1.0, 2.0, 3.0, 4.0])
    cases.append(("four coordinates", "Cam", r, "cam.current_position.length"))
    r = ros.to_ros(m)
    r.current_position = np.array([math.nan, 2.0])
    cases.append(("a NaN", "Cam", r, "cam.current_position.x"))
    d = {"type": "denm", "station_id": 1, "message_type": "trigger",
         "management_container": {"station_type": "iav", "detection_time": 5, "distance": 1.0,
                                  "validity_duration": 10.0,
                                  "action_id": {"originating_station_id": 1, "sequence_number": 2},
                                  "event_position": {"x": 0.0, "y": 0.0}},
         "situation_container": {"cause_code": "collision_risk", "sub_cause_code": "unavailable",
                                 "information_quality": 3}}
    r = ros.to_ros(d)
    r.management_container.termination = np.array([0], dtype=np.uint8)
    cases.append(("a TRIGGER with a termination", "Denm", r, "denm.management_container.termination"))
    for what, type_name, message, field in cases:
        data = bytes(ros.store.serialize_cdr(message, f"coop_msgs/msg/{type_name}", little_endian=True))
        code, _, err = run_coop(coop, ["decode", "--codec", "cdr"], [data.hex()])
        if code == 0 or field not in err:
            fail(f"coop accepts or misreports {what} (expected an error naming {field}): {err.strip()}")
    return len(cases)


def fill_vectors(ros):
    for path in sorted(VECTORS.glob("*.json")):
        vectors = json.loads(path.read_text())
        for vector in vectors:
            vector.setdefault("cdr", ros.serialize(vector["message"]).hex())
        path.write_text(json.dumps(vectors, indent=2) + "\n")
        print("filled", path)


def main():
    parser = argparse.ArgumentParser()
    parser.add_argument("command", choices=["check", "fill-vectors"])
    parser.add_argument("--coop", help="the coop binary (for check)")
    parser.add_argument("--seed", type=int, default=20261217)
    args = parser.parse_args()
    ros = Ros(typestore())
    if args.command == "fill-vectors":
        fill_vectors(ros)
        return 0
    if not args.coop:
        parser.error("check needs --coop")
    counts = {
        "golden vectors": check_vectors(ros, args.coop),
        "random messages": check_random(ros, args.coop, args.seed),
        "refusals": check_refusals(ros, args.coop),
    }
    for kind, name in TYPE.items():
        print(f"  coop_msgs/msg/{name}: {ros.store.hash_rihs01(f'coop_msgs/msg/{name}')}")
    summary = ", ".join(f"{n} {what}" for what, n in counts.items())
    if failures:
        print(f"ros2 cdr interop FAILED: {len(failures)} failures ({summary})")
        return 1
    print(f"ros2 cdr interop ok: {summary}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
